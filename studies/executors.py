"""Where the cases of a study run: in this process, in local worker processes, or on Dask.

An executor runs one top-level function over a list of items and yields ``(position, result,
exception)`` triples as the items finish, in any order (exactly one of ``result`` and ``exception``
is None); the caller puts them back in case order. All three are context managers that release
their workers on exit, also on an error or ``KeyboardInterrupt``.

=============  ===================================================================================
``serial``     :class:`SerialExecutor`: one after the other in this process (debugging, profiling)
``processes``  :class:`ProcessExecutor`: a ``concurrent.futures.ProcessPoolExecutor`` with the
               ``spawn`` start method (the default; one worker per core)
``dask``       :class:`DaskExecutor`: Dask distributed, on the scheduler at ``scheduler`` (e.g.
               ``tcp://10.0.0.5:8786``) or, without one, on a ``LocalCluster`` of processes
=============  ===================================================================================

The function that a worker runs for one case is :func:`execute_case`; it receives a
:class:`CaseTask` (plain, picklable data: the machine as a dict, since a validated
:class:`~feeddrive.Machine` holds read-only mappings that do not pickle) and never raises: a
failing study function becomes a failed :class:`CaseOutcome` with its error type and message.
"""
from __future__ import annotations

import logging
import math
import multiprocessing
import os
import pickle
import time
import traceback as _traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, Mapping, Sequence

import numpy as np

from ..undefined import Undefined

__all__ = ["CaseTask", "CaseOutcome", "execute_case", "check_metrics", "Executor", "SerialExecutor", "ProcessExecutor",
           "DaskExecutor", "make_executor", "EXECUTORS"]

#: Executor names accepted by :func:`make_executor` (and ``feeddrive study --executor``).
EXECUTORS = ("serial", "processes", "dask")


# ------------------------------------------------------------------------- case tasks ---
@dataclass(frozen=True)
class CaseTask:
    """Everything a worker needs for one case (picklable).

    Attributes
    ----------
    index : int
        Case index.
    study : str
        Study name (for messages).
    func : callable
        The study function ``f(machine, settings) -> dict``; top-level, so it pickles by reference.
    machine : dict
        The case's machine as :meth:`Machine.to_dict` (already validated by the caller).
    source : str
        The machine's source name (for messages).
    settings : dict
        The case's settings.
    columns : tuple of str
        The names of the study table's own columns (``case``, the varied keys, ``status``,
        ``error``): a metric of one of these names is refused (:func:`check_metrics`).
    """
    index: int
    study: str
    func: Callable
    machine: Mapping[str, Any]
    source: str
    settings: Mapping[str, Any] = field(default_factory=dict)
    columns: tuple = ()


@dataclass(frozen=True)
class CaseOutcome:
    """What :func:`execute_case` returns for one case."""
    index: int
    ok: bool
    metrics: Mapping[str, float] = field(default_factory=dict)
    error_type: str = ""
    error_message: str = ""
    traceback: str = ""
    seconds: float = 0.0


def check_metrics(study: str, value: Any, columns: Sequence[str] = ()) -> dict[str, float]:
    """Check a study function's return value: a mapping of metric names to real numbers.

    A metric must be a finite number or a declared :class:`~feeddrive.undefined.Undefined`
    (kept as it is); any other NaN or infinity raises ``ValueError``, and so does a metric named
    like one of the table's own ``columns`` (it would overwrite that column in the table, the CSV,
    the report and the figures).
    """
    if not isinstance(value, Mapping):
        raise TypeError(f"study {study!r} returned {type(value).__name__}; expected a dict of metric name -> float")
    out: dict[str, float] = {}
    for k, v in value.items():
        if not isinstance(k, str) or not k:
            raise TypeError(f"study {study!r} returned a metric name {k!r}; expected a non-empty string")
        if k in columns:
            what = "the varied key" if k not in ("case", "status", "error") else "the table column"
            raise ValueError(f"study {study!r}: metric {k!r} has the name of {what} {k!r}; metric names must "
                             f"differ from the table columns ({', '.join(columns)}): rename the metric")
        if isinstance(v, Undefined):
            out[k] = v
            continue
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
            if isinstance(v, np.ndarray) and v.shape == ():
                v = v.item()
            else:
                raise TypeError(f"study {study!r}: metric {k!r} is {type(v).__name__} {v!r}; expected a real number")
        out[k] = float(v)
        if not math.isfinite(out[k]):
            raise ValueError(f"study {study!r}: metric {k!r} is {out[k]!r}; expected a finite number (a metric "
                             f"that can have no value returns feeddrive.undefined.Undefined(reason))")
    return out


