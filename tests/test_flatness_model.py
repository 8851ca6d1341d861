"""YAModel: parameters, input checks, exact feedforward (statics, equations, forward simulation),
eigenfrequencies."""
import math

import numpy as np
import pytest

from feeddrive.flatness import YAModel, rest_to_rest

REFERENCE = dict(J_MY=0.024, p=0.02, c_N=8e8, m_Y=1200.0, m_L=1800.0, J_L=250.0, e=0.04,
                 i_G=120.0, c_G=5e7, J_MA=0.016, d_y=3000.0, d_L=300.0)
DAMPED = dict(REFERENCE, d_N=4e4, d_G=4e3)


def move(t, t_S=0.02, t_E=0.32, y=(0.0, 0.05), phi=(0.0, math.pi / 4)):
    return rest_to_rest(4, t, t_S, t_E, *y), rest_to_rest(4, t, t_S, t_E, *phi)


# ---------------------------------------------------------------------------- parameters ---
@pytest.mark.parametrize("change, key", [
    ({"c_N": -1.0}, "c_N"), ({"J_L": 0.0}, "J_L"), ({"m_Y": float("nan")}, "m_Y"),
    ({"p": float("inf")}, "p"), ({"d_N": -1.0}, "d_N"), ({"g": "heavy"}, "g"),
    ({"mass": 1.0}, "mass")])
def test_bad_parameters_name_the_keyword(change, key):
    with pytest.raises(ValueError, match=key):
        YAModel(**{**REFERENCE, **change})


def test_missing_parameter_is_named():
    params = dict(REFERENCE)
    del params["i_G"]
    with pytest.raises(ValueError, match="i_G"):
        YAModel(**params)


# ---------------------------------------------------------------------------- input checks ---
@pytest.fixture(scope="module")
def model():
    return YAModel(**REFERENCE)


def test_bad_trajectories_raise(model):
    t = np.linspace(0, 0.4, 101)
    Y, PHI = move(t)
    with pytest.raises(ValueError, match="shape"):
        model.feedforward(t, Y[:4], PHI)
    with pytest.raises(ValueError, match="shape"):
        model.feedforward(t[:-1], Y, PHI)
    with pytest.raises(ValueError, match="increasing"):
        model.feedforward(t[::-1], Y, PHI)
    bad = PHI.copy()
    bad[2, 50] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        model.feedforward(t, Y, bad)
    Y_late, _ = move(t, t_S=-0.1)          # already moving at t[0]
    with pytest.raises(ValueError, match="rest"):
        model.feedforward(t, Y_late, PHI)


@pytest.mark.parametrize("atol", [0.0, -1e-12, np.full(8, 1e-12), [1e-12] * 9 + [np.nan]])
def test_bad_tolerance_of_the_forward_simulation_is_named(model, atol):
    t = np.linspace(0, 0.4, 101)
    with pytest.raises(ValueError, match="atol must be a positive number or 10"):
        model.simulate(t, np.zeros_like(t), np.zeros_like(t), model.static_state(), atol=atol)


# ---------------------------------------------------------------------------- statics ---
@pytest.mark.parametrize("params", [REFERENCE, DAMPED])
def test_static_holding_torques_and_offsets(params):
    # at rest: screw force (m_Y + m_L) g, gear torque m_L g e cos(phi_L) (load side); closed form
    m = YAModel(**params)
    phi_L, y = 0.7, 0.12
    t = np.array([0.0, 1.0])
    Y = np.zeros((5, 2)); Y[0] = y
    PHI = np.zeros((5, 2)); PHI[0] = phi_L
    ff = m.feedforward(t, Y, PHI)
    k = params["p"] / (2 * math.pi)
    F = (params["m_Y"] + params["m_L"]) * 9.81
    M_G = params["m_L"] * 9.81 * params["e"] * math.cos(phi_L)
    # the torques come from spring forces c (phi_A / i_G - phi_L) etc.: the angle difference is
    # ~1e-5 of the angles, so about 5 of 16 digits cancel -> 1e-10
    np.testing.assert_allclose(ff["M_Y"], k * F, rtol=1e-10)
    np.testing.assert_allclose(ff["M_A"], M_G / params["i_G"], rtol=1e-10)
    np.testing.assert_allclose(ff["phi_Y"], (y + F / params["c_N"]) / k, rtol=1e-12)
    np.testing.assert_allclose(ff["phi_A"], params["i_G"] * (phi_L + M_G / params["c_G"]), rtol=1e-12)
    np.testing.assert_allclose(ff["screw_deflection"], F / params["c_N"], rtol=1e-9)  # 4 digits cancel
    assert np.all(ff["dphi_Y"] == 0) and np.all(ff["dphi_A"] == 0)


