"""Fidelity of the fast engine against converged Exudyn, on machines and moves it was not tuned on.

    PYTHONPATH=.. python bench/bench_fast_fidelity.py reference [--machines reference,heavy,light]
                  [--moves default,issue,a_fast,y_high,y_down] [--variants scurve_standard,poly_exact,poly_structural]
                  [--substeps 1,2] [--newton full]
    PYTHONPATH=.. python bench/bench_fast_fidelity.py table [--machines ...] [--moves ...] [--out results/fast_fidelity]
                  [--fast-settings '{"rigid_quadratic": false}']
    PYTHONPATH=.. python bench/bench_fast_fidelity.py estimate [--machines ...] [--moves ...] [--candidates]
                  [--study-cost N] [--tolerance 0.02]
    PYTHONPATH=.. python bench/bench_fast_fidelity.py newton [--machine reference] [--move default]
    PYTHONPATH=.. python bench/bench_fast_fidelity.py poses [--machine reference] [--ys 0,0.2,0.4,0.6] [--a-step 20]

``reference``: the Exudyn runs of each machine x move x feedforward variant with ``--substeps``
mechanics steps per current cycle, full Newton (``solver="default"``, ``modified_newton=False``:
a Jacobian in every iteration; ``--newton modified`` for the solver ``"fast"`` of
``bench/bench_fast_engine.py``), the signals the move's post-processing reads written at the
output sample time to ``results/fast_fidelity/ref_<machine>_<move>_<variant>_m<m>_<newton>_<key>.npz``.
``key`` is what an Exudyn run depends on: the machine's digest, the setpoints the controller bank
is given (trajectory, feedforward and deflection commands, rounded to 36 bits of mantissa, about
1e-11 relative, so that a last-bit change of the planning keeps the references and a change of the
planning makes new ones; a change of the fast engine does not), the run's length and solver
options, the modal models the machine's bodies use (their reduced matrices and mode bases: what
the finite-element reduction gives the run, so its code, :data:`_REDUCTION`, is not hashed), the
sources of the rest of the mechanics (``mbs_models``, ``physics``, ``config``, the friction's
stepping ``simulation/exudyn_friction.py``) and :data:`REFERENCE_VERSION`
(bump it when the controllers' arithmetic or the Exudyn coupling change: the compiled bank and
the Python bank are checked equal by the tests, so their refactorings keep the references).
Existing files are reused; the folder is not versioned. The converged run is the Richardson extrapolation of the
two finest levels, ``(4 x_fine - x_coarse) / 3`` of the signals (the impulse hold makes the
coupling second order in the step), post-processed as any run.

``table``: the same moves with the fast engine; per machine, move, variant and figure (peak and
RMS following error of Y, A and the WCP's dynamic deviation, residual vibration of Y and A) the
deviation from the converged reference in % of the reference's figure, and where the figure is
small the allowance of 0.2 % of the s-curve's figure (``table.csv``, ``table.json``); per move and
variant first the largest difference of the two following-error traces of Y and A up to 10 ms
before the planned end of the move (while the axes move), in % of the reference's peak, and of
the WCP's dynamic deviation vectors (nm); ``--fast-settings`` (JSON) runs the fast engine with
other settings, e.g. ``'{"rigid_quadratic": false}'`` without the rigid motions'
velocity-quadratic forces that its mass matrix does not hold.

``estimate``: the fast engine's own error estimate (:mod:`feeddrive.simulation.moves.estimate`,
mode ``mark``: the run again at twice the plant substeps, Richardson of order 2) against the true
deviation, per figure (the true deviation and the estimate in % of the reference's figure, their
ratio, the flag), where a reference exists; the shares the estimate is judged by: of the figures
whose true deviation exceeds 0.5 %, those whose estimate lies in 0.5-2x of it; of the figures
within the tolerance (2 %, or 0.2 % of the s-curve's figure), those flagged; and its cost, the CPU
of :func:`simulate_move` with and without it (the second and later runs) and against the compiled
loop (``estimate.csv``, ``estimate.json``). ``--candidates``: also the candidate estimates
:data:`CANDIDATES` (the spread of one run with the model changed within its uncertainty: the
friction's break-away thresholds 1e-3 up, the sampled matrices by the validity check's largest cell
error, the blend renewed every 4 steps), judged alike with the spread as the estimate.
``--study-cost N``: the CPU of ``feeddrive move``'s study on the fast engine with and without it.

``newton``: one move's reference figures with modified and with full Newton at the same step.

``poses``: the fast engine over the start poses ``--ys`` x A 0, ``--a-step`` .. 360 deg, from each
the default joint move (Y +0.1 m, A +30 deg from the start, in its shortest time): per pose the
gain of each compensated variant over the s-curve (the s-curve's figure over the variant's) in
the residual vibration and the peak following error of Y and A, and the minimum over the poses
(``poses.csv``, ``poses.json``).

Machines (the reference and two of its class, overrides of :data:`MACHINES`): ``heavy`` bridge
+40 % mass and inertia, eccentricity 0.08 m, gear stiffness -30 %, a 40 mm screw, friction
+50 %; ``light`` bridge -28 % mass and inertia, eccentricity 0.015 m, slide -25 %, gear stiffness
+40 %, a 63 mm screw, friction -25 %, counterbalance 18 kN. Moves (:data:`MOVES`): ``default`` Y 0
-> 0.1 m with A 0 -> 30 deg, ``issue`` Y 0.2 -> 0.35 m with A 60 -> 100 deg, ``a_fast`` A 200 ->
290 deg at Y 0.3 m (A alone, 2.5 rad/s), ``y_high`` Y 0.45 -> 0.6 m with A 250 -> 210 deg,
``y_down`` Y 0.6 -> 0.15 m with A 120 -> 170 deg; every one in its shortest time within the
machine's limits.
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
import hashlib  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from feeddrive._util.atomicio import atomic_write_json, json_text  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
#: where references and tables go (``FEEDDRIVE_FIDELITY_OUT``: a folder shared by work trees of one machine)
OUT = Path(os.environ.get("FEEDDRIVE_FIDELITY_OUT", REPO / "results" / "fast_fidelity"))
SAMPLE_TIME = 2.5e-4
T_PRE = 0.05
T_SETTLE = 0.1

#: machine name -> overrides of the reference machine (:meth:`Machine.with_values`)
MACHINES = {
    "reference": {},
    "heavy": {"bridge.mass": 2520.0, "bridge.inertia": 350.0, "bridge.eccentricity": 0.08,
              "a_axis.gear_stiffness": 1.75e7, "y_axis.screw.diameter": 0.0355,
              "y_axis.guide_coulomb": 1800.0, "a_axis.bearing_coulomb": 375.0},
    "light": {"bridge.mass": 1300.0, "bridge.inertia": 180.0, "bridge.eccentricity": 0.015, "slide.mass": 900.0,
              "a_axis.gear_stiffness": 3.5e7, "y_axis.screw.diameter": 0.0535, "y_axis.guide_coulomb": 900.0,
              "a_axis.bearing_coulomb": 190.0, "y_axis.weight_compensation": 18000.0},
}
#: move name -> (Y start, end m; A start, end deg; scenario)
MOVES = {
    "default": ((0.0, 0.1), (0.0, 30.0), "joint"),
    "issue": ((0.2, 0.35), (60.0, 100.0), "joint"),
    "a_fast": ((0.3, 0.3), (200.0, 290.0), "a_only"),
    "y_high": ((0.45, 0.6), (250.0, 210.0), "joint"),
    "y_down": ((0.6, 0.15), (120.0, 170.0), "joint"),
}
VARIANTS = ("scurve_standard", "poly_exact", "poly_structural")
#: the figures compared: (metrics row axis, metric field, label)
FIGURES = (("Y", "peak_following_error", "Y peak"), ("Y", "rms_following_error", "Y rms"),
           ("Y", "residual_amplitude", "Y residual"), ("A", "peak_following_error", "A peak"),
           ("A", "rms_following_error", "A rms"), ("A", "residual_amplitude", "A residual"),
           ("WCP_dynamic", "peak_following_error", "WCP dyn peak"), ("WCP_dynamic", "rms_following_error", "WCP dyn rms"))
#: the Exudyn solver of a reference: full Newton (a Jacobian per iteration) or the bench's modified one
NEWTON = {"full": {"solver": "default", "modified_newton": False}, "modified": {"solver": "fast"}}
#: the signals of a run the move's post-processing reads (plus the torques)
_SIGNALS = ("scale:", "encoder:", "motor_angle:", "wcp:y", "wcp:z")
#: the sources of the mechanics an Exudyn reference depends on (hashed into its key): folders and files
_MECHANICS = ("mbs_models", "physics", "config", "simulation/exudyn_friction.py")
#: the finite-element reduction's sources among them: a reference depends on the modal models they
#: compute (:func:`_modal_digest`), not on how (solvers, factorisations, meshers, imports, plots)
_REDUCTION = frozenset(f"mbs_models/{n}.py" for n in (
    "fem_generate", "fem_import", "fem_mesh", "fem_reduction", "fem_solvers", "fem_mode_type", "cholmod_inplace",
    "mode_plot"))
#: the version of the controllers' arithmetic, the Exudyn coupling and the reference files
REFERENCE_VERSION = 3


@functools.lru_cache(maxsize=None)
def machine_of(name: str):
    from feeddrive import load_machine, reference_machine_path

    m = load_machine(reference_machine_path())
    return m.with_values(MACHINES[name]) if MACHINES[name] else m


@functools.lru_cache(maxsize=1)
def _sources_digest() -> str:
    h = hashlib.sha256(str(REFERENCE_VERSION).encode())
    for entry in _MECHANICS:
        path = REPO / entry
        for f in ([path] if path.is_file() else sorted(path.rglob("*.py"))):
            rel = f.relative_to(REPO).as_posix()
            if rel in _REDUCTION:
                continue
            h.update(rel.encode())
            h.update(hashlib.sha256(f.read_bytes()).digest())
    return h.hexdigest()


@functools.lru_cache(maxsize=None)
def _modal_digest(machine_name: str) -> str:
    """Digest of the modal models of the machine's slide and bridge (reduced mass and stiffness
    matrices, mode basis, reference positions), as its Exudyn model loads them."""
    from feeddrive.mbs_models.fem_modal import bridge_modal_model, slide_modal_model

    s = machine_of(machine_name).structure
    h = hashlib.sha256()
    for model in (slide_modal_model(s.slide, s.material, s.modal), bridge_modal_model(s.bridge, s.material, s.modal)):
        r = model.reduced
        for arr in (r.massMatrixReduced, r.stiffnessMatrixReduced, r.modeBasis, r.xRef):
            a = arr.toarray() if hasattr(arr, "toarray") else np.asarray(arr, float)
            h.update(np.ascontiguousarray(a, float).tobytes())
    return h.hexdigest()


def _rounded(arr) -> np.ndarray:
    """``arr`` rounded to 36 bits of mantissa (about 1e-11 relative)."""
    m, e = np.frexp(np.asarray(arr, float))
    return np.ldexp(np.round(m * 2.0 ** 36) / 2.0 ** 36, e)


def _bank_digest(bank) -> str:
    h = hashlib.sha256()
    for drive in bank._sp:
        for arr in drive:
            h.update(_rounded(arr).tobytes())
    h.update(repr((bank.drive_names, bank.t_end, bank.cycle)).encode())
    return h.hexdigest()


def plan_of(machine, move: str):
    from feeddrive.simulation.moves import plan_moves

    y_move, a_deg, _ = MOVES[move]
    return plan_moves(machine, y_move, tuple(math.radians(v) for v in a_deg), t_pre=T_PRE)


def start_pose(move: str):
    from feeddrive.config.pose import Pose

    y_move, a_deg, _ = MOVES[move]
    return Pose(y=y_move[0], a_deg=a_deg[0])


class _Replay(Exception):
    """Raised inside a routed run when the reference is missing and may not be computed."""


@contextlib.contextmanager
def routed(run):
    """Route :func:`feeddrive.simulation.exudyn_engine.simulate` (engine ``exudyn`` of
    :func:`~feeddrive.simulation.moves.simulate_move`) through ``run(model, t_end, bank)``: the
    move's planning, bank and post-processing stay the package's own."""
    import feeddrive.simulation.exudyn_engine as ee

    original = ee.simulate
    ee.simulate = lambda model, t_end, controller=None, **_: run(model, t_end, controller)
    try:
        yield
    finally:
        ee.simulate = original


def _subsampled(res, sample_time: float):
    """The signals of ``res`` the post-processing reads at the output samples, the torques held there."""
    k = max(1, int(round(sample_time / res.step)))
    t = res.t[::k]
    sig = {n: v[::k] for n, v in res.signals.items() if n.startswith(_SIGNALS)}
    idx = np.clip(np.searchsorted(res.torque_t, t, side="right") - 1, 0, len(res.torque_t) - 1)
    return t, sig, res.torque[idx]


def _result_of(data: dict, model, drive_names):
    from feeddrive.simulation.result import SimulationResult

    sig = {n[4:]: data[n] for n in data if n.startswith("sig:")}
    t = data["t"]
    return SimulationResult(t=t, signals=sig, drive_names=tuple(drive_names), torque_t=t, torque=data["torque"],
                            wall_time=float(data["wall"]), steps=len(t) - 1, step=float(t[1] - t[0]), pose=model.pose,
                            model="flexible", engine="exudyn", cpu_time=float(data["cpu"]))


def reference_file(machine_name, move, variant, m, newton, key) -> Path:
    return OUT / f"ref_{machine_name}_{move}_{variant}_m{m}_{newton}_{key[:12]}.npz"


def reference_runner(machine_name, move, variant, levels, newton: str, compute: bool, log=print):
    """A routed run that returns the stored reference of the bank's setpoints (the Richardson
    extrapolation of ``levels``, or the one level given), computing missing levels if ``compute``."""
    from feeddrive.simulation.exudyn_engine import simulate

    def run(model, t_end, bank):
        machine = model.machine
        key = hashlib.sha256(json_text({"machine": machine.digest(), "bank": _bank_digest(bank), "t_end": t_end,
                                        "sources": _sources_digest(), "modal": _modal_digest(machine_name), "sample_time": SAMPLE_TIME,
                                        "newton": NEWTON[newton]}, indent=None).encode()).hexdigest()
        data = {}
        for m in levels:
            p = reference_file(machine_name, move, variant, m, newton, key)
            if not p.exists():
                if not compute:
                    raise _Replay(f"no reference {p.name}")
                c0, w0 = time.process_time(), time.perf_counter()
                res = simulate(model, t_end, controller=bank, substeps=m, **NEWTON[newton])
                cpu, wall = time.process_time() - c0, time.perf_counter() - w0
                t, sig, torque = _subsampled(res, SAMPLE_TIME)
                offsets = np.array([bank.setpoint_offsets[n] for n in bank.drive_names])
                OUT.mkdir(parents=True, exist_ok=True)
                np.savez(p, t=t, torque=torque, cpu=cpu, wall=wall, offsets=offsets,
                         **{f"sig:{n}": v for n, v in sig.items()})
                log(f"{p.name}: {t_end:.3f} s simulated, CPU {cpu:.0f} s ({cpu / t_end:.0f} s/s), "
                    f"load {os.getloadavg()[0]:.2f}")
            with np.load(p, allow_pickle=False) as f:
                data[m] = {k: f[k].copy() for k in f.files}
        if len(levels) == 1:
            out = data[levels[0]]
        else:
            fine, coarse = data[levels[-1]], data[levels[-2]]
            out = dict(fine)
            for k in fine:
                if k.startswith("sig:") or k == "torque":
                    out[k] = (4.0 * fine[k] - coarse[k]) / 3.0
            out["cpu"] = sum(float(d["cpu"]) for d in data.values())
        for d, off in zip(bank.drives, out["offsets"]):   # the follow-up offsets the run took
            d.x_offset = float(off)
        return _result_of(out, model, bank.drive_names)

    return run


def _exudyn_static(machine_name, machine, model, plan, scenario):
    """The Exudyn static WCP path of a move (cached beside the references: machine, move, sources)."""
    from feeddrive.simulation.static_path import StaticPath, static_path

    mv = plan.moves(scenario)
    key = hashlib.sha256(json_text({"machine": machine.digest(), "moves": mv, "sources": _sources_digest(),
                                    "modal": _modal_digest(machine_name)},
                                   indent=None).encode()).hexdigest()[:12]
    p = OUT / f"static_{machine_name}_{key}.npz"
    if p.exists():
        with np.load(p, allow_pickle=False) as f:
            return StaticPath(f["y_nodes"], f["a_nodes"], f["deviation_nodes"])
    st = static_path(machine, model, mv["Y"], mv["A"], engine="exudyn")
    OUT.mkdir(parents=True, exist_ok=True)
    np.savez(p, y_nodes=st.y_nodes, a_nodes=st.a_nodes, deviation_nodes=st.deviation_nodes)
    return st


def reference_move(machine_name, move, variant, levels=(1, 2), newton="full", compute=False, log=print):
    """The reference :class:`~feeddrive.simulation.moves.MoveRun` (None where missing and not computed)."""
    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.simulation.moves import FEEDFORWARD_VARIANTS, simulate_move

    machine = machine_of(machine_name)
    plan = plan_of(machine, move)
    scenario = MOVES[move][2]
    model = build_machine(machine, start_pose(move), model="flexible")
    static = _exudyn_static(machine_name, machine, model, plan, scenario)
    try:
        with routed(reference_runner(machine_name, move, variant, tuple(levels), newton, compute, log)):
            return simulate_move(machine, model, plan, scenario, FEEDFORWARD_VARIANTS[variant], t_settle=T_SETTLE,
                                 sample_time=SAMPLE_TIME, axis_centre=model.rest_axis_centre, static=static)
    except _Replay as exc:
        log(f"{machine_name}/{move}/{variant}: {exc}")
        return None


def fast_move(machine_name, move, variant, fast_settings=None, error_estimate="off", timing=None):
    """The move through the fast engine (its start model, its static path, the package's planning),
    with the engine's ``error_estimate`` (:mod:`feeddrive.simulation.moves.estimate`); ``timing``
    (a dict): its ``"cpu"`` set to the CPU time of :func:`simulate_move` alone."""
    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.simulation.moves import FEEDFORWARD_VARIANTS, simulate_move

    machine = machine_of(machine_name)
    plan = plan_of(machine, move)
    scenario = MOVES[move][2]
    model = build_machine(machine, start_pose(move), model="flexible")
    opts = {"fast_settings": dict(fast_settings)} if fast_settings else None
    c0 = time.process_time()
    run = simulate_move(machine, model, plan, scenario, FEEDFORWARD_VARIANTS[variant], t_settle=T_SETTLE,
                        sample_time=SAMPLE_TIME, axis_centre=model.rest_axis_centre, engine="fast", simulation=opts,
                        error_estimate=error_estimate)
    if timing is not None:
        timing["cpu"] = time.process_time() - c0
    return run


def figures_of(run, machine) -> dict:
    """The compared figures of a run (:data:`FIGURES`), SI units."""
    from feeddrive.analysis.metrics import tolerance_for

    rows = run.metrics(machine, {"Y": tolerance_for("Y"), "A": tolerance_for("A")}, axes=("Y", "A", "WCP_dynamic"))
    by = {r["axis"]: r for r in rows}
    return {label: float(by[ax][field]) for ax, field, label in FIGURES}


def cmd_reference(args) -> None:
    levels = [int(v) for v in args.substeps.split(",")]
    for name in args.machines.split(","):
        for move in args.moves.split(","):
            for vn in args.variants.split(","):
                c0 = time.process_time()
                run = reference_move(name, move, vn, levels, args.newton, compute=True,
                                     log=lambda s: print(s, flush=True))
                f = figures_of(run, machine_of(name))
                print(f"{name}/{move}/{vn}: " + ", ".join(f"{k} {v:.4g}" for k, v in f.items())
                      + f" (CPU {time.process_time() - c0:.0f} s)", flush=True)


def deviation_rows(names, moves, variants=VARIANTS, levels=(1, 2), newton="full", fast_settings=None, log=print):
    """Per machine, move, variant and figure: the fast engine against the converged reference."""
    rows = []
    for name in names:
        machine = machine_of(name)
        for move in moves:
            refs = {vn: reference_move(name, move, vn, levels, newton, log=log) for vn in variants}
            ref_s = refs.get("scurve_standard")
            fs = figures_of(ref_s, machine) if ref_s is not None else None
            for vn in variants:
                if refs[vn] is None:
                    continue
                fast = fast_move(name, move, vn, fast_settings)
                fr, ff = figures_of(refs[vn], machine), figures_of(fast, machine)
                log(f"{name}/{move}/{vn}: the traces up to 10 ms before the planned end, largest |fast - reference| in % of "
                    "the reference's peak: " + ", ".join(
                        f"{ax} {100 * trace_deviation(refs[vn], fast, ax):.3f}" for ax in ("Y", "A"))
                    + f"; of the WCP's dynamic deviation (y, z) {1e9 * wcp_trace_deviation(refs[vn], fast):.1f} nm")
                for _, _, label in FIGURES:
                    allowance = 0.002 * fs[label] if fs is not None else 0.0
                    dev = ff[label] - fr[label]
                    scale = max(abs(fr[label]), 1e-300)
                    rows.append({"machine": name, "move": move, "variant": vn, "figure": label,
                                 "reference": fr[label], "fast": ff[label], "deviation_pct": 100 * dev / scale,
                                 "allowance_pct": 100 * allowance / scale,
                                 "within": abs(dev) <= max(0.02 * abs(fr[label]), allowance),
                                 "cpu_fast": fast.cpu_time})
    return rows


def trace_deviation(ref, fast, axis: str, before_end: float = 0.01) -> float:
    """The largest difference of the fast engine's following error of ``axis`` from the
    reference's up to ``before_end`` seconds before the planned end of the move (``t_E``: while
    the axes still move), over the reference's peak."""
    er = ref.actual[axis] - ref.reference[axis]
    ef = fast.actual[axis] - fast.reference[axis]
    n = min(er.size, ef.size)
    before = ref.t[:n] <= ref.t_E - before_end
    return float(np.max(np.abs(er[:n] - ef[:n])[before]) / np.max(np.abs(er)))


