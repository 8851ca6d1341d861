"""Sparse factorisations of symmetric positive definite FE matrices behind one interface.

The Craig-Bampton reduction (:mod:`feeddrive.mbs_models.fem_reduction`) factorises the interior
stiffness ``K_ii`` once and solves with it many times (the static modes, every step of the
shift-invert eigen-solver). Which library does that is chosen here:

``"cholmod"``
    Supernodal sparse Cholesky of SuiteSparse's CHOLMOD (scikit-sparse, optional extra
    ``cholmod``; CHOLMOD's supernodal module is under the GPL, scikit-sparse under BSD-2). Fill-reducing
    ordering: CHOLMOD's nested dissection (NESDIS: METIS node bisections, constrained minimum
    degree on the whole graph; :data:`CHOLMOD_ORDERING`), the smallest factor of CHOLMOD's
    orderings on the bench's bodies (``bench/bench_fem_scale.py --parts orderings``).
``"pardiso"``
    Intel MKL PARDISO through pypardiso (optional extra ``pardiso``; pypardiso BSD-3, MKL under
    Intel's Simplified Software Licence), real symmetric positive definite mode on the upper triangle.
``"mumps"``
    MUMPS (sequential, through pymumps; optional extra ``mumps``; MUMPS under CeCILL-C, pymumps
    BSD-3), symmetric positive definite mode on the lower triangle, its own ordering choice.
``"superlu"``
    SciPy's SuperLU (always there, BSD-3) in its symmetric mode (minimum-degree ordering of
    ``A + A^T``, diagonal pivots): an LU factor, about twice the memory of a Cholesky factor.
``"auto"``
    The first of ``cholmod``, ``superlu`` that imports (see :data:`AUTO_ORDER`).

Every factor gives ``solve(B)`` for one or several right-hand sides (columns), ``nnz`` (the
nonzeros of the factor when the library reports them, else -1) and ``name``.

Memory: CHOLMOD copies a matrix it factorises with a fill-reducing ordering (the permuted
triangle, twice for a moment) and keeps the copy while the factor is built. Ordered first
(:func:`fill_reducing_ordering`, CHOLMOD's own analysis) and permuted by the caller
(:func:`permute_upper`), the matrix is factorised in its natural order, which CHOLMOD reads as it
is. Handed over (a one-element list that :func:`factorize_spd` empties), the ordered matrix is
moved into the factor's own memory and consumed there
(:mod:`~feeddrive.mbs_models.cholmod_inplace`): the factorisation then needs the factor's memory
and its row indices, not the matrix beside the factor.
"""
from __future__ import annotations

import importlib.util
import weakref

import numpy as np
import scipy.sparse as sp

__all__ = ["SPDFactor", "factorize_spd", "fill_reducing_ordering", "permute_upper", "available_solvers",
           "resolve_solver", "SOLVERS", "AUTO_ORDER", "CHOLMOD_ORDERING"]

#: solver names accepted by :func:`factorize_spd`
SOLVERS = ("auto", "cholmod", "pardiso", "mumps", "superlu")
#: the order in which ``"auto"`` takes the installed solvers (PARDISO is taken only when asked for:
#: its factor is the same size as CHOLMOD's and its threads ignore the process's CPU budget)
AUTO_ORDER = ("cholmod", "superlu")

#: CHOLMOD's fill-reducing ordering (``sksparse.cholmod.analyze``'s ``ordering_method``): nested
#: dissection; on the Hex27 slide its factor has 4 % fewer nonzeros than METIS's (CHOLMOD's
#: default choice there; 298k DOF: 1.23e8 against 1.28e8, AMD 1.69e8) for 15 % more analysis time
CHOLMOD_ORDERING = "nesdis"

_MODULES = {"cholmod": "sksparse.cholmod", "pardiso": "pypardiso", "mumps": "mumps",
            "superlu": "scipy.sparse.linalg"}
_EXTRAS = {"cholmod": "pip install 'feeddrive[cholmod]' (needs SuiteSparse, e.g. Debian's libsuitesparse-dev)",
           "pardiso": "pip install 'feeddrive[pardiso]'",
           "mumps": "pip install 'feeddrive[mumps]' (needs MUMPS, e.g. Debian's libmumps-seq-dev)"}


def _importable(name: str) -> bool:
    try:
        return importlib.util.find_spec(_MODULES[name]) is not None
    except (ImportError, ValueError):
        return False


