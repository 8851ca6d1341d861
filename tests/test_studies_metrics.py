"""Tests of feeddrive.analysis.metrics against closed forms.

Time domain: a move with a known following-error shape and a damped sine (or exponential)
after the end of the move. Frequency domain: first-order and PT2 closed loops, an integrator
with dead time, K/(s+1)^3, and a loop with three gain crossovers whose reference margins come
from root finding on the analytic expression (not from the grid).
"""
import math

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from feeddrive.analysis.metrics import (LINEAR_TOLERANCE_M, ROTARY_TOLERANCE_RAD, Margins,
                                       PositioningMetrics, bandwidth, end_of_move,
                                       phase_bandwidth, plant_resonances, positioning_metrics,
                                       resonance_peak, stability_margins, standstill_metrics,
                                       tolerance_for)

# ------------------------------------------------------------------------ tolerances ---


def test_tolerance_for_axes():
    assert tolerance_for("linear") == 1e-6 == LINEAR_TOLERANCE_M
    assert tolerance_for("Y") == tolerance_for("y2") == 1e-6
    assert tolerance_for("rotary") == tolerance_for("A1") == ROTARY_TOLERANCE_RAD
    assert ROTARY_TOLERANCE_RAD == pytest.approx(4.84813681109536e-06, rel=1e-12)   # 1"
    with pytest.raises(ValueError, match="unknown axis 'Q'"):
        tolerance_for("Q")


# ------------------------------------------------------------------------ positioning ---
DT = 1e-4
T_MOVE = 0.5
STROKE = 0.1        # m
E0 = 2e-4           # following-error peak during the move, m
A = 5e-5            # amplitude of the residual vibration, m
SIGMA = 8.0         # decay rate, 1/s
OMEGA = 2 * np.pi * 20.0


def move(direction=1.0, residual="sine", creep=0.0):
    """Setpoint: cosine ramp of STROKE over [0, T_MOVE]; actual: setpoint - E0 sin^2(pi t/T)
    during the move (peak E0 at T/2), then end + A e^{-sigma tau} sin(omega tau) (or
    A e^{-sigma tau}) + creep tau after it. Continuous at T_MOVE for the sine."""
    t = np.arange(0.0, 2.0 + DT / 2, DT)
    s = direction * STROKE * np.where(t < T_MOVE, 0.5 * (1 - np.cos(np.pi * t / T_MOVE)), 1.0)
    tau = t - T_MOVE
    during = s - direction * E0 * np.sin(np.pi * t / T_MOVE) ** 2
    env = A * np.exp(-SIGMA * tau)
    after = env * np.sin(OMEGA * tau) if residual == "sine" else env
    x = np.where(t < T_MOVE, during, s[-1] + direction * (after + creep * tau))
    return t, s, x


def first_peak():
    tau = math.atan(OMEGA / SIGMA) / OMEGA
    return tau, A * math.exp(-SIGMA * tau) * OMEGA / math.hypot(OMEGA, SIGMA)


