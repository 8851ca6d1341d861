"""Interrupts of a command: Ctrl-C (SIGINT) and SIGTERM end it with one line and the exit codes of a
shell (130, 143), wherever they arrive.

:func:`catch_interrupts` turns both signals into a :class:`KeyboardInterrupt` in the main thread
and records which arrived first, so that an interrupt that a library turns into an error of its
own (Exudyn reports an exception raised in a pre-step function as a solver failure, with the
Python frames in its message) is still recognised: :attr:`Interrupts.signum` is set.
"""
from __future__ import annotations

import contextlib
import signal
import threading
from dataclasses import dataclass
from typing import Iterator

__all__ = ["Interrupts", "catch_interrupts", "EXIT_CODES"]

#: exit code of a command ended by a signal: 128 + the signal number, as a shell reports it
EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}


@dataclass
class Interrupts:
    """The first interrupting signal of a command (None: none arrived)."""

    signum: int | None = None

    @property
    def exit_code(self) -> int:
        return EXIT_CODES.get(self.signum, 130)

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name if self.signum else "SIGINT"


@contextlib.contextmanager
def catch_interrupts() -> Iterator[Interrupts]:
    """While the block runs, SIGINT and SIGTERM raise :class:`KeyboardInterrupt` (recorded in the
    yielded :class:`Interrupts`); the previous handlers are restored afterwards. Outside the main
    thread nothing is installed (Python delivers signals to the main thread only)."""
    state = Interrupts()

    def handler(signum, frame):
        if state.signum is None:
            state.signum = signum
        raise KeyboardInterrupt(signal.Signals(signum).name)

    if threading.current_thread() is not threading.main_thread():
        yield state
        return
    previous = {s: signal.getsignal(s) for s in EXIT_CODES}
    for s in EXIT_CODES:
        signal.signal(s, handler)
    try:
        yield state
    finally:
        for s, h in previous.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
