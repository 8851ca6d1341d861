"""Benchmark of the fast large-motion engine (:mod:`feeddrive.simulation.fast.engine`).

    PYTHONPATH=.. python bench/bench_fast_engine.py reference [--moves default,a180,y06a90] [--t-settle 0.15]
    PYTHONPATH=.. python bench/bench_fast_engine.py compare [--out results/fast_engine] [--reduce-hz 400]
                                                   [--table-step-deg 2] [--update-every 64]
    PYTHONPATH=.. python bench/bench_fast_engine.py speed [--repeat 5] [--table-step-deg 2] [--update-every 64]
    PYTHONPATH=.. python bench/bench_fast_engine.py front [--cutoffs none,1500,800,400,200,1]
    PYTHONPATH=.. python bench/bench_fast_engine.py modal [--eigenmodes 8,32,64]
    PYTHONPATH=.. python bench/bench_fast_engine.py products [--repeat 11]
    PYTHONPATH=.. python bench/bench_fast_engine.py parts [--repeat 11]
    PYTHONPATH=.. python bench/bench_fast_engine.py identify

``reference``: converged Exudyn references of the positioning moves on the flexible reference
machine: each move (scenario x feedforward variant, :mod:`feeddrive.studies.positioning`) with 2, 4
and 8 mechanics sub-steps per current cycle, the traces (Y, A, workpiece point following errors,
torques) written to ``results/fast_engine/ref_<move>_<scenario>_<variant>_m<m>_<key>.npz`` (``key``:
the machine's digest and the package's sources but the fast engine's compiled loop, the LTI engine
and the studies; the folder
is not versioned); the converged trace is the second-order Richardson extrapolation
``(4 x_8 - x_4) / 3`` (the impulse hold of the torques: the error falls about 4x per halving of
the step; ``compare`` reports the measured ratio).
Existing files are reused.

``compare``: the same moves with the fast engine, per variant and axis the deviation of the
peak following error and of the residual vibration from the converged reference, in % of that
variant's peak following error on that axis (``compare.csv``, ``compare.json``).

``speed``: CPU s per simulated second of the LTI path (:func:`~feeddrive.simulation.lti_engine.
simulate_linear`), the fast engine and Exudyn (one current cycle per step, solver "fast") in one
run, six controlled drives, the default joint move (``speed.json``), and of the LTI path and the
fast engine through the former loops kept as the baseline (``bench/baseline_loops.py``: the bank
kernel called per cycle, every sample stored), their ratios; the compiled engines after one
untimed run that loads their kernels, the median of ``--repeat`` runs, the engines interleaved.

``front``: the speed-accuracy front of the modal reduction (:mod:`feeddrive.simulation.
fast_reduce`): per cut-off frequency the engine's coordinates, its CPU s per simulated second on
the default joint move, and per move and axis the deviation of the peak following error and of
the residual vibration from the unreduced engine, in % of its peak (``front.json``).

``modal``: the default joint move (the default variants) through the fast engine of the machine
with ``--eigenmodes`` per body (the first: the machine file's count): per count the engine's
coordinates, identification CPU time and speed, the metrics and their change from the first
count in % of its peak.

``products``: the compiled matrix-vector products (:func:`feeddrive._util.compiled.matvec`, four
rows at a time, and :func:`~feeddrive._util.compiled.matvec_stream`, one row at a time) on the
shapes of the reference machine's fast engine (the plant product 118 x 134, the step and output
sensor rows 28 and 41 x 118, the velocity-quadratic matrices 118 and 236 x 59), each on a plain
array and on rows padded to whole cache lines (:func:`~feeddrive._util.compiled.line_rows`):
microseconds per product, the median of ``--repeat`` interleaved rounds of 20,000 products.

``parts``: the compiled loop on the default joint move, and variants of it compiled from its
source with one part left out (the renewals, the blend, the velocity-quadratic forces, the plant
product, the sensor rows of every step, the pose series, the channels, the bank, the output
samples: :data:`LOOP_PARTS`): microseconds per plant step of each and what each part costs, the
median of ``--repeat`` interleaved runs.

``identify``: the fast engine's identification of the reference machine over Y 0 .. 0.6 m and the
whole A circle at the default settings, and its plant tables, each from an empty cache in a
process of its own (the modal models copied in), with the BLAS libraries' default threads and
with one thread (:mod:`feeddrive._util.blas_threads`): CPU s and wall s of both steps, the two
processes one after the other.

Moves: ``default`` Y 0 -> 0.1 m with A 0 -> 30 deg (scenarios joint, a_only, y_only),
``a180`` A 0 -> 180 deg (a_only), ``y06a90`` Y 0 -> 0.6 m with A 0 -> 90 deg (joint).
Variants:
``scurve_standard``, ``poly_exact``, ``poly_structural`` (default), ``poly_exact_untimed`` (``--variants``).
"""
from __future__ import annotations

import sys

