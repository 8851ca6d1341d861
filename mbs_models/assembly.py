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
  ``bearing_left/right`` and ``column_left/right`` (nut + guide shoes of each column, on the rear
  face at x = -+screw_distance/2). Flexible parts carry everything of an interface on one
  massless rigid interface body fixed to the modal body there (:meth:`PartHandle.interface_body`).
* **Guide shoes**, per column: a 6-D spring-damper to ground at the column interface; stiffness
  ``guide_stiffness`` in x and z (normal to the rails), 0 in y (free travel), rotational
  stiffness ``guide_stiffness * h^2 / 4`` about x and z (two shoes per column, upper and lower, at
  ``+-h/2`` with half the stiffness each, ``h = structure.slide.beam_height``); viscous guide
  friction ``guide_friction / n_columns`` in y per column.
* **Ball screws**, per Y drive: the motor reflected to the load side as an ``ObjectMass1D`` of
  mass ``J_M / k^2`` (k = p / 2 pi) moving along y (no gravity: it is a rotating inertia), tied
  to the slide's column interface by a Cartesian spring-damper in y (``screw_stiffness``,
  ``screw_damping``). The mass coordinate is the load-side motor position: motor angle = q / k,
  0 at Y = 0. Motor force M / k on it (``LoadCoordinate``); the reaction goes to the machine base.
* **Bridge** in two bearings on the slide: left bearing locates (x, y, z), right bearing is a
  floating bearing (y, z); rotations free; together a revolute joint about A (non-redundant for
  the rigid bridge). Bearing friction ``bearing_friction`` as rotational damping, half per bearing
  (torsional spring-dampers, also the rotary encoders: continuous angle bridge vs slide).
* **Workpiece**: rigid, so that structure + workpiece have ``bridge.mass``, COM at
  ``bridge.eccentricity`` and inertia ``bridge.inertia`` (see :mod:`.rigid_bodies`); in the rigid
  variant merged with the bridge into one rigid body, in the flexible variant a rigid body fixed
  to the ``clamp`` interface.
* **A motors**: per drive a rotor reflected to the load side (axial inertia ``i_G^2 J_M``) turning
  about A on the slide at its side's bearing (revolute), tied to the bridge's flange interface of
  its side by a torsional spring-damper (the mesh). The per-side gear stiffness and damping are
  split evenly over the meshes of that side (two motors: c/2 and d/2 each; in parallel they give
  the per-side values). Backlash (per mesh, full width) as a symbolic dead band
  (:mod:`.backlash`). Motor torque M i_G on the rotor and -M i_G on the slide (stator reaction).
  The rotor carrier has a small translational mass (``ROTOR_CARRIER_MASS``, moving with the slide)
  and a small transverse inertia: the reflected inertia is real only about the axis.

Static equilibrium
------------------
:func:`build_machine` solves the static equilibrium under gravity with every motor held at its
pose position (penalty locks: the Y masses to ground, the rotors to the slide), reads the
holding torques, then releases the locks: the model then rests in equilibrium with the motors free
when it is driven by ``holding_torques`` (motor side, N m). With backlash, each loaded mesh is set
into tooth contact on its loaded flank (the rotor is moved by half the dead band).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

import exudyn as exu
import exudyn.itemInterface as eii

from .backlash import DeadBand
from .sensors import SensorSpec, add_sensors
from .fem_mesh import _bridge_regions, _slide_regions
from ..pose import Pose
from .rigid_bodies import (MassProperties, MassPropertiesError, bridge_structure_properties, combine,
                           slide_structure_properties, workpiece_properties)

__all__ = ["ModelAssemblyError", "MachineModel", "PartHandle", "DriveHandle", "SensorSpec", "GuideHandle",
           "build_machine", "VARIANTS", "ROTOR_CARRIER_MASS", "solve_equilibrium",
           "bridge_rotation", "set_state_as_initial", "bring_to_rest"]

VARIANTS = ("rigid", "flexible")
#: kg, translational mass of each A rotor carrier (part of the moving slide assembly)
ROTOR_CARRIER_MASS = 0.1
#: kg m^2, transverse inertia of each A rotor carrier
ROTOR_TRANSVERSE_INERTIA = 1.0e-3
#: lock stiffness for the static solve, relative to the stiffness the lock acts against (the holding
#: torques are the lock forces at the solved state, exact whatever the factor; 1e5 made the static
#: Jacobian too ill-conditioned at some poses)
LOCK_STIFFNESS_FACTOR = 1.0e3
#: joint/connector frame that turns the connector z axis onto the body x axis (the A axis)
R_Z_TO_X = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])

