"""The linearised machine as a sampled LTI system: exact zero-order hold at the current cycle.

For small motions about a pose (holding, small setpoint steps, FRF-type excitation) the machine
model is its linearisation (:func:`~feeddrive.mbs_models.linearize.linearize`: same masses, stiffnesses, damping and
modes, gravity pendulum and joint geometric stiffness included, meshes in tooth contact; the
Coulomb friction sliding, i.e. left out, or at rest, its pre-sliding stiffness and damping). The
controllers hold the motor torques over each current cycle, so the mechanics between two
controller calls is an LTI system with a constant input, and

    x(k+1) = Phi x(k) + Gamma (u(k) - u0),      y(k) = y0 + C x(k),      x = [z, z']

with ``Phi = expm(A h)`` and ``Gamma = int_0^h expm(A s) ds B`` is *exact* (no integration error,
whatever the frequencies; ``u0`` the holding torques, ``y0`` the sensors at the equilibrium).
A step costs two small matrix-vector products instead of an implicit multibody step: the
flexible reference machine runs faster than real time with the full controller bank.

Validity: the linearisation holds while the motion stays small against the pose (the A rotation
a few mrad: the FFRF and gravity terms change with A) and the meshes stay in tooth contact (no
backlash crossing). For large moves or backlash use :func:`~.exudyn_engine.simulate`. The result is a
:class:`~.result.SimulationResult` with the same signals as :func:`~.exudyn_engine.simulate`
(``variant`` gets the suffix ``"-linear"``).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

import exudyn as exu

from ..mbs_models.machine_model import MachineModel
from .discretize import zoh
from .result import SimulationError, SimulationResult

__all__ = ["SampledLinearModel", "sampled_linear_model", "simulate_linear"]


@dataclass
class SampledLinearModel:
    """``x(k+1) = Phi x(k) + Gamma (u(k) - u0)``, ``y(k) = y0 + C x(k)`` (see module docstring)."""

    Phi: np.ndarray
    Gamma: np.ndarray
    C: np.ndarray
    y0: np.ndarray
    u0: np.ndarray
    step: float
    outputs: tuple
    inputs: tuple
    linear_model: object = None

    def output_index(self, name: str) -> int:
        try:
            return self.outputs.index(name)
        except ValueError:
            raise KeyError(f"no signal {name!r}; signals: {', '.join(self.outputs)}") from None


def _equilibrium_outputs(model: MachineModel, names) -> np.ndarray:
    """Sensor values (and derived ones) at the model's initial state."""
    from ..mbs_models.sensors import derived_signals

    sd = model.mbs.systemData
    ini, cur = exu.ConfigurationType.Initial, exu.ConfigurationType.Current
    sd.SetODE2Coordinates(sd.GetODE2Coordinates(ini), cur)
    sd.SetODE2Coordinates_t(sd.GetODE2Coordinates_t(ini), cur)
    sd.SetDataCoordinates(sd.GetDataCoordinates(ini), cur)
    sd.SetAECoordinates(sd.GetAECoordinates(ini), cur)
    vals = model.sensor_values()
    vals.update(derived_signals(model, vals))
    return np.array([float(vals[n]) for n in names])


def sampled_linear_model(model: MachineModel, step: float | None = None, lin=None,
                         friction="sliding") -> SampledLinearModel:
    """Linearise ``model`` (or use ``lin``) and discretise it exactly over ``step`` (default: current
    cycle); ``friction`` the state of the Coulomb friction the linearisation is about
    (:func:`~feeddrive.mbs_models.linearize.linearize`: ``"sliding"``, no friction term; ``"rest"``,
    the pre-sliding stiffness and damping; or per axis)."""
    from ..mbs_models.linearize import linearize

    h = float(model.machine.sampling.current_cycle if step is None else step)
    lin = linearize(model, friction) if lin is None else lin
    A, Bs, Cs, _ = lin.state_space()
    Phi, Gamma = zoh(A, Bs, h)
    m = Bs.shape[1]
    u0 = np.zeros(m) if model.holding_torques is None else np.asarray(model.holding_torques, float)
    return SampledLinearModel(Phi=Phi, Gamma=Gamma,
                              C=np.ascontiguousarray(Cs), y0=_equilibrium_outputs(model, lin.outputs), u0=u0,
                              step=h, outputs=tuple(lin.outputs), inputs=tuple(lin.inputs), linear_model=lin)