def settling_reference(tol):
    """Last time |A e^{-s tau} sin(w tau)| = tol, by root finding on the analytic signal."""
    tau1, p1 = first_peak()
    k = math.floor(math.log(p1 / tol) / (SIGMA * math.pi / OMEGA))   # last peak above tol
    tau_k = tau1 + k * math.pi / OMEGA
    zero = (k + 1) * math.pi / OMEGA
    return brentq(lambda u: abs(A * math.exp(-SIGMA * u) * math.sin(OMEGA * u)) - tol, tau_k, zero,
                  xtol=1e-12)


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_positioning_metrics_of_damped_sine(direction):
    t, s, x = move(direction)
    m = positioning_metrics(t, s, x, axis="Y")
    assert isinstance(m, PositioningMetrics)
    assert m.t_end == pytest.approx(T_MOVE, abs=DT / 2)        # detected from the setpoint
    assert m.end_position == pytest.approx(direction * STROKE)
    assert m.stroke == pytest.approx(direction * STROKE)
    # peak following error: E0 at t = T/2 (a sample), larger than the residual amplitude
    assert m.peak_following_error == pytest.approx(E0, rel=1e-12)
    # RMS: closed-form integrals, E0^2 3T/8 during the move and
    # A^2 int_0^Tr e^{-2 s u} sin^2(w u) du after it; the sample mean approximates the
    # integral with O(dt) error relative: tolerance 1e-3
    Tr = t[-1] - T_MOVE
    a2 = 2 * SIGMA
    int_after = A ** 2 * 0.5 * ((1 - math.exp(-a2 * Tr)) / a2
                                - (a2 - math.exp(-a2 * Tr) * (a2 * math.cos(2 * OMEGA * Tr)
                                                              - 2 * OMEGA * math.sin(2 * OMEGA * Tr)))
                                / (a2 ** 2 + 4 * OMEGA ** 2))
    rms = math.sqrt((E0 ** 2 * 3 * T_MOVE / 8 + int_after) / t[-1])
    assert m.rms_following_error == pytest.approx(rms, rel=1e-3)
    # overshoot in the direction of motion: the first peak of the damped sine
    # (sampling error <= A w^2 dt^2 / 2 = 4e-9 relative)
    _, p1 = first_peak()
    assert m.overshoot == pytest.approx(p1, rel=1e-6)
    assert m.overshoot > 0
    # residual vibration over the whole record: (first peak + first trough) / 2
    trough = p1 * math.exp(-SIGMA * math.pi / OMEGA)
    assert m.residual_amplitude == pytest.approx(0.5 * (p1 + trough), rel=1e-6)
    # settling into 1 um: exact crossing by root finding; linear interpolation between samples
    # of a sine of 20 Hz errs by far less than 0.01 dt
    assert m.tolerance == 1e-6
    ts = settling_reference(1e-6)
    assert m.settling_time == pytest.approx(ts, abs=0.01 * DT)
    # and it lies within half a period below the envelope time ln(A/tol)/sigma
    t_env = math.log(A / 1e-6) / SIGMA
    assert t_env - math.pi / OMEGA < m.settling_time <= t_env
    assert m.settled
    d = m.as_dict()
    assert set(d) >= {"peak_following_error", "rms_following_error", "overshoot",
                      "residual_amplitude", "settling_time"}
    assert all(isinstance(v, float) for v in d.values())


def test_settling_time_of_exponential_creep_is_closed_form():
    t, s, x = move(residual="exp")
    tol = 2e-6
    m = positioning_metrics(t, s, x, tolerance=tol)
    # |x - end| = A e^{-sigma tau} = tol at tau = ln(A/tol)/sigma; the linear interpolation of
    # the exponential between samples errs by <= sigma dt^2 / 8 (1e-8 s)
    assert m.settling_time == pytest.approx(math.log(A / tol) / SIGMA, abs=1e-7)
    assert m.overshoot == pytest.approx(A, rel=1e-12)   # at t_end the exponential is largest


def test_residual_window_and_detrend():
    t, s, x = move()
    w = 0.05                   # one period of 20 Hz: contains the first peak and trough
    m = positioning_metrics(t, s, x, window=w)
    _, p1 = first_peak()
    trough = p1 * math.exp(-SIGMA * math.pi / OMEGA)
    assert m.residual_amplitude == pytest.approx(0.5 * (p1 + trough), rel=1e-6)
    # a linear creep added after the end: detrending removes it exactly (the fit is linear)
    tc, sc, xc = move(creep=5e-3)          # 2.5e-4 m over the window, > 6 x the residual
    plain = positioning_metrics(t, s, x, window=w, detrend=True)
    crept = positioning_metrics(tc, sc, xc, window=w, detrend=True)
    assert crept.residual_amplitude == pytest.approx(plain.residual_amplitude, rel=1e-9)
    assert positioning_metrics(tc, sc, xc, window=w).residual_amplitude > 2 * plain.residual_amplitude


def test_never_settled_and_always_settled():
    t = np.linspace(0, 1, 1001)
    s = np.where(t < 0.2, t / 0.2, 1.0)
    m = positioning_metrics(t, s, s + np.where(t >= 0.2, 1e-3, 0.0), t_end=0.2)
    assert m.settling_time == math.inf and not m.settled
    m = positioning_metrics(t, s, s, t_end=0.2)
    assert m.settling_time == 0.0 and m.peak_following_error == 0.0
    assert m.overshoot == 0.0 and m.residual_amplitude == 0.0


def test_axis_short_of_end_gives_negative_overshoot():
    t = np.linspace(0, 1, 1001)
    s = np.where(t < 0.5, -2 * t, -1.0)                  # moves in -direction to -1
    x = s + 1e-3 * np.where(t >= 0.5, np.exp(-(t - 0.5) * 20), 0.0)   # stays short (above)
    m = positioning_metrics(t, s, x, t_end=0.5, tolerance=1e-5)
    assert m.overshoot == pytest.approx(-1e-3 * math.exp(-0.5 * 20), rel=1e-9)


