"""Step-convergence checks of the nonlinear Exudyn machine, kept out of the test suite.

The long comparisons that halve the mechanics step (and extrapolate, Richardson): each asserts
what it measured, and the script exits with 1 if a check fails.

Plain script (CPU times by ``time.process_time``):

    python bench/bench_convergence.py [friction-step] [fast-exudyn]      # default: both

``friction-step``: the shipped Coulomb friction on the flexible reference machine at its default
settings (solver "lean"), a Y step of 50 um and an A swing of 1.5 deg, each in 20 ms (both travel
10 and 2600 times their pre-sliding ranges: they slide), run at one current cycle per step and at
half of it: the run is converged in its step when the control deviations move by less than 4 %
(Y) and 1 % (A) of their peaks (the impulse hold is second order, the friction contacts' modes are
decided once per step; measured 0.68 % Y, 0.0065 % A). The run
at the default step alone is a test (``tests/test_coulomb_friction.py``: it runs to the end and
slides in both laws).

``fast-exudyn``: the fast engine against the nonlinear Exudyn machine on a fast A swing (1.5 deg in
25 ms, the sub motors cross their gear dead band) with a Y step, from rest at the origin (screws
as a constant 4e8 N/m, the shipped Coulomb friction with its pre-sliding: the engine's bristle
step against Exudyn's friction contacts, stepped by the same law): Exudyn with 1 and 2 sub-steps
per current cycle meets the engine within 3 % of the peak control deviation on Y and 1 % on A at
both steps. The guides and bearings stick and slip (measured 0.98 % and 0.24 % on Y at one and two
sub-steps, 0.022 % and 0.019 % on A).
"""
from __future__ import annotations

import argparse
import math
import sys
import time

sys.exudynFast = True  # noqa: E402 - before the first import of exudyn
import numpy as np  # noqa: E402


def _ramp(t0, x0, dx, duration):
    return np.array([0.0, t0, t0 + duration, 1e3]), np.array([x0, x0, x0 + dx, x0 + dx])


def friction_step() -> list[str]:
    """Failures of the friction run's step convergence (module docstring); prints the figures."""
    import feeddrive as fd
    from feeddrive.config.pose import Pose
    from feeddrive.control.bank import ControllerBank
    from feeddrive.control.setpoints import AxisSetpoints
    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.simulation.exudyn_engine import simulate

    c0 = time.process_time()
    m = fd.load_machine("reference")
    pose, T = Pose(y=0.0, a_deg=0.0), 0.035
    ex = build_machine(m, pose, model="flexible", backlash=True)
    runs = {}
    for sub in (1, 2):
        bank = ControllerBank.from_machine(
            m, [AxisSetpoints("Y", position=_ramp(0.002, 0.0, 50e-6, 0.02)),
                AxisSetpoints("A", position=_ramp(0.004, 0.0, math.radians(1.5), 0.02))],
            t_end=T + 0.01, initial_torque=dict(zip(m.drives, (float(v) for v in ex.holding_torques))))
        simulate(ex, T, step=m.sampling.current_cycle / sub, controller=bank)
        runs[sub] = bank
    rows = runs[1].log.rows
    failures = []
    for n in ("Y1", "A_left_main"):
        e1, e2 = (runs[s].log.drive(n).control_deviation[:rows] for s in (1, 2))
        share = float(np.max(np.abs(e1 - e2)) / np.max(np.abs(e2)))
        limit = 0.04 if n == "Y1" else 0.01
        ok = share < limit
        print(f"friction-step {n}: halving the step moves the control deviation by {100 * share:.3g} % of its "
              f"peak (limit {100 * limit:g} %): {'ok' if ok else 'FAILED'}")
        if not ok:
            failures.append(f"friction-step {n}: {100 * share:.3g} %")
    print(f"friction-step: {time.process_time() - c0:.1f} CPU s")
    return failures


