"""The shipped single-drive machine (``machines/single_drive.toml``: one Y screw at the middle of the
slide, one A motor at the left end of the bridge, no gantry, no main-sub pair) through every
subcommand, on its coarse flexible variant (0.4 m elements, 4 + 4 eigenmodes) and short moves;
its design figures (``docs/single_drive.md``) against the machine file and closed forms.

The topology's physics (drive-train modes, holding torques, no canting) is checked in
``tests/test_topologies.py``.
"""
from __future__ import annotations

import csv
import fnmatch
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from feeddrive import load_machine, save_machine
from feeddrive.cli.main import main

DOCS = Path(__file__).resolve().parents[1] / "docs"
KEY_ROW = re.compile(r"^\|\s*`(?P<key>[A-Za-z_][\w.*]*)`\s*\|\s*(?P<value>[-+0-9.eE]+)\s*\|")


def _data(fh):
    """The lines of a CSV file feeddrive wrote without its ``#`` header lines (what produced it)."""
    return (line for line in fh if not line.startswith("#"))


@pytest.fixture(scope="module")
def machine():
    return load_machine("single_drive")


@pytest.fixture(scope="module")
def coarse(machine, tmp_path_factory):
    """The machine with coarse flexible bodies, as a file (what every subcommand reads)."""
    m = machine.with_values({"structure.modal.element_size": 0.4, "structure.modal.bridge_eigenmodes": 4,
                             "structure.modal.slide_eigenmodes": 4})
    return save_machine(m, tmp_path_factory.mktemp("single") / "single_coarse.toml")


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert code == 0, err
    return out


def metrics(folder: Path) -> dict:
    with open(folder / "metrics.csv", newline="") as fh:
        return {(r["scenario"], r["feedforward"], r["axis"]): r for r in csv.DictReader(_data(fh))}


# --------------------------------------------------------------------- the machine file ---
def test_design_model_is_the_detailed_data(machine):
    assert not machine.to_dict().get("lumped")                # no [lumped] overrides in the file
    assert machine.lumped() == machine.derived_lumped()       # bit for bit
    symbol_row = re.compile(r"^\|\s*(?P<key>[A-Za-z_]\w*)\s*\|\s*(?P<value>[-+0-9.eE]+)\s*\|")
    text = (DOCS / "single_drive.md").read_text(encoding="utf-8")
    section = text[text.index("## Lumped model"):text.index("Lumped resonances")]
    rows = [m for m in map(symbol_row.match, section.splitlines()) if m]
    assert len(rows) >= 8, rows
    lumped = machine.lumped()
    for m in rows:                                            # the documented design model is the derived one
        assert lumped[m["key"]] == pytest.approx(float(m["value"]), rel=1e-12), m["key"]


def test_check_subcommand(capsys, coarse):
    out = run(capsys, "check", "single_drive")
    assert "drives: Y: Y; A: A" in out and "gantry: none; main-sub: none" in out
    assert "design model: derived from the detailed data (no [lumped] overrides)" in out and "warning" not in out
    assert "OK" in run(capsys, "check", coarse)


def test_docs_key_table_equals_the_machine_file(machine):
    from test_docs_figures import _flatten

    rows = [(m["key"], float(m["value"])) for m in map(KEY_ROW.match,
            (DOCS / "single_drive.md").read_text(encoding="utf-8").splitlines()) if m]
    assert len(rows) >= 30, rows
    values = _flatten(machine.to_dict())
    for pattern, documented in rows:
        matches = [k for k in values if fnmatch.fnmatchcase(k, pattern)]
        assert matches, f"docs/single_drive.md: key {pattern!r} matches nothing in the machine"
        for key in matches:
            assert values[key] == pytest.approx(documented, rel=1e-12), key


