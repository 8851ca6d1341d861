"""Clusters of (nearly) repeated eigenvalues and the bases of their eigenspaces.

Where several modes share one eigenvalue, their shapes are not unique: any orthonormal basis of
the eigenspace is an equally valid set of mode shapes, and an eigen-solver returns one that
depends on rounding. What is unique is the eigenspace. This module groups the modes whose
frequencies coincide within a relative tolerance (:func:`frequency_clusters`), correlates two
subspaces by their principal angles (:func:`subspace_mac`), rotates a cluster's basis to match a
reference (:func:`procrustes_rotation`, for following a cluster through a family of models) and
splits it by quadratic forms (:func:`split_by_forms`, for a basis the physics distinguishes: e.g.
the strain energy on one side of the machine).

Rotations act on the coefficients: a basis ``Psi`` of mass-normalised eigenvectors
(``Psi^T M Psi = I``, as :func:`scipy.linalg.eigh` returns them) times an orthogonal (unitary)
``R`` is again a mass-normalised basis of the same eigenspace, whatever the weight used to
correlate shapes.

Tolerance (:data:`CLUSTER_RTOL`, relative on the frequency): an exactly repeated eigenvalue of the
linearised machine comes out split by the accuracy of its stiffness matrix (central differences of
the static residual): about 2e-9 relative on the rigid reference machine (its three A antiphase
modes, over Y and A); its closest distinct modes are 5.6e-3 apart (the two Y drive-train modes
at A = 0; both checked in tests/test_mode_tracking.py). 1e-4 is more than four decades above the
first and a factor 56 below the second.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
import scipy.linalg

__all__ = ["CLUSTER_RTOL", "frequency_clusters", "weighted", "subspace_mac", "procrustes_rotation", "split_by_forms"]

#: relative frequency tolerance within which modes count as one repeated eigenvalue (module docstring)
CLUSTER_RTOL = 1e-4


def frequency_clusters(frequencies_hz: Sequence[float], rtol: float = CLUSTER_RTOL) -> list[list[int]]:
    """Group the modes whose frequencies coincide within ``rtol``.

    Sorted by frequency, two neighbours belong to one cluster when they differ by at most ``rtol``
    times the larger (a chain: a cluster may be wider than ``rtol`` when several modes line up).

    Parameters
    ----------
    frequencies_hz : sequence of float
        Frequencies in any order, Hz (non-negative).
    rtol : float
        Relative tolerance, >= 0 (0: only exactly equal frequencies).

    Returns
    -------
    list of list of int
        Indices into ``frequencies_hz``, every mode in exactly one cluster (singletons included),
        each cluster in ascending frequency, clusters in ascending frequency.
    """
    f = np.asarray(frequencies_hz, float).ravel()
    if not rtol >= 0.0:
        raise ValueError(f"rtol: expected a non-negative number, got {rtol!r}")
    if f.size and not np.all(np.isfinite(f)):
        raise ValueError("frequencies_hz: expected finite values")
    order = np.argsort(f, kind="stable")
    out: list[list[int]] = []
    for i in order:
        if out and abs(f[i] - f[out[-1][-1]]) <= rtol * max(abs(f[i]), abs(f[out[-1][-1]])):
            out[-1].append(int(i))
        else:
            out.append([int(i)])
    return out


def weighted(x: np.ndarray, weight: np.ndarray | None) -> np.ndarray:
    """``W^(1/2) x`` for a symmetric positive semi-definite weight ``W`` (n, n), its diagonal
    (n,), or None (identity): plain inner products of the result are the ``W``-inner products of
    ``x``."""
    x = np.asarray(x)
    if weight is None:
        return x
    w = np.asarray(weight)
    if w.ndim == 1:
        return np.sqrt(np.clip(w, 0.0, None))[:, None] * (x[:, None] if x.ndim == 1 else x)
    lam, V = np.linalg.eigh(0.5 * (w + w.conj().T))
    return V @ (np.sqrt(np.clip(lam, 0.0, None))[:, None] * (V.conj().T @ x))


def subspace_mac(phi: np.ndarray, psi: np.ndarray, weight: np.ndarray | None = None) -> float:
    """Subspace MAC of the column spaces of ``phi`` (n, p) and ``psi`` (n, q): ``cos^2`` of their
    largest principal angle in the ``W``-inner product (:func:`scipy.linalg.subspace_angles`).

    1 when the smaller space lies in the larger; 0 when some direction of the smaller one is
    ``W``-orthogonal to the other space. For single vectors it is the MAC.
    """
    a = weighted(phi, weight)
    b = weighted(psi, weight)
    a = a[:, None] if a.ndim == 1 else a
    b = b[:, None] if b.ndim == 1 else b
    theta = scipy.linalg.subspace_angles(a, b)
    return float(np.clip(np.cos(np.max(theta)) ** 2, 0.0, 1.0)) if theta.size else 1.0


def procrustes_rotation(basis: np.ndarray, target: np.ndarray, weight: np.ndarray | None = None) -> np.ndarray:
    """The orthogonal (unitary) ``R`` (k, k) for which ``basis @ R`` matches ``target`` best.

    Maximises ``sum_j Re <(basis R)_j, t_j>_W`` over orthogonal ``R`` (the orthogonal Procrustes
    problem; ``t_j`` the columns of ``target`` scaled to unit ``W``-norm, signs kept): with the SVD
    ``basis^H W target = U S V^H``, ``R = U V^H``. With fewer targets than basis vectors
    (``t < k``) the first ``t`` columns of ``R`` match them and the remaining ones span the rest
    of the space (the left singular vectors beyond ``t``).

    Parameters
    ----------
    basis : ndarray (n, k)
        A basis of the space (columns), e.g. mass-normalised eigenvectors of one eigenvalue.
    target : ndarray (n, t), t <= k
        The shapes to match (e.g. the same modes at a neighbouring pose).
    weight : ndarray (n, n) or (n,), optional
        The inner product's weight ``W`` (default identity).

    Returns
    -------
    ndarray (k, k)
        Unitary; real for real input.
    """
    B = np.asarray(basis)
    T = np.asarray(target)
    B = B[:, None] if B.ndim == 1 else B
    T = T[:, None] if T.ndim == 1 else T
    k, t = B.shape[1], T.shape[1]
    if B.shape[0] != T.shape[0] or t > k:
        raise ValueError(f"basis, target: expected shapes (n, k) and (n, t) with t <= k, got {B.shape} and {T.shape}")
    Tw = weighted(T, weight)
    norms = np.linalg.norm(Tw, axis=0)
    Tw = Tw / np.where(norms > 0, norms, 1.0)
    U, _, Vh = np.linalg.svd(weighted(B, weight).conj().T @ Tw, full_matrices=True)
    return np.hstack([U[:, :t] @ Vh, U[:, t:]])


def split_by_forms(forms: Sequence[np.ndarray], rtol: float = 1e-6) -> np.ndarray:
    """The orthogonal ``R`` (k, k) that diagonalises the first symmetric form, the next one within
    each space the previous ones leave degenerate, and so on.

    Within a cluster of repeated eigenvalues with a mass-normalised basis ``Psi``, a form
    ``F = Psi^T E Psi`` (e.g. ``E`` the stiffness of the elements on one side of the machine)
    measures a quantity of every shape of the eigenspace; its eigenvectors are the shapes where
    that quantity is stationary, unique where its eigenvalues are distinct.

    Parameters
    ----------
    forms : sequence of ndarray (k, k)
        Symmetric (Hermitian) forms, in order of precedence.
    rtol : float
        Two eigenvalues of a form count as equal within ``rtol`` times the form's largest
        eigenvalue magnitude (and the space stays degenerate for the next form).

    Returns
    -------
    ndarray (k, k)
        Columns: the new basis in the coefficients of the old, in descending order of the first
        form's eigenvalues (then of the next form's within ties).
    """
    if not forms:
        raise ValueError("forms: expected at least one form")
    k = np.asarray(forms[0]).shape[0]
    blocks = [np.eye(k)]            # bases (coefficients) of the still degenerate subspaces
    for F in forms:
        F = np.asarray(F)
        if F.shape != (k, k):
            raise ValueError(f"forms: expected ({k}, {k}) each, got {F.shape}")
        scale = max(float(np.max(np.abs(np.linalg.eigvalsh(0.5 * (F + F.conj().T))))), 1e-300)
        new = []
        for Q in blocks:
            if Q.shape[1] == 1:
                new.append(Q)
                continue
            G = Q.conj().T @ F @ Q
            lam, V = np.linalg.eigh(0.5 * (G + G.conj().T))
            lam, V = lam[::-1], V[:, ::-1]
            start = 0
            for i in range(1, lam.size + 1):
                if i == lam.size or lam[start] - lam[i] > rtol * scale:
                    new.append(Q @ V[:, start:i])
                    start = i
        blocks = new
    R = np.hstack(blocks)
    # a deterministic sign per column: its largest coefficient positive
    j = np.argmax(np.abs(R), axis=0)
    s = np.sign(R[j, np.arange(R.shape[1])])
    return R * np.where(s == 0, 1.0, s)
