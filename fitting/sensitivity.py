"""Sensitivities of a fit: the Jacobian of the residuals with respect to the scaled parameters.

Two ways, per column (``method``):

* **matrix derivatives** (:mod:`.matrix_sensitivity`) for the keys that enter the linearised
  machine's ``M``, ``D``, ``K`` as connector and rigid-body parameters (stiffnesses, dampings,
  masses, inertias): the derivative of the matrices at the linearisation the residuals were
  computed on and of the plant's resolvent, carried through the loop closure; no new
  linearisation per column;
* **finite differences** for every other key (controller settings, gear ratios, friction
  forces of a sliding axis, the flexible model's material keys) and wherever asked for.

``method="auto"`` (the default) takes the matrix derivatives for every key that enters that way,
as they are the cheaper on both models (both ways in one run, ``python bench/bench_fit.py
jacobian``: 2.7-3.3 times cheaper per column on the flexible model, 1.4-1.8 times on the rigid
one) and the more accurate (2e-7 to 1e-4 of a column against central differences, where forward
differences are off by 4e-5 to 4e-3); ``"matrix"`` the same, ``"differences"`` finite
differences for all keys.

Finite differences of the residual vector (:class:`~.objective.Objective`) in the scaled
coordinates ``x`` (:mod:`.parameters`: ``x = ln(value / start)`` for a positive quantity, so a
step is a relative change): forward, ``(r(x + h e_j) - r(x)) / h``, or central. Each column is
one model evaluation (a linearisation per pose and the loops closed), independent of the others,
so the columns run on a study executor (:mod:`feeddrive.parameter_study.executors`: ``serial`` in this
process, ``processes`` on local workers, ``dask`` on a cluster); a worker rebuilds the objective
once from plain data and keeps it for the later columns of the same fit.

For the flexible model, a change of a material key (Young's modulus, density, slide mass) is a
scaling of the reduced bodies' matrices (:mod:`.modal_scaling`), so a column costs a linearisation,
not a reduction.
"""
from __future__ import annotations

import uuid
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

__all__ = ["ObjectiveSpec", "jacobian", "DEFAULT_STEP", "METHODS"]

#: the ways of :func:`jacobian` (module docstring)
METHODS = ("auto", "matrix", "differences")

#: finite-difference step in the scaled coordinates (a 1e-4 relative change of a log-scaled key)
DEFAULT_STEP = 1e-4

#: objectives rebuilt in this (worker) process, by the token of their spec
_WORKER_OBJECTIVES: dict[str, Any] = {}


@dataclass(frozen=True)
class ObjectiveSpec:
    """Plain, picklable data that rebuilds an :class:`~.objective.Objective` in a worker."""
    token: str
    machine: Mapping[str, Any]
    source: str
    measurements: tuple
    space: Any
    model: str
    coherence_min: float

    @classmethod
    def of(cls, objective) -> "ObjectiveSpec":
        return cls(uuid.uuid4().hex, objective.base_machine.to_dict(), objective.base_machine.source,
                   objective.measurements, objective.space, objective.model.model, objective.coherence_min)

    def objective(self):
        obj = _WORKER_OBJECTIVES.get(self.token)
        if obj is None:
            from ..config.machine import machine_from_dict
            from .objective import Objective

            _WORKER_OBJECTIVES.clear()      # one fit at a time per worker
            obj = Objective(self.measurements, self.space, machine_from_dict(self.machine, source=self.source),
                            self.model, self.coherence_min)
            _WORKER_OBJECTIVES[self.token] = obj
        return obj


def _column_task(item) -> np.ndarray:
    """Worker function: the residuals of ``(spec, x, band_limit)``."""
    spec, x, band_limit = item
    return spec.objective().residuals(np.asarray(x, float), band_limit)


def matrix_sensitivity(objective):
    """The :class:`~.matrix_sensitivity.MatrixSensitivity` of ``objective`` (one per objective: it
    keeps which keys enter the matrices and where)."""
    from .matrix_sensitivity import MatrixSensitivity

    ms = getattr(objective, "_matrix_sensitivity", None)
    if ms is None:
        ms = objective._matrix_sensitivity = MatrixSensitivity(objective)
    return ms


def jacobian(objective, x: Sequence[float], r0: np.ndarray | None = None, *, band_limit: float | None = None,
             step: float = DEFAULT_STEP, central: bool = False, executor=None, spec: ObjectiveSpec | None = None,
             method: str = "auto") -> np.ndarray:
    """The Jacobian ``d r / d x`` (n_residuals, n_parameters) at ``x``.

    Parameters
    ----------
    objective : Objective
    x : array_like
        Scaled parameters.
    r0 : ndarray, optional
        The residuals at ``x`` (forward differences; computed when not given).
    band_limit : float, optional
        As :meth:`Objective.residuals`.
    step : float
        In the scaled coordinates; a step that would cross a bound is taken the other way.
    central : bool
        Central differences (twice the evaluations).
    executor : feeddrive.parameter_study.executor_base.Executor, optional
        Where the columns run (None: here, one after the other).
    spec : ObjectiveSpec, optional
        The objective as plain data for the workers (made once per fit by the caller).
    method : {"auto", "matrix", "differences"}
        Matrix derivatives for the keys that enter the matrices (``"auto"``, ``"matrix"``: the
        module docstring), or finite differences for all (``"differences"``; also what
        ``central`` asks for).
    """
    if method not in METHODS:
        raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    x = np.asarray(x, float)
    lo, hi = objective.space.bounds
    exact = {} if central or method == "differences" else matrix_sensitivity(objective).columns(
        x, range(x.size), band_limit, friction_step=step)
    if not central and r0 is None and len(exact) < x.size:
        r0 = objective.residuals(x, band_limit)      # the last evaluation, usually: no model run
    points, steps, columns = [], [], [j for j in range(x.size) if j not in exact]
    for j in columns:
        h = step if x[j] + step <= hi[j] else -step
        for s in ((h, -h) if central else (h,)):
            xp = x.copy()
            xp[j] += s
            points.append(xp)
        steps.append(h)
    results: list = [None] * len(points)
    if executor is None or getattr(executor, "name", "") == "serial":
        for i, xp in enumerate(points):
            results[i] = objective.residuals(xp, band_limit)
    else:
        spec = spec or ObjectiveSpec.of(objective)
        for i, res, exc in executor.imap_unordered(_column_task, [(spec, xp, band_limit) for xp in points]):
            if exc is not None:
                raise exc
            results[i] = res
        objective.n_evaluations += len(points)
        if getattr(objective, "on_evaluation", None) is not None:
            objective.on_evaluation(objective.n_evaluations)
    n = (results[0] if results else next(iter(exact.values()))).size
    J = np.empty((n, x.size))
    for j, col in exact.items():
        J[:, j] = col
    for k, (j, h) in enumerate(zip(columns, steps)):
        if central:
            J[:, j] = (results[2 * k] - results[2 * k + 1]) / (2 * h)
        else:
            J[:, j] = (results[k] - r0) / h
    return J
