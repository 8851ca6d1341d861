"""Performance benchmark of the full flexible machine with its controllers, and how the cost grows.

    .venv/bin/python bench/bench_performance.py [--t 1.0] [--out results/bench] [--quick] [--repeat 3]

Scenario: the flexible reference machine (8 + 8 eigenmodes, 46 modal coordinates) at Y = 0, A = 0,
six drives with their cascade controllers (current 62.5 us, speed 125 us, position 1 ms, gantry,
main-sub with tension) and the machine file's (tuned) gains, holding the pose, a 10 um Y setpoint
step at 20 ms and a 20 urad A step at 50 ms (through the interpolator). Backlash off (the
linearised path needs the meshes in contact). ``--a-kpn`` overrides the A speed-loop gain.

The main comparison, in one process and in turn (``sys.exudynFast = True`` unless ``--no-exudyn-fast``):

(a)  fast: the mechanics as the sampled LTI linearisation (:mod:`feeddrive.simulation.lti_engine`: exact
     zero-order hold over the current cycle, same M, K, D, modes), one bank call per current cycle;
(a') the nonlinear Exudyn model, solver ``"fast"``, idle encoder connectors off, step = current
     cycle (``--t-exudyn`` of machine time);
(b)  the same mechanics with constant (holding) motor torques; also the torques of (a) replayed
     open loop (same motion, no controller: the mechanics' own cost for that motion);
(c)  straightforward: nonlinear Exudyn, full Newton, numerical Jacobians (forODE2), step = current
     cycle (``--t-reference`` of machine time).

Prints wall time per simulated second, the ratios a/b and c/a, and the agreement of (a) and (a')
with (c) (following errors against their peak; modal frequencies of the sampled model against the
linearisation). Then:

* the floor of the nonlinear model (``floor.csv``): one Newton residual, its parts, one Jacobian,
  the share of each connector group, Newton iterations per step in the closed loop, and what that
  means for the wall time at one current cycle per step;
* the convergence of the nonlinear closed loop in its mechanics step (``convergence.csv``): 1, 2,
  4, 8 mechanics sub-steps per current cycle against the LTI closed loop, and their Richardson
  extrapolation; this measures (c)'s own discretisation error;
* the levers table (``levers.csv``), with the deviation from (c) and from the converged solution,
  and ``front.png``: CPU time against accuracy for every configuration.

Scaling (skipped with ``--no-scaling``): CSV files and ``scaling.png`` in ``--out``.
"""
from __future__ import annotations

import sys

if "--no-exudyn-fast" not in sys.argv:
    sys.exudynFast = True  # before the first import of exudyn (via feeddrive)
import os  # noqa: E402

# small matrix-vector products: BLAS threads only spin on 2 shared cores (before numpy is imported)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import csv
import dataclasses
import json
import math
import platform
import statistics
import subprocess
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


# ----------------------------------------------------------------------------- helpers ---
def machine_info() -> dict:
    cpu = "?"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import exudyn as exu

    return {"nproc": os.cpu_count(), "cpu": cpu, "python": platform.python_version(), "exudyn": exu.__version__,
            "exudyn_fast": bool(getattr(sys, "exudynFast", False)), "loadavg_start": list(os.getloadavg())}


def scenario_setpoints():
    from feeddrive.control.setpoints import AxisSetpoints

    t = np.array([0.0, 0.02, 0.0205, 0.021, 1e3])
    y = np.array([0.0, 0.0, 5e-6, 10e-6, 10e-6])
    ta = np.array([0.0, 0.05, 0.0505, 0.051, 1e3])
    a = np.array([0.0, 0.0, 1e-5, 2e-5, 2e-5])
    return [AxisSetpoints("Y", position=(t, y)), AxisSetpoints("A", position=(ta, a))]


def overrides(machine, a_kpn: float) -> dict:
    if not a_kpn:
        return {}
    return {n: {"K_pn": float(a_kpn)} for n, d in machine.drives.items() if d.axis == "A"}


def make_bank(machine, model, t_end, a_kpn, axes=("Y", "A")):
    """The machine's bank (all drives), or one for the drives of ``axes`` only (others held)."""
    from feeddrive.control.bank import ControllerBank

    hold = dict(zip(model.drives, model.holding_torques))
    full = ControllerBank.from_machine(machine, scenario_setpoints(), t_end=t_end + 0.01, initial_torque=hold,
                                       drive_overrides=overrides(machine, a_kpn))
    if set(axes) == {"Y", "A"}:
        return full
    keep = [i for i, p in enumerate(full.pars) if p.axis in axes]
    names = [full.drive_names[i] for i in keep]
    gantry = [g for g in full.gantry_pars if g.guide in names and all(s in names for s in g.synchronized)]
    main_sub = [p for p in full.main_sub_pars if p.main in names and p.sub in names]
    return ControllerBank(tuple(full.pars[i] for i in keep), None, gantry, main_sub, t_end=t_end + 0.01,
                          initial_torque={n: hold[n] for n in names})


def fe_agreement(bank, ref_bank) -> dict:
    """Per drive: max |fe - fe_ref| / max |fe_ref| over the reference's rows."""
    out = {}
    n = ref_bank.log.rows
    for name in ref_bank.drive_names:
        fr = ref_bank.log.drive(name).control_deviation[:n]
        fa = bank.log.drive(name).control_deviation[:n]
        out[name] = float(np.max(np.abs(fa - fr)) / max(np.max(np.abs(fr)), 1e-300))
    return out


def sampled_frequencies(sampled, f_min=1.0, count=12) -> np.ndarray:
    lam = np.linalg.eigvals(sampled.Phi)
    s = np.log(lam.astype(complex)) / sampled.step
    f = np.abs(s) / (2 * np.pi)
    f = np.sort(f[(s.imag > 0) & (f > f_min)])
    return f[:count]


