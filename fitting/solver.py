"""The solver of a fit: nonlinear least squares that converges from far off.

A lightly damped resonance makes the FRF error a rugged function of the stiffnesses and masses
that place it: with the model's resonance a few line widths away from the measured one, the error
of the lines between them is large whichever way the resonance moves, and a gradient method
started there drifts into the nearest valley (the resonance damped away, or aligned with another
one). Two things keep the fit out of those valleys:

* **band continuation**: the fit starts on the lowest part of the band (up to a few times the
  lowest line), where the rigid-body inertias and the first resonance decide the response and
  the error is nearly convex, and widens the band by a factor per stage (:data:`BAND_FACTOR`)
  up to the whole band, each stage starting from the previous stage's solution, so a resonance
  enters the objective only once the parameters below it are close;
* **multi-start**: the first stage starts from the start machine and from quasi-random points
  (a scrambled Sobol sequence, seeded) within a factor :data:`START_FACTOR` of it in every
  log-scaled parameter (a proportional range of the linear ones); the best few by their initial
  error are solved, and the best solution goes on.

Each stage is scipy's trust-region reflective least squares within the bounds
(``least_squares(method="trf")``) with the robust ``soft_l1`` loss (outlying lines count
linearly beyond ``f_scale``), on the Jacobian of :mod:`.sensitivity` (matrix derivatives for the
keys that enter the linearised machine's matrices, finite differences for the others, those in
parallel on an executor).

``strategy="lm"`` is plain Levenberg-Marquardt from the start on the whole band
(``least_squares(method="lm")``, scipy's own finite differences, no bounds, linear loss): the
baseline the tests compare with.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

__all__ = ["SolverSettings", "SolverOutcome", "solve", "STRATEGIES", "BAND_FACTOR", "START_FACTOR",
           "band_stages"]

#: the solver strategies
STRATEGIES = ("continuation", "lm")
#: the band grows by this factor per stage of the continuation
BAND_FACTOR = 3.0
#: multi-start points lie within this factor of the start in every log-scaled parameter
START_FACTOR = 2.0
#: a residual vector entry for a machine the parameters make invalid (a large, finite error)
_INVALID = 10.0


@dataclass(frozen=True)
class SolverSettings:
    """How :func:`solve` works.

    Parameters
    ----------
    strategy : {"continuation", "lm"}
    n_starts : int
        Multi-start candidates of the first stage (the start included; 1: no multi-start).
    n_solved : int
        How many of the candidates, best first, are solved on the first stage.
    first_band_factor : float
        The first stage's band ends at this multiple of the lowest used line (at least).
    loss, f_scale : str, float
        scipy's robust loss and its scale (nepers / radians: 0.05 is 0.43 dB or 2.9 deg).
    max_nfev : int
        Residual evaluations per stage (scipy's count, the Jacobian's not included).
    xtol, ftol : float
        Of scipy's ``least_squares``.
    seed : int
        Of the multi-start points.
    sensitivities : {"auto", "matrix", "differences"}
        How the Jacobian's columns are computed (:func:`.sensitivity.jacobian`): matrix
        derivatives for the keys that enter the linearised machine's matrices, finite
        differences for the others (``"auto"``, ``"matrix"``), or finite differences for all.
    """
    strategy: str = "continuation"
    n_starts: int = 8
    n_solved: int = 2
    first_band_factor: float = 8.0
    loss: str = "soft_l1"
    f_scale: float = 0.05
    max_nfev: int = 40
    xtol: float = 1e-10
    ftol: float = 1e-10
    seed: int = 0
    sensitivities: str = "auto"

    def __post_init__(self):
        from .sensitivity import METHODS

        if self.strategy not in STRATEGIES:
            raise ValueError(f"strategy: expected one of {', '.join(STRATEGIES)}, got {self.strategy!r}")
        if self.sensitivities not in METHODS:
            raise ValueError(f"sensitivities: expected one of {', '.join(METHODS)}, got {self.sensitivities!r}")
        for k in ("n_starts", "n_solved", "max_nfev"):
            v = getattr(self, k)
            if isinstance(v, bool) or int(v) != v or v < 1:
                raise ValueError(f"{k}: expected a whole number >= 1, got {v!r}")


@dataclass
class SolverOutcome:
    """What :func:`solve` found: ``x`` (scaled), the raw residuals and Jacobian there, the stages."""
    x: np.ndarray
    residuals: np.ndarray
    jacobian: np.ndarray
    stages: list = field(default_factory=list)
    starts: list = field(default_factory=list)
    success: bool = True
    message: str = ""


def band_stages(f_min: float, f_max: float, first_factor: float = 8.0, factor: float = BAND_FACTOR) -> list[float]:
    """The band limits of the continuation, Hz: from ``first_factor f_min`` up by ``factor`` to ``f_max``."""
    limits = []
    f = first_factor * f_min
    while f < f_max / math.sqrt(factor):
        limits.append(f)
        f *= factor
    return limits + [f_max]


def _safe(fun: Callable, size: Callable[[], int]):
    """``fun(x)``, or a vector of large errors where the parameters make no valid machine."""
    def wrapped(x):
        try:
            return fun(x)
        except ValueError:
            return np.full(size(), _INVALID)
    return wrapped


def _start_points(space, settings: SolverSettings) -> np.ndarray:
    from scipy.stats import qmc

    x0 = space.x_start
    if settings.n_starts <= 1:
        return x0[None, :]
    lo, hi = space.bounds
    half = np.array([math.log(START_FACTOR) if p.log else 0.5 * abs(p.start) / p.scale for p in space])
    a, b = np.maximum(x0 - half, lo), np.minimum(x0 + half, hi)
    n_pow2 = 1 << max(0, (settings.n_starts - 2).bit_length())        # Sobol' points come in powers of 2
    sob = qmc.Sobol(d=x0.size, scramble=True, seed=settings.seed).random(n_pow2)[:settings.n_starts - 1]
    return np.vstack([x0, a + sob * (b - a)])


def solve(objective, settings: SolverSettings = SolverSettings(), *, executor=None, progress=None) -> SolverOutcome:
    """Minimise the objective (:class:`~.objective.Objective`) over its parameter space.

    Parameters
    ----------
    objective : Objective
    settings : SolverSettings
    executor : feeddrive.parameter_study.executor_base.Executor, optional
        Where the Jacobian's columns run.
    progress : FitProgress, optional
        The fit's bar (:mod:`.progress`): told the steps, each stage's start and end; the last
        step (the Jacobian at the solution, the identifiability) is left running for the caller.
    """
    from .progress import FitProgress

    progress = progress or FitProgress(False)
    from scipy.optimize import least_squares

    from .sensitivity import ObjectiveSpec, jacobian

    space = objective.space
    x0 = space.x_start
    lo, hi = space.bounds
    spec = ObjectiveSpec.of(objective) if executor is not None and getattr(executor, "name", "") != "serial" else None
    n_full = int(2 * sum(f.size for f in objective.f) + sum(m.speed.size for m in objective.friction))

    if settings.strategy == "lm":
        progress.begin(2)
        progress.step("Levenberg-Marquardt, whole band")
        fun = _safe(lambda x: objective.residuals(x), lambda: n_full)
        res = least_squares(fun, x0, method="lm", xtol=settings.xtol, ftol=settings.ftol,
                            max_nfev=settings.max_nfev * (x0.size + 1))
        progress.done(float(res.cost))
        progress.step("identifiability")
        J = jacobian(objective, res.x, res.fun, executor=executor, spec=spec, method=settings.sensitivities)
        return SolverOutcome(res.x, res.fun, J, [{"band_hz": None, "cost": float(res.cost), "nfev": int(res.nfev)}],
                             success=bool(res.success), message=str(res.message))

    if objective.f:
        f_lo = min(float(f.min()) for f in objective.f)
        f_hi = max(float(f.max()) for f in objective.f)
        limits = band_stages(f_lo, f_hi, settings.first_band_factor)
    else:                       # friction runs alone: no band to continue over
        limits = [math.inf]

    def stage(x_start, band, max_nfev):
        def n_band():
            return int(2 * sum((f <= band).sum() for f in objective.f) + sum(m.speed.size for m in objective.friction))
        fun = _safe(lambda x: objective.residuals(x, band), n_band)

        def jac(x):
            return jacobian(objective, x, None, band_limit=band, executor=executor, spec=spec,
                            method=settings.sensitivities)
        return least_squares(fun, x_start, jac=jac, bounds=(lo, hi), method="trf", loss=settings.loss,
                             f_scale=settings.f_scale, x_scale=1.0, xtol=settings.xtol, ftol=settings.ftol,
                             max_nfev=max_nfev)

    # first stage: multi-start
    band = limits[0]
    starts = _start_points(space, settings)
    n_solved = min(settings.n_solved, len(starts))
    progress.begin(1 + n_solved + len(limits) - 1 + 1)
    progress.step(f"{len(starts)} starts on the band up to {band:.0f} Hz")
    fun0 = _safe(lambda x: objective.residuals(x, band),
                 lambda: int(2 * sum((f <= band).sum() for f in objective.f) + sum(m.speed.size for m in objective.friction)))
    costs = [0.5 * float(np.sum(fun0(x) ** 2)) for x in starts]
    progress.done(min(costs))
    order = np.argsort(costs)[:settings.n_solved]
    if 0 not in order:          # the start machine is always solved
        order = np.concatenate([[0], order[:-1]]) if len(order) > 1 else np.array([0])
    solved = []
    for n, k in enumerate(order):
        progress.step(f"start {n + 1} of {len(order)}, band up to {band:.0f} Hz")
        r = stage(starts[k], band, settings.max_nfev)
        solved.append((float(r.cost), int(k), r))
        progress.done(float(r.cost))
    solved.sort(key=lambda t: t[0])
    out = SolverOutcome(x0, np.zeros(0), np.zeros((0, x0.size)))
    out.starts = [{"start": int(k), "initial_cost": costs[k], "cost": c} for c, k, _ in solved]
    best = solved[0][2]
    out.stages.append({"band_hz": band, "cost": float(best.cost), "nfev": int(sum(t[2].nfev for t in solved))})
    x = best.x
    for band in limits[1:]:
        progress.step(f"band up to {band:.0f} Hz")
        r = stage(x, band, settings.max_nfev)
        x = r.x
        out.stages.append({"band_hz": band, "cost": float(r.cost), "nfev": int(r.nfev)})
        out.success, out.message = bool(r.success), str(r.message)
        progress.done(float(r.cost))
    progress.step("identifiability")
    out.x = x
    out.residuals = objective.residuals(x)
    out.jacobian = jacobian(objective, x, out.residuals, executor=executor, spec=spec, method=settings.sensitivities)
    return out