def available_solvers() -> list[str]:
    """Names of the solvers whose library imports here (``superlu`` always)."""
    return [s for s in SOLVERS[1:] if _importable(s)]


def resolve_solver(solver: str) -> str:
    """The concrete solver ``solver`` means here (``"auto"`` resolved), or a ValueError naming it."""
    if solver not in SOLVERS:
        raise ValueError(f"solver: expected one of {', '.join(SOLVERS)}, got {solver!r}")
    if solver == "auto":
        return next(s for s in AUTO_ORDER if _importable(s))
    if not _importable(solver):
        raise ValueError(f"solver {solver!r}: its library ({_MODULES[solver]}) is not installed; "
                         f"{_EXTRAS.get(solver, '')}")
    return solver


class SPDFactor:
    """A factorisation of a symmetric positive definite matrix ``A`` (n x n).

    Attributes
    ----------
    name : str
        The solver (``"cholmod"``, ``"pardiso"``, ``"superlu"``).
    n : int
        Size of ``A``.
    nnz : int
        Nonzeros of the stored factor (L for Cholesky, L + U for SuperLU); -1 when the library
        does not report them without a copy (CHOLMOD through scikit-sparse: see
        :meth:`factor_nnz`, which counts the relaxed supernodes' explicit zeros too; CHOLMOD in
        place: the exact count of L's pattern, 2 % fewer on the bridge).
    """

    def __init__(self, name: str, n: int, solve, nnz: int = -1, nnz_counter=None):
        self.name, self.n, self._solve, self.nnz = name, int(n), solve, int(nnz)
        self._nnz_counter = nnz_counter

    def solve(self, b: np.ndarray) -> np.ndarray:
        """``A^-1 b`` for a vector (n,) or the columns of a matrix (n, k); float64, C order."""
        b = np.asarray(b, dtype=float)
        if b.shape[0] != self.n:
            raise ValueError(f"{self.name} solve: right-hand side has {b.shape[0]} rows, the matrix {self.n}")
        return self._solve(b)

    def factor_nnz(self) -> int:
        """Nonzeros of the factor; for CHOLMOD this builds a copy of L (memory of the factor once more)."""
        if self.nnz < 0 and self._nnz_counter is not None:
            self.nnz = int(self._nnz_counter())
        return self.nnz


def _full(upper):
    """The symmetric matrix of its upper triangle (CSR)."""
    return (upper + sp.triu(upper, k=1, format="csr").T).tocsr()


def _cholmod(upper, ordered: bool = False):
    from sksparse.cholmod import CholmodNotPositiveDefiniteError, cholesky

    # CHOLMOD reads the lower triangle of a CSC matrix: the upper triangle's CSR arrays, as they are
    lower = sp.csc_matrix((upper.data, upper.indices, upper.indptr), shape=upper.shape)
    # ordered: the natural order (no postorder either), in which CHOLMOD factorises the matrix
    # without a permuted copy
    ordering = "natural" if ordered else CHOLMOD_ORDERING
    try:
        f = cholesky(lower, mode="supernodal", ordering_method=ordering)
    except CholmodNotPositiveDefiniteError as exc:
        raise np.linalg.LinAlgError(f"cholmod: the matrix is not positive definite ({exc})") from None
    del lower
    return SPDFactor("cholmod", upper.shape[0], lambda b: np.ascontiguousarray(f(b)),
                     nnz_counter=lambda: f.L().nnz)


def _inplace_fits(upper) -> bool:
    """Whether the ordered upper triangle can be factorised in the factor's memory here."""
    from . import cholmod_inplace

    return (cholmod_inplace.available() and upper.format == "csr" and upper.dtype == np.float64
            and upper.indices.dtype == np.int32 and upper.indptr.dtype == np.int32)


def _cholmod_inplace(holder):
    """CHOLMOD's factor of the ordered upper triangle in ``holder`` (emptied), built in its memory."""
    from .cholmod_inplace import InplaceCholesky

    chol = InplaceCholesky(holder.pop())  # the matrix now lives in the factor's buffer only
    chol.factorize()
    return SPDFactor("cholmod", chol.n, chol.solve, nnz=chol.nnz)