CPU = {}  # label -> CPU s (process time) per simulated second, median


def timed(label, fn, repeat=1):
    """Run ``fn`` ``repeat`` times; median wall per simulated second, all of them, the last result.

    Also stores the median process (CPU) time per simulated second in ``CPU[label]``: on shared cores
    the wall time includes waiting for a core, the CPU time does not.
    """
    walls, cpus = [], []
    last = None
    for _ in range(max(int(repeat), 1)):
        c0 = time.process_time()
        last = fn()
        sim = max(last.t[-1] - last.t[0], 1e-300)
        cpus.append((time.process_time() - c0) / sim)
        walls.append(last.wall_time_per_simulated_second)
    CPU[label] = statistics.median(cpus)
    return statistics.median(walls), walls, last


# ---------------------------------------------------------------------------- item 1 ---
def core(args, machine) -> dict:
    from feeddrive.control import bank_kernel
    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.mbs_models.linearize import modal_analysis
    from feeddrive.simulation.lti_engine import sampled_linear_model, simulate_linear
    from feeddrive.pose import Pose
    from feeddrive.simulation.exudyn_engine import simulate

    pose = Pose(y=0.0, a_deg=0.0)
    T, T_exu, T_ref = args.t, args.t_exudyn, args.t_reference
    model = build_machine(machine, pose, model="flexible", backlash=False)
    t0 = time.perf_counter()
    sampled = sampled_linear_model(model)
    t_lin = time.perf_counter() - t0
    out = {"pose": pose.label(), "n_modal_coordinates": model.n_modal_coordinates,
           "n_ode2": int(model.mbs.systemData.ODE2Size()), "n_states_lti": int(sampled.Phi.shape[0]),
           "linearise_and_discretise_s": t_lin, "t_sim": T, "t_exudyn": T_exu, "t_reference": T_ref,
           "a_kpn": args.a_kpn}

    # (a) fast: LTI + bank
    banks = []

    def run_a(compiled):
        b = make_bank(machine, model, T, args.a_kpn)
        banks.append(b)
        return simulate_linear(model, T, controller=b, sampled=sampled, compiled=compiled)
    out["compiled"] = compiled = bank_kernel.available()
    # the compiled loop (numba, compiled or loaded from its cache by a first short run)
    if compiled:
        run_a(True)
        simulate_linear(model, 0.01, torques="holding", sampled=sampled, compiled=True)
    rep_fast = max(args.repeat, 15) if compiled else args.repeat  # a compiled run takes 0.04 s: more repeats
    out["a_wall_per_s"], out["a_walls"], res_a = timed("a", lambda: run_a(compiled), rep_fast)
    bank_a = banks[-1]
    out["a_python_wall_per_s"], _, res_a_py = timed("a_python", lambda: run_a(False), args.repeat)
    out["a_python_vs_compiled_max_dev"] = float(max(np.max(np.abs(res_a_py[k] - res_a[k])) / max(np.ptp(res_a[k]), 1e-300)
                                                    for k in ("scale:Y1", "encoder:left", "motor_speed:A_left_sub")))
    # (b) the LTI with constant holding torques, and with (a)'s torques replayed open loop
    out["b_wall_per_s"], out["b_walls"], _ = timed(
        "b", lambda: simulate_linear(model, T, torques="holding", sampled=sampled, compiled=compiled), rep_fast)
    out["b_python_wall_per_s"], _, _ = timed(
        "b_python", lambda: simulate_linear(model, T, torques="holding", sampled=sampled, compiled=False), args.repeat)
    U, h = res_a.torque, sampled.step
    replay = lambda t: U[min(int(t / h + 1e-6), len(U) - 1)]  # noqa: E731
    out["b_replay_wall_per_s"], _, res_b = timed(
        "b_replay", lambda: simulate_linear(model, T, torques=replay, sampled=sampled), args.repeat)
    out["b_replay_max_dev"] = float(max(np.max(np.abs(res_b[k] - res_a[k])) / max(np.ptp(res_a[k]), 1e-300)
                                        for k in ("scale:Y1", "encoder:left")))
    # (a') nonlinear Exudyn, fast configuration
    bank_e = make_bank(machine, model, T_exu, args.a_kpn)
    out["a_exudyn_wall_per_s"], _, res_e = timed("a_exudyn", lambda: simulate(model, T_exu, controller=bank_e,
                                                                               solver="fast"))
    out["b_exudyn_wall_per_s"], _, _ = timed("b_exudyn", lambda: simulate(model, T_exu, torques="holding",
                                                                           solver="fast"))
    replay_e = lambda t: res_e.torque[min(int(t / h + 1e-6), len(res_e.torque) - 1)]  # noqa: E731
    model.set_motor_torques(model.holding_torques)
    out["b_exudyn_replay_wall_per_s"], _, _ = timed("b_exudyn_replay", lambda: simulate(
        model, T_exu, torques=replay_e, solver="fast"))
    # (c) straightforward
    bank_c = make_bank(machine, model, T_ref, args.a_kpn)
    out["c_wall_per_s"], _, res_c = timed("c", lambda: simulate(model, T_ref, controller=bank_c, solver="reference"))
    out["cpu_per_s"] = dict(CPU)
    out["_ref_bank"] = bank_c
    out["ratio_a_over_b"] = out["a_wall_per_s"] / out["b_wall_per_s"]
    out["ratio_a_over_b_best"] = min(out["a_walls"]) / min(out["b_walls"])  # fastest of the repeats each
    out["ratio_a_over_b_python"] = out["a_python_wall_per_s"] / out["b_python_wall_per_s"]
    out["ratio_a_over_b_replay"] = out["a_wall_per_s"] / out["b_replay_wall_per_s"]
    out["ratio_c_over_a"] = out["c_wall_per_s"] / out["a_wall_per_s"]
    out["ratio_a_exudyn_over_b_exudyn"] = out["a_exudyn_wall_per_s"] / out["b_exudyn_wall_per_s"]
    out["ratio_a_exudyn_over_b_exudyn_replay"] = out["a_exudyn_wall_per_s"] / out["b_exudyn_replay_wall_per_s"]
    out["ratio_c_over_a_exudyn"] = out["c_wall_per_s"] / out["a_exudyn_wall_per_s"]
    # agreement with (c)
    out["fe_dev_a_vs_c"] = fe_agreement(bank_a, bank_c)
    out["fe_dev_a_exudyn_vs_c"] = fe_agreement(bank_e, bank_c)
    out["fe_peak_c"] = {n: float(np.max(np.abs(bank_c.log.drive(n).control_deviation))) for n in bank_c.drive_names}
    ma = modal_analysis(model, sampled.linear_model)
    f_lin = np.array([f for f in ma.frequencies_hz if f > 1.0][:12])
    f_lti = sampled_frequencies(sampled, count=len(f_lin))
    out["modes_hz_linearisation"] = f_lin.tolist()
    out["modes_hz_sampled"] = f_lti.tolist()
    out["modes_max_rel_dev"] = float(np.max(np.abs(f_lti - f_lin) / f_lin))
    return out


