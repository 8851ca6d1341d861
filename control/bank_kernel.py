"""Compiled current cycles of a :class:`~feeddrive.control.bank.ControllerBank` (numba).

The Python bank costs 10-13 us per current cycle for the six reference drives; a sampled LTI
plant step (:func:`feeddrive.simulation.lti_engine.simulate_linear`) costs 1.6 us. So there the whole
closed loop -- measurements, bank cycle, plant step -- runs in one compiled loop
(:func:`run_with_sampled_plant`). The bank's arithmetic is done in the bank's order: torques,
states and log rows equal the Python bank's to the last digit when it is fed the same
measurements (:func:`run_measured`; ``tests/test_control_bank_kernel.py``), 0.12 us per cycle
(``bench/bench_control.py``). With the plant, the measurements are formed at the rates the bank
samples them (motor speeds every cycle, stacked into the state product; angles and load
positions at the position ticks) and the torque input is added column by column: the same
results as the Python loop up to rounding (2e-11 of the range over 1 s of the flexible
machine), 2.2 us per cycle for the 118-state flexible machine (``bench/bench_performance.py``).

How it works: :func:`~.bank_state.pack` copies the parameters and the state of every element of
a bank into flat arrays (:mod:`.bank_state`), the kernel advances those, and
:func:`~.bank_state.unpack` writes the state back, so the bank continues (in Python or compiled)
as if it had been stepped in Python; its log is filled in place. A gantry trip stops the loop and raises the
bank's :class:`~feeddrive.control.errors.SynchronismError` at the same cycle.
:func:`run_measured` runs the bank on given measurement sequences (no plant).

Measuring-function excitation (:class:`~feeddrive.control.bank.DriveExcitation`: an additive
torque and speed setpoint per speed cycle, an additive position setpoint per position cycle, the
position controller switched off) is packed as arrays (``EXQ``, ``EXL``, zero after each
sequence's end) and added where the Python bank adds it, in its order: the same torques and log
(``tests/test_control_bank_kernel.py``). Without excitation those arrays are empty and the kernel
tests for them once per call and, per drive, at the position and speed ticks only.

The follow-up of a motor-feedback drive (its first measurement taken as its setpoint,
:mod:`feeddrive.control.bank`) is a drive state: its offset is packed with the drive's state (and
whether the drive follows up with its parameters) and formed at the first position tick where
the bank forms it.

Not covered (the caller uses the Python bank): several current cycles per plant step. Without numba (``pip install numba``, part of the ``fast`` and ``all``
extras) :func:`available` is False and everything runs in Python.
"""
from __future__ import annotations

import numpy as np

from .bank_state import (CAP, DEC, D_ICMD, D_IFFW, D_IM, D_U, D_WCMD, D_WM, D_XM, K, PR, P_A, P_AW, P_AWKT, P_B,
                          P_CKP, P_CRATIO, P_FOLLOW, P_H, P_IMAX, P_INVKT, P_KE, P_KEMF, P_KT, P_KV, P_M, P_SKP,
                          P_SRATIO, P_UMAX, P_WMAX, ROWS, SR, S_CE, S_CX, S_I, S_ICMD, S_IFFW, S_IMEAS, S_ISET, S_SE,
                          S_SX, S_TQ, S_U, S_WCMD, S_WMEAS, S_WREF, S_WSET, S_XMEAS, S_XOFF, S_XSET, TRUNC, pack,
                          unpack)

__all__ = ["NUMBA_EXTRA", "available", "supports", "run_measured", "run_with_sampled_plant", "run_sampled_plant"]

from .._util.compiled import cached_njit, numba

#: numba's compilation with a disk cache keyed on this module's sources and their imports (without
#: numba the kernels stay plain Python functions, and are not used)
_njit = cached_njit(__file__, nogil=True)

#: what makes the compiled kernels (and so the fast engine) available where numba is missing
NUMBA_EXTRA = "pip install 'feeddrive[fast]'"


def available() -> bool:
    """True if numba is installed (the compiled kernels can be used)."""
    return numba is not None


def supports(bank) -> bool:
    """True if the kernels can run ``bank``: numba installed and a ControllerBank (with or without
    measuring-function excitation)."""
    from .bank import ControllerBank

    return available() and isinstance(bank, ControllerBank)


# ------------------------------------------------------------------------------ packing ---


# ------------------------------------------------------------------------------ kernels ---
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


@_njit
def _open_loop(n, Phi, g, x0, X):
    nx = Phi.shape[0]
    x = x0.copy()
    xn = np.empty(nx)
    for k in range(n):
        np.dot(Phi, x, xn)
        for r in range(nx):
            xn[r] = xn[r] + g[r]
        X[k + 1] = xn
        x, xn = xn, x


_ORDER = ("DP", "DS", "FC", "FS", "NF", "DB", "DL", "DI", "POS", "DIRECT", "INV_MPL", "SP", "SUBS", "XM", "XA",
          "GG", "GM", "GN", "GLIM", "GEN", "GD", "CI", "CP", "CS", "KS", "LOG", "WORK", "INFO", "EXQ", "EXL")


def _require_numba() -> None:
    if numba is None:
        raise RuntimeError("bank_kernel: numba is not installed (pip install numba)")


def _raise_trip(bank, p) -> None:
    from .errors import SynchronismError

    g_i, m_i, t, d, lim = p["INFO"][:5].tolist()
    g = bank.gantry_groups[int(g_i)].pars
    raise SynchronismError(g.name, g.guide, g.synchronized[int(m_i)], t, d, lim)


