"""The fast large-motion engine (:mod:`feeddrive.simulation.fast.engine`) against independent references.

* at a fixed pose that is no identification pose, small steps, linear meshes: the sampled LTI
  machine of that pose (:func:`~feeddrive.simulation.lti_engine.simulate_linear`, linearised
  afresh there) -- both are exact ZOH of the same linearisation, so they agree to the fit error
  (1e-7) and the large-motion terms that small steps hardly excite;
* the static equilibrium at poses the grid does not contain (Y and A off the grid): the Exudyn
  model's equilibrium (holding torques, scales, encoders, workpiece point, screw and mesh
  deflections) -- the trigonometric fit of degree 2 is exact for the A dependence up to the
  linearisation's finite differences;
* a short large move with backlash crossing against the nonlinear Exudyn machine with 1 and 2
  mechanics sub-steps per current cycle, whose Richardson extrapolation must meet the engine: a
  long comparison, in ``bench/bench_convergence.py fast-exudyn``;
* the validity domain: a run that leaves the Y range or visits an A cell above the tolerance
  raises :class:`~feeddrive.simulation.fast.engine.FastDomainError`.

The identification uses 6 A poses (the fewest a degree-2 series allows, plus one) and a 4 deg
table to stay short; the checks at the midpoints are part of every identification.
"""
from __future__ import annotations

import sys

sys.exudynFast = True  # noqa: E402 - before the first import of exudyn
import math  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

pytest.importorskip("numba")

from feeddrive import load_machine, reference_machine_path  # noqa: E402
from feeddrive.control.bank import ControllerBank  # noqa: E402
from feeddrive.control.setpoints import AxisSetpoints  # noqa: E402
from feeddrive.config.pose import Pose  # noqa: E402
from feeddrive.simulation.fast.engine import FastDomainError, FastMachine, fit_trig
from feeddrive.simulation.fast.series import trig_basis
from feeddrive.simulation.fast.identify import start_equilibrium  # noqa: E402

SETTINGS = dict(n_a=6, table_step_deg=4.0)  # FAST_TEST_SETTINGS of tests/conftest.py: one identification per run


@pytest.fixture(scope="module")
def machine(reference_without_coulomb):
    """The reference machine without its Coulomb friction: the references of the fixed-pose
    comparisons (the sampled LTI machine, the linearisation) have none; the friction enters as a
    parameter (``test_weight_compensation_and_guide_friction_enter_as_parameters``) and with the
    shipped values in the comparison with the nonlinear Exudyn machine
    (``bench/bench_convergence.py fast-exudyn``)."""
    return reference_without_coulomb


@pytest.fixture(scope="module")
def fm(reference_fast_machine):
    return reference_fast_machine


def _bank(machine, holding, pose, t_end, dy=10e-6, da=2e-5, t_y=0.01, t_a=0.03, duration=0.0005):
    """Setpoint steps (ramps of ``duration``) of ``dy`` (m) and ``da`` (rad) from ``pose``."""
    def ramp(t0, x0, dx):
        return (np.array([0.0, t0, t0 + duration, 1e3]), np.array([x0, x0, x0 + dx, x0 + dx]))

    return ControllerBank.from_machine(
        machine,
        [AxisSetpoints("Y", position=ramp(t_y, pose.y, dy)), AxisSetpoints("A", position=ramp(t_a, pose.a, da))],
        t_end=t_end + 0.01, initial_torque=dict(zip(machine.drives, (float(v) for v in holding))))


def _fe(bank, name, rows):
    return bank.log.drive(name).control_deviation[:rows]


def test_trigonometric_fit_is_exact_for_its_degree():
    a = np.linspace(0.0, 2 * math.pi, 7, endpoint=False)
    coef = np.array([0.3, -1.0, 2.0, 0.5, -0.25])
    c = fit_trig(a, trig_basis(a, 2) @ coef, 2)
    assert np.allclose(c, coef, atol=1e-13)


