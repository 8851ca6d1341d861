"""Reports: every study run leaves ``report.md`` and ``summary.json`` in its output folder.

``report.md`` says what was run (machine, machine-file hash, package version, settings, date,
executor), shows the metrics table and links the figures, so that the folder can be handed to a
colleague as it is. ``summary.json`` holds the same in machine-readable form.

:func:`write_study_outputs` writes the outputs of a parameter study (:class:`StudyResult`);
:func:`write_run_report` writes them for any other study (e.g. the feedforward study) from a
title, a few facts, a summary (dict of metrics or text) and the figures it made.
"""
from __future__ import annotations

import json
import math
import os
import re
from dataclasses import replace
from pathlib import Path
from typing import Any, Mapping, Sequence

from .._util.atomicio import atomic_save_figure, atomic_write_json, atomic_write_text
from .timing import time_split, time_split_lines

__all__ = ["write_study_outputs", "render_study_report", "study_figures", "write_run_report", "run_report_files",
           "render_run_report", "MAX_REPORT_ROWS"]

#: Rows of the metrics table shown in report.md (all of them are in cases.csv).
MAX_REPORT_ROWS = 200


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "figure"


def _json(obj: Any) -> str:
    return json.dumps(obj, indent=2, sort_keys=False, default=repr)


def _duration(s: float) -> str:
    if s < 120:
        return f"{s:.1f} s"
    return f"{s / 60:.1f} min" if s < 7200 else f"{s / 3600:.2f} h"


def _distinct(table, key: str) -> int:
    return len({json.dumps(c.parameters.get(key), default=repr) for c in table.cases})


def study_figures(table, out_dir: str | os.PathLike, *, max_parameters: int = 6,
                  max_metrics: int = 8) -> list[Path]:
    """One PNG per varied numeric parameter, one panel per metric (``fig_<parameter>.png``).

    With exactly one other varied parameter of at most 6 values, each panel has one line per
    value of it; with more variation the cases are plotted as points.
    """
    import matplotlib
    import matplotlib.pyplot as plt

    if not table.succeeded or not table.metrics:
        return []
    out_dir = Path(out_dir)
    varied = [p for p in table.varied() if _is_numeric_column(table, p)]
    metrics = table.metrics[:max_metrics]
    paths = []
    for p in varied[:max_parameters]:
        others = [q for q in table.varied() if q != p]
        by = others[0] if len(others) == 1 and _distinct(table, others[0]) <= 6 else None
        fmt = "o-" if not others or by else "o"
        ncol = min(2, len(metrics))
        nrow = math.ceil(len(metrics) / ncol)
        with matplotlib.rc_context({"figure.max_open_warning": 0}):
            fig, axes = plt.subplots(nrow, ncol, figsize=(5.0 * ncol, 3.4 * nrow), squeeze=False)
            try:
                for ax, m in zip(axes.flat, metrics):
                    table.plot(m, over=p, by=by, ax=ax, fmt=fmt)
                for ax in list(axes.flat)[len(metrics):]:
                    ax.set_visible(False)
                fig.suptitle(f"metrics over {p}")
                fig.tight_layout()
                path = out_dir / f"fig_{_slug(p)}.png"
                atomic_save_figure(fig, path)
                paths.append(path)
            finally:
                plt.close(fig)
    return paths


def _is_numeric_column(table, key: str) -> bool:
    col = table[key]
    return bool(len(col)) and all(math.isfinite(v) for v in col)


def _compact(v: Any) -> str:
    return json.dumps(v, default=repr) if not isinstance(v, str) else v


def _space_lines(space: Mapping[str, Any], n_cases: int) -> list[str]:
    if not space:
        return ["No variation: a single case on the machine as it is."]
    lines = []
    if "parameters" in space:
        lines += ["Varied together (zipped):", ""]
        lines += [f"- `{k}` = `{_compact(v)}`" for k, v in space["parameters"].items()]
    if "grid" in space:
        lines += ["", "Grid (crossed):", ""]
        lines += [f"- `{k}` = `{_compact(v)}`" for k, v in space["grid"].items()]
    if "random" in space:
        r = space["random"]
        lines += ["", f"Random sample ({r['samples']} draws, seed {r['seed']}):", ""]
        lines += [f"- `{k}`: {d['distribution']} in [{d['low']:g}, {d['high']:g})" for k, d in r["ranges"].items()]
    lines.append(f"\n{n_cases} cases (zipped x grid x random).")
    return lines


