"""Pose sweeps: serial and process executors give the same table; the metrics follow the
independent modal analysis; the ``feeddrive sweep`` command line."""
import json
import math

import numpy as np
import pytest

from feeddrive import load_machine, reference_machine_path
from feeddrive.mbs_models.linearize import modes
from feeddrive.config.pose import Pose
from feeddrive.parameter_study.registry import default_registry
from feeddrive.studies.sweep import pose_case, run_pose_sweep
from feeddrive.cli.sweep import parse_range


@pytest.fixture(scope="module")
def machine():
    return load_machine(reference_machine_path())


def test_serial_and_processes_give_the_same_table(machine, tmp_path):
    a = [0.0, 45.0, 90.0, 135.0]
    ser = run_pose_sweep(machine, tmp_path / "s", a_deg=a, y=(0.0, 0.2), executor="serial")
    par = run_pose_sweep(machine, tmp_path / "p", a_deg=a, y=(0.0, 0.2), executor="processes", workers=2)
    assert ser.table == par.table and len(ser.table) == 8
    assert ser.wall_seconds > 0 and "processes" in par.executor
    assert (tmp_path / "s" / "pose_sweep.csv").read_text() == (tmp_path / "p" / "pose_sweep.csv").read_text()
    for name in ("sweep_modes.png", "sweep_bandwidth.png", "report.md", "summary.json"):
        assert (tmp_path / "s" / name).stat().st_size > 100
    assert json.loads((tmp_path / "p" / "summary.json").read_text())["n_poses"] == 8
    # rows: y outer, A inner
    assert list(ser.table["settings.a_deg"]) == a * 2 and list(ser.table["settings.y"]) == [0.0] * 4 + [0.2] * 4


def test_pose_case_modes_are_the_modal_analysis(machine):
    out = pose_case(machine, {"y": 0.1, "a_deg": 30.0})
    r = modes(machine, Pose(y=0.1, a_deg=30.0), "rigid", backlash=False)
    el = [f for f in r.frequencies_hz if f >= 1.0]
    assert [out[f"f_mode{i}_hz"] for i in range(1, 4)] == pytest.approx(el[:3], rel=1e-9)
    f_y = [f for f, l in zip(r.frequencies_hz, r.labels) if l == "Y drive train, in phase"][0]
    assert out["f_Y_drive_hz"] == pytest.approx(f_y, rel=1e-9)
    assert 20 < out["Y_bw_speed_hz"] < 200 and math.isfinite(out["A_gm_speed_db"])


def test_registry_has_frf_and_pose_sweep():
    reg = default_registry()
    assert reg.resolve("pose_sweep") is pose_case
    assert reg.resolve("frf").__name__ == "frf_case"


def test_parse_range():
    assert parse_range("0:360:90") == [0.0, 90.0, 180.0, 270.0]
    assert parse_range("0,0.1") == [0.0, 0.1]
    for bad in ("0:10", "10:0:5", "a,b", "0:10:0", ""):
        with pytest.raises(Exception):
            parse_range(bad)


@pytest.mark.parametrize("option,value,count", [("--a-deg", "0:1e9:1e-9", "1e+18"), ("--y", "0:0.8:1e-12", "8e+11")])
def test_a_huge_range_is_refused_before_any_list_is_built(capsys, option, value, count):
    import tracemalloc

    from feeddrive._util.work_limits import WorkLimits
    from feeddrive.cli.main import main

    tracemalloc.start()
    with pytest.raises(Exception) as err:
        parse_range(value)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 1e6                                  # bytes: counted, not built (1e18 floats would be 8 EB)
    limit = f"{WorkLimits().max_range_values:.0e}"
    assert f"gives {count} values, above the limit of {limit}" in str(err.value)
    assert main(["sweep", option, value, "--force"]) == 2          # --force does not lift it
    err_lines = [ln for ln in capsys.readouterr().err.splitlines() if "error" in ln]
    assert err_lines == [f"feeddrive sweep: error: argument {option}: {value!r} gives {count} values, above the "
                         f"limit of {limit} (take a larger STEP or a shorter range)"]
    # below it the list is built and the sweep's work check decides (tests/test_exit_codes.py)
    assert len(parse_range("0:360:0.001")) == 360000


