"""The Coulomb friction of the Exudyn machine: per contact a compiled spring-damper and a load pair.

The machine's friction elements (:meth:`Machine.friction`, :mod:`feeddrive.physics.friction`:
Coulomb friction with an elastic pre-sliding range) act between two coordinates through compiled
Exudyn items, no user function in the force path: per contact (:class:`FrictionContact`)

* for the stick mode an ``ObjectConnectorCoordinateSpringDamper`` of the bristle's stiffness
  ``F_c / z_c`` and damping ``sigma_1``, its ``offset`` the bristle's anchor (the relative
  coordinate at which the bristle is unloaded), integrated implicitly with the machine;
* for the slip mode a ``LoadCoordinate`` on each non-ground coordinate, the sliding force ``-F``
  on the second marker's coordinate and ``+F`` on the first's (``F = +-F_c`` in the sense of the
  relative velocity), the spring-damper off.

Which mode a step runs in and where the anchor sits is decided once per solver step, before it,
by the friction element's own law (:class:`feeddrive.simulation.exudyn_friction.ExudynFriction`,
in the Exudyn engine's pre-step); this module builds the items and switches them
(:func:`set_stick`, :func:`set_slip`).

Half of each element per side, where the friction arises: the guides' on each guide column of the
slide (its y against ground, N), the bearings' on each bearing (the bridge's rotation about x
against the slide's, N m). The coordinates are those of a node with Tait-Bryan angles: the rigid
part's own node, or on a flexible part the rigid interface body of the column or bearing (the
reference node of a modal body has Euler parameters, no angle coordinate). ``model.coulomb``
names them (``guides_left``, ..., ``bearings_right``).

At rest every bristle is unloaded (:func:`stick_at_current_state`): the static equilibrium is
solved with the friction off (:func:`set_friction_active`), then each contact sticks at the
relative coordinate of the equilibrium (its rest anchor), so that the friction exerts nothing
there and the machine stays at rest under its holding torques. Every run starts from this rest
state, and the model is left in it after the run (:meth:`ExudynFriction.finish`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import exudyn as exu
import exudyn.itemInterface as eii

from ..physics.friction import CoulombFriction
from .machine_model import MachineModel

__all__ = ["FRICTION_AXIS", "FrictionContact", "add_friction_connectors", "add_friction_contact",
           "contact_force", "friction_axis", "relative_coordinate", "set_friction_active", "set_slip",
           "set_stick", "stick_at_current_state", "STICK", "SLIP"]

#: the axis of each friction contact of ``MachineModel.coulomb``, by its name's prefix
FRICTION_AXIS = {"guides": "Y", "bearings": "A"}

#: the modes of a contact
STICK, SLIP = "stick", "slip"

SIDES = ("left", "right")


@dataclass
class FrictionContact:
    """One friction element between two node coordinates and its Exudyn items.

    The relative coordinate is ``q = q_1 - q_0`` (m or rad) of the two markers' node coordinates
    (a ground marker's is 0), the relative velocity ``v`` its rate; the element's force ``F`` acts
    in the sense of ``v``: ``-F`` on coordinate 1, ``+F`` on coordinate 0.

    Attributes
    ----------
    name : str
    element : CoulombFriction
        The law (this contact's share of the axis' element).
    spring : int
        The ``ObjectConnectorCoordinateSpringDamper`` of the stick mode (its offset the anchor).
    nodes : tuple of (node or None, coordinate)
        The two coordinates (None: ground).
    loads : tuple of (load or None)
        The ``LoadCoordinate`` of the slip mode on each coordinate (None on ground).
    active : bool
        False while the friction is switched off (:func:`set_friction_active`).
    mode : "stick" | "slip"
    anchor : float
        The stick mode's anchor, m or rad: the spring's offset.
    sign : float
        The slip mode's sense, +-1 (the sliding force ``sign F_c``).
    rest_anchor : float
        The anchor of the rest state (:func:`stick_at_current_state`).
    """
    name: str
    element: CoulombFriction
    spring: int
    nodes: tuple
    loads: tuple
    active: bool = True
    mode: str = STICK
    anchor: float = 0.0
    sign: float = 0.0
    rest_anchor: float = 0.0
    _ode2: tuple = field(default=None, repr=False)

    @property
    def axis(self) -> str:
        """``"Y"`` or ``"A"``."""
        return friction_axis(self.name)

    def ode2_indices(self, mbs) -> tuple:
        """The global ODE2 indices of the two coordinates (-1 for ground), once the system is assembled."""
        if self._ode2 is None:
            self._ode2 = tuple(-1 if n is None else int(mbs.GetNodeODE2Index(n)) + c for n, c in self.nodes)
        return self._ode2


def friction_axis(name: str) -> str:
    """The axis (``"Y"``, ``"A"``) of the friction contact ``name`` of ``MachineModel.coulomb``."""
    return FRICTION_AXIS[name.split("_", 1)[0]]


def add_friction_contact(mbs, name: str, element: CoulombFriction, coordinate0, coordinate1) -> FrictionContact:
    """Add the items of one contact between two node coordinates ``(node, coordinate)`` (node None:
    ground), sticking, unloaded at the anchor 0 (:class:`FrictionContact`)."""
    markers, loads = [], []
    ground = None
    for node, coordinate in (coordinate0, coordinate1):
        if node is None:
            if ground is None:
                ground = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=mbs.AddNode(eii.NodePointGround()),
                                                                coordinate=0))
            markers.append(ground)
            loads.append(None)
        else:
            mk = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=node, coordinate=coordinate))
            markers.append(mk)
            loads.append(mbs.AddLoad(eii.LoadCoordinate(name=f"coulomb_{name}_slip{len(loads)}", markerNumber=mk,
                                                        load=0.0)))
    spring = mbs.AddObject(eii.ObjectConnectorCoordinateSpringDamper(
        name=f"coulomb_{name}", markerNumbers=markers, stiffness=element.stiffness, damping=element.damping,
        offset=0.0))
    return FrictionContact(name=name, element=element, spring=spring,
                           nodes=(tuple(coordinate0), tuple(coordinate1)), loads=tuple(loads))


def add_friction_connectors(model: MachineModel) -> None:
    """Add the contacts of the guides' and the bearings' friction elements (module docstring)."""
    mbs, m = model.mbs, model.machine
    slide, bridge = model.parts["slide"], model.parts["bridge"]

    def node(part, interface):
        if not part.flexible:
            return part.node
        return mbs.GetObject(part.interface_body(mbs, interface))["nodeNumber"]

    guides, bearings = m.friction("Y"), m.friction("A")
    if guides.active:
        for side in SIDES:
            name = f"guides_{side}"
            model.coulomb[name] = add_friction_contact(mbs, name, guides.scaled(0.5), (None, 0),
                                                       (node(slide, f"column_{side}"), 1))
    if bearings.active:
        for side in SIDES:
            name = f"bearings_{side}"
            model.coulomb[name] = add_friction_contact(mbs, name, bearings.scaled(0.5),
                                                       (node(slide, f"bearing_{side}"), 3), (node(bridge, side), 3))


def set_stick(mbs, contact: FrictionContact, anchor: float) -> None:
    """``contact`` in the stick mode: its spring-damper on, its bristle unloaded at the relative
    coordinate ``anchor``, no slip loads."""
    if contact.mode == SLIP or not contact.active:
        for load in contact.loads:
            if load is not None:
                mbs.SetLoadParameter(load, "load", 0.0)
        mbs.SetObjectParameter(contact.spring, "activeConnector", True)
    if anchor != contact.anchor:
        mbs.SetObjectParameter(contact.spring, "offset", float(anchor))
    contact.mode, contact.anchor, contact.sign = STICK, float(anchor), 0.0


def set_slip(mbs, contact: FrictionContact, force: float) -> None:
    """``contact`` in the slip mode: its spring-damper off, the sliding force ``force`` (N or N m,
    in the sense of the relative velocity) as loads, ``-force`` on coordinate 1, ``+force`` on 0."""
    if contact.mode == STICK:
        mbs.SetObjectParameter(contact.spring, "activeConnector", False)
    for load, sign in zip(contact.loads, (1.0, -1.0)):
        if load is not None:
            mbs.SetLoadParameter(load, "load", sign * float(force))
    contact.mode, contact.sign = SLIP, float(np.sign(force))


def _switch_off(mbs, contact: FrictionContact) -> None:
    mbs.SetObjectParameter(contact.spring, "activeConnector", False)
    for load in contact.loads:
        if load is not None:
            mbs.SetLoadParameter(load, "load", 0.0)


def relative_coordinate(mbs, contact: FrictionContact, configuration=exu.ConfigurationType.Current):
    """``(q, v)``: the relative coordinate (m or rad) and velocity of ``contact`` in ``configuration``."""
    sd = mbs.systemData
    q, v = sd.GetODE2Coordinates(configuration), sd.GetODE2Coordinates_t(configuration)
    i0, i1 = contact.ode2_indices(mbs)
    q0, v0 = (0.0, 0.0) if i0 < 0 else (float(q[i0]), float(v[i0]))
    return float(q[i1]) - q0, float(v[i1]) - v0


def contact_force(mbs, contact: FrictionContact) -> float:
    """The friction force of ``contact`` in the current state, N or N m, in the sense of the
    relative velocity: the spring-damper's in stick, the sliding force in slip, 0 while off."""
    if not contact.active:
        return 0.0
    if contact.mode == SLIP:
        return contact.sign * contact.element.force
    return float(np.atleast_1d(mbs.GetObjectOutput(contact.spring, exu.OutputVariableType.Force))[0])


def set_friction_active(model: MachineModel, active) -> None:
    """Switch the friction contacts on or off: ``active`` a bool for all, or a mapping axis ->
    bool (``{"Y": True, "A": False}``; a missing axis stays as it is). A contact switched on sticks
    at its rest anchor (:func:`stick_at_current_state`)."""
    for contact in model.coulomb.values():
        on = active if isinstance(active, bool) else active.get(contact.axis)
        if on is None:
            continue
        if on:
            set_stick(model.mbs, contact, contact.rest_anchor)
            contact.active = True
        else:
            _switch_off(model.mbs, contact)
            contact.active, contact.mode = False, STICK


def stick_at_current_state(model: MachineModel) -> None:
    """Every active friction contact sticking, unloaded, at its present relative coordinate: its
    rest anchor, where every run starts (:class:`~feeddrive.simulation.exudyn_friction.ExudynFriction`)."""
    for contact in model.coulomb.values():
        q, _ = relative_coordinate(model.mbs, contact)
        contact.rest_anchor = q
        if contact.active:
            set_stick(model.mbs, contact, q)
