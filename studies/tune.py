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
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .._util.atomicio import atomic_save_figure, atomic_write_json, atomic_write_text
from .._util.output_folder import output_facts, output_writer
from .._util.deprecation import renamed, renamed_keyword
from ..control.autotune import tune_axis_loops
from ..control.tune_data import (PlantCase, SpeedSettings, TuneBounds, TuneRequirements, TuneResult,
                                 TuningInfeasibleError, default_frequencies)
from ..control.tune_loops import AxisLoops, refine_frequencies, symmetry_modes

__all__ = ["DEFAULT_POSE_GRID", "parse_pose_grid", "axis_cases", "axis_loops", "tune_axis", "MachineTuneResult",
           "tune_machine", "tuned_machine", "run_tune_study", "TuneRequirements", "TuningInfeasibleError",
           "CONTROLLER_KEYS", "TUNE_MODELS"]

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


def _models(model: str) -> tuple:
    if model not in TUNE_MODELS:
        raise ValueError(f"model: expected one of {', '.join(TUNE_MODELS)}, got {model!r}")
    return ("rigid", "flexible") if model == "both" else (model,)


def _model_case(machine, axis, pose, kind, f, drives, main_sub, modal_models=None, label=None) -> PlantCase:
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
    H = lin.frf(f, inputs=names, outputs=outputs)
    zoh = zoh_response(machine.sampling.current_cycle, f)[:, None, None]
    scale = np.array([1.0 if d.position_feedback == "direct" else 1.0 / d.motor_per_load for d in drives])
    G = H[:, :len(names)] * zoh
    Gx = H[:, len(names):] * scale[None, :, None] * zoh
    return PlantCase(label or pose.label(), f, G, Gx, "model")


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
    kinds = _models(kind)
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
            out[f"{a}: filters"] = ", ".join(_filter_text(f) for f in r.settings.filters)
        return out


def _filter_text(f) -> str:
    if f.type == "lowpass":
        return f"low-pass {f.frequency:.0f} Hz (d {f.damping:g})"
    return f"notch {f.frequency:.1f} Hz (d {f.damping:.3g}, depth {f.zero_damping / f.damping:.3g})"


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
    return MachineTuneResult(machine, tuned, final, K_v, feasible, limit, kind, poses, loops, time.time() - t0)


# ------------------------------------------------------------------------------ report ---
def _fmt(v, d=1) -> str:
    if isinstance(v, str):
        return v
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    return f"{v:.{d}f}"


def _measured_text(measured) -> str:
    items = []
    for a, m in (measured or {}).items():
        for pose, src in m.items():
            label = pose.label() if hasattr(pose, "label") else str(pose)
            name = Path(src).name if isinstance(src, (str, os.PathLike)) else getattr(src, "name", "")
            items.append(f"{a} at {label}: {name}")
    return ", ".join(items) or "none"


def _pose_table(r: TuneResult) -> list[str]:
    lines = ["| case | PM before/after (deg) | GM before/after (dB) | speed BW before/after (Hz) | "
             "speed peak before/after (dB) | K_v before/after (1/s) | pos. BW before/after (Hz) | "
             "pos. peak before/after (dB) | limiting mode after |",
             "|:---|---:|---:|---:|---:|---:|---:|---:|:---|"]
    for b, a in zip(r.before, r.after):
        lines.append(f"| {a.name} | {_fmt(b.phase_margin_deg)} / {_fmt(a.phase_margin_deg)} | "
                     f"{_fmt(b.gain_margin_db)} / {_fmt(a.gain_margin_db)} | {_fmt(b.bandwidth_hz)} / "
                     f"{_fmt(a.bandwidth_hz)} | {_fmt(b.peak_db, 2)} / {_fmt(a.peak_db, 2)} | {_fmt(b.K_v)} / "
                     f"{_fmt(a.K_v)} | {_fmt(b.position_bandwidth_hz)} / {_fmt(a.position_bandwidth_hz)} | "
                     f"{_fmt(b.position_peak_db, 2)} / {_fmt(a.position_peak_db, 2)} | "
                     f"{a.phase_margin_mode} (PM), {a.gain_margin_mode} (GM) |")
    return lines


