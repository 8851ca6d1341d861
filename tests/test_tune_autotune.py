"""The tuner core (feeddrive.control.autotune) on plants built here from formulas (no Exudyn).

The open loops are assembled in the tests from the plant and the returned gains with their own
discrete formulas (PI, Tustin biquads, RL circuit, delays, hold), independent of
feeddrive.control.freqresp / filters.
"""
import math

import numpy as np
import pytest

from feeddrive import load_machine, reference_machine_path
from feeddrive.control.autotune import notch_filters, resonance_clusters, tune_axis_loops
from feeddrive.control.tune_data import PlantCase, SpeedSettings, TuneBounds, TuneRequirements, TuningInfeasibleError
from feeddrive.control.tune_loops import AxisLoops
from feeddrive.control.drive import DrivePars
from feeddrive.analysis.metrics import bandwidth, resonance_peak, stability_margins

F = np.geomspace(1.0, 3900.0, 1500)
# motor, load (kg m^2), spring (N m/rad: resonance 600 Hz), damping (N m s/rad)
J1, J2 = 0.012, 0.012
C_SPRING, D_SPRING = (2 * math.pi * 600.0) ** 2 * J1 * J2 / (J1 + J2), 0.25


def two_mass(f, J1=J1, J2=J2, c=C_SPRING, d=D_SPRING):
    """Motor speed per motor torque of a free two-mass system (rad/s per N m)."""
    s = 2j * np.pi * np.asarray(f)
    return (J2 * s ** 2 + d * s + c) / (s * (J1 * J2 * s ** 2 + d * (J1 + J2) * s + c * (J1 + J2)))


def f_resonance(J1=J1, J2=J2, c=C_SPRING):
    return math.sqrt(c * (J1 + J2) / (J1 * J2)) / (2 * math.pi)


@pytest.fixture(scope="module")
def drive():
    return DrivePars.from_machine(load_machine(reference_machine_path()), "Y1")


# -- independent discrete formulas ---------------------------------------------------------
def z_of(f, T):
    return np.exp(2j * np.pi * np.asarray(f) * T)


def own_pi(K, Tn, T, f):
    z = z_of(f, T)
    return K * (1 + T / (Tn * (z - 1)))


def own_biquad(num, den, w0, T, f):
    """Continuous (s^2, s, 1) coefficients -> Tustin prewarped at w0, evaluated at z."""
    z = z_of(f, T)
    s = w0 / math.tan(w0 * T / 2) * (z - 1) / (z + 1)
    return (num[0] * s ** 2 + num[1] * s + num[2]) / (den[0] * s ** 2 + den[1] * s + den[2])


def own_filter(cfg, T, f):
    wp = 2 * math.pi * cfg.frequency
    den = (1 / wp ** 2, 2 * cfg.damping / wp, 1.0)
    if cfg.type == "lowpass":
        return own_biquad((0, 0, 1.0), den, wp, T, f)
    wz = 2 * math.pi * (cfg.zero_frequency or cfg.frequency)
    return own_biquad((1 / wz ** 2, 2 * cfg.zero_damping / wz, 1.0), den, wp, T, f)


def own_current_loop(d, f):
    """Closed current loop (T_i, Y_e) from the exact RL discretisation, 1 + 1 samples of delay."""
    Tc = d.current.cycle
    a = math.exp(-d.R * Tc / d.L)
    b = (1 - a) / d.R
    m = (1 - a) * d.L / (d.R * Tc)
    h = (1 - m) / d.R
    z = z_of(f, Tc)
    P_end, P_mean = b / (z - a), m * b / (z - a) + h
    Ci = own_pi(d.K_pi, d.T_ni, Tc, f)
    S = 1 / (1 + P_end * Ci / z ** 2)
    return P_mean * S * Ci / z, P_mean * S * d.k_T