sys.exudynFast = True  # before the first import of exudyn (via feeddrive)
import os  # noqa: E402

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import csv  # noqa: E402
import functools  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from feeddrive._util.atomicio import atomic_write_json, json_text  # noqa: E402

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "results" / "fast_engine"

#: move name -> (Y move m, A move deg, scenarios)
MOVES = {
    "default": ((0.0, 0.1), (0.0, 30.0), ("joint", "a_only", "y_only")),
    "a180": ((0.0, 0.0), (0.0, 180.0), ("a_only",)),
    "y06a90": ((0.0, 0.6), (0.0, 90.0), ("joint",)),
}
#: transition time per move, s (absent: the study's optimum, within every NC limit for every
#: variant; for the A half turn 3.09 s, set by the motor speed)
T_T: dict[str, float] = {}
VARIANTS = ("scurve_standard", "poly_exact", "poly_structural")
SUBSTEPS = (2, 4, 8)
SAMPLE_TIME = 2.5e-4
T_PRE = 0.1


def _machine():
    from feeddrive import load_machine, reference_machine_path

    return load_machine(reference_machine_path())


def _plan(machine, move: str):
    from feeddrive.simulation.moves import plan_moves

    y_move, a_deg, _ = MOVES[move]
    a_move = (math.radians(a_deg[0]), math.radians(a_deg[1]))
    return plan_moves(machine, y_move, a_move, t_pre=T_PRE, t_T=T_T.get(move))


def _trace(run) -> dict:
    """The arrays of a MoveRun that the comparison needs."""
    return {"t": run.t, "e_Y": run.error("Y"), "e_A": run.error("A"), "wcp_y": run.wcp_error[:, 0],
            "wcp_z": run.wcp_error[:, 1], "torque_Y": run.torque["Y"], "torque_A": run.torque["A"],
            "t_S": np.array(run.t_S), "t_E": np.array(run.t_E), "wall": np.array(run.wall_time)}


#: package sources an Exudyn reference run cannot depend on (the fast engine's compiled loop, the
#: LTI engine, the studies and command lines above the simulation layer): an edit to them keeps
#: the references
_REF_EXCLUDED = ("simulation/fast/", "simulation/lti_engine.py", "studies/")


@functools.lru_cache(maxsize=1)
def _ref_key() -> str:
    """What a reference depends on: the machine's digest and the package's sources but
    :data:`_REF_EXCLUDED` (a reference of another machine or of other code is never reused)."""
    import hashlib

    root = REPO
    files = sorted(root.glob("*.py"))
    for sub in sorted(d for d in root.iterdir() if (d / "__init__.py").is_file() and d.name != "tests"):
        files.extend(sorted(sub.rglob("*.py")))
    h = hashlib.sha256(_machine().digest().encode())
    for f in files:
        rel = f.relative_to(root).as_posix()
        if not rel.startswith(_REF_EXCLUDED):
            h.update(rel.encode())
            h.update(hashlib.sha256(f.read_bytes()).digest())
    return h.hexdigest()[:12]


def _ref_path(move, scenario, variant, m) -> Path:
    return OUT / f"ref_{move}_{scenario}_{variant}_m{m}_{_ref_key()}.npz"


@contextlib.contextmanager
def routed(run, cpu: list | None = None):
    """Route :func:`feeddrive.simulation.moves.simulate_move` (engine ``exudyn``) through ``run(model, t_end, bank)``
    (the move's bank and post-processing stay the study's own); the CPU time of each call is
    appended to ``cpu``."""
    import feeddrive.simulation.exudyn_engine as ee

    original = ee.simulate

    def call(model, t_end, controller=None, **_):
        c0 = time.process_time()
        res = run(model, t_end, controller)
        if cpu is not None:
            cpu.append((time.process_time() - c0, float(res.t[-1] - res.t[0])))
        return res

    ee.simulate = call
    try:
        yield
    finally:
        ee.simulate = original


def _fast_static_path(machine, fm, plan, scenario, start):
    """The WCP's static path of a move as the fast engine sees it (the runs' WCP split; the
    comparison itself uses the whole WCP deviation)."""
    from types import SimpleNamespace

    import feeddrive.simulation.engines as engines
    from feeddrive.simulation.static_path import static_path

    view = SimpleNamespace(machine=machine, model="flexible", pose=start.pose, backlash=True,
                           rest_axis_centre=fm.axis_centre(start.pose))
    mv = plan.moves(scenario)
    identified = engines.fast_machine_of
    engines.fast_machine_of = lambda model, fast_settings=None: fm   # the bench's own identification
    try:
        return static_path(machine, view, mv["Y"], mv["A"], engine="fast")
    finally:
        engines.fast_machine_of = identified


def engine(fm, cpu: list | None = None):
    """:func:`routed` through the fast engine ``fm``."""
    return routed(lambda model, t_end, bank: fm.simulate(bank, t_end, start=model.pose), cpu)


