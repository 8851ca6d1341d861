"""Drawing the following errors of moves: one axis' error of several runs over time from the move
start (:func:`draw_errors`), the variants that are compared on one scale and the ablations (the
variants without time alignment, whose error is the setpoint's lead, orders of magnitude larger)
on a scale of their own (:func:`split_ablations`).
"""
from __future__ import annotations

from collections.abc import Sequence

from .result import DISPLAY_UNITS, MoveRun

__all__ = ["split_ablations", "draw_errors", "error_label"]


def split_ablations(runs: Sequence[MoveRun]) -> tuple[list[MoveRun], list[MoveRun]]:
    """``(compared, ablations)``: the runs of time-aligned variants and of the others
    (:attr:`MoveVariant.aligned` false, e.g. ``poly_exact_untimed``). With no aligned run every
    run is compared."""
    compared = [r for r in runs if r.variant.aligned]
    ablations = [r for r in runs if not r.variant.aligned]
    return (compared, ablations) if compared else (list(runs), [])


def error_label(run: MoveRun, axis: str) -> str:
    """What the error of ``axis`` is in ``run``: a following error, a disturbance or a deviation."""
    if axis.startswith("WCP"):
        return "deviation"
    return "following error" if run.moving(axis) else "disturbance"


def draw_errors(ax, runs: Sequence[MoveRun], axis: str, *, t_before: float = 0.05, **kwargs) -> None:
    """Draw the error of ``axis`` (:meth:`MoveRun.error`, display units of :data:`DISPLAY_UNITS`)
    of each run into ``ax`` over the time from its move start, from ``t_before`` s before it (the
    end of the rest) to the end of the record; a dotted line at the end of the move. ``kwargs`` go
    to ``Axes.plot``."""
    if not runs:
        return
    scale, unit = DISPLAY_UNITS[axis]
    r0 = runs[0]
    t_lo = max(r0.t[0] - r0.t_S, -t_before)
    for r in runs:
        show = r.t - r.t_S >= t_lo
        ax.plot(r.t[show] - r.t_S, scale * r.error(axis)[show], **({"lw": 1.0, "label": r.variant.label} | kwargs))
    ax.axvline(r0.t_E - r0.t_S, color="0.5", ls=":", lw=0.8)
    ax.set_xlim(t_lo, r0.t[-1] - r0.t_S)
    ax.grid(True, lw=0.3)
    ax.set_ylabel(f"{error_label(r0, axis)} ({unit})")
