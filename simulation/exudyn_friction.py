"""The friction contacts of an Exudyn model stepped by the friction element's law, once per solver step.

Each contact (:class:`feeddrive.mbs_models.friction_connectors.FrictionContact`) runs a step in
one of two modes: stick, a compiled spring-damper of the bristle's stiffness and damping from its
anchor (integrated implicitly with the machine), or slip, the constant sliding force as loads. The
Exudyn engine's pre-step (:func:`feeddrive.simulation.exudyn_engine.simulate`) calls
:class:`ExudynFriction` with the state at the step's start; per contact it

1. reads the relative coordinate ``q`` and velocity ``v`` (the ODE2 coordinates of its markers),
2. takes the bristle deflection ``z`` of the law: ``q - anchor`` in stick (limited to the
   pre-sliding range ``+-z_c``: where the implicit spring went beyond it within the last step the
   law slides at the limit), ``sign z_c`` in slip,
3. advances the law over the step with ``v`` held (:func:`~feeddrive.physics.friction.bristle_step`,
   the arithmetic of :meth:`CoulombFriction.step <feeddrive.physics.friction.CoulombFriction.step>`,
   with the element's :meth:`~feeddrive.physics.friction.CoulombFriction.kernel_parameters`) and
   asks it whether the step ends in slip (:func:`~feeddrive.physics.friction.bristle_slides` of the
   advanced deflection, :meth:`~feeddrive.physics.friction.CoulombFriction.sliding`),
4. runs the step in slip with the law's force ``+-F_c``, or in stick with the anchor ``q - z``, so
   that the spring-damper's force continues from the law's: unchanged while the contact sticks,
   from ``+-F_c`` where a sliding contact reverses or comes to rest (the velocity changes sign or
   vanishes), where the bristle stays at its limit and carries ``F_c``.

A switch of mode asks the solver for a new Jacobian. Every run starts with each contact sticking at
its rest anchor (the static equilibrium's, unloaded), and :meth:`ExudynFriction.finish` leaves it
there.
"""
from __future__ import annotations

import math

from ..mbs_models.friction_connectors import SLIP, STICK, set_slip, set_stick
from ..mbs_models.solver_settings import request_jacobian_update
from ..physics.friction import bristle_slides, bristle_step

__all__ = ["ExudynFriction"]


class ExudynFriction:
    """The friction part of a pre-step function (callable ``(mbs) -> None``, state at the step's start).

    Parameters
    ----------
    mbs : exudyn MainSystem
        The assembled system.
    contacts : iterable of FrictionContact
        The contacts to step (``MachineModel.coulomb.values()``); those switched off
        (:func:`~feeddrive.mbs_models.friction_connectors.set_friction_active`) are left alone.
    step : float
        The solver step, s.
    """

    def __init__(self, mbs, contacts, step: float):
        self.mbs = mbs
        self.step = float(step)
        self.contacts = [c for c in contacts if c.active and c.element.active]
        # per contact: the ODE2 indices, the law's (F_c, sigma_0, sigma_1) and its pre-sliding range
        self._data = [(c, *c.ode2_indices(mbs), *c.element.kernel_parameters()[1:], c.element.presliding_range)
                      for c in self.contacts]
        self.switches = 0  # mode changes over the run
        self.reset()

    def reset(self) -> None:
        """Every contact sticking at its rest anchor."""
        for c in self.contacts:
            set_stick(self.mbs, c, c.rest_anchor)

    def __call__(self, mbs) -> None:
        sd = mbs.systemData
        q, qt = sd.GetODE2Coordinates(), sd.GetODE2Coordinates_t()
        h = self.step
        switched = False
        for c, i0, i1, force_c, stiffness, damping, limit in self._data:
            qr, vr = float(q[i1]), float(qt[i1])
            if i0 >= 0:
                qr, vr = qr - float(q[i0]), vr - float(qt[i0])
            if c.mode == STICK:
                z = min(max(qr - c.anchor, -limit), limit)
            else:
                z = c.sign * limit
            force, z1 = bristle_step(vr, h, z, force_c, stiffness, damping)
            if bristle_slides(z1, vr, force_c, stiffness, damping):
                if c.mode != SLIP or c.sign != math.copysign(1.0, force):
                    set_slip(mbs, c, force)
                    switched = True
            elif c.mode == SLIP:
                set_stick(mbs, c, qr - z)
                switched = True
            elif z != qr - c.anchor:  # the bristle at its limit: the anchor follows
                set_stick(mbs, c, qr - z)
        if switched:
            self.switches += 1
            request_jacobian_update(mbs)

    def finish(self) -> None:
        """Leave every contact in its rest state (sticking at its rest anchor) after a run."""
        self.reset()