def fill_reducing_ordering(A, solver: str = "auto", triangle: str = "upper"):
    """The fill-reducing permutation to factorise ``A`` in, when ``solver`` gains from being given
    the matrix ordered (:func:`permute_upper`) rather than ordering it itself; else None.

    CHOLMOD: its ordering :data:`CHOLMOD_ORDERING` with its weighted postorder, from its symbolic
    analysis (the pattern only; memory a few times the pattern of ``A``). The other solvers order
    inside their factorisation: None.

    Returns
    -------
    ndarray of int or None
        ``perm`` such that ``A[perm][:, perm]`` is the matrix to factorise.
    """
    name = resolve_solver(solver)
    if name != "cholmod":
        return None
    from sksparse.cholmod import analyze

    upper = _upper(A, triangle)
    lower = sp.csc_matrix((upper.data, upper.indices, upper.indptr), shape=upper.shape)
    return np.array(analyze(lower, mode="simplicial", ordering_method=CHOLMOD_ORDERING).P(), dtype=np.int64)


def permute_upper(upper, perm: np.ndarray):
    """The upper triangle (CSR, sorted) of ``A[perm][:, perm]`` from the upper triangle of ``A`` (CSR).

    Each entry (i, j) of ``A``'s upper triangle goes to (min, max) of its new row and column.
    Memory: the result, the old and new row and column index of every entry, and SciPy's
    conversion (no dense copy, no full matrix); the caller frees ``upper``.
    """
    n = upper.shape[0]
    index_dtype = upper.indices.dtype
    inverse = np.empty(n, dtype=index_dtype)
    inverse[np.asarray(perm)] = np.arange(n, dtype=index_dtype)
    rows = inverse[np.repeat(np.arange(n, dtype=index_dtype), np.diff(upper.indptr))]
    cols = inverse[upper.indices]
    low = np.minimum(rows, cols)
    np.maximum(rows, cols, out=cols)
    del rows
    out = sp.coo_matrix((upper.data, (low, cols)), shape=upper.shape)
    del low, cols
    out = out.tocsr()  # counting sort by row, then each row's columns sorted (no duplicates to sum)
    out.sort_indices()
    return out


def _upper(A, triangle: str):
    if A.shape[0] != A.shape[1]:
        raise ValueError(f"factorize_spd: expected a square matrix, got shape {A.shape}")
    if triangle not in ("full", "upper"):
        raise ValueError(f"factorize_spd: triangle: expected 'full' or 'upper', got {triangle!r}")
    upper = sp.triu(A, format="csr") if triangle == "full" else sp.csr_matrix(A)
    upper.sort_indices()
    return upper


def _pardiso(upper):
    from pypardiso import PyPardisoSolver
    from pypardiso.pardiso_wrapper import PyPardisoError

    solver = PyPardisoSolver(mtype=2)  # real symmetric positive definite, upper triangle
    solver.set_iparm(12, 0)
    solver.set_phase(12)  # analysis and numerical factorisation
    try:
        solver._call_pardiso(upper, np.zeros((upper.shape[0], 1)))
    except PyPardisoError as exc:
        raise np.linalg.LinAlgError(f"pardiso: factorisation failed (error {exc.value}; -4: not positive "
                                    f"definite)") from None
    nnz = int(solver.get_iparm(18))  # iparm(18) (pypardiso counts from 1): nonzeros in the factor

    def solve(b):
        # the wrapper's solve() hashes the whole matrix on every call: call the solution phase directly
        solver.set_phase(33)
        return np.ascontiguousarray(solver._call_pardiso(upper, np.asfortranarray(b)))

    return SPDFactor("pardiso", upper.shape[0], solve, nnz=nnz)


