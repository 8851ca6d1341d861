"""feeddrive.simulation: the one layer that couples the controllers with the mechanics.

:mod:`feeddrive.control` (sampled controllers, numpy) and :mod:`feeddrive.mbs_models` (the
Exudyn machine) never import each other; this package runs a controller bank on a machine
model through an *engine*.
"""

from .engines import DEFAULT_ENGINE, ENGINES, EngineError, run_engine
from .result import SimulationError, SimulationResult
from .move_result import MoveResult, TimeSignal
from .simulation import MODELS, Simulation, simulate

__all__ = ["Simulation", "MoveResult", "TimeSignal", "simulate", "run_engine", "ENGINES", "DEFAULT_ENGINE",
           "MODELS", "EngineError", "SimulationError", "SimulationResult"]
