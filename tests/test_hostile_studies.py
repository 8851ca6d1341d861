"""Hostile studies: non-finite and declared-undefined metrics, metric names that clash with
columns, per-case timeouts, dying and exiting workers, Dask without workers, study files. Each
test states the defect class it guards against."""
from __future__ import annotations

import copy
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from feeddrive._util.cache import CacheWarning  # noqa: F401
from hostile_support import TESTS, csv_lines, markers, ref, strict_json, study_of  # noqa: F401 - fixtures

# ---------------------------------------------------------------------------------------------
# Non-finite results: declared undefined -> null with the reason; anything else fails the case
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_non_finite_metric_fails_the_case_and_is_not_cached(tmp_path, ref, value):
    from feeddrive.parameter_study.results import CaseCache

    cache = CaseCache(tmp_path / "cases")
    res = study_of(ref, "value_metric", {"value": value, "marker_dir": str(tmp_path / "m")}).run(
        tmp_path / "out", executor="serial", cache=cache, progress=False, figures=False)
    assert [c.status for c in res.table.cases] == ["failed", "failed"]
    assert res.table.cases[0].error == (f"ValueError: study 'studyfuncs:value_metric': metric 'x' is "
                                        f"{float(value)!r}; expected a finite number (a metric that can have "
                                        f"no value returns feeddrive.parameter_study.Undefined(reason))")
    assert not list((tmp_path / "cases").glob("*.json"))  # nothing cached
    summary = strict_json(tmp_path / "out" / "summary.json")
    assert summary["run"]["n_failed"] == 2


def test_declared_undefined_metric_is_null_with_reason_everywhere(tmp_path, ref):
    from feeddrive.parameter_study.results import CaseCache, StudyTable
    from feeddrive._util.undefined import Undefined

    cache = CaseCache(tmp_path / "cases")
    study = study_of(ref, "undefined_metric", {"marker_dir": str(tmp_path / "m")})
    res = study.run(tmp_path / "out", executor="serial", cache=cache, progress=False, figures=False)
    assert [c.status for c in res.table.cases] == ["ok", "ok"]
    pm = res.table.rows[0]["pm_deg"]
    assert isinstance(pm, Undefined) and pm == math.inf and pm.reason == "no gain crossover"
    summary = strict_json(tmp_path / "out" / "summary.json")
    case = summary["cases"][0]
    assert case["metrics"] == {"J_L": 250.0, "pm_deg": None}
    assert case["undefined"] == {"pm_deg": {"reason": "no gain crossover", "value": "inf"}}
    (entry, *_) = sorted((tmp_path / "cases").glob("*.json"))
    assert strict_json(entry)["data"]["metrics"]["pm_deg"] is None
    assert "undefined" in (tmp_path / "out" / "report.md").read_text()
    assert csv_lines(tmp_path / "out" / "cases.csv")[1].endswith(",250.0,,")
    assert StudyTable.from_csv(tmp_path / "out" / "cases.csv").cases[0].metrics["J_L"] == 250.0
    again = study.run(executor="serial", cache=cache, progress=False)  # from the cache: same reason
    assert again.info.n_cached == 2 and again.table == res.table
    assert again.table.rows[1]["pm_deg"].reason == "no gain crossover"


# ---------------------------------------------------------------------------------------------
# Metric names never overwrite table columns
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name, what", [("error", "the table column"), ("status", "the table column"),
                                        ("case", "the table column"), ("bridge.inertia", "the varied key")])
def test_metric_named_like_a_column_fails_the_case(tmp_path, ref, name, what):
    res = study_of(ref, "value_metric", {"name": name, "value": 7.0}).run(
        tmp_path / "out", executor="serial", cache=False, progress=False)
    assert [c.status for c in res.table.cases] == ["failed", "failed"]
    assert res.table.cases[0].error_message == (
        f"study 'studyfuncs:value_metric': metric {name!r} has the name of {what} {name!r}; metric names "
        f"must differ from the table columns (case, status, error, bridge.inertia): rename the metric")
    rows = res.table.rows
    assert [r["case"] for r in rows] == [0, 1] and [r["bridge.inertia"] for r in rows] == [250.0, 270.0]
    assert [r["status"] for r in rows] == ["failed", "failed"]
    assert rows[0]["error"].startswith("ValueError: study")
    lines = csv_lines(tmp_path / "out" / "cases.csv")
    assert lines[0] == "case,bridge.inertia,status,error" and lines[1].startswith("0,250.0,failed,")


