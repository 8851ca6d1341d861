"""A study whose cost should be its simulations: start poses of the default joint move on the
flexible machine through the fast engine, ``feeddrive study`` with the ``positioning`` study
function, with and without the per-worker reuse of what does not change between cases.

Plain script, prints figures (nothing asserts on time):

    python bench/bench_study_setup.py [--ys 0,0.2,0.4,0.6] [--a-step 20] [--workers 2] [--only reuse|noreuse]

The study: Y starts ``--ys`` (m) x A starts 0, ``--a-step``, ... < 360 deg (default 4 x 18 = 72
poses), from each the default joint move (Y + 0.1 m, A + 30 deg), the three default feedforward
variants (``scurve_standard``, ``poly_exact``, ``poly_structural``), flexible model, engine
``fast``, ``--workers`` worker processes, no case cache. Before the timed runs one case runs once
(serially, untimed) so that the model caches (modal models, the fast engine's identification and
tables, the lumped derivation, numba's compiled kernels) are warm on disk, as the target assumes.

Then, in one run of this script, the study twice through the command line (a fresh process each):
with ``FEEDDRIVE_REUSE=0`` (every case builds the identified machine, its tables and the
derivations again from the disk caches) and with reuse (the default). Per run: wall time, the CPU
time of the command and its workers (``resource.getrusage(RUSAGE_CHILDREN)``), and the split of
the cases' CPU time (set-up / simulation / metrics) for the first case of each worker and the
later ones, read from the study's ``summary.json``; the load average before and after; the
ratios of the two runs. The metrics of the two runs are compared (they must be equal: reuse
changes the time, not the result).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _study_file(folder: Path, ys, a_step: float) -> Path:
    a_starts = [a_step * i for i in range(int(math.ceil(360.0 / a_step - 1e-9)))]
    lines = ['study = "positioning"', 'machine = "reference"', f'name = "{len(ys) * len(a_starts)} start poses"',
             "[settings]", 'model = "flexible"', 'engine = "fast"', "[grid]",
             '"settings.y_move" = [' + ", ".join(f"[{y!r}, {y + 0.1!r}]" for y in ys) + "]",
             '"settings.a_move_deg" = [' + ", ".join(f"[{a!r}, {a + 30.0!r}]" for a in a_starts) + "]"]
    path = folder / "poses.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _warm(ys) -> float:
    """One case in this process (untimed for the study): the on-disk model caches filled."""
    import feeddrive as fd
    from feeddrive.studies.positioning import positioning_case

    c0 = time.process_time()
    positioning_case(fd.load_machine("reference"), {"model": "flexible", "engine": "fast",
                                                    "y_move": (ys[0], ys[0] + 0.1), "a_move_deg": (0.0, 30.0)})
    return time.process_time() - c0


def _run(study: Path, out: Path, workers: int, reuse: bool) -> dict:
    env = dict(os.environ, FEEDDRIVE_REUSE="1" if reuse else "0", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1",
               MPLBACKEND="Agg")
    cmd = [sys.executable, "-m", "feeddrive.cli", "study", str(study), "--workers", str(workers), "--no-cache",
           "--no-progress", "--no-figures", "--out", str(out)]
    load0 = os.getloadavg()[0]
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    w0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - w0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"feeddrive study failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    summary = json.loads((out / "summary.json").read_text())
    return {"wall": wall, "cpu": (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime),
            "load": (load0, os.getloadavg()[0]), "summary": summary}


def _split_rows(name: str, run: dict) -> list[str]:
    split = run["summary"]["timing"]
    rows = []
    for key, label in (("first_of_worker", "first of a worker"), ("later", "later cases")):
        g = split[key]
        if g["cases"]:
            rows.append(f"| {name} | {label} | {g['cases']} | {g['setup']['mean']:.3f} | {g['simulation']['mean']:.3f} "
                        f"| {g['metrics']['mean']:.3f} | {g['total']['mean']:.3f} | {g['setup']['max']:.3f} |")
    return rows


def _metrics_equal(a: dict, b: dict) -> tuple[bool, float]:
    worst = 0.0
    for ca, cb in zip(a["summary"]["cases"], b["summary"]["cases"]):
        for k, va in ca["metrics"].items():
            vb = cb["metrics"].get(k)
            if (va is None) != (vb is None):
                return False, math.inf
            if va is not None:
                worst = max(worst, abs(va - vb) / max(abs(va), abs(vb), 1e-300))
    return worst == 0.0, worst


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ys", default="0,0.2,0.4,0.6", help="Y starts, m (comma-separated)")
    p.add_argument("--a-step", type=float, default=20.0, help="step of the A starts, deg (0 .. < 360)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--only", choices=("reuse", "noreuse"), default=None, help="run one of the two only")
    args = p.parse_args(argv)
    ys = [float(v) for v in args.ys.split(",")]
    print(f"warm-up case (untimed for the study): {_warm(ys):.2f} CPU s; load {os.getloadavg()[0]:.2f}", flush=True)
    runs = {}
    with tempfile.TemporaryDirectory(prefix="bench_study_setup_") as tmp:
        tmp = Path(tmp)
        study = _study_file(tmp, ys, args.a_step)
        for name, reuse in (("no reuse", False), ("reuse", True)):
            if args.only and args.only != name.replace(" ", ""):
                continue
            runs[name] = _run(study, tmp / name.replace(" ", "_"), args.workers, reuse)
            r = runs[name]
            n = r["summary"]["run"]["n_cases"]
            print(f"{name}: {n} cases, {r['wall']:.1f} s wall, {r['cpu']:.1f} CPU s (command and workers), "
                  f"load {r['load'][0]:.2f} -> {r['load'][1]:.2f}", flush=True)
    print("\n| run | cases | n | set-up mean | simulation mean | metrics mean | total mean | set-up max |")
    print("|:---|:---|---:|---:|---:|---:|---:|---:|")
    for name, r in runs.items():
        print("\n".join(_split_rows(name, r)))
    if len(runs) == 2:
        a, b = runs["no reuse"], runs["reuse"]
        la, lb = a["summary"]["timing"]["later"], b["summary"]["timing"]["later"]
        print(f"\nratios reuse / no reuse (one run): wall {b['wall'] / a['wall']:.3f}, CPU {b['cpu'] / a['cpu']:.3f}, "
              f"set-up per later case {lb['setup']['mean'] / la['setup']['mean']:.3f}")
        equal, worst = _metrics_equal(a, b)
        print(f"metrics of the two runs: {'equal' if equal else f'differ (largest relative difference {worst:.3g})'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