def wcp_trace_deviation(ref, fast, before_end: float = 0.01) -> float:
    """The largest length of the difference of the fast engine's WCP dynamic deviation vector
    (global y, z: the deviation from the nominal path less the static one) from the reference's,
    up to ``before_end`` seconds before the planned end of the move, m."""
    n = min(ref.t.size, fast.t.size)
    d = (fast.wcp_error - fast.wcp_static)[:n] - (ref.wcp_error - ref.wcp_static)[:n]
    before = ref.t[:n] <= ref.t_E - before_end
    return float(np.max(np.hypot(d[before, 0], d[before, 1])))


def print_table(rows) -> None:
    head = f"{'machine':9s} {'move':8s} {'variant':16s} " + " ".join(f"{lab:>12s}" for _, _, lab in FIGURES)
    print(head)
    keys = list(dict.fromkeys((r["machine"], r["move"], r["variant"]) for r in rows))
    for k in keys:
        cells = {r["figure"]: r for r in rows if (r["machine"], r["move"], r["variant"]) == k}
        line = f"{k[0]:9s} {k[1]:8s} {k[2]:16s} "
        for _, _, lab in FIGURES:
            r = cells.get(lab)
            if r is None:
                line += f"{'-':>12s} "
                continue
            mark = "" if r["within"] else "!"
            line += f"{r['deviation_pct']:+11.2f}{mark:1s} "
        print(line)
    n_out = sum(not r["within"] for r in rows)
    print(f"{len(rows)} figures, {n_out} outside 2 % (or 0.2 % of the s-curve's figure); "
          "deviation in % of the reference's figure, ! outside")


