"""Discrete PI controller with back-calculation anti-windup.

Forward-Euler integrator, evaluated once per sample in the order ``output`` -> (limit outside)
-> ``update``::

    u_k     = K_p e_k + x_k
    x_{k+1} = x_k + (T_s / T_n) (K_p e_k + du_k),     du_k = u_lim,k - u_k

Unsaturated (``du = 0``) the transfer function is ``C(z) = K_p (1 + T_s / (T_n (z - 1)))``.
When the caller limits the output, ``du`` (the clipped-off amount, in output units) drives the
integrator back with the tracking time ``T_n``, so at a persistent limit the integrator settles
at ``x = u_lim - K_p e`` and the output leaves the limit as soon as the error changes sign
(no windup overshoot).
"""
from __future__ import annotations

from dataclasses import dataclass

from .errors import check_positive

__all__ = ["PIPars", "PIController"]


@dataclass(frozen=True)
class PIPars:
    """PI parameters.

    Parameters
    ----------
    K_p : float
        Proportional gain (output units per input unit, e.g. V/A or N m s/rad).
    T_n : float
        Integral (reset) time, s.
    T_s : float
        Sample time of the loop, s.
    owner : str
        Name used in error messages, e.g. ``"drive 'Y1'"``.
    keys : tuple of str
        Names of ``K_p`` and ``T_n`` in error messages, e.g. ``("K_pn", "T_nn")``.
    """
    K_p: float
    T_n: float
    T_s: float
    owner: str = "PI"
    keys: tuple[str, str] = ("K_p", "T_n")

    def __post_init__(self):
        check_positive(self.owner, self.keys[0], self.K_p)
        check_positive(self.owner, self.keys[1], self.T_n)
        check_positive(self.owner, "T_s", self.T_s)

    @property
    def K_i(self) -> float:
        """Integral gain per sample, K_p T_s / T_n."""
        return self.K_p * self.T_s / self.T_n


class PIController:
    """State of one PI controller (plain floats; see the module docstring for the law)."""

    __slots__ = ("pars", "_kp", "_ratio", "x", "_e")

    def __init__(self, pars: PIPars):
        self.pars = pars
        self._kp = pars.K_p
        self._ratio = pars.T_s / pars.T_n
        self.reset()

    def reset(self, x0: float = 0.0) -> None:
        """Set the integrator state (output units)."""
        self.x = float(x0)
        self._e = 0.0

    def output(self, e: float) -> float:
        """Unlimited output ``K_p e + x`` for the error ``e`` of this sample."""
        self._e = e
        return self._kp * e + self.x

    def update(self, du: float = 0.0) -> None:
        """Advance the integrator; ``du`` = limited minus unlimited output of this sample."""
        self.x += self._ratio * (self._kp * self._e + du)
