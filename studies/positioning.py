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
* A: the mean of the rotary encoders of the bridge sides (``encoder:left|right``), rad;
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

Before the move the machine rests ``t_pre`` seconds: the model starts in its static equilibrium
with the motors turned so that the direct measuring systems read the pose exactly (no sag
transient), the main-sub tension is brought in by its prefilter during that time.

Outputs (``out_dir``): ``positioning.png`` (four panels like paper Fig. 5: following error over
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


from ..atomicio import atomic_save_figure, atomic_write_json, atomic_write_text
from ..simulation.moves import (DEFAULT_FEEDFORWARDS, DISPLAY_UNITS as _DISPLAY, FEEDFORWARD_VARIANTS, METRIC_AXES,
                                METRIC_FIELDS, SCENARIOS,
                                MovePlan, MoveRun, MoveVariant, checked_number as _finite,
                                checked_pair as _pair, plan_moves, simulate_move, variant_of as _variant)

#: The four panels of paper Fig. 5: panel -> (scenario, axis).
PANELS: Mapping[str, tuple[str, str]] = {"a": ("joint", "Y"), "b": ("joint", "A"),
                                         "c": ("a_only", "Y"), "d": ("y_only", "A")}

__all__ = ["MoveVariant", "FEEDFORWARD_VARIANTS", "DEFAULT_FEEDFORWARDS", "SCENARIOS", "PANELS", "METRIC_FIELDS",
           "MovePlan", "MoveRun", "PositioningStudyResult", "plan_moves", "simulate_move",
           "run_positioning_study", "positioning_case", "POSITIONING_CASE_SETTINGS"]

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
        The metrics table (one row per scenario, variant and :data:`METRIC_AXES`; fields
        ``scenario, feedforward, axis, role, unit, tolerance`` and :data:`METRIC_FIELDS`).
    measured : dict panel -> dict
        Deviation of the simulation from measured traces (see :func:`run_positioning_study`).
    wall_time : float
        Wall time of the whole study, s.
    files : dict
        Written files by name.
    failed : dict (scenario, variant name) -> str
        Runs that failed (diverged, tripped the synchronism supervision), with the one-line
        reason; the other runs are complete.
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
    failed: Mapping[tuple, str] = field(default_factory=dict)

    def __iter__(self):
        return iter((self.rows, self.runs))

    @property
    def scenarios(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(s for s, _ in [*self.runs, *self.failed]))

    @property
    def variants(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(v for _, v in [*self.runs, *self.failed]))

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
            "machine": self.machine_name, "model": self.model_variant, "engine": self.engine,
            "pose": {"y_m": self.pose.y, "a_deg": math.degrees(self.pose.a)},
            "y_move_m": list(p.y_move), "a_move_deg": [math.degrees(v) for v in p.a_move],
            "t_S_s": p.t_S, "t_T_s": p.t_T, "t_T_source": p.t_T_source,
            "limit_ratios": dict(p.limit_ratios), "scurve_minimum_s": dict(p.scurve_minimum),
            "scenarios": list(self.scenarios), "feedforwards": list(self.variants),
            "wall_time_s": self.wall_time,
            "run_wall_time_s": {f"{s}/{v}": r.wall_time for (s, v), r in self.runs.items()},
            "metrics": [{k: clean(v) for k, v in r.items()} for r in self.rows],
            "measured": {k: dict(v) for k, v in self.measured.items()},
            "failed": {f"{s}/{v}": msg for (s, v), msg in self.failed.items()},
        }

    @property
    def engine(self) -> str:
        """The engine of the runs (one for all)."""
        return next(iter(self.runs.values())).engine if self.runs else ""

    def summary(self) -> str:
        """A few lines: the move, and per panel of paper Fig. 5 the peak error of each variant."""
        p = self.plan
        lines = [f"{self.machine_name} ({self.model_variant} model, engine {self.engine}): Y {p.y_move[0]:g} -> {p.y_move[1]:g} m, "
                 f"A {math.degrees(p.a_move[0]):g} -> {math.degrees(p.a_move[1]):g} deg in t_T = "
                 f"{p.t_T:.4f} s ({p.t_T_source}); wall time {self.wall_time:.1f} s"]
        for panel, (scn, axis) in PANELS.items():
            if scn not in self.scenarios:
                continue
            sc, unit = _DISPLAY[axis]
            parts = []
            for v in self.variants:
                if (scn, v) in self.failed:
                    parts.append(f"{v} failed")
                    continue
                r = self.metric(scn, v, axis, "peak_following_error")
                st = self.metric(scn, v, axis, "settling_time")
                parts.append(f"{v} {r * sc:.3g} {unit} (settled {st * 1e3:.0f} ms)" if math.isfinite(st)
                             else f"{v} {r * sc:.3g} {unit} (not settled)")
            lines.append(f"  ({panel}) {scn}, {axis}: peak error " + "; ".join(parts))
        return "\n".join(lines)

    def plot(self, path: str | os.PathLike | None = None, measured: Mapping[str, Any] | None = None):
        """Four panels like paper Fig. 5: following error over time from the move start.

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
        from ..atomicio import new_figure
        from .measurements import overlay_trace

        fig = new_figure(path is not None, figsize=(11, 7.5), layout="constrained")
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
    from .measurements import read_trace_csv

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


def run_positioning_study(machine, out_dir=None, *, model: str = "rigid", pose=None,
                          y_move=(0.0, 0.1), a_move_deg=(0.0, 30.0),
                          scenarios: Sequence[str] = ("joint", "a_only", "y_only"),
                          feedforwards: Sequence[str | MoveVariant] = DEFAULT_FEEDFORWARDS,
                          t_T: float | None = None, t_settle: float = 0.3, t_pre: float = 0.2,
                          tolerance: Mapping[str, float] | None = None,
                          measured: Mapping[str, Any] | None = None, measured_variant: str | None = None,
                          sample_time: float = 2.5e-4, figure: bool = True,
                          command: str | None = None,
                          machine_file: str | os.PathLike | None = None,
                          simulation: Mapping[str, Any] | None = None,
                          engine: str = "exudyn", keep_contact: bool = False) -> PositioningStudyResult:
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
        Rest before the move, s (the main-sub tension comes in meanwhile).
    tolerance : mapping, optional
        Settling bands ``{"Y": m, "A": rad}``; default 1 um and 1 arcsec
        (:func:`feeddrive.analysis.metrics.tolerance_for`); the WCP uses Y's.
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
        Options of the engine for every run (:func:`feeddrive.simulation.engines.run_engine`;
        for ``exudyn`` solver settings such as ``spectral_radius`` or ``modified_newton``).
    engine : str
        The engine of every run (:data:`feeddrive.simulation.engines.ENGINES`), recorded in the
        report and the summary.
    keep_contact : bool
        Optimise the default ``t_T`` also so that both meshes of every A main-sub side stay in
        contact (:func:`plan_moves`).

    Returns
    -------
    PositioningStudyResult
    """
    variant = model  # the model kind ("rigid" | "flexible")
    from .. import __version__
    from ..pose import Pose
    from .measurements import MeasuredTrace, trace_deviation, write_trace_csv
    from .report import write_run_report

    from ..control.errors import SynchronismError
    from ..simulation.engines import check_engine
    from ..simulation.result import SimulationError

    started = time.time()
    if variant not in ("rigid", "flexible"):
        raise ValueError(f"model: expected 'rigid' or 'flexible', got {variant!r}")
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
    plan = plan_moves(machine, y_move, a_move, t_T=t_T, t_pre=t_pre, keep_contact=keep_contact)

    from ..mbs_models.assembly import build_machine
    from ..simulation.static_path import static_path

    model = build_machine(machine, pose, model=variant)
    centre = model.rest_axis_centre
    runs: dict[tuple, MoveRun] = {}
    rows: list[dict] = []
    failed: dict[tuple, str] = {}
    for sc in scenarios:
        mv = plan.moves(sc)
        static = static_path(machine, model, mv["Y"], mv["A"], engine=engine, simulation=simulation)
        for v in variants:
            try:
                run = simulate_move(machine, model, plan, sc, v, t_settle=t_settle, sample_time=sample_time,
                                    axis_centre=centre, engine=engine, simulation=simulation, static=static)
            except (SimulationError, SynchronismError) as exc:
                # one run that diverges or trips the supervision does not take the others with it
                failed[(sc, v.name)] = " ".join(str(exc).split())
                continue
            runs[(sc, v.name)] = run
            rows.extend(run.metrics(machine, tol, METRIC_AXES))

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

    result = PositioningStudyResult(machine.name, variant, pose, plan, runs, tuple(rows), deviations,
                                    time.time() - started, failed=failed)
    if out_dir is None:
        return result

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, Path] = {}
    for (sc, vn), r in runs.items():
        p = out / "traces" / f"{sc}_{vn}.csv"
        meta = {"scenario": sc, "feedforward": vn, "machine": machine.name, "model": variant, "engine": engine,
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
        "model": variant,
        "engine": engine,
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
    files.update(write_run_report(out, title="Positioning study (paper Fig. 5)", facts=facts,
                                  summary=summary, figures=figures, files=report_files))
    # report.md: append the metrics table; summary.json: the full figures (metrics included)
    report = files["report.md"]
    text = report.read_text()
    text += ("\n## Metrics\n\nMeasured at the direct measuring systems (Y: mean of the linear scales, "
             "A: mean of the rotary encoders) and at the workpiece centre point (WCP, |deviation from "
             "the nominal path|; WCP_static: the machine at rest at each reference pose, WCP_dynamic: the "
             "deviation less its static part). FE = following error (reference - actual) from the move start; "
             "standstill rows: deviation from the rest position.\n\n" + result.to_markdown())
    if failed:
        text += "\n## Failed runs\n\n| scenario | feedforward | reason |\n|:---|:---|:---|\n"
        text += "".join(f"| {sc} | {vn} | {msg} |\n" for (sc, vn), msg in failed.items())
    if deviations:
        text += "\n## Measured traces\n\n| panel | file | column | variant | RMS | max | mean |\n|:---|:---|:---|:---|---:|---:|---:|\n"
        for panel, d in deviations.items():
            text += (f"| {panel} | {d['file']} | {d['column']} | {d['feedforward']} | {d['rms']:.4g} | "
                     f"{d['max_abs']:.4g} | {d['mean']:.4g} |\n")
    atomic_write_text(report, text)
    data = json.loads(files["summary.json"].read_text())
    data["summary"] = {"summary": result.summary(), **result.figures()}
    atomic_write_json(files["summary.json"], data)
    return replace(result, files=files)


# --------------------------------------------------------------------- parameter study ---
#: Settings of :func:`positioning_case` and their defaults.
POSITIONING_CASE_SETTINGS: Mapping[str, Any] = {
    "model": "rigid", "engine": "exudyn", "y_move": (0.0, 0.1), "a_move_deg": (0.0, 30.0), "scenarios": ("joint",),
    "feedforwards": DEFAULT_FEEDFORWARDS, "t_T": None,
    "t_settle": 0.3, "t_pre": 0.2, "tolerance": None, "axes": ("Y", "A", "WCP"), "keep_contact": False,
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
        :class:`~feeddrive.undefined.Undefined` where a metric does not apply or the axis did not
        settle, with the reason) and ``"t_T"`` (s).
    """
    from .settings import study_settings

    kw = study_settings("positioning", settings, POSITIONING_CASE_SETTINGS)
    axes = tuple(kw.pop("axes"))
    for a in axes:
        if a not in METRIC_AXES:
            raise ValueError(f"positioning: settings.axes: unknown axis {a!r}; expected one of {', '.join(METRIC_AXES)}")
    for k in ("y_move", "a_move_deg", "scenarios", "feedforwards"):
        kw[k] = tuple(kw[k])
    res = run_positioning_study(machine, None, **kw)
    if res.failed:
        raise RuntimeError("positioning: " + "; ".join(f"{sc}/{vn} failed: {msg}" for (sc, vn), msg in res.failed.items()))
    out: dict[str, float] = {"t_T": res.plan.t_T}
    for r in res.rows:
        if r["axis"] in axes:
            for m in METRIC_FIELDS:
                out[f"{r['scenario']}.{r['feedforward']}.{r['axis']}.{m}"] = r[m]
    return out