BRIDGE_INTERFACES = ("left", "right", "clamp")
SLIDE_INTERFACES = ("bearing_left", "bearing_right", "column_left", "column_right")
SIDES = ("left", "right")


class ModelAssemblyError(ValueError):
    """The machine model cannot be assembled; the message names the part that is wrong."""


def bridge_rotation(a: float) -> np.ndarray:
    """Global orientation of the bridge frame at A angle ``a`` (rad): Rx(a - pi/2)."""
    c, s = math.cos(a - 0.5 * math.pi), math.sin(a - 0.5 * math.pi)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


@dataclass
class PartHandle:
    """One structural part in the mbs.

    ``points`` are the interface centres in the body frame; ``position``/``rotation`` the body
    frame in the build pose (global); ``props`` its mass properties (body frame).
    """

    name: str
    flexible: bool
    body: int
    node: int
    position: np.ndarray
    rotation: np.ndarray
    points: dict
    props: MassProperties
    modal_node: int | None = None
    n_modal: int = 0
    model: object = None
    gravity_load: int | None = None
    interface_bodies: bool = False
    _markers: dict = field(default_factory=dict, repr=False)
    _interface_body: dict = field(default_factory=dict, repr=False)

    def global_point(self, interface: str) -> np.ndarray:
        return self.position + self.rotation @ self.points[interface]

    def add_marker(self, mbs, interface: str, rotation=None, at_global=None) -> int:
        """A rigid marker at ``interface`` (optionally moved to the global point ``at_global`` in the
        build pose and turned by ``rotation`` against the body frame); equal requests share one marker.

        On a modal body the marker uses a few spread nodes of the interface (up to 8, the extreme
        ones in the 8 diagonal directions): with RBE2 static modes and fixed-interface eigenmodes an
        interface moves rigidly, so any non-collinear node set gives the same frame, and a marker
        over all interface nodes costs hundreds of microseconds per evaluation.

        With ``interface_bodies`` (flexible parts), every marker of an interface is instead a
        ``MarkerBodyRigid`` on that interface's rigid interface body (:meth:`interface_body`):
        the modal-body marker is then evaluated once per residual, by the one joint that fixes the
        interface body, instead of once for every connector, joint, load and sensor on the
        interface (an evaluation costs in proportion to the marker's nodes times the modes).
        """
        if interface not in self.points:
            raise ModelAssemblyError(
                f"part {self.name!r} has no interface {interface!r} (it has: {', '.join(self.points)})")
        R = np.eye(3) if rotation is None else np.asarray(rotation, float)
        target = self.points[interface] if at_global is None else self.rotation.T @ (np.asarray(at_global) - self.position)
        key = (interface, np.round(R, 12).tobytes(), np.round(target, 12).tobytes())
        if key in self._markers:
            return self._markers[key]
        if not self.flexible:
            m = mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=self.body, localHT=exu.HT(rotation=R, translation=target)))
        elif self.interface_bodies:
            body = self.interface_body(mbs, interface)
            m = mbs.AddMarker(eii.MarkerBodyRigid(
                bodyNumber=body, localHT=exu.HT(rotation=R, translation=target - self.points[interface])))
        else:
            nodes = self._marker_nodes(interface)
            centre = self.model.node_positions[nodes].mean(axis=0)
            m = mbs.AddMarker(eii.MarkerSuperElementRigid(
                bodyNumber=self.body, meshNodeNumbers=[int(i) for i in nodes],
                weightingFactors=[1.0 / len(nodes)] * len(nodes),
                localHT=exu.HT(rotation=R, translation=target - centre)))
        self._markers[key] = m
        return m

    def modal_marker(self, mbs, interface: str) -> int:
        """The ``MarkerSuperElementRigid`` of ``interface`` on the modal body: frame at the
        interface centre, axes of the body frame (flexible parts only).

        With interface bodies it uses two opposite pairs of the spread nodes of
        :meth:`_marker_nodes` whose mean is the interface centre (no offset; the interface moves
        rigidly, so they give the frame of all nodes; measured: eigenfrequencies equal to 4e-9,
        residual 18 % cheaper than with 8 nodes); without such pairs, the spread nodes.
        """
        key = ("modal", interface)
        if key not in self._markers:
            nodes = self._marker_nodes(interface)
            if self.interface_bodies:
                nodes = self._centred_pairs(interface, nodes)
            centre = self.model.node_positions[nodes].mean(axis=0)
            self._markers[key] = mbs.AddMarker(eii.MarkerSuperElementRigid(
                bodyNumber=self.body, meshNodeNumbers=[int(i) for i in nodes],
                weightingFactors=[1.0 / len(nodes)] * len(nodes),
                localHT=exu.HT(rotation=np.eye(3), translation=self.points[interface] - centre)))
        return self._markers[key]

    def set_interface_body(self, interface: str, body: int) -> None:
        """Use the rigid body ``body`` (frame at the interface centre, axes of the part frame in the
        build pose, already fixed to the interface) as the interface body of ``interface``."""
        self._interface_body[interface] = int(body)

    def interface_body(self, mbs, interface: str) -> int:
        """The rigid interface body of ``interface`` (created on first use).

        A massless ``ObjectRigidBody`` (Rxyz node) with its frame at the interface centre and the
        axes of the part frame in the build pose, fixed in all six directions to the modal body by
        one ``ObjectJointGeneric`` through :meth:`modal_marker`. Massless and rigidly fixed, it adds
        neither inertia nor compliance: a connector on it loads the interface exactly as a
        connector on the modal-body marker, and a sensor on it reads the interface frame (the
        marker's frame, which turns with the interface).
        """
        if interface not in self._interface_body:
            from exudyn.rigidBodyUtilities import RotationMatrix2RotXYZ

            p = self.global_point(interface)
            node = mbs.AddNode(eii.NodeRigidBodyRxyz(
                referenceCoordinates=list(p) + list(RotationMatrix2RotXYZ(self.rotation))))
            body = mbs.AddObject(eii.ObjectRigidBody(name=f"{self.name}_{interface}_interface", nodeNumber=node,
                                                     mass=0.0, inertia=[0.0] * 6))
            m_body = mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=body, localHT=exu.HT(rotation=np.eye(3),
                                                                                       translation=[0.0, 0.0, 0.0])))
            mbs.AddObject(eii.ObjectJointGeneric(name=f"{self.name}_{interface}_interface_joint",
                                                 markerNumbers=[self.modal_marker(mbs, interface), m_body],
                                                 constrainedAxes=[1, 1, 1, 1, 1, 1]))
            self._interface_body[interface] = body
        return self._interface_body[interface]

    def _centred_pairs(self, interface: str, spread: np.ndarray) -> np.ndarray:
        """Two pairs of nodes opposite about the interface centre (extreme along the diagonals
        (1, 1, 1) and (1, -1, -1) and their negatives) if their mean is the centre and they span
        a plane; else ``spread``."""
        itf = self.model.interfaces[interface]
        nodes = np.asarray(itf.nodes)
        x = self.model.node_positions
        p = x[nodes] - itf.centre
        picks = [int(nodes[np.argmax(p @ np.array(d, float))])
                 for d in ((1, 1, 1), (-1, -1, -1), (1, -1, -1), (-1, 1, 1))]
        size = float(np.max(np.linalg.norm(p, axis=1)))
        if (len(set(picks)) == 4 and np.linalg.norm(x[picks].mean(axis=0) - itf.centre) <= 1e-9 * max(size, 1.0)
                and np.linalg.matrix_rank(x[picks] - x[picks].mean(axis=0), tol=1e-9 * max(size, 1.0)) >= 2):
            return np.array(picks)
        return spread

    def _marker_nodes(self, interface: str) -> np.ndarray:
        itf = self.model.interfaces[interface]
        nodes = np.asarray(itf.nodes)
        p = self.model.node_positions[nodes] - itf.centre
        picks = []
        for sx in (-1, 1):
            for sy in (-1, 1):
                for sz in (-1, 1):
                    picks.append(int(nodes[np.argmax(p @ np.array([sx, sy, sz], float))]))
        picks = np.unique(picks)
        if len(picks) < 3 or np.linalg.matrix_rank(self.model.node_positions[picks] - self.model.node_positions[picks].mean(axis=0), tol=1e-9) < 2:
            raise ModelAssemblyError(f"part {self.name!r}: interface {interface!r} has no three non-collinear nodes")
        return picks


