"""One simulated move of Y and A on a machine model (:func:`simulate_move`): the planned move of one
scenario with one feedforward variant, through an engine.

Runs start from the machine at rest at the start pose
(:func:`feeddrive.mbs_models.assembly.build_machine`: static equilibrium with the main-sub
tension established, the measuring systems reading the pose; the controller bank starts from the
holding torques of that equilibrium, :meth:`feeddrive.control.ControllerBank.reset`) and go
through an engine of :mod:`feeddrive.simulation.engines`. The rest before the move (``t_pre``,
default :data:`DEFAULT_T_PRE`) is a true rest: the metrics do not depend on its length.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..._util.phases import phase
from .plan import MovePlan, design_model_for_move, trajectory_limit_ratios
from .result import MoveRun, axis_measurement
from .variants import MoveVariant

__all__ = ["simulate_move", "exact_setpoints"]


def exact_setpoints(machine, t_grid, ff, traj, timing: str) -> list:
    """The controller bank's setpoints of both axes for the exact feedforward ``ff``
    (:meth:`feeddrive.flatness.YAModel.feedforward` on ``t_grid``, s) along the trajectories
    ``traj`` (``{"Y": (k, N), "A": (k, N)}``, rows the derivatives), with the bank's ``timing``
    (``"aligned"`` or ``"none"``): :class:`~feeddrive.control.setpoints.AxisSetpoints` per axis.
    The speed integrators start with the holding torques, so the torques fed are the exact
    torques' change from the rest (their static part, gravity, is held already)."""
    from ...control import AxisSetpoints
    from ...control.feedforward import exact_feedforward
    from ...control.setpoints import ExactFeedforward

    ex = exact_feedforward(machine, t_grid, ff, traj["Y"], traj["A"])
    ex = ExactFeedforward(ex.t, ex.position, ex.speed, {n: v - v[0] for n, v in ex.torque.items()})
    return [AxisSetpoints(axis, (t_grid, traj[axis][0]), feedforward="exact", exact=ex, timing=timing)
            for axis in ("Y", "A")]


# ----------------------------------------------------------------------------- planning ---


# ---------------------------------------------------------------------------- one run ---


