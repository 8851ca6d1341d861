"""Exudyn assembly of the Y/A machine: slide on guide shoes, two ball screws, bridge in bearings,
workpiece, four A motors on two gear wheels, gravity (rigid and flexible variant).

Frames and pose
---------------
Global: x along A, y up, z towards the operator. At pose ``Pose(y=Y, a_deg=A)`` the slide frame
(origin on the A axis midway between the bearing cheeks, axes global) sits at ``(0, Y, 0)``.
The bridge frame (origin on the A axis at mid-length, +y the clamping-face normal) is turned
``Rx(A - 90 deg)``: the A angle equals the lumped model's ``phi_L`` (docs/lumped_model.md), the
centre of mass of bridge + load at height ``Y + e sin A``; at A = 90 deg the clamping face points up.

Parts
-----
* **Slide**: rigid body (rigid variant) or Craig-Bampton body (flexible), interfaces
  ``bearing_left/right`` and ``column_left/right`` (guide shoes of each column, and the nut of a
  screw at that column, on the rear face at x = -+screw_distance/2), and ``nut_centre`` (the nut of
  a single ball screw at the middle of the rear face, x = 0) where a Y drive is at ``centre``
  (:func:`nut_interface`). Flexible parts carry everything of an interface on one
  massless rigid interface body fixed to the modal body there (:meth:`PartHandle.interface_body`).
* **Guide shoes**, per column: a 6-D spring-damper to ground at the column interface; stiffness
  ``guide_stiffness`` in x and z (normal to the rails), 0 in y (free travel), rotational
  stiffness ``guide_stiffness * h^2 / 4`` about x and z (two shoes per column, upper and lower, at
  ``+-h/2`` with half the stiffness each, ``h = y_axis.guide_shoe_spacing``, default
  ``structure.slide.beam_height``: the slide's pitch stiffness per column ``k_g h^2 / 4``); viscous guide
  friction ``guide_friction / n_columns`` in y per column.
* **Ball screws**, per Y drive (one or two): the motor reflected to the load side as an ``ObjectMass1D`` of
  mass ``J_M / k^2`` (k = p / 2 pi) moving along y (no gravity: it is a rotating inertia), tied
  to the slide's nut interface of its location by a Cartesian spring-damper in y (``y_axis.screw_stiffness_at(Y)``
  at the build pose, updated from the simulation's pre-step as the nut moves;
  ``screw_damping``). The mass coordinate is the load-side motor position: motor angle = q / k,
  0 at Y = 0. Motor force M / k on it (``LoadCoordinate``); the reaction goes to the machine base.
* **Counterbalance** (``y_axis.weight_compensation``, N): a constant upward force on the slide,
  shared by the Y drives' nut interfaces; with gravity only.
* **Bridge** in two bearings on the slide: left bearing locates (x, y, z), right bearing is a
  floating bearing (y, z); rotations free; together a revolute joint about A (non-redundant for
  the rigid bridge). Bearing friction ``bearing_friction`` as rotational damping, half per bearing
  (torsional spring-dampers, also the rotary encoders: continuous angle bridge vs slide).
* **Coulomb friction** of the guides and the bearings with its pre-sliding: per guide column and
  bearing a compiled spring-damper (stick) and a load pair (slip), the mode decided by the
  friction element's law before each solver step (:mod:`.friction_connectors`).
* **Workpiece**: rigid, so that structure + workpiece have ``bridge.mass``, COM at
  ``bridge.eccentricity`` and inertia ``bridge.inertia`` (see :mod:`.rigid_bodies`); in the rigid
  variant merged with the bridge into one rigid body, in the flexible variant a rigid body fixed
  to the ``clamp`` interface.
* **A motors**: per drive a rotor reflected to the load side (axial inertia ``i_G^2 J_M``) turning
  about A on the slide at its side's bearing (revolute), tied to the bridge's flange interface of
  its side by a torsional spring-damper (the mesh). The per-side gear stiffness and damping are
  split evenly over the meshes of that side (two motors: c/2 and d/2 each; in parallel they give
  the per-side values). A side without a motor has its bearing only (a machine driven at one
  end: one motor, or one main-sub pair). Backlash (per mesh, full width) as a symbolic dead band
  (:mod:`.backlash`). Motor torque M i_G on the rotor and -M i_G on the slide (stator reaction).
  The rotor carrier has a small translational mass (``ROTOR_CARRIER_MASS``, moving with the slide)
  and a small transverse inertia: the reflected inertia is real only about the axis.

Static equilibrium
------------------
By default :func:`build_machine` brings the model to rest at its pose (:mod:`.equilibrium`). The
model's data and handles are in :mod:`.machine_model`.
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

import exudyn as exu
import exudyn.itemInterface as eii

from .backlash import DeadBand
from .friction_connectors import add_friction_connectors
from .equilibrium import LOCK_STIFFNESS_FACTOR, bring_to_rest, solve_equilibrium
from .fem_mesh import _bridge_regions, _slide_regions
from .fem_modal import BRIDGE_INTERFACES, SLIDE_INTERFACES, SLIDE_NUT_CENTRE
from .machine_model import DriveHandle, GuideHandle, MachineModel, ModelAssemblyError, PartHandle
from .sensors import add_sensors
from ..config.pose import Pose
from .rigid_bodies import (MassProperties, MassPropertiesError, bridge_structure_properties, combine,
                           slide_structure_properties, workpiece_properties)

__all__ = ["build_machine", "MODELS", "ROTOR_CARRIER_MASS", "ROTOR_TRANSVERSE_INERTIA", "bridge_rotation",
           "nut_interface", "slide_interfaces"]

#: the model kinds of a machine model
MODELS = ("rigid", "flexible")
#: kg, translational mass of each A rotor carrier (part of the moving slide assembly)
ROTOR_CARRIER_MASS = 0.1
#: kg m^2, transverse inertia of each A rotor carrier
ROTOR_TRANSVERSE_INERTIA = 1.0e-3
#: joint/connector frame that turns the connector z axis onto the body x axis (the A axis)
R_Z_TO_X = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])

SIDES = ("left", "right")


def nut_interface(location: str) -> str:
    """The slide interface on which the nut of a Y drive at ``location`` acts: ``column_left`` /
    ``column_right`` on a guide column, ``nut_centre`` for a single screw at ``centre``."""
    return SLIDE_NUT_CENTRE if location == "centre" else f"column_{location}"


def slide_interfaces(machine) -> tuple:
    """The interfaces of ``machine``'s slide: bearings and guide columns, plus ``nut_centre`` if a
    Y drive sits at the middle (its modal model needs that interface)."""
    centre = any(d.axis == "Y" and d.location == "centre" for d in machine.drives.values())
    return SLIDE_INTERFACES + ((SLIDE_NUT_CENTRE,) if centre else ())


def bridge_rotation(a: float) -> np.ndarray:
    """Global orientation of the bridge frame at A angle ``a`` (rad): Rx(a - pi/2)."""
    c, s = math.cos(a - 0.5 * math.pi), math.sin(a - 0.5 * math.pi)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


# ------------------------------------------------------------------------------ parts ---
def _region_centres(regions: Mapping) -> dict:
    out = {}
    for name, blocks in regions.items():
        lo = np.min([b.lower for b in blocks], axis=0)
        up = np.max([b.upper for b in blocks], axis=0)
        out[name] = 0.5 * (lo + up)
    return out


def _add_rigid_part(mbs, name, props: MassProperties, position, rotation, points, gravity) -> PartHandle:
    from exudyn.rigidBodyUtilities import RotationMatrix2RotXYZ

    rot = np.asarray(rotation, float)
    angles = RotationMatrix2RotXYZ(rot)
    node = mbs.AddNode(eii.NodeRigidBodyRxyz(referenceCoordinates=list(position) + list(angles)))
    J0 = props.inertia_about(np.zeros(3))
    body = mbs.AddObject(eii.ObjectRigidBody(
        name=name, nodeNumber=node, mass=props.mass, centerOfMass=list(props.com),
        inertia=[J0[0, 0], J0[1, 1], J0[2, 2], J0[1, 2], J0[0, 2], J0[0, 1]]))
    gl = None
    if gravity:
        mc = mbs.AddMarker(eii.MarkerBodyMass(bodyNumber=body))
        gl = mbs.AddLoad(eii.LoadMassProportional(markerNumber=mc, loadVector=[0.0, -gravity, 0.0]))
    return PartHandle(name=name, flexible=False, body=body, node=node, position=np.asarray(position, float),
                      rotation=rot, points={k: np.asarray(v, float) for k, v in points.items()}, props=props,
                      gravity_load=gl)


def _check_modal_model(part: str, model, required) -> None:
    if model is None:
        raise ModelAssemblyError(f"flexible variant: no modal model for part {part!r}")
    n = getattr(model, "n_modal_coordinates", 0)
    if not n or n < 1:
        raise ModelAssemblyError(f"modal model of part {part!r} has zero modes (n_modal_coordinates = {n!r})")
    missing = [i for i in required if i not in model.interfaces]
    if missing:
        raise ModelAssemblyError(
            f"modal model of part {part!r} lacks interface(s) {', '.join(map(repr, missing))} "
            f"(it has: {', '.join(model.interfaces) or 'none'})")


def _add_flexible_part(mbs, name, model, position, rotation, gravity) -> PartHandle:
    from .modal_body import add_modal_body

    mb = add_modal_body(mbs, model, position=position, rotation_matrix=rotation,
                        gravity=(0.0, -gravity, 0.0), name=name)
    props = MassProperties(model.mass, np.asarray(model.centre_of_mass, float), np.asarray(model.inertia, float))
    return PartHandle(name=name, flexible=True, body=mb.object_number, node=mb.rigid_node,
                      position=np.asarray(position, float), rotation=np.asarray(rotation, float),
                      points={k: np.asarray(v.centre, float) for k, v in model.interfaces.items()},
                      props=props, modal_node=mb.modal_node, n_modal=model.n_modal_coordinates, model=model,
                      gravity_load=mb.gravity_load)


def _modal_models(machine, modal_models):
    if modal_models is not None:
        for k in modal_models:
            if k not in ("slide", "bridge"):
                raise ModelAssemblyError(f"modal_models: unknown part {k!r} (parts with modal bodies: 'slide', 'bridge')")
        return dict(modal_models)
    from .fem_modal import bridge_modal_model, slide_modal_model

    s = machine.structure
    return {"slide": slide_modal_model(s.slide, s.material, s.modal,
                                       nut_centre=SLIDE_NUT_CENTRE in slide_interfaces(machine)),
            "bridge": bridge_modal_model(s.bridge, s.material, s.modal)}


# ---------------------------------------------------------------------------- builder ---
def build_machine(machine, pose: Pose = Pose(), model: str = "rigid",
                  backlash: bool = True, gravity: bool = True, damping: bool = True,
                  modal_models: Mapping | None = None, equilibrium: bool = True,
                  at_rest: bool = True, interface_bodies: bool = True) -> MachineModel:
    """Assemble ``machine`` in ``pose`` and (by default) bring it to rest there.

    At rest means: static equilibrium under gravity with every motor held, the held motor
    positions offset by the static deflection (screws, gears) so that the direct measuring
    systems (linear scales, bridge encoders) read the pose exactly, and this state set as the
    initial state. Driven by :attr:`MachineModel.holding_torques` the machine stays there.

    Parameters
    ----------
    machine : feeddrive.Machine
    pose : Pose
        Y travel (m) and A angle (rad) of the build pose.
    model : "rigid" | "flexible"
        Rigid bodies, or Craig-Bampton bodies for slide and bridge (FE models built or cached).
    backlash : bool
        Gear dead band per mesh (``a_axis.backlash``); False: linear meshes.
    gravity, damping : bool
        Switch gravity / the connectors' viscous damping (guides, screws, bearings, meshes) off
        (the modal damping of the FE bodies stays).
    modal_models : mapping, optional
        ``{"slide": ModalModel, "bridge": ModalModel}`` to use instead of building them.
    equilibrium : bool
        Solve the static equilibrium (motors held) and set it as the initial state.
    at_rest : bool
        With ``equilibrium``: correct the held motor positions so that the measuring systems
        read the pose (:func:`bring_to_rest`); False: the motors are held at their nominal pose
        positions and the measuring systems read the pose minus the static sag.
    interface_bodies : bool
        Flexible variant: connect every connector, joint, load and sensor of an interface through
        one massless rigid interface body fixed to the modal body (:meth:`PartHandle.interface_body`;
        the same physics; measured on the reference machine: a Newton residual 2.7x and a Jacobian
        5x cheaper, ``bench/bench_exudyn_machine.py``); False: each of them on its own
        modal-body marker. The workpiece is the clamp's interface body. No effect on the rigid variant.
    """
    kind = model  # the model kind ("rigid" | "flexible")
    if kind not in MODELS:
        raise ModelAssemblyError(f"unknown model kind {kind!r}; expected one of {', '.join(MODELS)}")
    if not isinstance(pose, Pose):
        raise ModelAssemblyError(f"pose must be a Pose, got {type(pose).__name__}")
    try:
        machine.check_pose(pose)
    except ValueError as exc:
        raise ModelAssemblyError(str(exc)) from None
    g = machine.environment.gravity if gravity else 0.0
    s = machine.structure
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    ground = mbs.AddObject(eii.ObjectGround())

    slide_pos = np.array([0.0, pose.y, 0.0])
    R_b = bridge_rotation(pose.a)
    parts: dict[str, PartHandle] = {}
    try:
        if kind == "flexible":
            models = _modal_models(machine, modal_models)
            _check_modal_model("slide", models.get("slide"), slide_interfaces(machine))
            _check_modal_model("bridge", models.get("bridge"), BRIDGE_INTERFACES)
            bm = models["bridge"]
            bridge_struct = MassProperties(bm.mass, np.asarray(bm.centre_of_mass, float), np.asarray(bm.inertia, float))
            wp = workpiece_properties(machine.bridge, bridge_struct)
        else:
            bridge_struct = bridge_structure_properties(s.bridge, s.material)
            wp = workpiece_properties(machine.bridge, bridge_struct)
    except MassPropertiesError as exc:
        raise ModelAssemblyError(f"part 'bridge' / workpiece: {exc}") from None

    if kind == "flexible":
        parts["slide"] = _add_flexible_part(mbs, "slide", models["slide"], slide_pos, np.eye(3), g)
        parts["bridge"] = _add_flexible_part(mbs, "bridge", models["bridge"], slide_pos, R_b, g)
        bridge = parts["bridge"]
        for part in (parts["slide"], bridge):
            part.interface_bodies = bool(interface_bodies)
        # the workpiece frame sits at the clamp point, its centre of mass offset in it (the gravity
        # pendulum stiffness then comes from the load Jacobian and from the clamp joint's geometric
        # stiffness, both in the linearisation of :mod:`.linearize`)
        clamp = bridge.global_point("clamp")
        wp_props = MassProperties(wp.mass, wp.com - bridge.points["clamp"], wp.inertia)
        parts["workpiece"] = _add_rigid_part(mbs, "workpiece", wp_props, clamp, R_b, {"clamp": np.zeros(3)}, g)
        m_clamp = bridge.modal_marker(mbs, "clamp") if interface_bodies else bridge.add_marker(mbs, "clamp")
        m_wp = mbs.AddMarker(eii.MarkerBodyRigid(
            bodyNumber=parts["workpiece"].body, localHT=exu.HT(rotation=np.eye(3), translation=[0.0, 0.0, 0.0])))
        mbs.AddObject(eii.ObjectJointGeneric(name="workpiece_clamp", markerNumbers=[m_clamp, m_wp],
                                             constrainedAxes=[1, 1, 1, 1, 1, 1]))
        if interface_bodies:  # the workpiece frame is the clamp frame: it is the clamp's interface body
            bridge.set_interface_body("clamp", parts["workpiece"].body)
    else:
        slide_props = slide_structure_properties(s.slide, machine.slide.mass)
        parts["slide"] = _add_rigid_part(mbs, "slide", slide_props, slide_pos, np.eye(3),
                                         _region_centres(_slide_regions(s.slide, nut_centre=True)), g)
        parts["bridge"] = _add_rigid_part(mbs, "bridge", combine(bridge_struct, wp), slide_pos, R_b,
                                          _region_centres(_bridge_regions(s.bridge)), g)
    model = MachineModel(SC=SC, mbs=mbs, machine=machine, pose=pose, model=kind, backlash=backlash,
                         parts=parts, drives={}, gravity=g)
    ground_coord = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=mbs.AddNode(eii.NodePointGround()),
                                                          coordinate=0))

    _add_guides(model, ground, damping)
    bearing_points = _add_bearings(model, damping)
    aa = machine.a_axis
    model.dead_band = DeadBand(mbs, aa.backlash, tag=f"{id(model):x}") if backlash and aa.backlash > 0 else None
    meshes_per_side = {side: sum(1 for d in machine.drives.values() if d.axis == "A" and d.location == side)
                       for side in SIDES}
    for name, cfg in machine.drives.items():
        if cfg.axis == "Y":
            model.drives[name] = _add_y_drive(model, name, cfg, ground_coord, damping)
        else:
            model.drives[name] = _add_a_drive(model, name, cfg, bearing_points[cfg.location],
                                              meshes_per_side[cfg.location], damping)

    _add_weight_compensation(model)
    add_friction_connectors(model)
    mbs.Assemble()
    _zero_torsional_offsets(model)
    add_sensors(model)
    mbs.Assemble()
    if equilibrium:
        solve_equilibrium(model)
        if at_rest:
            bring_to_rest(model)
    else:
        model.holding_torques = np.zeros(len(model.drives))
    model.load_values = np.zeros(len(model.drives))
    return model


# ------------------------------------------------------------------- builder parts ---
def _add_guides(model: MachineModel, ground: int, damping: bool) -> None:
    """Guide shoes: one 6-D spring-damper per column between ground and the slide's column interface."""
    mbs, slide, machine = model.mbs, model.parts["slide"], model.machine
    ya = machine.y_axis
    h = ya.guide_shoe_spacing or machine.structure.slide.beam_height
    k_g = ya.guide_stiffness
    columns = [f"column_{side}" for side in SIDES]
    for col in columns:
        p = slide.global_point(col)
        m0 = mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=ground, localHT=exu.HT(rotation=np.eye(3), translation=p)))
        m1 = slide.add_marker(mbs, col)
        K = np.diag([k_g, 0.0, k_g, 0.25 * k_g * h * h, 0.0, 0.25 * k_g * h * h])
        D = np.diag([0.0, ya.guide_friction / len(columns) if damping else 0.0, 0.0, 0.0, 0.0, 0.0])
        obj = mbs.AddObject(eii.ObjectConnectorRigidBodySpringDamper(
            name=f"guide_{col}", markerNumbers=[m0, m1], stiffness=K.tolist(), damping=D.tolist(),
            useIntrinsicFormulation=False))
        model.guides[col] = GuideHandle(obj, m0, m1, np.diag(K).copy())


