"""What a changed machine left behind, as ``feeddrive check`` reports it: current-setpoint notches
on no drive-train resonance, main-sub tensions below the per-motor side torque of the default
moves. Each test states the defect class it guards against."""
from __future__ import annotations

import math

import numpy as np
import pytest

from feeddrive.cli.main import main


@pytest.fixture(scope="module")
def stiff_y(reference_machine):
    """The reference machine with a stiffer Y axis and the reference's notches: screw shaft (the
    diameter sqrt(1.8) times), nut and bearings 1.8 times stiffer, guide shoes 1.6 times stiffer."""
    m, s = reference_machine, reference_machine.y_axis.screw
    return m.with_values({"y_axis.screw.diameter": s.diameter * math.sqrt(1.8),
                          "y_axis.screw.nut_stiffness": 1.8 * s.nut_stiffness,
                          "y_axis.screw.bearing_stiffness": 1.8 * s.bearing_stiffness,
                          "y_axis.guide_stiffness": 1.6 * m.y_axis.guide_stiffness})


def _notches(machine, drive):
    return [f.frequency for f in machine.drives[drive].control.current_filters if f.type == "notch"]


def _eigenfrequencies(machine):
    from feeddrive.mbs_models.linearize import modal_analysis
    from feeddrive.studies.drive_resonances import REFERENCE_POSE
    from feeddrive.studies.frf.linearised import linear_model

    return modal_analysis(*linear_model(machine, REFERENCE_POSE, "flexible"))


def _warnings(capsys, argv):
    assert main(argv) == 0
    out = capsys.readouterr().out
    return out, [ln.strip()[len("warning: "):] for ln in out.splitlines() if ln.strip().startswith("warning:")]


# ---------------------------------------------------------------------------------------------
# notches on no drive-train resonance
# ---------------------------------------------------------------------------------------------

def test_the_reference_notches_sit_on_the_flexible_models_resonances_and_check_warns_nothing(
        reference_machine, capsys, tmp_path):
    """Defect class: a check that warns on the machine whose notches are right (a wrong model of
    the resonances). The flexible model places the reference notches (docs/cli.md): each within 4 %
    of a peak of its drive; the rigid model does not (its Y peak 12 % above the Y notch, no A peak
    within 25 % of 244 or 497 Hz); the peaks are eigenfrequencies of the linearised machine (an
    eigenproblem, not a peak search) within 1 % (modal damping 2 %)."""
    from feeddrive.studies.drive_resonances import drive_resonances, notch_findings

    flex = drive_resonances(reference_machine)
    expected = {"Y1": [(124.24, 125.5)], "A_left_main": [(243.91, 244.6), (326.18, 314.3), (497.43, 508.0)]}
    for drive, pairs in expected.items():
        for (f_n, f_r), f in zip(pairs, _notches(reference_machine, drive)):
            near, d = flex.nearest(drive, f)
            assert f == pytest.approx(f_n, abs=0.01) and near == pytest.approx(f_r, abs=0.1) and abs(d) < 0.04
    eig = _eigenfrequencies(reference_machine).frequencies_hz
    for drive in reference_machine.drives:
        for f in _notches(reference_machine, drive):
            near, _ = flex.nearest(drive, f)
            assert np.min(np.abs(eig / near - 1.0)) < 0.01, (drive, near)
    assert notch_findings(reference_machine, flex) == []
    rigid = drive_resonances(reference_machine, model="rigid")
    assert rigid.nearest("Y1", 124.24)[1] < -0.12
    for f in (243.91, 497.43):
        assert abs(rigid.nearest("A_left_main", f)[1]) > 0.25
    out, warnings = _warnings(capsys, ["check"])
    assert warnings == [] and out.startswith("OK")


