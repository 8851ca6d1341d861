"""Machine model drives: gear backlash and tension, controller coupling, errors, CLI, solution files."""
import json
import math
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from feeddrive import load_machine, reference_machine_path
from feeddrive.mbs_models.assembly import build_machine
from feeddrive.mbs_models.machine_model import ModelAssemblyError
from feeddrive.mbs_models.backlash import dead_band_torque
from feeddrive.config.pose import Pose, PoseError
from feeddrive.simulation.exudyn_engine import SimulationError, simulate


@pytest.fixture(scope="module")
def machine():
    return load_machine(reference_machine_path())


def _a_torques(machine, model, tension, amplitude, f_hz=10.0, t_ramp=0.05, t_start=0.1):
    """Motor torques: main +M_p, sub -M_p (ramped), plus a sine on every A motor after t_start."""
    names = list(model.drives)
    sign = np.zeros(len(names))
    for pair in machine.main_sub.values():
        sign[names.index(pair.main)] = 1.0
        sign[names.index(pair.sub)] = -1.0
    a_mask = np.array([model.drives[n].axis == "A" for n in names], float)

    def torques(t):
        ramp = min(t / t_ramp, 1.0)
        drive = amplitude * math.sin(2 * math.pi * f_hz * (t - t_start)) if t > t_start else 0.0
        return tension * ramp * sign + drive * a_mask
    return torques


def _lost_motion(machine, tension):
    # the model at rest without tension (``tension_start = "ramp"``): the torques bring it in
    machine = machine.with_values({f"main_sub.{p}.tension_start": "ramp" for p in machine.main_sub})
    model = build_machine(machine, Pose(y=0.0, a_deg=90.0), gravity=False)
    res = simulate(model, 0.3, torques=_a_torques(machine, model, tension, amplitude=0.5))
    sel = res.t > 0.15
    return {n: res[f"mesh:{n}"][sel] for n in model.drives if model.drives[n].axis == "A"}


def test_backlash_without_tension_shows_the_dead_band(machine):
    b = machine.a_axis.backlash
    meshes = _lost_motion(machine, tension=0.0)
    for name, d in meshes.items():
        # the drive torque reverses: each mesh goes from flank to flank, through the whole dead band
        assert d.max() > 0.5 * b and d.min() < -0.5 * b, name
        assert np.ptp(d) > b
        # and spends time without contact
        assert np.mean(np.abs(d) < 0.5 * b) > 0.05


def test_tension_above_the_load_torque_closes_the_dead_band(machine):
    b = machine.a_axis.backlash
    M_p = machine.main_sub["A_left"].tension_torque
    assert M_p > 0.5  # the tension is above the 0.5 N m drive torque per motor
    meshes = _lost_motion(machine, tension=M_p)
    for name, d in meshes.items():
        # each mesh stays on one flank, in contact: |d| > b/2 all the time, one sign
        assert np.all(np.abs(d) > 0.5 * b), name
        assert np.all(np.sign(d) == np.sign(d[0])), name
        # elastic motion only: 0.5 N m * i_G = 60 N m per mesh of 1.25e7 N m/rad ~ 1e-5 rad << b
        assert np.ptp(d) < 0.3 * b, name


def test_dead_band_law():
    assert dead_band_torque(0.0, 1.0, 100.0, 2.0, 0.05) == 0.0
    assert dead_band_torque(0.06, 1.0, 100.0, 2.0, 0.05) == pytest.approx(100.0 * 0.01 + 2.0)
    assert dead_band_torque(-0.07, -1.0, 100.0, 2.0, 0.05) == pytest.approx(-100.0 * 0.02 - 2.0)


def test_symbolic_dead_band_equals_reference_law(machine):
    model = build_machine(machine, Pose(), gravity=False, equilibrium=False)
    fn = model.dead_band.function
    h = model.dead_band.half
    assert h == pytest.approx(0.5 * machine.a_axis.backlash)
    for d in (-3 * h, -1.5 * h, -0.5 * h, 0.0, 0.7 * h, 2.5 * h):
        got = fn.Evaluate(model.mbs, 0.0, 0, d, 0.3, 1.25e7, 1.0e3, 0.0)
        assert got == pytest.approx(dead_band_torque(d, 0.3, 1.25e7, 1.0e3, h), abs=1e-9)


