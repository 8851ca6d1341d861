"""The exact feedforward and the A bearings' pre-sliding, on the lumped A axis: where the
following error that the friction adds comes from.

Plain script, prints figures (CPU times by ``time.process_time``):

    python bench/bench_friction_feedforward.py [--gear-scale S]

The default move's A part alone (A 0 -> 30 deg in the joint move's t_T, ``poly_exact``: the
flatness-based feedforward with the friction along the planned motion, the moves' quasi-static
friction coupling) through the controller bank on the lumped A axis
(:func:`feeddrive.simulation.lumped_plant.machine_plant`: the four motors on their gears to the
bridge, the bearings' friction element on the bridge), of the reference machine with the bridge's
eccentricity set to 0 so that the plant is the design model the feedforward inverts (no gravity
torque, no coupling to Y). Printed, as peak following errors of A (arcsec):

* the machine with its friction in the plant and the feedforward, and without it in both;
* the friction torque the plant's bristle law gives along its own simulated motion against the
  feedforward's along the planned motion (one setpoint delay later, as the aligned feedforward
  applies it), their largest difference, and the following error that difference alone gives
  through the closed loop (the frictionless machine with the difference as a load torque; by
  superposition it is the change from the next line to the first, checked);
* the plant's friction replaced by the feedforward's own friction torque along the planned motion,
  applied to the bridge: what is left when the plant's friction is exactly what the feedforward
  compensates;
* the same with the gears ``--gear-scale`` times stiffer (default 100) in plant and feedforward,
  and with the feedforward's exact friction coupling (``YAModel(friction_coupling="exact")``).
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np

ARCSEC = math.pi / 180.0 / 3600.0


def a_move(machine_ff, machine_plant_m, plan, load_torque=None, coupling=None):
    """The A-only default move of ``plan`` with ``poly_exact`` designed on ``machine_ff`` and run on
    the lumped plant of ``machine_plant_m``; ``load_torque`` ``(t, T)`` a torque on the bridge (N m,
    acting as friction does, interpolated), ``coupling`` the feedforward's friction coupling.
    Returns ``(t, e, x, plant, planned friction (t, T))``, ``e`` the A following error (rad)
    against the reference one setpoint delay later."""
    from feeddrive.control import ControllerBank
    from feeddrive.flatness import YAModel
    from feeddrive.simulation.lumped_plant import machine_plant, simulate_lumped_plant
    from feeddrive.simulation.moves import design_model_for_move
    from feeddrive.simulation.moves.run import exact_setpoints
    from feeddrive.simulation.moves.variants import variant_of

    variant = variant_of("poly_exact")
    s = machine_ff.sampling
    t_end = plan.t_E + 0.1
    t_grid = np.arange(0.0, t_end + 4 * s.interpolator_cycle + s.current_cycle, s.current_cycle)
    traj = plan.trajectory(variant, "a_only", machine_ff, t_grid, n_derivs=4)
    lp = design_model_for_move(machine_ff, plan.moves("a_only")["Y"])
    if coupling is not None:
        lp["friction_coupling"] = coupling
    ff = YAModel(**lp).feedforward(t_grid, traj["Y"], traj["A"])
    timing = "aligned" if variant.aligned else "none"
    bank = ControllerBank.from_machine(machine_ff, exact_setpoints(machine_ff, t_grid, ff, traj, timing),
                                       t_end=t_end + s.position_cycle,
                                       decimation=int(round(s.position_cycle / s.current_cycle)))
    plant = machine_plant(machine_plant_m)
    i_bridge = plant.A.shape[0] - 1  # the A star comes last: its load's speed is the last state
    b = machine_plant_m.bridge
    forces = () if load_torque is None else (
        (i_bridge, b.inertia + b.mass * b.eccentricity ** 2, lambda t: np.interp(t, *load_torque)),)
    sim = simulate_lumped_plant(bank, plant, t_end, load_forces=forces)
    delay = s.setpoint_delay * s.position_cycle
    a_drive = list(machine_ff.drives).index(machine_ff.axis_drives("A")[0])
    e = sim.x @ plant.C_load[a_drive] - np.interp(sim.t - delay, t_grid, traj["A"][0])
    element = machine_ff.friction("A")
    planned = (t_grid + delay, element.along(t_grid, list(traj["A"][1:4]))[0]) if element.active else None
    return sim.t, e, sim.x, plant, planned


def _peak(e) -> float:
    return float(np.max(np.abs(e))) / ARCSEC


def main(argv=None) -> int:
    from feeddrive import load_machine, reference_machine_path
    from feeddrive.simulation.moves import plan_moves

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--gear-scale", type=float, default=100.0)
    args = ap.parse_args(argv)
    m = load_machine(reference_machine_path()).with_values({"bridge.eccentricity": 0.0})
    free = m.without_coulomb_friction()
    plan = plan_moves(m, (0.0, 0.1), (0.0, math.radians(30.0)))
    element = m.friction("A")
    print(f"A 0 -> 30 deg alone, t_T {plan.t_T:.3f} s, from t_S {plan.t_S:.3f} s; bearings {element.force:g} N m, "
          f"pre-sliding {element.presliding_range:g} rad, bristle {element.stiffness:.3g} N m/rad")

    c0 = time.process_time()
    t, e_fric, x, plant, planned = a_move(m, m, plan)
    _, e_free, _, _, _ = a_move(free, free, plan)
    print(f"with the friction (plant and feedforward) {_peak(e_fric):.4f} arcsec at t = {t[np.argmax(np.abs(e_fric))]:.4f} s; "
          f"without it {_peak(e_free):.4f} arcsec ({time.process_time() - c0:.1f} CPU s)")

    # the plant's friction torque along its own motion: the element replayed on the bridge speed
    # the plant stepped it with (the speed of each step's start, held over the step)
    c0 = time.process_time()
    i_v, law, _ = plant.friction[-1]
    z, own = law.initial_state(), np.empty(t.size)
    for k in range(t.size):
        own[k], z = law.step(x[k, i_v], t[1] - t[0], z)
    dT = own - np.interp(t, *planned)
    k = int(np.argmax(np.abs(dT)))
    slip = planned[0][int(np.argmax(np.abs(planned[1]) >= element.force))]
    _, e_dT, _, _, _ = a_move(free, free, plan, load_torque=(t, dT))
    _, e_plan, _, _, _ = a_move(m, free, plan, load_torque=planned)
    print(f"friction torque along the simulated motion - along the planned one: largest {dT[k]:+.3g} N m at "
          f"t = {t[k]:.4f} s (the planned break-away at {slip:.4f} s); alone through the closed loop "
          f"{_peak(e_dT - e_free):.4f} arcsec (superposition: the change it makes {_peak(e_fric - e_plan):.4f})")
    print(f"the plant's friction replaced by the feedforward's own torque along the planned motion: "
          f"{_peak(e_plan):.4f} arcsec ({time.process_time() - c0:.1f} CPU s)")

    c0 = time.process_time()
    stiff = {"a_axis.gear_stiffness": args.gear_scale * m.a_axis.gear_stiffness}
    ms, fs = m.with_values(stiff), free.with_values(stiff)
    _, e_s, _, _, planned_s = a_move(ms, ms, plan)
    _, e_s0, _, _, _ = a_move(fs, fs, plan)
    _, e_sp, _, _, _ = a_move(ms, fs, plan, load_torque=planned_s)
    print(f"gears {args.gear_scale:g} x stiffer: with the friction {_peak(e_s):.4f}, without {_peak(e_s0):.4f}, "
          f"the feedforward's own torque on the bridge {_peak(e_sp):.4f} arcsec")
    _, e_x, _, _, _ = a_move(m, m, plan, coupling="exact")
    _, e_xp, _, _, _ = a_move(m, free, plan, load_torque=planned, coupling="exact")
    print(f"exact friction coupling: with the friction {_peak(e_x):.4f}, the feedforward's own torque on the bridge "
          f"{_peak(e_xp):.4f} arcsec ({time.process_time() - c0:.1f} CPU s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
