"""The linearised FRFs of an axis (paper Fig. 3): speed-controlled plant, closed speed loop and
closed position loop from the machine model's linearisation at a pose, and the default frequency
grid.

The machine model (:func:`feeddrive.mbs_models.linearize.linearize`) gives ``G(jw)``, all motor
torques -> all motor speeds and -> all fed-back positions (MIMO: gantry and main-sub drives
included). It is sampled with a zero-order hold at the current cycle (``G zoh_response(T_c)``: the
bank's torque is held over each cycle; the time simulation writes the held torques with their
exact impulse, ``hold="impulse"``, so it holds them the same way, without an extra half-cycle
delay) and the controllers of all drives are closed around it with their discrete frequency
responses (:func:`feeddrive.control.freqresp.close_speed_loops` /
:func:`~feeddrive.control.freqresp.close_position_loops`).
"""
from __future__ import annotations

import functools
import math
import os
import time
from typing import Mapping

import numpy as np

from ...config.pose import Pose
from .excitation import excitation_plan
from .result import DEFAULT_POSE, FRF, KINDS, UNITS, AxisFRFs

__all__ = ["NYQUIST_FRACTION", "speed_nyquist_hz", "loop_nyquist_hz", "check_f_max", "default_f_max", "linear_model", "axis_frfs", "drive_parameters",
           "speed_open_loop", "position_open_loop", "frf_of", "linearised_asymptotes"]


#: the top of the default frequency grid as a fraction of the speed cycle's Nyquist frequency
#: (at the Nyquist frequency itself the sampled current-setpoint filters have their zero, so the
#: torque-excitation plant is 0/0 there)
NYQUIST_FRACTION = 0.99


def speed_nyquist_hz(machine) -> float:
    """Nyquist frequency of the machine's speed cycle, ``0.5 / speed_cycle``, Hz: the highest
    frequency the sampled speed loop (and an NC measurement at the speed cycle) sees."""
    return 0.5 / float(machine.sampling.speed_cycle)


def loop_nyquist_hz(machine, kind: str) -> float:
    """Nyquist frequency of the sampled loop an FRF of ``kind`` measures, Hz: the speed cycle's for
    the plant and the speed loop, the position cycle's for the position loop."""
    cycle = machine.sampling.position_cycle if kind.startswith("position") else machine.sampling.speed_cycle
    return 0.5 / float(cycle)


def check_f_max(machine, f_max: float, what: str = "f_max") -> float:
    """``f_max`` (Hz) if it is at most the speed cycle's Nyquist frequency, else a ValueError
    saying why: the sampled loops have no response of their own above it (it repeats, so margins
    from such a grid would be those of an alias)."""
    nyq = speed_nyquist_hz(machine)
    f_max = float(f_max)
    if not f_max <= nyq:
        raise ValueError(f"{what} = {f_max:g} Hz: expected at most the speed cycle's Nyquist frequency {nyq:g} Hz "
                         f"(0.5 / {machine.sampling.speed_cycle * 1e6:g} us): above it the sampled loops have no "
                         f"response of their own (it repeats), so their margins would be an alias's")
    return f_max


def default_f_max(machine) -> float:
    """Top of the default FRF grid, Hz: :data:`NYQUIST_FRACTION` of :func:`speed_nyquist_hz`."""
    return NYQUIST_FRACTION * speed_nyquist_hz(machine)


def drive_parameters(machine):
    from ...control.drive import DrivePars
    from ...control.mainsub import MainSubPars

    drives = [DrivePars.from_machine(machine, n) for n in machine.drives]
    ms = [MainSubPars.from_machine(machine, p) for p in machine.main_sub]
    return drives, ms


