"""Mode tracking over a family of linear models (e.g. the machine at neighbouring poses).

The modes of each model are sorted by frequency; where two modes cross in frequency the sorted
order swaps, and a quantity picked by position ("the first resonance") jumps from one physical
mode to another. Tracking follows a mode by its shape instead: between a model and its
predecessor (its *parent*), the modal assurance criterion

    MAC_ij = |phi_i^T W psi_j|^2 / ((phi_i^T W phi_i) (psi_j^T W psi_j))

(``W`` a symmetric positive weight, e.g. the mass matrix, or the identity) correlates every
tracked mode ``phi_i`` of the parent with every mode ``psi_j`` of the child, and the assignment
that minimises the total ``sum (1 - MAC)`` (Hungarian algorithm,
:func:`scipy.optimize.linear_sum_assignment`) decides which child mode continues which branch.
A branch keeps the label it got at the first model (the root), whatever its frequency rank.

Repeated eigenvalues: modes whose frequencies coincide within a relative tolerance
(:func:`~feeddrive.analysis.mode_clusters.frequency_clusters`, default
:data:`~feeddrive.analysis.mode_clusters.CLUSTER_RTOL`) have no unique shapes, only a unique
eigenspace, and an eigen-solver returns an arbitrary basis of it at every model. Such a cluster is
followed as a subspace: before the assignment, the child's basis of the cluster is rotated within
the eigenspace (orthogonal Procrustes, :func:`~feeddrive.analysis.mode_clusters.procrustes_rotation`,
in the ``W``-inner product) to match the parent's shapes of the branches that lie in it (those
with the largest projection onto the cluster's space). The rotation is orthogonal in the
coefficients, so mass-normalised eigenvectors stay mass-normalised eigenvectors of the same
eigenvalue; the rotated members keep their identity from model to model, and their per-mode MAC
is meaningful. The frequency of a rotated member is the Rayleigh quotient of the combination
(``sqrt(sum_j R_jk^2 f_j^2)``, exact for mass-normalised shapes), within the tolerance of the
cluster's frequencies. The subspace MAC (``cos^2`` of the largest principal angle between the
spaces of a cluster's branches at the parent and at the child,
:func:`~feeddrive.analysis.mode_clusters.subspace_mac`) is kept per branch beside the member MAC
(:attr:`TrackedModes.subspace_mac`; for a branch alone at its frequency the two are equal).

Modes of distinct frequencies are not rotated: a crossing of two distinct modes is tracked by
their own shapes. Where a repeated eigenvalue splits (a symmetry broken from one model to the
next), the split shapes are those of the physics, not of the parent's basis: their member MAC can
drop while the subspace MAC stays near 1.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

from .mode_clusters import CLUSTER_RTOL, frequency_clusters, procrustes_rotation, subspace_mac

__all__ = ["mac", "TrackedModes", "track_modes", "chain_parents", "grid_parents"]


def mac(phi: np.ndarray, psi: np.ndarray, weight: np.ndarray | None = None) -> np.ndarray:
    """Modal assurance criterion between the columns of ``phi`` (n, p) and ``psi`` (n, q).

    Parameters
    ----------
    phi, psi : ndarray (n,) or (n, p), real or complex
        Mode shapes as columns, in the same coordinates (any scaling and sign).
    weight : ndarray (n, n) or (n,), optional
        Symmetric positive (semi-)definite weight ``W`` (e.g. a mass matrix), or its diagonal
        (e.g. the diagonal of a mass matrix: puts coordinates of different units on one scale);
        default identity.

    Returns
    -------
    ndarray (p, q)
        Values in [0, 1]: 1 for parallel shapes, 0 for ``W``-orthogonal ones.
    """
    a = np.asarray(phi)
    b = np.asarray(psi)
    a = a[:, None] if a.ndim == 1 else a
    b = b[:, None] if b.ndim == 1 else b
    if a.shape[0] != b.shape[0]:
        raise ValueError(f"phi, psi: expected shapes with the same number of coordinates, got {a.shape[0]} "
                         f"and {b.shape[0]}")
    if weight is None:
        Wa, Wb = a, b
    else:
        w = np.asarray(weight)
        if w.shape not in ((a.shape[0],), (a.shape[0], a.shape[0])):
            raise ValueError(f"weight: expected shape ({a.shape[0]},) or ({a.shape[0]}, {a.shape[0]}), got {w.shape}")
        Wa, Wb = (w[:, None] * a, w[:, None] * b) if w.ndim == 1 else (w @ a, w @ b)
    cross = np.abs(a.conj().T @ Wb) ** 2
    na = np.real(np.einsum("ij,ij->j", a.conj(), Wa))
    nb = np.real(np.einsum("ij,ij->j", b.conj(), Wb))
    den = np.outer(na, nb)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(den > 0, cross / den, 0.0)
    return np.clip(out, 0.0, 1.0)


@dataclass(frozen=True)
class TrackedModes:
    """Branches of modes followed through a family of models.

    Attributes
    ----------
    index : ndarray int (n_models, n_branches)
        ``index[p, k]``: the position (in model ``p``'s own ordering) of the mode that continues
        branch ``k``.
    frequencies_hz : ndarray (n_models, n_branches)
        Frequency of branch ``k`` in model ``p``, Hz.
    mac : ndarray (n_models, n_branches)
        MAC of branch ``k`` between model ``p`` and its parent (1 at the root), of the rotated
        shapes where the branch is in a cluster of repeated eigenvalues.
    parents : tuple of int
        Parent of each model (-1 for the root).
    labels : tuple of str
        Stable branch labels (``"T1"``, ``"T2"``, ... in frequency order at the root).
    root_labels : tuple of str
        A description of each branch at the root (e.g. the mode label), or empty strings.
    subspace_mac : ndarray (n_models, n_branches)
        Subspace MAC between the branches of the cluster that holds branch ``k`` at model ``p``
        (their shapes at the parent) and the cluster's space at ``p`` (1 at the root; the MAC for
        a branch alone at its frequency).
    cluster : ndarray int (n_models, n_branches)
        ``cluster[p, k]``: the cluster (numbered in frequency order at model ``p``) that holds
        branch ``k``: branches with one number share one (repeated) eigenvalue there.
    rotations : tuple of ndarray
        Per model the orthogonal (m_p, m_p) rotation of its modes (identity outside clusters):
        ``shapes[p] @ rotations[p]`` are the shapes the branches follow, its column
        ``index[p, k]`` branch ``k``.
    """
    index: np.ndarray
    frequencies_hz: np.ndarray
    mac: np.ndarray
    parents: tuple
    labels: tuple
    root_labels: tuple
    subspace_mac: np.ndarray | None = None
    cluster: np.ndarray | None = None
    rotations: tuple = ()

    @property
    def n_branches(self) -> int:
        return self.index.shape[1]

    def branch(self, label: str) -> np.ndarray:
        """Frequencies (Hz, one per model) of the branch ``label``."""
        try:
            k = self.labels.index(label)
        except ValueError:
            raise KeyError(f"no branch {label!r}; branches: {', '.join(self.labels)}") from None
        return self.frequencies_hz[:, k]

    def shared_frequency(self, label: str) -> tuple:
        """The labels of the other branches in the cluster of branch ``label`` at every model (a
        repeated eigenvalue all along the family); empty for a branch alone at its frequency at
        some model."""
        k = self.labels.index(label) if label in self.labels else None
        if k is None:
            raise KeyError(f"no branch {label!r}; branches: {', '.join(self.labels)}")
        same = np.all(self.cluster == self.cluster[:, [k]], axis=0)
        return tuple(lab for j, lab in enumerate(self.labels) if same[j] and j != k)

    def branch_of(self, root_label: str) -> str:
        """The stable label of the first branch whose root description is ``root_label``."""
        for lab, r in zip(self.labels, self.root_labels):
            if r == root_label:
                return lab
        raise KeyError(f"no branch starting as {root_label!r}; root labels: {', '.join(self.root_labels)}")


def chain_parents(n: int) -> tuple:
    """Parents of a chain of ``n`` models: each follows its predecessor."""
    if n < 1:
        raise ValueError(f"n: expected at least one model, got {n}")
    return (-1,) + tuple(range(n - 1))


def grid_parents(n_outer: int, n_inner: int) -> tuple:
    """Parents over a grid in row-major order (outer x inner, inner fastest): along the inner
    coordinate within each row, and the first model of each row after the first model of the
    previous row."""
    if n_outer < 1 or n_inner < 1:
        raise ValueError(f"n_outer, n_inner: expected at least 1 each, got {n_outer}, {n_inner}")
    out = []
    for i in range(n_outer):
        for j in range(n_inner):
            p = i * n_inner + j
            out.append(-1 if p == 0 else (p - 1 if j > 0 else (i - 1) * n_inner))
    return tuple(out)


def track_modes(shapes: Sequence[np.ndarray], frequencies_hz: Sequence[np.ndarray], *,
                parents: Sequence[int] | None = None, weights: Sequence[np.ndarray | None] | None = None,
                n_branches: int | None = None, root_labels: Sequence[str] | None = None,
                cluster_rtol: float = CLUSTER_RTOL) -> TrackedModes:
    """Follow the modes of a family of models by their shapes (see the module docstring).

    Parameters
    ----------
    shapes : sequence of ndarray (n, m_p)
        Mode shapes of each model as columns, all in the same coordinates.
    frequencies_hz : sequence of ndarray (m_p,)
        Their frequencies, Hz.
    parents : sequence of int, optional
        Model each one is matched against (a lower index; -1 for the root, which must be model
        0 and the only root); default a chain (:func:`chain_parents`).
    weights : sequence of ndarray (n, n) or (n,) or None, optional
        The MAC weight of each model (the parent's is used for a match); default identity.
    n_branches : int, optional
        Branches followed: the first ``n_branches`` modes of the root (default all of them, at
        most the fewest modes of any model).
    root_labels : sequence of str, optional
        Descriptions of the root's modes (kept with the branches).
    cluster_rtol : float
        Relative frequency tolerance of a repeated eigenvalue (default
        :data:`~feeddrive.analysis.mode_clusters.CLUSTER_RTOL`; 0: only exactly equal
        frequencies). The shapes of a cluster must be orthonormal in one inner product (e.g.
        mass-normalised eigenvectors) for the rotated members to stay eigenvectors of that
        normalisation.

    Returns
    -------
    TrackedModes
    """
    n_models = len(shapes)
    if n_models < 1 or len(frequencies_hz) != n_models:
        raise ValueError(f"shapes, frequencies_hz: expected the same number (>= 1) of models, got {n_models} and "
                         f"{len(frequencies_hz)}")
    S = [np.asarray(s)[:, None] if np.asarray(s).ndim == 1 else np.asarray(s) for s in shapes]
    F = [np.asarray(f, float).ravel() for f in frequencies_hz]
    for p, (s, f) in enumerate(zip(S, F)):
        if s.shape[1] != f.size:
            raise ValueError(f"model {p}: {s.shape[1]} shapes but {f.size} frequencies")
        if s.shape[0] != S[0].shape[0]:
            raise ValueError(f"model {p}: shapes have {s.shape[0]} coordinates, model 0 has {S[0].shape[0]}")
    par = tuple(chain_parents(n_models) if parents is None else (int(x) for x in parents))
    if len(par) != n_models or par[0] != -1 or any(not 0 <= q < p for p, q in enumerate(par) if p > 0):
        raise ValueError(f"parents: expected -1 for model 0 and an earlier model for every other, got {par}")
    m_min = min(s.shape[1] for s in S)
    nb = m_min if n_branches is None else int(n_branches)
    if not 1 <= nb <= m_min:
        raise ValueError(f"n_branches: expected 1..{m_min} (the fewest modes of any model), got {n_branches!r}")
    W = [None] * n_models if weights is None else list(weights)
    if len(W) != n_models:
        raise ValueError(f"weights: expected one per model ({n_models}), got {len(W)}")
    if not cluster_rtol >= 0.0:
        raise ValueError(f"cluster_rtol: expected a non-negative number, got {cluster_rtol!r}")
    index = np.zeros((n_models, nb), int)
    macs = np.ones((n_models, nb))
    smacs = np.ones((n_models, nb))
    clus = np.zeros((n_models, nb), int)
    aligned, freqs_al, rots = [], [], []
    for p in range(n_models):
        clusters = frequency_clusters(F[p], cluster_rtol)
        R = np.eye(F[p].size, dtype=np.result_type(S[p].dtype, float))
        if p > 0:
            phi = aligned[par[p]][:, index[par[p]]]
            for c in clusters:
                if len(c) > 1:
                    R[np.ix_(c, c)] = _cluster_rotation(S[p][:, c], phi, W[par[p]])
        A = S[p] @ R
        fa = np.sqrt((np.abs(R) ** 2).T @ F[p] ** 2)
        if p == 0:
            index[0] = np.arange(nb)
        else:
            q = par[p]
            M = mac(aligned[q][:, index[q]], A, W[q])
            rows, cols = linear_sum_assignment(1.0 - M)
            index[p, rows] = cols
            macs[p, rows] = M[rows, cols]
        of = np.empty(F[p].size, int)
        for n, c in enumerate(clusters):
            of[c] = n
        clus[p] = of[index[p]]
        for n, c in enumerate(clusters if p > 0 else ()):
            ks = np.nonzero(clus[p] == n)[0]
            if ks.size:
                smacs[p, ks] = subspace_mac(aligned[par[p]][:, index[par[p], ks]], A[:, c], W[par[p]])
        aligned.append(A)
        freqs_al.append(fa)
        rots.append(R)
    freqs = np.array([freqs_al[p][index[p]] for p in range(n_models)])
    rl = tuple(root_labels[i] for i in range(nb)) if root_labels is not None else ("",) * nb
    return TrackedModes(index=index, frequencies_hz=freqs, mac=macs, parents=par,
                        labels=tuple(f"T{k + 1}" for k in range(nb)), root_labels=rl, subspace_mac=smacs,
                        cluster=clus, rotations=tuple(rots))


def _cluster_rotation(basis: np.ndarray, parent_shapes: np.ndarray, weight) -> np.ndarray:
    """Rotation (k, k) of a child's cluster basis (n, k) onto the parent's branches that lie in
    its space: the (at most k) branches with the largest projection onto it, of at least one half
    (a branch mostly outside belongs elsewhere)."""
    k = basis.shape[1]
    proj = np.array([subspace_mac(parent_shapes[:, j], basis, weight) for j in range(parent_shapes.shape[1])])
    best = [j for j in np.argsort(-proj, kind="stable")[:k] if proj[j] > 0.5]
    if not best:
        return np.eye(k)
    return procrustes_rotation(basis, parent_shapes[:, sorted(best)], weight)
