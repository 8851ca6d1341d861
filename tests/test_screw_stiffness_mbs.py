"""The Exudyn machine's screw stiffness follows the nut (``y_axis.screw``).

Independent references: the static force balance (the screws carry the weight; each screw's
deflection is its force over the closed-form stiffness ``k(Y)`` of :mod:`feeddrive.config.machine`), the
direction in which bar theory moves the drive-train resonance (a fixed-fixed screw is softest at
mid-length), and the law itself evaluated at the measured slide position during a move.
"""
import math

import numpy as np
import pytest

import feeddrive as fd
from feeddrive.mbs_models.assembly import build_machine
from feeddrive.mbs_models.linearize import modal_analysis
from feeddrive.mbs_models.machine_model import read_sensor, screw_stiffness
from feeddrive.config.pose import Pose


@pytest.fixture(scope="module")
def machine():
    return fd.load_machine("reference")


@pytest.mark.parametrize("variant", ["rigid", "flexible"])
def test_static_screw_deflection_is_force_over_k_at_two_nut_positions(machine, coarse_flexible_machine,
                                                                        coarse_modal_models, variant):
    m = machine if variant == "rigid" else coarse_flexible_machine
    kw = {} if variant == "rigid" else {"modal_models": coarse_modal_models}
    k_screw = m.y_axis.pitch / (2 * math.pi)
    defl = {}
    for y in (0.0, 0.4):
        model = build_machine(m, Pose(y=y, a_deg=90.0), model=variant, **kw)
        k = m.y_axis.screw_stiffness_at(y)
        hold = dict(zip(model.drives, model.holding_torques))
        for name in ("Y1", "Y2"):
            assert screw_stiffness(model, name) == pytest.approx(k, rel=1e-12)
            s = read_sensor(model.mbs, model.sensors[f"screw:{name}"])
            force = hold[name] / k_screw  # N, the screw force the motor holds
            # the static solver's tolerance (1e-7 relative on the deflection of ~30 um)
            assert s * k == pytest.approx(force, rel=1e-6), (variant, y, name)
            defl[y, name] = s
        # symmetric in x at A = 90 deg: each screw carries half of what the two motors hold
        # (the coarse flexible meshes are symmetric to 1e-5)
        assert hold["Y1"] == pytest.approx(hold["Y2"], rel=1e-6 if variant == "rigid" else 1e-4)
    # the same weight on a softer screw at mid-travel: the deflection grows as k(0) / k(0.4)
    ratio = m.y_axis.screw_stiffness_at(0.0) / m.y_axis.screw_stiffness_at(0.4)
    assert ratio > 1.1
    assert defl[0.4, "Y1"] / defl[0.0, "Y1"] == pytest.approx(ratio, rel=1e-5)


def test_y_resonance_moves_with_the_nut_as_the_screw_stiffness(machine):
    f = {}
    for y in (0.0, 0.4, 0.8):
        modes = modal_analysis(build_machine(machine, Pose(y=y, a_deg=90.0), model="rigid"))
        f[y] = modes.frequencies_hz[modes.find("Y drive train, in phase")[0]]
    k = {y: machine.y_axis.screw_stiffness_at(y) for y in f}
    # fixed-fixed: softest at mid-length, so the in-phase Y mode is lowest at mid-travel and the
    # frequencies are ordered as the stiffnesses (docs/mbs_model.md: 141.6, 132.7, 139.4 Hz)
    assert sorted(f, key=f.get) == sorted(k, key=k.get) == [0.4, 0.8, 0.0]
    # and shift by less than sqrt(k ratio): the guides and the pitch coupling do not scale with k
    assert 1.0 < f[0.0] / f[0.4] < math.sqrt(k[0.0] / k[0.4])
    assert [round(f[y], 1) for y in (0.0, 0.4, 0.8)] == pytest.approx([141.6, 132.7, 139.4], abs=0.05)


def test_screw_stiffness_follows_the_measured_slide_during_a_move(machine):
    # without the Coulomb friction: a Y move that ends without reversing leaves the guides'
    # pre-sliding bristles loaded near F_c / 2 per column, so at rest the screws would carry the
    # weight less that (the load ratio 1.35 against the stiffness ratio 1.063, measured)
    machine = machine.without_coulomb_friction()
    rec = []

    def monitor(model, t):
        y = 0.5 * sum(read_sensor(model.mbs, model.sensors[f"scale:{n}"]) for n in ("Y1", "Y2"))
        rec.append((t, y, screw_stiffness(model, "Y1"), screw_stiffness(model, "Y2"),
                    read_sensor(model.mbs, model.sensors["screw:Y1"])))

    pose = Pose(y=0.0, a_deg=90.0)
    sim = fd.Simulation(machine, pose, model="rigid", monitor=monitor, monitor_every=16)
    res = sim.move(y=0.1, t_settle=0.15, t_pre=0.05)
    assert res.run.engine == "exudyn"
    t, y, k1, k2, s1 = np.array(rec).T
    assert y[-1] == pytest.approx(0.1, abs=1e-5) and k1[0] == pytest.approx(machine.y_axis.screw_stiffness_at(0.0))
    # set at every position tick (16 current cycles) from the slide position read there; the
    # monitor runs on those ticks (after the coupling), so to rounding
    law = machine.y_axis.screw_stiffness_at(y)
    assert np.allclose(k1, law, rtol=1e-12) and np.allclose(k2, law, rtol=1e-12)
    assert k1.min() < 0.95 * k1[0]  # a real change over the move (-6 %)
    # at rest at the end the screws carry the same load as at the start, on the softer screw
    assert s1[-1] / s1[0] == pytest.approx(k1[0] / k1[-1], rel=2e-3)  # 0.2 %: residual settling
    # the run leaves the model with the stiffness of its pose
    assert screw_stiffness(sim.machine_model, "Y1") == pytest.approx(machine.y_axis.screw_stiffness_at(0.0))
