"""Stable inversion of a first-order linear zero dynamics by exact discretisation.

The zero dynamics left by a coupling damper (relative degree 3) is

    xi' = alpha xi + beta(t),   alpha < 0 (constant),

forced by ``beta`` known at the samples together with ``beta'`` and ``beta''``. Started at rest
(``xi(t_0) = -beta(t_0) / alpha``, i.e. ``xi' = 0``), it is integrated forward in terms of the
deviation from the quasi-static solution, ``delta = xi + beta / alpha``:

    delta' = alpha delta + beta' / alpha,   delta(t_0) = 0,

and ``xi'' = alpha^2 eps`` is taken from the second deviation ``eps = delta + beta' / alpha^2``,
``eps' = alpha eps + beta'' / alpha^2`` (no cancellation for fast zero dynamics).
"From rest" means ``xi'(t_0) = 0``, i.e. ``delta(t_0) = 0``, ``eps(t_0) = beta'(t_0) / alpha^2``.
On each sample interval ``beta`` is replaced by its quintic Hermite interpolant (matching
``beta, beta', beta''`` at both ends; interpolation error O(h^6)), whose derivative is then
integrated exactly against ``exp(alpha (h - tau))`` with the phi-functions of exponential
integrators. There is no step-size or stiffness restriction: ``alpha h`` may be arbitrarily large.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["phi_functions", "integrate_zero_dynamics", "linear_recurrence", "hermite_refine", "quintic_midpoint",
           "substeps_needed"]

_SERIES_TERMS = 40      # Taylor terms of phi_j for |z| < 2: remainder below 2**40 / 40! ~ 1e-36
_SERIES_RADIUS = 2.0


def phi_functions(z, j_max: int) -> np.ndarray:
    """``phi_0(z) .. phi_j_max(z)`` with ``phi_j(z) = sum_m z^m / (m + j)!`` (array, leading axis j).

    Taylor series for ``|z| < 2`` (no cancellation), the recurrence
    ``phi_j = (phi_{j-1} - 1/(j-1)!) / z`` otherwise (its error grows at most like
    ``j! / |z|^j``, below 1e-13 for ``j <= 6`` at ``|z| >= 2``).
    """
    z = np.asarray(z, dtype=float)
    out = np.empty((j_max + 1,) + z.shape)
    small = np.abs(z) < _SERIES_RADIUS
    zs = z[small]
    for j in range(j_max + 1):
        acc = np.zeros_like(zs)
        for m in reversed(range(_SERIES_TERMS)):        # Horner: sum_m z^m / (m + j)!
            acc = acc * zs + 1.0 / math.factorial(m + j)
        out[j][small] = acc
    zl = z[~small]
    phi = np.exp(zl)
    out[0][~small] = phi
    for j in range(1, j_max + 1):
        phi = (phi - 1.0 / math.factorial(j - 1)) / zl
        out[j][~small] = phi
    return out


def _quintic_coefficients(h, beta, dbeta, ddbeta):
    """Coefficients ``c_0..c_5`` (local time ``tau`` in [0, h]) of the quintic Hermite interpolant
    matching ``beta, beta', beta''`` at both ends of every interval."""
    c0, c1, c2 = beta[:-1], dbeta[:-1], 0.5 * ddbeta[:-1]
    d0 = beta[1:] - (c0 + h * (c1 + h * c2))
    d1 = (dbeta[1:] - (c1 + 2.0 * h * c2)) * h
    d2 = (ddbeta[1:] - 2.0 * c2) * h * h
    c3 = (10.0 * d0 - 4.0 * d1 + 0.5 * d2) / h ** 3
    c4 = (-15.0 * d0 + 7.0 * d1 - d2) / h ** 4
    c5 = (6.0 * d0 - 3.0 * d1 + 0.5 * d2) / h ** 5
    return c0, c1, c2, c3, c4, c5


def quintic_midpoint(t, beta, dbeta, ddbeta) -> np.ndarray:
    """Quintic Hermite interpolant of ``beta`` at the interval midpoints, (N-1,)."""
    h = np.diff(np.asarray(t, dtype=float))
    coeffs = _quintic_coefficients(h, *(np.asarray(a, dtype=float) for a in (beta, dbeta, ddbeta)))
    return sum(c * (0.5 * h) ** k for k, c in enumerate(coeffs))


