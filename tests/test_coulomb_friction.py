"""Coulomb friction with pre-sliding of the Y guides and the A bearings, and its compensation.

Analytic references: the force balance of a slide pushed by a constant force (below the friction
force it stands on the bristle, displaced by ``F / sigma_0``; above it accelerates with
``(F - F_c) / m``), the exact inversion of the lumped model (its forward simulation under the
feedforward follows the planned outputs), and the steady sliding balance ``M = k F_c`` of a
constant-velocity segment.
"""
import math

import numpy as np
import pytest

import feeddrive as fd
from feeddrive.flatness import YAModel, rest_to_rest
from feeddrive.mbs_models.assembly import build_machine
from feeddrive.mbs_models.friction_connectors import contact_force
from feeddrive.mbs_models.linearize import linearize
from feeddrive.mbs_models.machine_model import read_sensor
from feeddrive.config.pose import Pose
from feeddrive.simulation.exudyn_engine import simulate
from feeddrive.simulation.lumped_plant import machine_plant

#: guide Coulomb friction, its pre-sliding range and bristle damping (test values: the damping
#: settles the slide on the bristle, 17 Hz, at a damping ratio of 0.53)
F_C, Z_C, D_C = 300.0, 5e-6, 6e5  # N, m, N s/m


@pytest.fixture(scope="module")
def machine():
    # viscous guide friction off so that the balance is the Coulomb law alone; the reference
    # machine's A-bearing friction and the compensation off, so that only the guides' law acts
    return fd.load_machine("reference").with_values({"y_axis.guide_coulomb": F_C, "y_axis.presliding_range": Z_C,
                                                     "y_axis.presliding_damping": D_C,
                                                     "y_axis.guide_friction": 0.0, "a_axis.bearing_coulomb": 0.0,
                                                     "axes.Y.control.friction_ffw": 0.0,
                                                     "axes.A.control.friction_ffw": 0.0})


def _push(machine, force, t_end):
    """Exudyn rigid machine at rest (A = 0), the Y motors adding ``force`` (N, up) to their holding
    torques: (t, slide position from the scale)."""
    model = build_machine(machine, Pose(y=0.0, a_deg=0.0), model="rigid")
    k = machine.y_axis.pitch / (2 * math.pi)
    tq = np.array(model.holding_torques, float)
    ys = [i for i, n in enumerate(model.drives) if model.drives[n].axis == "Y"]
    tq[ys] += 0.5 * force * k
    rec = []
    simulate(model, t_end, torques=tq, monitor=lambda mdl, t: rec.append((t, read_sensor(mdl.mbs, mdl.sensors["scale:Y1"]))))
    return np.array(rec).T, model


def _m_eff(machine):
    k = machine.y_axis.pitch / (2 * math.pi)
    return machine.slide.mass + machine.bridge.mass + sum(machine.drives[n].motor.inertia
                                                          for n in machine.axis_drives("Y")) / k ** 2


def test_below_breakaway_the_slide_stands_on_the_bristle(machine):
    """Pushed by 200 N (2/3 of F_c) the slide sticks: the bristles carry the push (within 3 % at
    150 ms, measured 1.2 %: the pre-sliding resonance, 17 Hz at a damping ratio 0.53, has decayed,
    the machine's slower vibration not yet), and the slide settles at F / sigma_0 = 3.33 um (within 3 % over the last
    30 ms: the scale, on the slide away from the guides' coordinate, also reads the slide's pitch
    on its guides, measured 1.2 %), never travelling its pre-sliding range."""
    (t, y), model = _push(machine, 200.0, 0.15)
    late = t > 0.12
    dy = y - y[0]
    np.testing.assert_allclose(dy[late], 200.0 * Z_C / F_C, rtol=0.03)
    assert np.max(np.abs(dy)) < Z_C
    assert {"guides_left", "guides_right"} <= set(model.coulomb)
    carried = sum(contact_force(model.mbs, c) for n, c in model.coulomb.items() if n.startswith("guides"))
    assert abs(carried) == pytest.approx(200.0, rel=0.03)


def test_above_breakaway_the_slide_accelerates_with_the_force_less_friction(machine):
    (t, y), _ = _push(machine, 900.0, 0.08)
    # sliding after ~3 ms (the pre-sliding range travelled); the parabola through 20..80 ms gives the mean acceleration
    late = t > 0.02
    a = 2.0 * np.polyfit(t[late], y[late], 2)[0]
    assert a == pytest.approx((900.0 - F_C) / _m_eff(machine), rel=0.01)


