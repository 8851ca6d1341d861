"""Performance benchmark of the full flexible machine with its controllers, and how the cost grows (issue 6).

    .venv/bin/python bench/bench_performance.py [--t 1.0] [--out results/bench] [--quick] [--repeat 3]

Scenario: the flexible reference machine (8 + 8 eigenmodes, 46 modal coordinates) at Y = 0, A = 0,
six drives with their cascade controllers (current 62.5 us, speed 125 us, position 1 ms, gantry,
main-sub with tension), holding the pose, a 10 um Y setpoint step at 20 ms and a 20 urad A step at
50 ms (through the interpolator). Backlash off (the linearised path needs the meshes in contact;
with the tension the sub meshes would cross the dead band during the ramp). The A speed-loop gain is
set to ``--a-kpn`` (default 0.525 N m s/rad): with the machine file's 2.1 the A speed loops are
unstable on the flexible machine (growing 400 Hz oscillation into the current limit after ~0.1 s,
measured; also with K_pn 1.05), which makes every comparison meaningless. ``--a-kpn 0`` keeps 2.1.

Item 1, in one process and in turn (``sys.exudynFast = True`` unless ``--no-exudyn-fast``):

(a)  fast: the mechanics as the sampled LTI linearisation (:mod:`feeddrive.mbs_models.lti`: exact
     zero-order hold over the current cycle, same M, K, D, modes), one bank call per current cycle;
(a') the nonlinear Exudyn model, solver ``"fast"``, idle encoder connectors off, step = current
     cycle (``--t-exudyn`` of machine time);
(b)  the same mechanics with constant (holding) motor torques; also the torques of (a) replayed
     open loop (same motion, no controller: the mechanics' own cost for that motion);
(c)  straightforward: nonlinear Exudyn, full Newton, numerical Jacobians (forODE2), step = current
     cycle (``--t-reference`` of machine time).

Prints wall time per simulated second, the ratios a/b and c/a, and the agreement of (a) and (a')
with (c) (following errors against their peak; modal frequencies of the sampled model against the
linearisation). Item 3 (skipped with ``--no-scaling``): CSV files and ``scaling.png`` in ``--out``.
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
        fr = ref_bank.log.drive(name).following_error[:n]
        fa = bank.log.drive(name).following_error[:n]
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
    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.mbs_models.linearize import modal_analysis
    from feeddrive.mbs_models.lti import sampled_linear_model, simulate_linear
    from feeddrive.mbs_models.poses import Pose
    from feeddrive.mbs_models.simulate import simulate

    pose = Pose(0.0, 0.0)
    T, T_exu, T_ref = args.t, args.t_exudyn, args.t_reference
    model = build_machine(machine, pose, variant="flexible", backlash=False)
    t0 = time.perf_counter()
    sampled = sampled_linear_model(model)
    t_lin = time.perf_counter() - t0
    out = {"pose": pose.label(), "n_modal_coordinates": model.n_modal_coordinates,
           "n_ode2": int(model.mbs.systemData.ODE2Size()), "n_states_lti": int(sampled.Phi.shape[0]),
           "linearise_and_discretise_s": t_lin, "t_sim": T, "t_exudyn": T_exu, "t_reference": T_ref,
           "a_kpn": args.a_kpn}

    # (a) fast: LTI + bank
    banks = []

    def run_a():
        b = make_bank(machine, model, T, args.a_kpn)
        banks.append(b)
        return simulate_linear(model, T, controller=b, sampled=sampled)
    out["a_wall_per_s"], out["a_walls"], res_a = timed("a", run_a, args.repeat)
    bank_a = banks[-1]
    # (b) the LTI with constant holding torques, and with (a)'s torques replayed open loop
    model.controller = None
    out["b_wall_per_s"], out["b_walls"], _ = timed(
        "b", lambda: simulate_linear(model, T, torques="holding", sampled=sampled), args.repeat)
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
    model.controller = None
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
    out["ratio_a_over_b_replay"] = out["a_wall_per_s"] / out["b_replay_wall_per_s"]
    out["ratio_c_over_a"] = out["c_wall_per_s"] / out["a_wall_per_s"]
    out["ratio_a_exudyn_over_b_exudyn"] = out["a_exudyn_wall_per_s"] / out["b_exudyn_wall_per_s"]
    out["ratio_a_exudyn_over_b_exudyn_replay"] = out["a_exudyn_wall_per_s"] / out["b_exudyn_replay_wall_per_s"]
    out["ratio_c_over_a_exudyn"] = out["c_wall_per_s"] / out["a_exudyn_wall_per_s"]
    # agreement with (c)
    out["fe_dev_a_vs_c"] = fe_agreement(bank_a, bank_c)
    out["fe_dev_a_exudyn_vs_c"] = fe_agreement(bank_e, bank_c)
    out["fe_peak_c"] = {n: float(np.max(np.abs(bank_c.log.drive(n).following_error))) for n in bank_c.drive_names}
    ma = modal_analysis(model, sampled.linear_model)
    f_lin = np.array([f for f in ma.frequencies_hz if f > 1.0][:12])
    f_lti = sampled_frequencies(sampled, count=len(f_lin))
    out["modes_hz_linearisation"] = f_lin.tolist()
    out["modes_hz_sampled"] = f_lti.tolist()
    out["modes_max_rel_dev"] = float(np.max(np.abs(f_lti - f_lin) / f_lin))
    return out


def levers(args, machine, ref_bank=None) -> list:
    """The Exudyn levers one by one (nonlinear flexible machine with the bank): wall and CPU per simulated
    second and the following-error deviation from (c) (``ref_bank``, same scenario)."""
    import feeddrive.mbs_models.solver_settings as sset
    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.mbs_models.poses import Pose
    from feeddrive.mbs_models.simulate import simulate

    model = build_machine(machine, Pose(0.0, 0.0), variant="flexible", backlash=False)
    Tc = machine.sampling.current_cycle
    T = args.t_exudyn
    keep = sset.deactivate_idle_connectors
    rows = []
    cases = [("default solver, encoders active", dict(solver="default"), False),
             ("default solver, idle encoders off", dict(solver="default"), True),
             ("'fast' solver, idle encoders off", dict(solver="fast"), True),
             ("'fast', step 2 cycles, speed held", dict(solver="fast", step=2 * Tc), True),
             ("'fast', step 2 cycles, inertia predictor", dict(solver="fast", step=2 * Tc, predictor="inertia"), True),
             ("'fast', step 4 cycles, inertia predictor", dict(solver="fast", step=4 * Tc, predictor="inertia"), True)]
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
        rows.append(row)
        print(f"  lever: {label:44s} wall {wall:7.2f} s/s, CPU {row['cpu_per_s']:7.2f} s/s"
              + (f", fe deviation from (c): Y {row['fe_dev_y_pct']:.2f} %, A {row['fe_dev_a_pct']:.2f} %"
                 if ref_bank is not None else ""), flush=True)
    return rows


def print_core(c: dict) -> None:
    print(f"flexible machine, {c['n_modal_coordinates']} modal coordinates ({c['n_ode2']} ODE2, LTI states "
          f"{c['n_states_lti']}), pose {c['pose']}; linearise + discretise {c['linearise_and_discretise_s']:.2f} s")
    print("wall time per simulated second:")
    print(f"  (a)  fast (LTI, exact ZOH, bank)           {c['a_wall_per_s']:8.3f} s   (runs: "
          f"{', '.join(f'{w:.3f}' for w in c['a_walls'])}; {c['t_sim']:g} s simulated)")
    print(f"  (b)  LTI, constant holding torques         {c['b_wall_per_s']:8.3f} s")
    print(f"       LTI, torques of (a) replayed          {c['b_replay_wall_per_s']:8.3f} s   (deviation "
          f"{100 * c['b_replay_max_dev']:.2g} % of range)")
    print(f"  (a') Exudyn nonlinear, solver 'fast'       {c['a_exudyn_wall_per_s']:8.3f} s   ({c['t_exudyn']:g} s simulated)")
    print(f"       Exudyn, constant holding torques      {c['b_exudyn_wall_per_s']:8.3f} s")
    print(f"       Exudyn, torques of (a') replayed      {c['b_exudyn_replay_wall_per_s']:8.3f} s")
    print(f"  (c)  straightforward (full Newton, num. Jacobians) {c['c_wall_per_s']:8.2f} s   ({c['t_reference']:g} s simulated)")
    print(f"ratios: a/b {c['ratio_a_over_b']:.2f} (a/b_replay {c['ratio_a_over_b_replay']:.2f}), c/a "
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
    from feeddrive.mbs_models.lti import sampled_linear_model, simulate_linear
    from feeddrive.mbs_models.poses import Pose
    from feeddrive.mbs_models.simulate import simulate

    s = machine.structure
    for n in args.eigenmodes:
        st = dataclasses.replace(s.modal, bridge_eigenmodes=n, slide_eigenmodes=n)
        models = {"slide": slide_modal_model(s.slide, s.material, st), "bridge": bridge_modal_model(s.bridge, s.material, st)}
        model = build_machine(machine, Pose(0.0, 0.0), variant="flexible", backlash=False, modal_models=models)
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
    from feeddrive.mbs_models.lti import sampled_linear_model, simulate_linear
    from feeddrive.mbs_models.poses import Pose

    model = build_machine(machine, Pose(0.0, 0.0), variant="flexible", backlash=False)
    sampled = sampled_linear_model(model)
    for label, axes in (("none (holding torques)", ()), ("Y (2)", ("Y",)), ("A (4)", ("A",)), ("Y+A (6)", ("Y", "A"))):
        model.controller = None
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
    from feeddrive.mbs_models.lti import sampled_linear_model, simulate_linear
    from feeddrive.mbs_models.poses import Pose

    model = build_machine(machine, Pose(0.0, 0.0), variant="flexible", backlash=False)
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
    from feeddrive.mbs_models.poses import Pose

    m = load_machine(reference_machine_path())
    r = modes(m, Pose(0.0, math.radians(a_deg)), "flexible")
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
        print(json.dumps(rows, default=float))
        return 0
    info = machine_info()
    print(f"machine: {info['nproc']} x {info['cpu']}, Python {info['python']}, exudyn {info['exudyn']} "
          f"(exudynFast={info['exudyn_fast']}), load {', '.join(f'{v:.2f}' for v in info['loadavg_start'])}", flush=True)
    results = {"machine": info, "args": {k: v for k, v in vars(args).items()}}
    results["core"] = c = core(args, machine)
    ref_bank = c.pop("_ref_bank")
    print_core(c)
    if not args.no_levers:
        print("Exudyn levers (nonlinear flexible machine + bank, "
              f"{args.t_exudyn:g} s; deviation over the {args.t_reference:g} s of (c)):", flush=True)
        results["levers"] = lever_rows = levers(args, machine, ref_bank)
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
    with open(out_dir / "bench_performance.json", "w") as fh:
        json.dump(results, fh, indent=2, default=float)
    print(f"load at the end: {', '.join(f'{v:.2f}' for v in results['machine']['loadavg_end'])}; "
          f"results in {out_dir}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