def _add_bearings(model: MachineModel, damping: bool) -> dict:
    """Locating (left) and floating (right) bearing, friction dampers (= rotary encoders).

    Returns the global bearing point per side (the bridge interface centre at the build pose).
    """
    mbs, slide, bridge = model.mbs, model.parts["slide"], model.parts["bridge"]
    aa = model.machine.a_axis
    points = {}
    for side in SIDES:
        p = bridge.global_point(side)
        m_s = slide.add_marker(mbs, f"bearing_{side}", at_global=p)
        m_b = bridge.add_marker(mbs, side, rotation=bridge.rotation.T)  # axes global at the build pose
        axes = [1, 1, 1, 0, 0, 0] if side == "left" else [0, 1, 1, 0, 0, 0]
        mbs.AddObject(eii.ObjectJointGeneric(name=f"bearing_{side}", markerNumbers=[m_s, m_b], constrainedAxes=axes))
        m_sr = slide.add_marker(mbs, f"bearing_{side}", rotation=R_Z_TO_X, at_global=p)
        m_br = bridge.add_marker(mbs, side, rotation=bridge.rotation.T @ R_Z_TO_X)
        nd = mbs.AddNode(eii.NodeGenericData(initialCoordinates=[0.0], numberOfDataCoordinates=1))
        model.bearing_encoders[side] = mbs.AddObject(eii.ObjectConnectorTorsionalSpringDamper(
            name=f"bearing_friction_{side}", markerNumbers=[m_sr, m_br], nodeNumber=nd, stiffness=0.0,
            damping=0.5 * aa.bearing_friction if damping else 0.0))
        points[side] = p
    return points


