"""The headline figures of the README and docs/validation.md, recomputed: a change of the physics
that moves them must update both pages (and this file) in the same change.

Paper Fig. 5 on the reference machine, flexible model through the fast engine (as ``make demo``),
default moves (Y 0 -> 0.1 m, A 0 -> 30 deg, the optimised t_T), through the public entry
(``feeddrive.Simulation``). The model and the controllers are deterministic: the tolerances
cover the rounding of the pages (three significant digits: 1 %; 2 % for the figures below
0.2 um / 0.2 arcsec, which are small differences of the large planned motion) and last-digit
differences of the linear algebra between machines, and 2 ms on settling times (two sample
times of the metrics).
"""
import math

import numpy as np
import pytest

import feeddrive as fd

ARCSEC = math.pi / 648000.0
UM = 1e-6


@pytest.fixture(scope="module")
def fig5():
    sim = fd.Simulation(fd.load_machine("reference"), pose=fd.Pose(y=0.0, a_deg=0.0), model="flexible",
                        engine="fast")
    # the figures of the runs at the engine's step, the error estimate off (it does not change them;
    # its tests: tests/test_error_estimate.py)
    runs = {("joint", v): sim.move(y=0.1, a_deg=30.0, feedforward=v, error_estimate="off")
            for v in ("scurve_standard", "poly_exact_untimed", "poly_exact", "poly_structural", "trapezoid_exact",
                      "poly_flex", "poly_deflection")}
    t_T = runs[("joint", "scurve_standard")].plan.t_T           # equal t_T in every scenario, as the study
    runs.update({("y_only", v): sim.move(y=0.1, feedforward=v, t_T=t_T, error_estimate="off")
                 for v in ("scurve_standard", "poly_exact")})
    return runs


def _m(fig5, scenario, variant, axis):
    return fig5[(scenario, variant)].metrics()[axis]


def _wcp(fig5, scenario, variant, part):
    """Peak of the WCP deviation's dynamic or static part (m)."""
    run = fig5[(scenario, variant)].run
    sel = run.t >= run.t_S - 1e-12
    return float(run.error(f"WCP_{part}")[sel].max())


def test_transition_time_is_the_optimised_one(fig5):
    res = fig5[("joint", "scurve_standard")]
    assert res.plan.t_T == pytest.approx(0.783, abs=5e-4) and res.plan.t_T_source == "optimal"
    # the peak speeds of the default joint move
    m = fd.load_machine("reference")
    assert res.plan.limit_ratios["Y.velocity"] * m.y_axis.max_velocity == pytest.approx(0.31, rel=0.02)
    assert res.plan.limit_ratios["A.velocity"] * m.a_axis.max_velocity == pytest.approx(1.65, rel=0.01)


def test_joint_move_peak_following_errors(fig5):
    """docs/validation.md: Y 1.79 um (s-curve + standard feedforward) -> 0.202 um (exact); A 7.85 -> 0.621
    arcsec (the main-sub tension keeps every mesh on its flank); the Coulomb friction
    compensated in both."""
    m = fd.load_machine("reference")
    assert m.y_axis.guide_coulomb == 1200.0 and m.a_axis.bearing_coulomb == 250.0
    assert all(d.control.friction_ffw == 1.0 for d in m.drives.values())
    assert _m(fig5, "joint", "scurve_standard", "Y")["peak_following_error"] == pytest.approx(1.79 * UM, rel=0.01)
    assert _m(fig5, "joint", "poly_exact", "Y")["peak_following_error"] == pytest.approx(0.202 * UM, rel=0.02)
    assert _m(fig5, "joint", "scurve_standard", "A")["peak_following_error"] == pytest.approx(7.85 * ARCSEC, rel=0.01)
    assert _m(fig5, "joint", "poly_exact", "A")["peak_following_error"] == pytest.approx(0.621 * ARCSEC, rel=0.02)


def test_joint_move_residual_vibration_and_settling(fig5):
    """docs/validation.md: residual vibration Y 0.543 -> 0.00285 um, A 0.383 -> 0.0210 arcsec (the s-curve's Y
    residual is the slide's vibration on its guides' pre-sliding spring, 34 Hz, after the move);
    Y inside the 1 um band 4.9 ms after the move ends with the s-curve, when it ends (0 ms) with
    the exact feedforward."""
    assert _m(fig5, "joint", "scurve_standard", "Y")["residual_amplitude"] == pytest.approx(0.543 * UM, rel=0.01)
    assert _m(fig5, "joint", "poly_exact", "Y")["residual_amplitude"] == pytest.approx(0.00285 * UM, rel=0.02)
    assert _m(fig5, "joint", "scurve_standard", "A")["residual_amplitude"] == pytest.approx(0.383 * ARCSEC, rel=0.01)
    assert _m(fig5, "joint", "poly_exact", "A")["residual_amplitude"] == pytest.approx(0.0210 * ARCSEC, rel=0.02)
    assert _m(fig5, "joint", "poly_exact", "Y")["settling_time"] == pytest.approx(0.0, abs=2e-3)
    assert _m(fig5, "joint", "scurve_standard", "Y")["settling_time"] == pytest.approx(4.9e-3, abs=2e-3)


