"""Pose-robust commissioning of the Y and A axes: pose grid, plant FRFs, files, report.

The tuner core is :mod:`feeddrive.control.autotune` (plant FRFs in, gains out); this module feeds
it the linearised machine over a pose grid (and measured FRFs), writes the tuned machine file and
the report.

Plant of a pose: the machine built in its static equilibrium and linearised
(:func:`feeddrive.mbs_models.linearize.linearize`, rigid or flexible, or both: ``model="both"``
gives a case of each model kind at every pose, so the gains hold on both), all torques of the axis'
drives -> their motor speeds and fed-back positions (linear scales / rotary encoders for
``position_feedback = "direct"``, else motor encoders), sampled with the zero-order hold of the
current cycle (the torque is held over each cycle), as :mod:`feeddrive.studies.frf` does. The
grid is refined per pose (:func:`~feeddrive.control.tune_loops.refine_frequencies`) until no plant
entry or modal curve turns by more than 10 deg or changes by more than 2 dB between neighbours:
the rigid model's modes have damping ratios down to ~3e-4, far narrower than a log grid.

Measured plants (``measured={pose: csv}``, :func:`feeddrive.analysis.measurements.read_frf_csv`):
the common-mode plant of the axis, motor speed of the guide drive (rad/s) per motor torque (N m)
applied equally to every drive of the axis, as a magnitude/phase CSV. Each becomes an extra case
``measured <pose>`` (a SISO loop of one drive on that plant, see
:class:`~feeddrive.control.tune_data.PlantCase`), its resonances take part in the notch placement.

Axes tuned together (:func:`tune_machine`) get one position gain: the smallest of the axes'
feasible ``K_v`` (and of the present ``K_v`` of an axis not tuned), so that interpolating axes keep
equal following behaviour. The tuned machine changes only ``drives.*.control.K_pn``, ``T_nn``,
``current_filters`` and ``K_v``.

Python::

    from feeddrive.studies.tune import tune_axis, tune_machine, run_tune_study, parse_pose_grid
    r = tune_axis(machine, "Y", parse_pose_grid("Y=0,0.3;A=0,90,180,270"))
    mt = tune_machine(machine)                     # both axes, common K_v
    mt.tuned                                       # the tuned Machine
    run_tune_study(machine, "results/tune")        # report.md, <name>_tuned.toml, figures
"""
from __future__ import annotations

import math
import os
import re
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .._util.deprecation import renamed, renamed_keyword
from ..control.autotune import tune_axis_loops
from ..control.tune_data import (PlantCase, SpeedSettings, TuneBounds, TuneRequirements, TuneResult,
                                 TuningInfeasibleError, default_frequencies)
from ..control.tune_loops import AxisLoops, refine_frequencies, symmetry_modes
from .tune_report import filter_text

__all__ = ["DEFAULT_POSE_GRID", "parse_pose_grid", "axis_cases", "axis_loops", "tune_axis", "MachineTuneResult",
           "tune_machine", "tuned_machine", "run_tune_study", "TuneRequirements", "TuningInfeasibleError",
           "CONTROLLER_KEYS", "TUNE_MODELS", "filter_text", "model_kinds"]

#: Default pose grid: Y travel (m) x A angle (deg).
DEFAULT_POSE_GRID = "Y=0,0.3;A=0,90,180,270"
#: The machine keys the tuner changes (per drive).
CONTROLLER_KEYS = ("K_pn", "T_nn", "current_filters", "K_v")