def test_identification_states_its_error_and_meets_it(fm):
    v = fm.validity
    assert len(v["midpoints"]) == SETTINGS["n_a"]
    # the linear part depends on A trigonometrically with degree 2: the fit meets fresh linearisations
    assert max(r["phi"] for r in v["midpoints"]) < 1e-5, v["midpoints"]
    assert max(r["gamma"] for r in v["midpoints"]) < 1e-5
    # static deflections: higher harmonics of the ~10 um sag left by 6 poses, a few nm
    assert max(r["static_max"] for r in v["midpoints"]) < 2e-8  # m / rad
    assert all(v["valid_cells"])
    assert v["row_variation_max"] < 1e-4  # scales, encoders, motors, meshes: rows independent of A


@pytest.mark.slow
def test_fixed_pose_matches_the_sampled_lti_machine(machine, fm):
    from feeddrive.simulation.lti_engine import simulate_linear

    T = 0.06
    pose = Pose.from_radians(0.0, math.radians(40.0))  # between the identification poses 0 and 60 deg
    model = start_equilibrium(machine, pose)
    assert np.allclose(fm.start_model(pose).holding_torques, model.holding_torques, rtol=1e-6, atol=1e-6)
    b_l = _bank(machine, model.holding_torques, pose, T)
    r_l = simulate_linear(model, T, controller=b_l)
    b_f = _bank(machine, fm.start_model(pose).holding_torques, pose, T)
    r_f = fm.simulate(b_f, T, start=pose, backlash=False)
    assert r_f.model == "flexible-fast"
    assert r_f.coupling["engine"] and r_f.coupling["settings"]["n_a"] == SETTINGS["n_a"]
    rows = b_l.log.rows
    for n in b_l.drive_names:
        ref = _fe(b_l, n, rows)
        # 1e-3 of the peak: the fit error and the velocity-quadratic terms, both far below it
        assert np.max(np.abs(_fe(b_f, n, rows) - ref)) < 1e-3 * np.max(np.abs(ref)), n
    for s in ("scale:Y1", "scale:Y2", "encoder:left", "encoder:right", "wcp:y", "wcp:z", "mesh:A_left_sub"):
        assert np.max(np.abs(r_f[s] - r_l[s])) < 1e-3 * np.ptp(r_l[s]) + 1e-10, s
    assert r_f.torque.shape == r_l.torque.shape
    assert np.max(np.abs(r_f.torque - r_l.torque)) < 1e-3 * np.max(np.abs(r_l.torque))


@pytest.mark.parametrize("pose", [Pose.from_radians(0.27, math.radians(137.0)), Pose.from_radians(0.55, math.radians(-100.0))])
def test_static_equilibrium_off_the_grid_matches_exudyn(machine, fm, pose):
    model = start_equilibrium(machine, pose)
    sv = model.sensor_values()
    w, u0 = fm.equilibrium(pose)
    assert np.allclose(u0, model.holding_torques, rtol=1e-6, atol=1e-6)
    # the start state: the equilibrium with the screws carrying their load at the law's stiffness
    y = fm._signals(fm.start_state(pose, backlash=False)[None, :], pose)
    for name in ("scale:Y1", "scale:Y2", "encoder:left", "encoder:right", "wcp:x", "wcp:y", "wcp:z",
                 "screw:Y1", "screw:Y2", "mesh:A_left_main", "mesh:A_right_sub", "motor_angle:Y2"):
        # m, rad (motor angle: rad on the motor side). Both sides stop at a static solver's
        # tolerance; measured up to 2.4e-8 rad apart on one CPU, 1e-8 on another: 2e-7 leaves margin
        tol = 1e-6 if name.startswith("motor") else 2e-7
        assert abs(y[name][0] - sv[name]) < tol, (name, y[name][0], sv[name])
    assert abs(y["pose:Y"][0] - pose.y) < 2e-7 and abs(y["pose:A"][0] - pose.a) < 2e-7


