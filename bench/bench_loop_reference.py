"""The reference of the loop metrics: the closed loops' bandwidths and peaks of the reference
machine (rigid, Y = 0, A = 90 deg) on grids starting at 1 Hz and at 4 Hz, referenced to the grid's
lowest line and to the low-frequency asymptote of the transfer function; with ``--simulated`` the
simulated NC measurement (Exudyn, default PRBS, no Coulomb friction) against the linearised FRF.

Plain script, prints figures (CPU times by ``time.process_time``):

    python bench/bench_loop_reference.py [--simulated]

The asymptote of a linearised closed loop comes from its model at 0.0001 Hz
(:func:`feeddrive.analysis.asymptote.model_asymptote`), that of the simulated measurement from the
linearised model at the same pose; "fit" is the asymptote fitted to the measurement's own lowest
lines (:func:`~feeddrive.analysis.asymptote.fitted_asymptote`, the way of a measured FRF).
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np


def _loops(r):
    return (("speed", r.speed_closed), ("position", r.position_closed))


def _lines(frf):
    ok = frf.valid(0.9 if frf.method != "linearised" else None) & (frf.f < frf.nyquist_hz)
    return frf.f[ok], frf.H[ok]


def grids(machine) -> None:
    from feeddrive.analysis.metrics import bandwidth, resonance_peak
    from feeddrive.studies.frf import DEFAULT_POSE, axis_frfs
    from feeddrive.studies.frf.linearised import default_f_max

    print("linearised, rigid, Y = 0, A = 90 deg; 400 log lines to the speed Nyquist")
    print("| axis | loop | grid from | first line dB | bw, lowest line (Hz) | bw, asymptote (Hz) | "
          "peak, lowest line (dB) | peak, asymptote (dB @ Hz) |")
    print("|---|---|---|---|---|---|---|---|")
    for a in ("Y", "A"):
        for f0 in (1.0, 4.0):
            r = axis_frfs(machine, DEFAULT_POSE, a, np.geomspace(f0, default_f_max(machine), 400), "rigid")
            for tag, frf in _loops(r):
                f, H = _lines(frf)
                first = abs(H[0])
                pk0, pk = resonance_peak(f, H, reference=first), resonance_peak(f, H, reference=frf.asymptote)
                print(f"| {a} | {tag} | {f0:g} Hz | {20 * math.log10(first / frf.asymptote.dc_gain):+.3f} | "
                      f"{bandwidth(f, H, reference=first):.2f} | {bandwidth(f, H, reference=frf.asymptote):.2f} | "
                      f"{pk0.relative_db:.2f} | {pk.relative_db:.2f} @ {pk.f_hz:.2f} |")


def _linear_bandwidth(f, H, dc_gain, level_db=-3.0):
    """The -3 dB point interpolated linearly between the two lines around it (dB over log f)."""
    rel = 20 * np.log10(np.abs(H) / dc_gain)
    k = int(np.nonzero(rel < level_db)[0][0])
    lf = np.log10(f)
    return float(10 ** (lf[k - 1] + (rel[k - 1] - level_db) / (rel[k - 1] - rel[k]) * (lf[k] - lf[k - 1])))


def poses(machine) -> None:
    from feeddrive.config.pose import Pose
    from feeddrive.studies.frf import axis_frfs

    print("\nthe A closed speed loop's zero-frequency gain over the A angle (Y = 0, rigid)")
    for a_deg in (0.0, 90.0, 180.0, 270.0):
        r = axis_frfs(machine, Pose(y=0.0, a_deg=a_deg), "A", np.geomspace(1.0, 3000.0, 20), "rigid")
        print(f"  A = {a_deg:5.1f} deg: {r.speed_closed.asymptote.dc_gain:.6f}")


def simulated(machine) -> None:
    from feeddrive.analysis.asymptote import fitted_asymptote
    from feeddrive.analysis.metrics import bandwidth, resonance_peak
    from feeddrive.studies.frf import DEFAULT_POSE, MeasurementSettings, axis_frfs, simulated_axis_frfs

    m = machine.with_values({"y_axis.guide_coulomb": 0.0, "a_axis.bearing_coulomb": 0.0})
    print("\nsimulated measurement (Exudyn, rigid, no Coulomb friction, default PRBS) against the linearised FRF")
    print("| axis | loop | first line (Hz, dB) | max |sim - lin| at the lines up to 3 bw (dB) | bw lin (Hz) | bw sim, lowest line | "
          "bw sim, asymptote | deviation | same, linear between lines | fit - model (dB) | peak lin (dB @ Hz) | "
          "peak sim (dB @ Hz) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for a in ("Y", "A"):
        t0 = time.process_time()
        sim = simulated_axis_frfs(m, DEFAULT_POSE, a, "rigid", settings=MeasurementSettings())
        lin = axis_frfs(m, DEFAULT_POSE, a, None, "rigid")
        for (tag, fs), (_, fl) in zip(_loops(sim), _loops(lin)):
            f, H = _lines(fs)
            g, G = _lines(fl)
            b_lin, b_sim = bandwidth(g, G, reference=fl.asymptote), bandwidth(f, H, reference=fs.asymptote)
            fit = fitted_asymptote(f, H, order=0)
            p_lin, p_sim = resonance_peak(g, G, reference=fl.asymptote), resonance_peak(f, H, reference=fs.asymptote)
            band = f <= 3.0 * b_lin                   # the lines around the bandwidth
            at_lines = axis_frfs(m, DEFAULT_POSE, a, f[band], "rigid")[fs.kind].H
            dev = float(np.max(np.abs(20 * np.log10(np.abs(H[band] / at_lines)))))
            b_chord = _linear_bandwidth(f, H, fs.asymptote.dc_gain)
            print(f"| {a} | {tag} | {f[0]:.2f}, {20 * math.log10(abs(H[0]) / fs.asymptote.dc_gain):+.2f} | {dev:.4f} | "
                  f"{b_lin:.2f} | {bandwidth(f, H, reference=abs(H[0])):.2f} | {b_sim:.2f} | "
                  f"{100 * (b_sim / b_lin - 1):+.2f} % | {100 * (b_chord / b_lin - 1):+.2f} % | "
                  f"{20 * math.log10(fit.dc_gain / fs.asymptote.dc_gain):+.4f} | "
                  f"{p_lin.relative_db:.2f} @ {p_lin.f_hz:.2f} | {p_sim.relative_db:.2f} @ {p_sim.f_hz:.2f} |")
        print(f"  ({a}: {time.process_time() - t0:.1f} CPU s)")


def main(argv=None) -> None:
    from feeddrive import load_machine, reference_machine_path

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--simulated", action="store_true", help="also the simulated measurement (about 25 CPU s)")
    args = p.parse_args(argv)
    machine = load_machine(reference_machine_path())
    t0 = time.process_time()
    grids(machine)
    poses(machine)
    print(f"  ({time.process_time() - t0:.1f} CPU s)")
    if args.simulated:
        simulated(machine)


if __name__ == "__main__":
    main()