def test_sweep_cli_tiny_and_bad_arguments(tmp_path, capsys):
    from feeddrive.cli.main import main

    out = tmp_path / "sw"
    assert main(["sweep", "--a-deg", "0:180:90", "--y", "0", "--executor", "serial", "--no-figures",
                 "--out", str(out)]) == 0
    assert "2 poses" in capsys.readouterr().out
    rows = [ln for ln in (out / "pose_sweep.csv").read_text().splitlines() if not ln.startswith("#")]
    assert len(rows) == 3                        # the column names and one row per pose
    assert main(["sweep", "--a-deg", "10:0:5", "--out", str(out)]) == 2
    assert main(["sweep", "--executor", "threads", "--out", str(out)]) == 2
    assert main(["sweep", "--workers", "0", "--out", str(out)]) == 2
    assert main(["sweep", "--machine", str(tmp_path / "missing.toml"), "--a-deg", "0", "--executor", "serial",
                 "--out", str(out)]) == 1
    assert main(["sweep", "--help"]) == 0
    assert "--a-deg" in capsys.readouterr().out


@pytest.mark.slow
def test_flexible_grid_sweep_draws_maps_of_the_tracked_modes(coarse_flexible_machine, tmp_path, capsys):
    """``feeddrive sweep`` over a 2 x 2 Y x A grid of the coarse flexible machine writes the table
    with the tracked-mode columns and the maps; at the last pose (reached by tracking through the
    others) the tracked Y and A drive modes are the in-phase drive modes of an independent modal
    analysis of that pose (same eigenproblem: equal to 1e-9 relative), with a modal damping ratio
    in (0, 0.2) at every pose."""
    from feeddrive.config.writer import save_machine
    from feeddrive.cli.main import main
    from feeddrive.parameter_study.results import StudyTable

    path = tmp_path / "coarse.toml"
    save_machine(coarse_flexible_machine, path)
    out = tmp_path / "map"
    assert main(["sweep", "--machine", str(path), "--flexible", "--y", "0,0.8", "--a-deg", "0,180",
                 "--executor", "serial", "--figures", "maps", "--no-modal-check", "--out", str(out)]) == 0
    assert "4 poses" in capsys.readouterr().out
    assert not (out / "sweep_modes.png").exists()
    for name in ("frequency", "damping", "bandwidth", "margins"):
        assert (out / f"map_{name}.png").stat().st_size > 1000
    report = (out / "report.md").read_text()
    assert "![frequency](map_frequency.png)" in report and "| T1 |" in report
    t = StudyTable.from_csv(out / "pose_sweep.csv")
    r = modes(coarse_flexible_machine, Pose(y=0.8, a_deg=180.0), "flexible", backlash=False)
    assert (t["settings.y"][-1], t["settings.a_deg"][-1]) == (0.8, 180.0)
    for ax in ("Y", "A"):
        f_ref = r.frequencies_hz[r.find(f"{ax} drive train, in phase")[0]]
        assert t[f"f_{ax}_drive_tracked_hz"][-1] == pytest.approx(f_ref, rel=1e-9)
        assert np.all((t[f"zeta_{ax}_drive_tracked"] > 0.0) & (t[f"zeta_{ax}_drive_tracked"] < 0.2))
    assert json.loads((out / "summary.json").read_text())["tracked_modes"]["T1"]["min_mac"] > 0.0


@pytest.mark.slow
def test_flexible_sweep_checks_the_modal_basis_at_its_first_and_last_pose(coarse_flexible_machine):
    """Coarse flexible machine with 2 eigenmodes per body in its file, both axes, two poses: the
    sweep checks the modal basis at both (default: 1 dB up to 500 Hz and on the loop metrics) and
    runs every pose with the larger converged count; its metrics equal :func:`pose_case` computed
    directly on the machine with that count (same computation: to rounding) and differ from the
    file's count."""
    from feeddrive.studies.sweep import pose_case, run_pose_sweep

    m = coarse_flexible_machine.with_values({"structure.modal.bridge_eigenmodes": 2,
                                             "structure.modal.slide_eigenmodes": 2})
    settings = {"n_freqs": 80}
    res = run_pose_sweep(m, None, a_deg=[0.0, 180.0], y=[0.0], model="flexible", executor="serial",
                         settings=settings, track=False)
    assert [mc.pose.a_deg for mc in res.modal] == [0.0, 180.0]
    assert all(mc.converged and mc.counts[0] == 2 for mc in res.modal)
    n = max(mc.n_eigenmodes for mc in res.modal)
    assert n > 2
    mn = m.with_values({"structure.modal.bridge_eigenmodes": n, "structure.modal.slide_eigenmodes": n})
    direct = pose_case(mn, {"model": "flexible", "y": 0.0, "a_deg": 180.0, **settings})
    direct2 = pose_case(m, {"model": "flexible", "y": 0.0, "a_deg": 180.0, **settings})
    for key in ("f_mode1_hz", "f_Y_drive_hz", "Y_bw_speed_hz", "Y_gm_speed_db", "A_gm_speed_db"):
        assert res.table[key][-1] == pytest.approx(direct[key], rel=1e-9)
    assert abs(direct["A_gm_speed_db"] - direct2["A_gm_speed_db"]) > 0.1
