"""Compiled closed loop of the fast large-motion engine (numba): pose-scheduled exact-ZOH mechanics,
state-dependent large-motion, dead-band and friction inputs, and the controller bank.

One loop over the plant steps (``substeps`` per current cycle); per step, with the state
``x = [w, w']`` (absolute coordinates of :mod:`.fast_identify`):

1. the pose ``p = (Y, A) = P w + p_off`` (mean of the linear scales, mean of the bridge encoders);
2. the equilibrium at ``p``: ``E(p) = E_per(A) + r_A A + r_Y (Y - Y_ref)`` and the holding torques
   ``u0(A)`` (trigonometric series of the identification);
3. at the first step of a current cycle: the measurements ``[motor angles, motor speeds, load
   positions] = ym_off + C_m x`` and one current cycle of the bank
   (:func:`feeddrive.control.bank_kernel._run` in its measured mode, the bank's own arithmetic);
4. the state-dependent inputs of channel ``j``, acting along the sensor coordinate
   ``s_j = c_j w + s_off_j`` (generalised force ``F_j c_j^T``): gear dead band (the difference of
   the dead-band torque from the linear contact torque of the mesh), regularised Coulomb
   friction ``-F_c tanh(s'/v_reg)`` plus a constant force, a screw stiffness law ``k(Y)``
   (``-(k(Y) - k_id) s`` on the screw deflection, ``k_id`` the identified stiffness);
5. ``x+ = [E; 0] + Phi (x - [E; 0]) + Gamma_u (u - u0) + Gamma_f F + g_h`` with the sampled
   matrices blended between the two nearest nodes of the pose table, and ``g_h`` the response to
   the velocity-quadratic forces (centripetal, Coriolis) of the pose-dependent mass matrix,
   ``h = M'(A) w' A' - 1/2 e_A w'^T M'(A) w'``; matrices, blend and ``g_h`` are renewed every
   ``update_every`` steps.

Returns a status: 0 done, 1 gantry trip (the bank's INFO), 2 non-finite state, 3 the pose left
the identified domain (``INFO2``: step, Y, A).
"""
from __future__ import annotations

import numpy as np

from ..control import bank_kernel
from ..control.bank_kernel import _njit

__all__ = ["run_fast_loop", "CHANNEL_DEAD_BAND", "CHANNEL_FRICTION", "CHANNEL_STIFFNESS"]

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