def test_table_refuses_cases_whose_metrics_clash_with_columns():
    from feeddrive.parameter_study.results import CaseResult, StudyTable

    with pytest.raises(ValueError, match="metric 'status' has the name of a table column"):
        StudyTable(["a"], [CaseResult(0, {"a": 1}, "ok", {"status": 1.0})])


# ---------------------------------------------------------------------------------------------
# Per-case timeout; worker processes: parent death, regrowth, Ctrl-C, SystemExit, Dask without workers
# ---------------------------------------------------------------------------------------------

TESTS = Path(__file__).resolve().parent
def test_processes_timeout_kills_the_case_not_the_study(tmp_path, ref):
    import time

    study = study_of(ref, "sleep_above", {"limit": 260.0, "long": 60.0, "marker_dir": str(tmp_path / "m")},
                   grid={"bridge.inertia": [270.0, 250.0, 251.0, 252.0]})
    t0 = time.monotonic()
    res = study.run(executor="processes", workers=2, cache=tmp_path / "cases", progress=False, timeout=1.5)
    assert time.monotonic() - t0 < 30.0
    assert [c.status for c in res.table.cases] == ["failed", "ok", "ok", "ok"]
    assert res.table.cases[0].error == "TimeoutError: timeout after 1.5 s"
    assert len(list((tmp_path / "cases").glob("*.json"))) == 3  # the timed-out case is not cached


def test_serial_timeout_by_alarm_and_study_file_and_cli(tmp_path):
    from feeddrive.cli.main import main

    f = tmp_path / "s.toml"
    f.write_text('study = "studyfuncs:sleep_above"\ntimeout_s = 30\n[settings]\nlimit = 260.0\nlong = 30.0\n'
                 '[grid]\n"bridge.inertia" = [250.0, 270.0]\n')
    out = tmp_path / "out"
    code = main(["study", str(f), "--executor", "serial", "--timeout", "0.5", "--out", str(out), "--no-progress",
                 "--no-figures", "--no-cache"])
    assert code == 3
    summary = strict_json(out / "summary.json")
    assert [c["status"] for c in summary["cases"]] == ["ok", "failed"]
    assert summary["cases"][1]["error_type"] == "TimeoutError"
    assert summary["cases"][1]["error_message"] == "timeout after 0.5 s"
    f.write_text('study = "studyfuncs:sleep_above"\ntimeout_s = -1\n')
    assert main(["study", str(f), "--executor", "serial", "--out", str(out), "--no-progress"]) == 1


def test_timeout_is_checked():
    from feeddrive.parameter_study.study import ParameterStudy, StudyConfigError

    with pytest.raises(StudyConfigError, match=r"^<python>: timeout: expected a number of seconds > 0, got 0$"):
        ParameterStudy("studyfuncs:nap", timeout=0)


def test_pool_regrows_after_a_worker_dies(tmp_path, ref):
    from feeddrive.parameter_study.executors import ProcessExecutor
    from studyfuncs import nap_or_die

    import multiprocessing
    import time

    def workers():
        return {p.pid for p in multiprocessing.active_children() if p.is_alive()}

    with ProcessExecutor(2) as ex:
        it = ex.imap_unordered(nap_or_die, [-1, 0.5, 0.5, 0.5, 0.5])
        pos, res, exc = next(it)  # the first case kills its worker at once
        assert pos == 0 and type(exc).__name__ == "BrokenProcessPool" and "exit code 3" in str(exc)
        deadline = time.monotonic() + 10.0
        while len(workers()) != 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert len(workers()) == 2  # a fresh worker took the dead one's place: the pool keeps its size
        rest = sorted(next(it)[:2] for _ in range(4))
    assert rest == [(1, 0.5), (2, 0.5), (3, 0.5), (4, 0.5)]
    study = study_of(ref, "crash_or_mark", {"limit": 260.0, "sleep": 0.1},
                   grid={"bridge.inertia": [300.0, 250.0, 251.0, 252.0]})
    res = study.run(executor="processes", workers=2, cache=False, progress=False)
    assert [c.status for c in res.table.cases] == ["failed", "ok", "ok", "ok"]
    assert res.table.cases[0].error_type == "BrokenProcessPool"


