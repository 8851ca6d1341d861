"""The lumped design model follows the machine's detailed data; [lumped] keys override it one by one
and every report says so (feeddrive.config.design_model)."""
import json
import math

import numpy as np
import pytest

import feeddrive as fd
from feeddrive import MachineConfigError
from feeddrive.control.feedforward import rigid_axis_inertia
from feeddrive.config.design_model import describe, override_table
from feeddrive.flatness import YAModel, rest_to_rest
from feeddrive.config.machine import machine_from_dict
from feeddrive.simulation.moves import design_model_for_move, plan_moves

#: The hand-written [lumped] table the shipped reference file carried before the design model was
#: derived (its values; d_N = d_G = 0 where the detailed data have dampers; the friction's
#: pre-sliding keys in place of the regularisation velocities it had, at the shipped values)
OLD_TABLE = {"J_MY": 0.024, "p": 0.02, "c_N": 857059424.0299156, "c_N_y": 0.4, "F_W": 25000.0, "m_Y": 1200.0,
             "m_L": 1800.0, "J_L": 250.0, "e": 0.04, "i_G": 120.0, "c_G": 5.0e7, "J_MA": 0.016, "d_y": 3000.0,
             "d_L": 300.0, "d_N": 0.0, "d_G": 0.0, "d_MY": 0.0, "d_MA": 0.0, "F_c": 1200.0, "z_F": 5.0e-6,
             "d_F": 2.0e4, "T_c": 250.0, "z_T": 1.0e-5, "d_T": 2.0e3}


@pytest.fixture(scope="module")
def ref():
    return fd.load_machine("reference")


def _without_sub_motors(machine):
    data = machine.to_dict()
    for n in ("A_left_sub", "A_right_sub"):
        del data["drives"][n]
    data["main_sub"] = {}
    return machine_from_dict(data, source="no_subs.toml")


def _move_feedforward(machine):
    t = np.linspace(0.0, 0.6, 601)
    Y = rest_to_rest(4, t, 0.05, 0.55, 0.0, 0.1)
    PHI = rest_to_rest(4, t, 0.05, 0.55, 0.0, math.radians(30.0))
    return YAModel(**design_model_for_move(machine, (0.0, 0.1))).feedforward(t, Y, PHI)


def test_the_shipped_machine_has_no_hand_copy_and_its_model_is_the_derivation(ref):
    assert describe(ref) == "derived from the detailed data (no [lumped] overrides)" and override_table(ref) == []
    assert ref.lumped() == ref.derived_lumped()
    assert "[lumped]" not in fd.dump_machine(ref)
    # the design position is mid-travel; c_N is both screws' stiffness there
    assert ref.lumped()["c_N"] == 2 * ref.y_axis.screw_stiffness_at(0.4)
    assert ref.lumped_model.c_N_y == 0.4 and ref.lumped_model.m_L == ref.bridge.mass


def test_the_feedforwards_and_the_planning_follow_a_varied_detailed_key(ref):
    """bridge.mass +40 %: the exact feedforward's holding torque grows by k g dm (closed form), the
    standard feedforward's rigid inertia by k^2 dm, the planned Y torque ratio with them."""
    heavy = ref.with_values({"bridge.mass": 1.4 * ref.bridge.mass})
    dm = 0.4 * ref.bridge.mass
    k = ref.y_axis.pitch / (2 * math.pi)
    a, b = _move_feedforward(ref), _move_feedforward(heavy)
    assert b["M_Y"][0] - a["M_Y"][0] == pytest.approx(k * ref.environment.gravity * dm, rel=1e-9)
    assert np.max(np.abs(b["M_Y"] - a["M_Y"])) > 1.01 * (b["M_Y"][0] - a["M_Y"][0])  # the move's inertia too
    assert rigid_axis_inertia(heavy, "Y") - rigid_axis_inertia(ref, "Y") == pytest.approx(k * k * dm, rel=1e-12)
    pa = plan_moves(ref, (0.0, 0.1), (0.0, math.radians(30.0)), t_T=0.8)
    pb = plan_moves(heavy, (0.0, 0.1), (0.0, math.radians(30.0)), t_T=0.8)
    assert pb.limit_ratios["Y.torque"] > pa.limit_ratios["Y.torque"]


