"""Loop metrics referenced to the low-frequency asymptote of the transfer function, not to the
grid: closed forms, two grids of one transfer function (the FRF study and the tuner on the
reference machine), the simulated measurement against the linearised FRF.
"""
import math

import numpy as np
import pytest

from feeddrive.analysis.asymptote import (ASYMPTOTE_FREQUENCIES_HZ, LowFrequencyAsymptote, asymptote_from_values,
                                          fitted_asymptote, model_asymptote)
from feeddrive.analysis.metrics import bandwidth, resonance_peak
from feeddrive.config.pose import Pose
from feeddrive.control.drive import DrivePars
from feeddrive.control.tune_data import PlantCase, SpeedSettings, default_frequencies
from feeddrive.control.tune_loops import AxisLoops
from feeddrive.studies.frf import DEFAULT_POSE, MeasurementSettings, axis_frfs, simulated_axis_frfs
from feeddrive.studies.frf.linearised import default_f_max
from feeddrive.studies.frf.result import frf_metrics

# a spring to ground under a PI speed loop (motor side): J s^2 + d s + k, K_p (1 + 1/(T_n s))
J, D, K = 0.05, 0.01, 400.0          # kg m^2, N m s/rad, N m/rad
KP, TN = 10.0, 0.01                  # N m s/rad, s
#: the level of the closed form, |T|^2 = |T(0)|^2 / 2 (the "-3 dB" of the metrics is -3.000 dB)
HALF_POWER_DB = -10 * math.log10(2)


def spring_loop(f):
    """Closed speed loop ``K_p (T_n s + 1) / (T_n J s^2 + T_n (d + K_p) s + T_n k + K_p)``."""
    s = 2j * np.pi * np.asarray(f, float)
    return KP * (TN * s + 1) / (TN * J * s ** 2 + TN * (D + KP) * s + TN * K + KP)


def spring_loop_closed_form():
    """Its zero-frequency gain ``K_p / (T_n k + K_p)`` and half-power frequency (Hz): with
    ``A = T_n k + K_p``, ``B = T_n J``, ``C = T_n (d + K_p)`` and ``x = w^2``,
    ``|T|^2 = |T(0)|^2 / 2`` is ``B^2 x^2 + (C^2 - 2 A B - 2 A^2 T_n^2) x - A^2 = 0``."""
    A, B, C = TN * K + KP, TN * J, TN * (D + KP)
    q = C ** 2 - 2 * A * B - 2 * A ** 2 * TN ** 2
    x = (-q + math.sqrt(q * q + 4 * B ** 2 * A ** 2)) / (2 * B ** 2)
    return KP / A, math.sqrt(x) / (2 * math.pi)


def test_spring_to_ground_closed_form():
    """A closed speed loop whose zero-frequency gain is below 1 (-2.9 dB: the spring takes part of
    the PI's integral action): its asymptote from the model is the closed-form gain (1e-9: the
    next term changes it in second order of w at 1e-4 Hz); the -3 dB point referenced to it is
    the closed-form one within 1e-4 on grids from 1 Hz and from 4 Hz (the local cubic of the
    crossing on 300 lines) and within 1e-3 with the asymptote fitted to the lowest lines (an
    exact 1/2 rational function); a fixed 0 dB reference reads a bandwidth 26 % lower, or none on
    a grid from 60 Hz."""
    dc, f3 = spring_loop_closed_form()
    assert 20 * math.log10(dc) == pytest.approx(-2.92, abs=0.01) and f3 == pytest.approx(66.99, abs=0.01)
    a = model_asymptote(spring_loop)
    assert a.order == 0 and a.source == "model"
    assert a.dc_gain == pytest.approx(dc, rel=1e-9)
    for f0 in (1.0, 4.0):
        f = np.geomspace(f0, 2000.0, 300)
        T = spring_loop(f)
        assert bandwidth(f, T, HALF_POWER_DB, reference=a) == pytest.approx(f3, rel=1e-4)
        assert bandwidth(f, T, HALF_POWER_DB) == pytest.approx(f3, rel=1e-3)   # fitted to the lowest lines
        assert fitted_asymptote(f, T, order=0).dc_gain == pytest.approx(dc, rel=1e-6)
        assert bandwidth(f, T, reference=1.0) == pytest.approx(49.28, abs=0.01)   # 0 dB: the wrong bandwidth
    # on a grid that starts above the 0-dB-referenced -3 dB point (49 Hz), 0 dB puts it below the grid
    f = np.geomspace(60.0, 2000.0, 300)
    assert math.isnan(bandwidth(f, spring_loop(f), reference=1.0))
    assert bandwidth(f, spring_loop(f), HALF_POWER_DB, reference=a) == pytest.approx(f3, rel=1e-4)


