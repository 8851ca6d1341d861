"""Between the lines of a frequency response: where a curve sampled on frequency lines crosses a
level and where it peaks, on the smooth curve through the neighbouring lines rather than on its
chords, so that a coarse grid (the lines of a measurement, one over the record length apart)
gives the figures of a fine one (:mod:`.metrics`: bandwidths, resonance peaks).

The curves are values ``y`` (dB) over ``lf = log10 f``.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

__all__ = ["cubic_crossing", "parabolic_peak", "cubic_peak"]


def _poly_through(x: np.ndarray, y: np.ndarray) -> list[float]:
    """Coefficients (lowest power first) of the polynomial through the points ``(x, y)``."""
    return [float(c) for c in np.linalg.solve(np.vander(x, increasing=True), y)]


def _horner(c: list[float], x: float) -> float:
    v = 0.0
    for a in reversed(c):
        v = v * x + a
    return v


def cubic_crossing(lf: np.ndarray, y: np.ndarray, k: int, level: float) -> float:
    """Where ``y`` (over ``lf = log10 f``) crosses ``level`` between the lines ``k - 1`` and ``k``
    (``y[k - 1] >= level > y[k]``): on the cubic through the lines ``k - 2 .. k + 1`` (the parabola
    through three at the ends of the grid; :func:`scipy.optimize.brentq` between the two lines,
    where it takes the values of the lines), so that a coarse grid (the lines of a measurement,
    1 / record length apart) gives the crossing of the smooth curve, not of its chords; linear
    between two lines at the ends of a grid of two lines."""
    frac = (y[k - 1] - level) / (y[k - 1] - y[k])
    linear = lf[k - 1] + frac * (lf[k] - lf[k - 1])
    lo, hi = max(k - 2, 0), min(k + 2, lf.size)
    if hi - lo < 3 or y[k - 1] == level:
        return float(linear)
    x0 = lf[k - 1]
    c = _poly_through(lf[lo:hi] - x0, y[lo:hi])
    c[0] -= level
    return float(x0 + brentq(lambda x: _horner(c, x), 0.0, float(lf[k] - x0), xtol=1e-12))


def parabolic_peak(lf: np.ndarray, y: np.ndarray, k: int) -> tuple[float, float]:
    """Vertex of the parabola through the 3 points around index k (x = log10 f)."""
    if k == 0 or k == y.size - 1:
        return float(lf[k]), float(y[k])
    x0, x1, x2 = lf[k - 1:k + 2]
    y0, y1, y2 = y[k - 1:k + 2]
    A = np.array([[x0 ** 2, x0, 1.0], [x1 ** 2, x1, 1.0], [x2 ** 2, x2, 1.0]])
    a, b, c = np.linalg.solve(A, [y0, y1, y2])
    if a >= 0:
        return float(x1), float(y1)
    xv = -b / (2 * a)
    return float(xv), float(c - b * b / (4 * a))


def cubic_peak(lf: np.ndarray, y: np.ndarray, k: int) -> tuple[float, float]:
    """The largest value between the neighbours of the largest line ``k`` of the cubic through
    the lines ``k - 1, k, k + 1`` and the larger of ``k - 2`` and ``k + 2`` (the parabola through
    three lines where there are fewer): on a coarse grid the peak of the smooth curve."""
    if k < 1 or k > lf.size - 2 or lf.size < 4:
        return parabolic_peak(lf, y, k)
    if k == 1 or (k + 2 < lf.size and y[k + 2] > y[k - 2]):
        idx = [k - 1, k, k + 1, k + 2]
    else:
        idx = [k - 2, k - 1, k, k + 1]
    x0 = float(lf[k])
    c = _poly_through(lf[idx] - x0, y[idx])
    a, b, d = 3.0 * c[3], 2.0 * c[2], c[1]             # the derivative a x^2 + b x + d
    lo, hi = float(lf[k - 1]) - x0, float(lf[k + 1]) - x0
    xs = [0.0]
    if a != 0.0:
        disc = b * b - 4.0 * a * d
        if disc >= 0.0:
            r = math.sqrt(disc)
            xs += [(-b - r) / (2.0 * a), (-b + r) / (2.0 * a)]
    elif b != 0.0:
        xs.append(-d / b)
    xs = [x for x in xs if lo <= x <= hi]
    x = max(xs, key=lambda v: _horner(c, v))
    return x0 + x, _horner(c, x)