def test_rests_at_rest_with_backlash(machine, fm):
    """At rest the loaded meshes sit on their flanks (dead band seated): the mains' on the side
    their gravity share and the tension load, the subs' on the tension's side (the tension, 14 N m,
    is above the 1.47 N m gravity share); nothing moves: 0.005 arcsec on A, and on Y 2 nm with the
    coarse tables of the tests (4 deg; measured up to 1.15 nm, by the last digits of the modal
    model on the installation); the 1 nm of a start at rest is held on the coarse test machine by
    tests/test_rest_start.py and measured at the default settings by bench/bench_rest.py rest."""
    pose = Pose(y=0.0, a_deg=0.0)
    T = 0.05
    bank = _bank(machine, fm.start_model(pose).holding_torques, pose, T, dy=0.0, da=0.0)
    r = fm.simulate(bank, T, start=pose)
    assert r.coupling["channels"][:4] == ["dead_band:A_left_main", "dead_band:A_left_sub", "dead_band:A_right_main",
                                          "dead_band:A_right_sub"]
    half = 0.5 * machine.a_axis.backlash
    for side in ("left", "right"):
        main, sub = r[f"mesh:A_{side}_main"], r[f"mesh:A_{side}_sub"]
        assert np.all(np.abs(main) > half) and np.all(np.abs(sub) > half)   # seated, and stay so
        assert np.all(np.sign(main) == -np.sign(sub))                        # the tension's flanks
    assert np.max(np.abs(r["encoder:left"] - pose.a)) < 0.005 * math.pi / 648000
    assert np.max(np.abs(r["scale:Y1"] - pose.y)) < 2e-9


def test_signals_at_an_output_step_are_the_samples_of_every_step(machine, fm):
    """``output_step``: the loop forms the stored signals at those samples only; they are the
    samples of the run that stores every step (the same state, the same rows: equal to rounding,
    1e-12 of the signal), the torques those of every current cycle; a step that is no time > 0 is
    refused."""
    pose = Pose(y=0.3, a_deg=50.0)
    T = 0.04
    runs = {}
    for out in (None, 2.5e-4):
        bank = _bank(machine, fm.start_model(pose).holding_torques, pose, T, t_y=0.002, t_a=0.004)
        runs[out] = fm.simulate(bank, T, start=pose, output_step=out)
    full, sub = runs[None], runs[2.5e-4]
    k = int(round(2.5e-4 / full.step))
    assert k > 1 and sub.step == pytest.approx(k * full.step, rel=1e-12)
    np.testing.assert_allclose(sub.t, full.t[::k], rtol=0, atol=1e-12)
    assert list(sub.signals) == list(full.signals)
    for name, v in full.signals.items():
        np.testing.assert_allclose(sub.signals[name], v[::k], rtol=1e-12, atol=1e-12 * (np.max(np.abs(v)) + 1e-300),
                                   err_msg=name)
    np.testing.assert_array_equal(sub.torque, full.torque)
    for bad in (0.0, -1e-3, float("nan"), "1e-3"):
        with pytest.raises(ValueError, match="output_step"):
            fm.simulate(_bank(machine, fm.start_model(pose).holding_torques, pose, T), T, start=pose,
                        output_step=bad)


@pytest.mark.parametrize("y, a_deg", [(0.6, 50.0), (0.3, 130.0)])
def test_linearization_at_a_nut_position_matches_exudyns_there(machine, fm, y, a_deg):
    """The identification with the screws' stiffness law at ``y`` (``linearization(a, y)``) against
    the Exudyn machine linearised at that pose (A off the grid): the Y drives' motor angle per axis
    speed and acceleration (the inverse series' R_1, R_2, the screws' compliance) within 5e-4
    (measured 2e-5 and 1.1e-4: the series over A), where the identification at its own Y (0) is
    11-12 % off; the structure-aware gains (they do not pass through the screws: the scales sit on
    the slide) within 1e-5 of the largest."""
    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.mbs_models.linearize import linearize
    from feeddrive.simulation.deflection import inverse_series, quasi_static

    a = math.radians(a_deg)
    lin = linearize(build_machine(machine, Pose(y=y, a_deg=a_deg), model="flexible"))
    ex = (lin.M, lin.K, lin.D, lin.B, lin.C_q, lin.C_v, lin.inputs, lin.outputs, machine)
    _, R = inverse_series(*ex)
    G = quasi_static(*ex, a).gain()
    _, R_y = inverse_series(*fm.linearization(a, y), fm.inputs, fm.outputs, machine)
    _, R_0 = inverse_series(*fm.linearization(a), fm.inputs, fm.outputs, machine)
    G_y = quasi_static(*fm.linearization(a, y), fm.inputs, fm.outputs, machine, a).gain()
    for k in (1, 2):
        assert R_y[k, 0, 0] == pytest.approx(R[k, 0, 0], rel=5e-4)
        assert abs(R_0[k, 0, 0] / R[k, 0, 0] - 1) > 0.1      # the screws at Y = 0 are 15 % stiffer
        assert R_y[k, 1, 1] == pytest.approx(R[k, 1, 1], rel=5e-4)
    assert np.max(np.abs(G_y - G)) <= 1e-5 * np.max(np.abs(G))


