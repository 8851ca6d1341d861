"""The ``feeddrive`` command line: check, study, feedforward/demo hand-off, plugins, help, errors."""
import argparse
import importlib.machinery
import json
import subprocess
import sys
import types
from pathlib import Path

import pytest

import feeddrive
from feeddrive import reference_machine_path
from feeddrive.cli import main as cli
from feeddrive.cli.main import build_parser, main

TESTS = Path(__file__).resolve().parent
REF = reference_machine_path().read_text()


@pytest.fixture(autouse=True)
def _isolated(tmp_path, tmp_path_factory, monkeypatch, seeded_cache):
    monkeypatch.setenv("FEEDDRIVE_CACHE", str(seeded_cache(tmp_path_factory.mktemp("cache"))))
    monkeypatch.setenv("MPLBACKEND", "Agg")


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("feeddrive: error: ")
    return lines[0]


def test_check_reference_ok(capsys, tmp_path):
    code, out, err = run(capsys, "check", "--out", str(tmp_path / "out"))   # a cache of its own (_isolated)
    assert code == 0 and err == ""
    assert out.startswith("OK ") and "reference" in out and "Y 128.4 Hz" in out
    info = json.loads((tmp_path / "out" / "check.json").read_text())
    assert info["drives"]["Y"] == ["Y1", "Y2"]


@pytest.mark.parametrize("old, new, key", [
    ("[bridge]\n", "[bridge]\nstiffness = 1.0\n", "bridge.stiffness"),                 # unknown key
    ("mass = 1200.0 ", 'mass = "heavy" ', "slide.mass"),                                 # wrong type
    ("inertia = 250.0 ", "inertia = nan ", "bridge.inertia"),                            # NaN
    ("[drives.Y1.control]\nK_pi = 16.0\n", "[drives.Y1.control]\nK_pi = -16.0\n",
     "drives.Y1.control.K_pi"),                                                           # out of range
])
def test_check_bad_file_one_line_naming_the_key(capsys, tmp_path, old, new, key):
    assert REF.count(old) == 1, old
    bad = tmp_path / "bad.toml"
    bad.write_text(REF.replace(old, new))
    for argv in (("check", str(bad)), ("check", "--machine", str(bad))):
        code, out, err = run(capsys, *argv)
        assert code != 0 and out == ""
        assert key in one_error_line(err)


def test_check_missing_and_invalid_toml(capsys, tmp_path):
    code, _, err = run(capsys, "check", str(tmp_path / "none.toml"))
    assert code == 1 and "none.toml: no such file (expected a machine file)" in one_error_line(err)
    (tmp_path / "x.toml").write_text("[machine\n")
    code, _, err = run(capsys, "check", str(tmp_path / "x.toml"))
    assert code == 1 and "invalid TOML" in one_error_line(err)


def subcommands(parser: argparse.ArgumentParser) -> list[str]:
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return list(sub.choices)


def test_every_subcommand_has_help_machine_and_out(capsys):
    names = subcommands(build_parser())
    assert {"check", "study", "feedforward", "demo"} <= set(names)
    for name in names:
        code, out, err = run(capsys, name, "--help")
        assert code == 0, (name, err)
        assert "--machine" in out and "--out" in out, name
    code, out, _ = run(capsys, "--help")
    assert code == 0 and all(n in out for n in names)


@pytest.mark.parametrize("argv", [[], ["frobnicate"], ["study", "--executor", "threads", "x.toml"],
                                  ["study", "--workers", "0", "x.toml"], ["check", "--bogus"]])
def test_bad_arguments_exit_non_zero(capsys, argv):
    code, _, err = run(capsys, *argv)
    assert code == 2 and "error" in err


