"""What the metrics of :mod:`.metrics` and :mod:`.margins` share: their records' base (a frozen
dataclass whose fields are numbers, ``as_dict`` giving floats) and the checked arrays of a
frequency response."""
from __future__ import annotations

from dataclasses import asdict

import numpy as np

from .._util.undefined import Undefined

__all__ = ["FloatRecord", "frf_arrays"]


class FloatRecord:
    """Base of the metric records whose fields are all numbers: ``as_dict`` gives floats."""

    def as_dict(self) -> dict[str, float]:
        """Field name -> float (a declared :class:`~feeddrive._util.undefined.Undefined` kept as it is)."""
        return {k: v if isinstance(v, Undefined) else float(v) for k, v in asdict(self).items()}


def frf_arrays(f, H, name="H"):
    """``(f, H)`` as float and complex arrays, the lines at f <= 0, non-finite or zero values left
    out; a ValueError if fewer than 2 remain or ``f`` is not increasing."""
    f = np.asarray(f, float)
    H = np.asarray(H, complex)
    if f.ndim != 1 or f.size < 2:
        raise ValueError(f"f must be a 1-D array of at least 2 frequencies in Hz, got shape {f.shape}")
    if H.shape != f.shape:
        raise ValueError(f"{name} must have the shape of f {f.shape}, got {H.shape}")
    keep = (f > 0) & np.isfinite(f) & np.isfinite(H) & (H != 0)
    f, H = f[keep], H[keep]
    if f.size < 2:
        raise ValueError(f"{name} needs at least 2 finite, nonzero values at f > 0 Hz")
    if np.any(np.diff(f) <= 0):
        raise ValueError("f must be strictly increasing")
    return f, H