# ------------------------------------------------------- hand-written equations, random sets ---
def residuals(par, Y, PHI, ff):
    """The four equations of docs/lumped_model.md written out by hand (numpy)."""
    k = par["p"] / (2 * math.pi)
    g = par.get("g", 9.81)
    d = {n: par.get(n, 0.0) for n in ("d_MY", "d_y", "d_MA", "d_L", "d_N", "d_G")}
    F_N = par["c_N"] * (k * ff["phi_Y"] - Y[0]) + d["d_N"] * (k * ff["dphi_Y"] - Y[1])
    M_G = (par["c_G"] * (ff["phi_A"] / par["i_G"] - PHI[0])
           + d["d_G"] * (ff["dphi_A"] / par["i_G"] - PHI[1]))
    m = par["m_Y"] + par["m_L"]
    c, s = np.cos(PHI[0]), np.sin(PHI[0])
    mle = par["m_L"] * par["e"]
    return [
        (par["J_MY"] * ff["ddphi_Y"] + d["d_MY"] * ff["dphi_Y"] + k * F_N - ff["M_Y"], k * F_N),
        (m * Y[2] + mle * (c * PHI[2] - s * PHI[1] ** 2) + m * g + d["d_y"] * Y[1] - F_N, F_N),
        (par["J_MA"] * ff["ddphi_A"] + d["d_MA"] * ff["dphi_A"] + M_G / par["i_G"] - ff["M_A"],
         M_G / par["i_G"]),
        ((par["J_L"] + mle * par["e"]) * PHI[2] + mle * c * Y[2] + mle * g * c + d["d_L"] * PHI[1]
         - M_G, M_G),
    ]


@pytest.mark.parametrize("seed", range(4))
def test_feedforward_satisfies_hand_written_equations(seed):
    # random parameters (incl. all dampers, alternately zero coupling dampers) and a random move
    rng = np.random.default_rng(seed)
    par = {n: v * rng.uniform(0.5, 2.0) for n, v in REFERENCE.items()}
    par.update(d_MY=rng.uniform(0, 0.1), d_MA=rng.uniform(0, 0.1), g=9.81)
    if seed % 2:
        par.update(d_N=rng.uniform(1e4, 1e5), d_G=rng.uniform(1e3, 1e4))
    m = YAModel(**par)
    t = np.linspace(0, 0.5, 2001)
    Y, PHI = move(t, 0.05, 0.45, (rng.uniform(-0.2, 0), rng.uniform(0, 0.3)),
                  (rng.uniform(-2, 0), rng.uniform(0, 2)))
    ff = m.feedforward(t, Y, PHI)
    for i, (res, scale) in enumerate(residuals(par, Y, PHI, ff)):
        # each residual is a difference of terms of size |scale|; 1e-9 of that leaves room for
        # the cancellation k phi_Y - y (about 4 digits) in double precision
        assert np.max(np.abs(res)) <= 1e-9 * np.max(np.abs(scale)), f"equation {i}"
    # the returned motor velocities are the derivatives of the returned angles: compare with a
    # quintic spline derivative of phi (error ~ h^5 phi^(6), far below 1e-7 of the peak)
    from scipy.interpolate import make_interp_spline
    for name in ("phi_Y", "phi_A"):
        d_num = make_interp_spline(t, ff[name], k=5).derivative()(t)[10:-10]
        scale = np.max(np.abs(ff["d" + name]))
        assert np.max(np.abs(d_num - ff["d" + name][10:-10])) <= 1e-7 * scale