# ---------------------------------------------------------------------- controller coupling ---
def test_controller_bank_holds_the_pose_with_the_holding_torques(machine):
    from feeddrive.control.bank import ControllerBank

    # motors held at their nominal pose positions (not at rest): the scales start sagged. Without
    # the Coulomb friction: with it the sagged slide starts stuck on the guides' pre-sliding
    # bristles (240 MN/m), which the position loops pull against (2.29 of the 4.50 um left at
    # 40 ms, measured); the claim here is the bank's coupling with the holding torques
    machine = machine.without_coulomb_friction()
    model = build_machine(machine, Pose(y=0.0, a_deg=0.0), at_rest=False)
    bank = ControllerBank.from_machine(machine, t_end=0.05,
                                       initial_torque=dict(zip(model.drives, model.holding_torques)))
    res = simulate(model, 0.04, controller=bank)
    # one bank call per current cycle, at t = k * cycle, starting at 0
    assert res.torque_t[0] == 0.0
    assert np.allclose(np.diff(res.torque_t), machine.sampling.current_cycle)
    assert bank.n_calls == res.steps
    # the setpoint is the pose (0, 0); the equilibrium sags 4.5 um (screws; the counterbalance
    # carries 85 % of the weight) and twists 149 urad (each main's mesh, the sub is not held: the
    # main's 15.5 N m, its gravity share and the established tension, x i_G / (c_G / 2)):
    # the position loops (K_v = 29 1/s, ~35 ms) pull the axes back towards it without overshoot
    aa = machine.a_axis
    twist = model.holding_torques[list(model.drives).index("A_left_main")] * aa.gear_ratio / (0.5 * aa.gear_stiffness)
    for name, x0 in (("scale:Y1", 2e-6), ("scale:Y2", 2e-6), ("encoder:left", 0.9 * twist),
                     ("encoder:right", 0.9 * twist)):
        x = res[name]
        assert abs(x[0]) > x0, name
        assert abs(x[-1]) < 0.5 * abs(x[0]), name
        assert np.all(np.sign(x) == np.sign(x[0])), name
    # and the torques stay at the holding torques (Y: weight less the counterbalance, 7.06 N m)
    # within 0.5 N m: at 40 ms the pull-back of the sag is still under way (measured 0.23 N m
    # above the holding torque), a few per cent of the small holding torque, not of the weight
    i = list(model.drives).index("Y1")
    assert res.torque[-1, i] == pytest.approx(model.holding_torques[i], abs=0.5)


def test_coupling_rejects_a_step_that_is_not_whole_cycles(machine):
    from feeddrive.control.bank import ControllerBank
    from feeddrive.simulation.exudyn_coupling import CouplingError

    model = build_machine(machine, Pose())
    bank = ControllerBank.from_machine(machine, t_end=0.01)
    with pytest.raises(CouplingError, match="whole multiple"):
        simulate(model, 0.01, step=1.5 * machine.sampling.current_cycle, controller=bank)


def test_machine_at_rest_reads_the_pose_and_stays_there(machine):
    """build_machine's default start: the measuring systems read the pose (the motors carry the
    static deflection); the controllers holding the pose start from it, at any pose alike."""
    from feeddrive.control.bank import ControllerBank
    from feeddrive.control.setpoints import AxisSetpoints

    dev = {}
    for pose in (Pose(y=0.0, a_deg=0.0), Pose(y=0.2, a_deg=30.0)):
        model = build_machine(machine, pose)
        sv = model.sensor_values()
        for n, d in model.drives.items():
            read = sv[f"scale:{n}"] - pose.y if d.axis == "Y" else sv[f"encoder:{d.side}"] - pose.a
            assert abs(read) < 1e-11, n
        # the held motor positions differ from the nominal ones by the static sag (screws)
        assert 2e-6 < abs(model.motor_offsets["Y1"]) < 2e-5  # 4.5 um with the counterbalance
        hold = [AxisSetpoints("Y", position=pose.y, feedforward="none"),
                AxisSetpoints("A", position=pose.a, feedforward="none")]
        bank = ControllerBank.from_machine(machine, hold, t_end=0.05,
                                           initial_torque=dict(zip(model.drives, model.holding_torques)))
        res = simulate(model, 0.04, controller=bank)
        dev[pose] = (np.max(np.abs(res["scale:Y1"] - pose.y)), np.max(np.abs(res["encoder:left"] - pose.a)))
    # no transient at either pose (the main-sub tension is established in the equilibrium and in the
    # controllers): below 1 nm and 0.005 arcsec (measured 6e-14 m and 2e-12 rad); a bank starting
    # its measurement buffers at 0 instead of the pose would jump by the pose itself
    for pose, (y, a) in dev.items():
        assert y < 1e-9 and a < 0.005 * math.pi / 648000, pose


def test_coupling_with_two_cycles_per_step(machine):
    from feeddrive.control.bank import ControllerBank

    model = build_machine(machine, Pose(y=0.0, a_deg=0.0), at_rest=False)
    bank = ControllerBank.from_machine(machine, t_end=0.03,
                                       initial_torque=dict(zip(model.drives, model.holding_torques)))
    res = simulate(model, 0.02, step=2 * machine.sampling.current_cycle, controller=bank)
    assert bank.n_calls == 2 * res.steps
    x = res["scale:Y2"]
    assert abs(x[-1]) < abs(x[0]) and np.all(np.sign(x) == np.sign(x[0]))


# ---------------------------------------------------------------------------------- errors ---
def _fake_modal(interfaces, n=20):
    return SimpleNamespace(interfaces={k: None for k in interfaces}, n_modal_coordinates=n)