def parse_pose_grid(text: str):
    """Poses of a grid ``"Y=0,0.3;A=0,90"`` (Y in m, A in degrees; cartesian product, Y outer).

    Either part may be left out (0). Returns a tuple of :class:`~feeddrive.config.pose.Pose`.
    """
    from ..config.pose import Pose, PoseError

    values = {"Y": [0.0], "A": [0.0]}
    seen = set()
    for part in str(text).split(";"):
        if not part.strip():
            continue
        m = re.fullmatch(r"\s*([YyAa])\s*=\s*(.+?)\s*", part)
        if not m:
            raise PoseError(f"pose grid {text!r}: expected parts like 'Y=0,0.3' or 'A=0,90' separated by ';', "
                            f"got {part!r}")
        key = m.group(1).upper()
        if key in seen:
            raise PoseError(f"pose grid {text!r}: {key} given twice")
        seen.add(key)
        try:
            vals = [float(v) for v in m.group(2).split(",")]
        except ValueError:
            raise PoseError(f"pose grid {text!r}: {m.group(2)!r} is not a list of numbers") from None
        if not vals or not all(math.isfinite(v) for v in vals):
            raise PoseError(f"pose grid {text!r}: expected finite numbers for {key}")
        values[key] = vals
    return tuple(Pose(y=y, a_deg=a) for y in values["Y"] for a in values["A"])


def _axis_parts(machine, axis: str):
    from ..control.drive import DrivePars
    from ..control.mainsub import MainSubPars

    if axis not in ("Y", "A"):
        raise ValueError(f"axis: expected 'Y' or 'A', got {axis!r}")
    names = machine.axis_drives(axis)
    if not names:
        raise ValueError(f"machine {machine.name!r} has no drives on axis {axis!r}")
    guides = [g.guide for g in machine.gantry.values() if g.guide in names]
    if guides:  # the guide drive first: measured FRFs, figures and summaries refer to it
        names = (guides[0],) + tuple(n for n in names if n != guides[0])
    drives = [DrivePars.from_machine(machine, n) for n in names]
    ms = [MainSubPars.from_machine(machine, p) for p, c in machine.main_sub.items() if c.main in names]
    return names, drives, ms


#: the model kinds of a tuning case set: one of them, or both together
TUNE_MODELS = ("rigid", "flexible", "both")


def model_kinds(model: str) -> tuple:
    """The model kinds of a tuning case set (:data:`TUNE_MODELS`): ``"both"`` is rigid and flexible."""
    if model not in TUNE_MODELS:
        raise ValueError(f"model: expected one of {', '.join(TUNE_MODELS)}, got {model!r}")
    return ("rigid", "flexible") if model == "both" else (model,)


def _model_case(machine, axis, pose, kind, f, drives, main_sub, modal_models=None, label=None) -> PlantCase:
    from ..analysis.asymptote import ASYMPTOTE_FREQUENCIES_HZ
    from ..control.freqresp import zoh_response
    from ..mbs_models.assembly import build_machine
    from ..mbs_models.linearize import linearize
    from ..mbs_models.sensors import load_position_sensor

    kw = {} if modal_models is None else {"modal_models": modal_models}
    model = build_machine(machine, pose, model=kind, **kw)
    lin = linearize(model)
    names = [d.name for d in drives]
    fb = [load_position_sensor(model, d.name) if d.position_feedback == "direct" else f"motor_angle:{d.name}"
          for d in drives]
    outputs = [f"motor_speed:{n}" for n in names] + fb
    V, _ = symmetry_modes(drives, main_sub)
    n = len(names)
    # refine on the speed part, then evaluate everything on the refined grid
    f, _ = refine_frequencies(lambda x: lin.frf(x, inputs=names, outputs=outputs[:n]), f, V)
    scale = np.array([1.0 if d.position_feedback == "direct" else 1.0 / d.motor_per_load for d in drives])

    def plant(x):
        H = lin.frf(x, inputs=names, outputs=outputs)
        zoh = zoh_response(machine.sampling.current_cycle, x)[:, None, None]
        return H[:, :n] * zoh, H[:, n:] * scale[None, :, None] * zoh

    G, Gx = plant(f)
    # the same plant far below the grid: the reference of the closed loops' bandwidths and peaks
    f_low = np.sort(np.asarray(ASYMPTOTE_FREQUENCIES_HZ, float))
    G_low, Gx_low = plant(f_low)
    return PlantCase(label or pose.label(), f, G, Gx, "model", f_low, G_low, Gx_low)