def test_the_gear_stiffness_sets_the_gear_twist_of_the_feedforward(ref):
    """a_axis.gear_stiffness doubled: the undamped gear carries the same torque with half the twist
    (the twist of the feedforward without the gear damper, c_G w = the gear torque)."""
    soft, stiff = (ref.with_values({"a_axis.gear_stiffness": c, "a_axis.gear_damping": 0.0})
                   for c in (2.5e7, 5.0e7))
    assert stiff.lumped()["c_G"] == 2 * soft.lumped()["c_G"] == 1e8
    ws, wh = _move_feedforward(soft)["gear_twist"], _move_feedforward(stiff)["gear_twist"]
    np.testing.assert_allclose(wh, 0.5 * ws, rtol=1e-9, atol=1e-9 * np.max(np.abs(ws)))


def test_removing_the_sub_motors_halves_J_MA(ref):
    single = _without_sub_motors(ref)
    assert single.lumped()["J_MA"] == 0.5 * ref.lumped()["J_MA"] == 0.008
    assert single.lumped()["c_G"] == ref.lumped()["c_G"]          # both sides still drive
    assert rigid_axis_inertia(ref, "A") - rigid_axis_inertia(single, "A") == pytest.approx(0.008, rel=1e-12)
    # the exact feedforward's A torque loses the motors' inertia torque J_MA phi_A''
    a, b = _move_feedforward(ref), _move_feedforward(single)
    np.testing.assert_allclose(a["M_A"] - b["M_A"], 0.008 * a["ddphi_A"], rtol=1e-7,
                               atol=1e-9 * np.max(np.abs(a["M_A"])))
    assert np.max(np.abs(a["ddphi_A"])) * 0.008 > 0.1                # a visible share, N m


def test_an_override_wins_is_kept_on_writing_and_is_named(ref, tmp_path):
    m = ref.with_values({"bridge.mass": 2520.0, "lumped.m_L": 1800.0})
    assert m.lumped()["m_L"] == 1800.0 and m.derived_lumped()["m_L"] == 2520.0
    assert m.lumped()["J_L"] == m.derived_lumped()["J_L"]           # one by one: the rest stays derived
    assert override_table(m) == [{"key": "m_L", "value": 1800.0, "derived": 2520.0, "differs": True}]
    assert describe(m) == "derived from the detailed data, with [lumped] overrides: m_L = 1800 (derived 2520, -28.6%)"
    again = fd.load_machine(fd.save_machine(m, tmp_path / "m.toml"))
    assert again == m and again.lumped()["m_L"] == 1800.0


def test_an_old_file_with_the_full_table_loads_its_keys_as_overrides(ref, tmp_path):
    data = ref.to_dict()
    data["lumped"] = dict(OLD_TABLE)
    old = machine_from_dict(data, source="old.toml")
    assert old.lumped()["d_N"] == 0.0 and old.lumped()["d_G"] == 0.0    # what the old table said
    assert {r["key"] for r in override_table(old) if r["differs"]} == {"d_N", "d_G"}
    text = describe(old)
    assert "d_N = 0 (derived 40000, -100.0%); d_G = 0 (derived 4000, -100.0%)" in text
    assert "22 equal to their derived values" in text
    # the table's c_N holds at its c_N_y and follows the screw law from there
    law = ref.y_axis.screw_stiffness_at
    assert old.lumped(y_pos=0.05)["c_N"] == pytest.approx(OLD_TABLE["c_N"] * law(0.05) / law(0.4), rel=1e-12)


