"""The linearised machine's matrix derivatives and the resolvent's derivative, against central
differences of the rebuilt, re-solved and relinearised machine; the keys they refuse."""
from __future__ import annotations

import numpy as np
import pytest

import feeddrive as fd
from feeddrive.fitting.parameters import machine_value
from feeddrive.mbs_models.assembly import build_machine
from feeddrive.mbs_models.linearize import linearize
from feeddrive.mbs_models.parameter_sensitivity import (NotDerivable, ParameterSensitivity, Resolvent,
                                                        matrix_derivative)

POSE = fd.Pose(y=0.6, a_deg=60.0)
#: the friction states of an A measurement with an offset speed: the bridge's bearings sliding,
#: the slide's guides at rest (their friction's pre-sliding bristle a spring-damper)
FRICTION = {"Y": "rest", "A": "sliding"}
F = np.linspace(5.0, 2000.0, 200)


def _plant(machine, variant, build_kw):
    model = build_machine(machine, POSE, model=variant, backlash=False, **build_kw)
    lin = linearize(model, friction=FRICTION)
    return model, lin


def _reference(machine, key, variant, build_kw, outputs, steps=(1e-5, 1e-4, 1e-3)):
    """dG/d ln(key) by central differences of the rebuilt plant, Richardson-extrapolated from the
    steps h and 2 h for each h of ``steps``; of the two neighbouring steps that agree best, the
    larger. Large steps fail near a lightly damped mode close to a line (the single-drive
    machine's at 336.0 Hz, 0.14 Hz from one: 5 % of the slide mass's column at h = 1e-3), small
    ones in the static solution's noise over the step (1e-3 of the gears' column at h = 1e-5),
    which falls as the step grows."""
    v = machine_value(machine, key)

    def central(step):
        G = [_plant(machine.with_values({key: v * np.exp(s * step)}), variant, build_kw)[1].frf(F, outputs=outputs)
             for s in (1.0, -1.0)]
        return (G[0] - G[1]) / (2.0 * step)
    R = [(4.0 * central(h) - central(2.0 * h)) / 3.0 for h in steps]
    spread = [np.linalg.norm(R[i + 1] - R[i]) for i in range(len(R) - 1)]
    return R[int(np.argmin(spread)) + 1]


def _derivative(machine, key, variant, build_kw, model, lin, outputs):
    v = machine_value(machine, key)
    ps = ParameterSensitivity(machine, POSE, variant, build_kw)
    ch = ps.changes(machine.with_values({key: v * np.exp(1e-3)}), machine.with_values({key: v * np.exp(-1e-3)}))
    d = matrix_derivative(model, lin, ch, 1e-3, FRICTION)
    return Resolvent(lin, F, outputs).derivative(d.dM, d.dD, d.dK), ch


# key, tolerance on the relative deviation (norm over lines, outputs and inputs) and why: the
# connectors' and the bodies' parameters enter the matrices linearly (the difference of the
# assemblies is exact); the derivative holds the static state, so what the key changes of the
# equilibrium (a nut stiffness: the sag; the bridge's weight and its lever: the holding torques
# and the deflections) is left out; the reference has its own error (:func:`_reference`, up to
# 5e-5). Measured on both machines: the connectors, the inertias and the slide's mass 1.7e-7 to
# 8e-5; the bridge's mass and eccentricity 3e-4 and 5e-4 on the reference machine, 1.2e-2 and
# 1e-2 on the single-drive one, where a line lies 0.14 Hz from a lightly damped mode (336.0 Hz)
# and a small shift of that mode is most of the column (8e-5 on the other lines).
RIGID_CASES = [("a_axis.gear_stiffness", 2e-4), ("a_axis.gear_damping", 2e-4), ("y_axis.screw.nut_stiffness", 2e-4),
               ("y_axis.guide_stiffness", 2e-4), ("y_axis.guide_coulomb", 2e-4), ("bridge.inertia", 2e-4),
               ("axes.A.motor.inertia", 2e-4), ("slide.mass", 2e-4), ("bridge.mass", 3e-2),
               ("bridge.eccentricity", 3e-2)]


@pytest.fixture(scope="module")
def reference_machine():
    return fd.load_machine(fd.reference_machine_path())


@pytest.fixture(scope="module", params=["reference", "single_drive"])
def rigid_plant(request):
    m = fd.load_machine(request.param)
    return m, *_plant(m, "rigid", {})


@pytest.mark.parametrize("key,tol", RIGID_CASES)
def test_the_plant_derivative_meets_central_differences_rigid(rigid_plant, key, tol):
    # two machines of the class: the reference machine (gantry Y, main-sub A) and the single-drive one
    m, model, lin = rigid_plant
    outputs = [f"motor_speed:{n}" for n in model.drives] + ["wcp:y", "encoder:left"]
    dG, _ = _derivative(m, key, "rigid", {}, model, lin, outputs)
    ref = _reference(m, key, "rigid", {}, outputs)
    assert np.linalg.norm(ref) > 1e-3 * np.linalg.norm(lin.frf(F, outputs=outputs))   # the key is seen
    assert np.linalg.norm(dG - ref) < tol * np.linalg.norm(ref), (key, np.linalg.norm(dG - ref) / np.linalg.norm(ref))


@pytest.mark.parametrize("key", ["a_axis.gear_stiffness", "y_axis.screw.nut_stiffness", "bridge.inertia"])
def test_the_plant_derivative_meets_central_differences_flexible(coarse_flexible_machine, coarse_modal_models, key):
    # the flexible machine (coarse Craig-Bampton bodies): within 2e-4 (measured 1.7e-7 to 8.3e-5)
    m, kw = coarse_flexible_machine, {"modal_models": coarse_modal_models}
    model, lin = _plant(m, "flexible", kw)
    outputs = [f"motor_speed:{n}" for n in model.drives] + ["wcp:y"]
    dG, _ = _derivative(m, key, "flexible", kw, model, lin, outputs)
    ref = _reference(m, key, "flexible", kw, outputs)
    assert np.linalg.norm(dG - ref) < 2e-4 * np.linalg.norm(ref), (key, np.linalg.norm(dG - ref) / np.linalg.norm(ref))


def test_the_resolvent_gives_the_linear_model_frf(rigid_plant):
    _, _, lin = rigid_plant
    np.testing.assert_allclose(Resolvent(lin, F).frf(), lin.frf(F), rtol=1e-9, atol=0)


@pytest.mark.parametrize("key,reason", [
    ("a_axis.gear_ratio", "torque factor"),                 # B: the motor torque's lever
    ("y_axis.pitch", "torque factor"),
    ("y_axis.weight_compensation", "changes load"),         # a load: the static state only
    ("axes.A.control.K_pn", "no object parameter"),        # the controllers only
    ("slide.screw_distance", "changes marker"),             # the geometry of the assembly
])
def test_keys_outside_the_matrices_are_refused(reference_machine, key, reason):
    v = machine_value(reference_machine, key)
    ps = ParameterSensitivity(reference_machine, POSE, "rigid")
    with pytest.raises(NotDerivable, match=reason):
        ps.changes(reference_machine.with_values({key: v * np.exp(1e-3)}),
                   reference_machine.with_values({key: v * np.exp(-1e-3)}))
