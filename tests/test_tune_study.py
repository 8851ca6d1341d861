"""Pose-robust tuning on the reference machine (rigid): files, equalisation, and the margins
re-evaluated independently of feeddrive.control.autotune (plant from the linearised model, loops
from feeddrive.control.freqresp and formulas written here)."""
import json
import math

import numpy as np
import pytest

from feeddrive import load_machine, reference_machine_path
from feeddrive.control.tune_data import TuneRequirements
from feeddrive.control.drive import DrivePars
from feeddrive.control.freqresp import (close_position_loops, close_speed_loops, delay_response, drive_responses,
                                        pi_response)
from feeddrive.control.mainsub import MainSubPars
from feeddrive.control.pi import PIPars
from feeddrive.mbs_models.assembly import build_machine
from feeddrive.mbs_models.linearize import linearize
from feeddrive.config.pose import Pose
from feeddrive.analysis.measurements import MeasuredFRF, write_frf_csv
from feeddrive.analysis.metrics import bandwidth, resonance_peak
from feeddrive.studies.tune import parse_pose_grid, run_tune_study, tune_axis

F = np.geomspace(1.0, 3900.0, 700)
POSES = (Pose(y=0.0, a_deg=0.0), Pose(y=0.3, a_deg=90.0))
REQ = TuneRequirements()


@pytest.fixture(scope="module")
def machine():
    return load_machine(reference_machine_path())


@pytest.fixture(scope="module")
def study(machine, tmp_path_factory):
    out = tmp_path_factory.mktemp("tune")
    mt, files = run_tune_study(machine, out, poses=POSES, frequencies=F, positioning=False, command="test")
    return mt, files, out


#: where the test reads the closed loops' zero-frequency gains, Hz (far below every loop's dynamics)
F0 = np.array([1e-4])


@pytest.fixture(scope="module")
def plants(machine, study):
    """Per pose and axis: (f, G, G_x) of the axis' drives on the tuner's (refined) grid of that pose,
    from the linearised model with an own ZOH of the current cycle, and (G, G_x) at :data:`F0`."""
    mt = study[0]
    out = {}
    Tc = machine.sampling.current_cycle
    for k, p in enumerate(POSES):
        model = build_machine(machine, p, "rigid")
        lin = linearize(model)
        for axis in ("Y", "A"):
            f = mt.loops[axis].cases[k].f
            assert mt.loops[axis].cases[k].name == p.label() and np.all(np.isin(F, f))   # a refinement of F
            names = machine.axis_drives(axis)
            fb = []
            for n in names:
                d = machine.drives[n]
                fb.append((f"scale:{n}" if axis == "Y" else f"encoder:{d.location}") if d.position_feedback == "direct"
                          else f"motor_angle:{n}")

            def plant(f):
                s = 2j * np.pi * f
                zoh = ((1 - np.exp(-s * Tc)) / (s * Tc))[:, None, None]
                G = lin.frf(f, inputs=names, outputs=[f"motor_speed:{n}" for n in names]) * zoh
                Gx = lin.frf(f, inputs=names, outputs=fb) * zoh
                for i, n in enumerate(names):
                    if machine.drives[n].position_feedback != "direct":
                        Gx[:, i, :] /= machine.motor_per_load(axis)
                return G, Gx

            out[(p, axis)] = (f, *plant(f), *plant(F0))
    return out


def _flatten(d, prefix=""):
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def test_pose_grid_parsing():
    poses = parse_pose_grid("Y=0,0.3;A=0,90")
    assert [(p.y, round(p.a_deg, 9)) for p in poses] == [(0.0, 0.0), (0.0, 90.0), (0.3, 0.0), (0.3, 90.0)]
    assert parse_pose_grid("A=45") == (Pose(y=0.0, a_deg=45.0),)
    with pytest.raises(ValueError, match="pose grid"):
        parse_pose_grid("Y=0;Y=1")
    with pytest.raises(ValueError, match="pose grid"):
        parse_pose_grid("Z=1")


