"""Positioning study (paper Fig. 5): rest-to-rest moves of Y and A on the machine model.

For one machine, one pose and one move of each axis, the study simulates the closed-loop machine
(:mod:`feeddrive.mbs_models`, rigid or flexible, with the sampled controller bank of
:mod:`feeddrive.control`) in three *scenarios*

* ``"joint"``  -- Y and A move together: the Y response (paper Fig. 5 a) and the A response (b);
* ``"a_only"`` -- only A moves: the Y response, the cross-axis disturbance of Y (c);
* ``"y_only"`` -- only Y moves: the A response, the cross-axis disturbance of A (d);

each with several *feedforward variants* (:data:`FEEDFORWARD_VARIANTS`, or :class:`MoveVariant`):

* ``"scurve_standard"`` -- jerk-limited s-curve with the standard NC feedforward, the paper's reference;
* ``"poly_exact"`` -- polynomial trajectory (paper eq. 8) with the exact feedforward, with the
  same setpoint timing rule: the paper's method;
* ``"poly_structural"`` -- aimed at the workpiece centre point: a blended-trapezoid trajectory
  (lower peak acceleration, so less quasi-static deflection) with the exact feedforward and axis
  commands shifted by the flexible model's deflection along the path; its parts alone are
  ``"trapezoid_exact"`` and ``"poly_deflection"``;
* ``"poly_exact_untimed"`` -- an ablation: the same setpoints of one instant, untimed;

(:mod:`feeddrive.simulation.moves` describes them); the default set is
:data:`~feeddrive.simulation.moves.DEFAULT_FEEDFORWARDS`.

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
* A: the mean of the rotary encoders of the driven bridge sides (``encoder:left|right``: both on
  a machine driven at both ends, the driven end's on a machine driven at one), rad;
* a drive on its motor encoder (``position_feedback = "motor"``) is measured there instead (angle
  / motor_per_load, less its follow-up offset): the following error its own loop sees
  (:mod:`feeddrive.simulation.moves`); the load's deviation from it is in the WCP rows;
* WCP: the workpiece centre point (centre of the clamping face, ``wcp:y|z``) against its nominal
  path, the start point carried along the planned Y travel and A rotation (m). This is where the
  tool acts, so it is reported for every run; it includes canting and, in the flexible variant,
  the deformation of slide and bridge. The deviation is reported whole (``WCP``) and split
  (``WCP_static``: the machine at rest at each reference pose against the nominal point, the
  pose-dependent sag; ``WCP_dynamic``: the deviation vector less the static one, what the motion
  adds; :mod:`feeddrive.simulation.static_path`).

The *reference* of an axis is its planned trajectory delayed by the setpoint transmission
(``sampling.setpoint_delay`` position cycles): that delay is common to all axes and variants and
does not distort the path. The *following error* is reference minus actual; for an axis at
standstill it is its deviation from the rest position (the cross-axis disturbance). A variant
without time alignment runs *ahead* of this reference by about the position measurement delay
(its position loop compares the setpoint with a measurement one cycle old): a negative following
error of about ``-v T_p`` during the move. Metrics are
taken from the start of the move ``t_S`` to the end of the record; the end of the move is
``t_E = t_S + t_T + setpoint delay``.

Before the move the machine rests ``t_pre`` seconds (default
:data:`feeddrive.simulation.moves.DEFAULT_T_PRE`): the model starts in its static equilibrium
with the main-sub tension established and the motors turned so that the direct measuring systems
read the pose exactly, the controllers in the steady state of its holding torques (no transient).

The study is split by concern: this module computes, :mod:`feeddrive.studies.positioning_result`
holds the result (tables, summary, figure), :mod:`feeddrive.studies.positioning_report` writes.
Outputs (``out_dir``): ``positioning.png`` (four panels like paper Fig. 5: following error over
time relative to the move start, one line per variant), ``metrics.csv`` and ``metrics.md`` (one
row per scenario, variant and measured axis), ``traces/<scenario>_<variant>.csv`` (the signals
in the trace format of :mod:`feeddrive.analysis.measurements`), ``summary.json`` and
``report.md`` (:func:`feeddrive.parameter_study.report.write_run_report`), all written atomically.
"""
from __future__ import annotations

import math
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

