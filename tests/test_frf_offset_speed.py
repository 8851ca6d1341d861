"""The measuring function's offset speed and the linearisation about sliding or rest.

The time simulation of the NC measurement (controller bank on the nonlinear Exudyn machine,
Coulomb friction with pre-sliding, PRBS, H1 / indirect estimate) is the independent reference of
the linearised FRF: with an offset speed the measured axis slides through the measurement and the
other axis stands, and the linearisation about that state (measured axis sliding, the other at
rest) must meet the measurement; without the offset the friction sticks and slips and it must not.
"""
from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

import feeddrive as fd
from feeddrive.mbs_models.assembly import build_machine
from feeddrive.mbs_models.linearize import linearize
from feeddrive.studies.frf.linearised import axis_frfs
from feeddrive.studies.frf.measurement import (BeyondPreslidingWarning, MeasurementSettings, measurement_friction,
                                               measurement_start_pose, offset_profile, simulated_axis_frfs)

POSE = fd.Pose(y=0.3, a_deg=30.0)
SHORT = dict(n_bits=10, periods=2, settle_periods=3, backlash=False)


@pytest.fixture(scope="module")
def machine():
    return fd.load_machine(fd.reference_machine_path())


def _deviation(machine, axis, offset):
    """RMS deviation (dB, deg) of the simulated plant from the linearisation about sliding. At rest
    (``offset`` 0) the A axis's measurement warns that its load leaves the bearings' pre-sliding
    range (measured: a travel of 6.0 times the range), the Y axis's does not (0.83 of the guides'
    range: they hold the slide on their pre-sliding spring); with the offset neither warns."""
    st = MeasurementSettings(offset_speed={axis: offset}, **SHORT)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        S = simulated_axis_frfs(machine, POSE, axis, "rigid", settings=st, kinds=("plant",))["plant"]
    beyond = [w for w in caught if issubclass(w.category, BeyondPreslidingWarning)]
    assert len(beyond) == (1 if offset == 0 and axis == "A" else 0), [str(w.message) for w in beyond]
    if beyond:   # the load's travel in pre-sliding ranges, as the warning states it: 6.0 measured
        assert float(re.search(r"([0-9.]+) times", str(beyond[0].message)).group(1)) == pytest.approx(6.0, rel=0.05)
    ok = (S.f > 10) & (S.f < 1000) & (S.coherence > 0.9)
    fr = measurement_friction(axis, MeasurementSettings(offset_speed={axis: 1.0}))
    L = axis_frfs(machine, POSE, axis, S.f[ok], "rigid", friction=fr).plant
    r = S.H[ok] / L.H
    return np.sqrt(np.mean((20 * np.log10(np.abs(r))) ** 2)), np.sqrt(np.mean(np.degrees(np.angle(r)) ** 2))


@pytest.mark.parametrize("axis, offset", [("Y", 0.01), ("A", 0.1)])
def test_a_measurement_with_offset_speed_meets_the_linearisation_about_sliding(machine, axis, offset):
    # RMS over the lines from 10 Hz to 1 kHz (coherence > 0.9). With the offset the measurement's
    # own error (the integrator at the current cycle, the pose travelled: 6.4 mm or 3.7 deg, the
    # friction's zone touched by the vibration near the A resonances at 270-350 Hz) stays below
    # 0.3 dB and 1.5 deg; measured Y 0.05 dB / 0.08 deg, A 0.17 dB / 0.73 deg. At rest the
    # guides hold the slide on their pre-sliding spring and the bearings stick and slip: measured
    # Y 1.9 dB / 13 deg, A 0.6 dB / 4.8 deg.
    mag, ph = _deviation(machine, axis, offset)
    assert mag < 0.3 and ph < 1.5, (mag, ph)
    mag0, ph0 = _deviation(machine, axis, 0.0)
    assert ph0 > 3.0 and ph0 > 4.0 * ph and mag0 > 3.0 * mag, (mag0, ph0, mag, ph)


def test_the_start_pose_puts_the_middle_of_the_averaged_periods_at_the_pose(machine):
    st = MeasurementSettings(offset_speed={"Y": 0.01, "A": 0.1}, **SHORT)
    T = st.duration(machine, "plant")
    y0 = measurement_start_pose(machine, POSE, "Y", "plant", st).y
    # the travel to the middle of the averaged periods, integrated here from the offset's speed
    # (brought in over the first half of the first of the five periods): the pose
    assert st.offset_ramp(machine, "plant") == pytest.approx(T / 10, rel=1e-12)
    t = np.linspace(0.0, T * (3 + 1) / 5, 400001)
    speed, _ = offset_profile(1.0, t, T / 10)
    to_middle = np.trapezoid(speed, t)
    assert np.isclose(y0 + 0.01 * to_middle, POSE.y, rtol=0, atol=1e-9)
    a0 = measurement_start_pose(machine, POSE, "A", "plant", st).a
    assert np.isclose(a0 + 0.1 * to_middle, POSE.a, rtol=0, atol=1e-9)
    # the closed position loop: its position setpoint ramps from the start (no ramp of the speed)
    Tp = st.duration(machine, "position_closed")
    assert st.offset_ramp(machine, "position_closed") == 0.0
    yp = measurement_start_pose(machine, POSE, "Y", "position_closed", st).y
    assert np.isclose(yp + 0.01 * Tp * (3 + 1) / 5, POSE.y, rtol=0, atol=1e-12)
    # a travel that leaves y_axis.travel is refused, naming the key
    fast = MeasurementSettings(offset_speed={"Y": 5.0}, **SHORT)
    with pytest.raises(ValueError, match="y_axis.travel"):
        measurement_start_pose(machine, fd.Pose(y=0.0, a_deg=0.0), "Y", "plant", fast)


