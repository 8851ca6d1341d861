"""Compiled closed loop of the fast large-motion engine (numba): pose-scheduled exact-ZOH mechanics,
state-dependent large-motion, dead-band and friction inputs, and the controller bank.

One loop over the plant steps (``substeps`` per current cycle); per step, with the state
``x = [w, w']`` (absolute coordinates of :mod:`.identify`):

1. one product of the stacked sensor rows with the state, ``s = s_off + S x``: the pose ``p = (Y,
   A)`` (mean of the linear scales, mean of the bridge encoders), every sensor the run stores, the
   channels' sensor coordinates and speeds, the bank's measurements (each row once: a channel or
   a measurement that is a sensor is an index into ``s``), and the rows of the workpiece point;
2. the equilibrium at ``p``: ``E(p) = E_per(A) + r_A A + r_Y (Y - Y_ref)`` and the holding torques
   ``u0(A)`` (trigonometric series of the identification); the stored signals of the sample (the
   workpiece point about ``E(p)`` with its pose-dependent rows, as
   :meth:`~.engine.FastMachine._signals` forms it from a state);
3. at the first step of a current cycle: one current cycle of the bank on the measurements
   ``[motor angles, motor speeds, load positions]`` (:func:`feeddrive.control.bank_kernel._run` in
   its measured mode, the bank's own arithmetic);
4. the state-dependent inputs of channel ``j``, acting along the sensor coordinate
   ``s_j = c_j w + s_off_j`` (generalised force ``F_j c_j^T``): gear dead band (the difference of
   the dead-band torque from the linear contact torque of the mesh), Coulomb friction with
   pre-sliding (the friction element's law, :func:`feeddrive.physics.friction.bristle_step`
   compiled: the bristle deflection of the channel, its state, advanced exactly with the speed
   ``s'`` held over the step, and its force ``-F``, the force of the step's middle: symplectic)
   plus a constant force, a
   screw stiffness law ``k(Y)`` (``-(k(Y) - k_id) s`` on the screw deflection, ``k_id`` the
   identified stiffness);
5. ``x+ = [E; 0] + Phi (x - [E; 0]) + Gamma_u (u - u0) + Gamma_f F + g_h`` with the sampled
   matrices blended between the two nearest nodes of the pose table, and ``g_h`` the response to
   the velocity-quadratic forces (centripetal, Coriolis) of the pose-dependent mass matrix,
   ``h = M'(A) w' A' - 1/2 e_A w'^T M'(A) w'``; matrices, blend and ``g_h`` are renewed every
   ``update_every`` steps.

The products (:func:`_mv`) sum in the order that vectorises (numba ``fastmath`` reassociation and
fused multiply-adds only): the results differ from a BLAS product by rounding. The states are not
kept (``keep_states`` for a check): the stored signals are a quarter of their size.

Returns a status: 0 done, 1 gantry trip (the bank's INFO), 2 non-finite state, 3 the pose left
the identified domain (``INFO2``: step, Y, A).
"""
from __future__ import annotations

import numpy as np

from ...control import bank_kernel, bank_state
from ...control.bank_kernel import _njit
from ...physics.friction import bristle_step

__all__ = ["run_fast_loop", "CHANNEL_DEAD_BAND", "CHANNEL_FRICTION", "CHANNEL_STIFFNESS"]

#: the products of the loop (:func:`_mv`) may reorder their sums (vectorised) and fuse multiply-adds;
#: nothing else is relaxed (no finite-math assumptions: the loop checks for non-finite states)
_FASTMATH = frozenset({"reassoc", "contract"})
_njit_fm = (bank_kernel.numba.njit(cache=True, nogil=True, fastmath=set(_FASTMATH)) if bank_kernel.numba is not None
            else _njit)

#: the friction elements' law (:func:`feeddrive.physics.friction.bristle_step`), compiled into the loop
_friction_step = _njit(bristle_step)

#: channel kinds
CHANNEL_DEAD_BAND = 0
CHANNEL_FRICTION = 1
CHANNEL_STIFFNESS = 2


@_njit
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


@_njit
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


