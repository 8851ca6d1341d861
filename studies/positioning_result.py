"""The result of the positioning study (paper Fig. 5): the metrics table, its text forms, the
summary, the four-panel figure. Computed by :mod:`feeddrive.studies.positioning`, written by
:mod:`feeddrive.studies.positioning_report` (:meth:`PositioningStudyResult.save`).
"""
from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._util.deprecation import renamed
from ..simulation.moves import DISPLAY_UNITS as _DISPLAY, MovePlan, MoveRun

#: The four panels of paper Fig. 5: panel -> (scenario, axis).
PANELS: Mapping[str, tuple[str, str]] = {"a": ("joint", "Y"), "b": ("joint", "A"),
                                         "c": ("a_only", "Y"), "d": ("y_only", "A")}

__all__ = ["PANELS", "PositioningStudyResult"]


def _largest_share(row) -> str:
    """The largest estimated error of the row's estimated metrics, in % of the figure."""
    from ..simulation.moves.estimate import ESTIMATED_METRICS

    shares = [abs(row[f"estimated_error_{k}"] / row[m]) for k, m in ESTIMATED_METRICS.items()
              if isinstance(row[m], float) and row[m] and isinstance(row[f"estimated_error_{k}"], float)]
    return f"{100 * max(shares):.2g}" if shares else ""

