"""The Dask executor of the parameter studies: an existing scheduler, or a ``LocalCluster`` started
(and closed) here (:class:`DaskExecutor`; requires ``dask[distributed]``)."""
from __future__ import annotations

import logging
import os
import sys
import time
from typing import Any

from .executor_base import Executor, check_timeout, check_workers, timeout_error

__all__ = ["DaskExecutor"]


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
        Seconds to wait for the scheduler connection (a scheduler that does not answer, or a
        server that is no Dask scheduler: ``ValueError`` after at most this long), and for a
        first worker when the scheduler has none (a message on stderr says so; then
        ``ValueError``).

    Notes
    -----
    With a per-case ``timeout`` at most one case per worker thread is in flight and its clock
    starts when it is submitted; a case that runs longer fails with ``TimeoutError: timeout after
    N s``, its future is cancelled and the worker running it is restarted (workers with a nanny,
    as a ``LocalCluster`` and ``dask worker`` start them); a worker without a nanny cannot be
    stopped, the task is abandoned and runs on until it returns.

    The workers must be able to import the study function's module (``PYTHONPATH`` on the
    workers, or install the package that holds it there). Requires ``dask[distributed]``.
    """

    name = "dask"

    def __init__(self, scheduler: str | None = None, workers: int | None = None, timeout: float = 20.0):
        if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
            raise ValueError(f"scheduler: expected an address like 'tcp://host:8786', got {scheduler!r}")
        self.scheduler = scheduler
        self.workers = check_workers(workers)
        self.timeout = timeout
        self._client = None
        self._cluster = None
        self._desc = ""
        self._live: list = []
        self._reported: set = set()
        self._position: dict = {}

    def _start(self):
        try:
            import distributed
        except ImportError:
            raise ValueError("dask executor: dask.distributed is not installed "
                             "(pip install 'dask[distributed]')") from None
        if self.scheduler:
            self._probe(distributed)   # before a Client exists: a failed Client hangs or complains when collected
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

    def _probe(self, distributed) -> None:
        """Check that a Dask scheduler answers at :attr:`scheduler` within :attr:`timeout`
        seconds (its address parsed, a connection, its identity), else ``ValueError`` saying
        which. A server that accepts connections but is no Dask scheduler made the client wait
        for ever."""
        import asyncio

        from distributed.comm import connect, parse_address

        where = f"dask executor: scheduler {self.scheduler!r}"
        try:
            parse_address(self.scheduler)
            distributed.comm.addressing.parse_host_port(parse_address(self.scheduler)[1])
        except (ValueError, TypeError) as exc:
            raise ValueError(f"{where}: expected an address like 'tcp://host:8786' ({exc})") from None

        connected = []

        async def identity():
            comm = await connect(self.scheduler, timeout=self.timeout)
            connected.append(True)
            try:
                await comm.write({"op": "identity"})
                return await comm.read()
            finally:
                comm.abort()

        try:
            reply = asyncio.run(asyncio.wait_for(identity(), self.timeout))
        except (asyncio.TimeoutError, TimeoutError):
            if not connected:
                raise ValueError(f"dask executor: cannot connect to scheduler {self.scheduler!r} (no connection "
                                 f"within {self.timeout:g} s)") from None
            raise ValueError(f"{where}: no Dask scheduler answered within {self.timeout:g} s") from None
        except (OSError, EOFError) as exc:
            raise ValueError(f"dask executor: cannot connect to scheduler {self.scheduler!r} "
                             f"({type(exc).__name__}: {' '.join(str(exc).split())[:200]})") from None
        except Exception as exc:  # noqa: BLE001 - a server speaking another protocol: any decoding error
            raise ValueError(f"{where}: the server there is not a Dask scheduler ({type(exc).__name__}: "
                             f"{' '.join(str(exc).split())[:120]})") from None
        if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
            raise ValueError(f"{where}: the server there is not a Dask scheduler (identity {str(reply)[:80]!r})")

    def describe(self) -> str:
        return self._desc or (f"dask (scheduler {self.scheduler})" if self.scheduler else "dask (LocalCluster)")

    def imap_unordered(self, fn, items, timeout=None):
        timeout = check_timeout(timeout)
        if not items:
            return
        import distributed

        if self._client is None:
            self._start()
        self._await_workers()
        if timeout is None:
            futures = self._client.map(fn, list(items), pure=False)
        else:  # one case per worker thread in flight, so that a case's clock starts when it can run
            futures = []
        self._position = position = {f.key: i for i, f in enumerate(futures)}
        self._live = list(futures)
        self._reported = set()
        try:
            if timeout is None:
                for f in distributed.as_completed(futures, loop=self._client.loop):
                    yield self._outcome(f, position[f.key])
            else:
                yield from self._run_with_timeout(fn, items, timeout)
        finally:
            for f in self._live:
                if not f.done():
                    f.cancel()

    def _outcome(self, f, i):
        self._reported.add(f.key)
        try:
            res = f.result()
        except Exception as exc:  # noqa: BLE001 - a lost worker, an unpicklable result, ...
            out = (i, None, exc)
        else:
            out = (i, res, None)
        f.release()
        return out

    def _slots(self) -> int:
        info = self._client.scheduler_info().get("workers", {})
        return max(1, sum(int(w.get("nthreads", 1)) for w in info.values()))

    def _run_with_timeout(self, fn, items, timeout):
        queue = list(range(len(items)))[::-1]
        running: dict[Any, tuple[int, float]] = {}  # future -> (position, submitted)
        while queue or running:
            while queue and len(running) < self._slots():
                i = queue.pop()
                f = self._client.submit(fn, items[i], pure=False)
                self._live.append(f)
                self._position[f.key] = i
                running[f] = (i, time.monotonic())
            deadline = min(t for _, t in running.values()) + timeout
            while not any(f.done() for f in running) and time.monotonic() < deadline:
                time.sleep(0.05)  # future states are kept up to date by the client's own thread
            now = time.monotonic()
            for f, (i, t) in list(running.items()):
                if f.done():
                    del running[f]
                    yield self._outcome(f, i)
                elif now - t >= timeout:
                    del running[f]
                    self._abandon(f)
                    self._reported.add(f.key)
                    yield i, None, timeout_error(timeout)

    def _abandon(self, future) -> None:
        """Cancel a timed-out case and restart the worker running it (if the cluster allows)."""
        try:
            busy = [w for w, keys in self._client.processing().items() if future.key in keys]
        except Exception:  # noqa: BLE001
            busy = []
        future.cancel()
        if busy:
            try:
                self._client.restart_workers(busy, timeout=self.timeout, raise_for_error=False)
            except Exception:  # noqa: BLE001 - no nanny: the task runs on until it returns
                pass

    def _await_workers(self) -> None:
        """A scheduler without workers: say so on stderr, wait ``timeout`` s, then fail clearly."""
        if self._cluster is not None or self._client.scheduler_info().get("workers"):
            return
        print(f"feeddrive: dask scheduler {self.scheduler} has no workers; waiting up to {self.timeout:g} s "
              f"for one to connect", file=sys.stderr, flush=True)
        try:
            self._client.wait_for_workers(1, timeout=self.timeout)
        except (TimeoutError, OSError) as exc:
            raise ValueError(f"dask executor: no worker connected to scheduler {self.scheduler} within "
                             f"{self.timeout:g} s ({type(exc).__name__}); start workers "
                             f"(dask worker {self.scheduler}) or use executor='processes'") from None

    def drain(self):
        out = []
        for f in getattr(self, "_live", []):
            if f.key not in self._reported and f.done() and f.status == "finished":
                out.append(self._outcome(f, self._position[f.key]))
        return out

    def close(self) -> None:
        client, self._client = self._client, None
        cluster, self._cluster = self._cluster, None
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