def linear_model(machine, pose: Pose, model: str = "rigid", *, friction="sliding", **build_kw):
    """``(model, lin)``: the machine built at ``pose`` (static equilibrium) and its linearisation.

    The meshes are built linear (``backlash=False`` unless given): the linearisation assumes tooth
    contact anyway, and with the dead band's symbolic user function and one mesh per side the
    linearised mesh damping was found missing. ``friction``: the state of the Coulomb friction
    the linearisation is about (:func:`feeddrive.mbs_models.linearize.linearize`: ``"sliding"``,
    the mechanics without it, as in a measurement with an offset speed and as the tuner and the
    pose sweeps see the machine, or ``"rest"``, its pre-sliding, as in a measurement at rest; or
    per axis).

    The pair is made once per process for each machine digest, pose, model kind, friction state
    and build option (:mod:`feeddrive._util.reuse`, store ``"linear model"``; not with options
    that are objects, such as ``modal_models``): the modal check of a study and its cases at the
    checked poses share it. Callers read the model, they do not run it.
    """
    kind = model  # the model kind ("rigid" | "flexible")
    from ..._util.reuse import reuse_store
    from ...mbs_models.assembly import build_machine
    from ...mbs_models.linearize import friction_states, linearize

    build_kw = {"backlash": False} | dict(build_kw)

    def build():
        mdl = build_machine(machine, pose, model=kind, **build_kw)
        return mdl, linearize(mdl, friction=friction)

    if not all(v is None or isinstance(v, (bool, int, float, str)) for v in build_kw.values()):
        return build()
    key = (machine.digest(), float(pose.y), float(pose.a), kind, tuple(sorted(friction_states(friction).items())),
           tuple(sorted(build_kw.items())), os.environ.get("FEEDDRIVE_CACHE", ""))
    return reuse_store("linear model", size=8).get(key, build)


def _plant_matrices(model, lin, f: np.ndarray, drives) -> tuple[np.ndarray, np.ndarray]:
    """ZOH-sampled ``G`` (torques -> motor speeds) and ``G_x`` (torques -> fed-back positions)."""
    from ...control.freqresp import zoh_response
    from ...mbs_models.sensors import load_position_sensor

    names = [d.name for d in drives]
    speed = [f"motor_speed:{n}" for n in names]
    fb = [load_position_sensor(model, d.name) if d.position_feedback == "direct" else f"motor_angle:{d.name}"
          for d in drives]
    H = lin.frf(f, inputs=names, outputs=speed + fb)
    zoh = zoh_response(model.machine.sampling.current_cycle, f)[:, None, None]
    G = H[:, :len(names)] * zoh
    scale = np.array([1.0 if d.position_feedback == "direct" else 1.0 / d.motor_per_load for d in drives])
    Gx = H[:, len(names):] * scale[None, :, None] * zoh
    return G, Gx


def speed_open_loop(P: np.ndarray, f: np.ndarray, pars) -> np.ndarray:
    """``L_n = P (C_n D_n H_n T_i M_n + k_T Y_e)`` of one drive."""
    from ...control.freqresp import drive_responses

    r = drive_responses(pars, f)
    return P * (r.C_n * r.D_n * r.H_n * r.T_i * r.M_n + r.k_T * r.Y_e)


def position_open_loop(T: np.ndarray, f: np.ndarray, pars) -> np.ndarray:
    """``L_p = M_p T_p / (1 - M_p T_p)`` from the closed position loop of one drive."""
    from ...control.freqresp import delay_response

    Mp = delay_response(pars.position.measurement_delay, pars.position.cycle, f)
    with np.errstate(divide="ignore", invalid="ignore"):
        return Mp * T / (1.0 - Mp * T)


def frf_of(f, H, kind, method, coherence=None, label="", machine=None, asymptote=None,
           unstable_poles=None) -> FRF:
    """An :class:`~.result.FRF` of ``kind`` (its unit) from frequencies ``f`` (Hz) and values ``H``;
    given the ``machine``, with the Nyquist frequency of the loop it measures
    (:func:`loop_nyquist_hz`); ``asymptote``: its low-frequency asymptote, if known, or a callable
    computing it (:attr:`~.result.FRF.asymptote`); ``unstable_poles``: of an open loop, its number
    of unstable poles or a callable computing it (:attr:`~.result.FRF.unstable_poles`)."""
    return FRF(np.asarray(f, float), np.asarray(H, complex), kind, method,
               UNITS.get(kind, ""), None if coherence is None else np.asarray(coherence, float), label,
               None if machine is None else loop_nyquist_hz(machine, kind), asymptote, unstable_poles)


