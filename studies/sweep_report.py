"""Writing a pose sweep (:func:`feeddrive.studies.sweep.run_pose_sweep`): the table
``pose_sweep.csv``, lines over A (``sweep_<name>.png``), maps over the Y x A grid
(``map_<name>.png``, when the sweep has more than one Y and more than one A), ``summary.json``
and ``report.md``. Nothing here computes a pose (:mod:`.sweep` does).
"""
from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path
from typing import Sequence

import numpy as np

from .._util.atomicio import atomic_save_figure, atomic_write_json, atomic_write_text, new_figure
from .._util.output_folder import output_facts, output_writer

__all__ = ["LINE_FIGURES", "MAP_FIGURES", "FIGURE_KINDS", "lines_figure", "map_figure", "write_pose_sweep"]

#: name -> (metrics, y label) of the lines-over-A figures
LINE_FIGURES = {
    "modes": (["f_mode1_hz", "f_mode2_hz", "f_mode3_hz", "f_mode4_hz", "f_mode5_hz", "f_mode6_hz",
               "f_Y_drive_hz", "f_A_drive_hz"], "open-loop eigenfrequency in Hz"),
    "tracked": ([f"f_T{k}_hz" for k in range(1, 13)], "tracked open-loop eigenfrequency in Hz"),
    "resonances": (["Y_plant_res1_hz", "Y_plant_res2_hz", "A_plant_res1_hz", "A_plant_res2_hz",
                    "Y_plant_res_tracked_hz", "A_plant_res_tracked_hz",
                    "Y_peak_speed_hz", "A_peak_speed_hz"], "frequency in Hz"),
    "bandwidth": (["Y_bw_speed_hz", "A_bw_speed_hz", "Y_bw_position_hz", "A_bw_position_hz"], "bandwidth in Hz"),
    "margins": (["Y_gm_speed_db", "A_gm_speed_db", "Y_peak_speed_db", "A_peak_speed_db"], "dB"),
    "phase_margins": (["Y_pm_speed_deg", "A_pm_speed_deg"], "deg"),
}

#: name -> ((metric, title), ...) of the maps over the Y x A grid
MAP_FIGURES = {
    "frequency": (("f_Y_drive_tracked_hz", "Y drive mode (tracked), Hz"),
                  ("f_A_drive_tracked_hz", "A drive mode (tracked), Hz"),
                  ("Y_peak_speed_hz", "Y speed-loop peak, Hz"), ("A_peak_speed_hz", "A speed-loop peak, Hz")),
    "damping": (("zeta_Y_drive_tracked", "Y drive mode damping ratio"),
                ("zeta_A_drive_tracked", "A drive mode damping ratio")),
    "bandwidth": (("Y_bw_speed_hz", "Y speed-loop bandwidth, Hz"), ("A_bw_speed_hz", "A speed-loop bandwidth, Hz"),
                  ("Y_bw_position_hz", "Y position-loop bandwidth, Hz"),
                  ("A_bw_position_hz", "A position-loop bandwidth, Hz")),
    "margins": (("Y_pm_speed_deg", "Y speed loop PM, deg"), ("A_pm_speed_deg", "A speed loop PM, deg"),
                ("Y_gm_speed_db", "Y speed loop GM, dB"), ("A_gm_speed_db", "A speed loop GM, dB"),
                ("Y_peak_speed_db", "Y speed-loop peak, dB"), ("A_peak_speed_db", "A speed-loop peak, dB")),
}


def lines_figure(table, metrics: Sequence[str], path: str | os.PathLike | None = None, *, ylabel: str = ""):
    """Lines over the A angle (deg), one per Y and metric of ``table`` (a pose-sweep
    :class:`~feeddrive.parameter_study.results.StudyTable`); saved atomically to ``path`` if given.
    Returns the figure."""
    fig = new_figure(path is not None, figsize=(8, 4.2))
    ax = fig.subplots()
    ys = sorted(set(float(v) for v in table["settings.y"]))
    for metric in metrics:
        if metric not in table.columns:
            continue
        for yv in ys:
            sel = np.asarray([float(v) == yv for v in table["settings.y"]])
            a, v = table.xy("settings.a_deg", metric, where=sel)
            o = np.argsort(a)
            ax.plot(a[o], v[o], marker=".", label=metric + (f", Y = {yv:g} m" if len(ys) > 1 else ""))
    ax.set_xlabel("A in deg")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    if path is not None:
        atomic_save_figure(fig, path)
    return fig


