"""CHOLMOD's supernodal Cholesky factor built in the memory that holds the matrix.

CHOLMOD (SuiteSparse) factorises a symmetric positive definite matrix ``A`` supernode by
supernode, in column order: for supernode ``s`` (columns ``k1..k2-1``) it clears the supernode's
block of the factor's values ``Lx`` and copies the columns ``k1..k2-1`` of ``A`` into it, then
updates it from its descendants; ``A`` is never read again. So the columns of ``A`` still to be
read can live in the part of ``Lx`` that is not written yet: here ``A`` (its lower triangle, CSC:
values, then row indices) is copied to the end of a buffer of the factor's size, the caller frees
its own copy, and CHOLMOD is handed that buffer as ``Lx`` (through SuiteSparse's allocator hook
``SuiteSparse_config.malloc_func``, set only while the factorisation runs). The factorisation then
needs the factor's memory and CHOLMOD's dense update workspace, not the matrix beside them. The
buffer is a block of the C library's ``malloc``, so CHOLMOD frees it as its own.

The buffer's size is the smallest for which the write front never reaches a column of ``A`` still
to be read: ``8 Lpx[s+1] <= B - 12 nnz(A) + 8 Ap[Super[s]]`` for every supernode ``s`` (the
factor's supernode pointers from the symbolic analysis), the factor's own size and the matrix's row indices (4 bytes per entry: they follow the values,
so those read already cannot be overwritten before the last values are read).

The matrix is given in its factorisation order (a fill-reducing permutation applied by the caller,
:func:`feeddrive.mbs_models.fem_solvers.permute_upper`): CHOLMOD's natural ordering, no postorder,
so that CHOLMOD factorises the matrix it is given and makes no permuted copy.

CHOLMOD is called through its C interface (ctypes) because its Python wrapper (scikit-sparse
0.4) allocates the factor itself. The interface's layout (``cholmod_common``, ``cholmod_factor``,
``cholmod_sparse``, ``cholmod_dense``) is CHOLMOD 3's (SuiteSparse 4.5 to 5.x); it is checked
against the library's version and the defaults ``cholmod_start`` writes (relaxation parameters,
ordering methods), and :func:`available` says no (the caller then takes scikit-sparse) where the
check fails. CHOLMOD's supernodal module is under the GPL (the optional extra ``cholmod``).
"""
from __future__ import annotations

import ctypes
import ctypes.util
import struct
import threading

import numpy as np

__all__ = ["available", "InplaceCholesky", "CholmodLayoutError"]

#: CHOLMOD's major version whose interface layout this module uses
CHOLMOD_MAJOR = 3

# cholmod_common (CHOLMOD 3): byte offsets of the fields used here, and its size
_COMMON_SIZE = 2664
_SUPERNODAL = 48            # int: CHOLMOD_SIMPLICIAL 0, AUTO 1, SUPERNODAL 2
_ZRELAX = 80                # double[3]
_NRELAX = 104               # size_t[3]
_PRINT = 144                # int
_NMETHODS = 168             # int
_METHOD = 184               # struct cholmod_method_struct[10], 168 bytes each
_METHOD_SIZE = 168
_METHOD_ORDERING = 132      # int, in the method struct
_METHOD_ND_SMALL = 72       # size_t, in the method struct
_POSTORDER = 1864           # int
_ITYPE = 1960               # int: CHOLMOD_INT 0
_STATUS = 1972              # int: CHOLMOD_OK 0, CHOLMOD_NOT_POSDEF 1
_LNZ = 1984                 # double: nonzeros of L of the last analysis
# cholmod_factor (CHOLMOD 3)
_F_N, _F_MINOR, _F_NSUPER, _F_XSIZE, _F_MAXCSIZE = 0, 8, 104, 120, 128
_F_SUPER, _F_PX, _F_IS_SUPER, _F_ITYPE = 144, 160, 184, 192
#: the defaults ``cholmod_start`` writes (CHOLMOD 3), checked before any use
_DEFAULTS = {"grow0": (8, "d", 1.2), "grow1": (16, "d", 1.2), "grow2": (24, "Q", 5), "maxrank": (32, "Q", 8),
             "supernodal_switch": (40, "d", 40.0), "supernodal": (_SUPERNODAL, "i", 1),
             "zrelax": (_ZRELAX, "3d", (0.8, 0.1, 0.05)), "nrelax": (_NRELAX, "3Q", (4, 16, 48)),
             "nmethods": (_NMETHODS, "i", 0), "postorder": (_POSTORDER, "i", 1), "itype": (_ITYPE, "i", 0),
             "method[0].nd_small": (_METHOD + _METHOD_ND_SMALL, "Q", 200)}
