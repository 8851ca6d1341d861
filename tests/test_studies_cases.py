"""Parameter spaces, study files, running studies (serial / processes), caching, failures, reports."""
import json
import math
from pathlib import Path

import numpy as np
import pytest

import feeddrive
from feeddrive import MachineConfigError, load_machine, reference_machine_path
from feeddrive.parameter_study.space import LogUniform, Uniform
from feeddrive.parameter_study.study import ParameterSpace, ParameterStudy, RandomSample, StudyConfigError, load_study
from feeddrive.parameter_study.results import CaseCache, StudyTable

TESTS = Path(__file__).resolve().parent


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("FEEDDRIVE_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("MPLBACKEND", "Agg")


@pytest.fixture(scope="module")
def ref():
    return load_machine(reference_machine_path())


def markers(folder: Path) -> int:
    return len(list(folder.glob("*.mark"))) if folder.exists() else 0


# ------------------------------------------------------------------------- space ---
def test_zipped_grid_random_are_crossed_in_order():
    space = ParameterSpace(parameters={"a": [1, 2], "b": [10, 20]}, grid={"c": [5, 6, 7]},
                           random=RandomSample(2, seed=3, ranges={"d": Uniform(0.0, 1.0)}))
    cases = space.cases()
    assert len(cases) == 2 * 3 * 2
    assert [c.index for c in cases] == list(range(12))
    assert space.keys == ("a", "b", "c", "d")
    assert [(c.values["a"], c.values["b"], c.values["c"]) for c in cases[:4]] == [(1, 10, 5), (1, 10, 5),
                                                                                  (1, 10, 6), (1, 10, 6)]
    assert cases[-1].values["a"] == 2 and cases[-1].values["b"] == 20 and cases[-1].values["c"] == 7
    draws = [c.values["d"] for c in cases[:2]]
    assert draws[0] != draws[1]
    assert [c.values["d"] for c in cases[2:4]] == draws  # the same draws for every grid point


def test_random_sample_is_seeded_and_independent_of_key_order():
    r1 = RandomSample(50, seed=7, ranges={"x": Uniform(2.0, 3.0), "y": LogUniform(1e6, 1e9)})
    r2 = RandomSample(50, seed=7, ranges={"y": LogUniform(1e6, 1e9), "x": Uniform(2.0, 3.0)})
    assert r1.draw() == RandomSample(50, seed=7, ranges=dict(r1.ranges)).draw()
    assert [d["x"] for d in r1.draw()] == [d["x"] for d in r2.draw()]
    assert r1.draw() != RandomSample(50, seed=8, ranges=dict(r1.ranges)).draw()
    ys = np.array([d["y"] for d in r1.draw()])
    assert ys.min() >= 1e6 and ys.max() < 1e9
    logs = np.log10(ys)
    assert logs.min() < 6.6 and logs.max() > 8.4          # spread over the decades, not the upper one
    with pytest.raises(ValueError, match="0 < low < high"):
        LogUniform(0.0, 1.0)
    with pytest.raises(ValueError, match="low < high"):
        Uniform(2.0, 1.0)
    with pytest.raises(ValueError, match="samples"):
        RandomSample(0, ranges={"x": Uniform(0, 1)})


def test_space_errors_name_the_key():
    with pytest.raises(StudyConfigError, match="parameters: b: expected 2 values"):
        ParameterSpace(parameters={"a": [1, 2], "b": [1, 2, 3]})
    with pytest.raises(StudyConfigError, match="grid: a: already varied in \\[parameters\\]"):
        ParameterSpace(parameters={"a": [1]}, grid={"a": [2]})
    with pytest.raises(StudyConfigError, match="grid: a: expected a non-empty array"):
        ParameterSpace(grid={"a": []})
    with pytest.raises(StudyConfigError, match="grid: a: expected a non-empty array"):
        ParameterSpace(grid={"a": 3.0})
    assert len(ParameterSpace().cases()) == 1
    assert len(ParameterSpace(grid={"a": np.linspace(0, 1, 4)}).cases()) == 4


def test_settings_keys_go_into_the_settings():
    case = ParameterSpace(grid={"settings.scale": [2.0], "settings.move.distance": [0.1],
                                "bridge.inertia": [260.0]}).cases()[0]
    assert case.machine_values() == {"bridge.inertia": 260.0}
    assert case.settings({"scale": 1.0, "other": 1}) == {"scale": 2.0, "other": 1, "move": {"distance": 0.1}}


# ------------------------------------------------------------------------- running ---
def test_serial_run_values_cache_and_report(tmp_path, ref):
    mdir = tmp_path / "marks"
    study = ParameterStudy("studyfuncs:inertia_metrics", ref, settings={"marker_dir": str(mdir)},
                           parameters={"bridge.inertia": [200.0, 250.0, 300.0]},
                           grid={"settings.scale": [1.0, 3.0]}, name="inertia check")
    res = study.run(tmp_path / "out", executor="serial", progress=False)
    t = res.table
    assert len(t) == 6 and not t.failed and markers(mdir) == 6
    np.testing.assert_allclose(t["J_L_scaled"], [200, 600, 250, 750, 300, 900])
    np.testing.assert_allclose(t["ratio"], np.array([200, 200, 250, 250, 300, 300]) / ref.slide.mass)
    assert t.parameters == ("bridge.inertia", "settings.scale")
    assert t.rows[1] == {"case": 1, "bridge.inertia": 200.0, "settings.scale": 3.0, "status": "ok",
                         "J_L_scaled": 600.0, "K_v_Y1": ref.drives["Y1"].control.K_v, "ratio": 200.0 / 1200.0, "error": ""}
    # the rerun takes everything from the cache: no computation, the same table
    res2 = study.run(tmp_path / "out", executor="serial", progress=False)
    assert markers(mdir) == 6 and res2.info.n_cached == 6 and res2.table == t
    # another setting is another case
    study3 = ParameterStudy("studyfuncs:inertia_metrics", ref, settings={"marker_dir": str(mdir), "x": 1},
                            parameters={"bridge.inertia": [200.0]})
    study3.run(executor="serial", progress=False)
    assert markers(mdir) == 7
    # the outputs
    out = tmp_path / "out"
    report = (out / "report.md").read_text()
    for text in (ref.digest(), feeddrive.__version__, "serial", "inertia check", "marker_dir",
                 "`bridge.inertia`", "600", "## Figures"):
        assert text in report
    for fig in ("fig_bridge.inertia.png", "fig_settings.scale.png"):
        assert (out / fig).stat().st_size > 1000 and f"]({fig})" in report
    summary = json.loads((out / "summary.json").read_text())
    assert summary["run"]["machine_digest"] == ref.digest()
    assert summary["run"]["machine_file_sha256"] == __import__("hashlib").sha256(
        reference_machine_path().read_bytes()).hexdigest()
    assert [c["metrics"]["J_L_scaled"] for c in summary["cases"]] == [200, 600, 250, 750, 300, 900]
    assert StudyTable.from_csv(out / "cases.csv") == t


def test_failing_cases_are_recorded_and_the_others_complete(tmp_path, ref):
    study = ParameterStudy("studyfuncs:fail_above", ref, settings={"limit": 260.0},
                           parameters={"bridge.inertia": [200.0, 270.0, 250.0, 280.0]})
    res = study.run(tmp_path / "out", executor="serial", progress=False)
    assert [r["status"] for r in res.table.rows] == ["ok", "failed", "ok", "failed"]
    failed = res.table.failed[1]
    assert failed.index == 3 and failed.error_type == "RuntimeError"
    assert failed.error_message == "inertia 280 above limit 260"
    assert "RuntimeError" in failed.traceback
    assert math.isnan(res.table.rows[1]["J_L"]) and res.table.rows[2]["J_L"] == 250.0
    assert "inertia 280 above limit 260" in (tmp_path / "out" / "report.md").read_text()
    # failed cases are not cached: the rerun computes them again, the others come from the cache
    res2 = study.run(executor="serial", progress=False)
    assert res2.info.n_cached == 2 and len(res2.table.failed) == 2


def test_bad_return_value_is_a_case_failure(ref):
    res = ParameterStudy("studyfuncs:bad_return", ref).run(executor="serial", cache=False, progress=False)
    (case,) = res.table.failed
    assert case.error_type == "TypeError" and "expected a dict of metric name -> float" in case.error_message


def test_bad_machine_value_fails_before_any_computation(tmp_path, ref):
    mdir = tmp_path / "marks"
    study = ParameterStudy("studyfuncs:inertia_metrics", ref, settings={"marker_dir": str(mdir)},
                           parameters={"bridge.inertia": [200.0, -1.0]})
    with pytest.raises(MachineConfigError, match=r"bridge\.inertia: .*positive.*study case 1"):
        study.run(executor="serial", progress=False)
    with pytest.raises(MachineConfigError, match=r"bridge\.inertai: no such key"):
        ParameterStudy("studyfuncs:inertia_metrics", ref, grid={"bridge.inertai": [1.0]}).run(
            executor="serial", progress=False)
    assert markers(mdir) == 0


def test_processes_executor_gives_the_serial_table(tmp_path, ref):
    study = ParameterStudy("lumped_modes", ref, grid={"y_axis.screw_stiffness": [3e8, 5e8]},
                           random=RandomSample(3, seed=2, ranges={"bridge.inertia": Uniform(200.0, 300.0)}))
    serial = study.run(executor="serial", cache=False, progress=False)
    procs = study.run(executor="processes", workers=2, cache=False, progress=False)
    assert procs.table == serial.table and len(serial.table) == 6 and not serial.table.failed
    assert procs.info.executor.startswith("processes (2 workers")
    with pytest.raises(ValueError, match="top level"):
        ParameterStudy(lambda m, s: {"x": 1.0}, ref).run(executor="processes", cache=False, progress=False)


def test_unknown_study_and_executor(ref):
    from feeddrive.parameter_study.registry import BUILTIN_STUDIES
    with pytest.raises(ValueError, match="unknown study; registered: ") as info:
        ParameterStudy("nope", ref).run(executor="serial", progress=False)
    assert all(name in str(info.value) for name in BUILTIN_STUDIES)
    with pytest.raises(ValueError, match="executor: expected one of serial, processes, dask"):
        ParameterStudy("lumped_modes", ref).run(executor="threads", progress=False)


# ------------------------------------------------------------------------- TOML ---
STUDY_TOML = """
study = "lumped_modes"
machine = "reference"
name = "screw and bridge"
[settings]
parameters = "derived"
[parameters]
"drives.Y1.motor.inertia" = [0.010, 0.014]
"drives.Y2.motor.inertia" = [0.010, 0.014]
[grid]
"y_axis.screw_stiffness" = [3e8, 4e8]
settings.phi_L = [0.0, 0.3]
[random]
samples = 3
seed = 1
"bridge.inertia" = { low = 200.0, high = 300.0 }
"a_axis.gear_stiffness" = { low = 1e7, high = 1e8, distribution = "loguniform" }
"""


def test_study_file_round_trip(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(STUDY_TOML)
    study = load_study(f)
    assert study.name == "screw and bridge" and study.settings == {"parameters": "derived"}
    assert study.space.keys == ("drives.Y1.motor.inertia", "drives.Y2.motor.inertia", "y_axis.screw_stiffness",
                                "settings.phi_L", "bridge.inertia", "a_axis.gear_stiffness")
    cases = study.cases()
    assert len(cases) == 2 * 4 * 3
    assert all(1e7 <= c.values["a_axis.gear_stiffness"] < 1e8 for c in cases)
    res = study.run(tmp_path / "out", executor="serial", progress=False)
    assert not res.table.failed
    c = cases[5]
    expected = ParameterStudy("lumped_modes", settings={"parameters": "derived", "phi_L": c.values["settings.phi_L"]},
                              parameters={k: [v] for k, v in c.values.items() if not k.startswith("settings.")}
                              ).run(executor="serial", cache=False, progress=False)
    assert res.table.rows[5]["f_A_hz"] == expected.table.rows[0]["f_A_hz"]


@pytest.mark.parametrize("text, match", [
    ('study = "lumped_modes"\nbogus = 1\n', "bogus: unknown key"),
    ('machine = "reference"\n', "study: expected a study name"),
    ('study = "lumped_modes"\nmachine = "nope.toml"\n', "machine: machine file not found"),
    ('study = "lumped_modes"\n[random]\nsamples = 2\n"bridge.inertia" = { low = 3.0, high = 1.0 }\n',
     'random."bridge.inertia": Uniform: expected finite low < high'),
    ('study = "lumped_modes"\n[random]\nsamples = 2\n"bridge.inertia" = { low = 1.0, high = 2.0, dist = "x" }\n',
     'random."bridge.inertia".dist: unknown key'),
    ('study = "lumped_modes"\n[random]\nsamples = 0\n"bridge.inertia" = { low = 1.0, high = 2.0 }\n',
     "random.samples: expected a whole number >= 1"),
    ('study = "lumped_modes"\n[parameters]\n"bridge.inertia" = [1.0, 2.0]\n"bridge.mass" = [1.0]\n',
     "parameters.bridge.mass: expected 2 values"),
    ('study = "lumped_modes"\n[grid]\n"bridge.inertia" = 3.0\n', "grid.bridge.inertia: expected a non-empty array"),
    ('study = "lumped_modes"\n[grid\n', "invalid TOML"),
])
def test_study_file_errors_name_file_and_key(tmp_path, text, match):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(StudyConfigError, match=match) as info:
        load_study(f)
    assert str(f) in str(info.value)


def test_study_file_machine_path_is_relative_to_the_file(tmp_path, ref):
    feeddrive.save_machine(ref.with_values({"bridge.inertia": 321.0}), tmp_path / "m" / "mine.toml")
    f = tmp_path / "s.toml"
    f.write_text('study = "studyfuncs:inertia_metrics"\nmachine = "m/mine.toml"\n')
    res = load_study(f).run(executor="serial", cache=False, progress=False)
    assert res.table.rows[0]["J_L_scaled"] == 321.0
    assert res.info.machine_file.endswith("mine.toml")
    with pytest.raises(FileNotFoundError):
        load_study(tmp_path / "missing.toml")


def test_case_cache_ignores_corrupt_files(tmp_path):
    cache = CaseCache(tmp_path / "c")
    from feeddrive._util.undefined import Undefined

    cache.store("k1", {"metrics": {"a": 1.0, "b": Undefined("no crossing"), "c": Undefined("never", -math.inf)}})
    rec = cache.load("k1")
    assert rec["metrics"]["a"] == 1.0 and math.isnan(rec["metrics"]["b"]) and rec["metrics"]["c"] == -math.inf
    assert rec["metrics"]["b"].reason == "no crossing"
    assert list(rec["metrics"]) == ["a", "b", "c"]
    with pytest.raises(ValueError, match="'b' is nan"):
        cache.store("k3", {"metrics": {"a": 1.0, "b": float("nan")}})
    (tmp_path / "c" / "k2.json").write_text('{"key": "k2", "metr')
    with pytest.warns(UserWarning, match="k2.json"):
        assert cache.load("k2") is None and "k2" not in cache and "k1" in cache


def test_the_documented_study_file_is_valid(tmp_path):
    readme = (Path(__file__).resolve().parents[1] / "docs" / "studies.md").read_text()
    block = readme.split("```toml\n", 1)[1].split("```", 1)[0]
    f = tmp_path / "readme.toml"
    f.write_text(block)
    study = load_study(f)
    assert study.name == "screw stiffness" and len(study.cases()) == 3 * 4 * 8


def test_module_docstring_examples():
    import doctest

    import feeddrive.parameter_study.study as cases
    import feeddrive.parameter_study.registry as registry
    for mod in (cases, registry):
        failed, tried = doctest.testmod(mod, optionflags=doctest.ELLIPSIS)
        assert tried > 0 and failed == 0, mod.__name__


def test_a_case_that_kills_its_worker_fails_alone(ref):
    study = ParameterStudy("studyfuncs:crash_above", ref, settings={"limit": 260.0},
                           parameters={"bridge.inertia": [200.0, 270.0, 250.0, 230.0]})
    res = study.run(executor="processes", workers=2, cache=False, progress=False)
    assert [r["status"] for r in res.table.rows] == ["ok", "failed", "ok", "ok"]
    (failed,) = res.table.failed
    assert failed.error_type == "BrokenProcessPool" and "worker process died" in failed.error_message
    np.testing.assert_array_equal(res.table["J_L"][[0, 2, 3]], [200.0, 250.0, 230.0])


def test_progress_bar_counts_cases_on_stderr(capsys, ref):
    study = ParameterStudy("lumped_modes", ref, grid={"bridge.inertia": [200.0, 250.0, 300.0]}, name="bar")
    study.run(executor="serial", progress=True)
    err = capsys.readouterr().err
    assert "bar" in err and "3/3" in err
    study.run(executor="serial", progress=True)           # all cached: the bar starts full
    assert "3/3" in capsys.readouterr().err


def test_a_changed_study_function_is_computed_again(tmp_path, ref, monkeypatch):
    """The case key holds the digest of the study function's code: after its module changes (here
    a default), the cache does not return the old result; unchanged code is taken from the cache."""
    import importlib
    import shutil
    import sys

    mod = tmp_path / "mods" / "user_study_defaults.py"
    mod.parent.mkdir()
    source = "def f(machine, settings, scale=2.0):\n    return {'v': scale * machine.bridge.inertia}\n"
    mod.write_text(source)
    monkeypatch.syspath_prepend(str(mod.parent))
    study = ParameterStudy("user_study_defaults:f", ref, parameters={"bridge.inertia": [200.0]})
    first = study.run(executor="serial", progress=False)
    assert first.table["v"][0] == 400.0 and first.info.n_cached == 0
    assert study.run(executor="serial", progress=False).info.n_cached == 1
    mod.write_text(source.replace("scale=2.0", "scale=3.0"))
    sys.modules.pop("user_study_defaults", None)
    # the same size and possibly the same second: Python would take the stale byte code
    shutil.rmtree(mod.parent / "__pycache__", ignore_errors=True)
    importlib.invalidate_caches()
    again = ParameterStudy("user_study_defaults:f", ref, parameters={"bridge.inertia": [200.0]}).run(
        executor="serial", progress=False)
    assert again.info.n_cached == 0 and again.table["v"][0] == 600.0