def map_figure(res, panels: Sequence[tuple[str, str]], path: str | os.PathLike | None = None):
    """Maps of metrics over the Y x A grid of a :class:`~feeddrive.studies.sweep.PoseSweepResult`:
    one panel per ``(metric, title)`` (colour over A in deg and Y in m; a metric missing from the
    table is skipped). Saved atomically to ``path`` if given; returns the figure."""
    panels = [(m, t) for m, t in panels if m in res.table.columns]
    n = max(1, len(panels))
    cols = min(2, n)
    rows = (n + cols - 1) // cols
    fig = new_figure(path is not None, figsize=(6.2 * cols, 3.0 * rows))
    axes = np.atleast_1d(fig.subplots(rows, cols)).ravel()
    a = np.asarray(res.a_deg, float)
    y = np.asarray(res.y, float)
    for ax, (metric, title) in zip(axes, panels):
        Z = res.grid(metric)
        pc = ax.pcolormesh(a, y, np.ma.masked_invalid(Z), shading="nearest")
        cb = fig.colorbar(pc, ax=ax)
        cb.formatter.set_useOffset(False)          # values as they are (a flat map: no offset label)
        cb.update_ticks()
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("A in deg")
        ax.set_ylabel("Y in m")
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    fig.subplots_adjust(left=0.08, right=0.97, bottom=0.1 / rows + 0.04, top=1.0 - 0.06 / rows - 0.02,
                        wspace=0.25, hspace=0.55)
    if path is not None:
        atomic_save_figure(fig, path)
    return fig


#: what ``figures`` of :func:`write_pose_sweep` may select
FIGURE_KINDS = ("lines", "maps")


@output_writer("out_dir")
def write_pose_sweep(res, out_dir: str | os.PathLike, *, machine_name: str, model: str,
                     figures: bool | Sequence[str] = True, machine_digest: str | None = None):
    """Write the pose sweep ``res`` into ``out_dir`` (see the module docstring); returns ``res``
    with ``files`` (name -> path).

    ``figures``: True (all), False (none) or a subset of :data:`FIGURE_KINDS` (``"lines"`` over A,
    ``"maps"`` over Y x A).
    """
    kinds = set(FIGURE_KINDS) if figures is True else set() if figures is False else set(figures)
    if kinds - set(FIGURE_KINDS):
        raise ValueError(f"figures: expected True, False or a subset of {FIGURE_KINDS}, got {figures!r}")
    d = Path(out_dir)
    output_facts(d, **({"machine_digest": machine_digest} if machine_digest else {}), machine=machine_name,
                 model=model)
    table = res.table
    files: dict[str, Path] = {}
    p = d / "pose_sweep.csv"
    atomic_write_text(p, table.to_csv())
    files["csv"] = p
    if "lines" in kinds:
        for name, (metrics, ylabel) in LINE_FIGURES.items():
            if not any(m in table.columns for m in metrics):
                continue
            p = d / f"sweep_{name}.png"
            lines_figure(table, metrics, p, ylabel=ylabel)
            files[f"figure_{name}"] = p
    if "maps" in kinds:
        if len(res.y) > 1 and len(res.a_deg) > 1:
            for name, panels in MAP_FIGURES.items():
                if not any(m in table.columns for m, _ in panels):
                    continue
                p = d / f"map_{name}.png"
                map_figure(res, panels, p)
                files[f"map_{name}"] = p
    tr = res.tracked
    branches = ({lab: {"root_label": root, "min_mac": float(np.min(tr.mac[:, k])),
                       "f_min_hz": float(np.min(tr.frequencies_hz[:, k])),
                       "f_max_hz": float(np.max(tr.frequencies_hz[:, k]))}
                 for k, (lab, root) in enumerate(zip(tr.labels, tr.root_labels))} if tr is not None else {})
    summary = {"machine": machine_name, "model": model, "y_m": list(res.y), "a_deg": list(res.a_deg),
               "n_poses": len(table), "executor": res.executor, "wall_seconds": res.wall_seconds,
               "tracked_modes": branches, "modal_convergence": [mc.as_dict() for mc in res.modal]}
    p = d / "summary.json"
    atomic_write_json(p, summary, indent=2)
    files["summary"] = p
    y_list, a_list = list(res.y), list(res.a_deg)
    lines = [f"# Pose sweep: {machine_name}, {model} model", "",
             f"{len(table)} poses (Y = {', '.join(f'{v:g}' for v in y_list)} m; A = {a_list[0]:g} .. "
             f"{a_list[-1]:g} deg), linearised; executor {res.executor}; wall time {res.wall_seconds:.2f} s.", "",
             "Per pose: open-loop eigenfrequencies (motors free), plant resonances, speed- and position-loop "
             "bandwidth, resonance peaks and margins per axis (see feeddrive.studies.sweep.pose_case).", ""]
    if res.modal:
        from .frf.report import modal_check_text

        lines += ["Modal basis: " + " ".join(modal_check_text(mc) for mc in res.modal), ""]
    if branches:
        lines += ["Tracked modes (followed by their shapes, MAC with the neighbouring pose; labels at the "
                  "first pose):", "", "| branch | at the first pose | f min Hz | f max Hz | min MAC |",
                  "|---|---|---|---|---|"]
        lines += [f"| {k} | {b['root_label']} | {b['f_min_hz']:.1f} | {b['f_max_hz']:.1f} | {b['min_mac']:.3f} |"
                  for k, b in branches.items()]
        lines.append("")
    for k, v in files.items():
        if k.startswith("figure_") or k.startswith("map_"):
            lines += [f"![{k.split('_', 1)[1]}]({v.name})", ""]
    lines += ["Table: [pose_sweep.csv](pose_sweep.csv)", ""]
    p = d / "report.md"
    atomic_write_text(p, "\n".join(lines))
    files["report"] = p
    return replace(res, files=files)
