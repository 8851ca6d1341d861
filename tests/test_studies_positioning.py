"""Positioning study (paper Fig. 5) on the rigid machine model, small moves.

The machine is the reference machine with the A speed-loop gain lowered to K_pn = 1.0 N m s/rad:
with the committed 2.1 N m s/rad the A loops of the rigid Exudyn machine (guides 2e9 N/m) go into
a 12.5 Hz limit cycle at standstill (found here; reported). Every other value is the reference.
Where a claim is one of the machine without its Coulomb friction (the static rest and the
coupling's lumped order: the friction's pre-sliding makes the rest after a move depend on how it
ended, and the lumped estimate has no guides), it is checked on the same study of the machine
without it (``study_without_coulomb``).
"""
import csv
import json
import math

import numpy as np
import pytest

from feeddrive import load_machine, reference_machine_path
from feeddrive.config.pose import Pose
from feeddrive.analysis.measurements import MeasuredTrace, read_trace_csv, write_trace_csv
from feeddrive.studies.positioning import (FEEDFORWARD_VARIANTS, METRIC_FIELDS, MoveVariant, plan_moves,
                                           positioning_case, run_positioning_study)
from feeddrive.parameter_study.registry import default_registry

Y_MOVE = (0.0, 0.01)          # m
A_MOVE_DEG = (0.0, 3.0)       # deg
# the record after the move: the bearings' Coulomb friction doubles the untimed variant's A
# error after its overshoot (the axis reverses against the held sliding force of the friction
# feedforward: 17.1 against 8.9 arcsec 50 ms after the move) and it settles 0.160 s after the
# move (0.135 s without the friction)
T_PRE, T_SETTLE = 0.2, 0.2    # s
ARCSEC = math.pi / 648000.0


def _data(fh):
    """The lines of a CSV file feeddrive wrote without its ``#`` header lines (what produced it)."""
    return (line for line in fh if not line.startswith("#"))


@pytest.fixture(scope="module")
def machine():
    m = load_machine(reference_machine_path())
    return m.with_values({f"drives.{n}.control.K_pn": 1.0 for n in m.axis_drives("A")})


@pytest.fixture(scope="module")
def study(machine, tmp_path_factory):
    out = tmp_path_factory.mktemp("positioning")
    res = run_positioning_study(machine, out, y_move=Y_MOVE, a_move_deg=A_MOVE_DEG, t_pre=T_PRE,
                                t_settle=T_SETTLE, feedforwards=("scurve_standard", "poly_exact_untimed", "poly_exact"))
    return res, out


@pytest.fixture(scope="module")
def study_without_coulomb(machine):
    return run_positioning_study(machine.without_coulomb_friction(), None, y_move=Y_MOVE, a_move_deg=A_MOVE_DEG,
                                 t_pre=T_PRE, t_settle=T_SETTLE, figure=False,
                                 feedforwards=("scurve_standard", "poly_exact_untimed", "poly_exact"))


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(_data(fh)))