def test_missing_interface_is_named(machine):
    slide = _fake_modal(["bearing_left", "bearing_right", "column_left"])
    bridge = _fake_modal(["left", "right", "clamp"])
    with pytest.raises(ModelAssemblyError, match=r"part 'slide' lacks interface\(s\) 'column_right'"):
        build_machine(machine, model="flexible", modal_models={"slide": slide, "bridge": bridge})


def test_zero_modes_is_named(machine):
    slide = _fake_modal(["bearing_left", "bearing_right", "column_left", "column_right"])
    bridge = _fake_modal(["left", "right", "clamp"], n=0)
    with pytest.raises(ModelAssemblyError, match="part 'bridge' has zero modes"):
        build_machine(machine, model="flexible", modal_models={"slide": slide, "bridge": bridge})


def test_unknown_body_is_named(machine):
    bridge = _fake_modal(["left", "right", "clamp"])
    with pytest.raises(ModelAssemblyError, match="unknown part 'slid'"):
        build_machine(machine, model="flexible", modal_models={"slid": bridge, "bridge": bridge})
    with pytest.raises(ModelAssemblyError, match="no modal model for part 'slide'"):
        build_machine(machine, model="flexible", modal_models={"bridge": bridge})


def test_unknown_variant_and_drive_offsets(machine):
    with pytest.raises(ModelAssemblyError, match="unknown model kind 'elastic'"):
        build_machine(machine, model="elastic")
    from feeddrive.mbs_models.equilibrium import solve_equilibrium
    model = build_machine(machine, equilibrium=False)
    with pytest.raises(ModelAssemblyError, match="unknown drive.*'Y3'"):
        solve_equilibrium(model, motor_offsets={"Y3": 1e-6})


def test_bridge_lighter_than_its_structure_is_named(machine):
    light = machine.with_values({"bridge.mass": 100.0})
    with pytest.raises(ModelAssemblyError, match="bridge.*no mass left for the workpiece"):
        build_machine(light)


def test_non_finite_run_reports_time_pose_and_sensors(machine):
    model = build_machine(machine, Pose(y=0.2, a_deg=30.0))
    with pytest.raises(SimulationError) as info:
        simulate(model, 0.01, torques=lambda t: np.full(6, np.nan) if t > 0.004 else model.holding_torques)
    msg = str(info.value)
    assert "Y=0.2 m, A=30 deg" in msg
    assert "t = " in msg and "scale:Y1" in msg


def test_pose_parsing():
    p = Pose.parse("Y=0.25,A=90")
    assert p.y == 0.25 and p.a == pytest.approx(math.pi / 2)
    assert Pose.parse("A=-45").y == 0.0
    with pytest.raises(PoseError, match="expected items"):
        Pose.parse("Z=1")


# ------------------------------------------------------------------------ CLI, solution file ---
def test_modes_cli_json_rigid(capsys):
    from feeddrive.cli.modes import main

    assert main(["--pose", "Y=0.0,A=90", "--rigid", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    f = data["frequencies_hz"]
    assert all(isinstance(x, float) for x in f) and f == sorted(f)
    assert data["model"] == "rigid" and data["pose"]["A_deg"] == pytest.approx(90.0)
    assert any(102.0 < x < 104.0 for x in f)  # the in-phase A drive train
    assert len(data["labels"]) == len(f)


def test_modes_cli_bad_machine_and_pose(tmp_path, capsys):
    from feeddrive.cli.modes import main

    bad = tmp_path / "bad.toml"
    bad.write_text("[machine]\nname = 1\n")
    assert main(["--machine", str(bad), "--rigid"]) == 1
    assert "feeddrive: error:" in capsys.readouterr().err
    assert main(["--pose", "Q=3"]) == 2


def test_modes_cli_runs_as_module_and_in_the_studies_cli(tmp_path):
    out = subprocess.run([sys.executable, "-m", "feeddrive.cli.modes", "--pose", "Y=0,A=0",
                          "--rigid", "--max-frequency", "150"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "A drive train, in phase" in out.stdout and "Hz" in out.stdout
    from feeddrive.cli.main import main

    assert main(["modes", "--pose", "Y=0,A=0", "--rigid", "--json", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "modes.json").read_text())
    assert data["frequencies_hz"][0] < 1.0


def test_solution_file_only_when_asked(machine, tmp_path):
    model = build_machine(machine, Pose())
    res = simulate(model, 0.002, torques="holding")
    assert res.solution_file is None and not list(tmp_path.iterdir())
    path = tmp_path / "run" / "solution.txt"
    res = simulate(model, 0.002, torques="holding", solution_file=path, solution_period=0.001)
    assert res.solution_file == path and path.is_file()
    lines = [l for l in path.read_text().splitlines() if l and not l.startswith("#")]
    assert len(lines) == 3  # t = 0, 1 ms, 2 ms