def cmd_table(args) -> None:
    load0 = os.getloadavg()
    rows = deviation_rows(args.machines.split(","), args.moves.split(","), args.variants.split(","),
                          [int(v) for v in args.substeps.split(",")], args.newton,
                          fast_settings=_fast_settings(args.fast_settings))
    print_table(rows)
    write_rows(Path(args.out), "table", rows, {"load": {"start": load0, "end": os.getloadavg()}})


def _fast_settings(text: str | None) -> dict | None:
    """``--fast-settings``: a JSON object of :class:`~feeddrive.simulation.fast.settings.FastSettings` fields."""
    import json
    from dataclasses import fields

    from feeddrive.simulation.fast.settings import FastSettings

    if not text:
        return None
    try:
        value = json.loads(text)
    except ValueError as exc:
        raise SystemExit(f"--fast-settings: expected a JSON object, got {text!r} ({exc})") from None
    known = {f.name for f in fields(FastSettings)}
    if not isinstance(value, dict) or set(value) - known:
        raise SystemExit(f"--fast-settings: expected a JSON object of the fields {sorted(known)}, got {text!r}")
    return value
#: the estimate's column of a figure's metric field
_EST_KEY = {"peak_following_error": "peak", "rms_following_error": "rms", "residual_amplitude": "residual"}


