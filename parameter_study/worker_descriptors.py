"""A worker process's own file descriptors, out of a study function's reach while it runs.

A worker of the ``processes`` executor talks to the study through pipes (the pool's result
channel, the process sentinel, the resource tracker of :mod:`multiprocessing`). A study function
that writes into descriptors it did not open (``os.write`` to every number 0..N: a library that
mistakes descriptors) would put bytes into them that are no message: the study's side of the
pool reads garbage and waits for the rest of a message that never comes, until the case's
timeout. No framing makes garbage in a pipe harmless, so the descriptors are not there to write
into while the study function runs:

* :func:`record_worker_descriptors` (the pool's initializer, before any case) notes the writable
  descriptors the worker holds above 2;
* :func:`hidden_descriptors` (around each study-function call, :func:`~.tasks.execute_case`) keeps
  an ``O_PATH`` handle of each of them and of the given extra descriptors (the saved terminal of
  the output capture), replaces the descriptor by a sink (a temporary file; the resource tracker's
  by ``/dev/null``, since :mod:`multiprocessing` itself writes there when a study function makes a
  semaphore) and afterwards reopens the original through ``/proc/self/fd`` onto the same number
  (the same pipe, device or file; a regular file in append mode). Bytes that reached the sink
  make the case fail (:class:`DescriptorWriteError`, naming how many and where); they never
  reach the study.

Linux only (``O_PATH``, ``/proc/self/fd``); elsewhere nothing is hidden. Sockets cannot be
reopened that way and stay visible (a Dask worker's connections; the ``serial`` executor's
process is the study's own and records nothing).
"""
from __future__ import annotations

import contextlib
import fcntl
import os
import stat
import tempfile
from typing import Iterable, Iterator

__all__ = ["DescriptorWriteError", "record_worker_descriptors", "recorded_descriptors", "hidden_descriptors",
           "written_message", "SUPPORTED"]

#: whether this system can hide descriptors (``O_PATH`` and ``/proc/self/fd``)
SUPPORTED = hasattr(os, "O_PATH") and os.path.isdir("/proc/self/fd")

_recorded: tuple[int, ...] | None = None   # None: not a worker (nothing recorded, nothing hidden)


class DescriptorWriteError(RuntimeError):
    """A study function wrote into descriptors of its worker process that it did not open."""


def _writable(fd: int) -> bool:
    try:
        mode = os.fstat(fd).st_mode
        flags = fcntl.fcntl(fd, fcntl.F_GETFL)
    except OSError:
        return False
    return (flags & os.O_ACCMODE) in (os.O_WRONLY, os.O_RDWR) and not stat.S_ISSOCK(mode)


def record_worker_descriptors() -> tuple[int, ...]:
    """Note the writable descriptors above 2 this process holds now (pipes, devices, files; not
    sockets): the worker's own, before any study code ran. Returns them."""
    global _recorded
    if not SUPPORTED:
        return ()
    fds = sorted(int(n) for n in os.listdir("/proc/self/fd") if n.isdigit())
    _recorded = tuple(fd for fd in fds if fd > 2 and _writable(fd))
    return _recorded


def recorded_descriptors() -> tuple[int, ...]:
    """The descriptors :func:`record_worker_descriptors` noted in this process (empty: none, or
    not a worker)."""
    return _recorded or ()


def _tracker_fd() -> int | None:
    try:
        from multiprocessing import resource_tracker

        fd = getattr(resource_tracker._resource_tracker, "_fd", None)
    except Exception:  # noqa: BLE001 - an interpreter without it
        return None
    return fd if isinstance(fd, int) else None


@contextlib.contextmanager
def hidden_descriptors(extra: Iterable[int] = ()) -> Iterator[dict]:
    """While the block runs, the recorded descriptors and ``extra`` are sinks (module docstring);
    nothing is hidden in a process that recorded none (not a worker).

    Yields a dict that holds, after the block, ``"written"``: the bytes that reached the sinks,
    and ``"where"``: the descriptors hidden (number -> what it was, e.g. ``"pipe:[1234]"``).
    In a process forked inside the block nothing is restored (it must end there).
    """
    report: dict = {"written": 0, "where": {}}
    fds = [fd for fd in dict.fromkeys((*_recorded, *extra)) if fd > 2 and _writable(fd)] \
        if SUPPORTED and _recorded is not None else []
    if not fds:
        yield report
        return
    pid = os.getpid()
    tracker = _tracker_fd()
    saved = []   # (fd, O_PATH handle, access flags, inheritable, regular file)
    sink = tempfile.TemporaryFile()
    null = os.open(os.devnull, os.O_WRONLY | os.O_CLOEXEC)
    try:
        for fd in fds:
            try:
                where = os.readlink(f"/proc/self/fd/{fd}")
                handle = os.open(f"/proc/self/fd/{fd}", os.O_PATH | os.O_CLOEXEC)
            except OSError:
                continue
            flags = fcntl.fcntl(fd, fcntl.F_GETFL)
            saved.append((fd, handle, flags, os.get_inheritable(fd), stat.S_ISREG(os.fstat(fd).st_mode)))
            report["where"][fd] = where
            os.dup2(null if fd == tracker else sink.fileno(), fd, inheritable=False)
        yield report
    finally:
        if os.getpid() == pid:
            for fd, handle, flags, inheritable, regular in saved:
                # non-blocking, so that a pipe whose reader is gone cannot block the worker here
                access = (flags & os.O_ACCMODE) | os.O_NONBLOCK | (os.O_APPEND if regular else 0)
                try:
                    new = os.open(f"/proc/self/fd/{handle}", access | os.O_CLOEXEC)
                    fcntl.fcntl(new, fcntl.F_SETFL, (flags & (os.O_NONBLOCK | os.O_APPEND))
                                | (os.O_APPEND if regular else 0))
                except OSError:  # nobody reads it any more: what is written there goes nowhere
                    new = os.open(os.devnull, os.O_WRONLY | os.O_CLOEXEC)
                os.dup2(new, fd, inheritable=inheritable)
                os.close(new)
                os.close(handle)
            report["written"] = os.fstat(sink.fileno()).st_size
            os.close(null)
            sink.close()


def written_message(report: dict) -> str:
    """The reason of a case whose study function wrote into hidden descriptors (``report`` of
    :func:`hidden_descriptors` with bytes written)."""
    where = ", ".join(f"{fd} ({what})" for fd, what in report["where"].items())
    return (f"the study function wrote {report['written']} bytes into file descriptors of its worker process that "
            f"it did not open ({where}: the worker's channels to the study); they were discarded, and the case "
            f"is failed since its process state cannot be trusted")