@dataclass
class DriveHandle:
    """Exudyn items of one drive.

    ``axis`` "Y": ``node``/``body`` the Mass1D, ``coupling`` the screw spring, ``lock`` a coordinate
    spring to ground. ``axis`` "A": ``body``/``node`` the rotor, ``coupling`` the mesh, ``lock`` the
    encoder connector (stiff only while locked). ``motor_per_load``: motor angle per load-side unit
    (1/k for Y, i_G for A); a motor torque M gives the load-side load ``M * motor_per_load``.
    """

    name: str
    axis: str
    side: str
    motor_per_load: float
    body: int
    node: int
    coupling: int
    lock: int
    lock_stiffness: float
    loads: tuple
    mesh_stiffness: float = 0.0
    encoder: int | None = None
    lock_target: float = 0.0
    lock_target0: float = 0.0
    mass: float = 0.0
    inertia: tuple = ()


@dataclass(frozen=True)
class GuideHandle:
    """The guide shoes of one column: connector, ground and slide markers, diagonal stiffness (6,)."""

    connector: int
    ground_marker: int
    slide_marker: int
    stiffness: np.ndarray


@dataclass
class MachineModel:
    """An assembled machine: Exudyn system plus handles of parts, drives and sensors.

    Attributes
    ----------
    SC, mbs : exudyn SystemContainer and MainSystem.
    machine : feeddrive.Machine
    pose : Pose
        Build pose (the static equilibrium is around it).
    variant : "rigid" or "flexible"
    parts : dict[str, PartHandle]
        ``slide``, ``bridge`` (+ ``workpiece`` in the flexible variant).
    drives : dict[str, DriveHandle]
        In machine-file order.
    sensors : dict[str, SensorSpec]
    holding_torques : ndarray (n_drives,)
        Motor torques (N m, motor side) that hold the static equilibrium.
    tcp : ndarray (3,)
        Tool centre point: the fixed global point where the nominal workpiece centre point is at
        the build pose (the tool does not move in this model).
    """

    SC: object
    mbs: object
    machine: object
    pose: Pose
    variant: str
    backlash: bool
    parts: dict
    drives: dict
    sensors: dict = field(default_factory=dict)
    dead_band: DeadBand | None = None
    holding_torques: np.ndarray | None = None
    tcp: np.ndarray | None = None
    bearing_encoders: dict = field(default_factory=dict)
    guides: dict = field(default_factory=dict)
    gravity: float = 0.0
    static_solved: bool = False
    load_values: np.ndarray | None = None
    motor_offsets: dict = field(default_factory=dict)
    rest_axis_centre: np.ndarray | None = None

    @property
    def drive_names(self) -> tuple:
        return tuple(self.drives)

    @property
    def n_modal_coordinates(self) -> int:
        return sum(p.n_modal for p in self.parts.values())

    def set_motor_torques(self, torques) -> None:
        """Hold constant motor torques (N m, motor side, drive order) from now on."""
        tq = np.asarray(torques, float).reshape(-1)
        if tq.shape != (len(self.drives),):
            raise ValueError(f"expected {len(self.drives)} torques ({', '.join(self.drives)}), got {tq.shape}")
        for M, d in zip(tq, self.drives.values()):
            apply_motor_torque(self.mbs, d, float(M))
        self.load_values = tq.copy()

    def axis_centre(self) -> np.ndarray:
        """Global (y, z) of the A axis in the current state, m: the mean of the bridge's bearing points."""
        bridge = self.parts["bridge"]
        points = [np.asarray(self.mbs.GetMarkerOutput(bridge.add_marker(self.mbs, side, rotation=bridge.rotation.T),
                                                      exu.OutputVariableType.Position), float)
                  for side in ("left", "right")]
        return np.mean(points, axis=0)[1:3]

    def sensor_values(self, names=None) -> dict:
        """Current values of the sensors (all, or ``names``)."""
        names = self.sensors if names is None else names
        return {n: read_sensor(self.mbs, self.sensors[n]) for n in names}


