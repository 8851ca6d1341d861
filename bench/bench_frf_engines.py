"""The simulated NC measurement of ``feeddrive frf --flexible`` on the fast engine against the
Exudyn engine and the linearisation (Y = 0, A = 90 deg).

Plain script, prints figures (CPU times by ``time.process_time``):

    PYTHONPATH=.. python bench/bench_frf_engines.py [--axes Y,A] [--settings short|frf]

``fast/exudyn``: the fast engine's measurement against the Exudyn engine's, both on the flexible
reference machine with its Coulomb friction, the same PRBS and settings. ``fast/lin``: the fast
engine's measurement of the machine without Coulomb friction (``Machine.without_coulomb_friction``)
against the linearised FRF of that machine (what ``feeddrive frf`` computes), and on the Y axis
``exudyn/lin``, the Exudyn engine's measurement of that machine against the same. Per FRF and
frequency band the largest magnitude deviation (dB) and phase deviation (deg) where the
coherence (of both measurements) is above 0.99. ``--settings short``: those of
``tests/test_fast_engine_frf.py`` (10 bits, 8 for the position loop, two periods after one
dropped; the A axis six dropped periods, its slow loops); ``frf``: those of ``feeddrive frf``.

Not measured: the Exudyn engine on the A axis without Coulomb friction (the flexible machine's
solve fails there after about 10 ms of the plant measurement, with the Python bank as well).
"""
from __future__ import annotations

import sys

sys.exudynFast = True  # before the first import of exudyn (via feeddrive)
import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

BANDS_HZ = ((0.0, 20.0), (20.0, 100.0), (100.0, 300.0), (300.0, 1000.0), (1000.0, 2000.0), (2000.0, 4000.0))
KINDS = ("plant", "speed_closed", "position_closed")
COHERENCE_MIN = 0.99


def band_deviations(f, H, ref_H, coherence):
    """Per band of ``BANDS_HZ``: (lines used, lines, max |dB|, max |deg|), or None for an empty band."""
    ok = np.nan_to_num(coherence) > COHERENCE_MIN
    r = H / ref_H
    dm, dp = np.abs(20.0 * np.log10(np.abs(r))), np.abs(np.degrees(np.angle(r)))
    out = []
    for lo, hi in BANDS_HZ:
        band = (f > lo) & (f <= hi)
        sel = band & ok
        if not band.any():
            out.append(None)
        else:
            out.append((int(sel.sum()), int(band.sum()), float(dm[sel].max()) if sel.any() else float("nan"),
                        float(dp[sel].max()) if sel.any() else float("nan")))
    return out


def _print(label, kind, rows):
    for (lo, hi), r in zip(BANDS_HZ, rows):
        if r is not None:
            print(f"  {label:12s} {kind:16s} {lo:6.0f}-{hi:5.0f} Hz: {r[0]:3d}/{r[1]:3d} lines, "
                  f"{r[2]:6.3f} dB, {r[3]:6.2f} deg", flush=True)


def main(argv=None) -> int:
    from feeddrive import load_machine, reference_machine_path
    from feeddrive.studies.frf import DEFAULT_POSE, MeasurementSettings, axis_frfs, simulated_axis_frfs

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--axes", default="Y,A")
    ap.add_argument("--settings", choices=("short", "frf"), default="short")
    args = ap.parse_args(argv)
    machine = load_machine(reference_machine_path())
    plain = machine.without_coulomb_friction()
    for axis in args.axes.split(","):
        if args.settings == "short":
            kw = dict(n_bits=10, n_bits_position=8, periods=2, settle_periods=1 if axis == "Y" else 6)
        else:
            kw = {}
        runs = {}
        cases = [("fast", machine, "fast"), ("exudyn", machine, "exudyn"), ("fast_plain", plain, "fast")]
        if axis == "Y":  # (A: see the module docstring)
            cases.append(("exudyn_plain", plain, "exudyn"))
        for label, m, eng in cases:
            c0 = time.process_time()
            runs[label] = simulated_axis_frfs(m, DEFAULT_POSE, axis, "flexible",
                                              settings=MeasurementSettings(engine=eng, **kw))
            print(f"{axis} {label}: {time.process_time() - c0:.1f} CPU s", flush=True)
        for kind in KINDS:
            a, b, p = runs["fast"][kind], runs["exudyn"][kind], runs["fast_plain"][kind]
            _print("fast/exudyn", kind, band_deviations(a.f, a.H, b.H, np.minimum(np.nan_to_num(a.coherence),
                                                                                  np.nan_to_num(b.coherence))))
            lin = axis_frfs(plain, DEFAULT_POSE, axis, p.f, "flexible")[kind].H
            _print("fast/lin", kind, band_deviations(p.f, p.H, lin, p.coherence))
            if "exudyn_plain" in runs:
                e = runs["exudyn_plain"][kind]
                _print("exudyn/lin", kind, band_deviations(e.f, e.H, lin, e.coherence))
    return 0


if __name__ == "__main__":
    sys.exit(main())
