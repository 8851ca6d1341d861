"""The exit-code promise of docs/cli.md for every subcommand, with fast hostile inputs (no solver runs):
0 success, 1 an error (one line ``feeddrive: error: ... (details: <log>)`` on stderr, the detail in
the log file), 2 bad arguments, 3 a study with failed cases."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from feeddrive import reference_machine_path
from feeddrive.cli.main import build_parser, main

SUBCOMMANDS = ("check", "study", "feedforward", "demo", "modes", "move", "frf", "sweep", "tune", "fit")
REF = reference_machine_path().read_text()


@pytest.fixture(autouse=True)
def _isolated(tmp_path, monkeypatch):
    monkeypatch.setenv("FEEDDRIVE_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.chdir(tmp_path)


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def error_line(err: str) -> str:
    """The one error line of stderr (warning lines may precede it)."""
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("feeddrive: warning: ")]
    assert len(lines) == 1, err
    assert lines[0].startswith("feeddrive: error: "), err
    return lines[0]


def test_every_subcommand_is_covered():
    parser = build_parser(plugin_warnings=False)
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    assert set(sub.choices) == set(SUBCOMMANDS)


@pytest.mark.parametrize("command", SUBCOMMANDS)
def test_help_exits_0(capsys, command):
    code, out, _ = run(capsys, command, "--help")
    assert code == 0 and "--machine" in out


BAD_ARGUMENTS = {
    "check": [["--bogus"]],
    "study": [["--workers", "99999999999999999999999", "x.toml"], ["--timeout", "nan", "x.toml"],
              ["--timeout", "1e300", "x.toml"]],
    "feedforward": [["--y-move", "nan", "1"], ["--a-move-deg", "0", "1e999"]],
    "demo": [["--bogus"]],
    "modes": [["--pose", "Y=abc"], ["--max-frequency", "-1"]],
    "move": [["--y-move", "nan,1"], ["--t-settle", "1e999"], ["--substeps", "99999999999999999999"]],
    "frf": [["--n-bits", "64"], ["--substeps", "1e30"], ["--pose", "A=inf"]],
    "sweep": [["--a-deg", "5:0:1"], ["--workers", "0"], ["--a-deg", "0:1e9:1e-9"], ["--y", "0:0.8:1e-12"],
              ["--a-deg", "0:inf:1"]],
    "tune": [["--poses", "Y=x"], ["--phase-margin", "95"], ["--measured", "nonsense"]],
    "fit": [["set.toml"], ["set.toml", "--parameters", ","], ["set.toml", "--parameters", "bridge.mass",
                                                               "--coherence-min", "1.5"]],
}


@pytest.mark.parametrize("command, argv", [(c, a) for c, args in BAD_ARGUMENTS.items() for a in args])
def test_bad_arguments_exit_2(capsys, command, argv):
    code, _, err = run(capsys, command, *argv)
    assert code == 2, err
    # one error line ("feeddrive ...: error: ..."); the usage lines above it name options, not errors
    assert "error" in err and len([ln for ln in err.splitlines() if "error:" in ln]) == 1


def _absurd(tmp_path) -> Path:
    path = tmp_path / "absurd.toml"
    path.write_text(REF.replace("backlash = 1.0e-4", "backlash = 1000.0"))
    return path


@pytest.mark.parametrize("command", SUBCOMMANDS)
def test_errors_exit_1_with_one_line_naming_the_log(capsys, tmp_path, command):
    """A physically absurd machine file (backlash 1000 rad) for every subcommand: exit 1, one line
    naming the file, the key and the log file; the log holds the traceback and goes to
    ``<out>.partial``."""
    absurd = _absurd(tmp_path)
    out = tmp_path / "out"
    if command == "study":
        study = tmp_path / "s.toml"
        study.write_text(f'study = "lumped_modes"\nmachine = "{absurd.name}"\n[grid]\n"bridge.inertia" = [250.0]\n')
        argv = ["study", study, "--executor", "serial", "--no-progress", "--out", out]
    elif command == "check":
        argv = ["check", absurd, "--out", out]
    elif command == "fit":
        argv = ["fit", tmp_path / "set.toml", "--parameters", "bridge.inertia", "--machine", absurd, "--out", out]
    else:
        argv = [command, "--machine", absurd, "--out", out]
    code, _, err = run(capsys, *argv)
    line = error_line(err)
    assert code == 1
    assert "absurd.toml: a_axis.backlash: 1000 rad is outside the possible range" in line
    log = tmp_path / "out.partial" / "feeddrive.log"   # a failed run's log goes with its finished parts
    assert line.endswith(f"(details: {log})")
    text = log.read_text()
    assert "Traceback (most recent call last)" in text and "MachineConfigError" in text
    assert not out.exists()   # the failed run left no output folder


@pytest.mark.parametrize("kind", ["fifo", "dev-zero"])
def test_machine_file_that_would_hang_or_fill_memory_is_exit_1(capsys, tmp_path, kind):
    path = tmp_path / "m.toml"
    if kind == "fifo":
        os.mkfifo(path)
    else:
        path.symlink_to("/dev/zero")
    code, _, err = run(capsys, "check", path)
    assert code == 1 and "expected a regular file" in error_line(err)
    log = Path(error_line(err).rsplit("(details: ", 1)[1].rstrip(")"))
    assert log.parent == tmp_path / "cache" / "logs" and log.is_file()  # no --out: the cache's logs folder


def test_deeply_nested_study_file_is_one_line(capsys, tmp_path):
    f = tmp_path / "deep.toml"
    f.write_text('study = "lumped_modes"\nx = ' + "[" * 5000 + "]" * 5000 + "\n")
    code, _, err = run(capsys, "study", f, "--out", tmp_path / "o")
    assert code == 1 and "nested too deeply" in error_line(err) and "deep.toml" in error_line(err)


def test_study_with_failed_cases_exits_3(capsys, tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('study = "studyfuncs:fail_above"\n[settings]\nlimit = 260.0\n'
                 '[parameters]\n"bridge.inertia" = [200.0, 300.0]\n')
    code, _, err = run(capsys, "study", f, "--executor", "serial", "--out", tmp_path / "o", "--no-progress")
    assert code == 3 and "1 of 2 cases failed" in error_line(err)


@pytest.mark.parametrize("command, argv, expected", [
    ("move", ["--t-settle", "1e300"], "controller cycles, above the limit 2e+08"),
    ("move", ["--t-settle", "2e4", "--scenarios", "joint", "--feedforwards", "poly_exact"],
     "controller cycles, above the limit"),  # 3.2e8 cycles: 5.6 h of simulated time
    ("frf", ["--n-bits", "20", "--periods", "100"], "controller cycles, above the limit"),
    ("sweep", ["--a-deg", "0:360:0.001"], "360000 x 1 poses"),
    ("modes", ["--flexible", "--machine", "FINE"], "structure.modal.element_size = 0.001 m (bridge mesh)"),
    ("study", ["BIG"], "100000000 random samples means 1e+08 cases"),
    ("sweep", ["--workers", "1024", "--a-deg", "0", "MEMORY"], "--workers 1024 needs about 123 GB of memory"),
])
def test_work_beyond_the_limits_is_refused_before_it_starts(capsys, tmp_path, monkeypatch, command, argv, expected):
    fine = tmp_path / "fine.toml"
    fine.write_text(REF.replace("element_size = 0.15", "element_size = 0.001"))
    big = tmp_path / "big.toml"
    big.write_text('study = "lumped_modes"\n[random]\nsamples = 100000000\n'
                   '"bridge.inertia" = { low = 200.0, high = 300.0 }\n')
    if "MEMORY" in argv:  # as if 100 GB were available: 1024 workers of 120 MB need more than 80 % of it
        import feeddrive._util.work_limits

        monkeypatch.setattr(feeddrive._util.work_limits, "available_memory", lambda: 100e9)
        argv = [a for a in argv if a != "MEMORY"]
    argv = [str(fine) if a == "FINE" else str(big) if a == "BIG" else a for a in argv]
    code, _, err = run(capsys, command, *argv, "--out", tmp_path / "o")
    assert code == 1
    line = error_line(err)
    assert expected in line and "--force runs it anyway" in line


def test_an_unexpected_exception_is_one_clean_line_and_the_detail_is_logged(capsys, tmp_path, monkeypatch):
    """A failure deep inside (here a KeyError whose message carries a solver banner and a source
    path): one line naming the exception type, without banner and path; all of it in the log."""
    from feeddrive.cli import sweep as sweep_cli

    banner = ("\n" + "*" * 60 + "\n  EXUDYN: solver failed\n" + "=" * 60 +
              "\nFile \"/opt/site-packages/exudyn/solver.py\", line 42\n"
              "  at /opt/site-packages/exudyn/solver.py:42 step 1203\n")

    def explode(args):
        raise KeyError("node 7" + banner)

    monkeypatch.setattr(sweep_cli, "run_sweep", explode)
    code, _, err = run(capsys, "sweep", "--out", tmp_path / "o")
    line = error_line(err)
    assert code == 1
    assert line.startswith("feeddrive: error: KeyError: node 7; EXUDYN: solver failed; at solver.py:42 step 1203")
    assert "***" not in line and "===" not in line and "/opt/" not in line
    log = (tmp_path / "o.partial" / "feeddrive.log").read_text()
    assert "*" * 60 in log and "/opt/site-packages/exudyn/solver.py" in log and "in explode" in log


def test_solver_output_goes_to_the_log_not_the_console(capfd, tmp_path):
    import exudyn

    from feeddrive.cli.solver_output import SolverOutput

    solver = SolverOutput(True)
    exudyn.Print("Newton did not converge at t = 0.1234")
    text = solver.close()
    exudyn.Print("back on the console")
    out, _ = capfd.readouterr()
    assert "Newton did not converge at t = 0.1234" in text
    assert "Newton" not in out and "back on the console" in out


def test_unusual_machine_values_are_one_warning_line_each(capsys, tmp_path):
    unusual = tmp_path / "unusual.toml"
    unusual.write_text(REF.replace("gear_ratio = 120.0", "gear_ratio = 5000.0"))
    code, _, err = run(capsys, "move", "--machine", unusual, "--t-settle", "1e300", "--out", tmp_path / "o")
    assert code == 1
    warnings = [ln for ln in err.splitlines() if ln.startswith("feeddrive: warning: ")]
    assert any("unusual.toml: a_axis.gear_ratio: 5000 is unusual" in w for w in warnings), err
    error_line(err)


def test_command_line_details():
    """``--pose ""`` is Y=0, A=0; a repeated key takes the last; an empty list item is dropped;
    ``tune --poses ""`` is the default grid."""
    from feeddrive.config.pose import Pose
    from feeddrive.studies.tune import DEFAULT_POSE_GRID, parse_pose_grid

    p = build_parser(plugin_warnings=False)
    assert p.parse_args(["frf", "--pose", ""]).pose == Pose(y=0.0, a_deg=0.0)
    assert p.parse_args(["modes", "--pose", "Y=0,Y=0.1"]).pose == Pose(y=0.1, a_deg=0.0)
    assert p.parse_args(["sweep", "--a-deg", "0,,5"]).a_deg == [0.0, 5.0]
    assert p.parse_args(["tune", "--poses", ""]).poses == parse_pose_grid(DEFAULT_POSE_GRID)
    assert len(p.parse_args(["tune", "--poses", " "]).poses) == 8


def test_work_check_warns_and_force_overrides():
    """check_work against its stated limits, with the available memory given."""
    from feeddrive._util.work_limits import WorkEstimate, WorkLimitError, WorkWarning, check_work

    small = WorkEstimate("a", 1e3, "samples", memory_bytes=1e6, cpu_s=1.0)
    assert check_work([small], memory=1e9) == []
    with pytest.raises(WorkLimitError, match="a means 3e\\+08 controller cycles, above the limit 2e\\+08"):
        check_work([WorkEstimate("a", 3e8, "samples")], memory=1e12)
    with pytest.raises(WorkLimitError, match="needs about 900 MB of memory, above 80% of the 1 GB available"):
        check_work([WorkEstimate("b", 10, "cases", memory_bytes=9e8)], memory=1e9)
    with pytest.warns(WorkWarning, match="estimated CPU time 700 s"):
        check_work([WorkEstimate("c", 10, "points", cpu_s=700.0)], memory=1e9)
    with pytest.warns(WorkWarning, match="--force: d means"):
        check_work([WorkEstimate("d", 2e6 + 1, "dof")], memory=1e12, force=True)


def test_dof_bound_holds_for_the_real_meshes():
    """The degrees of freedom estimated before meshing bound those of the real hex27 meshes of the
    reference bridge and slide from above (the mesh is a part of the tensor grid the bound counts),
    and the bound is no looser than 12x (so that a refused mesh is at least 1/12 of the limit)."""
    from feeddrive import load_machine
    from feeddrive.mbs_models.fem_mesh import bridge_mesh, slide_mesh
    from feeddrive.cli.work import _flexible_estimates
    from feeddrive.config.structure import ModalSettings

    m = load_machine(reference_machine_path())
    m = m.with_values({"structure.modal.element_size": 0.3})
    bounds = {e.what.split("(")[1].split()[0]: e.count for e in _flexible_estimates(m)}
    settings = ModalSettings(element_size=0.3)
    actual = {"bridge": 3 * bridge_mesh(m.structure.bridge, m.structure.material, settings).nodes.shape[0],
              "slide": 3 * slide_mesh(m.structure.slide, m.structure.material, settings).nodes.shape[0]}
    for name, dof in actual.items():
        assert dof <= bounds[name] <= 12 * dof, (name, dof, bounds[name])


def test_the_readme_states_the_limits_the_code_applies():
    """The figures of docs/cli.md's "What is guaranteed" are the defaults of the code."""
    from feeddrive._util.work_limits import WorkLimits
    from feeddrive.config.reader import MAX_MACHINE_FILE_BYTES

    text = " ".join((Path(__file__).resolve().parents[1] / "docs" / "cli.md").read_text().split())
    section = text.split("## What is guaranteed", 1)[1].split("## ", 1)[0]
    lim = WorkLimits()
    assert f"{lim.max_samples:.0e}".replace("+0", "") + " controller cycles" in section
    assert f"{lim.max_dof:.0e}".replace("+0", "") + " degrees of freedom per mesh" in section
    assert f"{lim.max_points:.0e}".replace("+0", "") + " poses" in section
    assert f"beyond {lim.max_range_values:.0e}".replace("+0", "") + " values it is a bad argument" in section
    assert f"{lim.max_cases:.0e}".replace("+0", "") + " cases" in section
    assert f"{lim.memory_fraction:.0%}".replace("%", " %") + " of the memory" in section
    assert f"estimated {lim.warn_cpu_s:.0f} CPU s" in section
    assert MAX_MACHINE_FILE_BYTES == 1 << 20 and "at most 1 MiB" in section
    from feeddrive.cli.work import WORKER_BYTES

    assert f"worker processes ({WORKER_BYTES / 1e6:.0f} MB each)" in section


def test_a_warning_repeated_within_one_command_prints_once(capsys, tmp_path):
    """The machine file is read for the work estimate and again for the work: one line per warning."""
    unusual = tmp_path / "unusual.toml"
    unusual.write_text(REF.replace("gear_ratio = 120.0", "gear_ratio = 5000.0"))
    code, _, err = run(capsys, "modes", "--machine", unusual, "--out", tmp_path / "o")
    lines = [ln for ln in err.splitlines() if "a_axis.gear_ratio: 5000 is unusual" in ln]
    assert code == 0 and len(lines) == 1, err


def test_an_error_of_modes_itself_names_its_log(capsys, tmp_path, monkeypatch):
    """``modes`` at a pose outside the travel (an error of the model, after the machine file is
    read): one line naming the log (details: <log>) that holds the traceback, as every subcommand."""
    monkeypatch.setenv("FEEDDRIVE_CACHE", str(tmp_path / "cache"))
    code, _, err = run(capsys, "modes", "--pose", "Y=5,A=0")
    line = error_line(err)
    assert code == 1 and "pose Y = 5 m is outside y_axis.travel" in line, line
    log = Path(line.rsplit("(details: ", 1)[1].rstrip(")"))
    assert "Traceback (most recent call last)" in log.read_text()
