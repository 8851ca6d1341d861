"""The simulated NC measurement of the FRF study on the fast engine (flexible machine).

The controller bank's measuring-function excitation runs compiled in the fast engine's loop
(its arithmetic is the Python bank's: ``tests/test_control_bank_kernel.py``); these tests check
the physics of the measurement it gives, on the Y axis at the study's pose (Y = 0, A = 90 deg),
with the short PRBS settings of ``tests/test_studies_frf.py`` (10 bits, 8 for the position loop,
two periods averaged after one dropped):

* without the Coulomb friction, against the linearised FRF of the flexible machine (what ``frf``
  computes; the linearisation at rest has no Coulomb term), where the coherence is above 0.99;
* with the shipped friction, against the Exudyn engine's measurement of the same machine with
  the same settings (13 s of CPU time for the three measurements).

The engine's identification comes from the on-disk cache after the first run (about 75 s once
per machine).
"""
from __future__ import annotations

import sys

sys.exudynFast = True  # noqa: E402 - before the first import of exudyn

import numpy as np  # noqa: E402
import pytest  # noqa: E402

pytest.importorskip("numba")

from feeddrive import load_machine, reference_machine_path  # noqa: E402
from feeddrive.simulation.engines import EngineError  # noqa: E402
from feeddrive.studies.frf import DEFAULT_POSE, MeasurementSettings, axis_frfs, simulated_axis_frfs  # noqa: E402

POSE = DEFAULT_POSE
COHERENCE_MIN = 0.99


def _settings(engine):
    return MeasurementSettings(n_bits=10, n_bits_position=8, periods=2, settle_periods=1, engine=engine)


def _deviation(H, ref_H, ok):
    """Largest |dB| and |deg| of ``H / ref_H`` on the lines ``ok``."""
    r = H[ok] / ref_H[ok]
    return float(np.abs(20 * np.log10(np.abs(r))).max()), float(np.abs(np.degrees(np.angle(r))).max())


@pytest.fixture(scope="module")
def machine():
    return load_machine(reference_machine_path())


@pytest.mark.slow
def test_fast_measurement_agrees_with_the_linearised_flexible_frf(machine):
    """Y axis, no Coulomb friction, the fast engine's measurement against the linearised FRF
    where the coherence exceeds 0.99: plant and closed speed loop up to 1 kHz, closed position
    loop up to 100 Hz (above, its gain falls and the position-cycle estimate has little signal),
    within 0.6 dB and 5 deg. Measured: plant 0.30 dB / 2.5 deg, speed loop 0.22 dB / 1.1 deg,
    position loop 0.12 dB / 0.14 deg, the largest at lines next to the slide resonance at 125 Hz
    (the lines within 3 % of it are left out: its own line, coherence 0.98 to 0.992 from run to
    run, deviates by up to 0.73 dB): the leakage of a two-period estimate on a lightly damped
    peak. Above 1 kHz the measurement (the Exudyn engine's as well, the next test)
    rises above the linearised plant, 0.45 dB at 2 kHz and 1.9 dB at 4 kHz: not the fast
    engine's error."""
    m = machine.without_coulomb_friction()
    sim = simulated_axis_frfs(m, POSE, "Y", "flexible", settings=_settings("fast"))
    for kind, f_max in (("plant", 1000.0), ("speed_closed", 1000.0), ("position_closed", 100.0)):
        fr = sim[kind]
        band = fr.f <= f_max
        ok = band & (np.nan_to_num(fr.coherence) > COHERENCE_MIN)
        assert ok.sum() >= 0.9 * band.sum(), (kind, ok.sum(), band.sum())
        lin = axis_frfs(m, POSE, "Y", fr.f, "flexible")[kind].H
        # the lines within 3 % of the slide resonance (the largest |H| of the linearised FRF in
        # 100-200 Hz) are left out: there the two-period estimate's leakage on the lightly
        # damped peak decides, and whether the resonance's own line passes the coherence limit
        # (0.98 to 0.992 measured) depends on rounding-level differences of the identification
        near = (fr.f > 100.0) & (fr.f < 200.0)
        f_res = fr.f[near][np.argmax(np.abs(lin[near]))]
        ok &= np.abs(fr.f - f_res) > 0.03 * f_res
        dm, dp = _deviation(fr.H, lin, ok)
        assert dm < 0.6 and dp < 5.0, (kind, dm, dp)


