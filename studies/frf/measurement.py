"""The simulated FRF measurement of an axis (paper Fig. 3), as an NC's measuring function does it.

A time simulation of the machine with the controller bank on the engine of
``MeasurementSettings.engine`` (:func:`feeddrive.simulation.engines.run_engine`: ``exudyn``
the nonlinear machine, ``lti`` its linearisation at the pose, ``fast`` the flexible machine's
fast engine) in which the bank's measuring-function
excitation (:class:`feeddrive.control.bank.DriveExcitation`) injects a seeded PRBS (default)
or band-limited noise, and the FRF is estimated from the logged signals as the NC does it
(:mod:`feeddrive.analysis.estimation`: H1 estimate and coherence; indirect estimate for the
plant).

What is excited and measured: :mod:`.excitation`.
"""
from __future__ import annotations

import functools
import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from ...config.pose import Pose
from .excitation import excitation_plan
from .linearised import drive_parameters, frf_of, linearised_asymptotes, position_open_loop, speed_open_loop
from .result import DEFAULT_POSE, KINDS, AxisFRFs

__all__ = ["MeasurementSettings", "BeyondPreslidingWarning", "simulated_axis_frfs", "measurement_start_pose", "measurement_friction",
           "offset_profile"]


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
        Solver step, s (None: the current cycle); only for the engines that take one
        (:func:`feeddrive.simulation.engines.engine_options`: ``exudyn``, ``lti``).
    offset_speed : mapping axis -> float
        The measuring function's offset: a constant speed of the measured axis during the
        measurement, load side (m/s, rad/s; 0 at rest, the default), so that the axis's guides or
        bearings slide through the whole measurement and their Coulomb friction is a constant
        force instead of the stick and slip of a measurement at rest. The speed controllers of
        every drive of the axis get it as a speed setpoint (plant, closed speed loop), brought in
        over the first half of the first settling period (:meth:`offset_ramp`,
        :func:`offset_profile`: a rest-to-rest polynomial of degree 7 from rest to the offset
        speed; a step of the speed setpoint rings the flexible machine's lightly damped modes,
        39 Hz on the reference machine's Y axis, into the averaged periods; the second half lets
        the speed loop settle on the sliding friction) and held from there; the position
        controllers get it as a ramp of the position setpoint from the start (closed position
        loop; removed from the recorded position before the estimate): the position controller
        brings the speed in with its own lag, which must settle within the settling periods (its
        following error ``offset_speed / K_v`` is large against the excitation).
        The pose of the measurement is the pose at the middle of its averaged periods, and the
        simulated measurement starts :meth:`start_offset` before it (both inside the travel).
        A measurement with an offset is modelled by the linearisation about sliding
        (``axis_frfs(..., friction="sliding")``), one at rest by the linearisation about rest (the
        pre-sliding stiffness and damping, :func:`measurement_friction`).
    engine : str
        The engine of the simulated machine (:data:`feeddrive.simulation.engines.ENGINES`):
        ``"exudyn"`` the nonlinear machine (backlash, the reference), ``"lti"`` its linearisation
        at the pose about the measurement's friction states (:func:`measurement_friction`; the
        measurement then meets the linearised FRF up to the estimate's own error),
        ``"fast"`` the fast engine of the flexible machine (:mod:`feeddrive.simulation.fast.engine`:
        sampled exactly at its own step, dead bands and friction included; the flexible model
        only).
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
    offset_speed: Mapping[str, float] = field(default_factory=lambda: {"Y": 0.0, "A": 0.0})

    def __post_init__(self):
        from ...simulation.engines import check_engine, engine_options

        check_engine(self.engine)
        for name in ("torque_amplitude", "speed_amplitude", "position_amplitude", "offset_speed"):
            for ax, v in dict(getattr(self, name)).items():
                if ax not in ("Y", "A") or isinstance(v, bool) or not isinstance(v, (int, float)) \
                        or not math.isfinite(v) or (name != "offset_speed" and v <= 0):
                    raise ValueError(f"{name}: expected {{'Y': number, 'A': number}} with "
                                     f"{'finite numbers' if name == 'offset_speed' else 'numbers > 0'}, "
                                     f"got {ax!r}: {v!r}")
        if self.step is not None and "step" not in engine_options(self.engine):
            raise ValueError(f"step: engine {self.engine!r} takes no solver step (options: "
                             f"{', '.join(engine_options(self.engine))}); got step={self.step!r}, expected None")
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

    def start_offset(self, machine, kind: str, axis: str) -> float:
        """How far the measured axis travels from the start of a measurement to the middle of its
        averaged periods (its pose), load units (m, rad): ``offset_speed`` times that time less
        half the offset's ramp (:meth:`offset_ramp`, :func:`offset_profile`)."""
        period = self.duration(machine, kind) / (self.periods + self.settle_periods)
        return float(self.offset_speed.get(axis, 0.0)) * (period * (self.settle_periods + 0.5 * self.periods)
                                                          - 0.5 * self.offset_ramp(machine, kind))

    def travel(self, machine, kind: str, axis: str) -> float:
        """How far the measured axis travels over the whole measurement, load units (m, rad):
        ``offset_speed`` times the duration less half the offset's ramp."""
        return float(self.offset_speed.get(axis, 0.0)) * (self.duration(machine, kind)
                                                          - 0.5 * self.offset_ramp(machine, kind))

    def offset_ramp(self, machine, kind: str) -> float:
        """The time over which the offset speed is brought in from rest, s: half of the first
        settling period for the measurements in the speed loop (plant, closed speed loop), 0 (a
        ramp of the position setpoint from the start) for the closed position loop."""
        if kind == "position_closed":
            return 0.0
        return 0.5 * self.duration(machine, kind) / (self.periods + self.settle_periods)

    def as_dict(self) -> dict[str, Any]:
        """The settings as plain data (for reports): the amplitudes and offset speeds per axis."""
        return {"signal": self.signal, "n_bits": self.n_bits, "n_bits_position": self.n_bits_position,
                "periods": self.periods, "settle_periods": self.settle_periods,
                "torque_amplitude_nm": dict(self.torque_amplitude),
                "speed_amplitude_rad_s": dict(self.speed_amplitude),
                "position_amplitude": dict(self.position_amplitude),
                "offset_speed": dict(self.offset_speed), "seed": self.seed, "backlash": self.backlash,
                "engine": self.engine}