def render_study_report(result, files: Mapping[str, Path], out_dir: str | os.PathLike) -> str:
    """Markdown text of ``report.md`` for a parameter study."""
    info, table = result.info, result.table
    out_dir = Path(out_dir)

    def rel(p: Path) -> str:
        try:
            return Path(p).relative_to(out_dir).as_posix()
        except ValueError:
            return str(p)

    cases = (f"{info.n_cases} ({info.n_ok} ok, {info.n_failed} failed, {info.n_cached} from the cache)")
    machine_file = (f"`{info.machine_file}` (sha256 `{info.machine_file_sha256[:16]}`)"
                    if info.machine_file else "(built in Python)")
    lines = [
        f"# {info.title}", "",
        f"Parameter study `{info.study}` (`{info.study_function}`) on machine `{info.machine_name}`, "
        f"feeddrive {info.version}.", "",
        "| | |", "|---|---|",
        f"| machine | `{info.machine_name}` ({info.machine_source}) |",
        f"| machine file | {machine_file} |",
        f"| machine digest | `{info.machine_digest}` |",
        *([f"| design model | {info.design_model} |"] if getattr(info, "design_model", "") else []),
        f"| package version | feeddrive {info.version} |",
        f"| executor | {info.executor} |",
        f"| started (UTC) | {info.started} |",
        f"| finished (UTC) | {info.finished} |",
        f"| wall time | {_duration(info.wall_seconds)} |",
        f"| cases | {cases} |",
        f"| python | {info.python} on {info.platform} |",
        "", "## Settings", "",
    ]
    if info.settings:
        lines += [f"- `{k}` = `{_compact(v)}`" for k, v in info.settings.items()]
    else:
        lines.append("None (the study function's defaults).")
    lines += ["", "## Parameter space", ""]
    lines += _space_lines(info.space, info.n_cases)
    lines += ["", "## Metrics", ""]
    if len(table) > MAX_REPORT_ROWS:
        shown = type(table)(table.parameters, table.cases[:MAX_REPORT_ROWS])
        lines += [shown.to_markdown(), "", f"First {MAX_REPORT_ROWS} of {len(table)} cases; all of them are "
                  f"in [{rel(files['cases.csv'])}]({rel(files['cases.csv'])})."]
    else:
        lines.append(table.to_markdown())
    if table.failed:
        lines += ["", "## Failed cases", ""]
        lines += [f"- case {c.index} ({', '.join(f'{k}={v!r}' for k, v in c.parameters.items()) or '-'}): "
                  f"`{c.error_type}`: {c.error_message}" for c in table.failed]
    lines += ["", "## Time per case", ""]
    lines += time_split_lines(time_split(table.cases))
    figs = [k for k in files if k.endswith(".png")]
    lines += ["", "## Figures", ""]
    if figs:
        for k in figs:
            lines += [f"![{k}]({rel(files[k])})", ""]
    else:
        lines.append("None (no varied numeric parameter, or no successful case).")
    lines += ["", "## Files", ""]
    lines += [f"- [{k}]({rel(p)})" for k, p in files.items() if not k.endswith(".png") and k != "report.md"]
    return "\n".join(lines).rstrip() + "\n"


