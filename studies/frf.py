"""FRF study (paper Fig. 3): speed-controlled plant, closed speed loop and closed position loop of
the Y and A axes at a pose, linearised and as a simulated NC measurement.

Three FRFs per axis, each computed two ways:

``linearised``
    The machine model (:func:`feeddrive.mbs_models.linearize.linearize`) gives ``G(jw)``, all
    motor torques -> all motor speeds and -> all fed-back positions (MIMO: gantry and main-sub
    drives included). It is sampled with a zero-order hold at the current cycle
    (``G zoh_response(T_c)``: the bank's torque is held over each cycle; the time simulation
    writes the held torques with their exact impulse, ``hold="impulse"``, so it holds them the
    same way, without an extra half-cycle delay) and the controllers of
    all drives are closed around it with their discrete frequency responses
    (:func:`feeddrive.control.freqresp.close_speed_loops` /
    :func:`~feeddrive.control.freqresp.close_position_loops`).
``simulated``
    A time simulation of the machine with the controller bank
    (:func:`feeddrive.simulation.exudyn_engine.simulate`) in which the bank's measuring-function
    excitation (:class:`feeddrive.control.bank.DriveExcitation`) injects a seeded PRBS (default)
    or band-limited noise, and the FRF is estimated from the logged signals as the NC does it
    (:mod:`feeddrive.studies.signals`: H1 estimate and coherence; indirect estimate for the
    plant).

What is excited and measured (``excite="all"``, the default; ``"guide"`` excites the guide drive
only):

=====================  ==========================================================================
speed-controlled plant  torque-setpoint excitation (N m, per speed cycle, added after the
                        current-setpoint filters) on every drive of the axis (``"guide"``: the
                        guide drive only); **all drives of the machine speed-controlled** (position
                        controllers off, speed setpoint 0), the other drives held by their speed
                        controllers. Estimate: guide motor speed over guide actual torque,
                        ``G = H_{w r} / H_{M r}`` (indirect, at the current cycle), rad/s per N m.
closed speed loop       speed-setpoint excitation (rad/s, per speed cycle) on every drive of the
                        axis (``"guide"``: the guide and its sub, which gets its main's speed
                        setpoint); all drives speed-controlled. Estimate: guide motor speed over
                        the excitation at the speed cycle (H1), 1.
closed position loop    position-setpoint excitation (m or rad, per position cycle) on every
                        position-controlled drive of the axis (a gantry's setpoint comes from the
                        guide's interpolator; subs follow their main); all position loops closed,
                        the other axis holds its position. Estimate: guide fed-back position over
                        the setpoint at the position cycle (H1), 1.
=====================  ==========================================================================

Metrics per axis: bandwidth (-3 dB) and resonance peak of both closed loops, plant resonances,
gain and phase margins of the open speed loop ``L_n = P (C_n D_n H_n T_i M_n + k_T Y_e)`` (the
plant ``P`` times the measured drive's speed controller, delays, hold and closed current loop)
and of the open position loop ``L_p = M_p T_p / (1 - M_p T_p)`` (from the closed position loop
``T_p`` and its measurement delay ``M_p``), for each method.

Python
------
>>> from feeddrive import load_machine, reference_machine_path
>>> from feeddrive.studies.frf import axis_frfs, run_frf_study
>>> m = load_machine(reference_machine_path())
>>> r = axis_frfs(m, Pose(y=0.0, a_deg=90), "Y", np.logspace(0, 3, 300), "rigid")   # doctest: +SKIP
>>> f, H = r.speed_closed                                                                   # doctest: +SKIP
>>> run_frf_study(m, "results/frf")                                                         # doctest: +SKIP
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

from ..atomicio import atomic_write_json, atomic_write_text
from ..pose import Pose
from ..undefined import Undefined

__all__ = ["FRF", "AxisFRFs", "FRFStudyResult", "MeasurementSettings", "KINDS", "METHODS",
           "frf", "excitation_plan", "linear_model", "axis_frfs", "simulated_axis_frfs", "frf_metrics",
           "run_frf_study", "frf_case", "FRF_CASE_SETTINGS", "DEFAULT_POSE"]

#: the three FRFs of an axis (paper Fig. 3 a, b, c)
KINDS = ("plant", "speed_closed", "position_closed")
METHODS = ("linearised", "simulated")
DEFAULT_POSE = Pose(y=0.0, a_deg=90.0)
_TITLES = {"plant": "speed-controlled plant", "speed_closed": "closed speed loop",
           "position_closed": "closed position loop"}
_UNITS = {"plant": "rad/s per N m", "speed_closed": "1", "position_closed": "1"}


# ------------------------------------------------------------------------------ results ---
@dataclass(frozen=True, eq=False)
class FRF:
    """One frequency response (unpacks as ``f, H = frf``).

    Attributes
    ----------
    f : ndarray (n,)
        Frequencies, Hz.
    H : ndarray complex (n,)
        Response (``unit``).
    kind : str
        One of :data:`KINDS`.
    method : str
        ``"linearised"``, ``"simulated"`` or ``"measured"``.
    unit : str
    coherence : ndarray (n,) or None
        Of a simulated (or measured) estimate.
    label : str
    """
    f: np.ndarray
    H: np.ndarray
    kind: str
    method: str
    unit: str = ""
    coherence: np.ndarray | None = None
    label: str = ""

    def __iter__(self) -> Iterator[np.ndarray]:
        return iter((self.f, self.H))

    def __len__(self) -> int:
        return self.f.size

    def magnitude_db(self) -> np.ndarray:
        """``20 log10 |H|``, dB."""
        with np.errstate(divide="ignore"):
            return 20.0 * np.log10(np.abs(self.H))

    def phase_deg(self, unwrap: bool = True) -> np.ndarray:
        """Phase, deg (unwrapped along frequency over the finite points by default)."""
        ph = np.angle(self.H)
        if unwrap:
            ok = np.isfinite(ph)
            ph = ph.copy()
            ph[ok] = np.unwrap(ph[ok])
        return np.degrees(ph)

    def valid(self, coherence_min: float | None = None) -> np.ndarray:
        """Boolean mask: finite, nonzero, f > 0 and (if given and known) coherence > ``coherence_min``."""
        m = (self.f > 0) & np.isfinite(self.H) & (self.H != 0)
        if coherence_min is not None and self.coherence is not None:
            m &= np.nan_to_num(self.coherence) > coherence_min
        return m

    def plot(self, axes=None, **kwargs):
        """Bode plot (magnitude dB over phase deg, log frequency) into two axes; returns them."""
        if axes is None:
            import matplotlib.pyplot as plt
            _, axes = plt.subplots(2, 1, sharex=True, figsize=(5, 5))
        m = self.valid()
        kw = {"label": self.label or self.method} | kwargs
        axes[0].semilogx(self.f[m], self.magnitude_db()[m], **kw)
        kw.pop("label")
        axes[1].semilogx(self.f[m], self.phase_deg()[m], **kw)
        axes[0].set_ylabel("magnitude in dB")
        axes[1].set_ylabel("phase in deg")
        axes[1].set_xlabel("frequency in Hz")
        return axes


@dataclass(frozen=True, eq=False)
class AxisFRFs:
    """The three FRFs of one axis at one pose by one method, and the open loops for the margins.

    Attributes
    ----------
    axis : str
        "Y" or "A".
    pose : Pose
    variant : str
        "rigid" or "flexible".
    method : str
        "linearised" or "simulated".
    plant, speed_closed, position_closed : FRF
    speed_open, position_open : FRF
        ``L_n`` and ``L_p`` of the module docstring.
    measured_drive : str
        The drive whose signals are the FRFs' outputs (the guide drive).
    excited : dict
        kind -> tuple of excited drives.
    wall_seconds : float
        Computing time.
    """
    axis: str
    pose: Pose
    variant: str
    method: str
    plant: FRF
    speed_closed: FRF
    position_closed: FRF
    speed_open: FRF
    position_open: FRF
    measured_drive: str
    excited: Mapping[str, tuple] = field(default_factory=dict)
    wall_seconds: float = 0.0

    def __iter__(self) -> Iterator[FRF]:
        return iter((self.plant, self.speed_closed, self.position_closed))

    def __getitem__(self, kind: str) -> FRF:
        if kind not in KINDS + ("speed_open", "position_open"):
            raise KeyError(f"unknown FRF {kind!r}; expected one of {', '.join(KINDS)}, speed_open, position_open")
        return getattr(self, kind)

    def metrics(self, **kw) -> dict[str, float]:
        """See :func:`frf_metrics`."""
        return frf_metrics(self, **kw)

    def plot(self, axes=None, **kwargs):
        """Three-column Bode plot (plant, closed speed loop, closed position loop); returns the (2, 3) axes."""
        if axes is None:
            import matplotlib.pyplot as plt
            _, axes = plt.subplots(2, 3, sharex="col", figsize=(13, 6))
        axes = np.asarray(axes).reshape(2, 3)
        for c, frf in enumerate(self):
            frf.plot(axes[:, c], **kwargs)
            axes[0, c].set_title(f"{self.axis}: {_TITLES[frf.kind]}")
        return axes


@dataclass(frozen=True)
class MeasurementSettings:
    """Settings of the simulated NC measurement.

    Parameters
    ----------
    signal : {"prbs", "noise"}
        PRBS (periodic; boxcar segments of one period, first period dropped) or seeded
        band-limited noise (Hann segments, 50 % overlap).
    n_bits : int
        PRBS register length of the speed-cycle measurements (plant, speed loop); the period is
        ``2**n_bits - 1`` speed cycles.
    n_bits_position : int
        Same for the position loop (per position cycle).
    periods : int
        PRBS periods averaged after the dropped ones (noise: segments of one PRBS period's length).
    settle_periods : int
        Periods dropped at the start (the transient of the excitation; the speed-controlled A axis
        has slow closed-loop poles from the main-sub equalisation).
    torque_amplitude, speed_amplitude, position_amplitude : mapping axis -> float
        Excitation amplitudes: N m, rad/s (motor), m or rad (load).
    seed : int
        Of the noise.
    backlash : bool
        Gear dead band in the simulated machine (the tension keeps the meshes in contact).
    step : float or None
        Solver step, s (None: the current cycle).
    engine : str
        The engine of the simulated machine (:data:`feeddrive.simulation.engines.ENGINES`):
        ``"exudyn"`` the nonlinear machine (backlash, the reference), ``"lti"`` its linearisation
        at the pose (the measurement then meets the linearised FRF up to the estimate's own error).
    """
    signal: str = "prbs"
    n_bits: int = 11
    n_bits_position: int = 9
    periods: int = 2
    settle_periods: int = 3
    torque_amplitude: Mapping[str, float] = field(default_factory=lambda: {"Y": 5.0, "A": 3.0})
    speed_amplitude: Mapping[str, float] = field(default_factory=lambda: {"Y": 1.0, "A": 0.3})
    position_amplitude: Mapping[str, float] = field(default_factory=lambda: {"Y": 5e-6, "A": 2e-5})
    seed: int = 0
    backlash: bool = True
    step: float | None = None
    engine: str = "exudyn"

    def __post_init__(self):
        from ..simulation.engines import check_engine

        check_engine(self.engine)
        if self.signal not in ("prbs", "noise"):
            raise ValueError(f"signal: expected 'prbs' or 'noise', got {self.signal!r}")
        for k in ("n_bits", "n_bits_position"):
            v = getattr(self, k)
            if isinstance(v, bool) or int(v) != v or not 4 <= v <= 20:
                raise ValueError(f"{k}: expected a whole number 4..20, got {v!r}")
        for k in ("periods", "settle_periods"):
            v = getattr(self, k)
            if isinstance(v, bool) or int(v) != v or v < 1:
                raise ValueError(f"{k}: expected a whole number >= 1, got {v!r}")

    def duration(self, machine, kind: str) -> float:
        """Simulated time of one measurement, s."""
        s = machine.sampling
        T = s.position_cycle if kind == "position_closed" else s.speed_cycle
        n = self.n_bits_position if kind == "position_closed" else self.n_bits
        return (2 ** n - 1) * T * (self.periods + self.settle_periods)


# ------------------------------------------------------------------------------ structure ---
def _guide(machine, axis: str) -> str:
    g = machine.gantry.get(axis)
    if g is not None:
        return g.guide
    names = machine.axis_drives(axis)
    subs = {p.sub for p in machine.main_sub.values()}
    for n in names:
        if n not in subs:
            return n
    raise ValueError(f"machine {machine.name!r} has no position-controlled drive on axis {axis!r}")


def excitation_plan(machine, axis: str, excite: str = "all") -> dict[str, tuple]:
    """Which drives get the excitation of each FRF (see the module docstring) and the measured one.

    Returns ``{"plant": drives, "speed_closed": drives, "position_closed": drives, "measured": (guide,)}``.
    """
    if axis not in ("Y", "A"):
        raise ValueError(f"axis: expected 'Y' or 'A', got {axis!r}")
    if excite not in ("all", "guide"):
        raise ValueError(f"excite: expected 'all' or 'guide', got {excite!r}")
    names = machine.axis_drives(axis)
    if not names:
        raise ValueError(f"machine {machine.name!r} has no drives on axis {axis!r}")
    guide = _guide(machine, axis)
    subs = {p.sub: p.main for p in machine.main_sub.values()}
    pos = tuple(n for n in names if n not in subs)
    if excite == "all":
        torque = speed = tuple(names)
    else:
        torque = (guide,)
        speed = (guide,) + tuple(s for s, m in subs.items() if m == guide)
    return {"plant": torque, "speed_closed": speed, "position_closed": pos, "measured": (guide,)}


def _drive_pars(machine):
    from ..control.drive import DrivePars
    from ..control.mainsub import MainSubPars

    drives = [DrivePars.from_machine(machine, n) for n in machine.drives]
    ms = [MainSubPars.from_machine(machine, p) for p in machine.main_sub]
    return drives, ms


def linear_model(machine, pose: Pose, model: str = "rigid", **build_kw):
    """``(model, lin)``: the machine built at ``pose`` (static equilibrium) and its linearisation.

    The meshes are built linear (``backlash=False`` unless given): the linearisation assumes tooth
    contact anyway, and with the dead band's symbolic user function and one mesh per side the
    linearised mesh damping was found missing.
    """
    variant = model  # the model kind ("rigid" | "flexible")
    from ..mbs_models.assembly import build_machine
    from ..mbs_models.linearize import linearize

    build_kw = {"backlash": False} | dict(build_kw)
    model = build_machine(machine, pose, model=variant, **build_kw)
    return model, linearize(model)


def _plant_matrices(model, lin, f: np.ndarray, drives) -> tuple[np.ndarray, np.ndarray]:
    """ZOH-sampled ``G`` (torques -> motor speeds) and ``G_x`` (torques -> fed-back positions)."""
    from ..control.freqresp import zoh_response
    from ..mbs_models.sensors import load_position_sensor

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


def _speed_open_loop(P: np.ndarray, f: np.ndarray, pars) -> np.ndarray:
    """``L_n = P (C_n D_n H_n T_i M_n + k_T Y_e)`` of one drive."""
    from ..control.freqresp import drive_responses

    r = drive_responses(pars, f)
    return P * (r.C_n * r.D_n * r.H_n * r.T_i * r.M_n + r.k_T * r.Y_e)


def _position_open_loop(T: np.ndarray, f: np.ndarray, pars) -> np.ndarray:
    """``L_p = M_p T_p / (1 - M_p T_p)`` from the closed position loop of one drive."""
    from ..control.freqresp import delay_response

    Mp = delay_response(pars.position.measurement_delay, pars.position.cycle, f)
    with np.errstate(divide="ignore", invalid="ignore"):
        return Mp * T / (1.0 - Mp * T)


def _frf(f, H, kind, method, coherence=None, label="") -> FRF:
    return FRF(np.asarray(f, float), np.asarray(H, complex), kind, method,
               _UNITS.get(kind, ""), None if coherence is None else np.asarray(coherence, float), label)


def axis_frfs(machine, pose: Pose = DEFAULT_POSE, axis: str = "Y", freqs=None, model: str = "rigid", *,
              excite: str = "all", model_and_lin=None, build_kw: Mapping | None = None) -> AxisFRFs:
    """Linearised FRFs of one axis (plant, closed speed loop, closed position loop, open loops).

    Parameters
    ----------
    machine : feeddrive.Machine
    pose : Pose
        Y (m), A (rad) of the linearisation.
    axis : {"Y", "A"}
    freqs : array_like, optional
        Frequencies, Hz (default ``logspace(0, 3, 400)``).
    model : {"rigid", "flexible"}
    excite : {"all", "guide"}
        See the module docstring.
    model_and_lin : (MachineModel, LinearModel), optional
        Reuse a built and linearised model (e.g. for both axes).
    build_kw : mapping, optional
        Passed to :func:`~feeddrive.mbs_models.assembly.build_machine`.

    Returns
    -------
    AxisFRFs
        ``plant`` in rad/s per N m (motor side), the closed loops dimensionless.
    """
    variant = model  # the model kind ("rigid" | "flexible")
    from ..control.freqresp import close_position_loops, close_speed_loops, drive_responses

    t0 = time.perf_counter()
    f = np.logspace(0, 3, 400) if freqs is None else np.asarray(freqs, float)
    if f.ndim != 1 or f.size < 2 or np.any(f <= 0) or np.any(np.diff(f) <= 0):
        raise ValueError("freqs: expected at least 2 strictly increasing frequencies > 0 Hz")
    plan = excitation_plan(machine, axis, excite)
    model, lin = model_and_lin if model_and_lin is not None else linear_model(machine, pose, variant, **(build_kw or {}))
    drives, ms = _drive_pars(machine)
    names = [d.name for d in drives]
    G, Gx = _plant_matrices(model, lin, f, drives)
    m = names.index(plan["measured"][0])
    # speed loops closed everywhere (position controllers off): speed setpoints -> speeds
    Tn = close_speed_loops(G, f, drives, ms)
    rs = {d.name: drive_responses(d, f) for d in drives}
    # torque-setpoint excitation r at drive j == speed-setpoint excitation r / (F_n C_n)
    u_t = np.zeros((f.size, len(names)), complex)
    for n in plan["plant"]:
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
    d = drives[m]
    meth = "linearised"
    return AxisFRFs(axis=axis, pose=pose, variant=model.variant, method=meth,
                    plant=_frf(f, P, "plant", meth), speed_closed=_frf(f, T_speed, "speed_closed", meth),
                    position_closed=_frf(f, T_pos, "position_closed", meth),
                    speed_open=_frf(f, _speed_open_loop(P, f, d), "speed_open", meth),
                    position_open=_frf(f, _position_open_loop(T_pos, f, d), "position_open", meth),
                    measured_drive=plan["measured"][0],
                    excited={k: plan[k] for k in KINDS}, wall_seconds=time.perf_counter() - t0)


# ------------------------------------------------------------------- simulated measurement ---
def _signal(settings: MeasurementSettings, n_bits: int, amplitude: float, dt: float, seed_offset: int):
    from .signals import band_limited_noise, prbs

    L = 2 ** n_bits - 1
    if settings.signal == "prbs":
        return prbs(n_bits, amplitude, dt, periods=settings.periods + settings.settle_periods).u, L
    n = L * (settings.periods + settings.settle_periods)
    u = band_limited_noise(n, dt, rms=amplitude, seed=settings.seed + seed_offset).u
    return u, L


def _welch(settings: MeasurementSettings, L: int) -> dict:
    if settings.signal == "prbs":
        return {"nperseg": L, "window": "boxcar", "overlap": 0.0}
    return {"nperseg": L, "window": "hann", "overlap": 0.5}


def _simulate_measurement(machine, pose, variant, kind, plan, settings, amplitude, model_kw):
    """One simulated measurement: returns ``(log, excitation array, L, dt_signal)``."""
    from ..control.bank import ControllerBank, DriveExcitation
    from ..mbs_models.assembly import build_machine
    from ..simulation.engines import run_engine

    s = machine.sampling
    pos_kind = kind == "position_closed"
    dt = s.position_cycle if pos_kind else s.speed_cycle
    n_bits = settings.n_bits_position if pos_kind else settings.n_bits
    seed_offset = KINDS.index(kind)
    r, L = _signal(settings, n_bits, amplitude, dt, seed_offset)
    t_end = r.size * dt
    key = {"plant": "torque", "speed_closed": "speed", "position_closed": "position"}[kind]
    exc = {}
    for n in machine.drives:
        kw = {"position_loop": pos_kind}       # plant and speed loop: every drive speed-controlled
        if n in plan[kind]:
            kw[key] = r
        exc[n] = DriveExcitation(**kw)
    model = build_machine(machine, pose, model=variant, backlash=settings.backlash, **model_kw)
    from ..control.setpoints import AxisSetpoints

    hold = [AxisSetpoints(ax, position=x, feedforward="none")            # hold the pose
            for ax, x in (("Y", pose.y), ("A", pose.a)) if machine.axis_drives(ax)]
    bank = ControllerBank.from_machine(machine, hold, t_end=t_end + 2 * s.position_cycle, sync_check=False,
                                       initial_torque=dict(zip(model.drives, model.holding_torques)),
                                       excitation=exc)
    run_engine(settings.engine, model, bank, t_end, step=settings.step)
    return bank.log, r, L, dt


def simulated_axis_frfs(machine, pose: Pose = DEFAULT_POSE, axis: str = "Y", model: str = "rigid", *,
                        excite: str = "all", settings: MeasurementSettings | None = None,
                        kinds: Sequence[str] = KINDS, build_kw: Mapping | None = None) -> AxisFRFs:
    """FRFs of one axis from simulated NC measurements (see the module docstring).

    Returns
    -------
    AxisFRFs
        ``method="simulated"``; every FRF on the estimate's frequency lines (``f > 0``, below the
        Nyquist frequency of its cycle), with its coherence; an FRF not in ``kinds`` is empty.
        The open loops use the simulated plant / closed position loop with the controller model.
    """
    variant = model  # the model kind ("rigid" | "flexible")
    from .signals import closed_loop_plant_estimate, frf_estimate

    t0 = time.perf_counter()
    settings = MeasurementSettings() if settings is None else settings
    for k in kinds:
        if k not in KINDS:
            raise ValueError(f"kinds: unknown FRF {k!r}; expected {', '.join(KINDS)}")
    plan = excitation_plan(machine, axis, excite)
    guide = plan["measured"][0]
    drives, _ = _drive_pars(machine)
    d = next(x for x in drives if x.name == guide)
    s = machine.sampling
    n_sp = int(round(s.speed_cycle / s.current_cycle))
    n_pos = int(round(s.position_cycle / s.current_cycle))
    out = {}
    meth = "simulated"
    empty = lambda kind: _frf(np.zeros(0), np.zeros(0, complex), kind, meth, np.zeros(0))  # noqa: E731
    for kind in KINDS:
        if kind not in kinds:
            out[kind] = empty(kind)
            continue
        amp = {"plant": settings.torque_amplitude, "speed_closed": settings.speed_amplitude,
               "position_closed": settings.position_amplitude}[kind][axis]
        log, r, L, dt = _simulate_measurement(machine, pose, variant, kind, plan, settings, amp, dict(build_kw or {}))
        rec = log.drive(guide)
        if kind == "plant":
            # current-cycle records: the excitation as held over each speed cycle, actual torque, speed
            n = r.size * n_sp
            rr = np.repeat(r, n_sp)[:n]
            u, y = rec.torque[:n], rec.speed_actual[:n]
            skip = L * n_sp * settings.settle_periods
            est = closed_loop_plant_estimate(rr[skip:], u[skip:], y[skip:], s.current_cycle,
                                             **(_welch(settings, L * n_sp)))
        elif kind == "speed_closed":
            y = rec.speed_actual[::n_sp][:r.size]
            sk = L * settings.settle_periods
            est = frf_estimate(r[sk:], y[sk:], dt, **_welch(settings, L))
        else:
            y = rec.position_actual[::n_pos][:r.size]
            sk = L * settings.settle_periods
            est = frf_estimate(r[sk:], y[sk:], dt, **_welch(settings, L))
        keep = (est.f > 0) & (est.f < 0.5 / dt)
        out[kind] = _frf(est.f[keep], est.H[keep], kind, meth, est.coherence[keep])
    P, Tp = out["plant"], out["position_closed"]
    return AxisFRFs(axis=axis, pose=pose, variant=variant, method=meth, plant=P,
                    speed_closed=out["speed_closed"], position_closed=Tp,
                    speed_open=_frf(P.f, _speed_open_loop(P.H, P.f, d), "speed_open", meth, P.coherence),
                    position_open=_frf(Tp.f, _position_open_loop(Tp.H, Tp.f, d), "position_open", meth,
                                       Tp.coherence),
                    measured_drive=guide, excited={k: plan[k] for k in KINDS},
                    wall_seconds=time.perf_counter() - t0)


def frf(machine, pose: Pose = DEFAULT_POSE, axis: str = "Y", model: str = "rigid", *,
        method: str = "linearised", freqs=None, excite: str = "all",
        settings: MeasurementSettings | None = None) -> AxisFRFs:
    """FRFs of one axis at a pose (paper Fig. 3): plant, closed speed loop, closed position loop.

    Parameters
    ----------
    machine : feeddrive.Machine, str or path-like
        The machine, a machine file or a shipped name (``"reference"``).
    pose : Pose
    axis : {"Y", "A"}
    model : {"rigid", "flexible"}
    method : {"linearised", "simulated"}
        The controllers' discrete frequency responses closed around the linearised MIMO plant,
        or a simulated NC measurement (PRBS excitation, H1 estimate, coherence) on the engine of
        ``settings.engine``.
    freqs : array_like, optional
        Frequencies of the linearised FRFs, Hz.
    excite : {"all", "guide"}
        Excite every drive of the axis or the guide drive only.
    settings : MeasurementSettings, optional
        Of the simulated measurement.

    Returns
    -------
    AxisFRFs
        With ``.plot()``; the plant in rad/s per N m (motor side), the closed loops dimensionless.
    """
    from ..machine import Machine, load_machine

    machine = machine if isinstance(machine, Machine) else load_machine(machine)
    if method == "linearised":
        if settings is not None:
            raise ValueError("settings: only for method='simulated'")
        return axis_frfs(machine, pose, axis, freqs, model, excite=excite)
    if method == "simulated":
        if freqs is not None:
            raise ValueError("freqs: only for method='linearised' (a measurement has its own frequency lines)")
        return simulated_axis_frfs(machine, pose, axis, model, excite=excite, settings=settings)
    raise ValueError(f"method: expected 'linearised' or 'simulated', got {method!r}")


# ------------------------------------------------------------------------------ metrics ---
def _first_crossover_margin(f: np.ndarray, L: np.ndarray) -> tuple[float, float]:
    """Phase margin (deg, ``180 + angle L`` wrapped to (-180, 180]) at the first gain crossover
    (the lowest frequency where |L| falls through 1) and that frequency (Hz); (inf, nan) if none."""
    mag = 20.0 * np.log10(np.abs(L))
    ph = np.degrees(np.unwrap(np.angle(L)))
    lf = np.log10(f)
    down = np.nonzero((mag[:-1] >= 0.0) & (mag[1:] < 0.0))[0]
    if down.size == 0:
        why = "no gain crossover (|L| never falls through 1)"
        return Undefined(why, math.inf), Undefined(why)
    k = int(down[0])
    t = mag[k] / (mag[k] - mag[k + 1])
    x = lf[k] + t * (lf[k + 1] - lf[k])
    p = ph[k] + t * (ph[k + 1] - ph[k])
    return float(180.0 - np.mod(180.0 - (180.0 + p), 360.0)), float(10 ** x)


def frf_metrics(r: AxisFRFs, *, coherence_min: float = 0.9, n_resonances: int = 3,
                plant_range: tuple[float, float] = (5.0, 1000.0)) -> dict[str, float]:
    """Scalar metrics of one axis' FRFs (keys prefixed ``<axis>_``; a metric without a value is a
    :class:`~feeddrive.undefined.Undefined` with the reason).

    ``bw_speed_hz``, ``bw_position_hz`` (-3 dB), ``peak_speed_hz``/``_db`` and
    ``peak_position_hz``/``_db`` (resonance peak relative to the low-frequency gain, dB),
    ``gm_speed_db`` (smallest gain margin over all phase crossovers), ``pm_speed_deg`` and
    ``fc_speed_hz`` (phase margin at the first gain crossover and its frequency),
    ``pm_min_speed_deg`` (smallest wrapped phase margin over all gain crossovers, e.g. those
    around a resonance), the same for ``position``, and the first ``n_resonances`` plant resonances
    ``plant_res<i>_hz``/``_db`` in ``plant_range``. Simulated estimates use only points with
    coherence above ``coherence_min`` and report ``coherent_fraction_<kind>``, the fraction of
    their lines that pass (a limit cycle or an unsettled transient shows as a low fraction).
    """
    from ..analysis.metrics import bandwidth, plant_resonances, resonance_peak, stability_margins

    a = r.axis
    out: dict[str, float] = {}
    def nan(why):
        return Undefined(why)

    def sel(frf: FRF):
        m = frf.valid(coherence_min if r.method != "linearised" else None)
        return frf.f[m], frf.H[m]

    for tag, frf in (("speed", r.speed_closed), ("position", r.position_closed)):
        f, H = sel(frf)
        if f.size >= 2:
            out[f"{a}_bw_{tag}_hz"] = bandwidth(f, H)
            pk = resonance_peak(f, H)
            out[f"{a}_peak_{tag}_hz"], out[f"{a}_peak_{tag}_db"] = pk.f_hz, pk.relative_db
        else:
            out[f"{a}_bw_{tag}_hz"] = out[f"{a}_peak_{tag}_hz"] = out[f"{a}_peak_{tag}_db"] = nan(
                f"fewer than 2 usable frequency lines in the {tag} closed loop")
    for tag, frf in (("speed", r.speed_open), ("position", r.position_open)):
        f, H = sel(frf)
        if f.size >= 2:
            mg = stability_margins(f, H)
            pm, fc = _first_crossover_margin(f, H)
            out[f"{a}_gm_{tag}_db"], out[f"{a}_pm_{tag}_deg"], out[f"{a}_fc_{tag}_hz"] = mg.gain_margin_db, pm, fc
            out[f"{a}_pm_min_{tag}_deg"] = mg.phase_margin_deg
        else:
            why = nan(f"fewer than 2 usable frequency lines in the {tag} open loop")
            out[f"{a}_gm_{tag}_db"] = out[f"{a}_pm_{tag}_deg"] = out[f"{a}_fc_{tag}_hz"] = why
            out[f"{a}_pm_min_{tag}_deg"] = why
    if r.method != "linearised":
        for kind in KINDS:
            frf = r[kind]
            out[f"{a}_coherent_fraction_{kind}"] = (float(np.mean(frf.valid(coherence_min)))
                                                    if frf.f.size else nan(f"no {kind} frequency lines"))
    f, H = sel(r.plant)
    res = plant_resonances(f, H, f_range=plant_range) if f.size >= 3 else []
    res = sorted(res, key=lambda x: -x.prominence_db)[:n_resonances]
    res = sorted(res, key=lambda x: x.f_hz)
    for i in range(n_resonances):
        why = f"fewer than {i + 1} plant resonances in {plant_range[0]:g}..{plant_range[1]:g} Hz"
        out[f"{a}_plant_res{i + 1}_hz"] = res[i].f_hz if i < len(res) else nan(why)
        out[f"{a}_plant_res{i + 1}_db"] = res[i].magnitude_db if i < len(res) else nan(why)
    return {k: v if isinstance(v, Undefined) else float(v) for k, v in out.items()}


# ------------------------------------------------------------------------------ the study ---
@dataclass(frozen=True, eq=False)
class FRFStudyResult:
    """Result of :func:`run_frf_study`.

    ``results[axis][method]`` -> :class:`AxisFRFs`; ``metrics[axis][method]`` -> dict;
    ``deviations`` ``"<axis>:<kind>"`` -> :class:`~feeddrive.studies.measurements.FRFDeviation`
    (simulated - measured, for each method: key ``"<axis>:<kind>:<method>"``); ``files`` name ->
    path; ``measured`` ``"<axis>:<kind>"`` -> MeasuredFRF.
    """
    pose: Pose
    variant: str
    results: Mapping[str, Mapping[str, AxisFRFs]]
    metrics: Mapping[str, Mapping[str, Mapping[str, float]]]
    deviations: Mapping[str, Any] = field(default_factory=dict)
    measured: Mapping[str, Any] = field(default_factory=dict)
    files: Mapping[str, Path] = field(default_factory=dict)
    wall_seconds: float = 0.0
    f_range: tuple = (1.0, 1000.0)
    position_cycle: float = 1e-3

    def __iter__(self):
        return iter((self.results, self.metrics))

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary: pose, variant, metrics per axis and method, deviations."""
        return {"pose": {"Y_m": self.pose.y, "A_deg": self.pose.a_deg}, "model": self.variant,
                "metrics": {a: {m: dict(v) for m, v in d.items()} for a, d in self.metrics.items()},
                "excited": {a: {k: list(v) for k, v in next(iter(d.values())).excited.items()}
                            for a, d in self.results.items()},
                "measured_drive": {a: next(iter(d.values())).measured_drive for a, d in self.results.items()},
                "deviations": {k: v.as_dict() for k, v in self.deviations.items()},
                "wall_seconds": self.wall_seconds}

    def plot(self, axis: str, path: str | os.PathLike | None = None, *, coherence_min: float = 0.9):
        """The Fig. 3 style figure of one axis (three columns, all methods and measurements)."""
        from ..atomicio import new_figure

        from .measurements import overlay_frf

        fig = new_figure(path is not None, figsize=(14, 6.5))
        axes = fig.subplots(2, 3, sharex="col")
        styles = {"linearised": {"color": "C0"}, "simulated": {"color": "C1", "marker": ".", "markersize": 3,
                                                                "linestyle": "none"}}
        for meth, r in self.results[axis].items():
            for c, frf in enumerate(r):
                if len(frf) == 0:
                    continue
                m = frf.valid(coherence_min if meth == "simulated" else None)
                m &= (frf.f >= self.f_range[0]) & (frf.f <= self.f_range[1])
                if frf.kind == "position_closed":        # up to the position loop's Nyquist frequency
                    m &= frf.f < 0.5 / self.position_cycle
                frf2 = replace(frf, f=frf.f[m], H=frf.H[m])
                frf2.plot(axes[:, c], label=f"{meth}" + (f" (coh > {coherence_min:g})" if meth == "simulated" else ""),
                          **styles.get(meth, {}))
        for c, kind in enumerate(KINDS):
            meas = self.measured.get(f"{axis}:{kind}")
            if meas is not None:
                overlay_frf(axes[:, c], meas, label="measured")
            axes[0, c].set_title(f"{axis}: {_TITLES[kind]}")
            axes[0, c].grid(True, which="both", alpha=0.3)
            axes[1, c].grid(True, which="both", alpha=0.3)
            axes[0, c].legend(fontsize=7)
        fig.suptitle(f"{axis} axis at {self.pose.label()}, {self.variant} variant")
        fig.tight_layout()
        if path is not None:
            from ..atomicio import atomic_save_figure
            atomic_save_figure(fig, path)
        return fig


