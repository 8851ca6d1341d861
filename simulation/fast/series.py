"""Trigonometric series in the bridge angle A (the fits of the identified quantities) and the exact
zero-order-hold sampling of a second-order system (the fast engine's integrator)."""
from __future__ import annotations

import numpy as np
import scipy.linalg

__all__ = ["trig_basis", "fit_trig", "trig_value", "trig_derivative", "zoh_sampled"]


def trig_basis(a, harmonics: int) -> np.ndarray:
    """``[1, cos a, sin a, ..., cos H a, sin H a]`` for each angle of ``a`` (rad): (len(a), 2H+1)."""
    a = np.atleast_1d(np.asarray(a, float))
    cols = [np.ones_like(a)]
    for k in range(1, harmonics + 1):
        cols += [np.cos(k * a), np.sin(k * a)]
    return np.stack(cols, axis=1)


def fit_trig(a, values, harmonics: int) -> np.ndarray:
    """Least-squares trigonometric series of ``values`` (n_a, ...) over the angles ``a`` (n_a,):
    coefficients (2H+1, ...)."""
    Bm = trig_basis(a, harmonics)
    v = np.asarray(values, float)
    flat = v.reshape(v.shape[0], -1)
    coef, *_ = np.linalg.lstsq(Bm, flat, rcond=None)
    return coef.reshape((Bm.shape[1],) + v.shape[1:])


def trig_value(coef, a) -> np.ndarray:
    """Value of a series ``coef`` (2H+1, ...) at one angle ``a``."""
    H = (coef.shape[0] - 1) // 2
    return np.tensordot(trig_basis(a, H)[0], coef, axes=1)


def trig_derivative(coef) -> np.ndarray:
    """The series of the derivative with respect to A of the series ``coef`` (2H+1, ...):
    ``d/dA (c_k cos kA + s_k sin kA) = k s_k cos kA - k c_k sin kA``."""
    coef = np.asarray(coef, float)
    out = np.zeros_like(coef)
    for k in range(1, (coef.shape[0] - 1) // 2 + 1):
        out[2 * k - 1] = k * coef[2 * k]
        out[2 * k] = -k * coef[2 * k - 1]
    return out


def zoh_sampled(M, K, D, Bu, h):
    """Exact ZOH over ``h`` of ``M w'' + D w' + K w = Bu u + f``: Phi, Gamma_u, Gamma_f (f in w)."""
    n = M.shape[0]
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ K, -Mi @ D]])
    Bin = np.vstack([np.zeros((n, Bu.shape[1] + n)), Mi @ np.hstack([Bu, np.eye(n)])])
    m = Bin.shape[1]
    aug = np.zeros((2 * n + m, 2 * n + m))
    aug[:2 * n, :2 * n] = A * h
    aug[:2 * n, 2 * n:] = Bin * h
    E = scipy.linalg.expm(aug)
    return E[:2 * n, :2 * n], E[:2 * n, 2 * n:2 * n + Bu.shape[1]], E[:2 * n, 2 * n + Bu.shape[1]:]
