"""Output folders and the files in them: strict JSON, declared undefined values, the permissions
of results, one run per folder, a failed run leaving the previous one whole, the header lines of
every CSV. Each test states the defect class it guards against."""
from __future__ import annotations

import copy
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from hostile_support import mode_of, ref, strict_json, study_of, umask  # noqa: F401 - fixtures

def test_json_text_is_strict_and_names_the_place():
    from feeddrive._util.atomicio import json_text
    from feeddrive._util.undefined import Undefined

    with pytest.raises(ValueError, match=r"out\.json: cases\[1\]\.metrics\.pm is nan"):
        json_text({"cases": [{}, {"metrics": {"pm": float("nan")}}]}, what="out.json")
    with pytest.raises(ValueError, match=r"a\[1\] is inf"):
        json_text({"a": np.array([1.0, np.inf])})
    text = json_text({"gm": Undefined("no phase crossover", math.inf), "f": np.float64(2.5)})
    assert json.loads(text) == {"gm": None, "f": 2.5, "undefined": {"gm": "no phase crossover"}}
    with pytest.raises(ValueError, match="finite"):
        Undefined("finite values are not undefined", 1.0)


def test_run_report_summary_is_strict(tmp_path):
    from feeddrive.parameter_study.report import write_run_report
    from feeddrive._util.undefined import Undefined

    files = write_run_report(tmp_path, title="t", facts={}, summary={"bw_hz": Undefined("above range"), "x": 1.0})
    assert strict_json(files["summary.json"])["undefined"] == {"summary.bw_hz": "above range"}
    with pytest.raises(ValueError, match="summary.bw_hz is nan"):
        write_run_report(tmp_path / "b", title="t", facts={}, summary={"bw_hz": float("nan")})
    assert not (tmp_path / "b" / "summary.json").exists()


def test_no_json_writer_bypasses_the_strict_helper():
    """Every JSON file or JSON print of the package goes through atomicio.json_text."""
    import re

    root = Path(__file__).resolve().parents[1]
    offenders = []
    for f in root.rglob("*.py"):
        rel = f.relative_to(root).as_posix()
        if rel.startswith(("tests/", ".")) or rel == "atomicio.py":
            continue
        for n, line in enumerate(f.read_text().splitlines(), 1):
            if re.search(r"json\.dump\(|allow_nan\s*=\s*True", line) or (
                    "json.dumps(" in line and re.search(r"write|print\(", line)):
                offenders.append(f"{rel}:{n}: {line.strip()}")
    assert not offenders, "\n".join(offenders)


def test_metrics_from_the_margin_functions_are_declared():
    from feeddrive.analysis.metrics import bandwidth, positioning_metrics, stability_margins
    from feeddrive._util.undefined import Undefined

    f = np.logspace(0, 2, 50)
    m = stability_margins(f, 0.1 / (1 + 1j * f / 10))  # |L| < 1 everywhere, phase > -180
    assert isinstance(m.phase_margin_deg, Undefined) and isinstance(m.gain_margin_db, Undefined)
    assert isinstance(m.as_dict()["f_gain_crossover_hz"], Undefined)
    assert isinstance(bandwidth(f, np.ones_like(f, dtype=complex)), Undefined)
    t = np.linspace(0, 1, 101)
    pm = positioning_metrics(t, np.zeros_like(t), 1e-3 * np.ones_like(t), 0.5)
    assert isinstance(pm.settling_time, Undefined) and isinstance(pm.overshoot, Undefined)


def test_frf_printer_says_undefined_with_the_reason():
    from feeddrive.cli.frf import _value
    from feeddrive._util.undefined import Undefined

    assert _value(Undefined("no gain crossover", math.inf), "deg") == "undefined (no gain crossover)"
    assert _value(12.345, "Hz") == "12.3 Hz"


@pytest.mark.parametrize("mask, file_mode, dir_mode", [(0o022, 0o644, 0o755), (0o002, 0o664, 0o775),
                                                       (0o077, 0o600, 0o700)])