def _bode_figure(path: Path, axis: str, r: TuneResult, loops: AxisLoops) -> Path:
    from .._util.atomicio import new_figure

    k = [c.name for c in loops.cases].index(r.worst_case)
    case = loops.cases[k]
    f = case.f
    d0 = loops.drives[0]
    before = SpeedSettings(d0.K_pn, d0.T_nn, tuple(d0.current_filters))
    K_v_before = r.before[k].K_v
    fig = new_figure(True, figsize=(12, 10))
    ax = fig.subplots(3, 2, sharex=True)

    def db(H):
        return 20 * np.log10(np.abs(H))

    for c in loops.cases:
        ax[0, 0].semilogx(c.f, db(c.common_mode()[:, 0]), lw=0.8, label=c.name)
    for cl in r.notched:
        ax[0, 0].axvspan(cl.f_lo * 0.995, cl.f_hi * 1.005, color="0.85")
    ax[0, 0].set_title("plant (common mode, guide drive), all cases; notched resonances shaded")
    ax[0, 0].set_ylabel("dB (rad/s per N m)")
    ax[0, 0].legend(fontsize=6)
    for s, lab, ls in ((before, "before", "--"), (r.settings, "after", "-")):
        C = loops.controller(s, f)
        ax[0, 1].semilogx(f, db(C), ls, label=lab)
        Lm, names = loops.modal_loops(k, s)
        for j, nm in enumerate(names):
            ax[1, 0].semilogx(f, db(Lm[:, j]), ls, lw=0.9, label=f"{lab}: {nm}")
            ax[2, 0].semilogx(f, np.degrees(np.unwrap(np.angle(Lm[:, j]))), ls, lw=0.9)
        Tax = loops.speed_matrices(k, s)[2]
        ax[1, 1].semilogx(f, db(Tax[:, 0]), ls, label=lab)
        _, Tx = loops.position_matrices(k, s, K_v_before if lab == "before" else r.K_v)
        ax[2, 1].semilogx(f, db(Tx[:, 0]), ls, label=f"{lab} (K_v {K_v_before if lab == 'before' else r.K_v:.1f} 1/s)")
    ax[0, 1].set_title("speed controller incl. current-setpoint filters")
    ax[0, 1].set_ylabel("dB (N m per rad/s)")
    ax[0, 1].legend()
    ax[1, 0].axhline(0.0, color="k", lw=0.5)
    ax[1, 0].set_title(f"open speed loops (modes), worst pose {r.worst_case}")
    ax[1, 0].set_ylabel("dB")
    ax[1, 0].legend(fontsize=6)
    ax[2, 0].axhline(-180.0, color="k", lw=0.5)
    ax[2, 0].set_ylabel("phase (deg, unwrapped)")
    ax[1, 1].axhline(-3.0, color="k", lw=0.5)
    ax[1, 1].set_title("closed speed loop (axis response, guide drive)")
    ax[1, 1].set_ylabel("dB")
    ax[1, 1].set_ylim(-40, 15)
    ax[1, 1].legend()
    ax[2, 1].set_title("closed position loop (guide drive's fed-back position)")
    ax[2, 1].set_ylabel("dB")
    ax[2, 1].set_ylim(-40, 10)
    ax[2, 1].legend()
    for a in ax[2]:
        a.set_xlabel("frequency (Hz)")
    fig.suptitle(f"axis {axis}: Bode plots of the worst pose, before (dashed) and after (solid)")
    fig.tight_layout()
    atomic_save_figure(fig, path, dpi=90)
    return path


def _positioning(machine, tuned, out_dir: Path, kind: str, kw: Mapping[str, Any]) -> dict:
    """Fig. 5 positioning metrics with the old and the new gains (peak following errors etc.)."""
    from .positioning import run_positioning_study

    kw = {"scenarios": ("joint",), "feedforwards": ("scurve_standard",), **dict(kw)}
    out = {}
    for label, m in (("before", machine), ("after", tuned)):
        try:
            res = run_positioning_study(m, out_dir / f"positioning_{label}", model=_models(kind)[-1], **kw)
            out[label] = {"rows": [dict(r) for r in res.rows], "error": None}
        except Exception as exc:  # noqa: BLE001 - a failing run (diverging, synchronism trip) is a result
            out[label] = {"rows": [], "error": f"{type(exc).__name__}: {exc}"}
    return out


