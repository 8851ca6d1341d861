"""Weight compensation, rated torque and the physical-consistency checks (``feeddrive.config.checks``).

References: the Exudyn model's static equilibrium (holding torques), a forward simulation of it
with the peak torques applied (the reachable upward acceleration), and the static force balance
of the lumped model with a counterbalance.
"""
import math

import numpy as np
import pytest

import feeddrive as fd
from feeddrive.flatness import YAModel, rest_to_rest
from feeddrive.config.checks import (CheckSettings, machine_findings, reachable_acceleration,
                                      reachable_velocity)
from feeddrive.mbs_models.assembly import ROTOR_CARRIER_MASS, build_machine
from feeddrive.mbs_models.machine_model import read_sensor
from feeddrive.config.pose import Pose
from feeddrive.config.statics import holding_torques
from feeddrive.simulation.exudyn_engine import simulate

#: the Exudyn model carries the four A rotor carriers besides slide and bridge (0.4 kg of 3000 kg)
CARRIERS = 4 * ROTOR_CARRIER_MASS / 3000.0


@pytest.fixture(scope="module")
def machines():
    ref = fd.load_machine("reference")
    return {"with": ref, "without": ref.with_values({"y_axis.weight_compensation": 0.0, "lumped.F_W": 0.0})}


@pytest.mark.parametrize("case", ["without", "with"])
def test_holding_torques_and_reachable_acceleration_from_the_exudyn_equilibrium(machines, case):
    m = machines[case]
    model = build_machine(m, Pose(y=0.0, a_deg=0.0), model="rigid")
    hold = dict(zip(model.drives, model.holding_torques))
    closed = holding_torques(m)
    for n in m.drives:
        # Y: the rotor carriers' weight (1.3e-4) on a holding torque that keeps 15 % of the weight
        # with the counterbalance (so 1e-3 relative); A: the static solver's tolerance
        tol = (CARRIERS * 1.2 if case == "without" else 1e-3) if m.drives[n].axis == "Y" else 1e-6
        assert hold[n] == pytest.approx(closed[n], rel=tol), n
    # the reachable upward acceleration from the held torques (docs/reference_machine.md quotes both)
    k = m.y_axis.pitch / (2 * math.pi)
    ys = m.axis_drives("Y")
    m_eff = m.slide.mass + m.bridge.mass + sum(m.drives[n].motor.inertia for n in ys) / k ** 2
    a_up = (sum(m.drives[n].motor.peak_torque - hold[n] for n in ys) / k - m.y_axis.guide_coulomb) / m_eff
    assert a_up == pytest.approx(reachable_acceleration(m, "Y", "up"), rel=1e-3)
    quoted = {"without": (46.8, 2.49), "with": (7.06, 7.14)}[case]
    assert (round(hold["Y1"], 2 if case == "with" else 1), round(a_up, 2)) == pytest.approx(quoted, abs=1e-9)


def test_peak_torque_accelerates_the_exudyn_slide_as_predicted(machines):
    """Forward simulation: both Y motors at their peak torque from the counterbalanced rest. The
    slide's mean acceleration (a least-squares parabola through the scale over 40 ms, which
    averages the 140 Hz screw vibration the torque step excites) is the predicted one to 1 %."""
    m = machines["with"]
    model = build_machine(m, Pose(y=0.0, a_deg=0.0), model="rigid")
    torque = np.array([m.drives[n].motor.peak_torque if m.drives[n].axis == "Y" else h
                       for n, h in zip(model.drives, model.holding_torques)])
    rec = []
    res = simulate(model, 0.04, torques=torque,
                   monitor=lambda mdl, t: rec.append((t, read_sensor(mdl.mbs, mdl.sensors["scale:Y1"]))))
    assert res.t[-1] == pytest.approx(0.04)
    t, y = np.array(rec).T
    a = np.linalg.lstsq(np.column_stack([np.ones_like(t), t, 0.5 * t ** 2]), y, rcond=None)[0][2]
    assert a == pytest.approx(reachable_acceleration(m, "Y", "up"), rel=0.01)


