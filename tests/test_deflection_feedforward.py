"""The structure-aware move: the blended-trapezoid trajectory and the deflection feedforward.

Checked against independent results: the trajectory against its defining boundary conditions,
numerical differentiation and a numerical double integral of its acceleration; the
quasi-static coefficients against the closed-form low-frequency expansion of two spring-coupled
chains; the offsets' derivatives against the trajectory's analytic derivatives.
"""
from types import SimpleNamespace

import numpy as np
import pytest

from feeddrive.flatness import blended_trapezoid, blended_trapezoid_factors, rest_to_rest
from feeddrive.flatness.transition import polynomial_peak_factors
from feeddrive.simulation.deflection import (PathCoefficients, deflection_offsets, inverse_series,
                                             quasi_static)
from feeddrive.simulation.moves import FEEDFORWARD_VARIANTS, MoveVariant


def _numerical_factors(rho):
    """Peak velocity and distance per unit peak acceleration of the blended trapezoid, integrated
    numerically from the blend's closed form (trapezoidal rule, 4e5 intervals: relative error
    about 1e-11)."""
    tau = np.linspace(0.0, 1.0, 400001)

    def step(x):
        x = np.clip(x, 0.0, 1.0)
        return x ** 3 * (10.0 - 15.0 * x + 6.0 * x * x)

    g = np.where(tau < 0.5, step(tau / rho) - 2.0 * step((tau - 0.5 + rho) / (2.0 * rho)),
                 1.0 - 2.0 * step((tau - 0.5 + rho) / (2.0 * rho)) + step((tau - 1.0 + rho) / rho))
    v = np.concatenate([[0.0], np.cumsum(0.5 * (g[1:] + g[:-1]) * np.diff(tau))])
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(tau))])
    return np.max(v), x[-1]


@pytest.mark.parametrize("ramp", [0.05, 0.1, 0.25])
def test_trapezoid_peak_factors(ramp):
    """The exact piecewise-polynomial factors against a numerical double integral of the
    acceleration written out independently (relative 1e-8), between the bang-bang bound 4 and
    the polynomial of paper eq. 8 (9.37 at r = 4)."""
    v_num, x_num = _numerical_factors(ramp)
    f_v, f_a, _ = blended_trapezoid_factors(ramp)
    assert f_a == pytest.approx(1.0 / x_num, rel=1e-8)
    assert f_v == pytest.approx(v_num / x_num, rel=1e-8)
    assert 4.0 < f_a < polynomial_peak_factors(4)[1]


def test_trapezoid_peak_against_the_polynomial():
    """docs/validation.md: at ramp 0.18 the peak acceleration is 0.65 of the polynomial's (6.074 / 9.372)."""
    ratio = blended_trapezoid_factors(0.18)[1] / polynomial_peak_factors(4)[1]
    assert ratio == pytest.approx(0.648, abs=5e-4)


def test_trapezoid_approaches_bang_bang():
    """Shorter blends approach the least peak acceleration of a rest-to-rest move, 4 d / T^2."""
    f = [blended_trapezoid_factors(r)[1] for r in (0.25, 0.1, 0.01, 0.001)]
    assert all(a > b for a, b in zip(f, f[1:]))
    assert f[-1] == pytest.approx(4.0, rel=3e-3)  # 4 (1 + 2 ramp) to first order


def test_trapezoid_is_c4_rest_to_rest():
    t = np.linspace(0.0, 1.2, 240001)
    y = blended_trapezoid(t, 0.1, 1.1, 0.2, 0.7, ramp=0.25, n_derivs=5)
    assert y[0, 0] == 0.2 and y[0, -1] == 0.7
    i_s, i_e = np.searchsorted(t, [0.1, 1.1])
    for k in range(1, 5):  # derivatives 1..4 vanish at both ends and are continuous there
        peak = np.max(np.abs(y[k]))
        assert abs(y[k, i_s + 1]) < 1e-3 * peak and abs(y[k, i_e - 1]) < 1e-3 * peak
        # each row is the derivative of the one above (central differences; step 5 us)
        err = np.max(np.abs(np.gradient(y[k - 1], t) - y[k])[2:-2])
        assert err < 2e-3 * peak, k
    f_v, f_a, f_j = blended_trapezoid_factors(0.25)
    assert np.max(np.abs(y[1])) == pytest.approx(f_v * 0.5, rel=1e-6)
    assert np.max(np.abs(y[2])) == pytest.approx(f_a * 0.5, rel=1e-6)
    assert np.max(np.abs(y[3])) == pytest.approx(f_j * 0.5, rel=5e-4)