def _settings(args) -> dict:
    """The fast engine's settings given on the command line (``--table-step-deg``, ``--update-every``)."""
    return {k: v for k, v in (("table_step_deg", getattr(args, "table_step_deg", None)),
                              ("update_every", getattr(args, "update_every", None))) if v is not None}


@contextlib.contextmanager
def baseline_loops():
    """The engines through the former compiled loops (``bench/baseline_loops.py``): the fast engine's
    loop with the bank kernel called per cycle and every sample stored, the LTI loop of the bank
    kernel's former plant mode."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import baseline_loops

    import feeddrive.control.bank_kernel as bk
    import feeddrive.simulation.fast.kernel as fk

    saved = fk.run_fast_loop, bk.run_with_sampled_plant
    fk.run_fast_loop, bk.run_with_sampled_plant = baseline_loops.run_fast_loop, baseline_loops.run_with_sampled_plant
    try:
        yield
    finally:
        fk.run_fast_loop, bk.run_with_sampled_plant = saved


def cmd_speed(args) -> None:
    """CPU s per simulated s of the LTI path, the fast engine and Exudyn on the default joint move,
    and of the fast and LTI engines through the former loops (:func:`baseline_loops`), in one run."""
    from feeddrive.config.pose import Pose
    from feeddrive.simulation.exudyn_engine import simulate
    from feeddrive.simulation.fast.engine import FastMachine
    from feeddrive.simulation.fast.identify import start_equilibrium
    from feeddrive.simulation.lti_engine import sampled_linear_model, simulate_linear
    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.simulation.moves import FEEDFORWARD_VARIANTS, simulate_move

    machine = _machine()
    load0 = os.getloadavg()
    fm = FastMachine.identify(machine, y_range=(0.0, 0.6), **_settings(args))
    plan = _plan(machine, "default")
    pose = Pose(y=0.0, a_deg=0.0)
    lin_model = start_equilibrium(machine, pose)
    S = sampled_linear_model(lin_model)
    ex_model = build_machine(machine, pose, model="flexible")
    centre = ex_model.rest_axis_centre
    v = FEEDFORWARD_VARIANTS["scurve_standard"]
    out = {}

    def lti(model, t_end, bank):
        return simulate_linear(model, t_end, controller=bank, sampled=S)

    def fast(model, t_end, bank):   # the signals at the output samples, as simulate_move asks for them
        return fm.simulate(bank, t_end, start=pose, output_step=SAMPLE_TIME)

    runs = {
        "lti": (lin_model, lti, contextlib.nullcontext),
        "lti_baseline": (lin_model, lti, baseline_loops),
        "fast": (fm.start_model(pose), fast, contextlib.nullcontext),
        "fast_baseline": (fm.start_model(pose), lambda model, t_end, bank: fm.simulate(bank, t_end, start=pose),
                          baseline_loops),
        "exudyn": (ex_model, lambda model, t_end, bank: simulate(model, min(t_end, args.t_exudyn), controller=bank,
                                                                   solver="fast"), contextlib.nullcontext),
    }
    # the WCP's static path once, outside the timed engine calls (the same for every engine)
    static = _fast_static_path(machine, fm, plan, "joint", fm.start_model(pose))
    names = [n for n in runs if n != "exudyn" or args.t_exudyn > 0]
    cpu = {n: [] for n in names}
    for rep in range(1 + args.repeat):   # interleaved, so that a change of the load meets every engine
        for name in names:
            if name == "exudyn" and rep > 0:
                continue
            model, fn, ctx = runs[name]
            with ctx(), routed(fn, cpu[name]):
                simulate_move(machine, model, plan, "joint", v, t_settle=0.1, sample_time=SAMPLE_TIME,
                              axis_centre=centre, static=static)
    for name in names:
        c = cpu[name] if name == "exudyn" else cpu[name][1:]  # the first run loads the compiled kernels: not timed
        per = sorted(a / t for a, t in c)
        out[name] = {"cpu_per_simulated_s": per[len(per) // 2], "runs": per, "simulated_s": c[0][1]}
        print(name, out[name], flush=True)
    out["ratio_fast_baseline"] = out["fast"]["cpu_per_simulated_s"] / out["fast_baseline"]["cpu_per_simulated_s"]
    out["ratio_lti_baseline"] = out["lti"]["cpu_per_simulated_s"] / out["lti_baseline"]["cpu_per_simulated_s"]
    out["ratio_fast_lti"] = out["fast"]["cpu_per_simulated_s"] / out["lti"]["cpu_per_simulated_s"]
    if "exudyn" in out:
        out["ratio_exudyn_fast"] = out["exudyn"]["cpu_per_simulated_s"] / out["fast"]["cpu_per_simulated_s"]
    out["load"] = {"start": load0, "end": os.getloadavg()}
    out["fast_settings"] = fm.settings.__dict__
    print(json_text({k: out[k] for k in out if k.startswith("ratio") or k == "load"}, indent=None))
    OUT.mkdir(parents=True, exist_ok=True)
    atomic_write_json(OUT / "speed.json", out)


def cmd_reference(args) -> None:
    from feeddrive.config.pose import Pose
    from feeddrive.simulation.result import SimulationError
    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.simulation.moves import FEEDFORWARD_VARIANTS, simulate_move

    machine = _machine()
    OUT.mkdir(parents=True, exist_ok=True)
    Tc = machine.sampling.current_cycle
    for move in args.moves.split(","):
        y_move, a_deg, scenarios = MOVES[move]
        plan = _plan(machine, move)
        model = build_machine(machine, Pose(y=y_move[0], a_deg=a_deg[0]), model="flexible")
        centre = model.rest_axis_centre
        for sc in scenarios if args.scenarios is None else [x for x in args.scenarios.split(",") if x in scenarios]:
            for vn in args.variants.split(","):
                for m in [int(v) for v in args.substeps.split(",")]:
                    p = _ref_path(move, sc, vn, m)
                    if p.exists():
                        continue
                    c0 = time.process_time()
                    try:
                        run = simulate_move(machine, model, plan, sc, FEEDFORWARD_VARIANTS[vn], t_settle=args.t_settle,
                                            sample_time=SAMPLE_TIME, axis_centre=centre,
                                            simulation={"step": Tc / m, "solver": "fast"})
                    except SimulationError as exc:  # no reference for this case; the others go on
                        print(f"{p.name}: no reference: {exc}", file=sys.stderr, flush=True)
                        break
                    cpu = time.process_time() - c0
                    tr = _trace(run)
                    tr["cpu"] = np.array(cpu)
                    np.savez(p, **tr)
                    print(f"{p.name}: t_T {plan.t_T:.3f} s, {run.t[-1]:.3f} s simulated, CPU {cpu:.1f} s "
                          f"({cpu / run.t[-1]:.1f} s/s), load {os.getloadavg()[0]:.2f}", flush=True)


def _metrics(tr: dict) -> dict:
    """Peak following error (from the move start) and residual vibration (after the move's end,
    peak-to-peak / 2 about the mean) per axis, from a trace."""
    t = tr["t"]
    t_S, t_E = float(tr["t_S"]), float(tr["t_E"])
    mv = t >= t_S - 1e-12
    after = t >= t_E
    out = {}
    wcp = np.hypot(tr["wcp_y"], tr["wcp_z"])
    for ax, e in (("Y", tr["e_Y"]), ("A", tr["e_A"]), ("WCP", wcp)):
        out[f"{ax}.peak"] = float(np.max(np.abs(e[mv])))
        r = e[after]
        out[f"{ax}.residual"] = float(0.5 * (np.max(r) - np.min(r)))
    return out


def converged_reference(move, scenario, variant) -> tuple[dict, str] | None:
    """The Richardson extrapolation of the references on disk: ``(4 x_8 - x_4) / 3`` if both exist,
    else ``(4 x_4 - x_2) / 3``, else the one level there is (labelled so); None without any."""
    have = {m: _ref_path(move, scenario, variant, m) for m in SUBSTEPS}
    have = {m: p for m, p in have.items() if p.exists()}
    for fine, coarse in ((8, 4), (4, 2)):
        if fine in have and coarse in have:
            f = dict(np.load(have[fine], allow_pickle=False))
            c = dict(np.load(have[coarse], allow_pickle=False))
            n = min(len(f["t"]), len(c["t"]))
            out = {k: (4.0 * f[k][:n] - c[k][:n]) / 3.0 if np.ndim(f[k]) else f[k] for k in f}
            out["t"] = f["t"][:n]
            return out, f"richardson m={coarse},{fine}"
    if have:  # one level only: compared as it is (its own step error included)
        m = max(have)
        return dict(np.load(have[m], allow_pickle=False)), f"m={m} only"
    return None


def cmd_compare(args) -> None:
    from feeddrive.simulation.fast.engine import FastMachine
    from feeddrive.simulation.moves import FEEDFORWARD_VARIANTS, simulate_move

    machine = _machine()
    fm = FastMachine.identify(machine, y_range=(0.0, 0.6), reduce_hz=args.reduce_hz, **_settings(args))
    rows, missing = [], []
    for move, (y_move, a_deg, scenarios) in MOVES.items():
        plan = _plan(machine, move)
        from feeddrive.config.pose import Pose
        start = fm.start_model(Pose(y=y_move[0], a_deg=a_deg[0]))
        for sc in scenarios:
            for vn in VARIANTS:
                ref = converged_reference(move, sc, vn)
                if ref is None:
                    missing.append(f"{move}/{sc}/{vn}")
                    continue
                ref, how = ref
                with engine(fm):
                    run = simulate_move(machine, start, plan, sc, FEEDFORWARD_VARIANTS[vn], t_settle=args.t_settle,
                                        sample_time=SAMPLE_TIME, axis_centre=fm.axis_centre(start.pose),
                                        static=_fast_static_path(machine, fm, plan, sc, start))
                tr = _trace(run)
                mf, mr = _metrics(tr), _metrics(ref)
                levels = {m: _metrics(dict(np.load(_ref_path(move, sc, vn, m), allow_pickle=False)))
                          for m in SUBSTEPS if _ref_path(move, sc, vn, m).exists()}
                for ax in ("Y", "A", "WCP"):
                    peak = mr[f"{ax}.peak"]
                    row = {"move": move, "scenario": sc, "variant": vn, "axis": ax, "reference": how,
                           "peak_ref": peak, "peak_fast": mf[f"{ax}.peak"],
                           "d_peak_pct": 100 * abs(mf[f"{ax}.peak"] - peak) / peak,
                           "residual_ref": mr[f"{ax}.residual"], "residual_fast": mf[f"{ax}.residual"],
                           "d_residual_pct": 100 * abs(mf[f"{ax}.residual"] - mr[f"{ax}.residual"]) / peak}
                    for m, lv in levels.items():
                        row[f"d_peak_m{m}_pct"] = 100 * abs(lv[f"{ax}.peak"] - peak) / peak
                    if len(levels) == 3:  # second order: the 2/4 and the 4/8 extrapolations agree
                        e = {m: dict(np.load(_ref_path(move, sc, vn, m), allow_pickle=False)) for m in SUBSTEPS}
                        key = {"Y": "e_Y", "A": "e_A", "WCP": "wcp_y"}[ax]
                        n = min(len(e[m][key]) for m in SUBSTEPS)
                        r24 = (4 * e[4][key][:n] - e[2][key][:n]) / 3
                        r48 = (4 * e[8][key][:n] - e[4][key][:n]) / 3
                        row["richardson_24_vs_48_pct"] = 100 * float(np.max(np.abs(r24 - r48))) / peak
                        d24 = np.max(np.abs(e[2][key][:n] - e[4][key][:n]))
                        d48 = np.max(np.abs(e[4][key][:n] - e[8][key][:n]))
                        row["halving_ratio"] = float(d24 / d48)
                    rows.append(row)
                    print({k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in row.items()}, flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    keys = sorted({k for r in rows for k in r}, key=lambda k: list(rows[0]).index(k) if k in rows[0] else 99)
    with open(out / "compare.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    print("no converged reference for:", ", ".join(missing) or "-")
    atomic_write_json(out / "compare.json", {"rows": rows, "missing_references": missing,
                                             "settings": fm.settings.__dict__,
                                             "validity": fm.validity, "load": os.getloadavg()})


def cmd_front(args) -> None:
    """Speed and deviation from the unreduced engine per reduction cut-off (module docstring)."""
    from feeddrive.config.pose import Pose
    from feeddrive.simulation.fast.engine import FastMachine
    from feeddrive.simulation.moves import FEEDFORWARD_VARIANTS, simulate_move

    machine = _machine()
    v = FEEDFORWARD_VARIANTS["scurve_standard"]
    load0 = os.getloadavg()
    cuts = [None if c == "none" else float(c) for c in args.cutoffs.split(",")]
    if cuts[0] is not None:
        cuts.insert(0, None)
    base, rows = {}, []
    for cut in cuts:
        fm = FastMachine.identify(machine, y_range=(0.0, 0.6), reduce_hz=cut)
        row = {"cutoff_hz": cut, "coordinates": len(fm.names), "moves": {}}
        for move in args.moves.split(","):
            y_move, a_deg, scenarios = MOVES[move]
            plan = _plan(machine, move)
            pose = Pose(y=y_move[0], a_deg=a_deg[0])
            start = fm.start_model(pose)
            cpu = []
            for _ in range(args.repeat if move == "default" else 1):
                with engine(fm, cpu):
                    run = simulate_move(machine, start, plan, scenarios[0], v, t_settle=0.1, sample_time=SAMPLE_TIME,
                                        axis_centre=fm.axis_centre(pose),
                                        static=_fast_static_path(machine, fm, plan, scenarios[0], start))
            m = _metrics(_trace(run))
            base.setdefault(move, m)
            b = base[move]
            row["moves"][move] = {k: 100 * abs(m[k] - b[k]) / b[k.split(".")[0] + ".peak"] for k in m}
            if move == "default":
                per = sorted(c / t for c, t in cpu)
                row["cpu_per_simulated_s"] = per[len(per) // 2]
        row["max_deviation_pct"] = max(max(d.values()) for d in row["moves"].values())
        rows.append(row)
        print(json_text(row, indent=None), flush=True)
    OUT.mkdir(parents=True, exist_ok=True)
    atomic_write_json(OUT / "front.json", {"rows": rows, "load": {"start": load0, "end": os.getloadavg()}})


def cmd_modal(args) -> None:
    """The default Fig. 5 moves (joint scenario, the default variants) through the fast engine of
    the machine with ``--eigenmodes`` per body: the metrics per count and their change from the
    machine file's count, in % of that count's peak."""
    from feeddrive.config.pose import Pose
    from feeddrive.simulation.fast.engine import FastMachine
    from feeddrive.simulation.moves import FEEDFORWARD_VARIANTS, simulate_move

    m0 = _machine()
    plan = _plan(m0, "default")
    counts = [int(v) for v in args.eigenmodes.split(",")]
    base = None
    for n in counts:
        machine = m0.with_values({"structure.modal.bridge_eigenmodes": n, "structure.modal.slide_eigenmodes": n})
        c0 = time.process_time()
        fm = FastMachine.identify(machine, y_range=(0.0, 0.6))
        ident = time.process_time() - c0
        start = fm.start_model(Pose(y=0.0, a_deg=0.0))
        got = {}
        cpu = []
        with engine(fm):  # untimed: loads the compiled loop
            simulate_move(machine, start, plan, "joint", FEEDFORWARD_VARIANTS[VARIANTS[0]], t_settle=args.t_settle,
                          sample_time=SAMPLE_TIME, axis_centre=fm.axis_centre(start.pose),
                          static=_fast_static_path(machine, fm, plan, "joint", start))
        for vn in VARIANTS:
            with engine(fm, cpu):
                run = simulate_move(machine, start, plan, "joint", FEEDFORWARD_VARIANTS[vn], t_settle=args.t_settle,
                                    sample_time=SAMPLE_TIME, axis_centre=fm.axis_centre(start.pose),
                                    static=_fast_static_path(machine, fm, plan, "joint", start))
            got[vn] = _metrics(_trace(run))
        rate = sum(c for c, _ in cpu) / sum(t for _, t in cpu)
        print(f"{n} eigenmodes per body: {len(fm.names)} coordinates, identification CPU {ident:.0f} s, "
              f"{rate:.3f} CPU s per simulated s", flush=True)
        for vn, mt in got.items():
            line = ", ".join(f"{k} {v * (3600 * 180 / math.pi if k.startswith('A') else 1e6):.4g}"
                             for k, v in mt.items())
            if base is not None:
                b = base[vn]
                line += "; change from the file's count: " + ", ".join(
                    f"{k} {100 * abs(mt[k] - b[k]) / b[k.split('.')[0] + '.peak']:.2f} %" for k in mt)
            print(f"  {vn}: {line} (Y, WCP um; A arcsec)", flush=True)
        if base is None:
            base = got


#: the products' shapes on the reference machine's fast engine (``products``)
PRODUCT_SHAPES = {"plant": (118, 134), "sensors, every step": (28, 118), "sensors, output": (41, 118),
                  "sensors, every step, positions": (12, 59), "sensors, every step, speeds": (16, 59),
                  "velocity-quadratic GQ": (118, 59), "mass series MPR": (236, 59)}

#: ``parts``: what each variant of the loop leaves out (a snippet of its source and the text in
#: its place); the bank's trip is ignored in every variant, the base included
LOOP_PARTS = {
    "base": (),
    "renewals (blend and velocity-quadratic forces)": (
        ("        if k % T.update_every == 0:\n", "        if k == 0:\n"),),
    "blend": (("                    PG[r, c] = g * NB[lo, r, c] + f * NB[hi, r, c]\n", "                    pass\n"),),
    "velocity-quadratic forces": (("            if T.coriolis:\n", "            if False:\n"),),
    "plant product": (("        _mv_stream(PG, vin, xn, 0, nx)\n",
                       "        for r in range(nx):\n            xn[r] = vin[r]\n"),),
    "sensor rows of every step": (("        _step_rows(R, x, s, W.sv, nw)\n    return 0", "    return 0"),),
    "equilibrium and holding-torque series": (
        ("            for r in range(nw):\n                Ew[r] += bb * E_c[q, r]\n", "            pass\n"),
        ("            for i in range(nd):\n                u0[i] += bb * U0_c[q, i]\n", "            pass\n")),
    "channels (dead bands, friction, screw law)": (("        _channel_forces(T, R, s, Y, h, Z, F)\n", ""),),
    "bank": (("            if bank_cycle(b, Tc, ym, tq):\n                return 1, k\n", ""),),
    "output samples": (("            _mv(S, x, s, n_tick, n_rows)\n            _store(T, R, s, bas, A, dYr, OUT, k // out_every)\n",
                        "            pass\n"),),
}


def cmd_parts(args) -> None:
    """Microseconds per plant step of the compiled loop and of variants of it that leave one part
    out (:data:`LOOP_PARTS`: compiled from the loop's source with the part replaced), on the
    default joint move's run with the s-curve (the loop's arguments taken from one run of the
    move): what each part costs, the median of ``--repeat`` interleaved runs. A variant's
    dynamics differ from the run's (no product: the state stands), but its steps are the run's."""
    import copy
    import inspect
    import textwrap

    import numba

    from feeddrive.config.pose import Pose
    from feeddrive.control import bank_state
    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.simulation.fast import kernel
    from feeddrive.simulation.fast.engine import FastMachine
    from feeddrive.simulation.moves import FEEDFORWARD_VARIANTS, simulate_move

    machine = _machine()
    fm = FastMachine.identify(machine, y_range=(0.0, 0.6), **_settings(args))
    plan = _plan(machine, "default")
    pose = Pose(y=0.0, a_deg=0.0)
    captured = []
    original = kernel.run_fast_loop

    def capture(bank, *a, **kw):
        captured.append((copy.deepcopy(bank), a, kw))
        return original(bank, *a, **kw)
    kernel.run_fast_loop = capture
    try:
        with routed(lambda model, t_end, bank: fm.simulate(bank, t_end, start=pose, output_step=SAMPLE_TIME)):
            simulate_move(machine, fm.start_model(pose), plan, "joint", FEEDFORWARD_VARIANTS["scurve_standard"],
                          t_settle=0.1, sample_time=SAMPLE_TIME,
                          axis_centre=build_machine(machine, pose, model="flexible").rest_axis_centre,
                          static=_fast_static_path(machine, fm, plan, "joint", fm.start_model(pose)))
    finally:
        kernel.run_fast_loop = original
    bank0, (n_steps, substeps, tables, rows, x0, u_free, order), kw = captured[0]
    out_every = int(kw.get("out_every", 1))
    source = textwrap.dedent(inspect.getsource(kernel._loop.py_func)).split("\n", 1)[1]  # without the decorator
    source = source.replace("            if bank_cycle(b, Tc, ym, tq):\n                return 1, k\n",
                            "            bank_cycle(b, Tc, ym, tq)\n")
    loops = {}
    for name, edits in LOOP_PARTS.items():
        text = source
        for old, new in edits:
            if name == "bank":
                old = "            bank_cycle(b, Tc, ym, tq)\n"
            if old not in text:
                raise SystemExit(f"parts: {name!r}: the loop's source no longer has {old.strip()!r}: update LOOP_PARTS")
            text = text.replace(old, new)
        namespace = dict(vars(kernel))
        exec(text, namespace)
        loops[name] = numba.njit(nogil=True, _nrt=False)(namespace["_loop"])

    def run(loop):
        bank = copy.deepcopy(bank0)
        packed = bank_state.pack(bank)
        OUT = np.empty((2 + rows.i_dep - rows.i_store + rows.Y0_c.shape[1], n_steps // out_every + 1))
        U, X, INFO2 = np.empty((n_steps, u_free.shape[0])), np.empty((0, x0.shape[0])), np.zeros(3)
        W = kernel._work(tables, rows, np.ascontiguousarray(x0, float), np.ascontiguousarray(u_free, float),
                         len(order), np.zeros(tables.CH_kind.shape[0]))
        c0 = time.process_time()
        _, k = loop(n_steps, int(substeps), out_every, float(bank.cycle), tables, rows, packed, W,
                    np.asarray(order, np.int64), OUT, U, X, INFO2)
        return (time.process_time() - c0) / max(k, 1) * 1e6
    for loop in loops.values():
        run(loop)   # compiled outside the timing
    load0 = os.getloadavg()[0]
    times = {name: [] for name in loops}
    for _ in range(args.repeat):
        for name, loop in loops.items():
            times[name].append(run(loop))
    med = {name: float(np.median(t)) for name, t in times.items()}
    print(f"the loop on the default joint move ({n_steps} plant steps), us per step, median of {args.repeat}; "
          f"load {load0:.2f} -> {os.getloadavg()[0]:.2f}")
    print(f"  whole loop {med['base']:.3f}")
    for name in list(loops)[1:]:
        print(f"  without {name}: {med[name]:.3f} (the part {med['base'] - med[name]:+.3f})")


def cmd_products(args) -> None:
    """Microseconds per product of :func:`matvec` and :func:`matvec_stream` (module docstring)."""
    import numba

    from feeddrive._util.compiled import matvec, matvec_stream, padded_rows

    def repeated(product):
        @numba.njit(nogil=True)
        def run(A, v, out, n):
            for _ in range(n):
                v[0] += 1e-12          # a new product every time
                product(A, v, out, 0, A.shape[0])
        return run

    kernels = {"matvec": repeated(matvec), "matvec_stream": repeated(matvec_stream)}
    rng = np.random.default_rng(0)
    n = 20000
    print(f"load {os.getloadavg()[0]:.2f}")
    print(f"{'product':24s} {'shape':>10s} {'matvec':>8s} {'stream':>8s} {'matvec, lines':>14s} "
          f"{'stream, lines':>14s}  (us)")
    for name, shape in PRODUCT_SHAPES.items():
        plain = rng.standard_normal(shape)
        lines = padded_rows(plain)
        v_plain = rng.standard_normal(shape[1])
        v_lines = np.zeros(lines.shape[1])
        v_lines[:shape[1]] = v_plain
        out = np.zeros(shape[0])
        cases = [(k, A, v) for A, v in ((plain, v_plain), (lines, v_lines)) for k in kernels]
        times = [[] for _ in cases]
        for k, A, v in cases:
            kernels[k](A, v, out, 10)  # compiled outside the timing
        for _ in range(args.repeat):
            for i, (k, A, v) in enumerate(cases):
                start = time.perf_counter()
                kernels[k](A, v, out, n)
                times[i].append((time.perf_counter() - start) / n * 1e6)
        med = [sorted(t)[len(t) // 2] for t in times]
        print(f"{name:24s} {f'{shape[0]}x{shape[1]}':>10s} {med[0]:8.3f} {med[1]:8.3f} {med[2]:14.3f} {med[3]:14.3f}")
    print(f"load {os.getloadavg()[0]:.2f}")


IDENTIFY_CHILD = """
import sys, time
from feeddrive._util.atomicio import json_text
import feeddrive.simulation.fast.engine as engine, feeddrive.simulation.fast.tables as tables
if sys.argv[1] == "default":   # the libraries' default threads
    import contextlib
    engine.one_blas_thread = tables.one_blas_thread = contextlib.nullcontext
