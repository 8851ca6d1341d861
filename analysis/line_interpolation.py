"""Between the lines of a frequency response: where a curve sampled on frequency lines crosses a
level and where it peaks, on the smooth curve through the neighbouring lines rather than on its
chords, so that a coarse grid (the lines of a measurement, one over the record length apart)
gives the figures of a fine one (:mod:`.metrics`: bandwidths, resonance peaks).

The curves are values ``y`` (dB) over ``lf = log10 f``.
"""
from __future__ import annotations

import numpy as np

__all__ = ["cubic_crossing", "parabolic_peak", "cubic_peak"]


def _real_roots(c: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Real roots of the polynomial ``c`` (highest power first) in ``[lo, hi]``, increasing."""
    r = np.roots(c)
    r = r.real[np.abs(r.imag) <= 1e-9 * max(1.0, hi - lo)]
    return np.sort(r[(r >= lo) & (r <= hi)])


def cubic_crossing(lf: np.ndarray, y: np.ndarray, k: int, level: float) -> float:
    """Where ``y`` (over ``lf = log10 f``) crosses ``level`` between the lines ``k - 1`` and ``k``:
    on the cubic through the lines ``k - 2 .. k + 1`` (the parabola through three at the ends of
    the grid), so that a coarse grid (the lines of a measurement, 1 / record length apart) gives
    the crossing of the smooth curve, not of its chords; linear between the two lines where the
    polynomial does not cross there."""
    frac = (y[k - 1] - level) / (y[k - 1] - y[k])
    linear = lf[k - 1] + frac * (lf[k] - lf[k - 1])
    lo, hi = max(k - 2, 0), min(k + 2, lf.size)
    if hi - lo < 3:
        return float(linear)
    x0 = lf[k - 1]
    c = np.polyfit(lf[lo:hi] - x0, y[lo:hi], hi - lo - 1)
    c[-1] -= level
    roots = _real_roots(c, 0.0, lf[k] - x0)
    return float(x0 + roots[0]) if roots.size else float(linear)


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
    x0 = lf[k]
    c = np.polyfit(lf[idx] - x0, y[idx], 3)
    xs = np.concatenate([_real_roots(np.polyder(c), lf[k - 1] - x0, lf[k + 1] - x0), [0.0]])
    ys = np.polyval(c, xs)
    j = int(np.argmax(ys))
    return float(x0 + xs[j]), float(ys[j])