def test_a_stiffer_y_axis_with_the_reference_notches_warns_naming_drive_notch_and_resonance(
        reference_machine, stiff_y, capsys, tmp_path):
    """Defect class: a machine changed after tuning (stiffer screws and guides) keeps notches where
    its resonances were, silently. The peaks the notches sat on move by 10-25 % (Y 125.5 -> 143.5
    Hz, A 314.3 -> 376.6 Hz): the Y notches and the A notch at 326.2 Hz are reported with the
    drives, the notch and the nearest resonance, which is a mode of the machine (eigenproblem,
    within 1 %); the notches at 243.9 and 497.4 Hz still sit within 10 % of a peak."""
    from feeddrive import save_machine
    from feeddrive.studies.drive_resonances import drive_resonances

    before, after = drive_resonances(reference_machine), drive_resonances(stiff_y)
    for drive, f_n, f_was, f_now in (("Y1", 124.24, 125.5, 143.5), ("A_left_main", 326.18, 314.3, 376.6)):
        assert before.nearest(drive, f_n)[0] == pytest.approx(f_was, abs=0.1)
        assert after.nearest(drive, f_n)[0] == pytest.approx(f_now, abs=0.2)
        assert 0.10 < f_now / f_was - 1.0 < 0.25
    assert abs(after.nearest("A_left_main", 243.91)[1]) < 0.10 and abs(after.nearest("A_left_main", 497.43)[1]) < 0.10
    assert after.nearest("A_left_main", 271.3)[0] == pytest.approx(271.3, abs=0.2)   # 244.6 Hz moved by +11 %
    eig = _eigenfrequencies(stiff_y).frequencies_hz
    for f_r in (after.nearest("Y1", 124.24)[0], after.nearest("Y2", 124.24)[0], after.nearest("A_left_main", 326.18)[0]):
        assert np.min(np.abs(eig / f_r - 1.0)) < 0.01, f_r
    path = tmp_path / "stiff.toml"
    save_machine(stiff_y, path)
    out, warnings = _warnings(capsys, ["check", str(path)])
    assert out.startswith("OK") and len(warnings) == 3, warnings
    y1, y2, a = warnings
    assert y1.startswith("drives.Y1.control.current_filters[1]: notch 124.2 Hz of Y1 is 13% below the nearest "
                         "drive-train resonance 143.5 Hz of the flexible model at Y=0 m, A=0 deg")
    assert y2.startswith("drives.Y2.control.current_filters[1]: notch 124.2 Hz of Y2 is 13% below the nearest "
                         "drive-train resonance 143.0 Hz")
    assert a.startswith("drives.A_left_main.control.current_filters[2]: notch 326.2 Hz of A_left_main, "
                        "A_left_sub, A_right_main, A_right_sub is 13% below the nearest drive-train resonance 376.5 Hz")


def test_gear_and_bridge_changes_move_no_mode_a_notch_sits_on(reference_machine):
    """Defect class: a check that reports a notch because some drive parameter changed, not because
    the notch left its resonance. A softer gear (0.6) and a heavier bridge (inertia 1.4) move the A
    drive train's in-phase mode by more than 25 % (eigenproblem), but the A notches sit on modes of
    the slide and the bridge that these do not move (within 1 %): no A notch is reported."""
    from feeddrive.studies.drive_resonances import drive_resonances, notch_findings

    m = reference_machine.with_values({"a_axis.gear_stiffness": 0.6 * reference_machine.a_axis.gear_stiffness,
                                       "bridge.inertia": 1.4 * reference_machine.bridge.inertia})

    def a_mode(machine):
        modes = _eigenfrequencies(machine)
        return min(f for f, lab in zip(modes.frequencies_hz, modes.labels) if lab == "A drive train, in phase")
    assert a_mode(reference_machine) == pytest.approx(95.0, abs=2.0)
    assert a_mode(m) / a_mode(reference_machine) - 1.0 < -0.25
    before, after = drive_resonances(reference_machine), drive_resonances(m)
    for f in _notches(m, "A_left_main"):
        assert after.nearest("A_left_main", f)[0] == pytest.approx(before.nearest("A_left_main", f)[0], rel=0.01)
    assert not [f for f in notch_findings(m, after) if f.key.startswith("drives.A")]


@pytest.mark.slow
def test_a_machine_of_the_class_retuned_to_its_resonances_gets_no_notch_warning(reference_machine):
    """Defect class: a check tuned to the reference machine only. Another machine of the class
    (lighter slide and bridge, stiffer gear, nut and guides) with the reference's notches is
    reported; after `feeddrive tune` (flexible model, two poses, neither of them only the check's)
    placed its own notches, nothing is."""
    from feeddrive.config.pose import Pose
    from feeddrive.studies.drive_resonances import notch_findings
    from feeddrive.studies.tune import tune_machine

    m = reference_machine.with_values({"bridge.mass": 1400.0, "bridge.inertia": 190.0, "slide.mass": 1000.0,
                                       "a_axis.gear_stiffness": 3.2e7, "y_axis.guide_stiffness": 2.6e9,
                                       "y_axis.screw.nut_stiffness": 1.5e9})
    assert len(notch_findings(m)) >= 2
    tuned = tune_machine(m, poses=[Pose(y=0.0, a_deg=0.0), Pose(y=0.3, a_deg=90.0)], model="flexible").tuned
    assert [f.frequency for f in tuned.drives["Y1"].control.current_filters if f.type == "notch"] != _notches(m, "Y1")
    assert notch_findings(tuned) == []


# ---------------------------------------------------------------------------------------------
# main-sub tension below the per-motor side torque
# ---------------------------------------------------------------------------------------------

