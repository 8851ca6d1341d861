"""The state of a :class:`~feeddrive.control.bank.ControllerBank` as flat arrays, for its compiled
cycles (:mod:`.bank_kernel`): :func:`pack` copies the parameters and the state of every element
of a bank (drives: PI controllers, RL circuits, filters, dead-time buffers; main-sub couplings;
gantry groups; setpoint tables; log buffer; the measuring-function excitation) into flat arrays,
one structure (:class:`BankArrays`, the one argument of the compiled cycle), and :func:`unpack`
writes the state back, so the bank continues (in Python or compiled) as if it had been stepped in
Python; its log is filled in place. The column layout of those arrays is the constants below,
shared with the kernel."""
from __future__ import annotations

from collections import namedtuple

import numpy as np

__all__ = ["BankArrays", "pack", "unpack"]

# columns of the packed drive arrays
P_KV, P_KT, P_AW, P_AWKT, P_INVKT, P_IMAX, P_UMAX, P_WMAX = range(8)
P_CKP, P_CRATIO, P_SKP, P_SRATIO, P_A, P_B, P_M, P_H, P_KE, P_KEMF, P_FOLLOW = range(8, 19)
S_XSET, S_XMEAS, S_WCMD, S_WSET, S_WREF, S_WMEAS, S_IFFW, S_ICMD, S_ISET, S_IMEAS, S_U, S_TQ = range(12)
S_CX, S_CE, S_SX, S_SE, S_I, S_XOFF = range(12, 18)
# dead times per drive, in this order
DELAYS = ("_x_meas_delay", "_w_cmd_delay", "_i_ffw_delay", "_w_meas_delay", "_i_cmd_delay", "_i_meas_delay",
           "_u_delay")
D_XM, D_WCMD, D_IFFW, D_WM, D_ICMD, D_IM, D_U = range(7)
# integer bank state: the cycle count, the loop ratios, the log's rows, capacity and truncation,
# and the schedule as counters (phases of the position, speed and log cycles, the position tick)
K, PR, SR, DEC, ROWS, CAP, TRUNC, PH_P, PH_S, PH_D, J_P = range(11)

#: The packed bank (see module docstring): ``DP`` (drives x 19) drive parameters, ``DS`` (drives x
#: 18) drive states, ``FC`` / ``FS`` filter coefficients / states (setpoint filter first), ``NF``
#: current-setpoint filters per drive, ``DB`` / ``DL`` / ``DI`` dead-time buffers, lengths and
#: positions (:data:`DELAYS` order), ``POS`` position-controlled drives, ``DIRECT`` direct
#: measuring system per drive, ``INV_MPL`` 1 / motor_per_load, ``SP`` setpoint tables (drives x 3 x
#: ticks), ``SUBS`` (sub, main) pairs, ``XM`` / ``XA`` delayed and actual position measurements,
#: ``GG`` / ``GM`` / ``GN`` / ``GLIM`` / ``GEN`` / ``GD`` gantry guides, members, sizes, limits,
#: enabled, differences, ``CI`` / ``CP`` / ``CS`` main-sub couplings (indices, parameters, states),
#: ``KS`` the integer state (``K`` ... ``J_P``), ``LOG`` the log buffer, ``WORK`` scratch, ``INFO``
#: the trip record, ``EXQ`` / ``EXL`` the excitation.
BankArrays = namedtuple("BankArrays", ("DP", "DS", "FC", "FS", "NF", "DB", "DL", "DI", "POS", "DIRECT", "INV_MPL",
                                       "SP", "SUBS", "XM", "XA", "GG", "GM", "GN", "GLIM", "GEN", "GD", "CI", "CP",
                                       "CS", "KS", "LOG", "WORK", "INFO", "EXQ", "EXL"))


def _filter_coeffs(f) -> list:
    return [f._b0, f._b1, f._b2, f._a1, f._a2]


