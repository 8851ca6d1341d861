"""Gantry grouping and main-sub coupling on the reference machine's controllers."""

import numpy as np
import pytest

from feeddrive import load_machine, reference_machine_path
from feeddrive.control.bank import ControllerBank
from feeddrive.control.errors import SynchronismError
from feeddrive.control.feedforward import rigid_axis_inertia
from feeddrive.control.setpoints import AxisSetpoints
from feeddrive.simulation.lumped_plant import combine, machine_plant, simulate_lumped_plant as simulate, two_mass


@pytest.fixture(scope="module")
def machine():
    return load_machine(reference_machine_path())


def y_move(t):
    """Smooth 10 mm move (quintic, closed form) from 10 ms to 110 ms."""
    s = np.clip((np.asarray(t) - 0.01) / 0.1, 0.0, 1.0)
    return 0.01 * s ** 3 * (10 - 15 * s + 6 * s ** 2)


def separate_axes(machine):
    """Each drive on its own two-mass plant (Y: motor + half slide mass via its screw; A: rigid-ish);
    identical for identical drives, and mechanically uncoupled, so synchronism is the controllers' job.
    (An A motor alone has no rest under its main-sub tension: runs on it start from zero, ``_zero``.)"""
    plants = []
    for n in machine.drives:
        d = machine.drives[n]
        mpl = machine.motor_per_load(d.axis)
        J_load = rigid_axis_inertia(machine, d.axis) / len(machine.axis_drives(d.axis)) - d.motor.inertia
        c = (machine.y_axis.screw_stiffness_at(0.0) if d.axis == "Y" else machine.a_axis.gear_stiffness / 2) / mpl ** 2
        plants.append(two_mass(d.motor.inertia, J_load, c, 2e-3 * c ** 0.5, mpl))
    return combine(*plants)


def _zero(plant):
    return np.zeros(plant.A.shape[0])


def test_identical_gantry_axes_stay_identical(machine):
    bank = ControllerBank.from_machine(machine, AxisSetpoints("Y", y_move), t_end=0.2)
    plant = separate_axes(machine)
    simulate(bank, plant, 0.2, x0=_zero(plant))
    log = bank.log
    y1, y2 = log.drive("Y1"), log.drive("Y2")
    assert np.abs(y1.position_actual).max() > 9e-3
    for field in ("position_actual", "speed_actual", "torque", "current_actual", "voltage"):
        a, b = getattr(y1, field), getattr(y2, field)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * np.abs(a).max())
    assert np.abs(log.gantry["Y"].sync_difference).max() < 1e-15


def test_disturbed_gantry_axis_trips_the_synchronism_limit(machine):
    m = machine.with_values({"y_axis.sync_limit": 5e-5})
    i2 = list(m.drives).index("Y2")

    def push(t):                       # 60 N m on Y2's motor from 50 ms
        d = np.zeros(len(m.drives))
        d[i2] = 60.0 if t >= 0.05 else 0.0
        return d
    bank = ControllerBank.from_machine(m, None, t_end=0.2)
    with pytest.raises(SynchronismError) as err:
        simulate(bank, separate_axes(m), 0.2, x0=_zero(separate_axes(m)), disturbance=push)
    e = err.value
    assert (e.group, e.guide, e.axis) == ("Y", "Y1", "Y2")
    assert 0.05 < e.t < 0.1 and abs(e.difference) > 5e-5 and e.limit == 5e-5
    for word in ("'Y'", "'Y1'", "'Y2'", "t = "):
        assert word in str(e)
    # without the check the difference is only logged, and it is what tripped above
    bank = ControllerBank.from_machine(m, None, t_end=0.2, sync_check=False)
    simulate(bank, separate_axes(m), 0.2, x0=_zero(separate_axes(m)), disturbance=push)
    diff = bank.log.gantry["Y"].sync_difference[:, 0]
    assert np.abs(diff).max() > 5e-5
    np.testing.assert_allclose(diff, bank.log.drive("Y2").position_actual - bank.log.drive("Y1").position_actual,
                               atol=1e-4)   # the logged difference is of the delayed measurements


