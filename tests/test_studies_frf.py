"""FRF study (paper Fig. 3): linearised vs simulated NC measurement, an independent two-mass closed
form, the study outputs and the ``feeddrive frf`` command line.

Time-domain tests use the rigid variant: its simulation runs ~3 s per simulated second here, the
flexible one 40-77 s (too slow for a test); the linearised functions are the same for both.
"""
import json
import math
import warnings

import numpy as np
import pytest
from scipy.linalg import expm

from feeddrive import load_machine, reference_machine_path
from feeddrive.control.drive import DrivePars
from feeddrive.control.freqresp import current_loop_responses
from feeddrive.config.machine import machine_from_dict
from feeddrive.mbs_models.assembly import ROTOR_CARRIER_MASS
from feeddrive.studies.frf import (DEFAULT_POSE, MeasurementSettings, axis_frfs, excitation_plan, frf_case,
                                   run_frf_study, simulated_axis_frfs)
from feeddrive.analysis.measurements import MeasuredFRF, write_frf_csv

POSE = DEFAULT_POSE


@pytest.fixture(scope="module")
def machine():
    return load_machine(reference_machine_path())


def _compare(sim, lin_fn, f_max, min_fraction=0.8):
    """Max |dB| and |deg| of sim vs linearised where coherence > 0.9 and f <= f_max."""
    band = (sim.f <= f_max)
    ok = band & (np.nan_to_num(sim.coherence) > 0.9)
    assert ok.sum() >= max(5, min_fraction * band.sum()), (ok.sum(), band.sum())
    lin = lin_fn(sim.f[ok])
    dm = 20 * np.log10(np.abs(sim.H[ok]) / np.abs(lin))
    dp = np.degrees(np.angle(sim.H[ok] / lin))
    return float(np.abs(dm).max()), float(np.abs(dp).max())


@pytest.mark.slow
@pytest.mark.parametrize("axis", ["Y", "A"])
def test_linearised_and_simulated_measurement_agree(machine, axis):
    """The shipped reference machine without its Coulomb friction (the linearisation has none;
    what the friction changes: the next test), rigid variant (a time-domain measurement of the
    flexible machine costs 20-40 s per simulated second), all drives of the axis excited
    (gantry + main-sub), PRBS, H1 / indirect method; Y = 0, A = 90 deg as paper Fig. 3."""
    m = machine.with_values({"y_axis.guide_coulomb": 0.0, "a_axis.bearing_coulomb": 0.0})
    st = MeasurementSettings(n_bits=10, n_bits_position=8, periods=2 if axis == "Y" else 4,
                             settle_periods=1 if axis == "Y" else 6)   # A: slow poles (T_nn 20 ms)
    sim = simulated_axis_frfs(m, POSE, axis, "rigid", settings=st)
    for kind, f_max in (("plant", 300.0), ("speed_closed", 300.0), ("position_closed", 100.0)):
        dm, dp = _compare(sim[kind], lambda f: axis_frfs(m, POSE, axis, f, "rigid")[kind].H, f_max)
        assert dm < 1.0 and dp < 10.0, (kind, dm, dp)