from feeddrive import load_machine, reference_machine_path
machine = load_machine(reference_machine_path())
c, w = time.process_time(), time.perf_counter()
fm = engine.FastMachine.identify(machine, y_range=(0.0, 0.6))
c1, w1 = time.process_time(), time.perf_counter()
fm.kernel_tables()
c2, w2 = time.process_time(), time.perf_counter()
print(json_text({"identify_cpu": c1 - c, "identify_wall": w1 - w, "tables_cpu": c2 - c1, "tables_wall": w2 - w1},
                indent=None))
"""


def cmd_identify(args) -> None:
    """The identification and tables with the BLAS threads of the libraries and with one (module docstring)."""
    import shutil
    import subprocess
    import tempfile

    from feeddrive._util.cache import cache_dir

    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    print(f"load {os.getloadavg()[0]:.2f}, {os.cpu_count()} cores")
    for mode in ("default", "one"):
        with tempfile.TemporaryDirectory() as folder:
            shutil.copytree(cache_dir("modal"), Path(folder) / "modal")
            out = subprocess.run([sys.executable, "-c", IDENTIFY_CHILD, mode], env=dict(env, FEEDDRIVE_CACHE=folder),
                                 check=True, capture_output=True, text=True)
        r = json.loads(out.stdout.strip().splitlines()[-1])
        label = "library default threads" if mode == "default" else "one BLAS thread"
        print(f"{label:24s} identification {r['identify_cpu']:6.2f} CPU s {r['identify_wall']:6.2f} s wall; "
              f"tables {r['tables_cpu']:6.2f} CPU s {r['tables_wall']:6.2f} s wall")
    print(f"load {os.getloadavg()[0]:.2f}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("reference")
    r.add_argument("--moves", default="default,a180,y06a90")
    r.add_argument("--variants", default=",".join(VARIANTS))
    r.add_argument("--substeps", default="2,4,8")
    r.add_argument("--scenarios", default=None)
    r.add_argument("--t-settle", type=float, default=0.1)
    c = sub.add_parser("compare")
    c.add_argument("--out", default=str(OUT))
    c.add_argument("--t-settle", type=float, default=0.1)
    c.add_argument("--reduce-hz", type=float, default=None, help="modal reduction cut-off (default: unreduced)")
    fr = sub.add_parser("front")
    fr.add_argument("--cutoffs", default="none,1500,800,400,200,1")
    fr.add_argument("--moves", default="default,a180,y06a90")
    fr.add_argument("--repeat", type=int, default=3)
    for q in (c,):
        q.add_argument("--table-step-deg", type=float, default=None, help="the fast engine's A table step (deg)")
        q.add_argument("--update-every", type=int, default=None, help="plant steps between the blend's renewals")
    sp = sub.add_parser("speed")
    sp.add_argument("--table-step-deg", type=float, default=None, help="the fast engine's A table step (deg)")
    sp.add_argument("--update-every", type=int, default=None, help="plant steps between the blend's renewals")
    sp.add_argument("--repeat", type=int, default=5)
    sp.add_argument("--t-exudyn", type=float, default=0.1)
    md = sub.add_parser("modal")
    md.add_argument("--eigenmodes", default="8,32,64")
    md.add_argument("--t-settle", type=float, default=0.1)
    pr = sub.add_parser("products")
    pr.add_argument("--repeat", type=int, default=11)
    pa = sub.add_parser("parts")
    pa.add_argument("--repeat", type=int, default=11)
    sub.add_parser("identify")
    args = ap.parse_args(argv)
    {"reference": cmd_reference, "compare": cmd_compare, "speed": cmd_speed, "front": cmd_front,
     "modal": cmd_modal, "products": cmd_products, "parts": cmd_parts,
     "identify": cmd_identify}[args.cmd](args)


if __name__ == "__main__":
    main()
