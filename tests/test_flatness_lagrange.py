"""Generic Lagrange derivation, affine form, Lie derivatives and relative degree."""
import numpy as np
import pytest
import sympy as sp

from feeddrive.flatness import YAModel, rest_to_rest, ya_lagrange_model
from feeddrive.flatness.analysis import is_identically_zero, lie_derivative, relative_degree
from feeddrive.flatness.flat import flat_parametrisation
from feeddrive.flatness.lagrange import LagrangeModel, affine_system, equations_of_motion

REFERENCE = dict(J_MY=0.024, p=0.02, c_N=8e8, m_Y=1200.0, m_L=1800.0, J_L=250.0, e=0.04,
                 i_G=120.0, c_G=5e7, J_MA=0.016, d_y=3000.0, d_L=300.0)


def hand_written_residual(model):
    """The equations of docs/lumped_model.md, derived by hand (M ddq + h - Q, rows phi_Y, y, phi_A, phi_L)."""
    s = {str(p): p for p in model.parameters}
    phi_Y, y, phi_A, phi_L = model.coordinates
    dphi_Y, dy, dphi_A, dphi_L = model.velocities
    dd = sp.symbols("ddphi_Y ddy ddphi_A ddphi_L")
    M_Y, M_A = model.inputs
    k = s["p"] / (2 * sp.pi)
    F_N = s["c_N"] * (k * phi_Y - y) + s["d_N"] * (k * dphi_Y - dy)          # screw force on slide
    M_G = s["c_G"] * (phi_A / s["i_G"] - phi_L) + s["d_G"] * (dphi_A / s["i_G"] - dphi_L)
    m, m_L, e, g = s["m_Y"] + s["m_L"], s["m_L"], s["e"], s["g"]
    rows = [
        s["J_MY"] * dd[0] + s["d_MY"] * dphi_Y + k * F_N - M_Y,
        m * dd[1] + m_L * e * (sp.cos(phi_L) * dd[3] - sp.sin(phi_L) * dphi_L ** 2) + m * g
        + s["d_y"] * dy - F_N,
        s["J_MA"] * dd[2] + s["d_MA"] * dphi_A + M_G / s["i_G"] - M_A,
        (s["J_L"] + m_L * e ** 2) * dd[3] + m_L * e * sp.cos(phi_L) * dd[1]
        + m_L * g * e * sp.cos(phi_L) + s["d_L"] * dphi_L - M_G,
    ]
    return dd, rows


def test_generic_derivation_equals_hand_written_equations():
    model = ya_lagrange_model(screw_damped=True, gear_damped=True)
    eom = equations_of_motion(model)
    dd, rows = hand_written_residual(model)
    generic = eom.residual(dd)
    for i, row in enumerate(rows):
        assert sp.simplify(generic[i] - row) == 0, f"row {i} differs"   # exact symbolic identity


def test_affine_system_matches_numeric_solve():
    # ddq from f + G u must equal numpy.linalg.solve(M, Q - h) of the hand-written equations
    model = ya_lagrange_model(True, True)
    system = affine_system(equations_of_motion(model))
    rng = np.random.default_rng(1)
    values = {p: rng.uniform(0.5, 2.0) for p in model.parameters}
    state = dict(zip(system.state, rng.uniform(-1, 1, 8)))
    u = dict(zip(system.inputs, rng.uniform(-1, 1, 2)))
    xdot = (system.drift + system.input_fields * sp.Matrix(system.inputs)).subs({**values, **state, **u})
    dd, rows = hand_written_residual(model)
    lin = sp.Matrix(rows).subs({**values, **state, **u})
    A = np.array(lin.jacobian(dd), dtype=float)
    b = -np.array(lin.subs({d: 0 for d in dd}), dtype=float).ravel()
    np.testing.assert_allclose(np.array(xdot[1::2], dtype=float).ravel(), np.linalg.solve(A, b),
                               rtol=1e-12)   # rational arithmetic vs. LAPACK: rounding only
    np.testing.assert_allclose(np.array(xdot[0::2], dtype=float).ravel(),
                               [float(state[v]) for v in model.velocities], rtol=0, atol=0)