def _positioning_lines(pos: Mapping[str, Any]) -> list[str]:
    from ..simulation.moves import DISPLAY_UNITS as disp

    lines = ["| scenario | feedforward | axis | peak FE before | peak FE after | RMS FE before | RMS FE after | "
             "settling before (ms) | settling after (ms) | peak torque / limit before | after |",
             "|:---|:---|:---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    notes = [f"- run with the {lab} gains failed: {pos[lab]['error']}" for lab in ("before", "after")
             if pos[lab]["error"]]
    if notes:
        lines = notes + [""] + lines
    b = {(r["scenario"], r["feedforward"], r["axis"]): r for r in pos["before"]["rows"]}
    a = {(r["scenario"], r["feedforward"], r["axis"]): r for r in pos["after"]["rows"]}
    for key in dict.fromkeys(list(b) + list(a)):
        sc, u = disp[key[2]]
        rb, ra = b.get(key, {}), a.get(key, {})

        def v(r, name, scale=sc):
            x = r.get(name)
            if x is not None and math.isinf(x):
                return "not settled"
            return "-" if x is None or not math.isfinite(x) else f"{x * scale:.3g}"
        lines.append(f"| {key[0]} | {key[1]} | {key[2]} ({u}) | {v(rb, 'peak_following_error')} | "
                     f"{v(ra, 'peak_following_error')} | {v(rb, 'rms_following_error')} | "
                     f"{v(ra, 'rms_following_error')} | {v(rb, 'settling_time', 1e3)} | {v(ra, 'settling_time', 1e3)} | "
                     f"{v(rb, 'peak_torque_ratio', 1.0)} | {v(ra, 'peak_torque_ratio', 1.0)} |")
    return lines


