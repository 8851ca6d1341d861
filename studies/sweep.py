"""Pose-dependence sweeps: open-loop modes, plant resonances, speed-loop bandwidth and margins of
the Y and A axes over a grid of poses (linearised model only).

Every pose is one case of a :class:`~feeddrive.studies.cases.ParameterStudy` of the study
function :func:`pose_case` (registry name ``"pose_sweep"``) over the grid ``settings.y`` x
``settings.a_deg``, run by an executor of :mod:`feeddrive.studies.executors` (serial, local
processes or Dask). The result is a :class:`~feeddrive.studies.results.StudyTable` (one row per
pose), written as ``pose_sweep.csv`` with lines-over-pose figures and a ``report.md``.

>>> from feeddrive.studies.sweep import run_pose_sweep
>>> res = run_pose_sweep(machine, "results/sweep", a_deg=np.arange(0, 360, 5))   # doctest: +SKIP
>>> res.table.xy("settings.a_deg", "f_mode1_hz")                                  # doctest: +SKIP
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ..atomicio import atomic_write_json, atomic_write_text
from ..pose import Pose
from ..undefined import Undefined

__all__ = ["pose_case", "run_pose_sweep", "PoseSweepResult", "N_MODES", "POSE_CASE_SETTINGS"]

#: open-loop eigenfrequencies reported per pose (above the rigid-body limit)
N_MODES = 6

#: Settings of :func:`pose_case` and their defaults.
POSE_CASE_SETTINGS: Mapping[str, Any] = {"y": 0.0, "a_deg": 90.0, "model": "rigid", "axes": ("Y", "A"),
                                         "excite": "all", "f_min": 1.0, "f_max": 1000.0, "n_freqs": 300,
                                         "n_modes": N_MODES}


def pose_case(machine, settings: Mapping[str, Any]) -> dict[str, float]:
    """Study function (registry name ``"pose_sweep"``): linearised metrics at one pose.

    Settings (:data:`POSE_CASE_SETTINGS`; another key is an error): ``y`` (m, default 0),
    ``a_deg`` (deg, default 90), ``model`` (``"rigid"``),
    ``axes`` (``["Y", "A"]``), ``excite`` (``"all"``), ``f_min``/``f_max`` (Hz, 1/1000),
    ``n_freqs`` (300), ``n_modes`` (:data:`N_MODES`).

    Returns
    -------
    dict
        ``f_mode<i>_hz`` (i = 1..n_modes): open-loop eigenfrequencies above
        :data:`~feeddrive.mbs_models.linearize.RIGID_BODY_LIMIT_HZ` (motors free, no
        controller), ``f_Y_drive_hz``/``f_A_drive_hz`` (first in-phase drive-train mode), and per
        axis the :func:`~feeddrive.studies.frf.frf_metrics` of the speed loop and the plant
        resonances (``Y_bw_speed_hz``, ``Y_gm_speed_db``, ``Y_pm_speed_deg``, ``Y_peak_speed_db``,
        ``Y_plant_res1_hz``, ...; the position-loop metrics too).
    """
    from ..mbs_models.linearize import RIGID_BODY_LIMIT_HZ, modal_analysis
    from .frf import axis_frfs, frf_metrics, linear_model

    from .settings import study_settings

    s = study_settings("pose", settings, POSE_CASE_SETTINGS)
    pose = Pose(y=float(s["y"]), a_deg=float(s["a_deg"]))
    variant = str(s["model"])
    n_modes = int(s["n_modes"])
    f = np.logspace(math.log10(float(s["f_min"])), math.log10(float(s["f_max"])), int(s["n_freqs"]))
    model, lin = linear_model(machine, pose, variant)
    modes = modal_analysis(model, lin)
    out: dict[str, float] = {}
    el = [(fr, lab) for fr, lab in zip(modes.frequencies_hz, modes.labels) if fr >= RIGID_BODY_LIMIT_HZ]
    for i in range(n_modes):
        out[f"f_mode{i + 1}_hz"] = (float(el[i][0]) if i < len(el) else
                                   Undefined(f"fewer than {i + 1} elastic modes"))
    for ax, lab in (("Y", "Y drive train, in phase"), ("A", "A drive train, in phase")):
        fr = [x for x, l in el if l == lab]
        out[f"f_{ax}_drive_hz"] = float(fr[0]) if fr else Undefined(f"no mode labelled {lab!r}")
    for a in s["axes"]:
        out.update(frf_metrics(axis_frfs(machine, pose, a, f, variant, excite=str(s["excite"]),
                                         model_and_lin=(model, lin))))
    return out


@dataclass(frozen=True, eq=False)
class PoseSweepResult:
    """Result of :func:`run_pose_sweep` (unpacks as ``table, wall_seconds``).

    ``table``: :class:`~feeddrive.studies.results.StudyTable` (parameters ``settings.y``,
    ``settings.a_deg``), ``study``: the underlying StudyResult, ``wall_seconds``, ``executor``
    (description), ``files``.
    """
    table: Any
    wall_seconds: float
    executor: str
    study: Any = None
    files: Mapping[str, Path] = field(default_factory=dict)

    def __iter__(self):
        return iter((self.table, self.wall_seconds))

    def plot(self, metrics: Sequence[str], path: str | os.PathLike | None = None, *, ylabel: str = ""):
        """Lines over the A angle (one line per Y and metric); returns the figure."""
        from ..atomicio import new_figure

        fig = new_figure(path is not None, figsize=(8, 4.2))
        ax = fig.subplots()
        ys = sorted(set(float(v) for v in self.table["settings.y"]))
        for metric in metrics:
            if metric not in self.table.columns:
                continue
            for y in ys:
                sel = np.asarray([float(v) == y for v in self.table["settings.y"]])
                a, v = self.table.xy("settings.a_deg", metric, where=sel)
                o = np.argsort(a)
                ax.plot(a[o], v[o], marker=".", label=metric + (f", Y = {y:g} m" if len(ys) > 1 else ""))
        ax.set_xlabel("A in deg")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
        fig.tight_layout()
        if path is not None:
            from ..atomicio import atomic_save_figure
            atomic_save_figure(fig, path)
        return fig


_FIGURES = {
    "modes": (["f_mode1_hz", "f_mode2_hz", "f_mode3_hz", "f_mode4_hz", "f_mode5_hz", "f_mode6_hz",
               "f_Y_drive_hz", "f_A_drive_hz"], "open-loop eigenfrequency in Hz"),
    "resonances": (["Y_plant_res1_hz", "Y_plant_res2_hz", "A_plant_res1_hz", "A_plant_res2_hz",
                    "Y_peak_speed_hz", "A_peak_speed_hz"], "frequency in Hz"),
    "bandwidth": (["Y_bw_speed_hz", "A_bw_speed_hz", "Y_bw_position_hz", "A_bw_position_hz"], "bandwidth in Hz"),
    "margins": (["Y_gm_speed_db", "A_gm_speed_db", "Y_peak_speed_db", "A_peak_speed_db"], "dB"),
    "phase_margins": (["Y_pm_speed_deg", "A_pm_speed_deg"], "deg"),
}


def run_pose_sweep(machine, out_dir: str | os.PathLike | None, *, a_deg=np.arange(0, 360, 5), y=(0.0,),
                   model: str = "rigid", executor: str | Any = "processes", workers: int | None = 2,
                   scheduler: str | None = None, settings: Mapping[str, Any] | None = None,
                   progress: bool = False, figures: bool = True) -> PoseSweepResult:
    """Linearised metrics of :func:`pose_case` over the poses ``y x a_deg``.

    Parameters
    ----------
    machine : feeddrive.Machine
    out_dir : path or None
        Writes ``pose_sweep.csv``, ``sweep_<name>.png`` (lines over A), ``summary.json``,
        ``report.md`` (atomic); None: nothing written.
    a_deg : array_like
        A angles, deg.
    y : sequence of float
        Y travels, m.
    model : {"rigid", "flexible"}
    executor : {"serial", "processes", "dask"} or Executor
    workers : int, optional
        Local worker processes.
    settings : mapping, optional
        Further :func:`pose_case` settings (``axes``, ``excite``, ``n_freqs``, ...).

    Returns
    -------
    PoseSweepResult
        Rows in case order (y outer, A inner); ``wall_seconds`` of the whole sweep.
    """
    variant = model  # the model kind ("rigid" | "flexible")
    from .cases import ParameterStudy

    a_list = [float(a) for a in np.atleast_1d(np.asarray(a_deg, float))]
    y_list = [float(v) for v in np.atleast_1d(np.asarray(y, float))]
    if not a_list or not y_list:
        raise ValueError("a_deg and y: expected at least one value each")
    if not all(math.isfinite(v) for v in a_list + y_list):
        raise ValueError("a_deg and y: expected finite numbers")
    base = {"model": variant} | dict(settings or {})
    t0 = time.perf_counter()
    study = ParameterStudy(pose_case, machine=machine, settings=base,
                           grid={"settings.y": y_list, "settings.a_deg": a_list},
                           name=f"pose sweep ({variant})")
    res = study.run(None, executor=executor, workers=workers, scheduler=scheduler, cache=False,
                    progress=progress, figures=False)
    wall = time.perf_counter() - t0
    table = res.table
    if table.failed:
        c = table.failed[0]
        raise RuntimeError(f"pose sweep: {len(table.failed)} of {len(table)} poses failed, first: "
                           f"{dict(c.parameters)}: {c.error}")
    out = PoseSweepResult(table, wall, res.info.executor, res)
    if out_dir is None:
        return out
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    files: dict[str, Path] = {}
    p = d / "pose_sweep.csv"
    atomic_write_text(p, table.to_csv())
    files["csv"] = p
    if figures:
        for name, (metrics, ylabel) in _FIGURES.items():
            p = d / f"sweep_{name}.png"
            out.plot(metrics, p, ylabel=ylabel)
            files[f"figure_{name}"] = p
    summary = {"machine": machine.name, "model": variant, "y_m": y_list, "a_deg": a_list,
               "n_poses": len(table), "executor": res.info.executor, "wall_seconds": wall}
    p = d / "summary.json"
    atomic_write_json(p, summary, indent=2)
    files["summary"] = p
    lines = [f"# Pose sweep: {machine.name}, {variant} variant", "",
             f"{len(table)} poses (Y = {', '.join(f'{v:g}' for v in y_list)} m; A = {a_list[0]:g} .. "
             f"{a_list[-1]:g} deg), linearised; executor {res.info.executor}; wall time {wall:.2f} s.", "",
             "Per pose: open-loop eigenfrequencies (motors free), plant resonances, speed- and position-loop "
             "bandwidth, resonance peaks and margins per axis (see feeddrive.studies.sweep.pose_case).", ""]
    for k, v in files.items():
        if k.startswith("figure_"):
            lines += [f"![{k[7:]}]({v.name})", ""]
    lines += ["Table: [pose_sweep.csv](pose_sweep.csv)", ""]
    p = d / "report.md"
    atomic_write_text(p, "\n".join(lines))
    files["report"] = p
    return replace(out, files=files)
