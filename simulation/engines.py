"""Engines: the ways a controller bank is run on a machine model, behind one call.

=========  ===================================================================================
engine     what runs the mechanics
=========  ===================================================================================
exudyn     the nonlinear Exudyn machine (:mod:`.exudyn_engine`): large motion, backlash, the
           reference; seconds of CPU time per simulated second
lti        its linearisation at the start pose, sampled exactly at the current cycle
           (:mod:`.lti_engine`): small motion about the pose only; far faster than real time
fast       the flexible machine through large moves (:mod:`.fast`): identified from the
           Exudyn model over the travel and the A range, sampled exactly per current cycle with
           the pose-dependent terms, dead bands and friction; it checks its domain every run
=========  ===================================================================================

Every engine takes the machine model at rest (:func:`feeddrive.mbs_models.assembly.build_machine`)
and a controller bank for its drives, starts from the model's initial state and returns a
:class:`~.result.SimulationResult` with the same signal names, its ``engine`` field naming the
engine. An engine checks the domain it is valid in and says so on stderr when a run leaves it.
"""
from __future__ import annotations

import math
import os
import time
import warnings
from typing import Any

from .result import SimulationResult

__all__ = ["ENGINES", "DEFAULT_ENGINE", "EngineError", "run_engine", "check_engine", "engine_options", "fast_machine",
           "fast_machine_for", "fast_machine_of",
           "LTI_A_EXCURSION_DEG"]

#: Engine names, in the order the documentation lists them.
ENGINES = ("exudyn", "lti", "fast")
#: The engine of :class:`feeddrive.Simulation`, ``feeddrive move`` and the simulated FRF measurement.
DEFAULT_ENGINE = "exudyn"
#: deg: the A excursion from the pose up to which the ``lti`` engine's linearisation is taken as
#: valid (the gravity pendulum and the rotation-dependent terms change with cos/sin A: at 2 deg
#: they change by 0.06 % of their value)
LTI_A_EXCURSION_DEG = 2.0

_OPTIONS = {
    "exudyn": ("step", "substeps", "solver", "hold", "compiled", "spectral_radius", "modified_newton", "predictor",
               "monitor", "monitor_every", "solution_file", "solution_period", "progress"),
    "lti": ("step", "predictor", "compiled", "sampled", "progress", "friction"),
    "fast": ("fast_settings", "progress", "output_step"),
}


class EngineError(ValueError):
    """An unknown engine, or an option the engine does not take."""


def check_engine(engine: str) -> str:
    """``engine`` if it names an engine that can run here, else :class:`EngineError` listing the
    names, or (the fast engine without numba, an optional dependency) saying which extra to install."""
    if engine not in ENGINES:
        raise EngineError(f"engine: expected one of {', '.join(ENGINES)}, got {engine!r}")
    if engine == "fast":
        from ..control import bank_kernel

        if not bank_kernel.available():
            raise EngineError(f"engine 'fast' needs numba, which is not installed: {bank_kernel.NUMBA_EXTRA} "
                              f"(or choose engine 'exudyn' or 'lti')")
    return engine


def engine_options(engine: str) -> tuple[str, ...]:
    """The keyword options ``engine`` takes in :func:`run_engine`."""
    return _OPTIONS[check_engine(engine)]


