"""Rigid machine model: lumped resonances, statics, canting, energy, FRF, equilibrium, sensors."""
import math

import exudyn as exu
import numpy as np
import pytest

from feeddrive import load_machine, reference_machine_path
from feeddrive.flatness.lumped_linear import lumped_linearization
from feeddrive.mbs_models.assembly import ROTOR_CARRIER_MASS, build_machine
from feeddrive.mbs_models.equilibrium import solve_equilibrium
from feeddrive.mbs_models.linearize import linearize, modal_analysis
from feeddrive.config.pose import Pose
from feeddrive.mbs_models.rigid_bodies import (blocks_mass_properties, bridge_structure_properties, combine,
                                               workpiece_properties)
from feeddrive.mbs_models.fem_mesh import Block
from feeddrive.simulation.exudyn_engine import simulate


@pytest.fixture(scope="module")
def machine():
    """The reference machine without its Coulomb friction: the energy balance without damping, the free acceleration and
    the linearisation's references have none."""
    return load_machine(reference_machine_path()).with_values({"y_axis.guide_coulomb": 0.0,
                                                                "a_axis.bearing_coulomb": 0.0})


@pytest.fixture(scope="module")
def stiff_guides(machine):
    # The lumped model (docs/lumped_model.md) has a rigid guiding system; with the reference guide
    # shoes (2e9 N/m) the slide's pitch mode (~134 Hz) couples with the in-phase Y mode (129 vs
    # 124 Hz). Guide shoes 1000x stiffer move the guide/pitch modes above 1.6 kHz, so the drive
    # trains separate (the coupling then shifts them by ~(124/1600)^2 * coupling < 0.05 %).
    return machine.with_values({"y_axis.guide_stiffness": machine.y_axis.guide_stiffness * 1e3})


def lumped_frequencies(p, phi_L):
    """The lumped model's screw and gear resonances (Hz) at rest at phi_L, from the one lumped
    linearisation (feeddrive.flatness.lumped_linear): the Exudyn machine is the independent side."""
    modes = lumped_linearization(p, phi_L).modes()
    return modes["f_Y_hz"], modes["f_A_hz"]


def in_phase(modes, label, group):
    idx = modes.find(label)
    assert idx, f"no mode labelled {label!r}: {list(zip(modes.frequencies_hz, modes.labels))}"
    return modes.frequencies_hz[max(idx, key=lambda i: modes.energy[i][group])]


@pytest.mark.parametrize("y,a_deg", [(0.0, 0.0), (0.0, 90.0), (0.0, 180.0), (0.4, 90.0), (0.8, 0.0)])
def test_drive_train_resonances_equal_lumped_model(stiff_guides, y, a_deg):
    model = build_machine(stiff_guides, Pose(y=y, a_deg=a_deg), model="rigid")
    modes = modal_analysis(model)
    f_Y, f_A = lumped_frequencies(stiff_guides.derived_lumped(y), math.radians(a_deg))
    # 0.5 %: the machine has the same parameters; what differs is the 0.4 kg of rotor carriers
    # (0.007 %), the finite guide stiffness (< 0.05 %) and the slide/bridge rotations
    assert in_phase(modes, "Y drive train, in phase", "screws") == pytest.approx(f_Y, rel=5e-3)
    assert in_phase(modes, "A drive train, in phase", "meshes") == pytest.approx(f_A, rel=5e-3)
    # the screws at the pose (lumped, motors free): 137.8 / 137.5 Hz at Y = 0 (A = 0 / 90 deg),
    # 128.4 / 128.1 Hz at mid-travel (docs/reference_machine.md), 135.5 Hz at Y = 0.8 m; A 102.5 Hz
    assert f_Y == pytest.approx({0.0: 137.6, 0.4: 128.2, 0.8: 135.5}[y], abs=1.0)
    assert f_A == pytest.approx(103.0, abs=1.0)
    # two rigid-body modes (motors free: Y and A turn as a whole), the rest is elastic
    assert sum(1 for f in modes.frequencies_hz if f < 1.0) == 2
    assert modes.labels[:2] == ["rigid body", "rigid body"]