def test_the_reference_tension_is_above_the_side_torque_of_the_default_moves(reference_machine):
    """Defect class: a tension check that warns on the machine that keeps its preload. Largest
    per-motor side torque 10.84 N m (the sub, joint/poly_exact) of 14 N m; by hand: a quarter of
    the exact feedforward's largest A torque on the planned joint polynomial move."""
    import math as _m

    from feeddrive.flatness import YAModel
    from feeddrive.simulation.moves import DEFAULT_A_MOVE_DEG, DEFAULT_Y_MOVE, design_model_for_move, plan_moves
    from feeddrive.simulation.moves.side_torque import side_torques, tension_findings

    s = side_torques(reference_machine)
    assert set(s) == {"A_left", "A_right"}
    for v in s.values():
        assert v.move == "joint/poly_exact" and v.drive.endswith("_sub") and v.tension == 14.0
        assert v.torque == pytest.approx(10.84, abs=0.01) and v.ratio < 1.0
    plan = plan_moves(reference_machine, DEFAULT_Y_MOVE, tuple(_m.radians(a) for a in DEFAULT_A_MOVE_DEG))
    t = np.linspace(0.0, plan.t_E, 20001)
    from feeddrive.simulation.moves import variant_of

    traj = plan.trajectory(variant_of("poly_exact"), "joint", reference_machine, t)
    M_A = YAModel(**design_model_for_move(reference_machine, DEFAULT_Y_MOVE)).feedforward(t, traj["Y"], traj["A"])["M_A"]
    assert s["A_left"].torque == pytest.approx(0.25 * M_A.max(), rel=1e-3)   # grids of 1 ms and 39 us
    assert tension_findings(reference_machine, s) == []


def test_a_tension_below_the_side_torque_warns_naming_move_and_ratio(reference_machine, capsys, tmp_path):
    """Defect class: a tension reduced below what the moves need (the pair crosses its backlash on
    every default move) accepted silently. 8 N m against 10.84 N m: ratio 1.35, per pair."""
    from feeddrive import save_machine

    path = tmp_path / "low_tension.toml"
    save_machine(reference_machine.with_values({"main_sub.A_left.tension_torque": 8.0,
                                                "main_sub.A_right.tension_torque": 8.0}), path)
    _, warnings = _warnings(capsys, ["check", str(path)])
    assert warnings == [
        f"main_sub.{p}.tension_torque: 8 N m is below the largest per-motor side torque of the default moves, "
        f"10.84 N m of {p}_sub on move joint/poly_exact at t = 0.249 s (ratio 1.35): the pair loses its preload "
        f"there and crosses its backlash" for p in ("A_left", "A_right")]


def test_a_machine_where_the_default_moves_cannot_run_says_the_tension_is_not_checked(reference_machine):
    """Defect class: a check that fails, or stays silent, where it cannot compute what it checks. A
    Y travel that starts above the default move's start: one finding saying why."""
    from feeddrive.simulation.moves.side_torque import tension_findings

    m = reference_machine.with_values({"y_axis.travel": [0.2, 0.8]})
    (finding,) = tension_findings(m)
    assert finding.key == "main_sub" and finding.message.startswith(
        "the tension is not checked: the default moves (Y 0 -> 0.1 m, A 0 -> 30 deg) cannot be planned: ")
    assert "y_axis.travel" in finding.message


@pytest.mark.slow
@pytest.mark.parametrize("inertia, torque, warns", [(350.0, 12.50, False), (600.0, 16.66, True)])
def test_a_heavier_bridge_side_torque_against_the_exudyn_machine(reference_machine, monkeypatch, inertia, torque,
                                                                  warns):
    """Defect class: a side torque that is not what the motors deliver. A heavier bridge (J_L 350
    and 600 kg m^2) on the rigid Exudyn machine with its controllers, backlash and friction, the
    default joint polynomial move: the largest simulated per-motor side torque (the sub's torque
    without its tension) within 2 % of the computed one (the controllers' feedback and the
    regularised friction make the difference: 1.0-1.4 % measured); the check warns exactly where
    the simulated sub's torque changes its sign (the preload lost). Computed: 12.50 and 16.66 N m
    (ratio 0.89 and 1.19 of the 14 N m tension)."""
    import feeddrive as fd
    import feeddrive.simulation.engines as engines
    from feeddrive.simulation.moves.side_torque import side_torques, tension_findings

    m = reference_machine.with_values({"bridge.inertia": inertia})
    computed = side_torques(m)["A_left"]
    assert computed.move == "joint/poly_exact" and computed.torque == pytest.approx(torque, abs=0.01)
    assert bool(tension_findings(m)) is warns is (computed.torque > 14.0)
    seen = {}
    run = engines.run_engine

    def spy(*args, **kw):
        seen["res"] = run(*args, **kw)
        return seen["res"]

    monkeypatch.setattr(engines, "run_engine", spy)
    fd.Simulation(m, model="rigid", engine="exudyn").move(y=0.1, a_deg=30.0, feedforward="poly_exact", t_settle=0.05)
    res = seen["res"]
    sub = res.torque[:, list(res.drive_names).index("A_left_sub")]
    assert (sub + 14.0).max() == pytest.approx(computed.torque, rel=0.02)
    assert bool(sub.max() > 0.0) is warns