# ---------------------------------------------------------------------- forward simulation ---
@pytest.mark.parametrize("params, tol_y, tol_phi", [
    (REFERENCE, 1e-8, 1e-7),
    (DAMPED, 1e-6, 1e-6),
    (dict(REFERENCE, d_N=4e4), 1e-6, 1e-6),       # one damper: singular D(x), still flat
])
def test_forward_simulation_tracks_planned_trajectory(params, tol_y, tol_phi):
    # feedforward torques from rest into the full nonlinear model (DOP853, rtol = atol = 1e-12),
    # torques interpolated by a quintic spline on a 4000-sample grid (error far below tolerance)
    m = YAModel(**params)
    t = np.linspace(0.0, 0.4, 4001)
    Y, PHI = move(t)
    ff = m.feedforward(t, Y, PHI)
    sim = m.simulate(t, ff["M_Y"], ff["M_A"], ff["x"][:, 0])
    assert np.max(np.abs(sim["y"] - Y[0])) < tol_y
    assert np.max(np.abs(sim["phi_L"] - PHI[0])) < tol_phi
    assert np.max(np.abs(sim["phi_Y"] - ff["phi_Y"])) * m.k < 10 * tol_y
    assert np.max(np.abs(sim["phi_A"] - ff["phi_A"])) / params["i_G"] < 10 * tol_phi
    # without the feedforward's dynamic part (gravity hold only) the bridge visibly lags
    hold = m.simulate(t, np.full_like(t, ff["M_Y"][0]), np.full_like(t, ff["M_A"][0]), ff["x"][:, 0])
    assert np.max(np.abs(hold["phi_L"] - PHI[0])) > 0.1


# ---------------------------------------------------------------------- eigenfrequencies ---
def test_reference_eigenfrequencies(model):
    f = model.eigenfrequencies(0.0)
    # c_N = 8e8 (two screws of 4e8 N/m): Y 124.1 Hz, A 102.4 Hz at phi_L = 0
    assert abs(f["Y"] - 124.0) < 1.0 and abs(f["A"] - 103.0) < 1.0


def test_eigenfrequencies_against_two_mass_formulas():
    # at phi_L = -90 deg, cos(phi_L) = 0 decouples Y and A: two two-mass oscillators; the A one
    # carries the pendulum stiffness m_L g e of the hanging bridge. Closed-form 2x2 eigenvalues.
    m = YAModel(**REFERENCE)
    p = REFERENCE
    k = p["p"] / (2 * math.pi)
    m1, m2 = p["J_MY"] / k ** 2, p["m_Y"] + p["m_L"]
    w2_y = p["c_N"] * (1 / m1 + 1 / m2)
    # A: coordinates a = phi_A / i_G, phi_L; M = diag(i_G^2 J_MA, J_L + m_L e^2)
    Ja, Jl = p["i_G"] ** 2 * p["J_MA"], p["J_L"] + p["m_L"] * p["e"] ** 2
    c, kg = p["c_G"], p["m_L"] * 9.81 * p["e"]
    tr = c / Ja + (c + kg) / Jl
    det = (c * (c + kg) - c * c) / (Ja * Jl)
    w2_a = (tr + math.sqrt(tr * tr - 4 * det)) / 2
    f = m.eigenfrequencies(-math.pi / 2)
    assert f["Y"] == pytest.approx(math.sqrt(w2_y) / (2 * math.pi), rel=1e-10)
    assert f["A"] == pytest.approx(math.sqrt(w2_a) / (2 * math.pi), rel=1e-10)


# ------------------------------------------------------------------------ stable inversion ---
def test_vanishing_coupling_damper_converges_to_undamped_feedforward(model):
    # d_N, d_G -> 0: zero dynamics infinitely fast, the r = 3 inversion must approach the r = 4
    # algebraic parametrisation; the difference is O(d/c) ~ 1e-12 s times the jerk terms
    t = np.linspace(0.0, 0.4, 2001)
    Y, PHI = move(t)
    undamped = model.feedforward(t, Y, PHI)
    tiny = YAModel(**REFERENCE, d_N=1e-2, d_G=1e-3).feedforward(t, Y, PHI)
    for name in ("M_Y", "M_A", "phi_Y", "phi_A", "dphi_Y", "dphi_A"):
        scale = np.max(np.abs(undamped[name]))
        assert np.max(np.abs(tiny[name] - undamped[name])) < 1e-9 * scale, name