def test_asymptote_orders_and_errors():
    """Leading terms of an integrator plant 1/(J s) (order -1), a damped one 1/(J s + d) (order 0,
    gain 1/d, corner 3.2 Hz) and a spring s/(J s^2 + d s + k) (order +1, gain 1/k), from the model
    and fitted to lines below their corners (1e-6); a model whose slowest pole (0.001 Hz) lies
    among the evaluation frequencies is refused, naming the response."""
    w = lambda f: 2j * np.pi * np.asarray(f, float)  # noqa: E731
    for H, order, gain in ((lambda f: 1 / (J * w(f)), -1, 1 / J), (lambda f: 1 / (J * w(f) + 1.0), 0, 1.0),
                           (lambda f: w(f) / (J * w(f) ** 2 + D * w(f) + K), 1, 1 / K)):
        a = model_asymptote(H)
        assert a.order == order and abs(a.gain) == pytest.approx(gain, rel=1e-6)
        f = np.geomspace(0.05, 0.5, 30)
        b = fitted_asymptote(f, H(f))
        assert b.order == order and abs(b.gain) == pytest.approx(gain, rel=1e-6)
    slow = lambda f: 1 / (1 + w(f) / (2 * np.pi * 1e-3))  # noqa: E731
    with pytest.raises(ValueError, match="slow response.*not reached its low-frequency asymptote"):
        model_asymptote(slow, what="the slow response")
    with pytest.raises(ValueError, match="gain must be finite and nonzero"):
        LowFrequencyAsymptote(0.0)


def test_resonance_peak_at_zero_frequency_and_above():
    """A first-order loop never rises above its asymptote: its peak is at 0 Hz, 0 dB, on every
    grid; a PT2 with damping 0.2 peaks 1/(2 zeta sqrt(1 - zeta^2)) = 8.14 dB above its
    zero-frequency gain (0.5 here) at w_n sqrt(1 - 2 zeta^2), within 1e-3 dB and 1e-3."""
    for f0 in (1.0, 4.0):
        f = np.geomspace(f0, 1000.0, 200)
        p = resonance_peak(f, 1 / (1 + 2j * np.pi * f / (2 * np.pi * 10.0)), reference=1.0)
        assert p.f_hz == 0.0 and p.relative_db == 0.0
        zeta, fn = 0.2, 50.0
        s = 2j * np.pi * f
        wn = 2 * np.pi * fn
        T = 0.5 * wn ** 2 / (s ** 2 + 2 * zeta * wn * s + wn ** 2)
        p = resonance_peak(f, T, reference=model_asymptote(
            lambda x: 0.5 * wn ** 2 / ((2j * np.pi * x) ** 2 + 2 * zeta * wn * 2j * np.pi * x + wn ** 2)))
        assert p.relative_db == pytest.approx(-20 * math.log10(2 * zeta * math.sqrt(1 - zeta ** 2)), abs=1e-3)
        assert p.f_hz == pytest.approx(fn * math.sqrt(1 - 2 * zeta ** 2), rel=1e-3)
        assert p.magnitude_db == pytest.approx(p.relative_db + 20 * math.log10(0.5), abs=1e-9)


@pytest.fixture(scope="module")
def two_grids(reference_machine):
    """Linearised FRF metrics of the reference machine (rigid, Y = 0, A = 90 deg) on log grids of
    400 lines from 1 Hz and from 4 Hz to just below the speed cycle's Nyquist frequency."""
    m = reference_machine
    out = {}
    for f0 in (1.0, 4.0):
        f = np.geomspace(f0, default_f_max(m), 400)
        out[f0] = {a: axis_frfs(m, DEFAULT_POSE, a, f, "rigid") for a in ("Y", "A")}
    return out


