"""The friction element (feeddrive.physics.friction): Coulomb friction with an elastic pre-sliding
range. Its law against closed forms (the elasto-plastic loop of a displacement cycle, the stick
spring-damper, steady sliding), its jet along a motion against finite differences, its time step
against the exact motion of a mass on the bristle, its forward-simulation form against the law,
and the parameters the engines take from it."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import feeddrive as fd
from feeddrive.physics.friction import CoulombFriction, bristle_advance, bristle_force, bristle_step

F_C, Z_C, D = 1200.0, 5e-6, 2e4     # N, m, N s/m: the reference machine's Y guides


@pytest.fixture
def element():
    return CoulombFriction(F_C, Z_C, D)


def _loop(x):
    """The elasto-plastic (Prandtl) loop of a displacement path ``x`` from rest, closed form: the
    force follows ``F_r + sigma_0 (x - x_r)`` from the last reversal ``(x_r, F_r)``, limited to
    ``+-F_c``."""
    k = F_C / Z_C
    out, xr, fr = [], x[0], 0.0
    direction = 0.0
    for i, xi in enumerate(x):
        if i and np.sign(xi - x[i - 1]) not in (0.0, direction):  # a reversal: restart from its point
            direction = np.sign(xi - x[i - 1])
            xr, fr = x[i - 1], out[-1]
        out.append(float(np.clip(fr + k * (xi - xr), -F_C, F_C)))
    return np.array(out)


def test_law_is_a_spring_damper_in_stick_and_the_sliding_force_in_slip(element):
    k = F_C / Z_C
    assert element.stiffness == pytest.approx(k, rel=1e-15) and element.n_states == 1
    np.testing.assert_array_equal(element.initial_state(), [0.0])
    z = np.array([-Z_C, -0.5 * Z_C, 0.0, 0.25 * Z_C, Z_C])
    v = np.array([0.0, 1e-3, -2e-3, 0.0, 0.0])
    np.testing.assert_allclose(element.value(v, z), k * z + D * v, rtol=1e-14, atol=1e-9)
    # at the limit, moving on: the sliding force, whatever the speed (the damper does not add)
    np.testing.assert_array_equal(element.value([0.3, -0.3], [Z_C, -Z_C]), [F_C, -F_C])
    np.testing.assert_array_equal(element.sliding_force([-0.2, 0.0, 0.1]), [-F_C, 0.0, F_C])
    assert element.rest_stiffness() == element.stiffness and element.rest_damping() == D
    assert element.scaled(0.5) == CoulombFriction(0.5 * F_C, Z_C, 0.5 * D)
    off = CoulombFriction(0.0, Z_C, D)
    assert not off.active and element.active and off.rest_stiffness() == off.rest_damping() == 0.0


def test_a_displacement_cycle_follows_the_elasto_plastic_loop(element):
    """Along x(t) = A sin(w t) with A = 3 z_c (slides) and A = 0.4 z_c (sticks), undamped bristle:
    the jet's force against the closed-form loop; rate-independent (two frequencies, the same
    force over the displacement); in stick the spring ``sigma_0 x`` exactly."""
    law = CoulombFriction(F_C, Z_C)
    for amp in (3 * Z_C, 0.4 * Z_C):
        for w in (2 * math.pi * 2.0, 2 * math.pi * 50.0):
            t = np.linspace(0.0, 2.5 * 2 * math.pi / w, 20001)
            x = amp * np.sin(w * t)
            F, = law.along(t, [amp * w * np.cos(w * t)])
            # the jet's displacement is the trapezoid of the velocity: 1e-8 of A on this grid
            np.testing.assert_allclose(F, _loop(x), atol=2e-6 * F_C)
            if amp < Z_C:
                np.testing.assert_allclose(F, law.stiffness * x, atol=2e-6 * F_C)
    # the damper adds sigma_1 v in stick, nothing in slip
    t = np.linspace(0.0, 0.5, 20001)
    w, amp = 2 * math.pi * 4.0, 3 * Z_C
    v = amp * w * np.cos(w * t)
    F0, = law.along(t, [v])
    F1, = element.along(t, [v])
    stick = np.abs(F0) < 0.999 * F_C
    assert stick.any() and (~stick).any()
    np.testing.assert_allclose(np.clip(F0 + D * v, -F_C, F_C)[stick], F1[stick], atol=2e-6 * F_C)


def test_jet_along_a_motion_equals_finite_differences_of_the_force(element):
    """F, F', F'' from rest along v(t) = 2e-4 sin(2 pi 3 t) m/s up to its reversal at 1/6 s
    (sticks first, then slides):
    F' and F'' against central differences of F (refined grid, steps 1e-7 s and 1e-5 s) in stick;
    0 in slip, where the force is constant; the slip starts where the stick force reaches F_c."""
    w, amp = 2 * math.pi * 3.0, 2e-4
    t = np.linspace(0.0, 0.16, 1601)
    jet = [amp * np.sin(w * t), amp * w * np.cos(w * t), -amp * w * w * np.sin(w * t)]
    F, dF, ddF = element.along(t, jet)
    k = element.stiffness
    x = amp / w * (1.0 - np.cos(w * t))                        # the displacement from rest
    stick = k * x + D * jet[0] < F_C
    assert stick[:10].all() and (~stick).any()
    np.testing.assert_allclose(F[stick], (k * x + D * jet[0])[stick], rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(F[~stick], F_C)
    h1, h2 = 1e-7, 1e-5

    def force(s):
        return np.clip(k * amp / w * (1.0 - np.cos(w * s)) + D * amp * np.sin(w * s), -F_C, F_C)

    inner = stick & (k * x + D * jet[0] < F_C - 1.0)          # away from the slip's start
    fd1 = (force(t + h1) - force(t - h1)) / (2 * h1)
    fd2 = (force(t + h2) - 2 * force(t) + force(t - h2)) / h2 ** 2
    np.testing.assert_allclose(dF[inner], fd1[inner], rtol=1e-6, atol=1e-6 * k * amp)
    np.testing.assert_allclose(ddF[inner], fd2[inner], rtol=1e-4, atol=1e-4 * k * amp * w)
    np.testing.assert_array_equal(dF[~stick], 0.0)
    np.testing.assert_array_equal(ddF[~stick], 0.0)
    assert len(element.along(t, jet[:1])) == 1 and len(element.along(t, jet[:2])) == 2
    with pytest.raises(ValueError, match="velocity and up to two"):
        element.along(t, jet + [jet[0]])


def test_step_advances_the_bristle_exactly_for_a_held_velocity(element):
    k = element.stiffness
    h = 62.5e-6
    z, v = 0.0, 2e-3
    force, z1 = element.step(v, h, element.initial_state())
    assert z1.shape == (1,) and z1[0] == pytest.approx(v * h, rel=1e-14)
    assert force == pytest.approx(k * v * h + D * v, rel=1e-14)
    # held long enough, the bristle reaches the limit where the stick force reaches F_c: slip
    for _ in range(1000):
        force, z1 = element.step(v, h, z1)
    assert z1[0] == Z_C and force == F_C
    # reversal: stick again from +F_c
    force, z2 = element.step(-1e-4, h, z1)
    assert z2[0] == pytest.approx(Z_C - 1e-4 * h, rel=1e-14)
    assert force == pytest.approx(k * z2[0] - D * 1e-4, rel=1e-12)
    # the compiled engines' function is the element's step and the composition of its parts
    for vv, zz in ((3e-3, 1e-6), (-3e-3, 1e-6), (1e-5, Z_C), (-1e-5, Z_C), (0.0, -2e-6), (0.2, -Z_C)):
        f, zn = bristle_step(vv, h, zz, F_C, k, D)
        za = bristle_advance(zz, vv * h, vv, F_C, k, D)
        assert zn == za and f == bristle_force(za, vv, F_C, k, D)
        assert element.step(vv, h, [zz]) == (f, pytest.approx(np.array([zn])))
    np.testing.assert_array_equal(element.state_rate(0.3, [Z_C]), [0.0])     # slip: held at the limit
    np.testing.assert_array_equal(element.state_rate(-1e-4, [Z_C]), [-1e-4])  # reversal: sticks


def test_the_step_keeps_a_mass_on_the_bristle_at_constant_energy():
    """A 67 kg mass (a guide column's modal mass on the flexible slide) on half the guides' bristle,
    stepped at the current cycle (omega h = 0.084) as the engines do -- the motion exact for the
    held force, the bristle from :meth:`step` -- oscillates in stick at constant amplitude over 300
    periods (symplectic: within 1.5 %, the bristle's half-step offset against the velocity; the
    force of the step's start would grow by e^(omega^2 h^2 / 2 x 22 500) = e^79), at the natural
    frequency within (omega h)^2 / 24 (3e-4)."""
    law = CoulombFriction(0.5 * F_C, Z_C)
    m, h = 67.0, 62.5e-6
    w = math.sqrt(law.stiffness / m)
    x, v, z = 0.5 * Z_C, 0.0, np.array([0.5 * Z_C])
    n = int(300 * 2 * math.pi / (w * h))
    xs = np.empty(n)
    for i in range(n):
        f, z = law.step(v, h, z)
        a = -f / m
        x, v = x + v * h + 0.5 * a * h * h, v + a * h
        xs[i] = z[0]
    peaks = [np.max(np.abs(xs[j:j + 1000])) for j in (0, n - 1000)]
    assert peaks[1] == pytest.approx(peaks[0], rel=0.015) and peaks[0] == pytest.approx(0.5 * Z_C, rel=0.05)
    spectrum = np.abs(np.fft.rfft(xs * np.hanning(n)))
    f_peak = np.fft.rfftfreq(n, h)[np.argmax(spectrum)]
    assert f_peak == pytest.approx(w / (2 * math.pi), rel=max(3e-4, 2.0 / (n * h) / (w / (2 * math.pi))))


def test_forward_simulation_form_reproduces_the_law(element):
    """A mass of 3000 kg under F(t) = 1.5 F_c sin(2 pi 10 t): integrated with the element's
    value/state_rate (solve_ivp) against the same motion stepped at 2 us with
    :meth:`step` (the time-stepping form; its own error below 1e-3 of the travel)."""
    m = 3000.0

    def load(t):
        return 1.5 * F_C * math.sin(2 * math.pi * 10 * t)

    def rhs(t, s):
        f = float(element.value(s[1], s[2:]))
        return [s[1], (load(t) - f) / m, *element.state_rate(s[1], s[2:])]

    # RK45 at rtol 1e-6 (its error on the travel about 2e-5 relative here)
    sol = solve_ivp(rhs, (0.0, 0.15), [0.0, 0.0, 0.0], method="RK45", rtol=1e-6, atol=1e-11, max_step=1e-3,
                    dense_output=True)
    h = 2e-6
    x = v = 0.0
    z = element.initial_state()
    t_end = 0.15
    for i in range(int(round(t_end / h))):
        f, z = element.step(v, h, z)
        a = (load((i + 0.5) * h) - f) / m
        x, v = x + v * h + 0.5 * a * h * h, v + a * h
    travel = np.max(np.abs(sol.sol(np.linspace(0, t_end, 3001))[0]))
    assert travel > 10 * Z_C                               # it slides back and forth
    assert abs(x - sol.y[0, -1]) < 1e-3 * travel


def test_engines_take_their_parameters_from_the_element():
    m = fd.load_machine("reference")
    y, a = m.friction("Y"), m.friction("A")
    assert (y.force, y.presliding_range, y.damping) == (m.y_axis.guide_coulomb, m.y_axis.presliding_range,
                                                        m.y_axis.presliding_damping)
    assert (a.force, a.presliding_range, a.damping) == (m.a_axis.bearing_coulomb, m.a_axis.presliding_range,
                                                        m.a_axis.presliding_damping)
    # a contact carrying half of the element: half the force, stiffness and damping, the same range
    half = y.scaled(0.5)
    assert (half.force, half.stiffness, half.damping, half.presliding_range) == (
        0.5 * y.force, 0.5 * y.stiffness, 0.5 * y.damping, y.presliding_range)
    assert y.kernel_parameters()[1:] == (y.force, y.stiffness, y.damping)
    with pytest.raises(ValueError, match="unknown axis"):
        m.friction("Z")


def test_the_compiled_law_of_the_fast_engine_is_the_elements():
    pytest.importorskip("numba")
    from feeddrive.simulation.fast import kernel as fast_kernel

    k = F_C / Z_C
    for v in np.linspace(-3e-3, 3e-3, 13):
        for z in np.linspace(-Z_C, Z_C, 7):
            assert fast_kernel._friction_step(float(v), 62.5e-6, float(z), F_C, k, D) == \
                bristle_step(float(v), 62.5e-6, float(z), F_C, k, D)


@pytest.mark.parametrize("force, z_c, d", [(-1.0, 1e-6, 0.0), (1.0, 0.0, 0.0), (math.nan, 1e-6, 0.0),
                                           (1.0, math.inf, 0.0), (True, 1e-6, 0.0), (1.0, 1e-6, -1.0)])
def test_bad_parameters_name_the_field(force, z_c, d):
    with pytest.raises(ValueError, match="CoulombFriction.(force|presliding_range|damping)"):
        CoulombFriction(force, z_c, d)
