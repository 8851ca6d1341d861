"""Measurements of ``bench_performance.py``: the scenario, the timed runs of the flexible machine with
its controllers, the floor and convergence of the nonlinear model, the Exudyn levers and the
scaling; every function returns its figures (no printing, no files: :mod:`perf_report` prints and
writes them, :mod:`perf_plot` draws them).

Wall times are measured with ``time.perf_counter``, CPU times with ``time.process_time``.
"""
from __future__ import annotations

import dataclasses
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from feeddrive._util.undefined import Undefined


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


def timed(label, fn, repeat=1, cpu=None):
    """Run ``fn`` ``repeat`` times; median wall per simulated second, all of them, the last result.

    Also stores the median process (CPU) time per simulated second in ``cpu[label]`` (a dict of the
    caller's, label -> CPU s per simulated s): on shared cores the wall time includes waiting for a
    core, the CPU time does not.
    """
    walls, cpus = [], []
    last = None
    for _ in range(max(int(repeat), 1)):
        c0 = time.process_time()
        last = fn()
        sim = max(last.t[-1] - last.t[0], 1e-300)
        cpus.append((time.process_time() - c0) / sim)
        walls.append(last.wall_time_per_simulated_second)
    if cpu is not None:
        cpu[label] = statistics.median(cpus)
    return statistics.median(walls), walls, last


# ---------------------------------- the main comparison: LTI, Exudyn, straightforward ---
def core(args, machine) -> dict:
    from feeddrive.control import bank_kernel
    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.mbs_models.linearize import modal_analysis
    from feeddrive.simulation.lti_engine import sampled_linear_model, simulate_linear
    from feeddrive.config.pose import Pose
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
    cpu = {}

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
    out["a_wall_per_s"], out["a_walls"], res_a = timed("a", lambda: run_a(compiled), rep_fast, cpu)
    bank_a = banks[-1]
    out["a_python_wall_per_s"], _, res_a_py = timed("a_python", lambda: run_a(False), args.repeat, cpu)
    out["a_python_vs_compiled_max_dev"] = float(max(np.max(np.abs(res_a_py[k] - res_a[k])) / max(np.ptp(res_a[k]), 1e-300)
                                                    for k in ("scale:Y1", "encoder:left", "motor_speed:A_left_sub")))
    # (b) the LTI with constant holding torques, and with (a)'s torques replayed open loop
    out["b_wall_per_s"], out["b_walls"], _ = timed(
        "b", lambda: simulate_linear(model, T, torques="holding", sampled=sampled, compiled=compiled), rep_fast, cpu)
    out["b_python_wall_per_s"], _, _ = timed(
        "b_python", lambda: simulate_linear(model, T, torques="holding", sampled=sampled, compiled=False), args.repeat, cpu)
    U, h = res_a.torque, sampled.step
    replay = lambda t: U[min(int(t / h + 1e-6), len(U) - 1)]  # noqa: E731
    out["b_replay_wall_per_s"], _, res_b = timed(
        "b_replay", lambda: simulate_linear(model, T, torques=replay, sampled=sampled), args.repeat, cpu)
    out["b_replay_max_dev"] = float(max(np.max(np.abs(res_b[k] - res_a[k])) / max(np.ptp(res_a[k]), 1e-300)
                                        for k in ("scale:Y1", "encoder:left")))
    # (a') nonlinear Exudyn, fast configuration
    bank_e = make_bank(machine, model, T_exu, args.a_kpn)
    out["a_exudyn_wall_per_s"], _, res_e = timed("a_exudyn", lambda: simulate(model, T_exu, controller=bank_e,
                                                                               solver="fast"), 1, cpu)
    out["b_exudyn_wall_per_s"], _, _ = timed("b_exudyn", lambda: simulate(model, T_exu, torques="holding",
                                                                           solver="fast"), 1, cpu)
    replay_e = lambda t: res_e.torque[min(int(t / h + 1e-6), len(res_e.torque) - 1)]  # noqa: E731
    model.set_motor_torques(model.holding_torques)
    out["b_exudyn_replay_wall_per_s"], _, _ = timed("b_exudyn_replay", lambda: simulate(
        model, T_exu, torques=replay_e, solver="fast"), 1, cpu)
    # (c) straightforward
    bank_c = make_bank(machine, model, T_ref, args.a_kpn)
    out["c_wall_per_s"], _, res_c = timed("c", lambda: simulate(model, T_ref, controller=bank_c, solver="reference"), 1, cpu)
    out["cpu_per_s"] = dict(cpu)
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


