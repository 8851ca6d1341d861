"""Discrete filters: PT1, PT2 low-pass and general second-order notch, as biquads.

All filters are one class, :class:`DiscreteFilter`, a biquad in transposed direct form II::

    H(z) = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2)

designed by:

* :func:`pt1` -- exact pole ``a = exp(-T_s/T)`` with unity DC gain and no extra sample of delay,
  ``y_k = a y_{k-1} + (1 - a) x_k``, i.e. ``H(z) = (1 - a) / (1 - a z^-1)``; ``T = 0``: pass through.
* :func:`lowpass_pt2` and :func:`notch` -- Tustin (bilinear) transform with prewarping at the
  filter frequency, ``s = w0 / tan(w0 T_s / 2) (z - 1)/(z + 1)``: the discrete response equals the
  continuous one exactly at ``w0`` (the notch's zero sits exactly at its frequency), DC gain 1.

Continuous prototypes (``machine.CurrentFilterCfg``)::

    lowpass: 1 / (s^2/wp^2 + 2 dp s/wp + 1)
    notch:   (s^2/wz^2 + 2 dz s/wz + 1) / (s^2/wp^2 + 2 dp s/wp + 1)
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ControlConfigError, check_nonnegative, check_positive

__all__ = ["FilterCoefficients", "DiscreteFilter", "pt1", "lowpass_pt2", "notch", "from_filter_cfg",
           "tustin_prewarped"]


@dataclass(frozen=True)
class FilterCoefficients:
    """Biquad coefficients (``a0 = 1``) and the sample time they were designed for (s)."""
    b0: float
    b1: float
    b2: float
    a1: float
    a2: float
    T_s: float

    def frequency_response(self, f) -> np.ndarray:
        """``H(exp(j 2 pi f T_s))`` at the frequencies ``f`` (Hz), complex ndarray."""
        zi = np.exp(-2j * np.pi * np.asarray(f, dtype=float) * self.T_s)
        return (self.b0 + self.b1 * zi + self.b2 * zi * zi) / (1.0 + self.a1 * zi + self.a2 * zi * zi)

    @property
    def dc_gain(self) -> float:
        return (self.b0 + self.b1 + self.b2) / (1.0 + self.a1 + self.a2)



class DiscreteFilter:
    """Biquad filter state (transposed direct form II, plain floats).

    ``step(x)`` filters one sample and returns the output of this sample.
    """

    __slots__ = ("coeffs", "_b0", "_b1", "_b2", "_a1", "_a2", "_s1", "_s2")

    def __init__(self, coeffs: FilterCoefficients):
        self.coeffs = coeffs
        self._b0, self._b1, self._b2 = coeffs.b0, coeffs.b1, coeffs.b2
        self._a1, self._a2 = coeffs.a1, coeffs.a2
        self.reset()

    def reset(self, x0: float = 0.0) -> None:
        """Set the state to the steady state of a constant input ``x0`` (DC gain 1 assumed)."""
        c = self.coeffs
        y0 = c.dc_gain * x0
        # steady state of the transposed direct form II for constant input x0 and output y0
        self._s2 = c.b2 * x0 - c.a2 * y0
        self._s1 = c.b1 * x0 - c.a1 * y0 + self._s2

    def step(self, x: float) -> float:
        y = self._b0 * x + self._s1
        self._s1 = self._b1 * x - self._a1 * y + self._s2
        self._s2 = self._b2 * x - self._a2 * y
        return y


def pt1(T: float, T_s: float, owner: str = "PT1", key: str = "T") -> FilterCoefficients:
    """PT1 low-pass with time constant ``T`` (s, 0: pass through) at sample time ``T_s`` (s)."""
    T = check_nonnegative(owner, key, T)
    T_s = check_positive(owner, "T_s", T_s)
    a = math.exp(-T_s / T) if T > 0.0 else 0.0
    return FilterCoefficients(1.0 - a, 0.0, 0.0, -a, 0.0, T_s)


def tustin_prewarped(num, den, w0: float, T_s: float) -> FilterCoefficients:
    """Second-order continuous ``num(s)/den(s)`` (coefficients of s^2, s, 1) to a biquad.

    Tustin transform prewarped at ``w0`` (rad/s): ``s = k (z-1)/(z+1)``, ``k = w0/tan(w0 T_s/2)``.
    """
    k = w0 / math.tan(0.5 * w0 * T_s)
    n2, n1, n0 = (float(v) for v in num)
    d2, d1, d0 = (float(v) for v in den)
    k2 = k * k
    D0 = d2 * k2 + d1 * k + d0
    return FilterCoefficients(
        b0=(n2 * k2 + n1 * k + n0) / D0, b1=(2.0 * n0 - 2.0 * n2 * k2) / D0,
        b2=(n2 * k2 - n1 * k + n0) / D0, a1=(2.0 * d0 - 2.0 * d2 * k2) / D0,
        a2=(d2 * k2 - d1 * k + d0) / D0, T_s=T_s)


def _check_frequency(owner: str, key: str, f: float, T_s: float) -> float:
    f = check_positive(owner, key, f)
    nyquist = 0.5 / T_s
    if f >= nyquist:
        raise ControlConfigError(owner, key, f"expected below the Nyquist frequency {nyquist:g} Hz "
                                             f"of the {T_s:g} s cycle, got {f!r} Hz")
    return f


def lowpass_pt2(frequency: float, damping: float, T_s: float, owner: str = "PT2",
                key: str = "frequency") -> FilterCoefficients:
    """PT2 low-pass ``1/(s^2/wp^2 + 2 d s/wp + 1)``, ``wp = 2 pi frequency`` (Hz), Tustin prewarped at wp."""
    T_s = check_positive(owner, "T_s", T_s)
    f = _check_frequency(owner, key, frequency, T_s)
    d = check_positive(owner, key.rsplit("frequency", 1)[0] + "damping", damping)
    wp = 2.0 * math.pi * f
    return tustin_prewarped((0.0, 0.0, 1.0), (1.0 / wp ** 2, 2.0 * d / wp, 1.0), wp, T_s)


def notch(frequency: float, damping: float, T_s: float, zero_frequency: float = 0.0,
          zero_damping: float = 0.0, owner: str = "notch", key: str = "frequency") -> FilterCoefficients:
    """General second-order notch (see the module docstring), Tustin prewarped at ``wp``.

    ``zero_frequency = 0`` means equal to ``frequency``; ``zero_damping = 0`` a full notch.
    """
    T_s = check_positive(owner, "T_s", T_s)
    prefix = key.rsplit("frequency", 1)[0]
    f = _check_frequency(owner, key, frequency, T_s)
    d = check_positive(owner, prefix + "damping", damping)
    fz = check_nonnegative(owner, prefix + "zero_frequency", zero_frequency)
    fz = f if fz == 0.0 else _check_frequency(owner, prefix + "zero_frequency", fz, T_s)
    dz = check_nonnegative(owner, prefix + "zero_damping", zero_damping)
    wp, wz = 2.0 * math.pi * f, 2.0 * math.pi * fz
    return tustin_prewarped((1.0 / wz ** 2, 2.0 * dz / wz, 1.0), (1.0 / wp ** 2, 2.0 * d / wp, 1.0), wp, T_s)


def from_filter_cfg(cfg, T_s: float, owner: str, key: str) -> FilterCoefficients:
    """Design the biquad of a ``machine.CurrentFilterCfg`` (``type`` "lowpass" or "notch").

    ``key`` is the config path used in error messages, e.g. ``"current_filters[0]"``.
    """
    if cfg.type == "lowpass":
        return lowpass_pt2(cfg.frequency, cfg.damping, T_s, owner, f"{key}.frequency")
    if cfg.type == "notch":
        return notch(cfg.frequency, cfg.damping, T_s, cfg.zero_frequency, cfg.zero_damping,
                     owner, f"{key}.frequency")
    raise ControlConfigError(owner, f"{key}.type", f"expected 'lowpass' or 'notch', got {cfg.type!r}")
