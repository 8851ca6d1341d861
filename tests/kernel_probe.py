"""Run the fast engine's compiled loop once (a swing of A and a Y step through the friction of the
reference machine) and print, as one JSON line, what numba did: the package's location, the loop's
disk-cache hits and misses, its cache folder, the CPU time of the run and a checksum of the motor
torques.

Run as a script (``python kernel_probe.py``) with the package to probe first on ``PYTHONPATH``: the
test of the compiled kernels' cache (tests/test_hostile_caches.py) runs it on copies of the package.
"""
from __future__ import annotations

import json
import math
import sys
import time

sys.exudynFast = True


def main() -> None:
    import numpy as np

    import feeddrive
    from feeddrive import load_machine, reference_machine_path
    from feeddrive.config.pose import Pose
    from feeddrive.control.bank import ControllerBank
    from feeddrive.control.setpoints import AxisSetpoints
    from feeddrive.simulation.fast import kernel
    from feeddrive.simulation.fast.engine import FastMachine

    machine = load_machine(reference_machine_path())
    fm = FastMachine.identify(machine, y_range=(0.0, 0.6), n_a=6, table_step_deg=4.0)
    pose = Pose(y=0.1, a_deg=20.0)
    T = 0.03

    def ramp(t0, x0, dx, d):
        return np.array([0.0, t0, t0 + d, 1e3]), np.array([x0, x0, x0 + dx, x0 + dx])

    bank = ControllerBank.from_machine(
        machine, [AxisSetpoints("Y", position=ramp(0.002, pose.y, 50e-6, 0.01)),
                  AxisSetpoints("A", position=ramp(0.004, pose.a, math.radians(1.5), 0.02))],
        t_end=T + 0.01,
        initial_torque=dict(zip(machine.drives, (float(v) for v in fm.start_model(pose).holding_torques))))
    c0 = time.process_time()
    res = fm.simulate(bank, T, start=pose)
    cpu = time.process_time() - c0
    U = res.torque                       # the run raises where the loop stops early
    stats = kernel._loop.stats
    print(json.dumps({"package": feeddrive.__file__, "steps": int(res.steps),
                      "hits": sum(stats.cache_hits.values()), "misses": sum(stats.cache_misses.values()),
                      "cache": str(stats.cache_path), "cpu_s": cpu,
                      "torque_checksum": float(np.sum(np.abs(U)))}))


if __name__ == "__main__":
    main()
