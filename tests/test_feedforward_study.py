"""Feedforward study on the reference machine and a machine of its class."""
import json
import math

import numpy as np
import pytest

import feeddrive
from feeddrive.flatness import YAModel
from feeddrive.flatness.transition import optimal_transition_time
from feeddrive.studies.feedforward import CSV_COLUMNS, run_feedforward_study


@pytest.fixture(scope="module")
def reference():
    return feeddrive.load_machine(feeddrive.reference_machine_path())


@pytest.fixture(scope="module")
def result(reference, tmp_path_factory):
    return run_feedforward_study(reference, tmp_path_factory.mktemp("ff"), samples=4001)


def test_files_and_figures(result):
    assert set(result.files) == {"csv", "json", "png"}
    assert result.files["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    lines = [ln for ln in result.files["csv"].read_text().splitlines() if not ln.startswith("#")]  # header lines
    header = lines[0].split(",")
    data = np.loadtxt(lines[1:], delimiter=",")
    assert header == list(CSV_COLUMNS) and data.shape == (result.t.size, len(CSV_COLUMNS))
    np.testing.assert_array_equal(data[:, header.index("M_Y")], result.feedforward["M_Y"])  # %.17g
    figures = json.loads(result.files["json"].read_text())
    assert figures["t_T"] == result.t_T and figures["binding"] == result.transition.binding
    line = str(result)
    assert "\n" not in line and f"{result.t_T:.4f}" in line
    assert result.summary() == figures
    from matplotlib.figure import Figure

    assert isinstance(result.plot(), Figure)


def test_move_and_limits(result, reference):
    # end points of the planned move; feedforward within the machine's limits
    assert result.Y[0, 0] == 0.0 and result.Y[0, -1] == 0.3
    assert result.PHI[0, -1] == pytest.approx(math.pi / 2, rel=1e-15)
    for ax, key in (("Y", "M_Y"), ("A", "M_A")):
        lim = reference.axis_limits(ax)
        assert np.max(np.abs(result.feedforward[key])) <= lim.torque * (1 + 1e-6)
    # the optimised t_T is the optimiser's answer for the machine's model and limits
    model = YAModel(**reference.lumped(y_pos=0.15))  # the design model mid-way along the move
    direct = optimal_transition_time(model, (0.0, 0.3), (0.0, math.pi / 2),
                                     reference.axis_limits("Y"), reference.axis_limits("A"))
    assert result.t_T == pytest.approx(direct.t_T, rel=1e-9)
    # the gravity hold at rest less the counterbalance: M_Y = k ((m_Y + m_L) g - F_W) (closed form,
    # rel 1e-10 as in the model tests)
    par = reference.lumped()
    hold = par["p"] / (2 * math.pi) * ((par["m_Y"] + par["m_L"]) * par["g"] - par["F_W"])
    assert result.feedforward["M_Y"][0] == pytest.approx(hold, rel=1e-10)
    # forward simulation of the lumped model with these torques stays on the plan, the Coulomb
    # friction's crossings of its regularisation velocity resolved by the check's grid (measured
    # 2.9e-9 m, 9.5e-12 rad at the default 4001 samples; the integration tolerance of the open-loop
    # rigid-body modes)
    assert reference.lumped()["F_c"] > 0 and reference.lumped()["T_c"] > 0
    assert result.tracking["y"] < 1e-8 and result.tracking["phi_L"] < 1e-7
    assert result.summary()["design_model"] == {"source": "derived from the detailed data (no [lumped] overrides)",
                                                "overrides": {}}


def test_dict_machine_and_errors(reference, tmp_path):
    machine = {"name": "dict", "lumped": reference.lumped(),
               "limits": {"Y": dict(torque=140.0, speed=314.16, velocity=1.0, acceleration=4.0),
                          "A": dict(torque=160.0, speed=314.16, velocity=2.5, acceleration=8.0)}}
    res = run_feedforward_study(machine, tmp_path, a_move_deg=(0.0, 30.0), samples=501,
                                simulate=False)
    assert res.machine_name == "dict" and res.tracking == {}
    assert res.PHI[0, -1] == pytest.approx(math.pi / 6)
    with pytest.raises(ValueError, match="limits"):
        run_feedforward_study({"lumped": reference.lumped()}, tmp_path)


#: a machine of the reference's class: bridge +40 % mass and inertia, eccentricity 0.08 m, gear
#: stiffness -30 %, a 40 mm screw, friction +50 % (bench/bench_fast_fidelity.py's ``heavy``)
HEAVY = {"bridge.mass": 2520.0, "bridge.inertia": 350.0, "bridge.eccentricity": 0.08,
         "a_axis.gear_stiffness": 1.75e7, "y_axis.screw.diameter": 0.0355,
         "y_axis.guide_coulomb": 1800.0, "a_axis.bearing_coulomb": 375.0}


@pytest.mark.parametrize("y_move, a_move_deg", [((0.2, 0.35), (60.0, 100.0)), ((0.6, 0.15), (120.0, 170.0))],
                         ids=["guide", "bearing"])
def test_forward_check_exact_at_any_break_away(reference, y_move, a_move_deg):
    # on these moves the feedforward's bristle puts the stick force at the planned break-away of
    # the Y guide ("guide") or the A bearing ("bearing") a few 1e-9 N below F_c: a sample on the
    # break-away itself carries the torque before the jump, and the spline piece after the break
    # smears the jump over the next step (1.2e-6 m; 3.5e-6 rad); the check's samples either side
    # of the break-away keep it exact to the integration (measured 1.3e-11 m, 3.3e-11 rad;
    # 1.3e-11 m, 6.0e-11 rad)
    res = run_feedforward_study(reference.with_values(HEAVY), None, y_move, a_move_deg)
    assert res.tracking["y"] < 1e-9 and res.tracking["phi_L"] < 1e-9
