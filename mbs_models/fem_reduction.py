"""feeddrive's Craig-Bampton (RBE2) reduction of large FE models and the reduced FFRF data for Exudyn.

The conventions are exudyn's ``FEMinterface.ComputeHurtyCraigBamptonModes`` with
``HCBstaticModeSelection.RBE2`` (exudyn 1.13.6), so that the result can replace it:

* coordinates node-wise interleaved ``[u_x0, u_y0, u_z0, u_x1, ...]``; the boundary DOF are the
  interfaces' nodes in the given order (3 per node), the interior DOF all others, ascending;
* each interface moves rigidly (RBE2): its 6 columns map a translation ``t`` and a small rotation
  ``theta`` to the node displacements as exudyn writes them, ``u_j = t + Skew(p_j - p_0) theta =
  t + (p_j - p_0) x theta`` (``p_0``: the weighted node mean; note the sign of the rotation
  columns), and the first interface's 6 columns are left out (it becomes the floating frame);
* static (constraint) modes ``Psi_i = -K_ii^-1 K_ib T`` with ``Psi_b = T``; then the
  ``n_eigenmodes`` lowest fixed-interface eigenmodes ``K_ii phi = lambda M_ii phi``, mass-normalised
  (``phi^T M_ii phi = 1``); mode count ``6 (interfaces - 1) + n_eigenmodes``.

What differs is the work: ``K_ii`` is factorised once (:mod:`~feeddrive.mbs_models.fem_solvers`:
CHOLMOD when installed, else SciPy's SuperLU) and that one factor gives every step of the
shift-invert Lanczos eigen-solver (ARPACK, ``sigma = 0``, a fixed start vector) and then the
static modes (one interface's six right-hand sides per solve); exudyn factorises ``K_ii`` twice
with SuperLU's default ordering.

Memory, stage by stage (the factor is the largest object by far): ``K_ii``'s upper triangle is
split off K, ordered (CHOLMOD's fill-reducing ordering) and permuted, and handed over to the
factorisation, which moves it into the factor's own memory and consumes it there
(:mod:`~feeddrive.mbs_models.cholmod_inplace`; without it CHOLMOD reads the one copy held here
beside the factor); the eigen-solver multiplies with ``M_ii``'s upper triangle (half of
``M_ii``) beside the factor; the factor is freed before K comes back for the Rayleigh-Ritz step.
With a :class:`MatrixStore` that spills, M and K wait on disk meanwhile. :func:`feeddrive.mbs_models.ffrf_data.ffrf_reduced_data` computes, from the basis, the arrays of
exudyn's ``ObjectFFRFreducedOrderInterface`` without its per-node Python loops and dense skew matrices.

Before the work starts, :func:`estimate_reduction` tells the DOF, the factor's expected size and
memory and the CPU time, and :func:`craig_bampton_rbe2` refuses (``WorkLimitError``) what is
beyond the limits of :mod:`feeddrive._util.work_limits` unless ``force``. A progress bar (tqdm) shows the
stages when asked for (``progress``: None or False silent, True on stderr, ``"auto"`` on stderr
when it is a terminal, or a text stream).
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from .._util.heap import release_free_memory
from .._util.work_limits import WorkEstimate, check_work
from . import cholmod_inplace
from .fem_solvers import factorize_spd, fill_reducing_ordering, permute_upper, resolve_solver

__all__ = ["CraigBamptonBasis", "ReductionEstimate", "MatrixStore", "craig_bampton_rbe2", "estimate_reduction",
           "spill_wanted", "rbe2_boundary_map", "split_interior", "make_reduction_progress"]


@dataclass(frozen=True)
class CraigBamptonBasis:
    """The Craig-Bampton (RBE2) mode basis of an FE model.

    Attributes
    ----------
    mode_basis : ndarray, shape (n_dof, 6 (interfaces - 1) + n_eigenmodes)
        Static modes (interface order, 6 per interface after the first: translations x, y, z,
        rotations x, y, z), then the fixed-interface eigenmodes (ascending eigenvalue).
    eigenvalues : ndarray, shape (n_eigenmodes,)
        Fixed-interface eigenvalues omega^2, (rad/s)^2, ascending.
    solver : str
        The factorisation used (``"cholmod"``, ``"superlu"``, ...).
    factor_nnz : int
        Nonzeros of the factor of ``K_ii`` (-1 when the library does not report them).
    n_interior, n_boundary : int
        Interior and interface DOF.
    cpu_s : dict[str, float]
        CPU time of the stages (``split``, ``order``, ``factorise``, ``static``, ``eigen``, the
        eigen-solver's share ``arpack``), s, and ``eigen_solves``.
    """

    mode_basis: np.ndarray
    eigenvalues: np.ndarray
    solver: str
    factor_nnz: int
    n_interior: int
    n_boundary: int
    cpu_s: dict = field(default_factory=dict)


@dataclass(frozen=True)
class ReductionEstimate:
    """What a Craig-Bampton reduction is expected to cost, before it starts.

    Attributes
    ----------
    n_dof : int
        Degrees of freedom of the FE model.
    factor_nnz : float
        Expected nonzeros of the factor of ``K_ii``.
    memory_bytes : float
        Expected peak memory of the reduction (M, K, K_ii, M_ii, the factor, the mode basis), bytes.
    cpu_s : float
        Expected CPU time, s.
    solver : str
        The factorisation the estimate is for.
    """

    n_dof: int
    factor_nnz: float
    memory_bytes: float
    cpu_s: float
    solver: str

    def text(self) -> str:
        """One line: DOF, factor nonzeros and memory, CPU time."""
        return (f"{self.n_dof} DOF, factor ~{self.factor_nnz:.3g} nonzeros ({self.solver}), "
                f"peak memory ~{self.memory_bytes / 1e9:.2g} GB, CPU ~{self.cpu_s:.3g} s")


#: empirical size of CHOLMOD's factor of K_ii (METIS ordering, nested dissection about 4 % less;
#: bench/bench_fem_scale.py): nonzeros
#: per interior DOF 205 (C3D10 box beam, 31k DOF), 517 (342k), 612 (1.0M) and 704 (Hex27 slide,
#: 0.99M), about the same for both element types at one size: nnz(L) ~ FILL_PER_DOF * n_i *
#: (n_i / 1e5) ** FILL_EXPONENT (above the large points by up to 12 %, the Hex27 one 2 % below);
#: SuperLU's L + U (minimum degree) about FILL_SUPERLU times that (2.3 at 31k DOF)
FILL_PER_DOF = 480.0
FILL_EXPONENT = 0.157
FILL_SUPERLU = 3.0
#: CPU time per factor nonzero and solve (a forward and a backward substitution), s (1M DOF: 0.83 s
#: per solve of a 6.2e8 factor)
SOLVE_S_PER_NNZ = 1.4e-9
#: CPU time of the factorisation per (factor nonzero)^1.5 / sqrt(n) (supernodal: flops ~ nnz(L)^2 / n),
#: s (1M DOF: 60-74 s)
FACTOR_S = 4.5e-9


def estimate_reduction(n_dof: int, nnz_k: int, nnz_m: int, n_boundary: int, n_static: int, n_eigenmodes: int,
                       solver: str = "auto", spill: bool = False) -> ReductionEstimate:
    """Expected factor size, peak memory and CPU time of :func:`craig_bampton_rbe2`.

    Parameters
    ----------
    n_dof, nnz_k, nnz_m : int
        DOF and nonzeros of K and M.
    n_boundary : int
        Interface DOF.
    n_static, n_eigenmodes : int
        Static modes (6 per interface after the first) and fixed-interface eigenmodes.
    solver : str
        Factorisation (``"auto"`` resolved as :func:`~feeddrive.mbs_models.fem_solvers.resolve_solver`).
    spill : bool
        M and K on disk while the factor is built (:class:`MatrixStore`): the peak is then the larger
        of the factorisation (``K_ii``'s upper triangle and the factor), the eigen-solver (``M_ii``'s
        upper triangle, the factor and the Lanczos vectors) and the reduced data (M, K and the
        mode basis).

    Returns
    -------
    ReductionEstimate
        From the empirical fill law above (:data:`FILL_PER_DOF`, :data:`FILL_EXPONENT`), measured
        on the bench's box beam and slide; bulkier solids fill more.
    """
    name = resolve_solver(solver)
    n_i = max(n_dof - n_boundary, 1)
    nnz_kii = nnz_k * n_i / max(n_dof, 1)
    factor = min(FILL_PER_DOF * n_i * (n_i / 1e5) ** FILL_EXPONENT, 0.5 * n_i * (n_i + 1.0))
    if name == "superlu":
        factor *= FILL_SUPERLU
    n_modes = n_static + n_eigenmodes
    ncv = max(2 * n_eigenmodes + 1, 20)
    solves = n_static + 1.7 * ncv  # ARPACK: about 1.6 ncv solves for 20 modes (66 at ncv = 41)
    kii = 6.0 * nnz_kii * (2.0 if name == "superlu" else 1.0)  # K_ii's upper triangle (SuperLU: both)
    if name == "cholmod" and cholmod_inplace.available():
        kii = 2.0 * nnz_kii  # in the factor's memory: only its row indices beside the factor's values
    lu = 9.5 * factor  # factor values (+ 18 % supernodal padding: 6.6 GB for 6.95e8 at 1M DOF) and indices
    dense = 8.0 * n_dof * (2 * n_modes + ncv + 6)  # mode basis, M Psi, Lanczos vectors
    if spill:
        memory = max(kii + lu, 6.0 * nnz_m + lu + dense, 12.0 * (nnz_k + nnz_m) + dense)
    else:
        memory = 12.0 * (nnz_k + nnz_m) + kii + lu + dense
    cpu = FACTOR_S * factor ** 1.5 / math.sqrt(n_i) + SOLVE_S_PER_NNZ * factor * solves + 2e-7 * (nnz_k + nnz_m)
    return ReductionEstimate(int(n_dof), float(factor), float(memory), float(cpu), name)


def make_reduction_progress(progress, total: float, desc: str):
    """A tqdm bar for ``progress`` (module docstring), or None (silent)."""
    if progress is None or progress is False:
        return None
    if progress is True:
        stream = sys.stderr
    elif isinstance(progress, str):
        if progress != "auto":
            raise ValueError(f"progress: expected None, True, False, 'auto' or a text stream, got {progress!r}")
        isatty = getattr(sys.stderr, "isatty", None)
        if not (isatty is not None and isatty()):
            return None
        stream = sys.stderr
    elif callable(getattr(progress, "write", None)):
        stream = progress
    else:
        raise ValueError(f"progress: expected None, True, False, 'auto' or a text stream, got {progress!r}")
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, file=stream, unit="step", mininterval=0.25, leave=True,
                bar_format="{desc}: {percentage:3.0f}%|{bar:24}| {n:.0f}/{total:.0f} [{elapsed}<{remaining}]")


def rbe2_boundary_map(nodes: np.ndarray, boundary_nodes, boundary_weights):
    """Boundary DOF and the RBE2 map of the interfaces' rigid motions (exudyn's convention).

    Parameters
    ----------
    nodes : ndarray, shape (n_nodes, 3)
        Node positions, m.
    boundary_nodes : sequence of int arrays
        Node indices per interface (disjoint); the first becomes the floating frame.
    boundary_weights : sequence of float arrays
        Node weights per interface (summing to 1): the interface reference point is the weighted mean.

    Returns
    -------
    dof_b : ndarray of int
        Boundary DOF in interface order, 3 per node.
    T : scipy.sparse.csr_matrix, shape (dof_b.size, 6 (interfaces - 1))
        Rigid motion -> node displacements of all interfaces except the first.
    """
    blocks, dof_b = [], []
    for idx, w in zip(boundary_nodes, boundary_weights):
        idx = np.asarray(idx, dtype=np.int64)
        w = np.asarray(w, dtype=float)
        p0 = (w[:, None] * nodes[idx]).sum(axis=0)
        d = nodes[idx] - p0
        nn = idx.size
        T = np.zeros((nn, 3, 6))
        T[:, [0, 1, 2], [0, 1, 2]] = 1.0
        # Skew(d) = [[0, -dz, dy], [dz, 0, -dx], [-dy, dx, 0]] in the rotation columns
        T[:, 0, 4], T[:, 0, 5] = -d[:, 2], d[:, 1]
        T[:, 1, 3], T[:, 1, 5] = d[:, 2], -d[:, 0]
        T[:, 2, 3], T[:, 2, 4] = -d[:, 1], d[:, 0]
        blocks.append(sp.csr_matrix(T.reshape(3 * nn, 6)))
        dof_b.append((3 * idx[:, None] + np.arange(3)).ravel())
    T_all = sp.block_diag(blocks, format="csr")[:, 6:]
    return np.concatenate(dof_b), T_all.tocsr()


def _select(A, row_mask: np.ndarray, col_index: np.ndarray, n_cols: int, upper: bool = False):
    """Rows ``row_mask`` of the CSR matrix A, columns with ``col_index >= 0`` renumbered to ``col_index``;
    ``upper``: only the entries on or above the diagonal of the renumbered (square) block."""
    counts_per_row = np.diff(A.indptr)
    cols = col_index[A.indices]
    keep = np.repeat(row_mask, counts_per_row)
    keep &= cols >= 0
    if upper:  # the row's new number: its position among the selected rows
        new_row = np.cumsum(row_mask, dtype=col_index.dtype) - 1
        keep &= cols >= np.repeat(new_row, counts_per_row)
        del new_row
    counts = np.add.reduceat(np.append(keep, False), A.indptr[:-1], dtype=np.int64)
    counts[counts_per_row == 0] = 0
    indptr = np.concatenate(([0], np.cumsum(counts[row_mask])))
    index_dtype = np.int32 if indptr[-1] < 2**31 - 1 else np.int64
    data = A.data[keep]
    indices = cols[keep].astype(index_dtype, copy=False)
    del cols, keep
    return sp.csr_matrix((data, indices, indptr.astype(index_dtype)), shape=(int(row_mask.sum()), n_cols))


def split_interior(A, dof_i: np.ndarray, dof_b: np.ndarray, with_boundary: bool = True, upper: bool = False):
    """``A_ii`` (CSR) and ``A_ib`` (CSR, or None) of a CSR matrix, in one pass over its entries each.

    ``upper``: ``A_ii`` as its upper triangle only (what the symmetric factorisations read).
    Memory: the result and a few masks over the entries (fancy indexing would copy the rows twice).
    """
    A = A.tocsr()
    n = A.shape[0]
    index_dtype = np.int32 if n < 2**31 - 1 else np.int64
    rows = np.zeros(n, dtype=bool)
    rows[dof_i] = True
    col_i = np.full(n, -1, dtype=index_dtype)
    col_i[dof_i] = np.arange(dof_i.size, dtype=index_dtype)
    A_ii = _select(A, rows, col_i, dof_i.size, upper=upper)
    A_ib = None
    if with_boundary:
        col_b = np.full(n, -1, dtype=index_dtype)
        col_b[dof_b] = np.arange(dof_b.size, dtype=index_dtype)
        A_ib = _select(A, rows, col_b, dof_b.size)
    return A_ii, A_ib


#: estimated peak memory above which :func:`spill_wanted` moves M and K to disk during the
#: factorisation (bytes; and above this share of the available memory)
SPILL_BYTES = 4e9
SPILL_FRACTION = 0.4


def spill_wanted(estimate: ReductionEstimate, available: float | None = None) -> bool:
    """Whether M and K should leave the memory while ``K_ii`` is factorised (the estimate above
    :data:`SPILL_BYTES` or :data:`SPILL_FRACTION` of the available memory)."""
    from .._util.work_limits import available_memory

    avail = available_memory() if available is None else available
    return estimate.memory_bytes > min(SPILL_BYTES, SPILL_FRACTION * avail)


class MatrixStore:
    """M and K of an FE model, in memory or moved to a temporary folder (``spill``) while the factor
    of ``K_ii`` needs the memory: :func:`craig_bampton_rbe2` reads K for the partition, then M for
    the eigen-solver, and K again after the factor is freed.

    The memory is freed only when nothing else refers to the matrices (the caller hands them over).

    Parameters
    ----------
    mass_matrix, stiffness_matrix : scipy.sparse matrix
    spill : bool
        Write both to a temporary folder (uncompressed NPZ) and keep no copy in memory.
    """

    def __init__(self, mass_matrix, stiffness_matrix, spill: bool = False):
        import tempfile

        self._memory = {"M": mass_matrix.tocsr(), "K": stiffness_matrix.tocsr()}
        self.shape = self._memory["K"].shape
        self.nnz = {k: int(v.nnz) for k, v in self._memory.items()}
        self.spilled = bool(spill)
        self._folder = None
        if spill:
            self._folder = tempfile.TemporaryDirectory(prefix="feeddrive-cb-")
            for key, A in self._memory.items():
                sp.save_npz(f"{self._folder.name}/{key}.npz", A, compressed=False)
            self._memory = {}

    def put(self, key: str, matrix) -> None:
        """Keep ``matrix`` under ``key``: on disk when spilled (no copy left in memory), else in memory."""
        if self.spilled:
            sp.save_npz(f"{self._folder.name}/{key}.npz", matrix, compressed=False)
        else:
            self._memory[key] = matrix

    def discard(self, key: str) -> None:
        """Forget the matrix kept under ``key`` by :meth:`put` (in memory and on disk)."""
        self._memory.pop(key, None)
        if self._folder is not None:
            Path(f"{self._folder.name}/{key}.npz").unlink(missing_ok=True)

    def get(self, key: str, keep: bool = False):
        """Matrix ``"M"``, ``"K"`` or one :meth:`put` there (CSR), read back from disk when spilled
        (kept in memory if ``keep``)."""
        if key in self._memory:
            return self._memory[key]
        A = sp.load_npz(f"{self._folder.name}/{key}.npz").tocsr()
        if keep:
            self._memory[key] = A
        return A

    def close(self) -> None:
        """Remove the temporary folder (the matrices kept in memory stay readable)."""
        if self._folder is not None:
            self._folder.cleanup()
            self._folder = None


def craig_bampton_rbe2(mass_matrix, stiffness_matrix, nodes, boundary_nodes, boundary_weights, n_eigenmodes: int,
                       solver: str = "auto", progress=None, force: bool = False, name: str = "FE model",
                       limits=None, matrices: MatrixStore | None = None, on_stage=None) -> CraigBamptonBasis:
    """Craig-Bampton (RBE2) mode basis of an FE model: static modes and fixed-interface eigenmodes.

    Parameters
    ----------
    mass_matrix, stiffness_matrix : scipy.sparse matrix, shape (n_dof, n_dof)
        M (kg) and K (N/m), symmetric, node-wise interleaved coordinates.
    nodes : ndarray, shape (n_dof / 3, 3)
        Node positions, m.
    boundary_nodes, boundary_weights : sequences of arrays
        Interfaces (see :func:`rbe2_boundary_map`); the first becomes the floating frame.
    n_eigenmodes : int
        Fixed-interface eigenmodes (>= 1).
    solver : str
        Factorisation of ``K_ii`` (:data:`~feeddrive.mbs_models.fem_solvers.SOLVERS`).
    progress : None, bool, "auto" or text stream
        Progress bar (module docstring).
    force : bool
        Run even beyond the work limits (a warning instead of the refusal).
    name : str
        What the messages call the model.
    limits : feeddrive._util.work_limits.WorkLimits, optional
        The limits (default :class:`~feeddrive._util.work_limits.WorkLimits`).
    matrices : MatrixStore, optional
        M and K handed over in a store (then ``mass_matrix`` and ``stiffness_matrix`` are None):
        the reduction drops its own references while the factor lives.
    on_stage : callable, optional
        Called with the name of each stage as it ends (``"split"``, ``"order"``, ``"factorise"``,
        ``"static"``, ``"eigen"``, ``"rayleigh-ritz"``), e.g. to read the memory of each stage.

    Returns
    -------
    CraigBamptonBasis

    Raises
    ------
    feeddrive._util.work_limits.WorkLimitError
        The estimate exceeds the DOF limit or the available memory (unless ``force``).
    numpy.linalg.LinAlgError
        ``K_ii`` is not positive definite (the interfaces do not hold the body).
    """
    from scipy.sparse.linalg import LinearOperator, eigsh

    nodes = np.asarray(nodes, dtype=float)
    if matrices is None:
        M_in, K_in = mass_matrix.tocsr(), stiffness_matrix.tocsr()
        if M_in.shape != K_in.shape:
            raise ValueError(f"{name}: M {M_in.shape} and K {K_in.shape} differ in shape")
        store = MatrixStore(M_in, K_in)
        del M_in, K_in
    else:
        store = matrices
    n = store.shape[0]
    if store.shape != (n, n) or nodes.shape != (n // 3, 3) or n % 3:
        raise ValueError(f"{name}: M and K {store.shape} and nodes {nodes.shape} do not fit together "
                         f"(3 coordinates per node)")
    if len(boundary_nodes) < 1 or len(boundary_nodes) != len(boundary_weights):
        raise ValueError(f"{name}: expected one weight array per interface and at least one interface")
    n_static = 6 * (len(boundary_nodes) - 1)
    n_b = 3 * sum(len(b) for b in boundary_nodes)
    est = estimate_reduction(n, store.nnz["K"], store.nnz["M"], n_b, n_static, n_eigenmodes, solver,
                             spill=store.spilled)
    kwargs = {} if limits is None else {"limits": limits}
    check_work([WorkEstimate(f"the Craig-Bampton reduction of {name} ({est.text()})", n, "dof",
                             memory_bytes=est.memory_bytes, cpu_s=est.cpu_s)], force=force, **kwargs)
    ncv = min(n - n_b, max(2 * n_eigenmodes + 1, 20))
    expected_solves = 3 * ncv
    bar = make_reduction_progress(progress, 4 + expected_solves, f"Craig-Bampton {name} ({n} DOF)")
    cpu = {}

    def stage(label, t0, step=True):
        cpu[label] = time.process_time() - t0
        if bar is not None and step:
            bar.set_postfix_str(label, refresh=False)
            bar.update(1)
        if on_stage is not None:
            on_stage(label)
        return time.process_time()

    try:
        t = time.process_time()
        dof_b, T = rbe2_boundary_map(nodes, boundary_nodes, boundary_weights)
        if np.unique(dof_b).size != dof_b.size:
            raise ValueError(f"{name}: interface node sets overlap (RBE2 interfaces must be disjoint)")
        interior = np.ones(n, dtype=bool)
        interior[dof_b] = False
        dof_i = np.flatnonzero(interior)
        K = store.get("K")
        K_ii, K_ib = split_interior(K, dof_i, dof_b, upper=True)
        del K  # spilled: out of memory while the factor is built
        # M_ii's upper triangle for the eigen-solver, split off now (spilled: waits on disk)
        M_ii, _ = split_interior(store.get("M"), dof_i, dof_b, with_boundary=False, upper=True)
        store.put("M_ii", M_ii)
        del M_ii
        t = stage("split", t)
        # ordered and permuted here, K_ii is the only copy while the factor is built (CHOLMOD)
        perm = fill_reducing_ordering(K_ii, est.solver)
        if perm is not None:
            K_ii = permute_upper(K_ii, perm)
        release_free_memory()  # the holes the mesher or the import left in the heap, for the factor
        t = stage("order", t)
        # handed over: with CHOLMOD the matrix is moved into the factor's memory and consumed there
        handed_over = [K_ii]
        del K_ii
        factor = [factorize_spd(handed_over, est.solver, triangle="upper", permutation=perm)]
        del handed_over, perm  # the factor holds what the solves need
        t = stage("factorise", t)
        nnz = factor[0].nnz
        solver_name = factor[0].name
        solves = [0]
        n_i = dof_i.size

        def op_inv(x):
            solves[0] += 1
            if bar is not None and solves[0] <= expected_solves:
                bar.update(1)
            return factor[0].solve(x)

        def unused(x):
            raise RuntimeError("internal error: ARPACK's shift-invert mode multiplied by K_ii")

        # M_ii as its upper triangle (half of it in memory beside the factor): M_ii x = U x + U^T x - D x
        M_ii = store.get("M_ii")
        M_diag = M_ii.diagonal()
        M_ii_t = M_ii.T  # CSC view, no copy

        def mass_product(x):
            return M_ii @ x + M_ii_t @ x - (M_diag * x.T).T

        v0 = np.sin(1.0 + 0.618033988749895 * np.arange(n_i))  # fixed start vector: deterministic
        lam, vec = eigsh(LinearOperator((n_i, n_i), matvec=unused, dtype=float), k=n_eigenmodes,
                         M=LinearOperator((n_i, n_i), matvec=mass_product, dtype=float),
                         sigma=0.0, which="LM", ncv=ncv, v0=v0,
                         OPinv=LinearOperator((n_i, n_i), matvec=op_inv, dtype=float))
        del v0
        # one Lanczos vector at a time (no n x k temporaries beside the factor)
        m_red = np.column_stack([vec.T @ mass_product(vec[:, j]) for j in range(vec.shape[1])])
        del M_ii, M_ii_t, M_diag
        store.discard("M_ii")
        cpu["arpack"] = time.process_time() - t
        t = stage("eigen", t, step=False)
        # the static modes from the same factor, one interface (6 columns) at a time
        basis = np.zeros((n, n_static + n_eigenmodes))
        if n_static:
            basis[dof_b, :n_static] = T.toarray()
            for j in range(0, n_static, 6):
                basis[dof_i, j:j + 6] = factor[0].solve(-(K_ib @ T[:, j:j + 6]).toarray())
        del K_ib
        factor.clear()  # the factor's memory, before K comes back
        t = stage("static", t)
        # Rayleigh-Ritz on the converged Lanczos vectors: exactly M_ii-orthonormal modes and the
        # Rayleigh quotients (error ~ residual^2) as eigenvalues
        from scipy.linalg import eigh

        def interior_product(A, x):
            """``A_ii x`` through the full matrix (x padded with zeros on the interfaces)."""
            full = np.zeros((n,) + x.shape[1:])
            full[dof_i] = x
            return (A @ full)[dof_i]

        K = store.get("K", keep=True)
        k_red = vec.T @ interior_product(K, vec)
        del K
        lam, q = eigh(0.5 * (k_red + k_red.T), 0.5 * (m_red + m_red.T))
        basis[dof_i, n_static:] = vec @ q
        eig = np.abs(lam)
        cpu["rayleigh-ritz"] = time.process_time() - t
        cpu["eigen"] = cpu["arpack"] + cpu["rayleigh-ritz"]
        cpu["eigen_solves"] = solves[0]
        if on_stage is not None:
            on_stage("rayleigh-ritz")
        if bar is not None:
            bar.n = bar.total
            bar.set_postfix_str("done", refresh=False)
    finally:
        if bar is not None:
            bar.close()
    return CraigBamptonBasis(mode_basis=basis, eigenvalues=eig, solver=solver_name, factor_nnz=nnz,
                             n_interior=int(dof_i.size), n_boundary=int(dof_b.size), cpu_s=cpu)