def test_study_runs_and_writes_its_files(study):
    res, out = study
    rows, runs = res
    assert len(runs) == 9 and len(rows) == 45          # 3 scenarios x 3 variants x (Y, A, WCP whole, dynamic, static)
    assert set(res.scenarios) == {"joint", "a_only", "y_only"}
    assert res.plan.t_T_source == "optimal" and res.plan.limit_ratios["A.acceleration"] == pytest.approx(1.0)
    assert (out / "positioning.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(list((out / "traces").glob("*.csv"))) == 9
    table = _rows(out / "metrics.csv")
    assert len(table) == 45 and set(METRIC_FIELDS) <= set(table[0])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["summary"]["t_T_s"] == pytest.approx(res.plan.t_T)
    assert len(summary["summary"]["metrics"]) == 45
    report = (out / "report.md").read_text()
    assert "![positioning.png](positioning.png)" in report and "## Metrics" in report
    assert "| joint | poly_exact | Y (um) |" in report and "| joint | poly_exact | WCP_dynamic (um) |" in report
    assert "(a) joint, Y" in str(res) and res.summary()["t_T_s"] == summary["summary"]["t_T_s"]
    from matplotlib.figure import Figure

    assert isinstance(res.plot(), Figure)


def test_metrics_agree_with_the_saved_traces(study):
    """Recompute peak/RMS following error and the settling time from the CSV files alone."""
    res, out = study
    table = {(r["scenario"], r["feedforward"], r["axis"]): r for r in _rows(out / "metrics.csv")}
    tr = read_trace_csv(out / "traces" / "joint_scurve_standard.csv")
    t_S, t_E = float(tr.metadata["t_S"]), float(tr.metadata["t_E"])
    sel = tr.t >= t_S - 1e-12
    e = tr["y_reference_m"] - tr["y_actual_m"]
    np.testing.assert_allclose(e, tr["y_following_error_m"], rtol=0, atol=1e-15)
    row = table[("joint", "scurve_standard", "Y")]
    assert float(row["peak_following_error"]) == pytest.approx(np.max(np.abs(e[sel])), rel=1e-12)
    assert float(row["rms_following_error"]) == pytest.approx(np.sqrt(np.mean(e[sel] ** 2)), rel=1e-12)
    # settling: the last sample outside the band, by a plain loop (the metric interpolates)
    end = tr["y_reference_m"][-1]
    last_out = max(i for i in range(tr.t.size) if abs(tr["y_actual_m"][i] - end) > 1e-6)
    dt = tr.t[1] - tr.t[0]
    # Y settles before the move ends (the standard feedforward compensates the guides' friction
    # with the plant's own law): 0, the metric counts from the end of the move
    assert float(row["settling_time"]) == pytest.approx(max(tr.t[last_out] - t_E, 0.0), abs=dt)
    # A leaves its band after the end (measured 34 ms)
    row = table[("joint", "scurve_standard", "A")]
    end, band = tr["a_reference_rad"][-1], float(row["tolerance"])
    last_out = max(i for i in range(tr.t.size) if abs(tr["a_actual_rad"][i] - end) > band)
    assert float(row["settling_time"]) == pytest.approx(tr.t[last_out] - t_E, abs=dt)
    assert float(row["settling_time"]) > 0.01
    # the standstill axis: peak disturbance is its largest deviation from the rest position
    tr = read_trace_csv(out / "traces" / "a_only_scurve_standard.csv")
    sel = tr.t >= t_S - 1e-12
    dev = tr["y_actual_m"][sel] - tr["y_actual_m"][0]
    assert float(table[("a_only", "scurve_standard", "Y")]["peak_disturbance"]) == pytest.approx(
        np.max(np.abs(dev)), rel=1e-12)


def test_exact_feedforward_cuts_the_peak_following_error_of_the_joint_move(study):
    """Measured (10 mm / 3 deg joint move, t_T = 0.248 s): peak following error Y 5.18 um with the
    s-curve + standard feedforward, 2.73 um with the polynomial + time-aligned exact feedforward
    (factor 1.90); A 9.76 vs 8.01 arcsec (factor 1.22). The exact feedforward removes the
    lumped-model part of the error (screw and gear deflection, the coupling through
    m_L e cos phi_L); what stays comes from dynamics the lumped model lacks (guides, canting,
    main-sub, backlash). Bounds: at least 25 % (Y) and 5 % (A) less. (On the reference move,
    0.1 m / 30 deg, the polynomial's peak torque is 10.5 N m per motor, below the reference's
    14 N m main-sub tension; with a tension below it a sub's mesh crosses its backlash and the
    A peak of the exact feedforward exceeds the s-curve's: tests/test_pinned_figures.py.)"""
    res, _ = study
    for axis, bound in (("Y", 0.75), ("A", 0.95)):
        std = res.metric("joint", "scurve_standard", axis, "peak_following_error")
        exact = res.metric("joint", "poly_exact", axis, "peak_following_error")
        assert exact < bound * std, (axis, exact, std)


def test_unaligned_exact_feedforward_leads_by_the_measurement_delay(study, machine):
    """Without time alignment (the paper's way) the position loop compares the setpoint with a
    measurement one position cycle old and drives the axis ahead of the reference by about that
    delay: a following error of about -v_peak T_p (hand estimate). Measured 111 um vs 99 um."""
    res, _ = study
    from feeddrive.flatness.transition import polynomial_peak_factors
    run = res.runs[("joint", "poly_exact_untimed")]
    c_v, _ = polynomial_peak_factors(4)
    v_peak = (Y_MOVE[1] - Y_MOVE[0]) * c_v / res.plan.t_T
    lead = v_peak * machine.sampling.measurement_delay * machine.sampling.position_cycle
    e = run.error("Y")
    assert e.min() < 0 and 0.7 * lead < -e.min() < 1.5 * lead
    assert res.metric("joint", "poly_exact_untimed", "Y", "overshoot") > 1e-6      # it runs past the end (15 um)


@pytest.mark.parametrize("ff", ["poly_exact_untimed", "poly_exact"])
def test_exact_variants_settle_into_the_tolerance_band(study, ff):
    res, _ = study
    for scenario in ("joint", "a_only", "y_only"):
        run = res.runs[(scenario, ff)]
        for axis, tol in (("Y", 1e-6), ("A", ARCSEC)):
            st = res.metric(scenario, ff, axis, "settling_time")
            assert math.isfinite(st), (scenario, axis)
            assert res.metric(scenario, ff, axis, "final_error") < tol
            after = run.t >= run.t_E + st + 1e-9
            end = run.reference[axis][-1]
            assert np.all(np.abs(run.actual[axis][after] - end) <= tol), (scenario, axis)


def test_wcp_split_static_part_is_where_the_machine_comes_to_rest(study, study_without_coulomb, machine):
    """The static part of the WCP deviation is the machine at rest at each reference pose
    (static solutions, the friction's bristles unloaded); the forward simulation of the machine
    without Coulomb friction must settle onto it: at the end of the record the whole deviation
    equals the static one at the end pose of a model built there (an independent static solve)
    to what the axes' own final errors move the WCP (|e_Y| + |r| |e_A|, r the WCP's distance from
    the A axis) plus 0.1 nm, and the dynamic part is zero at the start. The split is a vector one:
    whole <= dynamic + static at every sample, with the friction too. With the friction a move
    that ends without reversing leaves the bristles at their limit (measured after the Y moves:
    the guides hold 597 N per column, 99.5 % of F_c / 2), and the machine rests there: the WCP
    0.93 to 0.95 um (z) off the static solution after the joint and the Y move, not after the A move
    (the guides then hold 8 N)."""
    from feeddrive.mbs_models.assembly import build_machine

    res, _ = study
    for scenario in ("joint", "a_only", "y_only"):
        run = res.runs[(scenario, "poly_exact")]
        assert np.all(run.error("WCP") <= run.error("WCP_dynamic") + run.error("WCP_static") + 1e-15)
    res = study_without_coulomb
    for scenario in ("joint", "a_only", "y_only"):
        run = res.runs[(scenario, "poly_exact")]
        mv = res.plan.moves(scenario)
        end = build_machine(machine, Pose.from_radians(mv["Y"][1], mv["A"][1]), model="rigid")
        v = end.sensor_values(["wcp:y", "wcp:z"])
        start = build_machine(machine, Pose.from_radians(mv["Y"][0], mv["A"][0]), model="rigid")
        w0 = start.sensor_values(["wcp:y", "wcp:z"])
        c_y, c_z = start.rest_axis_centre
        da = mv["A"][1] - mv["A"][0]
        r_y, r_z = w0["wcp:y"] - c_y, w0["wcp:z"] - c_z
        nominal = np.array([c_y + mv["Y"][1] - mv["Y"][0] + math.cos(da) * r_y - math.sin(da) * r_z,
                            c_z + math.sin(da) * r_y + math.cos(da) * r_z])
        static_end = np.array([v["wcp:y"], v["wcp:z"]]) - nominal
        slack = abs(run.error("Y")[-1]) + math.hypot(r_y, r_z) * abs(run.error("A")[-1]) + 1e-10
        np.testing.assert_allclose(run.wcp_error[-1], static_end, rtol=0, atol=slack)
        np.testing.assert_allclose(run.wcp_static[-1], static_end, rtol=1e-6, atol=1e-12)
        assert np.all(run.error("WCP") <= run.error("WCP_dynamic") + run.error("WCP_static") + 1e-15)
        assert run.error("WCP_dynamic")[0] < 1e-9 and run.error("WCP_static")[0] < 1e-12
        assert res.metric(scenario, "poly_exact", "WCP_static", "final_error") == pytest.approx(
            np.linalg.norm(static_end), rel=1e-6, abs=1e-12)


def _lumped_cross_disturbance(machine, plan, moving):
    """Peak deviation of the standing axis on the linear plant of feeddrive.control (no Exudyn):
    the drives' screw / gear stars with the same controller bank, the other axis' planned s-curve
    acting through the coupling terms of the lumped model as motor torques on the standing axis:
    Y: F = -m_L e (cos phi phi'' - sin phi phi'^2), M = F p / 2 pi; A: M_L = -m_L e cos(phi) y'',
    M = M_L / i_G, split over the axis' drives."""
    from feeddrive.control import AxisSetpoints, ControllerBank
    from feeddrive.simulation.lumped_plant import machine_plant, simulate_lumped_plant as simulate

    lp = machine.lumped_model
    t_end = plan.t_E + 0.1
    t = np.arange(0.0, t_end + 0.01, 1e-4)
    variant = FEEDFORWARD_VARIANTS["scurve_standard"]
    traj = plan.trajectory(variant, "a_only" if moving == "A" else "y_only", machine, t)
    phi = traj["A"]
    if moving == "A":
        load = -lp.m_L * lp.e * (np.cos(phi[0]) * phi[2] - np.sin(phi[0]) * phi[1] ** 2)   # N on y
        motor = load * lp.p / (2 * math.pi)
        standing = "Y"
    else:
        motor = -lp.m_L * lp.e * np.cos(phi[0]) * traj["Y"][2] / lp.i_G                 # N m on phi_L
        standing = "A"
    names = list(machine.drives)
    drives = [names.index(n) for n in machine.axis_drives(standing)]

    def disturbance(tt):
        out = np.zeros(len(names))
        out[drives] = np.interp(tt, t, motor) / len(drives)
        return out
    bank = ControllerBank.from_machine(machine, [AxisSetpoints("Y", 0.0), AxisSetpoints("A", 0.0)], t_end=t_end)
    sim = simulate(bank, machine_plant(machine), t_end, disturbance=disturbance)
    plant = machine_plant(machine)
    load_pos = sim.x @ plant.C_load.T
    return float(np.max(np.abs(load_pos[:, drives[0]])))


def test_cross_axis_disturbance_is_physical_and_of_the_lumped_order(study_without_coulomb, machine):
    """The s-curve of one axis disturbs the other through m_L e cos(phi_L): measured on the rigid
    machine without its Coulomb friction 1.05 um (Y while A moves) and 3.58 arcsec (A while Y
    moves); the plant-free lumped estimate gives 0.79 um and 3.41 arcsec (ratios 1.33 and 1.05;
    the rigid machine adds the guides, canting and the slide's reaction to the A motors). The
    exact feedforward includes the coupling and cuts it (measured to 0.097 / 0.052 um and 0.31 /
    0.17 arcsec, paper-like / aligned). On the machine without its Coulomb friction (the lumped
    estimate has no guides to stand on); with it the standing Y stands on the guides' bristles,
    which carry the coupling force (448 N at the peak, the slide 1.86 um on them), and reads
    2.51 um against the lumped 0.61 um."""
    res = study_without_coulomb
    bare = machine.without_coulomb_friction()
    for moving, standing, scale in (("A", "Y", 1e-6), ("Y", "A", ARCSEC)):
        scenario = "a_only" if moving == "A" else "y_only"
        d_std = res.metric(scenario, "scurve_standard", standing, "peak_disturbance")
        estimate = _lumped_cross_disturbance(bare, res.plan, moving)
        assert d_std > 0.3 * scale                                           # clearly non-zero
        assert 0.6 < d_std / estimate < 1.6, (standing, d_std, estimate)
        for ff in ("poly_exact_untimed", "poly_exact"):
            assert res.metric(scenario, ff, standing, "peak_disturbance") < 0.5 * d_std


def test_transition_time_that_keeps_the_meshes_in_contact(machine):
    """keep_contact caps the exact feedforward's A torque at n M_p / max(w, 1 - w) (every sub mesh
    keeps its flank): with 2 N m tension (cap 8 N m) the default moves need longer, and at the
    planned t_T the lumped model's peak |M_A|, evaluated here directly, is the cap to the grid
    resolution of the search (0.1 %); with the reference tension (14 N m, cap 56 N m) the
    default moves' t_T is the unconstrained one (their peak |M_A| is 43 N m)."""
    from feeddrive.flatness import YAModel
    from feeddrive.flatness.transition import contact_torque, joint_move

    y_move, a_move = (0.0, 0.1), (0.0, math.radians(30.0))
    free = plan_moves(machine, y_move, a_move)
    assert contact_torque([(14.0, 0.5), (14.0, 0.5)]) == 56.0
    assert plan_moves(machine, y_move, a_move, keep_contact=True).t_T == pytest.approx(free.t_T, rel=1e-9)
    weak = machine.with_values({f"main_sub.{p}.tension_torque": 2.0 for p in machine.main_sub})
    plan = plan_moves(weak, y_move, a_move, keep_contact=True)
    assert plan.t_T > 1.2 * free.t_T and plan.limit_ratios["A.contact"] == pytest.approx(1.0, abs=1e-3)
    t = np.linspace(0.0, plan.t_T, 4001)
    Y, PHI = joint_move(t, plan.t_T, y_move, a_move)
    peak = np.max(np.abs(YAModel(**weak.lumped()).feedforward(t, Y[:5], PHI[:5])["M_A"]))
    assert peak == pytest.approx(8.0, rel=1e-3)
    with pytest.raises(ValueError, match="keep_contact: expected main-sub pairs on A with tension_torque > 0"):
        plan_moves(machine.with_values({f"main_sub.{p}.tension_torque": 0.0 for p in machine.main_sub}),
                   y_move, a_move, keep_contact=True)


def test_positioning_case_for_parameter_studies(machine):
    assert default_registry().resolve("positioning") is positioning_case
    out = positioning_case(machine, {"y_move": (0.0, 0.002), "a_move_deg": (0.0, 0.0), "scenarios": ["y_only"],
                                     "feedforwards": ["scurve_standard"], "t_pre": 0.03, "t_settle": 0.05,
                                     "axes": ["Y"]})
    assert set(out) == {"t_T"} | {f"y_only.scurve_standard.Y.{m}" for m in METRIC_FIELDS}
    assert out["t_T"] > 0 and out["y_only.scurve_standard.Y.peak_following_error"] > 0
    assert math.isnan(out["y_only.scurve_standard.Y.peak_disturbance"])    # Y moves here
    with pytest.raises(ValueError, match="unknown setting 'speed'"):
        positioning_case(machine, {"speed": 1})


def test_positioning_runs_as_a_parameter_study(machine, tmp_path, monkeypatch):
    from feeddrive.parameter_study.study import ParameterStudy
    monkeypatch.setenv("MPLBACKEND", "Agg")
    study = ParameterStudy("positioning", machine, settings={
        "y_move": [0.0, 0.002], "a_move_deg": [0.0, 0.0], "scenarios": ["y_only"], "feedforwards": ["scurve_standard"],
        "t_pre": 0.03, "t_settle": 0.05, "axes": ["Y"]}, parameters={"drives.Y1.control.K_v": [20.0, 40.0],
                                                                     "drives.Y2.control.K_v": [20.0, 40.0]})
    table, info = study.run(tmp_path / "ps", executor="serial", cache=False, progress=False, figures=False)
    assert info.n_ok == 2
    rms = table["y_only.scurve_standard.Y.rms_following_error"]
    assert rms[0] > rms[1] > 0        # the stiffer position loop follows closer


def test_measured_trace_overlay_and_deviation(machine, tmp_path):
    kw = dict(y_move=(0.0, 0.002), a_move_deg=(0.0, 0.5), scenarios=["joint"], feedforwards=["scurve_standard"],
              t_pre=0.03, t_settle=0.05)
    first = run_positioning_study(machine, None, **kw)
    run = first.runs[("joint", "scurve_standard")]
    t = run.t - run.t_S
    keep = t >= 0
    offset = 2e-7                                             # a measurement 0.2 um off the simulation
    path = write_trace_csv(tmp_path / "meas.csv", MeasuredTrace(t[keep][::4], {
        "following_error_m": run.error("Y")[keep][::4] + offset}, metadata={"axis": "Y"}))
    res = run_positioning_study(machine, tmp_path / "out", measured={"a": path}, **kw)
    d = res.measured["a"]
    assert d["column"] == "following_error_m" and d["feedforward"] == "scurve_standard"
    assert d["mean"] == pytest.approx(-offset, rel=1e-6) and d["rms"] == pytest.approx(offset, rel=1e-6)
    assert "## Measured traces" in (tmp_path / "out" / "report.md").read_text()
    with pytest.raises(ValueError, match="unknown panel 'e'"):
        run_positioning_study(machine, None, measured={"e": path}, **kw)


def test_bad_inputs_are_named(machine):
    with pytest.raises(ValueError, match="differs from the start of the moves"):
        run_positioning_study(machine, None, pose=Pose(y=0.1, a_deg=0.0))
    with pytest.raises(ValueError, match="unknown scenario 'both'"):
        run_positioning_study(machine, None, scenarios=["both"])
    with pytest.raises(ValueError, match="unknown feedforward variant 'magic'"):
        run_positioning_study(machine, None, feedforwards=["magic"])
    with pytest.raises(ValueError, match="shorter than the s-curve of axis A"):
        plan_moves(machine, (0.0, 0.1), (0.0, math.radians(30.0)), t_T=0.1)
    with pytest.raises(ValueError, match="move of A has zero length"):
        run_positioning_study(machine, None, a_move_deg=(0.0, 0.0), scenarios=["a_only"])
    with pytest.raises(ValueError, match="trajectory"):
        MoveVariant("x", "spline", "exact")