def _fmt(v: float, d: int = 1) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v:.{d}f}"


def _report(res: FRFStudyResult) -> str:
    lines = [f"# FRF study: {res.pose.label()}, {res.variant} variant", ""]
    lines += ["Paper Fig. 3: (a) speed-controlled plant (motor speed over motor torque), (b) closed speed loop, "
              "(c) closed position loop; linearised model with the discrete controllers, and simulated NC "
              "measurements (H1 / indirect estimate, coherence).", ""]
    s = res.summary()
    for a in res.results:
        lines += [f"## {a} axis", "", f"measured drive: {s['measured_drive'][a]}; excited: "
                  + "; ".join(f"{k}: {', '.join(v)}" for k, v in s["excited"][a].items()), ""]
        lines += ["| metric | " + " | ".join(res.metrics[a]) + " |", "|---|" + "---|" * len(res.metrics[a])]
        keys = list(dict.fromkeys(k for v in res.metrics[a].values() for k in v))
        for k in keys:
            lines.append(f"| {k[len(a) + 1:]} | " + " | ".join(_fmt(res.metrics[a][m].get(k), 2)
                                                             for m in res.metrics[a]) + " |")
        fig = res.files.get(f"figure_{a}")
        if fig is not None:
            lines += ["", f"![{a}]({fig.name})", ""]
    if res.deviations:
        lines += ["## Deviation from the measurement (simulated - measured)", "",
                  "| FRF | method | n | mag max dB | mag rms dB | phase max deg | phase rms deg |",
                  "|---|---|---|---|---|---|---|"]
        for k, d in res.deviations.items():
            name, meth = k.rsplit(":", 1)
            lines.append(f"| {name} | {meth} | {d.n_points} | {d.magnitude_db_max:.2f} | {d.magnitude_db_rms:.2f} | "
                         f"{d.phase_deg_max:.1f} | {d.phase_deg_rms:.1f} |")
    lines += ["", f"wall time {res.wall_seconds:.1f} s", ""]
    return "\n".join(lines)