def _add_weight_compensation(model: MachineModel) -> None:
    """The counterbalance ``y_axis.weight_compensation`` (N, up): a constant force on the slide,
    shared equally by the nut interfaces of the Y drives (where the cylinders or counterweight
    chains act next to the nuts). It balances the weight, so it acts with gravity only."""
    ya, slide = model.machine.y_axis, model.parts["slide"]
    cols = sorted({nut_interface(d.location) for d in model.machine.drives.values() if d.axis == "Y"})
    if not (ya.weight_compensation > 0 and model.gravity and cols):
        return
    for col in cols:
        model.mbs.AddLoad(eii.LoadForceVector(markerNumber=slide.add_marker(model.mbs, col),
                                              loadVector=[0.0, ya.weight_compensation / len(cols), 0.0]))


def _add_y_drive(model: MachineModel, name: str, cfg, ground_coord: int, damping: bool) -> DriveHandle:
    """A Y motor reflected to the load side (Mass1D along y) on its ball screw to the slide's nut
    interface (:func:`nut_interface`)."""
    mbs, slide, pose = model.mbs, model.parts["slide"], model.pose
    ya = model.machine.y_axis
    k_screw = ya.pitch / (2.0 * math.pi)
    mass = cfg.motor.inertia / k_screw ** 2
    col = nut_interface(cfg.location)
    ref = slide.global_point(col) - np.array([0.0, pose.y, 0.0])  # nut point at Y = 0
    # Node1D: ObjectMass1D on a NodeGenericODE2 ignores the coordinate in its position (measured)
    node = mbs.AddNode(eii.Node1D(referenceCoordinates=[0.0], initialCoordinates=[pose.y], initialVelocities=[0.0]))
    R_y = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # local x -> global y
    body = mbs.AddObject(eii.ObjectMass1D(name=f"motor_{name}", nodeNumber=node, mass=mass,
                                          referencePosition=list(ref), referenceRotation=R_y.tolist()))
    m_mass = mbs.AddMarker(eii.MarkerBodyPosition(bodyNumber=body))
    k_axial = float(ya.screw_stiffness_at(pose.y))  # at the build pose; a move updates it (pre-step)
    screw = mbs.AddObject(eii.ObjectConnectorCartesianSpringDamper(
        name=f"screw_{name}", markerNumbers=[slide.add_marker(mbs, col), m_mass],
        stiffness=[0.0, k_axial, 0.0], damping=[0.0, ya.screw_damping if damping else 0.0, 0.0]))
    m_coord = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=node, coordinate=0))
    lock = mbs.AddObject(eii.ObjectConnectorCoordinateSpringDamper(
        name=f"lock_{name}", markerNumbers=[ground_coord, m_coord], stiffness=0.0, offset=pose.y))
    load = mbs.AddLoad(eii.LoadCoordinate(markerNumber=m_coord, load=0.0))
    return DriveHandle(name=name, axis="Y", side=cfg.location, motor_per_load=1.0 / k_screw, body=body, node=node,
                       coupling=screw, lock=lock, lock_stiffness=LOCK_STIFFNESS_FACTOR * k_axial,
                       loads=(load,), lock_target=pose.y, mass=mass, interface=col)


