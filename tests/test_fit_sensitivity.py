"""The sensitivities of a fit: forward differences against central ones, the study executors
giving the serial Jacobian, and the matrix-derivative columns against Richardson-extrapolated
central differences of the whole model (rigid and flexible)."""
from __future__ import annotations

import numpy as np
import pytest

import feeddrive as fd
from feeddrive.fitting.objective import Objective
from feeddrive.fitting.parameters import parameter_space
from feeddrive.fitting.sensitivity import jacobian, matrix_sensitivity
from feeddrive.fitting.synthetic import synthesize
from feeddrive.parameter_study.executors import make_executor
from feeddrive.studies.frf.measurement import MeasurementSettings


@pytest.fixture(scope="module")
def objective():
    m = fd.load_machine(fd.reference_machine_path())
    plan = [dict(axis="A", kind="plant", pose=fd.Pose(y=0.2, a_deg=0.0), offset_speed=0.1, band=(5.0, 2000.0)),
            dict(axis="Y", kind="speed_closed", pose=fd.Pose(y=0.6, a_deg=60.0), offset_speed=0.01,
                 band=(5.0, 2000.0))]
    ms = synthesize(m.with_values({"a_axis.gear_stiffness": 3e7}), plan, method="linearised",
                    settings=MeasurementSettings(n_bits=7))
    space = parameter_space(m, ["a_axis.gear_stiffness", "y_axis.screw.nut_stiffness"])
    return Objective(ms, space, m)


def test_the_jacobian_against_central_differences_of_the_frf(objective):
    # forward differences with the default step against central differences with a ten times
    # larger step (error O(h^2) = 1e-6 relative): agreement within 1 % of the column norm
    x = np.array([0.1, -0.05])
    J = jacobian(objective, x, method="differences")
    Jc = jacobian(objective, x, step=1e-3, central=True)
    for j in range(2):
        assert np.linalg.norm(J[:, j] - Jc[:, j]) < 1e-2 * np.linalg.norm(Jc[:, j])


@pytest.mark.parametrize("kind", ["processes", "dask"])
def test_executors_give_the_serial_jacobian(objective, kind):
    if kind == "dask":
        pytest.importorskip("distributed")
    x = np.array([0.05, 0.02])
    serial = jacobian(objective, x, method="differences")
    with make_executor(kind, workers=2) as ex:
        parallel = jacobian(objective, x, executor=ex, method="differences")
    np.testing.assert_allclose(parallel, serial, rtol=0, atol=1e-12 * np.abs(serial).max())


def _richardson(objective, x):
    """Central differences of the whole model (a rebuilt, re-solved and relinearised machine per
    step) at steps 8e-3 and 4e-3, extrapolated: error O(h^4) plus the static solution's noise over
    the step, which grows below these steps on the flexible machine (at 1e-3 it is 1.5e-4 of the
    screw's column); this pair and the pair 4e-3, 2e-3 agree within 9e-5 of every column."""
    return (4.0 * jacobian(objective, x, step=4e-3, central=True) - jacobian(objective, x, step=8e-3, central=True)) / 3.0


@pytest.mark.parametrize("variant", ["rigid", "flexible"])
def test_matrix_derivative_columns_meet_central_differences_of_the_model(variant, coarse_flexible_machine):
    # the keys that enter M, D, K (gear, screw, mass, inertia, a damping) by matrix derivatives,
    # a controller key (no object parameter) by finite differences; the A motors' inertia enters
    # the mechanics and the drives' settings: the closure is differenced on the changed machine.
    # Agreement within 2e-4 of each column's norm (measured 1.6e-7 to 4.1e-5, the controller
    # key's forward difference 3.7e-5; the derivative holds the static state, the change of the
    # equilibrium with a key is left out), where forward differences with the fit's step are off
    # by 5e-5 to 3e-3.
    m = coarse_flexible_machine
    plan = [dict(axis="A", kind="plant", pose=fd.Pose(y=0.2, a_deg=0.0), offset_speed=0.1, band=(5.0, 2000.0)),
            dict(axis="Y", kind="speed_closed", pose=fd.Pose(y=0.6, a_deg=60.0), offset_speed=0.01,
                 band=(5.0, 2000.0)),
            dict(axis="A", kind="speed_closed", pose=fd.Pose(y=0.6, a_deg=60.0), offset_speed=0.0,
                 band=(5.0, 2000.0))]
    ms = synthesize(m.with_values({"a_axis.gear_stiffness": 3e7}), plan, model=variant, method="linearised",
                    settings=MeasurementSettings(n_bits=7))
    keys = ["a_axis.gear_stiffness", "y_axis.screw.nut_stiffness", "bridge.inertia", "a_axis.gear_damping",
            "axes.A.motor.inertia", "axes.Y.control.K_pn"] + (["slide.mass"] if variant == "rigid" else [])
    obj = Objective(ms, parameter_space(m, keys), m, variant)
    x = np.linspace(-0.08, 0.1, len(keys))
    obj.residuals(x)
    J = jacobian(obj, x)
    refused = matrix_sensitivity(obj).refused
    assert list(refused) == ["axes.Y.control.K_pn"], refused
    Jr = _richardson(obj, x)
    for j, key in enumerate(keys):
        n = np.linalg.norm(Jr[:, j])
        assert n > 0 and np.linalg.norm(J[:, j] - Jr[:, j]) < 2e-4 * n, (key, np.linalg.norm(J[:, j] - Jr[:, j]) / n)