#: ``method[k].ordering`` after ``cholmod_start``: GIVEN, AMD, METIS, NESDIS, NATURAL, NESDIS x 3, COLAMD, AMD
_DEFAULT_ORDERINGS = (1, 2, 3, 4, 0, 4, 4, 4, 5, 2)
_CHOLMOD_A = 0              # cholmod_solve: solve A x = b
_CHOLMOD_NATURAL = 0
_CHOLMOD_NOT_POSDEF = 1
_MADV_DONTNEED = 4
_PAGE = 4096


class CholmodLayoutError(RuntimeError):
    """The CHOLMOD library found is not the one whose interface layout this module knows."""


class _Sparse(ctypes.Structure):
    _fields_ = [("nrow", ctypes.c_size_t), ("ncol", ctypes.c_size_t), ("nzmax", ctypes.c_size_t),
                ("p", ctypes.c_void_p), ("i", ctypes.c_void_p), ("nz", ctypes.c_void_p),
                ("x", ctypes.c_void_p), ("z", ctypes.c_void_p), ("stype", ctypes.c_int),
                ("itype", ctypes.c_int), ("xtype", ctypes.c_int), ("dtype", ctypes.c_int),
                ("sorted", ctypes.c_int), ("packed", ctypes.c_int)]


class _Dense(ctypes.Structure):
    _fields_ = [("nrow", ctypes.c_size_t), ("ncol", ctypes.c_size_t), ("nzmax", ctypes.c_size_t),
                ("d", ctypes.c_size_t), ("x", ctypes.c_void_p), ("z", ctypes.c_void_p),
                ("xtype", ctypes.c_int), ("dtype", ctypes.c_int)]


_MALLOC = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_size_t)
_LIB = None  # (cholmod, libc, the allocator hook's address) once loaded and checked, or the error
#: one factorisation at a time sets SuiteSparse's (process-wide) allocator hook
_HOOK_LOCK = threading.Lock()


def _read(buffer, offset: int, fmt: str):
    values = struct.unpack_from("=" + fmt, buffer, offset)
    return values if len(values) > 1 else values[0]