def test_each_worker_takes_its_share_of_the_cores_for_its_blas(monkeypatch):
    """Defect class: worker processes whose BLAS each start a thread per core, taking turns on the
    cores. A pool of as many workers as cores runs one BLAS thread per worker; one worker keeps
    every core (or its library's own default, if that is fewer)."""
    import os

    from feeddrive._util.blas_threads import blas_threads_per_worker
    from feeddrive.parameter_study.executors import ProcessExecutor
    from studyfuncs import blas_threads

    for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):  # the workers' own defaults
        monkeypatch.delenv(name, raising=False)
    cores = os.cpu_count() or 1
    assert blas_threads_per_worker(cores, cores) == 1 and blas_threads_per_worker(1, cores) == cores
    assert blas_threads_per_worker(3, 8) == 2 and blas_threads_per_worker(16, 8) == 1
    with ProcessExecutor(cores) as ex:
        counts = [res for _, res, exc in ex.imap_unordered(blas_threads, list(range(cores))) if exc is None]
    assert len(counts) == cores and all(c == [1] for c in counts), counts


def test_a_study_function_calling_sys_exit_is_a_failed_case(ref):
    res = study_of(ref, "exits", {"limit": 260.0}).run(executor="serial", cache=False, progress=False)
    assert [c.status for c in res.table.cases] == ["ok", "failed"]
    assert res.table.cases[1].error == "SystemExit: 4"


def test_ctrl_c_keeps_the_cases_that_finished_meanwhile(tmp_path, ref, monkeypatch):
    import time

    from feeddrive.parameter_study.study import ParameterStudy

    record = ParameterStudy._record
    calls = []
    mdir = tmp_path / "m"

    def slow_then_interrupt(*args):  # the user presses Ctrl-C while the first result is recorded
        calls.append(args[0].index)
        out = record(*args)
        if len(calls) == 1:
            deadline = time.monotonic() + 30  # meanwhile the other fast case finishes in its worker
            while len([t for t, _ in markers(mdir) if t in ("250.0", "251.0")]) < 2 and time.monotonic() < deadline:
                time.sleep(0.05)
            time.sleep(1.0)
            raise KeyboardInterrupt
        return out

    monkeypatch.setattr(ParameterStudy, "_record", staticmethod(slow_then_interrupt))
    study = study_of(ref, "sleep_above", {"limit": 260.0, "long": 60.0, "short": 0.2, "marker_dir": str(mdir)},
                   grid={"bridge.inertia": [250.0, 251.0, 270.0, 271.0]})
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        study.run(executor="processes", workers=2, cache=tmp_path / "cases", progress=False)
    assert time.monotonic() - t0 < 30.0
    assert sorted(calls) == [0, 1]
    assert len(list((tmp_path / "cases").glob("*.json"))) == 2



def test_dask_scheduler_without_workers_says_so_and_fails(tmp_path, capsys):
    pytest.importorskip("distributed")
    import subprocess
    import sys
    import time

    from feeddrive.parameter_study.dask_executor import DaskExecutor

    sched = tmp_path / "scheduler.json"
    proc = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                             "--port", "0", "--no-dashboard", "--scheduler-file", str(sched)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not sched.exists() or not sched.read_text().strip():
            assert proc.poll() is None and time.monotonic() < deadline, "scheduler did not start"
            time.sleep(0.1)
        time.sleep(0.2)
        address = json.loads(sched.read_text())["address"]
        with DaskExecutor(address, timeout=1.0) as ex:
            with pytest.raises(ValueError, match=rf"no worker connected to scheduler {address} within 1 s"):
                list(ex.imap_unordered(str, [1, 2]))
        assert f"dask scheduler {address} has no workers; waiting up to 1 s" in capsys.readouterr().err
    finally:
        proc.terminate()
        proc.wait(10)



# ---------------------------------------------------------------------------------------------
# Study files: a key given twice in two spellings, list values for scalar keys, a machine path
# that is no file; study functions that fork or print into the worker's pipes
# ---------------------------------------------------------------------------------------------

def _study_file(tmp_path, body: str) -> Path:
    f = tmp_path / "s.toml"
    f.write_text('study = "studyfuncs:inertia_metrics"\n' + body)
    return f