def levers(args, machine, ref_bank=None, converged_bank=None) -> list:
    """The Exudyn levers one by one (nonlinear flexible machine with the bank): wall and CPU per simulated
    second and the following-error deviation from (c) (``ref_bank``, same scenario) and from the
    converged solution (``converged_bank``: the LTI run over the same time, see :func:`convergence`)."""
    import feeddrive.mbs_models.solver_settings as sset
    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.pose import Pose
    from feeddrive.simulation.exudyn_engine import simulate

    model = build_machine(machine, Pose(y=0.0, a_deg=0.0), model="flexible", backlash=False)
    Tc = machine.sampling.current_cycle
    T = args.t_exudyn
    keep = sset.deactivate_idle_connectors
    rows = []
    cases = [("default solver, encoders active", dict(solver="default"), False),
             ("default solver, idle encoders off", dict(solver="default"), True),
             ("'fast' solver, idle encoders off", dict(solver="fast"), True),
             ("'fast', step 2 cycles, speed held", dict(solver="fast", step=2 * Tc), True),
             ("'fast', step 2 cycles, inertia predictor", dict(solver="fast", step=2 * Tc, predictor="inertia"), True),
             ("'fast', step 4 cycles, inertia predictor", dict(solver="fast", step=4 * Tc, predictor="inertia"), True),
             ("'fast', step 8 cycles, inertia predictor", dict(solver="fast", step=8 * Tc, predictor="inertia"), True),
             ("'fast', step 16 cycles, inertia predictor", dict(solver="fast", step=16 * Tc, predictor="inertia"), True)]
    for label, kw, idle_off in cases:
        try:
            if not idle_off:
                sset.deactivate_idle_connectors = lambda m: []
            bank = make_bank(machine, model, T, args.a_kpn)
            wall, _, res = timed("lever", lambda: simulate(model, T, controller=bank, **kw))
        finally:
            sset.deactivate_idle_connectors = keep
        row = {"lever": label, "wall_per_s": wall, "cpu_per_s": CPU["lever"]}
        if ref_bank is not None:
            dev = fe_agreement(bank, ref_bank)
            row["fe_dev_y_pct"] = 100 * max(v for n, v in dev.items() if machine.drives[n].axis == "Y")
            row["fe_dev_a_pct"] = 100 * max(v for n, v in dev.items() if machine.drives[n].axis == "A")
        if converged_bank is not None:
            dev = fe_agreement(bank, converged_bank)
            row["conv_dev_y_pct"] = 100 * max(v for n, v in dev.items() if machine.drives[n].axis == "Y")
            row["conv_dev_a_pct"] = 100 * max(v for n, v in dev.items() if machine.drives[n].axis == "A")
        rows.append(row)
        print(f"  lever: {label:44s} wall {wall:7.2f} s/s, CPU {row['cpu_per_s']:7.2f} s/s"
              + (f", fe deviation from (c): Y {row['fe_dev_y_pct']:.2f} %, A {row['fe_dev_a_pct']:.2f} %"
                 if ref_bank is not None else "")
              + (f", from the converged: Y {row['conv_dev_y_pct']:.2f} %, A {row['conv_dev_a_pct']:.2f} %"
                 if converged_bank is not None else ""), flush=True)
    return rows


def _best_us(fn, n: int, repeat: int = 5) -> float:
    """Best of ``repeat`` means over ``n`` calls, microseconds per call."""
    fn()
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return 1e6 * best


CONNECTOR_GROUPS = (("guide shoes (6-D spring-dampers, slide)", ("guide_column_",)),
                    ("ball screws (Cartesian springs, slide)", ("screw_",)),
                    ("motor locks (coordinate springs)", ("lock_",)),
                    ("A bearings (joints slide-bridge)", ("bearing_left", "bearing_right")),
                    ("A bearing friction (torsional, slide-bridge)", ("bearing_friction_",)),
                    ("A rotor bearings (joints, rotor-slide)", ("rotor_bearing_",)),
                    ("A gear meshes (torsional, rotor-bridge)", ("mesh_",)),
                    ("workpiece clamp (joint, bridge)", ("workpiece_clamp",)))