def test_the_offset_starts_from_rest_without_a_step_and_its_travel_is_its_integral():
    # the speed rises from 0 to v over the ramp, its first three derivatives 0 at both ends
    # (finite differences of the profile itself), then holds v; the travel is the speed's
    # integral (trapezoidal rule on a fine grid: error O(h^2) ~ 1e-12 of v T)
    v, T = 0.01, 0.128
    t = np.linspace(0.0, 2 * T, 800001)
    speed, travel = offset_profile(v, t, T)
    assert speed[0] == 0.0 and np.all(speed[t >= T] == v) and np.all(np.diff(speed) >= 0.0)
    h = t[1] - t[0]
    for k in (1, 2, 3):
        d = np.diff(speed, k) / h ** k
        scale = np.abs(d).max()
        assert abs(d[0]) < 1e-3 * scale and abs(d[np.searchsorted(t, T) - k - 1]) < 1e-3 * scale, k
    integral = np.concatenate([[0.0], np.cumsum(0.5 * h * (speed[1:] + speed[:-1]))])
    np.testing.assert_allclose(travel, integral, rtol=0, atol=1e-9 * v * T)
    assert travel[-1] == pytest.approx(v * (2 * T - T / 2), rel=1e-12)


def test_the_default_measurement_travels_12_2_mm_or_7_0_deg(machine):
    # docs/commissioning.md: at its defaults the simulated measurement of a plant or a speed loop
    # lasts five periods (three settling, two averaged) of a PRBS of 2^11 - 1 speed cycles of
    # 125 us: 1.28 s, over which an offset of 0.01 m/s, brought in over the first half period
    # (0.128 s, half of it lost), travels 12.15 mm and one of 0.1 rad/s 6.96 deg
    st = MeasurementSettings(offset_speed={"Y": 0.01, "A": 0.1})
    assert st.duration(machine, "plant") == pytest.approx(5 * 2047 * 125e-6, rel=1e-12)
    assert st.travel(machine, "speed_closed", "Y") == pytest.approx(0.012154, abs=5e-7)
    assert np.degrees(st.travel(machine, "plant", "A")) == pytest.approx(6.964, abs=5e-4)


def test_the_linearisation_at_rest_adds_the_presliding_spring_damper(machine):
    # "rest": the Coulomb connectors stick, their bristle stiffness and damping on their
    # coordinates; the expected matrices are assembled here from the connectors' markers and the
    # machine data
    model = build_machine(machine, POSE, model="rigid", backlash=False)
    mbs = model.mbs
    slide, rest = linearize(model, "sliding"), linearize(model, {"Y": "rest", "A": "sliding"})
    N = slide.nullspace
    expected_K, expected_D = np.zeros_like(slide.K), np.zeros_like(slide.D)
    for name, obj in model.coulomb.items():
        if not name.startswith("guides"):
            continue
        c = mbs.GetObject(obj.spring)
        e = np.zeros(N.shape[1])
        for sign, mk in zip((-1.0, 1.0), c["markerNumbers"]):
            mkr = mbs.GetMarker(mk)
            if mbs.GetNode(mkr["nodeNumber"])["nodeType"] != "PointGround":
                e[mbs.GetNodeODE2Index(mkr["nodeNumber"]) + mkr["coordinate"]] += sign
        expected_K += c["stiffness"] * np.outer(N @ e, N @ e)
        expected_D += c["damping"] * np.outer(N @ e, N @ e)
    guides = machine.friction("Y")
    assert np.isclose(sum(mbs.GetObject(o.spring)["stiffness"] for n, o in model.coulomb.items()
                          if n.startswith("guides")), machine.y_axis.guide_coulomb / machine.y_axis.presliding_range)
    assert np.isclose(sum(mbs.GetObject(o.spring)["damping"] for n, o in model.coulomb.items()
                          if n.startswith("guides")), guides.damping)
    np.testing.assert_allclose(rest.K - slide.K, expected_K, atol=1e-6 * np.abs(expected_K).max())
    np.testing.assert_allclose(rest.D - slide.D, expected_D, atol=1e-6 * np.abs(expected_D).max())
def test_the_report_records_the_amplitudes_and_the_offset():
    from feeddrive.studies.frf.report import measurement_text

    st = MeasurementSettings(offset_speed={"Y": 0.01, "A": 0.0}, torque_amplitude={"Y": 4.0, "A": 3.0})
    text = measurement_text(st.as_dict())
    assert "torque Y 4 N m, A 3 N m" in text and "Offset speed: Y 0.01 m/s (the measured axis slides" in text
    assert "Offset speed: none (at rest)" in measurement_text(MeasurementSettings().as_dict())
    with pytest.raises(ValueError, match="offset_speed"):
        MeasurementSettings(offset_speed={"Y": float("nan")})
    with pytest.raises(ValueError, match="torque_amplitude"):
        MeasurementSettings(torque_amplitude={"Y": -1.0})
