"""``fit``: move a machine model towards measurements of the real machine.

>>> import feeddrive as fd
>>> res = fd.fit("reference", "commissioning/set.toml",                          # doctest: +SKIP
...              parameters=["a_axis.gear_stiffness", "bridge.inertia"])
>>> res.to_pandas(); res.summary()["residual_db"]                                # doctest: +SKIP
>>> fd.save_machine(res.machine, "fitted.toml")                                  # doctest: +SKIP

The pieces: the measurements and their set file (:mod:`.measurement_set`), the parameter space
and its scaling (:mod:`.parameters`), the model of a measurement (:mod:`.model`), the objective
(:mod:`.objective`), the sensitivities (:mod:`.sensitivity`), the solver (:mod:`.solver`), what
the measurements determine (:mod:`.identifiability`), the result (:mod:`.result`) and its
files (:mod:`.fitted_file`, :mod:`.report`).
"""
from __future__ import annotations

import os
import sys
import time
from typing import Mapping, Sequence

import numpy as np

from .errors import FitInputError
from .measurement_set import Measurement, MeasurementSet, read_measurement_set
from .solver import SolverSettings

__all__ = ["fit"]


def _machine(machine):
    from ..config.machine import Machine
    from ..config.reader import load_machine

    return machine if isinstance(machine, Machine) else load_machine(machine)


def _measurements(measurements, machine) -> MeasurementSet:
    if isinstance(measurements, (str, os.PathLike)):
        return read_measurement_set(measurements, machine)
    if isinstance(measurements, MeasurementSet):
        ms = measurements
    else:
        items = list(measurements)
        from .friction import FrictionMeasurement

        if not items or not all(isinstance(m, (Measurement, FrictionMeasurement)) for m in items):
            raise FitInputError("measurements: expected a set file or a non-empty list of "
                                "feeddrive.fitting.Measurement (or FrictionMeasurement)")
        ms = MeasurementSet(tuple(items))
    ms.check_against(machine)
    return ms


def _warnings(ms: MeasurementSet, model: str) -> list[str]:
    out = []
    for i, m in enumerate(ms):
        if getattr(m, "kind", "") == "friction":
            continue
        if not m.offset_speed and m.friction == "sliding":
            what = "guides" if m.axis == "Y" else "bearings"
            out.append(f"{m.name or f'measurement {i + 1}'} ({m.label}) was taken at rest (no offset speed) and is "
                       f"modelled with the {what} sliding: their pre-sliding, which a measurement at rest sees as "
                       f"a spring-damper, is not in the model, and the stiffness and damping keys absorb it")
    return out