def test_end_of_move_and_input_errors():
    t, s, _ = move()
    assert end_of_move(t, s) == pytest.approx(T_MOVE, abs=DT / 2)
    assert end_of_move(t, np.zeros_like(t)) == t[0]
    with pytest.raises(ValueError, match="actual must have the shape"):
        positioning_metrics(t, s, s[:-1])
    with pytest.raises(ValueError, match="strictly increasing"):
        positioning_metrics(t[::-1], s, s)
    with pytest.raises(ValueError, match="t_end"):
        positioning_metrics(t, s, s, t_end=5.0)
    with pytest.raises(ValueError, match="NaN"):
        positioning_metrics(t, s, np.full_like(s, np.nan))


def test_standstill_disturbance():
    t = np.arange(0, 1.0, 1e-4)                         # N samples, k = 0 .. N-1
    B = 3e-6
    x = 0.25 + B * np.sin(np.pi * t)                    # one hump: peak B at t = 0.5
    m = standstill_metrics(t, x)
    assert m.reference == 0.25
    assert m.peak_disturbance == pytest.approx(B, rel=1e-12)
    assert m.t_peak == pytest.approx(0.5, abs=1e-12)
    # sum_k sin^2(pi k / N) = N/2 exactly for N > 1: RMS = B / sqrt(2)
    assert m.rms_disturbance == pytest.approx(B / math.sqrt(2), rel=1e-9)
    assert m.half_peak_to_peak == pytest.approx(B / 2, rel=1e-9)
    part = standstill_metrics(t, x, reference=0.25, t_range=(0.0, 0.2))
    assert part.peak_disturbance == pytest.approx(B * math.sin(np.pi * 0.2), rel=1e-9)
    with pytest.raises(ValueError, match="t_range"):
        standstill_metrics(t, x, t_range=(2.0, 3.0))


# ------------------------------------------------------------------------ loops ---
def jw(f):
    return 2j * np.pi * np.asarray(f)


F = np.logspace(-1, 4, 5001)     # 1000 points per decade


def test_margins_of_integrator_with_dead_time():
    """L = K/s e^{-s tau}: |L| = 1 at w = K, PM = 90 deg - K tau; phase -180 deg at
    w tau = pi/2 (+ 2 pi k), GM = pi/(2 K tau) at the first (the worst) of them.

    Magnitude in dB is linear in log f here (exact interpolation); the phase is linear in f,
    its linear interpolation in log f errs by < 1e-4 deg with 1000 points per decade."""
    K, tau = 2 * np.pi * 50.0, 1e-3
    L = K / jw(F) * np.exp(-jw(F) * tau)
    m = stability_margins(F, L)
    assert isinstance(m, Margins)
    assert m.phase_margin_deg == pytest.approx(90.0 - math.degrees(K * tau), abs=1e-3)
    assert m.f_gain_crossover_hz == pytest.approx(50.0, rel=1e-6)
    assert m.gain_margin_db == pytest.approx(20 * math.log10(math.pi / (2 * K * tau)), abs=1e-4)
    assert m.f_phase_crossover_hz == pytest.approx(1 / (4 * tau), rel=1e-5)
    # phase crossovers at f = (1/4 + k)/tau below 10 kHz: k = 0..9
    assert m.n_phase_crossovers == 10 and m.n_gain_crossovers == 1
    assert all(isinstance(v, float) for v in m.as_dict().values())


def test_known_gain_margin_of_third_order_loop():
    """L = K/(s+1)^3 (s in rad/s): phase -180 deg at w = sqrt(3) where |L| = K/8,
    so GM = 20 log10(8/K); |L| = 1 at w = sqrt(K^(2/3) - 1), PM = 180 - 3 atan(w)."""
    K = 4.0
    w = 2 * np.pi * F
    L = K / (1j * w + 1) ** 3
    m = stability_margins(F, L)
    assert m.gain_margin_db == pytest.approx(20 * math.log10(8 / K), abs=1e-4)
    assert m.f_phase_crossover_hz == pytest.approx(math.sqrt(3) / (2 * math.pi), rel=1e-5)
    wc = math.sqrt(K ** (2 / 3) - 1)
    assert m.phase_margin_deg == pytest.approx(180 - 3 * math.degrees(math.atan(wc)), abs=1e-3)
    assert m.f_gain_crossover_hz == pytest.approx(wc / (2 * math.pi), rel=1e-5)
    # K = 10 > 8: unstable, negative gain margin 20 log10(0.8)
    assert stability_margins(F, 10 / (1j * w + 1) ** 3).gain_margin_db == pytest.approx(
        20 * math.log10(0.8), abs=1e-4)


