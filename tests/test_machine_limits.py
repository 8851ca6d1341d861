"""Travel of Y and range of A: every pose and move is checked against the machine's limits."""
import pytest

import feeddrive as fd
from feeddrive.mbs_models.assembly import build_machine
from feeddrive.mbs_models.machine_model import ModelAssemblyError
from feeddrive.simulation.moves import plan_moves


@pytest.fixture(scope="module")
def machine():
    return fd.load_machine("reference")


def test_reference_travel_and_unlimited_a(machine):
    assert machine.y_axis.travel == (0.0, 0.8) and machine.a_axis.range == ()
    machine.check_pose(fd.Pose(y=0.8, a_deg=-720.0))            # A turns endlessly


def test_pose_outside_the_travel_is_refused_everywhere(machine):
    with pytest.raises(ModelAssemblyError, match=r"Y = 1 m is outside y_axis.travel = \[0, 0.8\] m of reference.toml"):
        build_machine(machine, fd.Pose(y=1.0))
    with pytest.raises(ValueError, match="the move's end: Y = 100 m is outside y_axis.travel"):
        plan_moves(machine, (0.0, 100.0), (0.0, 0.0))
    with pytest.raises(ValueError, match="outside y_axis.travel"):
        fd.Simulation(machine).move(y=0.9)


def test_a_range_when_given(machine):
    m = machine.with_values({"a_axis.range": [-10.0, 120.0]})
    m.check_pose(fd.Pose(a_deg=120.0))
    with pytest.raises(ValueError, match=r"A = 180 deg is outside a_axis.range = \[-10, 120\] deg"):
        m.check_pose(fd.Pose(a_deg=180.0))
    import math
    with pytest.raises(ValueError, match="the move's end: A = 150 deg"):
        plan_moves(m, (0.0, 0.0), (0.0, math.radians(150.0)))


@pytest.mark.parametrize("bad", [[1.0], [0.5, 0.1], [0.0, 0.0, 1.0]])
def test_malformed_limits_name_the_key(machine, bad):
    with pytest.raises(fd.MachineConfigError, match=r"y_axis.travel: expected \[min, max\]"):
        machine.with_values({"y_axis.travel": bad})