@pytest.mark.parametrize("axis, settle, torque, db", [("Y", 1, 0.5, -22.4), ("A", 6, 0.06, -22.5)])
def test_simulated_measurement_at_rest_meets_the_linearisation_with_the_presliding(machine, axis, settle, torque, db):
    """The shipped Coulomb friction with its pre-sliding in the simulated plant measurement at rest
    (rigid Exudyn machine, PRBS of 10 bits), at a torque amplitude (Y 0.5 N m, A 0.06 N m) whose
    displacement of the load stays below 10 % of the pre-sliding range (measured 5.4 % and 7.0 %):
    the guides and bearings stick, a spring-damper, and the measurement meets the linearisation
    about rest (the bristle stiffness and damping) within 1 dB and 5 deg below 100 Hz (measured
    0.01 dB and 0.1 deg: the estimate's leakage over two periods; the A loops need 6 settling
    periods, their slow poles). The linearisation without the friction (about sliding) misses it:
    at the first line, 7.8 Hz, the measurement lies ``db`` below it (pinned to 1 dB)."""
    from feeddrive.studies.frf import measurement as meas
    from feeddrive.studies.frf.linearised import linear_model

    st = MeasurementSettings(n_bits=10, n_bits_position=8, periods=2, settle_periods=settle,
                             torque_amplitude={axis: torque})
    with warnings.catch_warnings():
        warnings.simplefilter("error", meas.BeyondPreslidingWarning)   # within the range: no warning
        fr = simulated_axis_frfs(machine, POSE, axis, "rigid", settings=st, kinds=("plant",))["plant"]
    low = (fr.f <= 100.0) & (np.nan_to_num(fr.coherence) > 0.9)
    assert low.sum() >= 10
    for friction in ("rest", "sliding"):
        lin = axis_frfs(machine, POSE, axis, fr.f[low], "rigid",
                        model_and_lin=linear_model(machine, POSE, "rigid", friction=friction))["plant"].H
        H = fr.H[low] / lin
        dm, dp = 20 * np.log10(np.abs(H)), np.degrees(np.angle(H))
        if friction == "rest":
            assert np.abs(dm).max() < 1.0 and np.abs(dp).max() < 5.0, (dm, dp)
        else:
            assert dm[0] == pytest.approx(db, abs=1.0), dm
    # the excitation's displacement of the load against the pre-sliding range
    plan = excitation_plan(machine, axis, "all")
    log, *_ = meas._simulate_measurement(machine, POSE, "rigid", "plant", plan, st, torque, {}, axis=axis)
    x = log.drive(plan["measured"][0]).position_actual[:log.rows]
    assert np.max(np.abs(x - x[0])) < 0.1 * machine.friction(axis).presliding_range


@pytest.mark.parametrize("hold, lag_us", [("impulse", 0.0), ("step", 31.25)])
def test_simulated_plant_has_no_half_cycle_lag(machine, monkeypatch, hold, lag_us):
    """The linearised plant is sampled with the exact zero-order hold of the current cycle
    (``G zoh_response(T_c)``); the simulation writes the held torques with their exact impulse
    (``hold="impulse"``, the default), so the simulated measurement has no extra delay: the
    phase difference fitted as a delay is below 2 us (measured 0.1 us). Written as they are
    (``hold="step"``) the torques act half a current cycle late (31 us, measured 31.4 us)."""
    import functools

    import feeddrive.simulation.exudyn_engine as engine

    monkeypatch.setattr(engine, "simulate", functools.partial(engine.simulate, hold=hold))
    st = MeasurementSettings(n_bits=10, n_bits_position=8, periods=2, settle_periods=1)
    fr = simulated_axis_frfs(machine, POSE, "Y", "rigid", settings=st, kinds=("plant",))["plant"]
    ok = (fr.f <= 300.0) & (np.nan_to_num(fr.coherence) > 0.9)
    assert ok.sum() >= 20
    # the measurement at rest: the guides stick (the default amplitude stays within their
    # pre-sliding range), the linearisation about rest
    lin = axis_frfs(machine, POSE, "Y", fr.f[ok], "rigid", friction="rest")["plant"].H
    w = 2 * np.pi * fr.f[ok]
    dp = np.angle(fr.H[ok] / lin)
    delay = -np.sum(dp * w) / np.sum(w * w)  # least squares: phase difference = -w delay
    assert abs(delay - lag_us * 1e-6) < 2e-6, delay


def test_untuned_a_speed_loop_has_negative_gain_margin(machine):
    """The first (untuned) A gains of the reference machine, K_pn = 2.1 N m s/rad with only a PT2
    filter, give the linearised A speed loop a negative gain margin near the slide/rotor resonance
    at ~340 Hz (the simulated speed-controlled axis then runs into a limit cycle); the shipped, tuned
    gains (notches at the resonances) and a lower K_pn both give a positive margin."""
    f = np.logspace(0, 3.3, 600)
    untuned = {f"drives.{n}.control.{k}": v for n in machine.axis_drives("A") for k, v in
               (("K_pn", 2.1), ("T_nn", 12e-3),
                ("current_filters", [{"type": "lowpass", "frequency": 1500.0, "damping": 0.7}]))}
    m0 = machine.with_values(untuned)
    mt = axis_frfs(m0, POSE, "A", f, "rigid").metrics()
    assert mt["A_gm_speed_db"] < 0
    assert 300 < mt["A_peak_speed_hz"] < 450
    m2 = m0.with_values({f"drives.{n}.control.K_pn": 1.0 for n in machine.axis_drives("A")})
    assert axis_frfs(m2, POSE, "A", f, "rigid").metrics()["A_gm_speed_db"] > 3
    assert axis_frfs(machine, POSE, "A", f, "rigid").metrics()["A_gm_speed_db"] > 6