def test_trapezoid_bad_ramp():
    with pytest.raises(ValueError, match="ramp"):
        blended_trapezoid(np.linspace(0, 1, 5), 0.0, 1.0, 0.0, 1.0, ramp=0.3)
    with pytest.raises(ValueError, match="ramp"):
        MoveVariant("x", "trapezoid", "exact", ramp=0.0)


def _two_chains(m1, m2, k, c2, J1, J2, kt, ct2, r):
    """Y chain: driven mass m1 (scale), spring k to m2 (the WCP in y), m2 damped to ground by c2.
    A chain: driven inertia J1 (encoder), torsion spring kt to J2 at radius r (the WCP in z),
    J2 damped by ct2. Coordinates (x1, x2, th1, th2)."""
    M = np.diag([m1, m2, J1, J2])
    K = np.array([[k, -k, 0, 0], [-k, k, 0, 0], [0, 0, kt, -kt], [0, 0, -kt, kt]], float)
    D = np.diag([0.0, c2, 0.0, ct2])
    B = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    outputs = ("scale:Y1", "encoder:left", "wcp:y", "wcp:z", "motor_angle:Y1", "motor_angle:A1")
    Cq = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, r], [1.0, 0, 0, 0], [0, 0, 1.0, 0]])
    machine = SimpleNamespace(drives={"Y1": SimpleNamespace(location="left"), "A1": SimpleNamespace(location="left")},
                              axis_drives=lambda ax: ("Y1",) if ax == "Y" else ("A1",))
    return M, K, D, B, Cq, np.zeros_like(Cq), ("Y1", "A1"), outputs, machine


def test_quasi_static_coefficients_of_two_chains():
    """x2/x1 = (k) / (k + s c2 + s^2 m2) = 1 - s c2/k - s^2 (m2/k - c2^2/k^2) + O(s^3): H_v = -c2/k,
    H_a = -(m2/k - (c2/k)^2); the same for the torsion chain times r. The fit at 0.25 and 0.5 Hz
    leaves the s^3 and s^4 terms: relative error of the order of (f / f_1)^2 = 1e-4 with f_1 = 50 Hz
    (the torsion chain), 5e-4 allowed."""
    m2, k, c2 = 40.0, 4.0e6, 2.0e3
    J2, kt, ct2, r = 3.0, 3.0e5, 50.0, 0.2
    qs = quasi_static(*_two_chains(200.0, m2, k, c2, 10.0, J2, kt, ct2, r))
    assert qs.J == pytest.approx(np.diag([1.0, r]), abs=1e-8)  # the s^4 term: (f / f_1)^4 ~ 1e-9
    assert qs.H_v[0, 0] == pytest.approx(-c2 / k, rel=5e-4)
    assert qs.H_a[0, 0] == pytest.approx(-(m2 / k - (c2 / k) ** 2), rel=5e-4)
    assert qs.H_v[1, 1] == pytest.approx(-r * ct2 / kt, rel=5e-4)
    assert qs.H_a[1, 1] == pytest.approx(-r * (J2 / kt - (ct2 / kt) ** 2), rel=5e-4)
    assert abs(qs.H_a[0, 1]) < 1e-12 and abs(qs.H_a[1, 0]) < 1e-12
    # the gain inverts J: the offsets cancel the deflection (up to the regularisation RIDGE^2 = 1 %)
    G = qs.gain()
    d = np.hstack([qs.H_a, qs.H_v]) @ np.array([1.0, 2.0, 0.3, 0.4])
    assert qs.J @ (G @ np.array([1.0, 2.0, 0.3, 0.4])) == pytest.approx(-d / 1.01, rel=1e-9)


def _assert_derivatives_are_differences(coeffs, t, ty, ta):
    """The offsets' derivatives 1..4 against central differences of the orders below (2e-4 of the
    peak), inside the move and away from the spline's knots (its third derivative jumps there)."""
    dY, dA = deflection_offsets(coeffs, t, ty, ta)
    inner = (t > 0.21) & (t < 0.99)
    near = np.min(np.abs(ta[0][:, None] - coeffs.a[None, :]), axis=1) < 3 * (t[1] - t[0]) * np.max(np.abs(ta[1]))
    inner &= ~near
    for d in (dY, dA):
        for k in range(1, 5):
            fd_k = np.gradient(d[k - 1], t)
            assert np.max(np.abs(fd_k - d[k])[inner]) < 2e-4 * np.max(np.abs(d[k])), k