def test_screw_stiffness_law_matches_the_lti_machine_with_that_stiffness(machine, fm):
    """A screw stiffness law (here 70 % of the identified stiffness over the travel) enters as a
    parameter: at rest the screws carry the load with the law's deflection, and the closed loop
    equals the sampled LTI machine whose stiffness matrix has the screws' rows changed."""
    from dataclasses import replace

    from feeddrive.mbs_models.linearize import linearize
    from feeddrive.simulation.lti_engine import sampled_linear_model, simulate_linear

    k0 = machine.y_axis.screw_stiffness_at(0.0)  # at the identification Y
    soft = FastMachine.identify(machine, y_range=(0.0, 0.6), **SETTINGS,
                                screw_stiffness=((0.0, 0.7 * k0), (0.6, 0.7 * k0)))
    pose, T = Pose(y=0.0, a_deg=0.0), 0.04
    hold = soft.start_model(pose).holding_torques
    r0 = fm.simulate(_bank(machine, hold, pose, T, dy=0.0, da=0.0), T, start=pose)
    r = soft.simulate(_bank(machine, hold, pose, T, dy=0.0, da=0.0), T, start=pose)
    assert abs(r["screw:Y1"][0] - r0["screw:Y1"][0] / 0.7) < 1e-3 * abs(r0["screw:Y1"][0])
    assert np.max(np.abs(r["scale:Y1"] - pose.y)) < 2e-9  # at rest (the coarse tables: see the test above)
    model = start_equilibrium(machine, pose)
    lin = linearize(model)
    K = lin.K.copy()
    for n in machine.axis_drives("Y"):
        c = lin.C_q[lin.output_index(f"screw:{n}")]
        K += (0.7 - 1.0) * k0 * np.outer(c, c)
    S = sampled_linear_model(model, lin=replace(lin, K=K))
    b_l = _bank(machine, model.holding_torques, pose, T)
    simulate_linear(model, T, controller=b_l, sampled=S)
    b_f = _bank(machine, hold, pose, T)
    soft.simulate(b_f, T, start=pose, backlash=False)
    rows = b_l.log.rows
    for n in ("Y1", "Y2"):
        ref = _fe(b_l, n, rows)
        # explicit stiffness difference: O(dk h^2 / m) against the exact ZOH of the LTI machine
        # (dk = 0.3 k0 with k0 = 4.94e8 N/m, the screws at Y = 0: measured 0.58 %)
        assert np.max(np.abs(_fe(b_f, n, rows) - ref)) < 8e-3 * np.max(np.abs(ref)), n


def test_weight_compensation_and_guide_friction_enter_as_parameters(machine, fm):
    """A weight compensation force relieves the Y motors by F p / (2 pi) each at rest; sliding
    Coulomb friction in the guides adds F_c p / (2 pi) of Y motor torque while the slide moves."""
    pose, T = Pose(y=0.0, a_deg=0.0), 0.2
    k = machine.y_axis.pitch / (2 * math.pi)
    wc = FastMachine.identify(machine, y_range=(0.0, 0.6), **SETTINGS, weight_compensation=20000.0)
    hold0 = fm.start_model(pose).holding_torques
    hold = wc.start_model(pose).holding_torques
    assert np.allclose(hold[:2], hold0[:2] - 10000.0 * k, rtol=1e-9)
    r = wc.simulate(_bank(machine, hold, pose, 0.04, dy=0.0, da=0.0), 0.04, start=pose)
    assert np.max(np.abs(r["scale:Y1"] - pose.y)) < 2e-6  # at rest
    steep = FastMachine.identify(machine, y_range=(0.0, 0.6), **SETTINGS, guide_coulomb=2000.0,
                                 guide_presliding_range=1e-8)
    with pytest.raises(ValueError, match="too stiff for the explicit treatment"):
        steep.simulate(_bank(machine, hold0, pose, T), T, start=pose)
    fr = FastMachine.identify(machine, y_range=(0.0, 0.6), **SETTINGS, guide_coulomb=2000.0)
    kw = dict(dy=8e-3, da=0.0, t_y=0.01, duration=0.2)  # 0.04 m/s from 10 ms on
    r0 = fm.simulate(_bank(machine, hold0, pose, T, **kw), T, start=pose)
    r1 = fr.simulate(_bank(machine, hold0, pose, T, **kw), T, start=pose)
    sel = (r0.torque_t > 0.1) & (r0.torque_t < 0.19)  # constant speed (the loops settled), friction saturated
    extra = (r1.torque[sel, :2] - r0.torque[sel, :2]).sum(axis=1).mean()
    assert abs(extra - 2000.0 * k) < 0.01 * 2000.0 * k, extra