@pytest.mark.parametrize("axis", ["Y", "A"])
def test_frf_loop_metrics_are_the_same_on_two_grids(two_grids, axis):
    """Every loop metric of the FRF study from the grid starting at 1 Hz and at 4 Hz: bandwidths,
    crossovers and the peak frequency within 1 % (measured at most 0.07 %: the grids' different
    lines), margins within 0.05 dB / 0.05 deg, relative peaks within 0.01 dB; both closed loops'
    asymptotes from the model, the same on both grids. Referenced to the lowest line, the Y
    position-loop bandwidth read 5.28 and 7.87 Hz."""
    r1, r4 = two_grids[1.0][axis], two_grids[4.0][axis]
    m1, m4 = frf_metrics(r1), frf_metrics(r4)
    for k in ("speed_closed", "position_closed"):
        assert r1[k].asymptote.source == "model" and r1[k].asymptote == r4[k].asymptote
        assert r1[k].asymptote.dc_gain == pytest.approx(1.0, abs=5e-4)     # within 0.004 dB
    for key in m1:
        if "plant_res" in key or "coherent" in key:
            continue
        v1, v4 = float(m1[key]), float(m4[key])
        if key.endswith("_hz"):
            assert v4 == pytest.approx(v1, rel=0.01, abs=1e-12), key
        elif key.endswith("_deg") or "_gm_" in key:
            assert v4 == pytest.approx(v1, abs=0.05), key
        else:
            assert v4 == pytest.approx(v1, abs=0.01), key
    assert m1[f"{axis}_bw_position_hz"] == pytest.approx(5.07 if axis == "Y" else 12.66, abs=0.01)
    assert m1[f"{axis}_peak_position_hz"] == 0.0     # nothing above the asymptote: the peak is at DC


@pytest.fixture(scope="module")
def tuner_cases(reference_machine):
    from feeddrive.studies.tune import axis_cases, axis_loops

    out = {}
    for f0 in (1.0, 4.0):
        cases = axis_cases(reference_machine, "A", (Pose(y=0.3, a_deg=90.0),), "rigid",
                           default_frequencies(600, f_min=f0))
        out[f0] = axis_loops(reference_machine, "A", cases)
    return out


def test_tuner_figures_are_the_same_on_two_grids(reference_machine, tuner_cases):
    """The tuner's figures of the shipped A gains (Y = 0.3 m, A = 90 deg, rigid) from grids
    starting at 1 Hz and at 4 Hz: speed and position bandwidths within 1 %, margins within
    0.05 dB / deg, peaks within 0.01 dB; the asymptotes come from the plant at 0.01..0.0001 Hz."""
    d = DrivePars.from_machine(reference_machine, reference_machine.axis_drives("A")[0])
    s = SpeedSettings(d.K_pn, d.T_nn, tuple(reference_machine.drives[d.name].control.current_filters))
    K_v = d.K_v
    e1, e4 = (tuner_cases[f0].evaluate_position(0, s, K_v) for f0 in (1.0, 4.0))
    for k in ("bandwidth_hz", "position_bandwidth_hz"):
        assert getattr(e4, k) == pytest.approx(getattr(e1, k), rel=0.01), k
    for k in ("phase_margin_deg", "gain_margin_db", "position_phase_margin_deg", "position_gain_margin_db"):
        assert getattr(e4, k) == pytest.approx(getattr(e1, k), abs=0.05), k
    for k in ("peak_db", "position_peak_db"):
        assert getattr(e4, k) == pytest.approx(getattr(e1, k), abs=0.01), k
    refs = tuner_cases[1.0].asymptotes(0, s)
    assert all(r.source == "model" and r.dc_gain == pytest.approx(1.0, abs=1e-3) for r in refs)