# ------------------------------------------------------------------------------ structure ---


# ------------------------------------------------------------------- simulated measurement ---
def _signal(settings: MeasurementSettings, n_bits: int, amplitude: float, dt: float, seed_offset: int):
    from ...analysis.excitation import band_limited_noise, prbs

    L = 2 ** n_bits - 1
    if settings.signal == "prbs":
        return prbs(n_bits, amplitude, dt, periods=settings.periods + settings.settle_periods).u, L
    n = L * (settings.periods + settings.settle_periods)
    u = band_limited_noise(n, dt, rms=amplitude, seed=settings.seed + seed_offset).u
    return u, L


def offset_profile(v: float, t, t_ramp: float) -> tuple[np.ndarray, np.ndarray]:
    """The measuring function's offset at the times ``t`` (s, from the start of the measurement):
    ``(speed, travel)``, load units (m/s and m, rad/s and rad).

    The speed rises from rest to ``v`` over ``t_ramp`` seconds along the rest-to-rest polynomial
    of degree 7 (:func:`feeddrive.flatness.rest_to_rest`, ``r = 3``: acceleration, jerk and its
    derivative start and end at 0) and is ``v`` from there; the travel is its integral (exact:
    the polynomial's, ``v t_ramp / 2`` at the end of the ramp, ``v (t - t_ramp / 2)`` after it).
    A step of the speed setpoint would excite every mode of the machine; the ramp's spectrum
    falls with the seventh power of ``f t_ramp``. ``t_ramp = 0``: the speed ``v`` from the start.
    """
    from ...flatness import rest_to_rest, rest_to_rest_coefficients

    t = np.asarray(t, dtype=float)
    if t_ramp <= 0.0:
        return np.full(t.shape, float(v)), float(v) * t
    speed = rest_to_rest(3, t, 0.0, t_ramp, 0.0, float(v), n_derivs=0)[0]
    tau = np.clip(t / t_ramp, 0.0, 1.0)
    # the integral of sum_i gamma_i tau^i, i = 4..7, on the ramp; the constant speed beyond it
    inside = sum(float(g) * tau ** (i + 1) / (i + 1) for g, i in zip(rest_to_rest_coefficients(3), range(4, 8)))
    travel = float(v) * np.where(t < t_ramp, t_ramp * inside, t - 0.5 * t_ramp)
    return speed, travel


def _welch(settings: MeasurementSettings, L: int) -> dict:
    if settings.signal == "prbs":
        return {"nperseg": L, "window": "boxcar", "overlap": 0.0}
    return {"nperseg": L, "window": "hann", "overlap": 0.5}


def measurement_start_pose(machine, pose: Pose, axis: str, kind: str, settings: MeasurementSettings) -> Pose:
    """Where a simulated measurement with an offset speed starts: ``pose`` (the pose at the middle
    of the averaged periods) less :meth:`MeasurementSettings.start_offset` along ``axis``. Its start
    and its end are checked against the machine's travel (``y_axis.travel``, ``a_axis.range``:
    ``ValueError`` naming the key)."""
    d = settings.start_offset(machine, kind, axis)
    if d == 0.0:
        return pose
    v = float(settings.offset_speed[axis])
    travel = settings.travel(machine, kind, axis)
    if axis == "Y":
        start, end, unit = pose.y - d, pose.y - d + travel, "m/s"
    else:
        start, end, unit = pose.a - d, pose.a - d + travel, "rad/s"
    for x, what in ((start, "start"), (end, "end")):
        machine.check_position(axis, x if axis == "Y" else math.degrees(x),
                               f"the {what} of the {kind} measurement at {pose.label()} with offset speed "
                               f"{v:g} {unit}:")
    return Pose(y=start, a_deg=pose.a_deg) if axis == "Y" else Pose.from_radians(pose.y, start)


