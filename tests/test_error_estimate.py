"""The fast engine's own error estimate of a move's figures (:mod:`feeddrive.simulation.moves.estimate`)
on the coarse test machine, a joint move off the identification's poses (Y 0.2 -> 0.35 m, A 60 ->
100 deg).

What the estimate claims: the error of a figure of the run at the plant step ``h`` against its
limit ``h -> 0`` is 4/3 of its difference from the same run at ``h / 2`` (second order). The check:
the run's actual step error, measured against the same move at 8 substeps (whose own error is
1/64 of the run's at second order, 1/8 at first), for the figures whose step error is above 0.3 %;
within 30 % (the measured order lies between 1.3 and 2 on the Y figures, whose ratio is then
0.8-0.9; 1.0-1.1 on A). The estimate of the run at 2 substeps is a quarter of the run's at 1
(0.20-0.25 measured on A, 0.38-0.44 on Y; within 0.1-0.5). An estimate that did not follow the step (a
constant, a share of the figure) fails both.
"""
from __future__ import annotations

import csv
import json
import math
import sys

sys.exudynFast = True  # noqa: E402 - before the first import of exudyn
import pytest  # noqa: E402

import feeddrive as fd  # noqa: E402
from feeddrive.simulation.moves import METRIC_AXES, plan_moves, simulate_move, variant_of  # noqa: E402
from feeddrive.simulation.moves.estimate import (ALLOWANCE_SHARE, ESTIMATED_METRICS, ErrorEstimate,  # noqa: E402
                                                 ErrorEstimateExceeded, estimate_columns)
from feeddrive.simulation.rest_model import rest_model  # noqa: E402
from feeddrive.simulation.static_path import static_path  # noqa: E402
from feeddrive.studies.positioning import run_positioning_study  # noqa: E402

FAST = {"n_a": 6, "table_step_deg": 4.0}
POSE = fd.Pose(y=0.2, a_deg=60.0)
BANDS = {"Y": 1e-6, "A": math.pi / 648000.0}


@pytest.fixture(scope="module")
def move(coarse_flexible_machine):
    m = coarse_flexible_machine
    plan = plan_moves(m, (0.2, 0.35), (math.radians(60.0), math.radians(100.0)))
    model = rest_model(m, POSE, model="flexible", engine="fast", fast_settings=FAST)
    mv = plan.moves("joint")
    static = static_path(m, model, mv["Y"], mv["A"], engine="fast", simulation={"fast_settings": FAST})

    def run(variant="poly_exact", substeps=1, estimate="off"):
        return simulate_move(m, model, plan, "joint", variant_of(variant), t_settle=0.1, engine="fast",
                             simulation={"fast_settings": {**FAST, "substeps": substeps}}, static=static,
                             error_estimate=estimate)
    return m, run


def _rows(m, run):
    return {r["axis"]: r for r in run.metrics(m, BANDS, METRIC_AXES)}


def test_the_estimate_is_the_step_error_of_the_run(move):
    m, run = move
    est1 = _rows(m, run("poly_exact", 1, "mark"))
    est2 = _rows(m, run("poly_exact", 2, "mark"))
    fine = _rows(m, run("poly_exact", 8))
    checked = []
    for axis in ("Y", "A"):
        for key, metric in ESTIMATED_METRICS.items():
            f1 = est1[axis][metric]
            true = f1 - fine[axis][metric]
            if abs(true) < 3e-3 * abs(f1):
                continue
            e1, e2 = est1[axis][f"estimated_error_{key}"], est2[axis][f"estimated_error_{key}"]
            assert e1 / true == pytest.approx(1.0, abs=0.3), (axis, metric, e1, true)
            assert 0.1 < e2 / e1 < 0.5, (axis, metric, e1, e2)
            checked.append((axis, metric))
    assert {("A", "peak_following_error"), ("A", "rms_following_error"), ("Y", "rms_following_error")} <= set(checked)


def test_the_estimate_is_deterministic_and_off_adds_no_columns(move):
    m, run = move
    a, b = _rows(m, run(estimate="mark")), _rows(m, run(estimate="mark"))
    cols = estimate_columns()
    assert all(a[ax][c] == b[ax][c] for ax in a for c in cols)
    assert a["WCP_static"]["estimated_error_peak"] == 0.0     # the static path is no run's
    off = _rows(m, run())
    assert not set(cols) & set(off["Y"])
    assert all(off[ax][k] == a[ax][k] for ax in off for k in ESTIMATED_METRICS.values())   # the figures as before


