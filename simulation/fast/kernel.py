"""Compiled closed loop of the fast large-motion engine (numba): pose-scheduled exact-ZOH mechanics,
state-dependent large-motion, dead-band and friction inputs, and the controller bank, in one loop.

One loop over the plant steps (``substeps`` per current cycle); per step, with the state
``x = [w, w']`` (absolute coordinates of :mod:`.identify`):

1. the sensor rows the step needs, ``s = s_off + S x`` (:class:`FastRows`, each row once, in
   three blocks by the rate they are needed at): every step the pose ``p = (Y, A)`` (mean of the
   linear scales, mean of the bridge encoders), the channels' sensor coordinates and speeds and
   the bank's motor speeds (as two products on the halves of the state: each of these rows reads
   the positions ``w`` or the speeds ``w'`` only); at the bank's position ticks the motor angles and load positions
   (the only cycles it reads them); at the output samples (every ``out_every`` steps) every
   sensor the run stores and the rows of the workpiece point;
2. the equilibrium at ``p``: ``E(p) = E_per(A) + r_A A + r_Y (Y - Y_ref)`` and the holding torques
   ``u0(A)`` (trigonometric series of the identification); at an output sample the stored
   signals (the workpiece point about ``E(p)`` with its pose-dependent rows, as
   :meth:`~.engine.FastMachine._signals` forms it from a state);
3. at the first step of a current cycle: one current cycle of the bank
   (:func:`feeddrive.control.bank_kernel.bank_cycle`, inlined: the bank's own arithmetic on its
   packed arrays, :class:`~feeddrive.control.bank_state.BankArrays`);
4. the state-dependent inputs of channel ``j``, acting along the sensor coordinate
   ``s_j = c_j w + s_off_j`` (generalised force ``F_j c_j^T``): gear dead band (the difference of
   the dead-band torque from the linear contact torque of the mesh), Coulomb friction with
   pre-sliding (the friction element's law, :func:`feeddrive.physics.friction.bristle_step`
   compiled: the bristle deflection of the channel, its state, advanced exactly with the speed
   ``s'`` held over the step, and its force ``-F``, the force of the step's middle: symplectic)
   plus a constant force, a screw stiffness law ``k(Y)`` (``-(k(Y) - k_id) s`` on the screw
   deflection, ``k_id`` the identified stiffness);
5. ``x+ = [E; 0] + Phi (x - [E; 0]) + Gamma_u (u - u0) + Gamma_f F + g_h`` with the sampled
   matrices blended between the two nearest nodes of the pose table (the two nodes copied out of
   the tables into buffers of their own when the pose enters their interval), and ``g_h`` the response to
   the velocity-quadratic forces (centripetal, Coriolis) of the pose-dependent mass matrix,
   ``h = M'(A) w' A' - 1/2 e_A w'^T M'(A) w'``, and to the rigid motions' velocity-quadratic
   forces that ``M(A)`` does not hold (it changes with A, not with the deformation), measured on
   the Exudyn machine: ``Q_AA(A) A'^2 + Q_AY(A) A' Y'`` less the same velocities' ``-h``
   (:meth:`~.tables.KernelTables.rigid_quadratic_correction`; ``A'``, ``Y'`` the rates of the
   bridge angle and the slide's y in ``w``): the centrifugal load of the turning bridge on its
   deformation, and no force of ``A' Y'`` on the bridge's modes; matrices, blend and ``g_h`` are
   renewed every ``update_every`` steps.

The products (:func:`feeddrive._util.compiled.matvec`, and for the plant's 128 kB matrix
:func:`~feeddrive._util.compiled.matvec_stream`, one row at a time over rows padded to whole cache
lines) sum in the order that vectorises (numba ``fastmath`` reassociation and fused multiply-adds
only): the results differ from a BLAS product by rounding. The states are not kept
(``keep_states`` for a check). The loop allocates nothing (its scratch arrays, :class:`FastWork`,
come from :func:`run_fast_loop`) and counts no references (``_nrt=False``,
:mod:`feeddrive._util.compiled`).

numba's on-disk cache: the loop inlines the bank's cycle and the friction law and calls the
product from other modules; its cache folder is named by a digest of every source it compiles in
(:func:`feeddrive._util.compiled.cached_njit`), so an edit of any of them compiles it afresh.

Returns a status: 0 done, 1 gantry trip (the bank's INFO), 2 non-finite state, 3 the pose left
the identified domain (``INFO2``: step, Y, A).
"""
from __future__ import annotations

