"""Time simulation of an assembled machine model (implicit, fixed step), with robust error reports.

Solver: Exudyn's implicit generalized-alpha (index-3 constraints) with a fixed step, by default
one current cycle; ``spectral_radius`` 1 is the energy-conserving trapezoidal limit, below 1 it
damps the highest (numerical, FE) frequencies. Modified Newton (Jacobian kept while it converges,
solver ``"lean"``) is the default. The torques held over a step are written so that the integrator
sees their exact impulse (``hold="impulse"``): second order in the step, ``substeps`` mechanics
steps per current cycle for convergence checks. For speed, set ``sys.exudynFast = True`` before
the first ``import exudyn`` (it must come before importing feeddrive); the bench measures both
(``bench/bench_exudyn_machine.py``: today's and the current configuration of the flexible machine).

A run that diverges (``exudyn.SolverError``) or produces non-finite values stops with a
:class:`SimulationError` naming the simulated time, the pose and the last sensor values.
Solution files for Exudyn's SolutionViewer are only written when ``solution_file`` is given.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

import exudyn as exu

from ..mbs_models.machine_model import MachineModel, apply_motor_torque, read_sensor
from ..mbs_models.sensors import derived_signals
from ..mbs_models.solver_settings import request_jacobian_update
from .result import SimulationError, SimulationResult

__all__ = ["SimulationError", "SimulationResult", "simulate", "dynamic_settings"]


def dynamic_settings(t_end: float, step: float, spectral_radius: float = 0.9, modified_newton: bool = True,
                     solution_file: str | Path | None = None, solution_period: float | None = None,
                     sparse: bool = False) -> "exu.SimulationSettings":
    """Simulation settings of :func:`simulate` (see module docstring)."""
    ss = exu.SimulationSettings()
    ti = ss.timeIntegration
    ti.endTime = float(t_end)
    ti.numberOfSteps = int(round(t_end / step))
    ti.verboseMode = 0
    ti.adaptiveStep = False
    ti.newton.useModifiedNewton = bool(modified_newton)
    ti.newton.relativeTolerance = 1e-8
    ti.newton.absoluteTolerance = 1e-8
    ti.generalizedAlpha.spectralRadius = float(spectral_radius)
    ti.generalizedAlpha.computeInitialAccelerations = True
    ss.show.computationTime = False
    ss.show.statistics = False
    ss.solution.sensors.writePeriod = float(step)
    ss.solution.file.writeInitialValues = True
    if solution_file is not None:
        ss.solution.file.write = True
        ss.solution.file.name = str(solution_file)
        ss.solution.file.writePeriod = float(solution_period or step)
    else:
        ss.solution.file.write = False
    if sparse:
        ss.linearSolver.solverType = exu.LinearSolverType.EigenSparse
    return ss


def _reported(model: MachineModel) -> list:
    """The main sensors of an error message: every linear scale and bridge encoder, the motor speed
    of the first drive of each axis."""
    firsts = [next(n for n, d in model.drives.items() if d.axis == axis)
              for axis in ("Y", "A") if any(d.axis == axis for d in model.drives.values())]
    return ([f"scale:{n}" for n, d in model.drives.items() if d.axis == "Y"]
            + [n for n in model.sensors if n.startswith("encoder:")] + [f"motor_speed:{n}" for n in firsts])


def _last_values(model: MachineModel) -> str:
    """The last stored (finite) values of the main sensors, with their time, for error messages."""
    out = []
    t_last = None
    for name in _reported(model):
        spec = model.sensors.get(name)
        if spec is None:
            continue
        try:
            data = np.asarray(model.mbs.GetSensorStoredData(spec.sensor))
            rows = data[np.all(np.isfinite(data), axis=1)] if data.ndim == 2 and len(data) else data
            if data.ndim == 2 and len(rows):
                t_last = rows[-1, 0]
                out.append(f"{name}={spec.scale * rows[-1, 1 + spec.component] + spec.bias:.6g}")
            else:
                out.append(f"{name}={read_sensor(model.mbs, spec):.6g}")
        except Exception:  # noqa: BLE001 - a report must not fail on a broken state
            out.append(f"{name}=?")
    when = f" (at t = {t_last:.6g} s)" if t_last is not None else ""
    return ", ".join(out) + when


class _PreStep:
    """The pre-step function of a run: the friction contacts' modes, controller coupling or torque
    schedule, then a monitor."""

    def __init__(self, model, step, coupling=None, torque_fn=None, monitor=None, monitor_every=1, hold=None,
                 friction=None):
        self.model, self.step = model, step
        self.friction = friction  # ExudynFriction of the model's friction contacts, or None
        self.coupling, self.torque_fn = coupling, torque_fn
        self.hold = hold  # ImpulseHold of a torque schedule, or None (written as it is)
        self.jacobian_period = 0  # steps between requested Jacobian updates (0: as the solver decides)
        self.monitor, self.monitor_every = monitor, max(int(monitor_every), 1)
        self.calls = 0
        self.torque_t, self.torque = [], []
        self.failure = None
        self.progress = None  # feeddrive.simulation.progress.Progress, fed the simulated time

    def __call__(self, mbs, t):
        ok = True
        if self.jacobian_period and self.calls % self.jacobian_period == 0 and self.calls:
            request_jacobian_update(mbs)
        if self.friction is not None:
            self.friction(mbs)
        if self.coupling is not None:
            ok = self.coupling(mbs, t)
        elif self.torque_fn is not None:
            t_k = t - self.step
            tq = np.asarray(self.torque_fn(t_k), float)
            if self.hold is None:
                self.model.set_motor_torques(tq)
            else:
                for M, d in zip(self.hold(tq), self.model.drives.values()):
                    apply_motor_torque(mbs, d, M)
                self.model.load_values = tq.copy()
            self.torque_t.append(t_k)
            self.torque.append(tq)
        if self.monitor is not None and self.calls % self.monitor_every == 0:
            self.monitor(self.model, t - self.step)
        if self.progress is not None:
            self.progress.update(t - self.step)
        self.calls += 1
        return ok


def simulate(model: MachineModel, t_end: float, step: float | None = None, torques=None, controller=None,
             spectral_radius: float = 0.9, modified_newton: bool = True,
             solution_file: str | Path | None = None, solution_period: float | None = None,
             monitor=None, monitor_every: int = 1, solver: str = "lean",
             predictor: str = "held", substeps: int | None = None, hold: str = "impulse",
             compiled: bool | None = None, progress=None) -> SimulationResult:
    """Simulate ``model`` from its initial state (the static equilibrium) for ``t_end`` seconds.

    Parameters
    ----------
    step : float, optional
        Solver step, s (default: the machine's current cycle); with a controller a whole multiple
        of its cycle, or a whole fraction of it (mechanics sub-steps, torques held over the cycle).
    torques : None | "holding" | array (n_drives,) | callable
        Motor torques (N m, motor side) without a controller: None keeps the present loads (zero
        unless :meth:`MachineModel.set_motor_torques` was called), ``"holding"`` the static holding
        torques (the machine stays in its equilibrium), an array constant torques, a callable
        ``f(t) -> (n_drives,)`` torques held over each step from its start time ``t``.
    controller : controller bank, optional
        The sampled controllers of every drive; runs through the pre-step coupling
        (:mod:`feeddrive.simulation.exudyn_coupling`).
    spectral_radius, modified_newton : see module docstring.
    solution_file : path, optional
        Write an Exudyn solution file (for ``SolutionViewer``), every ``solution_period`` s.
    monitor : callable ``(model, t)``, optional
        Called at the start of every ``monitor_every``-th step with the state at time ``t``.
    solver : "lean" | "fast" | "default" | "reference"
        Named solver configuration (:mod:`feeddrive.mbs_models.solver_settings`); the physics are
        the same. Default ``"lean"`` (modified Newton, relative tolerance 1e-4 at one current cycle
        per step, falling with the cube of the step; Jacobian renewed every 2 ms).
    predictor : "held" | "inertia"
        With a controller and a step of several current cycles: how the bank's cycles inside a
        step see the motor (:class:`feeddrive.simulation.exudyn_coupling.ExudynCoupling`).
    substeps : int, optional
        Mechanics sub-steps per current cycle: ``step = current_cycle / substeps`` (give
        ``step`` or ``substeps``, not both); the controller's torques are held over each cycle.
    hold : "impulse" | "step"
        How torques held over a step (controller or torque schedule) are written to the
        integrator: ``"impulse"`` (default) with the exact impulse and timing of the zero-order
        hold (second order in the step), ``"step"`` as they are (the torque acts on the mean half
        a step late: first order); see :mod:`feeddrive.simulation.exudyn_coupling`.
    compiled : bool, optional
        Run the controller bank compiled inside the coupling (numba): None (default) where
        possible, False never, True always (an error where it cannot).
    progress : None | bool | "auto" | text stream
        Progress bar of the run (simulated time, percentage, ETA; :mod:`feeddrive.simulation.progress`),
        fed from the pre-step; default silent.
    """
    from ..mbs_models.solver_settings import (apply_solver, deactivate_idle_connectors, jacobian_period,
                                              lean_tolerance, restore_connectors)
    from .exudyn_coupling import HOLDS, ExudynCoupling, ImpulseHold, steps_for
    from .exudyn_friction import ExudynFriction
    from .progress import make_progress

    mbs = model.mbs
    cycle = float(model.machine.sampling.current_cycle)
    if substeps is not None:
        if step is not None:
            raise ValueError("simulate: give step or substeps, not both")
        if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps: expected a whole number >= 1, got {substeps!r}")
        step = cycle / int(substeps)
    step = float(cycle if step is None else step)
    n = steps_for(t_end, step)
    t_end = n * step
    bank = controller
    coupling = None
    torque_fn = None
    if bank is not None:
        coupling = ExudynCoupling(model, bank, step, n, predictor=predictor, hold=hold,
                                  spectral_radius=spectral_radius, compiled=compiled)
        if hasattr(bank, "reset"):
            bank.reset()
        # the loads at t = 0 enter the initial accelerations: the bank's starting torques (not what
        # an earlier run left behind), as the first pre-step would set them
        if hasattr(bank, "torques"):
            start = dict(zip(bank.drive_names, (float(v) for v in bank.torques)))
        else:
            start = getattr(bank, "initial_torque", None) or {}
        model.set_motor_torques([float(start.get(nm, 0.0)) for nm in model.drives])
    elif callable(torques):
        torque_fn = torques
        model.set_motor_torques(torque_fn(0.0))
    elif isinstance(torques, str):
        if torques != "holding":
            raise ValueError(f"torques: expected None, 'holding', an array or a callable, got {torques!r}")
        model.set_motor_torques(model.holding_torques)
    elif torques is not None:
        model.set_motor_torques(torques)
    pre = None
    bar = make_progress(progress, t_end, "exudyn")
    friction = ExudynFriction(mbs, model.coulomb.values(), step)
    friction = friction if friction.contacts else None
    if coupling is not None or torque_fn is not None or monitor is not None or friction is not None:
        fn_hold = None
        if torque_fn is not None and hold == "impulse":
            fn_hold = ImpulseHold(spectral_radius, model.load_values)
        elif hold not in HOLDS:
            raise ValueError(f"hold: expected one of {', '.join(HOLDS)}, got {hold!r}")
        pre = _PreStep(model, step, coupling, torque_fn, monitor, monitor_every, fn_hold, friction)
        pre.jacobian_period = jacobian_period(solver, step)
        pre.progress = bar
        mbs.SetPreStepUserFunction(pre)
    elif bar is not None:  # the bar alone: no Jacobian requests, nothing written
        pre = _PreStep(model, step)
        pre.progress = bar
        mbs.SetPreStepUserFunction(pre)
    else:
        mbs.SetPreStepUserFunction(0)
    if solution_file is not None:
        Path(solution_file).parent.mkdir(parents=True, exist_ok=True)
    ss = dynamic_settings(t_end, step, spectral_radius, modified_newton, solution_file, solution_period,
                          sparse=model.model == "flexible")
    apply_solver(ss, solver)
    if solver == "lean":
        ss.timeIntegration.newton.relativeTolerance = lean_tolerance(step, cycle)
    idle = deactivate_idle_connectors(model)
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        ok = exu.SolveDynamic(mbs, ss)
        if bar is not None and ok is not False:
            bar.update(t_end)
    except exu.SolverError as exc:
        if coupling is not None and coupling.trip is not None:
            raise coupling.trip from None
        t_fail = mbs.systemData.GetTime()
        raise SimulationError(
            f"simulation of {model.machine.name!r} ({model.model}) diverged at t = {t_fail:.6g} s, "
            f"pose {model.pose.label()}: {exc}; last sensor values: {_last_values(model)}") from None
    finally:
        if coupling is not None:
            coupling.finish()
        if pre is not None and pre.hold is not None and model.load_values is not None:
            model.set_motor_torques(model.load_values)  # the held torque, not the integrator's value
        restore_connectors(model, idle)
        if friction is not None:
            friction.finish()
        if pre is not None:
            mbs.SetPreStepUserFunction(0)
        if bar is not None:
            bar.finish()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    if coupling is not None and coupling.trip is not None:
        raise coupling.trip
    if coupling is not None and coupling.failure:
        raise SimulationError(f"simulation of {model.machine.name!r} ({model.model}) stopped, pose "
                              f"{model.pose.label()}: {coupling.failure}; last values: {coupling.last}")
    if ok is False:
        raise SimulationError(f"simulation of {model.machine.name!r} ({model.model}) stopped at "
                              f"t = {mbs.systemData.GetTime():.6g} s, pose {model.pose.label()}; "
                              f"last sensor values: {_last_values(model)}")
    signals, t = {}, None
    stored = {}
    for name, spec in model.sensors.items():
        if spec.sensor not in stored:
            stored[spec.sensor] = np.asarray(mbs.GetSensorStoredData(spec.sensor))
        data = stored[spec.sensor]
        if t is None:
            t = data[:, 0].copy()
        signals[name] = spec.scale * data[:, 1 + spec.component] + spec.bias
    signals.update(derived_signals(model, signals))
    bad = [k for k, v in signals.items() if not np.all(np.isfinite(v))]
    if bad:
        i = int(min(np.argmax(~np.isfinite(signals[k])) for k in bad))
        last = {k: float(v[max(i - 1, 0)]) for k, v in signals.items() if k.startswith(("scale", "encoder"))}
        raise SimulationError(f"simulation of {model.machine.name!r} ({model.model}) produced non-finite "
                              f"values ({', '.join(bad[:4])}) at t = {t[i]:.6g} s, pose {model.pose.label()}; "
                              f"last finite values: {last}")
    if coupling is not None:
        torque_t, torque = coupling.t[:coupling.rows].copy(), coupling.torque[:coupling.rows].copy()
    elif torque_fn is not None:
        torque_t, torque = np.array(pre.torque_t), np.array(pre.torque).reshape(len(pre.torque_t), -1)
    else:
        torque_t = t[:-1].copy()
        torque = np.tile(model.load_values, (len(torque_t), 1))
    return SimulationResult(t=t, signals=signals, drive_names=tuple(model.drives), torque_t=torque_t,
                            torque=torque, wall_time=wall, cpu_time=cpu, steps=n, step=step, pose=model.pose,
                            model=model.model, solution_file=Path(solution_file) if solution_file else None,
                            controller_log=getattr(bank, "log", None), coupling=coupling)