def hermite_refine(t, jet, substeps: int) -> tuple[np.ndarray, np.ndarray]:
    """Refine a sampled trajectory by two-point Hermite interpolation of its full jet.

    On each interval the polynomial of degree ``2 n - 1`` matching all ``n`` given derivatives
    (orders ``0..n-1``) at both ends is evaluated at ``substeps`` equal sub-intervals. For
    ``n = 5`` that is degree 9: exact for the paper-eq.-8 polynomials with ``r <= 4``, and
    O(h^10) otherwise.

    Parameters
    ----------
    t : (N,) array
        Strictly increasing sample times, s.
    jet : (n, N) array
        The trajectory and its derivatives of orders ``0..n-1``.
    substeps : int
        Sub-intervals per interval (>= 1).

    Returns
    -------
    t_fine : ((N-1) substeps + 1,) array
    jet_fine : (n, (N-1) substeps + 1) array
        The given samples are reproduced exactly at ``t_fine[::substeps]``.
    """
    t = np.asarray(t, dtype=float)
    jet = np.asarray(jet, dtype=float)
    n = jet.shape[0]
    h = np.diff(t)
    deg = 2 * n - 1
    # a_k (local s = tau / h in [0, 1]): a_k = y^(k)(0) h^k / k! for k < n; the rest solve the
    # right-end conditions sum_k k!/(k-d)! a_k = h^d y^(d)(1), d = 0..n-1
    scale = h[None, :] ** np.arange(n)[:, None]
    left = jet[:, :-1] * scale / np.array([math.factorial(k) for k in range(n)])[:, None]
    right = jet[:, 1:] * scale
    lower = np.array([[math.perm(k, d) for k in range(n)] for d in range(n)], dtype=float)
    upper = np.array([[math.perm(k, d) for k in range(n, deg + 1)] for d in range(n)], dtype=float)
    a = np.vstack([left, np.linalg.solve(upper, right - lower @ left)])      # (2n, N-1)
    s = np.arange(substeps) / substeps
    out = np.empty((n, h.size, substeps))
    for d in range(n):
        acc = np.zeros((h.size, substeps))
        for k in range(deg, d - 1, -1):                       # Horner in s
            acc = acc * s[None, :] + (math.perm(k, d) * a[k])[:, None]
        out[d] = acc / h[:, None] ** d
    t_fine = (t[:-1, None] + h[:, None] * s[None, :]).ravel()
    jet_fine = np.concatenate([out.reshape(n, -1), jet[:, -1:]], axis=1)
    jet_fine[:, ::substeps] = jet                               # exact at the samples
    t_fine = np.concatenate([t_fine, t[-1:]])
    t_fine[::substeps] = t
    return t_fine, jet_fine


def substeps_needed(error: float, tolerance: float, limit: int = 256) -> int:
    """Sub-intervals that bring an O(h^6) interpolation ``error`` below ``tolerance``."""
    if not np.isfinite(error):
        raise ValueError("the zero-dynamics forcing is not finite")
    if error <= tolerance:
        return 1
    return int(min(limit, math.ceil(1.1 * (error / tolerance) ** (1.0 / 6.0))))


def linear_recurrence(a, f, x0: float) -> np.ndarray:
    """``x_0 = x0``, ``x_{k+1} = a_k x_k + f_k``: the ``N + 1`` values for ``a``, ``f`` of length ``N``.

    A prefix scan (Hillis-Steele) of the affine maps ``x -> a_k x + f_k`` in ``ceil(log2 N)``
    vectorised passes instead of ``N`` sequential steps; for ``|a_k| <= 1`` (a stable
    recurrence) it agrees with the sequential one to a few units of rounding times ``log2 N``.
    """
    A = np.array(a, dtype=float)
    B = np.array(f, dtype=float)
    n, d = A.size, 1
    while d < n:
        B[d:] = A[d:] * B[:-d] + B[d:]            # the right sides read the values before this pass
        A[d:] = A[d:] * A[:-d]
        d *= 2
    return np.concatenate([[float(x0)], A * float(x0) + B])


def integrate_zero_dynamics(t, alpha: float, beta, dbeta, ddbeta):
    """Integrate ``xi' = alpha xi + beta(t)`` from rest along the samples ``t``.

    Parameters
    ----------
    t : (N,) array
        Strictly increasing sample times, s.
    alpha : float
        Zero-dynamics eigenvalue, 1/s; must be negative (stable).
    beta, dbeta, ddbeta : (N,) arrays
        Forcing and its first two time derivatives at the samples.

    Returns
    -------
    xi, dxi, ddxi : (N,) arrays
        The zero-dynamics state and its first two time derivatives at the samples.

    Raises
    ------
    ValueError
        If ``alpha`` is not negative (forward integration would not be a stable inversion).
    """
    if not (np.isfinite(alpha) and alpha < 0):
        raise ValueError(f"zero dynamics must be stable (alpha < 0), got alpha = {alpha}")
    t = np.asarray(t, dtype=float)
    beta, dbeta, ddbeta = (np.asarray(a, dtype=float) for a in (beta, dbeta, ddbeta))
    h = np.diff(t)
    c0, c1, c2, c3, c4, c5 = _quintic_coefficients(h, beta, dbeta, ddbeta)
    z = alpha * h
    phi = phi_functions(z, 5)
    coeffs = (c1, c2, c3, c4, c5)
    # delta' = alpha delta + P'/alpha: int_0^h exp(alpha (h - tau)) P'(tau) dtau / alpha
    forced_delta = sum(c * math.factorial(k) * h ** k * phi[k]
                       for k, c in zip(range(1, 6), coeffs)) / alpha
    # eps = delta + P'/alpha^2 obeys eps' = alpha eps + P''/alpha^2
    forced_eps = sum(c * math.factorial(k) * h ** (k - 1) * phi[k - 1]
                     for k, c in zip(range(2, 6), coeffs[1:])) / alpha ** 2
    delta = linear_recurrence(phi[0], forced_delta, 0.0)
    eps = linear_recurrence(phi[0], forced_eps, float(dbeta[0]) / alpha ** 2)
    # each derivative from the form without cancellation: xi = -beta/alpha + delta,
    # xi' = alpha delta, xi'' = alpha^2 delta + beta' = alpha^2 eps
    xi = -beta / alpha + delta
    dxi = alpha * delta
    ddxi = alpha * alpha * eps
    return xi, dxi, ddxi
