"""Current, voltage and speed limits with anti-windup: limits hold exactly, saturated large steps
recover with bounded overshoot, and the same runs without back-calculation overshoot far more
(so the bounds are not vacuous)."""
import numpy as np
import pytest

from feeddrive import load_machine, reference_machine_path
from feeddrive.control.bank import ControllerBank, DriveSetpoints
from feeddrive.control.drive import CascadeDrive, DrivePars
from feeddrive.simulation.lumped_plant import rigid_inertia, simulate_lumped_plant as simulate

J_Y = 0.0272   # half the rigid Y axis (one of two drives), motor side, kg m^2


@pytest.fixture(scope="module")
def machine():
    return load_machine(reference_machine_path())


def speed_step(p, w_step, n=16000):
    """Drive-level run at the reference rates (speed every 2nd, position every 16th cycle)."""
    d = CascadeDrive(p)
    mech = rigid_inertia(J_Y, p.motor_per_load)
    Ad, Bd = mech.discretize(p.current.cycle)
    x = np.zeros(2)
    w, u, i_set, M = (np.empty(n) for _ in range(4))
    for k in range(n):
        w[k] = x[1]
        if k % p.position_ratio == 0:
            d.feed_speed(w_step, 0.0)
        if k % p.speed_ratio == 0:
            d.speed_tick(w[k])
        M[k] = d.current_tick(w[k])
        u[k], i_set[k] = d.u, d.i_set
        x = Ad @ x + Bd[:, 0] * M[k]
    return w, u, i_set, M


def test_speed_step_in_current_limit_recovers_without_windup(machine):
    w_step = 250.0                       # rad/s, 6 x the linear range: the current limit holds ~20 ms
    p = DrivePars.from_machine(machine, "Y1")
    w, u, i_set, M = speed_step(p, w_step)
    assert np.abs(i_set).max() <= p.i_max            # the limit itself is never exceeded
    assert np.isclose(np.abs(i_set).max(), p.i_max)  # and was reached
    assert np.abs(u).max() <= p.u_max
    over = (w.max() - w_step) / w_step
    assert over < 0.05                                # bound: 5 % (the linear loop alone gives ~2 %)
    assert abs(w[-1] - w_step) < 1e-3 * w_step        # settled
    w_wu, *_ = speed_step(DrivePars.from_machine(machine, "Y1", anti_windup=False), w_step)
    assert (w_wu.max() - w_step) / w_step > 6 * over  # windup without back-calculation


def test_position_step_in_current_limit(machine):
    n = 8000
    results = {}
    for aw in (True, False):
        p = DrivePars.from_machine(machine, "Y1", anti_windup=aw)
        mech = rigid_inertia(J_Y, p.motor_per_load)
        x_set = np.full(n // 16 + 2, 0.02)     # 20 mm step at t = 0
        z = np.zeros_like(x_set)
        bank = ControllerBank([p], {"Y1": DriveSetpoints(x_set, z, z)}, t_end=n * p.current.cycle)
        res = simulate(bank, mech, n * p.current.cycle)
        log = bank.log.drive("Y1")
        assert np.abs(log.current_setpoint).max() <= p.i_max
        assert np.abs(log.voltage).max() <= p.u_max
        results[aw] = (res.x @ mech.C_load[0], log)
    x, log = results[True]
    # the actual torque follows the limited setpoint through the current loop: its overshoot
    # after the +i_max -> -i_max reversal stays below 10 % (measured 6.7 %)
    assert np.abs(log.torque).max() < 1.1 * 70.0
    over = (x.max() - 0.02) / 0.02
    # bound 20 %: a P position loop whose deceleration demand K_v v exceeds the current limit
    # overshoots even without any integrator; windup adds to that (about 190 % here)
    assert over < 0.2
    assert abs(x[-1] - 0.02) < 1e-5
    x_wu, _ = results[False]
    assert (x_wu.max() - 0.02) / 0.02 > 5 * over


def test_voltage_limit_with_anti_windup(machine):
    """Current step against a low voltage limit: u is clipped exactly; overshoot < 1 % (12 % without)."""
    over = {}
    for aw in (True, False):
        p = DrivePars.from_machine(machine, "Y1", u_max=60.0, anti_windup=aw)
        d = CascadeDrive(p)
        d.i_set = 30.0                     # R i = 15 V steady, L di/dt limited by 45 V
        i, u = np.empty(3000), np.empty(3000)
        for k in range(3000):
            i[k] = d.circuit.i
            d.current_tick(0.0)
            u[k] = d.u
        assert np.abs(u).max() <= 60.0
        assert np.isclose(np.abs(u).max(), 60.0)
        assert abs(i[-1] - 30.0) < 1e-6
        over[aw] = (i.max() - 30.0) / 30.0
    assert over[True] < 0.01
    assert over[False] > 5 * over[True]


def test_speed_setpoint_limit(machine):
    p = DrivePars.from_machine(machine, "A_left_main")
    d = CascadeDrive(p)
    d.feed_speed(2 * p.max_speed, 0.0)
    d.feed_speed(2 * p.max_speed, 0.0)     # past the position computation delay
    d.speed_tick(0.0)
    assert d.w_ref == p.max_speed