def run_engine(engine: str, model, bank, t_end: float, *, a_excursion_deg: float | None = None,
               **options: Any) -> SimulationResult:
    """Run ``bank`` on ``model`` for ``t_end`` s with ``engine``.

    Parameters
    ----------
    engine : {"exudyn", "lti", "fast"}
    model : feeddrive.mbs_models.machine_model.MachineModel
        At rest at its pose (its initial state is where the run starts).
    bank : feeddrive.control.ControllerBank
        The sampled controllers of the model's drives.
    t_end : float
        Simulated time, s.
    a_excursion_deg : float, optional
        The largest planned A excursion from the pose, deg, for the ``lti`` engine's domain
        check (a ``UserWarning`` beyond :data:`LTI_A_EXCURSION_DEG`).
    **options
        Options of the engine (:func:`engine_options`); an option it does not take is an error.
    """
    check_engine(engine)
    t_bank = getattr(bank, "t_end", None)
    if t_bank is not None and t_bank < t_end * (1 - 1e-12):
        raise EngineError(f"the controller bank's setpoints and log cover {t_bank:g} s, shorter than the run "
                          f"({t_end:g} s): build it with t_end >= {t_end:g}")
    unknown = sorted(set(options) - set(_OPTIONS[engine]))
    if unknown:
        raise EngineError(f"engine {engine!r}: unknown option(s) {', '.join(unknown)}; "
                          f"it takes: {', '.join(_OPTIONS[engine])}")
    from .._util.phases import phase

    with phase("simulation"):   # the time of the run, for the phase split of a study case
        if engine == "exudyn":
            from .exudyn_engine import simulate
            return simulate(model, t_end, controller=bank, **options)
        if engine == "fast":
            return _run_fast(model, bank, t_end, **options)
        from .lti_engine import simulate_linear
        if a_excursion_deg is not None and math.isfinite(a_excursion_deg) and abs(a_excursion_deg) > LTI_A_EXCURSION_DEG:
            # a warning (the command line prints each distinct one once, not once per run)
            warnings.warn(f"engine 'lti' is the linearisation at {model.pose.label()}; the A axis "
                          f"moves {abs(a_excursion_deg):.3g} deg from it (valid up to about {LTI_A_EXCURSION_DEG:g} "
                          "deg): use engine 'exudyn' for large moves", UserWarning, stacklevel=2)
        return simulate_linear(model, t_end, controller=bank, **options)


def fast_machine(machine, y_range, a_range_deg=None, fast_settings=None):
    """The fast engine's identification of ``machine`` (flexible) over ``y_range`` (m) and
    ``a_range_deg`` (deg; None: the whole circle) with the settings ``fast_settings``
    (:class:`~.fast.settings.FastSettings` fields): from the on-disk cache after the first time,
    and built once per process (:mod:`feeddrive._util.reuse`, store ``"fast machine"``: keyed on
    the machine digest, the ranges, the settings and the cache folder), so that the cases of a
    study in one worker share it with its sampled tables."""
    from .._util.cache import stable_hash
    from .._util.reuse import reuse_store
    from .fast.engine import FastMachine

    fs = dict(fast_settings or {})
    y_range = tuple(float(v) for v in y_range)
    a_range = None if a_range_deg is None else tuple(float(v) for v in a_range_deg)
    key = (machine.digest(), y_range, a_range, stable_hash(fs), os.environ.get("FEEDDRIVE_CACHE", ""))
    return reuse_store("fast machine", size=2).get(
        key, lambda: FastMachine.identify(machine, model="flexible", y_range=y_range, a_range_deg=a_range, **fs))


def fast_machine_of(model, fast_settings=None):
    """The fast engine's identification of the machine of the flexible ``model``: over the Y travel
    (the pose's Y without one) and the A range (the whole circle without one); from the on-disk
    cache after the first time, once per process (:func:`fast_machine_for`)."""
    if model.model != "flexible":
        raise EngineError(f"engine 'fast' runs the flexible machine; the model is {model.model!r} "
                          "(use model='flexible', or engine 'exudyn' for the rigid machine)")
    return fast_machine_for(model.machine, model.pose, fast_settings)


def fast_machine_for(machine, pose, fast_settings=None):
    """:func:`fast_machine` of ``machine`` over its Y travel (the Y of ``pose`` without one) and
    its A range (the whole circle without one): the identification a run from ``pose`` uses."""
    y_range = tuple(machine.y_axis.travel) if machine.y_axis.travel else (pose.y, pose.y)
    a_range = tuple(machine.a_axis.range) if machine.a_axis.range else None
    return fast_machine(machine, y_range, a_range, fast_settings)


def _run_fast(model, bank, t_end: float, fast_settings=None, progress=None, output_step=None):
    """The fast engine on the machine of ``model`` (identified over the Y travel and the A range,
    taken from the on-disk cache after the first time), from rest at the model's pose; ``progress``
    a bar (:mod:`.progress`) at the start and the end of the run; ``output_step`` the signals' step
    (s; :meth:`~.fast.engine.FastMachine.simulate`)."""
    from .progress import make_progress

    fm = fast_machine_of(model, fast_settings)
    bar = make_progress(progress, t_end, "fast")
    if bar is not None:
        bar.update(0.0)
    c0 = time.process_time()
    done = False
    try:
        res = fm.simulate(bank, t_end, start=model.pose, backlash=model.backlash, output_step=output_step)
        done = True
    finally:
        if bar is not None:
            bar.finish(t_end if done else None)
    res.engine, res.cpu_time = "fast", time.process_time() - c0
    return res
