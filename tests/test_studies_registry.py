"""Study registry and the result table."""
import math

import numpy as np
import pytest

from feeddrive.parameter_study.registry import BUILTIN_STUDIES, StudyRegistry, default_registry, resolve_study
from feeddrive.parameter_study.results import CaseResult, StudyTable


def metric_study(machine, settings):
    return {"x": 1.0}


def test_default_registry_is_fresh_and_resolves_builtins():
    reg = default_registry()
    assert set(BUILTIN_STUDIES) <= set(reg.names())
    assert reg.resolve("lumped_modes").__module__ == "feeddrive.studies.lumped_modes"
    reg.register("mine", metric_study)
    assert "mine" in reg and "mine" not in default_registry()   # no shared mutable state


def test_register_and_resolve_errors():
    reg = StudyRegistry({"a": "feeddrive.studies.lumped_modes:lumped_modes"})
    with pytest.raises(ValueError, match="already registered"):
        reg.register("a", metric_study)
    reg.register("a", metric_study, replace=True)
    assert reg.resolve("a") is metric_study
    with pytest.raises(ValueError, match="f\\(machine, settings\\)"):
        reg.register("b", lambda: None)
    with pytest.raises(ValueError, match="non-empty name"):
        reg.register("x:y", metric_study)
    with pytest.raises(ValueError, match="unknown study; registered: a"):
        reg.resolve("c")
    with pytest.raises(ValueError, match="cannot import module 'no_such_mod'"):
        reg.resolve("no_such_mod:f")
    with pytest.raises(ValueError, match="has no attribute 'nope'"):
        reg.resolve("feeddrive.studies.lumped_modes:nope")
    name, func = resolve_study(metric_study)
    assert name.endswith(":metric_study") and func is metric_study


def test_table_order_columns_and_plot():
    cases = [CaseResult(2, {"p": 3.0}, "ok", {"m": 30.0}),
             CaseResult(0, {"p": 1.0}, "ok", {"m": 10.0}),
             CaseResult(1, {"p": 2.0}, "failed", {}, "ValueError", "bad | value")]
    t = StudyTable(["p"], cases)
    assert [r["case"] for r in t.rows] == [0, 1, 2]
    assert t.columns == ("case", "p", "status", "m", "error")
    assert math.isnan(t.rows[1]["m"]) and t.rows[1]["error"] == "ValueError: bad | value"
    x, y = t.xy("p", "m")
    np.testing.assert_array_equal(x, [1.0, 3.0])
    np.testing.assert_array_equal(y, [10.0, 30.0])
    assert "bad \\| value" in t.to_markdown()
    assert t.to_csv().splitlines()[0] == "case,p,status,m,error"
    with pytest.raises(KeyError, match="no column 'q'"):
        t["q"]
    import matplotlib
    matplotlib.use("Agg")
    ax, = t.plot("m").axes
    np.testing.assert_array_equal(ax.lines[0].get_xdata(), [1.0, 3.0])
    df = t.to_pandas()
    assert list(df.index) == [0, 1, 2] and df.loc[2, "m"] == 30.0 and df.loc[1, "status"] == "failed"
    with pytest.raises(ValueError, match="unknown metric 'n'"):
        t.plot("n")


def test_plot_by_groups_lines():
    import matplotlib
    matplotlib.use("Agg")
    cases = [CaseResult(i, {"p": float(p), "q": q}, "ok", {"m": p * q})
             for i, (q, p) in enumerate((q, p) for q in (1, 2) for p in (3, 1, 2))]
    ax, = StudyTable(["p", "q"], cases).plot("m", over="p", by="q").axes
    assert [ln.get_label() for ln in ax.lines] == ["q = 1", "q = 2"]
    np.testing.assert_array_equal(ax.lines[1].get_ydata(), [2.0, 4.0, 6.0])
    with pytest.raises(ValueError, match="give over="):
        StudyTable(["p", "q"], cases).plot("m")


def test_a_registered_study_is_named_by_its_registered_name_however_it_is_given():
    """The case cache keys use the name: the former import path of a built-in study (through the
    moved-module table), its present one and the function itself all give ``"frf"``."""
    import warnings

    from feeddrive.studies.frf.study import frf_case

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        names = {resolve_study(s)[0] for s in ("frf", "feeddrive.studies.frf_compute:frf_case",
                                                "feeddrive.studies.frf:frf_case", "feeddrive.studies.frf.study:frf_case",
                                                frf_case)}
    assert names == {"frf"}


def test_a_case_cached_under_an_import_path_is_found_under_the_registered_name(tmp_path):
    """A study cached when it was given by its module path hits when it is given by its name, or as
    the function (the key does not depend on where the function lives)."""
    import studyfuncs

    from feeddrive.parameter_study import ParameterStudy

    reg = StudyRegistry({"inertia": "studyfuncs:inertia_metrics"})
    marks = tmp_path / "marks"
    grid = {"bridge.inertia": [250.0, 260.0]}
    settings = {"marker_dir": str(marks)}
    first = ParameterStudy("studyfuncs:inertia_metrics", settings=settings, grid=grid, registry=reg).run(
        executor="serial", cache=tmp_path / "cases", progress=False)
    assert first.info.n_cached == 0 and len(list(marks.glob("*.mark"))) == 2
    for study in ("inertia", studyfuncs.inertia_metrics):
        again = ParameterStudy(study, settings=settings, grid=grid, registry=reg).run(
            executor="serial", cache=tmp_path / "cases", progress=False)
        assert again.info.n_cached == 2 and again.table == first.table
    assert len(list(marks.glob("*.mark"))) == 2  # nothing computed again
    other = ParameterStudy("studyfuncs:inertia_metrics", settings=settings, grid=grid).run(
        executor="serial", cache=tmp_path / "cases", progress=False)
    assert other.info.n_cached == 0  # not registered there: keyed by its import path, a study of its own
