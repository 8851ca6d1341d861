"""feeddrive.simulation.moves: rest-to-rest moves of Y and A on a machine model: the feedforward
variants, the plan, one simulated run and its metrics.

A move is planned once (:func:`plan_moves`: the common transition time ``t_T`` within the
machine's limits) and then run per *scenario* (which axes move, :data:`SCENARIOS`) and per
*feedforward variant* (:data:`FEEDFORWARD_VARIANTS`, or an own :class:`MoveVariant`).

The variants: :mod:`.variants`; the plan: :mod:`.plan`; a run: :mod:`.run`; its result and
metrics: :mod:`.result`.
"""
from .plan import (DEFAULT_A_MOVE_DEG, DEFAULT_T_PRE, DEFAULT_Y_MOVE, SCENARIOS, MovePlan, checked_number, checked_pair, design_model_for_move, plan_moves,
                   trajectory_limit_ratios)
from .result import DISPLAY_UNITS, METRIC_AXES, METRIC_FIELDS, MoveRun, axis_measurement
from .run import simulate_move
from .variants import DEFAULT_FEEDFORWARDS, FEEDFORWARD_VARIANTS, TRAJECTORIES, MoveVariant, variant_of

__all__ = ["MoveVariant", "FEEDFORWARD_VARIANTS", "DEFAULT_FEEDFORWARDS", "TRAJECTORIES", "DEFAULT_T_PRE", "DEFAULT_Y_MOVE", "DEFAULT_A_MOVE_DEG", "SCENARIOS",
           "METRIC_FIELDS", "METRIC_AXES", "DISPLAY_UNITS", "MovePlan", "MoveRun", "plan_moves", "simulate_move",
           "variant_of", "design_model_for_move", "checked_number", "checked_pair", "trajectory_limit_ratios",
           "axis_measurement"]
