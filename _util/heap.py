"""Give the process's freed heap memory back to the operating system.

NumPy arrays up to glibc's mmap threshold (which grows to 32 MB as large blocks are freed) live
on the C heap; freed between others, they leave holes that stay resident. After building
many such arrays (a mesher's quadrature data), :func:`release_free_memory` returns those pages
(glibc's ``malloc_trim``), so that what follows (a sparse factor of several GB) finds them. Where
the C library is not glibc it does nothing.
"""
from __future__ import annotations

import ctypes
import ctypes.util

__all__ = ["release_free_memory"]

_TRIM = []


def _malloc_trim():
    if not _TRIM:
        fn = None
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
            fn = getattr(libc, "malloc_trim", None)
        except OSError:
            fn = None
        if fn is not None:
            fn.argtypes = [ctypes.c_size_t]
            fn.restype = ctypes.c_int
        _TRIM.append(fn)
    return _TRIM[0]


def release_free_memory() -> bool:
    """Return the free pages of the C heap to the operating system; True if there was a way to."""
    fn = _malloc_trim()
    if fn is None:
        return False
    fn(0)
    return True
