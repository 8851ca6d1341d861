"""The Coulomb friction of the shipped machine in the FRF: the simulated NC measurement (as
``feeddrive frf``: PRBS, H1 / indirect estimate, rigid variant, Y = 0, A = 90 deg) against the two
linearisations of the machine's friction.

Plain script, prints figures (CPU times by ``time.process_time``):

    python bench/bench_frf_friction.py [--axes Y,A] [--settings frf|short] [--offset SPEED] [--y Y]
                                       [--engine exudyn|fast] [--kinds plant,...] [--scale S]
                                       [--offset-step] [--no-coulomb] [--flexible]

``modelled``: the linearisation the FRF study models the measurement with
(``measurement_friction``): at rest both axes about rest (the guides and bearings stick within
their pre-sliding range: the bristle stiffness ``F_c / z_c`` and damping), what a measurement at
rest sees while the excitation's displacement stays within the pre-sliding range; with an offset
speed (``--offset``, load side, m/s or rad/s) the measured axis sliding and the other at rest.
``sliding``: both axes about sliding, the linearisation without the Coulomb friction (its sliding
force does not change with the speed). Per frequency band the largest magnitude deviation (dB, with its frequency)
and phase deviation (deg) of the measurement from each model where the coherence is above 0.9,
and the peak displacement of the measured axis' load during the plant measurement against its
pre-sliding range. ``--settings frf``: the measurement settings of ``feeddrive frf`` (default);
``short``: those of ``tests/test_studies_frf.py``; ``--scale``: the excitation amplitudes times
``S`` (default 1: those of ``feeddrive frf``); ``--y``: the pose's Y (m; default 0, A = 90 deg;
an offset speed on Y needs travel below it). ``--engine fast`` measures on the fast engine
(flexible model); ``--flexible`` the Exudyn engine's flexible model. ``--offset-step``: the offset's speed as a step at the start instead of its
smooth ramp (``MeasurementSettings.offset_ramp`` 0 for every measurement), to show what the ramp
removes; ``--no-coulomb``: the machine without its Coulomb friction (both models are then the
linearisation without it).
"""
from __future__ import annotations

import argparse
import time

import numpy as np

BANDS_HZ = ((0.0, 10.0), (10.0, 20.0), (20.0, 50.0), (50.0, 100.0), (100.0, 200.0), (200.0, 400.0),
            (400.0, 1000.0), (1000.0, 4000.0))
KINDS = ("plant", "speed_closed", "position_closed")


def deviations(sim, lin_H):
    """Per band of ``BANDS_HZ``: (points with coherence > 0.9, points, dB at the largest |dB|, its
    frequency Hz, largest |deg|), or None for an empty band."""
    ok = np.nan_to_num(sim.coherence) > 0.9
    dm = 20.0 * np.log10(np.abs(sim.H) / np.abs(lin_H))
    dp = np.degrees(np.abs(np.angle(sim.H / lin_H)))
    out = []
    for lo, hi in BANDS_HZ:
        band = (sim.f > lo) & (sim.f <= hi)
        sel = band & ok
        if not band.any():
            out.append(None)
        elif not sel.any():
            out.append((0, int(band.sum()), float("nan"), float("nan"), float("nan")))
        else:
            i = int(np.argmax(np.abs(dm[sel])))
            out.append((int(sel.sum()), int(band.sum()), float(dm[sel][i]), float(sim.f[sel][i]), float(dp[sel].max())))
    return out


def plant_displacement(machine, pose, axis, model, settings) -> float:
    """Peak displacement of the measured axis' load (m or rad) from its start during the plant
    measurement, its offset ramp removed."""
    from feeddrive.studies.frf import measurement as meas
    from feeddrive.studies.frf.excitation import excitation_plan

    plan = excitation_plan(machine, axis, "all")
    log, r, L, dt = meas._simulate_measurement(machine, pose, model, "plant", plan, settings,
                                               settings.torque_amplitude[axis], {}, axis=axis)
    x = log.drive(plan["measured"][0]).position_actual[:log.rows]
    v = float(settings.offset_speed.get(axis, 0.0))
    t = np.arange(x.size) * machine.sampling.current_cycle
    x = x - x[0] - v * t
    return float(np.max(np.abs(x - np.mean(x)))) if v else float(np.max(np.abs(x)))


