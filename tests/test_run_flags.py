"""A move that ends off its target or runs at its torque limit is a finding, not a success: its
metric rows carry ``unstable`` / ``saturated`` in ``flags`` and ``feeddrive move`` exits 3.

The case: the Y drives' position gain at its plausibility bound (K_v = 1e4 1/s) on a 10 mm move of
the rigid machine through the sampled linear engine; the loop oscillates, ends millimetres off the
target with the torque at its limit for half of the move. The flags are checked against the
definitions applied to the run's own signals, and the reference machine's moves carry none.
"""
from __future__ import annotations

import numpy as np
import pytest

import feeddrive as fd
from feeddrive.cli.main import main
from feeddrive.simulation.moves.result import AT_LIMIT, SATURATED_SHARE, UNSTABLE_FINAL_SHARE
from feeddrive.studies.positioning import run_positioning_study

MOVE = dict(model="rigid", engine="lti", y_move=(0.0, 0.01), a_move_deg=(0.0, 0.0), scenarios=("y_only",),
            feedforwards=("scurve_standard",), t_settle=0.1, figure=False)


@pytest.fixture(scope="module")
def reference():
    return fd.load_machine("reference")


@pytest.fixture(scope="module")
def stiff(reference):
    return reference.with_values({f"drives.{n}.control.K_v": 1e4 for n in reference.axis_drives("Y")})


def test_a_position_gain_at_its_bound_is_flagged_unstable_and_saturated(stiff):
    res = run_positioning_study(stiff, None, **MOVE)
    row = next(r for r in res.rows if r["axis"] == "Y")
    run = res.runs[("y_only", "scurve_standard")]
    # the definitions, on the run's own signals
    sel = run.t >= run.t_S - 1e-12
    travel = abs(run.reference["Y"][sel][-1] - run.reference["Y"][sel][0])
    final = abs(run.error("Y")[-1])
    assert row["final_error"] == pytest.approx(final, rel=1e-12)
    assert final > UNSTABLE_FINAL_SHARE * travel
    during = sel & (run.t <= run.t_E + 1e-12)
    lim = stiff.axis_limits("Y").torque
    share = float(np.mean(np.abs(run.torque["Y"][during]) >= AT_LIMIT * lim))
    assert row["saturated_fraction"] == pytest.approx(share, rel=1e-12) and share > SATURATED_SHARE
    assert row["flags"] == "unstable;saturated"
    assert set(res.flagged) == {("y_only", "scurve_standard", "Y")}
    lines = res.flag_lines()
    assert len(lines) == 2 and "unstable" in lines[0] and "saturated" in lines[1]
    assert res.summary()["flagged"] == lines


def test_the_command_line_exits_3_with_one_line_per_finding(stiff, tmp_path, capsys):
    path = tmp_path / "stiff.toml"
    fd.save_machine(stiff, path)
    code = main(["move", "--machine", str(path), "--model", "rigid", "--engine", "lti", "--scenarios", "y_only",
                 "--feedforwards", "scurve_standard", "--y-move", "0,0.01", "--a-move-deg", "0,0",
                 "--no-progress", "--out", str(tmp_path / "move")])
    err = capsys.readouterr().err
    assert code == 3
    flagged = [ln for ln in err.splitlines() if ln.startswith("feeddrive: run y_only/scurve_standard, axis Y")]
    assert len(flagged) == 2, err
    report = (tmp_path / "move" / "report.md").read_text()
    assert "## Flagged runs" in report and "unstable" in report
    metrics = (tmp_path / "move" / "metrics.csv").read_text()
    assert "unstable;saturated" in metrics


def test_the_reference_machines_moves_carry_no_flag(reference):
    res = run_positioning_study(reference, None, **{**MOVE, "scenarios": ("joint", "a_only", "y_only"),
                                                     "a_move_deg": (0.0, 3.0)})
    assert not res.flagged and not res.flag_lines()
    for r in res.rows:
        if r["axis"] in ("Y", "A"):
            assert r["flags"] == "" and r["saturated_fraction"] == 0.0


def test_a_gantry_trip_in_the_exudyn_machine_is_a_failed_run_with_its_reason(stiff):
    """The same gain on the Exudyn machine: the gantry's synchronism supervision trips inside
    Exudyn's pre-step; the run is a failed run named by the trip (not Exudyn's wrapped error)."""
    res = run_positioning_study(stiff, None, **{**MOVE, "engine": "exudyn"})
    assert list(res.failed) == [("y_only", "scurve_standard")]
    msg = res.failed[("y_only", "scurve_standard")]
    assert msg.startswith("gantry group 'Y': synchronism difference") and "USER FUNCTION" not in msg
