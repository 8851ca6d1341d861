"""Writing the FRF study: the Bode figures, the FRF tables (CSV), ``summary.json`` and
``report.md`` of a computed :class:`~feeddrive.studies.frf.result.FRFStudyResult`.
Nothing here computes an FRF (:mod:`.linearised`, :mod:`.measurement` and :mod:`.study` do).
"""
from __future__ import annotations

import math
import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..._util.atomicio import atomic_write_json, atomic_write_text
from ..._util.output_folder import output_facts, output_writer
from .result import AxisFRFs, FRFStudyResult, frf_figure

__all__ = ["frf_report", "frf_csv", "write_frf_study"]


def _fmt(v: float, d: int = 1) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v:.{d}f}"


def frf_report(res: FRFStudyResult) -> str:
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


def frf_csv(r: AxisFRFs) -> str:
    rows = ["kind,frequency_hz,magnitude_db,phase_deg,coherence"]
    for frf in list(r) + [r.speed_open, r.position_open]:
        mag, ph = frf.magnitude_db(), frf.phase_deg()
        coh = frf.coherence if frf.coherence is not None else np.full(frf.f.size, np.nan)
        for i in range(frf.f.size):
            rows.append(f"{frf.kind},{frf.f[i]:.9g},{mag[i]:.9g},{ph[i]:.9g},{coh[i]:.6g}")
    return "\n".join(rows) + "\n"


@output_writer("out_dir")
def write_frf_study(res: FRFStudyResult, out_dir: str | os.PathLike, *, figures: bool = True,
                    coherence_min: float = 0.9, machine=None) -> FRFStudyResult:
    """Write ``res`` into the output folder ``out_dir`` (one run,
    :mod:`feeddrive._util.output_folder`): ``frf_<axis>_<method>.csv``, ``frf_<axis>.png`` (unless
    ``figures`` is false), ``summary.json`` and ``report.md``; the CSVs name the pose, the model
    and (given ``machine``) the machine digest in their header lines.

    Returns ``res`` with ``files`` (name -> path) filled in.
    """
    out = Path(out_dir)
    facts = {"machine_digest": machine.digest()} if machine is not None else {}
    engine = dict(res.measurement or {}).get("engine")
    output_facts(out, **facts, pose=res.pose.label(), model=res.model,
                 **({"engine": engine} if engine else {}))
    files: dict[str, Path] = {}
    for a, by_method in res.results.items():
        for meth, r in by_method.items():
            p = out / f"frf_{a}_{meth}.csv"
            atomic_write_text(p, frf_csv(r))
            files[f"csv_{a}_{meth}"] = p
        if figures:
            p = out / f"frf_{a}.png"
            frf_figure(res, a, p, coherence_min=coherence_min)
            files[f"figure_{a}"] = p
    res = replace(res, files=files)
    p = out / "summary.json"
    atomic_write_json(p, res.summary(), indent=2)
    files["summary"] = p
    p = out / "report.md"
    atomic_write_text(p, frf_report(res))
    files["report"] = p
    return replace(res, files=files)
