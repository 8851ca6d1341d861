"""What the fast engine's identification is keyed on: the machine without its Coulomb friction
and without its choice of position feedback.

The identification linearises the guides and bearings as sliding and starts from a static
equilibrium where the regularised law is zero, so a machine with and without Coulomb friction has
the same identification; the friction enters a fast machine at run time from its own machine.
Which encoder a position loop closes on changes the controller bank, not the mechanics.
"""
import dataclasses
import math

import numpy as np
import pytest

from feeddrive.config.pose import Pose
from feeddrive.simulation.fast.cache import POSE_FIELDS, derived_key, identification_file, identified_digest


def test_machines_that_differ_in_coulomb_friction_only_share_one_identification(coarse_flexible_machine):
    """Coarse flexible machine with its Coulomb friction tripled and its Y and A main drives on
    their motor encoders, against the machine without Coulomb friction on its direct measuring
    systems, at a pose off every symmetry: each identified quantity equal to the last digit
    (computed twice from scratch, not read from the cache), and so they share one cache entry; a
    machine that differs in anything else (the slide mass) does not."""
    from feeddrive.simulation.fast.identify import identify_pose

    m = coarse_flexible_machine
    y = m.y_axis
    assert y.guide_coulomb > 0 and m.a_axis.bearing_coulomb > 0
    more = m.with_values({"y_axis.guide_coulomb": 3.0 * y.guide_coulomb,
                          "a_axis.bearing_coulomb": 3.0 * m.a_axis.bearing_coulomb,
                          **{f"drives.{n}.position_feedback": "motor" for n in ("Y1", "Y2", "A_left_main",
                                                                               "A_right_main")}})
    assert m.drives["Y1"].position_feedback == "direct"
    bare = m.without_coulomb_friction()
    pose = Pose(y=0.2, a_deg=37.0)
    with_friction, without = identify_pose(more, pose), identify_pose(bare, pose)
    for name in POSE_FIELDS + ("rigid_y", "rigid_a", "cond_V"):
        a, b = np.asarray(getattr(with_friction, name)), np.asarray(getattr(without, name))
        assert a.shape == b.shape and np.array_equal(a, b), name
    assert with_friction.names == without.names and with_friction.outputs == without.outputs
    grid = np.linspace(0.0, 2 * math.pi, 6, endpoint=False)
    files = {identification_file(x, "flexible", grid, 0.0) for x in (m, more, bare)}
    assert len(files) == 1 and identified_digest(m) == identified_digest(more) == identified_digest(bare)
    heavier = m.with_values({"slide.mass": 1.1 * m.slide.mass})
    assert identification_file(heavier, "flexible", grid, 0.0) not in files


def test_a_shared_identification_runs_with_its_own_machines_friction(reference_fast_machine, reference_machine):
    """The fast machine of the reference machine with its friction, made from the identification of
    the machine without it (one cache entry, one set of tables): the same matrices, the friction
    elements of its own machine, and a tables key shared with the friction-free machine."""
    from feeddrive.simulation.fast.engine import FastMachine

    bare = reference_fast_machine
    fm = FastMachine.identify(reference_machine, y_range=bare.y_range,
                              **{f.name: getattr(bare.settings, f.name) for f in dataclasses.fields(bare.settings)})
    a = math.radians(23.0)
    for x, y in zip(fm._matrices(a), bare._matrices(a)):
        assert np.array_equal(x, y)
    assert derived_key(fm, "tables") == derived_key(bare, "tables")
    guides, bearings = fm.friction_elements()
    assert guides.force == pytest.approx(reference_machine.friction("Y").force, rel=1e-12) and guides.force > 0
    assert bearings.force == pytest.approx(reference_machine.friction("A").force, rel=1e-12) and bearings.force > 0
    assert [e.force for e in bare.friction_elements()] == [0.0, 0.0]