def simulate_move(machine, model, plan: MovePlan, scenario: str, variant: MoveVariant, *,
                  t_settle: float, sample_time: float = 2.5e-4, axis_centre=None, engine: str = "exudyn",
                  simulation: Mapping[str, Any] | None = None, static=None, error_estimate="off") -> MoveRun:
    """Simulate one move of ``plan`` on ``model`` (built by the study at the move's start pose).

    Parameters
    ----------
    machine : feeddrive.Machine
    model : feeddrive.mbs_models.machine_model.MachineModel
        In its initial state (the study's start model; a simulation leaves it reusable).
    plan : MovePlan
    scenario : str
        A key of :data:`SCENARIOS`.
    variant : MoveVariant
    t_settle : float
        Simulated time after the end of the planned move, s.
    sample_time : float
        Output sample time, s (a whole number of solver steps, at least one).
    axis_centre : (float, float), optional
        Global (y, z) of the A axis at the start, m (the centre of the nominal WCP path);
        default: the model's at rest (:attr:`MachineModel.rest_axis_centre`), else (measured Y, 0).
    engine : str
        Name of the engine (:data:`feeddrive.simulation.engines.ENGINES`). On ``"lti"`` (the
        linearisation at rest, without Coulomb friction) the feedforward's friction compensation
        (``control.friction_ffw``) is off, and the nominal WCP path is the first-order
        kinematics of the pose, as the linearised WCP sensor is.
    simulation : mapping, optional
        Further keywords of the engine (:func:`feeddrive.simulation.engines.run_engine`, e.g.
        ``spectral_radius``, ``modified_newton``).
    static : feeddrive.simulation.static_path.StaticPath, optional
        The static WCP deviation over the scenario's poses (shared by its variants); default
        computed here (:func:`feeddrive.simulation.static_path.static_path`).
    error_estimate : ErrorEstimate or str or None
        The fast engine's error estimate of the figures (:mod:`.estimate`): a mode
        (``"off"``, ``"mark"``, ``"refine"``, ``"refuse"``) or an :class:`~.estimate.ErrorEstimate`;
        None: ``"mark"`` on the fast engine, ``"off"`` on the others. On: the same move again
        with twice the fast engine's ``substeps`` on the same controller bank, the run's
        ``estimate`` set.

    Returns
    -------
    MoveRun

    Raises
    ------
    ErrorEstimateExceeded
        Mode ``"refuse"``: a figure's estimated error exceeds the tolerance.
    """
    from ...control import AxisSetpoints, ControllerBank
    from ...flatness import YAModel
    from ..engines import run_engine
    from .estimate import error_estimate_of, estimated_run

    estimate = error_estimate_of(error_estimate, engine)
    if engine == "lti" and any(d.control.friction_ffw for d in machine.drives.values()):
        # the linearisation at rest has no Coulomb friction: compensating it would be an error
        machine = machine.without_coulomb_friction()
    s = machine.sampling
    delay = s.setpoint_delay * s.position_cycle
    t_end = plan.t_E + t_settle
    step = s.current_cycle
    # planned trajectories on a fine grid (held outside it by the setpoint samplers)
    t_grid = np.arange(0.0, t_end + 4 * s.interpolator_cycle + step, step)
    programmed = plan.trajectory(variant, scenario, machine, t_grid, n_derivs=6 if variant.deflection else 4)
    over = trajectory_limit_ratios(machine, programmed)
    if over:
        import sys

        worst = ", ".join(f"{k} {v:.3g}x" for k, v in over.items())
        print(f"feeddrive: warning: variant {variant.name!r} ({scenario}) exceeds the NC limits at t_T = {plan.t_T:.4g} s "
              f"({worst} the limit): the drives saturate; give a longer t_T or let the plan choose it", file=sys.stderr)
    traj, offsets, coeffs = programmed, None, None
    lp = design_model_for_move(machine, plan.moves(scenario)["Y"])
    for axis, key in (("Y", "F_c"), ("A", "T_c")):  # friction compensation: control.friction_ffw
        lp[key] *= machine.drives[machine.axis_drives(axis)[0]].control.friction_ffw
    if variant.deflection or variant.flexible_ffw:
        from ..deflection import deflection_offsets, path_coefficients

        coeffs = path_coefficients(model, plan.moves(scenario)["A"], y_move=plan.moves(scenario)["Y"],
                                   fast_settings=dict(simulation or {}).get("fast_settings"),
                                   lumped=lp if variant.flexible_ffw else None)
    if variant.deflection:
        offsets = dict(zip(("Y", "A"), deflection_offsets(coeffs, t_grid, programmed["Y"], programmed["A"])))
        traj = {ax: programmed[ax][:5] + offsets[ax] for ax in ("Y", "A")}
    timing = "aligned" if variant.aligned else "none"
    holding = dict(zip(model.drives, (float(v) for v in model.holding_torques)))
    setpoints = []
    if variant.feedforward == "exact":
        ff = YAModel(**lp).feedforward(t_grid, traj["Y"], traj["A"])
        if variant.flexible_ffw:
            from ..deflection import feedforward_correction

            ff = dict(ff)
            for key, extra in feedforward_correction(coeffs, t_grid, traj["Y"], traj["A"]).items():
                ff[key] = ff[key] + extra
        setpoints = exact_setpoints(machine, t_grid, ff, traj, timing)
    else:
        for axis in ("Y", "A"):
            setpoints.append(AxisSetpoints(axis, (t_grid, traj[axis][0]), feedforward=variant.feedforward,
                                           timing=timing))
    bank = ControllerBank.from_machine(machine, setpoints, t_end=t_end + s.position_cycle,
                                       decimation=int(round(s.position_cycle / s.current_cycle)),
                                       initial_torque=holding)
    if static is None:
        from ..static_path import static_path

        mv = plan.moves(scenario)
        static = static_path(machine, model, mv["Y"], mv["A"], engine=engine, simulation=simulation)
    a0, a1 = plan.moves(scenario)["A"]
    options = dict(simulation or {})
    if engine == "fast":  # the fast engine forms the signals at the output samples only
        options.setdefault("output_step", sample_time)

    def run_with(opts) -> MoveRun:
        res = run_engine(engine, model, bank, t_end, a_excursion_deg=math.degrees(abs(a1 - a0)), **opts)
        return _move_run(res, model, bank, machine, plan, scenario, variant, traj, programmed, offsets, t_grid,
                         static, sample_time, axis_centre, delay)

    run = run_with(options)
    if not estimate.active:
        return run
    fast = dict(options.get("fast_settings") or {})

    def rerun(substeps: int) -> MoveRun:
        return run_with(dict(options, fast_settings={**fast, "substeps": substeps}))

    from ..fast.settings import FastSettings

    return estimated_run(run, rerun, int(fast.get("substeps", FastSettings.substeps)), estimate, machine)