@output_writer("out_dir")
def run_tune_study(machine, out_dir, *, axes: Sequence[str] = ("Y", "A"), poses=None,
                   requirements: TuneRequirements = TuneRequirements(), model: str = "rigid",
                   measured: Mapping[str, Mapping] | None = None, bounds: TuneBounds = TuneBounds(),
                   frequencies=None, positioning: bool = True, positioning_kw: Mapping[str, Any] | None = None,
                   command: str | None = None) -> tuple[MachineTuneResult, dict[str, Path]]:
    """Tune, write ``<out>/<machine name>_tuned.toml``, ``report.md``, ``summary.json``, ``cases.csv``,
    ``bode_<axis>.png`` and (``positioning``) the Fig. 5 positioning study with the old and the new
    gains (``positioning_before/``, ``positioning_after/``; ``positioning_kw`` go to
    :func:`feeddrive.studies.positioning.run_positioning_study`, default the joint move with the
    standard s-curve feedforward). Returns ``(result, files)``."""
    kind = model  # the model kind ("rigid" | "flexible")
    from .. import __version__
    from ..control.tuning import kv_from_si
    from ..config.writer import save_machine

    out = Path(out_dir)
    output_facts(out, machine_digest=machine.digest(), model=kind)
    mt = tune_machine(machine, axes, poses, requirements, kind, measured, bounds, frequencies)
    files: dict[str, Path] = {}
    files["machine"] = save_machine(mt.tuned, out / f"{machine.name}_tuned.toml")
    figs = [_bode_figure(out / f"bode_{a}.png", a, r, mt.loops[a]) for a, r in mt.results.items()]
    rows = []
    for a, r in mt.results.items():
        for b, e in zip(r.before, r.after):
            rows.append({"axis": a, **{f"before_{k}": v for k, v in b.as_dict().items()},
                         **{f"after_{k}": v for k, v in e.as_dict().items() if k != "name"}})
    cols = list(rows[0])
    csv = [",".join(cols)] + [",".join(f"{r[c]!r}" if isinstance(r[c], float) else str(r[c]).replace(",", ";")
                                       for c in cols) for r in rows]
    files["cases.csv"] = atomic_write_text(out / "cases.csv", "\n".join(csv) + "\n")
    pos = _positioning(machine, mt.tuned, out, kind, positioning_kw or {}) if positioning else None
    req = requirements
    lines = [f"# feeddrive tune: {machine.name}", "",
             "| | |", "|---|---|",
             f"| machine | {machine.source} (digest {machine.digest()[:16]}) |",
             f"| package version | {__version__} |",
             f"| date | {datetime.now(timezone.utc).isoformat(timespec='seconds')} |",
             f"| command | `{command or 'run_tune_study'}` |",
             f"| model | {kind} |",
             f"| poses | {', '.join(p.label() for p in mt.poses)} |",
             f"| measured FRFs | {_measured_text(measured)} |",
             f"| requirements | phase margin >= {req.phase_margin_deg:g} deg, gain margin >= {req.gain_margin_db:g} dB, "
             f"closed speed loop peak <= {req.max_peak_db:g} dB, position loop peak <= "
             f"{req.position_peak_db + req.position_tolerance_db:g} dB"
             + (f", bandwidth >= {req.min_bandwidth_hz:g} Hz" if req.min_bandwidth_hz else "") + " |",
             f"| tuned machine | [{files['machine'].name}]({files['machine'].name}) |",
             f"| wall time | {mt.wall_time:.1f} s (tuning) |", "",
             "## Result", "",
             f"Common position gain K_v = {mt.K_v:.2f} 1/s ({kv_from_si(mt.K_v):.3f} (m/min)/mm), set by "
             f"{mt.K_v_limit}; feasible per axis: "
             + ", ".join(f"{a} {kv:.2f} 1/s" for a, kv in mt.K_v_feasible.items()) + ".", "",
             "| axis | K_pn (N m s/rad) | T_nn (ms) | filters | worst-pose speed BW before -> after (Hz) | K_v before -> after (1/s) |",
             "|:---|---:|---:|:---|---:|---:|"]
    for a, r in mt.results.items():
        d0 = machine.drives[r.drives[0]].control
        lines.append(f"| {a} | {d0.K_pn:.4g} -> {r.settings.K_pn:.4g} | {d0.T_nn * 1e3:.3g} -> "
                     f"{r.settings.T_nn * 1e3:.3g} | {'; '.join(_filter_text(f) for f in r.settings.filters)} | "
                     f"{r.worst_bandwidth_before_hz:.1f} -> {r.worst_bandwidth_hz:.1f} | {d0.K_v:.1f} -> {mt.K_v:.1f} |")
    lines += ["", "Margins: each loop broken at the torques along the axis' symmetry modes (common, gantry "
              "antiphase, main/sub antiphase) with the couplings closed; phase margin = angular distance from -1 at "
              "every gain crossover, gain margin at the -180 deg crossings with |L| < 1, an encirclement of -1 on the "
              "grid counts as a negative gain margin (`feeddrive.analysis.metrics.stability_margins`). Bandwidth and peak: the axis' closed speed loop (all drives "
              "the same speed setpoint), -3 dB and peak relative to 1 Hz; position loop the same for the fed-back "
              "positions.", ""]
    for a, r in mt.results.items():
        viol = [e.name for e in r.before if e.speed_violation(req) > 0]
        unstable = [e.name for e in r.before if e.gain_margin_db < 0]
        lines += [f"## Axis {a}", "",
                  f"Drives {', '.join(r.drives)}; worst pose after tuning: {r.worst_case}. Resonances found "
                  f"(clusters over the cases): " + ", ".join(f"{c.f_center:.1f} Hz ({c.f_lo:.1f}-{c.f_hi:.1f})"
                                                             for c in r.clusters) + ". Notched: "
                  + (", ".join(f"{c.f_center:.1f} Hz" for c in r.notched) or "none") + ".",
                  "", (f"With the shipped gains the requirements are violated at: {', '.join(viol)}." if viol else
                       "The shipped gains meet the requirements at every case.")
                  + (f" The speed loop with the shipped gains is unstable (negative gain margin: -1 encircled) at: "
                     f"{', '.join(unstable)}." if unstable else ""), "",
                  *_pose_table(r), "", f"![bode_{a}.png](bode_{a}.png)", "",
                  f"Optimiser: {r.info.get('method')}, {r.info.get('evaluations')} evaluations, "
                  f"{r.info.get('nelder_mead_message')}", ""]
    if pos is not None:
        lines += ["## Positioning (paper Fig. 5 study, old and new gains)", "",
                  f"`feeddrive.studies.positioning.run_positioning_study`, {_models(kind)[-1]} model; details in "
                  "[positioning_before/report.md](positioning_before/report.md) and "
                  "[positioning_after/report.md](positioning_after/report.md).", "", *_positioning_lines(pos), ""]
    lines += ["## Files", "", f"- [{files['machine'].name}]({files['machine'].name}) (only `K_pn`, `T_nn`, "
              "`current_filters`, `K_v` of the drives changed)", "- [cases.csv](cases.csv)", "- [summary.json](summary.json)"]
    files["report.md"] = atomic_write_text(out / "report.md", "\n".join(lines) + "\n")
    summary = {"summary": mt.summary(), "axes": {a: r.as_dict() for a, r in mt.results.items()},
               "K_v_feasible": dict(mt.K_v_feasible), "positioning": pos}
    files["summary.json"] = atomic_write_json(out / "summary.json", summary)
    for p_ in figs:
        files[p_.name] = p_
    return mt, files
