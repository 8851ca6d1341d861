"""Exceptions and argument checks of :mod:`feeddrive.control`.

Every check names the drive (or coupling) and the key, e.g.
``ValueError("drive 'Y1': K_pn: expected > 0, got -1")``.
"""
from __future__ import annotations

import math

__all__ = ["ControlConfigError", "SynchronismError", "check_positive", "check_nonnegative",
           "check_unit", "check_count", "check_ratio"]


class ControlConfigError(ValueError):
    """Invalid controller settings; the message names the owner (drive, coupling) and the key."""

    def __init__(self, owner: str, key: str, problem: str):
        self.owner, self.key, self.problem = owner, key, problem
        super().__init__(f"{owner}: {key}: {problem}")


class SynchronismError(RuntimeError):
    """The synchronism difference of a gantry group exceeded its limit (a real machine stops).

    Attributes
    ----------
    group : str
        Gantry group name.
    guide, axis : str
        Guide drive and the synchronised drive that deviated.
    t : float
        Time of the trip, s.
    difference, limit : float
        Synchronism difference (axis - guide, load units m or rad) and its limit.
    """

    def __init__(self, group: str, guide: str, axis: str, t: float, difference: float, limit: float):
        self.group, self.guide, self.axis = group, guide, axis
        self.t, self.difference, self.limit = t, difference, limit
        super().__init__(
            f"gantry group {group!r}: synchronism difference of {axis!r} to guide {guide!r} is "
            f"{difference:.6g} at t = {t:.6g} s, beyond the limit {limit:.6g}")


def _finite(owner: str, key: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ControlConfigError(owner, key, f"expected a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ControlConfigError(owner, key, f"expected a finite number, got {value!r}")
    return v


def check_positive(owner: str, key: str, value) -> float:
    """``value`` as float, > 0, else :class:`ControlConfigError`."""
    v = _finite(owner, key, value)
    if v <= 0.0:
        raise ControlConfigError(owner, key, f"expected > 0, got {value!r}")
    return v


def check_nonnegative(owner: str, key: str, value) -> float:
    """``value`` as float, >= 0, else :class:`ControlConfigError`."""
    v = _finite(owner, key, value)
    if v < 0.0:
        raise ControlConfigError(owner, key, f"expected >= 0, got {value!r}")
    return v


def check_unit(owner: str, key: str, value) -> float:
    """``value`` as float in [0, 1], else :class:`ControlConfigError`."""
    v = _finite(owner, key, value)
    if not 0.0 <= v <= 1.0:
        raise ControlConfigError(owner, key, f"expected within [0, 1], got {value!r}")
    return v


def check_count(owner: str, key: str, value) -> int:
    """``value`` as a non-negative int (whole samples), else :class:`ControlConfigError`."""
    try:
        whole = not isinstance(value, bool) and float(value).is_integer() and value >= 0
    except (TypeError, ValueError):
        whole = False
    if not whole:
        raise ControlConfigError(owner, key, f"expected a whole number of samples >= 0, got {value!r}")
    return int(value)


def check_ratio(owner: str, key: str, slow: float, fast: float, fast_key: str) -> int:
    """Whole-number ratio ``slow / fast`` (>= 1), else :class:`ControlConfigError`."""
    slow = check_positive(owner, key, slow)
    r = slow / fast
    n = round(r)
    if n < 1 or abs(r - n) > 1e-9 * r:
        raise ControlConfigError(owner, key, f"expected a whole multiple (>= 1) of {fast_key} = {fast!r} s, "
                                             f"got {slow!r} s (ratio {r:.6g})")
    return int(n)
