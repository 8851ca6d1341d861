"""Progress bar of long single runs: what it shows, its throttle, that it changes no result, the CLI flag."""
import io
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from feeddrive import load_machine, reference_machine_path
from feeddrive.mbs_models.assembly import build_machine
from feeddrive.simulation.exudyn_engine import simulate
from feeddrive.simulation.lti_engine import sampled_linear_model, simulate_linear
from feeddrive.simulation.progress import Progress, make_progress, progress_default


class FakeClock:
    """A wall clock that advances only when told to (s)."""

    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


class FakeTerminal(io.StringIO):
    def isatty(self):
        return True


@pytest.fixture(scope="module")
def model():
    return build_machine(load_machine(reference_machine_path()), model="rigid")


@pytest.fixture(scope="module")
def sampled(model):
    return sampled_linear_model(model)


def test_bar_reaches_100_percent_and_the_eta_is_the_linear_extrapolation():
    clock, out = FakeClock(), io.StringIO()
    bar = Progress(2.0, out, label="exudyn", clock=clock)
    clock.now += 3.0
    bar.update(0.5)  # a quarter done in 3 s of wall time: 9 s left
    assert bar.line(clock.now).endswith("0.500 / 2.000 s  25.0 % ETA 0:09")
    clock.now += 9.0
    bar.finish(2.0)
    text = out.getvalue()
    assert text.endswith("\n") and text.count("\n") == 1  # one line, redrawn in place with \r
    last = text.rstrip("\n").split("\r")[-1]
    assert last.startswith("exudyn [" + "#" * 24 + "]") and "2.000 / 2.000 s 100.0 % ETA 0:00" in last
    bar.finish()  # once only
    assert out.getvalue() == text


def test_throttle_at_most_one_bar_per_interval():
    # 10 000 steps over 10 s of wall time: a bar at the first update, then one per 0.25 s at most,
    # and the last one at the end: at most 1 + 10 / 0.25 + 1 = 42 drawn, each a bar
    clock, out = FakeClock(), io.StringIO()
    bar = Progress(1.0, out, clock=clock, interval=0.25)
    for k in range(1, 10001):
        clock.now += 1e-3
        bar.update(k * 1e-4)
    bar.finish()
    assert 40 <= bar.draws <= 42
    assert out.getvalue().count("\r") == bar.draws


def test_silent_unless_asked(monkeypatch):
    monkeypatch.setattr(sys, "stderr", FakeTerminal())
    assert make_progress(None, 1.0) is None and make_progress(False, 1.0) is None
    assert make_progress(True, 1.0).stream is sys.stderr
    with progress_default("auto"):  # "auto": a bar only when stderr is a terminal
        assert make_progress(None, 1.0).stream is sys.stderr
        monkeypatch.setattr(sys, "stderr", io.StringIO())
        assert make_progress(None, 1.0) is None
    out = io.StringIO()
    with progress_default(out):
        assert make_progress(None, 1.0).stream is out
        assert make_progress(False, 1.0) is None  # an explicit False wins
    assert make_progress(None, 1.0) is None  # the default is back
    with pytest.raises(ValueError, match="progress: expected None, True, False, 'auto' or a text stream, got 'yes'"):
        make_progress("yes", 1.0)


def _same(a, b):
    assert a.signals.keys() == b.signals.keys()
    assert np.array_equal(a.t, b.t) and np.array_equal(a.torque, b.torque)
    for k in a.signals:
        assert np.array_equal(a.signals[k], b.signals[k]), k


@pytest.mark.parametrize("torques", ["holding", "schedule"])
def test_exudyn_results_are_bit_identical_with_and_without_the_bar(model, torques):
    hold = np.asarray(model.holding_torques, float)
    tq = "holding" if torques == "holding" else (lambda t: hold * (1.0 + 0.05 * (t > 0.004)))
    plain = simulate(model, 0.01, torques=tq)
    out = io.StringIO()
    shown = simulate(model, 0.01, torques=tq, progress=out)
    _same(plain, shown)
    assert "0.0100 / 0.0100 s 100.0 %" in out.getvalue().split("\r")[-1]


def test_lti_results_are_bit_identical_with_and_without_the_bar(model, sampled):
    plain = simulate_linear(model, 0.05, torques="holding", sampled=sampled, compiled=False)
    out = io.StringIO()
    shown = simulate_linear(model, 0.05, torques="holding", sampled=sampled, compiled=False, progress=out)
    _same(plain, shown)
    assert out.getvalue().split("\r")[-1].startswith("lti [") and "100.0 %" in out.getvalue()


@pytest.mark.parametrize("flag, expect_bar", [([], True), (["--no-progress"], False)])
def test_move_shows_the_bar_on_a_terminal_and_no_progress_prints_nothing(model, sampled, monkeypatch, tmp_path,
                                                                         flag, expect_bar):
    # the study itself is replaced by one LTI run of the engine (progress=None: the CLI's default)
    import feeddrive.studies.positioning as positioning
    from feeddrive.cli.main import main

    def study(*args, **kwargs):
        simulate_linear(model, 0.02, torques="holding", sampled=sampled, compiled=False)
        return SimpleNamespace(summary=lambda: "ok", files={"report.md": tmp_path / "report.md"}, failed={},
                               flagged={}, flag_lines=lambda: [], error_lines=lambda: [])

    monkeypatch.setattr(positioning, "run_positioning_study", study)
    err = FakeTerminal()
    monkeypatch.setattr(sys, "stderr", err)
    monkeypatch.setattr(sys, "stdout", io.StringIO())
    assert main(["move", "--out", str(tmp_path), "--engine", "lti", *flag]) == 0
    if expect_bar:
        assert "100.0 %" in err.getvalue() and err.getvalue().endswith("\n")
    else:
        assert err.getvalue() == ""