def one_drive_machine(m):
    d = m.to_dict()
    for n in ("Y2", "A_left_sub", "A_right_main", "A_right_sub"):
        del d["drives"][n]
    d["gantry"], d["main_sub"] = {}, {}
    d["y_axis"]["guide_stiffness"] *= 1000.0     # slide rigid in the guides: a pure two-mass Y axis
    return machine_from_dict(d, source="one drive per axis")


def two_mass_zoh(J_M, J_L, c, d, d_L, k_L, T, f):
    """Motor speed per motor torque of a two-mass system, ZOH-sampled at T: C (zI - A_d)^-1 B_d."""
    A = np.array([[0, 1, 0, 0],
                  [-c / J_M, -d / J_M, c / J_M, d / J_M],
                  [0, 0, 0, 1],
                  [c / J_L, d / J_L, -(c + k_L) / J_L, -(d + d_L) / J_L]], float)
    B = np.array([0, 1 / J_M, 0, 0.0])
    aug = np.zeros((5, 5))
    aug[:4, :4], aug[:4, 4] = A, B
    E = expm(aug * T)
    Ad, Bd = E[:4, :4], E[:4, 4]
    C = np.array([0, 1.0, 0, 0])
    z = np.exp(2j * np.pi * f * T)
    return np.array([C @ np.linalg.solve(zi * np.eye(4) - Ad, Bd) for zi in z])


def closed_speed_loop(p: DrivePars, P, f):
    """z-domain closed speed loop around the sampled plant P (current cycle T_c, speed cycle 2 T_c)."""
    Tc, Tn = p.current.cycle, p.speed.cycle
    zc, zn = np.exp(2j * np.pi * f * Tc), np.exp(2j * np.pi * f * Tn)
    C = p.K_pn * (1 + Tn / (p.T_nn * (zn - 1)))
    for fc in p.filter_coefficients:
        C = C * fc.frequency_response(f)
    Dn, Mn = zn ** -p.speed.computation_delay, zn ** -p.speed.measurement_delay
    N = int(round(Tn / Tc))
    Hn = (1 - zc ** -N) / (N * (1 - zc ** -1))
    Ti, Ye = current_loop_responses(p, f)
    if p.emf_precontrol:   # k_E * measured speed, held over the speed cycle, after the current computation delay
        Ye = Ye * (1 - zc ** -p.current.computation_delay * Mn * Hn)
    fwd = C * Dn * Hn * Ti
    return P * fwd / (1 + P * (fwd * Mn + p.k_T * Ye))