@dataclass(frozen=True, eq=False)
class PositioningStudyResult:
    """Result of :func:`run_positioning_study`; unpacks as ``rows, runs = result``.

    Attributes
    ----------
    machine_name : str
    model : str
        The model kind, ``"rigid"`` or ``"flexible"`` (``model_variant``: its former name, deprecated).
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
    machine : feeddrive.Machine or None
        The machine of the study (its digest, source and design model for the files).
    run_settings : dict
        What the files record beyond the table: ``tolerance`` (the settling bands), ``t_settle``
        (s), ``simulation`` (engine options), ``command``, ``machine_file``, ``started``
        (``time.time()`` at the start), ``traces`` (panel -> (MeasuredTrace, column), overlaid).
    """
    machine_name: str
    model: str
    pose: Any
    plan: MovePlan
    runs: Mapping[tuple, MoveRun]
    rows: tuple
    measured: Mapping[str, Any] = field(default_factory=dict)
    wall_time: float = 0.0
    files: Mapping[str, Path] = field(default_factory=dict)
    failed: Mapping[tuple, str] = field(default_factory=dict)
    machine: Any = None
    run_settings: Mapping[str, Any] = field(default_factory=dict)
    model_variant = renamed("model")

    def __iter__(self):
        return iter((self.rows, self.runs))

    @property
    def flagged(self) -> dict[tuple, str]:
        """The metric rows that carry a finding (:data:`feeddrive.simulation.moves.result.FLAGS`:
        ``unstable``, ``saturated``): (scenario, variant name, axis) -> its ``flags``."""
        return {(r["scenario"], r["feedforward"], r["axis"]): r["flags"] for r in self.rows if r.get("flags")}

    def flag_lines(self) -> list[str]:
        """One line per flagged row: what it is and the figure that flagged it."""
        from ..simulation.moves.result import SATURATED_SHARE, UNSTABLE_FINAL_SHARE

        out = []
        for (sc, vn, axis), flags in self.flagged.items():
            sc_, unit = _DISPLAY[axis]
            for f in flags.split(";"):
                if f == "unstable":
                    why = (f"it ends {self.metric(sc, vn, axis, 'final_error') * sc_:.4g} {unit} off its target, "
                           f"more than {UNSTABLE_FINAL_SHARE:.0%} of its travel")
                else:
                    why = (f"its torque sits at its limit for {self.metric(sc, vn, axis, 'saturated_fraction'):.0%} "
                           f"of the move, more than {SATURATED_SHARE:.0%}")
                out.append(f"run {sc}/{vn}, axis {axis}: {f}: {why}")
        return out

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

    def error_lines(self) -> list[str]:
        """One line per metric whose estimated error (the fast engine's, :mod:`feeddrive.simulation.
        moves.estimate`) exceeds its tolerance: the run, the metric, its estimate and the tolerance."""
        from ..simulation.moves.estimate import flagged_metrics

        out = []
        for (sc, vn), run in self.runs.items():
            if run.estimate is None:
                continue
            rows = [r for r in self.rows if (r["scenario"], r["feedforward"]) == (sc, vn)]
            out += [f"run {sc}/{vn}, {line}" for line in flagged_metrics(rows, run.estimate)]
        return out

    def to_csv(self) -> str:
        """The metrics table as CSV text (SI units, shortest round-tripping floats)."""
        cols = list(self.rows[0]) if self.rows else []
        lines = [",".join(cols)]
        for r in self.rows:
            lines.append(",".join(repr(float(r[c])) if isinstance(r[c], float) else str(r[c]) for c in cols))
        return "\n".join(lines) + "\n"

    def to_markdown(self) -> str:
        """The metrics table in display units (um for Y and WCP, arcsec for A; ms)."""
        estimated = bool(self.rows) and "error_flag" in self.rows[0]
        head = ["scenario", "feedforward", "axis", "peak FE", "RMS FE", "overshoot", "residual",
                "settling (ms)", "final", "peak disturbance", "peak torque / limit", "time at limit", "flags"]
        if estimated:  # the fast engine's error estimate: the largest of peak, RMS, residual in %
            head += ["estimated error (%)", "error flag"]
        lines = ["| " + " | ".join(head) + " |", "|:---|:---|:---|" + "---:|" * (len(head) - 3)]

        def f(v, scale=1.0):
            return "" if not isinstance(v, float) or math.isnan(v) else "inf" if math.isinf(v) else f"{v * scale:.4g}"
        for r in self.rows:
            sc, unit = _DISPLAY[r["axis"]]
            cells = [r["scenario"], r["feedforward"], f"{r['axis']} ({unit})"]
            cells += [f(r[k], sc) for k in ("peak_following_error", "rms_following_error", "overshoot",
                                             "residual_amplitude")]
            cells += [f(r["settling_time"], 1e3), f(r["final_error"], sc), f(r["peak_disturbance"], sc),
                      f(r["peak_torque_ratio"]), f(r["saturated_fraction"]), r.get("flags", "")]
            if estimated:
                cells += [_largest_share(r), r["error_flag"].replace(";", ", ")]
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines) + "\n"

    def summary(self) -> dict[str, Any]:
        """JSON-ready: the move (machine, model, engine, pose, moves, transition time and its
        limit ratios), the metrics table (``metrics``: its rows, SI units), the measured traces'
        deviations, the failed runs and the timings (the ``summary`` of ``summary.json``)."""
        p = self.plan

        def clean(v):
            return v if not isinstance(v, float) or math.isfinite(v) else (None if math.isnan(v) else str(v))
        out = {
            "machine": self.machine_name, "model": self.model, "engine": self.engine,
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
            "flagged": self.flag_lines(),
        }
        est = self.run_settings.get("error_estimate")
        if est is not None and est.active:
            first = next((r.estimate for r in self.runs.values() if r.estimate is not None), None)
            out["error_estimate"] = {"mode": est.mode, "tolerance": est.tolerance,
                                     "method": first.summary()["method"] if first is not None else None,
                                     "reported_substeps": {f"{s}/{v}": r.estimate.substeps
                                                           for (s, v), r in self.runs.items() if r.estimate is not None},
                                     "flagged": self.error_lines()}
        if self.machine is not None:
            from ..config.design_model import describe, override_table

            out["design_model"] = {"source": describe(self.machine),
                                   "overrides": {r["key"]: {"value": r["value"], "derived": r["derived"]}
                                                 for r in override_table(self.machine)}}
        return out

    def figures(self) -> dict[str, Any]:
        """Deprecated name of :meth:`summary`."""
        import warnings

        warnings.warn("PositioningStudyResult.figures() is deprecated: use summary()", DeprecationWarning, stacklevel=2)
        return self.summary()

    @property
    def engine(self) -> str:
        """The engine of the runs (one for all)."""
        return next(iter(self.runs.values())).engine if self.runs else ""

    def to_pandas(self):
        """The metrics table as a :class:`pandas.DataFrame` (one row per scenario, feedforward and
        metrics row, SI units; undefined metrics NaN)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("PositioningStudyResult.to_pandas needs pandas (pip install pandas)") from None
        return pd.DataFrame([{k: (float(v) if isinstance(v, float) else v) for k, v in r.items()} for r in self.rows])

    def __str__(self) -> str:
        """A few lines: the move, and per panel of paper Fig. 5 the peak error of each variant."""
        p = self.plan
        lines = [f"{self.machine_name} ({self.model} model, engine {self.engine}): Y {p.y_move[0]:g} -> {p.y_move[1]:g} m, "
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
        if "joint" in self.scenarios:
            parts = []
            for v in self.variants:
                if ("joint", v) in self.failed:
                    continue
                try:
                    parts.append(f"{v} {self.metric('joint', v, 'WCP_dynamic', 'peak_following_error') * 1e6:.3g} um")
                except KeyError:  # the rows were restricted to other axes
                    break
            if parts:
                lines.append("  (WCP) joint, workpiece centre point: peak dynamic deviation " + "; ".join(parts))
        lines += [f"  flagged: {line}" for line in self.flag_lines()]
        return "\n".join(lines)

    def plot(self, ax=None, *, measured: Mapping[str, Any] | None = None):
        """Four panels like paper Fig. 5: the following error over time from the move start, one
        line per variant; the ablations (variants without time alignment, whose error is the
        setpoint's lead: ``poly_exact_untimed``) in a strip of their own scale below each panel,
        so that the compared variants keep theirs.

        Parameters
        ----------
        ax : sequence of matplotlib Axes, optional
            The panels a, b, c, d (four axes; the ablations are then left out) or the panels and
            then their strips (eight). None: a new pyplot figure.
        measured : mapping panel -> (MeasuredTrace, column), optional
            Measured traces to overlay (dashed black); default: those of the study.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from .._util.atomicio import new_figure
        from ..analysis.deviation import overlay_trace
        from ..simulation.moves.figure import draw_errors, split_ablations

        measured = self.run_settings.get("traces", {}) if measured is None else measured
        has_ablation = any(split_ablations(list(self.runs.values()))[1])
        if ax is None:
            fig = new_figure(False, figsize=(11, 9.5 if has_ablation else 7.5), layout="constrained")
            if has_ablation:
                grid = fig.add_gridspec(4, 2, height_ratios=[3, 1, 3, 1])
                panels = [fig.add_subplot(grid[2 * (i // 2), i % 2]) for i in range(4)]
                strips = [fig.add_subplot(grid[2 * (i // 2) + 1, i % 2], sharex=panels[i]) for i in range(4)]
            else:
                panels, strips = list(fig.subplots(2, 2, sharex=True).flat), [None] * 4
        else:
            axes = list(np.atleast_1d(ax).ravel()) if not isinstance(ax, (list, tuple)) else list(ax)
            if len(axes) not in (4, 8):
                raise ValueError(f"ax: expected four axes (panels a-d) or eight (and their strips), got {len(axes)}")
            panels, strips = axes[:4], (axes[4:] if len(axes) == 8 else [None] * 4)
            fig = panels[0].figure
        titles = {"a": "(a) joint move: Y", "b": "(b) joint move: A", "c": "(c) A moves: Y",
                  "d": "(d) Y moves: A"}
        for a, strip, (panel, (scn, axis)) in zip(panels, strips, PANELS.items()):
            a.set_title(titles[panel], fontsize=10)
            compared, ablations = split_ablations([r for (s, _), r in self.runs.items() if s == scn])
            if not compared:
                a.text(0.5, 0.5, "scenario not run", ha="center", va="center", transform=a.transAxes)
                continue
            draw_errors(a, compared, axis)
            if measured and panel in measured:
                trace, column = measured[panel]
                overlay_trace(a, trace, column, scale=_DISPLAY[axis][0], label=f"measured {trace.name}")
            if strip is not None and ablations:
                draw_errors(strip, ablations, axis, color="C7")
                strip.set_ylabel(f"ablation ({_DISPLAY[axis][1]})", fontsize=8)
            elif strip is not None:
                strip.set_visible(False)
        for a, strip in zip(panels[2:], strips[2:]):
            (strip if strip is not None and strip.get_visible() else a).set_xlabel("t - t_S (s)")
        legend = {}                                   # one legend for the figure: the variants of every panel
        for a in [*panels, *(s for s in strips if s is not None)]:
            for handle, label in zip(*a.get_legend_handles_labels()):
                legend.setdefault(label, handle)
        if legend:
            fig.legend(list(legend.values()), list(legend), loc="outside lower center", ncol=min(3, len(legend)),
                       fontsize=8, frameon=False)
        p = self.plan
        fig.suptitle(f"{self.machine_name} ({self.model}): Y {p.y_move[0]:g} -> {p.y_move[1]:g} m, "
                     f"A {math.degrees(p.a_move[0]):g} -> {math.degrees(p.a_move[1]):g} deg, t_T = {p.t_T:.3f} s",
                     fontsize=11)
        return fig

    def save(self, out_dir: str | os.PathLike, *, figure: bool = True) -> dict[str, Path]:
        """Write the study's files into ``out_dir``: ``positioning.png`` (unless ``figure`` is
        false), ``metrics.csv``, ``metrics.md``, ``traces/<scenario>_<variant>.csv``,
        ``summary.json`` and ``report.md`` (:func:`~feeddrive.studies.positioning_report.
        write_positioning_study`). Returns the paths by name."""
        from .positioning_report import write_positioning_study

        return write_positioning_study(self, out_dir, figure=figure)
