"""The Coulomb friction of the Exudyn machine: one compiled connector per contact, its state at rest.

The machine's friction elements (:meth:`Machine.friction`, :mod:`feeddrive.physics.friction`:
Coulomb friction with an elastic pre-sliding range) are compiled
``ObjectConnectorCoordinateSpringDamperExt`` connectors in their bristle mode (no user function):
while the contact sticks a spring-damper from the last sticking position (the bristle stiffness
``F_c / z_c`` and damping), once its force reaches ``F_c`` the constant ``F_c`` against the
relative velocity, again a spring-damper from ``+-F_c`` where the motion reverses; the connector's
``NodeGenericData`` holds the stick/slip mode and the last sticking position, switched after each
converged Newton step (Exudyn's discontinuous iteration). Half of each element per side, where the
friction arises: the guides' on each guide column of the slide (its y against ground, N), the
bearings' on each bearing (the bridge's rotation about x against the slide's, N m). The
coordinates are those of a node with Tait-Bryan angles: the rigid part's own node, or on a
flexible part the rigid interface body of the column or bearing (the reference node of a modal
body has Euler parameters, no angle coordinate). ``model.coulomb`` names them (``guides_left``,
..., ``bearings_right``).

At rest every bristle is unloaded (:func:`stick_at_current_state`): the static equilibrium is
solved with the connectors off (:func:`set_friction_active`), then each sticks at the relative
coordinate of the equilibrium, so that the friction exerts nothing there and the machine stays at
rest under its holding torques.
"""
from __future__ import annotations

import numpy as np

import exudyn as exu
import exudyn.itemInterface as eii

from .machine_model import MachineModel

__all__ = ["FRICTION_AXIS", "add_friction_connectors", "friction_axis", "set_friction_active",
           "stick_at_current_state"]

#: the axis of each friction connector of ``MachineModel.coulomb``, by its name's prefix
FRICTION_AXIS = {"guides": "Y", "bearings": "A"}

SIDES = ("left", "right")


def friction_axis(name: str) -> str:
    """The axis (``"Y"``, ``"A"``) of the friction connector ``name`` of ``MachineModel.coulomb``."""
    return FRICTION_AXIS[name.split("_", 1)[0]]


def add_friction_connectors(model: MachineModel) -> None:
    """Add the connectors of the guides' and the bearings' friction elements (module docstring)."""
    mbs, m = model.mbs, model.machine
    slide, bridge = model.parts["slide"], model.parts["bridge"]

    def node(part, interface):
        if not part.flexible:
            return part.node
        return mbs.GetObject(part.interface_body(mbs, interface))["nodeNumber"]

    pairs = []
    guides, bearings = m.friction("Y"), m.friction("A")
    if guides.active:
        ground = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=mbs.AddNode(eii.NodePointGround()), coordinate=1))
        for side in SIDES:
            pairs.append((f"guides_{side}", ground,
                          mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=node(slide, f"column_{side}"), coordinate=1)),
                          guides.scaled(0.5)))
    if bearings.active:
        for side in SIDES:
            pairs.append((f"bearings_{side}",
                          mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=node(slide, f"bearing_{side}"), coordinate=3)),
                          mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=node(bridge, side), coordinate=3)),
                          bearings.scaled(0.5)))
    for name, m0, m1, element in pairs:
        data = mbs.AddNode(eii.NodeGenericData(initialCoordinates=[0.0, 0.0, 0.0], numberOfDataCoordinates=3))
        model.coulomb[name] = mbs.AddObject(eii.ObjectConnectorCoordinateSpringDamperExt(
            name=f"coulomb_{name}", markerNumbers=[m0, m1], nodeNumber=data, **element.connector_parameters()))


def set_friction_active(model: MachineModel, active) -> None:
    """Switch the friction connectors on or off: ``active`` a bool for all, or a mapping axis ->
    bool (``{"Y": True, "A": False}``; a missing axis stays as it is)."""
    for name, c in model.coulomb.items():
        on = active if isinstance(active, bool) else active.get(friction_axis(name))
        if on is not None:
            model.mbs.SetObjectParameter(c, "activeConnector", bool(on))


def stick_at_current_state(model: MachineModel, initial: bool = True) -> None:
    """Every friction connector sticking, unloaded, at its present relative coordinate: data
    coordinates ``[0, q, 0]`` (mode stick, last sticking position ``q``, no limit stop) in the
    current configuration and, with ``initial``, the initial one."""
    if not model.coulomb:
        return
    mbs = model.mbs
    sd = mbs.systemData
    data = np.array(sd.GetDataCoordinates())
    for c in model.coulomb.values():
        idx = sd.GetNodeLTGData(mbs.GetObject(c)["nodeNumber"])
        q = float(np.atleast_1d(mbs.GetObjectOutput(c, exu.OutputVariableType.Displacement))[0])
        data[idx[0]], data[idx[1]], data[idx[2]] = 0.0, q, 0.0
    sd.SetDataCoordinates(data)
    if initial:
        sd.SetDataCoordinates(data, exu.ConfigurationType.Initial)