from .._util.phases import phase
from ..simulation.moves import (DEFAULT_A_MOVE_DEG, DEFAULT_FEEDFORWARDS, DEFAULT_T_PRE, DEFAULT_Y_MOVE,
                                FEEDFORWARD_VARIANTS, METRIC_AXES, METRIC_FIELDS, SCENARIOS,
                                MovePlan, MoveRun, MoveVariant, checked_number as _finite,
                                checked_pair as _pair, plan_moves, simulate_move, variant_of as _variant)
from .positioning_result import PANELS, PositioningStudyResult
from .._util.output_folder import output_writer

__all__ = ["MoveVariant", "FEEDFORWARD_VARIANTS", "DEFAULT_FEEDFORWARDS", "SCENARIOS", "PANELS", "METRIC_FIELDS",
           "MovePlan", "MoveRun", "PositioningStudyResult", "plan_moves", "simulate_move",
           "run_positioning_study", "positioning_case", "POSITIONING_CASE_SETTINGS"]

# ------------------------------------------------------------------------------- study ---
def _tolerances(tolerance) -> dict[str, float]:
    from ..analysis.metrics import tolerance_for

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
    from ..analysis.measurements import read_trace_csv

    out = {}
    for panel, src in dict(measured or {}).items():
        if panel not in PANELS:
            raise ValueError(f"measured: unknown panel {panel!r}; expected one of {', '.join(PANELS)} "
                             "(paper Fig. 5: a joint/Y, b joint/A, c A moves/Y, d Y moves/A)")
        trace = read_trace_csv(src) if isinstance(src, (str, os.PathLike)) else src
        axis = PANELS[panel][1]
        col = next((c for c in _MEASURED_COLUMNS[axis] if c in trace.signals), None)
        if col is None:
            raise ValueError(f"measured[{panel!r}] ({trace.name}): expected a column "
                             f"{' or '.join(_MEASURED_COLUMNS[axis])}; columns: {', '.join(trace.names)}")
        out[panel] = (trace, col)
    return out


