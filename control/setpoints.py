"""Setpoint description and the NC interpolator.

:class:`AxisSetpoints` describes what one axis is told to do: a position trajectory (load units,
m or rad) as a callable ``t -> x``, arrays ``(t, x)`` or a constant, the kind of feedforward
("standard", "exact", "none"), the exact feedforward arrays and the time alignment. Every drive
of the axis is fed from it (gantry: the guide axis' interpolator feeds all members).

:class:`Interpolator` samples the trajectory at the interpolator cycle (as the NC's path
interpolator does) and fine-interpolates (linear or cubic spline) to any time, in particular the
position cycle. Outside the sampled span it holds the first / last sample.

Trajectories from :mod:`feeddrive.flatness.trajectory` plug in directly, e.g.
``AxisSetpoints("Y", position=lambda t: rest_to_rest(4, t, 0.1, 0.5, 0.0, 0.05)[0])``; callables
returning derivative rows ``(k, N)`` are accepted (row 0 is used).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from scipy.interpolate import CubicSpline

from .errors import ControlConfigError, check_nonnegative, check_positive

__all__ = ["AxisSetpoints", "ExactFeedforward", "FeedforwardTiming", "Interpolator", "sample_trajectory"]


def sample_trajectory(trajectory, t: np.ndarray, owner: str = "setpoints") -> np.ndarray:
    """Values of ``trajectory`` at the times ``t`` (s).

    ``trajectory``: a number (constant), a callable ``t -> x`` (vectorised or scalar; a 2-D
    result is taken as derivative rows and row 0 is used), or a pair ``(t_s, x_s)`` of arrays
    (linear interpolation, held outside; ``x_s`` 2-D: row 0).
    """
    t = np.asarray(t, dtype=float)
    if isinstance(trajectory, (int, float, np.floating, np.integer)) and not isinstance(trajectory, bool):
        return np.full(t.shape, float(trajectory))
    if callable(trajectory):
        try:
            y = np.asarray(trajectory(t), dtype=float)
        except Exception:  # a scalar-only callable
            y = None
        if y is not None and y.ndim == 2 and y.shape[1] == t.size:
            y = y[0]
        if y is None or y.shape != t.shape:
            y = np.array([float(np.ravel(np.asarray(trajectory(float(ti)), dtype=float))[0]) for ti in t])
        if not np.all(np.isfinite(y)):
            raise ControlConfigError(owner, "position", "the trajectory returned non-finite values")
        return y
    if isinstance(trajectory, (tuple, list)) and len(trajectory) == 2:
        ts = np.asarray(trajectory[0], dtype=float)
        xs = np.asarray(trajectory[1], dtype=float)
        if xs.ndim == 2:
            xs = xs[0]
        if ts.ndim != 1 or ts.shape != xs.shape or ts.size < 2:
            raise ControlConfigError(owner, "position", f"expected arrays (t, x) of equal length >= 2, got shapes "
                                                        f"{ts.shape} and {xs.shape}")
        if np.any(np.diff(ts) <= 0):
            raise ControlConfigError(owner, "position", "expected strictly increasing times")
        return np.interp(t, ts, xs)
    raise ControlConfigError(owner, "position", f"expected a number, a callable t -> x or arrays (t, x), "
                                                f"got {type(trajectory).__name__}")


class Interpolator:
    """NC interpolator: samples at ``cycle``, fine-interpolates ``"linear"`` or ``"cubic"``.

    Parameters
    ----------
    trajectory
        See :func:`sample_trajectory`.
    cycle : float
        Interpolator cycle, s.
    span : (float, float)
        Time span to sample (s); the grid is aligned to multiples of ``cycle``.
    method : {"cubic", "linear"}
        Fine interpolation (cubic: not-a-knot spline through the samples).
    """

    def __init__(self, trajectory, cycle: float, span: tuple[float, float], method: str = "cubic",
                 owner: str = "setpoints"):
        cycle = check_positive(owner, "interpolator_cycle", cycle)
        if method not in ("cubic", "linear"):
            raise ControlConfigError(owner, "interpolation", f"expected 'cubic' or 'linear', got {method!r}")
        lo = math.floor(span[0] / cycle) * cycle
        n = int(math.ceil((span[1] - lo) / cycle)) + 1
        self.grid = lo + cycle * np.arange(max(n, 4))
        self.samples = sample_trajectory(trajectory, self.grid, owner)
        self.method = method
        self._spline = CubicSpline(self.grid, self.samples) if method == "cubic" else None

    def __call__(self, t) -> np.ndarray:
        """Fine-interpolated position at ``t`` (s); held outside the sampled span."""
        t = np.clip(np.asarray(t, dtype=float), self.grid[0], self.grid[-1])
        if self._spline is None:
            return np.interp(t, self.grid, self.samples)
        return self._spline(t)

    def derivatives(self, t, h: float) -> tuple[np.ndarray, np.ndarray]:
        """Speed and acceleration at ``t`` by central differences of step ``h`` (s).

        ``v = (x(t + h/2) - x(t - h/2)) / h``, ``a = (x(t + h) - 2 x(t) + x(t - h)) / h^2``: the
        NC's differentiation of its fine setpoints (``h`` = position cycle), without lag.
        """
        t = np.asarray(t, dtype=float)
        v = (self(t + 0.5 * h) - self(t - 0.5 * h)) / h
        a = (self(t + h) - 2.0 * self(t) + self(t - h)) / (h * h)
        return v, a


@dataclass(frozen=True)
class FeedforwardTiming:
    """Time alignment of one axis' setpoints (s), see :func:`feeddrive.control.feedforward.default_timing`.

    With the setpoint time ``tau = t - setpoint_delay * T_p`` of a position tick ``t``, the drive
    gets ``x_set = x(tau - position_delay)``, the speed feedforward from ``tau + speed_advance``
    and the torque feedforward from ``tau + torque_advance``.
    """
    position_delay: float = 0.0
    speed_advance: float = 0.0
    torque_advance: float = 0.0

    def __post_init__(self):
        check_nonnegative("FeedforwardTiming", "position_delay", self.position_delay)
        for key in ("speed_advance", "torque_advance"):
            v = getattr(self, key)
            if not math.isfinite(v):
                raise ControlConfigError("FeedforwardTiming", key, f"expected a finite number, got {v!r}")


@dataclass(frozen=True)
class ExactFeedforward:
    """Per-drive setpoints from the exact (flatness) feedforward on a time grid.

    Parameters
    ----------
    t : (N,) array
        Strictly increasing times, s (at least as fine as the position cycle).
    position : mapping drive -> (N,) array
        Position setpoint in the drive's position-feedback units, load side (m or rad): the flat
        output for a direct measuring system, motor angle / motor_per_load for a motor encoder.
        Not needed for sub drives.
    speed : mapping drive -> (N,) array
        Motor speed feedforward, rad/s. Not needed for sub drives.
    torque : mapping drive -> (N,) array
        Motor torque feedforward, N m, without the main-sub tension (the coupling adds it).

    Build it from :meth:`feeddrive.flatness.YAModel.feedforward` output with
    :func:`feeddrive.control.feedforward.exact_feedforward`.
    """
    t: Any
    position: Mapping[str, Any]
    speed: Mapping[str, Any]
    torque: Mapping[str, Any]

    def __post_init__(self):
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
            raise ControlConfigError("ExactFeedforward", "t", "expected a strictly increasing 1-D array of >= 2 times")
        object.__setattr__(self, "t", t)
        for key in ("position", "speed", "torque"):
            arrays = {}
            for name, a in dict(getattr(self, key)).items():
                a = np.asarray(a, dtype=float)
                if a.shape != t.shape or not np.all(np.isfinite(a)):
                    raise ControlConfigError(f"drive {name!r}", f"exact.{key}",
                                             f"expected {t.size} finite values, got shape {a.shape}")
                arrays[name] = a
            object.__setattr__(self, key, arrays)

    def sample(self, key: str, drive: str, t) -> np.ndarray:
        """Linear interpolation of ``key`` for ``drive`` at ``t`` (held outside the grid)."""
        arrays = getattr(self, key)
        if drive not in arrays:
            raise ControlConfigError(f"drive {drive!r}", f"exact.{key}",
                                     f"missing; given for: {', '.join(arrays) or 'none'}")
        return np.interp(t, self.t, arrays[drive])


@dataclass(frozen=True)
class AxisSetpoints:
    """What one axis is told to do.

    Parameters
    ----------
    axis : {"Y", "A"}
        The axis; every drive of it gets these setpoints.
    position
        Trajectory in load units (m or rad): number, callable ``t -> x`` or arrays ``(t, x)``,
        sampled by the :class:`Interpolator`. Not used with ``feedforward="exact"``: the
        position setpoints then come from ``exact`` (per drive, in its feedback units).
    feedforward : {"standard", "exact", "none"}
        "standard": speed from the setpoint derivative, torque from the rigid inertia estimate
        (:mod:`feeddrive.control.feedforward`); "exact": the per-drive arrays of ``exact``;
        "none": position setpoint only.
    exact : ExactFeedforward, optional
        Required with ``feedforward="exact"``.
    interpolation : {"cubic", "linear"}
        Fine interpolation from the interpolator to the position cycle.
    timing : {"aligned", "none"} or FeedforwardTiming
        Time alignment: ``"aligned"`` (default) the delay-aware alignment
        :func:`~feeddrive.control.feedforward.default_timing` of the axis' guide drive;
        ``"none"`` position, speed and torque setpoints of one instant reach the drive together;
        or explicit advances and delays.
    """
    axis: str
    position: Any = 0.0
    feedforward: str = "standard"
    exact: ExactFeedforward | None = None
    interpolation: str = "cubic"
    timing: FeedforwardTiming | str = "aligned"

    def __post_init__(self):
        o = f"setpoints of axis {self.axis!r}"
        if not isinstance(self.timing, FeedforwardTiming) and self.timing not in ("aligned", "none"):
            raise ControlConfigError(o, "timing", f"expected 'aligned', 'none' or a FeedforwardTiming, got {self.timing!r}")
        if self.axis not in ("Y", "A"):
            raise ControlConfigError("setpoints", "axis", f"expected 'Y' or 'A', got {self.axis!r}")
        if self.feedforward not in ("standard", "exact", "none"):
            raise ControlConfigError(o, "feedforward", f"expected 'standard', 'exact' or 'none', got {self.feedforward!r}")
        if self.feedforward == "exact" and self.exact is None:
            raise ControlConfigError(o, "exact", "required with feedforward='exact'")
        if self.interpolation not in ("cubic", "linear"):
            raise ControlConfigError(o, "interpolation", f"expected 'cubic' or 'linear', got {self.interpolation!r}")
