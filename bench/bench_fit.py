"""Model updating on synthetic machines: the identical twin, plain Levenberg-Marquardt against
the band continuation, the model-structure error, an undetermined parameter.

Plain script, prints its tables (CPU times by ``time.process_time`` of this process; the load by
``os.getloadavg``):

    python bench/bench_fit.py twin --model rigid|flexible [--noise DB,DEG] [--method simulated|linearised]
    python bench/bench_fit.py lm
    python bench/bench_fit.py structure
    python bench/bench_fit.py undetermined
    python bench/bench_fit.py commissioning [--out DIR] [--figure docs/commissioning_fit.png]
    python bench/bench_fit.py jacobian --model rigid|flexible [--n-bits N]

``twin``: the reference machine with five keys off by 10-50 % (:data:`TRUTH`) is measured with
the simulated NC measurement (the controller bank on the Exudyn machine of the model; PRBS,
H1 / indirect estimate; Y and A, plant and closed
speed loop, two poses, offset speeds 0.01 m/s and 0.1 rad/s so that the measured axis slides),
seeded noise of 0.2 dB / 1.5 deg added to every line, and fitted from the reference machine:
true, start, fitted, 95 % interval and error per key, the CPU time of the fit, whether the
identifiability analysis calls every key determined. ``--method linearised``: the measurements
are the model's own linearised FRFs (no estimate, no noise unless ``--noise``): the solver's
convergence alone.

``lm``: from starts 50 % off (the truth twice the start, or half of it), plain
Levenberg-Marquardt (``scipy.optimize.least_squares(method="lm")``) against the fit's band
continuation with multi-start, on linearised twin measurements: the error per key and the cost.

``structure [--band LO,HI]``: measurements of the flexible model (linearised, with noise) fitted
with the rigid model: the residual per measurement before and after and which keys absorb the
difference (their change from the true values, which the flexible machine has).

``undetermined``: the A measurements at one pose on a band up to 30 Hz, fitting the bridge
inertia and the A motors' inertia: below the first drive-train resonance only their sum (at the
motor) counts, and the identifiability analysis names the pair; on the whole band both are
determined.

``jacobian``: the cost of one Jacobian of the twin's objective (the eight measurements, five
keys, the start machine, linearised measurements) both ways in one run: finite differences
(forward, the residuals at the point known, one model evaluation per key) and matrix derivatives
(:mod:`feeddrive.fitting.matrix_sensitivity`, finite differences for the keys they refuse), CPU
time per column each way (the least of three interleaved timings), and each column's deviation
from Richardson-extrapolated central differences (from the steps h and 2 h for h = 1e-4, 1e-3,
4e-3; per column of the two neighbouring h that agree best the larger, their distance the
reference's own error).

``commissioning``: the worked case of ``docs/commissioning.md``: the as-built machine
(:data:`AS_BUILT`, flexible model) measured with the simulated NC measurement and noise, the set
file written, ``feeddrive fit`` with the rigid model and then with the flexible one, ``feeddrive
check`` on each ``fitted.toml``, and ``feeddrive move`` (Fig. 5, joint move :data:`MOVE`,
flexible model) on the as-built machine with the feedforward the NC was commissioned with (the
designer's design model as its ``[lumped]`` overrides) and with the one derived from the fitted
machine, on the designer's machine, on the fitted machine, and on the fitted machine with the
NC's feedforward (:func:`predict`); the table of ``docs/commissioning.md`` is printed last.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np

#: the perturbed machine of the twin: key -> factor on the reference machine's value
TRUTH = {"a_axis.gear_stiffness": 1.3, "bridge.inertia": 0.8, "y_axis.screw.nut_stiffness": 1.4,
         "slide.mass": 1.15, "a_axis.gear_damping": 0.55}
#: the poses of the twin
POSES = ((0.2, 0.0), (0.6, 60.0))
#: the offset speeds of the measured axis, load side (m/s, rad/s)
OFFSET = {"Y": 0.01, "A": 0.1}


def _load() -> str:
    return "load %.2f %.2f %.2f" % os.getloadavg()


def _plan(axes=("Y", "A"), kinds=("plant", "speed_closed"), band=(5.0, 2000.0)):
    import feeddrive as fd

    return [dict(axis=a, kind=k, pose=fd.Pose(y=y, a_deg=ad), offset_speed=OFFSET[a], band=band)
            for (y, ad) in POSES for a in axes for k in kinds]


def _truth(machine, factors=TRUTH):
    from feeddrive.fitting.parameters import machine_value

    return {k: machine_value(machine, k) * f for k, f in factors.items()}


def _table(res, truth):
    print(f"| key | true | start | fitted | 95 % interval | error | determined |")
    print("|---|---|---|---|---|---|---|")
    worst = 0.0
    for p in res.parameters:
        err = p.value / truth[p.key] - 1.0
        worst = max(worst, abs(err))
        print(f"| {p.key} | {truth[p.key]:.5g} | {p.start:.5g} | {p.value:.5g} | [{p.ci95[0]:.5g}, {p.ci95[1]:.5g}] | "
              f"{100 * err:+.3f} % | {'yes' if p.determined else 'no'} |")
    return worst


def twin(model: str, method: str, noise: tuple, n_bits: int) -> int:
    import feeddrive as fd
    from feeddrive.fitting.synthetic import synthesize
    from feeddrive.studies.frf.measurement import MeasurementSettings

    m = fd.load_machine("reference")
    truth = _truth(m)
    mt = m.with_values(truth)
    engine = "exudyn"
    st = MeasurementSettings(n_bits=n_bits, engine=engine)
    t0 = time.process_time()
    ms = synthesize(mt, _plan(), model=model, method=method, settings=st, noise_db=noise[0], noise_deg=noise[1],
                    seed=1)
    t_meas = time.process_time() - t0
    print(f"# twin, {model} model: {len(ms)} measurements ({method}"
          f"{', engine ' + engine if method == 'simulated' else ''}, noise {noise[0]:g} dB / {noise[1]:g} deg, "
          f"{sum(x.data.f.size for x in ms)} lines) in {t_meas:.1f} s CPU; {_load()}")
    res = fd.fit(m, ms, parameters=list(truth), model=model, progress=True)
    worst = _table(res, truth)
    print(f"\nfit: {res.cpu_seconds:.1f} s CPU ({res.wall_seconds:.1f} s wall), {res.n_evaluations} model evaluations, "
          f"largest error {100 * worst:.3f} %, all determined: {res.identifiability.all_determined}; {_load()}")
    # the residual at the true keys: what the measurement itself (estimate, noise, the nonlinear
    # machine) leaves against the model, the floor the fit cannot go below
    from feeddrive.fitting.objective import residual_db

    at_truth = res.start_machine.with_values(truth)
    from feeddrive.fitting.model import MeasurementModel

    H_true = MeasurementModel(res.measurements, res.freqs, model).responses(at_truth)
    for label, b, a, Ht, Hm in zip(res.labels, res.residual_start, res.residual_fit, H_true, res.measured):
        t = residual_db(Ht, Hm)
        print(f"  residual {label}: {b['magnitude_rms_db']:.2f} -> {a['magnitude_rms_db']:.3f} dB rms, "
              f"{b['phase_rms_deg']:.1f} -> {a['phase_rms_deg']:.2f} deg rms (at the true keys: "
              f"{t['magnitude_rms_db']:.3f} dB, {t['phase_rms_deg']:.2f} deg)")
    return 0


def lm_comparison() -> int:
    import feeddrive as fd
    from feeddrive.fitting import SolverSettings
    from feeddrive.fitting.synthetic import synthesize
    from feeddrive.studies.frf.measurement import MeasurementSettings

    m = fd.load_machine("reference")
    print(f"# plain Levenberg-Marquardt against the band continuation, linearised twin measurements, "
          f"rigid model; {_load()}")
    print("| start (truth / start per key) | solver | largest error | cost | CPU s |")
    print("|---|---|---|---|---|")
    for factors in ((2.0, 2.0, 2.0, 2.0, 2.0), (0.5, 2.0, 0.5, 2.0, 2.0), (0.5, 0.5, 0.5, 0.5, 0.5),
                    (2.0, 0.5, 2.0, 0.5, 0.5)):
        truth = _truth(m, dict(zip(TRUTH, factors)))
        ms = synthesize(m.with_values(truth), _plan(), method="linearised", settings=MeasurementSettings(n_bits=9))
        for strategy in ("lm", "continuation"):
            t0 = time.process_time()
            res = fd.fit(m, ms, parameters=list(truth), solver=SolverSettings(strategy=strategy))
            worst = max(abs(p.value / truth[p.key] - 1.0) for p in res.parameters)
            cost = res.stages[-1]["cost"]
            print(f"| {', '.join(f'{f:g}' for f in factors)} | {strategy} | {100 * worst:.3g} % | {cost:.3g} | "
                  f"{time.process_time() - t0:.1f} |")
    return 0


def structure(band=(5.0, 2000.0)) -> int:
    import feeddrive as fd
    from feeddrive.fitting.synthetic import synthesize
    from feeddrive.studies.frf.measurement import MeasurementSettings

    m = fd.load_machine("reference")
    truth = _truth(m)
    mt = m.with_values(truth)
    ms = synthesize(mt, _plan(band=band), model="flexible", method="linearised",
                    settings=MeasurementSettings(n_bits=10), noise_db=0.2, noise_deg=1.5, seed=2)
    print(f"# model-structure error: measurements of the flexible model (linearised, noise 0.2 dB / 1.5 deg, "
          f"band {band[0]:g}-{band[1]:g} Hz), fitted with the rigid model; {_load()}")
    res = fd.fit(m, ms, parameters=list(truth), model="rigid", progress=True)
    print("| key | true (flexible machine) | start | fitted (rigid model) | fitted / true | 95 % interval |")
    print("|---|---|---|---|---|---|")
    for p in res.parameters:
        print(f"| {p.key} | {truth[p.key]:.5g} | {p.start:.5g} | {p.value:.5g} | {p.value / truth[p.key]:.3f} | "
              f"[{p.ci95[0]:.5g}, {p.ci95[1]:.5g}] |")
    print("\n| measurement | magnitude rms dB (start -> fitted) | phase rms deg (start -> fitted) | largest dB |")
    print("|---|---|---|---|")
    for label, b, a in zip(res.labels, res.residual_start, res.residual_fit):
        print(f"| {label} | {b['magnitude_rms_db']:.2f} -> {a['magnitude_rms_db']:.2f} | "
              f"{b['phase_rms_deg']:.1f} -> {a['phase_rms_deg']:.1f} | {a['magnitude_max_db']:.2f} |")
    print(f"\nfit: {res.cpu_seconds:.1f} s CPU; {_load()}")
    return 0


def undetermined() -> int:
    import feeddrive as fd
    from feeddrive.fitting.synthetic import synthesize
    from feeddrive.studies.frf.measurement import MeasurementSettings

    m = fd.load_machine("reference")
    truth = _truth(m, {"bridge.inertia": 0.9, "axes.A.motor.inertia": 1.2})
    for band in ((5.0, 30.0), (5.0, 2000.0)):
        plan = [dict(p, band=band) for p in _plan(axes=("A",)) if p["pose"].y == POSES[0][0]]
        ms = synthesize(m.with_values(truth), plan, method="linearised", settings=MeasurementSettings(n_bits=10),
                        noise_db=0.2, noise_deg=1.5, seed=3)
        res = fd.fit(m, ms, parameters=list(truth))
        print(f"# identifiability: A plant and closed speed loop at one pose, band {band[0]:g}-{band[1]:g} Hz, "
              f"bridge inertia and A motor inertia; {_load()}")
        _table(res, truth)
        print(f"correlation {res.identifiability.correlation[0, 1]:+.3f}")
        for s in res.identifiability.sentences or ["(none: every key determined)"]:
            print(f"- {s}")
        print()
    return 0


def jacobian_cost(model: str, n_bits: int) -> int:
    import feeddrive as fd
    from feeddrive.fitting.objective import Objective
    from feeddrive.fitting.parameters import parameter_space
    from feeddrive.fitting.sensitivity import jacobian, matrix_sensitivity
    from feeddrive.fitting.synthetic import synthesize
    from feeddrive.studies.frf.measurement import MeasurementSettings

    m = fd.load_machine("reference")
    truth = _truth(m)
    ms = synthesize(m.with_values(truth), _plan(), model=model, method="linearised",
                    settings=MeasurementSettings(n_bits=n_bits))
    obj = Objective(ms, parameter_space(m, list(truth)), m, model)
    x = np.zeros(len(truth))
    r0 = obj.residuals(x)
    print(f"# one Jacobian, {model} model: {len(ms)} measurements, {sum(f.size for f in obj.f)} lines, "
          f"{len(truth)} keys; {_load()}")

    def timed(method):
        obj.residuals(x)            # the solver asks for a Jacobian where it has just evaluated
        t0 = time.process_time()
        J = jacobian(obj, x, r0, method=method)
        return J, time.process_time() - t0

    ms_ = matrix_sensitivity(obj)
    _, t_first = timed("auto")      # finds the object parameters each key changes (kept for the fit)
    t_fd, t_mx = [], []
    for _ in range(REPEATS):        # interleaved, the least of each: the load of a shared machine varies
        J_fd, t = timed("differences")
        t_fd.append(t)
        J_mx, t = timed("auto")
        t_mx.append(t)
    t_fd, t_mx = min(t_fd), min(t_mx)
    n_mx = len(truth) - len(ms_.refused)
    # the reference: Richardson-extrapolated central differences R(h) from the steps h and 2 h; per
    # column, of the two neighbouring h that agree best the larger (truncation grows with the step,
    # the static solution's noise over the step as it shrinks), their distance its own error
    steps = (1e-4, 1e-3, 4e-3)
    Jc = {h: jacobian(obj, x, step=h, central=True) for h in (1e-4, 2e-4, 1e-3, 2e-3, 4e-3, 8e-3)}
    R = [(4.0 * Jc[h] - Jc[2 * h]) / 3.0 for h in steps]
    print("| key | way | deviation from central differences | forward differences' | the reference's own |")
    print("|---|---|---|---|---|")
    for j, key in enumerate(truth):
        spread = [np.linalg.norm(R[i + 1][:, j] - R[i][:, j]) for i in range(len(steps) - 1)]
        k = int(np.argmin(spread))
        ref = R[k + 1][:, j]
        n = np.linalg.norm(ref)
        way = "finite differences" if key in ms_.refused else "matrix derivatives"
        print(f"| {key} | {way} | {np.linalg.norm(J_mx[:, j] - ref) / n:.1e} | "
              f"{np.linalg.norm(J_fd[:, j] - ref) / n:.1e} | {spread[k] / n:.1e} (steps {steps[k + 1]:g}, "
              f"{2 * steps[k + 1]:g}) |")
    for key, why in ms_.refused.items():
        print(f"refused: {key}: {why}")
    per_fd = t_fd / len(truth)
    per_mx = (t_mx - per_fd * (len(truth) - n_mx)) / max(n_mx, 1)
    print(f"\nfinite differences: {t_fd:.2f} s CPU ({per_fd:.3f} s per column); matrix derivatives for {n_mx} "
          f"columns, the rest by differences: {t_mx:.2f} s CPU ({per_mx:.3f} s per matrix column; the first "
          f"Jacobian, which also finds the keys' object parameters: {t_first:.2f} s); ratio {t_fd / t_mx:.2f} for "
          f"the Jacobian, {per_fd / per_mx:.2f} per column (the least of {REPEATS} interleaved timings each); "
          f"{_load()}")
    return 0


#: timings of each way in :func:`jacobian_cost`
REPEATS = 3


#: the machine as built in the commissioning case: key -> factor on the reference machine's value
AS_BUILT = {"a_axis.gear_stiffness": 0.75, "y_axis.screw.nut_stiffness": 0.8, "bridge.inertia": 1.12,
            "a_axis.gear_damping": 1.5, "slide.mass": 1.06}


def _feeddrive(*args) -> tuple[int, str]:
    """``feeddrive ARGS`` in this process: the exit code and what it printed."""
    import contextlib
    import io

    from feeddrive.cli.main import main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main([str(a) for a in args])
    return code, buf.getvalue()


def _parameter_rows(fit_json, truth):
    res = json.loads(fit_json.read_text())
    print("| key | designer's value | as built | fitted | fitted / as built | 95 % interval | determined |")
    print("|---|---|---|---|---|---|---|")
    for k, p in res["parameters"].items():
        print(f"| {k} | {p['start']:.4g} | {truth[k]:.4g} | {p['value']:.4g} | {p['value'] / truth[k]:.3f} | "
              f"[{p['ci95'][0]:.4g}, {p['ci95'][1]:.4g}] | {'yes' if p['determined'] else 'no'} |")
    print("\n| measurement | magnitude rms dB (start -> fitted) | phase rms deg (start -> fitted) |")
    print("|---|---|---|")
    for k, r in res["residual_db"].items():
        print(f"| {k} | {r['before']['magnitude_rms_db']:.2f} -> {r['after']['magnitude_rms_db']:.2f} | "
              f"{r['before']['phase_rms_deg']:.1f} -> {r['after']['phase_rms_deg']:.1f} |")
    print(f"\nfit: {res['cpu_seconds']:.0f} s CPU")


def commissioning(out: str, figure: str | None = None) -> int:
    """The worked case of docs/commissioning.md: measure, fit (rigid, then flexible), check, predict Fig. 5."""
    from pathlib import Path

    import feeddrive as fd
    from feeddrive.fitting import write_measurement_set
    from feeddrive.fitting.synthetic import synthesize
    from feeddrive.studies.frf.measurement import MeasurementSettings

    out = Path(out)
    m = fd.load_machine("reference")
    truth = _truth(m, AS_BUILT)
    as_built = m.with_values(truth)
    fd.save_machine(as_built, out / "as_built.toml")
    print(f"# commissioning case -> {out}; {_load()}")
    t0 = time.process_time()
    ms = synthesize(as_built, _plan(), model="flexible", method="simulated", settings=MeasurementSettings(),
                    noise_db=0.2, noise_deg=1.5, seed=4)
    set_file = write_measurement_set(out / "measured" / "set.toml", ms)
    print(f"measure: {len(ms)} simulated NC measurements of the flexible as-built machine (Exudyn engine, PRBS 11 "
          f"bits, offset speeds {OFFSET['Y']:g} m/s, {OFFSET['A']:g} rad/s, noise 0.2 dB / 1.5 deg) in "
          f"{time.process_time() - t0:.0f} s CPU -> {set_file}\n")
    keys = ",".join(AS_BUILT)
    for model in ("rigid", "flexible"):
        dest = out / f"fit_{model}"
        code, text = _feeddrive("fit", set_file, "--parameters", keys, "--model", model, "--out", dest,
                                "--no-progress")
        print(f"$ feeddrive fit {set_file} --parameters {keys} --model {model} --out {dest}  (exit {code})\n{text}")
        _parameter_rows(dest / "fit.json", truth)
        code, text = _feeddrive("check", dest / "fitted.toml")
        print(f"\n$ feeddrive check {dest / 'fitted.toml'}  (exit {code})\n{text.splitlines()[0]}\n")
    if figure:
        import shutil

        shutil.copyfile(out / "fit_flexible" / "fit_overview.png", figure)
        print(f"figure: {figure} (the flexible fit's fit_overview.png)\n")
    predict(out, m, as_built)
    return 0


#: the move of the prediction (paper Fig. 5, joint scenario): Y and A from, to (m, deg)
MOVE = ((0.0, 0.1), (0.0, 30.0))


def feedforward_of(machine, source, y_pos: float):
    """``machine`` run with the feedforward of ``source``: its ``[lumped]`` table set to the keys
    of ``source``'s derived design model that differ from its own, ``c_N`` at the slide position
    ``y_pos`` (``lumped.c_N_y``: the override holds there), the deliberate model mismatch of a
    machine file (feeddrive.design_model)."""
    own, theirs = machine.derived_lumped(y_pos), source.derived_lumped(y_pos)
    values = {f"lumped.{k}": v for k, v in theirs.items() if k != "g" and v != own[k]}
    if "lumped.c_N" in values:
        values["lumped.c_N_y"] = y_pos
    return machine.with_values(values)


def _fig5(summary: dict) -> dict:
    """``{(axis, feedforward): peak}`` of a move's summary.json: Y um, A arcsec, WCP dynamic um."""
    out = {}
    for r in summary["summary"]["metrics"]:
        scale = {"Y": 1e6, "A": math.degrees(1.0) * 3600.0, "WCP_dynamic": 1e6}.get(r["axis"])
        if scale:
            out[r["axis"], r["feedforward"]] = r["peak_following_error"] * scale
    return out