def fit(machine, measurements, parameters: Sequence[str], *, model: str = "rigid",
        bounds: Mapping[str, Sequence[float]] | Sequence[str] | None = None, coherence_min: float = 0.5,
        solver: SolverSettings | None = None, executor=None, workers: int | None = None,
        scheduler: str | None = None, progress=None):
    """Fit machine keys to measured FRFs.

    Parameters
    ----------
    machine : feeddrive.Machine, str or path-like
        The start machine (a machine file, or a shipped name).
    measurements : path-like, MeasurementSet or sequence of Measurement
        A set file (:mod:`.measurement_set`) or measurements with their poses.
    parameters : sequence of str
        The machine keys to fit (dotted; ``axes.<axis>.<table>.<key>`` for every drive of an axis).
    model : {"rigid", "flexible"}
        The model of every measurement (the flexible one with the machine's eigenmode counts).
    bounds : mapping key -> (low, high) or sequence of ``"KEY=LOW:HIGH"``, optional
        Replacing the plausibility bounds of a key.
    coherence_min : float
        Lines of a lower coherence are left out.
    solver : SolverSettings, optional
        The strategy (band continuation with multi-start, or plain ``"lm"``) and its settings.
    executor : {"serial", "processes", "dask"} or Executor, optional
        Where the sensitivities run (default: here, serially).
    workers, scheduler : optional
        Of the executor (:func:`feeddrive.parameter_study.executors.make_executor`).
    progress : None, bool, "auto" or text stream
        A progress bar of the fit (tqdm; :mod:`.progress`): None the default of an enclosing
        :func:`feeddrive.simulation.progress.progress_default` block, else none; True on stderr;
        a stream; "auto" on stderr when it is a terminal.

    Returns
    -------
    FitResult

    Raises
    ------
    FitInputError
        Bad measurements, set file, parameter key or bounds (the message names the file, entry or key).
    """
    from .design import advice
    from .identifiability import REL_TOL, identifiability
    from .objective import Objective
    from .parameters import parameter_space, parse_bounds
    from .progress import FitProgress
    from .result import FitResult, ParameterEstimate
    from .sensitivity import matrix_sensitivity
    from .solver import solve

    t_cpu, t_wall = time.process_time(), time.perf_counter()
    if model not in ("rigid", "flexible"):
        raise FitInputError(f"model: expected 'rigid' or 'flexible', got {model!r}")
    m0 = _machine(machine)
    ms = _measurements(measurements, m0)
    space = parameter_space(m0, list(parameters), parse_bounds(bounds))
    objective = Objective(ms, space, m0, model, coherence_min)
    settings = solver or SolverSettings()
    ex = None
    if executor is not None and executor != "serial":
        from ..parameter_study.executors import make_executor

        ex = make_executor(executor, workers=workers, scheduler=scheduler)
    with FitProgress(progress) as bar:
        objective.on_evaluation = bar.evaluated
        try:
            start_responses, start_torques = objective.evaluate(space.x_start)
            if ex is not None:
                with ex:
                    out = solve(objective, settings, executor=ex, progress=bar)
            else:
                out = solve(objective, settings, progress=bar)
        finally:
            if ex is not None:
                ex.close()
        fitted = space.machine(m0, out.x)
        fitted_responses, fitted_torques = objective.evaluate(out.x)
        n_poses = len({(m.pose.y, m.pose.a_deg) for m in ms})
        idf = identifiability(space, out.x, out.residuals, out.jacobian, n_poses=n_poses,
                              n_axes=len({m.axis for m in ms}),
                              advise=lambda j, sigma: advice(objective, out.x, sigma, j, REL_TOL))
        bar.done()
        objective.on_evaluation = None
    refused = matrix_sensitivity(objective).refused if settings.sensitivities != "differences" else dict.fromkeys(
        space.keys, "asked for")
    sensitivities = {k: f"finite differences ({refused[k]})" if k in refused else "matrix derivatives"
                     for k in space.keys}
    estimates = tuple(ParameterEstimate(p.key, p.start, float(v), (float(idf.ci95[j, 0]), float(idf.ci95[j, 1])),
                                        idf.determined[p.key], p.unit)
                      for j, (p, v) in enumerate(zip(space, idf.values)))
    return FitResult(machine=fitted, start_machine=m0, parameters=estimates, measurements=objective.frf,
                     friction=objective.friction, friction_start=start_torques, friction_fit=fitted_torques,
                     residual_friction_start=objective.residual_nm(start_torques),
                     residual_friction_fit=objective.residual_nm(fitted_torques),
                     freqs=list(objective.f), measured=list(objective.H_meas), start_responses=start_responses,
                     fitted_responses=fitted_responses, residual_start=objective.residual_db(start_responses),
                     residual_fit=objective.residual_db(fitted_responses), identifiability=idf, model=model,
                     strategy=settings.strategy, stages=out.stages, starts=out.starts,
                     cpu_seconds=time.process_time() - t_cpu, wall_seconds=time.perf_counter() - t_wall,
                     n_evaluations=objective.n_evaluations, warnings=_warnings(ms, model), source=ms.source,
                     executor="serial" if ex is None else ex.describe(), sensitivities=sensitivities)
