"""Where the cases of a study run: in this process, in local worker processes, or on Dask.

An executor runs one top-level function over a list of items and yields ``(position, result,
exception)`` triples as the items finish, in any order (exactly one of ``result`` and ``exception``
is None); the caller puts them back in case order. All three are context managers that release
their workers on exit, also on an error or ``KeyboardInterrupt``; :meth:`Executor.drain` then
gives the cases that finished meanwhile, so that the caller can record them.

Per-case ``timeout`` (s): ``processes`` kills the worker, the case fails with ``TimeoutError:
timeout after N s`` and a fresh worker takes its place; ``dask`` cancels the future and restarts
the worker that runs it where the cluster allows (else the task is abandoned and runs on until it
returns); ``serial`` raises ``TimeoutError`` in the study function by ``SIGALRM`` (POSIX, main
thread only; not inside a blocking call into compiled code).

=============  ===================================================================================
``serial``     :class:`SerialExecutor`: one after the other in this process (debugging, profiling)
``processes``  :class:`ProcessExecutor`: local worker processes started with ``spawn``, a
               ``pebble`` process pool (the default; one worker per core)
``dask``       :class:`~.dask_executor.DaskExecutor`: Dask distributed, on the scheduler at ``scheduler`` (e.g.
               ``tcp://10.0.0.5:8786``) or, without one, on a ``LocalCluster`` of processes
=============  ===================================================================================

The function that a worker runs for one case is :func:`feeddrive.parameter_study.tasks.execute_case`.
"""
from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
import pickle
import signal
import threading
import time
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from .dask_executor import DaskExecutor
from .executor_base import Executor, check_timeout, check_workers, timeout_error

__all__ = ["SerialExecutor", "ProcessExecutor", "make_executor", "EXECUTORS", "PARENT_POLL_SECONDS"]

#: Executor names accepted by :func:`make_executor` (and ``feeddrive study --executor``).
EXECUTORS = ("serial", "processes", "dask")


# ------------------------------------------------------------------------- case tasks ---


# -------------------------------------------------------------------------- executors ---


class _Alarm:
    """SIGALRM after ``timeout`` s raises ``TimeoutError`` in the main thread (POSIX)."""

    def __init__(self, timeout: float | None):
        self.timeout = timeout

    def __enter__(self):
        if self.timeout is not None:
            def ring(signum, frame):
                raise timeout_error(self.timeout)
            self._old = signal.signal(signal.SIGALRM, ring)
            signal.setitimer(signal.ITIMER_REAL, self.timeout)
        return self

    def __exit__(self, *exc):
        if self.timeout is not None:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, self._old)


class SerialExecutor(Executor):
    """Run the cases one after the other in this process.

    Notes
    -----
    ``timeout`` uses ``SIGALRM`` and therefore needs POSIX and the main thread (else
    ``ValueError``). The alarm raises ``TimeoutError`` inside the study function the next time
    Python code runs: a case blocked inside compiled code (a long solver call) is stopped only when
    that call returns, and a study function that catches every exception can swallow it. Use the
    ``processes`` executor for a hard limit.
    """

    name = "serial"

    def imap_unordered(self, fn, items, timeout=None):
        timeout = check_timeout(timeout)
        if timeout is not None and (not hasattr(signal, "setitimer")
                                    or threading.current_thread() is not threading.main_thread()):
            raise ValueError("timeout with the serial executor needs SIGALRM (POSIX) and the main thread; "
                             "use executor='processes'")
        for i, item in enumerate(items):
            try:
                with _Alarm(timeout):
                    res = fn(item)
            except Exception as exc:  # noqa: BLE001
                yield i, None, exc
            else:
                yield i, res, None


#: How often a worker process checks that the process that started it is still alive, s.
PARENT_POLL_SECONDS = 0.5


def _watch_parent(parent_pid: int, poll: float) -> None:
    while True:
        time.sleep(poll)
        if os.getppid() != parent_pid:
            os._exit(70)  # orphaned: the study that started us is gone


def _start_watchdog(parent_pid: int, poll: float, blas_threads: int | None = None) -> None:
    """Initializer of a worker process: limits its BLAS to ``blas_threads`` threads (its share of
    the cores, :mod:`feeddrive._util.blas_threads`), notes the worker's own descriptors, which a
    study function then cannot write into (:mod:`.worker_descriptors`), and starts a daemon thread
    that ends the process when its parent is gone (``kill -9`` of the study), also while a case
    runs."""
    from .._util.blas_threads import limit_blas_threads
    from .worker_descriptors import record_worker_descriptors

    if blas_threads is not None:
        limit_blas_threads(blas_threads)
    record_worker_descriptors()
    threading.Thread(target=_watch_parent, args=(parent_pid, poll), daemon=True,
                     name="feeddrive-parent-watchdog").start()