def test_domain_is_checked(machine, fm):
    pose = Pose(y=0.0, a_deg=0.0)
    T = 0.02
    hold = fm.start_model(pose).holding_torques
    small = fm.restricted(y_range=(0.0, 0.0), y_margin=5e-6)
    with pytest.raises(FastDomainError, match="left the identified domain"):
        small.simulate(_bank(machine, hold, pose, T, dy=20e-6, t_y=0.002), T, start=pose)
    with pytest.raises(FastDomainError, match="Y outside"):
        fm.simulate(_bank(machine, hold, pose, T), T, start=Pose(y=0.7, a_deg=0.0))
    strict = fm.restricted(tolerance=1e-12)
    assert not any(strict.validity["valid_cells"])
    with pytest.raises(FastDomainError, match="exceeds the tolerance"):
        strict.simulate(_bank(machine, hold, pose, T), T, start=pose)
    r = fm.simulate(_bank(machine, hold, pose, T), T, start=pose)
    assert r.coupling["domain_check"]["max_cell_error"] <= fm.settings.tolerance


def test_identification_is_cached_as_data(machine, fm, tmp_path, monkeypatch):
    from feeddrive.simulation.fast import cache as fast_cache

    npz = fast_cache.identification_file(machine, "flexible", fm.grid, fm.y_ref)
    assert npz.exists()
    with np.load(npz, allow_pickle=False) as f:  # plain arrays, no objects, and the seal
        assert set(f.files) >= {"M", "K", "D", "B", "C_q", "C_v", "w0", "u0", "y0", "info", "__sha256__", "__key__"}

    def fail(*a, **k):
        raise AssertionError("identify_pose called although the identification is cached")

    monkeypatch.setattr("feeddrive.simulation.fast.identify.identify_pose", fail)
    again = FastMachine.identify(machine, y_range=(0.0, 0.6), **SETTINGS)
    assert np.array_equal(again.coef["M"], fm.coef["M"])


@pytest.mark.slow
def test_engine_fast_through_the_simulation_entry(machine):
    """``Simulation(..., engine="fast")``: identified over the machine's travel, recorded as the
    engine, and on a small move equal to the lti engine (the linearisation at the pose, exact
    ZOH): A within 1 % of the peak, Y within 6 % (measured 0.6 % A, 4.8 % Y: the dead band and the
    pose terms, 4 nm on the 85 nm that the exact feedforward of the design model leaves); the rigid
    model is refused with the reason."""
    import feeddrive as fd
    from feeddrive.simulation.engines import EngineError

    kw = dict(y=0.01, a_deg=1.0, feedforward="poly_exact", t_settle=0.1)
    # the lti engine keeps the screws of its pose; the fast engine follows the nut (4.94e8 ->
    # 4.91e8 N/m over the 10 mm, 27 nm of static screw deflection, 10 % of the peak): compare
    # them on the screws as a constant
    machine = machine.with_values({"y_axis.screw_stiffness": float(machine.y_axis.screw_stiffness_at(0.0))})
    # the estimate off: the comparison is with the lti engine (the estimate's tests:
    # tests/test_error_estimate.py)
    fast = fd.Simulation(machine, model="flexible", engine="fast").move(**kw, error_estimate="off")
    lti = fd.Simulation(machine, model="flexible", engine="lti").move(**kw)
    assert fast.engine == "fast" and fast.run.cpu_time > 0
    for axis in ("Y", "A"):
        a, b = fast.metrics()[axis]["peak_following_error"], lti.metrics()[axis]["peak_following_error"]
        assert a == pytest.approx(b, rel={"Y": 0.06, "A": 0.01}[axis]), axis
    with pytest.raises(EngineError, match="engine 'fast' runs the flexible machine"):
        fd.Simulation(machine, model="rigid", engine="fast").move(y=0.001)