def test_linearisation_about_sliding_leaves_the_friction_out(machine):
    ref = fd.load_machine("reference").with_values({"y_axis.guide_friction": 0.0, "y_axis.guide_coulomb": 0.0,
                                                    "a_axis.bearing_coulomb": 0.0})
    lin0 = linearize(build_machine(ref, Pose(y=0.0, a_deg=0.0), model="rigid"))
    lin1 = linearize(build_machine(machine, Pose(y=0.0, a_deg=0.0), model="rigid"), "sliding")
    # the bristle's sigma_0 = 6e7 N/m and sigma_1 = 6e5 N s/m would otherwise appear
    assert np.allclose(lin1.D, lin0.D, rtol=0, atol=1e-6 * np.max(np.abs(lin0.D)))
    assert np.allclose(lin1.K, lin0.K, rtol=0, atol=1e-9 * np.max(np.abs(lin0.K)))


def test_lumped_plant_carries_the_friction_on_the_load(machine):
    from feeddrive.simulation.lumped_plant import LinearPlant

    plant = machine_plant(machine)
    assert len(plant.friction) == 1
    i, element, mass = plant.friction[0]
    assert element == machine.friction("Y") and (element.force, element.presliding_range, element.damping) == \
        (F_C, Z_C, D_C)
    assert mass == machine.slide.mass + machine.bridge.mass
    with pytest.raises(ValueError, match="friction"):
        LinearPlant(plant.A, plant.B, plant.C_angle, plant.C_speed, plant.C_load, friction=((i, element, 0.0),))


def test_a_given_load_force_acts_on_the_lumped_plant_as_the_friction_law_did(machine):
    # a 1 mm move of Y on the lumped plant with the guides' law, then the same move on the plant
    # without it and the law's forces of the first run (the element replayed on the slide's speed,
    # as the plant steps it) given as load forces: the same run to rounding
    from feeddrive.control import AxisSetpoints, ControllerBank
    from feeddrive.simulation.lumped_plant import LinearPlant, simulate_lumped_plant

    t = np.arange(0.0, 0.15, 1e-4)
    y = rest_to_rest(4, t, 0.0, 0.1, 0.0, 1e-3)[0]

    def bank():
        return ControllerBank.from_machine(machine, [AxisSetpoints("Y", (t, y)), AxisSetpoints("A", 0.0)], t_end=0.15)

    plant = machine_plant(machine)
    i, element, mass = plant.friction[0]
    run = simulate_lumped_plant(bank(), plant, 0.14)
    z, force = element.initial_state(), np.empty(run.t.size)
    for k in range(run.t.size):
        force[k], z = element.step(run.x[k, i], run.t[1] - run.t[0], z)
    # it pre-slides on the bristle and slides with the full force
    assert np.abs(force).max() == pytest.approx(F_C, rel=1e-12)
    assert np.any((np.abs(force) > 0.01 * F_C) & (np.abs(force) < 0.99 * F_C))
    bare = LinearPlant(plant.A, plant.B, plant.C_angle, plant.C_speed, plant.C_load)
    given = simulate_lumped_plant(bank(), bare, 0.14, load_forces=((i, mass, lambda s: np.interp(s, run.t, force)),))
    np.testing.assert_allclose(given.x, run.x, rtol=0, atol=1e-9 * np.abs(run.x).max())
    with pytest.raises(ValueError, match="load_forces"):
        simulate_lumped_plant(bank(), bare, 0.01, load_forces=((i, 0.0, lambda s: 0.0),))


