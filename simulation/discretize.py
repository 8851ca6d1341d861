"""Exact zero-order-hold discretisation of a linear time-invariant system.

For ``x' = A x + B u`` with ``u`` held over a step ``h``:

    x(k+1) = Phi x(k) + Gamma u(k),   Phi = expm(A h),   Gamma = int_0^h expm(A s) ds B,

both read off one matrix exponential of the augmented matrix ``[[A, B], [0, 0]] h`` (exact, for
any eigenvalues, singular ``A`` included).
"""
from __future__ import annotations

import numpy as np
import scipy.linalg

__all__ = ["zoh"]


def zoh(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Phi, Gamma)`` of the zero-order hold over ``h`` (s), C-contiguous (see module docstring)."""
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    n, m = B.shape
    if A.shape != (n, n):
        raise ValueError(f"zoh: A is {A.shape}, B {B.shape}: expected A (n, n) and B (n, m)")
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = A * h
    aug[:n, n:] = B * h
    E = scipy.linalg.expm(aug)
    return np.ascontiguousarray(E[:n, :n]), np.ascontiguousarray(E[:n, n:])