def test_worst_of_three_gain_crossovers():
    """Integrator crossing at 50 Hz times a lightly damped resonance at 300 Hz that lifts |L|
    above 1 again: three gain crossovers. Reference: brentq on the analytic |L| - 1.

    Tolerance of the phase margin: linear interpolation over a grid step of
    Delta = 0.23 % in f errs by about Delta^2/8 |phi''| with |phi''| ~ 1/zeta2^2 near the
    resonance: 0.0023^2/8 * 2500 rad = 0.1 deg."""
    wc, wr, z1, z2 = 2 * np.pi * 50, 2 * np.pi * 300, 0.5, 0.02

    def L_of(f):
        s = jw(f)
        return wc / s * (s ** 2 + 2 * z1 * wr * s + wr ** 2) / (s ** 2 + 2 * z2 * wr * s + wr ** 2)

    fine = np.logspace(0, 4, 200001)
    g = np.abs(L_of(fine)) - 1
    idx = np.nonzero(np.sign(g[:-1]) != np.sign(g[1:]))[0]
    roots = [brentq(lambda f: abs(L_of(f)) - 1, fine[i], fine[i + 1], xtol=1e-12) for i in idx]
    assert len(roots) == 3
    pms = [180 - abs(math.degrees(np.angle(L_of(r)))) for r in roots]   # distance from -1
    worst = int(np.argmin(pms))
    m = stability_margins(F, L_of(F))
    assert m.n_gain_crossovers == 3
    assert m.phase_margin_deg == pytest.approx(pms[worst], abs=0.1)
    assert worst == 2 and pms[worst] < min(pms[:2]) - 50      # the worst is not the first
    assert m.f_gain_crossover_hz == pytest.approx(roots[worst], rel=1e-4)


def _speed_loop(K_p, f_r, zeta_r, f_z, zeta_z):
    """Numerator and denominator (descending powers of s, rad/s) of the open speed loop
    ``L = K_p (1 + 1/(T_n s)) / (J s) / (1 + s tau)^2 * (s^2/w_z^2 + 2 zeta_z s/w_z + 1)
    / (s^2/w_r^2 + 2 zeta_r s/w_r + 1)``: PI on an inertia (the plant's integrator and the PI's,
    two at s = 0), a current loop's lag and a resonance pair; ``zeta_r < 0`` puts its poles into
    the right half-plane."""
    J, tau, T_n = 0.05, 1e-4, 0.01
    w_r, w_z = 2 * np.pi * f_r, 2 * np.pi * f_z
    num = np.polymul([K_p * T_n, K_p], [1 / w_z ** 2, 2 * zeta_z / w_z, 1])
    den = np.polymul(np.polymul([T_n * J, 0, 0], np.polymul([tau, 1], [tau, 1])),
                     [1 / w_r ** 2, 2 * zeta_r / w_r, 1])
    return num, den


def _max_real_pole(num, den, k):
    """Largest real part of the closed-loop poles with the loop gain times ``k``: the roots of
    ``den + k num``, 1/s."""
    return float(np.roots(np.polyadd(den, k * np.asarray(num))).real.max())


def _true_gain_margin_db(num, den, k_lo, k_hi):
    """The gain factor in [k_lo, k_hi] where a closed-loop pole crosses the imaginary axis, dB."""
    return 20 * math.log10(brentq(lambda k: _max_real_pole(num, den, k), k_lo, k_hi, xtol=1e-12))


def _response(num, den, f):
    return np.polyval(num, jw(f)) / np.polyval(den, jw(f))