@pytest.mark.parametrize("w", [0.5, 0.7])
def test_equalisation_steady_split_follows_the_weighting(machine, w):
    # without the Coulomb friction: at rest the bearings stick on their pre-sliding bristles, a
    # spring to ground that carries a share of a constant load (2.08 N m of the 8 N m after 2 s,
    # measured), so the motors' total would not balance the load; the split is the controllers'
    m = machine.without_coulomb_friction().with_values(
        {"main_sub.A_left.weighting": w, "main_sub.A_right.weighting": w})
    i = list(m.drives).index("A_right_main")
    load = np.zeros(len(m.drives))
    load[i] = 8.0                      # a constant external torque on one motor of the A axis

    # 2 s: the slowest closed-loop pole of the equalisation (T_np) with the reference speed loops
    # has decayed below the 1e-4 tolerance by then
    bank = ControllerBank.from_machine(m, None, t_end=2.0)
    simulate(bank, machine_plant(m), 2.0, disturbance=lambda t: load if t > 0.05 else 0 * load)
    log = bank.log
    total = 0.0
    for pair in ("A_left", "A_right"):
        p = m.main_sub[pair]
        Mm = log.drive(p.main).torque[-1] - log.main_sub[pair].tension[-1]
        Ms = log.drive(p.sub).torque[-1] + log.main_sub[pair].tension[-1]
        assert abs(Mm + Ms) > 1.0                                  # the pair carries load
        assert abs(Mm / (Mm + Ms) - w) < 1e-4                      # split as weighted
        assert abs(log.main_sub[pair].torque_difference[-1]) < 1e-4
        total += Mm + Ms
    assert abs(total + 8.0) < 1e-4                                 # the A axis balances the load


def test_tension_ramp_opposite_signs_zero_net_torque(machine):
    """``tension_start = "ramp"``: the tension is switched on through its prefilter from zero."""
    m = machine.with_values({"main_sub.A_left.tension_start": "ramp", "main_sub.A_right.tension_start": "ramp"})
    bank = ControllerBank.from_machine(m, None, t_end=0.5)
    simulate(bank, machine_plant(m), 0.5)
    log = bank.log
    p = m.main_sub["A_left"]
    main, sub = log.drive(p.main).torque, log.drive(p.sub).torque
    assert np.abs(main + sub).max() < 1e-9                         # net torque on the gear wheel: zero
    assert abs(main[-1] - p.tension_torque) < 1e-3 * p.tension_torque
    assert abs(sub[-1] + p.tension_torque) < 1e-3 * p.tension_torque
    # the prefilter: speed tick j at t_j gives M_p (1 - exp(-(t_j + T_n)/T_ep)), the continuous PT1
    # step response one speed cycle later (exact pole, no extra delay)
    Tn = m.sampling.speed_cycle
    t = log.t[::2]
    np.testing.assert_allclose(log.main_sub["A_left"].tension[::2],
                               p.tension_torque * (1 - np.exp(-(t + Tn) / p.T_ep)), rtol=0, atol=1e-12)


@pytest.mark.parametrize("w", [0.5, 0.7])
def test_established_tension_starts_at_rest(machine, w):
    """The default (``tension_start = "established"``): the bank starts with the tension held, the
    plant at rest under it (each A motor twisted against the bridge by ``M_p i_G / (c_G / 2)``, the
    star's closed form), and nothing moves: the torques stay at +-M_p (the equalisation sees no
    difference), speeds and load positions at zero to the round-off of the loop."""
    m = machine.with_values({"main_sub.A_left.weighting": w, "main_sub.A_right.weighting": w})
    plant = machine_plant(m)
    bank = ControllerBank.from_machine(m, None, t_end=0.3)
    names = list(m.drives)
    x0 = plant.rest_state(bank.torques)
    i_G = m.a_axis.gear_ratio
    for pair in m.main_sub.values():
        for n, sign in ((pair.main, 1.0), (pair.sub, -1.0)):
            i = names.index(n)
            twist = (plant.C_angle[i] @ x0) / i_G - plant.C_load[i] @ x0   # motor minus load, load side
            assert twist == pytest.approx(sign * pair.tension_torque * i_G / (m.a_axis.gear_stiffness / 2), rel=1e-12)
    simulate(bank, plant, 0.3)
    log = bank.log
    for name, p in m.main_sub.items():
        np.testing.assert_allclose(log.main_sub[name].tension, p.tension_torque, rtol=0, atol=0)
        np.testing.assert_allclose(log.drive(p.main).torque, p.tension_torque, rtol=0, atol=1e-9)
        np.testing.assert_allclose(log.drive(p.sub).torque, -p.tension_torque, rtol=0, atol=1e-9)
        assert np.abs(log.main_sub[name].torque_difference).max() < 1e-9
        assert np.abs(log.drive(p.main).position_actual).max() < 1e-12       # rad, the bridge encoder
        sub = log.drive(p.sub).position_actual                               # its motor encoder, twisted
        assert np.ptp(sub) < 1e-12
    for n in m.axis_drives("A"):
        assert np.abs(log.drive(n).speed_actual).max() < 1e-9              # rad/s, motor side
