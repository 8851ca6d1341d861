"""One case of a parameter study as a worker runs it: the task (plain, picklable data), the outcome,
and :func:`execute_case`, which never raises: a failing study function becomes a failed
:class:`CaseOutcome` with its error type and message.

Each outcome says where its time went (:attr:`CaseOutcome.timing`): CPU and wall seconds of
set-up, simulation and metrics (:mod:`feeddrive._util.phases`), the worker process that ran it,
the how-manieth case of that worker it was, and what it built rather than reused
(:mod:`feeddrive._util.reuse`: the first case of a worker builds what later cases reuse).

A :class:`CaseTask` carries the machine as a dict, since a validated :class:`~feeddrive.Machine`
holds read-only mappings that do not pickle.
"""
from __future__ import annotations

import contextlib
import math
import os
import socket
import sys
import tempfile
import time
import traceback as _traceback
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, Mapping, Sequence

import numpy as np

from .._util.phases import phase_record
from .._util.reuse import reuse_counts
from .._util.undefined import Undefined

__all__ = ["CaseTask", "CaseOutcome", "execute_case", "check_metrics"]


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
    """What :func:`execute_case` returns for one case.

    ``timing``: ``{"cpu": {phase: s}, "wall": {phase: s}, "worker": "host:pid", "worker_case": n,
    "built": [store names]}`` (the phases of :data:`feeddrive._util.phases.PHASES`; ``worker_case``
    counts from 1 in each worker process; ``built``: the reuse stores this case built an object
    of); empty for a case that never reached a worker.
    """
    index: int
    ok: bool
    metrics: Mapping[str, float] = field(default_factory=dict)
    error_type: str = ""
    error_message: str = ""
    traceback: str = ""
    seconds: float = 0.0
    timing: Mapping[str, Any] = field(default_factory=dict)


def check_metrics(study: str, value: Any, columns: Sequence[str] = ()) -> dict[str, float]:
    """Check a study function's return value: a mapping of metric names to real numbers.

    A metric must be a finite number or a declared :class:`~feeddrive._util.undefined.Undefined`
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
                             f"that can have no value returns feeddrive.parameter_study.Undefined(reason))")
    return out


_cases_here = 0   # cases this process has started (the how-manieth case of a worker)


def _timing(rec, before: Mapping[str, tuple]) -> dict[str, Any]:
    after = reuse_counts()
    built = sorted(n for n, (b, _) in after.items() if b > before.get(n, (0, 0))[0])
    return {**rec.as_dict(), "worker": f"{socket.gethostname()}:{os.getpid()}", "worker_case": _cases_here,
            "built": built}


#: the end of a study function's output kept with a failed case, characters
OUTPUT_TAIL = 4000


@contextlib.contextmanager
def _captured_output() -> Iterator[Any]:
    """The process's standard output and error go to a temporary file while the block runs: file
    descriptors 1 and 2 (what compiled code and child processes print) and Python's
    ``sys.stdout``/``sys.stderr`` (which need not write to them: a notebook, a test's capture). A
    study function that prints a lot can neither block on a full pipe nobody reads nor garble the
    progress bar. Yields ``(file, saved)``: the temporary file (None: no descriptors to spare, the
    output stays where it goes) and the descriptors that keep the original standard output and
    error meanwhile. The caller closes the file (closed here if the block raises)."""
    import io

    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):
            pass
    sink = text = None
    saved: list[int] = []
    try:
        sink = tempfile.TemporaryFile()
        saved += [os.dup(1), os.dup(2)]
        text = io.TextIOWrapper(io.FileIO(os.dup(sink.fileno()), "w"), encoding="utf-8", errors="replace",
                                write_through=True)
    except OSError:  # no descriptors to spare: the output stays where it goes
        for fd in saved:
            os.close(fd)
        if sink is not None:
            sink.close()
        yield None, ()
        return
    streams = (sys.stdout, sys.stderr)
    try:
        os.dup2(sink.fileno(), 1)
        os.dup2(sink.fileno(), 2)
        sys.stdout = sys.stderr = text
        yield sink, tuple(saved)
    except BaseException:
        sink.close()   # the block raised: nobody reads the output
        raise
    finally:
        sys.stdout, sys.stderr = streams
        try:
            text.close()
        except (OSError, ValueError):
            pass
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        os.close(saved[0])
        os.close(saved[1])


def _tail(sink) -> str:
    if sink is None:
        return ""
    try:
        size = sink.seek(0, os.SEEK_END)
        sink.seek(max(0, size - 4 * OUTPUT_TAIL))
        text = sink.read().decode("utf-8", errors="replace")
    except (OSError, ValueError):
        return ""
    return text[-OUTPUT_TAIL:]


def execute_case(task: CaseTask) -> CaseOutcome:
    """Build the case's machine, call the study function and check its metrics. Never raises
    (except ``KeyboardInterrupt``): an exception, ``SystemExit`` included (a study function that
    calls ``sys.exit``), becomes a failed outcome. The outcome's ``timing`` splits the case's time
    (module docstring).

    What the function prints goes to a temporary file (the end of it is kept with a failed case,
    after its traceback). A process that the study function forked and that returns from it (or
    raises out of it) ends there (``os._exit``): only the process that took the case records it.
    In a worker of the ``processes`` executor the worker's own descriptors are out of the study
    function's reach while it runs (:mod:`.worker_descriptors`): a function that wrote into them
    fails with :class:`~.worker_descriptors.DescriptorWriteError`.
    """
    from ..config.machine import machine_from_dict
    from .worker_descriptors import DescriptorWriteError, hidden_descriptors, written_message

    global _cases_here
    _cases_here += 1
    before = reuse_counts()
    t0 = time.perf_counter()
    pid = os.getpid()
    failure = None
    with _captured_output() as (sink, terminal), phase_record() as rec:
        with hidden_descriptors(terminal) as scribbled:
            try:
                machine = machine_from_dict(task.machine, source=task.source)
                metrics = check_metrics(task.study, task.func(machine, dict(task.settings)), task.columns)
            except (Exception, SystemExit) as exc:  # noqa: BLE001 - a case failure is data, the study goes on
                if os.getpid() != pid:
                    os._exit(0)   # a forked child of the study function: it must not return into the worker
                failure = exc
            except BaseException:
                if os.getpid() != pid:
                    os._exit(0)
                raise
            if os.getpid() != pid:
                os._exit(0)
        if scribbled["written"]:
            also = "" if failure is None else f"; it also raised {type(failure).__name__}: {failure}"
            failure = DescriptorWriteError(written_message(scribbled) + also)
    try:
        if failure is None:
            return CaseOutcome(task.index, True, metrics=metrics, seconds=time.perf_counter() - t0,
                               timing=_timing(rec, before))
        tail = _tail(sink)
    finally:
        if sink is not None:
            sink.close()
    trace = "".join(_traceback.format_exception(failure))
    if tail.strip():
        trace = f"{trace}\noutput of the study function (end):\n{tail}"
    return CaseOutcome(task.index, False, error_type=type(failure).__name__,
                       error_message=" ".join(str(failure).split()) or repr(failure),
                       traceback=trace, seconds=time.perf_counter() - t0, timing=_timing(rec, before))