def test_phase_crossings_inside_a_resonance_above_0_db_that_do_not_destabilise():
    """A lightly damped resonance at 20 Hz (antiresonance at 26 Hz) far below the 300 Hz
    crossover: the phase falls through -180 deg at its peak and comes back above it before the
    antiresonance, both where |L| > 1. The crossings cancel: the closed loop is stable
    (closed-loop poles) and the gain margin is the gain increase at which a pole crosses the
    imaginary axis (roots of den + k num, brentq), near 1.6 kHz where the lag turns the phase.

    Tolerance 0.01 dB: magnitude and phase are interpolated linearly in log f between lines
    0.23 % apart where both are smooth (the crossover is far from the resonance)."""
    num, den = _speed_loop(100.0, 20.0, 0.01, 26.0, 0.1)
    assert _max_real_pole(num, den, 1.0) < 0
    m = stability_margins(F, _response(num, den, F))
    assert m.stable and m.encirclements == 0 and m.n_phase_crossovers == 3
    assert m.gain_margin_db == pytest.approx(_true_gain_margin_db(num, den, 1.0, 100.0), abs=0.01)
    assert 1400 < m.f_phase_crossover_hz < 1700
    # the loop is conditionally stable: lowering the gain enough makes it unstable (the lobe),
    # which the reported (upper) gain margin does not say
    assert _max_real_pole(num, den, 0.1) > 0


def test_open_loop_with_unstable_poles_needs_their_count():
    """A plant with a lightly unstable resonance pair (zeta -0.005 at 120 Hz, a zero pair below
    it at 102 Hz): its phase rises by 180 deg over the peak, above 0 dB, so the crossing of
    -180 + 360 deg is counter-clockwise and nothing cancels it. Counted as a stable open loop the
    criterion calls the closed loop unstable with a grid-dependent negative margin; told the two
    unstable poles, it finds the closed loop stable (as its poles are) and the gain margin where a
    pole crosses the imaginary axis (roots of den + k num, brentq; tolerance as above)."""
    num, den = _speed_loop(100.0, 120.0, -0.005, 102.0, 0.01)
    assert _max_real_pole(num, den, 1.0) < 0
    L = _response(num, den, F)
    m0 = stability_margins(F, L)
    assert not m0.stable and m0.encirclements == -2 and m0.gain_margin_db < -30
    m = stability_margins(F, L, unstable_poles=2)
    assert m.stable and m.unstable_poles == 2 and m.encirclements == -2
    assert m.gain_margin_db == pytest.approx(_true_gain_margin_db(num, den, 1.0, 100.0), abs=0.01)
    # the same loop with the gain raised past the margin: unstable by its poles and by the criterion
    k = 10 ** ((m.gain_margin_db + 1.0) / 20)
    assert _max_real_pole(num, den, k) > 0
    assert not stability_margins(F, k * L, unstable_poles=2).stable
    with pytest.raises(ValueError, match="unstable_poles"):
        stability_margins(F, L, unstable_poles=-1)


def test_no_crossings_give_infinite_margins():
    w = 2 * np.pi * F
    m = stability_margins(F, 0.5 / (1j * w + 1))
    assert m.gain_margin_db == math.inf and m.phase_margin_deg == math.inf
    assert math.isnan(m.f_gain_crossover_hz) and math.isnan(m.f_phase_crossover_hz)


def test_bandwidth_of_first_order_loop():
    """T = 1/(1 + s/wb): |T| = -3 dB at w = wb sqrt(10^0.3 - 1), = -10 log10 2 dB at wb."""
    fb = 80.0
    T = 1 / (1 + jw(F) / (2 * np.pi * fb))
    assert bandwidth(F, T) == pytest.approx(fb * math.sqrt(10 ** 0.3 - 1), rel=1e-5)
    assert bandwidth(F, T, level_db=-10 * math.log10(2)) == pytest.approx(fb, rel=1e-5)
    assert phase_bandwidth(F, T, -45.0) == pytest.approx(fb, rel=1e-5)
    assert math.isnan(phase_bandwidth(F, T, -90.0))       # -90 deg is only an asymptote
    # relative to the low-frequency asymptote (fitted to the lowest lines): a gain of 2 shifts nothing
    assert bandwidth(F, 2 * T) == pytest.approx(bandwidth(F, T), rel=1e-12)


