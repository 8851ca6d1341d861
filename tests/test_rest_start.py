"""A run starts at rest, in every engine and model: the static equilibrium with the main-sub tension
established and every controller state consistent with it.

The reference is the definition of rest: the controllers hold the pose
(:meth:`feeddrive.Simulation.hold`) and the measuring systems keep reading it, |pose - measured|
below 1 nm on Y (mean of the linear scales) and 0.005 arcsec on A (mean of the bridge encoders)
over the whole run; a tension switched on through its prefilter from zero instead
(``tension_start = "ramp"``) moves the meshes across their backlash within the first 0.1 s. Cases: the reference
machine at rest at Y = 0, A = 0 in every engine and model (flexible: the coarse test machine), and
cases the start was not tuned on (A = 60 deg where the bridge's gravity torque loads the meshes,
Y = 0.5 m, a weighting of 0.7 with another tension, a tension below the gravity share so the
load decides a sub's flank, the switch-on of the tension as an explicit option). Then a move:
its metrics do not depend on the rest before it, and the following error of the run peaks where
the metrics say.
"""
from __future__ import annotations

import math
import sys

sys.exudynFast = True  # noqa: E402 - before the first import of exudyn
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import feeddrive as fd  # noqa: E402

ARCSEC = math.pi / 648000.0
Y_REST, A_REST = 1e-9, 0.005 * ARCSEC      # m, rad: the targets of a start at rest
T_HOLD = 0.1                               # s: a ramped tension's switch-on transient peaks within it
FAST = {"n_a": 6, "table_step_deg": 4.0}   # the fewest poses a degree-2 series allows, plus one


def _pairs(machine, **values):
    return machine.with_values({f"main_sub.{p}.{k}": v for p in machine.main_sub for k, v in values.items()})


def _deviation(sim, t=T_HOLD):
    """Max |pose - measured| of Y (m) and A (rad) while ``sim`` holds its pose for ``t`` s."""
    m, pose = sim.machine, sim.pose
    res = sim.hold(t)
    y = np.mean([res[f"scale:{n}"] for n in m.axis_drives("Y")], axis=0)
    a = np.mean([res[f"encoder:{s}"] for s in ("left", "right")], axis=0)
    return float(np.max(np.abs(y - pose.y))), float(np.max(np.abs(a - pose.a)))


@pytest.fixture(scope="module")
def reference():
    return fd.load_machine("reference")


@pytest.mark.parametrize("engine", ["exudyn", "lti"])
@pytest.mark.parametrize("pose", [fd.Pose(), fd.Pose(y=0.5, a_deg=60.0)], ids=["Y0_A0", "Y0.5_A60"])
def test_rigid_machine_rests(reference, engine, pose):
    dy, da = _deviation(fd.Simulation(reference, pose=pose, model="rigid", engine=engine))
    assert dy < Y_REST and da < A_REST, (dy / 1e-9, da / ARCSEC)


@pytest.mark.parametrize("engine", ["exudyn", "lti", "fast"])
def test_flexible_machine_rests(coarse_flexible_machine, coarse_modal_models, engine):
    opts = {"fast_settings": FAST} if engine == "fast" else {}
    sim = fd.Simulation(coarse_flexible_machine, pose=fd.Pose(a_deg=60.0 if engine == "fast" else 0.0),
                        model="flexible", engine=engine, modal_models=coarse_modal_models, **opts)
    dy, da = _deviation(sim)
    assert dy < Y_REST and da < A_REST, (dy / 1e-9, da / ARCSEC)


def test_hold_names_a_bad_duration(reference):
    with pytest.raises(ValueError, match="duration: expected a finite number > 0, got -1.0"):
        fd.Simulation(reference, model="rigid").hold(-1.0)


def test_other_weighting_and_tension_rest(reference):
    """Weighting 0.7 and a tension of 5 N m at A = 60 deg: the static solution splits each side's
    torque 0.7 : 0.3 (without the tension), which is what the equalisation holds at rest."""
    m = _pairs(reference, weighting=0.7, tension_torque=5.0)
    sim = fd.Simulation(m, pose=fd.Pose(a_deg=60.0), model="rigid")
    hold = dict(zip(sim.machine_model.drives, sim.machine_model.holding_torques))
    # the closed form: each side carries half of m_L g e cos(A) / i_G
    side = m.bridge.mass * m.environment.gravity * m.bridge.eccentricity * 0.5 / m.a_axis.gear_ratio / 2
    for p in m.main_sub.values():
        # 2e-4 N m: the slide's pitch under the eccentric load changes the lever arm (up to 4e-4 N m
        # on the axis, test_mbs_rigid; measured 1e-4 N m per side here)
        assert hold[p.main] == pytest.approx(0.7 * side + 5.0, abs=2e-4)
        assert hold[p.sub] == pytest.approx(0.3 * side - 5.0, abs=2e-4)
        assert abs(0.3 * (hold[p.main] - 5.0) - 0.7 * (hold[p.sub] + 5.0)) < 1e-7
    dy, da = _deviation(sim)
    assert dy < Y_REST and da < A_REST, (dy / 1e-9, da / ARCSEC)


