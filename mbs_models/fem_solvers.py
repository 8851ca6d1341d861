"""Sparse factorisations of symmetric positive definite FE matrices behind one interface.

The Craig-Bampton reduction (:mod:`feeddrive.mbs_models.fem_reduction`) factorises the interior
stiffness ``K_ii`` once and solves with it many times (the static modes, every step of the
shift-invert eigen-solver). Which library does that is chosen here:

``"cholmod"``
    Supernodal sparse Cholesky of SuiteSparse's CHOLMOD (scikit-sparse, optional extra
    ``cholmod``; CHOLMOD's supernodal module is under the GPL, scikit-sparse under BSD-2). Fill-reducing
    ordering by CHOLMOD's own choice (AMD or METIS, the one with the smaller factor).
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
"""
from __future__ import annotations

import importlib.util
import weakref

import numpy as np
import scipy.sparse as sp

__all__ = ["SPDFactor", "factorize_spd", "available_solvers", "resolve_solver", "SOLVERS", "AUTO_ORDER"]

#: solver names accepted by :func:`factorize_spd`
SOLVERS = ("auto", "cholmod", "pardiso", "mumps", "superlu")
#: the order in which ``"auto"`` takes the installed solvers (PARDISO is taken only when asked for:
#: its factor is the same size as CHOLMOD's and its threads ignore the process's CPU budget)
AUTO_ORDER = ("cholmod", "superlu")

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
        does not report them without a copy (CHOLMOD: see :meth:`factor_nnz`).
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


def _cholmod(upper):
    from sksparse.cholmod import CholmodNotPositiveDefiniteError, cholesky

    # CHOLMOD reads the lower triangle of a CSC matrix: the upper triangle's CSR arrays, as they are
    lower = sp.csc_matrix((upper.data, upper.indices, upper.indptr), shape=upper.shape)
    try:
        f = cholesky(lower, mode="supernodal")
    except CholmodNotPositiveDefiniteError as exc:
        raise np.linalg.LinAlgError(f"cholmod: the matrix is not positive definite ({exc})") from None
    return SPDFactor("cholmod", upper.shape[0], lambda b: np.ascontiguousarray(f(b)),
                     nnz_counter=lambda: f.L().nnz)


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


def factorize_spd(A, solver: str = "auto", triangle: str = "full") -> SPDFactor:
    """Factorise the symmetric positive definite sparse matrix ``A`` with ``solver``.

    Parameters
    ----------
    A : scipy.sparse matrix, shape (n, n)
        Symmetric positive definite: both triangles (``triangle="full"``) or the upper triangle
        with the diagonal (``triangle="upper"``, CSR: the factorisations then copy nothing but
        SuperLU, which symmetrises it).
    solver : str
        One of :data:`SOLVERS`.
    triangle : {"full", "upper"}
        What ``A`` holds.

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
    if A.shape[0] != A.shape[1]:
        raise ValueError(f"factorize_spd: expected a square matrix, got shape {A.shape}")
    if triangle not in ("full", "upper"):
        raise ValueError(f"factorize_spd: triangle: expected 'full' or 'upper', got {triangle!r}")
    upper = sp.triu(A, format="csr") if triangle == "full" else sp.csr_matrix(A)
    upper.sort_indices()
    try:
        return {"cholmod": _cholmod, "pardiso": _pardiso, "mumps": _mumps, "superlu": _superlu}[name](upper)
    except RuntimeError as exc:  # SuperLU: "Factor is exactly singular"
        raise np.linalg.LinAlgError(f"{name}: {exc}") from None
