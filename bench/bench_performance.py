"""Performance benchmark of the full flexible machine with its controllers, and how the cost grows.

    .venv/bin/python bench/bench_performance.py [--t 1.0] [--out results/bench] [--quick] [--repeat 3]

Scenario: the flexible reference machine (8 + 8 eigenmodes, 46 modal coordinates) without its
Coulomb friction (``Machine.without_coulomb_friction``: the linearised paths have none) at Y = 0, A = 0,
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
import json
import subprocess
from pathlib import Path

# the measuring, the plots and the report (files written) are modules of this folder
from perf_measure import (convergence, core, demo_memory, floor, levers, machine_info, pose_sweep,  # noqa: E402
                          scaling_drives, scaling_modal, scaling_time)
from perf_plot import plot, plot_front  # noqa: E402
from perf_report import (print_convergence, print_core, print_floor, print_lever, print_row, write_csv,  # noqa: E402
                         write_results)

REPO = Path(__file__).resolve().parents[1]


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
    p.add_argument("--no-scaling", action="store_true", help="skip the scaling runs (modal coordinates, drives, "
                   "simulated time, pose sweep)")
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

    # the reference machine without its Coulomb friction: the LTI paths have none, and every
    # accuracy column compares a nonlinear run with them or with each other on the same physics
    machine = load_machine(reference_machine_path()).without_coulomb_friction()
    if args.levers_only:
        rows = levers(args, machine, None, on_row=print_lever)
        from feeddrive._util.atomicio import json_text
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
    print_floor(fl)
    write_csv(out_dir / "floor.csv", [{"item": k, "value": v} for k, v in fl.items() if k != "groups"] + fl["groups"])
    print(f"convergence of the nonlinear closed loop in its mechanics step ({args.t_exudyn:g} s):", flush=True)
    conv = convergence(args, machine)
    print_convergence(conv["rows"])
    results["convergence"] = conv["rows"]
    write_csv(out_dir / "convergence.csv", conv["rows"])
    lever_rows = []
    if not args.no_levers:
        print("Exudyn levers (nonlinear flexible machine + bank, "
              f"{args.t_exudyn:g} s; deviation over the {args.t_reference:g} s of (c)):", flush=True)
        results["levers"] = lever_rows = levers(args, machine, ref_bank, conv["lti_bank"], on_row=print_lever)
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
        scaling_modal(args, machine, modal, on_row=lambda r: print_row("modal", r))
        scaling_drives(args, machine, drives, on_row=lambda r: print_row("drives", r))
        scaling_time(args, machine, times, on_row=lambda r: print_row("time", r))
        sweep = pose_sweep(args, sweep_rows)
        print_row("pose sweep", sweep)
        results["pose_sweep"] = sweep
        if not args.no_demo:
            results["demo"] = demo_memory(out_dir)
            print_row("demo job", results["demo"])
        write_csv(out_dir / "scaling_modal.csv", modal)
        write_csv(out_dir / "scaling_drives.csv", drives)
        write_csv(out_dir / "scaling_time.csv", times)
        write_csv(out_dir / "pose_sweep.csv", sweep_rows)
        results.update(scaling_modal=modal, scaling_drives=drives, scaling_time=times)
        plot(out_dir / "scaling.png", modal, drives, times, sweep_rows, sweep, c)
    results["machine"]["loadavg_end"] = list(os.getloadavg())
    write_results(out_dir / "bench_performance.json", results)
    print(f"load at the end: {', '.join(f'{v:.2f}' for v in results['machine']['loadavg_end'])}; "
          f"results in {out_dir}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
