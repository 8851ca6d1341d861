"""The compiled loop of the fast engine (:mod:`feeddrive.simulation.fast.kernel`) against the
straightforward evaluation of its own states.

The loop does not keep the states: per sample it stores the sensor signals, formed from one
product of the stacked sensor rows with the state (each row once: the bank's measurements and
the channels' sensor coordinates are indices into it) and the workpiece point about the
equilibrium of the pose. Run once with ``keep_states=True``, the same run must give

* the signals :meth:`~feeddrive.simulation.fast.engine.FastMachine._signals` computes from the
  kept states (one dense product of every sensor row with every state, then the
  pose-dependent rows of the workpiece point);
* the torques of a fresh bank fed, cycle by cycle, with the measurements the sensor rows give
  on the kept states (:func:`feeddrive.control.bank_kernel.run_measured`).

Both only differ by the order of the sums (rounding): measured 1.4e-11 of the peak for the
signals (the screw deflection, a difference of two nut positions), well below the 1e-9 allowed.
"""
from __future__ import annotations

import sys

sys.exudynFast = True  # noqa: E402 - before the first import of exudyn
import math  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

pytest.importorskip("numba")

from feeddrive.control import bank_kernel  # noqa: E402
from feeddrive.control.bank import ControllerBank  # noqa: E402
from feeddrive.control.setpoints import AxisSetpoints  # noqa: E402
from feeddrive.config.pose import Pose  # noqa: E402
from feeddrive.simulation.fast.engine import FastMachine  # noqa: E402
from feeddrive.simulation.fast.kernel import run_fast_loop  # noqa: E402

T = 0.03


@pytest.fixture(scope="module")
def machine(reference_machine):
    return reference_machine


@pytest.fixture(scope="module")
def run(machine, reference_without_coulomb, fast_test_settings):
    """A swing of A through the gear dead band with a Y step, from rest (the loop's arguments as
    :meth:`FastMachine.simulate` builds them), states kept. The identification of the test run
    (``tests/conftest.py``, without the Coulomb friction) with the reference machine's friction as
    the engine's settings: the friction channels of the reference machine."""
    ya, aa = machine.y_axis, machine.a_axis
    fm = FastMachine.identify(reference_without_coulomb, y_range=(0.0, 0.6), **fast_test_settings,
                              guide_coulomb=ya.guide_coulomb, guide_presliding_range=ya.presliding_range,
                              guide_presliding_damping=ya.presliding_damping,
                              bearing_coulomb=aa.bearing_coulomb, bearing_presliding_range=aa.presliding_range,
                              bearing_presliding_damping=aa.presliding_damping)
    assert [n for n in fm.kernel_tables()["channel_names"] if n.startswith(("guide", "bearing"))] == \
        ["guide:left", "guide:right", "bearing:left", "bearing:right"]
    pose = Pose(y=0.1, a_deg=20.0)

    def bank():
        def ramp(t0, x0, dx, d):
            return np.array([0.0, t0, t0 + d, 1e3]), np.array([x0, x0, x0 + dx, x0 + dx])

        return ControllerBank.from_machine(
            machine, [AxisSetpoints("Y", position=ramp(0.002, pose.y, 50e-6, 0.01)),
                      AxisSetpoints("A", position=ramp(0.004, pose.a, math.radians(1.5), 0.02))],
            t_end=T + 0.01,
            initial_torque=dict(zip(machine.drives, (float(v) for v in fm.start_model(pose).holding_torques))))

    b = bank()
    t = fm.fast_tables(y_lo=-1.0, y_hi=1.0)
    rows = fm.kernel_rows(b.drive_names)
    n = int(round(T / machine.sampling.current_cycle))
    x0 = fm.start_state(pose)
    _, u0 = fm.equilibrium(pose)
    order = [fm.inputs.index(nm) for nm in b.drive_names]
    b.reset()
    status, k, OUT, U, X, _ = run_fast_loop(b, n, 1, t, rows, x0, u0, order, keep_states=True)
    assert status == 0 and k == n and X.shape == (n + 1, len(x0))
    return fm, pose, rows, OUT, U, X, bank, order


def test_stored_signals_equal_the_signals_of_the_states(run):
    fm, pose, rows, OUT, _, X, _, _ = run
    got = fm._kernel_signals(OUT, pose)
    ref = fm._signals(X, pose)
    assert list(got) == list(ref)
    half = 0.5 * fm.machine.a_axis.backlash
    assert np.min(np.abs(ref["mesh:A_left_sub"])) < half < np.max(np.abs(ref["mesh:A_left_sub"]))  # crossed
    for name, r in ref.items():
        # the order of the sums only: 1e-9 of the peak (measured at most 1.4e-11)
        assert np.max(np.abs(got[name] - r)) <= 1e-9 * np.max(np.abs(r)) + 1e-300, name


def test_bank_in_the_loop_reads_the_sensors_of_the_states(run):
    fm, _, rows, _, U, X, bank, order = run
    b = bank()
    Cm, off = fm._measurement_rows(b.drive_names)
    Y = X[:-1] @ Cm.T + off  # per current cycle: [motor angles, motor speeds, load positions]
    nb = len(b.drive_names)
    b.reset()
    tq = bank_kernel.run_measured(b, Y[:, :nb], Y[:, nb:2 * nb], Y[:, 2 * nb:])
    peak = np.max(np.abs(tq))
    # measurements equal but for rounding, fed through the same compiled bank: 1e-9 of the peak
    assert np.max(np.abs(U[:, order] - tq)) <= 1e-9 * peak
    assert np.max(np.abs(np.diff(tq, axis=0))) > 1e-3 * peak  # the torques do move