from collections import namedtuple

import numpy as np

from ..._util.compiled import matvec as _mv
from ..._util.compiled import matvec_stream as _mv_stream
from ..._util.compiled import cached_njit, line_rows, njit_inline
from ...control import bank_kernel, bank_state
from ...control.bank_kernel import bank_cycle
from ...physics.friction import bristle_step

__all__ = ["run_fast_loop", "FastTables", "FastRows", "CHANNEL_DEAD_BAND", "CHANNEL_FRICTION", "CHANNEL_STIFFNESS"]

#: the loop's compilation, its disk cache keyed on every source it compiles in (the bank's cycle
#: and the friction law included: :func:`feeddrive._util.compiled.cached_njit`), without
#: reference counting (``_nrt=False``, :mod:`feeddrive._util.compiled`)
_njit_loop = cached_njit(__file__, nogil=True, _nrt=False)

#: the friction elements' law (:func:`feeddrive.physics.friction.bristle_step`), compiled into the loop
_friction_step = njit_inline(bristle_step)

#: channel kinds
CHANNEL_DEAD_BAND = 0
CHANNEL_FRICTION = 1
CHANNEL_STIFFNESS = 2

#: The plant tables of a run (:meth:`~.tables.KernelTables.kernel_tables` with the run's domain):
#: ``H`` degree of the series, ``periodic`` (A over the circle), ``a0``, ``da``, ``n_nodes`` the A
#: table (rad), ``y_lo``, ``y_hi``, ``a_lo``, ``a_hi`` the domain (m, rad), ``y_ref`` (m),
#: ``update_every`` (steps), ``PHI``, ``GU``, ``GF``, ``GQ`` the sampled matrices per node, ``E_c``,
#: ``U0_c`` the series of the equilibrium and the holding torques, ``MPR`` the mass matrix's series
#: but its constant term (rows (b, r)), ``r_y``, ``r_a`` the rigid motions, ``CH_kind``, ``CH_par``
#: the channels (their kinds, four parameters each: of a friction channel ``F_c``, the bristle's
#: stiffness and damping and a constant force), ``LAW_Y``, ``LAW_K`` the screw stiffness law,
#: ``coriolis``, ``QV_c`` the series of the rigid motions' velocity-quadratic forces beyond those of
#: ``M(A)`` (rows (b, [A'^2, A' Y'], r):
#: :meth:`~.tables.KernelTables.rigid_quadratic_correction`), ``i_bridge``, ``i_slide_y`` the
#: indices of the bridge angle and the slide's y in ``w``.
FastTables = namedtuple("FastTables", ("H", "periodic", "a0", "da", "n_nodes", "y_lo", "y_hi", "a_lo", "a_hi",
                                       "y_ref", "update_every", "PHI", "GU", "GF", "GQ", "E_c", "U0_c", "MPR", "r_y",
                                       "r_a", "CH_kind", "CH_par", "LAW_Y", "LAW_K", "coriolis", "QV_c", "i_bridge",
                                       "i_slide_y"))

#: The sensor rows of a run (:meth:`~.tables.KernelTables.kernel_rows`): ``S`` (its rows padded
#: with 0 to whole cache lines, :func:`~feeddrive._util.compiled.line_rows`) and ``s_off`` in
#: three blocks, rows ``[0, n_step)`` every step (pose Y, pose A first), ``[n_step, n_tick)`` at the
#: position ticks, ``[n_tick, ...)`` at the output samples: the stored sensors from ``i_store``,
#: the workpiece point's rows from ``i_dep``; ``SQ``, ``SV``, ``n_q``, ``v0`` the every-step rows
#: as products on the halves of the state (:func:`~.tables.step_row_halves`); ``i_chp``, ``i_chv``
#: the channels' positions and speeds and ``i_meas`` the bank's measurements (indices into the
#: first two blocks); ``D_E``, ``Y0_c``, ``rho_dep`` the workpiece point about the equilibrium.
FastRows = namedtuple("FastRows", ("S", "SQ", "SV", "n_q", "v0", "s_off", "n_step", "n_tick", "i_store", "i_dep",
                                   "i_chp", "i_chv", "i_meas", "D_E", "Y0_c", "rho_dep"))