def test_study_command_writes_report_and_reports_failures(capsys, tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('study = "studyfuncs:fail_above"\n[settings]\nlimit = 260.0\n'
                 '[parameters]\n"bridge.inertia" = [200.0, 300.0, 250.0]\n')
    out = tmp_path / "out"
    code, stdout, err = run(capsys, "study", str(f), "--executor", "serial", "--out", str(out), "--no-progress")
    assert code == 3
    assert "1 of 3 cases failed" in one_error_line(err) and "RuntimeError" in err
    assert "3 cases (2 ok, 1 failed" in stdout
    assert "above limit" in (out / "report.md").read_text()
    code, _, err = run(capsys, "study", str(tmp_path / "none.toml"))
    assert code == 1 and "study file not found" in one_error_line(err)
    f.write_text('study = "lumped_modes"\n[grid]\n"bridge.inertai" = [1.0]\n')
    code, _, err = run(capsys, "study", str(f), "--executor", "serial", "--out", str(out))
    assert code == 1 and "bridge.inertai" in one_error_line(err)
    code, stdout, _ = run(capsys, "study", "--list")
    assert code == 0 and stdout.startswith("lumped_modes")


def test_study_machine_option_overrides_the_file(capsys, tmp_path):
    import feeddrive
    m = feeddrive.load_machine(reference_machine_path()).with_values({"bridge.inertia": 222.0})
    feeddrive.save_machine(m, tmp_path / "m.toml")
    f = tmp_path / "s.toml"
    f.write_text('study = "studyfuncs:inertia_metrics"\nmachine = "reference"\n')
    code, _, err = run(capsys, "study", str(f), "--machine", str(tmp_path / "m.toml"), "--executor", "serial",
                       "--out", str(tmp_path / "o"), "--no-progress")
    assert code == 0, err
    assert "222.0" in (tmp_path / "o" / "cases.csv").read_text()


def _fake_module(name: str, **attrs) -> types.ModuleType:
    mod = types.ModuleType(name)
    mod.__spec__ = importlib.machinery.ModuleSpec(name, None)
    mod.__dict__.update(attrs)
    return mod


def test_demo_and_feedforward_hand_off_and_report(capsys, tmp_path, monkeypatch):
    calls = []

    class Result:            # the result convention: summary() -> dict, str() the text
        def summary(self):
            return {"peak_error_um": 1.25, "axis": "Y", "ratios": {"Y.torque": 0.8401886540889141}}

        def __str__(self):
            return "peak |e| 1.25 um"

    def run_feedforward_study(machine, out_dir):
        calls.append((machine.name, Path(out_dir)))
        (Path(out_dir) / "errors.csv").write_text("t,e\n0,0\n")
        (Path(out_dir) / "errors.png").write_bytes(b"\x89PNG fake")
        return Result()

    monkeypatch.setitem(sys.modules, "feeddrive.studies.feedforward",
                        _fake_module("feeddrive.studies.feedforward", run_feedforward_study=run_feedforward_study))
    out = tmp_path / "ff"
    code, stdout, err = run(capsys, "feedforward", "--out", str(out))
    assert code == 0, err
    # the study writes into the run's staging folder beside --out, which then takes --out's place
    assert [c[0] for c in calls] == ["reference"] and calls[0][1].parent == out.parent
    assert not calls[0][1].exists() and "peak |e| 1.25 um" in stdout
    report = (out / "report.md").read_text()
    assert "](errors.png)" in report and "](errors.csv)" in report and "| peak_error_um | 1.25 |" in report
    assert "```\npeak |e| 1.25 um\n```" in report and "| ratios | {Y.torque: 0.840189} |" in report
    assert "reference.toml" in report and feeddrive.__version__ in report
    assert json.loads((out / "summary.json").read_text())["summary"]["axis"] == "Y"
    code, _, err = run(capsys, "feedforward", "--machine", str(tmp_path / "no.toml"), "--out", str(out))
    assert code == 1 and "no.toml: no such file (expected a machine file)" in one_error_line(err)


def test_feedforward_absent_is_a_one_line_error(capsys, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "feeddrive.studies.feedforward", _fake_module("feeddrive.studies.feedforward"))
    code, _, err = run(capsys, "feedforward", "--out", str(tmp_path))
    assert code == 1 and "not available" in one_error_line(err)


def test_demo_hands_off_to_the_seed_study(capsys, tmp_path, monkeypatch):
    calls = []

    class Result:
        def summary(self):
            return {"t_T_feedforward_s": 1.5, "wall_seconds": {"frf": 2.0}}

    def run_seed_study(machine, out_dir):
        calls.append((machine.name, Path(out_dir)))
        (Path(out_dir) / "frf").mkdir(parents=True)
        (Path(out_dir) / "frf" / "frf_Y.png").write_bytes(b"\x89PNG fake")
        return Result()

    monkeypatch.setitem(sys.modules, "feeddrive.studies.seed_study",
                        _fake_module("feeddrive.studies.seed_study", run_seed_study=run_seed_study))
    out = tmp_path / "demo"
    code, stdout, err = run(capsys, "demo", "--out", str(out))
    assert code == 0, err
    assert [c[0] for c in calls] == ["reference"] and calls[0][1].parent == out.parent and not calls[0][1].exists()
    report = (out / "report.md").read_text()
    assert "](frf/frf_Y.png)" in report and "seed_study.run_seed_study" in report
    assert json.loads((out / "summary.json").read_text())["summary"]["t_T_feedforward_s"] == 1.5


def test_plugin_subcommands_present_only_when_their_module_exists(capsys, tmp_path, monkeypatch):
    def add_fake_parser(subparsers):
        p = subparsers.add_parser("fake", help="a plugin subcommand")
        p.add_argument("--n", type=int, default=1)
        return p

    def run_fake(args):
        print(f"fake n={args.n} machine={args.machine} out={args.out}")
        return 0

    monkeypatch.setitem(sys.modules, "fakeplugin_cli",
                        _fake_module("fakeplugin_cli", add_fake_parser=add_fake_parser, run_fake=run_fake))
    monkeypatch.setattr(cli, "PLUGIN_COMMANDS", (("fake", "fakeplugin_cli", "add_fake_parser", "run_fake"),
                                                 ("ghost", "no_such_module_cli", "add_ghost_parser", "run_ghost")))
    names = subcommands(build_parser())
    assert "fake" in names and "ghost" not in names
    code, out, _ = run(capsys, "fake", "--n", "3")
    assert code == 0 and out.strip() == "fake n=3 machine=None out=results/fake"
    code, _, err = run(capsys, "ghost")
    assert code == 2


def test_python_m_entry_point(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "feeddrive.cli", "check", "--machine", "/nonexistent.toml"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1 and proc.stderr.startswith("feeddrive: error: ") and proc.stderr.count("\n") == 1
    proc = subprocess.run([sys.executable, "-m", "feeddrive.cli", "check"], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0 and proc.stdout.startswith("OK ")