@pytest.mark.parametrize("shape", [(118, 134), (28, 118), (7, 5), (3, 64)])
def test_products_on_whole_cache_lines_are_the_matrix_products(shape):
    """The loop's products (:func:`matvec` four rows at a time, :func:`matvec_stream` one row at
    a time) over a block of rows, on a plain array and on rows padded to whole cache lines
    (:func:`line_rows`: zero beyond the columns, each row starting on a 64-byte line), equal
    numpy's product to rounding (1e-13 of the largest term's size); rows outside the block stay."""
    from feeddrive._util.compiled import CACHE_LINE, line_rows, matvec, matvec_stream

    rng = np.random.default_rng(7)
    A = rng.standard_normal(shape)
    v = rng.standard_normal(shape[1])
    padded = line_rows(*shape)
    assert padded.shape[0] == shape[0] and padded.shape[1] % 8 == 0 and shape[1] <= padded.shape[1] < shape[1] + 8
    assert padded.ctypes.data % CACHE_LINE == 0 and not padded.any()
    padded[:, :shape[1]] = A
    v_padded = np.zeros(padded.shape[1])
    v_padded[:shape[1]] = v
    r0, r1 = 1, shape[0] - 1
    exact = A[r0:r1] @ v
    scale = np.abs(A).max() * np.abs(v).max() * shape[1]
    for product in (matvec, matvec_stream):
        for M, x in ((A, v), (padded, v_padded)):
            out = np.full(shape[0], 7.0)
            product(M, x, out, r0, r1)
            np.testing.assert_allclose(out[r0:r1], exact, rtol=0, atol=1e-13 * scale)
            assert out[0] == 7.0 and out[-1] == 7.0


def test_node_buffers_hold_the_two_nodes_of_the_blend():
    """The blend's node buffers (:func:`_node_slots`) after moves to the next interval, the
    previous one, a jump, the same interval, and over the end of a periodic table (the last node
    with the first): the slot returned holds node ``i0`` (``[Phi, Gamma_u, Gamma_f]`` side by side,
    0 in the padding, and its ``GQ``), the other slot node ``i1``; exactly the tables' numbers."""
    from feeddrive._util.compiled import line_rows
    from feeddrive.simulation.fast import kernel

    rng = np.random.default_rng(3)
    n, nx, nd, nch, nw = 6, 4, 2, 3, 2
    PHI, GU, GF, GQ = (rng.standard_normal(s) for s in ((n, nx, nx), (n, nx, nd), (n, nx, nch), (n, nx, nw)))
    T = kernel.FastTables(**{f: None for f in kernel.FastTables._fields} | dict(PHI=PHI, GU=GU, GF=GF, GQ=GQ))
    m = line_rows(nx, nx + nd + nch).shape[1]
    NB = line_rows(2 * nx, m).reshape(2, nx, m)
    GB = np.zeros((2, nx, nw))
    NODE = np.array([-1, -1, 0], np.int64)
    for i0, i1 in ((0, 1), (1, 2), (2, 3), (2, 3), (1, 2), (0, 1), (4, 5), (5, 0), (0, 1), (5, 0), (3, 4)):
        lo = kernel._node_slots(T, NODE, NB, GB, i0, i1)
        for slot, i in ((lo, i0), (1 - lo, i1)):
            assert np.array_equal(NB[slot], np.hstack([PHI[i], GU[i], GF[i], np.zeros((nx, m - nx - nd - nch))]))
            assert np.array_equal(GB[slot], GQ[i])


def test_every_step_rows_on_the_halves_of_the_state_are_the_rows_on_the_state():
    """The every-step sensor rows as two products on the halves of the state
    (:func:`~feeddrive.simulation.fast.tables.step_row_halves`, :func:`_step_rows`), rows of
    positions, of speeds, of both and of neither in any order, and the block of the rows that the
    reference machine gives (positions first, then speeds): equal to numpy's product of the rows
    with the state to rounding (1e-13 of the largest term's size)."""
    from feeddrive.simulation.fast import kernel
    from feeddrive.simulation.fast.tables import step_row_halves

    rng = np.random.default_rng(5)
    nw = 9
    kinds = {"q": (1, 0), "v": (0, 1), "b": (1, 1), "0": (0, 0)}
    for order in ("qqqvvv", "vqbq0v", "0qvqv", "qqq", "vvv", "bvq"):
        rows = np.hstack([np.vstack([rng.standard_normal(nw) * kinds[k][0] for k in order]),
                          np.vstack([rng.standard_normal(nw) * kinds[k][1] for k in order])])
        SQ, SV, n_q, v0 = step_row_halves(rows, nw)
        R = kernel.FastRows(**{f: None for f in kernel.FastRows._fields} | dict(SQ=SQ, SV=SV, n_q=n_q, v0=v0,
                                                                                n_step=len(order)))
        x = np.zeros(nw + SV.shape[1] + 8)
        x[:2 * nw] = rng.standard_normal(2 * nw)
        s = np.full(len(order) + 2, 7.0)
        kernel._step_rows(R, x, s, np.zeros(SV.shape[0]), nw)
        scale = np.abs(rows).max() * np.abs(x).max() * nw
        np.testing.assert_allclose(s[:len(order)], rows @ x[:2 * nw], rtol=0, atol=1e-13 * scale, err_msg=order)
        assert s[-1] == 7.0
