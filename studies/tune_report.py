"""Writing a tuning (:class:`~feeddrive.studies.tune.MachineTuneResult`): the tuned machine file,
the Bode figures of the worst poses, the cases table, the positioning studies with the gains
before and after tuning, ``report.md`` and ``summary.json``. Nothing here tunes (:mod:`.tune` does).
"""
from __future__ import annotations

import math
import os
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..analysis.asymptote import ASYMPTOTE_FREQUENCIES_HZ
from .._util.atomicio import atomic_save_figure, atomic_write_json, atomic_write_text
from ..control.tune_data import SpeedSettings, TuneResult
from ..control.tune_loops import AxisLoops

__all__ = ["filter_text", "bode_figure", "write_tune_study"]


def filter_text(f) -> str:
    """A current-setpoint filter in words (kind, frequency, damping, depth)."""
    if f.type == "lowpass":
        return f"low-pass {f.frequency:.0f} Hz (d {f.damping:g})"
    return f"notch {f.frequency:.1f} Hz (d {f.damping:.3g}, depth {f.zero_damping / f.damping:.3g})"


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


def bode_figure(machine, axis: str, r: TuneResult, loops: AxisLoops, ax=None):
    """Bode plots of ``axis`` at its worst pose ``r.worst_case``, before (the gains of ``machine``,
    dashed) and after (solid), into ``ax`` ((3, 2) Axes) or a new pyplot figure; returns the figure."""
    from .._util.atomicio import new_figure

    k = [c.name for c in loops.cases].index(r.worst_case)
    case = loops.cases[k]
    f = case.f
    d0 = loops.drives[0]
    before = SpeedSettings(d0.K_pn, d0.T_nn, tuple(d0.current_filters))
    K_v_before = r.before[k].K_v
    if ax is None:
        ax = new_figure(False, figsize=(12, 10), layout="constrained").subplots(3, 2, sharex=True)
    ax = np.asarray(ax, dtype=object)
    if ax.size != 6:
        raise ValueError(f"ax: expected six axes (3 x 2), got {ax.size}")
    ax = ax.reshape(3, 2)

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
    fig = ax[0, 0].figure
    fig.suptitle(f"axis {axis}: Bode plots of the worst pose, before (dashed) and after (solid)")
    return fig


def _positioning_rows(pos: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """``{"before"|"after": {"rows": the metrics rows, "error": None or the failure}}`` of the
    positioning studies of :attr:`~.tune.MachineTuneResult.positioning`."""
    return {label: ({"rows": [], "error": r} if isinstance(r, str) else {"rows": [dict(x) for x in r.rows], "error": None})
            for label, r in pos.items()}


def _positioning_lines(pos: Mapping[str, Any]) -> list[str]:
    """The report's table of the positioning studies (``pos``: :func:`_positioning_rows`)."""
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


def write_tune_study(mt, out_dir: str | os.PathLike) -> dict[str, Path]:
    """Write the tuning ``mt`` into ``out_dir``: ``<machine name>_tuned.toml``, ``bode_<axis>.png``,
    ``cases.csv``, the positioning studies with the gains before and after tuning
    (``positioning_before/``, ``positioning_after/``, when ``mt.positioning`` holds them),
    ``report.md`` and ``summary.json``. Returns the paths by name."""
    from .._util.atomicio import new_figure
    from .._util.output_folder import write_output_folder
    from ..config.writer import save_machine

    def write(out: Path) -> dict[str, Path]:
        files: dict[str, Path] = {"machine": save_machine(mt.tuned, out / f"{mt.machine.name}_tuned.toml")}
        figs = []
        for a, r in mt.results.items():
            fig = new_figure(True, figsize=(12, 10), layout="constrained")
            bode_figure(mt.machine, a, r, mt.loops[a], fig.subplots(3, 2, sharex=True))
            figs.append(atomic_save_figure(fig, out / f"bode_{a}.png", dpi=90))
        rows = mt.cases()
        cols = list(rows[0])
        csv = [",".join(cols)] + [",".join(f"{r[c]!r}" if isinstance(r[c], float) else str(r[c]).replace(",", ";")
                                           for c in cols) for r in rows]
        files["cases.csv"] = atomic_write_text(out / "cases.csv", "\n".join(csv) + "\n")
        for label, res in mt.positioning.items():
            if not isinstance(res, str):
                res.save(out / f"positioning_{label}")
        pos = _positioning_rows(mt.positioning) if mt.positioning else None
        files["report.md"] = atomic_write_text(out / "report.md", "\n".join(_report_lines(mt, files, pos)) + "\n")
        summary = {"summary": mt.summary(), "axes": {a: r.as_dict() for a, r in mt.results.items()},
                   "K_v_feasible": dict(mt.K_v_feasible), "positioning": pos}
        files["summary.json"] = atomic_write_json(out / "summary.json", summary)
        files.update({p_.name: p_ for p_ in figs})
        return files
    return write_output_folder(out_dir, write, facts={"machine": mt.machine.name, "machine_digest": mt.machine.digest(),
                                                       "model": mt.model})


def _report_lines(mt, files: Mapping[str, Path], pos) -> list[str]:
    from .. import __version__
    from ..control.tuning import kv_from_si

    machine, req, kind = mt.machine, mt.requirements, mt.model
    lines = [f"# feeddrive tune: {machine.name}", "",
             "| | |", "|---|---|",
             f"| machine | {machine.source} (digest {machine.digest()[:16]}) |",
             f"| package version | {__version__} |",
             f"| date | {datetime.now(timezone.utc).isoformat(timespec='seconds')} |",
             f"| command | `{mt.command or 'run_tune_study'}` |",
             f"| model | {kind} |",
             f"| poses | {', '.join(p.label() for p in mt.poses)} |",
             f"| measured FRFs | {_measured_text(mt.measured)} |",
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
                     f"{r.settings.T_nn * 1e3:.3g} | {'; '.join(filter_text(f) for f in r.settings.filters)} | "
                     f"{r.worst_bandwidth_before_hz:.1f} -> {r.worst_bandwidth_hz:.1f} | {d0.K_v:.1f} -> {mt.K_v:.1f} |")
    lines += ["", "Margins: each loop broken at the torques along the axis' symmetry modes (common, gantry "
              "antiphase, main/sub antiphase) with the couplings closed; phase margin = angular distance from -1 at "
              "every gain crossover, gain margin at the -180 deg crossings with |L| < 1, an encirclement of -1 on the "
              "grid counts as a negative gain margin (`feeddrive.analysis.metrics.stability_margins`). Bandwidth and peak: the axis' closed speed loop (all drives "
              "the same speed setpoint), -3 dB and peak relative to its low-frequency asymptote (the loop "
              f"evaluated on the plant at {min(ASYMPTOTE_FREQUENCIES_HZ):g} Hz, that of a measured case its "
              "asymptote fitted to the lowest lines; not the grid's lowest line: `feeddrive.analysis.asymptote`); "
              "position loop the same for the fed-back positions.", ""]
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
        lines += ["## Positioning (paper Fig. 5 study, the gains before and after tuning)", "",
                  f"`feeddrive.studies.positioning.run_positioning_study`, {mt.positioning_model} model; details in "
                  "[positioning_before/report.md](positioning_before/report.md) and "
                  "[positioning_after/report.md](positioning_after/report.md).", "", *_positioning_lines(pos), ""]
    lines += ["## Files", "", f"- [{files['machine'].name}]({files['machine'].name}) (only `K_pn`, `T_nn`, "
              "`current_filters`, `K_v` of the drives changed)", "- [cases.csv](cases.csv)", "- [summary.json](summary.json)"]
    return lines