def floor(args, machine) -> dict:
    """Where the time of one nonlinear Exudyn step goes: the cost of one Newton residual (and its
    parts: ODE2 right-hand side, constraint equations, mass matrix), of one Jacobian, and of each
    group of connectors (measured by switching the group off), with the Newton statistics of the
    closed loop; from them the floor of the nonlinear model at a mechanics step of one current cycle.
    """
    import exudyn as exu

    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.pose import Pose
    from feeddrive.simulation.exudyn_engine import dynamic_settings, simulate
    from feeddrive.mbs_models.solver_settings import apply_solver, deactivate_idle_connectors, restore_connectors

    model = build_machine(machine, Pose(y=0.0, a_deg=0.0), model="flexible", backlash=False)
    mbs = model.mbs
    Tc = machine.sampling.current_cycle
    model.set_motor_torques(model.holding_torques)
    idle = deactivate_idle_connectors(model)
    ss = apply_solver(dynamic_settings(0.01, Tc, sparse=True), "fast")
    solver = exu.MainSolverImplicitSecondOrder()
    solver.InitializeSolver(mbs, ss)
    n = 30 if args.quick else 200
    res = lambda: solver.ComputeNewtonResidual(mbs, ss)  # noqa: E731
    out = {"residual_us": _best_us(res, n), "ode2_rhs_us": _best_us(lambda: solver.ComputeODE2RHS(mbs), n),
           "algebraic_equations_us": _best_us(lambda: solver.ComputeAlgebraicEquations(mbs), n),
           "mass_matrix_us": _best_us(lambda: solver.ComputeMassMatrix(mbs), n),
           "jacobian_us": _best_us(lambda: solver.ComputeNewtonJacobian(mbs, ss), 3 if args.quick else 10, 3),
           "groups": []}
    names = {i: mbs.GetObject(i)["name"] for i in range(mbs.systemData.NumberOfObjects())}
    active = [i for i in names if mbs.GetObject(i).get("activeConnector", False)]
    for label, prefixes in CONNECTOR_GROUPS:
        items = [i for i in active if names[i].startswith(prefixes)]
        if not items:
            continue
        for i in items:
            mbs.SetObjectParameter(i, "activeConnector", False)
        solver.InitializeSolver(mbs, ss)
        without = _best_us(res, n)
        for i in items:
            mbs.SetObjectParameter(i, "activeConnector", True)
        out["groups"].append({"group": label, "count": len(items), "residual_share_us": out["residual_us"] - without})
    for i in active:
        mbs.SetObjectParameter(i, "activeConnector", False)
    solver.InitializeSolver(mbs, ss)
    out["bodies_only_residual_us"] = _best_us(res, n)  # the modal and rigid bodies, no connector
    for i in active:
        mbs.SetObjectParameter(i, "activeConnector", True)
    restore_connectors(model, idle)
    # Newton statistics of the closed loop ('fast' settings, the item-1 scenario)
    T = args.t_exudyn
    c0 = time.process_time()
    r = simulate(model, T, controller=make_bank(machine, model, T, args.a_kpn), solver="fast")
    cpu = (time.process_time() - c0) / T
    it = mbs.sys["dynamicSolver"].it
    steps = r.steps
    out.update(steps=steps, newton_iterations_per_step=it.newtonStepsCount / steps,
               jacobians_per_step=it.newtonJacobiCount / steps, closed_loop_cpu_per_s=cpu)
    # one residual per iteration plus the one that starts the step
    per_step = ((1.0 + out["newton_iterations_per_step"]) * out["residual_us"]
                + out["jacobians_per_step"] * out["jacobian_us"])
    out["model_cpu_per_s"] = per_step * 1e-6 / Tc
    # the floor at step = current cycle: one residual to start the step and one to accept it
    out["floor_cpu_per_s_at_current_cycle"] = 2.0 * out["residual_us"] * 1e-6 / Tc
    out["residual_us_budget_for_real_time"] = 0.5 * Tc * 1e6
    print(f"  one residual {out['residual_us']:.0f} us (ODE2 right-hand side {out['ode2_rhs_us']:.0f}, constraints "
          f"{out['algebraic_equations_us']:.0f}, mass matrix {out['mass_matrix_us']:.0f}; bodies alone "
          f"{out['bodies_only_residual_us']:.0f}), one Jacobian {out['jacobian_us']:.0f} us", flush=True)
    for g in out["groups"]:
        print(f"    {g['group']:46s} x{g['count']}: {g['residual_share_us']:6.1f} us of the residual")
    print(f"  closed loop: {out['newton_iterations_per_step']:.2f} Newton iterations and "
          f"{out['jacobians_per_step']:.3f} Jacobians per step -> model {out['model_cpu_per_s']:.1f} CPU s/s, "
          f"measured {cpu:.1f}; floor at one current cycle per step (2 residuals): "
          f"{out['floor_cpu_per_s_at_current_cycle']:.1f} s/s (real time needs <= "
          f"{out['residual_us_budget_for_real_time']:.0f} us per residual)", flush=True)
    return out


