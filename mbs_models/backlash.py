"""Gear backlash as an Exudyn symbolic (C++) spring-torque function of a torsional spring-damper.

Dead band of full width ``b`` (load side, per mesh): with the relative rotation ``d`` (measured
rotation minus the connector's offset) and ``h = b/2``

    torque = c (d - h) + d_G w   for d >  h,
    torque = c (d + h) + d_G w   for d < -h,
    torque = 0                   otherwise (no tooth contact: no stiffness, no damping).

The half width is a named symbolic value, so it can be switched off (contact model) for static
solves and linearisation and back on for time simulation without rebuilding the model.
"""
from __future__ import annotations

import exudyn as exu
from exudyn.advancedUtilities import CreateSymbolicUserFunction

__all__ = ["DeadBand", "dead_band_torque"]


def dead_band_torque(d: float, w: float, stiffness: float, damping: float, half: float) -> float:
    """Plain-Python reference of the dead-band law (for tests and post-processing)."""
    if d > half:
        return stiffness * (d - half) + damping * w
    if d < -half:
        return stiffness * (d + half) + damping * w
    return 0.0


class DeadBand:
    """One symbolic dead-band function shared by the gear meshes of one model."""

    def __init__(self, mbs, backlash: float, tag: str):
        esym = exu.symbolic
        self.backlash = float(backlash)
        self._half = esym.Real(f"half_backlash_{tag}", 0.5 * self.backlash)
        half = self._half

        def springTorqueUserFunction(mbs, t, itemNumber, rotation, angularVelocity, stiffness, damping, offset):
            d = rotation - offset
            contact_pos = stiffness * (d - half) + damping * angularVelocity
            contact_neg = stiffness * (d + half) + damping * angularVelocity
            return esym.IfThenElse(d > half, contact_pos,
                                   esym.IfThenElse(d < -half, contact_neg, esym.Real(0.0)))

        self.function = CreateSymbolicUserFunction(
            mbs, springTorqueUserFunction, "springTorqueUserFunction",
            itemTypeName="ObjectConnectorTorsionalSpringDamper")

    @property
    def half(self) -> float:
        """Current half width of the dead band, rad (0 while switched off)."""
        return float(self._half.Evaluate())

    def set_active(self, active: bool) -> None:
        """Dead band on (``backlash/2``) or off (contact model, 0)."""
        self._half.SetValue(0.5 * self.backlash if active else 0.0)