def own_open_loop(d, settings, G, f):
    """L = (T_i H_n D_n C_n M_n + k_T Y_e) G of one drive."""
    Tn, Tc = d.speed.cycle, d.current.cycle
    C = own_pi(settings.K_pn, settings.T_nn, Tn, f)
    for cfg in settings.filters:
        C = C * own_filter(cfg, Tn, f)
    N = int(round(Tn / Tc))
    zc = z_of(f, Tc)
    H = (1 - zc ** -N) / (N * (1 - zc ** -1))
    Ti, Ye = own_current_loop(d, f)
    zn = z_of(f, Tn)
    if d.emf_precontrol:   # k_E w_meas: speed measurement delay, held over the speed cycle, computation delay
        Ye = Ye * (1 - zc ** -d.current.computation_delay * zn ** -d.speed.measurement_delay * H)
    B = Ti * H * C / zn
    return B / zn * G + d.k_T * Ye * G, B


# -- tests --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def tuned_two_mass(drive):
    G = two_mass(F)
    loops = AxisLoops([drive], [], [PlantCase("two-mass", F, G[:, None, None])])
    return tune_axis_loops(loops, axis="test"), G


def test_notch_lands_on_the_two_mass_resonance(tuned_two_mass):
    r, _ = tuned_two_mass
    notches = [f for f in r.settings.filters if f.type == "notch"]
    assert notches, r.settings
    fr = f_resonance()
    assert min(abs(n.frequency - fr) / fr for n in notches) < 0.02
    assert r.clusters and abs(r.clusters[0].f_center - fr) / fr < 0.02


def test_reported_margins_equal_independent_open_loop(tuned_two_mass, drive):
    r, G = tuned_two_mass
    L, B = own_open_loop(drive, r.settings, G, F)
    m = stability_margins(F, L)
    e = r.after[0]
    assert m.n_gain_crossovers == 1          # where loop_margins and stability_margins must agree
    assert e.phase_margin_deg == pytest.approx(m.phase_margin_deg, abs=1e-6)
    assert e.gain_margin_db == pytest.approx(m.gain_margin_db, abs=1e-6)
    assert e.f_gain_crossover_hz == pytest.approx(m.f_gain_crossover_hz, rel=1e-6)
    # closed speed loop T = G B / (1 + L): bandwidth and peak as reported
    T = G * B / (1 + L)
    assert e.bandwidth_hz == pytest.approx(bandwidth(F, T), rel=1e-6)
    assert e.peak_db == pytest.approx(resonance_peak(F, T).relative_db, abs=1e-6)
    req = r.requirements
    assert m.phase_margin_deg >= req.phase_margin_deg - 1e-9
    assert m.gain_margin_db >= req.gain_margin_db - 1e-9
    assert resonance_peak(F, T).relative_db <= req.max_peak_db + 1e-9


def test_tuned_two_mass_beats_a_filterless_design(tuned_two_mass, drive):
    """Without the notch the same requirements allow less bandwidth (the resonance limits it)."""
    r, G = tuned_two_mass
    loops = AxisLoops([drive], [], [PlantCase("two-mass", F, G[:, None, None])])
    try:
        no_notch = tune_axis_loops(loops, bounds=TuneBounds(max_notches=0))
    except TuningInfeasibleError as exc:     # without a notch the requirements cannot be met at all
        assert abs(exc.resonance_hz - f_resonance()) / f_resonance() < 0.02
        return
    assert not [f for f in no_notch.settings.filters if f.type == "notch"]
    assert r.worst_bandwidth_hz > no_notch.worst_bandwidth_hz


def test_impossible_requirement_names_case_and_resonance(drive):
    G = two_mass(F)
    loops = AxisLoops([drive], [], [PlantCase("pose P", F, G[:, None, None])])
    req = TuneRequirements(phase_margin_deg=89.0, min_bandwidth_hz=1000.0)
    with pytest.raises(TuningInfeasibleError) as ei:
        tune_axis_loops(loops, req, axis="Y")
    msg = str(ei.value)
    assert "pose P" in msg and "axis Y" in msg
    assert ei.value.case == "pose P"
    assert abs(ei.value.resonance_hz - f_resonance()) / f_resonance() < 0.02
    assert f"{ei.value.resonance_hz:.1f} Hz" in msg