def pack(bank) -> BankArrays:
    """The parameters and the present state of ``bank`` as flat arrays (see module docstring)."""
    drives = bank.drives
    nd = len(drives)
    n_filt = max(len(d.filters) for d in drives)
    max_delay = max(1, max(getattr(d, name).n for d in drives for name in DELAYS))
    DP = np.zeros((nd, 19))
    DS = np.zeros((nd, 18))
    FC = np.zeros((nd, 1 + n_filt, 5))
    FS = np.zeros((nd, 1 + n_filt, 2))
    NF = np.zeros(nd, np.int64)
    DB = np.zeros((nd, len(DELAYS), max_delay))
    DL = np.zeros((nd, len(DELAYS)), np.int64)
    DI = np.zeros((nd, len(DELAYS)), np.int64)
    for i, d in enumerate(drives):
        cp, sp, rl = d.current_pi, d.speed_pi, d.circuit
        DP[i] = [d._kv, d._kT, d._aw, d._aw_kT, d._inv_kT, d._i_max, d._u_max, d._w_max,
                 cp._kp, cp._ratio, sp._kp, sp._ratio, rl._a, rl._b, rl._m, rl._h, rl._kE, d._k_emf,
                 1.0 if bank._follow[i] else 0.0]
        DS[i] = [d.x_set, d.x_meas, d.w_cmd, d.w_set, d.w_ref, d.w_meas, d.i_ffw, d.i_cmd, d.i_set, d.i_meas,
                 d.u, d.torque, cp.x, cp._e, sp.x, sp._e, rl.i, d.x_offset]
        for f_i, f in enumerate((d.setpoint_filter,) + tuple(d.filters)):
            FC[i, f_i] = _filter_coeffs(f)
            FS[i, f_i] = [f._s1, f._s2]
        NF[i] = len(d.filters)
        for s, name in enumerate(DELAYS):
            dl = getattr(d, name)
            DL[i, s], DI[i, s] = dl.n, dl._i
            DB[i, s, :dl.n] = dl._buf
    # setpoint tables: value at position tick j, held after the end exactly as the bank indexes them
    subs = dict(bank._subs)
    L = 1 + max(len(a) for s in bank._sp for a in s)
    SP = np.zeros((nd, 3, L))
    j = np.arange(L)
    for i, s in enumerate(bank._sp):
        n_idx = len(s[2]) if i in subs else len(s[0])  # a sub indexes its own current feedforward
        for c in range(3):
            a = np.asarray(s[c], float)
            if i in subs and c < 2:
                continue  # a sub uses only its current feedforward
            SP[i, c] = a[np.minimum(j, n_idx - 1)]
    g = bank.gantry_groups
    n_mem = max([len(x.members) for x in g] or [1])
    GG = np.array([x.guide for x in g], np.int64)
    GM = np.zeros((len(g), n_mem), np.int64)
    GN = np.array([len(x.members) for x in g], np.int64)
    GLIM = np.array([x._limit for x in g], float)
    GEN = np.array([1 if x.pars.enabled else 0 for x in g], np.int64)
    GD = np.zeros((len(g), n_mem))
    for q, x in enumerate(g):
        GM[q, :len(x.members)] = x.members
        GD[q, :len(x.members)] = x.difference
    cpl = bank.couplings
    CI = np.array([[im, isub] for _, im, isub in cpl], np.int64).reshape(len(cpl), 2)
    CP = np.zeros((len(cpl), 9))
    CS = np.zeros((len(cpl), 7))
    for q, (c, _, _) in enumerate(cpl):
        tf = c.tension_filter
        CP[q] = [c.pi._kp, c.pi._ratio, c._w, c._Mp] + _filter_coeffs(tf)
        CS[q] = [c.pi.x, c.pi._e, tf._s1, tf._s2, c.difference, c.dn, c.tension]
    EXQ, EXL = _pack_excitation(bank)
    log = bank.log
    k = bank._k
    KS = np.array([k, bank.position_ratio, bank.speed_ratio, log.decimation, log.rows, log.capacity,
                   1 if log.truncated else 0, k % bank.position_ratio, k % bank.speed_ratio, k % log.decimation,
                   k // bank.position_ratio], np.int64)
    return BankArrays(DP=DP, DS=DS, FC=FC, FS=FS, NF=NF, DB=DB, DL=DL, DI=DI,
                      POS=np.array(bank._pos, np.int64), DIRECT=np.array(bank._direct, np.int64),
                      INV_MPL=np.array(bank._inv_mpl, float), SP=SP,
                      SUBS=np.array(bank._subs, np.int64).reshape(len(bank._subs), 2),
                      XM=np.array(bank._x_meas, float), XA=np.array(bank._x_act, float),
                      GG=GG, GM=GM, GN=GN, GLIM=GLIM, GEN=GEN, GD=GD, CI=CI, CP=CP, CS=CS,
                      KS=KS, LOG=log._buf, WORK=np.zeros((2, nd)), INFO=np.zeros(6), EXQ=EXQ, EXL=EXL)


def _pack_excitation(bank) -> tuple:
    """The bank's measuring-function excitation as ``(EXQ, EXL)``.

    ``EXQ`` (n_drives, 3, L): per drive the torque (N m) and the speed (rad/s) sequences, one value
    per speed cycle, and the position sequence (load units), one value per position cycle, each
    padded with zeros to the longest ``L`` (the bank adds 0 after a sequence's end, so the padding
    is exact); ``EXL`` (n_drives,) int64: 1 where the drive's position controller is on, 0 where
    it is off. Without excitation both are empty (``(n_drives, 3, 0)`` and ``(0,)``): the kernel
    then takes the bank's path without excitation.
    """
    nd = len(bank.drives)
    exc = bank._exc
    if exc is None:
        return np.zeros((nd, 3, 0)), np.zeros(0, np.int64)
    L = max([len(a) for e in exc for a in e[:3] if a is not None] or [0])
    EXQ = np.zeros((nd, 3, L))
    EXL = np.ones(nd, np.int64)
    for i, (tq, spd, pos, closed) in enumerate(exc):
        for c, a in enumerate((tq, spd, pos)):
            if a is not None:
                EXQ[i, c, :len(a)] = a
        EXL[i] = 1 if closed else 0
    return EXQ, EXL


def unpack(bank, p: BankArrays) -> None:
    """Write the state of the packed arrays ``p`` back into ``bank`` (the log was filled in place)."""
    DS, FS, DB, DL, DI = p.DS, p.FS, p.DB, p.DL, p.DI
    for i, d in enumerate(bank.drives):
        (d.x_set, d.x_meas, d.w_cmd, d.w_set, d.w_ref, d.w_meas, d.i_ffw, d.i_cmd, d.i_set, d.i_meas, d.u,
         d.torque, d.current_pi.x, d.current_pi._e, d.speed_pi.x, d.speed_pi._e, d.circuit.i,
         d.x_offset) = DS[i].tolist()
        for f_i, f in enumerate((d.setpoint_filter,) + tuple(d.filters)):
            f._s1, f._s2 = FS[i, f_i].tolist()
        for s, name in enumerate(DELAYS):
            dl = getattr(d, name)
            dl._i = int(DI[i, s])
            dl._buf = DB[i, s, :int(DL[i, s])].tolist()
    for q, x in enumerate(bank.gantry_groups):
        x.difference = p.GD[q, :len(x.members)].tolist()
    for q, (c, _, _) in enumerate(bank.couplings):
        (c.pi.x, c.pi._e, c.tension_filter._s1, c.tension_filter._s2, c.difference, c.dn,
         c.tension) = p.CS[q].tolist()
    bank._x_meas = p.XM.tolist()
    bank._x_act = p.XA.tolist()
    KS = p.KS
    bank._k = int(KS[K])
    bank.log.rows = int(KS[ROWS])
    bank.log.truncated = bool(KS[TRUNC])
