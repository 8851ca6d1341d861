"""One mass on the Exudyn machine's friction items: the check of their stepping against the
friction law itself (:mod:`feeddrive.physics.friction`), as ``bench/bench_friction_stop.py`` and
the tests run it.

A mass on a single friction contact (:func:`feeddrive.mbs_models.friction_connectors.
add_friction_contact`: a spring-damper while it sticks, a load pair while it slides), stepped per
solver step by :class:`~feeddrive.simulation.exudyn_friction.ExudynFriction`, a force applied
through the impulse hold (:class:`~feeddrive.simulation.exudyn_coupling.ImpulseHold`: held over
each step from its start, exactly), generalized-alpha at a given spectral radius.
"""
from __future__ import annotations

import numpy as np

__all__ = ["mass_on_friction_contact"]


def mass_on_friction_contact(law, applied, t_end: float, speed: float = 0.0, mass: float = 5000.0,
                             step: float = 1e-4, spectral_radius: float = 0.9):
    """Run the mass for ``t_end`` s.

    Parameters
    ----------
    law : feeddrive.physics.friction.CoulombFriction
        The contact's friction element.
    applied : callable
        ``applied(t)``: the force on the mass (N) held over the step starting at ``t`` (s).
    t_end : float
        Simulated time, s.
    speed : float
        Start speed, m/s; the contact starts at rest, or with a non-zero speed sliding in its
        sense (the bristle at its limit).
    mass : float
        kg.
    step : float
        Solver step, s.
    spectral_radius : float
        Of generalized-alpha (and of the impulse hold).

    Returns
    -------
    t, x, v, F : ndarray
        At each step's start (s, m, m/s, N); ``F`` the friction force of the step ending there.
    switches : int
        The contact's mode switches (:attr:`ExudynFriction.switches`).
    """
    import exudyn as exu
    import exudyn.itemInterface as eii

    from ..mbs_models.friction_connectors import add_friction_contact, contact_force
    from .exudyn_coupling import ImpulseHold
    from .exudyn_friction import ExudynFriction

    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    node = mbs.AddNode(eii.Node1D(referenceCoordinates=[0.0], initialCoordinates=[0.0], initialVelocities=[speed]))
    mbs.AddObject(eii.ObjectMass1D(nodeNumber=node, mass=mass))
    contact = add_friction_contact(mbs, "probe", law, (None, 0), (node, 0))
    marker = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=node, coordinate=0))
    load = mbs.AddLoad(eii.LoadCoordinate(markerNumber=marker, load=applied(0.0)))
    mbs.Assemble()
    contact.rest_anchor = -np.sign(speed) * law.presliding_range  # sliding: the bristle at its limit
    friction = ExudynFriction(mbs, [contact], step)
    hold = ImpulseHold(spectral_radius, [applied(0.0)])
    rec = []

    def pre_step(mbs, s):
        sd = mbs.systemData
        rec.append((s - step, sd.GetODE2Coordinates()[0], sd.GetODE2Coordinates_t()[0], contact_force(mbs, contact)))
        friction(mbs)
        mbs.SetLoadParameter(load, "load", hold([applied(s - step)])[0])  # the force of the step ending at s
        return True

    mbs.SetPreStepUserFunction(pre_step)
    settings = exu.SimulationSettings()
    settings.timeIntegration.numberOfSteps = int(round(t_end / step))
    settings.timeIntegration.endTime = t_end
    settings.timeIntegration.verboseMode = 0
    settings.timeIntegration.generalizedAlpha.spectralRadius = spectral_radius
    settings.solution.file.write = False
    exu.SolveDynamic(mbs, settings)
    t, x, v, f = np.array(rec).T
    return t[1:], x[1:], v[1:], f[1:], friction.switches
