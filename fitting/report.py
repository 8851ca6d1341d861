"""The texts of a fit: ``report.md`` and the comments of ``fitted.toml``."""
from __future__ import annotations

import math
from typing import Mapping

__all__ = ["fit_report", "fitted_notes", "parameter_table", "residual_table"]


def _g(v: float) -> str:
    return "-inf" if v == -math.inf else "inf" if v == math.inf else f"{v:.4g}"


def _interval(lo: float, hi: float) -> str:
    """``[lo, hi]`` with 4 significant digits, more where 4 would print a narrow interval as one
    value (a well-determined key: ``[1619.9, 1620.5]``, not ``[1620, 1620]``)."""
    for digits in range(4, 13):
        a, b = (_g(v) if not math.isfinite(v) else f"{v:.{digits}g}" for v in (lo, hi))
        if a != b:
            break
    return f"[{a}, {b}]"


def fitted_notes(result) -> dict[str, str]:
    """``{dotted key: comment}`` for ``fitted.toml``: start value and 95 % interval of every fitted
    key (an axis-level key on every drive of its axis)."""
    from ..config.machine import expand_axis_keys

    notes = {}
    for p in result.parameters:
        unit = f" {p.unit}" if p.unit and p.unit != "-" else ""
        text = (f"fitted (start {_g(p.start)}{unit}, 95 % interval {_interval(*p.ci95)}{unit}"
                f"{'' if p.determined else ', not determined by the measurements'})")
        keys = list(expand_axis_keys({p.key: 0.0}, result.machine.drives)) if p.key.startswith("axes.") else [p.key]
        for k in keys:
            notes[k] = text
    return notes


def parameter_table(result, truth: Mapping[str, float] | None = None) -> list[str]:
    """Markdown rows: key, (true,) start, fitted, 95 % interval, change, determined."""
    head = "| key | " + ("true | " if truth else "") + "start | fitted | 95 % interval | change | determined |"
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for p in result.parameters:
        true = f"{_g(truth[p.key])} | " if truth else ""
        lines.append(f"| {p.key} | {true}{_g(p.start)} | {_g(p.value)} | {_interval(*p.ci95)} | "
                     f"{100 * p.change:+.1f} % | {'yes' if p.determined else '**no**'} |")
    return lines


def residual_table(result) -> list[str]:
    """Markdown rows: per measurement the RMS magnitude and phase error before and after."""
    lines = ["| measurement | lines | magnitude rms dB (start -> fitted) | phase rms deg (start -> fitted) | "
             "largest magnitude dB (fitted) |", "|---|---|---|---|---|"]
    for label, b, a in zip(result.labels, result.residual_start, result.residual_fit):
        lines.append(f"| {label} | {a['n_lines']} | {b['magnitude_rms_db']:.2f} -> {a['magnitude_rms_db']:.2f} | "
                     f"{b['phase_rms_deg']:.1f} -> {a['phase_rms_deg']:.1f} | {a['magnitude_max_db']:.2f} |")
    return lines


def fit_report(result, files: Mapping[str, object] | None = None) -> str:
    """``report.md`` of a :class:`~.result.FitResult` (``files``: the figures written beside it)."""
    files = dict(files or {})
    ms = result.measurements
    lines = [f"# Model fit: {result.machine.name}, {result.model} model", "",
             f"{len(ms)} FRF measurements{f' and {len(result.friction)} friction measurements' if result.friction else ''} "
             f"from {result.source} at {len(set((m.pose.y, m.pose.a_deg) for m in ms))} "
             f"pose(s), {len(result.parameters)} parameters; solver {result.strategy} "
             f"({len(result.stages)} stage(s), {result.n_evaluations} model evaluations, {result.cpu_seconds:.1f} s CPU "
             f"in this process, executor {result.executor}).", ""]
    if result.warnings:
        lines += ["## Warnings", ""] + [f"- {w}" for w in result.warnings] + [""]
    lines += ["## Parameters", ""] + parameter_table(result) + [""]
    idf = result.identifiability
    lines += ["## What the measurements determine", ""]
    if idf.sentences:
        lines += [f"- {s}" for s in idf.sentences] + [""]
    else:
        lines += ["Every fitted parameter is determined (its 95 % interval within +-10 % of its value)."]
        lines += [""]
    lines += [f"Singular values of the scaled Jacobian: {', '.join(f'{s:.3g}' for s in idf.singular_values)}; "
              f"residual scatter {idf.sigma:.3g} (Np or rad, coherence-weighted; {8.686 * idf.sigma:.2f} dB, "
              f"{math.degrees(idf.sigma):.2f} deg).", ""]
    keys = list(idf.keys)
    if len(keys) > 1:
        lines += ["Correlations:", "", "| | " + " | ".join(keys) + " |", "|---|" + "---|" * len(keys)]
        for i, k in enumerate(keys):
            lines.append(f"| {k} | " + " | ".join(f"{idf.correlation[i, j]:+.2f}" for j in range(len(keys))) + " |")
        lines.append("")
    lines += ["## Residual per measurement", ""] + residual_table(result) + [""]
    if result.friction:
        lines += ["Friction runs (constant speed, torque against speed):", "",
                  "| measurement | runs | torque rms N m (start -> fitted) | largest N m (fitted) |", "|---|---|---|---|"]
        for fm, b, a in zip(result.friction, result.residual_friction_start, result.residual_friction_fit):
            lines.append(f"| {fm.name or fm.label} | {a['n_runs']} | {b['torque_rms_nm']:.3g} -> "
                         f"{a['torque_rms_nm']:.3g} | {a['torque_max_nm']:.3g} |")
        lines.append("")
    lines += ["## Measurements", "", "| # | file | axis | kind | pose | band Hz | offset speed | friction model | "
              "amplitude |", "|---|---|---|---|---|---|---|---|---|"]
    for i, m in enumerate(ms):
        band = "all" if m.band is None else f"{m.band[0]:g}-{m.band[1]:g}"
        unit = "m/s" if m.axis == "Y" else "rad/s"
        lines.append(f"| {i + 1} | {m.name} | {m.axis} | {m.kind} | {m.pose.label()} | {band} | "
                     f"{f'{m.offset_speed:g} {unit}' if m.offset_speed else 'none (at rest)'} | {m.friction} | "
                     f"{'-' if m.amplitude is None else f'{m.amplitude:g}'} |")
    lines.append("")
    if "overview" in files:
        lines += ["## Bode overlays (measured, start, fitted)", "", f"![overview]({files['overview'].name})", ""]
        for i in range(len(ms)):
            f = files.get(f"figure_{i + 1}")
            if f is not None:
                lines += [f"![{result.labels[i]}]({f.name})", ""]
    if result.sensitivities:
        lines += ["## Sensitivities", "", "| key | Jacobian column |", "|---|---|"]
        lines += [f"| {k} | {v} |" for k, v in result.sensitivities.items()] + [""]
    lines += ["## Solver stages", "", "| stage | band up to Hz | cost | evaluations |", "|---|---|---|---|"]
    for i, st in enumerate(result.stages):
        b = "all" if st.get("band_hz") is None else f"{st['band_hz']:.0f}"
        lines.append(f"| {i + 1} | {b} | {st['cost']:.4g} | {st['nfev']} |")
    lines.append("")
    return "\n".join(lines)