def predict(out, designer, as_built) -> None:
    """Paper Fig. 5 on the as-built machine with the NC's feedforward (the designer's design model)
    and with the feedforward of the fitted machine, the designer's prediction, and the fitted
    machine's prediction of itself and of the machine as it runs today."""
    import feeddrive as fd
    from feeddrive.design_model import describe

    fitted = fd.load_machine(out / "fit_flexible" / "fitted.toml")
    y_mid = 0.5 * sum(MOVE[0])
    cases = (("as_built_nc", "as built, the NC's feedforward (the designer's design model)",
              feedforward_of(as_built, designer, y_mid)),
             ("as_built_refit", "as built, the feedforward derived from the fitted machine",
              feedforward_of(as_built, fitted, y_mid)),
             ("designer", "the designer's prediction (the designer's machine and feedforward)", designer),
             ("fitted", "the fitted machine's prediction of itself (its own derived feedforward)", fitted),
             ("fitted_nc", "the fitted machine with the NC's feedforward (its prediction of the machine today)",
              feedforward_of(fitted, designer, y_mid)))
    move = ["--model", "flexible", "--scenarios", "joint", "--feedforwards", "scurve_standard,poly_exact",
            "--y-move", f"{MOVE[0][0]:g},{MOVE[0][1]:g}", "--a-move-deg", f"{MOVE[1][0]:g},{MOVE[1][1]:g}",
            "--no-progress"]
    rows = []
    for tag, name, machine in cases:
        path = out / f"{tag}.toml"
        fd.save_machine(machine, path)
        t0 = time.process_time()
        args = ["move", "--machine", path, *move, "--out", out / f"move_{tag}"]
        code, text = _feeddrive(*args)
        print(f"$ feeddrive {' '.join(str(a) for a in args)}  (exit {code}, {time.process_time() - t0:.0f} s CPU)\n"
              f"# {name}; design model: {describe(machine)}\n{text}")
        rows.append((name, _fig5(json.loads((out / f"move_{tag}" / "summary.json").read_text()))))
    print("| machine and feedforward | Y peak error, s-curve / exact ff | A peak error, s-curve / exact ff | "
          "WCP peak dynamic deviation, s-curve / exact ff |")
    print("|---|---|---|---|")
    for name, v in rows:
        cells = [f"{v[a, 'scurve_standard']:.3g} / {v[a, 'poly_exact']:.3g} {unit}"
                 for a, unit in (("Y", "um"), ("A", "arcsec"), ("WCP_dynamic", "um"))]
        print(f"| {name} | " + " | ".join(cells) + " |")
    print(f"\n{_load()}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="bench_fit.py", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command")
    t = sub.add_parser("twin")
    t.add_argument("--model", choices=("rigid", "flexible"), default="rigid")
    t.add_argument("--method", choices=("simulated", "linearised"), default="simulated")
    t.add_argument("--noise", default="0.2,1.5", metavar="DB,DEG")
    t.add_argument("--n-bits", type=int, default=11)
    sub.add_parser("lm")
    st = sub.add_parser("structure")
    st.add_argument("--band", default="5,2000", metavar="LO,HI", help="the measurements' band, Hz")
    sub.add_parser("undetermined")
    jc = sub.add_parser("jacobian")
    jc.add_argument("--model", choices=("rigid", "flexible"), default="rigid")
    jc.add_argument("--n-bits", type=int, default=11)
    c = sub.add_parser("commissioning")
    c.add_argument("--out", default="results/commissioning")
    c.add_argument("--figure", default=None, help="copy the fit's overview figure here (docs/commissioning_fit.png)")
    args = p.parse_args(argv)
    if args.command == "commissioning":
        return commissioning(args.out, args.figure)
    if args.command in (None, "twin"):
        noise = tuple(float(v) for v in getattr(args, "noise", "0.2,1.5").split(","))
        return twin(getattr(args, "model", "rigid"), getattr(args, "method", "simulated"), noise,
                    getattr(args, "n_bits", 11))
    if args.command == "jacobian":
        return jacobian_cost(args.model, args.n_bits)
    if args.command == "structure":
        return structure(tuple(float(v) for v in args.band.split(",")))
    return {"lm": lm_comparison, "undetermined": undetermined}[args.command]()


if __name__ == "__main__":
    sys.exit(main())
