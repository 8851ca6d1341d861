"""The fit on identical twins: measurements of a machine whose keys are known, fitted from
another start. The measurements are the model's own linearised FRFs (no noise: the solver's
convergence alone is tested; the simulated NC measurement with noise is ``bench/bench_fit.py
twin``), on the lines a PRBS of 8 bits gives (63 per measurement)."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

import feeddrive as fd
from feeddrive.fitting import SolverSettings, read_measurement_set, write_measurement_set
from feeddrive.fitting.parameters import machine_value
from feeddrive.fitting.synthetic import synthesize
from feeddrive.studies.frf.measurement import MeasurementSettings

SETTINGS = MeasurementSettings(n_bits=8)
OFFSET = {"Y": 0.01, "A": 0.1}


@pytest.fixture(scope="module")
def machine():
    return fd.load_machine(fd.reference_machine_path())


def _plan(axes, poses, kinds=("plant", "speed_closed")):
    return [dict(axis=a, kind=k, pose=p, offset_speed=OFFSET[a], band=(5.0, 2000.0))
            for p in poses for a in axes for k in kinds]


def _truth(machine, factors):
    return {k: machine_value(machine, k) * f for k, f in factors.items()}


@pytest.fixture(scope="module")
def twin(machine):
    """Three keys off by 15-40 %, Y and A, plant and closed speed loop, two poses."""
    truth = _truth(machine, {"a_axis.gear_stiffness": 1.3, "y_axis.screw.nut_stiffness": 0.7,
                             "bridge.inertia": 1.15})
    ms = synthesize(machine.with_values(truth), _plan(("Y", "A"), (fd.Pose(y=0.2, a_deg=0.0),
                                                                    fd.Pose(y=0.6, a_deg=60.0))),
                    method="linearised", settings=SETTINGS)
    return truth, ms, fd.fit(machine, ms, parameters=list(truth))


def test_noise_free_twin_recovers_every_key_within_0_1_percent(twin):
    # the model is exact and the measurement noise-free: the solution is the truth, up to the
    # solver's tolerance (0.1 % is the target; the residual is at rounding level)
    truth, _, res = twin
    for p in res.parameters:
        assert abs(p.value / truth[p.key] - 1.0) < 1e-3, (p.key, p.value, truth[p.key])
        assert p.determined
    assert res.identifiability.all_determined and not res.identifiability.sentences
    for a in res.residual_fit:
        assert a["magnitude_rms_db"] < 1e-3 and a["phase_rms_deg"] < 1e-2
    for b in res.residual_start:      # the start was visibly off
        assert b["magnitude_rms_db"] > 0.3


def test_plain_levenberg_marquardt_fails_where_the_continuation_converges(machine):
    # Y drive train twice as stiff, twice as heavy (slide and motors) and twice as damped as the
    # start (the start 50 % below the truth): plain LM from the start on the whole band ends in a
    # valley (where it ends depends on the last digits of the arithmetic: measured a key off by a
    # factor of about 1e4 with 3.3 dB RMS left on one installation, 3.3 % off on another), the band
    # continuation with multi-start reaches the truth on both
    truth = _truth(machine, {"y_axis.screw.nut_stiffness": 2.0, "slide.mass": 2.0, "y_axis.screw_damping": 2.0,
                             "axes.Y.motor.inertia": 2.0})
    ms = synthesize(machine.with_values(truth), _plan(("Y",), (fd.Pose(y=0.3, a_deg=30.0),), ("plant",)),
                    method="linearised", settings=SETTINGS)
    lm = fd.fit(machine, ms, parameters=list(truth), solver=SolverSettings(strategy="lm"))
    ours = fd.fit(machine, ms, parameters=list(truth))
    err = lambda r: max(abs(p.value / truth[p.key] - 1.0) for p in r.parameters)  # noqa: E731
    assert err(lm) > 0.01
    assert err(ours) < 1e-3 and ours.residual_fit[0]["magnitude_rms_db"] < 1e-3


def test_identifiability_names_the_pair_a_low_band_cannot_separate(machine):
    # below the first A drive-train resonance the A measurements see the total inertia, bridge plus
    # motors reflected by i_G^2, not the two apart: a band up to 30 Hz leaves the pair undetermined
    # and correlated, and the lines above the resonance (the whole band) would separate them
    truth = _truth(machine, {"bridge.inertia": 0.9, "axes.A.motor.inertia": 1.2})
    plan = [dict(p, band=(5.0, 30.0)) for p in _plan(("A",), (fd.Pose(y=0.2, a_deg=0.0),))]
    ms = synthesize(machine.with_values(truth), plan, method="linearised", settings=MeasurementSettings(n_bits=10),
                    noise_db=0.2, noise_deg=1.5, seed=3)
    res = fd.fit(machine, ms, parameters=list(truth))
    idf = res.identifiability
    assert not idf.determined["bridge.inertia"] and not idf.determined["axes.A.motor.inertia"]
    assert idf.correlation[0, 1] < -0.95
    assert idf.sentences[0].startswith("bridge.inertia and axes.A.motor.inertia correlate -")
    assert idf.sentences[0].endswith("widen the band.")
    # the total inertia at the load is what the lines determine: within 5 % (each line's magnitude
    # carries 0.2 dB = 2.3 % of noise, 6 lines; the pair itself is off by 30 % and more)
    J = lambda v: v["bridge.inertia"] + 4 * 120.0 ** 2 * v["axes.A.motor.inertia"]  # noqa: E731
    fitted = {p.key: p.value for p in res.parameters}
    assert abs(J(fitted) / J(truth) - 1.0) < 0.05
    assert max(abs(fitted[k] / truth[k] - 1.0) for k in truth) > 0.2


def test_identifiability_names_a_key_the_measurements_barely_see(machine):
    # the viscous guide friction (3000 N s/m on a 3000 kg axis) changes the Y FRFs by far less
    # than the noise: its interval spans decades, while the screw stiffness beside it is determined
    truth = _truth(machine, {"y_axis.guide_friction": 1.3, "y_axis.screw.nut_stiffness": 1.2})
    ms = synthesize(machine.with_values(truth), _plan(("Y",), (fd.Pose(y=0.2, a_deg=0.0),)), method="linearised",
                    settings=SETTINGS, noise_db=0.2, noise_deg=1.5, seed=3)
    res = fd.fit(machine, ms, parameters=list(truth))
    idf = res.identifiability
    assert idf.determined == {"y_axis.guide_friction": False, "y_axis.screw.nut_stiffness": True}
    assert idf.sentences[0].startswith("y_axis.guide_friction is weakly determined")
    lo, hi = res["y_axis.guide_friction"].ci95
    assert lo < truth["y_axis.guide_friction"] < hi and hi / lo > 10


def test_result_convention_and_files(twin, tmp_path):
    truth, _, res = twin
    df = res.to_pandas()
    assert list(df.index) == list(truth) and {"start", "value", "ci95_low", "ci95_high"} <= set(df.columns)
    s = res.summary()
    json.dumps(s)
    assert set(s["parameters"]) == set(truth) and len(s["residual_db"]) == len(res.measurements)
    fig = res.plot()
    assert len([a for a in fig.axes if a.get_visible()]) == len(res.measurements)
    files = res.save(tmp_path)
    back = fd.load_machine(files["fitted"])
    assert back.digest() == res.machine.digest()
    text = files["fitted"].read_text()
    assert text.count("# fitted (start") == 3
    # the noise-free fit's intervals are narrow (a few 1e-5 of the value): the comment prints
    # them with the digits that tell their ends apart, around the fitted value
    for line in (ln for ln in text.splitlines() if "# fitted (start" in ln):
        value = float(line.split("=")[1].split("#")[0])
        lo, hi = (float(v.split()[0]) for v in line.split("95 % interval [")[1].split("]")[0].split(", "))
        assert lo < hi and lo <= value * (1 + 1e-12) and value <= hi * (1 + 1e-12), line
    for key in truth:
        assert math.isclose(machine_value(back, key), res[key].value, rel_tol=1e-12)
    data = json.loads(files["json"].read_text())
    p = data["parameters"]["a_axis.gear_stiffness"]
    assert p["ci95"][0] <= p["value"] <= p["ci95"][1] and p["start"] == 2.5e7
    assert "## Parameters" in files["report"].read_text() and files["overview"].exists()


def test_command_line_fit_writes_a_checked_machine_file(machine, tmp_path, capsys):
    from feeddrive.cli.main import main

    # the Y measurements of a twin off in the nut stiffness alone (with the A axis at rest its
    # bearings' pre-sliding couples the bridge into the Y measurements: the twin's other keys,
    # off too, would move the one fitted key by 0.5 %)
    truth = _truth(machine, {"y_axis.screw.nut_stiffness": 0.7})
    ms = synthesize(machine.with_values(truth), _plan(("Y",), (fd.Pose(y=0.2, a_deg=0.0),)), method="linearised",
                    settings=SETTINGS)
    set_file = write_measurement_set(tmp_path / "meas" / "set.toml", ms[:2])
    assert len(read_measurement_set(set_file, machine)) == 2
    code = main(["fit", str(set_file), "--parameters", "y_axis.screw.nut_stiffness", "--no-figures",
                 "--no-progress", "--out", str(tmp_path / "out")])
    assert code == 0, capsys.readouterr().err
    back = fd.load_machine(tmp_path / "out" / "fitted.toml")
    assert abs(machine_value(back, "y_axis.screw.nut_stiffness") / truth["y_axis.screw.nut_stiffness"] - 1) < 1e-3
    assert main(["check", str(tmp_path / "out" / "fitted.toml")]) == 0
    code = main(["fit", str(set_file), "--parameters", "bridge.inertai", "--out", str(tmp_path / "bad")])
    err = capsys.readouterr().err
    assert code == 1 and "bridge.inertai: no such machine key" in err
    assert not (tmp_path / "bad" / "fitted.toml").exists()


def test_a_residual_far_above_noise_is_named_as_a_model_error(twin, machine):
    # a ripple of 2 dB amplitude along log f that no key can produce (the model lacks it): the fit
    # leaves about 1.4 dB RMS, and the identifiability says that the model does not follow
    from dataclasses import replace

    from feeddrive.analysis.measurements import MeasuredFRF

    truth, ms, _ = twin
    rippled = []
    for m in ms[:2]:
        d = m.data
        mag = d.magnitude_db + 2.0 * np.sin(6.0 * np.log(d.f))
        rippled.append(replace(m, data=MeasuredFRF(d.f, mag, d.phase_deg, d.coherence, d.name)))
    res = fd.fit(machine, rippled, parameters=["y_axis.screw.nut_stiffness"])
    assert res.residual_fit[0]["magnitude_rms_db"] > 1.0
    assert any("the model does not follow the measurements" in s for s in res.identifiability.sentences)
