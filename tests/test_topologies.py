"""The drive topologies of the machine class, each a machine of its own: Y on one ball screw (at the
middle of the slide or on one guide column) or two (gantry), A with one motor, one motor per side
(gantry) or a main-sub pair per side.

What is checked for each topology, against something independent:

* the machine file's validation (a table left out, a topology outside the class named by its key);
* the rigid Exudyn machine's drive-train modes against the lumped model of its own detailed data
  (``Machine.derived_lumped``, hand-linearised in ``tests/test_mbs_rigid.py``) and, for the
  antiphase modes, against the closed form of one rotor on its mesh;
* the holding torques against the statics of the weight and the gravity torque;
* a short closed-loop move on the Exudyn machine and on its linearisation (the controller bank
  with or without gantry groups and main-sub pairs), with gains the tuner found for the topology:
  the axes reach their targets; two screws and two A ends without gantry groups move exactly as
  with them (a group supervises, it does not couple).

The shipped ``machines/single_drive.toml`` through every subcommand: ``tests/test_single_drive.py``.
"""
from __future__ import annotations

import copy
import math
import re

import numpy as np
import pytest

from feeddrive import MachineConfigError, load_machine, reference_machine_path
from feeddrive.config.machine import machine_from_dict
from feeddrive.config.checks import machine_findings, topology_findings
from feeddrive.mbs_models.assembly import ROTOR_CARRIER_MASS, build_machine
from feeddrive.mbs_models.linearize import modal_analysis
from feeddrive.config.pose import Pose

from test_mbs_rigid import in_phase, lumped_frequencies


def _reference_dict():
    return load_machine("reference").to_dict()


def _topology(name: str) -> dict:
    """The machine dict of a topology, built from the reference machine (the same parts)."""
    d = _reference_dict()
    drives = d["drives"]
    if name == "gantry_a_one_motor_per_side":        # Y1/Y2 and A left/right in gantry, no main-sub
        for n in ("A_left_sub", "A_right_sub"):
            del drives[n]
        d["main_sub"] = {}
        d["a_axis"]["backlash"] = 0.0                # nothing preloads the meshes: anti-backlash gears
    elif name == "two_y_one_a":                       # Y1/Y2 in gantry, one A motor at the left end
        for n in ("A_left_sub", "A_right_main", "A_right_sub"):
            del drives[n]
        d["gantry"] = {"Y": d["gantry"]["Y"]}
        d["main_sub"] = {}
        d["a_axis"]["backlash"] = 0.0
    elif name == "one_y_main_sub_left":               # one screw at the middle, a main-sub pair at the left end
        del drives["Y2"]
        drives["Y1"]["location"] = "centre"
        for n in ("A_right_main", "A_right_sub"):
            del drives[n]
        d["gantry"] = {}
        d["main_sub"] = {"A_left": d["main_sub"]["A_left"]}
    elif name == "one_y_on_a_column":                 # one screw on the left guide column, one A motor
        for n in ("Y2", "A_left_sub", "A_right_main", "A_right_sub"):
            del drives[n]
        d["gantry"], d["main_sub"] = {}, {}
        d["a_axis"]["backlash"] = 0.0
    elif name != "reference":
        raise KeyError(name)
    return d


TOPOLOGIES = ("gantry_a_one_motor_per_side", "two_y_one_a", "one_y_main_sub_left", "one_y_on_a_column")


def topology_machine(name: str, **values):
    m = load_machine("single_drive") if name == "single_drive" else machine_from_dict(_topology(name), name)
    return m.with_values(values) if values else m


# ------------------------------------------------------------------------ validation ---
def test_single_drive_file_has_no_coupling_tables():
    m = load_machine("single_drive")
    text = (reference_machine_path().parent / "single_drive.toml").read_text(encoding="utf-8")
    assert "[gantry" not in text and "[main_sub" not in text
    assert dict(m.gantry) == {} and dict(m.main_sub) == {}
    assert m.axis_drives("Y") == ("Y",) and m.drives["Y"].location == "centre"
    assert m.axis_drives("A") == ("A",) and m.drives["A"].location == "left"
    assert m.a_axis.backlash == 0.0                   # the anti-backlash gear (nothing else preloads the mesh)
    assert machine_findings(m) == []


def test_every_topology_loads_without_topology_warnings():
    # (the one-screw variants of the reference machine keep its Y motor: its holding torque and
    # reachable acceleration are warned about, not the topology)
    for name in TOPOLOGIES:
        assert topology_findings(topology_machine(name)) == [], name