def test_results_follow_the_umask_and_caches_are_private(tmp_path, ref, umask, mask, file_mode, dir_mode):
    umask(mask)
    cache = tmp_path / "cache"  # FEEDDRIVE_CACHE (set by the ref fixture)
    study = study_of(ref, "inertia_metrics")
    study.run(tmp_path / "out" / "run", executor="serial", progress=False)
    out = tmp_path / "out" / "run"
    written = sorted(out.iterdir())
    assert {p.name for p in written} >= {"cases.csv", "summary.json", "report.md", "fig_bridge.inertia.png"}
    assert {p.name: mode_of(p) for p in written} == {p.name: file_mode for p in written}
    assert mode_of(out) == dir_mode and mode_of(out.parent) == dir_mode
    entries = list((cache / "study_cases").glob("*.json"))
    assert len(entries) == 2 and all(mode_of(p) == 0o600 for p in entries)
    assert mode_of(cache) == 0o700 and mode_of(cache / "study_cases") == 0o700



# ---------------------------------------------------------------------------------------------
# An output folder holds one run: no stale files, a failed run leaves the previous one whole,
# folders feeddrive did not write are refused, every CSV says what produced it
# ---------------------------------------------------------------------------------------------

def _cli(capsys, *argv):
    from feeddrive.cli.main import main

    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _files(folder: Path) -> set[str]:
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()}


def test_a_second_run_leaves_no_file_of_the_first(tmp_path):
    """``traces/joint_scurve_standard.csv`` of a first run stayed beside the files of a second run
    that no longer wrote it (the same for FRF CSVs of another pose, study figures)."""
    from feeddrive._util.output_folder import write_output_folder

    out = tmp_path / "move"

    def run(names):
        def write(folder):
            (folder / "traces").mkdir()
            for n in names:
                (folder / "traces" / f"{n}.csv").write_text("t,y\n0,1\n")
            (folder / "report.md").write_text(" ".join(names))
            return folder / "report.md"
        return write

    first = write_output_folder(out, run(["joint_poly_exact", "joint_scurve_standard"]))
    assert first == out / "report.md"
    second = write_output_folder(out, run(["joint_poly_exact"]))
    assert second == out / "report.md" and second.read_text() == "joint_poly_exact"
    assert _files(out) == {"traces/joint_poly_exact.csv", "report.md", "manifest.json"}
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "complete" and set(manifest["files"]) == {"traces/joint_poly_exact.csv", "report.md"}
    assert not any(p.name.startswith(".move.writing") for p in tmp_path.iterdir())   # no staging left


def test_a_command_replaces_the_earlier_run_whole(tmp_path, capsys, monkeypatch, seeded_cache, tmp_path_factory):
    """The same through the command line: ``check --out`` into a folder of an earlier run."""
    from feeddrive._util.output_folder import write_output_folder

    monkeypatch.setenv("FEEDDRIVE_CACHE", str(seeded_cache(tmp_path_factory.mktemp("cache"))))
    out = tmp_path / "o"
    write_output_folder(out, lambda f: (f / "stale.csv").write_text("a\n1\n"))
    code, _, err = _cli(capsys, "check", "--out", str(out))
    assert code == 0, err
    assert _files(out) == {"check.json", "manifest.json"}
    assert json.loads((out / "manifest.json").read_text())["facts"]["command"].startswith("feeddrive check --out")


def test_a_run_failing_part_way_leaves_the_previous_run_whole(tmp_path):
    """A second run failing after writing part of its files (disk full) once left a folder mixing
    both runs; now ``out`` keeps the first run and the finished parts go to ``<out>.partial``."""
    from feeddrive._util.output_folder import write_output_folder

    out = tmp_path / "run"
    write_output_folder(out, lambda f: [(f / n).write_text("first") for n in ("metrics.csv", "report.md")])
    before = {n: (out / n).read_bytes() for n in _files(out)}

    def failing(folder):
        (folder / "metrics.csv").write_text("second")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError, match="No space"):
        write_output_folder(out, failing)
    assert {n: (out / n).read_bytes() for n in _files(out)} == before
    partial = tmp_path / "run.partial"
    assert _files(partial) == {"metrics.csv", "manifest.json"}
    assert (partial / "metrics.csv").read_text().endswith("second")
    info = json.loads((partial / "manifest.json").read_text())
    assert info["status"] == "partial" and "No space" in info["reason"]


