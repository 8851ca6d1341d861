"""What a process builds once and reuses: bounded in-memory stores of objects keyed on every input
they are built from.

A parameter study runs many cases in one worker process (a process of the ``processes``
executor, a Dask worker, or this process with ``serial``). What does not change between cases --
the fast engine's identified machine of a machine digest, the compiled code of a symbolic
derivation -- is built by the first case that needs it and then taken from the store of the
worker::

    fm = reuse_store("fast machine").get(key, lambda: FastMachine.identify(...))

A key holds everything the object depends on (a machine's :meth:`~feeddrive.Machine.digest`, the
model kind, the settings, ...): the same key always gives an equal object, so a store changes
the time a case takes, never its result. What is stored must not be changed by its users.

Each store keeps at most ``size`` objects, the least recently used going first (a study over a
varied machine key makes one object per value; the memory stays bounded). The stores are
thread-safe (a Dask worker may run several threads); two threads that miss the same key at once
both build it and the first one's object is kept.

``FEEDDRIVE_REUSE=0`` in the environment turns every store off (each ``get`` builds anew), for
measuring what reuse saves (``bench/bench_study_setup.py``) or ruling it out when debugging.
:func:`reuse_counts` gives how often each store built and reused, so that a case can say what it
built itself.
"""
from __future__ import annotations

import os
import threading
from collections import OrderedDict
from typing import Any, Callable, Hashable

__all__ = ["ReuseStore", "reuse_store", "reuse_enabled", "reuse_counts", "clear_reuse"]

_LOCK = threading.Lock()
_STORES: dict[str, "ReuseStore"] = {}


def reuse_enabled() -> bool:
    """False if ``FEEDDRIVE_REUSE`` is ``0`` (or ``false``, ``no``, ``off``): every store builds anew."""
    return os.environ.get("FEEDDRIVE_REUSE", "1").strip().lower() not in ("0", "false", "no", "off")


class ReuseStore:
    """A bounded, thread-safe map ``key -> object`` of one kind of object (module docstring).

    Parameters
    ----------
    name : str
        What it stores, for :func:`reuse_counts` (e.g. ``"fast machine"``).
    size : int
        Most objects kept (>= 1); the least recently used is dropped first.
    """

    def __init__(self, name: str, size: int):
        if isinstance(size, bool) or not isinstance(size, int) or size < 1:
            raise ValueError(f"ReuseStore {name!r}: size: expected a whole number >= 1, got {size!r}")
        self.name = name
        self.size = size
        self._items: OrderedDict = OrderedDict()
        self._lock = threading.Lock()
        self.builds = 0
        self.reuses = 0

    def get(self, key: Hashable, build: Callable[[], Any]) -> Any:
        """The object of ``key``: the stored one, else ``build()`` (stored, unless reuse is off)."""
        if reuse_enabled():
            with self._lock:
                if key in self._items:
                    self._items.move_to_end(key)
                    self.reuses += 1
                    return self._items[key]
        obj = build()
        with self._lock:
            self.builds += 1
            if not reuse_enabled():
                return obj
            if key in self._items:          # another thread built it meanwhile: keep the first
                return self._items[key]
            self._items[key] = obj
            while len(self._items) > self.size:
                self._items.popitem(last=False)
        return obj

    def clear(self) -> None:
        """Drop every object (the counts stay)."""
        with self._lock:
            self._items.clear()

    def __len__(self) -> int:
        return len(self._items)

    def __repr__(self) -> str:
        return f"ReuseStore({self.name!r}, {len(self)}/{self.size} objects, {self.builds} built, {self.reuses} reused)"


def reuse_store(name: str, size: int = 4) -> ReuseStore:
    """The process's store ``name`` (created with ``size`` on first use)."""
    with _LOCK:
        store = _STORES.get(name)
        if store is None:
            store = _STORES[name] = ReuseStore(name, size)
        return store


def reuse_counts() -> dict[str, tuple[int, int]]:
    """``{store name: (builds, reuses)}`` of this process so far."""
    with _LOCK:
        return {name: (s.builds, s.reuses) for name, s in _STORES.items()}


def clear_reuse() -> None:
    """Empty every store of this process (e.g. after the on-disk caches were changed under it)."""
    with _LOCK:
        stores = list(_STORES.values())
    for s in stores:
        s.clear()
