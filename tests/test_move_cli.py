"""``feeddrive move``: help, a tiny rigid run, bad arguments."""
import csv
import json

import pytest

from feeddrive.cli.main import main

TINY = ["--y-move", "0,0.002", "--a-move-deg", "0,0.5", "--t-pre", "0.03", "--t-settle", "0.05",
        "--scenarios", "y_only", "--feedforwards", "scurve_standard,poly_exact"]


@pytest.fixture(autouse=True)
def _isolated(tmp_path, tmp_path_factory, monkeypatch, seeded_cache):
    monkeypatch.setenv("FEEDDRIVE_CACHE", str(seeded_cache(tmp_path_factory.mktemp("cache"))))
    monkeypatch.setenv("MPLBACKEND", "Agg")


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_move_is_listed_and_has_help(capsys):
    code, out, _ = run(capsys, "--help")
    assert code == 0 and "move" in out
    code, out, _ = run(capsys, "move", "--help")
    assert code == 0
    for flag in ("--flexible", "--y-move", "--a-move-deg", "--t-settle", "--scenarios", "--machine", "--out"):
        assert flag in out


def test_tiny_move_runs_and_writes_the_study(capsys, tmp_path):
    out_dir = tmp_path / "move"
    code, out, err = run(capsys, "move", "--out", str(out_dir), "--spectral-radius", "0.8", *TINY)
    assert code == 0, err
    assert "y_only" in out and f"report: {out_dir / 'report.md'}" in out
    with open(out_dir / "metrics.csv", newline="") as fh:   # after the header lines of what produced it
        rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
    assert {(r["feedforward"], r["axis"]) for r in rows} == {
        (f, a) for f in ("scurve_standard", "poly_exact") for a in ("Y", "A", "WCP", "WCP_dynamic", "WCP_static")}
    summary = json.loads((out_dir / "summary.json").read_text())
    assert summary["run"]["model"] == "rigid" and summary["run"]["engine"] == "exudyn"
    assert summary["run"]["command"].startswith("`feeddrive move --out")
    assert "sha256" in summary["run"]["machine file"]
    assert summary["run"]["simulation options"] == "spectral_radius = 0.8"
    assert (out_dir / "positioning.png").is_file()
    assert sorted(p.name for p in (out_dir / "traces").iterdir()) == [
        "y_only_poly_exact.csv", "y_only_scurve_standard.csv"]


@pytest.mark.parametrize("args, expect", [
    (["--y-move", "0"], "--y-move: expected START,END"),
    (["--a-move-deg", "0,x"], "--a-move-deg: expected START,END"),
    (["--scenarios", "both"], "--scenarios: expected a comma-separated list"),
    (["--feedforwards", "magic"], "--feedforwards: expected a comma-separated list"),
    (["--t-settle", "-1"], "--t-settle: expected a positive number"),
    (["--measured", "e=x.csv"], "--measured: expected PANEL=FILE"),
    (["--spectral-radius", "1.5"], "--spectral-radius: expected a number in [0, 1]"),
])
def test_bad_arguments_exit_2(capsys, args, expect):
    code, _, err = run(capsys, "move", *args)
    assert code == 2 and expect in err


@pytest.mark.parametrize("argv, dest, value", [
    (["move", "--a-move-deg", "-30,-120"], "a_move_deg", (-30.0, -120.0)),
    (["move", "--y-move", "0.5,0.4", "--a-move-deg", "-.5,10"], "a_move_deg", (-0.5, 10.0)),
    (["move", "--t-pre", "-1e-3"], None, None),
    (["sweep", "--a-deg", "-90:90:30"], "a_deg", [-90.0, -60.0, -30.0, 0.0, 30.0, 60.0]),
    (["feedforward", "--a-move-deg", "-30", "-120.5"], "a_move_deg", (-30.0, -120.5)),
    # the move's spelling of every subcommand (docs/vocabulary.md): START,END
    (["feedforward", "--a-move-deg", "0,30", "--y-move", "0.6,0.2"], "a_move_deg", (0.0, 30.0)),
    (["feedforward", "--y-move", "0.6,0.2"], "y_move", (0.6, 0.2)),
    (["feedforward", "--a-move-deg", "-30,-120"], "a_move_deg", (-30.0, -120.0)),
])
def test_a_negative_value_after_its_option_is_read_as_its_value(argv, dest, value, capsys):
    """A value that starts with a minus sign (a negative A, a range from a negative angle) is the
    option's value, as a plain negative number is, not an unknown option ("expected one
    argument"); a negative value the option refuses is that option's own bad argument."""
    from feeddrive.cli.args import joined_negative_values
    from feeddrive.cli.main import build_parser

    if dest is None:
        code, _, err = run(capsys, *argv)
        assert code == 2 and "--t-pre: expected a number >= 0, got '-1e-3'" in err
        return
    args = build_parser(plugin_warnings=False).parse_args(joined_negative_values(argv))
    assert getattr(args, dest) == value
    # nothing after "--" is joined, nor a value already given with "="
    assert joined_negative_values(["--a", "--", "--b", "-1"]) == ["--a", "--", "--b", "-1"]
    assert joined_negative_values(["--a=-1", "-2"]) == ["--a=-1", "-2"]