#: The scratch arrays of a run (the loop allocates nothing): state ``x`` (padded with 0 to the rows
#: of ``S``) and next state ``xn``, the equilibrium ``Ew``, holding torques ``u0`` and torques ``u``,
#: the series' basis ``bas`` and its derivative ``dbas``, the blended ``PG = [Phi, Gamma_u,
#: Gamma_f, 0]`` (rows padded to whole cache lines, :func:`~feeddrive._util.compiled.line_rows`)
#: and its input ``vin`` (0 in the padding), the two nodes the blend is between (:func:`_node_slots`:
#: ``nb`` their ``[Phi, Gamma_u, Gamma_f, 0]`` in the rows of ``PG``, ``gb`` their velocity-quadratic
#: matrices, rows padded to whole lines too, ``node`` which nodes and slots), the velocity-quadratic
#: response ``gh`` (``gh0``, ``gh1`` at the nodes, ``hv``, ``mv``, ``mvb``, ``wv`` on the way; ``hv``
#: and ``wv`` 0 beyond ``n_w``, as long as the padded rows), the channel forces ``F``,
#: the channels' bristle deflections ``z`` (the friction channels' state, 0 on the others; the
#: caller's array, advanced in place), the sensor values ``s`` (``sv`` the speed half of the
#: every-step rows on the way), the bank's measurements ``ym`` and
#: torques ``tq``.
FastWork = namedtuple("FastWork", ("x", "xn", "Ew", "u0", "u", "bas", "dbas", "PG", "vin", "nb", "gb", "node", "gh",
                                   "gh0", "gh1", "hv", "mv", "mvb", "wv", "F", "z", "s", "sv", "ym", "tq"))


def _work(tables, rows, x0, u_free, n_bank, z_channels) -> FastWork:
    nx = x0.shape[0]
    nw = nx // 2
    nd, nch = u_free.shape[0], tables.CH_kind.shape[0]
    nbasis = 2 * tables.H + 1
    z = np.zeros
    PG = line_rows(nx, nx + nd + nch)   # padded to whole cache lines: its last columns, and vin's, stay 0
    x = z(max(rows.S.shape[1], nw + rows.SV.shape[1]))  # as long as the rows (padded too): 0 beyond nx
    x[:nx] = x0
    nodes = line_rows(2 * nx, PG.shape[1]).reshape(2, nx, PG.shape[1])  # two nodes in the rows of PG
    line = max(nw, tables.MPR.shape[1])   # the velocities and forces of w, as long as the padded rows
    return FastWork(x=x, xn=z(nx), Ew=z(nw), u0=z(nd), u=np.array(u_free, float), bas=z(nbasis),
                    dbas=z(nbasis), PG=PG, vin=z(PG.shape[1]), nb=nodes,
                    gb=line_rows(2 * nx, nw).reshape(2, nx, -1),
                    node=np.array([-1, -1, 0], np.int64), gh=z(nx), gh0=z(nx), gh1=z(nx),
                    hv=z(line), mv=z(nw), mvb=z(tables.MPR.shape[0]), wv=z(line), F=z(nch), z=z_channels,
                    s=z(rows.S.shape[0]), sv=z(rows.SV.shape[0]), ym=z(3 * n_bank), tq=z(n_bank))


@njit_inline
def _node_slots(T, NODE, NB, GB, i0, i1):
    """The slot (0 or 1) that holds node ``i0`` of the pose table in the node buffers ``NB``
    (``[Phi, Gamma_u, Gamma_f]`` in the padded rows of the blend) and ``GB`` (``GQ``); node ``i1``
    is in the other. ``NODE`` = (node of slot ``NODE[2]``, the other node, ``NODE[2]``) of the last
    call. A node not held is copied in from the tables; a move to the next or the previous
    interval copies one node, the other stays: the blend reads the two nodes from these buffers
    (in the second-level cache) instead of from the tables of every node (tens of MB)."""
    a = NODE[2]
    if NODE[0] == i0 and NODE[1] == i1:
        return a
    if NODE[1] == i0:        # the next interval: the node held as i1 is now i0
        a = 1 - a
        _load_node(T, NB, GB, i1, 1 - a)
    elif NODE[0] == i1:      # the previous interval: the node held as i0 is now i1
        a = 1 - a
        _load_node(T, NB, GB, i0, a)
    else:
        a = 0
        _load_node(T, NB, GB, i0, 0)
        _load_node(T, NB, GB, i1, 1)
    NODE[0] = i0
    NODE[1] = i1
    NODE[2] = a
    return a