@pytest.mark.parametrize("edit,key,match", [
    (lambda d: d["gantry"]["Y"].update(synchronized=[]), "gantry.Y.synchronized", r"leave out \[gantry\.Y\]"),
    (lambda d: d["drives"]["Y2"].update(location="left"), "drives.Y2.location", "is at 'left' like 'Y1'"),
    (lambda d: d["drives"]["Y2"].update(location="centre"), "drives.Y2.location", "'centre' is for a single screw"),
    (lambda d: d["drives"]["A_left_main"].update(location="centre"), "drives.A_left_main.location",
     "expected 'left' or 'right' for an A drive"),
    (lambda d: d["main_sub"].pop("A_left"), "drives.A_left_sub.location", "are no main-sub pair"),
    (lambda d: d["main_sub"]["A_left"].update(sub="A_right_sub"), "main_sub.A_left.sub", None),
    (lambda d: d["drives"]["A_left_sub"].update(location="right"), "main_sub.A_left.sub", "drives one gear wheel"),
    (lambda d: d["drives"].update(A_left_3=copy.deepcopy(d["drives"]["A_left_main"])), "drives.A_left_3.location",
     "at most two A motors"),
    (lambda d: d["drives"].update(Y3=copy.deepcopy(d["drives"]["Y1"]) | {"location": "centre"}),
     "drives.Y3.location", "one or two Y drives"),
])
def test_topologies_outside_the_class_are_named(edit, key, match):
    d = _reference_dict()
    edit(d)
    with pytest.raises(MachineConfigError) as err:
        machine_from_dict(d, "variant.toml")
    assert err.value.key == key, str(err.value)
    if match:
        assert re.search(match, err.value.problem), str(err.value)


def test_main_sub_pair_on_two_wheels_is_refused():
    d = _reference_dict()
    d["drives"]["A_left_sub"]["location"] = "right"
    d["drives"]["A_right_sub"]["location"] = "left"
    with pytest.raises(MachineConfigError, match=r"main_sub\.A_left\.sub: drive 'A_left_sub' is at 'right', its main "
                                                 r"'A_left_main' at 'left'"):
        machine_from_dict(d, "variant.toml")


def test_gantry_and_main_sub_tables_are_optional():
    d = _topology("one_y_on_a_column")
    for key in ("gantry", "main_sub"):
        d.pop(key)
    m = machine_from_dict(d, "no couplings")
    assert dict(m.gantry) == {} and dict(m.main_sub) == {}


def test_topology_warnings():
    ref = load_machine("reference")
    # one motor on a gear with backlash: nothing preloads the mesh
    d = _topology("two_y_one_a")
    d["a_axis"]["backlash"] = 1e-4
    found = [f.key for f in machine_findings(machine_from_dict(d, "x"))]
    assert found == ["a_axis.backlash"]
    # a main-sub pair without tension: likewise, per side
    found = [str(f) for f in machine_findings(ref.with_values({"main_sub.A_right.tension_torque": 0.0}))]
    assert len(found) == 1 and "right gear" in found[0] and "A_right_main/A_right_sub" in found[0]
    # two position-controlled Y drives without a gantry group: no synchronism supervision
    d = _reference_dict()
    d["gantry"] = {"A": d["gantry"]["A"]}
    found = [str(f) for f in machine_findings(machine_from_dict(d, "x"))]
    assert found == ["gantry: axis Y has the position-controlled drives Y1, Y2 but no gantry group with them all: "
                     "nothing supervises their synchronism"]


# -------------------------------------------------------------------------- mechanics ---
def _stiff(m):
    # guide shoes 300x stiffer: the drive trains separate from the guide and pitch modes (above
    # 800 Hz; the lumped model has rigid guides, see tests/test_mbs_rigid.py); 1000x, as there,
    # leaves the static solve of the one-screw slide with its penalty locks ill-conditioned
    return m.with_values({"y_axis.guide_stiffness": m.y_axis.guide_stiffness * 300.0,
                          "y_axis.guide_coulomb": 0.0, "a_axis.bearing_coulomb": 0.0})


