"""One result convention (docs/results.md): every result class has ``summary() -> dict`` (strict
JSON), ``plot(ax=None) -> Figure`` (a new pyplot figure, or the figure of the axes given),
``to_pandas()`` and ``save(dir)`` (the written files by name); and the Python result of a move
carries the metrics ``feeddrive move`` writes.

Each result is built on the rigid reference machine with small settings (linearised FRFs, the
``lti`` engine, a short move), so the checks are about the interface, not the physics.
"""
import json
import math
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

import feeddrive as fd
from feeddrive._util.atomicio import json_text
from feeddrive.config.pose import Pose

MOVE = dict(y_move=(0.0, 0.005), a_move_deg=(0.0, 1.0), t_settle=0.05, t_pre=0.02, engine="lti")
F = np.geomspace(1.0, 3900.0, 120)


@pytest.fixture(scope="module")
def machine():
    return fd.load_machine("reference")


@pytest.fixture(scope="module")
def positioning(machine):
    from feeddrive.studies.positioning import run_positioning_study

    return run_positioning_study(machine, None, scenarios=("joint",),
                                 feedforwards=("scurve_standard", "poly_exact", "poly_exact_untimed"), **MOVE)


@pytest.fixture(scope="module")
def frf_study(machine):
    from feeddrive.studies.frf import compute_frf_study

    return compute_frf_study(machine, pose=Pose(y=0.0, a_deg=90.0), model="rigid", axes=("A",), methods=("linearised",),
                             n_freqs=120)


@pytest.fixture(scope="module")
def feedforward(machine):
    from feeddrive.studies.feedforward import run_feedforward_study

    return run_feedforward_study(machine, None, samples=401, simulate=False)


def _move(machine):
    sim = fd.Simulation(machine, pose=Pose(y=0.0, a_deg=0.0), model="rigid", engine="lti")
    return sim.move(y=MOVE["y_move"], a_deg=MOVE["a_move_deg"], feedforward="poly_exact",
                    t_settle=MOVE["t_settle"], t_pre=MOVE["t_pre"])


def _simulation(machine):
    return fd.Simulation(machine, pose=Pose(y=0.0, a_deg=0.0), model="rigid", engine="lti").hold(0.02)


def _axis_frfs(machine):
    return fd.frf(machine, Pose(y=0.0, a_deg=90.0), axis="Y", freqs=F)


def _one_frf(machine):
    return _axis_frfs(machine).plant


def _sweep(machine):
    from feeddrive.studies.sweep import run_pose_sweep

    return run_pose_sweep(machine, None, a_deg=(0.0, 90.0), y=(0.0, 0.4), executor="serial",
                          settings={"axes": ["A"], "n_freqs": 60}, n_track=4)


def _study(machine):
    return fd.ParameterStudy("lumped_modes", machine, grid={"bridge.inertia": [200.0, 250.0]}).run(
        None, executor="serial", cache=False, progress=False)


def _tune(machine):
    from feeddrive.studies.tune import tune_machine

    return tune_machine(machine, axes=("Y",), poses=(Pose(y=0.0, a_deg=0.0),), frequencies=F)


#: result class -> how to build one (name: the fixture or builder), how many axes its plot takes
#: and how to shape them
BUILDERS = {
    "MoveResult": (_move, (3,)),
    "SimulationResult": (_simulation, (2,)),
    "FRF": (_one_frf, (2,)),
    "AxisFRFs": (_axis_frfs, (2, 3)),
    "FRFStudyResult": ("frf_study", (2, 3)),
    "PositioningStudyResult": ("positioning", (8,)),
    "FeedforwardStudyResult": ("feedforward", (3, 2)),
    "PoseSweepResult": (_sweep, (3,)),                 # the maps of the A axis' metrics
    "StudyResult": (_study, (1,)),
    "MachineTuneResult": (_tune, (3, 2)),
    "SeedStudyResult": ("seed", (8,)),
}


@pytest.fixture(scope="module")
def seed(feedforward, frf_study, positioning):
    from feeddrive.studies.seed_study import SeedStudyResult

    return SeedStudyResult(None, feedforward, frf_study, None, positioning, {"feedforward": 0.1})


@pytest.fixture(scope="module")
def built():
    return {}


@pytest.fixture(params=sorted(BUILDERS))
def result(request, machine, built):
    build, shape = BUILDERS[request.param]
    if request.param not in built:
        built[request.param] = request.getfixturevalue(build) if isinstance(build, str) else build(machine)
    res = built[request.param]
    assert type(res).__name__ == request.param
    return res, shape