@njit_inline
def _load_node(T, NB, GB, i, slot):
    """Node ``i`` of the tables into ``slot`` of the node buffers (:func:`_node_slots`)."""
    PHI, GU, GF, GQ = T.PHI, T.GU, T.GF, T.GQ
    nx, nd, nch = PHI.shape[1], GU.shape[2], GF.shape[2]
    for r in range(nx):
        for c in range(nx):
            NB[slot, r, c] = PHI[i, r, c]
        for c in range(nd):
            NB[slot, r, nx + c] = GU[i, r, c]
        for c in range(nch):
            NB[slot, r, nx + nd + c] = GF[i, r, c]
    for r in range(GQ.shape[1]):
        for c in range(GQ.shape[2]):
            GB[slot, r, c] = GQ[i, r, c]


@njit_inline
def _step_rows(R, x, s, sv, nw):
    """The every-step sensor rows ``s[:n_step] = S[:n_step] x`` from their products on the halves
    of the state (``FastRows.SQ`` on ``w``, ``SV`` on ``w'`` into ``sv``): the terms of each row,
    without the zeros of the other half."""
    n_q, v0, n_step = R.n_q, R.v0, R.n_step
    _mv(R.SQ, x, s, 0, n_q)
    _mv(R.SV, x[nw:], sv, 0, n_step - v0)
    for r in range(n_q, v0):
        s[r] = 0.0
    for r in range(v0, n_step):
        if r < n_q:
            s[r] += sv[r - v0]
        else:
            s[r] = sv[r - v0]


@njit_inline
def _trig(a, H, out):
    """Basis ``[1, cos a, sin a, ..., cos H a, sin H a]`` into ``out`` (2H+1,)."""
    out[0] = 1.0
    c1 = np.cos(a)
    s1 = np.sin(a)
    c, s = 1.0, 0.0
    for k in range(1, H + 1):
        c, s = c * c1 - s * s1, s * c1 + c * s1
        out[2 * k - 1] = c
        out[2 * k] = s


@njit_inline
def _dtrig(a, H, out):
    """Derivative of the basis of :func:`_trig` with respect to ``a``."""
    out[0] = 0.0
    c1 = np.cos(a)
    s1 = np.sin(a)
    c, s = 1.0, 0.0
    for k in range(1, H + 1):
        c, s = c * c1 - s * s1, s * c1 + c * s1
        out[2 * k - 1] = -k * s
        out[2 * k] = k * c


