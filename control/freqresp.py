"""Discrete-time frequency responses of the loop elements and loop closure around a plant FRF.

Every element is evaluated on the unit circle of its own cycle, ``z = exp(j 2 pi f T_s)``:

* :func:`pi_response` -- ``K_p (1 + T_s/(T_n (z - 1)))``
* :func:`filter_response` -- biquad ``(b0 + b1 z^-1 + b2 z^-2)/(1 + a1 z^-1 + a2 z^-2)``
* :func:`delay_response` -- ``z^-n``
* :func:`hold_response` -- a value held for ``N`` fast samples, seen at the fast rate:
  ``(1 - z^-N)/(N (1 - z^-1))`` (unity DC gain; the single-rate-equivalent approximation of a
  rate change, exact for ``N = 1``)
* :func:`zoh_response` -- continuous ZOH shape ``(1 - exp(-s T))/(s T)`` for continuous plants
* :func:`rl_response` -- sampled RL circuit, voltage -> current at the sample (``"end"``) or
  cycle mean (``"mean"``): ``b/(z - a)`` and ``m b/(z - a) + h`` (see
  :mod:`feeddrive.control.electrical`)
* :func:`current_loop_responses` -- the closed current loop: ``T_i`` (current setpoint -> mean
  current) and ``Y_e`` (motor speed -> mean current through the back-EMF), so that
  ``i_mean = T_i i_set - Y_e w`` (voltage limit inactive).

The per-drive transfer functions are gathered in :func:`drive_responses`; :func:`close_speed_loops`
and :func:`close_position_loops` close the loops of a set of drives (gantry and main-sub
included) around a plant FRF matrix ``G(jw)`` (drive torques -> motor speeds). Multi-rate loops
are treated in the usual single-rate-equivalent way (each element at its own cycle, rate changes
by :func:`hold_response`); valid well below the slowest loop's Nyquist frequency and exact when all
cycles are equal and ``G`` is the sampled plant.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .drive import DrivePars
from .electrical import RLCircuitPars
from .filters import FilterCoefficients
from .mainsub import MainSubPars
from .pi import PIPars

__all__ = ["pi_response", "filter_response", "delay_response", "hold_response", "zoh_response",
           "rl_response", "current_loop_responses", "DriveResponses", "drive_responses",
           "speed_controller_response", "equalisation_matrix", "close_speed_loops", "close_position_loops", "dc_group_delay"]


def _z(f, T_s) -> np.ndarray:
    return np.exp(2j * np.pi * np.asarray(f, dtype=float) * T_s)


def pi_response(pars: PIPars, f) -> np.ndarray:
    """PI controller ``K_p (1 + T_s/(T_n (z - 1)))`` at ``f`` (Hz); output units per input unit."""
    z = _z(f, pars.T_s)
    return pars.K_p * (1.0 + pars.T_s / (pars.T_n * (z - 1.0)))


def filter_response(coeffs: FilterCoefficients, f) -> np.ndarray:
    """Biquad filter response at ``f`` (Hz)."""
    return coeffs.frequency_response(f)


def delay_response(n: int, T_s: float, f) -> np.ndarray:
    """Dead time of ``n`` samples of ``T_s`` (s): ``z^-n``."""
    return _z(f, T_s) ** (-int(n))


def hold_response(N: int, T_fast: float, f) -> np.ndarray:
    """A value held over ``N`` fast samples (``T_fast``, s), as an averaging filter at the fast rate."""
    zi = 1.0 / _z(f, T_fast)
    N = int(N)
    if N == 1:
        return np.ones_like(zi)
    out = np.empty_like(zi)
    near = np.abs(1.0 - zi) < 1e-12
    out[near] = 1.0
    out[~near] = (1.0 - zi[~near] ** N) / (N * (1.0 - zi[~near]))
    return out


def zoh_response(T_s: float, f) -> np.ndarray:
    """Zero-order hold shape ``(1 - exp(-s T_s))/(s T_s)`` at ``s = j 2 pi f`` (1 at DC)."""
    s = 2j * np.pi * np.asarray(f, dtype=float)
    out = np.ones(s.shape, dtype=complex)
    nz = s != 0
    out[nz] = (1.0 - np.exp(-s[nz] * T_s)) / (s[nz] * T_s)
    return out


def rl_response(pars: RLCircuitPars, f, output: str = "end") -> np.ndarray:
    """Sampled RL circuit, voltage (V) -> current (A), back-EMF excluded.

    ``output="end"``: current at the next sample, ``b/(z - a)``; ``"mean"``: mean current over the
    cycle, ``m b/(z - a) + h``.
    """
    z = _z(f, pars.T_s)
    pe = pars.b / (z - pars.a)
    if output == "end":
        return pe
    if output == "mean":
        return pars.m * pe + pars.h
    raise ValueError(f"rl_response: output: expected 'end' or 'mean', got {output!r}")


def current_loop_responses(pars: DrivePars, f) -> tuple[np.ndarray, np.ndarray]:
    """Closed current loop of one drive: ``(T_i, Y_e)`` at ``f`` (Hz), see the module docstring.

    With ``D = z^-d_c``, ``M = z^-d_m``, ``C`` the current PI and ``P`` the sampled circuit,
    ``S = 1/(1 + P_end D C M)``, ``T_i = P_mean S D C`` (A/A), ``Y_e = P_mean S k_E`` (A per rad/s).
    """
    cp = pars.circuit_pars()
    Tc = pars.current.cycle
    C = pi_response(pars.current_pi_pars(), f)
    D = delay_response(pars.current.computation_delay, Tc, f)
    M = delay_response(pars.current.measurement_delay, Tc, f)
    S = 1.0 / (1.0 + rl_response(cp, f, "end") * D * C * M)
    Pm = rl_response(cp, f, "mean")
    return Pm * S * D * C, Pm * S * cp.k_E


def dc_group_delay(response, f0: float) -> float:
    """Low-frequency group delay (s) of a unity-DC-gain ``response(f)``: ``-arg H(j 2 pi f0)/(2 pi f0)``.

    For ``f0`` far below the element's bandwidth this is the first moment of its impulse
    response (error of order ``(2 pi f0 tau)^2``).
    """
    h = complex(np.asarray(response(np.array([f0])))[0])
    return -float(np.angle(h)) / (2.0 * np.pi * f0)


def speed_controller_response(pars: DrivePars, f) -> np.ndarray:
    """Speed controller C_n: speed error (rad/s) -> torque setpoint (N m), PI times current-setpoint filters."""
    C = pi_response(pars.speed_pi_pars(), f)
    for c in pars.filter_coefficients:
        C = C * filter_response(c, f)
    return C


@dataclass(frozen=True)
class DriveResponses:
    """Per-drive transfer functions at the frequencies ``f`` (each an ``(n_f,)`` complex array).

    ``T_i``, ``Y_e``: closed current loop (current cycle); ``C_n``: speed controller incl. filters;
    ``D_n``, ``M_n``: computation and measurement delay of the speed loop; ``H_n``: speed ->
    current rate hold; ``F_n``: speed setpoint filter; ``D_p``, ``M_p``, ``H_p``: the same for
    the position loop; ``k_T``, ``K_v_motor = K_v * motor_per_load``.
    """
    f: np.ndarray
    T_i: np.ndarray
    Y_e: np.ndarray
    C_n: np.ndarray
    D_n: np.ndarray
    M_n: np.ndarray
    H_n: np.ndarray
    F_n: np.ndarray
    D_p: np.ndarray
    M_p: np.ndarray
    H_p: np.ndarray
    k_T: float
    K_v_motor: float
    motor_per_load: float


def drive_responses(pars: DrivePars, f) -> DriveResponses:
    """All per-drive controller transfer functions (the MIMO building blocks)."""
    f = np.asarray(f, dtype=float)
    T_i, Y_e = current_loop_responses(pars, f)
    Tn, Tp, Tc = pars.speed.cycle, pars.position.cycle, pars.current.cycle
    M_n = delay_response(pars.speed.measurement_delay, Tn, f)
    H_n = hold_response(pars.speed_ratio, Tc, f)
    if pars.emf_precontrol:
        # the voltage feedforward k_E w_meas (the speed loop's measurement, held over the speed
        # cycle, then the current loop's computation delay) cancels the back-EMF up to its lag
        Y_e = Y_e * (1.0 - delay_response(pars.current.computation_delay, Tc, f) * M_n * H_n)
    return DriveResponses(
        f=f, T_i=T_i, Y_e=Y_e, C_n=speed_controller_response(pars, f),
        D_n=delay_response(pars.speed.computation_delay, Tn, f),
        M_n=M_n,
        H_n=H_n,
        F_n=filter_response(pars.speed_setpoint_filter_coefficients(), f),
        D_p=delay_response(pars.position.computation_delay, Tp, f),
        M_p=delay_response(pars.position.measurement_delay, Tp, f),
        H_p=hold_response(int(round(Tp / Tn)), Tn, f),
        k_T=pars.k_T, K_v_motor=pars.K_v * pars.motor_per_load, motor_per_load=pars.motor_per_load)


def _diag(rs: Sequence[DriveResponses], attr: str) -> np.ndarray:
    vals = np.stack([np.broadcast_to(np.asarray(getattr(r, attr), dtype=complex), r.f.shape) for r in rs], axis=-1)
    n = len(rs)
    out = np.zeros(vals.shape[:-1] + (n, n), dtype=complex)
    idx = np.arange(n)
    out[..., idx, idx] = vals
    return out


def _check_G(G, n_f: int, n: int, name: str) -> np.ndarray:
    G = np.asarray(G, dtype=complex)
    if G.shape != (n_f, n, n):
        raise ValueError(f"{name}: expected shape (n_f, n_drives, n_drives) = {(n_f, n, n)}, got {G.shape}")
    return G


def equalisation_matrix(f, names: Sequence[str], main_sub: Sequence[MainSubPars]) -> np.ndarray:
    """Main-sub torque equalisation ``Q``: ``(n_f, n, n)`` from torque setpoints to speed corrections.

    Per coupling the PI controller ``C_eq`` (K_pp, T_np) acts on the weighted torque difference
    of the previous speed cycle (``z^-1``) and adds opposite speed corrections to main and sub:
    row main ``[-C_eq (1 - w), C_eq w]``, row sub ``[C_eq (1 - w), -C_eq w]`` (``w`` the weighting).
    ``names``: the drives in matrix order.
    """
    f = np.asarray(f, dtype=float)
    names = list(names)
    n = len(names)
    Q = np.zeros((f.size, n, n), dtype=complex)
    for p in main_sub:
        for role in ("main", "sub"):
            if getattr(p, role) not in names:
                raise ValueError(f"{p.owner}: {role}: unknown drive {getattr(p, role)!r}; drives are: {', '.join(names)}")
        m, s, w = names.index(p.main), names.index(p.sub), p.weighting
        Ceq = pi_response(PIPars(p.K_pp, p.T_np, p.T_s), f) * delay_response(1, p.T_s, f)
        Q[:, m, m] += -Ceq * (1 - w)
        Q[:, m, s] += Ceq * w
        Q[:, s, m] += Ceq * (1 - w)
        Q[:, s, s] += -Ceq * w
    return Q


def _torque_response(G, f, drives: Sequence[DrivePars], main_sub: Sequence[MainSubPars]):
    """``Gamma`` (speed setpoints -> torques) with the speed and current loops closed."""
    f = np.asarray(f, dtype=float)
    names = [d.name for d in drives]
    n = len(drives)
    G = _check_G(G, f.size, n, "G")
    rs = [drive_responses(d, f) for d in drives]
    KT = _diag(rs, "k_T")
    KTinv = np.linalg.inv(KT)
    Cn = _diag(rs, "C_n")
    Q = equalisation_matrix(f, names, main_sub)
    I = np.eye(n)
    A = np.linalg.solve(I - KTinv @ Cn @ Q @ KT, KTinv @ Cn)
    B = KT @ _diag(rs, "T_i") @ _diag(rs, "H_n") @ _diag(rs, "D_n") @ A
    E = B @ _diag(rs, "M_n") + KT @ _diag(rs, "Y_e")
    Gamma = np.linalg.solve(I + E @ G, B @ _diag(rs, "F_n"))
    return Gamma, rs, G


def close_speed_loops(G, f, drives: Sequence[DrivePars], main_sub: Sequence[MainSubPars] = ()) -> np.ndarray:
    """Closed speed loops: ``(n_f, n, n)`` FRF from the drives' speed setpoints to motor speeds.

    Parameters
    ----------
    G : (n_f, n, n) complex array
        Plant FRF, drive torques (N m) -> motor speeds (rad/s), drives in the order of ``drives``.
    f : (n_f,) array
        Frequencies, Hz.
    drives : sequence of DrivePars
    main_sub : sequence of MainSubPars
        Couplings among ``drives`` (torque equalisation included; tension is a constant input).
    """
    Gamma, _, G = _torque_response(G, f, drives, main_sub)
    return G @ Gamma


def close_position_loops(G, f, drives: Sequence[DrivePars], main_sub: Sequence[MainSubPars] = (),
                         G_x=None) -> np.ndarray:
    """Closed position loops: ``(n_f, n, n)`` FRF from position setpoints to fed-back positions.

    Sub drives (``position_control=False``) receive their main's speed command; their rows and
    columns of the result are those of the position feedback they would measure, their setpoint
    column is zero. ``G_x`` (n_f, n, n): torques -> fed-back positions (load units); None: motor
    encoders, ``x = w / (j w motor_per_load)`` from ``G``.
    """
    f = np.asarray(f, dtype=float)
    Gamma, rs, G = _torque_response(G, f, drives, main_sub)
    n = len(drives)
    names = [d.name for d in drives]
    if G_x is None:
        s = 2j * np.pi * f
        G_x = G / (s[:, None, None] * np.array([r.motor_per_load for r in rs])[None, :, None])
    else:
        G_x = _check_G(G_x, f.size, n, "G_x")
    # routing of position-controller outputs: a sub copies its main's command
    P = np.eye(n)
    mains = {p.sub: p.main for p in main_sub}
    for i, d in enumerate(drives):
        if not d.position_control:
            if d.name not in mains:
                raise ValueError(f"drive {d.name!r}: position_control is False but it is no sub in main_sub")
            P[i, :] = 0.0
            P[i, names.index(mains[d.name])] = 1.0
    K = _diag(rs, "D_p") @ _diag(rs, "H_p") * np.array([r.K_v_motor for r in rs])[None, None, :]
    Kx = K @ np.diag([1.0 if d.position_control else 0.0 for d in drives])
    X = G_x @ Gamma @ P                       # position-controller outputs -> positions
    Mp = _diag(rs, "M_p")
    W = np.linalg.solve(np.eye(n) + Kx @ Mp @ X, Kx)   # setpoints -> controller outputs
    return X @ W
