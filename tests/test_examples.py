"""The scripts in examples/ run and give their numbers (each pinned to a number and checked
against an independent path).

The examples are what users start from: each is imported and run here, on small settings where
the full ones would cost minutes. The pins are the model's deterministic figures (tolerances for
the rounding and the linear algebra between machines); a change of the physics that moves one
re-pins it here and in the example's docstring where it is quoted.
"""
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _load(name):
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_every_example_is_tested():
    tested = {"move_with_plots", "large_move_flexible", "frf_at_pose", "pose_sweep_map", "gain_over_poses",
              "parameter_study_dask", "fit_to_measurements"}
    assert {p.stem for p in EXAMPLES.glob("*.py")} == tested


def test_large_move_flexible(tmp_path):
    """Y 0.1 -> 0.5 m with A 45 -> 200 deg on the flexible machine, fast engine. Pinned: the peak
    following errors and the WCP's dynamic deviation (1 %; 2 % below 0.2 um / 0.2 arcsec, small
    differences of the large planned motion). Checked on a move the gains and variants were not
    tuned on: the exact feedforward cuts the s-curve's peak following error of both axes by more
    than 10x (the paper's claim), the structure-aware variant the WCP's dynamic deviation by more
    than 1.5x, and the static part is the same for every variant (it is the machine at rest along
    the same path)."""
    res = _load("large_move_flexible").main(tmp_path / "large")
    um, arcsec = 1e-6, math.pi / 648000.0
    m = {v: r.metrics() for v, r in res.items()}
    assert res["scurve_standard"].plan.t_T == pytest.approx(2.663, abs=5e-4)
    assert m["scurve_standard"]["Y"]["peak_following_error"] == pytest.approx(1.20 * um, rel=0.01)
    assert m["scurve_standard"]["A"]["peak_following_error"] == pytest.approx(3.89 * arcsec, rel=0.01)
    assert m["poly_exact"]["Y"]["peak_following_error"] == pytest.approx(0.118 * um, rel=0.02)
    assert m["poly_exact"]["A"]["peak_following_error"] == pytest.approx(0.235 * arcsec, rel=0.02)
    assert m["scurve_standard"]["WCP_dynamic"]["peak_following_error"] == pytest.approx(9.33 * um, rel=0.01)
    assert m["poly_structural"]["WCP_dynamic"]["peak_following_error"] == pytest.approx(4.75 * um, rel=0.01)
    for axis in ("Y", "A"):
        assert m["scurve_standard"][axis]["peak_following_error"] > 10 * m["poly_exact"][axis]["peak_following_error"]
    assert (m["scurve_standard"]["WCP_dynamic"]["peak_following_error"]
            > 1.5 * m["poly_structural"]["WCP_dynamic"]["peak_following_error"])
    static = [r["WCP_static"]["peak_following_error"] for r in m.values()]
    assert max(static) == pytest.approx(min(static), rel=1e-6)
    for v in res:
        assert {p.name for p in (tmp_path / "large" / v).iterdir()} >= {"trace.csv", "metrics.json", "move.png"}


def test_move_with_plots(tmp_path):
    res = _load("move_with_plots").main(tmp_path / "move")
    # pinned: the time-aligned exact feedforward on the rigid machine, Y 0 -> 10 mm in the
    # optimised (short, acceleration-bound) t_T; 1 % covers linear-algebra differences between
    # machines. The peak over the whole run is the move's (the machine starts at rest: the rest
    # before the move adds nothing). The saved trace carries the same following error.
    t, e = res.following_error("Y")
    assert np.max(np.abs(e)) == pytest.approx(0.237e-6, rel=0.01)
    assert np.max(np.abs(e)) == res.metrics()["Y"]["peak_following_error"]
    lines = [l for l in (tmp_path / "move" / "trace.csv").read_text().splitlines() if not l.startswith("#")]
    data = np.array([l.split(",") for l in lines[1:]], float)
    assert np.allclose(data[:, lines[0].split(",").index("y_following_error_m")], e, rtol=0, atol=1e-18)