@pytest.mark.parametrize("table", ["grid", "parameters"])
def test_a_dotted_key_given_unquoted_and_quoted_is_an_error_naming_both(tmp_path, table):
    """``bridge.inertia = [200, 250]`` and ``"bridge.inertia" = [210]`` in one table were one case
    (the first values dropped, exit 0); now an error naming the file, the key and both spellings."""
    from feeddrive.parameter_study.loader import read_study_file
    from feeddrive.parameter_study.study import StudyConfigError

    f = _study_file(tmp_path, f'[{table}]\nbridge.inertia = [200.0, 250.0]\n"bridge.inertia" = [210.0]\n')
    with pytest.raises(StudyConfigError) as info:
        read_study_file(f)
    msg = str(info.value)
    assert msg.startswith(f"{f}: {table}.bridge.inertia: given twice, as bridge.inertia and as \"bridge.inertia\""), msg
    f.write_text('study = "studyfuncs:inertia_metrics"\n[grid]\nbridge.inertia = [200.0, 250.0]\n'
                 '"slide.mass" = [1200.0]\n')       # two keys, one spelling each: fine
    assert read_study_file(f)["grid"] == {"bridge.inertia": [200.0, 250.0], "slide.mass": [1200.0]}


@pytest.mark.parametrize("body, key", [
    ('[grid]\n"bridge.inertia" = [[200.0], [250.0]]\n', "bridge.inertia"),
    ('[grid]\n"drives.Y1.control.K_v" = [[1.0, 2.0]]\n', "drives.Y1.control.K_v"),
    ('timeout_s = [5]\n[grid]\n"bridge.inertia" = [200.0]\n', "timeout_s"),
    ('[random]\nsamples = [3]\n"bridge.inertia" = { low = 200.0, high = 300.0 }\n', "random.samples"),
    ('[random]\nsamples = 3\n"bridge.inertia" = { low = [200.0], high = 300.0 }\n', 'random."bridge.inertia": Uniform'),
])
def test_a_list_for_a_scalar_key_names_the_key(tmp_path, capsys, monkeypatch, body, key):
    """A list value for a scalar key once ended in a numpy error naming no key."""
    from feeddrive.cli.main import main

    monkeypatch.setenv("FEEDDRIVE_CACHE", str(tmp_path / "cache"))
    monkeypatch.syspath_prepend(str(TESTS))
    f = _study_file(tmp_path, body)
    code = main(["study", str(f), "--executor", "serial", "--out", str(tmp_path / "o"), "--no-progress",
                 "--no-cache", "--no-figures"])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert code == 1 and len(err) == 1 and f": {key}: expected" in err[0], err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("target", ["/dev/zero", "fifo", "folder"])
def test_a_study_machine_that_is_not_a_regular_file_says_what_it_is(tmp_path, target):
    """``machine = "/dev/zero"`` in a study file read "machine file not found"."""
    from feeddrive.parameter_study.loader import read_study_file

    if target == "fifo":
        os.mkfifo(tmp_path / "m.toml")
        target, what = "m.toml", "a FIFO"
    elif target == "folder":
        (tmp_path / "machines").mkdir()
        target, what = "machines", "a directory"
    else:
        what = "a device"
    f = _study_file(tmp_path, f'machine = "{target}"\n[grid]\n"bridge.inertia" = [200.0]\n')
    with pytest.raises(ValueError, match=f"expected a regular file, got {what}"):
        study = read_study_file(f)
        from feeddrive import load_machine

        load_machine(study["machine"])
    f.write_text('study = "studyfuncs:inertia_metrics"\nmachine = "nowhere.toml"\n')
    with pytest.raises(ValueError, match="machine file not found"):
        read_study_file(f)


@pytest.mark.parametrize("executor", ["serial", "processes"])
def test_a_study_function_whose_forked_child_returns_records_every_case(ref, executor):
    """A study function forking a child that returned from it too lost a case (3 of 4, exit 0):
    the child now ends where it returns, and every case is recorded once, with the parent's
    metrics."""
    study = study_of(ref, "forks", grid={"bridge.inertia": [200.0, 250.0, 260.0, 270.0]})
    res = study.run(executor=executor, workers=2, cache=False, progress=False)
    assert res.info.n_ok == 4 and res.info.n_failed == 0
    assert sorted(r["J_L"] for r in res.table.rows) == [200.0, 250.0, 260.0, 270.0]
    assert [r["child"] for r in res.table.rows] == [0.0] * 4