@pytest.mark.parametrize("n_coarse", [6, 21])
def test_coarse_grid_gives_the_fine_grid_feedforward(n_coarse):
    # the zero dynamics is integrated between samples on the degree-9 Hermite interpolant of
    # the outputs (exact for these polynomials), so a coarse grid reproduces the fine one;
    # remaining differences are rounding (1e-9 of the peaks)
    m = YAModel(**DAMPED)
    t_fine = np.linspace(0.0, 0.3, 6001)
    t_coarse = t_fine[:: (6000 // (n_coarse - 1))]
    fine = m.feedforward(t_fine, *move(t_fine, 0.0, 0.3))
    coarse = m.feedforward(t_coarse, *move(t_coarse, 0.0, 0.3))
    idx = np.arange(0, 6001, 6000 // (n_coarse - 1))
    for name in ("M_Y", "M_A", "phi_Y", "phi_A", "dphi_Y", "dphi_A", "screw_deflection"):
        scale = np.max(np.abs(fine[name]))
        assert np.max(np.abs(coarse[name] - fine[name][idx])) < 1e-9 * scale, name


@pytest.mark.parametrize("params", [REFERENCE, DAMPED])
def test_move_ends_in_the_static_state_of_the_end_pose(params):
    # after the move the (inverted) zero dynamics has settled: the feedforward equals the static
    # hold at the end pose (closed form as above; 1e-9 covers the decay exp(alpha t) ~ 0 and the
    # cancellation in the spring forces)
    m = YAModel(**params)
    t = np.linspace(0.0, 0.45, 1801)
    Y, PHI = move(t)
    ff = m.feedforward(t, Y, PHI)
    k = params["p"] / (2 * math.pi)
    F = (params["m_Y"] + params["m_L"]) * 9.81
    M_G = params["m_L"] * 9.81 * params["e"] * math.cos(PHI[0, -1])
    assert ff["M_Y"][-1] == pytest.approx(k * F, rel=1e-9)
    assert ff["M_A"][-1] == pytest.approx(M_G / params["i_G"], rel=1e-9)
    assert ff["phi_Y"][-1] == pytest.approx((Y[0, -1] + F / params["c_N"]) / k, rel=1e-12)
    assert ff["phi_A"][-1] == pytest.approx(params["i_G"] * (PHI[0, -1] + M_G / params["c_G"]),
                                            rel=1e-12)
    assert abs(ff["dphi_Y"][-1]) < 1e-9 * np.max(np.abs(ff["dphi_Y"]))


@pytest.mark.parametrize("params", [REFERENCE, DAMPED], ids=["undamped", "damped"])
def test_centre_of_mass_on_the_axis(params):
    """e = 0 is allowed (COM on the A axis): the feedforward is still exact in a forward simulation,
    and with no coupling the A torque is the pure inertia + friction torque of the drive train."""
    model = YAModel(**{**params, "e": 0.0})
    t = np.linspace(0.0, 0.4, 2001)
    Y, PHI = move(t)
    ff = model.feedforward(t, Y, PHI)
    res = model.simulate(t, ff["M_Y"], ff["M_A"], ff["x"][:, 0])
    # same bounds as the e > 0 forward-simulation tests (integrator tolerance 1e-12)
    assert np.max(np.abs(res["y"] - Y[0])) < 1e-8
    assert np.max(np.abs(res["phi_L"] - PHI[0])) < 1e-7
    if params is REFERENCE:
        p = {**params, "e": 0.0}
        # rigid gear (d_G = 0): M_A = i_G J_MA phi_A'' + (J_L phi_L'' + d_L phi_L') / i_G, phi_A = i_G (phi_L + twist)
        J_L, i_G = p["J_L"], p["i_G"]
        twist_acc = ff["ddphi_A"] / i_G - PHI[2]
        expected = p["J_MA"] * ff["ddphi_A"] + (J_L * PHI[2] + p["d_L"] * PHI[1]) / i_G
        assert np.allclose(ff["M_A"], expected, rtol=1e-9, atol=1e-9 * np.max(np.abs(expected)))
        assert np.max(np.abs(twist_acc)) > 0  # the gear twists: the check above is not trivial