@pytest.mark.parametrize("key, new", [("lumped.v_c", "lumped.z_F"), ("y_axis.coulomb_velocity", "y_axis.presliding_range")])
def test_the_regularisation_velocity_of_an_old_file_names_its_replacement(ref, key, new):
    data = ref.to_dict()
    table, name = key.split(".")
    data.setdefault(table, {})[name] = 2e-3
    with pytest.raises(MachineConfigError, match=rf"old.toml: {key}: no longer a key: .*{new}"):
        machine_from_dict(data, source="old.toml")


def test_check_names_the_overrides_and_which_differ(capsys, tmp_path):
    from feeddrive.cli.main import main

    path = tmp_path / "mismatch.toml"
    fd.save_machine(fd.load_machine("reference").with_values({"lumped.J_MA": 0.016, "lumped.c_G": 4e7}), path)
    assert main(["check", str(path), "--out", str(tmp_path / "check")]) == 0
    out = capsys.readouterr().out
    assert ("design model: derived from the detailed data, with [lumped] overrides: c_G = 4e+07 (derived 5e+07, "
            "-20.0%); 1 equal to their derived values (J_MA)") in out
    info = json.loads((tmp_path / "check" / "check.json").read_text())
    assert [(r["key"], r["differs"]) for r in info["lumped_overrides"]] == [("c_G", True), ("J_MA", False)]


def test_the_positioning_and_feedforward_reports_state_the_overrides(ref, tmp_path):
    from feeddrive.studies.feedforward import run_feedforward_study
    from feeddrive.studies.positioning import run_positioning_study

    m = ref.with_values({"lumped.m_L": 1700.0})
    res = run_positioning_study(m, tmp_path / "pos", model="rigid", y_move=(0.0, 0.01), a_move_deg=(0.0, 2.0),
                                scenarios=("joint",), feedforwards=("poly_exact",), t_settle=0.02, t_pre=0.02,
                                figure=False)
    report = res.files["report.md"].read_text()
    assert "| design model | derived from the detailed data, with [lumped] overrides: m_L = 1700 (derived 1800" in report
    summary = json.loads(res.files["summary.json"].read_text())
    assert summary["summary"]["design_model"]["overrides"] == {"m_L": {"value": 1700.0, "derived": 1800.0}}
    ff = run_feedforward_study(m, tmp_path / "ff", samples=501, simulate=False)
    figures = json.loads(ff.files["json"].read_text())
    assert figures["design_model"]["overrides"] == {"m_L": {"value": 1700.0, "derived": 1800.0}}
    assert "m_L = 1700" in str(ff)


def test_c_N_y_outside_the_travel_is_refused_naming_file_and_key(ref):
    data = ref.to_dict()
    data["lumped"] = {"c_N_y": 0.9}
    with pytest.raises(MachineConfigError) as exc:
        machine_from_dict(data, source="m.toml")
    assert exc.value.key == "lumped.c_N_y" and str(exc.value).startswith("m.toml: lumped.c_N_y: ")
    assert "within y_axis.travel = [0, 0.8] m, got 0.9" in str(exc.value)
    data["lumped"] = {"c_N_y": 0.1}
    inside = machine_from_dict(data, source="m.toml")
    assert inside.lumped()["c_N"] == 2 * ref.y_axis.screw_stiffness_at(0.1)


def test_a_move_takes_c_N_in_the_middle_of_its_travel(ref):
    """simulation.moves.design_model_for_move: on the default move (Y 0 -> 0.1 m) the screw law
    departs from the middle's value by at most 3.4 %, from the start's by 6.0 %."""
    law = ref.y_axis.screw_stiffness_at
    assert design_model_for_move(ref, (0.0, 0.1))["c_N"] == 2 * law(0.05)
    ys = np.linspace(0.0, 0.1, 101)
    assert np.max(np.abs(law(ys) / law(0.05) - 1)) == pytest.approx(0.034, abs=5e-4)
    assert np.max(np.abs(law(ys) / law(0.0) - 1)) == pytest.approx(0.060, abs=5e-4)