def run_measured(bank, motor_angle, motor_speed, load_position) -> np.ndarray:
    """Step ``bank`` (compiled) with given measurements, one row per current cycle.

    The compiled equivalent of ``[bank.step(k * cycle, a[k], w[k], x[k]) for k ...]`` from the
    bank's present cycle on: ``(n, n_drives)`` arrays in bank drive order (rad, rad/s, load
    units); returns the torques ``(n, n_drives)``, N m. Raises the bank's SynchronismError at a
    gantry trip (the bank is left at that cycle).
    """
    if not supports(bank):
        raise ValueError(f"run_measured: expected a ControllerBank, and numba "
                         f"({'installed' if available() else 'not installed'}); got {type(bank).__name__}")
    nb = len(bank.drive_names)
    arrs = [np.ascontiguousarray(a, dtype=float) for a in (motor_angle, motor_speed, load_position)]
    if any(a.ndim != 2 or a.shape[1] != nb or a.shape[0] != arrs[0].shape[0] for a in arrs):
        raise ValueError(f"run_measured: expected three (n, {nb}) arrays, got {[a.shape for a in arrs]}")
    TQ = np.zeros_like(arrs[0])
    p = pack(bank)
    dummy = np.zeros((1, 1))
    status, k = _run(0, arrs[0].shape[0], float(bank.cycle), dummy, dummy, dummy, dummy, np.zeros(1), np.zeros(1),
                     np.zeros(1), dummy, TQ, np.hstack(arrs), *(p[key] for key in _ORDER))
    unpack(bank, p)
    if status == 1:
        _raise_trip(bank, p)
    return TQ


def run_with_sampled_plant(bank, n: int, Phi, Gb, Cm, ym0, u0b, x0=None):
    """Close ``bank`` around the sampled plant for ``n`` current cycles (compiled).

    Plant: ``x(k+1) = Phi x(k) + Gb (u(k) - u0b)``, measurements ``y(k) = ym0 + Cm x(k)`` with
    ``y = [motor angles, motor speeds, load positions]`` in bank drive order (rad, rad/s, load
    units), ``u`` the bank's torques (N m, bank order). The bank continues from its present state
    (cycle ``bank.n_calls``); its state and log afterwards are those of ``n`` calls of
    ``bank.step``.

    Returns
    -------
    X : (n + 1, n_states) ndarray
        Plant states, ``X[0] = x0`` (default zeros).
    U : (n, n_drives) ndarray
        Torques applied in each cycle.

    Raises
    ------
    SynchronismError
        A gantry group tripped (the bank is left at that cycle, as the Python bank would be).
    FloatingPointError
        Non-finite measurements; the message names the cycle.
    """
    if not supports(bank):
        raise ValueError(f"run_with_sampled_plant: expected a ControllerBank, and numba "
                         f"({'installed' if available() else 'not installed'}); got {type(bank).__name__}")
    _require_numba()
    Phi, Gb, Cm = (np.ascontiguousarray(a, dtype=float) for a in (Phi, Gb, Cm))
    ym0, u0b = np.ascontiguousarray(ym0, float), np.ascontiguousarray(u0b, float)
    nb = len(bank.drive_names)
    if Gb.shape != (Phi.shape[0], nb) or Cm.shape != (3 * nb, Phi.shape[0]) or ym0.shape != (3 * nb,) \
            or u0b.shape != (nb,):
        raise ValueError(f"run_with_sampled_plant: shapes Phi {Phi.shape}, Gb {Gb.shape}, Cm {Cm.shape}, ym0 "
                         f"{ym0.shape}, u0b {u0b.shape} do not fit {nb} drives")
    X = np.empty((int(n) + 1, Phi.shape[0]))
    X[0] = 0.0 if x0 is None else x0
    U = np.empty((int(n), nb))
    p = pack(bank)
    Cspd = np.ascontiguousarray(Cm[nb:2 * nb])
    Capos = np.ascontiguousarray(np.vstack([Cm[:nb], Cm[2 * nb:]]))
    Phi_z = np.ascontiguousarray(np.vstack([Phi, Cspd @ Phi]))      # next state and next motor speeds
    GbT_z = np.ascontiguousarray(np.vstack([Gb, Cspd @ Gb]).T)
    status, k = _run(1, int(n), float(bank.cycle), Phi_z, GbT_z, Cspd, Capos, ym0, u0b,
                     X[0].copy(), X, U, np.zeros((1, 1)), *(p[key] for key in _ORDER))
    unpack(bank, p)
    if status == 1:
        _raise_trip(bank, p)
    if status == 2:
        raise FloatingPointError(f"non-finite measurement in cycle {bank.n_calls} "
                                 f"(t = {bank.n_calls * bank.cycle:.6g} s)")
    return X, U


def run_sampled_plant(n: int, Phi, g, x0=None):
    """``x(k+1) = Phi x(k) + g`` for ``n`` steps (compiled; the plant loop of
    :func:`run_with_sampled_plant` without the bank). Returns ``X`` (n + 1, n_states)."""
    _require_numba()
    Phi, g = np.ascontiguousarray(Phi, float), np.ascontiguousarray(g, float)
    X = np.empty((int(n) + 1, Phi.shape[0]))
    X[0] = 0.0 if x0 is None else x0
    _open_loop(int(n), Phi, g, X[0].copy(), X)
    return X