def test_joint_move_wcp_dynamic_and_static(fig5):
    """docs/validation.md: the WCP's dynamic deviation, 15.7 um (s-curve) and 17.8 um (exact), and its static
    part at the end pose, 1.92 um (the same for both)."""
    assert _wcp(fig5, "joint", "scurve_standard", "dynamic") == pytest.approx(15.7 * UM, rel=0.01)
    assert _wcp(fig5, "joint", "poly_exact", "dynamic") == pytest.approx(17.8 * UM, rel=0.01)
    for v in ("scurve_standard", "poly_exact"):
        assert _wcp(fig5, "joint", v, "static") == pytest.approx(1.92 * UM, rel=0.01)


def test_wcp_dynamic_part_is_quasi_static(fig5):
    """docs/validation.md: the dynamic WCP deviation is the elastic deflection under the inertial loads: at
    twice the transition time (a quarter of the accelerations) it is 4.00 times smaller."""
    res = fig5[("joint", "poly_exact")]
    slow = fd.Simulation(fd.load_machine("reference"), pose=fd.Pose(y=0.0, a_deg=0.0), model="flexible",
                         engine="fast").move(y=0.1, a_deg=30.0, feedforward="poly_exact", t_T=2 * res.plan.t_T,
                                            error_estimate="off")
    sel = slow.run.t >= slow.run.t_S - 1e-12
    ratio = _wcp(fig5, "joint", "poly_exact", "dynamic") / float(slow.run.error("WCP_dynamic")[sel].max())
    assert ratio == pytest.approx(4.00, rel=0.01)


def test_tension_covers_the_motor_share_of_the_move_torque(fig5):
    """docs/validation.md and the machine file: the peak A torque of the joint move is 11.0 N m per motor (the
    four A motors' sum over four, the bearings' Coulomb friction included), below the 14 N m
    main-sub tension."""
    m = fd.load_machine("reference")
    per_motor = _m(fig5, "joint", "poly_exact", "A")["peak_torque_ratio"] * m.axis_limits("A").torque / 4
    assert per_motor == pytest.approx(11.0, rel=0.01)
    assert per_motor < m.main_sub["A_left"].tension_torque == m.main_sub["A_right"].tension_torque == 14.0


def test_untimed_exact_feedforward_runs_ahead(fig5):
    """docs/validation.md: the paper-style exact feedforward runs ahead of the delayed setpoint (322 um peak)."""
    assert _m(fig5, "joint", "poly_exact_untimed", "Y")["peak_following_error"] == pytest.approx(322 * UM, rel=0.01)


def test_a_disturbance_while_y_moves(fig5):
    """docs/validation.md: the disturbance of A while Y moves, 0.612 arcsec -> 0.036 arcsec. The
    compensated figure rests on where the bearings break away: two fresh installs measured 0.0350 and
    0.0360 arcsec (the modal models reduced with and without scikit-sparse's CHOLMOD, 1e-9 apart),
    so it is pinned to 3 % about their middle."""
    assert _m(fig5, "y_only", "scurve_standard", "A")["peak_disturbance"] == pytest.approx(0.612 * ARCSEC, rel=0.01)
    assert _m(fig5, "y_only", "poly_exact", "A")["peak_disturbance"] == pytest.approx(0.0355 * ARCSEC, rel=0.03)


def test_emf_precontrol_effect():
    """docs/validation.md (rigid model): without the back-EMF precontrol the joint-move s-curve peaks are
    1.95 um (Y) and 13.9 arcsec (A), with it 1.89 um and 7.6 arcsec."""
    m = fd.load_machine("reference")
    off = m.with_values({"axes.Y.control.emf_precontrol": False, "axes.A.control.emf_precontrol": False})
    for machine, y_um, a_arcsec in ((m, 1.89, 7.6), (off, 1.95, 13.9)):
        res = fd.Simulation(machine, model="rigid").move(y=0.1, a_deg=30.0, feedforward="scurve_standard")
        assert res.metrics()["Y"]["peak_following_error"] == pytest.approx(y_um * UM, rel=0.01)
        assert res.metrics()["A"]["peak_following_error"] == pytest.approx(a_arcsec * ARCSEC, rel=0.01)


