"""The compiled loops before the packed bank, kept as the baseline of ``bench/bench_fast_engine.py speed``.

The fast engine's loop and the LTI engine's loop as they were before the bank's cycle became one
inlined function on one packed structure (:mod:`feeddrive.control.bank_kernel`,
:mod:`feeddrive.simulation.fast.kernel`): the bank kernel called once per current cycle with its
41 arrays, every sensor row of the fast engine applied and stored at every step, the LTI plant
product through BLAS and its states stored. The adapters take the arguments of the present engines
(:func:`run_fast_loop`, :func:`run_with_sampled_plant`) and give the same results up to rounding;
the bench routes the engines through them for the baseline runs. Not part of the package.
"""
from __future__ import annotations

import numba
import numpy as np

from feeddrive.control.bank_state import (CAP, DEC, D_ICMD, D_IFFW, D_IM, D_U, D_WCMD, D_WM, D_XM, K, PR, P_A, P_AW, P_AWKT, P_B,
                          P_CKP, P_CRATIO, P_FOLLOW, P_H, P_IMAX, P_INVKT, P_KE, P_KEMF, P_KT, P_KV, P_M, P_SKP,
                          P_SRATIO, P_UMAX, P_WMAX, ROWS, SR, S_CE, S_CX, S_I, S_ICMD, S_IFFW, S_IMEAS, S_ISET, S_SE,
                          S_SX, S_TQ, S_U, S_WCMD, S_WMEAS, S_WREF, S_WSET, S_XMEAS, S_XOFF, S_XSET, TRUNC)


from feeddrive.control import bank_state
from feeddrive.physics.friction import bristle_step

_njit = numba.njit(cache=True, nogil=True)
_njit_fm = numba.njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
_friction_step = _njit(bristle_step)
CHANNEL_DEAD_BAND = 0
CHANNEL_FRICTION = 1
CHANNEL_STIFFNESS = 2


