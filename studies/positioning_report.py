"""Writing the positioning study (paper Fig. 5): traces, metrics table, figure, report and summary,
all atomically. The study computes (:mod:`feeddrive.studies.positioning`), this module writes.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import time
from datetime import datetime, timezone
from pathlib import Path

from .._util.atomicio import atomic_write_json, atomic_write_text

__all__ = ["write_positioning_study", "fig_of"]


def fig_of(result, fig):
    """``result``'s figure (:meth:`PositioningStudyResult.plot`) drawn into the empty figure
    ``fig`` (its panels, and the ablations' strips when the study ran one); returns ``fig``."""
    from ..simulation.moves.figure import split_ablations

    if any(split_ablations(list(result.runs.values()))[1]):
        grid = fig.add_gridspec(4, 2, height_ratios=[3, 1, 3, 1])
        panels = [fig.add_subplot(grid[2 * (i // 2), i % 2]) for i in range(4)]
        axes = panels + [fig.add_subplot(grid[2 * (i // 2) + 1, i % 2], sharex=panels[i]) for i in range(4)]
    else:
        fig.set_size_inches(11, 7.5)
        axes = list(fig.subplots(2, 2, sharex=True).flat)
    return result.plot(axes)


def write_positioning_study(result, out_dir: str | os.PathLike, *,
                            figure: bool = True) -> dict[str, Path]:
    """Write ``result`` into ``out_dir`` (the files of :mod:`feeddrive.studies.positioning`).

    Parameters
    ----------
    result : PositioningStudyResult
        With its ``machine`` (name, source, digest and the design model's source and ``[lumped]``
        overrides for the report) and ``run_settings`` (the settling bands, the time after the
        move, the engine options, the command, the machine file, the start time, the measured
        traces to overlay).
    out_dir : path-like
        Created if missing.
    figure : bool
        Write ``positioning.png``.

    Returns
    -------
    dict
        The written files by name.
    """
    from .._util.output_folder import write_output_folder

    if result.machine is None:
        raise ValueError("write_positioning_study: the result has no machine (run_positioning_study sets it)")
    facts = {"machine": result.machine_name, "machine_digest": result.machine.digest(), "model": result.model,
             "engine": result.engine, "pose": result.pose.label()}
    return write_output_folder(out_dir, lambda out: _write(result, out, figure), facts=facts)


def _write(result, out: Path, figure: bool) -> dict[str, Path]:
    files = _data_files(result, out)
    figures = []
    if figure:
        from .._util.atomicio import atomic_save_figure, new_figure

        fig = new_figure(True, figsize=(11, 9.5), layout="constrained")
        files["positioning.png"] = atomic_save_figure(fig_of(result, fig), out / "positioning.png")
        figures.append(files["positioning.png"])
    from ..parameter_study.report import run_report_files

    summary = {"summary": str(result), **result.summary()}
    summary.pop("metrics")
    report_files = [p for k, p in files.items() if k != "positioning.png"]
    files.update(run_report_files(out, title="Positioning study (paper Fig. 5)", facts=_facts(result),
                                  summary=summary, figures=figures, files=report_files))
    # report.md: append the metrics table; summary.json: the full summary (metrics included)
    report = files["report.md"]
    atomic_write_text(report, report.read_text() + _report_tables(result))
    data = json.loads(files["summary.json"].read_text())
    data["summary"] = {"summary": str(result), **result.summary()}
    atomic_write_json(files["summary.json"], data)
    return files


def _data_files(result, out: Path) -> dict[str, Path]:
    """The traces and the metrics tables."""
    from ..analysis.measurements import MeasuredTrace, write_trace_csv

    files: dict[str, Path] = {}
    for (sc, vn), r in result.runs.items():
        p = out / "traces" / f"{sc}_{vn}.csv"
        meta = {"scenario": sc, "feedforward": vn, "t_S": repr(r.t_S), "t_E": repr(r.t_E)}
        write_trace_csv(p, MeasuredTrace(r.t, r.trace_columns(), p.name, meta))
        files[f"traces/{p.name}"] = p
    files["metrics.csv"] = atomic_write_text(out / "metrics.csv", result.to_csv())
    files["metrics.md"] = atomic_write_text(out / "metrics.md", result.to_markdown())
    return files


def _facts(result) -> dict[str, str]:
    """The facts table of ``report.md``: what was run, on what, when."""
    from .. import __version__
    from ..config.design_model import describe

    machine, settings, plan = result.machine, result.run_settings, result.plan
    tol, simulation, command = settings["tolerance"], settings.get("simulation"), settings.get("command")
    started = settings.get("started", time.time() - result.wall_time)
    machine_file = settings.get("machine_file")
    src = Path(machine_file) if machine_file is not None else Path(machine.source) if machine.source else None
    src = src if src is not None and src.is_file() else None
    a_deg = tuple(math.degrees(v) for v in plan.a_move)
    facts = {
        "study": "positioning (`feeddrive.studies.positioning.run_positioning_study`)",
        "machine": f"`{machine.name}` ({machine.source})",
        "machine file": (f"`{src}` (sha256 `{hashlib.sha256(src.read_bytes()).hexdigest()[:16]}`)"
                         if src else "(built in Python)"),
        "machine digest": f"`{machine.digest()}`",
        "design model": describe(machine),
        "package version": f"feeddrive {__version__}",
        "model": result.model,
        "engine": result.engine,
        "pose": result.pose.label(),
        "moves": f"Y {plan.y_move[0]:g} -> {plan.y_move[1]:g} m, A {a_deg[0]:g} -> {a_deg[1]:g} deg",
        "transition time": f"{plan.t_T:.6g} s ({plan.t_T_source})",
        "rest before / after the move": f"{plan.t_S:g} s / {settings['t_settle']:g} s",
        "settling bands": f"Y {tol['Y']:g} m, A {tol['A']:.6g} rad",
        "date (UTC)": datetime.fromtimestamp(started, timezone.utc).replace(microsecond=0).isoformat(),
        "wall time": f"{result.wall_time:.1f} s",
        "executor": "serial (this process)",
    }
    if simulation:
        facts["simulation options"] = ", ".join(f"{k} = {v!r}" for k, v in dict(simulation).items())
    if command:
        facts["command"] = f"`{command}`"
    return facts


def _report_tables(result) -> str:
    """The sections of ``report.md`` after the facts: metrics, failed runs, measured traces."""
    text = ("\n## Metrics\n\nMeasured at the drives' own measuring systems (Y: mean of the linear scales, "
            "A: mean of the rotary encoders; a drive on its motor encoder: that encoder less its follow-up "
            "offset) and at the workpiece centre point (WCP, |deviation from "
            "the nominal path|; WCP_static: the machine at rest at each reference pose, WCP_dynamic: the "
            "deviation less its static part). FE = following error (reference - actual) from the move start; "
            "standstill rows: deviation from the rest position.\n\n" + result.to_markdown())
    if result.failed:
        text += "\n## Failed runs\n\n| scenario | feedforward | reason |\n|:---|:---|:---|\n"
        text += "".join(f"| {sc} | {vn} | {msg} |\n" for (sc, vn), msg in result.failed.items())
    if result.flagged:
        text += ("\n## Flagged runs\n\nA run that ends off its target or runs at its torque limit is a "
                 "finding, not a success (`feeddrive move` exits 3):\n\n")
        text += "".join(f"- {line}\n" for line in result.flag_lines())
    est = result.run_settings.get("error_estimate")
    if est is not None and est.active:
        from ..simulation.moves.estimate import ALLOWANCE_SHARE

        lines = result.error_lines()
        text += ("\n## Error estimate\n\nThe fast engine's own estimate of each figure's error against the "
                 "converged solution: every run again at twice the plant substeps on the same setpoints, the "
                 "error of a figure 4/3 of the difference (Richardson, second order in the step; a run refined "
                 "to finer steps: a third of its difference from the run before). It does not "
                 "see what the step does not change (a term the identified model lacks). Tolerance "
                 f"{100 * est.tolerance:g} % of the figure, at least {100 * ALLOWANCE_SHARE:g} % of the s-curve's "
                 f"(mode `{est.mode}`). ")
        text += ("Every estimate is within its tolerance.\n" if not lines else
                 "Metrics whose estimate exceeds it (`error_flag` in `metrics.csv`):\n\n"
                 + "".join(f"- {line}\n" for line in lines))
    if result.measured:
        text += ("\n## Measured traces\n\n| panel | file | column | variant | RMS | max | mean |\n"
                 "|:---|:---|:---|:---|---:|---:|---:|\n")
        for panel, d in result.measured.items():
            text += (f"| {panel} | {d['file']} | {d['column']} | {d['feedforward']} | {d['rms']:.4g} | "
                     f"{d['max_abs']:.4g} | {d['mean']:.4g} |\n")
    return text
