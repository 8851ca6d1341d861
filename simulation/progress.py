"""Progress of one long simulation run: simulated time against the end time, percentage and the
estimated wall time left (ETA), as one line on a text stream redrawn in place.

The engines (:func:`~feeddrive.simulation.exudyn_engine.simulate`,
:func:`~feeddrive.simulation.lti_engine.simulate_linear` and the ``fast`` engine through
:func:`~feeddrive.simulation.engines.run_engine`) take ``progress``:

* ``None`` (default): the default of the enclosing :func:`progress_default` block, else silent;
* ``False``: silent; ``True``: a bar on ``sys.stderr``; a text stream (anything with ``write``):
  a bar on it; ``"auto"``: a bar on ``sys.stderr`` only when it is a terminal.

The command line (``feeddrive move``) runs its study inside ``progress_default("auto")``, or
``progress_default(False)`` with ``--no-progress``. The bar only reads the simulated time: the
results are the same with and without it.

The bar is throttled in wall time: it is drawn at the first update, then at most once per
``interval`` seconds (default 0.25 s, four lines a second), and once more when the run ends; an
update in between costs one clock read. The ETA is the wall time so far scaled by the simulated
time left over the simulated time done.
"""
from __future__ import annotations

import contextlib
import contextvars
import math
import sys
import time
from typing import Callable, Iterator, TextIO

__all__ = ["Progress", "make_progress", "progress_stream", "progress_default", "PROGRESS_INTERVAL_S"]

#: s of wall time between two drawn bars
PROGRESS_INTERVAL_S = 0.25

#: the ``progress`` an engine uses when given None; set only inside :func:`progress_default`
_DEFAULT: contextvars.ContextVar = contextvars.ContextVar("feeddrive_progress_default", default=False)


def _clock_text(seconds: float) -> str:
    """``m:ss`` (or ``h:mm:ss``) of a wall time, ``--:--`` when unknown."""
    if not math.isfinite(seconds) or seconds < 0:
        return "--:--"
    s = int(round(seconds))
    h, rest = divmod(s, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class Progress:
    """A progress bar of one run of ``t_end`` simulated seconds on ``stream``.

    Parameters
    ----------
    t_end : float
        Simulated end time, s (> 0).
    stream : text stream
        Where the bar goes (``write``, optionally ``flush``).
    label : str
        Text before the bar (e.g. the engine).
    interval : float
        Least wall time between two drawn bars, s.
    clock : callable
        Wall clock, s (default ``time.monotonic``).
    width : int
        Characters of the bar itself.
    """

    def __init__(self, t_end: float, stream: TextIO, *, label: str = "", interval: float = PROGRESS_INTERVAL_S,
                 clock: Callable[[], float] = time.monotonic, width: int = 24):
        t_end = float(t_end)
        if not (math.isfinite(t_end) and t_end > 0):
            raise ValueError(f"Progress: t_end: expected a finite number > 0 (simulated s), got {t_end!r}")
        if not (math.isfinite(interval) and interval >= 0):
            raise ValueError(f"Progress: interval: expected a finite number >= 0 (wall s), got {interval!r}")
        self.t_end, self.stream, self.label = t_end, stream, label
        self.interval, self.clock, self.width = float(interval), clock, int(width)
        self.start = clock()
        self.t = 0.0
        self.draws = 0
        self.finished = False
        self._next = -math.inf
        self._length = 0

    def update(self, t: float) -> None:
        """The run has reached simulated time ``t`` (s); draws the bar if ``interval`` has passed."""
        self.t = t
        now = self.clock()
        if now >= self._next and not self.finished:
            self._draw(now)

    def finish(self, t: float | None = None) -> None:
        """Draw the last bar (at ``t``, default the last simulated time) and end its line; once."""
        if self.finished:
            return
        if t is not None:
            self.t = t
        self._draw(self.clock())
        self.finished = True
        self.stream.write("\n")
        self._flush()

    def line(self, now: float) -> str:
        """The text of the bar at wall time ``now``."""
        frac = min(max(self.t / self.t_end, 0.0), 1.0)
        full = int(frac * self.width)
        bar = "#" * full + "-" * (self.width - full)
        elapsed = now - self.start
        eta = 0.0 if frac >= 1.0 else (elapsed * (1.0 - frac) / frac if frac > 0 else math.inf)
        digits = max(3, min(6, 2 - int(math.floor(math.log10(self.t_end)))))
        head = f"{self.label} " if self.label else ""
        return (f"{head}[{bar}] {self.t:.{digits}f} / {self.t_end:.{digits}f} s {100.0 * frac:5.1f} % "
                f"ETA {_clock_text(eta)}")

    def _draw(self, now: float) -> None:
        text = self.line(now)
        pad = " " * max(self._length - len(text), 0)
        self.stream.write("\r" + text + pad)
        self._flush()
        self._length = len(text)
        self.draws += 1
        self._next = now + self.interval

    def _flush(self) -> None:
        flush = getattr(self.stream, "flush", None)
        if flush is not None:
            flush()


def _is_terminal(stream) -> bool:
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty()) if isatty is not None else False
    except (ValueError, OSError):  # a closed stream
        return False


def progress_stream(progress) -> TextIO | None:
    """The stream a progress bar of ``progress`` goes to (module docstring: ``None`` the default of
    the enclosing :func:`progress_default` block, ``False`` none, ``True`` ``sys.stderr``, a text
    stream itself, ``"auto"`` ``sys.stderr`` when it is a terminal), or None: silent. Shared by
    every long run that draws a bar (the engines here, the fit's solver)."""
    if progress is None:
        progress = _DEFAULT.get()
    if progress is False:
        return None
    if progress is True:
        return sys.stderr
    if isinstance(progress, str):
        if progress != "auto":
            raise ValueError(f"progress: expected None, True, False, 'auto' or a text stream, got {progress!r}")
        return sys.stderr if _is_terminal(sys.stderr) else None
    if callable(getattr(progress, "write", None)):
        return progress
    raise ValueError(f"progress: expected None, True, False, 'auto' or a text stream, got {progress!r}")


def make_progress(progress, t_end: float, label: str = "") -> Progress | None:
    """The :class:`Progress` an engine draws for ``progress`` (module docstring), or None (silent)."""
    stream = progress_stream(progress)
    return None if stream is None else Progress(t_end, stream, label=label)


@contextlib.contextmanager
def progress_default(progress) -> Iterator[None]:
    """Inside the block, an engine given ``progress=None`` uses ``progress`` (True, False, "auto" or a
    stream); the previous default is restored after it."""
    if not (progress is True or progress is False or progress == "auto"
            or callable(getattr(progress, "write", None))):
        raise ValueError(f"progress_default: expected True, False, 'auto' or a text stream, got {progress!r}")
    token = _DEFAULT.set(progress)
    try:
        yield
    finally:
        _DEFAULT.reset(token)