@njit_inline
def _channel_forces(T, R, s, Y, h, Z, F):
    """The channels' generalised forces ``F`` (along their sensor coordinates) at the sensor values
    ``s`` over a step of ``h`` seconds; the friction channels' bristle deflections ``Z`` advanced
    over it."""
    CH_kind, CH_par, s_off = T.CH_kind, T.CH_par, R.s_off
    for j in range(CH_kind.shape[0]):
        sp = s_off[R.i_chp[j]] + s[R.i_chp[j]]
        sv = s[R.i_chv[j]]
        kind = CH_kind[j]
        if kind == CHANNEL_DEAD_BAND:
            stiff = CH_par[j, 0]
            damp = CH_par[j, 1]
            half = CH_par[j, 2]
            lin = stiff * sp + damp * sv
            if sp > half:
                act = stiff * (sp - half) + damp * sv
            elif sp < -half:
                act = stiff * (sp + half) + damp * sv
            else:
                act = 0.0
            F[j] = lin - act  # force along +s: minus the torque's excess over the linear mesh
        elif kind == CHANNEL_FRICTION:
            # the friction element's law (feeddrive.physics.friction), compiled: the bristle
            # state Z[j] advanced with the speed held over the step, and its force
            f = 0.0
            if CH_par[j, 0] > 0.0:
                f, Z[j] = _friction_step(sv, h, Z[j], CH_par[j, 0], CH_par[j, 1], CH_par[j, 2])
            F[j] = -f + CH_par[j, 3]
        else:
            # spring of a pose-dependent stiffness law k(Y) (linear in the table, held beyond it)
            # against the identified stiffness CH_par[j, 0]: the difference acts on s
            LAW_Y, LAW_K = T.LAW_Y, T.LAW_K
            nl = LAW_Y.shape[0]
            if Y <= LAW_Y[0]:
                kY = LAW_K[0]
            elif Y >= LAW_Y[nl - 1]:
                kY = LAW_K[nl - 1]
            else:
                q = 0
                while LAW_Y[q + 1] < Y:
                    q += 1
                fq = (Y - LAW_Y[q]) / (LAW_Y[q + 1] - LAW_Y[q])
                kY = (1.0 - fq) * LAW_K[q] + fq * LAW_K[q + 1]
            F[j] = -(kY - CH_par[j, 0]) * sp


@njit_inline
def _store(T, R, s, bas, A, dYr, OUT, col):
    """The stored signals of one sample into ``OUT[:, col]``: the pose, the sensors, the workpiece
    point about the equilibrium of the pose (its rows on the state less the same rows on
    ``[E(p); 0]``, which ``D_E`` holds on each term of the series of ``E``, on ``r_A`` and on ``r_Y``)."""
    s_off = R.s_off
    OUT[0, col] = s_off[0] + s[0]
    OUT[1, col] = s_off[1] + s[1]
    i_s, i_d = R.i_store, R.i_dep
    n_st = i_d - i_s
    for c in range(n_st):
        OUT[2 + c, col] = s_off[i_s + c] + s[i_s + c]
    Y0_c, D_E, rho = R.Y0_c, R.D_E, R.rho_dep
    nbasis = bas.shape[0]
    ndep = Y0_c.shape[1]
    for j in range(ndep):
        v = rho[0, j] * A + rho[1, j] * dYr
        for b in range(nbasis):
            q = b * ndep + j
            e = D_E[nbasis, q] * A + D_E[nbasis + 1, q] * dYr
            for bb in range(nbasis):
                e += bas[bb] * D_E[bb, q]
            v += bas[b] * (Y0_c[b, j] + s[i_d + q] - e)
        OUT[2 + n_st + j, col] = v