class ProcessExecutor(Executor):
    """Local worker processes (``spawn`` start method), one case per worker at a time: a process
    pool of ``pebble`` (a maintained library for pools with per-task timeouts).

    Parameters
    ----------
    workers : int, optional
        Number of processes; default ``os.cpu_count()`` (never more than there are cases).

    Notes
    -----
    A case that kills its worker process (``os._exit``, a crash in compiled code, the OOM killer)
    fails alone (``BrokenProcessPool``); a fresh worker takes the dead one's place, so the pool
    keeps its size. With ``timeout``, a case running longer has its worker killed and fails with
    ``TimeoutError: timeout after N s``; the pool regrows the same way. Each worker's BLAS takes its
    share of the cores (``cpu_count // workers`` threads, at least one). A case's clock starts when
    its worker has taken it (worker start-up and the import of the study module do not count).

    Workers ignore Ctrl-C: on ``KeyboardInterrupt`` in this process, :meth:`drain` returns the
    cases that finished meanwhile (the caller records them), then :meth:`close` stops the workers.
    A worker whose parent disappears (``kill -9`` of the study) notices within
    :data:`PARENT_POLL_SECONDS` and exits, also in the middle of a case. While a study function
    runs, the worker's own descriptors (the pool's pipes) are out of its reach
    (:mod:`.worker_descriptors`): one that writes into every descriptor fails its case with the
    reason instead of corrupting the pool's channel.

    With ``spawn`` each worker is a fresh interpreter that imports the study function's module, so
    the function must be defined at a module's top level (a script's functions work when the script
    guards its main code with ``if __name__ == "__main__":``).
    """

    name = "processes"

    def __init__(self, workers: int | None = None):
        self.workers = check_workers(workers)
        self._pool = None
        self._futures: dict = {}
        self._used = 0

    def describe(self) -> str:
        n = self._used or self.workers or os.cpu_count() or 1
        return f"processes ({n} worker{'s' if n != 1 else ''}, spawn)"

    def imap_unordered(self, fn, items, timeout=None):
        timeout = check_timeout(timeout)
        if not items:
            return
        for what, obj in (("function", fn), ("first case", items[0])):
            try:
                pickle.dumps(obj)
            except Exception as exc:  # noqa: BLE001
                raise ValueError(f"processes executor: the {what} cannot be sent to worker processes "
                                 f"({type(exc).__name__}: {exc}); define study functions at a module's "
                                 f"top level, or use executor='serial' or 'dask'") from None
        from pebble import ProcessPool

        from .._util.blas_threads import blas_threads_per_worker

        n = min(self.workers or os.cpu_count() or 1, len(items))
        self._used = n
        self.close()
        self._pool = ProcessPool(max_workers=n, context=multiprocessing.get_context("spawn"),
                                 initializer=_start_watchdog,
                                 initargs=(os.getpid(), PARENT_POLL_SECONDS, blas_threads_per_worker(n)))
        self._futures = {self._pool.schedule(fn, (item,), timeout=timeout): i for i, item in enumerate(items)}
        try:
            for future in concurrent.futures.as_completed(list(self._futures)):
                yield self._outcome(future, timeout)
        finally:
            self.close()

    def _outcome(self, future, timeout: float | None) -> tuple[int, Any, BaseException | None]:
        """``(position, result, None)`` or ``(position, None, exception)`` of a finished case."""
        from pebble import ProcessExpired

        pos = self._futures.pop(future)
        try:
            return pos, future.result(), None
        except ProcessExpired as exc:
            return pos, None, BrokenProcessPool(
                f"the worker process died while computing this case (exit code {exc.exitcode}: killed, "
                f"out of memory, or a crash in compiled code)")
        except concurrent.futures.TimeoutError:
            return pos, None, timeout_error(timeout)
        except Exception as exc:  # noqa: BLE001 - the case's own error, or one sending it back
            return pos, None, exc

    def drain(self):
        return [self._outcome(f, None) for f in [f for f in self._futures if f.done() and not f.cancelled()]]

    def close(self) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        for future in self._futures:
            if not future.done():
                future.cancel()
        pool.stop()
        pool.join(10.0)


def make_executor(kind: str | Executor | None = None, *, workers: int | None = None,
                  scheduler: str | None = None) -> Executor:
    """An executor by name (:data:`EXECUTORS`); an :class:`Executor` is returned as it is.

    ``kind=None`` means ``"dask"`` if a ``scheduler`` is given, else ``"processes"``.
    """
    if isinstance(kind, Executor):
        return kind
    if kind is None:
        kind = "dask" if scheduler else "processes"
    if kind not in EXECUTORS:
        raise ValueError(f"executor: expected one of {', '.join(EXECUTORS)}, got {kind!r}")
    if scheduler and kind != "dask":
        raise ValueError(f"scheduler {scheduler!r} given with executor {kind!r}; a scheduler needs executor 'dask'")
    if kind == "serial":
        return SerialExecutor()
    if kind == "processes":
        return ProcessExecutor(workers)
    return DaskExecutor(scheduler, workers)