def main(argv=None) -> int:
    from feeddrive import Pose, load_machine
    from feeddrive.studies.frf.linearised import axis_frfs, linear_model
    from feeddrive.studies.frf.measurement import MeasurementSettings, measurement_friction, simulated_axis_frfs
    
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--axes", default="Y,A")
    ap.add_argument("--settings", choices=("frf", "short"), default="frf")
    ap.add_argument("--offset", type=float, default=0.0)
    ap.add_argument("--engine", choices=("exudyn", "fast"), default="exudyn")
    ap.add_argument("--kinds", default=",".join(KINDS))
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--y", type=float, default=0.0)
    ap.add_argument("--offset-step", action="store_true")
    ap.add_argument("--no-coulomb", action="store_true")
    ap.add_argument("--flexible", action="store_true")
    args = ap.parse_args(argv)
    machine = load_machine("reference")
    if args.no_coulomb:
        machine = machine.without_coulomb_friction()
    if args.offset_step:
        MeasurementSettings.offset_ramp = lambda self, machine, kind: 0.0
    pose = Pose(y=args.y, a_deg=90.0)
    model = "flexible" if args.engine == "fast" or args.flexible else "rigid"
    print(f"Coulomb friction: guides {machine.y_axis.guide_coulomb:g} N, "
          f"pre-sliding {machine.y_axis.presliding_range:g} m; "
          f"bearings {machine.a_axis.bearing_coulomb:g} N m, {machine.a_axis.presliding_range:g} rad; "
          f"pose {pose}, {model}, engine {args.engine}, offset {args.offset:g}")
    kinds = tuple(args.kinds.split(","))
    for axis in args.axes.split(","):
        base = MeasurementSettings()
        kw = dict(engine=args.engine, offset_speed={axis: args.offset} if args.offset else {},
                  **{name: {ax: args.scale * x for ax, x in getattr(base, name).items()}
                     for name in ("torque_amplitude", "speed_amplitude", "position_amplitude")})
        st = MeasurementSettings(**kw) if args.settings == "frf" else MeasurementSettings(
            n_bits=10, n_bits_position=8, periods=2 if axis == "Y" else 4, settle_periods=1 if axis == "Y" else 6, **kw)
        t0 = time.process_time()
        sim = simulated_axis_frfs(machine, pose, axis, model, settings=st, kinds=kinds)
        print(f"\n{axis}: simulated measurement {time.process_time() - t0:.1f} CPU s")
        if "plant" in kinds:
            t0 = time.process_time()
            z_c = machine.friction(axis).presliding_range
            dx = plant_displacement(machine, pose, axis, model, st)
            print(f"  plant measurement: peak displacement {dx:.3g} ({dx / z_c:.1%} of the pre-sliding range), "
                  f"{time.process_time() - t0:.1f} CPU s")
        lins = {"modelled": measurement_friction(axis, st), "sliding": "sliding"}
        for name, fr in lins.items():
            ml = linear_model(machine, pose, model, friction=fr)
            for kind in kinds:
                H = axis_frfs(machine, pose, axis, sim[kind].f, model, model_and_lin=ml)[kind].H
                cells = []
                for (lo, hi), d in zip(BANDS_HZ, deviations(sim[kind], H)):
                    if d is None:
                        continue
                    n_ok, n, db, f, deg = d
                    cells.append(f"{lo:g}-{hi:g} Hz: " + (f"{db:+.2f} dB at {f:.1f} Hz, {deg:.1f} deg" if n_ok
                                                           else f"coherence < 0.9 ({n})"))
                print(f"  {kind:15s} {name:8s} " + "; ".join(cells))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
