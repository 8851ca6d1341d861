"""CHOLMOD's factor built in the memory of the matrix (mbs_models/cholmod_inplace.py) against
scikit-sparse's CHOLMOD factor of the same matrix in the same order, and against the residual."""
import numpy as np
import pytest
import scipy.sparse as sp

from feeddrive.mbs_models import cholmod_inplace
from feeddrive.mbs_models.fem_mesh import bridge_mesh
from feeddrive.mbs_models.fem_reduction import rbe2_boundary_map, split_interior
from feeddrive.mbs_models.fem_solvers import factorize_spd, fill_reducing_ordering, permute_upper
from feeddrive.config.structure import BridgeStructure, ModalSettings, StructuralMaterial

pytestmark = pytest.mark.skipif(not cholmod_inplace.available(), reason="CHOLMOD 3 library not found")


@pytest.fixture(scope="module")
def ordered_kii():
    """The bridge's K_ii (0.2 m mesh), upper triangle, in CHOLMOD's nested-dissection order."""
    mesh = bridge_mesh(BridgeStructure(), StructuralMaterial(), ModalSettings(element_size=0.2))
    sets = list(mesh.node_sets.values())
    dof_b, _ = rbe2_boundary_map(mesh.nodes, sets, [np.full(s.size, 1.0 / s.size) for s in sets])
    dof_i = np.setdiff1d(np.arange(mesh.stiffness_matrix.shape[0]), dof_b)
    upper, _ = split_interior(mesh.stiffness_matrix, dof_i, dof_b, with_boundary=False, upper=True)
    perm = fill_reducing_ordering(upper, "cholmod")
    return permute_upper(upper, perm), perm


def _full(upper):
    return (upper + sp.triu(upper, k=1, format="csr").T).tocsr()


def _reference(upper):
    """scikit-sparse's CHOLMOD factor of the same matrix in the same (natural) order."""
    from sksparse.cholmod import cholesky

    lower = sp.csc_matrix((upper.data, upper.indices, upper.indptr), shape=upper.shape)
    return cholesky(lower, mode="supernodal", ordering_method="natural")


def _solved_in_place(upper, rhs, relaxed=False):
    copy = upper.copy()
    chol = cholmod_inplace.InplaceCholesky(copy, relaxed=relaxed)
    del copy  # the buffer holds the matrix now
    chol.factorize()
    return chol, chol.solve(rhs)


def test_factor_in_place_is_cholmods_factor(ordered_kii):
    """With CHOLMOD's relaxed supernodes, the same factor as scikit-sparse's (same order, same
    supernodes, same arithmetic: solutions to 1e-13 of their size); with the fundamental
    supernodes (the default) the same solution within the conditioning of K_ii (about 1e8: 1e-7);
    its nonzeros (the pattern of L without the relaxed supernodes' explicit zeros), and the residual."""
    upper, _ = ordered_kii
    rhs = np.random.default_rng(0).standard_normal((upper.shape[0], 4))
    ref = _reference(upper)
    x_ref = ref(rhs)
    relaxed, x_relaxed = _solved_in_place(upper, rhs, relaxed=True)
    assert relaxed.in_place
    assert np.abs(x_relaxed - x_ref).max() <= 1e-13 * np.abs(x_ref).max()
    chol, x = _solved_in_place(upper, rhs)
    assert chol.in_place
    assert np.abs(x - x_ref).max() <= 1e-7 * np.abs(x_ref).max()
    assert np.abs(chol.solve(rhs[:, 1]) - x[:, 1]).max() <= 1e-13 * np.abs(x).max()  # one column alone
    # L's pattern: scikit-sparse's L() keeps the relaxed supernodes' explicit zeros (an upper
    # bound), with every zero dropped it loses the few entries that cancel exactly (a lower one)
    L = ref.L()
    stored = L.nnz
    L.eliminate_zeros()
    assert L.nnz <= chol.nnz <= stored and chol.nnz - L.nnz <= 1e-4 * chol.nnz
    assert chol.stored >= chol.nnz and chol.buffer_bytes >= 8 * chol.stored
    assert relaxed.nnz == chol.nnz and chol.stored < relaxed.stored
    assert np.abs(_full(upper) @ x - rhs).max() <= 1e-6 * np.abs(rhs).max()