def test_docs_design_figures(machine):
    """Holding torques, reachable accelerations, lumped resonances and the anti-backlash preload
    against the mesh torque of the default joint move, as docs/single_drive.md states them."""
    from feeddrive.flatness import YAModel, rest_to_rest
    from feeddrive.config.checks import reachable_acceleration
    from feeddrive.simulation.moves import plan_moves

    # holding torques, the statics of the one screw and the one motor (the Exudyn machine's static
    # equilibrium gives them too: tests/test_topologies.py)
    g, k = machine.environment.gravity, machine.y_axis.pitch / (2 * math.pi)
    hold_Y = ((machine.slide.mass + machine.bridge.mass) * g - machine.y_axis.weight_compensation) * k
    hold_A = machine.bridge.mass * g * machine.bridge.eccentricity / machine.a_axis.gear_ratio
    assert hold_Y == pytest.approx(14.1, abs=0.05) and hold_A == pytest.approx(5.89, abs=0.005)
    assert hold_Y / machine.drives["Y"].motor.rated_torque == pytest.approx(0.37, abs=0.005)
    assert hold_A / machine.drives["A"].motor.rated_torque == pytest.approx(0.22, abs=0.005)
    assert reachable_acceleration(machine, "Y", "up") == pytest.approx(5.47, abs=0.005)
    assert reachable_acceleration(machine, "Y", "down") == pytest.approx(7.32, abs=0.005)
    assert reachable_acceleration(machine, "A") == pytest.approx(17.8, abs=0.05)
    f0 = YAModel(**machine.lumped()).eigenfrequencies(0.0)
    f90 = YAModel(**machine.lumped()).eigenfrequencies(math.pi / 2)
    assert f0["Y"] == pytest.approx(98.8, abs=0.05) and f0["A"] == pytest.approx(78.5, abs=0.05)
    assert f90["Y"] == pytest.approx(98.6, abs=0.05) and f90["A"] == pytest.approx(78.5, abs=0.05)
    # the mesh torque of the default joint move from the exact feedforward (the model's own
    # twist c_G (phi_A / i_G - phi_L) + d_G (...)'), against the anti-backlash spring preload
    plan = plan_moves(machine, (0.0, 0.1), (0.0, math.radians(30.0)), t_pre=0.0)
    t = np.linspace(0.0, plan.t_T, 4001)
    Y = rest_to_rest(4, t, 0.0, plan.t_T, 0.0, 0.1)
    PHI = rest_to_rest(4, t, 0.0, plan.t_T, 0.0, math.radians(30.0))
    p = machine.lumped()
    ff = YAModel(**p).feedforward(t, Y, PHI)
    mesh = p["c_G"] * (ff["phi_A"] / p["i_G"] - PHI[0]) + p["d_G"] * (ff["dphi_A"] / p["i_G"] - PHI[1])
    peak = float(np.max(np.abs(mesh)))
    assert peak == pytest.approx(3.2e3, rel=0.01) and peak / p["i_G"] == pytest.approx(26.8, abs=0.05)
    preload_motor = 35.0            # N m, the anti-backlash springs (machine file, a_axis comment)
    assert peak < preload_motor * p["i_G"]


# ------------------------------------------------------------------------ subcommands ---
def test_modes_rigid_and_flexible(capsys, coarse):
    rigid = json.loads(run(capsys, "modes", "--machine", coarse, "--pose", "Y=0,A=90", "--json"))
    assert "Y drive train, in phase" in rigid["labels"] and "A drive train, in phase" in rigid["labels"]
    assert not any("antiphase" in lab for lab in rigid["labels"])       # one screw, one motor
    flex = json.loads(run(capsys, "modes", "--machine", coarse, "--pose", "Y=0,A=90", "--flexible", "--json"))
    # the slide has five interfaces (bearings, guide columns, the nut at the middle): 6 x 4 + 4
    # modal coordinates, the bridge 6 x 2 + 4
    assert flex["n_modal_coordinates"] == (6 * 4 + 4) + (6 * 2 + 4)
    f = dict(zip(flex["labels"], flex["frequencies_hz"]))
    # the slide's compliance at the nut lowers the Y drive train below the rigid machine's
    assert f["Y drive train, in phase"] < dict(zip(rigid["labels"], rigid["frequencies_hz"]))["Y drive train, in phase"]


