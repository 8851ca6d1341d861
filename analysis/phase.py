"""Phase of a frequency response: wrapping to one turn and unwrapping along frequency.

One home for both, used by the loop metrics (:mod:`feeddrive.analysis.metrics`), the FRF
estimates and results and the comparison with measured FRFs (:mod:`feeddrive.studies`):

* :func:`wrap_phase_deg`: an angle in degrees wrapped to (-180, 180];
* :func:`unwrap_finite`: a phase unwrapped along frequency (the last axis) over the finite
  entries only, so that a missing line (NaN: a bin without excitation, an unusable estimate)
  neither breaks the unwrapping nor is filled in.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["wrap_phase_deg", "unwrap_finite"]


def wrap_phase_deg(x: ArrayLike) -> np.ndarray:
    """Angles in degrees wrapped to (-180, 180] (180 stays 180, -180 becomes 180)."""
    return 180.0 - np.mod(180.0 - np.asarray(x, float), 360.0)


def unwrap_finite(phase: ArrayLike, period: float = 2.0 * np.pi) -> np.ndarray:
    """``phase`` unwrapped along its last axis over the finite entries only (``np.unwrap`` with
    ``period``: 2 pi for radians, 360 for degrees); non-finite entries stay as they are."""
    out = np.array(phase, float, copy=True, ndmin=1)
    if out.ndim == 1 and np.isfinite(out).all():   # the common case: one row, every entry finite
        return np.unwrap(out, period=period) if np.ndim(phase) else out[0]
    for row in out.reshape(-1, out.shape[-1]):
        ok = np.isfinite(row)
        row[ok] = np.unwrap(row[ok], period=period)
    return out.reshape(np.shape(phase)) if np.ndim(phase) else out[0]
