"""Writing the positioning study (paper Fig. 5): traces, metrics table, figure, report and summary,
all atomically. The study computes (:mod:`feeddrive.studies.positioning`), this module writes.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Mapping

from .._util.atomicio import atomic_write_json, atomic_write_text
from .._util.output_folder import output_facts, output_writer
from .positioning_result import PositioningStudyResult

__all__ = ["write_positioning_study", "write_trace"]


def trace_path(out_dir: str | os.PathLike, scenario: str, feedforward: str) -> Path:
    """The trace file of a run in the study's output folder."""
    return Path(out_dir) / "traces" / f"{scenario}_{feedforward}.csv"


@output_writer("out_dir")
def write_trace(out_dir: str | os.PathLike, run, *, machine, model: str, engine: str, pose) -> Path:
    """Write the trace of one finished run (a :class:`~feeddrive.simulation.moves.MoveRun`) into
    ``out_dir/traces/<scenario>_<feedforward>.csv`` (as soon as it is finished: an interrupted
    study keeps it); its header names the machine digest, pose, model, engine and run."""
    from ..analysis.measurements import MeasuredTrace, write_trace_csv

    p = trace_path(out_dir, run.scenario, run.variant.name)
    output_facts(out_dir, machine_digest=machine.digest(), pose=pose.label(), model=model, engine=engine)
    meta = {"scenario": run.scenario, "feedforward": run.variant.name, "machine": machine.name, "model": model,
            "engine": engine, "t_S": repr(run.t_S), "t_E": repr(run.t_E)}
    return write_trace_csv(p, MeasuredTrace(run.t, run.trace_columns(), p.name, meta))


@output_writer("out_dir")
def write_positioning_study(result: PositioningStudyResult, out_dir: str | os.PathLike, *, machine,
                            started: float, meas: Mapping[str, Any], figure: bool = True,
                            command: str | None = None, machine_file=None,
                            simulation: Mapping[str, Any] | None = None, tolerance: Mapping[str, float],
                            t_settle: float) -> PositioningStudyResult:
    """Write ``result`` into ``out_dir`` (the files of :mod:`feeddrive.studies.positioning`).

    Parameters
    ----------
    result : PositioningStudyResult
    out_dir : path-like
        Created if missing.
    machine : feeddrive.Machine
        The machine of the study (name, source, digest and the design model's source and
        ``[lumped]`` overrides for the report).
    started : float
        Start of the study (``time.time()``, s), for the date and the wall time.
    meas : mapping panel -> (MeasuredTrace, column)
        Measured traces overlaid on the figure.
    figure : bool
        Write ``positioning.png``.
    command, machine_file, simulation
        For the report (the command line, the machine's file for its sha256, engine options).
    tolerance : mapping
        The settling bands ``{"Y": m, "A": rad}``.
    t_settle : float
        Simulated time after the move, s.

    Returns
    -------
    PositioningStudyResult
        ``result`` with the wall time and the written files.
    """
    from .. import __version__
    from ..config.design_model import describe, override_table
    from ..parameter_study.report import write_run_report

    runs, failed, deviations = result.runs, result.failed, result.measured
    kind, engine, pose, plan = result.model, result.engine, result.pose, result.plan
    tol = tolerance
    y_move = plan.y_move
    a_deg = tuple(math.degrees(v) for v in plan.a_move)
    out = Path(out_dir)
    output_facts(out, machine_digest=machine.digest(), pose=pose.label(), model=kind, engine=engine)
    files: dict[str, Path] = {}
    for (sc, vn), r in runs.items():
        p = trace_path(out, sc, vn)
        if not p.is_file():   # written when the run finished (run_positioning_study)
            write_trace(out, r, machine=machine, model=kind, engine=engine, pose=pose)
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
        "design model": describe(machine),
        "package version": f"feeddrive {__version__}",
        "model": kind,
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
    design = {"source": describe(machine),
              "overrides": {r["key"]: {"value": r["value"], "derived": r["derived"]} for r in override_table(machine)}}
    summary = {"summary": result.summary(), **result.figures(), "design_model": design}
    summary.pop("metrics")
    report_files = [p for k, p in files.items() if k != "positioning.png"]
    files.update(write_run_report(out, title="Positioning study (paper Fig. 5)", facts=facts,
                                  summary=summary, figures=figures, files=report_files))
    # report.md: append the metrics table; summary.json: the full figures (metrics included)
    report = files["report.md"]
    text = report.read_text()
    text += ("\n## Metrics\n\nMeasured at the drives' own measuring systems (Y: mean of the linear scales, "
             "A: mean of the rotary encoders; a drive on its motor encoder: that encoder less its follow-up "
             "offset) and at the workpiece centre point (WCP, |deviation from "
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
    data["summary"] = {"summary": result.summary(), **result.figures(), "design_model": design}
    atomic_write_json(files["summary.json"], data)
    return replace(result, files=files)
