"""The per-motor side torque of the main-sub pairs on the default moves, against their tension.

A main-sub pair drives one gear wheel with two motors; its tension ``M_p`` (motor side, main +,
sub -) keeps both meshes on their flanks. The controller splits the side's torque ``M_s`` by the
weighting ``w`` (:func:`feeddrive.config.statics.split_pair`)::

    M_main = w M_s + M_p,      M_sub = (1 - w) M_s - M_p

so the sub's mesh leaves its flank when ``(1 - w) M_s > M_p`` and the main's when ``-w M_s > M_p``:
the pair loses its preload and crosses its backlash. The *per-motor side torque* is the share of
the motor that works against its tension, ``max((1 - w) M_s, -w M_s)``, and ``M_s`` the pair's
share of the axis torque (:func:`feeddrive.config.statics.axis_torque_shares`: the sides of a gantry
carry equal shares).

The axis torque is the rigid inverse dynamics of the planned moves: the exact feedforward of the
lumped design model (:meth:`feeddrive.flatness.YAModel.feedforward`: inertia, gravity of the
eccentric bridge, the coupling of Y and A, viscous and Coulomb friction) along the trajectory
each feedforward variant programs (:meth:`MovePlan.trajectory`), on the moves ``feeddrive move``
runs by default: :data:`~.plan.DEFAULT_Y_MOVE`, :data:`~.plan.DEFAULT_A_MOVE_DEG`, every scenario
of :data:`~.plan.SCENARIOS` and every variant of :data:`~.variants.DEFAULT_FEEDFORWARDS`, with the
planned transition time (:func:`~.plan.plan_moves`). No time simulation: the Exudyn machine on the
same move gives the motors' torques within 2 % of it (``tests/test_hostile_check.py``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .plan import DEFAULT_A_MOVE_DEG, DEFAULT_Y_MOVE, SCENARIOS, design_model_for_move, plan_moves
from .variants import DEFAULT_FEEDFORWARDS, variant_of

__all__ = ["SideTorque", "side_torques", "tension_findings"]


@dataclass(frozen=True)
class SideTorque:
    """The largest per-motor side torque of one main-sub pair over the moves (module docstring).

    Attributes
    ----------
    pair : str
        The pair's name (``main_sub.<pair>``).
    drive : str
        The motor that works against its tension there (the sub for a positive side torque).
    move : str
        ``"<scenario>/<feedforward>"``, as ``feeddrive move`` names its runs.
    torque : float
        The per-motor side torque, N m (motor side).
    t : float
        When, s from the start of the move.
    tension : float
        The pair's ``tension_torque``, N m.
    """

    pair: str
    drive: str
    move: str
    torque: float
    t: float
    tension: float

    @property
    def ratio(self) -> float:
        """``torque / tension`` (inf without tension): above 1 the pair loses its preload."""
        return self.torque / self.tension if self.tension > 0 else math.inf


def side_torques(machine, *, y_move=DEFAULT_Y_MOVE, a_move_deg=DEFAULT_A_MOVE_DEG,
                 scenarios: Sequence[str] = tuple(SCENARIOS), feedforwards: Sequence[str] = DEFAULT_FEEDFORWARDS,
                 t_T: float | None = None) -> dict[str, SideTorque]:
    """The largest per-motor side torque of every main-sub pair of ``machine`` over the moves
    (module docstring; default: the default moves of ``feeddrive move``).

    Parameters
    ----------
    machine : feeddrive.Machine
    y_move : (float, float)
        Y start and end, m.
    a_move_deg : (float, float)
        A start and end, deg.
    scenarios, feedforwards : sequence of str
        Names of :data:`~.plan.SCENARIOS` and :data:`~.variants.FEEDFORWARD_VARIANTS`.
    t_T : float, optional
        Transition time, s (default: the plan's).

    Returns
    -------
    dict
        Pair name -> :class:`SideTorque` (empty without main-sub pairs).

    Raises
    ------
    ValueError
        The moves cannot be planned on the machine (:func:`~.plan.plan_moves`).
    """
    from ...config.statics import axis_torque_shares
    from ...flatness import YAModel

    pairs = {name: p for name, p in machine.main_sub.items()}
    if not pairs:
        return {}
    plan = plan_moves(machine, y_move, tuple(math.radians(float(a)) for a in a_move_deg), t_T=t_T)
    t = np.arange(0.0, plan.t_E + machine.sampling.position_cycle, machine.sampling.position_cycle)
    best: dict[str, SideTorque] = {}
    for scenario in scenarios:
        model = YAModel(**design_model_for_move(machine, plan.moves(scenario)["Y"]))
        done = {}
        for name in feedforwards:
            variant = variant_of(name)
            key = (variant.trajectory, variant.ramp)
            if key not in done:  # the variants of one trajectory need the same torque
                traj = plan.trajectory(variant, scenario, machine, t)
                done[key] = model.feedforward(t, traj["Y"], traj["A"])
            ff = done[key]
            for pname, p in pairs.items():
                axis = machine.drives[p.main].axis
                shares = axis_torque_shares(machine, axis)
                M_s = (shares[p.main] + shares[p.sub]) * np.asarray(ff[f"M_{axis}"], float)
                w = p.weighting
                against = np.maximum((1.0 - w) * M_s, -w * M_s)
                k = int(np.argmax(against))
                cand = SideTorque(pname, p.sub if M_s[k] >= 0 else p.main, f"{scenario}/{variant.name}",
                                  float(against[k]), float(t[k] - plan.t_S), float(p.tension_torque))
                if pname not in best or cand.torque > best[pname].torque:
                    best[pname] = cand
    return best


def tension_findings(machine, torques: dict[str, SideTorque] | None = None) -> list:
    """A :class:`feeddrive.config.checks.Finding` per main-sub pair whose tension is below its
    largest per-motor side torque of the default moves (``torques``: default :func:`side_torques`),
    naming the move, the torque and the ratio; one finding when the default moves cannot be
    planned on the machine."""
    from ...config.checks import Finding

    if not machine.main_sub:
        return []
    if torques is None:
        try:
            torques = side_torques(machine)
        except ValueError as exc:
            return [Finding("main_sub", f"the tension is not checked: the default moves (Y {DEFAULT_Y_MOVE[0]:g} -> "
                                        f"{DEFAULT_Y_MOVE[1]:g} m, A {DEFAULT_A_MOVE_DEG[0]:g} -> "
                                        f"{DEFAULT_A_MOVE_DEG[1]:g} deg) cannot be planned: {exc}")]
    out = []
    for name, s in torques.items():
        if s.torque > s.tension:
            out.append(Finding(f"main_sub.{name}.tension_torque",
                               f"{s.tension:g} N m is below the largest per-motor side torque of the default moves, "
                               f"{s.torque:.2f} N m of {s.drive} on move {s.move} at t = {s.t:.3f} s ("
                               + (f"ratio {s.ratio:.2f}" if s.tension > 0 else "no tension")
                               + "): the pair loses its preload there and crosses its backlash"))
    return out