@pytest.mark.parametrize("where", ["foreign", "file", "cwd"])
def test_an_out_holding_other_files_is_refused_with_one_line_and_kept(tmp_path, capsys, monkeypatch, where):
    """``--out .`` or ``--out ~`` would have been replaced; a folder (or a file) feeddrive did not
    write is refused before any work (exit 2, one line naming it) and left as it was."""
    monkeypatch.setenv("FEEDDRIVE_CACHE", str(tmp_path / "cache"))
    target = tmp_path / "mine"
    if where == "foreign":
        target.mkdir()
        (target / "thesis.tex").write_text("years of work")
    elif where == "file":
        target.write_text("a file")
    else:
        target.mkdir()
        monkeypatch.chdir(target)
    arg = "." if where == "cwd" else str(target)
    code, out, err = _cli(capsys, "check", "--out", arg)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and lines[0].startswith("feeddrive: error: "), err
    assert repr(arg) in lines[0]
    if where == "foreign":
        assert _files(target) == {"thesis.tex"}
    elif where == "file":
        assert target.read_text() == "a file"
    else:
        assert _files(target) == set()
    assert not (tmp_path / "mine.partial").exists()


def test_every_csv_says_what_produced_it(tmp_path):
    """FRF CSVs of another pose carried no pose or machine header: every CSV of a run now begins
    with ``# key: value`` lines (feeddrive version, the facts of the call), which the package's own
    CSV readers skip."""
    import feeddrive
    from feeddrive._util.output_folder import write_output_folder

    facts = {"machine_digest": "abc123", "pose": "Y=0.3 m, A=5 deg", "model": "rigid", "engine": "exudyn"}

    def write(folder):
        (folder / "frf").mkdir()
        (folder / "frf" / "Y_plant.csv").write_text("frequency_hz,magnitude_db,phase_deg\n1,0,0\n2,-1,-3\n")
        (folder / "notes.txt").write_text("no header here")
        return folder / "frf" / "Y_plant.csv"

    path = write_output_folder(tmp_path / "frf_out", write, facts=facts)
    lines = path.read_text().splitlines()
    header = dict(ln[2:].split(": ", 1) for ln in lines if ln.startswith("# "))
    assert header["feeddrive"] == feeddrive.__version__
    assert {k: header[k] for k in facts} == facts
    assert [ln for ln in lines if not ln.startswith("#")] == [
        "frequency_hz,magnitude_db,phase_deg", "1,0,0", "2,-1,-3"]
    assert (tmp_path / "frf_out" / "notes.txt").read_text() == "no header here"
    from feeddrive.analysis.measurements import read_frf_csv

    frf = read_frf_csv(path)
    assert list(frf.f) == [1.0, 2.0] and frf.metadata["machine_digest"] == "abc123"


def test_output_folders_of_a_second_battery(tmp_path, capsys, monkeypatch, seeded_cache, tmp_path_factory):
    """A link to a folder of someone else's files is refused (not followed); a folder below a file
    is one line, not a traceback; a run written into a sub-folder of a run counts as feeddrive's
    when the outer run is replaced; names with spaces and non-ASCII letters work."""
    monkeypatch.setenv("FEEDDRIVE_CACHE", str(seeded_cache(tmp_path_factory.mktemp("cache"))))
    monkeypatch.chdir(tmp_path)
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "a.txt").write_text("keep")
    (tmp_path / "link").symlink_to(foreign)
    (tmp_path / "afile").write_text("x")
    for arg, expect in (("link", "'link' is a symbolic link"), ("afile/sub", "'afile/sub' cannot be made")):
        code, _, err = _cli(capsys, "check", "--out", arg)
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert code == 2 and len(lines) == 1 and expect in lines[0], err
    assert _files(foreign) == {"a.txt"} and (tmp_path / "afile").read_text() == "x"
    assert _cli(capsys, "check", "--out", "run1")[0] == 0
    assert _cli(capsys, "check", "--out", "run1/sub")[0] == 0
    assert _files(tmp_path / "run1") == {"check.json", "manifest.json", "sub/check.json", "sub/manifest.json"}
    assert _cli(capsys, "check", "--out", "run1")[0] == 0
    assert _files(tmp_path / "run1") == {"check.json", "manifest.json"}
    assert _cli(capsys, "check", "--out", "ü ñ")[0] == 0
    assert _files(tmp_path / "ü ñ") == {"check.json", "manifest.json"}
