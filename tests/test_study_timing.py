"""Where a study's time goes and what a worker reuses: the phase record (:mod:`feeddrive._util.phases`)
against a fake clock, the reuse stores (:mod:`feeddrive._util.reuse`), the time split of a study's
cases in ``summary.json`` and ``report.md``, and the scan of the zero dynamics' recurrence against
the plain sequential loop it replaces."""
import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from feeddrive import load_machine, reference_machine_path
from feeddrive._util import phases as phases_mod
from feeddrive._util.phases import PHASES, phase, phase_record
from feeddrive._util.reuse import ReuseStore, clear_reuse, reuse_counts, reuse_store
from feeddrive.flatness.stable_inversion import linear_recurrence
from feeddrive.parameter_study.study import ParameterStudy
from feeddrive.parameter_study.timing import time_split

TESTS = Path(__file__).resolve().parent


class FakeClock:
    """process_time and perf_counter that advance only when told (CPU 1 s per tick, wall 2 s)."""

    def __init__(self):
        self.cpu = 0.0

    def tick(self, seconds):
        self.cpu += seconds

    def process_time(self):
        return self.cpu

    def perf_counter(self):
        return 2.0 * self.cpu


@pytest.fixture
def clock(monkeypatch):
    c = FakeClock()
    monkeypatch.setattr(phases_mod.time, "process_time", c.process_time)
    monkeypatch.setattr(phases_mod.time, "perf_counter", c.perf_counter)
    return c


def test_phases_charge_each_second_to_the_innermost_mark(clock):
    with phase_record() as rec:
        clock.tick(1.0)                       # set-up
        with phase("simulation"):
            clock.tick(2.0)
            with phase("metrics"):            # a mark inside a mark: its time is its own
                clock.tick(0.5)
            clock.tick(0.25)
        with phase("metrics"):
            clock.tick(4.0)
        clock.tick(8.0)                       # set-up again
    assert rec.cpu == {"setup": 9.0, "simulation": 2.25, "metrics": 4.5}
    assert rec.wall == {k: 2.0 * v for k, v in rec.cpu.items()}
    assert rec.cpu_total == 15.75
    assert tuple(rec.cpu) == PHASES


def test_a_mark_without_a_record_does_nothing_and_records_do_not_leak(clock):
    with phase("simulation"):
        clock.tick(1.0)
    with phase_record() as outer:
        clock.tick(1.0)
        with phase_record() as inner:        # suspends the outer record
            with phase("simulation"):
                clock.tick(3.0)
        clock.tick(1.0)
    assert inner.cpu == {"setup": 0.0, "simulation": 3.0, "metrics": 0.0}
    assert outer.cpu == {"setup": 2.0, "simulation": 0.0, "metrics": 0.0}


def test_a_reuse_store_builds_once_per_key_and_keeps_at_most_its_size(monkeypatch):
    monkeypatch.delenv("FEEDDRIVE_REUSE", raising=False)
    store = ReuseStore("test objects", size=2)
    built = []

    def make(k):
        return lambda: built.append(k) or [k]

    a = store.get("a", make("a"))
    assert store.get("a", make("a")) is a and built == ["a"]
    store.get("b", make("b"))
    store.get("a", make("a"))                 # a is the most recent now
    store.get("c", make("c"))                 # drops b, the least recently used
    assert len(store) == 2 and built == ["a", "b", "c"]
    assert store.get("a", make("a")) is a
    store.get("b", make("b"))
    assert built == ["a", "b", "c", "b"] and (store.builds, store.reuses) == (4, 3)
    with pytest.raises(ValueError, match="size"):
        ReuseStore("bad", size=0)


def test_reuse_switched_off_builds_every_time(monkeypatch):
    monkeypatch.setenv("FEEDDRIVE_REUSE", "0")
    store = ReuseStore("test off", size=4)
    objs = [store.get("k", lambda: object()) for _ in range(3)]
    assert len({id(o) for o in objs}) == 3 and len(store) == 0 and store.builds == 3


def test_named_stores_are_shared_and_counted(monkeypatch):
    monkeypatch.delenv("FEEDDRIVE_REUSE", raising=False)
    s = reuse_store("test shared", size=3)
    assert reuse_store("test shared") is s
    s.get(1, lambda: "x")
    s.get(1, lambda: "y")
    assert reuse_counts()["test shared"][0] >= 1 and s.get(1, lambda: "z") == "x"
    clear_reuse()
    assert s.get(1, lambda: "w") == "w"