@pytest.mark.parametrize("damped", [True, False], ids=["damped couplings", "undamped couplings"])
def test_exact_feedforward_with_friction_is_an_exact_inversion_and_holds_k_F_c_when_sliding(machine, damped):
    """The feedforward's state and torques satisfy the lumped model's equations of motion with the
    friction at every sample (the model's own right-hand side against the derivative rows the
    feedforward gives: rounding of the generated code, 1e-9 of the accelerations), and a
    forward simulation follows the plan to the integration tolerance while both loads stay in the
    friction's pre-sliding (a move of 2.5 um and 5 urad, within 5 um and 1e-5 rad), where the law
    is a smooth spring-damper. (Where a contact breaks away the force's rate jumps: the torque then
    jumps behind a damped coupling, or needs an impulse behind an undamped one; the feedforward
    study's forward check resolves that, tests/test_feedforward_study.py.)"""
    lp = {**machine.lumped(), "F_c": F_C, "z_F": Z_C, "d_F": D_C, "T_c": 20.0, "z_T": 1e-5, "d_T": 50.0}
    if not damped:
        lp.update(d_N=0.0, d_G=0.0)
    assert (lp["d_N"] > 0 and lp["d_G"] > 0) == damped
    model = YAModel(**lp)
    t = np.linspace(0.0, 0.6, 1201)
    Y = rest_to_rest(4, t, 0.05, 0.55, 0.0, 0.1)
    PHI = rest_to_rest(4, t, 0.05, 0.55, 0.0, 0.5)
    ff = model.feedforward(t, Y, PHI)
    x = ff["x"]
    dx = np.array([ff["dphi_Y"], ff["ddphi_Y"], Y[1], Y[2], ff["dphi_A"], ff["ddphi_A"], PHI[1], PHI[2]])
    # the bristle deflections along the motion, from the element's force along it (stick: (F -
    # sigma_1 v) / sigma_0; slip: at the limit)
    z = [np.where(np.abs(F) < e.force, (F - e.damping * v) / e.stiffness, np.sign(F) * e.presliding_range)
         for e, q in zip(model.friction, (Y, PHI)) for v, F in [(q[1], e.along(t, list(q[1:4]))[0])]]
    rhs = np.array([model.rhs(x[:, i], ff["M_Y"][i], ff["M_A"][i], [z[0][i], z[1][i]]) for i in range(t.size)]).T
    for row in (1, 3, 5, 7):  # the accelerations (rows 0, 2, 4, 6 are the velocities themselves)
        assert np.max(np.abs(rhs[row] - dx[row])) < 1e-9 * np.max(np.abs(dx[row])), row
    plain = YAModel(**{**lp, "F_c": 0.0, "T_c": 0.0}).feedforward(t, Y, PHI)
    i = int(np.argmax(Y[1]))  # peak velocity: zero acceleration, sliding (0.25 m travelled): F = F_c exactly
    assert ff["M_Y"][i] - plain["M_Y"][i] == pytest.approx(model.k * F_C, rel=1e-9)
    assert ff["M_A"][i] - plain["M_A"][i] == pytest.approx(20.0 / lp["i_G"], rel=1e-9)
    assert np.allclose(ff["M_Y"][:50], plain["M_Y"][:50], rtol=0, atol=1e-12)  # at rest: no friction
    Ys, PHIs = Y * 5e-6, PHI * 1e-5          # within the pre-sliding ranges (stick throughout)
    fy, fa = model.friction
    assert np.max(np.abs(fy.stiffness * (Ys[0] - Ys[0][0]) + fy.damping * Ys[1])) < 0.9 * fy.force
    assert np.max(np.abs(fa.stiffness * (PHIs[0] - PHIs[0][0]) + fa.damping * PHIs[1])) < 0.9 * fa.force
    ff = model.feedforward(t, Ys, PHIs)
    sim = model.simulate(t, ff["M_Y"], ff["M_A"], ff["x"][:, 0], rtol=1e-12, atol=1e-14)
    # open loop on the unstable rigid-body modes: 1e-12 m / 1e-11 rad is the integration tolerance
    assert np.max(np.abs(sim["y"] - Ys[0])) < 1e-12 and np.max(np.abs(sim["phi_L"] - PHIs[0])) < 1e-11