def test_tuned_file_changes_only_controller_keys(machine, study):
    mt, files, out = study
    assert files["machine"] == out / f"{machine.name}_tuned.toml"
    tuned = load_machine(files["machine"])
    assert tuned == mt.tuned
    a, b = _flatten(machine.to_dict()), _flatten(tuned.to_dict())
    assert a.keys() == b.keys()
    changed = {k for k in a if a[k] != b[k]}
    allowed = {f"drives.{n}.control.{key}" for n in machine.drives for key in ("K_pn", "T_nn", "current_filters", "K_v")}
    assert changed and changed <= allowed
    assert {k.rsplit(".", 1)[1] for k in changed} >= {"K_pn", "K_v", "current_filters"}


def test_axis_groups_share_settings_and_common_K_v(machine, study):
    mt, files, _ = study
    tuned = load_machine(files["machine"])
    for axis in ("Y", "A"):
        cs = [tuned.drives[n].control for n in machine.axis_drives(axis)]
        assert len({(c.K_pn, c.T_nn, c.current_filters) for c in cs}) == 1
    kv = {tuned.drives[n].control.K_v for n in tuned.drives}
    assert kv == {mt.K_v}
    assert mt.K_v == pytest.approx(min(mt.K_v_feasible.values()))
    for r in mt.results.values():
        assert all(e.K_v == mt.K_v for e in r.after)


def _own_E(drives, ms, f):
    """Loop matrix factor E (torques per motor speed) of the speed loops, written out here."""
    rs = [drive_responses(d, f) for d in drives]
    n = len(drives)
    names = [d.name for d in drives]
    kT = np.array([r.k_T for r in rs])
    Cn = np.stack([r.C_n for r in rs], axis=1)
    Q = np.zeros((f.size, n, n), complex)
    for p in ms:
        m, s, w = names.index(p.main), names.index(p.sub), p.weighting
        Ceq = pi_response(PIPars(p.K_pp, p.T_np, p.T_s), f) * delay_response(1, p.T_s, f)
        Q[:, m, m] -= Ceq * (1 - w)
        Q[:, m, s] += Ceq * w
        Q[:, s, m] += Ceq * (1 - w)
        Q[:, s, s] -= Ceq * w
    # i_cmd = C/kT (e + Q kT i_cmd)  ->  i_cmd = (I - C Q)^-1 C/kT e   (C diag)
    A = np.linalg.solve(np.eye(n)[None] - Cn[:, :, None] * Q, (Cn / kT)[:, :, None] * np.eye(n)[None])
    fwd = np.stack([r.T_i * r.H_n * r.D_n for r in rs], axis=1) * kT
    B = fwd[:, :, None] * A
    E = B * np.stack([r.M_n for r in rs], axis=1)[:, None, :]
    E[:, range(n), range(n)] += np.stack([r.Y_e for r in rs], axis=1) * kT
    F_n = np.stack([r.F_n for r in rs], axis=1)
    return E, B * F_n[:, None, :]


def _crossing_checks(f, L):
    """(phase margin as distance from -1, smallest gain margin at |L| < 1, encirclement count)."""
    mag = 20 * np.log10(np.abs(L))
    ph = np.degrees(np.unwrap(np.angle(L)))
    pms = []
    for i in np.nonzero(np.sign(mag[:-1]) != np.sign(mag[1:]))[0]:
        t = mag[i] / (mag[i] - mag[i + 1])
        p = ph[i] + t * (ph[i + 1] - ph[i])
        pms.append(abs(p % 360 - 180))       # angular distance of the crossing from -180 deg
    gms, net = [], 0
    for k in range(int(np.floor((ph.min() - 180) / 360)), int(np.ceil((ph.max() + 180) / 360)) + 1):
        d = ph + 180 - 360 * k
        for i in np.nonzero(np.sign(d[:-1]) != np.sign(d[1:]))[0]:
            t = d[i] / (d[i] - d[i + 1])
            m = mag[i] + t * (mag[i + 1] - mag[i])
            if m < 0:
                gms.append(-m)
            else:
                net += 1 if d[i + 1] < d[i] else -1
    return min(pms, default=math.inf), min(gms, default=math.inf), net