@pytest.mark.parametrize("name", ("single_drive",) + TOPOLOGIES)
def test_drive_train_modes_equal_the_lumped_model_of_the_topology(name):
    m = _stiff(topology_machine(name))
    a_deg = 90.0
    modes = modal_analysis(build_machine(m, Pose(y=0.0, a_deg=a_deg), model="rigid", backlash=False))
    f_Y, f_A = lumped_frequencies(m.derived_lumped(0.0), math.radians(a_deg))
    # 0.5 %: the same parameters; the rotor carriers (0.1 kg each), the stiff but finite guides
    # and the slide's rotations differ (tests/test_mbs_rigid.py). A screw on one guide column
    # pulls 1 m off the slide's centre: the slide's rotation about z in the guides (k_g h^2 / 2)
    # adds a compliance of (1 m)^2 / (k_g h^2 / 2) = 1 % of the screw's in series, -0.5 % in f_Y
    rel_y = 1e-2 if name == "one_y_on_a_column" else 5e-3
    assert in_phase(modes, "Y drive train, in phase", "screws") == pytest.approx(f_Y, rel=rel_y)
    assert in_phase(modes, "A drive train, in phase", "meshes") == pytest.approx(f_A, rel=5e-3)
    J_rotor = m.a_axis.gear_ratio ** 2 * m.drives[m.axis_drives("A")[0]].motor.inertia
    k_per_side = m.a_axis.gear_stiffness
    torsion = modes.find("A drive train, left/right antiphase (torsion)")
    main_sub = modes.find("A drive train, main/sub antiphase") + modes.find("A drive train, main/sub antiphase (left)")
    if name == "gantry_a_one_motor_per_side":
        # the rigid bridge stands still while the two rotors turn against it, each on its mesh
        assert len(torsion) == 1 and not main_sub
        assert modes.frequencies_hz[torsion[0]] == pytest.approx(math.sqrt(k_per_side / J_rotor) / (2 * math.pi),
                                                                  rel=1e-3)
    elif name == "one_y_main_sub_left":
        # main against sub on one wheel: one rotor on half the side's mesh stiffness
        assert len(main_sub) == 1 and not torsion
        assert modes.frequencies_hz[main_sub[0]] == pytest.approx(
            math.sqrt(0.5 * k_per_side / J_rotor) / (2 * math.pi), rel=1e-3)
    else:
        assert not torsion and not main_sub
    n_y = len(m.axis_drives("Y"))
    assert len(modes.find("Y drive train, antiphase (canting)")) == (1 if n_y == 2 else 0)
    assert len(modes.find("Y drive train, in phase")) == 1


@pytest.mark.parametrize("name", ("single_drive", "one_y_main_sub_left", "one_y_on_a_column"))
def test_holding_torques_carry_the_weight_and_the_gravity_torque(name):
    m = topology_machine(name)
    a = math.radians(30.0)
    model = build_machine(m, Pose.from_radians(0.2, a), model="rigid")
    tq = dict(zip(model.drives, model.holding_torques))
    k = m.y_axis.pitch / (2 * math.pi)
    n_rotors = len(m.axis_drives("A"))
    weight = (m.slide.mass + m.bridge.mass + n_rotors * ROTOR_CARRIER_MASS) * m.environment.gravity
    (y_drive,) = m.axis_drives("Y")
    # the one screw carries the weight less the counterbalance (1e-6: the static solve's tolerance)
    assert tq[y_drive] == pytest.approx((weight - m.y_axis.weight_compensation) * k, rel=1e-6)
    # the A motors of the one driven side hold the gravity torque m_L g e cos A of the bridge;
    # 0.05 N m load side: the slide's pitch under the eccentric load moves the lever arm slightly
    # (tests/test_mbs_rigid.py)
    g_A = m.bridge.mass * m.environment.gravity * m.bridge.eccentricity * math.cos(a)
    total = sum(tq[n] for n in m.axis_drives("A"))
    # with a main-sub pair the tension is established at rest: main +M_p, sub -M_p cancel in the sum
    assert total * m.a_axis.gear_ratio == pytest.approx(g_A, abs=0.05)


