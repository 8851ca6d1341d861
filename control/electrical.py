"""RL motor circuit with back-EMF, discretised exactly (ZOH) over one current cycle.

DC-equivalent (power-invariant) circuit of the torque-producing current of a PM servo motor::

    L di/dt = u - R i - k_E w,      air-gap torque M = k_T i,      k_E = k_T (SI, power balance)

With the voltage ``u`` (inverter, held over the cycle) and the motor speed ``w`` held over one
current cycle ``T_s`` the circuit is solved exactly: with ``v = u - k_E w``, ``a = exp(-R T_s/L)``::

    i_{k+1} = a i_k + (1 - a)/R v
    mean current over [t_k, t_k + T_s):  i_mean = m i_k + (1 - m)/R v,    m = (1 - a) L / (R T_s)

The mechanics receive the mean air-gap torque ``k_T i_mean`` held over the cycle, so the torque
impulse per cycle is exact for the held voltage and speed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import check_positive

__all__ = ["RLCircuitPars", "RLCircuit"]


@dataclass(frozen=True)
class RLCircuitPars:
    """Electrical data of one motor.

    Parameters
    ----------
    R : float
        Resistance, ohm.
    L : float
        Inductance, H.
    k_T : float
        Torque constant, N m/A.
    k_E : float
        Back-EMF constant, V s/rad (power invariance: equal to ``k_T``).
    T_s : float
        Current cycle, s.
    owner : str
        Name for error messages.
    """
    R: float
    L: float
    k_T: float
    k_E: float
    T_s: float
    owner: str = "motor"

    def __post_init__(self):
        for key in ("R", "L", "k_T", "k_E", "T_s"):
            check_positive(self.owner, key, getattr(self, key))

    @property
    def a(self) -> float:
        """Pole of the sampled circuit, exp(-R T_s / L)."""
        return math.exp(-self.R * self.T_s / self.L)

    @property
    def b(self) -> float:
        """Input gain of the sampled circuit, (1 - a)/R, A/V."""
        return (1.0 - self.a) / self.R

    @property
    def m(self) -> float:
        """Weight of the initial current in the cycle mean, (1 - a) L/(R T_s)."""
        return (1.0 - self.a) * self.L / (self.R * self.T_s)

    @property
    def h(self) -> float:
        """Weight of the voltage in the cycle mean, (1 - m)/R, A/V."""
        return (1.0 - self.m) / self.R


class RLCircuit:
    """State (current ``i``, A) of one motor circuit; ``step(u, w)`` advances one current cycle."""

    __slots__ = ("pars", "_a", "_b", "_m", "_h", "_kE", "i")

    def __init__(self, pars: RLCircuitPars):
        self.pars = pars
        self._a, self._b, self._m, self._h, self._kE = pars.a, pars.b, pars.m, pars.h, pars.k_E
        self.i = 0.0

    def reset(self, i0: float = 0.0) -> None:
        self.i = float(i0)

    def step(self, u: float, w: float) -> float:
        """Apply the voltage ``u`` (V) at speed ``w`` (rad/s) for one cycle.

        Returns the mean current over the cycle (A); ``i`` becomes the current at its end.
        """
        v = u - self._kE * w
        i = self.i
        self.i = self._a * i + self._b * v
        return self._m * i + self._h * v