def _csv(r: AxisFRFs) -> str:
    rows = ["kind,frequency_hz,magnitude_db,phase_deg,coherence"]
    for frf in list(r) + [r.speed_open, r.position_open]:
        mag, ph = frf.magnitude_db(), frf.phase_deg()
        coh = frf.coherence if frf.coherence is not None else np.full(frf.f.size, np.nan)
        for i in range(frf.f.size):
            rows.append(f"{frf.kind},{frf.f[i]:.9g},{mag[i]:.9g},{ph[i]:.9g},{coh[i]:.6g}")
    return "\n".join(rows) + "\n"


def run_frf_study(machine, out_dir: str | os.PathLike | None, *, pose: Pose = DEFAULT_POSE,
                  model: str = "rigid", axes: Sequence[str] = ("Y", "A"), f_min: float = 1.0,
                  f_max: float = 1000.0, n_freqs: int = 400, methods: Sequence[str] = METHODS,
                  measured: Mapping[str, str | os.PathLike] | None = None, excite: str = "all",
                  measurement: MeasurementSettings | None = None, sim_variant: str | None = None,
                  coherence_min: float = 0.9, figures: bool = True) -> FRFStudyResult:
    """The FRF study of paper Fig. 3 for the axes at ``pose``.

    Parameters
    ----------
    machine : feeddrive.Machine
    out_dir : path or None
        Writes ``report.md``, ``summary.json``, ``frf_<axis>_<method>.csv`` and ``frf_<axis>.png``
        (atomic writes); None: nothing written.
    pose : Pose
        Default Y = 0, A = 90 deg.
    model : {"rigid", "flexible"}
        Of the linearised model (and of the simulation unless ``sim_variant``).
    axes : sequence of {"Y", "A"}
    f_min, f_max, n_freqs : float, float, int
        Log-spaced grid of the linearised FRFs, Hz.
    methods : subset of ("linearised", "simulated")
    measured : mapping ``"<axis>:<kind>"`` -> CSV path, optional
        Measured FRFs (:func:`~feeddrive.studies.measurements.read_frf_csv`), kind one of
        :data:`KINDS`; overlaid and compared (``frf_deviation``, within the simulated range).
    excite : {"all", "guide"}
    measurement : MeasurementSettings, optional
        Of the simulated measurement.
    sim_variant : str, optional
        Variant of the time simulation (default ``variant``; the flexible one runs 40-77 s per
        simulated second).
    coherence_min : float
        Simulated points used for metrics and plots.
    """
    variant = model  # the model kind ("rigid" | "flexible")
    from .measurements import frf_deviation, read_frf_csv

    t0 = time.perf_counter()
    for m in methods:
        if m not in METHODS:
            raise ValueError(f"methods: unknown method {m!r}; expected {', '.join(METHODS)}")
    if not methods:
        raise ValueError("methods: expected at least one of " + ", ".join(METHODS))
    for a in axes:
        if a not in ("Y", "A"):
            raise ValueError(f"axes: expected 'Y' or 'A', got {a!r}")
    if not (0 < f_min < f_max):
        raise ValueError(f"f_min, f_max: expected 0 < f_min < f_max, got {f_min!r}, {f_max!r}")
    meas = {}
    for key, path in (measured or {}).items():
        a, _, kind = key.partition(":")
        if a not in axes or kind not in KINDS:
            raise ValueError(f"measured: key {key!r}: expected '<axis>:<kind>' with axis in {tuple(axes)} and kind "
                             f"one of {', '.join(KINDS)}")
        meas[key] = read_frf_csv(path)
    f = np.logspace(math.log10(f_min), math.log10(f_max), int(n_freqs))
    results: dict[str, dict[str, AxisFRFs]] = {}
    metrics: dict[str, dict[str, dict]] = {}
    ml = linear_model(machine, pose, variant) if "linearised" in methods else None
    for a in axes:
        results[a] = {}
        if "linearised" in methods:
            results[a]["linearised"] = axis_frfs(machine, pose, a, f, variant, excite=excite, model_and_lin=ml)
        if "simulated" in methods:
            results[a]["simulated"] = simulated_axis_frfs(machine, pose, a, sim_variant or variant, excite=excite,
                                                          settings=measurement)
        metrics[a] = {m: frf_metrics(r, coherence_min=coherence_min) for m, r in results[a].items()}
    devs = {}
    for key, mf in meas.items():
        a, _, kind = key.partition(":")
        for meth, r in results[a].items():
            frf = r[kind]
            ok = frf.valid(coherence_min if meth == "simulated" else None)
            if ok.sum() < 2:
                continue
            fs, Hs = frf.f[ok], frf.H[ok]
            lo, hi = max(fs[0], mf.f[mf.f > 0][0]), min(fs[-1], mf.f[-1])
            if lo >= hi:
                continue
            try:
                devs[f"{key}:{meth}"] = frf_deviation(mf, fs, Hs, f_range=(lo, hi))
            except ValueError:
                continue
    res = FRFStudyResult(pose, variant, results, metrics, devs, meas, {}, time.perf_counter() - t0,
                         (float(f_min), float(f_max)), machine.sampling.position_cycle)
    if out_dir is None:
        return res
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, Path] = {}
    for a in axes:
        for meth, r in results[a].items():
            p = out / f"frf_{a}_{meth}.csv"
            atomic_write_text(p, _csv(r))
            files[f"csv_{a}_{meth}"] = p
        if figures:
            p = out / f"frf_{a}.png"
            res.plot(a, p, coherence_min=coherence_min)
            files[f"figure_{a}"] = p
    res = replace(res, files=files, wall_seconds=time.perf_counter() - t0)
    p = out / "summary.json"
    atomic_write_json(p, res.summary(), indent=2)
    files["summary"] = p
    p = out / "report.md"
    atomic_write_text(p, _report(res))
    files["report"] = p
    return replace(res, files=files)