def _load():
    """The CHOLMOD and C libraries, checked (cached); raises CholmodLayoutError or OSError."""
    global _LIB
    if isinstance(_LIB, tuple):
        return _LIB
    if isinstance(_LIB, Exception):
        raise _LIB
    try:
        name = ctypes.util.find_library("cholmod")
        if name is None:
            raise OSError("the CHOLMOD library (libcholmod) is not installed")
        lib = ctypes.CDLL(name)
        libc = ctypes.CDLL(ctypes.util.find_library("c"))
        version = ctypes.c_int * 3
        lib.cholmod_version.restype = ctypes.c_int
        v = version()
        code = lib.cholmod_version(v)
        if code // 1000 != CHOLMOD_MAJOR:
            raise CholmodLayoutError(f"{name}: CHOLMOD version code {code}, this interface knows "
                                     f"CHOLMOD {CHOLMOD_MAJOR}.x")
        common = ctypes.create_string_buffer(_COMMON_SIZE)
        lib.cholmod_start(common)
        for field, (offset, fmt, expected) in _DEFAULTS.items():
            got = _read(common, offset, fmt)
            if got != expected:
                raise CholmodLayoutError(f"{name}: cholmod_common.{field} = {got} after cholmod_start, "
                                         f"expected {expected} (another layout)")
        orderings = tuple(_read(common, _METHOD + k * _METHOD_SIZE + _METHOD_ORDERING, "i") for k in range(10))
        if orderings != _DEFAULT_ORDERINGS:
            raise CholmodLayoutError(f"{name}: cholmod_common.method[].ordering = {orderings} after "
                                     f"cholmod_start, expected {_DEFAULT_ORDERINGS} (another layout)")
        lib.cholmod_finish(common)
        for fn in ("cholmod_analyze", "cholmod_solve"):
            getattr(lib, fn).restype = ctypes.c_void_p
        config = ctypes.c_void_p.in_dll(ctypes.CDLL(ctypes.util.find_library("suitesparseconfig")),
                                        "SuiteSparse_config")
        libc.malloc.restype = ctypes.c_void_p
        libc.malloc.argtypes = [ctypes.c_size_t]
        libc.free.argtypes = [ctypes.c_void_p]
        _LIB = (lib, libc, ctypes.addressof(config))
    except (OSError, CholmodLayoutError, AttributeError, TypeError) as exc:
        _LIB = exc if isinstance(exc, (OSError, CholmodLayoutError)) else CholmodLayoutError(str(exc))
        raise _LIB from None
    return _LIB


def available() -> bool:
    """Whether CHOLMOD's library is found and has the interface layout this module knows."""
    try:
        _load()
    except (OSError, CholmodLayoutError):
        return False
    return True


