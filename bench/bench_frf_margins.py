"""The Y speed loop's gain margin of the FRF study against the exact one of the sampled machine:
the reference machine and a machine of its class whose Y plant, as the study forms it, has an
unstable pole pair (tests/test_frf_margins.py), flexible model, Y = 0.55 m, A = 217 deg, friction
at rest.

Plain script, prints figures (CPU times by ``time.process_time``):

    python bench/bench_frf_margins.py

"Exact": the Y plant's gain factor (``torque_gain`` on both Y drives) at which the closed loops'
poles leave the unit circle (:func:`feeddrive.studies.frf.loop_poles.period_map`, bisected to
0.01 dB); "study": ``Y_gm_speed_db`` of the linearised FRF study on 400 and 8000 lines; the
unstable poles of the study's open loop (``loop_poles`` with the plan).
"""
from __future__ import annotations

import math
import time

import numpy as np

FOURTH = {"slide.mass": 1620.0, "bridge.mass": 1440.0, "bridge.inertia": 200.0, "bridge.eccentricity": 0.025,
          "a_axis.gear_stiffness": 3.0e7, "y_axis.screw.diameter": 0.052, "y_axis.guide_coulomb": 1500.0,
          "a_axis.bearing_coulomb": 200.0, "y_axis.weight_compensation": 22000.0}


def _radius(M):
    z = np.linalg.eigvals(M)
    return float(np.abs(z[np.abs(z - 1.0) >= 1e-7]).max())


def main() -> None:
    from feeddrive import Pose, load_machine, reference_machine_path
    from feeddrive.simulation.lti_engine import sampled_linear_model
    from feeddrive.studies.frf import axis_frfs, default_f_max, excitation_plan, linear_model
    from feeddrive.studies.frf.loop_poles import loop_poles, period_map

    pose = Pose(y=0.55, a_deg=217.0)
    ref = load_machine(reference_machine_path())
    for name, m in (("reference", ref), ("reference class, fourth", ref.with_values(FOURTH))):
        c0 = time.process_time()
        gms = [axis_frfs(m, pose, "Y", np.logspace(0, math.log10(default_f_max(m)), n), "flexible",
                         friction="rest").metrics()["Y_gm_speed_db"] for n in (400, 8000)]
        model, lin = linear_model(m, pose, "flexible", friction="rest")
        smp = sampled_linear_model(model, lin=lin)
        s = loop_poles(*period_map(m, model, smp, excitation_plan(m, "Y")))
        u = s[s.real > 0]
        Y = m.axis_drives("Y")

        def stable(db):
            return _radius(period_map(m, model, smp, torque_gain={n: 10 ** (db / 20) for n in Y})[0]) < 1.0

        lo, hi = 0.0, 12.0
        assert stable(lo) and not stable(hi)
        while hi - lo > 0.01:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if stable(mid) else (lo, mid)
        print(f"{name}: study gm {gms[0]:.2f} dB (400 lines) {gms[1]:.2f} dB (8000 lines); exact {lo:.2f}..{hi:.2f} dB; "
              f"unstable poles of the open loop: {len(u)}"
              + "".join(f" [{abs(p.imag) / (2 * math.pi):.1f} Hz, {p.real:+.2f} 1/s]" for p in u if p.imag >= 0)
              + f"; {time.process_time() - c0:.1f} CPU s")


if __name__ == "__main__":
    main()
