"""The FRF study's speed-loop margins against the exact closed-loop poles of the sampled machine
(:mod:`feeddrive.studies.frf.loop_poles`: the linearised mechanics with the exact zero-order hold
and the controller bank itself, by central differences over one position cycle).

The open loop ``L = P C`` of the study has the plant ``P = H_wr / H_Mr`` an NC measures; where the
measured drive's torque response ``H_Mr`` has non-minimum-phase zeros, ``P`` has unstable poles
that ``L`` alone does not show. On a machine of the reference class (the reference with a heavier
slide, a lighter bridge of smaller eccentricity, a stiffer gear and a thicker screw) at Y = 0.55 m,
A = 217 deg, friction at rest, the Y plant has such a pair at about 120 Hz.
"""
import math

import numpy as np
import pytest

from feeddrive import Pose, load_machine, reference_machine_path
from feeddrive._util.undefined import Undefined
from feeddrive.analysis.metrics import stability_margins
from feeddrive.simulation.lti_engine import sampled_linear_model
from feeddrive.studies.frf import axis_frfs, excitation_plan, linear_model
from feeddrive.studies.frf.loop_poles import UNSTABLE_TOL, loop_poles, period_map

#: the machine of the class whose Y plant, as the FRF study forms it, has an unstable pole pair
FOURTH = {"slide.mass": 1620.0, "bridge.mass": 1440.0, "bridge.inertia": 200.0, "bridge.eccentricity": 0.025,
          "a_axis.gear_stiffness": 3.0e7, "y_axis.screw.diameter": 0.052, "y_axis.guide_coulomb": 1500.0,
          "a_axis.bearing_coulomb": 200.0, "y_axis.weight_compensation": 22000.0}
POSE = Pose(y=0.55, a_deg=217.0)


@pytest.fixture(scope="module")
def reference():
    return load_machine(reference_machine_path())


def _spectral_radius(M):
    """Largest |z| of a period map, its carried constants (z = 1) left out."""
    z = np.linalg.eigvals(M)
    return float(np.abs(z[np.abs(z - 1.0) >= 1e-7]).max())


@pytest.mark.slow
def test_speed_margin_of_a_plant_with_unstable_poles(reference):
    """Flexible model (the machine file's modal counts), 400 lines. Checked against the poles:

    * the plant as formed has one unstable pair (the measured drive's torque held at zero by the
      excitation: ``period_map(plan)``), at the 121 Hz peak of the plant FRF (within 3 Hz: the
      pole's frequency against the lines' peak, 1.2 % apart there);
    * the nominal closed loop is stable (every pole inside the unit circle);
    * the reported gain margin is where the closed loop turns unstable: stable with the Y plant
      0.5 dB below it, unstable 0.5 dB above it (``torque_gain`` on both Y drives scales the
      plant, hence ``L``). 0.5 dB: the FRF's speed loop treats the rate change between the speed
      and the current cycle as a single-rate equivalent (:mod:`feeddrive.control.freqresp`); against
      this exact multi-rate map its margin is 0.28 dB high here (7.38 dB exact;
      `python bench/bench_frf_margins.py`), 0.09 dB on the
      reference machine at the same pose.

    Counted as a stable open loop (the criterion's default) the same FRF gives an unstable closed
    loop with a grid-dependent negative margin (the peak's height), the defect this guards."""
    m = reference.with_values(FOURTH)
    r = axis_frfs(m, POSE, "Y", model="flexible", friction="rest")
    f, L = r.speed_open
    ok = f < r.speed_open.nyquist_hz
    assert not stability_margins(f[ok], L[ok]).stable
    assert r.speed_open.unstable_poles == 2
    mt = r.metrics()
    gm = mt["Y_gm_speed_db"]
    assert 6.0 < gm < 9.0 and not isinstance(gm, Undefined)

    model, lin = linear_model(m, POSE, "flexible", friction="rest")
    smp = sampled_linear_model(model, lin=lin)
    plan = excitation_plan(m, "Y")
    M, T = period_map(m, model, smp, plan)
    s = loop_poles(M, T)
    unstable = s[s.real > 0]
    assert unstable.size == 2
    assert 0.0 < unstable[0].real < 2.0       # growth 0.48 1/s: barely unstable, hence the sharp peak
    f_pole = abs(unstable[0].imag) / (2 * np.pi)
    assert min(abs(f_pole - mt[f"Y_plant_res{i}_hz"]) for i in (1, 2, 3)) < 3.0, f_pole
    assert _spectral_radius(period_map(m, model, smp)[0]) < 1.0 - UNSTABLE_TOL
    Y = m.axis_drives("Y")
    for d_db, stable in ((-0.5, True), (0.5, False)):
        k = 10 ** ((gm + d_db) / 20)
        rho = _spectral_radius(period_map(m, model, smp, torque_gain={n: k for n in Y})[0])
        assert (rho < 1.0) == stable, (d_db, rho)


def test_unstable_speed_loop_is_reported_as_such(reference):
    """The first (untuned) A gains of the reference machine (K_pn 2.1 N m s/rad, a PT2 filter only)
    make the A speed loop unstable near 340 Hz: the exact closed-loop poles of the rigid model
    leave the unit circle (about 382 Hz), and the study reports the gain margin as undefined,
    -inf, with the reason, not as a number. The map over a speed cycle is the one over a position
    cycle to its 8th power (the schedule repeats every speed cycle): their spectral radii agree
    to 1e-9 (the central differences' error)."""
    untuned = {f"drives.{n}.control.{k}": v for n in reference.axis_drives("A") for k, v in
               (("K_pn", 2.1), ("T_nn", 12e-3),
                ("current_filters", [{"type": "lowpass", "frequency": 1500.0, "damping": 0.7}]))}
    m = reference.with_values(untuned)
    pose = Pose(y=0.0, a_deg=90.0)
    r = axis_frfs(m, pose, "A", np.logspace(0, 3.3, 600), "rigid")
    gm = r.metrics()["A_gm_speed_db"]
    assert isinstance(gm, Undefined) and gm == -math.inf and "unstable" in gm.reason
    model, lin = linear_model(m, pose, "rigid")
    smp = sampled_linear_model(model, lin=lin)
    M, T = period_map(m, model, smp)
    s = loop_poles(M, T)
    assert s.real.max() > 0
    assert 370 < abs(s[np.argmax(s.real)].imag) / (2 * np.pi) < 400
    n = int(round(m.sampling.position_cycle / m.sampling.current_cycle))
    M8, _ = period_map(m, model, smp, cycles=n)
    assert _spectral_radius(M8) == pytest.approx(_spectral_radius(M) ** 8, abs=1e-9)