def _measured_case(pose, src) -> PlantCase:
    from ..analysis.measurements import MeasuredFRF, read_frf_csv

    frf = src if isinstance(src, MeasuredFRF) else read_frf_csv(src)
    keep = frf.f > 0
    if keep.sum() < 10:
        raise ValueError(f"measured FRF {getattr(frf, 'name', src)!r}: expected at least 10 frequencies > 0 Hz")
    label = pose.label() if hasattr(pose, "label") else str(pose)
    return PlantCase.measured(f"measured {label}", frf.f[keep], frf.H[keep])


def axis_cases(machine, axis: str, poses, model: str = "rigid", frequencies=None, measured=None,
               modal_models=None) -> list[PlantCase]:
    """Plant cases of ``axis``: one per pose of the model (``model="both"``: one per pose and
    model kind, labelled ``"<pose>, rigid"`` and ``"<pose>, flexible"``), then one per measured FRF.

    ``measured``: mapping pose (Pose or text ``"Y=0,A=90"``) -> CSV path or MeasuredFRF.
    """
    kind = model  # the model kind ("rigid" | "flexible")
    from ..config.pose import Pose

    f = default_frequencies() if frequencies is None else np.asarray(frequencies, float)
    _, drives, ms = _axis_parts(machine, axis)
    kinds = model_kinds(kind)
    cases = [_model_case(machine, axis, p, v, f, drives, ms, modal_models,
                         p.label() if len(kinds) == 1 else f"{p.label()}, {v}")
             for v in kinds for p in poses]
    for pose, src in (measured or {}).items():
        cases.append(_measured_case(Pose.parse(pose) if isinstance(pose, str) else pose, src))
    if not cases:
        raise ValueError("expected at least one pose or measured FRF")
    return cases


def axis_loops(machine, axis: str, cases: Sequence[PlantCase]) -> AxisLoops:
    """:class:`~feeddrive.control.tune_loops.AxisLoops` of ``axis`` of ``machine`` around ``cases``."""
    _, drives, ms = _axis_parts(machine, axis)
    return AxisLoops(drives, ms, cases)


def _tune(machine, axis, poses, requirements, model, measured, bounds, frequencies, modal_models=None):
    cases = axis_cases(machine, axis, poses, model, frequencies, measured, modal_models)
    loops = axis_loops(machine, axis, cases)
    return tune_axis_loops(loops, requirements, bounds, axis=axis), loops


def tune_axis(machine, axis: str, poses=None, requirements: TuneRequirements = TuneRequirements(),
              model: str = "rigid", measured=None, bounds: TuneBounds = TuneBounds(),
              frequencies=None, *, variant: str | None = None) -> TuneResult:
    """Tune ``axis`` ("Y" or "A") of ``machine`` over ``poses`` (default :data:`DEFAULT_POSE_GRID`).

    Returns the :class:`~feeddrive.control.tune_data.TuneResult` (speed-loop settings common to the
    axis' drives, the axis' feasible ``K_v``, figures per pose before and after); raises
    :class:`~feeddrive.control.tune_data.TuningInfeasibleError` naming the pose and the limiting
    resonance when no settings meet ``requirements``. ``model``: the model kind of the plant cases
    (``"rigid"``, ``"flexible"`` or ``"both"``; ``variant`` is its deprecated name).
    """
    model = renamed_keyword("tune_axis", "variant", variant, "model", None if variant is not None else model)
    poses = parse_pose_grid(DEFAULT_POSE_GRID) if poses is None else tuple(poses)
    return _tune(machine, axis, poses, requirements, model, measured, bounds, frequencies)[0]


def tuned_machine(machine, results: Mapping[str, TuneResult], K_v: float, other_axes_K_v: bool = True):
    """``machine`` with the tuned controller keys of ``results`` and ``K_v`` (1/s) on every drive
    of the tuned axes (and, with ``other_axes_K_v``, of the other axes)."""
    values = {}
    for r in results.values():
        values.update(r.machine_values(K_v))
    if other_axes_K_v:
        for n in machine.drives:
            values.setdefault(f"drives.{n}.control.K_v", float(K_v))
    return machine.with_values(values)