@output_writer("out_dir")
def run_positioning_study(machine, out_dir=None, *, model: str = "rigid", pose=None,
                          y_move=DEFAULT_Y_MOVE, a_move_deg=DEFAULT_A_MOVE_DEG,
                          scenarios: Sequence[str] = ("joint", "a_only", "y_only"),
                          feedforwards: Sequence[str | MoveVariant] = DEFAULT_FEEDFORWARDS,
                          t_T: float | None = None, t_settle: float = 0.3, t_pre: float = DEFAULT_T_PRE,
                          tolerance: Mapping[str, float] | None = None,
                          measured: Mapping[str, Any] | None = None, measured_variant: str | None = None,
                          sample_time: float = 2.5e-4, figure: bool = True,
                          command: str | None = None,
                          machine_file: str | os.PathLike | None = None,
                          simulation: Mapping[str, Any] | None = None,
                          engine: str = "exudyn", keep_contact: bool = False, error_estimate: str | None = None,
                          error_tolerance: float | None = None) -> PositioningStudyResult:
    """Positioning study of paper Fig. 5 (module docstring).

    Parameters
    ----------
    machine : feeddrive.Machine
    out_dir : path-like, optional
        Output folder; None: write nothing.
    model : {"rigid", "flexible"}
        The model kind.
    pose : Pose, optional
        Start pose; default ``Pose(y=y_move[0], a_deg=a_move_deg[0])``; if given it must equal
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
        Rest before the move, s.
    tolerance : mapping, optional
        Settling bands ``{"Y": m, "A": rad}``; default 1 um and 1 arcsec
        (:func:`feeddrive.analysis.metrics.tolerance_for`); the WCP uses Y's.
    measured : mapping panel -> path or MeasuredTrace, optional
        Measured traces for the panels ``"a"``..``"d"`` (:data:`PANELS`), in the trace format of
        :mod:`feeddrive.analysis.measurements`, time 0 at the start of the move, with a column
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
        Options of the engine for every run (:func:`feeddrive.simulation.engines.run_engine`;
        for ``exudyn`` solver settings such as ``spectral_radius`` or ``modified_newton``).
    engine : str
        The engine of every run (:data:`feeddrive.simulation.engines.ENGINES`), recorded in the
        report and the summary.
    keep_contact : bool
        Optimise the default ``t_T`` also so that both meshes of every A main-sub side stay in
        contact (:func:`plan_moves`).
    error_estimate : {"off", "mark", "refine", "refuse"} or ErrorEstimate or None
        The fast engine's error estimate of every figure (:mod:`feeddrive.simulation.moves.estimate`:
        the run again at twice the plant substeps, Richardson's rule); None: ``"mark"`` on the fast
        engine, ``"off"`` on the others. The metric rows then carry ``estimated_error_peak``,
        ``estimated_error_rms``, ``estimated_error_residual`` and ``error_flag``; ``"refine"``
        reports a flagged run at finer steps, ``"refuse"`` lists it among the failed runs with the
        metric, its estimate and the tolerance.
    error_tolerance : float or None
        The estimate's tolerance, share of the figure (default: the estimate's, 0.02); its floor is
        :data:`~feeddrive.simulation.moves.estimate.ALLOWANCE_SHARE` of the s-curve's figure of the
        same scenario and axis when ``scurve_standard`` is run (it runs first then).

    Returns
    -------
    PositioningStudyResult
    """
    kind = model  # the model kind ("rigid" | "flexible")
    from ..config.pose import Pose
    from ..analysis.deviation import trace_deviation

    from ..control.errors import SynchronismError
    from ..simulation.engines import check_engine
    from ..simulation.result import SimulationError

    started = time.time()
    if kind not in ("rigid", "flexible"):
        raise ValueError(f"model: expected 'rigid' or 'flexible', got {kind!r}")
    check_engine(engine)
    y_move = _pair("y_move", y_move)
    a_deg = _pair("a_move_deg", a_move_deg)
    a_move = (math.radians(a_deg[0]), math.radians(a_deg[1]))
    start = Pose.from_radians(y_move[0], a_move[0])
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
    from ..simulation.moves.estimate import error_estimate_of

    estimate = error_estimate_of(error_estimate, engine)
    if error_tolerance is not None:
        estimate = replace(estimate, tolerance=_finite("error_tolerance", error_tolerance, positive=True))
    s = machine.sampling
    t_settle = _finite("t_settle", t_settle, positive=True)
    if t_settle <= s.setpoint_delay * s.position_cycle + 2 * sample_time:
        raise ValueError(f"t_settle = {t_settle:g} s: expected more than the setpoint delay "
                         f"({s.setpoint_delay * s.position_cycle:g} s)")
    sample_time = _finite("sample_time", sample_time, positive=True)
    meas = _read_measured(measured)
    still = {ax for ax, (start, end) in (("Y", y_move), ("A", a_move)) if start == end}
    for sc in scenarios:
        moving = SCENARIOS[sc]
        if still & set(moving):
            ax = "Y" if "Y" in still & set(moving) else "A"
            fits = [k for k, axes in SCENARIOS.items() if axes and not still & set(axes)]
            raise ValueError(f"scenario {sc!r} moves {' and '.join(moving)}, but the move of {ax} has zero length: "
                             f"give a move of {ax}" + (f", or only the scenarios {', '.join(fits)}" if fits else ""))
    plan = plan_moves(machine, y_move, a_move, t_T=t_T, t_pre=t_pre, keep_contact=keep_contact)

    from ..simulation.rest_model import rest_model
    from ..simulation.static_path import static_path

    # the machine at rest at the pose as the engine starts from it (the fast engine: its own rest)
    model = rest_model(machine, pose, model=kind, engine=engine,
                       fast_settings=dict(simulation or {}).get("fast_settings"))
    centre = model.rest_axis_centre
    runs: dict[tuple, MoveRun] = {}
    rows: list[dict] = []
    failed: dict[tuple, str] = {}
    for sc in scenarios:
        mv = plan.moves(sc)
        static = static_path(machine, model, mv["Y"], mv["A"], engine=engine, simulation=simulation)
        # with the estimate the s-curve runs first: its figures are the floor of the others' tolerance
        for v in sorted(variants, key=lambda v: not (estimate.active and v.name == "scurve_standard")):
            try:
                run = simulate_move(machine, model, plan, sc, v, t_settle=t_settle, sample_time=sample_time,
                                    axis_centre=centre, engine=engine, simulation=simulation, static=static,
                                    error_estimate=_with_allowance(estimate, runs.get((sc, "scurve_standard")),
                                                                   machine, tol))
            except (SimulationError, SynchronismError) as exc:
                # one run that diverges or trips the supervision does not take the others with it
                failed[(sc, v.name)] = " ".join(str(exc).split())
                continue
            runs[(sc, v.name)] = run
        for v in variants:
            if (sc, v.name) in runs:
                with phase("metrics"):
                    rows.extend(runs[(sc, v.name)].metrics(machine, tol, METRIC_AXES))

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
            if (scn, mv) not in runs:
                continue                     # that run failed: reported below, nothing to compare
            r = runs[(scn, mv)]
            x = r.error(axis) if col.startswith("following_error") else r.actual[axis]
            d = trace_deviation(trace, col, r.t - r.t_S, x)
            deviations[panel] = {"file": trace.name, "column": col, "feedforward": mv, **d.as_dict()}

    runs = {k: runs[k] for sc in scenarios for k in [(sc, v.name) for v in variants] if k in runs}
    run_settings = {"error_estimate": estimate, "tolerance": tol, "t_settle": t_settle,
                    "simulation": dict(simulation or {}), "command": command,
                    "machine_file": machine_file, "started": started, "traces": meas}
    result = PositioningStudyResult(machine.name, kind, pose, plan, runs, tuple(rows), deviations,
                                    time.time() - started, failed=failed, machine=machine, run_settings=run_settings)
    return result if out_dir is None else replace(result, files=result.save(out_dir, figure=figure))


