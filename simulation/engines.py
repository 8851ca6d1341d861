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
import sys
import time
from typing import Any

from .result import SimulationResult

__all__ = ["ENGINES", "DEFAULT_ENGINE", "EngineError", "run_engine", "check_engine", "engine_options", "fast_machine_of",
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
    "fast": ("fast_settings", "progress"),
}


class EngineError(ValueError):
    """An unknown engine, or an option the engine does not take."""


def check_engine(engine: str) -> str:
    """``engine`` if it names an engine, else :class:`EngineError` listing the names."""
    if engine not in ENGINES:
        raise EngineError(f"engine: expected one of {', '.join(ENGINES)}, got {engine!r}")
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
        check (a warning on stderr beyond :data:`LTI_A_EXCURSION_DEG`).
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
    if engine == "exudyn":
        from .exudyn_engine import simulate
        return simulate(model, t_end, controller=bank, **options)
    if engine == "fast":
        return _run_fast(model, bank, t_end, **options)
    from .lti_engine import simulate_linear
    if a_excursion_deg is not None and math.isfinite(a_excursion_deg) and abs(a_excursion_deg) > LTI_A_EXCURSION_DEG:
        print(f"feeddrive: warning: engine 'lti' is the linearisation at {model.pose.label()}; the A axis "
              f"moves {abs(a_excursion_deg):.3g} deg from it (valid up to about {LTI_A_EXCURSION_DEG:g} deg): "
              "use engine 'exudyn' for large moves", file=sys.stderr)
    return simulate_linear(model, t_end, controller=bank, **options)


def fast_machine_of(model, fast_settings=None):
    """The fast engine's identification of the machine of the flexible ``model``: over the Y travel
    (the pose's Y without one) and the A range (the whole circle without one); from the on-disk
    cache after the first time."""
    from .fast.engine import FastMachine

    if model.model != "flexible":
        raise EngineError(f"engine 'fast' runs the flexible machine; the model is {model.model!r} "
                          "(use model='flexible', or engine 'exudyn' for the rigid machine)")
    m = model.machine
    y_range = tuple(m.y_axis.travel) if m.y_axis.travel else (model.pose.y, model.pose.y)
    a_range = tuple(m.a_axis.range) if m.a_axis.range else None
    return FastMachine.identify(m, model="flexible", y_range=y_range, a_range_deg=a_range, **dict(fast_settings or {}))


def _run_fast(model, bank, t_end: float, fast_settings=None, progress=None):
    """The fast engine on the machine of ``model`` (identified over the Y travel and the A range,
    taken from the on-disk cache after the first time), from rest at the model's pose; ``progress``
    a bar (:mod:`.progress`) at the start and the end of the run."""
    from .progress import make_progress

    fm = fast_machine_of(model, fast_settings)
    bar = make_progress(progress, t_end, "fast")
    if bar is not None:
        bar.update(0.0)
    c0 = time.process_time()
    done = False
    try:
        res = fm.simulate(bank, t_end, start=model.pose, backlash=model.backlash)
        done = True
    finally:
        if bar is not None:
            bar.finish(t_end if done else None)
    res.engine, res.cpu_time = "fast", time.process_time() - c0
    return res