@_njit
def _run(mode, n, Tc, Phi, GbT, Cspd, Capos, ym0, u0b, x0, X, U, YM,
         DP, DS, FC, FS, NF, DB, DL, DI, POS, DIRECT, INV_MPL, SP, SUBS, XM, XA, GG, GM, GN, GLIM, GEN, GD, CI, CP, CS,
         KS, LOG, WORK, INFO, EXQ, EXL):
    """``n`` current cycles of the bank (one function: no call boundary per cycle).

    ``mode`` 0: the measurements are the rows of ``YM`` ([angles, speeds, positions] in bank order),
    the torques go to ``U``; ``mode`` 1: the plant ``x(k+1) = Phi x(k) + GbT.T (u(k) - u0b)`` from
    ``x0`` with the measurements ``ym0 + [Capos[:nd]; Cspd; Capos[nd:]] x(k)`` (speeds every
    cycle, angles and positions at the position ticks, the only cycles the bank reads them), states
    to ``X[1:]``, torques to ``U``. The excitation ``EXQ``, ``EXL`` (:func:`~.bank_state._pack_excitation`;
    empty ``EXL``: none) is added where :meth:`ControllerBank._cycle` adds it. Returns ``(status,
    cycles done)``: status 0 done, 1 gantry trip (INFO: group, member, t, difference, limit), 2
    non-finite measurement.
    """
    nd = DP.shape[0]
    nx = X.shape[1]
    nz = Phi.shape[0]  # mode 1: nx state rows + nd speed rows
    ny = 3 * nd
    tq_out = np.empty(nd)
    y = np.empty(ny)
    xs = x0.copy()  # plant state
    zs = np.empty(nz)
    ys = np.empty(nd)
    yap = np.empty(2 * nd)
    o_ang, o_spd, o_pos = 0, nd, 2 * nd
    exc = EXL.shape[0] > 0  # measuring-function excitation (one test per cycle where it is off)
    LX = EXQ.shape[2]
    k0 = KS[K]
    # the schedule as counters (no integer division per cycle): phases of the position, speed and
    # log cycles and the position-tick index
    ph_p, ph_s, ph_d, j_p = k0 % KS[PR], k0 % KS[SR], k0 % KS[DEC], k0 // KS[PR]
    if mode == 1:  # the motor speeds at the first cycle (then from the stacked plant product)
        np.dot(Cspd, xs, ys)
    for k in range(n):
        t = (k0 + k) * Tc
        if mode == 1:
            # measurements at the rates the bank samples them: the motor speeds every cycle (current
            # loop back-EMF, speed loop), angles and load positions at the position ticks only
            for r in range(nd):
                y[o_spd + r] = ym0[o_spd + r] + ys[r]
                if not np.isfinite(y[o_spd + r]):
                    return 2, k
            if ph_p == 0:
                np.dot(Capos, xs, yap)
                for r in range(nd):
                    y[o_ang + r] = ym0[o_ang + r] + yap[r]
                    y[o_pos + r] = ym0[o_pos + r] + yap[nd + r]
                    if not (np.isfinite(y[o_ang + r]) and np.isfinite(y[o_pos + r])):
                        return 2, k
        else:
            for r in range(ny):
                y[r] = YM[k, r]
        # ---- one current cycle: the scheduling of ControllerBank._cycle, in its order. The element
        # updates (Delay.step ring buffers, DiscreteFilter.step, PIController, RLCircuit) are written
        # out in place: a helper function taking the arrays costs reference counting of every array
        # per call (measured: 0.74 instead of 0.12 us per cycle for the six drives) ----
        kc = KS[K]  # the bank's cycle count (= k0 + k)
        if ph_p == 0:
            j = j_p
            L = SP.shape[2]
            jj = j if j < L else L - 1
            n_pos = POS.shape[0]
            for q in range(n_pos + SUBS.shape[0]):  # the position drives, then the subs (the bank's order)
                if q < n_pos:  # position tick: measure, delay, P controller with speed feedforward
                    i = POS[q]
                    im = i
                    x = y[o_pos + i] if DIRECT[i] else y[o_ang + i] * INV_MPL[i]
                    XA[i] = x
                    n_d = DL[i, D_XM]
                    if kc == 0:  # CascadeDrive.start_at: the buffer holds the first measurement
                        for jb in range(n_d):
                            DB[i, D_XM, jb] = x
                        # motor feedback follows up: the first setpoint is taken at the measurement
                        DS[i, S_XOFF] = x - SP[i, 0, 0] if DP[i, P_FOLLOW] != 0.0 else 0.0
                    if n_d == 0:
                        x_m = x
                    else:
                        j_d = DI[i, D_XM]
                        x_m = DB[i, D_XM, j_d]
                        DB[i, D_XM, j_d] = x
                        DI[i, D_XM] = j_d + 1 if j_d + 1 < n_d else 0
                    x_set = SP[i, 0, jj]
                    closed = True
                    if exc:  # the position excitation of tick j (zero after its end)
                        x_set = x_set + (EXQ[i, 2, j] if j < LX else 0.0)
                        closed = EXL[i] != 0
                    x_set = x_set + DS[i, S_XOFF]
                    DS[i, S_XSET] = x_set
                    DS[i, S_XMEAS] = x_m
                    if closed:
                        w_c = DP[i, P_KV] * (x_set - x_m) + SP[i, 1, jj]
                    else:  # position controller off: the speed feedforward alone
                        w_c = SP[i, 1, jj]
                else:  # a sub takes its main's speed command
                    i = SUBS[q - n_pos, 0]
                    im = SUBS[q - n_pos, 1]
                    w_c = DS[im, S_WCMD]
                # feed_speed: speed command and current feedforward through the computation delay
                i_f = SP[i, 2, jj]
                DS[i, S_WCMD] = w_c
                n_d = DL[i, D_WCMD]
                if n_d == 0:
                    DS[i, S_WSET] = w_c
                else:
                    j_d = DI[i, D_WCMD]
                    DS[i, S_WSET] = DB[i, D_WCMD, j_d]
                    DB[i, D_WCMD, j_d] = w_c
                    DI[i, D_WCMD] = j_d + 1 if j_d + 1 < n_d else 0
                n_d = DL[i, D_IFFW]
                if n_d == 0:
                    DS[i, S_IFFW] = i_f
                else:
                    j_d = DI[i, D_IFFW]
                    DS[i, S_IFFW] = DB[i, D_IFFW, j_d]
                    DB[i, D_IFFW, j_d] = i_f
                    DI[i, D_IFFW] = j_d + 1 if j_d + 1 < n_d else 0
                if q < n_pos:
                    XM[i] = x_m
                else:
                    DS[i, S_XSET] = DS[im, S_XSET]
                    v = y[o_ang + i] * INV_MPL[i]
                    XA[i] = v
                    XM[i] = v
            for g in range(GG.shape[0]):  # in the setpoint frame: less the follow-up offsets
                xg = XM[GG[g]] - DS[GG[g], S_XOFF]
                for m in range(GN[g]):
                    GD[g, m] = (XM[GM[g, m]] - DS[GM[g, m], S_XOFF]) - xg
                if GEN[g]:
                    lim = GLIM[g]
                    for m in range(GN[g]):
                        d = GD[g, m]
                        if d > lim or d < -lim:
                            INFO[0] = g
                            INFO[1] = m
                            INFO[2] = t
                            INFO[3] = d
                            INFO[4] = lim
                            return 1, k
        if ph_s == 0:
            jn = kc // KS[SR] if exc else 0  # the speed tick's index (for the excitation)
            e_s = 0.0  # speed and torque excitation of drive i at this tick
            e_t = 0.0
            for i in range(nd):
                WORK[0, i] = 0.0  # speed corrections of the main-sub couplings
                WORK[1, i] = 0.0  # tension torques
            for c in range(CI.shape[0]):
                im = CI[c, 0]
                isub = CI[c, 1]
                M_main = DS[im, S_ICMD] * DP[im, P_KT]
                M_sub = DS[isub, S_ICMD] * DP[isub, P_KT]
                Mp = CS[c, 6]
                w = CP[c, 2]
                e = (1.0 - w) * (M_main - Mp) - w * (M_sub + Mp)
                CS[c, 4] = e
                CS[c, 1] = e
                dn = CP[c, 0] * e + CS[c, 0]
                CS[c, 5] = dn
                CS[c, 0] += CP[c, 1] * (CP[c, 0] * CS[c, 1] + 0.0)
                xf = CP[c, 3]  # the tension PT1 (coefficients CP[c, 4:9], state CS[c, 2:4])
                yf = CP[c, 4] * xf + CS[c, 2]
                CS[c, 2] = CP[c, 5] * xf - CP[c, 7] * yf + CS[c, 3]
                CS[c, 3] = CP[c, 6] * xf - CP[c, 8] * yf
                CS[c, 6] = yf
                WORK[0, im] -= dn
                WORK[0, isub] += dn
                WORK[1, im] += yf
                WORK[1, isub] -= yf
            for i in range(nd):
                w_in = y[o_spd + i]
                n_d = DL[i, D_WM]
                if n_d == 0:
                    w_m = w_in
                else:
                    j_d = DI[i, D_WM]
                    w_m = DB[i, D_WM, j_d]
                    DB[i, D_WM, j_d] = w_in
                    DI[i, D_WM] = j_d + 1 if j_d + 1 < n_d else 0
                if exc:
                    e_t = EXQ[i, 0, jn] if jn < LX else 0.0
                    e_s = EXQ[i, 1, jn] if jn < LX else 0.0
                xf = DS[i, S_WSET] + e_s  # the speed-setpoint filter (FC[i, 0])
                yf = FC[i, 0, 0] * xf + FS[i, 0, 0]
                FS[i, 0, 0] = FC[i, 0, 1] * xf - FC[i, 0, 3] * yf + FS[i, 0, 1]
                FS[i, 0, 1] = FC[i, 0, 2] * xf - FC[i, 0, 4] * yf
                w_ref = yf + WORK[0, i]
                w_max = DP[i, P_WMAX]
                if w_ref > w_max:
                    w_ref = w_max
                elif w_ref < -w_max:
                    w_ref = -w_max
                e = w_ref - w_m
                DS[i, S_SE] = e
                m = DP[i, P_SKP] * e + DS[i, S_SX]
                for f in range(1, 1 + NF[i]):  # the current-setpoint filters
                    yf = FC[i, f, 0] * m + FS[i, f, 0]
                    FS[i, f, 0] = FC[i, f, 1] * m - FC[i, f, 3] * yf + FS[i, f, 1]
                    FS[i, f, 1] = FC[i, f, 2] * m - FC[i, f, 4] * yf
                    m = yf
                inv_kT = DP[i, P_INVKT]
                cur = m * inv_kT + DS[i, S_IFFW] + (WORK[1, i] + e_t) * inv_kT
                i_max = DP[i, P_IMAX]
                i_lim = i_max if cur > i_max else (-i_max if cur < -i_max else cur)
                DS[i, S_SX] += DP[i, P_SRATIO] * (DP[i, P_SKP] * DS[i, S_SE] + (i_lim - cur) * DP[i, P_AWKT])
                DS[i, S_WREF] = w_ref
                DS[i, S_WMEAS] = w_m
                DS[i, S_ICMD] = i_lim
                n_d = DL[i, D_ICMD]
                if n_d == 0:
                    DS[i, S_ISET] = i_lim
                else:
                    j_d = DI[i, D_ICMD]
                    DS[i, S_ISET] = DB[i, D_ICMD, j_d]
                    DB[i, D_ICMD, j_d] = i_lim
                    DI[i, D_ICMD] = j_d + 1 if j_d + 1 < n_d else 0
        log = ph_d == 0
        r = KS[ROWS]
        write = log and r < KS[CAP]
        if write:
            LOG[r, 0] = t
        for i in range(nd):
            # the current loop and the motor circuit (CascadeDrive.current_tick)
            i_act = DS[i, S_I]
            n_d = DL[i, D_IM]
            if n_d == 0:
                i_m = i_act
            else:
                j_d = DI[i, D_IM]
                i_m = DB[i, D_IM, j_d]
                DB[i, D_IM, j_d] = i_act
                DI[i, D_IM] = j_d + 1 if j_d + 1 < n_d else 0
            e = DS[i, S_ISET] - i_m
            DS[i, S_CE] = e
            u = DP[i, P_CKP] * e + DS[i, S_CX] + DP[i, P_KEMF] * DS[i, S_WMEAS]
            u_max = DP[i, P_UMAX]
            u_lim = u_max if u > u_max else (-u_max if u < -u_max else u)
            DS[i, S_CX] += DP[i, P_CRATIO] * (DP[i, P_CKP] * DS[i, S_CE] + (u_lim - u) * DP[i, P_AW])
            DS[i, S_IMEAS] = i_m
            n_d = DL[i, D_U]
            if n_d == 0:
                u_app = u_lim
            else:
                j_d = DI[i, D_U]
                u_app = DB[i, D_U, j_d]
                DB[i, D_U, j_d] = u_lim
                DI[i, D_U] = j_d + 1 if j_d + 1 < n_d else 0
            DS[i, S_U] = u_app
            w_in = y[o_spd + i]
            v = u_app - DP[i, P_KE] * w_in
            DS[i, S_I] = DP[i, P_A] * i_act + DP[i, P_B] * v
            tq = DP[i, P_KT] * (DP[i, P_M] * i_act + DP[i, P_H] * v)
            DS[i, S_TQ] = tq
            tq_out[i] = tq
            if write:
                b = 1 + 9 * i
                x_set = DS[i, S_XSET]
                LOG[r, b] = x_set
                LOG[r, b + 1] = XA[i]
                LOG[r, b + 2] = x_set - XM[i]
                LOG[r, b + 3] = DS[i, S_WREF]
                LOG[r, b + 4] = w_in
                LOG[r, b + 5] = DS[i, S_ISET]
                LOG[r, b + 6] = i_act
                LOG[r, b + 7] = tq
                LOG[r, b + 8] = u_app
        if write:
            col = 1 + 9 * nd
            for g in range(GG.shape[0]):
                for m in range(GN[g]):
                    LOG[r, col] = GD[g, m]
                    col += 1
            for c in range(CI.shape[0]):
                LOG[r, col] = CS[c, 4]
                LOG[r, col + 1] = CS[c, 6]
                col += 2
            KS[ROWS] = r + 1
        elif log:
            KS[TRUNC] = 1
        KS[K] = kc + 1
        ph_p += 1
        if ph_p == KS[PR]:
            ph_p = 0
            j_p += 1
        ph_s = ph_s + 1 if ph_s + 1 < KS[SR] else 0
        ph_d = ph_d + 1 if ph_d + 1 < KS[DEC] else 0
        # ---- end of the cycle ----
        for i in range(nd):
            U[k, i] = tq_out[i]
        if mode == 1:
            # one product for the next state and the next motor speeds: Phi is stacked with
            # Cspd Phi (and GbT with Cspd Gb), so the speeds cost 6 more rows, not another call
            np.dot(Phi, xs, zs)
            for i in range(nd):  # + Gamma (u - u0), column by column (a BLAS call costs more here)
                d_u = tq_out[i] - u0b[i]
                for r in range(nz):
                    zs[r] += GbT[i, r] * d_u
            for r in range(nx):
                xs[r] = zs[r]
            for r in range(nd):
                ys[r] = zs[nx + r]
            X[k + 1] = xs
    return 0, n