def test_findings_name_the_keys_and_the_counterbalance_clears_them(machines):
    without = [str(f) for f in machine_findings(machines["without"])]
    assert any(f.startswith("drives.Y1.motor.rated_torque: holding torque 46.8 N m is 173% of the rated 27 N m")
               for f in without)
    assert any(f.startswith("y_axis.max_acceleration: 4 m/s^2 cannot be reached upwards") and "2.49" in f
               for f in without)
    assert machine_findings(machines["with"]) == []
    # a stated share: the A motors hold 1.47 N m of their 13 N m rated (11 %)
    strict = [f.key for f in machine_findings(machines["with"], CheckSettings(holding_share=0.1))]
    assert "drives.A_left_main.motor.rated_torque" in strict
    slow = machines["with"].with_values({"axes.Y.motor.max_speed_rpm": 2000.0})
    assert [f.key for f in machine_findings(slow)] == ["y_axis.max_velocity"]
    assert reachable_velocity(slow, "Y") == pytest.approx(2000 / 60 * 0.02)
    with pytest.raises(ValueError, match="holding_share"):
        CheckSettings(holding_share=1.5)


def test_feeddrive_check_prints_the_warnings(machines, tmp_path, capsys, monkeypatch, seeded_cache, tmp_path_factory):
    from feeddrive.cli.main import main

    monkeypatch.setenv("FEEDDRIVE_CACHE", str(seeded_cache(tmp_path_factory.mktemp("cache"))))
    path = fd.save_machine(machines["without"], tmp_path / "m.toml")
    assert main(["check", "--machine", str(path)]) == 0
    out = capsys.readouterr().out
    assert "  warning: drives.Y2.motor.rated_torque: holding torque 46.8 N m" in out
    assert "  warning: y_axis.max_acceleration:" in out


def test_lumped_model_counterbalance_is_a_constant_shift_of_torque_and_motor_angle(machines):
    """A constant upward force F_W on the slide: the static balance gives M_Y = k ((m_Y + m_L) g -
    F_W) and a screw deflection ((m_Y + m_L) g - F_W) / c_N; the dynamics being linear in y, the
    feedforward of any move differs from the one without F_W by exactly -k F_W and -F_W/(k c_N)."""
    # without the Coulomb friction: the forward simulation below checks the counterbalance alone
    # (the friction's own inversion: tests/test_coulomb_friction.py)
    lp = {**machines["with"].lumped(), "F_c": 0.0, "T_c": 0.0}
    assert lp["F_W"] == 25000.0
    with_w, without = YAModel(**lp), YAModel(**{**lp, "F_W": 0.0})
    t = np.linspace(0.0, 0.5, 501)
    Y = rest_to_rest(4, t, 0.05, 0.45, 0.0, 0.1)
    PHI = rest_to_rest(4, t, 0.05, 0.45, 0.0, 0.5)
    a, b = with_w.feedforward(t, Y, PHI), without.feedforward(t, Y, PHI)
    k, W = with_w.k, (lp["m_Y"] + lp["m_L"]) * lp["g"]
    assert a["M_Y"][0] == pytest.approx(k * (W - lp["F_W"]), rel=1e-12)
    assert a["screw_deflection"][0] == pytest.approx((W - lp["F_W"]) / lp["c_N"], rel=1e-9)
    assert np.allclose(a["M_Y"] - b["M_Y"], -k * lp["F_W"], rtol=0, atol=1e-9)
    assert np.allclose(a["phi_Y"] - b["phi_Y"], -lp["F_W"] / (k * lp["c_N"]), rtol=0, atol=1e-12)
    assert np.allclose(a["M_A"], b["M_A"], rtol=0, atol=1e-9)
    # the forward simulation with F_W follows the planned outputs under the feedforward torques
    sim = with_w.simulate(t, a["M_Y"], a["M_A"], a["x"][:, 0], rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(sim["y"] - Y[0])) < 1e-7
    with pytest.raises(ValueError, match="F_W"):
        YAModel(**{**lp, "F_W": -1.0})