def measurement_friction(axis: str, settings: MeasurementSettings | None) -> dict[str, str]:
    """The friction states a measurement of ``axis`` is linearised about, ``{"Y": ..., "A": ...}``
    (:func:`feeddrive.mbs_models.linearize.linearize`): at rest (no offset speed, or no
    ``settings``) both axes ``"rest"``, their guides and bearings sticking within their pre-sliding
    range (the bristle stiffness and damping); with an offset speed the measured axis
    ``"sliding"`` (its friction a constant force) and the other axis ``"rest"``."""
    other = "A" if axis == "Y" else "Y"
    if settings is None or not float(settings.offset_speed.get(axis, 0.0)):
        return {axis: "rest", other: "rest"}
    return {axis: "sliding", other: "rest"}


class BeyondPreslidingWarning(UserWarning):
    """A simulated measurement at rest whose excitation moves the axis beyond its friction's
    pre-sliding range (:func:`_warn_beyond_presliding`)."""


def _warn_beyond_presliding(machine, axis: str, kind: str, offset_speed: float, position, skip: int) -> None:
    """Warn where a measurement at rest (no offset speed) moves the load of ``axis`` over more than
    twice its friction's pre-sliding range (``position``: the measured drive's load position per
    current cycle, m or rad; the first ``skip`` samples, the settling periods, left out): the
    guides or bearings then break loose and stick again within the periods averaged, and the FRF
    is that of a stick-slip plant, neither the linearisation about rest (the pre-sliding spring)
    nor the one about sliding."""
    fric = machine.friction(axis)
    x = np.asarray(position, float)[skip:]
    if offset_speed or not fric.active or x.size < 2:
        return
    travel = float(np.max(x) - np.min(x))
    if travel > 2.0 * fric.presliding_range:
        unit = "m" if axis == "Y" else "rad"
        warnings.warn(f"simulated {kind} measurement of {axis} at rest: the load travels {travel:.3g} {unit}, "
                      f"{travel / fric.presliding_range:.3g} times the friction's pre-sliding range "
                      f"({fric.presliding_range:.3g} {unit}): it sticks and slips, and the FRF is that of neither "
                      "linearisation (a smaller excitation amplitude keeps it within the range, an offset speed "
                      "keeps it sliding)", BeyondPreslidingWarning, stacklevel=3)