@_njit_loop
def _loop(n_steps, substeps, out_every, Tc, T, R, b, W, order, OUT, U, X, INFO2):
    x, xn, Ew, u0, u, bas, dbas, PG, vin = W.x, W.xn, W.Ew, W.u0, W.u, W.bas, W.dbas, W.PG, W.vin
    gh, gh0, gh1, hv, mv, mvb, wv, F, s, ym, tq = W.gh, W.gh0, W.gh1, W.hv, W.mv, W.mvb, W.wv, W.F, W.s, W.ym, W.tq
    Z = W.z
    NB, GB, NODE = W.nb, W.gb, W.node
    h = Tc / substeps
    nx = T.PHI.shape[1]
    nw = nx // 2
    nd = u.shape[0]
    nb = order.shape[0]
    nch = T.CH_kind.shape[0]
    n_pg = PG.shape[1]
    H = T.H
    nbasis = 2 * H + 1
    S, s_off = R.S, R.s_off
    n_step, n_tick, n_rows = R.n_step, R.n_tick, S.shape[0]
    i_meas = R.i_meas
    E_c, U0_c, MPR = T.E_c, T.U0_c, T.MPR
    r_y, r_a = T.r_y, T.r_a
    keep_states = X.shape[0] == n_steps + 1
    for r in range(nx):
        gh[r] = 0.0
    KS = b.KS
    _step_rows(R, x, s, W.sv, nw)
    for k in range(n_steps + 1):
        # ---- pose and equilibrium of sample k ----
        Y = s_off[0] + s[0]
        A = s_off[1] + s[1]
        if k < n_steps:
            if not (np.isfinite(Y) and np.isfinite(A)):
                INFO2[0] = k
                return 2, k
            if Y < T.y_lo or Y > T.y_hi or ((not T.periodic) and (A < T.a_lo or A > T.a_hi)):
                INFO2[0] = k
                INFO2[1] = Y
                INFO2[2] = A
                return 3, k
        _trig(A, H, bas)
        dYr = Y - T.y_ref
        for r in range(nw):
            Ew[r] = r_a[r] * A + r_y[r] * dYr
        for q in range(nbasis):
            bb = bas[q]
            for r in range(nw):
                Ew[r] += bb * E_c[q, r]
        for r in range(nw):
            vin[r] = x[r] - Ew[r]
            vin[nw + r] = x[nw + r]
        # ---- outputs of an output sample ----
        if k % out_every == 0:
            _mv(S, x, s, n_tick, n_rows)
            _store(T, R, s, bas, A, dYr, OUT, k // out_every)
        if keep_states:
            for r in range(nx):
                X[k, r] = x[r]
        if k == n_steps:
            break
        for i in range(nd):
            u0[i] = 0.0
        for q in range(nbasis):
            bb = bas[q]
            for i in range(nd):
                u0[i] += bb * U0_c[q, i]
        # ---- pose-table blend and velocity-quadratic forces, every update_every steps ----
        if k % T.update_every == 0:
            sa = (A - T.a0) / T.da
            i0 = int(np.floor(sa))
            f = sa - i0
            if T.periodic:
                i0 = i0 % T.n_nodes
                i1 = (i0 + 1) % T.n_nodes
            else:
                if i0 < 0:
                    i0, f = 0, 0.0
                if i0 >= T.n_nodes - 1:
                    i0, f = T.n_nodes - 2, 1.0
                i1 = i0 + 1
            g = 1.0 - f
            lo = _node_slots(T, NODE, NB, GB, i0, i1)
            hi = 1 - lo
            for r in range(nx):
                for c in range(n_pg):
                    PG[r, c] = g * NB[lo, r, c] + f * NB[hi, r, c]
            if T.coriolis:
                # M'(A) w' without forming M'(A): the series' derivative term by term
                _dtrig(A, H, dbas)
                for r in range(nw):
                    wv[r] = x[nw + r]
                _mv(MPR, wv, mvb, 0, MPR.shape[0])  # rows (b, r), b >= 1
                for r in range(nw):
                    mv[r] = 0.0
                for q in range(1, nbasis):
                    db = dbas[q]
                    for r in range(nw):
                        mv[r] += db * mvb[(q - 1) * nw + r]
                wa = x[nw + T.i_bridge]
                quad = 0.0
                for r in range(nw):
                    quad += wv[r] * mv[r]
                for r in range(nw):
                    hv[r] = -mv[r] * wa  # generalised force -h
                hv[T.i_bridge] += 0.5 * quad
                # the rigid motions' forces that M(A) does not hold (centrifugal load of the
                # bridge's deformation; the A' Y' term on its modes cancelled)
                QV = T.QV_c
                wy = x[nw + T.i_slide_y]
                for q in range(nbasis):
                    caa = bas[q] * wa * wa
                    cay = bas[q] * wa * wy
                    for r in range(nw):
                        hv[r] += caa * QV[q, 0, r] + cay * QV[q, 1, r]
                _mv(GB[lo], hv, gh0, 0, nx)
                _mv(GB[hi], hv, gh1, 0, nx)
                for r in range(nx):
                    gh[r] = g * gh0[r] + f * gh1[r]
        # ---- controller: one current cycle at the first plant step of the cycle ----
        if k % substeps == 0:
            if KS[bank_state.PH_P] == 0:  # angles and load positions: read at the position ticks only
                _mv(S, x, s, n_step, n_tick)
            for r in range(3 * nb):
                q = i_meas[r]
                ym[r] = s_off[q] + s[q]
            if bank_cycle(b, Tc, ym, tq):
                return 1, k
            for j in range(nb):
                u[order[j]] = tq[j]
        # ---- state-dependent inputs ----
        _channel_forces(T, R, s, Y, h, Z, F)
        # ---- mechanics step ----
        for c in range(nd):
            vin[nx + c] = u[c] - u0[c]
        for c in range(nch):
            vin[nx + nd + c] = F[c]
        _mv_stream(PG, vin, xn, 0, nx)
        for r in range(nw):
            x[r] = xn[r] + gh[r] + Ew[r]
            x[nw + r] = xn[nw + r] + gh[nw + r]
        for i in range(nd):
            U[k, i] = u[i]
        _step_rows(R, x, s, W.sv, nw)
    return 0, n_steps





def run_fast_loop(bank, n_steps: int, substeps: int, tables: FastTables, rows: FastRows, x0: np.ndarray,
                  u_free: np.ndarray, order, keep_states: bool = False, out_every: int = 1,
                  friction_state: np.ndarray | None = None):
    """Run the compiled loop (module docstring) for ``n_steps`` plant steps from ``x0``.

    Parameters
    ----------
    bank : feeddrive.control.bank.ControllerBank
        Continues from its present cycle; its state and log are written back.
    n_steps, substeps : int
        Plant steps, and plant steps per current cycle.
    tables : FastTables
        The plant tables (:meth:`feeddrive.simulation.fast.engine.FastMachine.kernel_tables` with
        the run's domain, :meth:`~.tables.KernelTables.fast_tables`).
    rows : FastRows
        The sensor rows (:meth:`~.tables.KernelTables.kernel_rows`).
    x0 : (n_x,) ndarray
        Start state ``[w, w']``.
    u_free : (n_drives,) ndarray
        Torques of the drives the bank does not control (N m, machine order).
    order : sequence of int
        Machine index of each bank drive.
    keep_states : bool
        Also return the states of every step (else ``X`` is None).
    out_every : int
        Plant steps between two stored samples (the first is step 0).
    friction_state : (n_channels,) ndarray, optional
        The bristle deflection of every channel (0 but for the friction channels) at the start,
        updated in place to the end of the run; default: at rest (unloaded).

    Returns
    -------
    status, steps done, OUT (n_signals, n_steps // out_every + 1) the outputs of every stored
    sample, U (n_steps, n_drives), X (n_steps + 1, n_x) or None, INFO2 (3,)
    """
    t, o = tables, rows
    n_basis = 2 * int(t.H) + 1
    if o.D_E.shape != (n_basis + 2, n_basis * o.Y0_c.shape[1]) or o.S.shape[0] != o.i_dep + o.D_E.shape[1]:
        raise ValueError(f"run_fast_loop: rows S {o.S.shape}, D_E {o.D_E.shape}, Y0_c {o.Y0_c.shape}, "
                         f"i_dep {o.i_dep} do not fit a series of degree {t.H}")
    out_every = int(out_every)
    if out_every < 1:
        raise ValueError(f"run_fast_loop: out_every: expected a whole number >= 1, got {out_every!r}")
    p = bank_state.pack(bank)
    n_steps = int(n_steps)
    OUT = np.empty((2 + o.i_dep - o.i_store + o.Y0_c.shape[1], n_steps // out_every + 1))
    U = np.empty((n_steps, u_free.shape[0]))
    X = np.empty((n_steps + 1 if keep_states else 0, x0.shape[0]))
    INFO2 = np.zeros(3)
    CH_z = np.zeros(t.CH_kind.shape[0]) if friction_state is None else friction_state
    if not isinstance(CH_z, np.ndarray) or CH_z.shape != t.CH_kind.shape or CH_z.dtype != np.float64 \
            or not CH_z.flags.c_contiguous:
        raise ValueError(f"run_fast_loop: friction_state: expected a contiguous float array of shape "
                         f"{t.CH_kind.shape}, got {getattr(CH_z, 'dtype', type(CH_z))} {np.shape(CH_z)}")
    W = _work(t, o, np.ascontiguousarray(x0, float), np.ascontiguousarray(u_free, float), len(order), CH_z)
    status, k = _loop(n_steps, int(substeps), out_every, float(bank.cycle), t, o, p, W, np.asarray(order, np.int64),
                      OUT, U, X, INFO2)
    bank_state.unpack(bank, p)
    if status == 1:
        bank_kernel.raise_trip(bank, p)
    return status, k, OUT, U, (X if keep_states else None), INFO2
