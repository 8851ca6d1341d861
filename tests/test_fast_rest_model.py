"""The fast engine's own rest at a pose (:func:`feeddrive.simulation.rest_model.rest_model`) against
the Exudyn model built and brought to rest there (:func:`feeddrive.mbs_models.assembly.build_machine`),
on the coarse test machine at poses off the identification's nodes: the holding torques and the
axis centre, and a move started from each; then what a study over start poses reuses per worker.

Tolerances: the identification fits every quantity by a degree-2 series in A, exact for the
gravity terms (sin A, cos A); what is left is the equilibrium solver's tolerance, 1e-7 of the
largest holding torque. A move from the two starts differs by the response to that torque
difference: 1e-5 relative on the metrics (the reference machine's 72 start poses of the default
joint move: 3.5e-7 at most, ``bench/bench_study_setup.py``).
"""
from __future__ import annotations

import math
import sys

sys.exudynFast = True  # noqa: E402 - before the first import of exudyn
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import feeddrive as fd  # noqa: E402
from feeddrive._util.phases import phase_record  # noqa: E402
from feeddrive._util.reuse import reuse_counts  # noqa: E402
from feeddrive._util.undefined import Undefined  # noqa: E402
from feeddrive.mbs_models.assembly import build_machine  # noqa: E402
from feeddrive.simulation.moves import METRIC_AXES, plan_moves, simulate_move, variant_of  # noqa: E402
from feeddrive.simulation.rest_model import FastRestModel, rest_model  # noqa: E402
from feeddrive.simulation.static_path import static_path  # noqa: E402
from feeddrive.studies.positioning import run_positioning_study  # noqa: E402

FAST = {"n_a": 6, "table_step_deg": 4.0}   # the fewest poses a degree-2 series allows, plus one
POSES = [fd.Pose(y=0.3, a_deg=37.0), fd.Pose(y=0.7, a_deg=200.0)]


@pytest.mark.parametrize("pose", POSES, ids=lambda p: p.label())
def test_fast_rest_holds_the_machine_as_the_exudyn_rest(coarse_flexible_machine, pose):
    m = coarse_flexible_machine
    fast = rest_model(m, pose, model="flexible", engine="fast", fast_settings=FAST)
    exu = build_machine(m, pose, model="flexible")
    assert isinstance(fast, FastRestModel) and fast.model == "flexible" and fast.pose == pose
    assert list(fast.drives) == list(exu.drives)
    assert all(fast.drives[n].axis == exu.drives[n].axis and fast.drives[n].side == exu.drives[n].side
               for n in exu.drives)
    scale = float(np.max(np.abs(exu.holding_torques)))
    assert np.max(np.abs(fast.holding_torques - exu.holding_torques)) < 1e-7 * scale
    assert np.allclose(fast.rest_axis_centre, exu.rest_axis_centre, rtol=0.0, atol=1e-9)


def test_rest_model_of_the_other_engines_is_the_exudyn_model(coarse_flexible_machine):
    model = rest_model(coarse_flexible_machine, fd.Pose(), model="rigid", engine="exudyn")
    assert type(model).__name__ == "MachineModel" and model.model == "rigid"
    with pytest.raises(ValueError, match="flexible"):
        rest_model(coarse_flexible_machine, fd.Pose(), model="rigid", engine="fast")
    with pytest.raises(ValueError, match="outside y_axis.travel"):
        rest_model(coarse_flexible_machine, fd.Pose(y=2.0), model="flexible", engine="fast", fast_settings=FAST)


def test_a_move_from_the_fast_rest_equals_the_move_from_the_exudyn_rest(coarse_flexible_machine):
    m = coarse_flexible_machine
    pose = POSES[0]
    plan = plan_moves(m, (pose.y, pose.y + 0.1), (pose.a, pose.a + math.radians(30.0)))
    sim = {"fast_settings": FAST}
    tol = {"Y": 1e-6, "A": math.pi / 648000.0}
    rows = {}
    for name, model in (("fast", rest_model(m, pose, model="flexible", engine="fast", fast_settings=FAST)),
                        ("exudyn", build_machine(m, pose, model="flexible"))):
        mv = plan.moves("joint")
        static = static_path(m, model, mv["Y"], mv["A"], engine="fast", simulation=sim)
        rows[name] = []
        for v in ("scurve_standard", "poly_exact"):
            run = simulate_move(m, model, plan, "joint", variant_of(v), t_settle=0.3, engine="fast",
                                simulation=sim, static=static)
            rows[name] += run.metrics(m, tol, METRIC_AXES)
    assert len(rows["fast"]) == len(rows["exudyn"]) > 0
    for a, b in zip(rows["fast"], rows["exudyn"]):
        for k in ("peak_following_error", "rms_following_error", "residual_amplitude"):
            assert a[k] == pytest.approx(b[k], rel=1e-5, abs=1e-13), (a["feedforward"], a["axis"], k)


