"""Jerk-limited 7-phase s-curves and synchronised moves."""
import math

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from feeddrive.flatness import SCurve, scurve, synchronize

V, A, J = 1.0, 4.0, 60.0       # reference Y limits: m/s, m/s^2, m/s^3

# (distance, closed-form minimum duration) for the three regimes
REGIMES = {
    "cruise": (0.5, 0.5 / V + V / A + A / J),                       # v and a reached
    "no_cruise": (0.2, None),                                       # a reached, v not
    "no_const_accel": (0.001, 4 * (0.001 / (2 * J)) ** (1 / 3)),    # neither reached
}


def no_cruise_duration(dist):
    vp = 0.5 * A * (-A / J + math.sqrt((A / J) ** 2 + 4 * dist / A))   # v (v/a + a/j) = D
    assert vp < V and vp * J >= A * A
    return 2 * A / J + 2 * vp / A


@pytest.mark.parametrize("regime", list(REGIMES))
@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_limits_duration_symmetry_and_exact_end(regime, direction):
    dist, duration = REGIMES[regime]
    duration = duration or no_cruise_duration(dist)
    y_S = 0.3
    y_E = y_S + direction * dist
    move = SCurve(y_S, y_E, V, A, J, t_S=0.1)
    assert move.duration == pytest.approx(duration, rel=1e-12)
    d = move.phase_durations
    assert d[0] == d[2] == d[4] == d[6] and d[1] == d[5]
    assert sum(d) == pytest.approx(duration, rel=1e-14)
    t = np.linspace(0.0, 0.2 + duration, 200001)
    Y = move.evaluate(t)
    assert Y.shape == (5, t.size) and np.all(Y[4] == 0)
    # limits to 1e-9 relative
    assert np.max(np.abs(Y[1])) <= V * (1 + 1e-9)
    assert np.max(np.abs(Y[2])) <= A * (1 + 1e-9)
    assert np.max(np.abs(Y[3])) <= J * (1 + 1e-9)
    # exact ends, rest outside
    after = t >= 0.1 + duration
    before = t <= 0.1
    assert np.all(Y[0][after] == y_E) and np.all(Y[0][before] == y_S)
    assert np.all(Y[1:][:, after | before] == 0)
    # rows integrate into each other. Trapezoid on 2e5 samples: across each of the 8 jerk jumps
    # the error is at most J h / 2 (total 4 J h); the continuous rows leave below 1e-7 of scale
    h = t[1] - t[0]
    for k, tol in ((2, 4 * J * h), (1, 1e-7 * V), (0, 1e-7 * dist)):
        integral = Y[k, 0] + cumulative_trapezoid(Y[k + 1], t, initial=0.0)
        assert np.max(np.abs(integral - Y[k])) < tol, k
    if regime == "cruise":       # both limits reached exactly
        assert move.peaks["velocity"] == pytest.approx(V, rel=1e-12)
        assert np.max(np.abs(Y[2])) == pytest.approx(A, rel=1e-12)


def test_synchronised_moves_share_the_transition_time():
    y = SCurve(0.0, 0.3, V, A, J)
    a = SCurve(0.0, math.pi / 2, 2.5, 8.0, 120.0)
    ys, as_ = synchronize([y, a])
    common = max(y.duration, a.duration)
    assert ys.duration == as_.duration == common
    slow = ys if y.duration < a.duration else as_
    assert slow.time_scale > 1
    t = np.linspace(0.0, common * 1.1, 20001)
    for move, lim in ((ys, (V, A, J)), (as_, (2.5, 8.0, 120.0))):
        Y = move.evaluate(t)
        for k in range(3):
            assert np.max(np.abs(Y[k + 1])) <= lim[k] * (1 + 1e-9)
        assert Y[0, -1] == move.y_E
        assert np.all(Y[1:, t > common] == 0)
    # a stretched profile is the time-optimal one in scaled time
    lam = slow.time_scale
    fast = SCurve(slow.y_S, slow.y_E, slow.v_max, slow.a_max, slow.j_max)
    np.testing.assert_allclose(slow.evaluate(t)[1], fast.evaluate(t / lam)[1] / lam, rtol=0,
                               atol=1e-12)


def test_scurve_function_and_zero_move():
    t = np.linspace(0, 1, 11)
    np.testing.assert_array_equal(scurve(t, 0, 0.1, V, A, J), SCurve(0, 0.1, V, A, J).evaluate(t))
    zero = SCurve(1.0, 1.0, V, A, J)
    assert zero.duration == 0
    assert np.all(zero.evaluate(t)[0] == 1.0) and np.all(zero.evaluate(t)[1:] == 0)


@pytest.mark.parametrize("kwargs, key", [
    (dict(v_max=0.0), "v_max"), (dict(a_max=-1.0), "a_max"), (dict(j_max=np.nan), "j_max"),
    (dict(y_E=np.inf), "y_E"), (dict(t_T=0.1), "t_T")])
def test_bad_input(kwargs, key):
    args = dict(y_S=0.0, y_E=0.3, v_max=V, a_max=A, j_max=J)
    with pytest.raises(ValueError, match=key):
        SCurve(**{**args, **kwargs})


def test_synchronize_rejects_non_moves():
    with pytest.raises(ValueError, match="SCurve"):
        synchronize([])


def test_cruise_without_constant_acceleration():
    # v_max j_max < a_max^2: the acceleration peaks at sqrt(v j) < a_max, then cruises;
    # closed form t_T = D / v + 2 sqrt(v / j)
    move = SCurve(0.0, 1.0, 0.5, 4.0, 10.0)
    tj = math.sqrt(0.5 / 10.0)
    assert move.duration == pytest.approx(1.0 / 0.5 + 2 * tj, rel=1e-12)
    assert move.phase_durations[1] == 0 and move.phase_durations[3] > 0
    t = np.linspace(0, move.duration, 100001)
    Y = move.evaluate(t)
    assert move.peaks["acceleration"] == pytest.approx(10.0 * tj, rel=1e-12) and 10.0 * tj < 4.0
    # the triangular peak falls between samples: the grid misses it by at most j h
    assert 0 <= 10.0 * tj - np.max(np.abs(Y[2])) <= 10.0 * (t[1] - t[0])
    assert np.max(np.abs(Y[1])) <= 0.5 * (1 + 1e-9) and Y[0, -1] == 1.0
