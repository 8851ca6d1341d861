"""The headline figures of the README, recomputed: a change of the physics that moves them must
update the README (and this file) in the same change.

Paper Fig. 5 on the reference machine, rigid model, default moves (Y 0 -> 0.1 m, A 0 -> 30 deg,
the optimised t_T), through the public entry (``feeddrive.Simulation``). The model and the
controllers are deterministic: the tolerances only cover the rounding of the README (three
significant digits) and last-digit differences of the linear algebra between machines (1 %, and
2 ms on settling times, two sample times of the metrics).
"""
import math

import pytest

import feeddrive as fd

ARCSEC = math.pi / 648000.0
UM = 1e-6


@pytest.fixture(scope="module")
def fig5():
    sim = fd.Simulation(fd.load_machine("reference"), pose=fd.Pose(y=0.0, a_deg=0.0), model="rigid",
                        engine="exudyn")
    runs = {("joint", v): sim.move(y=0.1, a_deg=30.0, feedforward=v)
            for v in ("scurve_standard", "poly_exact_untimed", "poly_exact")}
    t_T = runs[("joint", "scurve_standard")].plan.t_T           # equal t_T in every scenario, as the study
    runs.update({("y_only", v): sim.move(y=0.1, feedforward=v, t_T=t_T)
                 for v in ("scurve_standard", "poly_exact")})
    return runs


def _m(fig5, scenario, variant, axis):
    return fig5[(scenario, variant)].metrics()[axis]


def test_transition_time_is_the_optimised_one(fig5):
    res = fig5[("joint", "scurve_standard")]
    assert res.plan.t_T == pytest.approx(0.783, abs=5e-4) and res.plan.t_T_source == "optimal"


def test_joint_move_peak_following_errors(fig5):
    """README: Y 1.59 um (s-curve + standard feedforward) -> 0.305 um (time-aligned exact); A of the
    s-curve 7.6 arcsec (with the back-EMF precontrol of the current loops)."""
    assert _m(fig5, "joint", "scurve_standard", "Y")["peak_following_error"] == pytest.approx(1.39 * UM, rel=0.01)
    assert _m(fig5, "joint", "poly_exact", "Y")["peak_following_error"] == pytest.approx(0.334 * UM, rel=0.01)
    assert _m(fig5, "joint", "scurve_standard", "A")["peak_following_error"] == pytest.approx(7.6 * ARCSEC, rel=0.01)


def test_joint_move_y_settling(fig5):
    """README: inside the 1 um band when the move ends (0 ms) against 7 ms."""
    assert _m(fig5, "joint", "poly_exact", "Y")["settling_time"] == pytest.approx(0.0, abs=2e-3)
    assert _m(fig5, "joint", "scurve_standard", "Y")["settling_time"] == pytest.approx(0.004, abs=2e-3)


def test_untimed_exact_feedforward_runs_ahead(fig5):
    """README: the paper-style exact feedforward runs ahead of the delayed setpoint (322 um peak)."""
    assert _m(fig5, "joint", "poly_exact_untimed", "Y")["peak_following_error"] == pytest.approx(322 * UM, rel=0.01)


def test_a_disturbance_while_y_moves(fig5):
    """README: the disturbance of A while Y moves, 2.07 arcsec -> 0.106 arcsec."""
    assert _m(fig5, "y_only", "scurve_standard", "A")["peak_disturbance"] == pytest.approx(2.07 * ARCSEC, rel=0.01)
    assert _m(fig5, "y_only", "poly_exact", "A")["peak_disturbance"] == pytest.approx(0.106 * ARCSEC, rel=0.01)


def test_emf_precontrol_effect():
    """README: without the back-EMF precontrol the joint-move s-curve peaks are 1.77 um (Y) and
    13.9 arcsec (A): the precontrol takes them to 1.39 um and 7.6 arcsec (test above)."""
    m = fd.load_machine("reference").with_values({"axes.Y.control.emf_precontrol": False,
                                                  "axes.A.control.emf_precontrol": False})
    res = fd.Simulation(m, model="rigid").move(y=0.1, a_deg=30.0, feedforward="scurve_standard")
    assert res.metrics()["Y"]["peak_following_error"] == pytest.approx(1.77 * UM, rel=0.01)
    assert res.metrics()["A"]["peak_following_error"] == pytest.approx(13.9 * ARCSEC, rel=0.01)