def two_mass_model():
    """Motor J (angle phi, torque u) tied by a spring c to a mass m at position y (toy check)."""
    phi, y, dphi, dy, u = sp.symbols("phi y dphi dy u", real=True)
    J, m, c = sp.symbols("J m c", positive=True)
    return LagrangeModel((phi, y), (dphi, dy), (J * dphi ** 2 + m * dy ** 2) / 2,
                         c * (phi - y) ** 2 / 2, sp.Integer(0), (u, 0), (u,), (J, m, c))


def test_two_mass_relative_degree_and_flat_parametrisation():
    model = two_mass_model()
    eom = equations_of_motion(model)
    system = affine_system(eom)
    rd = relative_degree(system, [model.coordinates[1]])
    assert rd.degrees == [4] and rd.total == 4
    J, m, c = model.parameters
    assert sp.simplify(rd.decoupling_matrix[0, 0] - c / (J * m)) == 0     # y'''' = c/(J m) u + ...
    flat = flat_parametrisation(eom, [model.coordinates[1]])
    y = flat.jets[0]
    # hand: phi = y + m y''/c, u = J phi'' + c (phi - y) = J (y'' + m y''''/c) + m y''
    pos = flat.axes[0].expressions[0]
    assert sp.simplify(pos - (y[0] + m * y[2] / c)) == 0
    qa, dqa, ddqa = flat.actuated_symbols[0]
    u = flat.inputs[0].subs({qa: pos, ddqa: flat.axes[0].expressions[2]})
    assert sp.simplify(u - (J * (y[2] + m * y[4] / c) + m * y[2])) == 0


def test_lie_derivative_and_zero_test():
    x1, x2, a = sp.symbols("x1 x2 a")
    f = sp.Matrix([x2, -a * sp.sin(x1)])
    assert sp.simplify(lie_derivative(x1 ** 2, f, (x1, x2)) - 2 * x1 * x2) == 0
    assert is_identically_zero(sp.sin(x1) ** 2 + sp.cos(x1) ** 2 - 1)
    assert not is_identically_zero(sp.sin(x1) ** 2 - sp.cos(x1) ** 2)


def test_kinetic_energy_must_be_quadratic():
    q, dq = sp.symbols("q dq")
    bad = LagrangeModel((q,), (dq,), dq ** 3, q ** 2, sp.Integer(0), (0,), (), ())
    with pytest.raises(ValueError, match="quadratic"):
        equations_of_motion(bad)


@pytest.mark.parametrize("d_N, d_G, expected, regular", [
    (0.0, 0.0, [4, 4], True), (4e4, 4e3, [3, 3], True),
    # one coupling damper: its force reaches the other output's 3rd derivative through the mass
    # coupling m_L e cos(phi_L), both rows of D(x) then depend on one input only -> singular
    (4e4, 0.0, [3, 3], False), (0.0, 4e3, [3, 3], False)])
def test_relative_degree_of_ya_model(d_N, d_G, expected, regular):
    model = YAModel(**REFERENCE, d_N=d_N, d_G=d_G)
    assert model.relative_degree == expected
    assert model.decoupling_regular is regular
    assert sum(model.relative_degree) == (8 if (d_N == 0 and d_G == 0) else 6)


@pytest.mark.parametrize("d_N, d_G", [(0.0, 0.0), (4e4, 4e3)])
def test_paper_eq7_equals_flat_parametrisation(d_N, d_G):
    # u* = D^-1(x_d) (y^(r) - b(x_d)) evaluated from the Lie-derivative analysis must equal the
    # torques of the flat parametrisation along the whole move; both are exact, so only
    # rounding in the (large) generated expressions remains: 1e-7 of the peak torque.
    model = YAModel(**REFERENCE, d_N=d_N, d_G=d_G)
    t = np.linspace(0.0, 0.4, 801)
    Y = rest_to_rest(4, t, 0.02, 0.35, 0.0, 0.2)
    PHI = rest_to_rest(4, t, 0.02, 0.35, 0.3, -0.9)
    ff = model.feedforward(t, Y, PHI)
    D, b = model.decoupling(ff["x"])
    r = model.relative_degree
    target = np.array([Y[r[0]], PHI[r[1]]])
    u = np.linalg.solve(np.moveaxis(D, -1, 0), np.moveaxis(target - b, -1, 0)[..., None])[..., 0].T
    for i, name in enumerate(("M_Y", "M_A")):
        scale = np.max(np.abs(ff[name]))
        np.testing.assert_allclose(u[i], ff[name], rtol=0, atol=1e-7 * scale)