def estimates_of(run, machine) -> tuple[dict, dict]:
    """The fast engine's estimated error of each figure of ``run`` (:data:`FIGURES`; signed, SI)
    and whether it is flagged."""
    from feeddrive.analysis.metrics import tolerance_for

    rows = run.metrics(machine, {"Y": tolerance_for("Y"), "A": tolerance_for("A")}, axes=("Y", "A", "WCP_dynamic"))
    by = {r["axis"]: r for r in rows}
    est = {label: float(by[ax][f"estimated_error_{_EST_KEY[fld]}"]) for ax, fld, label in FIGURES}
    flag = {label: fld in by[ax]["error_flag"].split(";") for ax, fld, label in FIGURES}
    return est, flag


def _perturbed(kind: str):
    """The plant tables of a candidate estimate (``cmd_estimate --candidates``): the Coulomb
    thresholds of the friction channels 1e-3 up (``friction``), the sampled matrices ``Phi - I``,
    ``Gamma`` scaled by 1 + the largest cell error of the validity check (``model``, set per
    machine), the blend and velocity-quadratic renewal every 4 steps (``update4``)."""
    from feeddrive.simulation.fast.kernel import CHANNEL_FRICTION

    def plant(t, eps=None):
        if kind == "friction":
            par = t.CH_par.copy()
            par[t.CH_kind == CHANNEL_FRICTION, 0] *= 1.0 + 1e-3
            return t._replace(CH_par=par)
        if kind == "update4":
            return t._replace(update_every=4)
        eye = np.eye(t.PHI.shape[1])
        return t._replace(PHI=np.ascontiguousarray(eye + (t.PHI - eye) * (1 + eps)),
                          GU=np.ascontiguousarray(t.GU * (1 + eps)), GF=np.ascontiguousarray(t.GF * (1 + eps)))
    return plant