def test_main_sub_and_torsion_modes_follow_from_one_mesh(machine):
    # main vs sub on one gear wheel (bridge at rest): one rotor i_G^2 J_M on one mesh c/2
    model = build_machine(machine, Pose(y=0.0, a_deg=45.0))
    modes = modal_analysis(model)
    J = machine.a_axis.gear_ratio ** 2 * machine.drives["A_left_main"].motor.inertia
    f_ms = math.sqrt(0.5 * machine.a_axis.gear_stiffness / J) / (2 * math.pi)
    # with the bridge rigid the left/right torsion of the motors is the same rotor on the same mesh:
    # the three antiphase modes are one threefold eigenvalue, every one of them at f_ms; its basis
    # is the one the sides distinguish (closed form, bridge at rest, rotors r = mesh twists):
    # r = (1, -1, 0, 0) main against sub on the left, (0, 0, 1, -1) on the right, (1, 1, -1, -1)
    # the left against the right side (order: left main, left sub, right main, right sub)
    expect = {"A drive train, main/sub antiphase (left)": [1, -1, 0, 0],
              "A drive train, left/right antiphase (torsion)": [1, 1, -1, -1],
              "A drive train, main/sub antiphase (right)": [0, 0, 1, -1]}
    names = [f"mesh:{d}" for d in ("A_left_main", "A_left_sub", "A_right_main", "A_right_sub")]
    for label, r in expect.items():
        (i,) = modes.find(label)
        assert modes.frequencies_hz[i] == pytest.approx(f_ms, rel=1e-3)
        d = np.array([modes.deflections[i][n] for n in names])
        r = np.asarray(r, float)
        # 1e-8: the twists off the closed form are ~1e-9 of the largest (measured at A = 45 and
        # 200 deg; the linearisation's central differences split the eigenvalue by ~3e-9 too)
        assert abs(d @ r) ** 2 / ((d @ d) * (r @ r)) == pytest.approx(1.0, abs=1e-8), (label, d)


def test_static_equilibrium_holding_torques(machine):
    for a_deg in (0.0, 60.0, 90.0, 200.0):
        a = math.radians(a_deg)
        model = build_machine(machine, Pose.from_radians(0.25, a))
        k = machine.y_axis.pitch / (2 * math.pi)
        weight = (machine.slide.mass + machine.bridge.mass + 4 * ROTOR_CARRIER_MASS) * machine.environment.gravity
        weight -= machine.y_axis.weight_compensation  # the counterbalance carries its share
        tq = dict(zip(model.drives, model.holding_torques))
        # vertical balance: the two screws carry the weight less the counterbalance, half each
        assert tq["Y1"] + tq["Y2"] == pytest.approx(weight * k, rel=1e-6)
        assert tq["Y1"] == pytest.approx(tq["Y2"], rel=1e-6)
        # A: gravity torque m_L g e cos(A) of the eccentric bridge, a quarter per motor, / i_G
        gA = machine.bridge.mass * machine.environment.gravity * machine.bridge.eccentricity * math.cos(a)
        total = sum(tq[n] for n in model.drives if n.startswith("A"))
        # abs tolerance 1e-4 N m (motor side; 0.05 N m load side): the slide's pitch under the
        # eccentric loads (~3e-5 rad) changes the lever arms slightly
        assert total * machine.a_axis.gear_ratio == pytest.approx(gA, abs=0.05)
        # the held state is an equilibrium with the motors free and driven by the holding torques:
        # over 20 ms nothing moves by more than 0.1 um / 0.1 urad (the static solve's tolerance is
        # 1e-8 of the load residual, ~1e-4 N; free motors let such a residual accelerate the axes)
        res = simulate(model, 0.02, torques="holding")
        for name in ("scale:Y1", "scale:Y2", "encoder:left", "motor_angle:A_right_sub"):
            scale = 1.0 / machine.a_axis.gear_ratio if name.startswith("motor_angle") else 1.0
            assert np.ptp(res[name]) * scale < 1e-7, (a_deg, name)
        # without them the axes fall / turn (the test above can fail): the weight less the
        # counterbalance, 4.4 kN, drops the slide by 0.17 mm in 20 ms
        free = simulate(model, 0.02, torques=np.zeros(6))
        assert np.ptp(free["scale:Y1"]) > 1e-4