def test_summary_is_a_strict_json_dict(result):
    res, _ = result
    s = res.summary()
    assert isinstance(s, dict) and s
    json.loads(json_text(s))                 # refuses NaN and inf that are not declared undefined


def test_plot_returns_a_figure_new_or_given(result):
    import matplotlib.pyplot as plt

    res, shape = result
    fig = res.plot()
    assert isinstance(fig, Figure) and plt.fignum_exists(fig.number)    # a pyplot figure: plt.show() shows it
    plt.close(fig)
    own = Figure()
    n = int(np.prod(shape))
    axes = np.array([own.add_subplot(n, 1, i + 1) for i in range(n)], dtype=object).reshape(shape)
    assert res.plot(axes if len(shape) > 1 else list(axes) if n > 1 else axes[0]) is own


def test_to_pandas_is_a_dataframe(result):
    pd = pytest.importorskip("pandas")
    res, _ = result
    df = res.to_pandas()
    assert isinstance(df, pd.DataFrame) and len(df) > 0


def test_save_writes_its_files_and_names_them(result, tmp_path):
    res, _ = result
    files = res.save(tmp_path / "out")
    assert isinstance(files, dict) and files
    for name, path in files.items():
        path = Path(path)
        assert path.is_file() and path.stat().st_size > 0, name
        assert (tmp_path / "out") in path.parents, (name, path)


def test_the_move_result_carries_the_metrics_of_feeddrive_move(machine, positioning):
    """Simulation.move and the positioning study (what `feeddrive move` runs and writes to
    metrics.csv) give the same rows, WCP_dynamic and WCP_static included: one code path, the same
    numbers to the last digit."""
    from feeddrive.simulation.moves import METRIC_AXES, METRIC_FIELDS

    move = _move(machine).metrics()
    assert tuple(move) == METRIC_AXES
    rows = {r["axis"]: r for r in positioning.rows if r["scenario"] == "joint" and r["feedforward"] == "poly_exact"}
    for axis in METRIC_AXES:
        for name in METRIC_FIELDS:
            a, b = move[axis][name], rows[axis][name]
            assert (math.isnan(a) and math.isnan(b)) or a == b, (axis, name, a, b)
    s = _move(machine).summary()
    assert s["metrics"]["WCP_static"]["peak_following_error"] == move["WCP_static"]["peak_following_error"]


def test_fig5_draws_the_ablation_on_its_own_scale(positioning):
    """The untimed ablation (322 um on the default move) would flatten the compared variants:
    it is drawn in a strip below each panel, the compared variants keep their scale."""
    fig = positioning.plot()
    panel, strip = fig.axes[0], fig.axes[4]
    curves, ablations = ([ln for ln in a.lines if not ln.get_label().startswith("_")] for a in (panel, strip))
    assert not any("ablation" in ln.get_label() for ln in curves) and len(curves) == 2
    assert [ln.get_label() for ln in ablations] == ["polynomial + exact feedforward, untimed (ablation)"]
    compared = max(np.max(np.abs(ln.get_ydata())) for ln in curves)
    ablation = np.max(np.abs(ablations[0].get_ydata()))
    assert ablation > 5 * compared                    # what would have flattened the panel
    assert panel.get_ylim()[1] < 2 * compared         # the panel is scaled to the compared variants


def test_every_public_result_class_is_covered():
    """The classes of the convention are the ones built above, and each has the four methods."""
    from feeddrive.fitting.result import FitResult
    from feeddrive.parameter_study.results import StudyResult
    from feeddrive.simulation import MoveResult, SimulationResult
    from feeddrive.studies.feedforward import FeedforwardStudyResult
    from feeddrive.studies.frf import FRF, AxisFRFs, FRFStudyResult
    from feeddrive.studies.positioning import PositioningStudyResult
    from feeddrive.studies.seed_study import SeedStudyResult
    from feeddrive.studies.sweep import PoseSweepResult
    from feeddrive.studies.tune import MachineTuneResult

    classes = (MoveResult, SimulationResult, FRF, AxisFRFs, FRFStudyResult, PositioningStudyResult,
               FeedforwardStudyResult, PoseSweepResult, StudyResult, MachineTuneResult, SeedStudyResult, FitResult)
    assert {c.__name__ for c in classes} - {"FitResult"} == set(BUILDERS)   # the fit: tests/test_fit_twin.py
    for c in classes:
        for method in ("summary", "plot", "to_pandas", "save"):
            assert callable(getattr(c, method, None)), (c.__name__, method)
        import inspect

        assert list(inspect.signature(c.plot).parameters)[1] == "ax", c.__name__