def levers(args, machine, ref_bank=None, converged_bank=None, on_row=None) -> list:
    """The Exudyn levers one by one (nonlinear flexible machine with the bank): wall and CPU per simulated
    second and the following-error deviation from (c) (``ref_bank``, same scenario) and from the
    converged solution (``converged_bank``: the LTI run over the same time, see :func:`convergence`).
    ``on_row(row)`` is called with each row as soon as it is measured."""
    import feeddrive.mbs_models.solver_settings as sset
    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.config.pose import Pose
    from feeddrive.simulation.exudyn_engine import simulate

    model = build_machine(machine, Pose(y=0.0, a_deg=0.0), model="flexible", backlash=False)
    Tc = machine.sampling.current_cycle
    T = args.t_exudyn
    keep = sset.deactivate_idle_connectors
    rows = []
    cpu = {}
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
            wall, _, res = timed("lever", lambda: simulate(model, T, controller=bank, **kw), 1, cpu)
        finally:
            sset.deactivate_idle_connectors = keep
        row = {"lever": label, "wall_per_s": wall, "cpu_per_s": cpu["lever"]}
        if ref_bank is not None:
            dev = fe_agreement(bank, ref_bank)
            row["fe_dev_y_pct"] = 100 * max(v for n, v in dev.items() if machine.drives[n].axis == "Y")
            row["fe_dev_a_pct"] = 100 * max(v for n, v in dev.items() if machine.drives[n].axis == "A")
        if converged_bank is not None:
            dev = fe_agreement(bank, converged_bank)
            row["conv_dev_y_pct"] = 100 * max(v for n, v in dev.items() if machine.drives[n].axis == "Y")
            row["conv_dev_a_pct"] = 100 * max(v for n, v in dev.items() if machine.drives[n].axis == "A")
        rows.append(row)
        if on_row is not None:
            on_row(row)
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
    from feeddrive.config.pose import Pose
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
    from feeddrive.config.pose import Pose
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
    not_run = Undefined("extrapolated from two runs, not run itself")
    rows.append({"configuration": f"Richardson from {m1} and {m2} sub-steps", "mechanics_step_us": not_run,
                 "cpu_per_s": not_run,
                 "dev_y_pct": 100 * max(v for n, v in rich.items() if machine.drives[n].axis == "Y"),
                 "dev_a_pct": 100 * max(v for n, v in rich.items() if machine.drives[n].axis == "A")})
    return {"rows": rows, "lti_bank": bank_l}


# ------------------------------------------- scaling: modal coordinates, drives, time ---
def scaling_modal(args, machine, rows_out: list, on_row=None) -> None:
    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.mbs_models.fem_modal import bridge_modal_model, slide_modal_model
    from feeddrive.simulation.lti_engine import sampled_linear_model, simulate_linear
    from feeddrive.config.pose import Pose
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
        if on_row is not None:
            on_row(row)


def scaling_drives(args, machine, rows_out: list, on_row=None) -> None:
    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.simulation.lti_engine import sampled_linear_model, simulate_linear
    from feeddrive.config.pose import Pose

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
        if on_row is not None:
            on_row(row)


def scaling_time(args, machine, rows_out: list, on_row=None) -> None:
    import resource

    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.simulation.lti_engine import sampled_linear_model, simulate_linear
    from feeddrive.config.pose import Pose

    model = build_machine(machine, Pose(y=0.0, a_deg=0.0), model="flexible", backlash=False)
    sampled = sampled_linear_model(model)
    for T in args.times:
        r = simulate_linear(model, T, controller=make_bank(machine, model, T, args.a_kpn), sampled=sampled)
        row = {"simulated_s": T, "wall_s": r.wall_time, "wall_per_s": r.wall_time_per_simulated_second,
               "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}
        rows_out.append(row)
        if on_row is not None:
            on_row(row)


def _modes_at(a_deg: float) -> list:
    from feeddrive import load_machine, reference_machine_path
    from feeddrive.mbs_models.linearize import modes
    from feeddrive.config.pose import Pose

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
    return out


def demo_memory(out_dir: Path) -> dict:
    env = dict(os.environ, MPLBACKEND="Agg")
    t0 = time.perf_counter()
    p = subprocess.Popen([sys.executable, "-m", "feeddrive.cli.main", "demo", "--out", str(out_dir / "demo")],
                         env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    err = p.stderr.read().decode(errors="replace")[-300:] if p.stderr else ""
    out = {"maxrss_mb": ru.ru_maxrss / 1024.0, "wall_s": wall, "exit_status": os.waitstatus_to_exitcode(status),
           "stderr_tail": err.strip() if status else ""}
    return out