def test_sensors_read_the_pose(machine):
    pose = Pose(y=0.3, a_deg=120.0)
    model = build_machine(machine, pose, gravity=False)
    v = model.sensor_values()
    assert v["scale:Y1"] == pytest.approx(0.3, abs=1e-12)
    # 1e-10 rad: without gravity the main-sub tension still loads every mesh (1.3e-4 rad each), and
    # the static solver's tolerance leaves up to 2.5e-11 rad of it in the bridge angle (measured)
    assert v["encoder:left"] == pytest.approx(pose.a, abs=1e-10)
    # the main motor leads its bridge side by its mesh's twist under the tension, M_p i_G / (c_G / 2)
    # load side, plus half the dead band (the mesh seated on its loaded flank)
    aa = machine.a_axis
    lead = machine.main_sub["A_left"].tension_torque * aa.gear_ratio / (0.5 * aa.gear_stiffness) + 0.5 * aa.backlash
    assert v["motor_angle:A_left_main"] == pytest.approx(aa.gear_ratio * (pose.a + lead), abs=1e-9)
    assert v["motor_angle:Y2"] == pytest.approx(0.3 * 2 * math.pi / machine.y_axis.pitch, abs=1e-9)
    # the workpiece centre point: clamping face centre at bridge height/2 along the face normal
    # (1e-6 m: the clamp interface patch is 1 um thick, its centre 0.5 um inside the face)
    h = machine.structure.bridge.height / 2
    assert v["wcp:y"] == pytest.approx(0.3 + h * math.sin(pose.a), abs=1e-6)
    assert v["wcp:z"] == pytest.approx(-h * math.cos(pose.a), abs=1e-6)
    assert v["tcp_wcp:y"] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("spacing", [None, 0.8])
def test_canting_from_position_offset_matches_statics(machine, spacing):
    if spacing is not None:  # guide shoes twice as far apart: 4x the pitch stiffness
        machine = machine.with_values({"y_axis.guide_shoe_spacing": spacing})
    delta = 20e-6  # m, Y1 held 20 um higher than Y2
    model = build_machine(machine, Pose(y=0.1, a_deg=0.0), gravity=False, equilibrium=False)
    solve_equilibrium(model, motor_offsets={"Y1": delta})
    v = model.sensor_values()
    k = machine.y_axis.pitch / (2 * math.pi)
    # independent planar statics of the slide + bridge (rigid, u = [u_x, u_y, theta_z] at the slide
    # frame origin); screws at the nut points (x_i, y_c) in y, guide shoes at the same points: k_g in
    # x and k_g h^2/4 about z per column. Motor positions as held (read from the encoders).
    ys = machine.y_axis
    d = machine.slide.screw_distance / 2
    s = machine.structure.slide
    y_c = -s.axis_height - s.beam_height / 2
    K = np.zeros((3, 3))
    f = np.zeros(3)
    for name, x in (("Y1", -d), ("Y2", d)):
        a = np.array([0.0, 1.0, x])
        b = np.array([1.0, 0.0, -y_c])
        K += ys.screw_stiffness_at(0.1) * np.outer(a, a) + ys.guide_stiffness * np.outer(b, b)
        K[2, 2] += ys.guide_stiffness * ys.guide_shoe_spacing ** 2 / 4
        f += ys.screw_stiffness_at(0.1) * (v[f"motor_angle:{name}"] * k - 0.1) * a
    theta = np.linalg.solve(K, f)[2]
    # the canting sensor: (y_right - y_left) / screw distance at the linear scales
    canting = (v["scale:Y2"] - v["scale:Y1"]) / machine.slide.screw_distance
    assert theta < 0  # Y1 (left, -x) higher: rotation about -z
    # 1e-4 relative: small-rotation statics vs the exact geometry (theta ~ 1e-5 rad)
    assert canting == pytest.approx(theta, rel=1e-4)
    assert abs(theta) > 0.2 * delta / machine.slide.screw_distance  # a real, not a vanishing, effect


def test_energy_conserved_without_damping_gravity_control(machine):
    from feeddrive.mbs_models.energy import mechanical_energy

    model = build_machine(machine, Pose(y=0.0, a_deg=30.0), gravity=False, damping=False, backlash=False)
    # kick: Y1 motor and the left main rotor moving, everything else at rest
    sd = model.mbs.systemData
    v = np.array(sd.GetODE2Coordinates_t(exu.ConfigurationType.Initial))
    v[model.mbs.GetNodeODE2Index(model.drives["Y1"].node)] = 0.01
    v[model.mbs.GetNodeODE2Index(model.drives["A_left_main"].node) + 3] = 0.02
    sd.SetODE2Coordinates_t(v, exu.ConfigurationType.Initial)
    energies = []
    simulate(model, 0.5, spectral_radius=1.0, monitor=lambda m, t: energies.append(mechanical_energy(m)),
             monitor_every=200, solver="default")  # Newton tolerance 1e-8
    energies.append(mechanical_energy(model))
    E = np.array([e["total"] for e in energies])
    kinetic = np.array([e["kinetic"] for e in energies])
    assert E[0] > 0
    # trapezoidal limit of generalized-alpha conserves the energy of a linear system; the
    # remaining drift comes from the geometric nonlinearity and the Newton tolerance (1e-8);
    # measured 9e-8 of the initial energy over 0.5 s: bound 1e-6
    assert np.max(np.abs(E - E[0])) < 1e-6 * E[0]
    # and it is a real exchange, not a frozen state: kinetic and strain energy trade places
    assert len(E) > 20 and np.ptp(kinetic) > 0.3 * E[0]