@pytest.mark.parametrize("executor", ["serial", "processes"])
def test_a_study_function_printing_a_lot_neither_blocks_nor_garbles(ref, executor, capfd):
    """800 kB to stdout and stderr per case (by Python and by file descriptor) go to a temporary
    file, not to the terminal or the worker's pipes; a failed case keeps the end of its output."""
    study = study_of(ref, "prints", {"lines": 2000}, grid={"bridge.inertia": [200.0, 250.0, 260.0]})
    res = study.run(executor=executor, workers=2, cache=False, progress=False)
    assert res.info.n_ok == 3
    seen = capfd.readouterr()
    assert "x" * 200 not in seen.out and "raw stderr" not in seen.err
    failed = study_of(ref, "prints_then_fails", grid={"bridge.inertia": [200.0]}).run(
        executor=executor, workers=1, cache=False, progress=False)
    case = failed.table.cases[0]
    assert case.status == "failed" and case.error == "RuntimeError: failed after printing"
    assert "last words of the study function" in case.traceback


_SCRIBBLE_STUDY = """
import json, sys
from feeddrive import load_machine, reference_machine_path
from feeddrive.parameter_study.study import ParameterStudy

if __name__ == "__main__":
    study = ParameterStudy("studyfuncs:scribbles", load_machine(reference_machine_path()),
                           settings={"limit": 255.0, "fds": 1024},
                           grid={"bridge.inertia": [200.0, 250.0, 260.0, 270.0]}, timeout=20.0)
    res = study.run(executor="processes", workers=2, cache=False, progress=False)
    print("RESULT " + json.dumps([[c.status, c.error] for c in res.table.cases]))
"""


def test_a_study_function_writing_into_every_descriptor_fails_its_case_without_a_hang(tmp_path):
    """A study function writing garbage into every file descriptor (0..1023) corrupted the process
    pool's pipe: the study hung past the cases' 20 s timeout. The worker's own descriptors are now
    out of its reach while it runs: those cases fail with the reason, the others are recorded, and
    none of the garbage reaches the study's output (the run in a process of its own, ended after
    120 s if it hangs)."""
    import subprocess
    import sys

    script = tmp_path / "scribble_study.py"
    script.write_text(_SCRIBBLE_STUDY)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")]),
           "FEEDDRIVE_CACHE": str(tmp_path / "cache")}
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, timeout=120, env=env, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert b"garbage" not in proc.stdout and b"garbage" not in proc.stderr
    line = next(ln for ln in proc.stdout.decode().splitlines() if ln.startswith("RESULT "))
    cases = json.loads(line[len("RESULT "):])
    assert [c[0] for c in cases] == ["ok", "ok", "failed", "failed"]
    for _, error in cases[2:]:
        assert error.startswith("DescriptorWriteError: the study function wrote ") and "pipe:[" in error


def test_a_study_function_keeps_its_own_descriptors_and_the_worker_its_pipes(ref, tmp_path):
    """The hiding is exact: a study function writing through a descriptor it opened itself in an
    earlier case of its worker succeeds, and after a case that wrote into the worker's descriptors
    the same worker still runs cases (its pipes were restored). (The scribbling case writes into
    the study function's own file too: that descriptor is the function's, not the worker's.)"""
    log = tmp_path / "own.log"
    study = study_of(ref, "scribbles", {"limit": 255.0, "fds": 256, "own_file": str(log)},
                     grid={"bridge.inertia": [200.0, 270.0, 250.0, 210.0]})
    res = study.run(executor="processes", workers=1, cache=False, progress=False)
    assert [c.status for c in res.table.cases] == ["ok", "failed", "ok", "ok"]
    workers = {c.timing.get("worker") for c in res.table.cases}
    assert len(workers) == 1   # one worker ran all four: the failed case did not break it
    import re

    assert re.findall(rb"(\d+)\n", log.read_bytes()) == [b"200", b"250", b"210"]


# ---------------------------------------------------------------------------------------------
# Dask: an address where no Dask scheduler answers ends with one line, no traceback afterwards
# ---------------------------------------------------------------------------------------------

