"""Writing the FRF study: the Bode figures, the FRF tables (CSV), ``summary.json`` and
``report.md`` of a computed :class:`~feeddrive.studies.frf.result.FRFStudyResult`.
Nothing here computes an FRF (:mod:`.linearised`, :mod:`.measurement` and :mod:`.study` do).
"""
from __future__ import annotations

import math
import os
from dataclasses import replace
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..._util.atomicio import atomic_write_json, atomic_write_text

__all__ = ["frf_report", "frf_csv", "write_frf_study", "csv_text"]


def csv_text(columns: Mapping[str, Any]) -> str:
    """CSV text of equal-length columns (numbers as the shortest round-tripping ``repr``)."""
    cols = list(columns.values())
    rows = [",".join(columns)]
    for i in range(len(cols[0]) if cols else 0):
        rows.append(",".join(repr(float(c[i])) if isinstance(c[i], (float, np.floating)) else str(c[i]) for c in cols))
    return "\n".join(rows) + "\n"


def _fmt(v: float, d: int = 1) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v:.{d}f}"


def frf_report(res) -> str:
    """``report.md`` of the FRF study ``res`` (:class:`~.result.FRFStudyResult`)."""
    lines = [f"# FRF study: {res.pose.label()}, {res.model} model", ""]
    lines += ["Paper Fig. 3: (a) speed-controlled plant (motor speed over motor torque), (b) closed speed loop, "
              "(c) closed position loop; linearised model with the discrete controllers, and simulated NC "
              "measurements (H1 / indirect estimate, coherence).", ""]
    s = res.summary()
    for a in res.results:
        lines += [f"## {a} axis", "", f"measured drive: {s['measured_drive'][a]}; excited: "
                  + "; ".join(f"{k}: {', '.join(v)}" for k, v in s["excited"][a].items()), ""]
        lines += ["| metric | " + " | ".join(res.metrics[a]) + " |", "|---|" + "---|" * len(res.metrics[a])]
        keys = list(dict.fromkeys(k for v in res.metrics[a].values() for k in v))
        for k in keys:
            lines.append(f"| {k[len(a) + 1:]} | " + " | ".join(_fmt(res.metrics[a][m].get(k), 2)
                                                             for m in res.metrics[a]) + " |")
        fig = res.files.get(f"figure_{a}")
        if fig is not None:
            lines += ["", f"![{a}]({fig.name})", ""]
    if res.deviations:
        lines += ["## Deviation from the measurement (simulated - measured)", "",
                  "| FRF | method | n | mag max dB | mag rms dB | phase max deg | phase rms deg |",
                  "|---|---|---|---|---|---|---|"]
        for k, d in res.deviations.items():
            name, meth = k.rsplit(":", 1)
            lines.append(f"| {name} | {meth} | {d.n_points} | {d.magnitude_db_max:.2f} | {d.magnitude_db_rms:.2f} | "
                         f"{d.phase_deg_max:.1f} | {d.phase_deg_rms:.1f} |")
    if res.measurement is not None:
        lines += ["## Simulated measurement", "", measurement_text(res.measurement), ""]
    if res.modal is not None:
        lines += ["## Modal basis", "", modal_check_text(res.modal), ""]
    lines += ["", f"wall time {res.wall_seconds:.1f} s", ""]
    return "\n".join(lines)


def measurement_text(ms) -> str:
    """One paragraph on the simulated measurement's settings (``MeasurementSettings.as_dict()``):
    the signal, the excitation amplitudes and the offset speeds."""
    def per_axis(d, unit_y, unit_a):
        return ", ".join(f"{a} {v:g} {unit_y if a == 'Y' else unit_a}" for a, v in d.items())

    off = {a: v for a, v in ms["offset_speed"].items() if v}
    return (f"{ms['signal'].upper()} ({ms['n_bits']} bits at the speed cycle, {ms['n_bits_position']} at the position "
            f"cycle; {ms['periods']} periods averaged after {ms['settle_periods']} dropped), engine {ms['engine']}. "
            f"Excitation amplitudes: torque {per_axis(ms['torque_amplitude_nm'], 'N m', 'N m')}; speed "
            f"{per_axis(ms['speed_amplitude_rad_s'], 'rad/s', 'rad/s')} (motor); position "
            f"{per_axis(ms['position_amplitude'], 'm', 'rad')}. Offset speed: "
            + (per_axis(off, "m/s", "rad/s") + " (the measured axis slides; the pose is the one at the middle of the "
               "averaged periods; the linearised FRFs of that axis are about sliding, the other axis at rest)"
               if off else "none (at rest)") + ".")


def modal_check_text(mc) -> str:
    """One paragraph on a :class:`~feeddrive.studies.frf.modal_check.ModalConvergence`: the counts
    tried, the criteria, the count used and the changes."""
    worst = ""
    if mc.metric_changes:
        last = mc.metric_changes[-1]
        if last:
            k = max(last, key=lambda key: abs(last[key]))
            worst = f"; largest last change of a loop metric {k} {last[k]:+.3g}"
    return (f"Eigenmodes per modal body tried: {', '.join(str(n) for n in mc.counts)}, until the linearised "
            f"FRFs (plant and closed speed loop of {', '.join(mc.axes)}) up to {mc.band_hz:.0f} Hz and the loops' "
            f"margins, peaks and bandwidths up to {mc.f_max_hz:.0f} Hz at {mc.pose.label()} changed by less than "
            f"{mc.tol_db:g} dB (the phase and bandwidth equivalents) over {mc.confirm} successive addition(s): "
            + (f"converged at {mc.n_eigenmodes} eigenmodes, used" if mc.converged else
               f"not converged up to {mc.counts[-1]} eigenmodes; {mc.n_eigenmodes} used")
            + (f" (FRF changes {', '.join(f'{c:.2f}' for c in mc.changes_db)} dB{worst})." if mc.changes_db else "."))


def frf_csv(r) -> str:
    """``frf_<axis>_<method>.csv``: the five FRFs of ``r`` (:meth:`~.result.AxisFRFs.columns`)."""
    return csv_text(r.columns())


def write_frf_study(res, out_dir: str | os.PathLike, *, figures: bool = True, coherence_min: float = 0.9):
    """Write ``res`` into ``out_dir`` (atomic writes): ``frf_<axis>_<method>.csv``, ``frf_<axis>.png``
    (unless ``figures`` is false), ``summary.json`` and ``report.md``.

    Returns ``res`` with ``files`` (name -> path) filled in.
    """
    from ..._util.atomicio import atomic_save_figure, new_figure
    from ..._util.output_folder import write_output_folder

    def write(out: Path) -> dict[str, Path]:
        files: dict[str, Path] = {}
        for a, by_method in res.results.items():
            for meth, r in by_method.items():
                files[f"csv_{a}_{meth}"] = atomic_write_text(out / f"frf_{a}_{meth}.csv", frf_csv(r))
            if figures:
                fig = new_figure(True, figsize=(14, 6.5), layout="constrained")
                res.plot(fig.subplots(2, 3, sharex="col"), axis=a, coherence_min=coherence_min)
                files[f"figure_{a}"] = atomic_save_figure(fig, out / f"frf_{a}.png")
        files["summary"] = atomic_write_json(out / "summary.json", res.summary(), indent=2)
        files["report"] = atomic_write_text(out / "report.md", frf_report(replace(res, files=files)))
        return files
    return replace(res, files=write_output_folder(out_dir, write, facts={"pose": res.pose.label(), "model": res.model}))