@pytest.mark.parametrize("axis", ["Y", "A"])
def test_margins_hold_at_every_pose_reevaluated_independently(machine, study, plants, axis):
    mt, files, _ = study
    tuned = load_machine(files["machine"])
    names = machine.axis_drives(axis)
    bw_new, bw_ref = [], []
    for m_, store in ((tuned, bw_new), (machine, bw_ref)):
        drives = [DrivePars.from_machine(m_, n) for n in names]
        ms = [MainSubPars.from_machine(m_, p) for p, c in m_.main_sub.items() if c.main in names]
        for p in POSES:
            f, G, Gx, G0, Gx0 = plants[(p, axis)]
            T = close_speed_loops(G, f, drives, ms)
            Tax = T.sum(axis=2)
            # the references: the closed loops' zero-frequency gains, from the plant at F0
            ref = np.abs(close_speed_loops(G0, F0, drives, ms).sum(axis=2)[0])
            ref_x = np.abs(close_position_loops(G0, F0, drives, ms, Gx0).sum(axis=2)[0])
            store.append(min(bandwidth(f, Tax[:, i], reference=ref[i]) for i in range(len(names))))
            if m_ is machine:
                continue
            E, BF = _own_E(drives, ms, f)
            # the test's own loop algebra reproduces freqresp's closed loop
            T_own = G @ np.linalg.solve(np.eye(len(names))[None] + E @ G, BF)
            assert np.allclose(T_own, T, rtol=1e-8, atol=1e-10)
            assert max(resonance_peak(f, Tax[:, i], reference=ref[i]).relative_db
                       for i in range(len(names))) <= REQ.max_peak_db + 1e-3
            # symmetric modes of the axis: ones, gantry antiphase, main/sub antiphase (A)
            if axis == "Y":
                V = np.array([[1, 1], [1, -1]]).T / math.sqrt(2)
            else:   # order left_main, left_sub, right_main, right_sub
                V = np.array([[1, 1, 1, 1], [1, 1, -1, -1], [1, -1, 1, -1], [1, -1, -1, 1]]).T / 2.0
            LE = E @ G
            for j in range(V.shape[1]):
                L = np.einsum("i,fij,j->f", V[:, j], LE, V[:, j])
                pm, gm, net = _crossing_checks(f, L)
                assert pm >= REQ.phase_margin_deg - 0.3, (p, j, pm)
                assert gm >= REQ.gain_margin_db - 0.05, (p, j, gm)
                assert net == 0, (p, j)
            # position loop: closed by freqresp, every drive's fed-back position
            Tx = close_position_loops(G, f, drives, ms, Gx).sum(axis=2)
            assert max(resonance_peak(f, Tx[:, i], reference=ref_x[i]).relative_db for i in range(len(names))) \
                <= REQ.position_peak_db + REQ.position_tolerance_db + 1e-3
    # the worst-pose bandwidth is at least that of the shipped gains
    assert min(bw_new) >= min(bw_ref)
    r = mt.results[axis]
    assert r.worst_bandwidth_hz == pytest.approx(min(bw_new), rel=1e-6)
    assert r.worst_bandwidth_before_hz == pytest.approx(min(bw_ref), rel=1e-6)


def test_report_and_outputs(machine, study):
    mt, files, out = study
    text = (out / "report.md").read_text()
    for p in POSES:
        assert text.count(f"| {p.label()} |") == 2     # one row per axis
    for axis in ("Y", "A"):
        png = out / f"bode_{axis}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"](bode_{axis}.png)" in text
    assert f"{machine.name}_tuned.toml" in text
    rows = [r for r in (out / "cases.csv").read_text().strip().splitlines() if not r.startswith("#")]
    assert len(rows) == 1 + 2 * len(POSES)       # the header and one row per axis and pose
    summ = json.loads((out / "summary.json").read_text())
    assert summ["summary"]["K_v_1_per_s"] == pytest.approx(mt.K_v)
    for axis in ("Y", "A"):
        after = summ["axes"][axis]["after"]
        assert [e["name"] for e in after] == [p.label() for p in POSES]
        assert all(e["phase_margin_deg"] >= REQ.phase_margin_deg - 1e-9 for e in after)