def test_tuner_reference_of_a_spring_to_ground(reference_machine):
    """The tuner's closed speed loop of a drive on the plant ``s / (J s^2 + d s + k)``: at zero
    frequency the discrete chain (PI, delays, hold, closed current loop) reduces to the
    continuous PI's ``K_p / (T_n k + K_p)`` (the current loop's integral action removes the
    back-EMF term), which its asymptote from ``f_low`` meets within 1e-6; the bandwidth from grids
    starting at 1 Hz and at 4 Hz agrees within 1 %, and lies above the 0-dB-referenced one."""
    d = DrivePars.from_machine(reference_machine, "Y1")
    s = SpeedSettings(KP, TN)
    fl = np.sort(np.asarray(ASYMPTOTE_FREQUENCIES_HZ))

    def plant(f):
        w = 2j * np.pi * np.asarray(f, float)
        return (w / (J * w ** 2 + D * w + K))[:, None, None]

    bws = []
    for f0 in (1.0, 4.0):
        f = default_frequencies(800, f_min=f0)
        loops = AxisLoops([d], [], [PlantCase("spring", f, plant(f), None, "model", fl, plant(fl))])
        ref = loops.asymptotes(0, s)[0]
        assert ref.dc_gain == pytest.approx(KP / (TN * K + KP), rel=1e-6)
        e = loops.evaluate_speed(0, s)
        bws.append(e.bandwidth_hz)
        T = loops.speed_matrices(0, s)[2][:, 0]
        assert bandwidth(f, T, reference=1.0) < 0.9 * e.bandwidth_hz or math.isnan(bandwidth(f, T, reference=1.0))
    assert bws[1] == pytest.approx(bws[0], rel=0.01)


def test_measured_case_takes_the_fitted_plant_asymptote():
    """A measured plant (a free two-mass system, 0.012 + 0.012 kg m^2, 600 Hz, lines from 2 Hz):
    the case's plant at f_low is the fitted leading term ``1 / ((J_1 + J_2) s)`` within 1e-6
    (the extrapolation from 2 Hz to 0.0001 Hz of an exact rational function)."""
    J1 = J2 = 0.012
    c = (2 * math.pi * 600.0) ** 2 * J1 * J2 / (J1 + J2)
    f = np.geomspace(2.0, 3000.0, 900)
    s = 2j * np.pi * f
    H = (J2 * s ** 2 + 0.25 * s + c) / (s * (J1 * J2 * s ** 2 + 0.25 * (J1 + J2) * s + c * (J1 + J2)))
    case = PlantCase.measured("m", f, H)
    w = 2j * np.pi * case.f_low
    assert np.allclose(case.G_low[:, 0, 0], 1 / ((J1 + J2) * w), rtol=1e-6, atol=0)


def test_asymptote_from_values_in_any_order():
    """The asymptote of values given at the low frequencies in increasing order equals the
    model's (the tuner's f_low is increasing)."""
    fl = np.sort(np.asarray(ASYMPTOTE_FREQUENCIES_HZ))
    assert asymptote_from_values(fl, spring_loop(fl)) == model_asymptote(spring_loop)


@pytest.mark.slow
@pytest.mark.parametrize("axis", ["Y", "A"])
def test_simulated_measurement_bandwidth_meets_the_linearised(reference_without_coulomb, axis):
    """The simulated NC measurement (rigid Exudyn machine without its Coulomb friction, default
    PRBS: speed-loop lines from 3.9 Hz, 3.9 Hz apart; position-loop lines from 1.96 Hz) against the
    linearised FRF (400 log lines from 1 Hz): both closed loops' bandwidths within 1 % (measured
    at most 0.15 %: the crossing's cubic on the measurement's coarse lines), referenced to the
    linearised model's asymptote at the same pose; the asymptote fitted to the measurement's
    own lowest lines (a measured FRF without a model) within 0.01 dB of it. Referenced to the
    lowest line, the A speed loop read 17.5 Hz against 19.3 Hz."""
    m = reference_without_coulomb
    sim = simulated_axis_frfs(m, DEFAULT_POSE, axis, "rigid", settings=MeasurementSettings())
    lin = axis_frfs(m, DEFAULT_POSE, axis, None, "rigid")
    ms, ml = frf_metrics(sim), frf_metrics(lin)
    for tag, kind in (("speed", "speed_closed"), ("position", "position_closed")):
        key = f"{axis}_bw_{tag}_hz"
        assert ms[key] == pytest.approx(ml[key], rel=0.01), key
        fr = sim[kind]
        ok = fr.valid(0.9) & (fr.f < fr.nyquist_hz)
        assert fr.asymptote == lin[kind].asymptote
        fit = fitted_asymptote(fr.f[ok], fr.H[ok], order=0)
        assert 20 * math.log10(fit.dc_gain / fr.asymptote.dc_gain) == pytest.approx(0.0, abs=0.01), kind
