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


def lines_figure(table, metrics: Sequence[str], ax=None, *, ylabel: str = ""):
    """Lines over the A angle (deg), one per Y and metric of ``table`` (a pose-sweep
    :class:`~feeddrive.parameter_study.results.StudyTable`), drawn into the Axes ``ax`` or a new
    pyplot figure. Returns the figure."""
    if ax is None:
        ax = new_figure(False, figsize=(8, 4.2), layout="constrained").subplots()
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
    return ax.figure


def map_panels(res, panels: Sequence[tuple[str, str]]) -> list[tuple[str, str]]:
    """The ``(metric, title)`` of ``panels`` whose metric is a column of the sweep ``res``."""
    return [(m, t) for m, t in panels if m in res.table.columns]


def map_figure(res, panels: Sequence[tuple[str, str]], ax=None):
    """Maps of metrics over the Y x A grid of a :class:`~feeddrive.studies.sweep.PoseSweepResult`:
    one panel per ``(metric, title)`` (colour over A in deg and Y in m; a metric missing from the
    table is skipped), drawn into ``ax`` (one Axes per panel that is drawn) or a new pyplot figure
    (two columns). Returns the figure."""
    panels = map_panels(res, panels)
    n = max(1, len(panels))
    if ax is None:
        cols = min(2, n)
        rows = (n + cols - 1) // cols
        fig = new_figure(False, figsize=(6.2 * cols, 3.0 * rows), layout="constrained")
        axes = list(np.atleast_1d(fig.subplots(rows, cols)).ravel())
        for a in axes[len(panels):]:
            a.set_visible(False)
    else:
        axes = list(np.atleast_1d(np.asarray(ax, dtype=object)).ravel())
        if len(axes) != len(panels):
            raise ValueError(f"ax: expected {len(panels)} axes (one per map: "
                             f"{', '.join(m for m, _ in panels)}), got {len(axes)}")
    a_deg = np.asarray(res.a_deg, float)
    y = np.asarray(res.y, float)
    for a, (metric, title) in zip(axes, panels):
        Z = res.grid(metric)
        pc = a.pcolormesh(a_deg, y, np.ma.masked_invalid(Z), shading="nearest")
        cb = a.figure.colorbar(pc, ax=a)
        cb.formatter.set_useOffset(False)          # values as they are (a flat map: no offset label)
        cb.update_ticks()
        a.set_title(title, fontsize=9)
        a.set_xlabel("A in deg")
        a.set_ylabel("Y in m")
    return axes[0].figure


#: what ``figures`` of :func:`write_pose_sweep` may select
FIGURE_KINDS = ("lines", "maps")


def write_pose_sweep(res, out_dir: str | os.PathLike, *, machine_name: str | None = None, model: str | None = None,
                     figures: bool | Sequence[str] = True):
    """Write the pose sweep ``res`` into ``out_dir`` (see the module docstring); returns ``res``
    with ``files`` (name -> path).

    ``machine_name``, ``model``: for the report (default: the result's). ``figures``: True (all),
    False (none) or a subset of :data:`FIGURE_KINDS` (``"lines"`` over A, ``"maps"`` over Y x A).
    """
    machine_name = res.machine_name if machine_name is None else machine_name
    model = res.model if model is None else model
    from .._util.output_folder import write_output_folder

    kinds = set(FIGURE_KINDS) if figures is True else set() if figures is False else set(figures)
    if kinds - set(FIGURE_KINDS):
        raise ValueError(f"figures: expected True, False or a subset of {FIGURE_KINDS}, got {figures!r}")
    written = write_output_folder(out_dir, lambda d: _write(res, d, kinds, machine_name, model).files,
                                  facts={"machine": machine_name, "model": model})
    return replace(res, files=written)


def _write(res, d: Path, kinds, machine_name: str, model: str):
    table = res.table
    files: dict[str, Path] = {"csv": atomic_write_text(d / "pose_sweep.csv", table.to_csv())}
    if "lines" in kinds:
        for name, (metrics, ylabel) in LINE_FIGURES.items():
            if not any(m in table.columns for m in metrics):
                continue
            fig = new_figure(True, figsize=(8, 4.2), layout="constrained")
            lines_figure(table, metrics, fig.subplots(), ylabel=ylabel)
            files[f"figure_{name}"] = atomic_save_figure(fig, d / f"sweep_{name}.png")
    if "maps" in kinds and len(res.y) > 1 and len(res.a_deg) > 1:
        for name, panels in MAP_FIGURES.items():
            panels = map_panels(res, panels)
            if not panels:
                continue
            cols = min(2, len(panels))
            rows = (len(panels) + cols - 1) // cols
            fig = new_figure(True, figsize=(6.2 * cols, 3.0 * rows), layout="constrained")
            axes = list(np.atleast_1d(fig.subplots(rows, cols)).ravel())
            for a in axes[len(panels):]:
                a.set_visible(False)
            map_figure(res, panels, axes[:len(panels)])
            files[f"map_{name}"] = atomic_save_figure(fig, d / f"map_{name}.png")
    summary = res.summary()
    branches = summary["tracked_modes"]
    files["summary"] = atomic_write_json(d / "summary.json", summary, indent=2)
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
                  "first pose; a repeated eigenvalue followed as a subspace, its basis rotated to match the "
                  "neighbouring pose's):", "",
                  "| branch | at the first pose | f min Hz | f max Hz | min MAC | min subspace MAC | "
                  "same eigenvalue as |", "|---|---|---|---|---|---|---|"]
        lines += [f"| {k} | {b['root_label']} | {b['f_min_hz']:.1f} | {b['f_max_hz']:.1f} | {b['min_mac']:.3f} | "
                  f"{b['min_subspace_mac']:.3f} | {', '.join(b['shares_frequency_with']) or '-'} |"
                  for k, b in branches.items()]
        lines.append("")
    for k, v in files.items():
        if k.startswith("figure_") or k.startswith("map_"):
            lines += [f"![{k.split('_', 1)[1]}]({v.name})", ""]
    lines += ["Table: [pose_sweep.csv](pose_sweep.csv)", ""]
    files["report"] = atomic_write_text(d / "report.md", "\n".join(lines))
    return replace(res, files=files)
