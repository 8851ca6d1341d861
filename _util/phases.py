"""Where the time of a piece of work goes: its CPU and wall time split into named phases.

A parameter study reports per case how its time splits into *set-up* (everything before and
between the runs: building models, planning, feedforward), *simulation* (the engines' runs) and
*metrics* (what is computed from the responses). The code that runs an engine or computes
metrics marks it::

    with phase("simulation"):
        res = run(...)

and the code that runs a case records the marks::

    with phase_record() as rec:
        study_function(machine, settings)
    rec.cpu    # {"setup": s, "simulation": s, "metrics": s}

Time outside any mark counts as ``"setup"`` (:data:`BASE_PHASE`); a mark inside another charges
its time to itself only. Without a record running, :func:`phase` costs next to nothing. Records
are per thread. CPU time is :func:`time.process_time` (the whole process: a worker that runs
one case at a time), wall time :func:`time.perf_counter`.
"""
from __future__ import annotations

import contextlib
import threading
import time
from typing import Iterator

__all__ = ["PHASES", "BASE_PHASE", "PhaseRecord", "phase", "phase_record"]

#: The phases a study case reports, in report order.
PHASES = ("setup", "simulation", "metrics")
#: The phase of time outside any mark.
BASE_PHASE = "setup"

_local = threading.local()


class PhaseRecord:
    """CPU and wall seconds per phase of the work inside one :func:`phase_record`."""

    def __init__(self):
        self.cpu: dict[str, float] = dict.fromkeys(PHASES, 0.0)
        self.wall: dict[str, float] = dict.fromkeys(PHASES, 0.0)
        self._stack = [BASE_PHASE]
        self._mark = (time.process_time(), time.perf_counter())

    def _charge(self) -> None:
        c, w = time.process_time(), time.perf_counter()
        name = self._stack[-1]
        self.cpu[name] = self.cpu.get(name, 0.0) + c - self._mark[0]
        self.wall[name] = self.wall.get(name, 0.0) + w - self._mark[1]
        self._mark = (c, w)

    def _enter(self, name: str) -> None:
        self._charge()
        self._stack.append(name)

    def _exit(self) -> None:
        self._charge()
        self._stack.pop()

    @property
    def cpu_total(self) -> float:
        """CPU seconds of every phase together."""
        return sum(self.cpu.values())

    def as_dict(self) -> dict[str, dict[str, float]]:
        """``{"cpu": {phase: s}, "wall": {phase: s}}``."""
        return {"cpu": dict(self.cpu), "wall": dict(self.wall)}


@contextlib.contextmanager
def phase(name: str) -> Iterator[None]:
    """Charge the time inside to phase ``name`` of the running record (if any)."""
    rec = getattr(_local, "record", None)
    if rec is None:
        yield
        return
    rec._enter(name)
    try:
        yield
    finally:
        rec._exit()


@contextlib.contextmanager
def phase_record() -> Iterator[PhaseRecord]:
    """Record the phases of the work inside (a record inside a record suspends the outer one)."""
    outer = getattr(_local, "record", None)
    if outer is not None:
        outer._charge()
    rec = PhaseRecord()
    _local.record = rec
    try:
        yield rec
    finally:
        rec._charge()
        _local.record = outer
        if outer is not None:
            outer._mark = (time.process_time(), time.perf_counter())
