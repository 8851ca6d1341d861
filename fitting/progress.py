"""The progress bar of a fit: a tqdm bar, one step per solver stage, the model evaluations counted.

:func:`~.run.fit` and ``feeddrive fit`` take ``progress`` as every long run of the package does
(:func:`feeddrive.simulation.progress.progress_stream`): ``None`` (default) the default of an
enclosing :func:`~feeddrive.simulation.progress.progress_default` block, else silent; ``False``
silent; ``True`` a bar on ``sys.stderr``; a text stream: a bar on it; ``"auto"`` a bar on
``sys.stderr`` when it is a terminal. The command line runs the fit with ``"auto"`` (a bar when
stderr is a terminal), ``--no-progress`` with none.

The steps of the bar: the screening of the multi-start candidates (the first band's cost at each),
each candidate solved on the first band, each further band of the continuation, and the
identifiability (the final Jacobian, and the candidate measurements for an undetermined key);
with ``strategy="lm"`` the solve and the identifiability. Its text names the running step and
counts the model evaluations as they happen (each a linearisation per pose and friction state
and the loops closed), and the cost a finished stage reached; the elapsed time and the estimate
of the time left are tqdm's, from the steps done. The bar only reads the solver's counters: the
fit is the same with and without it.
"""
from __future__ import annotations

import time

__all__ = ["FitProgress", "REFRESH_S"]

#: s of wall time between two redrawn bars while a step runs
REFRESH_S = 0.25


class FitProgress:
    """The bar of one fit (module docstring); silent when ``progress`` asks for none.

    Parameters
    ----------
    progress : None, bool, "auto" or text stream
        As :func:`feeddrive.simulation.progress.progress_stream`.
    clock : callable
        Wall clock, s (default ``time.monotonic``).
    """

    def __init__(self, progress=None, clock=time.monotonic):
        from ..simulation.progress import progress_stream

        self.stream = progress_stream(progress)
        self.clock = clock
        self.bar = None                  # drawn from :meth:`begin` on, when the steps are known
        self.step_text, self.last_cost, self.n_evaluations = "", "", 0
        self._drawn = -float("inf")

    @property
    def active(self) -> bool:
        return self.stream is not None and self.bar is not None

    def begin(self, n_steps: int) -> None:
        """The fit will take ``n_steps`` steps (the solver knows them once it has its bands)."""
        if self.stream is None:
            return
        from tqdm.auto import tqdm

        if self.bar is not None:
            self.bar.close()
        self.bar = tqdm(total=int(n_steps), desc="fit", unit="step", file=self.stream, dynamic_ncols=True,
                        leave=True, mininterval=REFRESH_S)
        self._show(force=True)

    def step(self, text: str) -> None:
        """A step starts: ``text`` names it (e.g. ``band up to 120 Hz``)."""
        self.step_text = text
        self._show(force=True)

    def done(self, cost: float | None = None) -> None:
        """The running step has finished (at ``cost``, the solver's, when it has one)."""
        if cost is not None:
            self.last_cost = f"cost {cost:.3g}"
        if self.active:
            self.bar.update(1)
            self._show(force=True)

    def evaluated(self, n_evaluations: int) -> None:
        """The model has been evaluated ``n_evaluations`` times so far (redrawn at most every :data:`REFRESH_S`)."""
        self.n_evaluations = int(n_evaluations)
        self._show()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()

    def _show(self, force: bool = False) -> None:
        if not self.active:
            return
        now = self.clock()
        if not force and now - self._drawn < REFRESH_S:
            return
        parts = [p for p in (self.step_text, f"{self.n_evaluations} evaluations", self.last_cost) if p]
        self.bar.set_postfix_str(", ".join(parts), refresh=True)
        self._drawn = now

    def __enter__(self) -> "FitProgress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