#: Settings of :func:`frf_case` and their defaults.
FRF_CASE_SETTINGS: Mapping[str, Any] = {"y": 0.0, "a_deg": 90.0, "model": "rigid", "axes": ("Y", "A"),
                                        "excite": "all", "f_min": 1.0, "f_max": 1000.0, "n_freqs": 400}


def frf_case(machine, settings: Mapping[str, Any]) -> dict[str, float]:
    """Study function (registry name ``"frf"``): linearised FRF metrics at a pose.

    Settings (:data:`FRF_CASE_SETTINGS`, all optional; another key is an error): ``y`` (m,
    default 0), ``a_deg`` (default 90), ``model`` (``"rigid"``), ``axes`` (``["Y", "A"]``),
    ``excite`` (``"all"``), ``f_min``/``f_max`` (Hz, 1/1000), ``n_freqs`` (400). Returns
    :func:`frf_metrics` of every axis (``Y_bw_speed_hz``, ``Y_pm_speed_deg``, ...).
    """
    from .settings import study_settings

    s = study_settings("frf", settings, FRF_CASE_SETTINGS)
    pose = Pose(y=float(s["y"]), a_deg=float(s["a_deg"]))
    model = str(s["model"])
    f = np.logspace(math.log10(float(s["f_min"])), math.log10(float(s["f_max"])), int(s["n_freqs"]))
    ml = linear_model(machine, pose, model)
    out: dict[str, float] = {}
    for a in s["axes"]:
        out.update(frf_metrics(axis_frfs(machine, pose, a, f, model, excite=str(s["excite"]), model_and_lin=ml)))
    return out