def test_single_screw_at_the_middle_does_not_cant_the_slide():
    # slide, bridge and load are symmetric in x and the bearings carry the bridge half each at
    # A = 90 deg: a screw at x = 0 lifts both guide columns equally, but for the one A rotor
    # carrier (ROTOR_CARRIER_MASS at the left bearing, x_b = -0.825 m), whose weight turns the
    # slide about z against the guide shoes' rotational stiffness, k_g h^2 / 4 per column; a
    # screw on one guide column cants it by microns
    for name in ("single_drive", "one_y_on_a_column"):
        m = topology_machine(name)
        model = build_machine(m, Pose(y=0.3, a_deg=90.0), model="rigid")
        sv = model.sensor_values()
        d = sv["column:right"] - sv["column:left"]          # m, over the column distance
        if name == "single_drive":
            x_b = m.structure.bridge.journal_centre_x
            k_rz = 2 * 0.25 * m.y_axis.guide_stiffness * m.y_axis.guide_shoe_spacing ** 2
            theta = ROTOR_CARRIER_MASS * m.environment.gravity * x_b / k_rz
            # 5 %: the guide shoes' x stiffness and the screw's pitch moment add a little
            assert d == pytest.approx(m.slide.screw_distance * theta, rel=0.05), d
        else:
            assert abs(d) > 1e-6, d                      # 4.4 kN on the left column
        assert sv[f"scale:{m.axis_drives('Y')[0]}"] == pytest.approx(0.3, abs=1e-12)   # at rest at the pose


_TUNED = {}


def tuned_topology(name: str):
    """The topology with its own gains: the pose-robust tuner (rigid model) at the pose of the
    move below; the reference machine's gains are tuned for four A motors and two Y screws."""
    from feeddrive.studies.tune import tune_machine

    if name not in _TUNED:
        _TUNED[name] = tune_machine(topology_machine(name), poses=(Pose(y=0.1, a_deg=10.0),), model="rigid")
    return _TUNED[name]


@pytest.mark.parametrize("name", TOPOLOGIES)
def test_tuned_topology_meets_the_margins(name):
    mt = tuned_topology(name)
    for axis, r in mt.results.items():
        for e in r.after:       # the tuner's own evaluation: along every symmetry mode of the axis
            assert e.phase_margin_deg >= 45.0 - 1e-9 and e.gain_margin_db >= 6.0 - 1e-9, (axis, e)
            assert e.peak_db <= 3.0 + 1e-9, (axis, e)
    m = mt.tuned
    # the tuned gains are common to the drives of an axis (gantry members and main-sub pairs alike)
    for axis in ("Y", "A"):
        assert len({m.drives[n].control.K_pn for n in m.axis_drives(axis)}) == 1


@pytest.mark.parametrize("name,engine", [(n, "exudyn") for n in TOPOLOGIES] + [("two_y_one_a", "lti"),
                                                                              ("one_y_main_sub_left", "lti")])
def test_a_short_move_reaches_its_targets(name, engine):
    from feeddrive.simulation.simulation import Simulation

    m = tuned_topology(name).tuned
    sim = Simulation(m, Pose(y=0.1, a_deg=10.0), model="rigid", engine=engine)
    res = sim.move(y=(0.1, 0.11), a_deg=(10.0, 12.0), feedforward="poly_exact", t_settle=0.1, t_pre=0.02)
    for axis, target, tol in (("Y", 0.11, 1e-6), ("A", math.radians(12.0), math.radians(1.0 / 3600.0))):
        t, x = res.position(axis)
        # 0.1 s after the end of the move the axis stands at its target within the default
        # positioning band (1 um, 1 arcsec): the loops are stable and the feedforward's design
        # model (the topology's lumped model) fits
        assert x[-1] == pytest.approx(target, abs=tol), (axis, x[-1] - target)
        assert res.metrics()[axis]["settling_time"] < 0.1, (axis, res.metrics()[axis])


def test_gantry_groups_only_supervise():
    """Two screws and both A ends without gantry groups: the same drives follow the same setpoints
    (a gantry group supervises their synchronism, it does not couple them), so a move is the
    reference machine's to the last digit; ``check`` warns that nothing supervises them."""
    from feeddrive.simulation.simulation import Simulation

    d = _reference_dict()
    d["gantry"] = {}
    free = machine_from_dict(d, "no gantry")
    assert [f.key for f in topology_findings(free)] == ["gantry", "gantry"]
    kw = dict(y=(0.1, 0.11), a_deg=(10.0, 12.0), feedforward="poly_exact", t_settle=0.05, t_pre=0.02)
    pose = Pose(y=0.1, a_deg=10.0)
    with_g = Simulation(load_machine("reference"), pose, model="rigid", engine="lti").move(**kw)
    without = Simulation(free, pose, model="rigid", engine="lti").move(**kw)
    for axis in ("Y", "A"):
        np.testing.assert_array_equal(with_g.following_error(axis).value, without.following_error(axis).value)