def test_move_exudyn_rigid(capsys, coarse, tmp_path):
    run(capsys, "move", "--machine", coarse, "--scenarios", "joint", "--feedforwards", "scurve_standard,poly_exact",
        "--t-pre", "0.05", "--t-settle", "0.05", "--no-progress", "--out", tmp_path)
    rows = metrics(tmp_path)
    # the exact feedforward with the topology's own design model tracks far better than the
    # standard one (paper Fig. 5); both within the motors' peak torque
    for axis in ("Y", "A"):
        exact = float(rows[("joint", "poly_exact", axis)]["peak_following_error"])
        std = float(rows[("joint", "scurve_standard", axis)]["peak_following_error"])
        assert exact < 0.2 * std, (axis, exact, std)
        assert float(rows[("joint", "poly_exact", axis)]["peak_torque_ratio"]) < 1.0
    assert float(rows[("joint", "poly_exact", "Y")]["peak_following_error"]) < 1e-6


def test_move_fast_flexible(capsys, coarse, tmp_path):
    pytest.importorskip("numba")
    out = run(capsys, "move", "--machine", coarse, "--flexible", "--engine", "fast", "--scenarios", "joint",
              "--feedforwards", "poly_exact", "--t-pre", "0.05", "--t-settle", "0.05", "--no-progress",
              "--error-estimate", "off", "--out", tmp_path)
    assert "flexible model, engine fast" in out
    rows = metrics(tmp_path)
    assert float(rows[("joint", "poly_exact", "Y")]["peak_following_error"]) < 1e-6
    assert float(rows[("joint", "poly_exact", "A")]["peak_following_error"]) < math.radians(2.0 / 3600.0)


def test_frf_linearised_reports_the_tuners_margins(capsys, coarse, tmp_path, machine):
    """At the FRF study's default pose the study's margins are the tuner's (one function,
    feeddrive.analysis.metrics.stability_margins) on the same plant: within 0.3 deg / 0.2 dB, what
    the interpolation between the lines of the two frequency grids (the study's log grid, the
    tuner's refined one) leaves at the crossovers (measured: 0.12 dB on A's gain margin)."""
    from feeddrive.config.pose import Pose
    from feeddrive.studies.tune import axis_cases, axis_loops
    from feeddrive.control.tune_data import SpeedSettings

    run(capsys, "frf", "--machine", coarse, "--no-simulated", "--out", tmp_path)
    mt = json.loads((tmp_path / "summary.json").read_text())["metrics"]
    for axis in ("Y", "A"):
        cases = axis_cases(machine, axis, [Pose(y=0.0, a_deg=90.0)], "rigid")
        loops = axis_loops(machine, axis, cases)
        d = loops.drives[0]
        ev = loops.evaluate_speed(0, SpeedSettings(d.K_pn, d.T_nn, tuple(d.current_filters)))
        lin = mt[axis]["linearised"]
        assert lin[f"{axis}_pm_speed_deg"] == pytest.approx(ev.phase_margin_deg, abs=0.3)
        assert lin[f"{axis}_gm_speed_db"] == pytest.approx(ev.gain_margin_db, abs=0.2)
        # the shipped gains meet the tuning requirements there
        assert ev.phase_margin_deg >= 45.0 and ev.gain_margin_db >= 6.0


def _frf_table(path: Path, kind: str):
    with open(path, newline="") as fh:
        rows = [r for r in csv.DictReader(_data(fh)) if r["kind"] == kind]
    return (np.array([float(r["frequency_hz"]) for r in rows]), np.array([float(r["magnitude_db"]) for r in rows]),
            np.array([float(r["coherence"]) if r["coherence"] not in ("", "nan") else np.nan for r in rows]))