@pytest.mark.parametrize("axis", ["Y", "A"])
def test_one_drive_closed_speed_loop_equals_two_mass_closed_form(machine, axis):
    m1 = one_drive_machine(machine)
    f = np.logspace(0, math.log10(500), 120)
    # without gravity: with 1000x stiffer guides the static solve under gravity is ill-conditioned;
    # linear meshes: with the backlash dead band (a symbolic user function) and one mesh per side
    # the linearisation loses the mesh damping (10x deviation at the A resonance; with the
    # reference machine's two meshes per side both give the same FRFs)
    lin = axis_frfs(m1, POSE, axis, f, "rigid", build_kw={"gravity": False, "backlash": False})
    name = m1.axis_drives(axis)[0]
    p = DrivePars.from_machine(m1, name)
    Tc = m1.sampling.current_cycle
    if axis == "Y":
        k = m1.y_axis.pitch / (2 * math.pi)
        m_tot = m1.slide.mass + m1.bridge.mass + ROTOR_CARRIER_MASS * len(m1.axis_drives("A"))
        pm = (m1.drives[name].motor.inertia, m_tot * k ** 2, m1.y_axis.screw_stiffness_at(POSE.y) * k ** 2)
        P = two_mass_zoh(*pm, m1.y_axis.screw_damping * k ** 2, m1.y_axis.guide_friction * k ** 2, 0.0, Tc, f)
    else:
        i = m1.a_axis.gear_ratio
        b = m1.bridge
        J_A = b.inertia + b.mass * b.eccentricity ** 2                    # about the A axis
        pm = (m1.drives[name].motor.inertia, J_A / i ** 2, m1.a_axis.gear_stiffness / i ** 2)
        P = two_mass_zoh(*pm, m1.a_axis.gear_damping / i ** 2, m1.a_axis.bearing_friction / i ** 2, 0.0, Tc, f)
    # the plant first (motor speed over torque): within 3 % (complex) away from the antiresonance
    # and resonance, 15 % within +-15 % of them (the 0.02 % guide and pitch compliance of the
    # machine shifts the frequencies slightly; the dip is 50 dB deep)
    err = np.abs(lin.plant.H / P - 1)
    J_M, J_L, c = pm
    f_a, f_r = math.sqrt(c / J_L) / (2 * math.pi), math.sqrt(c * (1 / J_M + 1 / J_L)) / (2 * math.pi)
    near = (np.abs(f / f_a - 1) < 0.15) | (np.abs(f / f_r - 1) < 0.15)
    assert err[~near].max() < 0.03 and err[near].max() < 0.15, (err[~near].max(), err[near].max())
    T = closed_speed_loop(p, P, f)
    dm = 20 * np.log10(np.abs(lin.speed_closed.H / T))
    dp = np.degrees(np.angle(lin.speed_closed.H / T))
    for mask, tol_db, tol_deg in ((~near, 0.1, 0.5), (near, 1.0, 5.0)):
        assert np.abs(dm[mask]).max() < tol_db and np.abs(dp[mask]).max() < tol_deg, \
            (np.abs(dm[mask]).max(), np.abs(dp[mask]).max())
    # and it is a real closed loop: unity at low frequency, below -3 dB at 500 Hz (beyond the
    # bandwidth; the tuned loop's gain crossover is near 240 Hz, so |T(500 Hz)| is about 0.56)
    assert abs(abs(T[0]) - 1) < 0.05 and abs(T[-1]) < 1 / math.sqrt(2)


def test_excitation_plan_names_the_drives(machine):
    plan = excitation_plan(machine, "A")
    assert plan["measured"] == ("A_left_main",)
    assert plan["plant"] == machine.axis_drives("A")
    assert plan["position_closed"] == ("A_left_main", "A_right_main")       # subs follow their main
    g = excitation_plan(machine, "A", "guide")
    assert g["plant"] == ("A_left_main",) and g["speed_closed"] == ("A_left_main", "A_left_sub")
    with pytest.raises(ValueError, match="axis"):
        excitation_plan(machine, "X")
    with pytest.raises(ValueError, match="excite"):
        excitation_plan(machine, "Y", "some")


def test_study_outputs_and_measured_overlay(machine, tmp_path):
    f = np.logspace(0, 3, 200)
    ref = axis_frfs(machine, POSE, "Y", f, "rigid").speed_closed
    # a "measurement": the linearised closed speed loop, 1 dB higher -> deviation +1 dB
    meas = MeasuredFRF.from_complex(f, ref.H * 10 ** (1 / 20), np.full(f.size, 0.99), name="Y speed")
    path = write_frf_csv(tmp_path / "y_speed.csv", meas)
    res = run_frf_study(machine, tmp_path / "out", methods=("linearised",), axes=("Y",), n_freqs=200, f_max=1000.0,
                        measured={"Y:speed_closed": path})
    dev = res.deviations["Y:speed_closed:linearised"]
    assert dev.magnitude_db_mean == pytest.approx(-1.0, abs=0.02) and dev.phase_deg_max < 0.5
    for name in ("report.md", "summary.json", "frf_Y_linearised.csv", "frf_Y.png"):
        assert (tmp_path / "out" / name).stat().st_size > 100, name
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["metrics"]["Y"]["linearised"]["Y_bw_speed_hz"] == pytest.approx(res.metrics["Y"]["linearised"]["Y_bw_speed_hz"])
    assert s["measured_drive"]["Y"] == "Y1"
    with pytest.raises(ValueError, match="measured"):
        run_frf_study(machine, None, methods=("linearised",), measured={"Y:nonsense": path})
    with pytest.raises(ValueError, match="methods"):
        run_frf_study(machine, None, methods=("guessed",))