_ORDER = ("DP", "DS", "FC", "FS", "NF", "DB", "DL", "DI", "POS", "DIRECT", "INV_MPL", "SP", "SUBS", "XM", "XA",
          "GG", "GM", "GN", "GLIM", "GEN", "GD", "CI", "CP", "CS", "KS", "LOG", "WORK", "INFO", "EXQ", "EXL")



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
          order, u_free, CH_kind, CH_par, LAW_Y, LAW_K, coriolis, i_bridge, x0, OUT, U, X, INFO2,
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
    Z = np.zeros(nch)  # the friction channels' bristle deflections, unloaded at rest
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
            status, _ = _run(0, 1, Tc, dummy, dummy, dummy, dummy, dummy1, dummy1, dummy1, dummy,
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
                # state Z[j] advanced with the speed held over the step, and its force
                f = 0.0
                if CH_par[j, 0] > 0.0:
                    f, Z[j] = _friction_step(sv, h, Z[j], CH_par[j, 0], CH_par[j, 1], CH_par[j, 2])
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


def _packed(bank) -> dict:
    return bank_state.pack(bank)._asdict()


def _old_rows(rows, n_x):
    """The former rows (every row applied at every step: pose, stored sensors, the further channel and
    measurement rows, the workpiece point's) from the rows of :class:`~feeddrive.simulation.fast.
    kernel.FastRows`, without their padding beyond the ``n_x`` states."""
    S, off = rows.S[:, :n_x], rows.s_off
    n_step, n_tick, i_dep = rows.n_step, rows.n_tick, rows.i_dep
    stored = list(range(n_tick, i_dep))
    order = [0, 1] + stored + list(range(2, n_tick)) + list(range(i_dep, S.shape[0]))
    where = {q: i for i, q in enumerate(order)}
    return {"S": np.ascontiguousarray(S[order]), "s_off": np.ascontiguousarray(off[order]),
            "i_chp": np.array([where[q] for q in rows.i_chp], np.int64),
            "i_chv": np.array([where[q] for q in rows.i_chv], np.int64),
            "i_meas": np.array([where[q] for q in rows.i_meas], np.int64),
            "n_store": 2 + len(stored), "i_dep": 2 + len(stored) + n_tick - 2, "D_E": rows.D_E, "Y0_c": rows.Y0_c,
            "rho_dep": rows.rho_dep}


def run_fast_loop(bank, n_steps, substeps, tables, rows, x0, u_free, order, keep_states=False, out_every=1):
    """The former fast loop with the arguments of :func:`feeddrive.simulation.fast.kernel.run_fast_loop`
    (every sample computed and stored; ``out_every`` subsamples afterwards)."""
    from feeddrive.control import bank_kernel

    t, o = tables, _old_rows(rows, x0.shape[0])
    p = _packed(bank)
    n_steps = int(n_steps)
    OUT = np.empty((int(o["n_store"]) + o["Y0_c"].shape[1], n_steps + 1))
    U = np.empty((n_steps, u_free.shape[0]))
    X = np.empty((n_steps + 1 if keep_states else 0, x0.shape[0]))
    INFO2 = np.zeros(3)
    status, k = _loop(n_steps, int(substeps), float(bank.cycle), int(t.H), bool(t.periodic), float(t.a0), float(t.da),
                      int(t.n_nodes), float(t.y_lo), float(t.y_hi), float(t.a_lo), float(t.a_hi), float(t.y_ref),
                      int(t.update_every), t.PHI, t.GU, t.GF, t.GQ, t.E_c, t.U0_c,
                      np.ascontiguousarray(t.MPR[:, :t.PHI.shape[1] // 2]), t.r_y, t.r_a, o["S"],
                      o["s_off"], o["i_chp"], o["i_chv"], o["i_meas"], int(o["n_store"]), int(o["i_dep"]), o["D_E"],
                      o["Y0_c"], o["rho_dep"], np.asarray(order, np.int64), np.ascontiguousarray(u_free, float),
                      t.CH_kind, t.CH_par, t.LAW_Y, t.LAW_K, bool(t.coriolis), int(t.i_bridge),
                      np.ascontiguousarray(x0, float), OUT, U, X, INFO2, *(p[key] for key in _ORDER))
    bank_state.unpack(bank, bank_state.BankArrays(**p))
    if status == 1:
        bank_kernel.raise_trip(bank, bank_state.BankArrays(**p))
    return status, k, np.ascontiguousarray(OUT[:, ::int(out_every)]), U, (X if keep_states else None), INFO2


def run_with_sampled_plant(bank, n, Phi, Gb, Cm, ym0, u0b, x0=None):
    """The former LTI loop with the arguments of :func:`feeddrive.control.bank_kernel.run_with_sampled_plant`."""
    Phi, Gb, Cm = (np.ascontiguousarray(a, dtype=float) for a in (Phi, Gb, Cm))
    nb = len(bank.drive_names)
    X = np.empty((int(n) + 1, Phi.shape[0]))
    X[0] = 0.0 if x0 is None else x0
    U = np.empty((int(n), nb))
    p = _packed(bank)
    Cspd = np.ascontiguousarray(Cm[nb:2 * nb])
    Capos = np.ascontiguousarray(np.vstack([Cm[:nb], Cm[2 * nb:]]))
    Phi_z = np.ascontiguousarray(np.vstack([Phi, Cspd @ Phi]))
    GbT_z = np.ascontiguousarray(np.vstack([Gb, Cspd @ Gb]).T)
    _run(1, int(n), float(bank.cycle), Phi_z, GbT_z, Cspd, Capos, np.ascontiguousarray(ym0, float),
         np.ascontiguousarray(u0b, float), X[0].copy(), X, U, np.zeros((1, 1)), *(p[key] for key in _ORDER))
    bank_state.unpack(bank, bank_state.BankArrays(**p))
    return X, U