@pytest.fixture()
def not_dask_server():
    """A loopback TCP server that accepts connections and either never answers or answers with
    bytes of another protocol; yields ``(address, set_reply)``."""
    import socket
    import threading

    srv = socket.socket()
    srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    srv.bind(("127.0.0.1", 0))
    srv.listen(16)
    reply = {"bytes": b""}
    conns = []

    def serve():
        while True:
            try:
                c, _ = srv.accept()
            except OSError:
                return
            conns.append(c)
            if reply["bytes"]:
                try:
                    c.sendall(reply["bytes"])
                except OSError:
                    pass

    threading.Thread(target=serve, daemon=True).start()
    yield f"tcp://127.0.0.1:{srv.getsockname()[1]}", reply
    srv.close()
    for c in conns:
        c.close()


@pytest.mark.parametrize("answer", [b"", b"HTTP/1.1 400 Bad Request\r\n\r\n" * 4, b"\xff" * 64])
def test_dask_address_of_a_server_that_is_not_dask_fails_within_the_timeout(ref, not_dask_server, answer):
    """A loopback address of a server that is not Dask made the study hang (no output after
    110 s); now ``ValueError`` naming the address after at most the executor's timeout."""
    pytest.importorskip("distributed")
    import concurrent.futures

    from feeddrive.parameter_study.dask_executor import DaskExecutor

    address, reply = not_dask_server
    reply["bytes"] = answer
    study = study_of(ref, "inertia_metrics")
    with concurrent.futures.ThreadPoolExecutor(1) as pool:   # a hang fails the test instead of blocking it
        job = pool.submit(study.run, executor=DaskExecutor(address, timeout=2.0), cache=False, progress=False)
        with pytest.raises(ValueError, match=rf"(scheduler '{address}': no Dask scheduler answered within 2 s|"
                                             rf"scheduler '{address}': the server there is not a Dask scheduler|"
                                             rf"cannot connect to scheduler '{address}')"):
            job.result(timeout=60)


def test_dask_scheduler_garbage_is_one_line_and_nothing_after(tmp_path):
    """``--scheduler garbage`` printed its line, then a 9-line ``Client.__del__`` traceback 60 s
    later."""
    pytest.importorskip("distributed")
    import subprocess
    import sys

    import feeddrive

    f = tmp_path / "s.toml"
    f.write_text('study = "studyfuncs:inertia_metrics"\n[grid]\n"bridge.inertia" = [200.0, 250.0]\n')
    env = dict(os.environ, FEEDDRIVE_CACHE=str(tmp_path / "cache"), MPLBACKEND="Agg",
               PYTHONPATH=os.pathsep.join([str(TESTS), str(Path(feeddrive.__file__).parents[1])]))
    run = subprocess.run([sys.executable, "-m", "feeddrive.cli", "study", str(f), "--scheduler", "garbage",
                          "--out", str(tmp_path / "o"), "--no-progress", "--no-cache"],
                         env=env, capture_output=True, text=True, timeout=120)
    lines = [ln for ln in run.stderr.splitlines() if ln.strip()]
    assert run.returncode == 1 and len(lines) == 1, run.stderr[-3000:]
    assert "scheduler 'garbage': expected an address like 'tcp://host:8786'" in lines[0]


def test_many_workers_for_few_cases_are_not_refused_on_memory(tmp_path, capsys, monkeypatch):
    """``--workers 1024`` was refused on memory for a study of 2 cases: the process pool starts no
    more workers than cases, and the estimate counts those; as many workers as the memory cannot
    hold are still refused."""
    from feeddrive.cli import study as study_cli
    from feeddrive.cli.main import main

    monkeypatch.setenv("FEEDDRIVE_CACHE", str(tmp_path / "cache"))
    monkeypatch.syspath_prepend(str(TESTS))
    f = tmp_path / "s.toml"
    f.write_text('study = "studyfuncs:inertia_metrics"\n[grid]\n"bridge.inertia" = [200.0, 250.0]\n')
    code = main(["study", str(f), "--workers", "1024", "--out", str(tmp_path / "o"), "--no-progress", "--no-cache",
                 "--no-figures"])
    assert code == 0, capsys.readouterr().err
    monkeypatch.setattr(study_cli, "WORKER_BYTES", 1e15)        # two workers that the memory cannot hold
    code = main(["study", str(f), "--workers", "1024", "--out", str(tmp_path / "o"), "--no-progress", "--no-cache",
                 "--no-figures"])
    err = capsys.readouterr().err
    assert code == 1 and "--workers 1024 (2 for 2 cases) needs about" in err, err