@_njit
def _loop(n_steps, substeps, Tc, H, periodic, a0, da, n_nodes, y_lo, y_hi, a_lo, a_hi, y_ref, update_every,
          PHI, GU, GF, GQ, E_c, U0_c, MP_c, r_y, r_a, P_pose, p_off, Cm, ym_off, order, u_free, CH_row, CH_off,
          CH_kind, CH_par, LAW_Y, LAW_K, coriolis, i_bridge, x0, X, U, INFO2,
          DP, DS, FC, FS, NF, DB, DL, DI, POS, DIRECT, INV_MPL, SP, SUBS, XM, XA, GG, GM, GN, GLIM, GEN, GD, CI, CP, CS,
          KS, LOG, WORK, INFO):
    nx = x0.shape[0]
    nw = nx // 2
    nd = u_free.shape[0]
    nb = order.shape[0]
    nch = CH_row.shape[0]
    nbasis = 2 * H + 1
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
    hv = np.empty(nw)
    mv = np.empty(nw)
    F = np.zeros(nch)
    ym = np.empty((1, 3 * nb))
    tq = np.empty((1, nb))
    dummy = np.zeros((1, 1))
    dummy1 = np.zeros(1)
    X[0] = x
    for k in range(n_steps):
        # ---- pose and equilibrium ----
        Y = p_off[0]
        A = p_off[1]
        for r in range(nw):
            Y += P_pose[0, r] * x[r]
            A += P_pose[1, r] * x[r]
        if not (np.isfinite(Y) and np.isfinite(A)):
            INFO2[0] = k
            return 2, k
        if Y < y_lo or Y > y_hi or ((not periodic) and (A < a_lo or A > a_hi)):
            INFO2[0] = k
            INFO2[1] = Y
            INFO2[2] = A
            return 3, k
        _trig(A, H, bas)
        for r in range(nw):
            e = r_a[r] * A + r_y[r] * (Y - y_ref)
            for b in range(nbasis):
                e += bas[b] * E_c[b, r]
            Ew[r] = e
        for i in range(nd):
            v = 0.0
            for b in range(nbasis):
                v += bas[b] * U0_c[b, i]
            u0[i] = v
        # ---- pose-table blend and velocity-quadratic forces, every update_every steps ----
        if k % update_every == 0:
            s = (A - a0) / da
            i0 = int(np.floor(s))
            f = s - i0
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
                    mv[r] = 0.0
                for b in range(1, nbasis):
                    db = dbas[b]
                    for r in range(nw):
                        v = 0.0
                        for c in range(nw):
                            v += MP_c[b, r, c] * x[nw + c]
                        mv[r] += db * v
                wa = x[nw + i_bridge]
                quad = 0.0
                for r in range(nw):
                    quad += x[nw + r] * mv[r]
                for r in range(nw):
                    hv[r] = -mv[r] * wa  # generalised force -h
                hv[i_bridge] += 0.5 * quad
                for r in range(nx):
                    v = 0.0
                    for c in range(nw):
                        v += (g * GQ[i0, r, c] + f * GQ[i1, r, c]) * hv[c]
                    gh[r] = v
        # ---- controller: one current cycle at the first plant step of the cycle ----
        if k % substeps == 0:
            # the motor speeds every cycle (rows on w'), angles and load positions at the bank's
            # position ticks only (the only cycles it reads them)
            for r in range(nb, 2 * nb):
                v = ym_off[r]
                for c in range(nw, nx):
                    v += Cm[r, c] * x[c]
                ym[0, r] = v
            if KS[0] % KS[1] == 0:
                for r in range(nb):
                    for q in (r, 2 * nb + r):
                        v = ym_off[q]
                        for c in range(nw):
                            v += Cm[q, c] * x[c]
                        ym[0, q] = v
            status, _ = bank_kernel._run(0, 1, Tc, dummy, dummy, dummy, dummy, dummy1, dummy1, dummy1, dummy,
                                         tq, ym, DP, DS, FC, FS, NF, DB, DL, DI, POS, DIRECT, INV_MPL, SP, SUBS, XM,
                                         XA, GG, GM, GN, GLIM, GEN, GD, CI, CP, CS, KS, LOG, WORK, INFO)
            if status == 1:
                return 1, k
            for j in range(nb):
                u[order[j]] = tq[0, j]
        # ---- state-dependent inputs ----
        for j in range(nch):
            sp = CH_off[j]
            sv = 0.0
            for c in range(nw):
                sp += CH_row[j, c] * x[c]
                sv += CH_row[j, c] * x[nw + c]
            if CH_kind[j] == CHANNEL_DEAD_BAND:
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
            elif CH_kind[j] == CHANNEL_FRICTION:
                F[j] = -CH_par[j, 0] * np.tanh(sv / CH_par[j, 1]) + CH_par[j, 2]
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
        for r in range(nw):
            vin[r] = x[r] - Ew[r]
            vin[nw + r] = x[nw + r]
        for c in range(nd):
            vin[nx + c] = u[c] - u0[c]
        for c in range(nch):
            vin[nx + nd + c] = F[c]
        np.dot(PG, vin, xn)
        for r in range(nw):
            x[r] = xn[r] + gh[r] + Ew[r]
            x[nw + r] = xn[nw + r] + gh[nw + r]
        X[k + 1] = x
        for i in range(nd):
            U[k, i] = u[i]
    return 0, n_steps


def run_fast_loop(bank, n_steps: int, substeps: int, tables, x0: np.ndarray, u_free: np.ndarray, order):
    """Run the compiled loop (module docstring) for ``n_steps`` plant steps from ``x0``.

    Parameters
    ----------
    bank : feeddrive.control.bank.ControllerBank
        Continues from its present cycle; its state and log are written back.
    n_steps, substeps : int
        Plant steps, and plant steps per current cycle.
    tables : mapping
        The arrays of :meth:`feeddrive.simulation.fast_engine.FastMachine.kernel_tables`.
    x0 : (n_x,) ndarray
        Start state ``[w, w']``.
    u_free : (n_drives,) ndarray
        Torques of the drives the bank does not control (N m, machine order).
    order : sequence of int
        Machine index of each bank drive.

    Returns
    -------
    status, steps done, X (n_steps + 1, n_x), U (n_steps, n_drives), INFO2 (3,)
    """
    p = bank_kernel.pack(bank)
    t = tables
    X = np.empty((int(n_steps) + 1, x0.shape[0]))
    U = np.empty((int(n_steps), u_free.shape[0]))
    INFO2 = np.zeros(3)
    status, k = _loop(int(n_steps), int(substeps), float(bank.cycle), int(t["H"]), bool(t["periodic"]),
                      float(t["a0"]), float(t["da"]), int(t["n_nodes"]), float(t["y_lo"]), float(t["y_hi"]),
                      float(t["a_lo"]), float(t["a_hi"]), float(t["y_ref"]), int(t["update_every"]),
                      t["PHI"], t["GU"], t["GF"], t["GQ"], t["E_c"], t["U0_c"], t["MP_c"], t["r_y"], t["r_a"],
                      t["P_pose"], t["p_off"], t["Cm"], t["ym_off"], np.asarray(order, np.int64),
                      np.ascontiguousarray(u_free, float), t["CH_row"], t["CH_off"], t["CH_kind"], t["CH_par"],
                      t["LAW_Y"], t["LAW_K"],
                      bool(t["coriolis"]), int(t["i_bridge"]), np.ascontiguousarray(x0, float), X, U, INFO2,
                      *(p[key] for key in bank_kernel._ORDER))
    bank_kernel.unpack(bank, p)
    if status == 1:
        bank_kernel._raise_trip(bank, p)
    return status, k, X, U, INFO2