def execute_case(task: CaseTask) -> CaseOutcome:
    """Build the case's machine, call the study function and check its metrics. Never raises
    (except ``KeyboardInterrupt``): an exception, ``SystemExit`` included (a study function that
    calls ``sys.exit``), becomes a failed outcome."""
    from ..machine import machine_from_dict

    t0 = time.perf_counter()
    try:
        machine = machine_from_dict(task.machine, source=task.source)
        metrics = check_metrics(task.study, task.func(machine, dict(task.settings)), task.columns)
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - a case failure is data, the study goes on
        return CaseOutcome(task.index, False, error_type=type(exc).__name__,
                           error_message=" ".join(str(exc).split()) or repr(exc),
                           traceback="".join(_traceback.format_exception(exc)),
                           seconds=time.perf_counter() - t0)
    return CaseOutcome(task.index, True, metrics=metrics, seconds=time.perf_counter() - t0)


# -------------------------------------------------------------------------- executors ---
class Executor:
    """Base of the executors: a context manager with :meth:`imap_unordered` and :meth:`describe`."""

    name = "executor"

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Release the workers (idempotent)."""

    def describe(self) -> str:
        """One line for reports, e.g. ``processes (2 workers, spawn)``."""
        return self.name

    def imap_unordered(self, fn: Callable, items: Sequence[Any]) -> Iterator[tuple[int, Any, BaseException | None]]:
        """Yield ``(position, fn(items[position]), None)`` or ``(position, None, exception)``."""
        raise NotImplementedError


class SerialExecutor(Executor):
    """Run the cases one after the other in this process."""

    name = "serial"

    def imap_unordered(self, fn, items):
        for i, item in enumerate(items):
            try:
                res = fn(item)
            except Exception as exc:  # noqa: BLE001
                yield i, None, exc
            else:
                yield i, res, None


def _check_workers(workers: int | None) -> int | None:
    if workers is None:
        return None
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers: expected a whole number >= 1, got {workers!r}")
    return workers


class ProcessExecutor(Executor):
    """Local worker processes (``concurrent.futures.ProcessPoolExecutor``, ``spawn`` start method).

    Parameters
    ----------
    workers : int, optional
        Number of processes; default ``os.cpu_count()`` (never more than there are cases).

    Notes
    -----
    A case that kills its worker process (``os._exit``, a crash in compiled code, the OOM killer)
    breaks the whole pool; the cases lost with it are then run again one at a time in fresh
    single-worker pools, so that only the culprit fails (``BrokenProcessPool``).

    With ``spawn`` each worker is a fresh interpreter that imports the study function's module, so
    the function must be defined at a module's top level (a script's functions work when the script
    guards its main code with ``if __name__ == "__main__":``).
    """

    name = "processes"

    def __init__(self, workers: int | None = None):
        self.workers = _check_workers(workers)
        self._pool: ProcessPoolExecutor | None = None
        self._used = 0

    def describe(self) -> str:
        n = self._used or self.workers or os.cpu_count() or 1
        return f"processes ({n} worker{'s' if n != 1 else ''}, spawn)"

    def imap_unordered(self, fn, items):
        if not items:
            return
        for what, obj in (("function", fn), ("first case", items[0])):
            try:
                pickle.dumps(obj)
            except Exception as exc:  # noqa: BLE001
                raise ValueError(f"processes executor: the {what} cannot be sent to worker processes "
                                 f"({type(exc).__name__}: {exc}); define study functions at a module's "
                                 f"top level, or use executor='serial' or 'dask'") from None
        n = min(self.workers or os.cpu_count() or 1, len(items))
        self._used = n
        lost: list[int] = []
        try:
            # round 1: all items on n workers; a worker that dies breaks the whole pool
            for i, res, exc in self._run_pool(fn, items, range(len(items)), n):
                if isinstance(exc, BrokenProcessPool):
                    lost.append(i)
                else:
                    yield i, res, exc
            # round 2: the items lost with a broken pool, one at a time on a single worker, so that
            # only the item that kills its worker fails (the pool is renewed after each death)
            queue = sorted(lost)
            while queue:
                for i, res, exc in self._run_pool(fn, items, queue, 1):
                    if isinstance(exc, BrokenProcessPool):
                        queue = queue[queue.index(i) + 1:]
                        yield i, None, BrokenProcessPool(
                            "the worker process died while computing this case (killed, out of memory, or "
                            "a crash in compiled code)")
                        break
                    yield i, res, exc
                else:
                    queue = []
        finally:
            self.close()

    def _run_pool(self, fn, items, positions, n):
        """Run ``items[positions]`` on a fresh pool of ``n`` workers; single-worker pools run in order."""
        self.close()
        self._pool = ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn"))
        futures = {}
        for k, i in enumerate(positions):
            try:
                futures[self._pool.submit(fn, items[i])] = i
            except BrokenProcessPool as exc:  # a worker died already: the rest is lost as well
                for j in list(positions)[k:]:
                    yield j, None, exc
                break
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in sorted(done, key=futures.__getitem__):
                exc = f.exception()
                yield futures[f], (None if exc else f.result()), exc

    def close(self) -> None:
        pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


class DaskExecutor(Executor):
    """Dask distributed: an existing scheduler, or a ``LocalCluster`` started (and closed) here.

    Parameters
    ----------
    scheduler : str, optional
        Scheduler address, e.g. ``"tcp://127.0.0.1:8786"``. Without it a ``LocalCluster`` of
        ``workers`` processes with one thread each is started on 127.0.0.1 (no dashboard).
    workers : int, optional
        Worker processes of the local cluster (default ``os.cpu_count()``); ignored with a scheduler.
    timeout : float
        Seconds to wait for the scheduler connection.

    Notes
    -----
    The workers must be able to import the study function's module (``PYTHONPATH`` on the
    workers, or install the package that holds it there). Requires ``dask[distributed]``.
    """

    name = "dask"

    def __init__(self, scheduler: str | None = None, workers: int | None = None, timeout: float = 30.0):
        if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
            raise ValueError(f"scheduler: expected an address like 'tcp://host:8786', got {scheduler!r}")
        self.scheduler = scheduler
        self.workers = _check_workers(workers)
        self.timeout = timeout
        self._client = None
        self._cluster = None
        self._desc = ""

    def _start(self):
        try:
            import distributed
        except ImportError:
            raise ValueError("dask executor: dask.distributed is not installed "
                             "(pip install 'dask[distributed]')") from None
        if self.scheduler:
            try:
                self._client = distributed.Client(self.scheduler, timeout=self.timeout, set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise ValueError(f"dask executor: cannot connect to scheduler {self.scheduler!r} ({exc})") from None
            n = len(self._client.scheduler_info().get("workers", {}))
            self._desc = f"dask (scheduler {self.scheduler}, {n} worker{'s' if n != 1 else ''} at start)"
        else:
            n = self.workers or os.cpu_count() or 1
            self._cluster = distributed.LocalCluster(
                n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                dashboard_address=None, silence_logs=logging.ERROR)
            self._client = distributed.Client(self._cluster, timeout=self.timeout, set_as_default=False)
            self._desc = f"dask (LocalCluster, {n} worker process{'es' if n != 1 else ''}, 1 thread each)"

    def describe(self) -> str:
        return self._desc or (f"dask (scheduler {self.scheduler})" if self.scheduler else "dask (LocalCluster)")

    def imap_unordered(self, fn, items):
        if not items:
            return
        import distributed

        if self._client is None:
            self._start()
        futures = self._client.map(fn, list(items), pure=False)
        position = {f.key: i for i, f in enumerate(futures)}
        try:
            for f in distributed.as_completed(futures, loop=self._client.loop):
                i = position[f.key]
                try:
                    res = f.result()
                except Exception as exc:  # noqa: BLE001 - a lost worker, an unpicklable result, ...
                    yield i, None, exc
                else:
                    yield i, res, None
                f.release()
        finally:
            for f in futures:
                if not f.done():
                    f.cancel()

    def close(self) -> None:
        client, self._client = self._client, None
        cluster, self._cluster = self._cluster, None
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()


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