def test_offsets_derivatives_against_finite_differences():
    """The offsets' derivatives (product and chain rules, gains varying over A through a cubic
    spline over five poses) against central differences of the offsets themselves (step 62.5 us:
    relative error of the differences about 1e-6 per order; 2e-4 allowed), away from the knots."""
    a_nodes = np.linspace(0.0, 0.6, 5)
    G = np.stack([np.array([[2e-6, -1e-6, 3e-5, 0.0], [5e-6, 4e-6, 0.0, -2e-5]]) * (1 + np.sin(3 * a) ** 2)
                  for a in a_nodes])
    coeffs = PathCoefficients(a_nodes, G, "test", ())
    t = np.arange(0.0, 1.3, 6.25e-5)
    ty = rest_to_rest(4, t, 0.2, 1.0, 0.0, 0.1, n_derivs=7)
    ta = rest_to_rest(4, t, 0.2, 1.0, 0.0, 0.5, n_derivs=7)
    _assert_derivatives_are_differences(coeffs, t, ty, ta)
    # constant gains: G applied to the trajectory's next rows
    one = PathCoefficients(np.array([0.0]), G[:1], "test", ())
    dY, dA = deflection_offsets(one, t, ty, ta)
    for k in range(5):
        exact = G[0] @ np.vstack([ty[2 + k], ta[2 + k], ty[1 + k], ta[1 + k]])
        assert np.max(np.abs(dY[k] - exact[0])) <= 1e-12 * np.max(np.abs(exact[0]))
        assert np.max(np.abs(dA[k] - exact[1])) <= 1e-12 * np.max(np.abs(exact[1]))


def test_offsets_derivatives_over_y_and_a_against_finite_differences():
    """Gains over A (cubic spline over five poses) and Y (the quadratic through three nut
    positions): the tables at their nodes, and the offsets' derivatives (Faa di Bruno over A,
    Leibniz over the powers of Y) against central differences of the offsets (as above: 2e-4)."""
    a_nodes = np.linspace(0.0, 0.6, 5)
    y_nodes = np.array([0.2, 0.3, 0.4])
    base = np.array([[2e-6, -1e-6, 3e-5, 0.0], [5e-6, 4e-6, 0.0, -2e-5]])
    G = np.stack([np.stack([base * (1 + np.sin(3 * a) ** 2) * (1 + 2 * (y - 0.3) - 5 * (y - 0.3) ** 2)
                            for a in a_nodes]) for y in y_nodes])
    coeffs = PathCoefficients(a_nodes, G, "test", (), y=y_nodes)
    for j, y in enumerate(y_nodes):
        got = coeffs.at(a_nodes, np.full(len(a_nodes), y))
        assert np.max(np.abs(got - G[j])) <= 1e-12 * np.max(np.abs(G))
    with pytest.raises(ValueError, match="depend on Y"):
        coeffs.derivatives(a_nodes, 1)
    t = np.arange(0.0, 1.3, 6.25e-5)
    ty = rest_to_rest(4, t, 0.2, 1.0, 0.2, 0.4, n_derivs=7)
    ta = rest_to_rest(4, t, 0.2, 1.0, 0.0, 0.5, n_derivs=7)
    _assert_derivatives_are_differences(coeffs, t, ty, ta)


def test_flexible_correction_rate_is_the_derivative_of_its_angle():
    """The motor-angle correction's rate (``dphi``) against central differences of the angle
    (``phi``) where the coefficients change along the path over Y and A (2e-4 of the peak rate)."""
    from feeddrive.simulation.deflection import feedforward_correction

    a_nodes = np.linspace(0.0, 0.6, 5)
    y_nodes = np.array([0.2, 0.3, 0.4])
    rng = np.random.default_rng(3)
    dR0 = rng.normal(size=(3, 2, 2)) * np.array([1e-4, 1e-4, 1e-7])[:, None, None]
    dR = np.stack([np.stack([dR0 * (1 + 0.5 * np.cos(2 * a)) * (1 + 3 * (y - 0.3)) for a in a_nodes])
                   for y in y_nodes])
    dT = np.zeros(dR.shape[:2] + (4, 2, 2))
    coeffs = PathCoefficients(a_nodes, np.zeros((3, 5, 2, 4)), "test", (), dT=dT, dR=dR, y=y_nodes)
    t = np.arange(0.0, 1.3, 6.25e-5)
    ty = rest_to_rest(4, t, 0.2, 1.0, 0.2, 0.4, n_derivs=5)
    ta = rest_to_rest(4, t, 0.2, 1.0, 0.0, 0.5, n_derivs=5)
    c = feedforward_correction(coeffs, t, ty, ta)
    inner = (t > 0.21) & (t < 0.99)
    for ax in ("Y", "A"):
        fd = np.gradient(c[f"phi_{ax}"], t)
        assert np.max(np.abs(fd - c[f"dphi_{ax}"])[inner]) < 2e-4 * np.max(np.abs(c[f"dphi_{ax}"])), ax