@pytest.mark.parametrize("n", [0, 1, 2, 7, 1000])
def test_linear_recurrence_equals_the_sequential_loop(n):
    """The scan against the loop it replaces, on multipliers in [0, 1] (stable, the zero dynamics'
    exp(alpha h)) with both ends included: equal to 1e-14 of the largest value (rounding of
    log2 n passes)."""
    rng = np.random.default_rng(n)
    a = rng.uniform(0.0, 1.0, n)
    if n > 2:
        a[0], a[-1] = 0.0, 1.0
    f = rng.normal(size=n)
    x = [0.3]
    for ak, fk in zip(a, f):
        x.append(ak * x[-1] + fk)
    y = linear_recurrence(a, f, 0.3)
    assert y.shape == (n + 1,)
    assert np.max(np.abs(y - np.array(x))) <= 1e-14 * max(1.0, np.max(np.abs(x)))


def _sys_path(monkeypatch):
    monkeypatch.syspath_prepend(str(TESTS))
    monkeypatch.setenv("PYTHONPATH", str(TESTS) + ((":" + sys.path[0]) if sys.path else ""))


def test_study_summary_and_report_split_each_case(tmp_path, monkeypatch):
    """A study function that marks a simulation: every computed case carries its split, worker and
    ordinal in the worker; the summary's split names the first case of the worker apart; a cached
    case keeps the timing of its computation and is left out of the run's split."""
    monkeypatch.setenv("FEEDDRIVE_CACHE", str(tmp_path / "cache"))
    _sys_path(monkeypatch)
    study = ParameterStudy("studyfuncs:phased_metrics", load_machine(reference_machine_path()),
                           grid={"settings.n": [1, 2, 3]})
    res = study.run(tmp_path / "out", executor="serial", progress=False, figures=False)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    cases = summary["cases"]
    assert [c["metrics"]["n"] for c in cases] == [1.0, 2.0, 3.0]
    for c in cases:
        t = c["timing"]
        assert set(t["cpu"]) == set(PHASES) and set(t["wall"]) == set(PHASES)
        assert t["cpu"]["simulation"] > 0.0 and all(v >= 0.0 for v in t["cpu"].values())
        assert t["worker"].endswith(f":{os.getpid()}")
    ordinals = [c["timing"]["worker_case"] for c in cases]
    assert ordinals == sorted(ordinals) and len(set(ordinals)) == 3
    split = summary["timing"]
    assert split["workers"] == 1 and split["first_of_worker"]["cases"] == 1 and split["later"]["cases"] == 2
    assert split["all"]["total"]["sum"] == pytest.approx(sum(sum(c["timing"]["cpu"].values()) for c in cases))
    report = (tmp_path / "out" / "report.md").read_text()
    assert "## Time per case" in report and "| first of a worker | 1 |" in report and "| later | 2 |" in report

    again = study.run(tmp_path / "again", executor="serial", progress=False, figures=False)
    assert all(c.cached for c in again.table.cases)
    assert [c.timing for c in again.table.cases] == [c.timing for c in res.table.cases]
    assert time_split(again.table.cases)["all"]["cases"] == 0
    assert "No case was computed in this run" in (tmp_path / "again" / "report.md").read_text()


def test_processes_workers_reuse_what_their_first_case_built(tmp_path, monkeypatch):
    """One worker process, four cases of a study function that takes an object from a reuse store:
    the first case of the worker builds it, the later ones reuse it (what each built is in its
    timing); the metrics are those of the case."""
    monkeypatch.setenv("FEEDDRIVE_CACHE", str(tmp_path / "cache"))
    _sys_path(monkeypatch)
    study = ParameterStudy("studyfuncs:reusing_metrics", load_machine(reference_machine_path()),
                           grid={"settings.n": [1, 2, 3, 4]})
    res = study.run(executor="processes", workers=1, cache=False, progress=False)
    cases = sorted(res.table.cases, key=lambda c: c.timing["worker_case"])
    assert [c.metrics["n"] for c in res.table.cases] == [1.0, 2.0, 3.0, 4.0]
    assert len({c.timing["worker"] for c in cases}) == 1
    assert "test study object" in cases[0].timing["built"]
    assert all("test study object" not in c.timing["built"] for c in cases[1:])
    assert time_split(res.table.cases)["later"]["cases"] == 3
