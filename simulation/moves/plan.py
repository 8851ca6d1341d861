"""The plan of a move, shared by every scenario and feedforward variant: the common transition time
``t_T`` within the machine's limits (:func:`plan_moves`), the moves per scenario (:data:`SCENARIOS`:
which axes move) and the planned trajectories.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
import numpy as np

from .variants import MoveVariant

__all__ = ["SCENARIOS", "DEFAULT_T_PRE", "DEFAULT_Y_MOVE", "DEFAULT_A_MOVE_DEG", "MovePlan", "plan_moves", "design_model_for_move", "trajectory_limit_ratios",
           "checked_number", "checked_pair"]


#: Scenarios: name -> the axes that move.
SCENARIOS: Mapping[str, tuple[str, ...]] = {"joint": ("Y", "A"), "a_only": ("A",), "y_only": ("Y",)}


#: s, the default rest before a move (``t_pre``): the machine starts at rest (static equilibrium,
#: every controller state consistent with it), so the rest only has to hold the feedforward's
#: advance (a few position cycles) before the move starts
DEFAULT_T_PRE = 0.05

#: m, the default move of Y (start, end): the move ``feeddrive move`` and the positioning study run
#: without ``--y-move``
DEFAULT_Y_MOVE = (0.0, 0.1)
#: deg, the default move of A (start, end), with :data:`DEFAULT_Y_MOVE`
DEFAULT_A_MOVE_DEG = (0.0, 30.0)


def checked_number(name: str, v, *, positive=False, nonneg=False) -> float:
    """``v`` as a finite float (``positive``: > 0, ``nonneg``: >= 0), else ValueError naming ``name``."""
    if isinstance(v, bool):
        raise ValueError(f"{name}: expected a number, got {v!r}")
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {v!r}") from None
    if not math.isfinite(v) or (positive and v <= 0) or (nonneg and v < 0):
        need = "> 0" if positive else ">= 0" if nonneg else "finite"
        raise ValueError(f"{name}: expected a finite number {need}, got {v!r}")
    return v


def checked_pair(name: str, v) -> tuple[float, float]:
    """``v`` as ``(start, end)`` of finite floats, else ValueError naming ``name``."""
    try:
        a, b = v
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected (start, end), got {v!r}") from None
    return checked_number(f"{name}[0]", a), checked_number(f"{name}[1]", b)


@dataclass(frozen=True)
class MovePlan:
    """The planned moves of a study (shared by every scenario and variant).

    Attributes
    ----------
    y_move : (float, float)
        Start and end of Y, m.
    a_move : (float, float)
        Start and end of A, rad.
    t_S : float
        Start of the move in the simulation, s (after the rest ``t_pre``).
    t_T : float
        Transition time of every variant, s.
    t_T_source : str
        ``"optimal"`` (the polynomial's shortest within the limits), ``"scurve_minimum"`` (the
        s-curves needed longer) or ``"given"``.
    limit_ratios : dict
        Peak / limit of the polynomial joint move at ``t_T`` (velocity, acceleration, motor speed,
        torque per axis; :func:`feeddrive.flatness.transition.optimal_transition_time`).
    scurve_minimum : dict
        Shortest s-curve duration per axis within the NC limits, s.
    """
    y_move: tuple
    a_move: tuple
    t_S: float
    t_T: float
    t_T_source: str
    limit_ratios: Mapping[str, float]
    scurve_minimum: Mapping[str, float]

    @property
    def t_E(self) -> float:
        """End of the planned move, s."""
        return self.t_S + self.t_T

    def moves(self, scenario: str) -> dict[str, tuple[float, float]]:
        """Start and end per axis in ``scenario`` (a standing axis keeps its start)."""
        moving = SCENARIOS[scenario]
        return {"Y": self.y_move if "Y" in moving else (self.y_move[0],) * 2,
                "A": self.a_move if "A" in moving else (self.a_move[0],) * 2}

    def trapezoid_ramp(self, machine, scenario: str, ramp: float = 0.25) -> float:
        """Blend share of the ``"trapezoid"`` trajectory in ``scenario``: the shortest, at least
        ``ramp``, whose peak jerk is within the NC jerk limit of every moving axis (common to the
        axes); at most 1/4 (no plateau)."""
        from ...flatness import blended_trapezoid_factors

        def worst(ramp):
            j = blended_trapezoid_factors(ramp)[2]
            return max(abs(e - s) * j / self.t_T ** 3 / machine.axis_limits(ax).jerk
                       for ax, (s, e) in self.moves(scenario).items())

        if worst(ramp) <= 1.0:
            return float(ramp)
        lo, hi = float(ramp), 0.25
        if worst(hi) > 1.0:
            return hi
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if worst(mid) > 1.0 else (lo, mid)
        return hi

    def trajectory(self, variant: MoveVariant, scenario: str, machine, t, n_derivs: int = 4) -> dict[str, np.ndarray]:
        """Planned position and derivatives 0..n_derivs per axis, ``(n_derivs + 1, N)``, on the
        grid ``t`` (s); beyond order 4 the polynomial and trapezoid only (the s-curve's jerk is
        piecewise constant: zero rows)."""
        from ...flatness import SCurve, blended_trapezoid, rest_to_rest

        out = {}
        for axis, (s, e) in self.moves(scenario).items():
            if s == e and variant.trajectory != "scurve":
                out[axis] = np.vstack([np.full(np.shape(t), s), np.zeros((n_derivs, np.size(t)))])
            elif variant.trajectory == "polynomial":
                out[axis] = rest_to_rest(4, t, self.t_S, self.t_E, s, e, n_derivs=n_derivs)
            elif variant.trajectory == "trapezoid":
                out[axis] = blended_trapezoid(t, self.t_S, self.t_E, s, e,
                                              self.trapezoid_ramp(machine, scenario, variant.ramp), n_derivs=n_derivs)
            else:
                lim = machine.axis_limits(axis)
                sc = SCurve(s, e, lim.velocity, lim.acceleration, lim.jerk, t_S=self.t_S)
                rows = sc.with_duration(max(self.t_T, sc.minimum_duration)).evaluate(t, min(n_derivs, 4))
                out[axis] = np.vstack([rows, np.zeros((n_derivs + 1 - rows.shape[0], np.size(t)))])
        return out


def design_model_for_move(machine, y_move) -> dict[str, float]:
    """The lumped design model of a move of Y from ``y_move[0]`` to ``y_move[1]`` (m): the machine's
    (:meth:`Machine.lumped`, derived from the detailed data with the ``[lumped]`` overrides) with
    its one constant screw stiffness ``c_N`` taken in the middle of the move's travel.

    The model's derivation has ``c_N`` as a constant; the machine's screw stiffness follows the nut.
    In the middle of the travel the constant is nearest the law along the whole move: for a law
    that changes monotonically over the move it halves the largest deviation of the start pose's
    (on the default move of the reference machine, Y 0 -> 0.1 m, 3.4 % against 6.0 %), and the
    feedforward's screw deflection differs from the plant's by at most that share.

    Returns the keywords of :class:`feeddrive.flatness.YAModel`, with ``friction_coupling =
    "quasi_static"``: the drives' setpoints are sampled once per current cycle, shorter transients
    of the couplings than that are left out of the friction's part (the keyword's documentation).
    """
    return {**machine.lumped(y_pos=0.5 * (float(y_move[0]) + float(y_move[1]))), "friction_coupling": "quasi_static"}


def _plan(machine, y_move, a_move, *, t_T, t_pre, keep_contact) -> MovePlan:
    """The plan of :func:`plan_moves` (made anew)."""
    from ...flatness import SCurve, YAModel
    from ...flatness.transition import AxisLimits, contact_torque, optimal_transition_time, polynomial_move_ratios

    y_move, a_move = checked_pair("y_move", y_move), checked_pair("a_move", a_move)
    t_pre = checked_number("t_pre", t_pre, nonneg=True)
    if y_move[0] == y_move[1] and a_move[0] == a_move[1]:
        raise ValueError("y_move and a_move are both of zero length: nothing moves")
    for name, y in (("start", y_move[0]), ("end", y_move[1])):
        machine.check_position("Y", y, f"the move's {name}:")
    for name, a in (("start", a_move[0]), ("end", a_move[1])):
        machine.check_position("A", math.degrees(a), f"the move's {name}:")
    lim = {ax: AxisLimits.from_object(machine.axis_limits(ax), ax) for ax in ("Y", "A")}
    mins = {}
    for ax, (s, e) in (("Y", y_move), ("A", a_move)):
        nc = machine.axis_limits(ax)
        mins[ax] = SCurve(s, e, nc.velocity, nc.acceleration, nc.jerk).minimum_duration
    model = YAModel(**design_model_for_move(machine, y_move))
    cap = None
    if keep_contact:
        pairs = [(p.tension_torque, p.weighting) for p in machine.main_sub.values()
                 if machine.drives[p.main].axis == "A"]
        if not pairs or min(p for p, _ in pairs) <= 0:
            raise ValueError("keep_contact: expected main-sub pairs on A with tension_torque > 0; "
                             f"the machine has {pairs or 'none'} (tension N m, weighting)")
        cap = contact_torque(pairs)
    t_opt = optimal_transition_time(model, y_move, a_move, lim["Y"], lim["A"], contact_torque_a=cap)
    if t_T is None:
        t_T, source = t_opt.t_T, "optimal"
        if max(mins.values()) > t_T:
            t_T, source = max(mins.values()), "scurve_minimum"
    else:
        t_T, source = checked_number("t_T", t_T, positive=True), "given"
        worst = max(mins, key=mins.get)
        if t_T < mins[worst] * (1 - 1e-12):
            raise ValueError(f"t_T = {t_T:g} s is shorter than the s-curve of axis {worst} needs within "
                             f"its NC limits ({mins[worst]:.6g} s)")
    ratios = polynomial_move_ratios(model, y_move, a_move, lim, t_T, samples=2001, contact_torque_a=cap)
    return MovePlan(y_move, a_move, t_pre, float(t_T), source, ratios, mins)


def plan_moves(machine, y_move, a_move, *, t_T: float | None = None, t_pre: float = DEFAULT_T_PRE,
               keep_contact: bool = False) -> MovePlan:
    """Common transition time and limits of the moves (see :class:`MovePlan`).

    Parameters
    ----------
    machine : feeddrive.Machine
    y_move : (float, float)
        Y start and end, m.
    a_move : (float, float)
        A start and end, rad.
    t_T : float, optional
        Transition time, s; default the optimised one of the polynomial joint move, lengthened to
        the s-curves' minimum if they need longer.
    t_pre : float
        Rest before the move, s (the move starts at ``t_S = t_pre``; default
        :data:`DEFAULT_T_PRE`).
    keep_contact : bool
        Optimise ``t_T`` also against the A torque at which both meshes of every main-sub side
        stay in contact (the exact feedforward's ``|M_A|`` against
        :func:`feeddrive.flatness.transition.contact_torque` of the machine's A pairs; the ratio
        ``A.contact`` of :attr:`MovePlan.limit_ratios`). Needs main-sub pairs on A.

    Notes
    -----
    A plan depends on the machine and the move only: it is made once per process for each
    (machine digest, moves, ``t_T``, ``t_pre``, ``keep_contact``) and reused
    (:mod:`feeddrive._util.reuse`, store ``"move plan"``).

    Raises
    ------
    ValueError
        Both moves of zero length, a given ``t_T`` below the s-curves' minimum duration, or
        ``keep_contact`` without tensioned main-sub pairs on A.
    """
    from ..._util.reuse import reuse_store

    y_move, a_move = checked_pair("y_move", y_move), checked_pair("a_move", a_move)
    key = (machine.digest(), y_move, a_move, None if t_T is None else checked_number("t_T", t_T, positive=True),
           checked_number("t_pre", t_pre, nonneg=True), bool(keep_contact))
    return reuse_store("move plan", size=64).get(
        key, lambda: _plan(machine, y_move, a_move, t_T=t_T, t_pre=t_pre, keep_contact=keep_contact))


def trajectory_limit_ratios(machine, traj: Mapping[str, np.ndarray]) -> dict[str, float]:
    """:func:`~feeddrive.flatness.transition.limit_ratios` of the planned trajectories ``traj`` (rows
    0..2 at least: position, velocity, acceleration per axis) against the NC limits: load-side
    velocity and acceleration, motor speed; only those above 1 (empty: within every limit)."""
    from ...flatness.transition import limit_ratios

    peaks, limits = {}, {}
    for axis, rows in traj.items():
        limits[axis] = machine.axis_limits(axis)
        v, a = float(np.max(np.abs(rows[1]))), float(np.max(np.abs(rows[2])))
        peaks[axis] = {"velocity": v, "acceleration": a, "speed": v * machine.motor_per_load(axis)}
    return {k: r for k, r in limit_ratios(peaks, limits).items() if r > 1.0 + 1e-9}