def test_structural_variants_are_built_in():
    v = FEEDFORWARD_VARIANTS["poly_structural"]
    assert (v.trajectory, v.feedforward, v.deflection, v.flexible_ffw, v.ramp) == ("trapezoid", "exact", True, True, 0.18)
    assert FEEDFORWARD_VARIANTS["poly_flex"].flexible_ffw and not FEEDFORWARD_VARIANTS["poly_flex"].deflection
    assert FEEDFORWARD_VARIANTS["trapezoid_exact"].deflection is False
    assert FEEDFORWARD_VARIANTS["poly_deflection"].trajectory == "polynomial"


def test_inverse_series_of_two_chains():
    """The force that moves the driven mass m1 by x1 with m2 behind the spring k (m2 damped by c2):
    F / x1 = m1 s^2 + k q / (k + q), q = c2 s + m2 s^2, so F = sum_k T_k s^k x1 with
    T_1 = c2, T_2 = m1 + m2 - c2^2/k, T_3 = -2 c2 m2/k + c2^3/k^2,
    T_4 = -m2^2/k + 3 c2^2 m2/k^2 - c2^4/k^3; the same for the torsion chain. The fit at 0.5, 1
    and 2 Hz leaves the s^5, s^6 terms: relative error of T_4 about (2 Hz / 50 Hz)^2 = 2e-3, 1e-2
    allowed (1e-6 for T_1, T_2). The motor angles are the measured coordinates here: R = 1."""
    m1, m2, k, c2 = 200.0, 40.0, 4.0e6, 2.0e3
    J1, J2, kt, ct2 = 10.0, 3.0, 3.0e5, 50.0
    T, R = inverse_series(*_two_chains(m1, m2, k, c2, J1, J2, kt, ct2, 0.2))
    for ax, (a, b, kk, cc) in enumerate(((m1, m2, k, c2), (J1, J2, kt, ct2))):
        exact = [0.0, cc, a + b - cc ** 2 / kk, -2 * cc * b / kk + cc ** 3 / kk ** 2,
                 -b ** 2 / kk + 3 * cc ** 2 * b / kk ** 2 - cc ** 4 / kk ** 3]
        assert T[1, ax, ax] == pytest.approx(exact[1], rel=1e-6)
        assert T[2, ax, ax] == pytest.approx(exact[2], rel=1e-6)
        assert T[3, ax, ax] == pytest.approx(exact[3], rel=1e-2)
        assert T[4, ax, ax] == pytest.approx(exact[4], rel=1e-2)
        assert T[:, ax, 1 - ax] == pytest.approx(np.zeros(5), abs=1e-9 * abs(exact[2]))
    assert R[0] == pytest.approx(np.eye(2), abs=1e-9)
    assert np.max(np.abs(R[1:])) < 1e-9


def test_lumped_inverse_series_closed_form():
    """The lumped model's A axis at A = 0 without damping in the gear: the total motor torque per
    load angle is J_MA i_G s^2 (1 + J s^2 / c_G) + (J s^2 + d_L s) / i_G with J = J_L + m_L e^2
    (the eccentric bridge about its axis), so T_1 = d_L / i_G, T_2 = J_MA i_G + J / i_G,
    T_4 = J_MA i_G J / c_G; the motor angle i_G (1 + (J s^2 + d_L s) / c_G). The series' fit at
    three frequencies: relative 1e-6 (1e-4 for T_4, the highest order)."""
    import feeddrive as fd
    from feeddrive.simulation.deflection import lumped_inverse_series

    lp = {**fd.load_machine("reference").lumped(), "d_G": 0.0}   # the closed form has no gear damper
    T, R = lumped_inverse_series(lp, 0.0)
    J = lp["J_L"] + lp["m_L"] * lp["e"] ** 2
    iG, cG = lp["i_G"], lp["c_G"]
    assert T[1, 1, 1] == pytest.approx(lp["d_L"] / iG, rel=1e-6)
    assert T[2, 1, 1] == pytest.approx(lp["J_MA"] * iG + J / iG, rel=1e-6)
    assert T[4, 1, 1] == pytest.approx(lp["J_MA"] * iG * J / cG, rel=1e-4)
    assert R[0, 1, 1] == pytest.approx(iG, rel=1e-9)
    assert R[2, 1, 1] == pytest.approx(iG * J / cG, rel=1e-6)