def test_measured_frf_joins_the_cases(machine, plants, tmp_path):
    """A 'measured' plant 5 % softer than the model: its resonances join the clusters, its loop meets the margins."""
    f, G = plants[(POSES[0], "Y")][:2]
    H = G.sum(axis=2)[:, 0]
    f_meas = np.geomspace(2.0, 3000.0, 900)
    H_meas = np.interp(np.log(f_meas / 0.95), np.log(f), H.real) + 1j * np.interp(np.log(f_meas / 0.95), np.log(f), H.imag)
    path = write_frf_csv(tmp_path / "meas.csv", MeasuredFRF.from_complex(f_meas, H_meas, name="meas"))
    r = tune_axis(machine, "Y", POSES[:1], measured={POSES[0]: path}, frequencies=F)
    names = [e.name for e in r.after]
    assert names == [POSES[0].label(), f"measured {POSES[0].label()}"]
    members = {m[0]: m[1] for c in r.clusters for m in c.members if c.f_lo <= m[1] <= c.f_hi}
    assert f"measured {POSES[0].label()}" in members
    # the measured case is the SISO loop of one drive on the measured plant
    tuned = machine.with_values(r.machine_values())
    d = DrivePars.from_machine(tuned, "Y1")
    rs = drive_responses(d, f_meas)
    L = (rs.T_i * rs.H_n * rs.D_n * rs.C_n * rs.M_n + rs.k_T * rs.Y_e) * H_meas
    pm, gm, net = _crossing_checks(f_meas, L)
    assert pm >= REQ.phase_margin_deg - 0.3 and gm >= REQ.gain_margin_db - 0.05 and net == 0


def test_cli_tune_and_infeasible_message(machine, tmp_path, capsys):
    from feeddrive.cli.main import main

    out = tmp_path / "cli"
    assert main(["tune", "--axis", "Y", "--poses", "A=0", "--no-positioning", "--out", str(out)]) == 0
    tuned = load_machine(out / "reference_tuned.toml")
    assert tuned.drives["Y1"].control.K_pn != machine.drives["Y1"].control.K_pn
    # interpolating axes keep equal K_v: Y's is capped by the present A K_v
    assert tuned.drives["Y1"].control.K_v <= machine.drives["A_left_main"].control.K_v + 1e-12
    assert {tuned.drives[n].control.K_v for n in tuned.drives} == {tuned.drives["Y1"].control.K_v}
    capsys.readouterr()
    code = main(["tune", "--axis", "Y", "--poses", "A=0", "--no-positioning", "--phase-margin", "89",
                 "--min-bandwidth", "1000", "--out", str(tmp_path / "bad")])
    err = capsys.readouterr().err
    assert code == 1
    assert "Y=0 m, A=0 deg" in err and "resonance" in err and "1000" in err
    assert main(["tune", "--axis", "Y", "--measured", "A=0=" + str(tmp_path / "missing.csv"),
                 "--out", str(tmp_path / "x")]) == 1
    assert "missing.csv" in capsys.readouterr().err


def test_model_both_tunes_on_rigid_and_flexible_cases(coarse_flexible_machine, coarse_modal_models):
    """``model="both"``: one case per pose and variant, labelled so; each case is the plant of its
    variant (the rigid case equals a rigid-only case set's, the flexible one a flexible-only's)."""
    from feeddrive.studies.tune import axis_cases

    m, pose = coarse_flexible_machine, [POSES[0]]
    both = axis_cases(m, "Y", pose, "both", frequencies=F, modal_models=coarse_modal_models)
    assert [c.name for c in both] == [f"{POSES[0].label()}, rigid", f"{POSES[0].label()}, flexible"]
    for case, variant in zip(both, ("rigid", "flexible")):
        (alone,) = axis_cases(m, "Y", pose, variant, frequencies=F, modal_models=coarse_modal_models)
        assert alone.name == POSES[0].label()
        np.testing.assert_array_equal(case.f, alone.f)
        np.testing.assert_array_equal(case.G, alone.G)
    with pytest.raises(ValueError, match="expected one of rigid, flexible, both"):
        axis_cases(m, "Y", pose, "stiff", frequencies=F)