def fast_exudyn() -> list[str]:
    """Failures of the fast engine's comparison with Exudyn at two steps (module docstring)."""
    from feeddrive import load_machine, reference_machine_path
    from feeddrive.config.pose import Pose
    from feeddrive.control.bank import ControllerBank
    from feeddrive.control.setpoints import AxisSetpoints
    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.simulation.exudyn_engine import simulate
    from feeddrive.simulation.fast.engine import FastMachine

    c0 = time.process_time()
    T = 0.035
    pose = Pose(y=0.0, a_deg=0.0)
    # the screws as a constant 4e8 N/m: with the screw geometry of the reference machine at Y = 0
    # (4.94e8 N/m) the flexible Exudyn run at half a current cycle per step stops at t = 3.03 ms
    # (Newton, solvers "fast" and "lean" alike; one step per cycle runs), a solver matter outside
    # this comparison; with the shipped Coulomb friction, the friction element's law in both engines
    machine = load_machine(reference_machine_path()).with_values({"y_axis.screw_stiffness": 4.0e8})
    fm = FastMachine.identify(machine, y_range=(0.0, 0.6), n_a=6, table_step_deg=4.0)
    ex = build_machine(machine, pose, model="flexible", backlash=True)    # at rest: the same start

    def bank(holding):
        return ControllerBank.from_machine(
            machine, [AxisSetpoints("Y", position=_ramp(0.002, pose.y, 50e-6, 0.02)),
                      AxisSetpoints("A", position=_ramp(0.004, pose.a, math.radians(1.5), 0.02))],
            t_end=T + 0.01, initial_torque=dict(zip(machine.drives, (float(v) for v in holding))))

    Tc = machine.sampling.current_cycle
    runs = {}
    for m in (1, 2):
        b = bank(ex.holding_torques)
        simulate(ex, T, step=Tc / m, controller=b, solver="fast")
        runs[m] = b
    b_f = bank(fm.start_model(pose).holding_torques)
    r_f = fm.simulate(b_f, T, start=pose)
    failures = []
    crossed = float(np.min(np.abs(r_f["mesh:A_left_sub"]))) < 0.5 * machine.a_axis.backlash
    print(f"fast-exudyn: the sub motor's mesh crossed the dead band: {'ok' if crossed else 'FAILED'}")
    if not crossed:
        failures.append("fast-exudyn: the dead band was not crossed")
    rows = b_f.log.rows
    for n in ("Y1", "A_left_main", "A_right_main"):
        fe = {m: b.log.drive(n).control_deviation[:rows] for m, b in runs.items()}
        f = b_f.log.drive(n).control_deviation[:rows]
        peak = np.max(np.abs(f))
        d1, d2 = (float(np.max(np.abs(fe[m] - f))) for m in (1, 2))
        limit = 0.03 if n == "Y1" else 0.01
        ok = d1 < limit * peak and d2 < limit * peak
        print(f"fast-exudyn {n}: Exudyn - engine {100 * d1 / peak:.3g} % (1 sub-step), {100 * d2 / peak:.3g} % (2) "
              f"of the peak (limit {100 * limit:g} %): {'ok' if ok else 'FAILED'}")
        if not ok:
            failures.append(f"fast-exudyn {n}: {d1 / peak:.3g}, {d2 / peak:.3g}")
    print(f"fast-exudyn: {time.process_time() - c0:.1f} CPU s")
    return failures


CHECKS = {"friction-step": friction_step, "fast-exudyn": fast_exudyn}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("checks", nargs="*", metavar="CHECK", help=f"any of {', '.join(CHECKS)} (default: all)")
    args = p.parse_args(argv)
    unknown = [c for c in args.checks if c not in CHECKS]
    if unknown:
        p.error(f"unknown check {', '.join(map(repr, unknown))}: expected any of {', '.join(CHECKS)}")
    failures = []
    for name in args.checks or CHECKS:
        failures += CHECKS[name]()
    if failures:
        print("FAILED: " + "; ".join(failures))
        return 1
    print("all checks passed")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
