"""Tools of the compiled kernels (numba, optional): the decorators, a matrix-vector product, and the
digest of the sources a kernel depends on.

Decorators (plain functions where numba is not installed):

* :data:`njit` -- compiled, kept in numba's on-disk cache;
* :data:`njit_inline` -- a helper inlined into its callers at numba's IR level;
* :data:`njit_loop` -- a loop that allocates nothing (its scratch arrays come from the caller), compiled
  without numba's reference counting (``_nrt=False``): with it every array a helper inlined into the
  loop receives is counted up and down per call (atomic operations), which for
  the controller bank's cycle costs ten times its arithmetic;
* :data:`njit_products` -- products whose sums may be reassociated (vectorised) and fused
  (:func:`matvec`); nothing else is relaxed.

numba's on-disk cache takes a compiled function again while the *file of that function* is
unchanged; a change to code it inlines or calls from another module, or to the module-level
constants it reads there, is not seen (the callee's machine code is linked into the caller's
cached entry), and the stale code would run. The key of a cached entry also holds a hash of the
function's closure (``numba.core.caching`` ``_index_key``), so a kernel built as a closure over
:func:`source_stamp` of every source it depends on is compiled afresh when any of them changes::

    def _compiled(stamp):
        @njit_loop
        def loop(...):
            if stamp == 0:   # the closure: the stamp of the sources is part of the cache key
                ...
        return loop

    loop = _compiled(source_stamp(__file__, other_module.__file__))
"""
from __future__ import annotations

import hashlib
from pathlib import Path

__all__ = ["numba", "njit", "njit_inline", "njit_loop", "njit_products", "matvec", "source_stamp"]

try:  # numba is optional: without it the Python paths run
    import numba
except ImportError:  # pragma: no cover - exercised only without numba
    numba = None

if numba is not None:
    njit = numba.njit(cache=True, nogil=True)
    njit_inline = numba.njit(inline="always", nogil=True)
    njit_loop = numba.njit(cache=True, nogil=True, _nrt=False)
    njit_products = numba.njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
else:  # pragma: no cover - the kernels stay plain Python functions, and are not used
    def njit(f):
        return f

    njit_inline = njit_loop = njit_products = njit


@njit_products
def matvec(A, v, out, r0, r1):
    """``out[r0:r1] = A[r0:r1] v`` (rows of ``A``; the sums reassociated, four rows at a time)."""
    C = A.shape[1]
    r4 = r1 - (r1 - r0) % 4
    for r in range(r0, r4, 4):
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        s3 = 0.0
        for c in range(C):
            vc = v[c]
            s0 += A[r, c] * vc
            s1 += A[r + 1, c] * vc
            s2 += A[r + 2, c] * vc
            s3 += A[r + 3, c] * vc
        out[r] = s0
        out[r + 1] = s1
        out[r + 2] = s2
        out[r + 3] = s3
    for r in range(r4, r1):
        s = 0.0
        for c in range(C):
            s += A[r, c] * v[c]
        out[r] = s


def source_stamp(*files) -> int:
    """A positive 60-bit integer digest of the contents of ``files`` (paths), in their order."""
    h = hashlib.sha256()
    for f in files:
        h.update(Path(f).read_bytes())
    return int(h.hexdigest()[:15], 16) or 1