@dataclass(frozen=True)
class MachineTuneResult:
    """Result of :func:`tune_machine`.

    ``results`` per axis (``after`` re-evaluated at the common ``K_v``), ``K_v`` the common
    position gain (1/s), ``K_v_feasible`` per tuned axis, ``K_v_limit`` what set the common value,
    ``tuned`` the tuned machine, ``loops`` per axis (for plots), ``wall_time`` s.
    """
    machine: Any
    tuned: Any
    results: Mapping[str, TuneResult]
    K_v: float
    K_v_feasible: Mapping[str, float]
    K_v_limit: str
    model: str
    poses: tuple
    loops: Mapping[str, AxisLoops] = field(default_factory=dict, repr=False)
    wall_time: float = 0.0
    requirements: TuneRequirements = TuneRequirements()
    measured: Mapping[str, Mapping] | None = None
    positioning: Mapping[str, Any] = field(default_factory=dict, repr=False)
    command: str | None = None
    variant = renamed("model")

    def summary(self) -> dict:
        from ..control.tuning import kv_from_si

        out = {"K_v_1_per_s": self.K_v, "K_v_m_min_mm": kv_from_si(self.K_v), "K_v_limit": self.K_v_limit,
               "model": self.model}
        for a, r in self.results.items():
            out[f"{a}: worst-pose speed bandwidth before (Hz)"] = r.worst_bandwidth_before_hz
            out[f"{a}: worst-pose speed bandwidth after (Hz)"] = r.worst_bandwidth_hz
            out[f"{a}: worst pose"] = r.worst_case
            out[f"{a}: K_v before (1/s)"] = r.before[0].K_v
            out[f"{a}: feasible K_v (1/s)"] = self.K_v_feasible[a]
            out[f"{a}: K_pn"] = r.settings.K_pn
            out[f"{a}: T_nn (s)"] = r.settings.T_nn
            out[f"{a}: filters"] = ", ".join(filter_text(f) for f in r.settings.filters)
        return out

    def cases(self) -> list[dict[str, Any]]:
        """One row per axis and plant case: the case's figures before and after (``before_*``,
        ``after_*``: margins, bandwidths, peaks, K_v; the rows of ``cases.csv``)."""
        rows = []
        for a, r in self.results.items():
            for b, e in zip(r.before, r.after):
                rows.append({"axis": a, **{f"before_{k}": v for k, v in b.as_dict().items()},
                             **{f"after_{k}": v for k, v in e.as_dict().items() if k != "name"}})
        return rows

    def to_pandas(self):
        """:meth:`cases` as a :class:`pandas.DataFrame`."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("MachineTuneResult.to_pandas needs pandas (pip install pandas)") from None
        return pd.DataFrame(self.cases())

    def plot(self, ax=None, *, axis: str | None = None):
        """Bode plots of ``axis`` (default: the first tuned) at its worst pose, before (dashed)
        and after (solid): the plants of every case, the speed controller, the open speed loops
        (magnitude and phase), the closed speed and position loops.

        Parameters
        ----------
        ax : (3, 2) matplotlib Axes, optional
            None: a new pyplot figure.
        axis : {"Y", "A"}, optional

        Returns
        -------
        matplotlib.figure.Figure
        """
        from .tune_report import bode_figure

        axis = next(iter(self.results)) if axis is None else axis
        if axis not in self.results:
            raise ValueError(f"axis: expected one of {', '.join(self.results)} (the tuned axes), got {axis!r}")
        return bode_figure(self.machine, axis, self.results[axis], self.loops[axis], ax)

    @property
    def positioning_model(self) -> str:
        """The model kind of the positioning studies: the flexible one where the tuning had both."""
        return model_kinds(self.model)[-1]

    def save(self, out_dir: str | os.PathLike) -> dict[str, Path]:
        """Write ``<machine name>_tuned.toml``, ``bode_<axis>.png``, ``cases.csv``, the positioning
        studies (``positioning_before/``, ``positioning_after/``, when run), ``report.md`` and
        ``summary.json`` into ``out_dir`` (:func:`~feeddrive.studies.tune_report.write_tune_study`).
        Returns the paths by name."""
        from .tune_report import write_tune_study

        return write_tune_study(self, out_dir)


def tune_machine(machine, axes: Sequence[str] = ("Y", "A"), poses=None,
                 requirements: TuneRequirements = TuneRequirements(), model: str = "rigid",
                 measured: Mapping[str, Mapping] | None = None, bounds: TuneBounds = TuneBounds(),
                 frequencies=None, modal_models=None) -> MachineTuneResult:
    """Tune ``axes`` and equalise their position gains (module docstring).

    ``measured``: per axis a mapping pose -> CSV path / MeasuredFRF (see :func:`axis_cases`).
    """
    kind = model  # the model kind ("rigid" | "flexible")
    t0 = time.time()
    poses = parse_pose_grid(DEFAULT_POSE_GRID) if poses is None else tuple(poses)
    axes = tuple(dict.fromkeys(axes))
    if not axes:
        raise ValueError("axes: expected at least one of 'Y', 'A'")
    results, loops = {}, {}
    for a in axes:
        results[a], loops[a] = _tune(machine, a, poses, requirements, kind, (measured or {}).get(a),
                                     bounds, frequencies, modal_models)
    feasible = {a: r.K_v for a, r in results.items()}
    limits = {f"axis {a} (feasible)": kv for a, kv in feasible.items()}
    for a in ("Y", "A"):
        if a not in axes and machine.axis_drives(a):
            limits[f"axis {a} (present, not tuned)"] = min(machine.drives[n].control.K_v for n in machine.axis_drives(a))
    limit = min(limits, key=limits.get)
    K_v = float(limits[limit])
    final = {}
    for a, r in results.items():
        after = [loops[a].evaluate_position(k, r.settings, K_v) for k in range(len(loops[a].cases))]
        final[a] = r.with_K_v(K_v, after)
    tuned = tuned_machine(machine, final, K_v)
    return MachineTuneResult(machine, tuned, final, K_v, feasible, limit, kind, poses, loops, time.time() - t0,
                             requirements, measured)


def _positioning(machine, tuned, kind: str, kw: Mapping[str, Any]) -> dict:
    """Fig. 5 positioning studies with the gains before and after tuning: ``{"before": result or error
    text, "after": ...}`` (a run that diverges or trips the synchronism supervision is a result)."""
    from .positioning import run_positioning_study

    kw = {"scenarios": ("joint",), "feedforwards": ("scurve_standard",), **dict(kw)}
    out = {}
    for label, m in (("before", machine), ("after", tuned)):
        try:
            out[label] = run_positioning_study(m, None, model=model_kinds(kind)[-1], **kw)
        except Exception as exc:  # noqa: BLE001 - a failing run (diverging, synchronism trip) is a result
            out[label] = f"{type(exc).__name__}: {exc}"
    return out


def run_tune_study(machine, out_dir, *, axes: Sequence[str] = ("Y", "A"), poses=None,
                   requirements: TuneRequirements = TuneRequirements(), model: str = "rigid",
                   measured: Mapping[str, Mapping] | None = None, bounds: TuneBounds = TuneBounds(),
                   frequencies=None, positioning: bool = True, positioning_kw: Mapping[str, Any] | None = None,
                   command: str | None = None) -> tuple[MachineTuneResult, dict[str, Path]]:
    """Tune (:func:`tune_machine`), run (``positioning``) the Fig. 5 positioning study with the gains
    before and after tuning (``positioning_kw`` go to
    :func:`feeddrive.studies.positioning.run_positioning_study`, default the joint move with the
    standard s-curve feedforward) and write it all into ``out_dir`` (:meth:`MachineTuneResult.save`:
    ``<machine name>_tuned.toml``, ``report.md``, ``summary.json``, ``cases.csv``,
    ``bode_<axis>.png``, ``positioning_before/``, ``positioning_after/``). Returns ``(result, files)``."""
    mt = tune_machine(machine, axes, poses, requirements, model, measured, bounds, frequencies)
    pos = _positioning(machine, mt.tuned, model, positioning_kw or {}) if positioning else {}
    mt = replace(mt, positioning=pos, command=command)
    return mt, mt.save(out_dir)