class InplaceCholesky:
    """The supernodal Cholesky factor ``L L^T = A`` of a symmetric positive definite matrix given
    in its factorisation order, built in the memory that holds the matrix (module docstring).

    Use: ``chol = InplaceCholesky(upper)`` (the symbolic analysis, and the matrix copied into the
    factor's buffer), then drop every other reference to ``upper`` so that its memory is freed,
    then ``chol.factorize()``; ``chol.solve(b)`` afterwards.

    Parameters
    ----------
    upper : scipy.sparse.csr_matrix, shape (n, n)
        The upper triangle with the diagonal, CSR with sorted indices (its arrays, read as CSC,
        are the lower triangle CHOLMOD reads); float64 values, int32 indices.
    relaxed : bool
        CHOLMOD's relaxed amalgamation (its defaults: supernodes merged at the cost of explicit
        zeros in the factor); False (the default here): the fundamental supernodes only, 1.7 %
        fewer stored values on the Hex27 slide at 298k DOF for the same factorisation time.

    Attributes
    ----------
    n : int
        Size of ``A``.
    nnz : int
        Nonzeros of ``L`` (CHOLMOD's exact count from its symbolic analysis; the supernodes'
        explicit zeros not included).
    stored : int
        Values CHOLMOD stores for ``L`` (the supernodes' dense blocks, their upper triangles
        included).
    buffer_bytes : int
        Size of the factor's values with the room the matrix needs, bytes.
    workspace_bytes : int
        CHOLMOD's dense update workspace during the factorisation, bytes.
    in_place : bool or None
        After :meth:`factorize`: whether CHOLMOD took the buffer holding the matrix as its factor
        (False: it allocated another, and the matrix stayed beside it).
    """

    def __init__(self, upper, relaxed: bool = False):
        lib, _, _ = _load()
        n = upper.shape[0]
        if upper.shape != (n, n) or upper.format != "csr" or not upper.has_sorted_indices:
            raise ValueError(f"InplaceCholesky: expected a square CSR matrix with sorted indices, got "
                             f"{upper.format} {upper.shape}")
        if upper.dtype != np.float64 or upper.indices.dtype != np.int32 or upper.indptr.dtype != np.int32:
            raise ValueError(f"InplaceCholesky: expected float64 values and int32 indices, got {upper.dtype}, "
                             f"{upper.indices.dtype}, {upper.indptr.dtype}")
        self.n = int(n)
        self._lib = lib
        self._common = ctypes.create_string_buffer(_COMMON_SIZE)
        self._factor = None
        self._buffer = None
        self.in_place = None
        lib.cholmod_start(self._common)
        c = self._common
        struct.pack_into("=i", c, _PRINT, 0)
        struct.pack_into("=i", c, _SUPERNODAL, 2)
        struct.pack_into("=i", c, _NMETHODS, 1)
        struct.pack_into("=i", c, _METHOD + _METHOD_ORDERING, _CHOLMOD_NATURAL)
        struct.pack_into("=i", c, _POSTORDER, 0)
        if not relaxed:
            struct.pack_into("=3d", c, _ZRELAX, 0.0, 0.0, 0.0)
            struct.pack_into("=3Q", c, _NRELAX, 0, 0, 0)
        self._indptr = np.ascontiguousarray(upper.indptr)
        nnz_a = int(self._indptr[-1])
        self._nnz_a = nnz_a
        pattern = _Sparse(n, n, nnz_a, self._indptr.ctypes.data, upper.indices.ctypes.data, None,
                          upper.data.ctypes.data, None, -1, 0, 1, 0, 1, 1)
        L = lib.cholmod_analyze(ctypes.byref(pattern), c)
        if not L:
            lib.cholmod_finish(c)
            raise MemoryError(f"InplaceCholesky: CHOLMOD's analysis failed (status {_read(c, _STATUS, 'i')})")
        self._factor = ctypes.c_void_p(L)
        head = (ctypes.c_char * 200).from_address(L)
        if (_read(head, _F_N, "Q") != n or _read(head, _F_IS_SUPER, "i") != 1 or _read(head, _F_ITYPE, "i") != 0):
            self._free()
            raise CholmodLayoutError("InplaceCholesky: CHOLMOD's symbolic factor has another layout")
        nsuper = _read(head, _F_NSUPER, "Q")
        self.stored = int(_read(head, _F_XSIZE, "Q"))
        self.workspace_bytes = 8 * int(_read(head, _F_MAXCSIZE, "Q"))
        self.nnz = int(_read(c, _LNZ, "d"))
        super_ = np.ctypeslib.as_array((ctypes.c_int * (nsuper + 1)).from_address(_read(head, _F_SUPER, "Q")))
        px = np.ctypeslib.as_array((ctypes.c_int * (nsuper + 1)).from_address(_read(head, _F_PX, "Q")))
        if super_[-1] != n or px[-1] != self.stored:
            self._free()
            raise CholmodLayoutError("InplaceCholesky: CHOLMOD's supernodes do not add up to the matrix")
        # the smallest buffer whose tail holds the columns still to be read at every supernode
        room = 8 * int(np.max(px[1:].astype(np.int64) - self._indptr[super_[:-1]].astype(np.int64)))
        size = max(8 * self.stored, 12 * nnz_a + room)
        size += (size - 12 * nnz_a) % 8  # the values' region 8-byte aligned
        self.buffer_bytes = int(size)
        _, libc, _ = _load()
        address = libc.malloc(size)
        if not address:
            self._free()
            raise MemoryError(f"InplaceCholesky: {size / 1e9:.2f} GB for the factor are not available")
        self._buffer = address
        values_at = address + size - 12 * nnz_a
        values = np.ctypeslib.as_array((ctypes.c_double * nnz_a).from_address(values_at))
        indices = np.ctypeslib.as_array((ctypes.c_int32 * nnz_a).from_address(values_at + 8 * nnz_a))
        values[:] = upper.data
        indices[:] = upper.indices
        self._matrix = _Sparse(n, n, nnz_a, self._indptr.ctypes.data, values_at + 8 * nnz_a, None,
                               values_at, None, -1, 0, 1, 0, 1, 1)

    def factorize(self) -> None:
        """The numerical factorisation (the matrix in the buffer is consumed).

        Raises
        ------
        numpy.linalg.LinAlgError
            The matrix is not positive definite.
        """
        if self._buffer is None:
            raise RuntimeError("InplaceCholesky: factorize() called twice")
        lib, libc, hook_at = _load()
        want = 8 * self.stored
        handed = [False]
        buffer = self._buffer

        def malloc(size):
            if size == want and not handed[0]:
                handed[0] = True
                return buffer
            return libc.malloc(size)

        hook = _MALLOC(malloc)
        slot = ctypes.c_void_p.from_address(hook_at)  # SuiteSparse_config.malloc_func
        with _HOOK_LOCK:
            previous = slot.value
            slot.value = ctypes.cast(hook, ctypes.c_void_p).value
            try:
                lib.cholmod_factorize(ctypes.byref(self._matrix), self._factor, self._common)
            finally:
                slot.value = previous
        self.in_place = handed[0]
        self._buffer = None
        if handed[0]:
            # the pages past the factor's values (the matrix's last columns and its row indices,
            # read already) back to the system; the block stays valid for CHOLMOD's free()
            start = -(-(buffer + want) // _PAGE) * _PAGE
            end = (buffer + self.buffer_bytes) // _PAGE * _PAGE
            if end > start:
                libc.madvise(ctypes.c_void_p(start), ctypes.c_size_t(end - start), _MADV_DONTNEED)
        else:
            libc.free(buffer)  # CHOLMOD allocated its own factor; the matrix's copy is not needed
        self._matrix = None
        status = _read(self._common, _STATUS, "i")
        minor = _read((ctypes.c_char * 16).from_address(self._factor.value), _F_MINOR, "Q")
        if status == _CHOLMOD_NOT_POSDEF or minor < self.n:
            raise np.linalg.LinAlgError(f"cholmod: the matrix is not positive definite (leading minor "
                                        f"{minor + 1} of {self.n})")
        if status < 0:
            raise MemoryError(f"cholmod: the factorisation failed (status {status})")

    def solve(self, b: np.ndarray) -> np.ndarray:
        """``A^-1 b`` for a vector (n,) or the columns of a matrix (n, k), float64."""
        if self.in_place is None:
            raise RuntimeError("InplaceCholesky: solve() before factorize()")
        b = np.asarray(b, dtype=float)
        vector = b.ndim == 1
        rhs = np.asfortranarray(b.reshape(self.n, -1))
        k = rhs.shape[1]
        dense = _Dense(self.n, k, self.n * k, self.n, rhs.ctypes.data, None, 1, 0)
        X = self._lib.cholmod_solve(_CHOLMOD_A, self._factor, ctypes.byref(dense), self._common)
        if not X:
            raise MemoryError(f"cholmod: the solve failed (status {_read(self._common, _STATUS, 'i')})")
        try:
            head = _Dense.from_address(X)
            out = np.ctypeslib.as_array((ctypes.c_double * (self.n * k)).from_address(head.x))
            x = out.reshape(k, self.n).T.copy() if not vector else out.copy()
        finally:
            self._lib.cholmod_free_dense(ctypes.byref(ctypes.c_void_p(X)), self._common)
        return np.ascontiguousarray(x)

    def _free(self) -> None:
        if self._factor is not None:
            self._lib.cholmod_free_factor(ctypes.byref(self._factor), self._common)
            self._lib.cholmod_finish(self._common)
            self._factor = None
        if self._buffer is not None:
            _load()[1].free(self._buffer)
            self._buffer = None

    def __del__(self):
        try:
            self._free()
        except Exception:  # interpreter shutdown
            pass