def test_standard_feedforward_friction_term_is_switched_by_its_key(machine):
    from feeddrive.control.drive import DrivePars
    from feeddrive.control.feedforward import drive_setpoint_arrays
    from feeddrive.control.setpoints import AxisSetpoints

    t = np.arange(0.0, 0.4, machine.sampling.position_cycle)
    pos = rest_to_rest(4, np.arange(0.0, 0.5, 1e-4), 0.05, 0.3, 0.0, 0.02)

    def trace(m):
        sp = AxisSetpoints("Y", (np.arange(0.0, 0.5, 1e-4), pos[0]), feedforward="standard")
        pars = {n: DrivePars.from_machine(m, n) for n in m.drives}
        return drive_setpoint_arrays(m, pars, sp, "Y", t)["Y1"][2]

    off, on = trace(machine), trace(machine.with_values({"axes.Y.control.friction_ffw": 1.0}))
    k = machine.y_axis.pitch / (2 * math.pi)
    k_T = machine.drives["Y1"].motor.torque_constant
    # half the axis' friction per Y drive, in current: 0.5 F_c k / k_T while sliding
    assert np.max(on - off) == pytest.approx(0.5 * F_C * k / k_T, rel=1e-6)
    assert np.allclose(on[:20], off[:20], rtol=0, atol=1e-9)  # at rest (1e-9 A: the interpolation's rounding)


def test_flexible_exudyn_machine_slides_through_both_laws_at_the_default_step():
    """The shipped friction on the flexible Exudyn machine at its default settings (one current
    cycle per step, solver "lean"): a Y step of 50 um and an A swing of 1.5 deg, each in 20 ms
    (setpoint speeds 2.5 mm/s and 1.3 rad/s: both travel 10 and 2600 times their pre-sliding
    ranges, they slide), run to the end. That the run is converged in its step (with half the
    step the control deviations move by less than 4 % (Y) and 1 % (A) of their peaks: the impulse
    hold is second order, the contacts' modes are decided once per step; measured 0.68 % Y,
    0.0065 % A) is a long comparison:
    ``bench/bench_convergence.py friction-step``."""
    from feeddrive.control.bank import ControllerBank
    from feeddrive.control.setpoints import AxisSetpoints

    m = fd.load_machine("reference")
    pose, T = Pose(y=0.0, a_deg=0.0), 0.035
    ex = build_machine(m, pose, model="flexible", backlash=True)
    assert len(ex.coulomb) == 4  # per side: guides on the column interfaces, bearings on the bearings'

    def ramp(t0, dx):
        return np.array([0.0, t0, t0 + 0.02, 1e3]), np.array([0.0, 0.0, dx, dx])

    bank = ControllerBank.from_machine(
        m, [AxisSetpoints("Y", position=ramp(0.002, 50e-6)), AxisSetpoints("A", position=ramp(0.004, math.radians(1.5)))],
        t_end=T + 0.01, initial_torque=dict(zip(m.drives, (float(v) for v in ex.holding_torques))))
    rec = []
    simulate(ex, T, step=m.sampling.current_cycle, controller=bank, monitor=lambda mdl, t: rec.append(
        (t, read_sensor(mdl.mbs, mdl.sensors["scale:Y1"]), read_sensor(mdl.mbs, mdl.sensors["encoder:left"]))))
    t, y, a = np.array(rec).T
    assert t[-1] >= T - 1.5 * m.sampling.current_cycle  # ran to the end (the monitor sees each step start)
    assert np.max(np.abs(y - y[0])) > 5 * m.y_axis.presliding_range  # beyond the pre-sliding: they slide
    assert np.max(np.abs(a - a[0])) > 5 * m.a_axis.presliding_range
    for n in ("Y1", "A_left_main"):   # the loops ran: finite control deviations
        e = bank.log.drive(n).control_deviation[:bank.log.rows]
        assert np.all(np.isfinite(e)) and np.max(np.abs(e)) > 0.0


def test_without_coulomb_friction_keeps_the_viscous_part():
    m = fd.load_machine("reference")
    off = m.without_coulomb_friction()
    assert m.y_axis.guide_coulomb > 0 and m.a_axis.bearing_coulomb > 0
    assert off.y_axis.guide_coulomb == off.a_axis.bearing_coulomb == 0.0
    assert off.lumped()["F_c"] == off.lumped()["T_c"] == 0.0
    assert all(d.control.friction_ffw == 0.0 for d in off.drives.values())
    assert off.y_axis.guide_friction == m.y_axis.guide_friction
    assert off.a_axis.bearing_friction == m.a_axis.bearing_friction


