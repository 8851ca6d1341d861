"""Friction measurements (constant-speed runs): their model against the simulated runs, and the
fit that separates the direction-independent part from the Coulomb and viscous friction."""
from __future__ import annotations

import numpy as np
import pytest

import feeddrive as fd
from feeddrive.fitting import FitInputError, read_measurement_set, write_measurement_set
from feeddrive.fitting.friction import friction_torques
from feeddrive.fitting.parameters import machine_value
from feeddrive.fitting.synthetic import synthesize_friction

Y_SPEEDS = [-0.06, -0.03, -0.01, 0.01, 0.03, 0.06]
# both directions at each angle (the mean is the weight's torque there), a speed per angle (the
# Coulomb and the viscous part apart)
A_RUNS = [(-0.1, 0.0), (0.1, 0.0), (-0.3, 90.0), (0.3, 90.0), (-0.2, 200.0), (0.2, 200.0)]


@pytest.fixture(scope="module")
def machine():
    return fd.load_machine(fd.reference_machine_path())


@pytest.fixture(scope="module")
def truth_machine(machine):
    return machine.with_values({"y_axis.guide_coulomb": 1500.0, "y_axis.guide_friction": 4500.0,
                                "y_axis.weight_compensation": 24000.0, "a_axis.bearing_coulomb": 200.0,
                                "a_axis.bearing_friction": 450.0, "bridge.eccentricity": 0.05})


@pytest.fixture(scope="module")
def runs(truth_machine):
    y = synthesize_friction(truth_machine, "Y", Y_SPEEDS, [fd.Pose(y=0.4, a_deg=0.0)] * len(Y_SPEEDS))
    a = synthesize_friction(truth_machine, "A", [v for v, _ in A_RUNS],
                            [fd.Pose(y=0.4, a_deg=ad) for _, ad in A_RUNS])
    return y, a


def test_the_friction_model_meets_the_simulated_runs(truth_machine, runs):
    # the simulated runs (controller bank on the Exudyn machine, the mean torque over the second
    # half of each 0.4 s run) against holding torque at rest + k (F_c sign(v) + d v): within
    # 1e-2 N m of torques of 3-19 N m (measured 4e-6 on Y, 1.1e-3 on A: the bridge turns up to
    # 3.4 deg over the averaged half, the weight's torque changes along it)
    for fm in runs:
        np.testing.assert_allclose(friction_torques(truth_machine, fm), fm.torque, rtol=0, atol=1e-2)
        assert np.ptp(fm.torque) > 5.0       # the runs see the friction and the pose


def test_the_fit_separates_gravity_coulomb_and_viscous_friction(machine, truth_machine, runs, tmp_path):
    set_file = write_measurement_set(tmp_path / "set.toml", list(runs), files=["y_friction.csv", "a_friction.csv"])
    ms = read_measurement_set(set_file, machine)
    assert [m.kind for m in ms] == ["friction", "friction"]
    keys = ["y_axis.guide_coulomb", "y_axis.guide_friction", "y_axis.weight_compensation",
            "a_axis.bearing_coulomb", "a_axis.bearing_friction", "bridge.eccentricity"]
    res = fd.fit(machine, set_file, parameters=keys)
    for p in res.parameters:
        true = machine_value(truth_machine, p.key)
        assert abs(p.value / true - 1.0) < 5e-3, (p.key, p.value, true)
        assert p.determined
    assert all(r["torque_rms_nm"] < 5e-3 for r in res.residual_friction_fit)
    assert "residual_nm" in res.summary() and len(res.plot().axes) == 2


def test_friction_runs_in_one_direction_are_refused(tmp_path, machine):
    (tmp_path / "f.csv").write_text("speed,torque_nm\n0.01,18.0\n0.03,18.2\n")
    (tmp_path / "set.toml").write_text('[[measurement]]\nfile = "f.csv"\naxis = "Y"\nkind = "friction"\n'
                                       'pose = { y = 0.4, a_deg = 0.0 }\n')
    with pytest.raises(FitInputError, match=r"measurement\[1\]: runs in one direction only"):
        read_measurement_set(tmp_path / "set.toml", machine)
    (tmp_path / "set.toml").write_text('[[measurement]]\nfile = "f.csv"\naxis = "Y"\nkind = "friction"\n'
                                       'pose = { y = 0.4, a_deg = 0.0 }\nband = [1.0, 2.0]\n')
    with pytest.raises(FitInputError, match=r"measurement\[1\]\.band: not a key of a friction measurement"):
        read_measurement_set(tmp_path / "set.toml", machine)


def test_the_stated_torque_noise_weighs_the_runs_against_the_frf_lines(machine):
    # the slide's mass seen two ways that disagree: a Y plant of a slide of 1300 kg, friction runs
    # of one of 1250 kg (its weight in the holding torque); the stated noise of the runs decides
    # which the fit follows: a run's error in units of its noise counts as an FRF line's in units
    # of 0.2 dB, so a small noise pulls the mass to the runs' 1250 kg, a large one leaves it to
    # the FRF's 1300 kg, one in between in between (measured 1250.000, 1291.0, 1300.000)
    from feeddrive.fitting import FrictionMeasurement
    from feeddrive.fitting.synthetic import synthesize
    from feeddrive.studies.frf.measurement import MeasurementSettings

    pose = fd.Pose(y=0.4, a_deg=0.0)
    frf = synthesize(machine.with_values({"slide.mass": 1300.0}),
                     [dict(axis="Y", kind="plant", pose=pose, offset_speed=0.01, band=(5.0, 2000.0))],
                     method="linearised", settings=MeasurementSettings(n_bits=7))
    speeds = np.array(Y_SPEEDS)
    runs = FrictionMeasurement("Y", speeds, np.zeros(speeds.size), [pose] * speeds.size)
    torque = friction_torques(machine.with_values({"slide.mass": 1250.0}), runs)
    fitted = {}
    for noise in (1e-3, 1.0, 1e3):
        fm = FrictionMeasurement("Y", speeds, torque, [pose] * speeds.size, noise_nm=noise)
        fitted[noise] = fd.fit(machine, list(frf) + [fm], ["slide.mass"])["slide.mass"].value
    assert abs(fitted[1e-3] / 1250.0 - 1.0) < 1e-3 and abs(fitted[1e3] / 1300.0 - 1.0) < 1e-3
    assert 1255.0 < fitted[1.0] < 1299.0


def test_the_set_file_states_the_torque_noise(machine, runs, tmp_path):
    from dataclasses import replace

    y = replace(runs[0], noise_nm=0.05)
    set_file = write_measurement_set(tmp_path / "set.toml", [y, runs[1]], files=["y.csv", "a.csv"])
    assert "noise_nm = 0.05" in set_file.read_text()
    ms = read_measurement_set(set_file, machine)
    assert ms[0].noise_nm == 0.05 and ms[1].noise_nm is None
    assert ms[0].scale == pytest.approx(0.05 / 0.0230259, rel=1e-5) and ms[1].scale == np.max(np.abs(runs[1].torque))
    for bad in ("0.0", "-0.1", "nan", '"small"'):
        (tmp_path / "set.toml").write_text(set_file.read_text().replace("noise_nm = 0.05", f"noise_nm = {bad}"))
        with pytest.raises(FitInputError, match=r"measurement\[1\]\.noise_nm: expected a finite number > 0"):
            read_measurement_set(tmp_path / "set.toml", machine)
