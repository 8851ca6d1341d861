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