def convergence(args, machine) -> dict:
    """The straightforward solution's own time-discretisation error, closed loop.

    The nonlinear Exudyn closed loop (solver "default", the same physics as (c)) with 1, 2, 4 (and
    8) mechanics sub-steps per current cycle (bank once per cycle, torques held over it), against
    the LTI closed loop (exact zero-order hold) over ``args.t_exudyn``; and the Richardson
    extrapolation of the two finest runs (second order: the default ``hold="impulse"``) against the
    LTI. Returns the rows and the LTI
    bank (the converged reference for the levers).
    """
    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.simulation.lti_engine import sampled_linear_model, simulate_linear
    from feeddrive.pose import Pose
    from feeddrive.simulation.exudyn_engine import simulate

    model = build_machine(machine, Pose(y=0.0, a_deg=0.0), model="flexible", backlash=False)
    T, Tc = args.t_exudyn, machine.sampling.current_cycle
    bank_l = make_bank(machine, model, T, args.a_kpn)
    sampled = sampled_linear_model(model)
    c0 = time.process_time()
    simulate_linear(model, T, controller=bank_l, sampled=sampled)
    rows = [{"configuration": "LTI, exact ZOH (a)", "mechanics_step_us": Tc * 1e6,
             "cpu_per_s": (time.process_time() - c0) / T, "dev_y_pct": 0.0, "dev_a_pct": 0.0}]
    banks = {}
    for m in ((1, 2, 4) if args.quick else (1, 2, 4, 8)):
        bank = make_bank(machine, model, T, args.a_kpn)
        c0 = time.process_time()
        simulate(model, T, step=Tc / m, controller=bank, solver="default")
        cpu = (time.process_time() - c0) / T
        banks[m] = bank
        dev = fe_agreement(bank, bank_l)
        rows.append({"configuration": f"Exudyn, {m} mechanics step(s) per current cycle", "mechanics_step_us": Tc / m * 1e6,
                     "cpu_per_s": cpu,
                     "dev_y_pct": 100 * max(v for n, v in dev.items() if machine.drives[n].axis == "Y"),
                     "dev_a_pct": 100 * max(v for n, v in dev.items() if machine.drives[n].axis == "A")})
    m2, m1 = sorted(banks)[-1], sorted(banks)[-2]
    rich = {}
    for n in bank_l.drive_names:
        fl = bank_l.log.drive(n).control_deviation
        k = min(fl.size, banks[m1].log.rows, banks[m2].log.rows)
        ex = (4.0 * banks[m2].log.drive(n).control_deviation[:k] - banks[m1].log.drive(n).control_deviation[:k]) / 3.0
        rich[n] = float(np.max(np.abs(ex - fl[:k])) / max(np.max(np.abs(fl[:k])), 1e-300))
    rows.append({"configuration": f"Richardson from {m1} and {m2} sub-steps", "mechanics_step_us": float("nan"),
                 "cpu_per_s": float("nan"),
                 "dev_y_pct": 100 * max(v for n, v in rich.items() if machine.drives[n].axis == "Y"),
                 "dev_a_pct": 100 * max(v for n, v in rich.items() if machine.drives[n].axis == "A")})
    for r in rows:
        print(f"  {r['configuration']:46s} CPU {r['cpu_per_s']:7.2f} s/s, following-error deviation from the LTI: "
              f"Y {r['dev_y_pct']:.3f} %, A {r['dev_a_pct']:.3f} % of the peak", flush=True)
    return {"rows": rows, "lti_bank": bank_l}


