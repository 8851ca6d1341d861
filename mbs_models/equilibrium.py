"""Static equilibrium of the assembled machine: the motors held, the holding torques, at rest.

:func:`~.assembly.build_machine` solves the static equilibrium under gravity with every
position-controlled motor held at its pose position (penalty locks: the Y masses to ground, the
rotors to the slide) and the sub of every main-sub pair driven by its share of the pair's torque
with the tension it starts with (:func:`feeddrive.config.statics.split_pair`: main ``w M + M_p``, sub
``(1 - w) M - M_p``, ``M`` the pair's torque, ``M_p`` :attr:`feeddrive.control.MainSubPars.
initial_tension`), reads the holding torques, then releases the locks: the model then rests in
equilibrium with the motors free when it is driven by ``holding_torques`` (motor side, N m), and
the controllers of a pair see no weighted torque difference there. With backlash, each loaded
mesh is set into tooth contact on the flank its torque loads (the rotor is moved by half the dead
band): in a pair with the tension above the pair's load share that is each mesh's tension flank,
below it the load decides. :func:`bring_to_rest` then offsets the held motor positions so that
the load-side measuring systems read the pose exactly.

Where the machine rests: at the pose of its load. Every held drive's load-side measuring point
(its linear scale, the bridge encoder of its side) reads the pose, whether or not the drive's
position loop closes on it (``position_feedback``): a drive with a direct measuring system thus
reads the pose, a drive on its motor encoder reads the pose plus the static twist of its drive
train (screw and nut, gear mesh with tension and backlash). Such a drive takes that reading as its
setpoint at switch-on, as an NC does, and its commands as offsets from there (the follow-up of
:mod:`feeddrive.control.bank`); so every drive starts with zero following error, whichever mix of
direct and motor feedback the machine has.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

import exudyn as exu

from ..config.statics import holding_torques, split_pair, tension_at_start
from .friction_connectors import set_friction_active, stick_at_current_state
from .machine_model import DriveHandle, MachineModel, ModelAssemblyError, apply_motor_torque

__all__ = ["LOCK_STIFFNESS_FACTOR", "PAIR_TORQUE_TOLERANCE", "copy_state", "set_state_as_initial", "static_settings",
           "main_sub_pairs", "solve_equilibrium", "bring_to_rest"]

#: lock stiffness for the static solve, relative to the stiffness the lock acts against (the holding
#: torques are the lock forces at the solved state, exact whatever the factor; 1e5 made the static
#: Jacobian too ill-conditioned at some poses)
LOCK_STIFFNESS_FACTOR = 1.0e3

#: the main-sub split of the static solution is iterated until each sub's torque changes by less
#: than this share of the pair's largest torque (at least 1 N m): the static solver's tolerance
#: leaves 1e-9 of it as noise (measured on the reference machine); 1e-7 N m on an A motor moves
#: the bridge by 1e-12 rad
PAIR_TORQUE_TOLERANCE = 1.0e-8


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


def main_sub_pairs(model: MachineModel) -> list[tuple[str, str, float, float]]:
    """``(main, sub, weighting, tension at t = 0)`` of each main-sub pair of the model's machine."""
    return [(p.main, p.sub, float(p.weighting), tension_at_start(p.tension_torque, p.tension_start))
            for p in model.machine.main_sub.values() if p.main in model.drives and p.sub in model.drives]


def _set_locks(model: MachineModel, on: bool, free=()) -> None:
    mbs = model.mbs
    for n, d in model.drives.items():
        mbs.SetObjectParameter(d.lock, "stiffness", d.lock_stiffness if on and n not in free else 0.0)
        mbs.SetObjectParameter(d.lock, "offset", d.lock_target)


def _lock_torque(mbs, d: DriveHandle) -> float:
    """The motor torque (N m, motor side) that takes over the load of the locked drive ``d``."""
    if d.axis == "Y":
        q = float(np.atleast_1d(mbs.GetNodeOutput(d.node, exu.OutputVariableType.Coordinates))[0])
        force_on_mass = -d.lock_stiffness * (q - d.lock_target)
    else:
        rot = float(mbs.GetObjectOutput(d.encoder, exu.OutputVariableType.Rotation))
        force_on_mass = -d.lock_stiffness * (rot - d.lock_target)
    return force_on_mass / d.motor_per_load


def _static_solve(model: MachineModel) -> None:
    try:
        exu.SolveStatic(model.mbs, static_settings())
    except exu.SolverError as exc:
        raise ModelAssemblyError(
            f"static equilibrium at pose {model.pose.label()} ({model.model}) failed: {exc}; "
            "check the supports (guide, screw, gear stiffness) of the machine file") from None


