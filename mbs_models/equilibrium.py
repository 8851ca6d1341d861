"""Static equilibrium of the assembled machine: the motors held, the holding torques, at rest.

:func:`~.assembly.build_machine` solves the static equilibrium under gravity with every motor
held at its pose position (penalty locks: the Y masses to ground, the rotors to the slide), reads
the holding torques, then releases the locks: the model then rests in equilibrium with the motors
free when it is driven by ``holding_torques`` (motor side, N m). With backlash, each loaded mesh is
set into tooth contact on its loaded flank (the rotor is moved by half the dead band).
:func:`bring_to_rest` then offsets the held motor positions so that the measuring systems read the
pose exactly.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

import exudyn as exu

from .machine_model import DriveHandle, MachineModel, ModelAssemblyError, apply_motor_torque

__all__ = ["LOCK_STIFFNESS_FACTOR", "copy_state", "set_state_as_initial", "static_settings", "solve_equilibrium",
           "bring_to_rest"]

#: lock stiffness for the static solve, relative to the stiffness the lock acts against (the holding
#: torques are the lock forces at the solved state, exact whatever the factor; 1e5 made the static
#: Jacobian too ill-conditioned at some poses)
LOCK_STIFFNESS_FACTOR = 1.0e3


def copy_state(mbs, source, target) -> None:
    """Copy the state (ODE2 coordinates and velocities, AE and data coordinates) of configuration
    ``source`` into ``target`` (``exu.ConfigurationType`` members)."""
    sd = mbs.systemData
    sd.SetODE2Coordinates(sd.GetODE2Coordinates(source), target)
    sd.SetODE2Coordinates_t(sd.GetODE2Coordinates_t(source), target)
    sd.SetAECoordinates(sd.GetAECoordinates(source), target)
    sd.SetDataCoordinates(sd.GetDataCoordinates(source), target)


def set_state_as_initial(mbs) -> None:
    """Copy the current state (coordinates, velocities, data) into the initial state."""
    copy_state(mbs, exu.ConfigurationType.Current, exu.ConfigurationType.Initial)


def static_settings() -> "exu.SimulationSettings":
    ss = exu.SimulationSettings()
    ss.staticSolver.verboseMode = 0
    ss.staticSolver.newton.relativeTolerance = 1e-8  # the round-off floor with the lock springs is ~1e-9
    ss.staticSolver.newton.absoluteTolerance = 1e-6
    ss.staticSolver.numberOfLoadSteps = 1
    ss.staticSolver.adaptiveStep = True
    ss.solution.file.write = False
    ss.solution.sensors.writePeriod = 1e9
    ss.show.computationTime = False
    ss.show.statistics = False
    return ss


def _set_locks(model: MachineModel, on: bool) -> None:
    mbs = model.mbs
    for d in model.drives.values():
        mbs.SetObjectParameter(d.lock, "stiffness", d.lock_stiffness if on else 0.0)
        mbs.SetObjectParameter(d.lock, "offset", d.lock_target)


def solve_equilibrium(model: MachineModel, motor_offsets: Mapping[str, float] | None = None) -> np.ndarray:
    """Static equilibrium under gravity with every motor held at its pose position.

    ``motor_offsets``: per drive, a load-side offset (m for Y, rad for A) of the held motor
    position against the pose (e.g. ``{"Y1": 20e-6}`` cants the slide). Sets the equilibrium as
    the initial state, stores and returns the holding torques (N m, motor side, drive order); the
    motors are free afterwards (drive them with the holding torques to stay). The penalty locks
    yield by load / (``LOCK_STIFFNESS_FACTOR`` x the supporting stiffness): the held motor
    positions are read from the encoders, not assumed.
    """
    mbs = model.mbs
    offsets = dict(motor_offsets or {})
    unknown = [n for n in offsets if n not in model.drives]
    if unknown:
        raise ModelAssemblyError(f"motor_offsets: unknown drive(s) {unknown}; drives: {', '.join(model.drives)}")
    for name, d in model.drives.items():
        base = model.pose.y if d.axis == "Y" else d.lock_target0
        d.lock_target = base + float(offsets.get(name, 0.0))
    if model.dead_band is not None:
        model.dead_band.set_active(False)
    for d in model.drives.values():
        apply_motor_torque(mbs, d, 0.0)
    _set_locks(model, True)
    try:
        exu.SolveStatic(mbs, static_settings())
    except exu.SolverError as exc:
        raise ModelAssemblyError(
            f"static equilibrium at pose {model.pose.label()} ({model.variant}) failed: {exc}; "
            "check the supports (guide, screw, gear stiffness) of the machine file") from None
    holding = np.zeros(len(model.drives))
    for i, d in enumerate(model.drives.values()):
        if d.axis == "Y":
            q = float(np.atleast_1d(mbs.GetNodeOutput(d.node, exu.OutputVariableType.Coordinates))[0])
            force_on_mass = -d.lock_stiffness * (q - d.lock_target)
        else:
            rot = float(mbs.GetObjectOutput(d.encoder, exu.OutputVariableType.Rotation))
            force_on_mass = -d.lock_stiffness * (rot - d.lock_target)
        holding[i] = force_on_mass / d.motor_per_load  # the motor takes over the lock's load
    _set_locks(model, False)
    if model.dead_band is not None:
        _seat_meshes(model)
        model.dead_band.set_active(True)
    set_state_as_initial(mbs)
    model.holding_torques = holding
    model.static_solved = True
    return holding


def bring_to_rest(model: MachineModel, tolerance: float = 1e-12, iterations: int = 4) -> dict:
    """Offset the held motor positions so that the measuring systems read the pose exactly.

    Each pass reads the deviation of every drive's direct measuring system from the pose (scale
    minus Y, m; bridge encoder of the drive's side minus A, rad) and shifts the held motor
    position by it (:func:`solve_equilibrium` with ``motor_offsets``). The static deflection is
    linear in the load, so one pass leaves a residual of the order of the geometric change (below
    1e-11 m / rad on the reference machine). Returns the offsets per drive (load side, m / rad).
    """
    offsets = {n: 0.0 for n in model.drives}
    pose = model.pose
    for _ in range(int(iterations)):
        sv = model.sensor_values()
        dev = {n: (sv[f"scale:{n}"] - pose.y) if d.axis == "Y" else (sv[f"encoder:{d.side}"] - pose.a)
               for n, d in model.drives.items()}
        if max(abs(v) for v in dev.values()) < tolerance:
            break
        for n in offsets:
            offsets[n] -= dev[n]
        solve_equilibrium(model, offsets)
    model.motor_offsets = offsets
    model.rest_axis_centre = model.axis_centre()
    return offsets


def _mesh_deflection(mbs, d: DriveHandle) -> float:
    rot = float(mbs.GetObjectOutput(d.coupling, exu.OutputVariableType.Rotation))
    return rot - float(mbs.GetObjectParameter(d.coupling, "offset"))


def _seat_meshes(model: MachineModel) -> None:
    """Move each loaded rotor by half the dead band so that its mesh keeps its torque with backlash."""
    mbs = model.mbs
    sd = mbs.systemData
    half = 0.5 * model.machine.a_axis.backlash
    q = np.array(sd.GetODE2Coordinates())
    for d in model.drives.values():
        if d.axis != "A":
            continue
        d0 = _mesh_deflection(mbs, d)
        if abs(d0) * d.mesh_stiffness < 1e-9:  # unloaded mesh: leave it centred in the dead band
            continue
        idx = mbs.GetNodeODE2Index(d.node) + 3
        for sign in (1.0, -1.0):
            q_try = q.copy()
            q_try[idx] += sign * half
            sd.SetODE2Coordinates(q_try)
            d1 = _mesh_deflection(mbs, d)
            if d1 * d0 > 0.0 and abs(d1) > abs(d0):  # same flank, half the dead band further
                q = q_try
                break
        sd.SetODE2Coordinates(q)
