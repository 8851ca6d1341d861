"""Transition-time optimisation of joint Y/A polynomial moves."""
import math

import numpy as np
import pytest

from feeddrive.flatness import YAModel
from feeddrive.flatness.transition import (AxisLimits, joint_move, optimal_transition_time,
                                           polynomial_peak_factors)

REFERENCE = dict(J_MY=0.024, p=0.02, c_N=8e8, m_Y=1200.0, m_L=1800.0, J_L=250.0, e=0.04,
                 i_G=120.0, c_G=5e7, J_MA=0.016, d_y=3000.0, d_L=300.0)
LIM_Y = AxisLimits(torque=140.0, speed=314.16, velocity=1.0, acceleration=4.0)
LIM_A = AxisLimits(torque=160.0, speed=314.16, velocity=2.5, acceleration=8.0)


@pytest.fixture(scope="module")
def model():
    return YAModel(**REFERENCE)


def test_peak_factors_closed_form():
    # r = 1: p = 3 tau^2 - 2 tau^3: p'(1/2) = 3/2, p''(0) = 6
    assert polynomial_peak_factors(1) == pytest.approx((1.5, 6.0), rel=1e-12)
    # r = 2: p' = 30 tau^2 (1-tau)^2 -> 15/8; p'' max at tau = (3 - sqrt 3)/6 -> 10/sqrt(3)
    assert polynomial_peak_factors(2) == pytest.approx((15 / 8, 10 / math.sqrt(3)), rel=1e-10)


def peaks(model, t_T, y_move, phi_move, n=20001):
    # independent of the optimiser's grid: 5x more samples
    t = np.linspace(0.0, t_T, n)
    Y, PHI = joint_move(t, t_T, y_move, phi_move)
    ff = model.feedforward(t, Y, PHI)
    return {"Y.velocity": np.max(np.abs(Y[1])) / LIM_Y.velocity,
            "Y.acceleration": np.max(np.abs(Y[2])) / LIM_Y.acceleration,
            "A.velocity": np.max(np.abs(PHI[1])) / LIM_A.velocity,
            "A.acceleration": np.max(np.abs(PHI[2])) / LIM_A.acceleration,
            "Y.torque": np.max(np.abs(ff["M_Y"])) / LIM_Y.torque,
            "A.torque": np.max(np.abs(ff["M_A"])) / LIM_A.torque,
            "Y.speed": np.max(np.abs(ff["dphi_Y"])) / LIM_Y.speed,
            "A.speed": np.max(np.abs(ff["dphi_A"])) / LIM_A.speed}


@pytest.mark.parametrize("y_move, phi_move, lim_a, binding", [
    ((0.0, 0.3), (0.0, math.pi / 2), LIM_A, "A.velocity"),             # the demo move
    # fast A limits: the Y torque (gravity + acceleration of 3000 kg) binds
    ((0.0, 0.3), (0.0, 0.1), AxisLimits(160.0, 314.16, 50.0, 500.0), None),
])
def test_optimum_is_feasible_and_minimal(model, y_move, phi_move, lim_a, binding):
    res = optimal_transition_time(model, y_move, phi_move, LIM_Y, lim_a)
    assert res.t_T >= res.kinematic_bound
    if binding is not None:
        assert res.binding == binding
    else:
        assert res.binding.endswith("torque") and res.t_T > res.kinematic_bound * 1.01
    # all limits hold at t_T (1e-6: the 4001-sample peak may be lower than the true peak by
    # O((pi/4000)^2) ~ 1e-6 relative) and the binding ratio is 1
    assert max(res.ratios.values()) <= 1 + 1e-9
    assert res.ratios[res.binding] == pytest.approx(1.0, abs=1e-6)
    if lim_a is LIM_A:
        fine = peaks(model, res.t_T, y_move, phi_move)
        assert max(fine.values()) <= 1 + 1e-6
    # 0.1 % shorter violates the binding limit (the ratio grows at least like 1/t_T)
    t = np.linspace(0.0, res.t_T * 0.999, 4001)
    Y, PHI = joint_move(t, res.t_T * 0.999, y_move, phi_move)
    ff = model.feedforward(t, Y, PHI)
    worst = {"Y.torque": np.max(np.abs(ff["M_Y"])) / LIM_Y.torque,
             "A.velocity": np.max(np.abs(PHI[1])) / lim_a.velocity}
    assert max(worst.values()) > 1.0


def test_infeasible_holding_torque_raises(model):
    weak = AxisLimits(torque=50.0, speed=314.16, velocity=1.0, acceleration=4.0)   # hold needs 94 N m
    with pytest.raises(ValueError, match="Y.torque"):
        optimal_transition_time(model, (0.0, 0.1), (0.0, 0.1), weak, LIM_A, t_max=5.0)


def test_limits_from_mapping_and_errors(model):
    res = optimal_transition_time(model, (0.0, 0.3), (0.0, math.pi / 2),
                                  dict(torque=140.0, speed=314.16, velocity=1.0, acceleration=4.0),
                                  LIM_A)
    assert res.binding == "A.velocity"
    with pytest.raises(ValueError, match="acceleration"):
        optimal_transition_time(model, (0, 0.3), (0, 1), dict(torque=1, speed=1, velocity=1), LIM_A)
    with pytest.raises(ValueError, match="Y.velocity"):
        optimal_transition_time(model, (0, 0.3), (0, 1), AxisLimits(140.0, 314.16, -1.0, 4.0), LIM_A)