def test_frf_low_frequency_is_the_rigid_y_axis(machine):
    model = build_machine(machine, Pose(y=0.0, a_deg=90.0))
    lin = linearize(model)
    k = machine.y_axis.pitch / (2 * math.pi)
    J_eq = sum(machine.drives[n].motor.inertia for n in ("Y1", "Y2")) + \
        (machine.slide.mass + machine.bridge.mass + 4 * ROTOR_CARRIER_MASS) * k * k
    f = 0.5
    H = lin.frf([f], inputs=["Y1", "Y2"], outputs=["motor_speed:Y1"])[0, 0]
    # both Y torques 1 N m: motor speed = 2 / (j w J_eq + d_y k^2) for the rigid Y axis with the
    # viscous guide friction d_y; the elastic modes (above 30 Hz) add ~(f / 30)^2 ~ 3e-4 at 0.5 Hz
    w = 2 * math.pi * f
    expected = 2.0 / (1j * w * J_eq + machine.y_axis.guide_friction * k * k)
    assert abs((H[0] + H[1]) / expected - 1.0) < 2e-3


@pytest.mark.parametrize("a_deg", [90.0, 270.0])
def test_frf_low_frequency_is_the_rigid_a_axis_with_gravity_pendulum(machine, a_deg):
    model = build_machine(machine, Pose(y=0.0, a_deg=a_deg))
    lin = linearize(model)
    a = machine.a_axis
    b = machine.bridge
    # all four A motors 1 N m; rigid A axis, motor side: J = sum J_M + (J_L + m e^2) / i_G^2,
    # d = d_L / i_G^2, gravity stiffness k = -m g e sin(A) / i_G^2 (inverted pendulum at 90 deg)
    J = sum(machine.drives[n].motor.inertia for n in machine.axis_drives("A")) + \
        (b.inertia + b.mass * b.eccentricity ** 2) / a.gear_ratio ** 2
    d = a.bearing_friction / a.gear_ratio ** 2
    kg = -b.mass * machine.environment.gravity * b.eccentricity * math.sin(math.radians(a_deg)) / a.gear_ratio ** 2
    f = 0.5
    w = 2 * math.pi * f
    H = lin.frf([f], inputs=list(machine.axis_drives("A")), outputs=["motor_speed:A_left_main"])[0, 0].sum()
    expected = 4j * w / (-w * w * J + 1j * w * d + kg)
    # 1e-3: the elastic modes (above 30 Hz) contribute ~(0.5/30)^2; the gravity term is 15 % here
    assert abs(H / expected - 1.0) < 1e-3
    # the pendulum: sqrt(|k| / J) -- unstable (lambda < 0) with the centre of mass on top
    modes = modal_analysis(model, lin)
    i = int(np.argmin(np.abs(np.abs(modes.eigenvalues) - abs(kg) / J)))
    assert modes.frequencies_hz[i] == pytest.approx(math.sqrt(abs(kg) / J) / (2 * math.pi), rel=1e-3)
    assert np.sign(modes.eigenvalues[i]) == np.sign(kg)


def test_encoder_speed_is_the_derivative_of_the_encoder_angle(machine):
    lin = linearize(build_machine(machine, Pose(y=0.1, a_deg=40.0)))
    for name in machine.drives:
        ia, iv = lin.output_index(f"motor_angle:{name}"), lin.output_index(f"motor_speed:{name}")
        scale = np.abs(lin.C_q[ia]).max()
        assert scale > 1.0
        # same row: the speed reads d/dt of the angle (1e-6 relative: central differences)
        assert np.abs(lin.C_v[iv] - lin.C_q[ia]).max() < 1e-6 * scale
        assert np.abs(lin.C_q[iv]).max() == 0.0 and np.abs(lin.C_v[ia]).max() == 0.0