def _add_a_drive(model: MachineModel, name: str, cfg, p: np.ndarray, n_meshes: int, damping: bool) -> DriveHandle:
    """An A motor reflected to the load side: rotor on a revolute at the bearing point ``p``, encoder
    (rotor vs slide), mesh to the bridge flange (1/n_meshes of the side's gear stiffness), loads."""
    mbs, slide, bridge, pose = model.mbs, model.parts["slide"], model.parts["bridge"], model.pose
    aa = model.machine.a_axis
    side = cfg.location
    i_G = aa.gear_ratio
    J_rot = i_G ** 2 * cfg.motor.inertia
    c, sa = math.cos(pose.a), math.sin(pose.a)
    R_rot = np.array([[1.0, 0.0, 0.0], [0.0, c, -sa], [0.0, sa, c]])  # rotor turned like the load
    node = mbs.AddNode(eii.NodeRigidBodyRxyz(referenceCoordinates=list(p) + [pose.a, 0.0, 0.0]))
    body = mbs.AddObject(eii.ObjectRigidBody(
        name=f"rotor_{name}", nodeNumber=node, mass=ROTOR_CARRIER_MASS,
        inertia=[J_rot, ROTOR_TRANSVERSE_INERTIA, ROTOR_TRANSVERSE_INERTIA, 0.0, 0.0, 0.0]))
    if model.gravity:
        mbs.AddLoad(eii.LoadMassProportional(markerNumber=mbs.AddMarker(eii.MarkerBodyMass(bodyNumber=body)),
                                             loadVector=[0.0, -model.gravity, 0.0]))
    m_r = mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=body, localHT=exu.HT(rotation=R_rot.T, translation=[0.0, 0.0, 0.0])))
    m_rz = mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=body, localHT=exu.HT(rotation=R_rot.T @ R_Z_TO_X,
                                                                              translation=[0.0, 0.0, 0.0])))
    mbs.AddObject(eii.ObjectJointGeneric(name=f"rotor_bearing_{name}", constrainedAxes=[1, 1, 1, 0, 1, 1],
                                         markerNumbers=[slide.add_marker(mbs, f"bearing_{side}", at_global=p), m_r]))
    encoder = mbs.AddObject(eii.ObjectConnectorTorsionalSpringDamper(
        name=f"encoder_{name}", markerNumbers=[slide.add_marker(mbs, f"bearing_{side}", rotation=R_Z_TO_X, at_global=p),
                                               m_rz],
        nodeNumber=mbs.AddNode(eii.NodeGenericData(initialCoordinates=[0.0], numberOfDataCoordinates=1)),
        stiffness=0.0, damping=0.0))
    k_mesh = aa.gear_stiffness / n_meshes
    mesh_kw = {"springTorqueUserFunction": model.dead_band.function} if model.dead_band else {}
    mesh = mbs.AddObject(eii.ObjectConnectorTorsionalSpringDamper(
        name=f"mesh_{name}", markerNumbers=[m_rz, bridge.add_marker(mbs, side, rotation=bridge.rotation.T @ R_Z_TO_X)],
        nodeNumber=mbs.AddNode(eii.NodeGenericData(initialCoordinates=[0.0], numberOfDataCoordinates=1)),
        stiffness=k_mesh, damping=aa.gear_damping / n_meshes if damping else 0.0, **mesh_kw))
    l_r = mbs.AddLoad(eii.LoadTorqueVector(markerNumber=m_r, loadVector=[0.0, 0.0, 0.0], bodyFixed=True))
    l_s = mbs.AddLoad(eii.LoadTorqueVector(markerNumber=slide.add_marker(mbs, f"bearing_{side}"),
                                           loadVector=[0.0, 0.0, 0.0], bodyFixed=True))
    return DriveHandle(name=name, axis="A", side=side, motor_per_load=i_G, body=body, node=node, coupling=mesh,
                       lock=encoder, lock_stiffness=LOCK_STIFFNESS_FACTOR * k_mesh, loads=(l_r, l_s),
                       mesh_stiffness=k_mesh, encoder=encoder, mass=ROTOR_CARRIER_MASS,
                       inertia=(J_rot, ROTOR_TRANSVERSE_INERTIA, ROTOR_TRANSVERSE_INERTIA),
                       interface=f"bearing_{side}")


def _zero_torsional_offsets(model: MachineModel) -> None:
    """Set each mesh's offset to its build-pose relative rotation (unstretched at the build pose)."""
    mbs = model.mbs
    for d in model.drives.values():
        if d.axis == "A":
            rot = float(mbs.GetObjectOutput(d.coupling, exu.OutputVariableType.Rotation))
            mbs.SetObjectParameter(d.coupling, "offset", rot)
            d.lock_target = d.lock_target0 = float(mbs.GetObjectOutput(d.encoder, exu.OutputVariableType.Rotation))


def __getattr__(name: str):
    if name == "VARIANTS":  # the former name of MODELS
        import warnings

        warnings.warn("feeddrive.mbs_models.assembly.VARIANTS is deprecated: MODELS", DeprecationWarning, stacklevel=2)
        return MODELS
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
