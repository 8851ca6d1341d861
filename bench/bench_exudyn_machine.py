"""The nonlinear flexible machine in Exudyn: the interface bodies and the compiled bank against a
marker per element and the Python bank, and the time discretisation, one table.

    .venv/bin/python bench/bench_exudyn_machine.py [--t 0.3] [--out results/bench] [--quick] [--no-coulomb]

Scenario: the flexible reference machine (8 + 8 eigenmodes), six drives with their cascade
controllers, the default positioning moves of :mod:`feeddrive.studies.positioning` (Y 0 -> 0.1 m
and A 0 -> 30 deg together, s-curve + standard feedforward) from the static equilibrium at
Y = 0, A = 0, backlash off, the first ``--t`` seconds (``t_pre`` rest, then the move).
``sys.exudynFast = True``, numba installed.

Configurations (the same physics: see ``tests/test_mbs_interface_bodies.py``):

* **markers** -- every connector, joint, load and sensor on its own modal-body marker
  (``build_machine(..., interface_bodies=False)``), the Python bank in the pre-step, every
  measurement read every cycle, held torques written as they are (``hold="step"``); solver
  ``"default"`` and ``"fast"``;
* **interface bodies** -- one massless rigid interface body per interface (its modal marker on two centred
  node pairs), the compiled bank in the pre-step, measurements read where the bank reads them, the
  impulse-exact hold (``hold="impulse"``), solver ``"lean"`` (relative Newton tolerance 1e-5,
  Jacobian renewed every 2 ms); the defaults of :func:`feeddrive.simulation.exudyn_engine.simulate`,
  at 1, 2, 4 and 8 mechanics sub-steps per current cycle.

Columns: CPU s per simulated s (``time.process_time``), one Newton residual and one Jacobian of the
model (CPU time, best of repeats, microseconds / milliseconds), Newton iterations per step, deviation of the
axis following errors (Y: mean of the linear scales, A: mean of the rotary encoders; reference
minus actual, sampled every 0.25 ms) from the converged solution, in % of the peak following
error. Converged solution: Richardson extrapolation (second order) of the interface bodies at 4
and 8 sub-steps, ``(4 e_8 - e_4) / 3``; its own uncertainty is shown as the difference to the
extrapolation from 2 and 4 sub-steps. The load of the machine (``os.getloadavg``) is printed at
the start and the end: CPU times on a shared machine are comparable within one run only.
"""
from __future__ import annotations

import sys

sys.exudynFast = True  # before the first import of exudyn (via feeddrive)
import os  # noqa: E402

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def _best_us(fn, n: int, repeat: int = 5) -> float:
    """Best of ``repeat`` means over ``n`` calls, CPU microseconds per call."""
    fn()
    best = math.inf
    for _ in range(repeat):
        t0 = time.process_time()
        for _ in range(n):
            fn()
        best = min(best, (time.process_time() - t0) / n)
    return 1e6 * best


def model_costs(model, step: float, quick: bool) -> dict:
    """One Newton residual (us) and one Jacobian (ms) of ``model`` at its initial state."""
    import exudyn as exu

    from feeddrive.mbs_models.solver_settings import apply_solver, deactivate_idle_connectors, restore_connectors
    from feeddrive.simulation.exudyn_engine import dynamic_settings

    model.set_motor_torques(model.holding_torques)
    idle = deactivate_idle_connectors(model)
    try:
        ss = apply_solver(dynamic_settings(0.01, step, sparse=True), "fast")
        solver = exu.MainSolverImplicitSecondOrder()
        solver.InitializeSolver(model.mbs, ss)
        res = _best_us(lambda: solver.ComputeNewtonResidual(model.mbs, ss), 30 if quick else 200)
        jac = _best_us(lambda: solver.ComputeNewtonJacobian(model.mbs, ss), 3 if quick else 10, 3) * 1e-3
        solver.FinalizeSolver(model.mbs, ss)
    finally:
        restore_connectors(model, idle)
    return {"residual_us": res, "jacobian_ms": jac}


def run_move(machine, model, plan, t_end: float, **simulation) -> dict:
    """The joint default move on ``model`` for ``t_end`` s: following errors, CPU, Newton statistics."""
    from feeddrive.studies.positioning import FEEDFORWARD_VARIANTS, simulate_move

    c0 = time.process_time()
    run = simulate_move(machine, model, plan, "joint", FEEDFORWARD_VARIANTS["scurve_standard"],
                        t_settle=t_end - plan.t_E, simulation=simulation)
    cpu = time.process_time() - c0
    it = model.mbs.sys["dynamicSolver"].it
    steps = int(round(t_end / (machine.sampling.current_cycle / simulation.get("substeps", 1))))
    return {"cpu_per_s": cpu / t_end, "newton_per_step": it.newtonStepsCount / steps,
            "e": {ax: np.asarray(run.error(ax), float) for ax in ("Y", "A")}, "t": run.t}