def test_later_cases_of_a_worker_build_nothing_and_reuse_changes_no_result(coarse_flexible_machine, monkeypatch):
    """Two start poses of the positioning study in one process: the second builds no identified
    machine or derivation of its own (its set-up is what depends on its pose), and with reuse
    switched off (``FEEDDRIVE_REUSE=0``) every metric is the same to the last bit."""
    m = coarse_flexible_machine

    def study(a_move_deg):
        res = run_positioning_study(m, None, model="flexible", engine="fast", simulation={"fast_settings": FAST},
                                    y_move=(0.0, 0.1), a_move_deg=a_move_deg, scenarios=("joint",),
                                    feedforwards=("poly_exact", "poly_structural"), figure=False)
        return [dict(r) for r in res.rows]

    monkeypatch.delenv("FEEDDRIVE_REUSE", raising=False)
    study((10.0, 40.0))
    before = reuse_counts()
    with phase_record() as rec:
        reused = study((130.0, 160.0))
    after = reuse_counts()
    built = {n for n, (b, _) in after.items() if b > before.get(n, (0, 0))[0]}
    assert not built & {"fast machine", "lumped derivation", "lumped definition"}, built
    assert after["fast machine"][1] > before["fast machine"][1]
    assert rec.cpu["simulation"] > 0.0 and rec.cpu["metrics"] > 0.0
    monkeypatch.setenv("FEEDDRIVE_REUSE", "0")
    fresh = study((130.0, 160.0))
    assert [r.keys() for r in fresh] == [r.keys() for r in reused]
    for a, b in zip(fresh, reused):
        for k in a:    # equal, or both undefined for the same reason
            assert a[k] == b[k] or (isinstance(a[k], Undefined) and isinstance(b[k], Undefined)
                                    and a[k].reason == b[k].reason), (a["feedforward"], a["axis"], k, a[k], b[k])


def test_a_short_travel_takes_fewer_static_nodes_and_meets_the_rest_between_them(coarse_flexible_machine):
    """The static path of a short move (Y 8 mm, A 2 deg: 2 x 3 nodes, at most 25 mm and 2.5 deg
    apart, at least 3 in A) against the machine brought to rest between its nodes (30 % of the
    way): the interpolated static WCP deviation within 2e-3 of its value (measured 2.5e-5, where a
    straight line between 2 nodes in A misses it by 1.1 %); the default move keeps its 3 x 7 nodes."""
    m = coarse_flexible_machine
    sim = {"fast_settings": FAST}
    model = rest_model(m, fd.Pose(y=0.2, a_deg=40.0), model="flexible", engine="fast", fast_settings=FAST)
    y_move, a_move = (0.2, 0.208), (math.radians(40.0), math.radians(42.0))
    st = static_path(m, model, y_move, a_move, engine="fast", simulation=sim)
    assert (st.y_nodes.size, st.a_nodes.size) == (2, 3)
    few = static_path(m, model, y_move, a_move, engine="fast", simulation=sim, n_y=2, n_a=2)
    assert (few.y_nodes.size, few.a_nodes.size) == (2, 2)        # n_y, n_a: the most nodes
    # a pose between the nodes from a path ending there: the same start rest, its last node the pose
    y, a = 0.2 + 0.3 * 0.008, math.radians(40.0 + 0.3 * 2.0)
    exact = static_path(m, model, (0.2, y), (a_move[0], a), engine="fast", simulation=sim).deviation_nodes[-1, -1]
    assert np.max(np.abs(exact)) > 1e-8                           # a deviation to interpolate
    assert np.max(np.abs(st.deviation(y, a) - exact)) < 2e-3 * np.max(np.abs(exact))
    assert np.max(np.abs(few.deviation(y, a) - exact)) > 5e-3 * np.max(np.abs(exact))   # why 3 in A
    wide = static_path(m, model, (0.0, 0.1), (0.0, math.radians(30.0)), engine="fast", simulation=sim)
    assert (wide.y_nodes.size, wide.a_nodes.size) == (3, 7)
