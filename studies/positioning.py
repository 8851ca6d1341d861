"""Positioning study (seed Fig. 5): rest-to-rest moves of Y and A on the machine model.

For one machine, one pose and one move of each axis, the study simulates the closed-loop machine
(:mod:`feeddrive.mbs_models`, rigid or flexible, with the sampled controller bank of
:mod:`feeddrive.control`) in three *scenarios*

* ``"joint"``  -- Y and A move together: the Y response (seed Fig. 5 a) and the A response (b);
* ``"a_only"`` -- only A moves: the Y response, the cross-axis disturbance of Y (c);
* ``"y_only"`` -- only Y moves: the A response, the cross-axis disturbance of A (d);

each with several *feedforward variants* (:data:`FEEDFORWARD_VARIANTS`, or :class:`MoveVariant`):

* ``"scurve_standard"`` -- jerk-limited 7-phase s-curve with the standard NC feedforward (speed
  and rigid-inertia torque from the interpolator; time-aligned by
  :func:`feeddrive.control.feedforward.default_timing`), the seed's reference;
* ``"poly_exact"`` -- the polynomial rest-to-rest trajectory (seed eq. 8, r = 4) with the
  flatness-based exact feedforward of the lumped model, given to the drives as position, speed and
  current setpoints at the same instant (no time alignment): as the seed does it;
* ``"poly_exact_aligned"`` -- the same with the delay-aware time alignment of
  :mod:`feeddrive.control` (speed and torque feedforward advanced by the loop delays, the position
  setpoint delayed like the measurement), the gain beyond the seed's result.

All variants have the same transition time ``t_T`` (default: the shortest polynomial move within
the machine's velocity, acceleration, motor-speed and torque limits,
:func:`feeddrive.flatness.transition.optimal_transition_time`; the s-curves are stretched in time
to it, see :meth:`feeddrive.flatness.SCurve.with_duration`). An axis that stands still in a
scenario keeps its start position and gets the setpoints of a move of zero length: zero
standard feedforward, but with the exact feedforward the coupling torque of the other axis
(``m_L e (cos phi_L phi_L'' - sin phi_L phi_L'^2)`` on Y, ``m_L e cos phi_L y''`` on A).

Measured signals
----------------
* Y: the mean of the linear scales of the Y drives (``scale:<drive>``, the direct measuring
  systems at the nut points), m;
* A: the mean of the rotary encoders of the bridge sides (``encoder:left|right``), rad;
* WCP: the workpiece centre point (centre of the clamping face, ``wcp:y|z``) against its nominal
  path, the start point carried along the planned Y travel and A rotation (m). This is where the
  tool acts, so it is reported for every run; it includes canting and, in the flexible variant,
  the deformation of slide and bridge.

The *reference* of an axis is its planned trajectory delayed by the setpoint transmission
(``sampling.setpoint_delay`` position cycles): that delay is common to all axes and variants and
does not distort the path. The *following error* is reference minus actual; for an axis at
standstill it is its deviation from the rest position (the cross-axis disturbance). A variant
without time alignment runs *ahead* of this reference by about the position measurement delay
(its position loop compares the setpoint with a measurement one cycle old): a negative following
error of about ``-v T_p`` during the move. Metrics are
taken from the start of the move ``t_S`` to the end of the record; the end of the move is
``t_E = t_S + t_T + setpoint delay``.

Before the move the machine rests ``t_pre`` seconds: the model starts in its static equilibrium
with the motors turned so that the direct measuring systems read the pose exactly (no sag
transient), the main-sub tension is brought in by its prefilter during that time.

Outputs (``out_dir``): ``positioning.png`` (four panels like seed Fig. 5: following error over
time relative to the move start, one line per variant), ``metrics.csv`` and ``metrics.md`` (one
row per scenario, variant and measured axis), ``traces/<scenario>_<variant>.csv`` (the signals
in the trace format of :mod:`feeddrive.studies.measurements`), ``summary.json`` and
``report.md`` (:func:`feeddrive.studies.report.write_run_report`), all written atomically.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from ..atomicio import atomic_save_figure, atomic_write_json, atomic_write_text
from ..undefined import Undefined

__all__ = ["MoveVariant", "FEEDFORWARD_VARIANTS", "SCENARIOS", "PANELS", "METRIC_FIELDS",
           "MovePlan", "MoveRun", "PositioningStudyResult", "plan_moves", "simulate_move",
           "run_positioning_study", "positioning_case", "POSITIONING_CASE_SETTINGS"]

#: Scenarios: name -> the axes that move.
SCENARIOS: Mapping[str, tuple[str, ...]] = {"joint": ("Y", "A"), "a_only": ("A",), "y_only": ("Y",)}

#: The four panels of seed Fig. 5: panel -> (scenario, axis).
PANELS: Mapping[str, tuple[str, str]] = {"a": ("joint", "Y"), "b": ("joint", "A"),
                                         "c": ("a_only", "Y"), "d": ("y_only", "A")}

#: Metric columns of the table (units of the row's axis: m or rad; times in s).
METRIC_FIELDS = ("peak_following_error", "rms_following_error", "overshoot", "residual_amplitude",
                 "settling_time", "final_error", "peak_disturbance", "peak_torque_ratio")

_AXIS_UNIT = {"Y": "m", "A": "rad", "WCP": "m"}
_DISPLAY = {"Y": (1e6, "um"), "A": (180.0 * 3600.0 / math.pi, "arcsec"), "WCP": (1e6, "um")}


@dataclass(frozen=True)
class MoveVariant:
    """How an axis is told to move.

    Parameters
    ----------
    name : str
        Label in tables and file names (letters, digits, ``_``).
    trajectory : {"scurve", "polynomial"}
        Jerk-limited 7-phase s-curve (stretched to ``t_T``) or the rest-to-rest polynomial of
        seed eq. 8 with r = 4.
    feedforward : {"standard", "exact", "none"}
        Standard NC feedforward, the exact (flatness) feedforward of the lumped model (position,
        speed and torque setpoints per drive), or position setpoints only.
    aligned : bool
        Time-align the feedforward (:func:`feeddrive.control.feedforward.default_timing`);
        False: position, speed and current setpoints of one instant reach the drive together.
    label : str
        Legend text.
    """
    name: str
    trajectory: str
    feedforward: str
    aligned: bool = True
    label: str = ""

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name or not self.name.replace("_", "a").isalnum():
            raise ValueError(f"MoveVariant.name: expected letters, digits and '_', got {self.name!r}")
        if self.trajectory not in ("scurve", "polynomial"):
            raise ValueError(f"MoveVariant {self.name!r}: trajectory: expected 'scurve' or 'polynomial', "
                             f"got {self.trajectory!r}")
        if self.feedforward not in ("standard", "exact", "none"):
            raise ValueError(f"MoveVariant {self.name!r}: feedforward: expected 'standard', 'exact' or "
                             f"'none', got {self.feedforward!r}")
        if not self.label:
            object.__setattr__(self, "label", self.name)


#: Built-in variants (the first three are the study's default).
FEEDFORWARD_VARIANTS: Mapping[str, MoveVariant] = {
    v.name: v for v in (
        MoveVariant("scurve_standard", "scurve", "standard", True, "s-curve + standard feedforward"),
        MoveVariant("poly_exact", "polynomial", "exact", False, "polynomial + exact feedforward (seed)"),
        MoveVariant("poly_exact_aligned", "polynomial", "exact", True,
                    "polynomial + exact feedforward, time-aligned"),
        MoveVariant("scurve_standard_unaligned", "scurve", "standard", False,
                    "s-curve + standard feedforward, not time-aligned"),
        MoveVariant("poly_standard", "polynomial", "standard", True, "polynomial + standard feedforward"),
        MoveVariant("scurve_none", "scurve", "none", True, "s-curve, no feedforward"),
    )}


def _variant(v) -> MoveVariant:
    if isinstance(v, MoveVariant):
        return v
    if isinstance(v, str) and v in FEEDFORWARD_VARIANTS:
        return FEEDFORWARD_VARIANTS[v]
    raise ValueError(f"unknown feedforward variant {v!r}; expected a MoveVariant or one of: "
                     f"{', '.join(FEEDFORWARD_VARIANTS)}")


def _finite(name: str, v, *, positive=False, nonneg=False) -> float:
    if isinstance(v, bool):
        raise ValueError(f"{name}: expected a number, got {v!r}")
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {v!r}") from None
    if not math.isfinite(v) or (positive and v <= 0) or (nonneg and v < 0):
        need = "> 0" if positive else ">= 0" if nonneg else "finite"
        raise ValueError(f"{name}: expected a finite number {need}, got {v!r}")
    return v


def _pair(name: str, v) -> tuple[float, float]:
    try:
        a, b = v
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected (start, end), got {v!r}") from None
    return _finite(f"{name}[0]", a), _finite(f"{name}[1]", b)


# ----------------------------------------------------------------------------- planning ---
@dataclass(frozen=True)
class MovePlan:
    """The planned moves of a study (shared by every scenario and variant).

    Attributes
    ----------
    y_move : (float, float)
        Start and end of Y, m.
    a_move : (float, float)
        Start and end of A, rad.
    t_S : float
        Start of the move in the simulation, s (after the rest ``t_pre``).
    t_T : float
        Transition time of every variant, s.
    t_T_source : str
        ``"optimal"`` (the polynomial's shortest within the limits), ``"scurve_minimum"`` (the
        s-curves needed longer) or ``"given"``.
    limit_ratios : dict
        Peak / limit of the polynomial joint move at ``t_T`` (velocity, acceleration, motor speed,
        torque per axis; :func:`feeddrive.flatness.transition.optimal_transition_time`).
    scurve_minimum : dict
        Shortest s-curve duration per axis within the NC limits, s.
    """
    y_move: tuple
    a_move: tuple
    t_S: float
    t_T: float
    t_T_source: str
    limit_ratios: Mapping[str, float]
    scurve_minimum: Mapping[str, float]

    @property
    def t_E(self) -> float:
        """End of the planned move, s."""
        return self.t_S + self.t_T

    def moves(self, scenario: str) -> dict[str, tuple[float, float]]:
        """Start and end per axis in ``scenario`` (a standing axis keeps its start)."""
        moving = SCENARIOS[scenario]
        return {"Y": self.y_move if "Y" in moving else (self.y_move[0],) * 2,
                "A": self.a_move if "A" in moving else (self.a_move[0],) * 2}

    def trajectory(self, variant: MoveVariant, scenario: str, machine, t) -> dict[str, np.ndarray]:
        """Planned position and derivatives 0..4 per axis, ``(5, N)``, on the grid ``t`` (s)."""
        from ..flatness import SCurve, rest_to_rest

        out = {}
        for axis, (s, e) in self.moves(scenario).items():
            if variant.trajectory == "polynomial":
                out[axis] = (rest_to_rest(4, t, self.t_S, self.t_E, s, e) if s != e
                             else np.vstack([np.full(np.shape(t), s), np.zeros((4, np.size(t)))]))
            else:
                lim = machine.axis_limits(axis)
                sc = SCurve(s, e, lim.velocity, lim.acceleration, lim.jerk, t_S=self.t_S)
                out[axis] = sc.with_duration(max(self.t_T, sc.minimum_duration)).evaluate(t, 4)
        return out


def plan_moves(machine, y_move, a_move, *, t_T: float | None = None, t_pre: float = 0.2) -> MovePlan:
    """Common transition time and limits of the moves (see :class:`MovePlan`).

    Parameters
    ----------
    machine : feeddrive.Machine
    y_move : (float, float)
        Y start and end, m.
    a_move : (float, float)
        A start and end, rad.
    t_T : float, optional
        Transition time, s; default the optimised one of the polynomial joint move, lengthened to
        the s-curves' minimum if they need longer.
    t_pre : float
        Rest before the move, s (the move starts at ``t_S = t_pre``).

    Raises
    ------
    ValueError
        Both moves of zero length, or a given ``t_T`` below the s-curves' minimum duration.
    """
    from ..flatness import SCurve, YAModel
    from ..flatness.transition import AxisLimits, optimal_transition_time

    y_move, a_move = _pair("y_move", y_move), _pair("a_move", a_move)
    t_pre = _finite("t_pre", t_pre, nonneg=True)
    if y_move[0] == y_move[1] and a_move[0] == a_move[1]:
        raise ValueError("y_move and a_move are both of zero length: nothing moves")
    lim = {ax: AxisLimits.from_object(machine.axis_limits(ax), ax) for ax in ("Y", "A")}
    mins = {}
    for ax, (s, e) in (("Y", y_move), ("A", a_move)):
        nc = machine.axis_limits(ax)
        mins[ax] = SCurve(s, e, nc.velocity, nc.acceleration, nc.jerk).minimum_duration
    model = YAModel(**machine.lumped())
    t_opt = optimal_transition_time(model, y_move, a_move, lim["Y"], lim["A"])
    if t_T is None:
        t_T, source = t_opt.t_T, "optimal"
        if max(mins.values()) > t_T:
            t_T, source = max(mins.values()), "scurve_minimum"
    else:
        t_T, source = _finite("t_T", t_T, positive=True), "given"
        worst = max(mins, key=mins.get)
        if t_T < mins[worst] * (1 - 1e-12):
            raise ValueError(f"t_T = {t_T:g} s is shorter than the s-curve of axis {worst} needs within "
                             f"its NC limits ({mins[worst]:.6g} s)")
    ratios = _limit_ratios(model, y_move, a_move, lim, t_T)
    return MovePlan(y_move, a_move, t_pre, float(t_T), source, ratios, mins)


def _limit_ratios(model, y_move, a_move, lim, t_T, samples=2001) -> dict[str, float]:
    from ..flatness.transition import joint_move, polynomial_peak_factors

    c_v, c_a = polynomial_peak_factors(4)
    t = np.linspace(0.0, t_T, samples)
    Y, PHI = joint_move(t, t_T, y_move, a_move)
    ff = model.feedforward(t, Y[:5], PHI[:5])
    out = {}
    for ax, mv, key in (("Y", y_move, "Y"), ("A", a_move, "A")):
        d = abs(mv[1] - mv[0])
        out[f"{ax}.velocity"] = d * c_v / t_T / lim[ax].velocity
        out[f"{ax}.acceleration"] = d * c_a / t_T ** 2 / lim[ax].acceleration
        out[f"{ax}.torque"] = float(np.max(np.abs(ff[f"M_{key}"])) / lim[ax].torque)
        out[f"{ax}.speed"] = float(np.max(np.abs(ff[f"dphi_{key}"])) / lim[ax].speed)
    return out


# ---------------------------------------------------------------------------- one run ---
@dataclass(frozen=True, eq=False)
class MoveRun:
    """Signals of one simulated move (scenario x variant), at the output sample time.

    Attributes
    ----------
    scenario : str
    variant : MoveVariant
    t : (n,) ndarray
        Simulation time, s (the move starts at ``t_S``).
    reference, actual : dict "Y" | "A" -> (n,) ndarray
        Reference (planned, delayed by the setpoint transmission) and measured position (m, rad).
    wcp_error : (n, 2) ndarray
        Workpiece centre point minus its nominal path, global y and z, m.
    torque : dict "Y" | "A" -> (n,) ndarray
        Sum of the axis' motor torques, N m (held over each step).
    t_S, t_E : float
        Start and end of the move (reference), s.
    wall_time : float
        Wall time of the simulation, s.
    """
    scenario: str
    variant: MoveVariant
    t: np.ndarray
    reference: Mapping[str, np.ndarray]
    actual: Mapping[str, np.ndarray]
    wcp_error: np.ndarray
    torque: Mapping[str, np.ndarray]
    t_S: float
    t_E: float
    wall_time: float

    def error(self, axis: str) -> np.ndarray:
        """Following error: reference minus actual (m, rad); ``"WCP"``: ``|wcp_error|`` (m)."""
        if axis == "WCP":
            return np.hypot(self.wcp_error[:, 0], self.wcp_error[:, 1])
        return self.reference[axis] - self.actual[axis]

    def moving(self, axis: str) -> bool:
        return axis in SCENARIOS[self.scenario]

    def trace_columns(self) -> dict[str, np.ndarray]:
        """The signals as trace-file columns (names with their SI unit)."""
        cols = {}
        for axis, u in (("Y", "m"), ("A", "rad")):
            a = axis.lower()
            cols[f"{a}_reference_{u}"] = self.reference[axis]
            cols[f"{a}_actual_{u}"] = self.actual[axis]
            cols[f"{a}_following_error_{u}"] = self.error(axis)
        cols["wcp_error_y_m"] = self.wcp_error[:, 0]
        cols["wcp_error_z_m"] = self.wcp_error[:, 1]
        cols["y_torque_nm"] = self.torque["Y"]
        cols["a_torque_nm"] = self.torque["A"]
        return cols

    def metrics(self, machine, tolerance: Mapping[str, float]) -> list[dict[str, Any]]:
        """Metric rows for Y, A and WCP (fields :data:`METRIC_FIELDS`, see the module docstring)."""
        from .metrics import positioning_metrics

        sel = self.t >= self.t_S - 1e-12
        t = self.t[sel]
        rows = []
        for axis in ("Y", "A", "WCP"):
            e = self.error(axis)[sel]
            tol = tolerance["Y" if axis == "WCP" else axis]
            row = {"scenario": self.scenario, "feedforward": self.variant.name, "axis": axis,
                   "role": "path" if axis == "WCP" else "moving" if self.moving(axis) else "standstill",
                   "unit": _AXIS_UNIT[axis], "tolerance": tol}
            if axis == "WCP":
                # |e| >= 0: the settling band and the residual of the error magnitude
                pm = positioning_metrics(t, np.zeros_like(e), e, self.t_E, tolerance=tol)
                vals = {"overshoot": Undefined("not defined for the path deviation"),
                        "peak_disturbance": Undefined("not defined for the path deviation"),
                        "residual_amplitude": float(np.max(e[t >= self.t_E])),
                        "peak_torque_ratio": Undefined("not defined for the path deviation")}
            else:
                ref, act = self.reference[axis][sel], self.actual[axis][sel]
                pm = positioning_metrics(t, ref, act, self.t_E, tolerance=tol)
                lim = machine.axis_limits(axis).torque
                vals = {"overshoot": pm.overshoot if self.moving(axis) else Undefined("the axis stands still"),
                        "residual_amplitude": pm.residual_amplitude,
                        "peak_disturbance": (Undefined("the axis moves") if self.moving(axis)
                                             else pm.peak_following_error),
                        "peak_torque_ratio": float(np.max(np.abs(self.torque[axis][sel])) / lim)}
            vals.update(peak_following_error=pm.peak_following_error,
                        rms_following_error=pm.rms_following_error,
                        settling_time=pm.settling_time, final_error=float(abs(e[-1])))
            row.update({k: vals[k] if isinstance(vals[k], Undefined) else float(vals[k]) for k in METRIC_FIELDS})
            rows.append(row)
        return rows


def _sensor_mean(res, names) -> np.ndarray:
    return np.mean([res[n] for n in names], axis=0)


def _start_model(machine, pose, variant: str):
    """The machine model at ``pose`` in static equilibrium, the measuring systems reading the pose.

    The held motor positions are offset by the static deflection (screws, gears): one linear
    correction of :func:`feeddrive.mbs_models.assembly.solve_equilibrium` (residual below
    1e-11 m / rad on the reference machine). Returns the model and the global (y, z) of the A
    axis in that state (mean of the two bearing points of the bridge), m.
    """
    import exudyn as exu

    from ..mbs_models.assembly import build_machine, solve_equilibrium

    model = build_machine(machine, pose, variant=variant)
    offsets = {n: 0.0 for n in model.drives}
    for _ in range(3):
        sv = model.sensor_values()
        dev = {n: (sv[f"scale:{n}"] - pose.y) if d.axis == "Y" else (sv[f"encoder:{d.side}"] - pose.a)
               for n, d in model.drives.items()}
        if max(abs(v) for v in dev.values()) < 1e-12:
            break
        for n in offsets:
            offsets[n] -= dev[n]
        solve_equilibrium(model, offsets)
    bridge = model.parts["bridge"]
    # the bearing markers of the bridge (shared with the bearings: no new item is added)
    points = [np.asarray(model.mbs.GetMarkerOutput(bridge.add_marker(model.mbs, side, rotation=bridge.rotation.T),
                                                   exu.OutputVariableType.Position), float)
              for side in ("left", "right")]
    return model, np.mean(points, axis=0)[1:3]


def simulate_move(machine, model, plan: MovePlan, scenario: str, variant: MoveVariant, *,
                  t_settle: float, sample_time: float = 2.5e-4, axis_centre=None,
                  simulation: Mapping[str, Any] | None = None) -> MoveRun:
    """Simulate one move of ``plan`` on ``model`` (built by the study at the move's start pose).

    Parameters
    ----------
    machine : feeddrive.Machine
    model : feeddrive.mbs_models.assembly.MachineModel
        In its initial state (the study's start model; a simulation leaves it reusable).
    plan : MovePlan
    scenario : str
        A key of :data:`SCENARIOS`.
    variant : MoveVariant
    t_settle : float
        Simulated time after the end of the planned move, s.
    sample_time : float
        Output sample time, s (a whole number of solver steps, at least one).
    axis_centre : (float, float), optional
        Global (y, z) of the A axis at the start, m (the centre of the nominal WCP path);
        default: (measured Y, 0).
    simulation : mapping, optional
        Further keywords of :func:`feeddrive.mbs_models.simulate.simulate` (e.g.
        ``spectral_radius``, ``modified_newton``).

    Returns
    -------
    MoveRun
    """
    from ..control import AxisSetpoints, ControllerBank, FeedforwardTiming
    from ..control.feedforward import exact_feedforward
    from ..control.setpoints import ExactFeedforward
    from ..flatness import YAModel
    from ..mbs_models.simulate import simulate

    s = machine.sampling
    delay = s.setpoint_delay * s.position_cycle
    t_end = plan.t_E + t_settle
    step = s.current_cycle
    # planned trajectories on a fine grid (held outside it by the setpoint samplers)
    t_grid = np.arange(0.0, t_end + 4 * s.interpolator_cycle + step, step)
    traj = plan.trajectory(variant, scenario, machine, t_grid)
    timing = None if variant.aligned else FeedforwardTiming()
    holding = dict(zip(model.drives, (float(v) for v in model.holding_torques)))
    setpoints = []
    if variant.feedforward == "exact":
        ff = YAModel(**machine.lumped()).feedforward(t_grid, traj["Y"], traj["A"])
        ex = exact_feedforward(machine, t_grid, ff, traj["Y"], traj["A"])
        # the speed integrators start with the holding torques: feed the change of the exact
        # torque from the rest (its static part is gravity, held already)
        torque = {n: v - v[0] for n, v in ex.torque.items()}
        ex = ExactFeedforward(ex.t, ex.position, ex.speed, torque)
        for axis in ("Y", "A"):
            setpoints.append(AxisSetpoints(axis, (t_grid, traj[axis][0]), feedforward="exact", exact=ex,
                                           timing=timing))
    else:
        for axis in ("Y", "A"):
            setpoints.append(AxisSetpoints(axis, (t_grid, traj[axis][0]), feedforward=variant.feedforward,
                                           timing=timing))
    bank = ControllerBank.from_machine(machine, setpoints, t_end=t_end + s.position_cycle,
                                       decimation=int(round(s.position_cycle / s.current_cycle)),
                                       initial_torque=holding)
    res = simulate(model, t_end, controller=bank, **dict(simulation or {}))
    k = max(1, int(round(sample_time / res.step)))
    t = res.t[::k]
    y_names = [f"scale:{n}" for n in machine.axis_drives("Y")]
    a_names = sorted({f"encoder:{model.drives[n].side}" for n in machine.axis_drives("A")})
    actual = {"Y": _sensor_mean(res, y_names)[::k], "A": _sensor_mean(res, a_names)[::k]}
    reference = {ax: np.interp(t - delay, t_grid, traj[ax][0]) for ax in ("Y", "A")}
    # WCP: start point carried along the planned kinematics (axis on y = Y, z = 0; Rx(A))
    wy, wz = res["wcp:y"][::k], res["wcp:z"][::k]
    c_y, c_z = (actual["Y"][0], 0.0) if axis_centre is None else map(float, axis_centre)
    r_y, r_z = wy[0] - c_y, wz[0] - c_z
    da = reference["A"] - actual["A"][0]
    c, sn = np.cos(da), np.sin(da)
    nom_y = c_y + (reference["Y"] - actual["Y"][0]) + c * r_y - sn * r_z
    nom_z = c_z + sn * r_y + c * r_z
    wcp_error = np.column_stack([wy - nom_y, wz - nom_z])
    # torques are held over the steps starting at torque_t: sample at the step start <= t
    names = list(res.drive_names)
    idx = np.clip(np.searchsorted(res.torque_t, t, side="right") - 1, 0, len(res.torque_t) - 1)
    torque = {ax: res.torque[idx][:, [names.index(n) for n in machine.axis_drives(ax)]].sum(axis=1)
              for ax in ("Y", "A")}
    return MoveRun(scenario, variant, t, reference, actual, wcp_error, torque, plan.t_S, plan.t_E + delay,
                   res.wall_time)


# ------------------------------------------------------------------------------ result ---
@dataclass(frozen=True, eq=False)
class PositioningStudyResult:
    """Result of :func:`run_positioning_study`; unpacks as ``rows, runs = result``.

    Attributes
    ----------
    machine_name : str
    model_variant : str
        ``"rigid"`` or ``"flexible"``.
    pose : Pose
        Start pose of the moves.
    plan : MovePlan
    runs : dict (scenario, variant name) -> MoveRun
    rows : tuple of dict
        The metrics table (one row per scenario, variant and axis Y, A, WCP; fields
        ``scenario, feedforward, axis, role, unit, tolerance`` and :data:`METRIC_FIELDS`).
    measured : dict panel -> dict
        Deviation of the simulation from measured traces (see :func:`run_positioning_study`).
    wall_time : float
        Wall time of the whole study, s.
    files : dict
        Written files by name.
    """
    machine_name: str
    model_variant: str
    pose: Any
    plan: MovePlan
    runs: Mapping[tuple, MoveRun]
    rows: tuple
    measured: Mapping[str, Any] = field(default_factory=dict)
    wall_time: float = 0.0
    files: Mapping[str, Path] = field(default_factory=dict)

    def __iter__(self):
        return iter((self.rows, self.runs))

    @property
    def scenarios(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(s for s, _ in self.runs))

    @property
    def variants(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(v for _, v in self.runs))

    def metric(self, scenario: str, feedforward: str, axis: str, name: str) -> float:
        """One value of the table (units: m or rad; s)."""
        for r in self.rows:
            if (r["scenario"], r["feedforward"], r["axis"]) == (scenario, feedforward, axis):
                return r[name]
        raise KeyError(f"no row for scenario {scenario!r}, feedforward {feedforward!r}, axis {axis!r}")

    def to_csv(self) -> str:
        """The metrics table as CSV text (SI units, shortest round-tripping floats)."""
        cols = list(self.rows[0]) if self.rows else []
        lines = [",".join(cols)]
        for r in self.rows:
            lines.append(",".join(repr(float(r[c])) if isinstance(r[c], float) else str(r[c]) for c in cols))
        return "\n".join(lines) + "\n"

    def to_markdown(self) -> str:
        """The metrics table in display units (um for Y and WCP, arcsec for A; ms)."""
        head = ["scenario", "feedforward", "axis", "peak FE", "RMS FE", "overshoot", "residual",
                "settling (ms)", "final", "peak disturbance", "peak torque / limit"]
        lines = ["| " + " | ".join(head) + " |", "|:---|:---|:---|" + "---:|" * (len(head) - 3)]

        def f(v, scale=1.0):
            return "" if not isinstance(v, float) or math.isnan(v) else "inf" if math.isinf(v) else f"{v * scale:.4g}"
        for r in self.rows:
            sc, unit = _DISPLAY[r["axis"]]
            cells = [r["scenario"], r["feedforward"], f"{r['axis']} ({unit})"]
            cells += [f(r[k], sc) for k in ("peak_following_error", "rms_following_error", "overshoot",
                                             "residual_amplitude")]
            cells += [f(r["settling_time"], 1e3), f(r["final_error"], sc), f(r["peak_disturbance"], sc),
                      f(r["peak_torque_ratio"])]
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines) + "\n"

    def figures(self) -> dict[str, Any]:
        """JSON-serialisable facts and metrics (``summary.json``)."""
        p = self.plan

        def clean(v):
            return v if not isinstance(v, float) or math.isfinite(v) else (None if math.isnan(v) else str(v))
        return {
            "machine": self.machine_name, "model_variant": self.model_variant,
            "pose": {"y_m": self.pose.y, "a_deg": math.degrees(self.pose.a)},
            "y_move_m": list(p.y_move), "a_move_deg": [math.degrees(v) for v in p.a_move],
            "t_S_s": p.t_S, "t_T_s": p.t_T, "t_T_source": p.t_T_source,
            "limit_ratios": dict(p.limit_ratios), "scurve_minimum_s": dict(p.scurve_minimum),
            "scenarios": list(self.scenarios), "feedforwards": list(self.variants),
            "wall_time_s": self.wall_time,
            "run_wall_time_s": {f"{s}/{v}": r.wall_time for (s, v), r in self.runs.items()},
            "metrics": [{k: clean(v) for k, v in r.items()} for r in self.rows],
            "measured": {k: dict(v) for k, v in self.measured.items()},
        }

    def summary(self) -> str:
        """A few lines: the move, and per panel of seed Fig. 5 the peak error of each variant."""
        p = self.plan
        lines = [f"{self.machine_name} ({self.model_variant}): Y {p.y_move[0]:g} -> {p.y_move[1]:g} m, "
                 f"A {math.degrees(p.a_move[0]):g} -> {math.degrees(p.a_move[1]):g} deg in t_T = "
                 f"{p.t_T:.4f} s ({p.t_T_source}); wall time {self.wall_time:.1f} s"]
        for panel, (scn, axis) in PANELS.items():
            if scn not in self.scenarios:
                continue
            sc, unit = _DISPLAY[axis]
            parts = []
            for v in self.variants:
                r = self.metric(scn, v, axis, "peak_following_error")
                st = self.metric(scn, v, axis, "settling_time")
                parts.append(f"{v} {r * sc:.3g} {unit} (settled {st * 1e3:.0f} ms)" if math.isfinite(st)
                             else f"{v} {r * sc:.3g} {unit} (not settled)")
            lines.append(f"  ({panel}) {scn}, {axis}: peak error " + "; ".join(parts))
        return "\n".join(lines)

    def plot(self, path: str | os.PathLike | None = None, measured: Mapping[str, Any] | None = None):
        """Four panels like seed Fig. 5: following error over time from the move start.

        Parameters
        ----------
        path : path-like, optional
            Write the PNG there (atomically).
        measured : mapping panel -> (MeasuredTrace, column), optional
            Measured traces to overlay (dashed black).

        Returns
        -------
        matplotlib.figure.Figure
        """
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        from .measurements import overlay_trace

        fig = Figure(figsize=(11, 7.5), layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(2, 2, sharex=True)
        titles = {"a": "(a) joint move: Y", "b": "(b) joint move: A", "c": "(c) A moves: Y",
                  "d": "(d) Y moves: A"}
        for ax, (panel, (scn, axis)) in zip(axes.flat, PANELS.items()):
            sc, unit = _DISPLAY[axis]
            ax.set_title(titles[panel], fontsize=10)
            ax.set_ylabel(f"{'following error' if axis in SCENARIOS[scn] else 'deviation'} ({unit})")
            ax.grid(True, lw=0.3)
            runs = [(v, r) for (s, v), r in self.runs.items() if s == scn]
            if not runs:
                ax.text(0.5, 0.5, "scenario not run", ha="center", va="center", transform=ax.transAxes)
                continue
            r0 = runs[0][1]
            t_lo = max(r0.t[0] - r0.t_S, -0.05)        # the rest before the move: its last 50 ms
            for _, r in runs:
                show = r.t - r.t_S >= t_lo
                ax.plot(r.t[show] - r.t_S, sc * r.error(axis)[show], lw=1.0, label=r.variant.label)
            ax.axvline(r0.t_E - r0.t_S, color="0.5", ls=":", lw=0.8)
            ax.set_xlim(t_lo, r0.t[-1] - r0.t_S)
            if measured and panel in measured:
                trace, column = measured[panel]
                overlay_trace(ax, trace, column, scale=sc, label=f"measured {trace.name}")
            ax.legend(fontsize=7, loc="upper right")
        for ax in axes[-1]:
            ax.set_xlabel("t - t_S (s)")
        p = self.plan
        fig.suptitle(f"{self.machine_name} ({self.model_variant}): Y {p.y_move[0]:g} -> {p.y_move[1]:g} m, "
                     f"A {math.degrees(p.a_move[0]):g} -> {math.degrees(p.a_move[1]):g} deg, t_T = {p.t_T:.3f} s",
                     fontsize=11)
        if path is not None:
            atomic_save_figure(fig, path)
        return fig


# ------------------------------------------------------------------------------- study ---
def _tolerances(tolerance) -> dict[str, float]:
    from .metrics import tolerance_for

    tol = {"Y": tolerance_for("Y"), "A": tolerance_for("A")}
    if tolerance is None:
        return tol
    if isinstance(tolerance, Mapping):
        unknown = set(tolerance) - {"Y", "A"}
        if unknown:
            raise ValueError(f"tolerance: unknown axis {sorted(unknown)[0]!r}; expected 'Y' (m) and/or 'A' (rad)")
        tol.update({k: _finite(f"tolerance[{k!r}]", v, positive=True) for k, v in tolerance.items()})
        return tol
    raise ValueError(f"tolerance: expected None or a mapping {{'Y': m, 'A': rad}}, got {tolerance!r}")


_MEASURED_COLUMNS = {"Y": ("following_error_m", "position_m"), "A": ("following_error_rad", "position_rad")}


def _read_measured(measured) -> dict[str, tuple]:
    """panel -> (MeasuredTrace, column)."""
    from .measurements import read_trace_csv

    out = {}
    for panel, src in dict(measured or {}).items():
        if panel not in PANELS:
            raise ValueError(f"measured: unknown panel {panel!r}; expected one of {', '.join(PANELS)} "
                             "(seed Fig. 5: a joint/Y, b joint/A, c A moves/Y, d Y moves/A)")
        trace = read_trace_csv(src) if isinstance(src, (str, os.PathLike)) else src
        axis = PANELS[panel][1]
        col = next((c for c in _MEASURED_COLUMNS[axis] if c in trace.signals), None)
        if col is None:
            raise ValueError(f"measured[{panel!r}] ({trace.name}): expected a column "
                             f"{' or '.join(_MEASURED_COLUMNS[axis])}; columns: {', '.join(trace.names)}")
        out[panel] = (trace, col)
    return out


def run_positioning_study(machine, out_dir=None, *, variant: str = "rigid", pose=None,
                          y_move=(0.0, 0.1), a_move_deg=(0.0, 30.0),
                          scenarios: Sequence[str] = ("joint", "a_only", "y_only"),
                          feedforwards: Sequence[str | MoveVariant] = ("scurve_standard", "poly_exact",
                                                                      "poly_exact_aligned"),
                          t_T: float | None = None, t_settle: float = 0.3, t_pre: float = 0.2,
                          tolerance: Mapping[str, float] | None = None,
                          measured: Mapping[str, Any] | None = None, measured_variant: str | None = None,
                          sample_time: float = 2.5e-4, figure: bool = True,
                          command: str | None = None,
                          machine_file: str | os.PathLike | None = None,
                          simulation: Mapping[str, Any] | None = None) -> PositioningStudyResult:
    """Positioning study of seed Fig. 5 (module docstring).

    Parameters
    ----------
    machine : feeddrive.Machine
    out_dir : path-like, optional
        Output folder; None: write nothing.
    variant : {"rigid", "flexible"}
        Machine model variant.
    pose : Pose, optional
        Start pose; default ``Pose(y_move[0], radians(a_move_deg[0]))``; if given it must equal
        the starts of the moves.
    y_move : (float, float)
        Y start and end, m.
    a_move_deg : (float, float)
        A start and end, degrees.
    scenarios : sequence of str
        Keys of :data:`SCENARIOS`.
    feedforwards : sequence of str or MoveVariant
        Keys of :data:`FEEDFORWARD_VARIANTS` or own variants.
    t_T : float, optional
        Common transition time, s (default: see :func:`plan_moves`).
    t_settle : float
        Simulated time after the end of the move, s (> the setpoint delay).
    t_pre : float
        Rest before the move, s (the main-sub tension comes in meanwhile).
    tolerance : mapping, optional
        Settling bands ``{"Y": m, "A": rad}``; default 1 um and 1 arcsec
        (:func:`feeddrive.studies.metrics.tolerance_for`); the WCP uses Y's.
    measured : mapping panel -> path or MeasuredTrace, optional
        Measured traces for the panels ``"a"``..``"d"`` (:data:`PANELS`), in the trace format of
        :mod:`feeddrive.studies.measurements`, time 0 at the start of the move, with a column
        ``following_error_m`` / ``position_m`` (Y) or ``following_error_rad`` / ``position_rad``
        (A). They are overlaid on the figure and their deviation (simulated - measured; RMS, max,
        mean) from ``measured_variant`` is reported.
    measured_variant : str, optional
        The variant the measurement corresponds to; default ``"scurve_standard"`` if run, else
        the first.
    sample_time : float
        Output sample time of traces and metrics, s.
    figure : bool
        Write ``positioning.png``.
    command : str, optional
        The command line, for the report.
    machine_file : path-like, optional
        The machine's file, for the report (its sha256); default ``machine.source`` if that is
        an existing file.
    simulation : mapping, optional
        Further keywords of :func:`feeddrive.mbs_models.simulate.simulate` for every run (solver
        settings such as ``spectral_radius`` or ``modified_newton``).

    Returns
    -------
    PositioningStudyResult
    """
    from .. import __version__
    from ..mbs_models.poses import Pose
    from .measurements import MeasuredTrace, trace_deviation, write_trace_csv
    from .report import write_run_report

    started = time.time()
    if variant not in ("rigid", "flexible"):
        raise ValueError(f"variant: expected 'rigid' or 'flexible', got {variant!r}")
    y_move = _pair("y_move", y_move)
    a_deg = _pair("a_move_deg", a_move_deg)
    a_move = (math.radians(a_deg[0]), math.radians(a_deg[1]))
    start = Pose(y_move[0], a_move[0])
    if pose is None:
        pose = start
    elif not isinstance(pose, Pose):
        raise ValueError(f"pose: expected a Pose, got {type(pose).__name__}")
    elif abs(pose.y - start.y) > 1e-12 or abs(pose.a - start.a) > 1e-12:
        raise ValueError(f"pose {pose.label()} differs from the start of the moves ({start.label()}): "
                         "the moves start at the pose")
    scenarios = tuple(scenarios)
    if not scenarios:
        raise ValueError("scenarios: expected at least one of " + ", ".join(SCENARIOS))
    for s in scenarios:
        if s not in SCENARIOS:
            raise ValueError(f"unknown scenario {s!r}; expected one of: {', '.join(SCENARIOS)}")
    if len(set(scenarios)) != len(scenarios):
        raise ValueError(f"scenarios: {scenarios} names a scenario twice")
    variants = tuple(_variant(v) for v in feedforwards)
    if not variants:
        raise ValueError("feedforwards: expected at least one variant")
    if len({v.name for v in variants}) != len(variants):
        raise ValueError("feedforwards: two variants with the same name")
    tol = _tolerances(tolerance)
    s = machine.sampling
    t_settle = _finite("t_settle", t_settle, positive=True)
    if t_settle <= s.setpoint_delay * s.position_cycle + 2 * sample_time:
        raise ValueError(f"t_settle = {t_settle:g} s: expected more than the setpoint delay "
                         f"({s.setpoint_delay * s.position_cycle:g} s)")
    sample_time = _finite("sample_time", sample_time, positive=True)
    meas = _read_measured(measured)
    for sc in scenarios:
        moving = SCENARIOS[sc]
        if ("Y" in moving and y_move[0] == y_move[1]) or ("A" in moving and a_move[0] == a_move[1]):
            raise ValueError(f"scenario {sc!r} moves {' and '.join(moving)}, but the move of "
                             f"{'Y' if 'Y' in moving and y_move[0] == y_move[1] else 'A'} has zero length")
    plan = plan_moves(machine, y_move, a_move, t_T=t_T, t_pre=t_pre)

    model, centre = _start_model(machine, pose, variant)
    runs: dict[tuple, MoveRun] = {}
    rows: list[dict] = []
    for sc in scenarios:
        for v in variants:
            run = simulate_move(machine, model, plan, sc, v, t_settle=t_settle, sample_time=sample_time,
                                axis_centre=centre, simulation=simulation)
            runs[(sc, v.name)] = run
            rows.extend(run.metrics(machine, tol))

    deviations = {}
    if meas:
        names = [v.name for v in variants]
        mv = measured_variant or ("scurve_standard" if "scurve_standard" in names else names[0])
        if mv not in names:
            raise ValueError(f"measured_variant {mv!r} was not run; variants: {', '.join(names)}")
        for panel, (trace, col) in meas.items():
            scn, axis = PANELS[panel]
            if scn not in scenarios:
                raise ValueError(f"measured[{panel!r}]: scenario {scn!r} was not run")
            r = runs[(scn, mv)]
            x = r.error(axis) if col.startswith("following_error") else r.actual[axis]
            d = trace_deviation(trace, col, r.t - r.t_S, x)
            deviations[panel] = {"file": trace.name, "column": col, "variant": mv, **d.as_dict()}

    result = PositioningStudyResult(machine.name, variant, pose, plan, runs, tuple(rows), deviations,
                                    time.time() - started)
    if out_dir is None:
        return result

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, Path] = {}
    for (sc, vn), r in runs.items():
        p = out / "traces" / f"{sc}_{vn}.csv"
        meta = {"scenario": sc, "feedforward": vn, "machine": machine.name, "model variant": variant,
                "t_S": repr(r.t_S), "t_E": repr(r.t_E)}
        write_trace_csv(p, MeasuredTrace(r.t, r.trace_columns(), p.name, meta))
        files[f"traces/{p.name}"] = p
    files["metrics.csv"] = atomic_write_text(out / "metrics.csv", result.to_csv())
    files["metrics.md"] = atomic_write_text(out / "metrics.md", result.to_markdown())
    figures = []
    if figure:
        files["positioning.png"] = out / "positioning.png"
        result.plot(files["positioning.png"], measured=meas)
        figures.append(files["positioning.png"])
    wall = time.time() - started
    result = replace(result, wall_time=wall)
    src = Path(machine_file) if machine_file is not None else Path(machine.source) if machine.source else None
    src = src if src is not None and src.is_file() else None
    facts = {
        "study": "positioning (`feeddrive.studies.positioning.run_positioning_study`)",
        "machine": f"`{machine.name}` ({machine.source})",
        "machine file": (f"`{src}` (sha256 `{hashlib.sha256(src.read_bytes()).hexdigest()[:16]}`)"
                         if src else "(built in Python)"),
        "machine digest": f"`{machine.digest()}`",
        "package version": f"feeddrive {__version__}",
        "model variant": variant,
        "pose": pose.label(),
        "moves": f"Y {y_move[0]:g} -> {y_move[1]:g} m, A {a_deg[0]:g} -> {a_deg[1]:g} deg",
        "transition time": f"{plan.t_T:.6g} s ({plan.t_T_source})",
        "rest before / after the move": f"{plan.t_S:g} s / {t_settle:g} s",
        "settling bands": f"Y {tol['Y']:g} m, A {tol['A']:.6g} rad",
        "date (UTC)": datetime.fromtimestamp(started, timezone.utc).replace(microsecond=0).isoformat(),
        "wall time": f"{wall:.1f} s",
        "executor": "serial (this process)",
    }
    if simulation:
        facts["simulation options"] = ", ".join(f"{k} = {v!r}" for k, v in dict(simulation).items())
    if command:
        facts["command"] = f"`{command}`"
    summary = {"summary": result.summary(), **result.figures()}
    summary.pop("metrics")
    report_files = [p for k, p in files.items() if k != "positioning.png"]
    files.update(write_run_report(out, title="Positioning study (seed Fig. 5)", facts=facts,
                                  summary=summary, figures=figures, files=report_files))
    # report.md: append the metrics table; summary.json: the full figures (metrics included)
    report = files["report.md"]
    text = report.read_text()
    text += ("\n## Metrics\n\nMeasured at the direct measuring systems (Y: mean of the linear scales, "
             "A: mean of the rotary encoders) and at the workpiece centre point (WCP, |deviation from "
             "the nominal path|). FE = following error (reference - actual) from the move start; "
             "standstill rows: deviation from the rest position.\n\n" + result.to_markdown())
    if deviations:
        text += "\n## Measured traces\n\n| panel | file | column | variant | RMS | max | mean |\n|:---|:---|:---|:---|---:|---:|---:|\n"
        for panel, d in deviations.items():
            text += (f"| {panel} | {d['file']} | {d['column']} | {d['variant']} | {d['rms']:.4g} | "
                     f"{d['max_abs']:.4g} | {d['mean']:.4g} |\n")
    atomic_write_text(report, text)
    data = json.loads(files["summary.json"].read_text())
    data["summary"] = {"summary": result.summary(), **result.figures()}
    atomic_write_json(files["summary.json"], data)
    return replace(result, files=files)


# --------------------------------------------------------------------- parameter study ---
#: Settings of :func:`positioning_case` and their defaults.
POSITIONING_CASE_SETTINGS: Mapping[str, Any] = {
    "variant": "rigid", "y_move": (0.0, 0.1), "a_move_deg": (0.0, 30.0), "scenarios": ("joint",),
    "feedforwards": ("scurve_standard", "poly_exact", "poly_exact_aligned"), "t_T": None,
    "t_settle": 0.3, "t_pre": 0.2, "tolerance": None, "axes": ("Y", "A", "WCP"),
}


def positioning_case(machine, settings: Mapping[str, Any]) -> dict[str, float]:
    """Positioning metrics of one machine for parameter studies (registry name ``positioning``).

    Parameters
    ----------
    machine : feeddrive.Machine
    settings : dict
        Keywords of :func:`run_positioning_study` (``variant``, ``y_move``, ``a_move_deg``,
        ``scenarios`` (default ``("joint",)``), ``feedforwards``, ``t_T``, ``t_settle``,
        ``t_pre``, ``tolerance``) and ``axes`` (rows to report, default Y, A, WCP).

    Returns
    -------
    dict
        ``"<scenario>.<feedforward>.<axis>.<metric>"`` for :data:`METRIC_FIELDS` (SI units; a
        :class:`~feeddrive.undefined.Undefined` where a metric does not apply or the axis did not
        settle, with the reason) and ``"t_T"`` (s).
    """
    unknown = sorted(set(settings) - set(POSITIONING_CASE_SETTINGS))
    if unknown:
        raise ValueError(f"positioning: unknown setting {unknown[0]!r}; expected one of: "
                         f"{', '.join(POSITIONING_CASE_SETTINGS)}")
    kw = {**POSITIONING_CASE_SETTINGS, **settings}
    axes = tuple(kw.pop("axes"))
    for a in axes:
        if a not in ("Y", "A", "WCP"):
            raise ValueError(f"positioning: settings.axes: unknown axis {a!r}; expected Y, A, WCP")
    for k in ("y_move", "a_move_deg", "scenarios", "feedforwards"):
        kw[k] = tuple(kw[k])
    res = run_positioning_study(machine, None, **kw)
    out: dict[str, float] = {"t_T": res.plan.t_T}
    for r in res.rows:
        if r["axis"] in axes:
            for m in METRIC_FIELDS:
                out[f"{r['scenario']}.{r['feedforward']}.{r['axis']}.{m}"] = r[m]
    return out