def test_reduction_keeps_the_machine_modes_below_its_cut_off(machine):
    """The reduced modal coordinates (fixed-interface modes below ``reduce_hz`` plus the static
    shapes) against a fresh linearisation of the Exudyn machine at a pose off the A grid: the coupled
    modes well below the cut-off (< 0.3 x cut-off) within 2e-4 relative (Ritz: from above; measured
    2e-5, the rest the trigonometric fit), those up to half the cut-off within 1 % (measured 0.3 %
    at 134 Hz); the reduced model has fewer coordinates."""
    import scipy.linalg

    from feeddrive.mbs_models.linearize import linearize

    def freqs(M, K):
        return np.sort(np.sqrt(np.abs(scipy.linalg.eigvals(K, M).real)) / (2 * math.pi))

    cut = 400.0
    fm = FastMachine.identify(machine, y_range=(0.0, 0.6), **SETTINGS, reduce_hz=cut)
    assert fm.reduction is not None and len(fm.names) < fm.reduction.T.shape[0]
    # off the A grid, at the identification's Y (the matrices hold the screws at k(y_ref); away
    # from it the screw-law channel adds the stiffness difference)
    pose = Pose.from_radians(fm.y_ref, math.radians(40.0))
    lin = linearize(start_equilibrium(machine, pose))
    f_full = freqs(lin.M, lin.K)
    M, K, _, _ = fm._matrices(pose.a)
    f_red = freqs(M, K)
    f_full, f_red = f_full[f_full > 1.0], f_red[f_red > 1.0]  # the rigid motions (gravity: < 1 Hz) apart
    n = int(np.sum(f_full < 0.5 * cut))
    rel = (f_red[:n] - f_full[:n]) / f_full[:n]
    low = f_full[:n] < 0.3 * cut
    assert n >= 10 and np.all(np.abs(rel[low]) < 2e-4), rel
    assert np.all(np.abs(rel) < 0.01), rel
    assert np.all(rel > -2e-4), rel  # Ritz: no mode below its true frequency (beyond the fit error)


def test_shipped_presliding_meets_the_explicit_bound(machine, fm):
    """docs/reference_machine.md: the engine treats the friction's bristle explicitly, which needs
    ``sigma_0 h^2`` below a quarter and ``sigma_1 h`` below half the modal mass it acts on (half the
    friction each on a guide column, 67.2 kg, and a bearing's interface, 1.04 kg m^2; shipped: 0.007
    and 0.047 of it): the shipped pre-sliding (5 um, 1e-5 rad) runs, a hundredth of it (bristles
    100 times as stiff) is refused naming that mass."""
    ref = load_machine(reference_machine_path())
    ya, aa = ref.y_axis, ref.a_axis
    shipped = dict(guide_coulomb=ya.guide_coulomb, guide_presliding_range=ya.presliding_range,
                   guide_presliding_damping=ya.presliding_damping, bearing_coulomb=aa.bearing_coulomb,
                   bearing_presliding_range=aa.presliding_range, bearing_presliding_damping=aa.presliding_damping)
    pose, T = Pose(y=0.0, a_deg=0.0), 0.01
    hold = fm.start_model(pose).holding_torques
    r = FastMachine.identify(machine, y_range=(0.0, 0.6), **SETTINGS, **shipped).simulate(
        _bank(machine, hold, pose, T), T, start=pose)
    assert r.t[-1] == pytest.approx(T, abs=machine.sampling.current_cycle)
    for key, mass in (("guide_presliding_range", "67.2"), ("bearing_presliding_range", "1.04")):
        steep = FastMachine.identify(machine, y_range=(0.0, 0.6), **SETTINGS,
                                     **{**shipped, key: 0.01 * shipped[key]})
        with pytest.raises(ValueError, match=rf"too stiff .*\(effective mass {mass}\)"):
            steep.simulate(_bank(machine, hold, pose, T), T, start=pose)