def deviation(e: dict, ref: dict) -> dict:
    """Per axis: max |e - e_ref| / max |e_ref|, %."""
    return {ax: 100.0 * float(np.max(np.abs(e[ax] - ref[ax])) / np.max(np.abs(ref[ax]))) for ax in ref}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--t", type=float, default=0.3, help="simulated time, s (rest t_pre, then the move)")
    ap.add_argument("--t-pre", type=float, default=0.02, help="rest before the move, s")
    ap.add_argument("--out", type=Path, default=REPO / "results" / "bench")
    ap.add_argument("--quick", action="store_true", help="fewer repeats of the residual / Jacobian timings")
    ap.add_argument("--no-coulomb", action="store_true",
                    help="the reference machine without its Coulomb friction (Machine.without_coulomb_friction)")
    args = ap.parse_args(argv)

    from feeddrive import load_machine, reference_machine_path
    from feeddrive.control import bank_kernel
    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.config.pose import Pose
    from feeddrive.studies.positioning import plan_moves

    if not bank_kernel.available():
        print("numba is not installed: the compiled bank cannot run", file=sys.stderr)
        return 1
    load0 = os.getloadavg()
    machine = load_machine(reference_machine_path())
    if args.no_coulomb:
        machine = machine.without_coulomb_friction()
    Tc = machine.sampling.current_cycle
    plan = plan_moves(machine, (0.0, 0.1), (0.0, math.radians(30.0)), t_pre=args.t_pre)
    T = args.t
    print(f"flexible reference machine, 8 + 8 eigenmodes, joint move Y 0 -> 0.1 m, A 0 -> 30 deg "
          f"(t_T = {plan.t_T:.3f} s), first {T:g} s, backlash off; load {load0}", flush=True)
    markers = build_machine(machine, Pose(y=0.0, a_deg=0.0), model="flexible", backlash=False, interface_bodies=False)
    bodies = build_machine(machine, Pose(y=0.0, a_deg=0.0), model="flexible", backlash=False)
    costs = {"markers": model_costs(markers, Tc, args.quick), "interface bodies": model_costs(bodies, Tc, args.quick)}
    # a short run first: loads the compiled kernels (numba cache) outside the timings
    run_move(machine, bodies, plan, 0.01)
    markers_kw = {"hold": "step", "compiled": False}
    rows = []
    runs = {}
    for label, model, kw, key in (
            ("markers, solver default", markers, {**markers_kw, "solver": "default"}, "markers_default"),
            ("markers, solver fast", markers, {**markers_kw, "solver": "fast"}, "markers_fast"),
            ("interface bodies (defaults), 1 step per cycle", bodies, {}, 1),
            ("interface bodies, 2 sub-steps", bodies, {"substeps": 2}, 2),
            ("interface bodies, 4 sub-steps", bodies, {"substeps": 4}, 4),
            ("interface bodies, 8 sub-steps", bodies, {"substeps": 8}, 8)):
        r = run_move(machine, model, plan, T, **kw)
        runs[key] = r
        rows.append({"configuration": label, "model": "markers" if model is markers else "interface bodies", **r})
        print(f"  {label:44s} {r['cpu_per_s']:7.2f} CPU s/s, {r['newton_per_step']:.2f} Newton it./step", flush=True)
    e = {m: runs[m]["e"] for m in (1, 2, 4, 8)}
    ref = {ax: (4.0 * e[8][ax] - e[4][ax]) / 3.0 for ax in ("Y", "A")}
    ref_24 = {ax: (4.0 * e[4][ax] - e[2][ax]) / 3.0 for ax in ("Y", "A")}
    uncertainty = deviation(ref_24, ref)
    load1 = os.getloadavg()
    print(f"\nload (1, 5, 15 min) at start {tuple(round(v, 2) for v in load0)}, at end "
          f"{tuple(round(v, 2) for v in load1)}; peak following error Y {np.max(np.abs(ref['Y'])) * 1e6:.2f} um, "
          f"A {np.max(np.abs(ref['A'])) * 1e6:.2f} urad")
    head = (f"| {'configuration':44s} | CPU s/s | residual us | Jacobian ms | Newton it./step | dev Y % | dev A % |")
    print(head)
    print("|" + "|".join("-" * (len(c)) for c in head.split("|")[1:-1]) + "|")
    out_rows = []
    for row in rows:
        d = deviation(row["e"], ref)
        c = costs[row["model"]]
        out_rows.append({"configuration": row["configuration"], "cpu_per_s": row["cpu_per_s"],
                         "residual_us": c["residual_us"], "jacobian_ms": c["jacobian_ms"],
                         "newton_per_step": row["newton_per_step"], "dev_y_pct": d["Y"], "dev_a_pct": d["A"]})
        print(f"| {row['configuration']:44s} | {row['cpu_per_s']:7.2f} | {c['residual_us']:11.0f} | "
              f"{c['jacobian_ms']:11.2f} | {row['newton_per_step']:15.2f} | {d['Y']:7.3f} | {d['A']:7.3f} |")
    print(f"| {'converged: Richardson (4 e_8 - e_4)/3':44s} |         |             |             |"
          f"                 | {uncertainty['Y']:7.3f} | {uncertainty['A']:7.3f} |  (vs the one from 2 and 4)")
    d = {m: deviation(e[m], ref) for m in (1, 2, 4)}
    order = {ax: (d[1][ax] / d[2][ax], d[2][ax] / d[4][ax]) for ax in ("Y", "A")}
    speedup = {k: runs[k]["cpu_per_s"] / runs[1]["cpu_per_s"] for k in ("markers_default", "markers_fast")}
    print(f"\ninterface bodies at one current cycle per step: {speedup['markers_fast']:.2f}x cheaper than markers "
          f"with solver fast, {speedup['markers_default']:.2f}x than with solver default; deviation ratios per "
          f"halving of the step "
          f"(1->2, 2->4 sub-steps): Y {order['Y'][0]:.2f}, {order['Y'][1]:.2f}; A {order['A'][0]:.2f}, "
          f"{order['A'][1]:.2f}")
    args.out.mkdir(parents=True, exist_ok=True)
    from feeddrive._util.atomicio import atomic_write_json

    atomic_write_json(args.out / "exudyn_machine.json",
                      {"rows": out_rows, "load_start": load0, "load_end": load1, "t": T, "t_pre": args.t_pre,
                       "speedup": speedup, "order": order, "reference_uncertainty_pct": uncertainty})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