def test_refuse_names_the_metric_its_estimate_and_the_tolerance(move):
    m, run = move
    with pytest.raises(ErrorEstimateExceeded, match=r"joint/poly_exact.*axis A: peak_following_error .*estimated "
                                                    r"error .*tolerance"):
        run(estimate=ErrorEstimate("refuse", tolerance=1e-3))
    run(estimate=ErrorEstimate("refuse", tolerance=0.5))     # within a loose tolerance it runs


def test_refine_reports_the_finer_run_with_its_own_estimate(move):
    m, run = move
    refined = run(estimate=ErrorEstimate("refine", tolerance=1e-3, max_substeps=4))
    assert refined.estimate.substeps == 4 and refined.estimate.other_substeps == 2
    plain = _rows(m, run(substeps=4))
    rows = _rows(m, refined)
    assert all(rows[ax][k] == plain[ax][k] for ax in rows for k in ESTIMATED_METRICS.values())
    # the refined run's estimate: a third of its difference from the run at 2 substeps
    half = _rows(m, run(substeps=2))
    assert rows["A"]["estimated_error_peak"] == pytest.approx(
        (plain["A"]["peak_following_error"] - half["A"]["peak_following_error"]) / 3.0, rel=1e-12)
    loose = run(estimate=ErrorEstimate("refine", tolerance=0.5))
    assert loose.estimate.substeps == 1


def test_the_study_marks_the_metrics_above_the_tolerance(coarse_flexible_machine, tmp_path):
    m = coarse_flexible_machine
    tol = 1e-3
    res = run_positioning_study(m, tmp_path, model="flexible", engine="fast", simulation={"fast_settings": FAST},
                                y_move=(0.2, 0.35), a_move_deg=(60.0, 100.0), scenarios=("joint",),
                                feedforwards=("poly_exact", "scurve_standard"), figure=False, error_tolerance=tol)
    with open(tmp_path / "metrics.csv", newline="") as fh:
        rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
    assert set(estimate_columns()) <= set(rows[0])
    assert [r["feedforward"] for r in rows[::len(METRIC_AXES)]] == ["poly_exact", "scurve_standard"]
    scurve = {r["axis"]: r for r in rows if r["feedforward"] == "scurve_standard"}
    n_flagged = 0
    for r in rows:   # the flag is the rule: |estimate| > max(tol |figure|, 0.2 % of the s-curve's figure)
        for key, metric in ESTIMATED_METRICS.items():
            v, e = float(r[metric]), float(r[f"estimated_error_{key}"])
            floor = 0.0 if r["feedforward"] == "scurve_standard" else ALLOWANCE_SHARE * float(scurve[r["axis"]][metric])
            flagged = abs(e) > max(tol * abs(v), floor)
            assert flagged == (metric in r["error_flag"].split(";")), (r["feedforward"], r["axis"], metric)
            n_flagged += flagged
    assert 0 < n_flagged < 3 * len(rows)
    assert "estimated error (%)" in (tmp_path / "metrics.md").read_text()
    report = (tmp_path / "report.md").read_text()
    assert "## Error estimate" in report and len(res.error_lines()) == n_flagged
    assert all(line in report for line in res.error_lines())
    summary = json.loads((tmp_path / "summary.json").read_text())["summary"]
    assert summary["error_estimate"]["mode"] == "mark" and summary["error_estimate"]["tolerance"] == tol


def test_the_command_line_takes_the_estimate_with_the_fast_engine_only(capsys):
    from feeddrive.cli.main import main

    assert main(["move", "--engine", "exudyn", "--error-estimate", "mark"]) == 2
    assert "--engine fast" in capsys.readouterr().err
    assert main(["move", "--engine", "fast", "--error-tolerance", "0"]) == 2
    assert "--error-tolerance" in capsys.readouterr().err


def test_the_estimate_is_the_fast_engines(coarse_flexible_machine):
    with pytest.raises(ValueError, match="fast engine"):
        run_positioning_study(coarse_flexible_machine, None, engine="exudyn", error_estimate="mark")
    with pytest.raises(ValueError, match="error_estimate: expected one of off, mark, refine, refuse"):
        ErrorEstimate("sometimes")
    with pytest.raises(ValueError, match="error_tolerance"):
        ErrorEstimate("mark", tolerance=2.0)