@pytest.mark.slow
def test_fast_measurement_equals_exudyns_with_the_friction(machine):
    """Y axis with the shipped Coulomb friction, the fast engine's measurement against the Exudyn
    engine's (same PRBS, same settings) where both coherences exceed 0.99: plant and closed speed
    loop over the whole band (to the speed cycle's Nyquist frequency, 4 kHz), closed position
    loop up to 100 Hz, within 0.3 dB and 3 deg (docs/mbs_model.md, "In the FRF measurement":
    plant 0.20 dB / 0.63 deg at 100-300 Hz, speed loop 0.12 dB / 0.39 deg, position loop 0.04 dB
    / 0.20 deg). The friction is in both: at rest the guides stick on their pre-sliding spring,
    and the plant departs from the linearised FRF without the friction (asserted: by more than
    5 dB below 300 Hz)."""
    runs = {eng: simulated_axis_frfs(machine, POSE, "Y", "flexible", settings=_settings(eng))
            for eng in ("fast", "exudyn")}
    for kind, f_max in (("plant", 4000.0), ("speed_closed", 4000.0), ("position_closed", 100.0)):
        a, b = runs["fast"][kind], runs["exudyn"][kind]
        np.testing.assert_array_equal(a.f, b.f)
        band = a.f <= f_max
        ok = band & (np.minimum(np.nan_to_num(a.coherence), np.nan_to_num(b.coherence)) > COHERENCE_MIN)
        assert ok.sum() >= 0.8 * band.sum(), (kind, ok.sum(), band.sum())
        dm, dp = _deviation(a.H, b.H, ok)
        assert dm < 0.3 and dp < 3.0, (kind, dm, dp)
    plant = runs["fast"]["plant"]
    low = (plant.f <= 300.0) & (np.nan_to_num(plant.coherence) > COHERENCE_MIN)
    lin = axis_frfs(machine.without_coulomb_friction(), POSE, "Y", plant.f, "flexible")["plant"].H
    assert _deviation(plant.H, lin, low)[0] > 5.0


@pytest.mark.slow
def test_fast_measurement_with_an_offset_speed_meets_the_linearisation_about_sliding(machine):
    """Y axis with the shipped friction at Y = 0.3 m, A = 90 deg, an offset speed of 0.01 m/s, the
    short settings (one settling period of 0.128 s): the plant measurement meets the linearised
    flexible FRF with the guides sliding and the bearings at rest (``measurement_friction``)
    within 1 dB and 5 deg below 100 Hz where the coherence exceeds 0.99. Measured 0.17 dB and
    2.3 deg at 39 Hz (without the friction and the offset the measurement's own error there is
    2.5 deg). The offset is brought in smoothly over the first half of the settling period
    (``offset_profile``); brought in as a step of the speed setpoint it rang the flexible
    machine's lightly damped 39 Hz mode into the averaged periods, with or without the
    friction, in the Exudyn engine's flexible measurement as in the fast engine's: 2.1 dB at
    39 Hz and 12 deg at 7.8 Hz."""
    from feeddrive import Pose
    from feeddrive.studies.frf import measurement_friction

    pose = Pose(y=0.3, a_deg=90.0)
    st = MeasurementSettings(n_bits=10, n_bits_position=8, periods=2, settle_periods=1, engine="fast",
                             offset_speed={"Y": 0.01})
    plant = simulated_axis_frfs(machine, pose, "Y", "flexible", settings=st, kinds=("plant",))["plant"]
    band = plant.f < 100.0
    ok = band & (np.nan_to_num(plant.coherence) > COHERENCE_MIN)
    assert ok.sum() >= 0.9 * band.sum(), (ok.sum(), band.sum())
    lin = axis_frfs(machine, pose, "Y", plant.f, "flexible", friction=measurement_friction("Y", st))["plant"].H
    dm, dp = _deviation(plant.H, lin, ok)
    assert dm < 1.0 and dp < 5.0, (dm, dp)


def test_fast_engine_takes_no_solver_step_and_runs_the_flexible_model_only(machine):
    with pytest.raises(ValueError, match="engine 'fast' takes no solver step"):
        MeasurementSettings(engine="fast", step=machine.sampling.current_cycle / 2)
    st = MeasurementSettings(n_bits=4, n_bits_position=4, periods=1, settle_periods=1, engine="fast")
    with pytest.raises(EngineError, match="flexible"):
        simulated_axis_frfs(machine, POSE, "Y", "rigid", settings=st, kinds=("plant",))
