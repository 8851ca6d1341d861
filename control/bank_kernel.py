"""Compiled current cycles of a :class:`~feeddrive.control.bank.ControllerBank` (numba).

The Python bank costs 10-13 us per current cycle for the six reference drives; a sampled LTI
plant step (:func:`feeddrive.simulation.lti_engine.simulate_linear`) costs about 1 us. So there
the whole closed loop -- measurements, bank cycle, plant step -- runs in one compiled loop
(:func:`run_with_sampled_plant`), and so does the fast engine's
(:mod:`feeddrive.simulation.fast.kernel`). The bank's arithmetic is done in the bank's order:
torques, states and log rows equal the Python bank's to the last digit when it is fed the same
measurements (:func:`run_measured`; ``tests/test_control_bank_kernel.py``).

How it works: :func:`~.bank_state.pack` copies the parameters and the state of every element of
a bank into flat arrays, one structure (:class:`~.bank_state.BankArrays`), the loops advance it
one current cycle at a time with :func:`bank_cycle` (inlined into every loop that calls it: no
call boundary, no reference counting of its arrays per cycle), and :func:`~.bank_state.unpack`
writes the state back, so the bank continues (in Python or compiled) as if it had been stepped
in Python; its log is filled in place. A gantry trip stops the loop and raises the bank's
:class:`~feeddrive.control.errors.SynchronismError` at the same cycle. The dead times of the
drives (measurement, computation; seven per drive) are one ring-buffer helper,
:func:`delayed`, the :meth:`~feeddrive.control.delay.Delay.step` of the packed buffers.

Measuring-function excitation (:class:`~feeddrive.control.bank.DriveExcitation`: an additive
torque and speed setpoint per speed cycle, an additive position setpoint per position cycle, the
position controller switched off) is packed as arrays (``EXQ``, ``EXL``, zero after each
sequence's end) and added where the Python bank adds it, in its order: the same torques and log
(``tests/test_control_bank_kernel.py``). Without excitation those arrays are empty and the cycle
tests for them once, and per drive at the position and speed ticks only.

The follow-up of a motor-feedback drive (its first measurement taken as its setpoint,
:mod:`feeddrive.control.bank`) is a drive state: its offset is packed with the drive's state (and
whether the drive follows up with its parameters) and formed at the first position tick where
the bank forms it.

numba's on-disk cache: the loops inline :func:`bank_cycle` and read the column constants of
:mod:`.bank_state`; their cache folder is named by a digest of every source they compile in
(:func:`feeddrive._util.compiled.cached_njit`), so an edit of either file compiles them afresh
(as it does a loop in another module that inlines the cycle).

Not covered (the caller uses the Python bank): several current cycles per plant step. Without
numba (``pip install numba``, part of the ``fast`` and ``all`` extras) :func:`available` is False
and everything runs in Python.
"""
from __future__ import annotations

import numpy as np

from .._util.compiled import cached_njit, matvec, njit_inline, numba
from .bank_state import (CAP, DEC, D_ICMD, D_IFFW, D_IM, D_U, D_WCMD, D_WM, D_XM, J_P, K, PH_D, PH_P, PH_S, PR,
                         P_A, P_AW, P_AWKT, P_B, P_CKP, P_CRATIO, P_FOLLOW, P_H, P_IMAX, P_INVKT, P_KE, P_KEMF, P_KT,
                         P_KV, P_M, P_SKP, P_SRATIO, P_UMAX, P_WMAX, ROWS, SR, S_CE, S_CX, S_I, S_ICMD, S_IFFW,
                         S_IMEAS, S_ISET, S_SE, S_SX, S_TQ, S_U, S_WCMD, S_WMEAS, S_WREF, S_WSET, S_XMEAS, S_XOFF,
                         S_XSET, TRUNC, BankArrays, pack, unpack)

__all__ = ["NUMBA_EXTRA", "available", "supports", "run_measured", "run_with_sampled_plant", "run_sampled_plant",
           "bank_cycle", "delayed", "step_packed", "raise_trip", "BankArrays", "pack", "unpack"]

#: what makes the compiled kernels (and so the fast engine) available where numba is missing
NUMBA_EXTRA = "pip install 'feeddrive[fast]'"