def test_free_y_axis_accelerates_as_statics_of_inertia_predict(machine):
    model = build_machine(machine, Pose(y=0.0, a_deg=0.0), gravity=False)
    res = simulate(model, 0.05, torques=[1.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    k = machine.y_axis.pitch / (2 * math.pi)
    J_eq = 0.024 + (machine.slide.mass + machine.bridge.mass + 4 * ROTOR_CARRIER_MASS) * k * k
    slope = np.polyfit(res.t, res["motor_speed:Y1"], 1)[0]
    # least-squares slope over 50 ms, the screw resonance (124 Hz) superposed: 2 %
    assert slope == pytest.approx(2.0 / J_eq, rel=2e-2)


def test_workpiece_completes_bridge_mass_properties(machine):
    s = bridge_structure_properties(machine.structure.bridge, machine.structure.material)
    w = workpiece_properties(machine.bridge, s)
    tot = combine(s, w)
    assert tot.mass == pytest.approx(machine.bridge.mass, rel=1e-12)
    assert np.allclose(tot.com, [0.0, machine.bridge.eccentricity, 0.0], atol=1e-12)
    assert tot.inertia[0, 0] == pytest.approx(machine.bridge.inertia, rel=1e-12)


def test_union_of_overlapping_blocks_counts_overlap_once():
    a = Block((0, 0, 0), (2, 1, 1))
    b = Block((1, 0, 0), (3, 1, 1))  # overlaps a in [1, 2]
    p = blocks_mass_properties([a, b], density=2.0)
    assert p.mass == pytest.approx(6.0)
    assert p.com[0] == pytest.approx(1.5)
    assert p.inertia[0, 0] == pytest.approx(6.0 * (1 + 1) / 12)
    assert p.inertia[1, 1] == pytest.approx(6.0 * (9 + 1) / 12)


def test_canting_and_torsion_outputs_of_the_linear_model(machine):
    model = build_machine(machine, Pose(y=0.0, a_deg=90.0))
    lin = linearize(model)
    f = [5.0]
    # canting from an antisymmetric Y torque pair, none from a symmetric one (the machine is symmetric in x)
    anti = lin.frf(f, inputs=["Y1", "Y2"], outputs=["canting"])[0, 0]
    assert abs(anti[0] - anti[1]) > 1e3 * abs(anti[0] + anti[1])
    # a rigid bridge cannot twist: both encoders sit on one body (the flexible test checks torsion)
    i = lin.output_index("torsion")
    assert np.abs(lin.C_q[i]).max() < 1e-9 and np.abs(lin.C_q[lin.output_index("encoder:left")]).max() > 0.1


def test_the_inverted_gravity_pendulum_is_reported_unstable(machine, capsys):
    """Motors free, the bridge's centre of mass above the A axis (A = 90 deg) is an inverted
    pendulum: lambda = -m_L g e / J_A with J_A = J_L + m_L e^2 + i_G^2 J_MA (the A axis' inertia
    with its motors; at A = 90 deg it does not couple with the Y rigid-body motion, cos A = 0),
    measured within 1e-4 (the rotor carriers); at A = 270 deg the same pendulum hangs, stable.
    ``feeddrive modes`` marks the divergent one, in its text and its JSON, and only that one."""
    import json

    from feeddrive.cli.main import main

    p = machine.derived_lumped(0.3)
    lam = -p["m_L"] * p["g"] * p["e"] / (p["J_L"] + p["m_L"] * p["e"] ** 2 + p["i_G"] ** 2 * p["J_MA"])
    up, down = (modal_analysis(build_machine(machine, Pose(y=0.3, a_deg=a), model="rigid")) for a in (90.0, 270.0))
    assert up.eigenvalues[1] == pytest.approx(lam, rel=1e-4) and down.eigenvalues[1] == pytest.approx(-lam, rel=1e-4)
    assert up.unstable == [False, True] + [False] * (len(up.unstable) - 2)
    assert not any(down.unstable)
    assert main(["modes", "--pose", "Y=0.3,A=90", "--max-frequency", "50"]) == 0
    lines = capsys.readouterr().out.splitlines()[1:]
    assert ["unstable" in ln for ln in lines] == [False, True] + [False] * (len(lines) - 2)
    assert main(["modes", "--pose", "Y=0.3,A=270", "--json", "--max-frequency", "50"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["unstable"] == [False] * len(data["frequencies_hz"])