def _compiled(request: bool | None, possible: bool, needs: str) -> bool:
    """Whether to run compiled: ``request`` None -> where possible; True -> required."""
    from ..control import bank_kernel

    if request is None:
        return possible
    if request and not possible:
        raise ValueError(f"compiled=True: the compiled loop needs {needs}, and numba "
                         f"({'installed' if bank_kernel.available() else 'not installed'})")
    return bool(request)


def simulate_linear(model: MachineModel, t_end: float, torques=None, controller=None,
                    sampled: SampledLinearModel | None = None, predictor: str = "held",
                    step: float | None = None, compiled: bool | None = None, progress=None,
                    friction="sliding") -> SimulationResult:
    """Simulate the linearised ``model`` for ``t_end`` s from its equilibrium (see module docstring).

    ``torques`` / ``controller`` as in :func:`~.exudyn_engine.simulate` (``torques=None`` keeps the
    holding torques: the machine stays at rest); ``sampled``: a :func:`sampled_linear_model` to
    reuse (its step is the solver step); ``step`` a whole number of current cycles (default one:
    one bank call per step, the exact ZOH of the bank); ``predictor`` as in :func:`simulate` for
    steps of several cycles. A bank may control a subset of the drives (e.g. the Y axis only):
    the others keep their holding torques.

    ``compiled``: run the loop compiled (:mod:`feeddrive.control.bank_kernel`, numba; the same
    results as the Python loop up to rounding): None (default) where possible -- numba
    installed, a :class:`~feeddrive.control.bank.ControllerBank` (with or without
    measuring-function excitation) at one current cycle per step, or constant torques --, False
    never, True always (an error where it cannot).

    ``friction``: the state of the Coulomb friction of the linearisation (:func:`sampled_linear_model`;
    default ``"sliding"``, the friction left out: a move; ``"rest"``: the pre-sliding of a machine
    that stays within it, e.g. an FRF measurement at rest); unused with ``sampled``.

    ``progress``: a progress bar of the run (:mod:`feeddrive.simulation.progress`; default silent),
    updated per step in the Python loops, at the start and the end of a compiled run.
    """
    from ..control import bank_kernel  # imports numba (if installed) on first use only
    from .exudyn_coupling import steps_for
    from ..control.substep import PREDICTORS, SubstepPredictor
    from ..mbs_models.sensors import load_position_sensor
    from .progress import make_progress

    if sampled is None:
        sampled = sampled_linear_model(model, step, friction=friction)
    elif step is not None and abs(step - sampled.step) > 1e-12 * step:
        raise ValueError(f"step {step!r} differs from the sampled model's {sampled.step!r}")
    h = sampled.step
    n = steps_for(t_end, h)
    bank = controller
    drives = tuple(model.drives)
    nd = len(drives)
    Phi, Gam, C, y0, u0 = sampled.Phi, sampled.Gamma, sampled.C, sampled.y0, sampled.u0
    x = np.zeros(Phi.shape[0])
    X = np.empty((n + 1, x.size))
    X[0] = x
    U = np.empty((n, nd))
    torque_t = h * np.arange(n)
    bar = make_progress(progress, n * h, "lti")
    tick = bar.update if bar is not None else None
    if tick is not None:
        tick(0.0)
    t0, c0 = time.perf_counter(), time.process_time()
    if bank is not None:
        if predictor not in PREDICTORS:
            raise ValueError(f"predictor: expected one of {', '.join(PREDICTORS)}, got {predictor!r}")
        names = tuple(bank.drive_names)
        unknown = [nm for nm in names if nm not in drives]
        if unknown:
            from .exudyn_coupling import CouplingError
            raise CouplingError(f"controller bank drives {unknown} are not drives of the machine model {drives}")
        ratio = h / bank.cycle
        n_cycles = int(round(ratio))
        if n_cycles < 1 or abs(ratio - n_cycles) > 1e-9 * max(1.0, ratio):
            from .exudyn_coupling import CouplingError
            raise CouplingError(f"step {h!r} s is not a whole multiple of the controller's current cycle {bank.cycle!r} s")
        if hasattr(bank, "reset"):
            bank.reset()
        order = [drives.index(nm) for nm in names]  # bank order -> model order
        nb = len(names)
        idx = ([sampled.output_index(f"motor_angle:{nm}") for nm in names]
               + [sampled.output_index(f"motor_speed:{nm}") for nm in names]
               + [sampled.output_index(load_position_sensor(model, nm)) for nm in names])
        Cm = np.ascontiguousarray(C[idx])
        ym0 = y0[idx]
        Gb = np.ascontiguousarray(Gam[:, order])  # inputs in bank order
        u0b = u0[order]
        sub = None
        if predictor == "inertia" and n_cycles > 1:
            sub = SubstepPredictor(bank, n_cycles, initial_load_torque=u0b)
        Tc = bank.cycle
        step_fn = bank.step
        dot = np.dot
        isfinite = np.isfinite
        use = _compiled(compiled, bank_kernel.supports(bank) and n_cycles == 1,
                        "a ControllerBank at one current cycle per step")
        if use:
            try:
                X, Ub = bank_kernel.run_with_sampled_plant(bank, n, Phi, Gb, Cm, ym0, u0b, x)
            except FloatingPointError:
                raise SimulationError(f"linear simulation of {model.machine.name!r} produced non-finite values "
                                      f"at t = {bank.n_calls * h:.6g} s, pose {model.pose.label()}") from None
            U[:, order] = Ub
        else:
            for k in range(n):
                y = ym0 + dot(Cm, x)
                if not isfinite(y).all():
                    raise SimulationError(f"linear simulation of {model.machine.name!r} produced non-finite values "
                                          f"at t = {k * h:.6g} s, pose {model.pose.label()}")
                tk = k * n_cycles * Tc
                if sub is not None:
                    tq = sub.step(tk, y[:nb], y[nb:2 * nb], y[2 * nb:])
                else:
                    tq = step_fn(tk, y[:nb], y[nb:2 * nb], y[2 * nb:], n_cycles=n_cycles)
                x = dot(Phi, x) + dot(Gb, tq - u0b)
                X[k + 1] = x
                U[k, order] = tq
                if tick is not None:
                    tick((k + 1) * h)
        free = [i for i in range(nd) if i not in order]
        U[:, free] = u0[free]  # drives without a controller keep their holding torques
    else:
        if callable(torques):
            _compiled(compiled, False, "constant torques or a controller bank (not a torque function)")
            for k in range(n):
                tq = np.asarray(torques(k * h), float)
                x = np.dot(Phi, x) + np.dot(Gam, tq - u0)
                X[k + 1] = x
                U[k] = tq
                if tick is not None:
                    tick((k + 1) * h)
        else:
            tq = u0 if torques is None or (isinstance(torques, str) and torques == "holding") else None
            if tq is None:
                if isinstance(torques, str):
                    raise ValueError(f"torques: expected None, 'holding', an array or a callable, got {torques!r}")
                tq = np.asarray(torques, float).reshape(-1)
                if tq.shape != (nd,):
                    raise ValueError(f"expected {nd} torques ({', '.join(drives)}), got {tq.shape}")
            g = np.dot(Gam, tq - u0)
            if _compiled(compiled, bank_kernel.available(), "numba"):
                X = bank_kernel.run_sampled_plant(n, Phi, g, x)
            else:
                for k in range(n):
                    x = np.dot(Phi, x) + g
                    X[k + 1] = x
                    if tick is not None:
                        tick((k + 1) * h)
            U[:] = tq
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    if bar is not None:
        bar.finish(n * h)
    Y = X @ C.T + y0
    if not np.all(np.isfinite(Y)):
        raise SimulationError(f"linear simulation of {model.machine.name!r} produced non-finite values, "
                              f"pose {model.pose.label()}")
    signals = {nm: Y[:, i].copy() for i, nm in enumerate(sampled.outputs)}
    return SimulationResult(t=h * np.arange(n + 1), signals=signals, drive_names=drives, torque_t=torque_t,
                            torque=U, wall_time=wall, cpu_time=cpu, steps=n, step=h, pose=model.pose,
                            model=f"{model.model}-linear", engine="lti", controller_log=getattr(bank, "log", None))