def solve_equilibrium(model: MachineModel, motor_offsets: Mapping[str, float] | None = None,
                      iterations: int = 12) -> np.ndarray:
    """Static equilibrium under gravity with every position-controlled motor held at its pose position.

    The sub of each main-sub pair is not held: it is driven by its share of the pair's torque
    with the pair's starting tension (module docstring), found by a fixed-point iteration on the
    held main's lock torque (each pass one static solve; until the sub torques change by less
    than :data:`PAIR_TORQUE_TOLERANCE` of the pair's torques, at most ``iterations`` passes; a
    model solved before starts from its last sub torques, a new one from the closed form
    :func:`feeddrive.config.statics.holding_torques`). ``motor_offsets``: per held drive, a load-side
    offset (m for Y, rad for A) of the held motor position against the pose (e.g. ``{"Y1":
    20e-6}`` cants the slide). Sets the equilibrium as the initial state, stores and returns the
    holding torques (N m, motor side, drive order; the subs' also in :attr:`MachineModel.
    sub_torques`); the motors are free afterwards (drive them with the holding torques to stay).
    The penalty locks yield by load / (``LOCK_STIFFNESS_FACTOR`` x the supporting stiffness): the
    held motor positions are read from the encoders, not assumed. The friction contacts are off
    during the solve and stick, unloaded, at the solution
    (:func:`~.friction_connectors.stick_at_current_state`).
    """
    mbs = model.mbs
    offsets = dict(motor_offsets or {})
    unknown = [n for n in offsets if n not in model.drives]
    if unknown:
        raise ModelAssemblyError(f"motor_offsets: unknown drive(s) {unknown}; drives: {', '.join(model.drives)}")
    pairs = main_sub_pairs(model)
    subs = {sub for _, sub, _, _ in pairs}
    for name, d in model.drives.items():
        base = model.pose.y if d.axis == "Y" else d.lock_target0
        d.lock_target = base + float(offsets.get(name, 0.0))
    if model.dead_band is not None:
        model.dead_band.set_active(False)
    set_friction_active(model, False)  # the bristles carry nothing at rest (stuck below)
    tau = dict(model.sub_torques)
    if any(sub not in tau for _, sub, _, _ in pairs):  # first guess: the rigid machine's closed form
        closed = holding_torques(model.machine, model.pose.a)
        for _, sub, _, _ in pairs:
            tau.setdefault(sub, closed[sub])
    names = list(model.drives)
    holding = np.zeros(len(names))
    _set_locks(model, True, free=subs)
    for _ in range(max(int(iterations), 1)):
        for n, d in model.drives.items():
            apply_motor_torque(mbs, d, tau.get(n, 0.0))
        _static_solve(model)
        for i, (n, d) in enumerate(model.drives.items()):
            holding[i] = tau[n] if n in subs else _lock_torque(mbs, d)
        converged = True
        for main, sub, w, Mp in pairs:
            M_main = holding[names.index(main)]
            new = split_pair(M_main + tau[sub], w, Mp)[1]
            converged &= abs(new - tau[sub]) < PAIR_TORQUE_TOLERANCE * max(1.0, abs(M_main), abs(tau[sub]))
            tau[sub] = new
        if converged:
            break
    for d in model.drives.values():
        apply_motor_torque(mbs, d, 0.0)
    _set_locks(model, False)
    if model.dead_band is not None:
        _seat_meshes(model)
        model.dead_band.set_active(True)
    set_friction_active(model, True)
    stick_at_current_state(model)
    set_state_as_initial(mbs)
    model.sub_torques = {n: float(holding[names.index(n)]) for n in subs}
    model.holding_torques = holding
    model.static_solved = True
    return holding


def bring_to_rest(model: MachineModel, tolerance: float = 1e-12, iterations: int = 4) -> dict:
    """Offset the held motor positions so that the load-side measuring systems read the pose exactly.

    Each pass reads the deviation of every held drive's load-side measuring system from the pose
    (scale minus Y, m; bridge encoder of the drive's side minus A, rad; also for a drive whose
    position loop closes on its motor encoder: the load rests at the pose, the module docstring)
    and shifts the held motor
    position by it (:func:`solve_equilibrium` with ``motor_offsets``; a main-sub pair's sub is not
    held, it follows its torque). The static deflection is
    linear in the load, so one pass leaves a residual of the order of the geometric change (below
    1e-11 m / rad on the reference machine). Returns the offsets per held drive (load side, m / rad).
    """
    subs = {sub for _, sub, _, _ in main_sub_pairs(model)}
    held = {n: d for n, d in model.drives.items() if n not in subs}
    offsets = {n: 0.0 for n in held}
    pose = model.pose
    for _ in range(int(iterations)):
        sv = model.sensor_values()
        dev = {n: (sv[f"scale:{n}"] - pose.y) if d.axis == "Y" else (sv[f"encoder:{d.side}"] - pose.a)
               for n, d in held.items()}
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