@contextlib.contextmanager
def plant_changed(kind: str):
    """Every fast-engine run inside with the plant tables of candidate ``kind`` (:func:`_perturbed`)."""
    from feeddrive.simulation.fast.engine import FastMachine

    original = FastMachine.simulate
    change = _perturbed(kind)

    def simulate(self, bank, t_end, start=None, backlash=None, output_step=None, plant=None):
        eps = max(self.validity["cell_error"])
        return original(self, bank, t_end, start=start, backlash=backlash, output_step=output_step,
                        plant=lambda t: change(t, eps))
    FastMachine.simulate = simulate
    try:
        yield
    finally:
        FastMachine.simulate = original


#: the candidate estimates beside the chosen one (``estimate --candidates``)
CANDIDATES = ("friction", "model", "update4")


def score(rows, key: str) -> dict:
    """The three shares of an estimate column ``key`` of the ``estimate`` rows: of the figures whose
    true deviation exceeds 0.5 % of the reference, the share whose estimate is 0.5-2x of it; of the
    figures within the tolerance, the share flagged; and the counts."""
    big = [r for r in rows if abs(r["deviation_pct"]) > 0.5]
    hit = [r for r in big if 0.5 <= abs(r[key]) / abs(r["deviation"]) <= 2.0]
    inside = [r for r in rows if r["within"]]
    flag = key.replace("estimate", "flag")
    flagged = [r for r in inside if r[flag]]
    return {"above_0.5pct": len(big), "estimate_in_0.5_2x": len(hit), "share_in_0.5_2x": len(hit) / max(len(big), 1),
            "within": len(inside), "flagged_within": len(flagged), "share_flagged_within": len(flagged) / max(len(inside), 1)}