@pytest.mark.parametrize("kind", ["tridiagonal", "arrow", "random"])
def test_columns_still_to_be_read_are_never_overwritten(kind):
    """Matrices whose last columns are dense (arrow: the last supernode reads a full column of A
    last), whose supernodes are single columns (tridiagonal) or irregular: the factor in place
    solves them to the residual of their conditioning."""
    n = 400
    rng = np.random.default_rng(3)
    if kind == "tridiagonal":
        A = sp.diags([-np.ones(n - 1), 4.0 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1])
    elif kind == "arrow":
        A = sp.lil_matrix((n, n))
        A.setdiag(float(n) + 1.0)
        A[n - 1, :n - 1] = 1.0
        A[:n - 1, n - 1] = 1.0
        A[n - 1, n - 1] = 2.0 * n
    else:
        R = sp.random(n, n, density=0.02, random_state=rng)
        A = R @ R.T + sp.identity(n)
    upper = sp.triu(sp.csr_matrix(A), format="csr")
    upper.sort_indices()
    upper = sp.csr_matrix((upper.data, upper.indices.astype(np.int32), upper.indptr.astype(np.int32)),
                          shape=upper.shape)
    rhs = rng.standard_normal(n)
    chol, x = _solved_in_place(upper, rhs)
    assert chol.in_place
    assert np.abs(_full(upper) @ x - rhs).max() <= 1e-10 * np.abs(rhs).max()


def test_handed_over_matrix_through_factorize_spd(ordered_kii):
    """factorize_spd with the matrix handed over (a list it empties) and its permutation: the
    factor in place, solving the original order's system as the factor of scikit-sparse does."""
    upper, perm = ordered_kii
    rhs = np.random.default_rng(1).standard_normal(upper.shape[0])
    held = [upper.copy()]
    factor = factorize_spd(held, "cholmod", triangle="upper", permutation=perm)
    assert held == []
    x_ref = factorize_spd(upper, "cholmod", triangle="upper", permutation=perm).solve(rhs)
    assert np.abs(factor.solve(rhs) - x_ref).max() <= 1e-7 * np.abs(x_ref).max()  # conditioning 1e8
    # the exact count of L's pattern, at most scikit-sparse's L() with the supernodes' zeros
    assert 0.97 * factorize_spd(upper, "cholmod", triangle="upper", permutation=perm).factor_nnz() <= \
        factor.factor_nnz() <= factorize_spd(upper, "cholmod", triangle="upper", permutation=perm).factor_nnz()
    with pytest.raises(ValueError, match="one matrix"):
        factorize_spd([upper, upper], "cholmod", triangle="upper", permutation=perm)


def test_not_positive_definite_and_bad_input():
    A = sp.csr_matrix(sp.diags([1.0, -1.0, 2.0]))
    A = sp.csr_matrix((A.data, A.indices.astype(np.int32), A.indptr.astype(np.int32)), shape=A.shape)
    chol = cholmod_inplace.InplaceCholesky(A)
    with pytest.raises(np.linalg.LinAlgError, match="not positive definite"):
        chol.factorize()
    wide = A.copy()  # SciPy's constructor would narrow the indices again
    wide.indices, wide.indptr = A.indices.astype(np.int64), A.indptr.astype(np.int64)
    with pytest.raises(ValueError, match="int32"):
        cholmod_inplace.InplaceCholesky(wide)
    with pytest.raises(ValueError, match="CSR"):
        cholmod_inplace.InplaceCholesky(A.tocsc())


def test_another_cholmod_layout_falls_back_to_scikit_sparse(ordered_kii, monkeypatch):
    """Where the library's layout check fails, the handed-over matrix is factorised by
    scikit-sparse's CHOLMOD: the same solution within the conditioning of K_ii."""
    upper, perm = ordered_kii
    rhs = np.random.default_rng(2).standard_normal(upper.shape[0])
    x_in_place = factorize_spd([upper.copy()], "cholmod", triangle="upper", permutation=perm).solve(rhs)
    monkeypatch.setattr(cholmod_inplace, "_LIB", cholmod_inplace.CholmodLayoutError("another layout"))
    assert not cholmod_inplace.available()
    factor = factorize_spd([upper.copy()], "cholmod", triangle="upper", permutation=perm)
    assert factor.nnz == -1  # scikit-sparse's factor: counted only on request
    assert np.abs(factor.solve(rhs) - x_in_place).max() <= 1e-7 * np.abs(x_in_place).max()