def _with_allowance(estimate, scurve, machine, tol):
    """``estimate`` with the floor of its tolerance from the s-curve's run ``scurve`` of the same
    scenario (None: none): :data:`~feeddrive.simulation.moves.estimate.ALLOWANCE_SHARE` of its
    figure per metric row and estimated metric."""
    from ..simulation.moves.estimate import ALLOWANCE_SHARE, ESTIMATED_METRICS

    if not estimate.active or scurve is None:
        return estimate
    allowance = {(r["axis"], m): ALLOWANCE_SHARE * abs(r[m]) for r in scurve.metrics(machine, tol, METRIC_AXES)
                 for m in ESTIMATED_METRICS.values() if isinstance(r[m], float) and math.isfinite(r[m])}
    return replace(estimate, allowance=allowance)


# --------------------------------------------------------------------- parameter study ---
#: Settings of :func:`positioning_case` and their defaults.
POSITIONING_CASE_SETTINGS: Mapping[str, Any] = {
    "model": "rigid", "engine": "exudyn", "y_move": DEFAULT_Y_MOVE, "a_move_deg": DEFAULT_A_MOVE_DEG, "scenarios": ("joint",),
    "feedforwards": DEFAULT_FEEDFORWARDS, "t_T": None,
    "t_settle": 0.3, "t_pre": DEFAULT_T_PRE, "tolerance": None, "axes": ("Y", "A", "WCP"), "keep_contact": False,
}


def positioning_case(machine, settings: Mapping[str, Any]) -> dict[str, float]:
    """Positioning metrics of one machine for parameter studies (registry name ``positioning``).

    Parameters
    ----------
    machine : feeddrive.Machine
    settings : dict
        Keywords of :func:`run_positioning_study` (``model``, ``engine``, ``y_move``, ``a_move_deg``,
        ``scenarios`` (default ``("joint",)``), ``feedforwards``, ``t_T``, ``t_settle``,
        ``t_pre``, ``tolerance``, ``keep_contact``) and ``axes`` (rows to report, of :data:`METRIC_AXES`; default Y, A,
        WCP).

    Returns
    -------
    dict
        ``"<scenario>.<feedforward>.<axis>.<metric>"`` for :data:`METRIC_FIELDS` (SI units; a
        :class:`~feeddrive._util.undefined.Undefined` where a metric does not apply or the axis did not
        settle, with the reason) and ``"t_T"`` (s).
    """
    from ..parameter_study.settings import study_settings

    kw = study_settings("positioning", settings, POSITIONING_CASE_SETTINGS)
    axes = tuple(kw.pop("axes"))
    for a in axes:
        if a not in METRIC_AXES:
            raise ValueError(f"positioning: settings.axes: unknown axis {a!r}; expected one of {', '.join(METRIC_AXES)}")
    for k in ("y_move", "a_move_deg", "scenarios", "feedforwards"):
        kw[k] = tuple(kw[k])
    res = run_positioning_study(machine, None, error_estimate="off", **kw)
    if res.failed:
        raise RuntimeError("positioning: " + "; ".join(f"{sc}/{vn} failed: {msg}" for (sc, vn), msg in res.failed.items()))
    out: dict[str, float] = {"t_T": res.plan.t_T}
    for r in res.rows:
        if r["axis"] in axes:
            for m in METRIC_FIELDS:
                out[f"{r['scenario']}.{r['feedforward']}.{r['axis']}.{m}"] = r[m]
    return out
