"""Interrupts and signals: Ctrl-C and SIGTERM anywhere end a command with one line and exit 130
/ 143, the finished parts in <out>.partial, the previous run left whole; worker processes end
with the study. Each test states the defect class it guards against."""
from __future__ import annotations

import copy
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from hostile_support import TESTS, alive, markers  # noqa: F401

@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_workers_exit_when_the_study_is_killed(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    import feeddrive

    mdir = tmp_path / "m"
    script = ("from feeddrive.parameter_study.study import ParameterStudy\n"
              f"ParameterStudy('studyfuncs:sleepy', settings={{'sleep': 120, 'marker_dir': {str(mdir)!r}}},\n"
              "               grid={'bridge.inertia': [250.0, 260.0]}).run(executor='processes', workers=2,\n"
              "               cache=False, progress=False)\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(TESTS), str(Path(feeddrive.__file__).parents[1])]))
    proc = subprocess.Popen([sys.executable, "-c", script], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    pids: set[int] = set()
    try:
        deadline = time.monotonic() + 60
        while len(pids) < 2:
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "the workers did not start"
            time.sleep(0.1)
            pids = {pid for _, pid in markers(mdir)}
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        deadline = time.monotonic() + 10
        while any(alive(p) for p in pids) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(alive(p) for p in pids), "orphaned workers still running"
    finally:
        if proc.poll() is None:
            proc.kill()
        for p in pids:
            if alive(p):
                os.kill(p, signal.SIGKILL)


# ---------------------------------------------------------------------------------------------
# Ctrl-C and SIGTERM inside the Exudyn pre-step: one line, 130 / 143, the previous run whole
# ---------------------------------------------------------------------------------------------

_INTERRUPTING = """
import os, signal, sys
from feeddrive.simulation import exudyn_engine
calls = [0]
step = exudyn_engine._PreStep.__call__
def interrupting(self, *args):
    calls[0] += 1
    if calls[0] == 20:                       # inside the solver's pre-step, as a user's Ctrl-C would be
        os.kill(os.getpid(), signal.{signal})
    return step(self, *args)
exudyn_engine._PreStep.__call__ = interrupting
from feeddrive.cli.main import main
sys.exit(main(sys.argv[1:]))
"""

MOVE_TINY = ["--y-move", "0,0.002", "--a-move-deg", "0,0.5", "--t-pre", "0.03", "--t-settle", "0.05",
             "--scenarios", "y_only", "--feedforwards", "scurve_standard,poly_exact"]


@pytest.mark.parametrize("signame, code, word", [("SIGINT", 130, "interrupted"), ("SIGTERM", 143, "terminated")])
def test_a_signal_in_the_exudyn_pre_step_ends_with_one_line_and_keeps_the_previous_run(
        tmp_path, signame, code, word, seeded_cache):
    """Ctrl-C during the Exudyn pre-step exited 1 with a ~1000-character message with source frames
    (Exudyn reports the exception raised in the pre-step as a solver failure); SIGTERM gave 143 and
    no message. Now: the shell's exit code, one line naming ``<out>.partial``, ``<out>`` whole."""
    import subprocess
    import sys

    import feeddrive
    from feeddrive._util.output_folder import write_output_folder

    out = tmp_path / "move"
    write_output_folder(out, lambda f: (f / "report.md").write_text("the previous run"))
    before = sorted(p.name for p in out.iterdir())
    # a cache of its own, seeded: the command loads the compiled controllers instead of compiling them
    env = dict(os.environ, FEEDDRIVE_CACHE=str(seeded_cache(tmp_path / "cache")), MPLBACKEND="Agg", OPENBLAS_NUM_THREADS="1",
               PYTHONPATH=str(Path(feeddrive.__file__).parents[1]))
    run = subprocess.run([sys.executable, "-c", _INTERRUPTING.replace("{signal}", signame), "move",
                          "--out", str(out), *MOVE_TINY], env=env, capture_output=True, text=True, timeout=600)
    lines = [ln for ln in run.stderr.splitlines() if ln.strip()]
    assert run.returncode == code, run.stderr[-3000:]
    assert len(lines) == 1, run.stderr[-3000:]
    assert lines[0].startswith(f"feeddrive: error: {word} ({signame})")
    assert f"{out} keeps the previous run" in lines[0] and len(lines[0]) < 400
    assert sorted(p.name for p in out.iterdir()) == before and (out / "report.md").read_text() == "the previous run"
    partial = tmp_path / "move.partial"
    if partial.exists():   # what was finished before the signal, named in the line
        assert str(partial) in lines[0]
        assert json.loads((partial / "manifest.json").read_text())["status"] == "partial"
    assert not [p for p in tmp_path.iterdir() if ".writing-" in p.name]    # no staging folder left