def cmd_estimate(args) -> None:
    """The fast engine's error estimate against the true deviation (module docstring)."""
    from feeddrive.simulation.moves.estimate import ALLOWANCE_SHARE, ErrorEstimate

    load0, c_all = os.getloadavg(), time.process_time()
    tol = float(args.tolerance)
    rows, costs = [], []
    for name in args.machines.split(","):
        machine = machine_of(name)
        for move in args.moves.split(","):
            refs = {vn: reference_move(name, move, vn, log=print) for vn in VARIANTS}
            if any(r is None for r in refs.values()):
                continue
            fast_move(name, move, "scurve_standard")            # the identification, out of the timing
            s_fast = figures_of(fast_move(name, move, "scurve_standard"), machine)
            s_ref = figures_of(refs["scurve_standard"], machine)
            allowance = {(ax, fld): ALLOWANCE_SHARE * s_fast[label] for ax, fld, label in FIGURES}
            for vn in VARIANTS:
                t_off, t_mark = {}, {}
                fast_move(name, move, vn, error_estimate=ErrorEstimate("mark", tol, allowance), timing=t_mark)
                run = fast_move(name, move, vn, error_estimate=ErrorEstimate("mark", tol, allowance), timing=t_mark)
                plain = fast_move(name, move, vn, timing=t_off)
                costs.append({"case": f"{name}/{move}/{vn}", "cpu_off": t_off["cpu"], "cpu_mark": t_mark["cpu"],
                              "loop": plain.cpu_time})
                fr, ff = figures_of(refs[vn], machine), figures_of(run, machine)
                est, flag = estimates_of(run, machine)
                cand = {}
                for kind in (CANDIDATES if args.candidates else ()):
                    with plant_changed(kind):
                        fc = figures_of(fast_move(name, move, vn), machine)
                    cand[kind] = {k: abs(fc[k] - ff[k]) for k in ff}
                for _, _, label in FIGURES:
                    dev = ff[label] - fr[label]
                    lim = max(tol * abs(ff[label]), ALLOWANCE_SHARE * s_fast[label])
                    row = {"machine": name, "move": move, "variant": vn, "figure": label, "reference": fr[label],
                           "fast": ff[label], "deviation": dev, "deviation_pct": 100 * dev / abs(fr[label]),
                           "estimate": est[label], "estimate_pct": 100 * est[label] / abs(fr[label]),
                           "ratio": est[label] / dev if dev else math.inf, "flag": flag[label],
                           "within": abs(dev) <= max(0.02 * abs(fr[label]), ALLOWANCE_SHARE * abs(s_ref[label]))}
                    for kind, c in cand.items():
                        row[f"estimate_{kind}"] = c[label]
                        row[f"flag_{kind}"] = c[label] > lim
                    rows.append(row)
                    print(f"{name:9s} {move:7s} {vn:16s} {label:13s} true {row['deviation_pct']:+8.3f} % estimate "
                          f"{row['estimate_pct']:+8.3f} % ratio {row['ratio']:+7.2f} {'FLAG' if flag[label] else '    '}"
                          f"{'' if row['within'] else ' (outside tolerance)'}", flush=True)
    summary = {"estimate": score(rows, "estimate")}
    for kind in (CANDIDATES if args.candidates else ()):
        summary[kind] = score(rows, f"estimate_{kind}")
    late = costs[1:] if len(costs) > 1 else costs
    share = [(c["cpu_mark"] - c["cpu_off"]) / c["cpu_off"] for c in late]
    share_loop = [(c["cpu_mark"] - c["cpu_off"]) / c["loop"] for c in late]
    summary["cost"] = {"median_share_of_case": float(np.median(share)), "max_share_of_case": float(np.max(share)),
                       "median_share_of_loop": float(np.median(share_loop)), "cases": costs}
    for k, v in summary.items():
        if k != "cost":
            print(f"{k:9s}: {v['estimate_in_0.5_2x']}/{v['above_0.5pct']} figures above 0.5 % with the estimate in "
                  f"0.5-2x ({100 * v['share_in_0.5_2x']:.0f} %); {v['flagged_within']}/{v['within']} figures within "
                  f"tolerance flagged ({100 * v['share_flagged_within']:.1f} %)")
    c = summary["cost"]
    print(f"cost of the estimate: median {100 * c['median_share_of_case']:.0f} % (max {100 * c['max_share_of_case']:.0f} %) "
          f"of a case's simulate_move CPU, {100 * c['median_share_of_loop']:.0f} % of its compiled loop; "
          f"CPU {time.process_time() - c_all:.0f} s, load {load0[0]:.2f} -> {os.getloadavg()[0]:.2f}")
    if int(args.study_cost) > 0:
        summary["study_cost"] = study_cost(int(args.study_cost))
    write_rows(Path(args.out), "estimate", rows, {"summary": summary, "load": {"start": load0, "end": os.getloadavg()}})