def plot_front(path: Path, conv_rows: list, lever_rows: list, core_c: dict) -> None:
    """Speed against accuracy: CPU per simulated second vs the A following-error deviation from the
    converged solution (the LTI run; the LTI point itself: its deviation from the Richardson
    extrapolation of the sub-stepped Exudyn runs), for the mechanics steps measured."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5.5))
    sub = [r for r in conv_rows if r["configuration"].startswith("Exudyn,")]
    rich = [r for r in conv_rows if r["configuration"].startswith("Richardson")]
    lti = [r for r in conv_rows if r["configuration"].startswith("LTI")]
    if sub:
        ax.loglog([r["cpu_per_s"] for r in sub], [r["dev_a_pct"] for r in sub], "o-",
                  label="Exudyn 'default', step = T_c / m (closed loop at the real rates)")
        for r in sub:
            m = round(1e6 * 62.5e-6 / r["mechanics_step_us"]) if r["mechanics_step_us"] else 1
            ax.annotate("T_c" if m == 1 else f"T_c/{m}", (r["cpu_per_s"], r["dev_a_pct"]), fontsize=7,
                        xytext=(4, 3), textcoords="offset points")
    steps = [r for r in lever_rows if "conv_dev_a_pct" in r and "step" in r["lever"] and "inertia" in r["lever"]]
    one = [r for r in lever_rows if r.get("lever") == "'fast' solver, idle encoders off" and "conv_dev_a_pct" in r]
    front = one + steps
    if front:
        ax.loglog([r["cpu_per_s"] for r in front], [r["conv_dev_a_pct"] for r in front], "s-",
                  label="Exudyn 'fast', step = n T_c, inertia predictor")
        for r in front:
            n = r["lever"].split("step ")[1].split(" ")[0] if "step " in r["lever"] else "1"
            ax.annotate(f"{n} T_c" if n != "1" else "T_c", (r["cpu_per_s"], r["conv_dev_a_pct"]), fontsize=7,
                        xytext=(4, 3), textcoords="offset points")
    if lti and rich:
        ax.loglog([lti[0]["cpu_per_s"]], [max(rich[0]["dev_a_pct"], 1e-4)], "*", ms=14,
                  label="LTI, exact ZOH (a): deviation from the Richardson extrapolation")
    ax.axvline(1.0, color="k", lw=0.8, ls="--")
    ax.axhline(1.0, color="r", lw=0.8, ls="--")
    ax.set_xlabel("CPU s per simulated s (one core)")
    ax.set_ylabel("A following error: max deviation from the converged solution, % of peak")
    ax.set_title("flexible reference machine, six cascades; dashed: real time, 1 %", fontsize=9)
    ax.legend(fontsize=7, loc="center left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def print_core(c: dict) -> None:
    print(f"flexible machine, {c['n_modal_coordinates']} modal coordinates ({c['n_ode2']} ODE2, LTI states "
          f"{c['n_states_lti']}), pose {c['pose']}; linearise + discretise {c['linearise_and_discretise_s']:.2f} s")
    print("wall time per simulated second:")
    how = "compiled loop" if c["compiled"] else "Python loop, numba not installed"
    print(f"  (a)  fast (LTI, exact ZOH, bank; {how}) {c['a_wall_per_s']:8.3f} s   (runs: "
          f"{', '.join(f'{w:.3f}' for w in c['a_walls'])}; {c['t_sim']:g} s simulated)")
    print(f"       the same with the Python bank and loop {c['a_python_wall_per_s']:8.3f} s   (results differ by "
          f"{100 * c['a_python_vs_compiled_max_dev']:.2g} % of the range)")
    print(f"  (b)  LTI, constant holding torques         {c['b_wall_per_s']:8.3f} s   (Python loop "
          f"{c['b_python_wall_per_s']:.3f} s)")
    print(f"       LTI, torques of (a) replayed          {c['b_replay_wall_per_s']:8.3f} s   (deviation "
          f"{100 * c['b_replay_max_dev']:.2g} % of range)")
    print(f"  (a') Exudyn nonlinear, solver 'fast'       {c['a_exudyn_wall_per_s']:8.3f} s   ({c['t_exudyn']:g} s simulated)")
    print(f"       Exudyn, constant holding torques      {c['b_exudyn_wall_per_s']:8.3f} s")
    print(f"       Exudyn, torques of (a') replayed      {c['b_exudyn_replay_wall_per_s']:8.3f} s")
    print(f"  (c)  straightforward (full Newton, num. Jacobians) {c['c_wall_per_s']:8.2f} s   ({c['t_reference']:g} s simulated)")
    print(f"ratios: a/b {c['ratio_a_over_b']:.2f} of the medians, {c['ratio_a_over_b_best']:.2f} of the fastest runs "
          f"(Python loops: {c['ratio_a_over_b_python']:.2f}; against the replay, a Python loop: "
          f"{c['ratio_a_over_b_replay']:.2f}), c/a "
          f"{c['ratio_c_over_a']:.0f}; Exudyn: a'/b' {c['ratio_a_exudyn_over_b_exudyn']:.2f} "
          f"(a'/b'_replay {c['ratio_a_exudyn_over_b_exudyn_replay']:.2f}), c/a' {c['ratio_c_over_a_exudyn']:.1f}")
    print("CPU (process) time per simulated second: " + ", ".join(f"{k} {v:.3g}" for k, v in c["cpu_per_s"].items()))
    cp = c["cpu_per_s"]
    print(f"CPU ratios: a/b {cp['a'] / cp['b']:.2f} (a/b_replay {cp['a'] / cp['b_replay']:.2f}), c/a {cp['c'] / cp['a']:.0f}")
    print("following-error deviation from (c), % of (c)'s peak, per drive:")
    for key, label in (("fe_dev_a_vs_c", "(a) "), ("fe_dev_a_exudyn_vs_c", "(a')")):
        print(f"  {label} " + ", ".join(f"{n} {100 * v:.2f}" for n, v in c[key].items()))
    print(f"modal frequencies of the sampled model vs the linearisation: max deviation "
          f"{100 * c['modes_max_rel_dev']:.2g} % (first: {', '.join(f'{f:.1f}' for f in c['modes_hz_sampled'][:6])} Hz)")


# ---------------------------------------------------------------------------- item 3 ---
def scaling_modal(args, machine, rows_out: list) -> None:
    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.mbs_models.fem_modal import bridge_modal_model, slide_modal_model
    from feeddrive.simulation.lti_engine import sampled_linear_model, simulate_linear
    from feeddrive.pose import Pose
    from feeddrive.simulation.exudyn_engine import simulate

    s = machine.structure
    for n in args.eigenmodes:
        st = dataclasses.replace(s.modal, bridge_eigenmodes=n, slide_eigenmodes=n)
        models = {"slide": slide_modal_model(s.slide, s.material, st), "bridge": bridge_modal_model(s.bridge, s.material, st)}
        model = build_machine(machine, Pose(y=0.0, a_deg=0.0), model="flexible", backlash=False, modal_models=models)
        sampled = sampled_linear_model(model)
        r = simulate_linear(model, args.t_scale, controller=make_bank(machine, model, args.t_scale, args.a_kpn),
                            sampled=sampled)
        re = simulate(model, args.t_scale_exudyn, controller=make_bank(machine, model, args.t_scale_exudyn, args.a_kpn),
                      solver="fast")
        row = {"eigenmodes_per_body": n, "modal_coordinates": model.n_modal_coordinates,
               "lti_states": sampled.Phi.shape[0], "lti_wall_per_s": r.wall_time_per_simulated_second,
               "exudyn_fast_wall_per_s": re.wall_time_per_simulated_second}
        rows_out.append(row)
        print(f"  modal: {row}", flush=True)


def scaling_drives(args, machine, rows_out: list) -> None:
    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.simulation.lti_engine import sampled_linear_model, simulate_linear
    from feeddrive.pose import Pose

    model = build_machine(machine, Pose(y=0.0, a_deg=0.0), model="flexible", backlash=False)
    sampled = sampled_linear_model(model)
    for label, axes in (("none (holding torques)", ()), ("Y (2)", ("Y",)), ("A (4)", ("A",)), ("Y+A (6)", ("Y", "A"))):
        if axes:
            bank = make_bank(machine, model, args.t_scale, args.a_kpn, axes)
            r = simulate_linear(model, args.t_scale, controller=bank, sampled=sampled)
            n = len(bank.drive_names)
        else:
            r = simulate_linear(model, args.t_scale, torques="holding", sampled=sampled)
            n = 0
        row = {"controlled_drives": n, "label": label, "lti_wall_per_s": r.wall_time_per_simulated_second}
        rows_out.append(row)
        print(f"  drives: {row}", flush=True)


def scaling_time(args, machine, rows_out: list) -> None:
    import resource

    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.simulation.lti_engine import sampled_linear_model, simulate_linear
    from feeddrive.pose import Pose

    model = build_machine(machine, Pose(y=0.0, a_deg=0.0), model="flexible", backlash=False)
    sampled = sampled_linear_model(model)
    for T in args.times:
        r = simulate_linear(model, T, controller=make_bank(machine, model, T, args.a_kpn), sampled=sampled)
        row = {"simulated_s": T, "wall_s": r.wall_time, "wall_per_s": r.wall_time_per_simulated_second,
               "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}
        rows_out.append(row)
        print(f"  time: {row}", flush=True)


def _modes_at(a_deg: float) -> list:
    from feeddrive import load_machine, reference_machine_path
    from feeddrive.mbs_models.linearize import modes
    from feeddrive.pose import Pose

    m = load_machine(reference_machine_path())
    r = modes(m, Pose(y=0.0, a_deg=a_deg), "flexible")
    return [float(f) for f in r.frequencies_hz if f > 1.0][:6]


def pose_sweep(args, rows_out: list) -> dict:
    import concurrent.futures as cf
    import multiprocessing as mp

    angles = list(np.linspace(0.0, 360.0, args.poses, endpoint=False))
    t0 = time.perf_counter()
    serial = [_modes_at(a) for a in angles]
    t_serial = time.perf_counter() - t0
    t0 = time.perf_counter()
    with cf.ProcessPoolExecutor(max_workers=args.workers, mp_context=mp.get_context("spawn")) as ex:
        par = list(ex.map(_modes_at, angles))
    t_par = time.perf_counter() - t0
    same = all(np.allclose(a, b, rtol=1e-9) for a, b in zip(serial, par))
    for a, f in zip(angles, serial):
        rows_out.append({"a_deg": a, **{f"f{i + 1}_hz": v for i, v in enumerate(f)}})
    out = {"poses": len(angles), "serial_s": t_serial, "parallel_s": t_par, "workers": args.workers,
           "speedup": t_serial / t_par, "efficiency": t_serial / (args.workers * t_par), "same_results": same}
    print(f"  pose sweep: {out}", flush=True)
    return out


def demo_memory(out_dir: Path) -> dict:
    env = dict(os.environ, MPLBACKEND="Agg")
    t0 = time.perf_counter()
    p = subprocess.Popen([sys.executable, "-m", "feeddrive.studies.cli", "demo", "--out", str(out_dir / "demo")],
                         env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    err = p.stderr.read().decode(errors="replace")[-300:] if p.stderr else ""
    out = {"maxrss_mb": ru.ru_maxrss / 1024.0, "wall_s": wall, "exit_status": os.waitstatus_to_exitcode(status),
           "stderr_tail": err.strip() if status else ""}
    print(f"  demo job: {out}", flush=True)
    return out


def write_csv(path: Path, rows: list) -> None:
    if not rows:
        return
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)


def plot(path: Path, modal, drives, times, sweep_rows, sweep, core_fig) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(11, 8))
    if modal:
        x = [r["modal_coordinates"] for r in modal]
        ax[0, 0].semilogy(x, [r["lti_wall_per_s"] for r in modal], "o-", label="LTI + bank (a)")
        ax[0, 0].semilogy(x, [r["exudyn_fast_wall_per_s"] for r in modal], "s-", label="Exudyn 'fast' + bank (a')")
        ax[0, 0].axhline(1.0, color="k", lw=0.8, ls="--")
        ax[0, 0].set_xlabel("modal coordinates (slide + bridge)")
        ax[0, 0].set_ylabel("wall s per simulated s")
        ax[0, 0].legend()
    if drives:
        ax[0, 1].bar([r["label"] for r in drives], [r["lti_wall_per_s"] for r in drives])
        ax[0, 1].set_ylabel("wall s per simulated s (LTI)")
        ax[0, 1].set_xlabel("drives with controllers")
    if times:
        ax[1, 0].plot([r["simulated_s"] for r in times], [r["wall_s"] for r in times], "o-")
        ax[1, 0].plot([0, max(r["simulated_s"] for r in times)], [0, max(r["simulated_s"] for r in times)], "k--",
                      lw=0.8, label="real time")
        ax[1, 0].set_xlabel("simulated time, s")
        ax[1, 0].set_ylabel("wall time, s (LTI + bank)")
        ax[1, 0].legend()
    if sweep_rows:
        a = [r["a_deg"] for r in sweep_rows]
        for i in range(1, 4):
            ax[1, 1].plot(a, [r.get(f"f{i}_hz", np.nan) for r in sweep_rows], ".-", label=f"mode {i}")
        ax[1, 1].set_xlabel("A, deg")
        ax[1, 1].set_ylabel("frequency, Hz")
        if sweep:
            ax[1, 1].set_title(f"{sweep['poses']} poses: serial {sweep['serial_s']:.0f} s, {sweep['workers']} proc "
                               f"{sweep['parallel_s']:.0f} s (eff. {sweep['efficiency']:.2f})", fontsize=9)
        ax[1, 1].legend(fontsize=8)
    if core_fig:
        fig.suptitle(f"flexible machine + bank: (a) {core_fig['a_wall_per_s']:.2f} s/s, (b) {core_fig['b_wall_per_s']:.2f}, "
                     f"(a') {core_fig['a_exudyn_wall_per_s']:.1f}, (c) {core_fig['c_wall_per_s']:.0f} s/s", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------------------ main ---
def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--t", type=float, default=1.0, help="machine time of (a) and (b), s (default 1)")
    p.add_argument("--t-exudyn", type=float, default=0.1, help="machine time of the nonlinear Exudyn runs (a'), s")
    p.add_argument("--t-reference", type=float, default=0.05, help="machine time of (c), s (it costs ~400 s/s)")
    p.add_argument("--repeat", type=int, default=3, help="repetitions of (a) and (b) (median reported)")
    p.add_argument("--a-kpn", type=float, default=0.0, help="A speed-loop gain K_pn, N m s/rad (0: the machine file's)")
    p.add_argument("--out", default=str(REPO / "results" / "bench"), help="output folder for CSV, PNG, JSON")
    p.add_argument("--quick", action="store_true", help="short machine times and small scaling sets")
    p.add_argument("--no-scaling", action="store_true", help="only item 1")
    p.add_argument("--no-demo", action="store_true", help="skip the demo-job memory measurement")
    p.add_argument("--no-levers", action="store_true", help="skip the table of Exudyn levers")
    p.add_argument("--levers-only", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--eigenmodes", type=int, nargs="*", default=[2, 4, 8, 12], help="eigenmodes per body (scaling)")
    p.add_argument("--times", type=float, nargs="*", default=[0.1, 0.3, 1.0, 3.0], help="simulated times (scaling)")
    p.add_argument("--poses", type=int, default=72, help="A poses of the sweep (0..360 deg)")
    p.add_argument("--workers", type=int, default=2, help="processes of the parallel sweep")
    p.add_argument("--no-exudyn-fast", action="store_true", help="do not set sys.exudynFast")
    args = p.parse_args(argv)
    if args.quick:
        args.t, args.t_exudyn, args.t_reference, args.repeat = min(args.t, 0.2), 0.01, 0.005, 1
        args.eigenmodes, args.times, args.poses = [2, 8], [0.05, 0.2], 8
    args.t_scale, args.t_scale_exudyn = (0.2, 0.005) if args.quick else (0.5, 0.02)
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)

    from feeddrive import load_machine, reference_machine_path

    machine = load_machine(reference_machine_path())
    if args.levers_only:
        rows = levers(args, machine, None)
        from feeddrive.atomicio import json_text
        print(json_text(rows, indent=None))
        return 0
    info = machine_info()
    print(f"machine: {info['nproc']} x {info['cpu']}, Python {info['python']}, exudyn {info['exudyn']} "
          f"(exudynFast={info['exudyn_fast']}), load {', '.join(f'{v:.2f}' for v in info['loadavg_start'])}", flush=True)
    results = {"machine": info, "args": {k: v for k, v in vars(args).items()}}
    results["core"] = c = core(args, machine)
    ref_bank = c.pop("_ref_bank")
    print_core(c)
    print("floor of the nonlinear Exudyn model (flexible machine, 'fast' settings):", flush=True)
    results["floor"] = fl = floor(args, machine)
    write_csv(out_dir / "floor.csv", [{"item": k, "value": v} for k, v in fl.items() if k != "groups"] + fl["groups"])
    print(f"convergence of the nonlinear closed loop in its mechanics step ({args.t_exudyn:g} s):", flush=True)
    conv = convergence(args, machine)
    results["convergence"] = conv["rows"]
    write_csv(out_dir / "convergence.csv", conv["rows"])
    lever_rows = []
    if not args.no_levers:
        print("Exudyn levers (nonlinear flexible machine + bank, "
              f"{args.t_exudyn:g} s; deviation over the {args.t_reference:g} s of (c)):", flush=True)
        results["levers"] = lever_rows = levers(args, machine, ref_bank, conv["lti_bank"])
        if getattr(sys, "exudynFast", False):  # the same levers in regular Exudyn (a child process)
            child = subprocess.run([sys.executable, os.path.abspath(__file__), "--no-exudyn-fast", "--levers-only",
                                    "--t-exudyn", str(args.t_exudyn), "--a-kpn", str(args.a_kpn)],
                                   capture_output=True, text=True)
            if child.returncode == 0:
                rows = json.loads(child.stdout.strip().splitlines()[-1])
                for r in rows:
                    r["lever"] = "no exudynFast, " + r["lever"]
                    print(f"  lever: {r['lever']:44s} wall {r['wall_per_s']:7.2f} s/s, CPU {r['cpu_per_s']:7.2f} s/s")
                lever_rows += rows
            else:
                print("  regular-Exudyn lever run failed:", (child.stderr.strip().splitlines() or ["?"])[-1])
        write_csv(out_dir / "levers.csv", lever_rows)
    plot_front(out_dir / "front.png", conv["rows"], lever_rows, c)
    modal, drives, times, sweep_rows, sweep = [], [], [], [], None
    if not args.no_scaling:
        print("scaling:", flush=True)
        scaling_modal(args, machine, modal)
        scaling_drives(args, machine, drives)
        scaling_time(args, machine, times)
        sweep = pose_sweep(args, sweep_rows)
        results["pose_sweep"] = sweep
        if not args.no_demo:
            results["demo"] = demo_memory(out_dir)
        write_csv(out_dir / "scaling_modal.csv", modal)
        write_csv(out_dir / "scaling_drives.csv", drives)
        write_csv(out_dir / "scaling_time.csv", times)
        write_csv(out_dir / "pose_sweep.csv", sweep_rows)
        results.update(scaling_modal=modal, scaling_drives=drives, scaling_time=times)
        plot(out_dir / "scaling.png", modal, drives, times, sweep_rows, sweep, c)
    results["machine"]["loadavg_end"] = list(os.getloadavg())
    from feeddrive.atomicio import atomic_write_json
    atomic_write_json(out_dir / "bench_performance.json", results, indent=2)
    print(f"load at the end: {', '.join(f'{v:.2f}' for v in results['machine']['loadavg_end'])}; "
          f"results in {out_dir}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
