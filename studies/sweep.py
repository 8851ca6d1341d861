"""Pose-dependence sweeps: open-loop modes, plant resonances, speed-loop bandwidth and margins of
the Y and A axes over a grid of poses (linearised model only).

Every pose is one case of a :class:`~feeddrive.parameter_study.study.ParameterStudy` of the study
function :func:`pose_case` (registry name ``"pose_sweep"``) over the grid ``settings.y`` x
``settings.a_deg``, run by an executor of :mod:`feeddrive.parameter_study.executors` (serial, local
processes or Dask). The result is a :class:`~feeddrive.parameter_study.results.StudyTable` (one row per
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

from ..config.pose import Pose
from .._util.undefined import Undefined
from .frf.modal_check import MODAL_CHECK_DB, MODAL_CHECK_HZ

__all__ = ["pose_case", "pose_analysis", "pose_modes", "PoseModes", "tracked_metrics",
           "tracked_resonances", "run_pose_sweep", "PoseSweepResult", "N_MODES", "N_TRACKED", "NAMED_BRANCHES", "POSE_CASE_SETTINGS"]

#: open-loop eigenfrequencies reported per pose (above the rigid-body limit)
N_MODES = 6

#: Settings of :func:`pose_case` and their defaults.
POSE_CASE_SETTINGS: Mapping[str, Any] = {"y": 0.0, "a_deg": 90.0, "model": "rigid", "axes": ("Y", "A"),
                                         "excite": "all", "f_min": 1.0, "f_max": None, "n_freqs": 300,
                                         "n_modes": N_MODES}


@dataclass(frozen=True, eq=False)
class PoseModes:
    """The elastic open-loop modes of the machine at one pose, for mode tracking.

    Attributes
    ----------
    pose : Pose
    frequencies_hz : ndarray (m,)
        Eigenfrequencies above :data:`~feeddrive.mbs_models.linearize.RIGID_BODY_LIMIT_HZ`, Hz.
    shapes : ndarray (n, m)
        Mass-normalised mode shapes in the ODE2 coordinates (the same coordinates at every pose
        of one machine and model kind).
    weight : ndarray (n,)
        Diagonal of the mass matrix in those coordinates (the MAC weight).
    damping : ndarray (m,)
        Modal damping ratios, 1 (:func:`~feeddrive.mbs_models.linearize.modal_damping_ratios`).
    labels : tuple of str
        The modal analysis' label of each mode (where its strain energy is).
    damping_matrix : ndarray (m, m), optional
        Modal damping matrix of ``shapes`` (1/s,
        :func:`~feeddrive.mbs_models.linearize.modal_damping_matrix`): the damping ratio of a
        rotated basis of a repeated eigenvalue. None: ``damping`` only (a rotated shape gets the
        mean of its members' ratios weighted by the squared coefficients).
    """
    pose: Pose
    frequencies_hz: np.ndarray
    shapes: np.ndarray
    weight: np.ndarray
    damping: np.ndarray
    labels: tuple
    damping_matrix: np.ndarray | None = None

    def rotated_damping(self, r: np.ndarray, frequency_hz: float) -> float:
        """Damping ratio (1) of the shape ``shapes @ r`` (``r`` unit coefficients, e.g. a column
        of a tracking rotation) at ``frequency_hz``."""
        r = np.asarray(r)
        if self.damping_matrix is None:
            return float(np.abs(r) ** 2 @ self.damping)
        return float(np.real(r.conj() @ self.damping_matrix @ r) / (4.0 * np.pi * frequency_hz))


def pose_modes(model, lin, n_max: int | None = None) -> PoseModes:
    """:class:`PoseModes` of a built and linearised machine (its first ``n_max`` elastic modes)."""
    from ..mbs_models.linearize import RIGID_BODY_LIMIT_HZ, coordinate_masses, modal_analysis, modal_damping_matrix

    modes = modal_analysis(model, lin)
    keep = np.nonzero(modes.frequencies_hz >= RIGID_BODY_LIMIT_HZ)[0]
    keep = keep if n_max is None else keep[:int(n_max)]
    f = modes.frequencies_hz[keep]
    Dm = modal_damping_matrix(modes, keep)
    return PoseModes(model.pose, f, modes.shapes[:, keep], coordinate_masses(lin), np.diag(Dm) / (4.0 * np.pi * f),
                     tuple(modes.labels[i] for i in keep), Dm)


def _pose_metrics(machine, s: Mapping[str, Any], model, lin) -> dict[str, float]:
    from ..mbs_models.linearize import RIGID_BODY_LIMIT_HZ, modal_analysis
    from .frf.linearised import axis_frfs, check_f_max, default_f_max
    from .frf.modal_check import frf_metrics

    pose = model.pose
    kind = str(s["model"])
    n_modes = int(s["n_modes"])
    f_max = default_f_max(machine) if s["f_max"] is None else check_f_max(machine, s["f_max"], "pose sweep: settings.f_max")
    f = np.logspace(math.log10(float(s["f_min"])), math.log10(f_max), int(s["n_freqs"]))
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
        out.update(frf_metrics(axis_frfs(machine, pose, a, f, kind, excite=str(s["excite"]),
                                         model_and_lin=(model, lin)), plant_range=(5.0, f_max)))
    return out


def pose_analysis(machine, settings: Mapping[str, Any], *, n_track: int | None = None):
    """Metrics of :func:`pose_case` and the :class:`PoseModes` (first ``n_track`` elastic modes)
    of one pose, from one build and linearisation: ``(metrics, modes)``."""
    from .frf.linearised import linear_model
    from ..parameter_study.settings import study_settings

    s = study_settings("pose", settings, POSE_CASE_SETTINGS)
    pose = Pose(y=float(s["y"]), a_deg=float(s["a_deg"]))
    model, lin = linear_model(machine, pose, str(s["model"]))
    return _pose_metrics(machine, s, model, lin), pose_modes(model, lin, n_track)


def pose_case(machine, settings: Mapping[str, Any]) -> dict[str, float]:
    """Study function (registry name ``"pose_sweep"``): linearised metrics at one pose.

    Settings (:data:`POSE_CASE_SETTINGS`; another key is an error): ``y`` (m, default 0),
    ``a_deg`` (deg, default 90), ``model`` (``"rigid"``),
    ``axes`` (``["Y", "A"]``), ``excite`` (``"all"``), ``f_min``/``f_max`` (Hz, 1 / None: the
    speed cycle's Nyquist frequency, :func:`~feeddrive.studies.frf.linearised.default_f_max`), ``n_freqs`` (300), ``n_modes``
    (:data:`N_MODES`).

    Returns
    -------
    dict
        ``f_mode<i>_hz`` (i = 1..n_modes): open-loop eigenfrequencies above
        :data:`~feeddrive.mbs_models.linearize.RIGID_BODY_LIMIT_HZ` (motors free, no
        controller), sorted (a mode crossing swaps them: :func:`run_pose_sweep` tracks modes by
        their shapes), ``f_Y_drive_hz``/``f_A_drive_hz`` (first in-phase drive-train mode), and per
        axis the :func:`~feeddrive.studies.frf.result.frf_metrics` of the speed loop and the plant
        resonances up to ``f_max`` (``Y_bw_speed_hz``, ``Y_gm_speed_db``, ``Y_pm_speed_deg``,
        ``Y_peak_speed_db``, ``Y_plant_res1_hz``, ...; the position-loop metrics too).
    """
    from .frf.linearised import linear_model
    from ..parameter_study.settings import study_settings

    s = study_settings("pose", settings, POSE_CASE_SETTINGS)
    pose = Pose(y=float(s["y"]), a_deg=float(s["a_deg"]))
    model, lin = linear_model(machine, pose, str(s["model"]))
    return _pose_metrics(machine, s, model, lin)


#: branches tracked by :func:`run_pose_sweep` (elastic modes of the first pose, in frequency order)
N_TRACKED = 8
#: root labels whose branch also gets a named column (``f_<name>_tracked_hz``, ``zeta_<name>_tracked``)
NAMED_BRANCHES = {"Y_drive": "Y drive train, in phase", "A_drive": "A drive train, in phase"}


def tracked_metrics(modes: Sequence[PoseModes], parents: Sequence[int] | None = None,
                    n_branches: int = N_TRACKED):
    """Track the modes of ``modes`` (one per pose) by their shapes
    (:func:`feeddrive.analysis.mode_tracking.track_modes`, MAC weighted by the coordinate masses).

    A repeated eigenvalue (the rigid machine's three A antiphase modes) is followed as a subspace
    and its basis rotated from pose to pose to match the previous one
    (:mod:`feeddrive.analysis.mode_tracking`); the frequency, damping and MAC of its branches are
    those of the rotated shapes.

    Returns
    -------
    (TrackedModes, list of dict)
        The branches, and per pose the metrics ``f_T<k>_hz``, ``zeta_T<k>`` (modal damping ratio, 1),
        ``mac_T<k>`` (MAC with the parent pose), ``mac_subspace_T<k>`` (subspace MAC of the
        branch's cluster of repeated eigenvalues with the parent pose; the MAC for a branch alone
        at its frequency), and ``f_<name>_tracked_hz`` / ``zeta_<name>_tracked`` for the branches of
        :data:`NAMED_BRANCHES` (the branch that is that mode at the first pose).
    """
    from ..analysis.mode_tracking import track_modes

    nb = min(int(n_branches), min(m.frequencies_hz.size for m in modes))
    if nb < 1:
        raise ValueError("tracked_metrics: a pose has no elastic modes to track")
    tr = track_modes([m.shapes for m in modes], [m.frequencies_hz for m in modes], parents=parents,
                     weights=[m.weight for m in modes], n_branches=nb, root_labels=modes[0].labels)
    rows = []
    for p, m in enumerate(modes):
        row: dict[str, float] = {}
        for k, lab in enumerate(tr.labels):
            i = tr.index[p, k]
            row[f"f_{lab}_hz"] = float(tr.frequencies_hz[p, k])
            row[f"zeta_{lab}"] = m.rotated_damping(tr.rotations[p][:, i], tr.frequencies_hz[p, k])
            row[f"mac_{lab}"] = float(tr.mac[p, k])
            row[f"mac_subspace_{lab}"] = float(tr.subspace_mac[p, k])
        for name, root in NAMED_BRANCHES.items():
            try:
                lab = tr.branch_of(root)
            except KeyError:
                why = Undefined(f"no tracked branch starts as {root!r} at the first pose")
                row[f"f_{name}_tracked_hz"] = row[f"zeta_{name}_tracked"] = why
                continue
            row[f"f_{name}_tracked_hz"] = row[f"f_{lab}_hz"]
            row[f"zeta_{name}_tracked"] = row[f"zeta_{lab}"]
        rows.append(row)
    return tr, rows


def tracked_resonances(metrics: Mapping[str, float], rel_tol: float = 0.1) -> dict[str, float]:
    """``<axis>_plant_res_tracked_hz``/``_db``: of the plant resonances ``<axis>_plant_res<i>_hz`` of
    one pose, the one nearest to the tracked drive mode ``f_<axis>_drive_tracked_hz`` (within
    ``rel_tol`` of it, else undefined): the plant resonance of that mode, whatever its rank."""
    out: dict[str, float] = {}
    for ax in ("Y", "A"):
        f0 = metrics.get(f"f_{ax}_drive_tracked_hz")
        cand = [(float(metrics[f"{ax}_plant_res{i}_hz"]), float(metrics[f"{ax}_plant_res{i}_db"]))
                for i in range(1, 10) if f"{ax}_plant_res{i}_hz" in metrics
                and math.isfinite(float(metrics[f"{ax}_plant_res{i}_hz"]))]
        if f0 is None or not cand or not math.isfinite(float(f0)):
            if f"{ax}_plant_res1_hz" in metrics:
                why = Undefined(f"no tracked {ax} drive mode or no {ax} plant resonance")
                out[f"{ax}_plant_res_tracked_hz"] = out[f"{ax}_plant_res_tracked_db"] = why
            continue
        f, db = min(cand, key=lambda c: abs(c[0] - float(f0)))
        if abs(f - float(f0)) > rel_tol * float(f0):
            why = Undefined(f"no {ax} plant resonance within {rel_tol:.0%} of the tracked drive mode ({float(f0):.1f} Hz)")
            out[f"{ax}_plant_res_tracked_hz"] = out[f"{ax}_plant_res_tracked_db"] = why
        else:
            out[f"{ax}_plant_res_tracked_hz"], out[f"{ax}_plant_res_tracked_db"] = f, db
    return out


@dataclass(frozen=True, eq=False)
class PoseSweepResult:
    """Result of :func:`run_pose_sweep` (unpacks as ``table, wall_seconds``).

    ``table``: :class:`~feeddrive.parameter_study.results.StudyTable` (parameters ``settings.y``,
    ``settings.a_deg``; with the tracked-mode columns), ``study``: the underlying StudyResult,
    ``wall_seconds``, ``executor`` (description), ``files``, ``tracked``: the
    :class:`~feeddrive.analysis.mode_tracking.TrackedModes` (None without tracking), ``y`` and
    ``a_deg``: the grid; ``modal``: the
    :class:`~feeddrive.studies.frf.modal_check.ModalConvergence` of each pose where the modal basis
    was checked (empty without a check); ``machine_name`` and ``model`` (the model kind).
    """
    table: Any
    wall_seconds: float
    executor: str
    study: Any = None
    files: Mapping[str, Path] = field(default_factory=dict)
    tracked: Any = None
    y: tuple = ()
    a_deg: tuple = ()
    modal: tuple = ()
    machine_name: str = ""
    model: str = ""

    def __iter__(self):
        return iter((self.table, self.wall_seconds))

    @property
    def is_map(self) -> bool:
        """The grid has more than one Y and more than one A: its metrics are maps over Y x A."""
        return len(self.y) > 1 and len(self.a_deg) > 1

    def plot(self, ax=None, *, metrics: Sequence[str] | None = None, ylabel: str = ""):
        """Maps of ``metrics`` over the Y x A grid (:func:`~feeddrive.studies.sweep_report.map_figure`;
        when the grid has more than one Y and A), else lines over the A angle, one per Y and metric
        (:func:`~feeddrive.studies.sweep_report.lines_figure`).

        Parameters
        ----------
        ax : matplotlib Axes or sequence of Axes, optional
            One Axes for the lines; one per metric in the table for the maps. None: a new pyplot
            figure.
        metrics : sequence of str, optional
            Columns of the table (default: the tracked drive modes for maps, the speed-loop
            bandwidths for lines).
        ylabel : str
            Of the lines.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from .sweep_report import LINE_FIGURES, MAP_FIGURES, lines_figure, map_figure

        if isinstance(ax, str) or (isinstance(ax, (list, tuple)) and ax and isinstance(ax[0], str)):
            raise TypeError("PoseSweepResult.plot(ax=None, *, metrics=...): give the metrics by name, metrics=[...]")
        unknown = [m for m in metrics or () if m not in self.table.columns]
        if unknown:
            raise KeyError(f"no column {unknown[0]!r} in the pose sweep table")
        if self.is_map:
            panels = (MAP_FIGURES["frequency"] if metrics is None else [(m, m) for m in metrics])
            return map_figure(self, panels, ax)
        metrics, label = LINE_FIGURES["bandwidth"] if metrics is None else (metrics, ylabel)
        return lines_figure(self.table, metrics, ax, ylabel=label)

    def grid(self, metric: str) -> np.ndarray:
        """``metric`` over the pose grid, array (len(y), len(a_deg)) (NaN where a pose failed)."""
        if metric not in self.table.columns:
            raise KeyError(f"no column {metric!r} in the pose sweep table")
        return np.asarray(self.table[metric], float).reshape(len(self.y), len(self.a_deg))

    def summary(self) -> dict[str, Any]:
        """JSON-ready: machine, model kind, the grid, executor and wall time, the tracked modes
        (per branch its label at the first pose, frequency range, smallest MAC and subspace MAC,
        the branches it shares a repeated eigenvalue with at every pose) and the modal
        basis checks (the content of ``summary.json``; the metrics per pose are the table's)."""
        tr = self.tracked
        branches = ({lab: {"root_label": root, "min_mac": float(np.min(tr.mac[:, k])),
                           "min_subspace_mac": float(np.min(tr.subspace_mac[:, k])),
                           "shares_frequency_with": list(tr.shared_frequency(lab)),
                           "f_min_hz": float(np.min(tr.frequencies_hz[:, k])),
                           "f_max_hz": float(np.max(tr.frequencies_hz[:, k]))}
                     for k, (lab, root) in enumerate(zip(tr.labels, tr.root_labels))} if tr is not None else {})
        return {"machine": self.machine_name, "model": self.model, "y_m": list(self.y), "a_deg": list(self.a_deg),
                "n_poses": len(self.table), "executor": self.executor, "wall_seconds": self.wall_seconds,
                "tracked_modes": branches, "modal_convergence": [mc.as_dict() for mc in self.modal]}

    def to_pandas(self):
        """The table, one row per pose (:meth:`StudyTable.to_pandas`)."""
        return self.table.to_pandas()

    def save(self, out_dir: str | os.PathLike, *, figures: bool | Sequence[str] = True) -> dict[str, Path]:
        """Write ``pose_sweep.csv``, the figures (``sweep_<name>.png`` over A, ``map_<name>.png``
        over Y x A; ``figures``: True, False or a subset of ``("lines", "maps")``), ``summary.json``
        and ``report.md`` into ``out_dir`` (:func:`~feeddrive.studies.sweep_report.write_pose_sweep`).
        Returns the paths by name."""
        from .sweep_report import write_pose_sweep

        return dict(write_pose_sweep(self, out_dir, figures=figures).files)


def _converged_for_grid(machine, y_list, a_list, tol_db: float, band_hz, settings):
    """The machine with the larger of the converged eigenmode counts at the grid's first and last
    pose (:func:`~feeddrive.studies.frf.modal_check.converged_modal_machine`), and both checks."""
    from .frf.modal_check import converged_modal_machine

    poses = [Pose(y=y_list[0], a_deg=a_list[0])]
    if (y_list[-1], a_list[-1]) != (y_list[0], a_list[0]):
        poses.append(Pose(y=y_list[-1], a_deg=a_list[-1]))
    kw = {k: settings[k] for k in ("f_min", "f_max") if settings.get(k) is not None}
    kw["n_freqs"] = int(settings.get("n_freqs", POSE_CASE_SETTINGS["n_freqs"]))
    axes = tuple(settings.get("axes", POSE_CASE_SETTINGS["axes"]))
    runs = [converged_modal_machine(machine, pose, tol_db=tol_db, axes=axes, band_hz=band_hz, **kw) for pose in poses]
    best, _ = max(runs, key=lambda r: r[1].n_eigenmodes)
    return best, tuple(check for _, check in runs)


def run_pose_sweep(machine, out_dir: str | os.PathLike | None, *, a_deg=np.arange(0, 360, 5), y=(0.0,),
                   model: str = "rigid", executor: str | Any = "processes", workers: int | None = 2,
                   scheduler: str | None = None, settings: Mapping[str, Any] | None = None,
                   progress: bool = False, figures: bool | Sequence[str] = True, track: bool = True,
                   n_track: int = N_TRACKED, modal_tol_db: float | None = MODAL_CHECK_DB,
                   modal_band_hz: float | None = MODAL_CHECK_HZ) -> PoseSweepResult:
    """Linearised metrics of :func:`pose_case` over the poses ``y x a_deg``, with tracked modes.

    Parameters
    ----------
    machine : feeddrive.Machine
    out_dir : path or None
        Writes ``pose_sweep.csv``, ``sweep_<name>.png`` (lines over A), ``map_<name>.png`` (maps
        over Y x A, with more than one Y), ``summary.json``, ``report.md`` (atomic;
        :func:`feeddrive.studies.sweep_report.write_pose_sweep`); None: nothing written.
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
    figures : bool or subset of ("lines", "maps")
        Which figures to write (:func:`feeddrive.studies.sweep_report.write_pose_sweep`).
    track : bool
        Follow the first ``n_track`` elastic modes of the first pose through the grid by their
        shapes (:func:`tracked_metrics`; along A within each Y, the first A of each Y after the
        previous Y) and add their columns; this builds and linearises every pose once more, in
        this process.
    modal_tol_db : float or None
        Flexible model: the modal basis is checked first at the grid's first and last pose
        (:func:`~feeddrive.studies.frf.modal_check.converged_modal_machine`, this tolerance in dB on
        the linearised FRFs up to ``modal_band_hz`` and on the loops' margins, peaks and
        bandwidths up to the grid's top, default
        :data:`~feeddrive.studies.frf.modal_check.MODAL_CHECK_DB`) and every pose uses the larger
        converged count (``modal``). None: the machine's ``[structure.modal]`` counts, unchecked.
        The rigid model has no modal basis (ignored).
    modal_band_hz : float or None
        Top of the band of the check's FRF comparison, Hz (default
        :data:`~feeddrive.studies.frf.modal_check.MODAL_CHECK_HZ`).

    Returns
    -------
    PoseSweepResult
        Rows in case order (y outer, A inner); ``wall_seconds`` of the whole sweep.
    """
    kind = model  # the model kind ("rigid" | "flexible")
    from ..analysis.mode_tracking import grid_parents
    from ..parameter_study.study import ParameterStudy
    from .frf.linearised import linear_model
    from ..parameter_study.results import StudyTable

    a_list = [float(a) for a in np.atleast_1d(np.asarray(a_deg, float))]
    y_list = [float(v) for v in np.atleast_1d(np.asarray(y, float))]
    if not a_list or not y_list:
        raise ValueError("a_deg and y: expected at least one value each")
    if not all(math.isfinite(v) for v in a_list + y_list):
        raise ValueError("a_deg and y: expected finite numbers")
    base = {"model": kind} | dict(settings or {})
    t0 = time.perf_counter()
    modal = ()
    if kind == "flexible" and modal_tol_db is not None:
        machine, modal = _converged_for_grid(machine, y_list, a_list, float(modal_tol_db), modal_band_hz, base)
    study = ParameterStudy(pose_case, machine=machine, settings=base,
                           grid={"settings.y": y_list, "settings.a_deg": a_list},
                           name=f"pose sweep ({kind})")
    res = study.run(None, executor=executor, workers=workers, scheduler=scheduler, cache=False,
                    progress=progress, figures=False)
    table = res.table
    if table.failed:
        c = table.failed[0]
        raise RuntimeError(f"pose sweep: {len(table.failed)} of {len(table)} poses failed, first: "
                           f"{dict(c.parameters)}: {c.error}")
    tracked = None
    if track:
        modes = []
        for yv in y_list:
            for av in a_list:
                mdl, lin = linear_model(machine, Pose(y=yv, a_deg=av), kind)
                modes.append(pose_modes(mdl, lin, n_track + 8))
        tracked, rows = tracked_metrics(modes, grid_parents(len(y_list), len(a_list)), n_track)
        table = StudyTable(table.parameters, [replace(c, metrics={**c.metrics, **rows[c.index],
                                                                  **tracked_resonances({**c.metrics, **rows[c.index]})})
                                              for c in table.cases])
    wall = time.perf_counter() - t0
    out = PoseSweepResult(table, wall, res.info.executor, res, tracked=tracked, y=tuple(y_list),
                          a_deg=tuple(a_list), modal=modal, machine_name=machine.name, model=kind)
    return out if out_dir is None else replace(out, files=out.save(out_dir, figures=figures))