def test_frf_at_pose(tmp_path):
    """Fig. 3 of the A axis at Y = 0, A = 90 deg with a measured plant overlaid: the stand-in
    measurement (the simulated NC measurement of the machine with a 30 % softer gear; a shorter
    PRBS here than the example's default, its offset speed: the bearings slide, as the linearisation
    has them) shows its drive-train resonance where the linearised FRF
    of that softer machine has it, within the measurement's line spacing (an independent path:
    time simulation and estimation against the linearisation), and not where the model has it.
    The model's closed speed loop meets the tuner's requirements at the pose (PM >= 45 deg,
    GM >= 6 dB); its bandwidth pinned (deterministic linear algebra, 0.5 %)."""
    from feeddrive.studies.frf.measurement import MeasurementSettings

    ex = _load("frf_at_pose")
    settings = MeasurementSettings(n_bits=10, settle_periods=2, offset_speed=ex.STAND_IN.offset_speed)
    res = ex.main(out_dir=tmp_path / "frf", settings=settings)
    mt = res.metrics["A"]["linearised"]
    assert mt["A_pm_speed_deg"] >= 45.0 and mt["A_gm_speed_db"] >= 6.0
    assert mt["A_bw_speed_hz"] == pytest.approx(19.34, rel=0.005)   # -3 dB below the low-frequency asymptote
    meas = res.measured["A:plant"]
    model = res.results["A"]["linearised"].plant
    from feeddrive import load_machine
    import feeddrive as fd

    m = load_machine("reference")
    softer = fd.frf(m.with_values({"a_axis.gear_stiffness": 0.7 * m.a_axis.gear_stiffness}), ex.POSE, axis="A").plant
    spacing = 1.0 / ((2 ** settings.n_bits - 1) * m.sampling.speed_cycle)
    f_meas = ex.drive_resonance(meas.f, meas.H)
    assert abs(f_meas - ex.drive_resonance(softer.f, softer.H)) < spacing
    assert ex.drive_resonance(model.f, model.H) > f_meas + 2 * spacing
    assert (tmp_path / "frf" / "study" / "frf_A.png").is_file() and "A:plant:linearised" in res.deviations


def test_pose_sweep_map(tmp_path):
    """A 2 x 2 pose grid, serially: maps are drawn, and the tracked A drive mode at Y = 0, A = 90 deg
    is the modal analysis' own at that pose (``feeddrive modes``, docs/mbs_model.md: 102.8 Hz;
    1e-9: the same linearisation), the Y drive mode falls with the nut moving up the screw
    (141.6 Hz at Y = 0 to 139.4 Hz at Y = 0.8 m, A = 90 deg; 0.05 Hz, the docs' rounding)."""
    from feeddrive import load_machine
    from feeddrive.config.pose import Pose
    from feeddrive.mbs_models.assembly import build_machine
    from feeddrive.mbs_models.linearize import modal_analysis

    res = _load("pose_sweep_map").main(tmp_path / "sweep", y=(0.0, 0.8), a_deg=(0.0, 90.0), executor="serial")
    assert {"map_frequency", "map_bandwidth"} <= set(res.files)
    f_A, f_Y = res.grid("f_A_drive_tracked_hz"), res.grid("f_Y_drive_tracked_hz")
    modes = modal_analysis(build_machine(load_machine("reference"), Pose(y=0.0, a_deg=90.0), model="rigid"))
    direct = modes.frequencies_hz[modes.find("A drive train, in phase")[0]]
    assert f_A[0, 1] == pytest.approx(direct, rel=1e-9) and f_A[0, 1] == pytest.approx(102.8, abs=0.05)
    assert f_Y[0, 1] == pytest.approx(141.6, abs=0.05) and f_Y[1, 1] == pytest.approx(139.4, abs=0.05)


def test_gain_over_poses(tmp_path):
    table = _load("gain_over_poses").main(tmp_path / "gain", gains=(2.0, 3.0), angles=(90.0,), executor="serial")
    bw = table["A_bw_speed_hz"]
    assert len(table) == 2 and not table.failed
    assert bw[1] > bw[0]                        # a higher speed gain, a wider speed loop
    # the same case through the study function directly
    from feeddrive import load_machine
    from feeddrive.studies.frf import frf_case

    m = load_machine("reference").with_values({"axes.A.control.K_pn": 3.0})
    direct = frf_case(m, {"axes": ["A"], "n_freqs": 300, "a_deg": 90.0})
    assert bw[1] == pytest.approx(direct["A_bw_speed_hz"], rel=1e-12)


def test_parameter_study_dask(tmp_path):
    pytest.importorskip("distributed")
    table = _load("parameter_study_dask").main(tmp_path / "dask", workers=1, samples=2)
    assert len(table) == 6 and not table.failed
    f = table["f_Y_hz"]
    # the screw resonance grows with the screw stiffness (about as its square root, the slide
    # mass and the motors' reflected inertia being the same)
    k = table["y_axis.screw_stiffness"]
    lo, hi = f[k == 3e8].mean(), f[k == 5e8].mean()
    assert hi > lo and hi / lo < math.sqrt(5 / 3) + 1e-9


def test_fit_to_measurements(tmp_path):
    """The fit recovers the as-built machine's keys from its noisy measurements: within 0.5 %
    (0.1 dB and 1 deg of noise on 2 x 127 lines, a PRBS of 9 bits here), inside the fit's own 95 % interval, and the
    residual left is the noise (RMS within 20 % of the 0.1 dB added); fitted.toml loads back to the
    fitted machine."""
    import feeddrive as fd

    res, truth = _load("fit_to_measurements").main(tmp_path / "fit", n_bits=9)
    for p in res.parameters:
        assert p.value == pytest.approx(truth[p.key], rel=5e-3) and p.determined, p.key
        assert p.ci95[0] <= truth[p.key] <= p.ci95[1], p.key
    for r in res.residual_fit:
        assert r["magnitude_rms_db"] == pytest.approx(0.1, rel=0.2)
    assert fd.load_machine(tmp_path / "fit" / "fitted" / "fitted.toml").digest() == res.machine.digest()