def _simulate_measurement(machine, pose, model_kind, kind, plan, settings, amplitude, model_kw, axis="Y"):
    """One simulated measurement: returns ``(log, excitation array, L, dt_signal)``."""
    from ...control.bank import ControllerBank, DriveExcitation
    from ...mbs_models.assembly import build_machine
    from ...simulation.engines import engine_options, run_engine

    s = machine.sampling
    pos_kind = kind == "position_closed"
    dt = s.position_cycle if pos_kind else s.speed_cycle
    n_bits = settings.n_bits_position if pos_kind else settings.n_bits
    seed_offset = KINDS.index(kind)
    r, L = _signal(settings, n_bits, amplitude, dt, seed_offset)
    t_end = r.size * dt
    key = {"plant": "torque", "speed_closed": "speed", "position_closed": "position"}[kind]
    v = float(settings.offset_speed.get(axis, 0.0))
    pose = measurement_start_pose(machine, pose, axis, kind, settings)
    on_axis = set(machine.axis_drives(axis))
    offset_speed, offset_travel = offset_profile(v, dt * np.arange(r.size), settings.offset_ramp(machine, kind))
    exc = {}
    for n in machine.drives:
        kw = {"position_loop": pos_kind}       # plant and speed loop: every drive speed-controlled
        if n in plan[kind]:
            kw[key] = r
        if v and n in on_axis:
            if pos_kind and n in plan["position_closed"]:        # the offset's travel as position setpoint
                kw["position"] = kw.get("position", 0.0) + offset_travel
            elif not pos_kind:                                  # its speed as speed setpoint (motor side)
                kw["speed"] = kw.get("speed", 0.0) + offset_speed * machine.motor_per_load(axis)
        exc[n] = DriveExcitation(**kw)
    model = build_machine(machine, pose, model=model_kind, backlash=settings.backlash, **model_kw)
    from ...control.setpoints import AxisSetpoints

    hold = [AxisSetpoints(ax, position=x, feedforward="none")            # hold the pose
            for ax, x in (("Y", pose.y), ("A", pose.a)) if machine.axis_drives(ax)]
    bank = ControllerBank.from_machine(machine, hold, t_end=t_end + 2 * s.position_cycle, sync_check=False,
                                       initial_torque=dict(zip(model.drives, model.holding_torques)),
                                       excitation=exc)
    # each engine gets the options it takes (the fast engine steps at its own identified step; the
    # lti engine is the linearisation about the measurement's friction states)
    options = {"step": settings.step} if "step" in engine_options(settings.engine) else {}
    if "friction" in engine_options(settings.engine):
        options["friction"] = measurement_friction(axis, settings)
    run_engine(settings.engine, model, bank, t_end, **options)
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
        The closed loops carry the low-frequency asymptotes of the linearised model of the same
        machine at the same pose (:func:`~.linearised.linearised_asymptotes`), the reference of
        their bandwidths and peaks: the estimate's lowest line is one over the record's period
        (3.9 Hz for the speed loop of the reference machine), no zero-frequency gain.
        The open loops use the simulated plant / closed position loop with the controller model.
    """
    model_kind = model  # the model kind ("rigid" | "flexible")
    from ...analysis.estimation import closed_loop_plant_estimate, frf_estimate

    t0 = time.perf_counter()
    settings = MeasurementSettings() if settings is None else settings
    for k in kinds:
        if k not in KINDS:
            raise ValueError(f"kinds: unknown FRF {k!r}; expected {', '.join(KINDS)}")
    plan = excitation_plan(machine, axis, excite)
    guide = plan["measured"][0]
    drives, _ = drive_parameters(machine)
    d = next(x for x in drives if x.name == guide)
    s = machine.sampling
    n_sp = int(round(s.speed_cycle / s.current_cycle))
    n_pos = int(round(s.position_cycle / s.current_cycle))
    # the closed loops' reference (bandwidth, relative peak): the low-frequency asymptotes of the
    # linearised model of the same machine at the same pose, in the friction state the
    # measurement is linearised about; the estimate's lowest line (1 / record length) is no DC
    fr = measurement_friction(axis, settings) or "sliding"
    lin_kw = {k: v for k, v in dict(build_kw or {}).items() if k != "backlash"}
    asymptotes = functools.cache(lambda: linearised_asymptotes(machine, pose, axis, model_kind, excite=excite,
                                                               friction=fr, build_kw=lin_kw))
    out = {}
    meth = "simulated"
    empty = lambda kind: frf_of(np.zeros(0), np.zeros(0, complex), kind, meth, np.zeros(0), machine=machine)  # noqa: E731
    for kind in KINDS:
        if kind not in kinds:
            out[kind] = empty(kind)
            continue
        amp = {"plant": settings.torque_amplitude, "speed_closed": settings.speed_amplitude,
               "position_closed": settings.position_amplitude}[kind][axis]
        log, r, L, dt = _simulate_measurement(machine, pose, model_kind, kind, plan, settings, amp, dict(build_kw or {}),
                                              axis=axis)
        rec = log.drive(guide)
        v = float(settings.offset_speed.get(axis, 0.0))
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
            # the position less the offset's travel (the setpoint's at the position cycle)
            ramp = settings.offset_ramp(machine, kind)
            y = rec.position_actual[::n_pos][:r.size] - offset_profile(v, dt * np.arange(r.size), ramp)[1]
            sk = L * settings.settle_periods
            est = frf_estimate(r[sk:], y[sk:], dt, **_welch(settings, L))
        _warn_beyond_presliding(machine, axis, kind, v, rec.position_actual[:log.rows],
                                skip=L * settings.settle_periods * (n_sp if kind != "position_closed" else n_pos))
        keep = (est.f > 0) & (est.f < 0.5 / dt)
        out[kind] = frf_of(est.f[keep], est.H[keep], kind, meth, est.coherence[keep], machine=machine,
                           asymptote=(lambda k=kind: asymptotes()[k]) if kind != "plant" else None)
    P, Tp = out["plant"], out["position_closed"]
    return AxisFRFs(axis=axis, pose=pose, model=model_kind, method=meth, plant=P,
                    speed_closed=out["speed_closed"], position_closed=Tp,
                    speed_open=frf_of(P.f, speed_open_loop(P.H, P.f, d), "speed_open", meth, P.coherence,
                                      machine=machine),
                    position_open=frf_of(Tp.f, position_open_loop(Tp.H, Tp.f, d), "position_open", meth,
                                         Tp.coherence, machine=machine),
                    measured_drive=guide, excited={k: plan[k] for k in KINDS},
                    wall_seconds=time.perf_counter() - t0)


# ------------------------------------------------------------------------------ the study ---


# ------------------------------------------------------------------------ modal convergence ---