def test_frf_simulated(capsys, coarse, tmp_path):
    tiny = ["--n-bits", "8", "--n-bits-position", "6", "--periods", "1", "--settle-periods", "1"]
    out = run(capsys, "frf", "--machine", coarse, *tiny, "--out", tmp_path)
    assert "Y simulated" in out and "A simulated" in out
    for axis in ("Y", "A"):
        f_s, m_s, coh = _frf_table(tmp_path / f"frf_{axis}_simulated.csv", "plant")
        f_l, m_l, _ = _frf_table(tmp_path / f"frf_{axis}_linearised.csv", "plant")
        # the simulated NC measurement (PRBS on the nonlinear Exudyn machine, 31 Hz lines with
        # the 8-bit register) against the linearisation, where the estimate is coherent: a median
        # deviation below 1 dB of the speed-controlled plant
        use = (f_s >= 60.0) & (f_s <= 2000.0) & (coh > 0.95)
        assert use.sum() >= 20, axis
        dev = m_s[use] - np.interp(np.log10(f_s[use]), np.log10(f_l), m_l)
        assert np.median(np.abs(dev)) < 1.0, (axis, np.median(np.abs(dev)))


def test_sweep(capsys, coarse, tmp_path):
    run(capsys, "sweep", "--machine", coarse, "--a-deg", "0,90", "--y", "0", "--executor", "serial",
        "--no-figures", "--out", tmp_path)
    with open(tmp_path / "pose_sweep.csv", newline="") as fh:
        rows = list(csv.DictReader(_data(fh)))
    assert len(rows) == 2
    for r in rows:
        assert float(r["Y_pm_speed_deg"]) >= 45.0 - 0.2 and float(r["A_pm_speed_deg"]) >= 45.0 - 0.2


def test_tune(capsys, coarse, tmp_path):
    out = run(capsys, "tune", "--machine", coarse, "--axis", "Y", "--poses", "Y=0;A=90", "--no-positioning",
              "--out", tmp_path)
    assert "tuned single_drive" in out
    tuned = load_machine(tmp_path / "single_drive_tuned.toml")
    assert tuned.drives["Y"].control.K_pn > 0


def test_study(capsys, tmp_path, machine):
    from feeddrive.flatness import YAModel

    f = tmp_path / "single.toml"
    f.write_text('study = "lumped_modes"\nmachine = "single_drive"\n[settings]\nparameters = "derived"\n'
                 '[grid]\n"bridge.mass" = [1500.0, 1800.0]\n', encoding="utf-8")
    run(capsys, "study", f, "--executor", "serial", "--no-cache", "--no-progress", "--no-figures",
        "--out", tmp_path / "out")
    with open(tmp_path / "out" / "cases.csv", newline="") as fh:
        rows = {float(r["bridge.mass"]): r for r in csv.DictReader(_data(fh))}
    f = YAModel(**machine.derived_lumped()).eigenfrequencies(0.0)
    assert float(rows[1800.0]["f_Y_hz"]) == pytest.approx(f["Y"], rel=1e-9)
    assert float(rows[1800.0]["f_A_hz"]) == pytest.approx(f["A"], rel=1e-9)
    assert float(rows[1500.0]["f_A_hz"]) > f["A"]             # a lighter bridge turns faster


def test_feedforward(capsys, coarse, tmp_path):
    out = run(capsys, "feedforward", "--machine", coarse, "--out", tmp_path)
    m = re.search(r"peak \|M_Y\| ([0-9.]+)/([0-9.]+) N m, peak \|M_A\| ([0-9.]+)/([0-9.]+) N m", out)
    assert m, out
    assert float(m[1]) < float(m[2]) and float(m[3]) < float(m[4])
    assert (float(m[2]), float(m[4])) == (100.0, 70.0)      # the one motor of each axis