def test_margins_phase_lead_crossing_and_conditional_stability():
    # a loop crossing 0 dB at +40 deg phase: 140 deg away from -1
    f = np.geomspace(1, 1000, 800)
    L = 2.0 * np.exp(1j * np.radians(40.0)) * (f / 10.0) ** -1.0
    assert stability_margins(f, L).phase_margin_deg == pytest.approx(140.0, abs=1e-6)
    s = 2j * np.pi * f
    w = 2 * np.pi
    base = (1 + s / (w * 0.3)) / (1 + s / (w * 1.5)) / s ** 2 * np.exp(-s * 2e-4)
    # conditionally stable: the phase dips below -180 deg with |L| >> 1 and comes back before the
    # gain crossover (a gain-reduction margin, not counted); the margin is at the crossing with |L| < 1
    L3 = 3e4 * base * ((1 + s / (w * 8)) / (1 + s / (w * 3))) ** 2 * (1 + s / (w * 20)) / (1 + s / (w * 200))
    lm = stability_margins(f, L3)
    assert 0 < lm.gain_margin_db
    mag, ph = 20 * np.log10(abs(L3)), np.degrees(np.unwrap(np.angle(L3)))
    k = [i for i in range(f.size - 1) if (ph[i] + 180) * (ph[i + 1] + 180) < 0 and mag[i] < 0]
    assert len(k) == 1 and lm.gain_margin_db == pytest.approx(-mag[k[0]], abs=0.1)
    # the same lag without the lead back: -1 encircled -> negative gain margin
    L2 = 3e5 * base * ((1 + s / (w * 60)) / (1 + s / (w * 6))) ** 2
    assert stability_margins(f, L2).gain_margin_db < 0


def test_resonance_clusters_cover_the_pose_spread(drive):
    cases = [PlantCase(f"p{i}", F, two_mass(F, c=C_SPRING * k)[:, None, None])
             for i, k in enumerate((1.0, 1.08, 1.16))]
    cl = resonance_clusters(cases)
    fr = [f_resonance(c=C_SPRING * k) for k in (1.0, 1.08, 1.16)]
    assert len(cl) == 1
    assert cl[0].f_lo == pytest.approx(fr[0], rel=0.01) and cl[0].f_hi == pytest.approx(fr[2], rel=0.01)
    assert {m[0] for m in cl[0].members} == {"p0", "p1", "p2"}
    n = notch_filters(cl, [0.0])[0]
    assert n.frequency == pytest.approx(math.sqrt(fr[0] * fr[2]), rel=0.01)
    assert 2 * n.damping * n.frequency >= (fr[2] - fr[0])    # the notch is at least as wide as the spread
    # separate resonances stay separate
    far = [PlantCase("a", F, two_mass(F)[:, None, None]), PlantCase("b", F, two_mass(F, c=4 * C_SPRING)[:, None, None])]
    assert len(resonance_clusters(far)) == 2


def test_tuner_is_deterministic(drive):
    G = two_mass(F[::3])
    loops = AxisLoops([drive], [], [PlantCase("x", F[::3], G[:, None, None])])
    a, b = tune_axis_loops(loops), tune_axis_loops(loops)
    assert a.settings == b.settings and a.K_v == b.K_v


def test_requirements_are_validated():
    with pytest.raises(ValueError, match="phase_margin_deg"):
        TuneRequirements(phase_margin_deg=95.0)
    with pytest.raises(ValueError, match="gain_margin_db"):
        TuneRequirements(gain_margin_db=-1.0)
    with pytest.raises(ValueError, match="G must|expected f"):
        PlantCase("bad", F, np.ones((3, 1, 1)))


def test_speed_settings_controller_matches_own_formulas(drive):
    s = SpeedSettings(3.0, 8e-3, tuple(notch_filters(resonance_clusters(
        [PlantCase("x", F, two_mass(F)[:, None, None])]), [0.2])))
    loops = AxisLoops([drive], [], [PlantCase("x", F, two_mass(F)[:, None, None])])
    C = own_pi(3.0, 8e-3, drive.speed.cycle, F) * own_filter(s.filters[0], drive.speed.cycle, F)
    assert np.allclose(loops.controller(s, F), C, rtol=1e-10, atol=0)