#: the loops' compilation, its disk cache keyed on every source this module compiles in
#: (:func:`feeddrive._util.compiled.cached_njit`); without reference counting (``_nrt=False``,
#: :mod:`feeddrive._util.compiled`)
_njit_loop = cached_njit(__file__, nogil=True, _nrt=False)
_njit = cached_njit(__file__, nogil=True)


def available() -> bool:
    """True if numba is installed (the compiled kernels can be used)."""
    return numba is not None


def supports(bank) -> bool:
    """True if the kernels can run ``bank``: numba installed and a ControllerBank (with or without
    measuring-function excitation)."""
    from .bank import ControllerBank

    return available() and isinstance(bank, ControllerBank)


# ------------------------------------------------------------------------------ the cycle ---
@njit_inline
def delayed(DB, DL, DI, i, s, x):
    """Dead time ``s`` of drive ``i`` (:data:`~.bank_state.DELAYS`): push ``x``, return the value
    of ``DL[i, s]`` samples ago (``x`` itself for none); :meth:`feeddrive.control.delay.Delay.step`."""
    n = DL[i, s]
    if n == 0:
        return x
    j = DI[i, s]
    out = DB[i, s, j]
    DB[i, s, j] = x
    DI[i, s] = j + 1 if j + 1 < n else 0
    return out