def test_quasi_static_friction_coupling_leaves_out_the_dampers_spike(machine):
    """Where the slide's friction breaks away (its bristle reaches the pre-sliding range) the
    force's rate jumps from ``sigma_0 v + sigma_1 a`` to 0: through the damped screw the exact
    inverse needs the torque spike ``-J_MY F'-jump / (d_N k)``, decaying with ``d_N / c_N``; the
    quasi-static coupling (the moves' setpoints) has none and otherwise equals it to the lag's
    share, d_N / c_N of the friction's rate."""
    ref = fd.load_machine("reference")
    lp = ref.lumped()
    k = lp["p"] / (2 * math.pi)
    t = np.arange(0.0, 0.3, 2e-6)
    Y = rest_to_rest(4, t, 0.01, 0.29, 0.0, 0.05)
    PHI = np.zeros_like(Y)
    exact = YAModel(**lp).feedforward(t, Y, PHI)
    quasi = YAModel(**lp, friction_coupling="quasi_static").feedforward(t, Y, PHI)
    law = YAModel(**lp).friction[0]
    F, dF = law.along(t, [Y[1], Y[2]])
    i = int(np.flatnonzero(np.abs(F) >= law.force)[0])       # the first sample in slip
    jump = dF[i - 1]                                           # F' just before, 0 from there on
    assert jump == pytest.approx(law.stiffness * Y[1][i] + law.damping * Y[2][i], rel=0.02)
    spike = exact["M_Y"] - quasi["M_Y"]
    # the spike at the break-away: its size (the samples 2 us apart catch it within 5 % of its decay)
    assert spike[i] == pytest.approx(-lp["J_MY"] * jump / (lp["d_N"] * k), rel=0.05)
    late = t > t[i] + 20 * lp["d_N"] / lp["c_N"]               # 20 time constants on: the spike has gone
    late &= t < t[i] + 0.01
    assert np.max(np.abs(spike[late])) < 1e-3 * abs(spike[i])
    with pytest.raises(ValueError, match="friction_coupling"):
        YAModel(**lp, friction_coupling="smooth")


def _mass_on_contact(law, applied, t_end, speed=0.0, mass=5000.0, step=1e-4, rho=0.9):
    """One mass on the Exudyn machine's friction items (a spring-damper and a load stepped by the
    law): ``(t, x, v, F)`` at each step's start, the force ``applied(t)`` held over each step
    (written through the impulse hold), the contact at rest or, with a ``speed``, sliding."""
    from feeddrive.simulation.friction_probe import mass_on_friction_contact

    return mass_on_friction_contact(law, applied, t_end, speed, mass, step, rho)[:4]


def test_exudyn_friction_holds_a_contact_that_comes_to_rest_without_reversing():
    """A mass (5000 kg) on the guides' element (1200 N, 5 um) sliding at 0.01 m/s, brought to rest
    at 0.08 s by the sliding force plus a rest-to-rest deceleration, the sliding force held on
    after the stop (a friction compensation): the law keeps the bristle at its limit, its force
    ``F_c`` balances the push and the mass stays. The Exudyn items: after the stop the mass moves
    by less than 10 % of the pre-sliding range (measured 4.3 %: the bristle mode's oscillation
    from the stop ratchets on), the force stays within 1 % of ``F_c`` (measured 0.18 %). (The
    former connector dropped its force to -38.5 N at the stop; the mass slid 45 um by 0.1 s.)"""
    law = fd.load_machine("reference").friction("Y")
    t_plan = np.arange(0.0, 0.2001, 1e-4)
    deceleration = rest_to_rest(3, t_plan, 0.02, 0.08, 0.01, 0.0)[1]
    t, x, v, f = _mass_on_contact(law, lambda s: law.force + 5000.0 * float(np.interp(s, t_plan, deceleration)),
                                  0.2, speed=0.01)
    after = t >= 0.08
    assert np.max(np.abs(x[after] - np.interp(0.08, t, x))) < 0.1 * law.presliding_range
    assert np.max(np.abs(f[after] - law.force)) < 0.01 * law.force
    assert np.max(x) > 50 * law.presliding_range  # it slid before (0.5 mm)


