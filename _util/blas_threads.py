"""One BLAS thread for dense linear algebra on small matrices (:func:`one_blas_thread`).

NumPy's and SciPy's BLAS (OpenBLAS) start a thread per core for every product of matrices above a
few dozen rows. On the matrices of a feed-drive model (a few hundred rows: the fast engine's
sampled matrices, its identification's linearisations) the threads cost more than they share: the
fast engine's identification and tables of the reference machine take 28.2 CPU s and 17.4 s wall
with the library's two threads on 2 cores, 12.1 CPU s and 12.1 s with one
(``bench/bench_fast_engine.py identify``, one run at a load of 0.5), and where two worker processes
run on 2 cores (studies, the test suite) the threads only take turns. Large sparse factorisations
(the Craig-Bampton reduction of a CAD-size body) keep the library's default. A pool of worker
processes on the cores (the parameter studies' processes executor) gives each worker its share of
the cores (:func:`blas_threads_per_worker`, :func:`limit_blas_threads` in the worker), as Dask's
nanny does for its workers.

The limit is set with threadpoolctl (the maintained library for it) and restored on exit; without
threadpoolctl nothing is limited.
"""
from __future__ import annotations

import contextlib
import os

__all__ = ["one_blas_thread", "limit_blas_threads", "blas_threads_per_worker"]


@contextlib.contextmanager
def one_blas_thread():
    """A context in which the BLAS libraries loaded in the process use one thread."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        yield
        return
    with threadpool_limits(limits=1, user_api="blas"):
        yield


def blas_threads_per_worker(workers: int, cores: int | None = None) -> int:
    """BLAS threads of each of ``workers`` processes sharing ``cores`` (default: the machine's):
    ``cores // workers``, at least 1."""
    cores = (os.cpu_count() or 1) if cores is None else int(cores)
    return max(1, cores // max(1, int(workers)))


def limit_blas_threads(threads: int) -> None:
    """Limit the BLAS libraries of this process to ``threads`` threads for the rest of its life
    (a worker process's initializer); without threadpoolctl nothing is limited."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        return
    import numpy  # noqa: F401 - load the BLAS library first, so that the limit reaches it

    threadpool_limits(limits=int(threads), user_api="blas")