def write_study_outputs(result, out_dir: str | os.PathLike, *, figures: bool = True) -> dict[str, Path]:
    """Write ``cases.csv``, the figures, ``summary.json`` and ``report.md`` into ``out_dir``.

    Returns
    -------
    dict
        File name -> path of every file written.
    """
    from .._util.output_folder import write_output_folder

    def write(out: Path) -> dict[str, Path]:
        files: dict[str, Path] = {"cases.csv": out / "cases.csv"}
        result.table.to_csv(files["cases.csv"])
        if figures:
            for p in study_figures(result.table, out):
                files[p.name] = p
        files["summary.json"] = out / "summary.json"
        files["report.md"] = out / "report.md"
        full = replace(result, out_dir=out, files=files)
        atomic_write_json(files["summary.json"], full.summary())
        atomic_write_text(files["report.md"], render_study_report(full, files, out))
        return files
    info = result.info
    return write_output_folder(out_dir, write, facts={"study": info.study, "machine": info.machine_name,
                                                       "machine_digest": info.machine_digest})


# ------------------------------------------------------------------- any other study ---
def _cell(text: Any) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _short(v: Any) -> str:
    """Compact display of a value: floats to 6 significant digits, also inside lists and dicts."""
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_short(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{" + ", ".join(f"{k}: {_short(x)}" for k, x in v.items()) + "}"
    return str(v)


def render_run_report(title: str, facts: Mapping[str, Any], summary: Any, figures: Sequence[Path],
                      files: Sequence[Path], out_dir: str | os.PathLike) -> str:
    """Markdown text of a report for a study that is not a parameter study."""
    out_dir = Path(out_dir)

    def rel(p: Path) -> str:
        try:
            return Path(p).resolve().relative_to(out_dir.resolve()).as_posix()
        except ValueError:
            return str(p)

    lines = [f"# {title}", "", "| | |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in facts.items()]
    lines += ["", "## Summary", ""]
    if isinstance(summary, Mapping):
        items = dict(summary)
        if isinstance(items.get("summary"), str):
            lines += ["```", items.pop("summary").rstrip(), "```", ""]
        lines += ["| quantity | value |", "|:---|---:|"]
        for k, v in items.items():
            lines.append(f"| {_cell(k)} | {_cell(_short(v))} |")
    else:
        lines += ["```", str(summary).rstrip(), "```"]
    lines += ["", "## Figures", ""]
    lines += [f"![{Path(f).name}]({rel(f)})\n" for f in figures] or ["None."]
    if files:
        lines += ["", "## Files", ""]
        lines += [f"- [{Path(f).name}]({rel(f)})" for f in files]
    return "\n".join(lines).rstrip() + "\n"


def write_run_report(out_dir: str | os.PathLike, *, title: str, facts: Mapping[str, Any], summary: Any,
                     figures: Sequence[Path] = (), files: Sequence[Path] = ()) -> dict[str, Path]:
    """Write ``report.md`` and ``summary.json`` for a study run (any study).

    Parameters
    ----------
    out_dir : path
    title : str
    facts : mapping
        What was run (machine, hashes, version, settings, date, ...), shown as a table.
    summary : dict or str
        The study's summary: a dict of results or a text.
    figures, files : sequence of paths
        Figures to show and other files to link (paths inside ``out_dir``).

    Returns
    -------
    dict
        ``{"report.md": path, "summary.json": path}``.
    """
    from .._util.output_folder import write_output_folder

    return write_output_folder(out_dir, lambda out: run_report_files(out, title=title, facts=facts, summary=summary,
                                                                     figures=figures, files=files))


def run_report_files(folder: Path, *, title: str, facts: Mapping[str, Any], summary: Any,
                     figures: Sequence[Path] = (), files: Sequence[Path] = ()) -> dict[str, Path]:
    """Write ``report.md`` and ``summary.json`` (:func:`write_run_report`) into ``folder``, a
    result's folder being written (:func:`feeddrive._util.output_folder.write_output_folder`)."""
    report, summ = folder / "report.md", folder / "summary.json"
    data = {"run": dict(facts), "summary": summary if isinstance(summary, Mapping) else str(summary),
            "figures": [str(f) for f in figures], "files": [str(f) for f in files]}
    atomic_write_json(summ, data)
    atomic_write_text(report, render_run_report(title, facts, summary, figures, files, folder))
    return {"report.md": report, "summary.json": summ}
