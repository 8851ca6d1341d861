"""The velocity-quadratic forces of the axes' rigid motions (:mod:`feeddrive.simulation.fast.quadratic`)
against what independent mechanics says of them, and their way into the fast engine's loop.

* A translation adds no velocity-quadratic force (the slide only translates: a uniformly moving
  frame has no Coriolis force), so the cross term of an A rate with a Y rate vanishes on every
  coordinate -- the bridge's modes included, where the forces of ``M(A)`` alone hold
  ``dM_qY/dA A' Y'`` without its counterpart;
* on the slide's translations the mass matrix does not depend on the coordinate itself, so
  Lagrange's equations give the A rate's force there as ``-(dM/dA r_A)``: the centripetal force
  of the eccentric bridge, from the Exudyn machine's mass matrices at neighbouring poses (central
  difference), against the measurement from its right-hand side with the velocity at one pose;
* the compiled loop adds the identified forces beyond those of ``M(A)``: one plant step of a run
  with them less the same step without them is their sampled response.

The coarse test machine (element size 0.4 m, 4 eigenmodes per body) keeps it short.
"""
from __future__ import annotations

import sys

sys.exudynFast = True  # noqa: E402 - before the first import of exudyn
import math  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from feeddrive.config.pose import Pose  # noqa: E402
from feeddrive.simulation.fast.identify import identify_pose  # noqa: E402

POSE = Pose(y=0.2, a_deg=60.0)
#: the step of the central difference over A, rad: its error (step^2 / 6 of the third derivative,
#: about 5e-5 relative) is far below the tolerance of the comparison
DA = math.radians(1.0)


@pytest.fixture(scope="module")
def machine(coarse_flexible_machine):
    return coarse_flexible_machine.without_coulomb_friction()


@pytest.fixture(scope="module")
def ident(machine):
    return identify_pose(machine, POSE)


def test_a_translation_adds_no_velocity_quadratic_force(ident):
    i = [ident.names.index(n) for n in ident.names if n.startswith("bridge:q")]
    scale = np.max(np.abs(ident.Q_AA[i]))
    assert scale > 0.0  # the centrifugal load of the turning bridge on its modes
    # measured 2e-14 of the A rate's force on the modes: rounding of the central differences
    assert np.max(np.abs(ident.Q_AY)) < 1e-8 * scale


def test_centripetal_force_of_the_turning_bridge_is_the_mass_matrix_change(machine, ident):
    lo = identify_pose(machine, Pose.from_radians(POSE.y, POSE.a - DA))
    hi = identify_pose(machine, Pose.from_radians(POSE.y, POSE.a + DA))
    dM = (hi.M - lo.M) / (2.0 * DA)
    for name in ("slide:y", "slide:z"):
        k = ident.names.index(name)
        expected = -(dM @ ident.rigid_a)[k]   # N per (rad/s)^2
        # 1e-3: the difference's step error and the poses' slightly different deformation
        # (measured 2.3e-5 on y, 4.0e-5 on z)
        assert ident.Q_AA[k] == pytest.approx(expected, rel=1e-3), name
        assert abs(expected) > 1.0   # m_L e A'^2: tens of newtons per (rad/s)^2


def test_the_loop_adds_the_forces_beyond_those_of_the_mass_matrix(machine):
    pytest.importorskip("numba")
    from feeddrive.control.bank import ControllerBank
    from feeddrive.control.setpoints import AxisSetpoints
    from feeddrive.simulation.fast.engine import FastMachine
    from feeddrive.simulation.fast.kernel import run_fast_loop

    settings = dict(n_a=6, table_step_deg=4.0)
    runs = {}
    for on in (True, False):
        fm = FastMachine.identify(machine, y_range=(0.0, 0.6), rigid_quadratic=on, **settings)
        pose = Pose.from_radians(POSE.y, float(fm._table_nodes()[15]))  # on a table node: no blend
        rate_a, rate_y = 2.0, 0.3   # rad/s, m/s
        x0 = fm.start_state(pose, backlash=False)
        nw = len(fm.names)
        x0[nw:] = rate_a * fm.rigid_a + rate_y * fm.rigid_y
        _, u0 = fm.equilibrium(pose)
        bank = ControllerBank.from_machine(machine, [AxisSetpoints("Y", position=pose.y),
                                                     AxisSetpoints("A", position=pose.a)], t_end=0.01,
                                           initial_torque=dict(zip(machine.drives, (float(v) for v in u0))))
        tables = fm.fast_tables(False)
        rows = fm.kernel_rows(bank.drive_names, False)
        order = [fm.inputs.index(n) for n in bank.drive_names]
        status, _, _, _, X, _ = run_fast_loop(bank, 1, 1, tables, rows, x0, u0, order, keep_states=True)
        assert status == 0
        runs[on] = (fm, X[1], pose, rate_a, rate_y)
    fm, x_on, pose, rate_a, rate_y = runs[True]
    x_off = runs[False][1]
    t = fm.kernel_tables(False)
    i = int(np.argmin(np.abs(np.asarray(fm._table_nodes()) - pose.a)))
    from feeddrive.simulation.fast.series import trig_basis

    corr = np.einsum("b,bkr->kr", trig_basis(pose.a, fm.settings.harmonics)[0], t["QV_c"])
    force = corr[0] * rate_a ** 2 + corr[1] * rate_a * rate_y
    expected = t["GQ"][i] @ force
    # the same step but for the added forces' sampled response: the loop reads the pose through
    # its pose rows, which give the rigid rotation back within about 1e-9 (the identification's
    # fit; 1.2e-9 measured on this machine), so the loop's basis and blend sit that far from the
    # node: 1e-8 of the response
    assert np.max(np.abs((x_on - x_off) - expected)) < 1e-8 * np.max(np.abs(expected))
    assert np.max(np.abs(expected)) > 0.0
