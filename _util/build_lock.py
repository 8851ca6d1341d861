"""One build of a cache entry at a time across processes: the second process that misses an entry
waits for the first one's build and reads its entry instead of building it again.

Two processes on one cache folder (the workers of a parameter study, two study commands started
side by side, the workers of a test run) that need the same expensive entry -- a fast-engine
identification, a Craig-Bampton modal model, a symbolic derivation -- at the same time would
otherwise both build it and the second write would replace the first's equal entry::

    with exclusive_entry(path, read) as value:
        if value is None:               # absent: this process builds it, holding the entry's lock
            value = build()
            write(path, value)

:func:`exclusive_entry` reads the entry first without any lock (the common case: it is there). On
a miss it takes the entry's lock, an advisory ``fcntl.flock`` on ``<entry>.lock`` beside it (made
``0600``, like the cache's entries; kept, since removing a lock file races with a process about to
take it), and reads the entry again if it changed while the process waited: the value of the
block is then the other process's entry. The lock is held to the end of the block, i.e. over the
build and the write. A process that dies releases its locks with its file descriptors.

Locks are per process and re-entrant within it (a build that reaches the same entry through a
second path holds its lock already; threads of one process are not kept apart, as in the stores of
:mod:`feeddrive._util.reuse`) and advisory: a process that does not use them is not kept out. Where
``fcntl`` does not exist (not POSIX) or the lock file cannot be made (a read-only cache), the block
runs without the lock: every process builds what it misses, as without this module.
"""
from __future__ import annotations

import contextlib
import os
import threading
from pathlib import Path
from typing import Callable, Iterator, TypeVar

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None

__all__ = ["exclusive_entry", "entry_lock", "lock_path"]

T = TypeVar("T")

#: the lock files this process holds, with their hold counts (re-entrant per process)
_HELD: dict[str, int] = {}
_HELD_LOCK = threading.RLock()


def lock_path(path: str | os.PathLike) -> Path:
    """The lock file of the cache entry ``path``: ``<entry>.lock`` in the entry's folder."""
    p = Path(path)
    return p.with_name(p.name + ".lock")


@contextlib.contextmanager
def entry_lock(path: str | os.PathLike) -> Iterator[bool]:
    """Hold the build lock of the cache entry ``path`` for the block (waiting for another process
    that holds it). Yields True if the lock is held, False where it could not be taken (no
    ``fcntl``, lock file not writable): the block then runs unlocked."""
    name = str(lock_path(path))
    with _HELD_LOCK:
        if name in _HELD:
            _HELD[name] += 1
            reentered = True
        else:
            reentered = False
    if reentered:
        try:
            yield True
        finally:
            with _HELD_LOCK:
                _HELD[name] -= 1
        return
    fd = None
    if fcntl is not None:
        try:
            fd = os.open(name, os.O_RDWR | os.O_CREAT, 0o600)
        except OSError:
            fd = None
    if fd is None:
        yield False
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        with _HELD_LOCK:
            _HELD[name] = 1
        try:
            yield True
        finally:
            with _HELD_LOCK:
                _HELD.pop(name, None)
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def _stamp(path: Path):
    try:
        st = path.stat()
    except OSError:
        return None
    return st.st_ino, st.st_mtime_ns, st.st_size


@contextlib.contextmanager
def exclusive_entry(path: str | os.PathLike, read: Callable[[], T | None]) -> Iterator[T | None]:
    """The cache entry ``path`` as ``read()`` gives it (None: absent or unusable), for a block that
    builds and writes it when it is None (module docstring).

    An entry that is there is returned without a lock. On a miss the block runs holding the
    entry's lock (:func:`entry_lock`); if another process wrote the entry while this one waited for
    the lock, ``read()`` runs again and its value is yielded instead (an entry unchanged since the
    first read is not read twice: an unusable entry is reported once).
    """
    p = Path(path)
    before = _stamp(p)
    value = read()
    if value is not None:
        yield value
        return
    with entry_lock(p):
        if _stamp(p) not in (None, before):
            value = read()
        yield value