@pytest.mark.parametrize("zeta", [0.1, 0.3, 0.5])
def test_pt2_closed_loop_resonance_and_bandwidths(zeta):
    """T = wn^2/(s^2 + 2 zeta wn s + wn^2): peak 1/(2 zeta sqrt(1 - zeta^2)) at
    wn sqrt(1 - 2 zeta^2); phase -90 deg at wn; |T|^2 = 1/2 at
    wn sqrt(1 - 2 zeta^2 + sqrt(4 zeta^4 - 4 zeta^2 + 2))."""
    fn = 120.0
    wn = 2 * np.pi * fn
    s = jw(F)
    T = wn ** 2 / (s ** 2 + 2 * zeta * wn * s + wn ** 2)
    p = resonance_peak(F, T)
    Mr = 1 / (2 * zeta * math.sqrt(1 - zeta ** 2))
    assert p.magnitude_db == pytest.approx(20 * math.log10(Mr), abs=1e-4)
    assert p.relative_db == pytest.approx(20 * math.log10(Mr), abs=1e-4)
    assert p.f_hz == pytest.approx(fn * math.sqrt(1 - 2 * zeta ** 2), rel=1e-4)
    assert phase_bandwidth(F, T, -90.0) == pytest.approx(fn, rel=1e-5)
    assert math.isnan(phase_bandwidth(F, T, -180.0))
    fb = fn * math.sqrt(1 - 2 * zeta ** 2 + math.sqrt(4 * zeta ** 4 - 4 * zeta ** 2 + 2))
    assert bandwidth(F, T, level_db=-10 * math.log10(2)) == pytest.approx(fb, rel=1e-5)


def test_resonance_peak_interpolation_on_a_coarse_grid():
    """20 points per decade (12 % steps) around a peak of zeta = 0.3: the parabola through
    the three highest points on dB over log f still finds the peak within 0.05 dB / 1 %."""
    zeta, fn = 0.3, 120.0
    wn = 2 * np.pi * fn
    f = np.logspace(0, 4, 81)
    s = jw(f)
    p = resonance_peak(f, wn ** 2 / (s ** 2 + 2 * zeta * wn * s + wn ** 2))
    Mr = 1 / (2 * zeta * math.sqrt(1 - zeta ** 2))
    assert p.magnitude_db == pytest.approx(20 * math.log10(Mr), abs=0.05)
    assert p.f_hz == pytest.approx(fn * math.sqrt(1 - 2 * zeta ** 2), rel=0.01)


def test_plant_resonances_of_two_mass_system():
    """Torque -> motor speed of a two-mass system: antiresonance near sqrt(c/J2), resonance
    near sqrt(c (J1 + J2)/(J1 J2)); the exact extrema of the analytic |G| (bounded scalar
    minimisation) are the reference, 1e-4 relative (grid 1000/decade + parabola)."""
    J1, J2, c, d = 0.024, 0.05, 2e4, 0.5

    def G(f):
        s = jw(f)
        return (J2 * s ** 2 + d * s + c) / (s * (J1 * J2 * s ** 2 + d * (J1 + J2) * s + c * (J1 + J2)))

    fa = math.sqrt(c / J2) / (2 * math.pi)
    fr = math.sqrt(c * (J1 + J2) / (J1 * J2)) / (2 * math.pi)
    res = plant_resonances(F, G(F), antiresonances=True)
    assert [r.kind for r in res] == ["antiresonance", "resonance"]
    anti, peak = res
    ref_a = minimize_scalar(lambda f: abs(G(f)), bounds=(0.9 * fa, 1.1 * fa), method="bounded",
                            options={"xatol": 1e-9}).x
    ref_r = minimize_scalar(lambda f: -abs(G(f)), bounds=(0.9 * fr, 1.1 * fr), method="bounded",
                            options={"xatol": 1e-9}).x
    assert anti.f_hz == pytest.approx(ref_a, rel=1e-4)
    assert peak.f_hz == pytest.approx(ref_r, rel=1e-4)
    assert peak.f_hz == pytest.approx(fr, rel=1e-3) and anti.f_hz == pytest.approx(fa, rel=1e-3)
    assert peak.magnitude_db == pytest.approx(20 * math.log10(abs(G(ref_r))), abs=1e-3)
    assert peak.prominence_db > 20
    only = plant_resonances(F, G(F))
    assert len(only) == 1 and only[0].kind == "resonance"
    assert plant_resonances(F, G(F), prominence_db=500.0) == []
    assert plant_resonances(F, G(F), f_range=(1.0, fa)) == []


def test_frf_input_validation():
    with pytest.raises(ValueError, match="shape of f"):
        stability_margins(F, np.ones(3))
    with pytest.raises(ValueError, match="strictly increasing"):
        bandwidth(F[::-1], np.ones(F.size))