def axis_frfs(machine, pose: Pose = DEFAULT_POSE, axis: str = "Y", freqs=None, model: str = "rigid", *,
              excite: str = "all", model_and_lin=None, build_kw: Mapping | None = None,
              friction="sliding") -> AxisFRFs:
    """Linearised FRFs of one axis (plant, closed speed loop, closed position loop, open loops).

    Parameters
    ----------
    machine : feeddrive.Machine
    pose : Pose
        Y (m), A (rad) of the linearisation.
    axis : {"Y", "A"}
    freqs : array_like, optional
        Frequencies, Hz (default 400 log-spaced from 1 Hz to :func:`default_f_max`, just below the
        speed cycle's Nyquist frequency).
    model : {"rigid", "flexible"}
    excite : {"all", "guide"}
        See the module docstring.
    model_and_lin : (MachineModel, LinearModel), optional
        Reuse a built and linearised model (e.g. for both axes).
    build_kw : mapping, optional
        Passed to :func:`~feeddrive.mbs_models.assembly.build_machine`.
    friction : {"sliding", "rest"} or mapping axis -> state
        The state of the Coulomb friction the linearisation is about (:func:`linear_model`;
        ignored with ``model_and_lin``): ``"sliding"`` (the default) the mechanics without it, as
        the tuner and the pose sweeps see the machine and as a measurement with an offset speed
        sees the measured axis; ``"rest"`` a measurement at rest, the guides and bearings
        sticking within their pre-sliding range.

    Returns
    -------
    AxisFRFs
        ``plant`` in rad/s per N m (motor side), the closed loops dimensionless.
    """
    kind = model  # the model kind ("rigid" | "flexible")
    t0 = time.perf_counter()
    f = np.logspace(0, math.log10(default_f_max(machine)), 400) if freqs is None else np.asarray(freqs, float)
    if f.ndim != 1 or f.size < 2 or np.any(f <= 0) or np.any(np.diff(f) <= 0):
        raise ValueError("freqs: expected at least 2 strictly increasing frequencies > 0 Hz")
    plan = excitation_plan(machine, axis, excite)
    model, lin = model_and_lin if model_and_lin is not None else linear_model(machine, pose, kind, friction=friction,
                                                                              **(build_kw or {}))
    drives, ms = drive_parameters(machine)
    P, T_speed, T_pos = _axis_responses(model, lin, f, drives, ms, plan)
    # the closed loops' low-frequency asymptotes from the same model, not from the grid (computed
    # when first read)
    asymptotes = functools.cache(lambda: _closed_loop_asymptotes(model, lin, drives, ms, plan,
                                                                 f"{axis} at {pose.label()} ({model.model} model)"))
    d = drives[[x.name for x in drives].index(plan["measured"][0])]
    meth = "linearised"
    return AxisFRFs(axis=axis, pose=pose, model=model.model, method=meth,
                    plant=frf_of(f, P, "plant", meth, machine=machine),
                    speed_closed=frf_of(f, T_speed, "speed_closed", meth, machine=machine,
                                        asymptote=lambda: asymptotes()["speed_closed"]),
                    position_closed=frf_of(f, T_pos, "position_closed", meth, machine=machine,
                                           asymptote=lambda: asymptotes()["position_closed"]),
                    speed_open=frf_of(f, speed_open_loop(P, f, d), "speed_open", meth, machine=machine,
                                      unstable_poles=lambda: _open_loop_unstable_poles(machine, model, lin, plan, f[0])),
                    position_open=frf_of(f, position_open_loop(T_pos, f, d), "position_open", meth, machine=machine),
                    measured_drive=plan["measured"][0],
                    excited={k: plan[k] for k in KINDS}, wall_seconds=time.perf_counter() - t0)


