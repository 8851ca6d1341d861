"""Dask executors give the serial table: a LocalCluster, and a real scheduler + worker started here
as subprocesses on 127.0.0.1."""
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("distributed")

from feeddrive import load_machine, reference_machine_path  # noqa: E402
from feeddrive.parameter_study.study import ParameterStudy, RandomSample
from feeddrive.parameter_study.space import Uniform
from feeddrive.cli.main import main  # noqa: E402

TESTS = Path(__file__).resolve().parent


@pytest.fixture(autouse=True)
def _isolated(tmp_path, monkeypatch):
    monkeypatch.setenv("FEEDDRIVE_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep))


def make_study():
    ref = load_machine(reference_machine_path())
    return ParameterStudy("studyfuncs:fail_above", ref, settings={"limit": 280.0},
                          grid={"y_axis.screw_stiffness": [3e8, 4e8]},
                          random=RandomSample(3, seed=5, ranges={"bridge.inertia": Uniform(200.0, 320.0)}))


def test_local_cluster_gives_the_serial_table():
    study = make_study()
    serial = study.run(executor="serial", cache=False, progress=False)
    assert 0 < len(serial.table.failed) < len(serial.table)       # failures travel through Dask as well
    dask = study.run(executor="dask", workers=1, cache=False, progress=False)
    assert dask.table == serial.table
    assert "LocalCluster" in dask.info.executor


def _dask_cmd(*args):
    exe = shutil.which("dask", path=str(Path(sys.executable).parent))
    return [exe, *args] if exe else [sys.executable, "-m", "distributed.cli.dask_" + args[0], *args[1:]]


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=10)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            pass
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(timeout=10)


@pytest.fixture
def dask_scheduler(tmp_path):
    """A ``dask scheduler`` and one ``dask worker`` (1 thread, no nanny) on 127.0.0.1; yields the address."""
    sched_file = tmp_path / "scheduler.json"
    logs = {name: open(tmp_path / f"{name}.log", "w") for name in ("scheduler", "worker")}
    procs = []
    try:
        procs.append(subprocess.Popen(
            _dask_cmd("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                      "--scheduler-file", str(sched_file), "--idle-timeout", "120"),
            stdout=logs["scheduler"], stderr=subprocess.STDOUT, start_new_session=True))
        deadline = time.monotonic() + 60
        while not sched_file.exists() or not sched_file.read_text().strip():
            assert procs[0].poll() is None, (tmp_path / "scheduler.log").read_text()
            assert time.monotonic() < deadline, "scheduler did not start"
            time.sleep(0.1)
        time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(subprocess.Popen(
            _dask_cmd("worker", "--scheduler-file", str(sched_file), "--nthreads", "1", "--nworkers", "1",
                      "--no-nanny", "--no-dashboard", "--host", "127.0.0.1", "--death-timeout", "60"),
            stdout=logs["worker"], stderr=subprocess.STDOUT, start_new_session=True, cwd=str(tmp_path)))
        from distributed import Client
        with Client(address, timeout=30, set_as_default=False) as client:
            client.wait_for_workers(1, timeout=60)
        yield address
    finally:
        for p in reversed(procs):
            _stop(p)
        for fh in logs.values():
            fh.close()


def test_real_scheduler_and_worker_give_the_serial_table(dask_scheduler, tmp_path):
    study = make_study()
    serial = study.run(executor="serial", cache=False, progress=False)
    remote = study.run(tmp_path / "out", scheduler=dask_scheduler, cache=False, progress=False)
    assert remote.table == serial.table
    assert dask_scheduler in remote.info.executor
    assert dask_scheduler in (tmp_path / "out" / "report.md").read_text()
    # the command line against the same scheduler
    f = tmp_path / "s.toml"
    f.write_text('study = "lumped_modes"\n[grid]\n"y_axis.screw_stiffness" = [3e8, 4e8]\n')
    out = tmp_path / "cli"
    assert main(["study", str(f), "--scheduler", dask_scheduler, "--out", str(out), "--no-progress",
                 "--no-figures"]) == 0
    lines = [ln for ln in (out / "cases.csv").read_text().splitlines() if not ln.startswith("#")]  # header lines
    assert len(lines) == 3 and lines[0].startswith("case,y_axis.screw_stiffness,status,f_Y_hz")


def test_unreachable_scheduler_is_a_clean_error():
    study = make_study()
    with pytest.raises(ValueError, match="cannot connect to scheduler"):
        from feeddrive.parameter_study.dask_executor import DaskExecutor
        study.run(executor=DaskExecutor("tcp://127.0.0.1:9", timeout=1.0), cache=False, progress=False)


def test_local_cluster_timeout_fails_the_case_and_restarts_its_worker():
    ref = load_machine(reference_machine_path())
    study = ParameterStudy("studyfuncs:sleep_above", ref, settings={"limit": 260.0, "long": 60.0, "short": 0.1},
                           grid={"bridge.inertia": [270.0, 250.0, 251.0]})
    t0 = time.monotonic()
    res = study.run(executor="dask", workers=1, cache=False, progress=False, timeout=2.0)
    assert [c.status for c in res.table.cases] == ["failed", "ok", "ok"]
    assert res.table.cases[0].error == "TimeoutError: timeout after 2 s"
    assert time.monotonic() - t0 < 45.0  # the one worker was restarted, not left sleeping for 60 s
