"""The progress bar of a fit: silent unless asked for, a tqdm bar of the solver's steps on the
stream asked for, on the command line when stderr is a terminal, the same fit either way."""
from __future__ import annotations

import io
import sys

import pytest

import feeddrive as fd
from feeddrive.fitting import write_measurement_set
from feeddrive.fitting.synthetic import synthesize
from feeddrive.simulation.progress import progress_default
from feeddrive.studies.frf.measurement import MeasurementSettings

KEY = "a_axis.gear_stiffness"


class _Terminal(io.StringIO):
    def isatty(self):
        return True


@pytest.fixture(scope="module")
def machine():
    return fd.load_machine(fd.reference_machine_path())


@pytest.fixture(scope="module")
def measurements(machine):
    plan = [dict(axis="A", kind="plant", pose=fd.Pose(y=0.3, a_deg=30.0), offset_speed=0.1, band=(5.0, 2000.0))]
    return synthesize(machine.with_values({KEY: 3.0e7}), plan, method="linearised",
                      settings=MeasurementSettings(n_bits=7))


def test_a_bar_on_the_stream_asked_for_and_the_same_fit(machine, measurements, capsys):
    out = io.StringIO()
    res = fd.fit(machine, measurements, [KEY], progress=out)
    text = out.getvalue()
    # the steps: the screening of the starts, the starts solved, each further band, the identifiability
    assert "fit" in text and "100%" in text and "identifiability" in text and "evaluations" in text
    assert "8 starts on the band up to" in text and "start 2 of 2" in text
    n_steps = 1 + 2 + (len(res.stages) - 1) + 1
    assert len(res.stages) > 1 and text.count("band up to") > len(res.stages)
    assert f"{n_steps}/{n_steps}" in text
    assert capsys.readouterr().err == ""                       # nothing beside the stream asked for
    quiet = fd.fit(machine, measurements, [KEY])
    assert capsys.readouterr().err == ""                       # silent by default
    assert quiet[KEY].value == res[KEY].value and quiet.n_evaluations == res.n_evaluations


def test_the_progress_default_block_decides_for_none(machine, measurements, capsys, monkeypatch):
    monkeypatch.setattr(sys, "stderr", _Terminal())
    with progress_default("auto"):
        fd.fit(machine, measurements, [KEY], solver=fd.fitting.SolverSettings(n_starts=1, n_solved=1))
    assert "identifiability" in sys.stderr.getvalue()
    monkeypatch.setattr(sys, "stderr", io.StringIO())          # not a terminal: "auto" draws nothing
    with progress_default("auto"):
        fd.fit(machine, measurements, [KEY], solver=fd.fitting.SolverSettings(n_starts=1, n_solved=1))
    assert sys.stderr.getvalue() == ""


@pytest.mark.parametrize("flag,expect_bar", [((), True), (("--no-progress",), False)])
def test_the_command_line_shows_the_bar_on_a_terminal(machine, measurements, tmp_path, monkeypatch, flag,
                                                      expect_bar):
    from feeddrive.studies.cli import main

    set_file = write_measurement_set(tmp_path / "set.toml", measurements)
    err = _Terminal()
    monkeypatch.setattr(sys, "stderr", err)
    code = main(["fit", str(set_file), "--parameters", KEY, "--no-figures", *flag, "--out", str(tmp_path / "o")])
    assert code == 0
    assert ("identifiability" in err.getvalue()) is expect_bar