@njit_inline
def bank_cycle(b, Tc, y, tq_out):
    """One current cycle of the packed bank ``b`` (:class:`~.bank_state.BankArrays`): the
    scheduling of :meth:`ControllerBank._cycle`, in its order.

    ``y`` (3 n_drives,) the measurements ``[motor angles, motor speeds, load positions]`` in bank
    order (rad, rad/s, load units; angles and positions are read at the position ticks only),
    ``tq_out`` (n_drives,) receives the torques (N m), ``Tc`` the current cycle (s). Returns 0, or
    1 at a gantry trip (``b.INFO``: group, member, t, difference, limit; the cycle is not counted).
    """
    DP, DS, FC, FS, NF, DB, DL, DI = b.DP, b.DS, b.FC, b.FS, b.NF, b.DB, b.DL, b.DI
    SP, XM, XA, KS, WORK, EXQ, EXL = b.SP, b.XM, b.XA, b.KS, b.WORK, b.EXQ, b.EXL
    CI, CP, CS = b.CI, b.CP, b.CS
    nd = DP.shape[0]
    o_ang, o_spd, o_pos = 0, nd, 2 * nd
    exc = EXL.shape[0] > 0  # measuring-function excitation
    LX = EXQ.shape[2]
    kc = KS[K]  # the bank's cycle count
    t = kc * Tc
    if KS[PH_P] == 0:
        j = KS[J_P]
        L = SP.shape[2]
        jj = j if j < L else L - 1
        POS, SUBS = b.POS, b.SUBS
        n_pos = POS.shape[0]
        for q in range(n_pos + SUBS.shape[0]):  # the position drives, then the subs (the bank's order)
            if q < n_pos:  # position tick: measure, delay, P controller with speed feedforward
                i = POS[q]
                im = i
                x = y[o_pos + i] if b.DIRECT[i] else y[o_ang + i] * b.INV_MPL[i]
                XA[i] = x
                if kc == 0:  # CascadeDrive.start_at: the buffer holds the first measurement
                    for jb in range(DL[i, D_XM]):
                        DB[i, D_XM, jb] = x
                    # motor feedback follows up: the first setpoint is taken at the measurement
                    DS[i, S_XOFF] = x - SP[i, 0, 0] if DP[i, P_FOLLOW] != 0.0 else 0.0
                x_m = delayed(DB, DL, DI, i, D_XM, x)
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
            DS[i, S_WCMD] = w_c
            DS[i, S_WSET] = delayed(DB, DL, DI, i, D_WCMD, w_c)
            DS[i, S_IFFW] = delayed(DB, DL, DI, i, D_IFFW, SP[i, 2, jj])
            if q < n_pos:
                XM[i] = x_m
            else:
                DS[i, S_XSET] = DS[im, S_XSET]
                v = y[o_ang + i] * b.INV_MPL[i]
                XA[i] = v
                XM[i] = v
        GG, GM, GN, GD = b.GG, b.GM, b.GN, b.GD
        for g in range(GG.shape[0]):  # in the setpoint frame: less the follow-up offsets
            xg = XM[GG[g]] - DS[GG[g], S_XOFF]
            for m in range(GN[g]):
                GD[g, m] = (XM[GM[g, m]] - DS[GM[g, m], S_XOFF]) - xg
            if b.GEN[g]:
                lim = b.GLIM[g]
                for m in range(GN[g]):
                    d = GD[g, m]
                    if d > lim or d < -lim:
                        b.INFO[0] = g
                        b.INFO[1] = m
                        b.INFO[2] = t
                        b.INFO[3] = d
                        b.INFO[4] = lim
                        return 1
    if KS[PH_S] == 0:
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
            w_m = delayed(DB, DL, DI, i, D_WM, y[o_spd + i])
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
            DS[i, S_ISET] = delayed(DB, DL, DI, i, D_ICMD, i_lim)
    LOG = b.LOG
    log = KS[PH_D] == 0
    r = KS[ROWS]
    write = log and r < KS[CAP]
    if write:
        LOG[r, 0] = t
    for i in range(nd):
        # the current loop and the motor circuit (CascadeDrive.current_tick)
        i_act = DS[i, S_I]
        i_m = delayed(DB, DL, DI, i, D_IM, i_act)
        e = DS[i, S_ISET] - i_m
        DS[i, S_CE] = e
        u = DP[i, P_CKP] * e + DS[i, S_CX] + DP[i, P_KEMF] * DS[i, S_WMEAS]
        u_max = DP[i, P_UMAX]
        u_lim = u_max if u > u_max else (-u_max if u < -u_max else u)
        DS[i, S_CX] += DP[i, P_CRATIO] * (DP[i, P_CKP] * DS[i, S_CE] + (u_lim - u) * DP[i, P_AW])
        DS[i, S_IMEAS] = i_m
        u_app = delayed(DB, DL, DI, i, D_U, u_lim)
        DS[i, S_U] = u_app
        w_in = y[o_spd + i]
        v = u_app - DP[i, P_KE] * w_in
        DS[i, S_I] = DP[i, P_A] * i_act + DP[i, P_B] * v
        tq = DP[i, P_KT] * (DP[i, P_M] * i_act + DP[i, P_H] * v)
        DS[i, S_TQ] = tq
        tq_out[i] = tq
        if write:
            c0 = 1 + 9 * i
            x_set = DS[i, S_XSET]
            LOG[r, c0] = x_set
            LOG[r, c0 + 1] = XA[i]
            LOG[r, c0 + 2] = x_set - XM[i]
            LOG[r, c0 + 3] = DS[i, S_WREF]
            LOG[r, c0 + 4] = w_in
            LOG[r, c0 + 5] = DS[i, S_ISET]
            LOG[r, c0 + 6] = i_act
            LOG[r, c0 + 7] = tq
            LOG[r, c0 + 8] = u_app
    if write:
        col = 1 + 9 * nd
        for g in range(b.GG.shape[0]):
            for m in range(b.GN[g]):
                LOG[r, col] = b.GD[g, m]
                col += 1
        for c in range(CI.shape[0]):
            LOG[r, col] = CS[c, 4]
            LOG[r, col + 1] = CS[c, 6]
            col += 2
        KS[ROWS] = r + 1
    elif log:
        KS[TRUNC] = 1
    KS[K] = kc + 1
    ph = KS[PH_P] + 1
    if ph == KS[PR]:
        ph = 0
        KS[J_P] += 1
    KS[PH_P] = ph
    KS[PH_S] = KS[PH_S] + 1 if KS[PH_S] + 1 < KS[SR] else 0
    KS[PH_D] = KS[PH_D] + 1 if KS[PH_D] + 1 < KS[DEC] else 0
    return 0


# ------------------------------------------------------------------------------ the loops ---
# (the loops allocate nothing: their scratch arrays come from the caller)
@_njit_loop
def _measured(b, Tc, YM, TQ, y, tq):
    """The bank on the measurement rows ``YM`` (n, 3 n_drives), torques to ``TQ`` (n, n_drives);
    ``y``, ``tq`` scratch of one row each. Returns ``(status, cycles done)``: 0 done, 1 gantry trip."""
    for k in range(YM.shape[0]):
        for r in range(YM.shape[1]):
            y[r] = YM[k, r]
        if bank_cycle(b, Tc, y, tq):
            return 1, k
        for i in range(tq.shape[0]):
            TQ[k, i] = tq[i]
    return 0, YM.shape[0]