def apply_motor_torque(mbs, drive: DriveHandle, torque: float) -> None:
    """Write a motor torque (N m, motor side) as load-side loads of ``drive``."""
    load = torque * drive.motor_per_load
    if drive.axis == "Y":
        mbs.SetLoadParameter(drive.loads[0], "load", load)
    else:
        mbs.SetLoadParameter(drive.loads[0], "loadVector", [load, 0.0, 0.0])
        mbs.SetLoadParameter(drive.loads[1], "loadVector", [-load, 0.0, 0.0])


def read_sensor(mbs, spec: SensorSpec) -> float:
    raw = mbs.GetSensorValues(spec.sensor)
    v = raw[spec.component] if np.ndim(raw) else raw
    return spec.scale * float(v) + spec.bias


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
    from .fem_modal import add_modal_body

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
    return {"slide": slide_modal_model(s.slide, s.material, s.modal),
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
    variant = model  # the model kind ("rigid" | "flexible")
    if variant not in VARIANTS:
        raise ModelAssemblyError(f"unknown variant {variant!r}; expected one of {', '.join(VARIANTS)}")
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
        if variant == "flexible":
            models = _modal_models(machine, modal_models)
            _check_modal_model("slide", models.get("slide"), SLIDE_INTERFACES)
            _check_modal_model("bridge", models.get("bridge"), BRIDGE_INTERFACES)
            bm = models["bridge"]
            bridge_struct = MassProperties(bm.mass, np.asarray(bm.centre_of_mass, float), np.asarray(bm.inertia, float))
            wp = workpiece_properties(machine.bridge, bridge_struct)
        else:
            bridge_struct = bridge_structure_properties(s.bridge, s.material)
            wp = workpiece_properties(machine.bridge, bridge_struct)
    except MassPropertiesError as exc:
        raise ModelAssemblyError(f"part 'bridge' / workpiece: {exc}") from None

    if variant == "flexible":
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
                                         _region_centres(_slide_regions(s.slide)), g)
        parts["bridge"] = _add_rigid_part(mbs, "bridge", combine(bridge_struct, wp), slide_pos, R_b,
                                          _region_centres(_bridge_regions(s.bridge)), g)
    model = MachineModel(SC=SC, mbs=mbs, machine=machine, pose=pose, variant=variant, backlash=backlash,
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
    h = machine.structure.slide.beam_height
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


def _add_y_drive(model: MachineModel, name: str, cfg, ground_coord: int, damping: bool) -> DriveHandle:
    """A Y motor reflected to the load side (Mass1D along y) on its ball screw to the slide's nut point."""
    mbs, slide, pose = model.mbs, model.parts["slide"], model.pose
    ya = model.machine.y_axis
    k_screw = ya.pitch / (2.0 * math.pi)
    mass = cfg.motor.inertia / k_screw ** 2
    col = f"column_{cfg.location}"
    ref = slide.global_point(col) - np.array([0.0, pose.y, 0.0])  # nut point at Y = 0
    # Node1D: ObjectMass1D on a NodeGenericODE2 ignores the coordinate in its position (measured)
    node = mbs.AddNode(eii.Node1D(referenceCoordinates=[0.0], initialCoordinates=[pose.y], initialVelocities=[0.0]))
    R_y = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # local x -> global y
    body = mbs.AddObject(eii.ObjectMass1D(name=f"motor_{name}", nodeNumber=node, mass=mass,
                                          referencePosition=list(ref), referenceRotation=R_y.tolist()))
    m_mass = mbs.AddMarker(eii.MarkerBodyPosition(bodyNumber=body))
    screw = mbs.AddObject(eii.ObjectConnectorCartesianSpringDamper(
        name=f"screw_{name}", markerNumbers=[slide.add_marker(mbs, col), m_mass],
        stiffness=[0.0, ya.screw_stiffness, 0.0], damping=[0.0, ya.screw_damping if damping else 0.0, 0.0]))
    m_coord = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=node, coordinate=0))
    lock = mbs.AddObject(eii.ObjectConnectorCoordinateSpringDamper(
        name=f"lock_{name}", markerNumbers=[ground_coord, m_coord], stiffness=0.0, offset=pose.y))
    load = mbs.AddLoad(eii.LoadCoordinate(markerNumber=m_coord, load=0.0))
    return DriveHandle(name=name, axis="Y", side=cfg.location, motor_per_load=1.0 / k_screw, body=body, node=node,
                       coupling=screw, lock=lock, lock_stiffness=LOCK_STIFFNESS_FACTOR * ya.screw_stiffness,
                       loads=(load,), lock_target=pose.y, mass=mass)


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
                       inertia=(J_rot, ROTOR_TRANSVERSE_INERTIA, ROTOR_TRANSVERSE_INERTIA))


def _zero_torsional_offsets(model: MachineModel) -> None:
    """Set each mesh's offset to its build-pose relative rotation (unstretched at the build pose)."""
    mbs = model.mbs
    for d in model.drives.values():
        if d.axis == "A":
            rot = float(mbs.GetObjectOutput(d.coupling, exu.OutputVariableType.Rotation))
            mbs.SetObjectParameter(d.coupling, "offset", rot)
            d.lock_target = d.lock_target0 = float(mbs.GetObjectOutput(d.encoder, exu.OutputVariableType.Rotation))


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
