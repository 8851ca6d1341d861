"""The simulation entry: ``Simulation(machine, pose, model, engine).move()`` and its result.

Checked against independent paths: the ``feeddrive move`` command line (its trace files are
what users compare with), the other engine, and the input checks users meet first.
"""
import csv
import json
import math

import numpy as np
import pytest

import feeddrive as fd
from feeddrive.simulation.engines import EngineError

TINY = dict(y=(0.0, 0.005), a_deg=(0.0, 1.0))      # small: the lti engine's domain too


@pytest.fixture(scope="module")
def machine():
    return fd.load_machine("reference")


@pytest.fixture(scope="module")
def sim(machine):
    return fd.Simulation(machine, pose=fd.Pose(y=0.0, a_deg=0.0), model="rigid", engine="exudyn")


@pytest.fixture(scope="module")
def res(sim):
    return sim.move(**TINY, feedforward="poly_exact", t_settle=0.1, t_pre=0.05)


def test_following_error_is_what_feeddrive_move_reports(res, tmp_path_factory):
    """The same move through the command line: its trace's following error equals the entry's."""
    from feeddrive.cli.main import main

    out = tmp_path_factory.mktemp("move")
    code = main(["move", "--out", str(out), "--y-move", "0,0.005", "--a-move-deg", "0,1", "--scenarios", "joint",
                 "--feedforwards", "poly_exact", "--t-settle", "0.1", "--t-pre", "0.05"])
    assert code == 0
    rows = [r for r in csv.reader(l for l in open(out / "traces" / "joint_poly_exact.csv") if not l.startswith("#"))]
    head, data = rows[0], np.array(rows[1:], float)
    t, e = res.following_error("Y")
    assert np.array_equal(data[:, head.index("time_s")], t)
    assert np.array_equal(data[:, head.index("y_following_error_m")], e)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["run"]["engine"] == "exudyn" and summary["run"]["model"] == "rigid"


def test_result_unpacks_plots_and_saves(res, tmp_path):
    t, e = res.following_error("A")
    assert t.shape == e.shape and t[0] == 0.0
    assert res.engine == "exudyn" and res.model == "rigid" and res.feedforward == "poly_exact"
    m = res.metrics()
    assert set(m) == {"Y", "A", "WCP", "WCP_dynamic", "WCP_static"}      # the rows of feeddrive move
    ty, ey = res.following_error("Y")
    assert m["Y"]["peak_following_error"] == pytest.approx(np.max(np.abs(ey[ty >= res.plan.t_S - 1e-12])), rel=1e-12)
    df = res.to_pandas()
    assert df.index.name == "time_s" and "y_following_error_m" in df and df.attrs["engine"] == "exudyn"
    fig = res.plot()
    assert len(fig.axes) == 3
    import matplotlib.pyplot as plt
    assert plt.fignum_exists(fig.number)       # a pyplot figure: plt.show() shows it
    plt.close(fig)
    files = res.save(tmp_path / "out")
    body = json.loads(files["metrics.json"].read_text())        # strict JSON (no bare NaN)
    assert body["engine"] == "exudyn" and body["metrics"]["WCP"]["overshoot"] is None
    assert body["undefined"]["metrics.WCP.overshoot"] == "not defined for the path deviation"
    assert files["move.png"].read_bytes()[:4] == b"\x89PNG"
    lines = [l for l in files["trace.csv"].read_text().splitlines() if not l.startswith("#")]
    assert lines[0].startswith("time_s,") and len(lines) == t.size + 1


def test_lti_engine_agrees_on_a_small_move(machine):
    """The linearisation at the pose, sampled exactly, against the nonlinear machine on a move that
    stays in the lti domain, both with the meshes in contact (the lti model cannot open them; with
    the dead band the A error of this move is 41 instead of 8.5 urad). Measured at one Exudyn step
    per current cycle: Y 6 %, A 7 %; with 4 mechanics sub-steps 3 % and 1.3 %, so the rest is the
    Exudyn run's time discretisation. Tolerances 8 % and 9 %. Both without the Coulomb friction
    and its compensation (the linearisation has none)."""
    kw = dict(**TINY, feedforward="poly_exact", t_settle=0.1, t_pre=0.05)
    machine = machine.without_coulomb_friction()
    lti = fd.Simulation(machine, pose=fd.Pose(y=0.0, a_deg=0.0), engine="lti").move(**kw)
    exu = fd.Simulation(machine, pose=fd.Pose(y=0.0, a_deg=0.0), engine="exudyn", backlash=False).move(**kw)
    assert lti.engine == "lti" and exu.engine == "exudyn"
    for axis, tol in (("Y", 0.08), ("A", 0.09)):
        a, b = lti.metrics()[axis]["peak_following_error"], exu.metrics()[axis]["peak_following_error"]
        assert a == pytest.approx(b, rel=tol), axis