def _mumps(upper):
    import mumps

    coo = upper.tocoo()  # MUMPS's symmetric modes take either triangle
    irn = (coo.row + 1).astype(np.int32)
    jcn = (coo.col + 1).astype(np.int32)
    a = np.ascontiguousarray(coo.data, dtype=float)
    del coo
    n = upper.shape[0]
    ctx = mumps.DMumpsContext(sym=1, par=1)  # sym=1: symmetric positive definite
    ctx.set_silent()
    ctx.set_shape(n)
    ctx.set_centralized_assembled(irn, jcn, a)
    try:
        ctx.run(job=4)  # analysis + factorisation
    except RuntimeError as exc:
        ctx.destroy()
        raise np.linalg.LinAlgError(f"mumps: {exc} (-10: singular or not positive definite)") from None
    if ctx.get_infog(12) > 0:  # INFOG(12): negative pivots
        ctx.destroy()
        raise np.linalg.LinAlgError("mumps: the matrix is not positive definite (negative pivots)")
    entries = int(ctx.get_infog(29))  # INFOG(29): entries in the factors, negative: in millions
    nnz = entries if entries >= 0 else -entries * 1_000_000

    def solve(b):
        x = np.array(b, dtype=float, order="F", copy=True)
        ctx.id.nrhs = 1 if x.ndim == 1 else x.shape[1]
        ctx.id.lrhs = n
        ctx._refs.update(rhs=x)
        ctx.id.rhs = ctx.cast_array(x)
        ctx.run(job=3)
        return np.ascontiguousarray(x)

    factor = SPDFactor("mumps", n, solve, nnz=nnz)
    weakref.finalize(factor, ctx.destroy)  # MUMPS's memory is freed with the factor
    return factor


def _superlu(upper):
    from scipy.sparse.linalg import splu

    lu = splu(sp.csc_matrix(_full(upper)), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
              options={"SymmetricMode": True})
    return SPDFactor("superlu", upper.shape[0], lambda b: np.ascontiguousarray(lu.solve(np.asfortranarray(b))),
                     nnz=lu.L.nnz + lu.U.nnz)


def factorize_spd(A, solver: str = "auto", triangle: str = "full", permutation=None) -> SPDFactor:
    """Factorise the symmetric positive definite sparse matrix ``A`` with ``solver``.

    Parameters
    ----------
    A : scipy.sparse matrix, shape (n, n), or a list holding it alone
        Symmetric positive definite: both triangles (``triangle="full"``) or the upper triangle
        with the diagonal (``triangle="upper"``, CSR: the factorisations then copy nothing but
        SuperLU, which symmetrises it). A list is emptied: the matrix is handed over, and with
        ``permutation`` and CHOLMOD its memory is freed before the factor is built (the caller
        keeps no other reference to it).
    solver : str
        One of :data:`SOLVERS`.
    triangle : {"full", "upper"}
        What ``A`` holds.
    permutation : ndarray of int, optional
        ``A`` is given ordered: ``A = B[permutation][:, permutation]`` (:func:`fill_reducing_ordering`,
        :func:`permute_upper`) for the matrix ``B`` whose factor is wanted; the factor's ``solve``
        takes and returns vectors of ``B``. CHOLMOD then factorises ``A`` in its given order,
        without a copy.

    Returns
    -------
    SPDFactor

    Raises
    ------
    ValueError
        Unknown solver, or its library is not installed.
    numpy.linalg.LinAlgError
        ``A`` is not positive definite (CHOLMOD, PARDISO, MUMPS) or singular (SuperLU).
    """
    name = resolve_solver(solver)
    if isinstance(A, list):
        if len(A) != 1:
            raise ValueError(f"factorize_spd: expected a list holding one matrix, got {len(A)} items")
        handed_over, A = True, A.pop()
    else:
        handed_over = False
    upper = _upper(A, triangle)
    del A
    if permutation is not None:
        permutation = np.asarray(permutation, dtype=np.int64)
        if permutation.shape != (upper.shape[0],):
            raise ValueError(f"factorize_spd: permutation: expected {upper.shape[0]} indices, got shape "
                             f"{permutation.shape}")
    try:
        if name == "cholmod" and handed_over and permutation is not None and _inplace_fits(upper):
            holder = [upper]
            del upper
            factor = _cholmod_inplace(holder)
        elif name == "cholmod":
            factor = _cholmod(upper, ordered=permutation is not None)
        else:
            factor = {"pardiso": _pardiso, "mumps": _mumps, "superlu": _superlu}[name](upper)
    except RuntimeError as exc:  # SuperLU: "Factor is exactly singular"
        raise np.linalg.LinAlgError(f"{name}: {exc}") from None
    if permutation is None:
        return factor
    return _permuted(factor, permutation)


def _permuted(factor: SPDFactor, perm: np.ndarray) -> SPDFactor:
    """The factor of ``B`` from the factor of ``A = B[perm][:, perm]``: ``x[perm] = A^-1 b[perm]``."""

    def solve(b):
        x = np.empty_like(b)
        x[perm] = factor.solve(b[perm])
        return x

    return SPDFactor(factor.name, factor.n, solve, nnz=factor.nnz, nnz_counter=factor._nnz_counter)