def test_exudyn_friction_runs_the_laws_hysteresis_through_a_reversal():
    """From rest, +1 mm/s, reversed to -1 mm/s, back to rest (rest-to-rest speed changes, the
    force of that motion's inertia and the law's force along it): the Exudyn items' friction force
    against the law integrated along Exudyn's own motion (:meth:`CoulombFriction.along` of its
    velocity trace: independent of the items) at every step, and on the return branch from the
    reversal against the closed form of the loop, ``F_c - sigma_0 (x_rev - x) + sigma_1 v`` until
    the contact has travelled twice the pre-sliding range back, ``-F_c`` after it; both within
    0.5 % of ``F_c`` (measured 0.009 % for both; a step's travel at 1 mm/s moves the stick force
    by ``sigma_0 v h`` = 2 % of ``F_c``: the check resolves a quarter of a step in the switches)."""
    law = fd.load_machine("reference").friction("Y")
    t_plan = np.arange(0.0, 0.2001, 1e-4)
    v_plan = sum(rest_to_rest(3, t_plan, t0, t1, v0, v1)[0] - v0 for t0, t1, v0, v1 in
                 ((0.01, 0.03, 0.0, 1e-3), (0.07, 0.11, 1e-3, -1e-3), (0.15, 0.17, -1e-3, 0.0)))
    a_plan = np.gradient(v_plan, t_plan)
    f_plan = law.along(t_plan, [v_plan, a_plan])[0]
    t, x, v, f = _mass_on_contact(law, lambda s: 5000.0 * float(np.interp(s, t_plan, a_plan))
                                  + float(np.interp(s, t_plan, f_plan)), 0.2)
    tol = 0.005 * law.force
    assert np.max(np.abs(f - law.along(t, [v])[0])) < tol
    i = int(np.argmax(x))
    back = (x[i] - x)[i:t.searchsorted(0.15)]
    stick = back < 1.95 * law.presliding_range
    loop = law.force - law.stiffness * back[stick] + law.damping * v[i:i + back.size][stick]
    assert stick.sum() > 20 and np.max(np.abs(f[i:i + back.size][stick] - loop)) < tol
    slid = back > 2.05 * law.presliding_range
    assert slid.sum() > 20 and np.max(np.abs(f[i:i + back.size][slid] + law.force)) < tol


def test_forward_simulation_steps_the_models_own_right_hand_side_and_bristle_law(machine):
    """:meth:`YAModel.simulate` evaluates the friction laws in scalars; against an integration of
    the model's public right-hand side (:meth:`YAModel.rhs`) with the elements' own bristle law
    (:meth:`CoulombFriction.state_rate`), same method and tolerances, over a move whose loads
    break away and slide (0.15 s of the exact feedforward's torques): the states agree within
    1e-9 of their range (measured: equal to the rounding of the step control)."""
    from scipy.integrate import solve_ivp
    from scipy.interpolate import make_interp_spline

    lp = {**machine.lumped(), "F_c": F_C, "z_F": Z_C, "d_F": D_C, "T_c": 20.0, "z_T": 1e-5, "d_T": 50.0}
    model = YAModel(**lp)
    t = np.linspace(0.0, 0.15, 301)
    Y = rest_to_rest(4, t, 0.05, 0.35, 0.0, 0.1)
    PHI = rest_to_rest(4, t, 0.05, 0.35, 0.0, 0.5)
    ff = model.feedforward(t, Y, PHI)
    fast = model.simulate(t, ff["M_Y"], ff["M_A"], ff["x"][:, 0], rtol=1e-10, atol=1e-12)
    torque = make_interp_spline(t, np.column_stack([ff["M_Y"], ff["M_A"]]), k=5)
    fy, fa = model.friction

    def fun(s, x):
        m_y, m_a = torque(s)
        z = x[8:]
        return np.concatenate([model.rhs(x[:8], m_y, m_a, z), fy.state_rate(x[3], z[:1]), fa.state_rate(x[7], z[1:])])

    ref = solve_ivp(fun, (t[0], t[-1]), np.concatenate([ff["x"][:, 0], [0.0, 0.0]]), method="DOP853", t_eval=t,
                    rtol=1e-10, atol=1e-12)
    assert ref.success
    assert Y[0][-1] - Y[0][0] > 100 * Z_C and PHI[0][-1] - PHI[0][0] > 100 * 1e-5   # far beyond the pre-sliding
    for i, name in enumerate(("phi_Y", "dphi_Y", "y", "dy", "phi_A", "dphi_A", "phi_L", "dphi_L")):
        scale = np.max(np.abs(ref.y[i])) + 1e-300
        assert np.max(np.abs(fast[name] - ref.y[i])) <= 1e-9 * scale, name