def test_frf_case_metrics(machine):
    from feeddrive.studies.frf.linearised import default_f_max

    out = frf_case(machine, {"a_deg": 90, "n_freqs": 300})
    lin = axis_frfs(machine, POSE, "Y", np.logspace(0, math.log10(default_f_max(machine)), 300), "rigid").metrics()
    assert out["Y_bw_speed_hz"] == pytest.approx(lin["Y_bw_speed_hz"])
    # a slower speed controller gives a lower speed-loop bandwidth
    slow = machine.with_values({"drives.Y1.control.K_pn": 4.0, "drives.Y2.control.K_pn": 4.0})
    assert frf_case(slow, {"axes": ["Y"]})["Y_bw_speed_hz"] < 0.8 * out["Y_bw_speed_hz"]
    assert 0 < out["Y_pm_speed_deg"] < 90 and out["Y_gm_speed_db"] > 0


def test_frf_cli_tiny_and_bad_arguments(tmp_path, capsys):
    from feeddrive.cli.main import main

    assert main(["frf", "--pose", "Y=0,A=90", "--no-simulated", "--axes", "Y", "--out", str(tmp_path)]) == 0
    assert "Y linearised" in capsys.readouterr().out
    assert (tmp_path / "frf_Y.png").exists() and (tmp_path / "report.md").exists()
    assert main(["frf", "--pose", "Y=0,B=3", "--out", str(tmp_path)]) == 2
    assert main(["frf", "--axes", "X", "--out", str(tmp_path)]) == 2
    assert main(["frf", "--f-min", "100", "--f-max", "10", "--no-simulated", "--out", str(tmp_path)]) == 2
    assert main(["frf", "--machine", str(tmp_path / "missing.toml"), "--no-simulated", "--out", str(tmp_path)]) == 1
    assert main(["frf", "--help"]) == 0
    assert "--no-simulated" in capsys.readouterr().out


