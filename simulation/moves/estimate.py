"""The fast engine's own error estimate of a move's figures (:class:`ErrorEstimate`,
:func:`estimated_run`): per run and per metric, marked where it exceeds a tolerance; on request
the run refines itself or refuses.

Method
------
The fast engine (:mod:`feeddrive.simulation.fast`) steps the mechanics with the torques held over
a plant step ``h`` (one current cycle, or ``substeps`` per cycle); what it holds there (the
friction elements' and dead bands' forces, explicit; the blended matrices and the
velocity-quadratic forces between renewals) makes its figures converge in ``h``. Against
Richardson-converged Exudyn on three machines and six moves, the difference between a run and the
same run at ``h / 2`` is 0.75 of the run's deviation on most figures that deviate (the ratio of the
deviation to the difference is 1.25-1.35: second order), so the deviation of a figure ``f(h)`` is
estimated by Richardson's rule of order ``p = 2``, step ratio 2::

    error(f(h)) = (f(h) - f(h/2)) / (1 - 2**-p) = 4/3 (f(h) - f(h/2))

and of the refined run ``f(h/2)`` by ``(f(h/2) - f(h)) / (2**p - 1)``. The second run takes the same
controller bank (the same setpoints and feedforward) on the fast engine with ``substeps`` doubled;
it costs about 1.8 of the first run's compiled loop (its plant steps double, the controller's do
not). ``bench/bench_fast_fidelity.py estimate`` measures the estimate against the true deviation
(docs/validation.md). What the step does not change, the estimate cannot see: a term the
identified model lacks (the deviation of the structure-aware variant's WCP dynamic RMS), a
difference of the static path, a friction break-away decided in another step.

Modes (:data:`ESTIMATE_MODES`): ``"off"`` no estimate; ``"mark"`` the estimate in the metric rows
(:func:`annotate_rows`: ``estimated_error_peak``, ``estimated_error_rms``,
``estimated_error_residual`` -- the estimated error of the figure, signed, the unit of the row --
and ``error_flag``, the metrics whose estimate exceeds the tolerance); ``"refine"`` as mark, and
while a metric is flagged the run is repeated at twice the substeps (up to ``max_substeps``) and
the finest run is the one reported, with its own estimate; ``"refuse"`` as mark, and a flagged
metric raises :class:`ErrorEstimateExceeded` naming it, its estimate and the tolerance.

A metric is flagged when ``|estimate| > max(tolerance |figure|, allowance)``: ``tolerance`` a share
of the figure (default :data:`DEFAULT_TOLERANCE`), ``allowance`` an absolute floor per axis and
metric (the positioning study gives :data:`ALLOWANCE_SHARE` of the s-curve's figure of the same
scenario and axis: the compensated variants' residuals are a few nanometres).
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from ..._util.undefined import Undefined
from ..result import SimulationError

__all__ = ["ErrorEstimate", "RunEstimate", "ErrorEstimateExceeded", "ESTIMATE_MODES", "ESTIMATED_METRICS",
           "DEFAULT_TOLERANCE", "ALLOWANCE_SHARE", "ORDER", "error_estimate_of", "estimated_run", "annotate_rows",
           "estimate_columns", "flagged_metrics"]

#: what the estimate does: none, mark the rows, refine the flagged runs, refuse them
ESTIMATE_MODES = ("off", "mark", "refine", "refuse")
#: the default tolerance: share of the figure
DEFAULT_TOLERANCE = 0.02
#: the floor of the tolerance a study gives: share of the s-curve's figure of the same scenario and axis
ALLOWANCE_SHARE = 0.002
#: the metrics estimated: column suffix -> metric field of the rows
ESTIMATED_METRICS = {"peak": "peak_following_error", "rms": "rms_following_error", "residual": "residual_amplitude"}
#: the order of convergence in the plant step (measured, module docstring)
ORDER = 2


class ErrorEstimateExceeded(SimulationError):
    """A run whose estimated error of a metric exceeds the tolerance, in mode ``"refuse"``."""


@dataclass(frozen=True)
class ErrorEstimate:
    """What to do with the error estimate of a run (module docstring).

    Parameters
    ----------
    mode : {"off", "mark", "refine", "refuse"}
    tolerance : float
        Largest admissible estimated error, share of the figure (0 < tolerance < 1).
    allowance : mapping (axis, metric field) -> float
        Absolute floor of the admissible error (m or rad) per metric row axis and metric.
    max_substeps : int
        Mode ``"refine"``: the finest plant step, in substeps per current cycle.
    """

    mode: str = "mark"
    tolerance: float = DEFAULT_TOLERANCE
    allowance: Mapping[tuple, float] = field(default_factory=dict)
    max_substeps: int = 8

    def __post_init__(self):
        if self.mode not in ESTIMATE_MODES:
            raise ValueError(f"error_estimate: expected one of {', '.join(ESTIMATE_MODES)}, got {self.mode!r}")
        if not (isinstance(self.tolerance, (int, float)) and 0 < self.tolerance < 1):
            raise ValueError(f"error_tolerance: expected a share between 0 and 1 (0.02 = 2 %), got {self.tolerance!r}")
        if not (isinstance(self.max_substeps, int) and self.max_substeps >= 2):
            raise ValueError(f"max_substeps: expected a whole number >= 2, got {self.max_substeps!r}")

    @property
    def active(self) -> bool:
        return self.mode != "off"


def error_estimate_of(value, engine: str) -> ErrorEstimate:
    """``value`` (an :class:`ErrorEstimate`, a mode name or None) as an :class:`ErrorEstimate` for
    runs on ``engine``: None is ``"mark"`` on the fast engine and ``"off"`` on the others (the
    estimate is the fast engine's); a mode other than off on another engine is an error."""
    est = value if isinstance(value, ErrorEstimate) else ErrorEstimate(
        mode=("mark" if engine == "fast" else "off") if value is None else value)
    if est.active and engine != "fast":
        raise ValueError(f"error_estimate {est.mode!r}: the error estimate is the fast engine's; engine is "
                         f"{engine!r} (use engine 'fast', or error_estimate 'off')")
    return est


@dataclass(frozen=True, eq=False)
class RunEstimate:
    """The error estimate of a :class:`~.result.MoveRun` (its ``estimate``).

    Attributes
    ----------
    other : MoveRun
        The same move at the other plant step.
    factor : float
        The estimated error of a figure ``f`` of the run is ``factor (f - f_other)``:
        ``1 / (1 - 2**-p)`` when the run is the coarser one, ``1 / (2**p - 1)`` when it is the finer.
    substeps, other_substeps : int
        Plant steps per current cycle of the run and of ``other``.
    settings : ErrorEstimate
    """

    other: Any
    factor: float
    substeps: int
    other_substeps: int
    settings: ErrorEstimate

    def annotate(self, rows: list[dict], other_rows: list[dict]) -> list[dict]:
        """``rows`` of the run with the estimate's columns (:func:`annotate_rows`)."""
        return annotate_rows(rows, other_rows, self)

    def summary(self) -> dict:
        """JSON-ready: the method, the steps and the tolerance."""
        return {"method": f"Richardson, order {ORDER}, substeps {self.substeps} against {self.other_substeps}",
                "mode": self.settings.mode, "tolerance": self.settings.tolerance, "substeps": self.substeps}


def estimate_columns() -> tuple[str, ...]:
    """The columns the estimate adds to a metric row."""
    return tuple(f"estimated_error_{k}" for k in ESTIMATED_METRICS) + ("error_flag",)


def _limit(settings: ErrorEstimate, axis: str, metric: str, value: float) -> float:
    return max(settings.tolerance * abs(value), float(settings.allowance.get((axis, metric), 0.0)))


def annotate_rows(rows: list[dict], other_rows: list[dict], estimate: RunEstimate) -> list[dict]:
    """``rows`` (:meth:`~.result.MoveRun.metrics`) with the estimate's columns
    (:func:`estimate_columns`), from the rows of the other run ``other_rows`` (same axes)."""
    by = {r["axis"]: r for r in other_rows}
    out = []
    for r in rows:
        o = by[r["axis"]]
        r = dict(r)
        flagged = []
        for key, metric in ESTIMATED_METRICS.items():
            v, w = r[metric], o[metric]
            if isinstance(v, float) and isinstance(w, float) and math.isfinite(v) and math.isfinite(w):
                e = estimate.factor * (v - w)
                if abs(e) > _limit(estimate.settings, r["axis"], metric, v):
                    flagged.append(metric)
            else:
                e = Undefined(f"no estimate: {metric} of the run or of its pair is not a number")
            r[f"estimated_error_{key}"] = e
        r["error_flag"] = ";".join(flagged)
        out.append(r)
    return out


def flagged_metrics(rows: list[dict], estimate: RunEstimate) -> list[str]:
    """One line per flagged metric of the annotated ``rows``: the row, the metric, its estimate
    (in % of the figure) and the tolerance."""
    lines = []
    for r in rows:
        for key, metric in ESTIMATED_METRICS.items():
            if metric in r.get("error_flag", "").split(";"):
                v, e = r[metric], r[f"estimated_error_{key}"]
                lim = _limit(estimate.settings, r["axis"], metric, v)
                lines.append(f"axis {r['axis']}: {metric} {v:.4g} {r['unit']}, estimated error {e:+.3g} {r['unit']} "
                             f"({100 * e / abs(v) if v else math.inf:+.2f} %), tolerance {lim:.3g} {r['unit']} "
                             f"({100 * lim / abs(v) if v else math.inf:.2f} %)")
    return lines


def estimated_run(run, rerun: Callable[[int], Any], substeps: int, settings: ErrorEstimate, machine):
    """``run`` (a :class:`~.result.MoveRun` of the fast engine at ``substeps``) with its error
    estimate; ``rerun(n)`` runs the same move (the same controller bank) at ``n`` substeps.

    Mode ``"refine"``: while a metric is flagged and twice the substeps stay within
    ``settings.max_substeps``, the run at twice the substeps becomes the reported one, with its
    estimate against the one before (:class:`RunEstimate`, ``factor = 1 / (2**p - 1)``). Mode
    ``"refuse"``: a flagged metric raises :class:`ErrorEstimateExceeded`.
    """
    from ...analysis.metrics import tolerance_for
    from .result import METRIC_AXES

    if not settings.active:
        return run
    bands = {"Y": tolerance_for("Y"), "A": tolerance_for("A")}
    r = 2 ** ORDER
    runs = {substeps: run, 2 * substeps: rerun(2 * substeps)}
    n = substeps
    est = RunEstimate(runs[2 * n], 1.0 / (1.0 - 1.0 / r), n, 2 * n, settings)
    out = replace(run, estimate=est)
    while settings.mode == "refine" and 2 * n <= settings.max_substeps \
            and flagged_metrics(out.metrics(machine, bands, METRIC_AXES), est):
        n *= 2
        if n not in runs:
            runs[n] = rerun(n)
        est = RunEstimate(runs[n // 2], 1.0 / (r - 1.0), n, n // 2, settings)
        out = replace(runs[n], estimate=est)
    if settings.mode == "refuse":
        lines = flagged_metrics(out.metrics(machine, bands, METRIC_AXES), est)
        if lines:
            raise ErrorEstimateExceeded(f"fast engine: {out.scenario}/{out.variant.name}: the estimated error exceeds "
                                        "the tolerance: " + "; ".join(lines)
                                        + " (error_estimate 'refine' or the engine 'exudyn' for these figures)")
    return out