def test_structural_variant_at_the_workpiece(fig5):
    """docs/validation.md: the structure-aware variant against the s-curve on the joint move: WCP dynamic
    9.03 um (against 15.7), Y peak 0.0783 um, A peak 0.782 arcsec, residual vibration Y 0.00489 um
    and A 0.00828 arcsec; each part alone: the trajectory (``trapezoid_exact``) WCP dynamic 11.9 um
    with A residual 0.152 arcsec, the flexible feedforward on the polynomial (``poly_flex``) A
    residual 0.00460 arcsec, the deflection feedforward on the polynomial (``poly_deflection``) WCP
    dynamic 12.8 um."""
    assert _wcp(fig5, "joint", "poly_structural", "dynamic") == pytest.approx(9.03 * UM, rel=0.01)
    assert _wcp(fig5, "joint", "trapezoid_exact", "dynamic") == pytest.approx(11.9 * UM, rel=0.01)
    assert _wcp(fig5, "joint", "poly_deflection", "dynamic") == pytest.approx(12.8 * UM, rel=0.01)
    assert _m(fig5, "joint", "trapezoid_exact", "A")["residual_amplitude"] == pytest.approx(0.152 * ARCSEC, rel=0.02)
    assert _m(fig5, "joint", "poly_flex", "A")["residual_amplitude"] == pytest.approx(0.00460 * ARCSEC, rel=0.02)
    # docs/validation.md: what is left is the horizontal (z) deflection
    run = fig5[("joint", "poly_structural")].run
    sel = run.t >= run.t_S - 1e-12
    d = (run.wcp_error - run.wcp_static)[sel]
    assert np.max(np.abs(d[:, 1])) > 0.95 * np.max(np.hypot(d[:, 0], d[:, 1]))
    m = _m(fig5, "joint", "poly_structural", "Y")
    assert m["peak_following_error"] == pytest.approx(0.0783 * UM, rel=0.02)
    assert m["residual_amplitude"] == pytest.approx(0.00489 * UM, rel=0.02)
    m = _m(fig5, "joint", "poly_structural", "A")
    assert m["peak_following_error"] == pytest.approx(0.782 * ARCSEC, rel=0.02)
    assert m["residual_amplitude"] == pytest.approx(0.00828 * ARCSEC, rel=0.02)


def test_deflection_coefficients_match_the_simulated_move(fig5):
    """The quasi-static coefficients of the linearisation (:mod:`feeddrive.simulation.deflection`)
    against a forward simulation: on the Y-only move with the exact feedforward the dynamic WCP
    deviation is a linear function of the Y acceleration (least squares over the move; the
    residual of that fit is below 5 % of the deviation in z, 25 % in y, where the drives'
    following error, larger with the slide's start through its guides' pre-sliding, shares the
    1.2 um deviation; measured 20 %), whose slope is ``H_a`` of the
    linearisation at A = 0 within 2 % (the fit also takes the drives' small following error and
    the modes' dynamic response)."""
    from feeddrive.simulation.deflection import path_coefficients

    run = fig5[("y_only", "poly_exact")].run
    d = run.wcp_error - run.wcp_static
    dt = run.t[1] - run.t[0]
    acc = np.gradient(np.gradient(run.reference["Y"], dt), dt)
    sel = (run.t > run.t_S) & (run.t < run.t_E)
    X = np.column_stack([acc[sel], np.ones(sel.sum())])
    sim = fd.Simulation(fd.load_machine("reference"), pose=fd.Pose(y=0.0, a_deg=0.0), model="flexible",
                        engine="fast")
    qs = path_coefficients(sim.machine_model, (0.0, 0.0)).points[0]
    # docs/feedforward.md: the flexible A axis needs a fourth-derivative torque term of the
    # opposite sign to the lumped model's
    from feeddrive.simulation.deflection import inverse_series, lumped_inverse_series
    from feeddrive.simulation.engines import fast_machine_of

    fm = fast_machine_of(sim.machine_model)
    T, _ = inverse_series(*fm.linearization(0.0), fm.inputs, fm.outputs, fm.machine)
    T_l, _ = lumped_inverse_series(fm.machine.lumped(), 0.0)
    assert T[4, 1, 1] < 0.0 < T_l[4, 1, 1]
    assert T[2, 1, 1] == pytest.approx(T_l[2, 1, 1], rel=1e-3)  # the same rigid inertia
    # docs/feedforward.md: at A = 0 neither axis moves the workpiece point in z (A moves it along y there)
    assert abs(qs.J[1, 0]) < 1e-6 and abs(qs.J[1, 1]) < 1e-3 * abs(qs.J[0, 1])
    for row, fit_tol in ((0, 0.25), (1, 0.05)):  # y: its 1.2 um peak holds the following error
        coef, *_ = np.linalg.lstsq(X, d[sel, row], rcond=None)
        assert np.max(np.abs(d[sel, row] - X @ coef)) < fit_tol * np.max(np.abs(d[sel, row]))
        assert coef[0] == pytest.approx(qs.H_a[row, 0], rel=0.02)