@pytest.mark.slow
def test_frf_cli_simulated_on_the_fast_engine(tmp_path, capsys):
    """``feeddrive frf --flexible --engine fast``: the simulated measurement on the fast engine
    (its physics: tests/test_fast_engine_frf.py); the fast engine runs the flexible model only and
    takes no mechanics sub-steps (clear errors, exit code 2)."""
    pytest.importorskip("numba")
    from feeddrive.cli.main import main

    tiny = ["--axes", "Y", "--n-bits", "8", "--n-bits-position", "6", "--periods", "1", "--settle-periods", "1"]
    assert main(["frf", "--flexible", "--engine", "fast", "--no-modal-check", *tiny, "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "flexible model, simulated on engine fast" in out and "Y simulated" in out
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert "simulated" in json.dumps(summary)
    assert main(["frf", "--engine", "fast", *tiny, "--out", str(tmp_path)]) == 2
    assert "runs the flexible machine" in capsys.readouterr().err
    assert main(["frf", "--flexible", "--engine", "fast", "--substeps", "2", *tiny, "--out", str(tmp_path)]) == 2
    assert "--substeps 2" in capsys.readouterr().err
    assert main(["frf", "--modal-check", "1", *tiny, "--out", str(tmp_path)]) == 2
    assert "need --flexible" in capsys.readouterr().err
    assert main(["frf", "--flexible", "--modal-check-hz", "300", "--no-modal-check", *tiny, "--out", str(tmp_path)]) == 2
    assert "exclude each other" in capsys.readouterr().err


def test_default_grid_reaches_the_speed_nyquist_frequency(machine):
    """The default FRF grid ends just below the speed cycle's Nyquist frequency (0.5 / 125 us =
    4 kHz), not at 1 kHz."""
    from feeddrive.studies.frf.linearised import default_f_max, speed_nyquist_hz

    assert speed_nyquist_hz(machine) == pytest.approx(0.5 / machine.sampling.speed_cycle, rel=1e-12)
    r = axis_frfs(machine, POSE, "Y", None, "rigid")
    assert r.plant.f[-1] == pytest.approx(default_f_max(machine), rel=1e-12) and r.plant.f[-1] > 3900.0
    assert np.all(np.isfinite(r.plant.H))


def test_modal_convergence_reports_the_change_between_counts(coarse_flexible_machine):
    """Coarse flexible machine, 4 -> 6 eigenmodes per body, Y axis: the reported change is the
    largest magnitude difference of the two FRFs computed directly (to 1e-9 dB), the check stops
    at the first count within the tolerance, and below the first elastic mode (20 Hz) the
    Craig-Bampton static modes carry the response: the two bases agree there within 0.05 dB."""
    from feeddrive.studies.frf.modal_check import modal_convergence

    m = coarse_flexible_machine
    f = np.logspace(0, math.log10(3960.0), 60)
    mc = modal_convergence(m, POSE, axes=("Y",), tol_db=100.0, step=2, max_eigenmodes=6, n_freqs=60, confirm=1)
    assert mc.counts == (4, 6) and mc.converged and mc.n_eigenmodes == 4
    H = []
    for n in (4, 6):
        mn = m.with_values({"structure.modal.bridge_eigenmodes": n, "structure.modal.slide_eigenmodes": n})
        r = axis_frfs(mn, POSE, "Y", f, "flexible")
        H.append(np.stack([r.plant.H, r.speed_closed.H]))
    d = np.abs(20 * np.log10(np.abs(H[1]) / np.abs(H[0])))
    assert mc.changes_db[0] == pytest.approx(float(d.max()), abs=1e-9)
    assert d[:, f < 20.0].max() < 0.05
    with pytest.raises(ValueError, match="tol_db"):
        modal_convergence(m, POSE, tol_db=0.0)


@pytest.mark.slow
def test_flexible_frf_study_uses_the_converged_modal_basis(coarse_flexible_machine, tmp_path):
    """Coarse flexible machine with 2 eigenmodes per body in its file, both axes, the default check
    (1 dB on the FRFs up to 500 Hz and on the loops' margins, peaks and bandwidths up to the
    Nyquist grid's top, the count doubled): the study computes its FRFs with the converged count
    (equal to a direct computation with that count, to rounding). Computed directly, independently
    of the check: the FRFs of that count and of twice as many eigenmodes differ by less than 1 dB
    up to 500 Hz and their gain margins by less than 1 dB, while the file's count differs by more
    (the check changed the result). The report and the summary name the count."""
    import json

    from feeddrive.studies.frf import MODAL_CHECK_DB, MODAL_CHECK_HZ, frf_metrics, run_frf_study

    m = coarse_flexible_machine.with_values({"structure.modal.bridge_eigenmodes": 2,
                                             "structure.modal.slide_eigenmodes": 2})
    res = run_frf_study(m, tmp_path, pose=POSE, model="flexible", methods=("linearised",), n_freqs=80,
                        figures=False)
    mc = res.modal
    assert mc is not None and mc.converged and mc.tol_db == MODAL_CHECK_DB and mc.band_hz == MODAL_CHECK_HZ
    assert mc.counts[:2] == (2, 4)
    n = mc.n_eigenmodes
    assert n > 2
    f = res.results["Y"]["linearised"].plant.f

    def frfs(count):
        mn = m.with_values({"structure.modal.bridge_eigenmodes": count, "structure.modal.slide_eigenmodes": count})
        rs = [axis_frfs(mn, POSE, a, f, "flexible") for a in ("Y", "A")]
        return rs, np.concatenate([np.stack([r.plant.H, r.speed_closed.H]) for r in rs])[:, f <= MODAL_CHECK_HZ]

    def gm(rs):
        return np.array([frf_metrics(r)[f"{r.axis}_gm_speed_db"] for r in rs])

    got = res.results
    r_n, H_n = frfs(n)
    for k, a in enumerate(("Y", "A")):
        assert np.allclose(got[a]["linearised"].plant.H, r_n[k].plant.H, rtol=1e-9, atol=0.0)
    change = lambda a, b: float(np.max(np.abs(20 * np.log10(np.abs(a) / np.abs(b)))))  # noqa: E731
    r_2n, H_2n = frfs(2 * n)
    assert change(H_2n, H_n) < MODAL_CHECK_DB and np.all(np.abs(gm(r_2n) - gm(r_n)) < MODAL_CHECK_DB)
    r_2, H_2 = frfs(2)
    assert change(H_2, H_n) > MODAL_CHECK_DB or np.any(np.abs(gm(r_2) - gm(r_n)) > MODAL_CHECK_DB)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["modal_convergence"]["n_eigenmodes"] == n
    assert f"converged at {n} eigenmodes, used" in (tmp_path / "report.md").read_text()
    # the machine file's counts, unchecked
    res0 = run_frf_study(m, None, pose=POSE, model="flexible", axes=("Y",), methods=("linearised",), n_freqs=80,
                         modal_tol_db=None)
    assert res0.modal is None
    assert np.allclose(res0.results["Y"]["linearised"].plant.H, r_2[0].plant.H, rtol=1e-9, atol=0.0)