def _open_loop_unstable_poles(machine, model, lin, plan, f_min: float) -> int:
    """The unstable poles of the open speed loop ``L`` of the plan's measured drive on a grid from
    ``f_min`` (Hz) (:func:`~.loop_poles.open_loop_unstable_poles`: the machine with that drive's
    torque held at zero by the excitation), the linearisation sampled at the current cycle."""
    from ...simulation.lti_engine import sampled_linear_model
    from .loop_poles import open_loop_unstable_poles

    return open_loop_unstable_poles(machine, model, sampled_linear_model(model, lin=lin), plan, f_min)


def _closed_loop_asymptotes(model, lin, drives, ms, plan, where: str) -> dict:
    """``{"speed_closed": ..., "position_closed": ...}``: the closed loops' low-frequency
    asymptotes from the model itself, evaluated at
    :data:`~feeddrive.analysis.asymptote.ASYMPTOTE_FREQUENCIES_HZ`
    (:func:`~feeddrive.analysis.asymptote.asymptote_from_values`)."""
    from ...analysis.asymptote import ASYMPTOTE_FREQUENCIES_HZ, asymptote_from_values

    f = np.asarray(ASYMPTOTE_FREQUENCIES_HZ, float)
    H = _axis_responses(model, lin, f, drives, ms, plan)
    return {k: asymptote_from_values(f, H[i], what=f"the linearised {k.replace('_', ' ')} loop of {where}")
            for i, k in ((1, "speed_closed"), (2, "position_closed"))}


def linearised_asymptotes(machine, pose: Pose, axis: str = "Y", model: str = "rigid", *, excite: str = "all",
                          friction="sliding", build_kw: Mapping | None = None) -> dict:
    """The low-frequency asymptotes of the linearised closed loops of ``axis`` at ``pose``
    (``{"speed_closed": LowFrequencyAsymptote, "position_closed": ...}``), as :func:`axis_frfs`
    attaches them: the reference of the bandwidths and peaks of a simulated measurement of the
    same machine at the same pose. ``friction``, ``build_kw``: as :func:`linear_model`."""
    plan = excitation_plan(machine, axis, excite)
    mdl, lin = linear_model(machine, pose, model, friction=friction, **(build_kw or {}))
    drives, ms = drive_parameters(machine)
    return _closed_loop_asymptotes(mdl, lin, drives, ms, plan, f"{axis} at {pose.label()} ({mdl.model} model)")


def _axis_responses(model, lin, f: np.ndarray, drives, ms, plan) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(P, T_speed, T_pos)`` of the measured drive at the frequencies ``f`` (Hz): the
    speed-controlled plant, the closed speed loop and the closed position loop (module docstring)."""
    from ...control.freqresp import close_position_loops, close_speed_loops, drive_responses

    names = [d.name for d in drives]
    G, Gx = _plant_matrices(model, lin, f, drives)
    m = names.index(plan["measured"][0])
    # speed loops closed everywhere (position controllers off): speed setpoints -> speeds
    Tn = close_speed_loops(G, f, drives, ms)
    rs = {d.name: drive_responses(d, f) for d in drives}
    # torque-setpoint excitation r at drive j == speed-setpoint excitation r / (F_n C_n)
    u_t = np.zeros((f.size, len(names)), complex)
    with np.errstate(divide="ignore", invalid="ignore"):   # a line at the speed cycle's Nyquist frequency:
        for n in plan["plant"]:                           # the sampled filters' zero, the plant 0/0 there
            u_t[:, names.index(n)] = 1.0 / (rs[n].F_n * rs[n].C_n)
        w_t = np.einsum("fij,fj->fi", Tn, u_t)
        M_t = np.linalg.solve(G, w_t[..., None])[..., 0]
        P = w_t[:, m] / M_t[:, m]
    u_n = np.zeros(len(names))
    u_n[[names.index(n) for n in plan["speed_closed"]]] = 1.0
    T_speed = Tn[:, m, :] @ u_n
    Tp = close_position_loops(G, f, drives, ms, G_x=Gx)
    u_p = np.zeros(len(names))
    u_p[[names.index(n) for n in plan["position_closed"]]] = 1.0
    T_pos = Tp[:, m, :] @ u_p
    return P, T_speed, T_pos