def test_lti_engine_workpiece_point_agrees_away_from_a_zero(machine):
    """The workpiece point of the linearisation on an A move within its domain (0.5 deg at
    A = 217 deg, Y = 0.3 m) against the nonlinear machine: the linearised WCP sensor is first
    order in the rotation, so its deviation is taken against the first-order nominal path;
    against the exact rotation it held the second-order term |r| da^2 / 2 (+72 %: 14.8 against
    8.58 um). Measured: WCP peak +0.6 %, Y +3.1 %, A +0.1 %; tolerance 3 % (the axes' own
    agreement), far below the missing term. Without the Coulomb friction and the dead band, as
    above."""
    kw = dict(y=(0.3, 0.3), a_deg=(217.0, 217.5), feedforward="poly_exact", t_settle=0.1, t_pre=0.05)
    machine = machine.without_coulomb_friction()
    pose = fd.Pose(y=0.3, a_deg=217.0)
    lti = fd.Simulation(machine, pose=pose, engine="lti").move(**kw).metrics()
    exu = fd.Simulation(machine, pose=pose, engine="exudyn", backlash=False).move(**kw).metrics()
    for axis in ("WCP", "WCP_dynamic"):
        assert lti[axis]["peak_following_error"] == pytest.approx(exu[axis]["peak_following_error"], rel=0.03), axis
        assert lti[axis]["rms_following_error"] == pytest.approx(exu[axis]["rms_following_error"], rel=0.03), axis


def test_lti_engine_warns_outside_its_domain(machine):
    sim = fd.Simulation(machine, engine="lti")
    with pytest.warns(UserWarning, match="engine 'lti' is the linearisation at Y=0 m, A=0 deg; the A axis moves 5 deg"):
        sim.move(a_deg=5.0, feedforward="scurve_standard", t_settle=0.05, t_pre=0.02)


def test_lti_domain_warning_is_one_line_per_command(capsys, tmp_path, monkeypatch, seeded_cache):
    """``feeddrive move --engine lti`` beyond the lti domain: four runs move A by 5 deg, the
    warning is one line (the command line prints a repeated warning once)."""
    from feeddrive.cli.main import main

    monkeypatch.setenv("FEEDDRIVE_CACHE", str(seeded_cache(tmp_path / "cache")))
    code = main(["move", "--engine", "lti", "--y-move", "0,0.002", "--a-move-deg", "0,5", "--scenarios", "joint,a_only",
                 "--feedforwards", "scurve_standard,poly_exact", "--t-pre", "0.02", "--t-settle", "0.05",
                 "--no-progress", "--out", str(tmp_path / "move")])
    err = capsys.readouterr().err
    assert code == 0, err
    lines = [ln for ln in err.splitlines() if "engine 'lti' is the linearisation" in ln]
    assert len(lines) == 1 and lines[0].startswith("feeddrive: warning: "), err


def test_input_errors(machine, sim):
    with pytest.raises(TypeError):
        fd.Pose(0.0, 1.57)                                   # keywords only: never radians for degrees
    assert fd.Pose.from_radians(0.1, math.pi / 2) == fd.Pose(y=0.1, a_deg=90.0)
    with pytest.raises(ValueError, match="starts at the pose|start the move at the pose"):
        sim.move(y=(0.1, 0.2))
    with pytest.raises(EngineError, match="engine: expected one of exudyn, lti"):
        fd.Simulation(machine, engine="fastest")
    with pytest.raises(ValueError, match="unknown option"):
        fd.Simulation(machine, engine="lti", solver="fast")
    with pytest.raises(ValueError, match="model: expected one of rigid, flexible"):
        fd.Simulation(machine, model="elastic")
    with pytest.raises(ValueError, match="unknown feedforward variant"):
        sim.move(y=0.001, feedforward="exact")
    with pytest.raises(fd.MachineConfigError, match="not a shipped machine"):
        fd.load_machine("referenc")


def test_axis_level_keys_set_every_drive_and_per_drive_keys_win(machine):
    m = machine.with_values({"axes.A.control.K_pn": 3.3, "drives.A_left_sub.control.K_pn": 2.0})
    k = {n: d.control.K_pn for n, d in m.drives.items() if d.axis == "A"}
    assert k == {"A_left_main": 3.3, "A_left_sub": 2.0, "A_right_main": 3.3, "A_right_sub": 3.3}
    explicit = machine.with_values({f"drives.{n}.control.K_pn": v for n, v in k.items()})
    assert m.digest() == explicit.digest()             # the digest is over the expanded values
    with pytest.raises(fd.MachineConfigError, match="axes.B.control.K_pn"):
        machine.with_values({"axes.B.control.K_pn": 1.0})


def test_simulate_takes_t_end_and_its_deprecated_name_t_stop(monkeypatch):
    """One name for the simulated time, the bank's ``t_end``; ``t_stop`` still works with a warning."""
    from feeddrive.simulation import simulation as sim_module

    calls = []
    monkeypatch.setattr(sim_module, "run_engine", lambda engine, model, bank, t_end, **kw: calls.append(t_end))
    sim_module.simulate("model", "bank", 0.25)
    sim_module.simulate("model", "bank", t_end=0.5)
    with pytest.warns(DeprecationWarning, match="t_end"):
        sim_module.simulate("model", "bank", t_stop=0.75)
    assert calls == [0.25, 0.5, 0.75]
    with pytest.raises(TypeError, match="t_end only"):
        sim_module.simulate("model", "bank", 0.1, t_stop=0.2)
