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