@pytest.mark.parametrize("value", [["0,30,60"], ["0", "30", "60"], ["0,x"], ["nan,1"]])
def test_feedforward_move_is_a_pair(capsys, value):
    code, _, err = run(capsys, "feedforward", "--a-move-deg", *value)
    assert code == 2 and "argument --a-move-deg: expected" in err, err


def one_error_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("feeddrive: error: ")
    return lines[0]


def test_errors_exit_1_with_one_line(capsys, tmp_path):
    code, _, err = run(capsys, "move", "--out", str(tmp_path / "o"), "--y-move", "0,0", "--scenarios", "y_only")
    assert code == 1 and "move of Y has zero length" in one_error_line(err)
    # an A-only move with the default scenarios: the error says which scenarios fit it
    code, _, err = run(capsys, "move", "--out", str(tmp_path / "o"), "--y-move", "0.6,0.6", "--a-move-deg", "100,160")
    assert code == 1 and ("scenario 'joint' moves Y and A, but the move of Y has zero length: give a move of Y, "
                          "or only the scenarios a_only") in one_error_line(err)
    bad = tmp_path / "bad.toml"
    bad.write_text("[machine]\nname = 1\n")
    code, _, err = run(capsys, "move", "--machine", str(bad), "--out", str(tmp_path / "o"), *TINY)
    assert code == 1 and "bad.toml" in one_error_line(err)
    code, _, err = run(capsys, "move", "--out", str(tmp_path / "o"), "--t-T", "0.01", *TINY)
    assert code == 1 and "shorter than the s-curve" in one_error_line(err)


def test_a_failed_run_is_reported_and_the_others_written(capsys, tmp_path, monkeypatch):
    """One run diverging (here: made to) does not take the others with it: exit 3, the finished
    runs written, the failure in the summary, the report and summary.json."""
    from feeddrive.simulation.result import SimulationError
    from feeddrive.studies import positioning

    real = positioning.simulate_move

    def flaky(machine, model, plan, scenario, variant, **kw):
        if variant.name == "poly_exact":
            raise SimulationError("simulation diverged at t = 0.1 s (test)")
        return real(machine, model, plan, scenario, variant, **kw)

    monkeypatch.setattr(positioning, "simulate_move", flaky)
    out_dir = tmp_path / "move"
    code, out, err = run(capsys, "move", "--out", str(out_dir), *TINY)
    assert code == 3
    assert "run y_only/poly_exact failed: simulation diverged at t = 0.1 s (test)" in err
    assert "poly_exact failed" in out
    assert (out_dir / "traces" / "y_only_scurve_standard.csv").is_file()
    assert not (out_dir / "traces" / "y_only_poly_exact.csv").exists()
    assert "## Failed runs" in (out_dir / "report.md").read_text()
    summary = json.loads((out_dir / "summary.json").read_text())
    assert summary["summary"]["failed"] == {"y_only/poly_exact": "simulation diverged at t = 0.1 s (test)"}


def test_keep_contact_reaches_the_transition_time(capsys, tmp_path):
    """``--keep-contact`` is the positioning study's ``keep_contact``: on a machine without main-sub
    tension it is refused with one line naming the option (before any simulation); the flag is
    off by default."""
    from feeddrive import reference_machine_path

    loose = tmp_path / "loose.toml"
    loose.write_text(reference_machine_path().read_text().replace("tension_torque = 14.0", "tension_torque = 0.0"))
    code, _, err = run(capsys, "move", "--machine", str(loose), "--keep-contact", "--out", str(tmp_path / "m"), *TINY)
    assert code == 1 and "keep_contact: expected main-sub pairs on A with tension_torque > 0" in err
    assert len([ln for ln in err.splitlines() if ln.startswith("feeddrive: error:")]) == 1
    from feeddrive.cli.main import build_parser

    assert build_parser(plugin_warnings=False).parse_args(["move", "--keep-contact"]).keep_contact is True
    assert build_parser(plugin_warnings=False).parse_args(["move"]).keep_contact is False