def test_tension_below_the_gravity_share_rests_on_the_load_flank(reference):
    """A tension of 1 N m below the 1.47 N m gravity share of each motor at A = 0: the sub's mesh
    is loaded by the weight, not by the tension (its torque has the main's sign), and is seated on
    that flank (|deflection| > half the dead band, the sign of its torque)."""
    m = _pairs(reference, tension_torque=1.0)
    sim = fd.Simulation(m, pose=fd.Pose(), model="rigid")
    model = sim.machine_model
    hold = dict(zip(model.drives, model.holding_torques))
    sv = model.sensor_values()
    half = 0.5 * m.a_axis.backlash
    for p in m.main_sub.values():
        assert hold[p.main] > 0.0 and hold[p.sub] > 0.0      # both motors hold the bridge up
        for n in (p.main, p.sub):
            assert abs(sv[f"mesh:{n}"]) > half and np.sign(sv[f"mesh:{n}"]) == np.sign(sv[f"mesh:{p.main}"])
    dy, da = _deviation(sim)
    assert dy < Y_REST and da < A_REST, (dy / 1e-9, da / ARCSEC)


def test_tension_ramp_is_the_switch_on(reference):
    """``tension_start = "ramp"``: the machine rests without tension, the tension comes in through
    its prefilter from t = 0 and moves the meshes of each sub across the backlash (the switch-on,
    for studying it): well above the rest targets; established: none of it."""
    ramp = fd.Simulation(_pairs(reference, tension_start="ramp"), model="rigid")
    hold = dict(zip(ramp.machine_model.drives, ramp.machine_model.holding_torques))
    assert hold["A_left_main"] == pytest.approx(hold["A_left_sub"], rel=1e-6)   # no tension in the statics
    dy, da = _deviation(ramp)
    assert da > 1.0 * ARCSEC and dy > 0.1e-6


def _metrics(res):
    from feeddrive.analysis.metrics import tolerance_for
    from feeddrive.simulation.moves import METRIC_AXES
    from feeddrive._util.undefined import Undefined

    tol = {"Y": tolerance_for("Y"), "A": tolerance_for("A")}
    return {(r["axis"], k): (v, r["unit"]) for r in res.run.metrics(res.machine, tol, axes=METRIC_AXES)
            for k, v in r.items() if isinstance(v, float) and not isinstance(v, Undefined)
            and k not in ("tolerance",)}


@pytest.mark.parametrize("feedback", ["direct", "motor"])
def test_move_metrics_do_not_depend_on_the_rest(coarse_flexible_machine, coarse_modal_models, feedback):
    """The default joint move (Y 0 -> 0.1 m, A 0 -> 30 deg) through the fast engine on the coarse
    flexible machine, rests of 0.05 and 0.6 s: every metric of every row within 0.5 % or 0.01 nm /
    1e-4 arcsec (settling times and torque ratios 0.5 %), whichever is larger, the Y peak following
    error within 1 % and the A one within 2 %: the guides and bearings stick on their pre-sliding
    bristles through the rest, which keep the sub-nm motions of the rest, and the axes break away
    from them as the rest left them (measured 0.55 %, 0.4 nm, on ``poly_structural``'s 77 nm of
    Y). The exact feedforward's A peak sits at the bearings' break-away, which the stepped law
    decides once per step: with two modal models of the coarse slide that differ by 2.7e-8 in
    their mode basis (computed with one and with two BLAS threads) the two rests' ``poly_exact``
    A peaks differ by 0.44 % and 1.16 % (measured). Without the Coulomb friction the peaks differ
    by less than 1e-6. Also with Y and the A mains on their motor encoders (the follow-up,
    tests/test_rest_motor_feedback.py)."""
    from feeddrive.simulation.moves import DEFAULT_FEEDFORWARDS, DEFAULT_T_PRE

    assert DEFAULT_T_PRE == 0.05
    m = coarse_flexible_machine
    if feedback == "motor":
        m = m.with_values({f"drives.{n}.position_feedback": "motor"
                           for n in ("Y1", "Y2", "A_left_main", "A_right_main")})
    sim = fd.Simulation(m, model="flexible", engine="fast", modal_models=coarse_modal_models, fast_settings=FAST)
    for v in DEFAULT_FEEDFORWARDS:
        short, long = (_metrics(sim.move(y=0.1, a_deg=30.0, feedforward=v, t_pre=tp, error_estimate="off"))
                       for tp in (0.05, 0.6))
        assert short.keys() == long.keys()
        for key, (ref, unit) in long.items():
            floor = {"m": 0.01e-9, "rad": 1e-4 * ARCSEC}.get(unit, 0.0) if key[1] != "settling_time" else 0.0
            rel = {("Y", "peak_following_error"): 0.01, ("A", "peak_following_error"): 0.02}.get(key, 0.005)
            assert abs(short[key][0] - ref) <= max(rel * abs(ref), floor), (v, key, short[key][0], ref)


def test_run_following_error_peaks_where_the_metrics_say(reference, tmp_path):
    """``Simulation.move(...).following_error(axis)`` over the whole run (rest included) peaks at the
    peak following error ``feeddrive move`` reports (the positioning study's metrics table, from the
    move start on): the rest adds nothing."""
    from feeddrive.studies.positioning import run_positioning_study

    sim = fd.Simulation(reference, model="rigid")
    res = sim.move(y=0.01, a_deg=3.0, feedforward="poly_exact", t_settle=0.05)
    study = run_positioning_study(reference, tmp_path, y_move=(0.0, 0.01), a_move_deg=(0.0, 3.0), scenarios=("joint",),
                                  feedforwards=("poly_exact",), t_settle=0.05, figure=False)
    rows = {r["axis"]: r for r in study.rows}
    for axis in ("Y", "A"):
        _, e = res.following_error(axis)
        assert float(np.max(np.abs(e))) == res.metrics()[axis]["peak_following_error"]
        assert float(np.max(np.abs(e))) == pytest.approx(rows[axis]["peak_following_error"], rel=1e-12)
