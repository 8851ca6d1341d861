"""The reduced FFRF data of a Craig-Bampton body for Exudyn's ``ObjectFFRFreducedOrderInterface``.

From the nodes, the FE mass and stiffness matrices and a mode basis (e.g.
:func:`feeddrive.mbs_models.fem_reduction.craig_bampton_rbe2`), :func:`ffrf_reduced_data` computes
the arrays that exudyn's ``ObjectFFRFreducedOrderInterface(fem)`` forms (reduced mass and
stiffness, the inertia terms of the floating frame), node-wise and without exudyn's per-node Python
loops and dense skew matrices; the reduced stiffness is accumulated in extended precision (the
float64 Schur complement moved the interface FRF's peaks by 1e-6).
"""
from __future__ import annotations

import numpy as np

__all__ = ["ffrf_reduced_data"]

#: Levi-Civita symbol eps[r, a, s]; Skew(v)[r, a] = -eps[r, a, s] v[s]
_EPS = np.zeros((3, 3, 3))
_EPS[0, 1, 2] = _EPS[1, 2, 0] = _EPS[2, 0, 1] = 1.0
_EPS[0, 2, 1] = _EPS[2, 1, 0] = _EPS[1, 0, 2] = -1.0

def _skew_columns(V: np.ndarray) -> np.ndarray:
    """exudyn's ``ComputeSkewMatrix`` of the columns of V (3 n, p): (3 n, 3 p), block j = Skew(V_j) node-wise."""
    n3, p = V.shape
    v = V.reshape(n3 // 3, 3, p)
    # Skew(v)[r, a] = -eps[r, a, s] v[s]
    out = -np.einsum("ras,isj->irja", _EPS, v, optimize=True)
    return out.reshape(n3, 3 * p)


def _skew_t_product(V: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``ComputeSkewMatrix(V)^T X`` for V (3 n, p), X (3 n, q): (3 p, q), without the skew matrix."""
    n3, p = V.shape
    q = X.shape[1]
    n = n3 // 3
    C = V.reshape(n, 3 * p).T @ X.reshape(n, 3 * q)  # C[(s, j), (r, k)] = sum_i V[i, s, j] X[i, r, k]
    R = -np.einsum("ras,sjrk->jak", _EPS, C.reshape(3, p, 3, q), optimize=True)
    return R.reshape(3 * p, q)


def _extended_product(K, Psi: np.ndarray, rows: int = 65536) -> np.ndarray:
    """``Psi^T K Psi`` accumulated in extended precision (``numpy.longdouble``), rounded to float64.

    The static modes' block is a Schur complement: large terms of K times near-rigid displacements
    cancel, and forming it in float64 (as exudyn does) shifts the interface FRF's resonance peaks
    by about 1e-6 relative (tests/test_fem_reduction.py); in extended precision only the mode
    basis' own error (about 1e-8 there) remains. Memory: Psi in extended precision and ``rows``
    rows of K at a time.
    """
    K = K.tocsr()
    Psi_ld = Psi.astype(np.longdouble)
    out = np.zeros((Psi.shape[1], Psi.shape[1]), dtype=np.longdouble)
    for r0 in range(0, K.shape[0], rows):
        block = K[r0:r0 + rows].astype(np.longdouble)
        out += Psi_ld[r0:r0 + rows].T @ (block @ Psi_ld)
    del Psi_ld
    return np.asarray(0.5 * (out + out.T), dtype=float)


def _round_matrix(A: np.ndarray, relative: float) -> None:
    """exudyn's ``RoundMatrix(A, relative * max|A|)``: entries below the threshold set to 0, in place."""
    A[np.abs(A) < relative * np.abs(A).max()] = 0.0


def ffrf_reduced_data(nodes: np.ndarray, mass_matrix, stiffness_matrix, mode_basis: np.ndarray, trig_list,
                      chunk_bytes: float = 2e8) -> dict:
    """The arrays of exudyn's ``ObjectFFRFreducedOrderInterface(fem)``, for ``SetWithDictionary``.

    Same definitions as exudyn 1.13.6 (``Phit``, ``xRefTilde = ComputeSkewMatrix(xRef)``,
    ``PsiTilde = ComputeSkewMatrix(modeBasis)``, Euler-parameter rigid-body node, reduced M and K
    rounded at 1e-13 of their largest entry), computed with node-wise products instead of the dense
    skew matrices: memory ``M Psi`` plus one chunk of ``M PsiTilde`` (``chunk_bytes``).

    Parameters
    ----------
    nodes : ndarray, shape (n, 3)
    mass_matrix, stiffness_matrix : scipy.sparse, (3 n, 3 n)
    mode_basis : ndarray, shape (3 n, m)
    trig_list : array_like, shape (n_trigs, 3 or 6)
        Surface triangles (exudyn draws them).

    Returns
    -------
    dict
        Keys of ``ObjectFFRFreducedOrderInterface.GetDictionary()``.
    """
    M = mass_matrix.tocsr()
    K = stiffness_matrix.tocsr()
    Psi = np.asarray(mode_basis, dtype=float)
    n_nodes = nodes.shape[0]
    n3, m = Psi.shape
    x = np.ascontiguousarray(nodes, dtype=float).reshape(-1)
    MPsi = M @ Psi
    mass_red = Psi.T @ MPsi
    stiff_red = _extended_product(K, Psi)
    _round_matrix(mass_red, 1e-13)
    _round_matrix(stiff_red, 1e-13)
    Phit = np.zeros((n3, 3))
    for k in range(3):
        Phit[k::3, k] = 1.0
    MPhit = M @ Phit
    Mtt = Phit.T @ MPhit
    total_mass = float(Mtt[0, 0])
    chiU = (MPhit.T @ x) / total_mass  # Phit^T M xRef (M symmetric)
    X = x[:, None]
    xTilde = _skew_columns(X)  # (3 n, 3)
    MxTilde = M @ xTilde
    inertia = _skew_t_product(X, MxTilde)
    mPsiTildePsi = np.empty((3 * m, m))
    mPsiTildePsiTilde = np.empty((3 * m, 3 * m))
    mPhitTPsiTilde = np.empty((3, 3 * m))
    mXRefTildePsiTilde = np.empty((3, 3 * m))
    step = max(1, int(chunk_bytes // (8 * n3 * 3)))
    for j0 in range(0, m, step):
        j1 = min(m, j0 + step)
        cols = slice(3 * j0, 3 * j1)
        Y = M @ _skew_columns(Psi[:, j0:j1])  # M PsiTilde, columns of modes j0..j1
        mPsiTildePsi[cols] = Y.T @ Psi
        mPsiTildePsiTilde[:, cols] = _skew_t_product(Psi, Y)
        mPhitTPsiTilde[:, cols] = Y.reshape(n_nodes, 3, -1).sum(axis=0)
        mXRefTildePsiTilde[:, cols] = _skew_t_product(X, Y)
    chiUtilde = np.array([[0.0, -chiU[2], chiU[1]], [chiU[2], 0.0, -chiU[0]], [-chiU[1], chiU[0], 0.0]])
    return {
        "modeBasis": Psi,
        "trigList": np.asarray(trig_list),
        "postProcessingModes": {},
        "massMatrixReduced": mass_red,
        "stiffnessMatrixReduced": stiff_red,
        "infoList": [m, n_nodes, 3, 4, 7, 7 + m],
        "rigidBodyNodeType": "NodeType.RotationEulerParameters",
        "xRef": x,
        "inertiaLocal": inertia,
        "Mtt": Mtt,
        "totalMass": total_mass,
        "chiU": chiU,
        "chiUtilde": chiUtilde,
        "mPsiTildePsi": mPsiTildePsi,
        "mPsiTildePsiTilde": mPsiTildePsiTilde,
        "mPhitTPsi": MPsi.reshape(n_nodes, 3, m).sum(axis=0),
        "mPhitTPsiTilde": mPhitTPsiTilde,
        "mXRefTildePsi": _skew_t_product(X, MPsi),
        "mXRefTildePsiTilde": mXRefTildePsiTilde,
    }