def _move_run(res, model, bank, machine, plan, scenario, variant, traj, programmed, offsets, t_grid, static,
              sample_time, axis_centre, delay) -> MoveRun:
    """The :class:`MoveRun` of the engine's result ``res`` (the signals at the output samples
    against the reference, the WCP deviation and its static part, the axes' torques)."""
    with phase("metrics"):      # what follows is computed from the response
        k = max(1, int(round(sample_time / res.step)))
        t = res.t[::k]
        actual = {ax: axis_measurement(res, model, bank, ax)[::k] for ax in ("Y", "A")}
        reference = {ax: np.interp(t - delay, t_grid, traj[ax][0]) for ax in ("Y", "A")}
        path = {ax: np.interp(t - delay, t_grid, programmed[ax][0]) for ax in ("Y", "A")}
        # WCP: start point carried along the planned kinematics (axis on y = Y, z = 0; Rx(A))
        wy, wz = res["wcp:y"][::k], res["wcp:z"][::k]
        if axis_centre is None:
            axis_centre = getattr(model, "rest_axis_centre", None)
        c_y, c_z = (actual["Y"][0], 0.0) if axis_centre is None else map(float, axis_centre)
        r_y, r_z = wy[0] - c_y, wz[0] - c_z
        da = path["A"] - actual["A"][0]
        if res.engine == "lti":
            # the linearised machine's WCP is first order in its A rotation (y0 + C x): its
            # nominal path is the same first-order kinematics, else the deviation holds the
            # rotation's second-order term |r| da^2 / 2 (7.6 um at |r| = 0.2 m and 0.5 deg)
            c, sn = np.ones_like(da), da
        else:
            c, sn = np.cos(da), np.sin(da)
        nom_y = c_y + (path["Y"] - actual["Y"][0]) + c * r_y - sn * r_z
        nom_z = c_z + sn * r_y + c * r_z
        wcp_error = np.column_stack([wy - nom_y, wz - nom_z])
        wcp_static = static.deviation(path["Y"], path["A"])
        # torques are held over the steps starting at torque_t: sample at the step start <= t
        names = list(res.drive_names)
        idx = np.clip(np.searchsorted(res.torque_t, t, side="right") - 1, 0, len(res.torque_t) - 1)
        torque = {ax: res.torque[idx][:, [names.index(n) for n in machine.axis_drives(ax)]].sum(axis=1)
                  for ax in ("Y", "A")}
        return MoveRun(scenario, variant, t, reference, actual, wcp_error, torque, plan.t_S, plan.t_E + delay,
                       res.wall_time, res.engine, res.cpu_time, wcp_static,
                       path if offsets is not None else None)
