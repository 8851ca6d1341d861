"""A contact that comes to rest without reversing: Exudyn's friction connector against the
friction element's law.

Plain script, prints figures (CPU times by ``time.process_time``):

    python bench/bench_friction_stop.py

One mass (5000 kg) on the guides' friction element of the reference machine (1200 N, pre-sliding
5 um, bristle damping 2e4 N s/m), sliding at 0.01 m/s, brought to rest between 0.02 s and 0.08 s
by a force that follows a rest-to-rest deceleration (degree 7) plus the friction's sliding force,
which stays applied after the stop, as a feedforward's friction compensation does. The law
(:mod:`feeddrive.physics.friction`): the motion does not reverse, so the bristle stays at its
limit, the friction force stays ``F_c`` and balances the applied force: the mass stays where it
stopped. Printed at some instants: the mass's travel from where the law stops it and the friction
force, in Exudyn (``ObjectConnectorCoordinateSpringDamperExt`` in its bristle mode with
:meth:`~feeddrive.physics.friction.CoulombFriction.connector_parameters`, the connector of the
Exudyn machine, step 0.1 ms) and in the law stepped as the lumped plant steps it
(:meth:`~feeddrive.physics.friction.CoulombFriction.step`, the same step).
"""
from __future__ import annotations

import sys
import time

sys.exudynFast = True  # before the first import of exudyn

import numpy as np  # noqa: E402

MASS, SPEED, STEP, T_END, T_BRAKE, T_STOP = 5000.0, 0.01, 1e-4, 0.2, 0.02, 0.08


def main() -> int:
    import exudyn as exu
    import exudyn.itemInterface as eii

    from feeddrive import load_machine, reference_machine_path
    from feeddrive.flatness import rest_to_rest

    law = load_machine(reference_machine_path()).friction("Y")
    t = np.arange(0.0, T_END + STEP, STEP)
    deceleration = rest_to_rest(3, t, T_BRAKE, T_STOP, SPEED, 0.0)[1]

    def applied(s: float) -> float:
        return law.force + MASS * float(np.interp(s, t, deceleration))

    c0 = time.process_time()
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    node = mbs.AddNode(eii.Node1D(referenceCoordinates=[0.0], initialCoordinates=[0.0], initialVelocities=[SPEED]))
    mbs.AddObject(eii.ObjectMass1D(nodeNumber=node, mass=MASS))
    ground = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=mbs.AddNode(eii.NodePointGround()), coordinate=0))
    marker = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=node, coordinate=0))
    data = mbs.AddNode(eii.NodeGenericData(initialCoordinates=[1.0, 0.0, 0.0], numberOfDataCoordinates=3))
    connector = mbs.AddObject(eii.ObjectConnectorCoordinateSpringDamperExt(
        markerNumbers=[ground, marker], nodeNumber=data, **law.connector_parameters()))
    load = mbs.AddLoad(eii.LoadCoordinate(markerNumber=marker, load=0.0))

    def pre_step(mbs, s):
        mbs.SetLoadParameter(load, "load", applied(s - STEP))  # the force of the step ending at s
        return True

    mbs.SetPreStepUserFunction(pre_step)
    s_x = mbs.AddSensor(eii.SensorNode(nodeNumber=node, outputVariableType=exu.OutputVariableType.Coordinates,
                                       storeInternal=True))
    s_f = mbs.AddSensor(eii.SensorObject(objectNumber=connector, outputVariableType=exu.OutputVariableType.Force,
                                         storeInternal=True))
    mbs.Assemble()
    settings = exu.SimulationSettings()
    settings.timeIntegration.numberOfSteps = int(round(T_END / STEP))
    settings.timeIntegration.endTime = T_END
    settings.solution.sensors.writePeriod = STEP
    settings.timeIntegration.verboseMode = 0
    exu.SolveDynamic(mbs, settings)
    x_exu, f_exu = mbs.GetSensorStoredData(s_x), mbs.GetSensorStoredData(s_f)
    cpu_exu = time.process_time() - c0

    # the law, stepped with the speed of each step's start and its force held over the step
    x, v, z = 0.0, SPEED, law.initial_state()
    x_law, f_law = np.empty(t.size - 1), np.empty(t.size - 1)
    for k in range(t.size - 1):
        f, z = law.step(v, STEP, z)
        a = (applied(t[k]) - f) / MASS
        x, v = x + v * STEP + 0.5 * a * STEP ** 2, v + a * STEP
        x_law[k], f_law[k] = x, f
    t_law = t[1:]
    x_stop = float(np.interp(T_STOP, t_law, x_law))
    print(f"friction {law.force:g} N, pre-sliding {law.presliding_range:g} m; mass {MASS:g} kg from {SPEED:g} m/s "
          f"to rest at {T_STOP:g} s (Exudyn {cpu_exu:.2f} CPU s)")
    for s in (0.07, 0.08, 0.085, 0.1, 0.15, 0.2):
        i = min(int(np.searchsorted(x_exu[:, 0], s - 1e-12)), len(x_exu) - 1)
        print(f"t {s:5.3f} s: Exudyn travel {1e6 * (x_exu[i, 1] - x_stop):+9.3f} um, friction {f_exu[i, 1]:+8.1f} N; "
              f"law {1e6 * (np.interp(s, t_law, x_law) - x_stop):+7.3f} um, {np.interp(s, t_law, f_law):+8.1f} N")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