@_njit_loop
def _sampled(b, Tc, Phi, GbT, Cspd, Capos, ym0, u0b, X, U, y, tq, zs, ys, yap):
    """``n = U.shape[0]`` cycles with the plant ``x(k+1) = Phi x(k) + Gb (u(k) - u0b)`` from
    ``X[0]``: ``Phi`` (nx + nd, nx) stacked with the speed rows ``Cspd Phi`` (and ``GbT`` with
    ``Cspd Gb``), so the next motor speeds come with the next state; angles and load positions
    ``ym0 + Capos x`` at the position ticks only (the only cycles the bank reads them); states
    to ``X[1:]``, torques to ``U``; ``y``, ``tq``, ``zs``, ``ys``, ``yap`` scratch. Returns
    ``(status, cycles done)``: 0 done, 1 gantry trip, 2 non-finite measurement."""
    nd = tq.shape[0]
    nx = X.shape[1]
    nz = Phi.shape[0]
    KS = b.KS
    matvec(Cspd, X[0], ys, 0, nd)
    for k in range(U.shape[0]):
        xs = X[k]
        for r in range(nd):
            y[nd + r] = ym0[nd + r] + ys[r]
            if not np.isfinite(y[nd + r]):
                return 2, k
        if KS[PH_P] == 0:
            matvec(Capos, xs, yap, 0, 2 * nd)
            for r in range(nd):
                y[r] = ym0[r] + yap[r]
                y[2 * nd + r] = ym0[2 * nd + r] + yap[nd + r]
                if not (np.isfinite(y[r]) and np.isfinite(y[2 * nd + r])):
                    return 2, k
        if bank_cycle(b, Tc, y, tq):
            return 1, k
        for i in range(nd):
            U[k, i] = tq[i]
        # one product for the next state and the next motor speeds, the input column by column
        matvec(Phi, xs, zs, 0, nz)
        for i in range(nd):
            d_u = tq[i] - u0b[i]
            for r in range(nz):
                zs[r] += GbT[i, r] * d_u
        for r in range(nx):
            X[k + 1, r] = zs[r]
        for r in range(nd):
            ys[r] = zs[nx + r]
    return 0, U.shape[0]

@_njit
def _open_loop(Phi, g, X):
    """``X[k + 1] = Phi X[k] + g`` (BLAS products: the Python loop's sums)."""
    nx = Phi.shape[0]
    xn = np.empty(nx)
    for k in range(X.shape[0] - 1):
        np.dot(Phi, X[k], xn)
        for r in range(nx):
            X[k + 1, r] = xn[r] + g[r]





def _require_numba() -> None:
    if numba is None:
        raise RuntimeError("bank_kernel: numba is not installed (pip install numba)")


def raise_trip(bank, p: BankArrays) -> None:
    """Raise the bank's SynchronismError of the trip recorded in the packed ``p``."""
    from .errors import SynchronismError

    g_i, m_i, t, d, lim = p.INFO[:5].tolist()
    g = bank.gantry_groups[int(g_i)].pars
    raise SynchronismError(g.name, g.guide, g.synchronized[int(m_i)], t, d, lim)


def step_packed(p: BankArrays, cycle: float, YM: np.ndarray, TQ: np.ndarray) -> int:
    """Advance the packed bank ``p`` by ``len(YM)`` cycles on the measurement rows ``YM`` (n, 3
    n_drives: angles, speeds, positions), torques into ``TQ`` (n, n_drives); returns the status (0
    done, 1 gantry trip, :func:`raise_trip`). For a caller that keeps the bank packed between
    calls (the Exudyn coupling) and unpacks it at the end."""
    return _measured(p, float(cycle), YM, TQ, np.empty(YM.shape[1]), np.empty(TQ.shape[1]))[0]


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
    status, _ = _measured(p, float(bank.cycle), np.hstack(arrs), TQ, np.empty(3 * nb), np.empty(nb))
    unpack(bank, p)
    if status == 1:
        raise_trip(bank, p)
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
    status, k = _sampled(p, float(bank.cycle), Phi_z, GbT_z, Cspd, Capos, ym0, u0b, X, U, np.empty(3 * nb),
                         np.empty(nb), np.empty(Phi_z.shape[0]), np.empty(nb), np.empty(2 * nb))
    unpack(bank, p)
    if status == 1:
        raise_trip(bank, p)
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
    _open_loop(Phi, g, X)
    return X
