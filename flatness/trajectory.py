"""Rest-to-rest setpoint trajectories: polynomials of paper eq. 8 and jerk-limited s-curves.

All functions return an array of shape ``(n_derivs + 1, N)`` whose rows are the derivative
orders ``0..n_derivs`` (position, velocity, acceleration, jerk, ...) on the time grid ``t``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

__all__ = ["rest_to_rest_coefficients", "rest_to_rest", "blended_trapezoid", "blended_trapezoid_factors",
           "SCurve", "scurve", "synchronize"]


def _check_time_grid(t) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"t must be a non-empty 1-D array, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError("t must be finite")
    return t


def _check_finite(name: str, value) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    return value


def _check_positive(name: str, value) -> float:
    value = _check_finite(name, value)
    if value <= 0:
        raise ValueError(f"{name} must be positive, got {value}")
    return value


def rest_to_rest_coefficients(r: int) -> list[Fraction]:
    """Exact coefficients ``gamma_i``, ``i = r+1 .. 2r+1``, of paper eq. 8.

    The polynomial ``p(tau) = sum_i gamma_i tau^i`` satisfies ``p(0) = 0``, ``p(1) = 1`` and
    ``p^(k)(0) = p^(k)(1) = 0`` for ``k = 1..r``. Closed form (the ``r``-th smoothstep):
    ``gamma_{r+1+k} = (-1)^k (2r+1)! / (r! k! (r-k)! (r+1+k))``, ``k = 0..r``.
    """
    if isinstance(r, bool) or not isinstance(r, (int, np.integer)) or r < 1:
        raise ValueError(f"r must be an integer >= 1, got {r!r}")
    r = int(r)
    return [Fraction((-1) ** k * math.factorial(2 * r + 1),
                     math.factorial(r) * math.factorial(k) * math.factorial(r - k) * (r + 1 + k))
            for k in range(r + 1)]


def rest_to_rest(r: int, t, t_S: float, t_E: float, y_S: float, y_E: float,
                 n_derivs: int | None = None) -> np.ndarray:
    """Polynomial rest-to-rest trajectory of degree ``2r+1`` (paper eq. 8) and its derivatives.

    Parameters
    ----------
    r : int
        Number of vanishing derivatives at both ends (the relative degree), ``r >= 1``.
    t : (N,) array
        Time grid, s.
    t_S, t_E : float
        Start and end time, s, ``t_E > t_S``.
    y_S, y_E : float
        Start and end value (m or rad).
    n_derivs : int, optional
        Highest derivative order returned; default ``max(r, 4)``.

    Returns
    -------
    (n_derivs + 1, N) ndarray
        Rows are derivative orders ``0..n_derivs`` (units of ``y`` per s^k). Constant ``y_S``
        before ``t_S`` and ``y_E`` after ``t_E`` (all derivatives zero there).
    """
    gammas = rest_to_rest_coefficients(r)
    t = _check_time_grid(t)
    t_S, t_E = _check_finite("t_S", t_S), _check_finite("t_E", t_E)
    y_S, y_E = _check_finite("y_S", y_S), _check_finite("y_E", y_E)
    if t_E <= t_S:
        raise ValueError(f"t_E must be greater than t_S, got t_S = {t_S}, t_E = {t_E}")
    if n_derivs is None:
        n_derivs = max(int(r), 4)
    if isinstance(n_derivs, bool) or not isinstance(n_derivs, (int, np.integer)) or n_derivs < 0:
        raise ValueError(f"n_derivs must be a non-negative integer, got {n_derivs!r}")
    t_T = t_E - t_S
    tau = np.clip((t - t_S) / t_T, 0.0, 1.0)
    inside = (t > t_S) & (t < t_E)
    # p(tau) = 1 - p(1 - tau) (point symmetry): evaluate the second half from the end, so both
    # ends are computed from small arguments without cancellation and y(t_E) = y_E exactly
    second = tau > 0.5
    sigma = np.where(second, 1.0 - tau, tau)
    powers = list(range(r + 1, 2 * r + 2))
    out = np.zeros((n_derivs + 1, t.size))
    for k in range(n_derivs + 1):
        # d^k/dtau^k sum_i gamma_i tau^i = sum_{i >= k} gamma_i i!/(i-k)! tau^(i-k); exponents are
        # consecutive, so Horner runs from the highest down to e_min and multiplies by tau^e_min
        terms = [(i - k, float(g * math.perm(i, k))) for g, i in zip(gammas, powers) if i >= k]
        acc = np.zeros_like(sigma)
        for _, c in reversed(terms):
            acc = acc * sigma + c
        e_min = terms[0][0] if terms else 0
        values = acc * sigma ** e_min
        if k == 0:
            moved = np.where(second, y_E - (y_E - y_S) * values, y_S + (y_E - y_S) * values)
            out[0] = np.where(t <= t_S, y_S, np.where(t >= t_E, y_E, moved))
        else:
            # d^k/dtau^k [1 - p(1 - tau)] = (-1)^(k+1) p^(k)(1 - tau)
            signed = np.where(second, (-1.0) ** (k + 1) * values, values)
            out[k] = np.where(inside, (y_E - y_S) * signed / t_T ** k, 0.0)
    return out


#: Order of the blends of :func:`blended_trapezoid`: each is the smoothstep of paper eq. 8 with
#: this r (degree 2r + 1), so the acceleration is C^r and the position C^(r+2).
BLEND_ORDER = 2


def _blended_trapezoid_pieces(ramp: float, blend_order: int = BLEND_ORDER):
    """The acceleration of :func:`blended_trapezoid` on normalised time (a ``PPoly`` of degree 5)
    and its double antiderivative (the position, not yet scaled to the move)."""
    from numpy.polynomial import Polynomial
    from scipy.interpolate import PPoly

    ramp = _check_positive("ramp", ramp)
    if ramp > 0.25:
        raise ValueError(f"ramp must be in (0, 0.25] (a share of the transition time), got {ramp}")
    # C^k step from 0 to 1 on [0, 1]: the smoothstep of paper eq. 8 of order k
    coef = np.zeros(2 * blend_order + 2)
    coef[blend_order + 1:] = [float(g) for g in rest_to_rest_coefficients(blend_order)]
    blend = Polynomial(coef)
    u = Polynomial([0.0, 1.0])
    pieces = [blend(u / ramp), Polynomial([1.0]), 1.0 - 2.0 * blend(u / (2.0 * ramp)), Polynomial([-1.0]),
              -1.0 + blend(u / ramp)]
    deg = 2 * blend_order + 1
    c = np.zeros((deg + 1, len(pieces)))
    for i, piece in enumerate(pieces):
        cc = np.zeros(deg + 1)
        cc[:len(piece.coef)] = piece.coef
        c[:, i] = cc[::-1]
    acc = PPoly(c, [0.0, ramp, 0.5 - ramp, 0.5 + ramp, 1.0 - ramp, 1.0])
    return acc, acc.antiderivative(2)


def blended_trapezoid_factors(ramp: float) -> tuple[float, float, float]:
    """Peak velocity, acceleration and jerk of :func:`blended_trapezoid` per ``d / t_T^k``
    (``d`` the distance; k = 1, 2, 3)."""
    acc, pos = _blended_trapezoid_pieces(ramp)
    scale = 1.0 / float(pos(1.0))
    jerk = acc.derivative()
    # the jerk's extrema: the middle of each blend (the blend's slope peaks there)
    mids = [0.5 * ramp, 0.5, 1.0 - 0.5 * ramp]
    return (float(acc.antiderivative(1)(0.5)) * scale, scale, float(np.max(np.abs(jerk(mids)))) * scale)


def blended_trapezoid(t, t_S: float, t_E: float, y_S: float, y_E: float, ramp: float = 0.1,
                      n_derivs: int = 4) -> np.ndarray:
    """Rest-to-rest move whose acceleration is a trapezoid with smooth blends (and its derivatives).

    The acceleration rises from 0 to its peak over ``ramp * t_T``, holds it, reverses over
    ``2 ramp t_T`` about the middle, holds the negative peak and returns to 0 over the last
    ``ramp t_T``; each blend is the smoothstep of order :data:`BLEND_ORDER` (the quintic
    ``10 x^3 - 15 x^4 + 6 x^5``). The position is then C^4 (as the polynomial of paper eq. 8 with
    r = 4: velocity, acceleration, jerk and snap vanish at both ends, the fifth derivative jumps
    there), and its peak acceleration is :func:`blended_trapezoid_factors` ``[1] d / t_T^2``:
    7.47 at ``ramp = 1/4`` (no plateau), 4.96 at ``ramp = 0.1``, against 9.37 for the polynomial
    and 4, the least any rest-to-rest move of that duration needs (bang-bang).

    Parameters
    ----------
    t : (N,) array
        Time grid, s.
    t_S, t_E : float
        Start and end time, s, ``t_E > t_S``.
    y_S, y_E : float
        Start and end value (m or rad).
    ramp : float
        Duration of each blend from 0 to the peak acceleration, share of ``t_T`` (0 < ramp <= 1/4).
    n_derivs : int
        Highest derivative order returned (at most 7, beyond that the rows are zero).

    Returns
    -------
    (n_derivs + 1, N) ndarray
        Rows are the derivative orders ``0..n_derivs``; constant outside ``[t_S, t_E]``.
    """
    t = _check_time_grid(t)
    t_S, t_E = _check_finite("t_S", t_S), _check_finite("t_E", t_E)
    y_S, y_E = _check_finite("y_S", y_S), _check_finite("y_E", y_E)
    if t_E <= t_S:
        raise ValueError(f"t_E must be greater than t_S, got t_S = {t_S}, t_E = {t_E}")
    if isinstance(n_derivs, bool) or not isinstance(n_derivs, (int, np.integer)) or n_derivs < 0:
        raise ValueError(f"n_derivs must be a non-negative integer, got {n_derivs!r}")
    acc, pos = _blended_trapezoid_pieces(ramp)
    t_T = t_E - t_S
    d = (y_E - y_S) / float(pos(1.0))
    tau = np.clip((t - t_S) / t_T, 0.0, 1.0)
    inside = (t > t_S) & (t < t_E)
    out = np.zeros((n_derivs + 1, t.size))
    out[0] = np.where(t <= t_S, y_S, np.where(t >= t_E, y_E, y_S + d * pos(tau)))
    for k in range(1, n_derivs + 1):
        out[k] = np.where(inside, d * pos.derivative(k)(tau) / t_T ** k, 0.0)
    return out


@dataclass(frozen=True)
class SCurve:
    """Jerk-limited 7-phase rest-to-rest s-curve (trapezoidal acceleration).

    Phases: jerk +j, constant acceleration, jerk -j, cruise, jerk -j, constant deceleration,
    jerk +j. Short moves that do not reach ``v_max`` (no cruise) or ``a_max`` (no constant
    acceleration) are handled. The profile is point-symmetric about its mid-time; the second half
    is evaluated backwards from the end, so the end position is exact.

    Parameters
    ----------
    y_S, y_E : float
        Start and end position (m or rad).
    v_max, a_max, j_max : float
        Velocity, acceleration and jerk limits (> 0; units of y per s, s^2, s^3).
    t_S : float
        Start time, s.
    t_T : float, optional
        Transition time, s. Default (``None``): the shortest one within the limits. A longer
        ``t_T`` stretches the time-optimal profile in time (``v / lam``, ``a / lam^2``,
        ``j / lam^3`` with ``lam = t_T / t_T,min``), so all limits still hold.
    """

    y_S: float
    y_E: float
    v_max: float
    a_max: float
    j_max: float
    t_S: float = 0.0
    t_T: float | None = None

    def __post_init__(self):
        for name in ("y_S", "y_E", "t_S"):
            object.__setattr__(self, name, _check_finite(name, getattr(self, name)))
        for name in ("v_max", "a_max", "j_max"):
            object.__setattr__(self, name, _check_positive(name, getattr(self, name)))
        if self.t_T is not None:
            t_T = _check_finite("t_T", self.t_T)
            t_min = self.minimum_duration
            if t_T < t_min * (1 - 1e-12) or (t_min == 0 and t_T < 0):
                raise ValueError(f"t_T = {t_T} s is shorter than the minimum {t_min} s for these limits")
            object.__setattr__(self, "t_T", t_T)

    # ---- time-optimal profile (unscaled) -------------------------------------------------
    def _optimal(self):
        """Jerk time, constant-acceleration time, cruise time, peak velocity and acceleration."""
        dist = abs(self.y_E - self.y_S)
        v, a, j = self.v_max, self.a_max, self.j_max

        def accel_times(vel):
            if vel * j >= a * a:
                return a / j, vel / a - a / j
            return math.sqrt(vel / j), 0.0

        tj, tc = accel_times(v)
        if v * (2 * tj + tc) <= dist:          # 2 * accelerating distance = v (2 tj + tc)
            return tj, tc, (dist - v * (2 * tj + tc)) / v, v, j * tj
        vp = 0.5 * a * (-a / j + math.sqrt((a / j) ** 2 + 4.0 * dist / a))
        if vp * j < a * a:
            vp = (dist * dist * j / 4.0) ** (1.0 / 3.0)
        tj, tc = accel_times(vp)
        return tj, tc, 0.0, vp, j * tj

    @property
    def minimum_duration(self) -> float:
        """Shortest transition time within the limits, s."""
        tj, tc, tv, _, _ = self._optimal()
        return 4 * tj + 2 * tc + tv

    @property
    def duration(self) -> float:
        """Transition time ``t_T``, s."""
        return self.minimum_duration if self.t_T is None else self.t_T

    @property
    def time_scale(self) -> float:
        """``lam = t_T / t_T,min >= 1`` (1 for the time-optimal profile)."""
        t_min = self.minimum_duration
        return 1.0 if t_min == 0 else self.duration / t_min

    @property
    def phase_durations(self) -> tuple:
        """Durations of the seven phases, s (scaled to ``t_T``)."""
        tj, tc, tv, _, _ = self._optimal()
        lam = self.time_scale
        return tuple(lam * d for d in (tj, tc, tj, tv, tj, tc, tj))

    @property
    def peaks(self) -> dict:
        """Peak ``|velocity|``, ``|acceleration|``, ``|jerk|`` of the (scaled) profile."""
        _, _, _, vp, ap = self._optimal()
        lam = self.time_scale
        jp = self.j_max if vp > 0 else 0.0
        return {"velocity": vp / lam, "acceleration": ap / lam ** 2, "jerk": jp / lam ** 3}

    def with_duration(self, t_T: float) -> "SCurve":
        """The same move stretched to transition time ``t_T`` (>= the minimum)."""
        return SCurve(self.y_S, self.y_E, self.v_max, self.a_max, self.j_max, self.t_S, t_T)

    def _first_half(self, u):
        """Displacement, velocity, acceleration, jerk of the unscaled first half at times ``u``."""
        tj, tc, tv, _, _ = self._optimal()
        jerks = np.array([self.j_max, 0.0, -self.j_max, 0.0])
        durs = np.array([tj, tc, tj, 0.5 * tv])
        starts = np.concatenate([[0.0], np.cumsum(durs)[:-1]])
        state = np.zeros((4, 3))                 # (s, v, a) at each phase start
        for i in range(3):
            s0, v0, a0 = state[i]
            d, jk = durs[i], jerks[i]
            state[i + 1] = (s0 + v0 * d + a0 * d * d / 2 + jk * d ** 3 / 6,
                            v0 + a0 * d + jk * d * d / 2, a0 + jk * d)
        idx = np.clip(np.searchsorted(starts, u, side="right") - 1, 0, 3)
        dt = u - starts[idx]
        s0, v0, a0 = state[idx].T
        jk = jerks[idx]
        return (s0 + dt * (v0 + dt * (a0 / 2 + dt * jk / 6)),
                v0 + dt * (a0 + dt * jk / 2), a0 + dt * jk, jk)

    def evaluate(self, t, n_derivs: int = 4) -> np.ndarray:
        """Position and derivatives ``0..n_derivs`` on the grid ``t``, shape ``(n_derivs+1, N)``.

        Orders above 3 are zero (the jerk is piecewise constant; its jumps are not represented
        as Dirac pulses). Constant ``y_S`` before ``t_S`` and ``y_E`` after ``t_S + t_T``.
        """
        t = _check_time_grid(t)
        if isinstance(n_derivs, bool) or not isinstance(n_derivs, (int, np.integer)) or n_derivs < 0:
            raise ValueError(f"n_derivs must be a non-negative integer, got {n_derivs!r}")
        out = np.zeros((max(n_derivs, 3) + 1, t.size))
        t_min = self.minimum_duration
        if t_min == 0:
            out[0] = self.y_S
            return out[:n_derivs + 1]
        lam = self.time_scale
        sign = 1.0 if self.y_E >= self.y_S else -1.0
        u = np.clip((t - self.t_S) / lam, 0.0, t_min)
        first = u <= 0.5 * t_min
        u_local = np.where(first, u, t_min - u)
        d, v, a, j = self._first_half(u_local)
        out[0] = np.where(first, self.y_S + sign * d, self.y_E - sign * d)
        inside = (u > 0) & (u < t_min)
        out[1] = np.where(inside, sign * v / lam, 0.0)
        out[2] = np.where(inside, np.where(first, sign * a, -sign * a) / lam ** 2, 0.0)
        out[3] = np.where(inside, sign * j / lam ** 3, 0.0)
        return out[:n_derivs + 1]


def scurve(t, y_S, y_E, v_max, a_max, j_max, t_S=0.0, t_T=None, n_derivs: int = 4) -> np.ndarray:
    """Shortcut for ``SCurve(y_S, y_E, v_max, a_max, j_max, t_S, t_T).evaluate(t, n_derivs)``."""
    return SCurve(y_S, y_E, v_max, a_max, j_max, t_S, t_T).evaluate(t, n_derivs)


def synchronize(moves) -> list:
    """Give s-curve moves a common transition time: the slower axes' one.

    Each move is stretched in time (see :class:`SCurve`) to the longest minimum duration, so all
    axes start and stop together and every axis stays within its limits.

    Parameters
    ----------
    moves : sequence of SCurve

    Returns
    -------
    list of SCurve
        With equal ``duration``.
    """
    moves = list(moves)
    if not moves or not all(isinstance(m, SCurve) for m in moves):
        raise ValueError("moves must be a non-empty sequence of SCurve")
    t_T = max(m.minimum_duration for m in moves)
    return [m.with_duration(t_T) for m in moves]