@_njit_fm
def _mv(A, v, out):
    """out = A v (rows of A; reassociated sums, four rows at a time)."""
    R, C = A.shape
    r4 = R - R % 4
    for r in range(0, r4, 4):
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        s3 = 0.0
        for c in range(C):
            vc = v[c]
            s0 += A[r, c] * vc
            s1 += A[r + 1, c] * vc
            s2 += A[r + 2, c] * vc
            s3 += A[r + 3, c] * vc
        out[r] = s0
        out[r + 1] = s1
        out[r + 2] = s2
        out[r + 3] = s3
    for r in range(r4, R):
        s = 0.0
        for c in range(C):
            s += A[r, c] * v[c]
        out[r] = s


@_njit
def _loop(n_steps, substeps, Tc, H, periodic, a0, da, n_nodes, y_lo, y_hi, a_lo, a_hi, y_ref, update_every,
          PHI, GU, GF, GQ, E_c, U0_c, MPR, r_y, r_a, S, s_off, i_chp, i_chv, i_meas, n_store, i_dep, D_E, Y0_c,
          rho_dep,
          order, u_free, CH_kind, CH_par, CH_z, LAW_Y, LAW_K, coriolis, i_bridge, x0, OUT, U, X, INFO2,
          DP, DS, FC, FS, NF, DB, DL, DI, POS, DIRECT, INV_MPL, SP, SUBS, XM, XA, GG, GM, GN, GLIM, GEN, GD, CI, CPc, CS,
          KS, LOG, WORK, INFO, EXQ, EXL):
    nx = x0.shape[0]
    nw = nx // 2
    nd = u_free.shape[0]
    nb = order.shape[0]
    nch = CH_kind.shape[0]
    nbasis = 2 * H + 1
    ndep = Y0_c.shape[1]
    keep_states = X.shape[0] == n_steps + 1
    h = Tc / substeps
    x = x0.copy()
    xn = np.empty(nx)
    Ew = np.empty(nw)
    u0 = np.empty(nd)
    u = u_free.copy()
    bas = np.empty(nbasis)
    dbas = np.empty(nbasis)
    # [Phi, Gamma_u, Gamma_f] side by side: one product per step with [x - E, u - u0, F]
    PG = np.empty((nx, nx + nd + nch))
    vin = np.zeros(nx + nd + nch)
    gh = np.zeros(nx)
    gh0 = np.zeros(nx)
    gh1 = np.zeros(nx)
    hv = np.empty(nw)
    mv = np.empty(nw)
    mvb = np.empty(MPR.shape[0])
    wv = np.empty(nw)
    F = np.zeros(nch)
    s = np.empty(S.shape[0])
    ym = np.empty((1, 3 * nb))
    tq = np.empty((1, nb))
    dummy = np.zeros((1, 1))
    dummy1 = np.zeros(1)
    _mv(S, x, s)
    for k in range(n_steps + 1):
        # ---- pose and equilibrium of sample k ----
        Y = s_off[0] + s[0]
        A = s_off[1] + s[1]
        if k < n_steps:
            if not (np.isfinite(Y) and np.isfinite(A)):
                INFO2[0] = k
                return 2, k
            if Y < y_lo or Y > y_hi or ((not periodic) and (A < a_lo or A > a_hi)):
                INFO2[0] = k
                INFO2[1] = Y
                INFO2[2] = A
                return 3, k
        _trig(A, H, bas)
        dYr = Y - y_ref
        for r in range(nw):
            Ew[r] = r_a[r] * A + r_y[r] * dYr
        for b in range(nbasis):
            bb = bas[b]
            for r in range(nw):
                Ew[r] += bb * E_c[b, r]
        for r in range(nw):
            vin[r] = x[r] - Ew[r]
            vin[nw + r] = x[nw + r]
        # ---- outputs of sample k: the stored rows, the workpiece point about E(p) ----
        for c in range(n_store):
            OUT[c, k] = s_off[c] + s[c]
        for j in range(ndep):
            v = rho_dep[0, j] * A + rho_dep[1, j] * dYr
            for b in range(nbasis):
                # row (b, j) on x less on [E(p); 0]: D_E holds it on the series of E, on r_A and on r_Y
                q = b * ndep + j
                e = D_E[nbasis, q] * A + D_E[nbasis + 1, q] * dYr
                for bb in range(nbasis):
                    e += bas[bb] * D_E[bb, q]
                v += bas[b] * (Y0_c[b, j] + s[i_dep + q] - e)
            OUT[n_store + j, k] = v
        if keep_states:
            X[k] = x
        if k == n_steps:
            break
        for i in range(nd):
            u0[i] = 0.0
        for b in range(nbasis):
            bb = bas[b]
            for i in range(nd):
                u0[i] += bb * U0_c[b, i]
        # ---- pose-table blend and velocity-quadratic forces, every update_every steps ----
        if k % update_every == 0:
            sa = (A - a0) / da
            i0 = int(np.floor(sa))
            f = sa - i0
            if periodic:
                i0 = i0 % n_nodes
                i1 = (i0 + 1) % n_nodes
            else:
                if i0 < 0:
                    i0, f = 0, 0.0
                if i0 >= n_nodes - 1:
                    i0, f = n_nodes - 2, 1.0
                i1 = i0 + 1
            g = 1.0 - f
            for r in range(nx):
                for c in range(nx):
                    PG[r, c] = g * PHI[i0, r, c] + f * PHI[i1, r, c]
                for c in range(nd):
                    PG[r, nx + c] = g * GU[i0, r, c] + f * GU[i1, r, c]
                for c in range(nch):
                    PG[r, nx + nd + c] = g * GF[i0, r, c] + f * GF[i1, r, c]
            if coriolis:
                # M'(A) w' without forming M'(A): the series' derivative term by term
                _dtrig(A, H, dbas)
                for r in range(nw):
                    wv[r] = x[nw + r]
                _mv(MPR, wv, mvb)  # rows (b, r), b >= 1
                for r in range(nw):
                    mv[r] = 0.0
                for b in range(1, nbasis):
                    db = dbas[b]
                    for r in range(nw):
                        mv[r] += db * mvb[(b - 1) * nw + r]
                wa = x[nw + i_bridge]
                quad = 0.0
                for r in range(nw):
                    quad += wv[r] * mv[r]
                for r in range(nw):
                    hv[r] = -mv[r] * wa  # generalised force -h
                hv[i_bridge] += 0.5 * quad
                _mv(GQ[i0], hv, gh0)
                _mv(GQ[i1], hv, gh1)
                for r in range(nx):
                    gh[r] = g * gh0[r] + f * gh1[r]
        # ---- controller: one current cycle at the first plant step of the cycle ----
        if k % substeps == 0:
            for r in range(3 * nb):
                q = i_meas[r]
                ym[0, r] = s_off[q] + s[q]
            status, _ = bank_kernel._run(0, 1, Tc, dummy, dummy, dummy, dummy, dummy1, dummy1, dummy1, dummy,
                                         tq, ym, DP, DS, FC, FS, NF, DB, DL, DI, POS, DIRECT, INV_MPL, SP, SUBS, XM,
                                         XA, GG, GM, GN, GLIM, GEN, GD, CI, CPc, CS, KS, LOG, WORK, INFO,
                                         EXQ, EXL)
            if status == 1:
                return 1, k
            for j in range(nb):
                u[order[j]] = tq[0, j]
        # ---- state-dependent inputs ----
        for j in range(nch):
            sp = s_off[i_chp[j]] + s[i_chp[j]]
            sv = s[i_chv[j]]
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
                # state CH_z[j] advanced with the speed held over the step, and its force
                f = 0.0
                if CH_par[j, 0] > 0.0:
                    f, CH_z[j] = _friction_step(sv, h, CH_z[j], CH_par[j, 0], CH_par[j, 1], CH_par[j, 2])
                F[j] = -f + CH_par[j, 3]
            else:
                # spring of a pose-dependent stiffness law k(Y) (linear in the table, held beyond
                # it) against the identified stiffness CH_par[j, 0]: the difference acts on s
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
        # ---- mechanics step ----
        for c in range(nd):
            vin[nx + c] = u[c] - u0[c]
        for c in range(nch):
            vin[nx + nd + c] = F[c]
        _mv(PG, vin, xn)
        for r in range(nw):
            x[r] = xn[r] + gh[r] + Ew[r]
            x[nw + r] = xn[nw + r] + gh[nw + r]
        for i in range(nd):
            U[k, i] = u[i]
        _mv(S, x, s)
    return 0, n_steps


