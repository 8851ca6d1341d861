"""The paper's studies behind ``make demo``: every part runs, files land in their sub-folders, and the
flat summary agrees with the sub-studies' own results (small moves, rigid variant, no flexible FRF)."""
import json
import math

import pytest

from feeddrive import load_machine, reference_machine_path
from feeddrive.studies.seed_study import run_seed_study


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("seed")
    m = load_machine(reference_machine_path())
    return run_seed_study(m, out, flexible_frf=False,
                          positioning=dict(y_move=(0.0, 0.01), a_move_deg=(0.0, 3.0), scenarios=("joint",),
                                           feedforwards=("scurve_standard", "poly_exact"), t_settle=0.15,
                                           error_estimate="off"))


def test_parts_write_their_files(result):
    out = result.out_dir
    for f in ("feedforward/feedforward.png", "frf/frf_Y.png", "frf/frf_A.png", "positioning/positioning.png",
              "positioning/metrics.csv"):
        assert (out / f).is_file(), f
    assert result.frf_flexible is None and set(result.wall_seconds) == {"feedforward", "frf", "positioning"}


def test_summary_is_the_sub_studies_figures(result):
    s = result.summary()
    json.dumps(s)                      # JSON-ready
    assert s["feedforward.t_T_s"] == result.feedforward.t_T
    pos = result.positioning
    assert s["positioning.joint.poly_exact.Y.peak_following_error_um"] == pytest.approx(
        pos.metric("joint", "poly_exact", "Y", "peak_following_error") * 1e6)
    assert s["positioning.joint.scurve_standard.A.peak_following_error_arcsec"] == pytest.approx(
        pos.metric("joint", "scurve_standard", "A", "peak_following_error") * 180 / math.pi * 3600)
    rig = result.frf.summary()["metrics"]["Y"]["linearised"]
    assert s["frf.rigid.linearised.Y.bw_speed_hz"] == rig["Y_bw_speed_hz"]
    # the shipped (tuned) gains: stable speed loops with the required gain margin at the Fig. 3 pose
    assert s["frf.rigid.linearised.Y.gm_speed_db"] > 6 and s["frf.rigid.linearised.A.gm_speed_db"] > 6
    # linearised and simulated measurement agree on the speed-loop bandwidth within 15 %
    for axis in ("Y", "A"):
        lin, sim = s[f"frf.rigid.linearised.{axis}.bw_speed_hz"], s[f"frf.rigid.simulated.{axis}.bw_speed_hz"]
        assert abs(sim / lin - 1) < 0.15, (axis, lin, sim)