def study_cost(repeat: int) -> dict:
    """CPU of the positioning study of ``feeddrive move --engine fast --model flexible`` (the
    default move, three scenarios x three variants, no files) without and with the error
    estimate, ``repeat`` times each in turn after one of each (identification, tables, compiled
    loop): the medians and the estimate's share."""
    from feeddrive.studies.positioning import run_positioning_study

    machine = machine_of("reference")

    def study(mode):
        c0 = time.process_time()
        run_positioning_study(machine, None, model="flexible", engine="fast", figure=False, error_estimate=mode)
        return time.process_time() - c0
    study("mark"), study("off")
    got = {"off": [], "mark": []}
    for _ in range(repeat):
        for mode in got:
            got[mode].append(study(mode))
    off, mark = float(np.median(got["off"])), float(np.median(got["mark"]))
    print(f"feeddrive move --engine fast --model flexible (default move, 9 runs), median of {repeat}: CPU "
          f"{off:.2f} s without the estimate, {mark:.2f} s with it (+{100 * (mark - off) / off:.0f} %), "
          f"load {os.getloadavg()[0]:.2f}", flush=True)
    return {"off": got["off"], "mark": got["mark"], "share": (mark - off) / off}


def write_rows(out: Path, name: str, rows, extra: dict) -> None:
    """``rows`` (dicts of one set of keys) to ``out/<name>.csv`` and, with ``extra``, ``out/<name>.json``."""
    out.mkdir(parents=True, exist_ok=True)
    with open(out / f"{name}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    atomic_write_json(out / f"{name}.json", {"rows": rows, **extra})


def cmd_newton(args) -> None:
    """One move's figures with modified and with full Newton (same step): the references' solver."""
    machine = machine_of(args.machine)
    for vn in args.variants.split(","):
        got = {}
        for newton in ("modified", "full"):
            run = reference_move(args.machine, args.move, vn, (int(args.substeps),), newton, compute=True,
                                 log=lambda s: print(s, flush=True))
            got[newton] = figures_of(run, machine)
        print(f"{args.machine}/{args.move}/{vn}, m = {args.substeps}: modified - full Newton, % of full: " + ", ".join(
            f"{k} {100 * (got['modified'][k] - got['full'][k]) / got['full'][k]:+.3f}" for k in got["full"]), flush=True)


#: the figures of the pose sweep (labels of :data:`FIGURES`)
POSE_FIGURES = ("Y residual", "A residual", "Y peak", "A peak")


def cmd_poses(args) -> None:
    """Gains of the compensated variants over the s-curve at every start pose (module docstring)."""
    from feeddrive.config.pose import Pose
    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.simulation.moves import FEEDFORWARD_VARIANTS, plan_moves, simulate_move

    load0, c0 = os.getloadavg(), time.process_time()
    machine = machine_of(args.machine)
    compensated = [v for v in args.variants.split(",") if v != "scurve_standard"]
    rows = []
    for y0 in (float(v) for v in args.ys.split(",")):
        for a0 in np.arange(0.0, 360.0 - 1e-9, float(args.a_step)):
            pose = Pose(y=y0, a_deg=float(a0))
            plan = plan_moves(machine, (y0, y0 + 0.1), (math.radians(a0), math.radians(a0 + 30.0)), t_pre=T_PRE)
            model = build_machine(machine, pose, model="flexible")
            fig = {}
            for vn in ("scurve_standard", *compensated):
                run = simulate_move(machine, model, plan, "joint", FEEDFORWARD_VARIANTS[vn], t_settle=T_SETTLE,
                                    sample_time=SAMPLE_TIME, axis_centre=model.rest_axis_centre, engine="fast")
                fig[vn] = figures_of(run, machine)
            for vn in compensated:
                row = {"Y": y0, "A_deg": float(a0), "variant": vn}
                row.update({f"gain {k}": fig["scurve_standard"][k] / max(fig[vn][k], 1e-300) for k in POSE_FIGURES})
                rows.append(row)
            print(f"Y {y0:.2f} A {a0:5.0f}: " + "; ".join(
                f"{r['variant']} " + " ".join(f"{r[f'gain {k}']:.3g}" for k in POSE_FIGURES)
                for r in rows[-len(compensated):]), flush=True)
    summary = {vn: {k: min(r[f"gain {k}"] for r in rows if r["variant"] == vn) for k in POSE_FIGURES}
               for vn in compensated}
    for vn, m in summary.items():
        print(f"{vn}: minimum gain over {len(rows) // len(compensated)} poses: "
              + ", ".join(f"{k} {v:.3g}x" for k, v in m.items()))
    cpu = time.process_time() - c0
    print(f"CPU {cpu:.0f} s, load {load0[0]:.2f} -> {os.getloadavg()[0]:.2f}")
    write_rows(Path(args.out), "poses", rows, {"minimum_gain": summary, "cpu": cpu,
                                               "load": {"start": load0, "end": os.getloadavg()}})


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name in ("reference", "table"):
        p = sub.add_parser(name)
        p.add_argument("--machines", default=",".join(MACHINES))
        p.add_argument("--moves", default=",".join(MOVES))
        p.add_argument("--variants", default=",".join(VARIANTS))
        p.add_argument("--substeps", default="1,2", help="mechanics steps per current cycle of the levels")
        p.add_argument("--newton", default="full", choices=tuple(NEWTON))
        if name == "table":
            p.add_argument("--out", default=str(OUT))
            p.add_argument("--fast-settings", default=None,
                           help='the fast engine\'s settings as JSON, e.g. \'{"rigid_quadratic": false}\'')
    p = sub.add_parser("estimate")
    p.add_argument("--machines", default=",".join(MACHINES))
    p.add_argument("--moves", default=",".join(MOVES))
    p.add_argument("--tolerance", default="0.02", help="the estimate's tolerance, share of the figure")
    p.add_argument("--candidates", action="store_true", help="also the candidate estimates of CANDIDATES")
    p.add_argument("--study-cost", default="0", metavar="N",
                   help="also the CPU of feeddrive move's study without and with the estimate, N times each")
    p.add_argument("--out", default=str(OUT))
    p = sub.add_parser("newton")
    p.add_argument("--machine", default="reference")
    p.add_argument("--move", default="default")
    p.add_argument("--variants", default="poly_exact")
    p.add_argument("--substeps", default="2")
    p = sub.add_parser("poses")
    p.add_argument("--machine", default="reference")
    p.add_argument("--ys", default="0,0.2,0.4,0.6", help="start Y of the poses, m")
    p.add_argument("--a-step", default="20", help="step of the start A, deg")
    p.add_argument("--variants", default=",".join(VARIANTS))
    p.add_argument("--out", default=str(OUT))
    args = ap.parse_args(argv)
    {"reference": cmd_reference, "table": cmd_table, "newton": cmd_newton, "poses": cmd_poses,
     "estimate": cmd_estimate}[args.cmd](args)


if __name__ == "__main__":
    main()