def run_fast_loop(bank, n_steps: int, substeps: int, tables, rows, x0: np.ndarray, u_free: np.ndarray, order,
                  keep_states: bool = False, friction_state: np.ndarray | None = None):
    """Run the compiled loop (module docstring) for ``n_steps`` plant steps from ``x0``.

    Parameters
    ----------
    bank : feeddrive.control.bank.ControllerBank
        Continues from its present cycle; its state and log are written back.
    n_steps, substeps : int
        Plant steps, and plant steps per current cycle.
    tables : mapping
        The arrays of :meth:`feeddrive.simulation.fast.engine.FastMachine.kernel_tables`.
    rows : mapping
        The rows the loop applies to every state (:meth:`feeddrive.simulation.fast.engine.
        FastMachine.kernel_rows`): ``S``, ``s_off``, ``i_chp``, ``i_chv``, ``i_meas``, ``n_store``,
        ``i_dep``, ``D_E``, ``Y0_c``, ``rho_dep``.
    x0 : (n_x,) ndarray
        Start state ``[w, w']``.
    u_free : (n_drives,) ndarray
        Torques of the drives the bank does not control (N m, machine order).
    order : sequence of int
        Machine index of each bank drive.
    keep_states : bool
        Also return the states (else ``X`` is None).
    friction_state : (n_channels,) ndarray, optional
        The bristle deflection of every channel (0 but for the friction channels) at the start,
        updated in place to the end of the run; default: at rest (unloaded).

    Returns
    -------
    status, steps done, OUT (n_store + n_dep, n_steps + 1) the outputs of every sample, U (n_steps,
    n_drives), X (n_steps + 1, n_x) or None, INFO2 (3,)
    """
    t, o = tables, rows
    n_basis = 2 * int(t["H"]) + 1
    if o["D_E"].shape != (n_basis + 2, n_basis * o["Y0_c"].shape[1]) or o["S"].shape[0] != o["i_dep"] + o["D_E"].shape[1]:
        raise ValueError(f"run_fast_loop: rows S {o['S'].shape}, D_E {o['D_E'].shape}, Y0_c {o['Y0_c'].shape}, "
                         f"i_dep {o['i_dep']} do not fit a series of degree {t['H']}")
    p = bank_state.pack(bank)
    n_steps = int(n_steps)
    MPR = t["MP_c"][1:].reshape(-1, t["MP_c"].shape[2])
    OUT = np.empty((int(o["n_store"]) + o["Y0_c"].shape[1], n_steps + 1))
    U = np.empty((n_steps, u_free.shape[0]))
    X = np.empty((n_steps + 1 if keep_states else 0, x0.shape[0]))
    INFO2 = np.zeros(3)
    CH_z = np.zeros(t["CH_kind"].shape[0]) if friction_state is None else friction_state
    if CH_z.shape != t["CH_kind"].shape or CH_z.dtype != np.float64:
        raise ValueError(f"run_fast_loop: friction_state: expected a float array of shape {t['CH_kind'].shape}, "
                         f"got {CH_z.dtype} {CH_z.shape}")
    status, k = _loop(n_steps, int(substeps), float(bank.cycle), int(t["H"]), bool(t["periodic"]),
                      float(t["a0"]), float(t["da"]), int(t["n_nodes"]), float(t["y_lo"]), float(t["y_hi"]),
                      float(t["a_lo"]), float(t["a_hi"]), float(t["y_ref"]), int(t["update_every"]),
                      t["PHI"], t["GU"], t["GF"], t["GQ"], t["E_c"], t["U0_c"], np.ascontiguousarray(MPR), t["r_y"],
                      t["r_a"], o["S"], o["s_off"], o["i_chp"], o["i_chv"], o["i_meas"], int(o["n_store"]),
                      int(o["i_dep"]), o["D_E"], o["Y0_c"], o["rho_dep"], np.asarray(order, np.int64), np.ascontiguousarray(u_free, float),
                      t["CH_kind"], t["CH_par"], CH_z, t["LAW_Y"], t["LAW_K"], bool(t["coriolis"]), int(t["i_bridge"]),
                      np.ascontiguousarray(x0, float), OUT, U, X, INFO2, *(p[key] for key in bank_kernel._ORDER))
    bank_state.unpack(bank, p)
    if status == 1:
        bank_kernel._raise_trip(bank, p)
    return status, k, OUT, U, (X if keep_states else None), INFO2
