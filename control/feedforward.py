"""Standard NC feedforward, the exact-feedforward input and the time alignment.

Standard feedforward (per drive, motor side)::

    w_ffw = speed_ffw * motor_per_load * v(tau + speed_advance)                       rad/s
    i_ffw = torque_ffw * share * (J_axis * motor_per_load * a(tau + torque_advance)
                                  + friction_ffw * F(v(tau + torque_advance)) / motor_per_load) / k_T   A

with ``v``, ``a`` the NC's central differences of its fine-interpolated setpoint,
``J_axis`` the rigid inertia of the whole axis reflected to one motor side (:func:`rigid_axis_inertia`)
and ``share`` the drive's share of the axis torque (:func:`feeddrive.config.statics.axis_torque_shares`); the friction
term (``control.friction_ffw``, default 0: off) compensates the Coulomb friction of the axis,
``F`` the friction element (:mod:`feeddrive.physics.friction`, the law the plant applies) of the lumped
design model (:meth:`Machine.lumped`: ``F_c``, ``z_F``, ``d_F`` for Y, ``T_c``, ``z_T``, ``d_T`` for A;
derived from ``y_axis.guide_coulomb``, ``a_axis.bearing_coulomb`` and their ``presliding_range`` and
``presliding_damping``) along the interpolated speed from rest, as the exact feedforward's: the
sliding force once the motion has travelled the pre-sliding range, reached through the law's
pre-sliding from rest (no step).

Time alignment (:func:`default_timing`), per axis from its guide drive, with cycles T_c, T_n, T_p
and the dead times d_m (measurement) and d_c (computation) of each loop::

    position_delay = d_m,p T_p
        the setpoint is delayed like the position measurement (symmetrisation);
    speed_advance  = d_c,p T_p + (T_p - T_n)/2 + tau_F - d_m,n T_n
        computation delay and hold of the position loop, the speed-setpoint PT1's mean delay
        tau_F = a T_n/(1 - a), less the speed measurement delay (the speed feedforward meets the
        measured speed);
    torque_advance = d_c,p T_p + d_c,n T_n + T_p/2 + tau_i
        computation delays of position and speed loop, the holds (T_p - T_n)/2 + (T_n - T_c)/2,
        the half current cycle of the cycle-mean torque and tau_i, the low-frequency group delay
        of the closed current loop T_i(z) (:func:`feeddrive.control.freqresp.dc_group_delay`).

These advances are exact for a constant-acceleration segment and first-order accurate otherwise.
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from ..physics.friction import CoulombFriction
from .drive import DrivePars
from .errors import ControlConfigError
from .freqresp import current_loop_responses, dc_group_delay
from .setpoints import AxisSetpoints, ExactFeedforward, FeedforwardTiming, Interpolator
from ..config.statics import axis_torque_shares

__all__ = ["rigid_axis_inertia", "split_axis_torque", "default_timing", "exact_feedforward",
           "drive_setpoint_arrays"]


def rigid_axis_inertia(machine, axis: str) -> float:
    """Rigid inertia of ``axis`` reflected to the motor side (kg m^2), from the lumped design model
    (:meth:`Machine.lumped`: derived from the detailed data, ``[lumped]`` overrides applied).

    Y: ``J_MY + (m_Y + m_L) (p / 2 pi)^2``; A: ``J_MA + (J_L + m_L e^2) / i_G^2``. One motor
    carrying this inertia alone would need the torque of the whole axis.
    """
    lp = machine.lumped()
    if axis == "Y":
        k = lp["p"] / (2.0 * math.pi)
        return lp["J_MY"] + (lp["m_Y"] + lp["m_L"]) * k * k
    if axis == "A":
        return lp["J_MA"] + (lp["J_L"] + lp["m_L"] * lp["e"] ** 2) / lp["i_G"] ** 2
    raise ControlConfigError("feedforward", "axis", f"expected 'Y' or 'A', got {axis!r}")


def split_axis_torque(machine, axis: str, M, include_tension: bool = False) -> dict[str, np.ndarray]:
    """Per-drive motor torques (N m) from the axis' total motor torque ``M`` (N m, array).

    ``include_tension``: add the main-sub tension torque (main +, sub -). The controller bank adds
    the (prefiltered) tension through the main-sub coupling itself, so the torque feedforward
    given to the bank must exclude it (the default).
    """
    M = np.asarray(M, dtype=float)
    out = {n: s * M for n, s in axis_torque_shares(machine, axis).items()}
    if include_tension:
        for p in machine.main_sub.values():
            if p.main in out:
                out[p.main] = out[p.main] + p.tension_torque
                out[p.sub] = out[p.sub] - p.tension_torque
    return out


def default_timing(pars: DrivePars) -> FeedforwardTiming:
    """Default time alignment from the sampling and delay settings of ``pars`` (module docstring)."""
    Tc, Tn, Tp = pars.current.cycle, pars.speed.cycle, pars.position.cycle
    a = -pars.speed_setpoint_filter_coefficients().a1
    tau_F = a * Tn / (1.0 - a)
    f0 = 1e-4 / Tc  # 1.6 Hz at 62.5 us: far below the current-loop bandwidth
    tau_i = dc_group_delay(lambda f: current_loop_responses(pars, f)[0], f0)
    dcp, dcn, dmp, dmn = (pars.position.computation_delay, pars.speed.computation_delay,
                          pars.position.measurement_delay, pars.speed.measurement_delay)
    return FeedforwardTiming(position_delay=dmp * Tp,
                             speed_advance=dcp * Tp + 0.5 * (Tp - Tn) + tau_F - dmn * Tn,
                             torque_advance=dcp * Tp + dcn * Tn + 0.5 * Tp + tau_i)


def exact_feedforward(machine, t, ff: Mapping[str, np.ndarray], Y=None, PHI=None) -> ExactFeedforward:
    """Per-drive exact feedforward from :meth:`feeddrive.flatness.YAModel.feedforward`.

    Parameters
    ----------
    machine : Machine
    t : (N,) array
        Time grid of ``ff``, s.
    ff : mapping
        ``M_Y``, ``M_A`` (total motor torques, N m), ``phi_Y``, ``phi_A`` (motor angles, rad),
        ``dphi_Y``, ``dphi_A`` (motor speeds, rad/s).
    Y, PHI : (k, N) arrays, optional
        Flat outputs (row 0: y in m, phi_L in rad) for drives with a direct measuring system;
        without them those drives get ``phi / motor_per_load`` too.

    Returns
    -------
    ExactFeedforward
        Position setpoints in each drive's feedback units, motor speeds, torques split by
        :func:`split_axis_torque` (tension excluded: the bank's main-sub coupling adds it). A
        drive on its motor encoder gets ``phi / motor_per_load``, the lumped model's motor angle
        with its static twist; the bank takes only its change from the start, added to the
        drive's reading at rest (the follow-up of :mod:`feeddrive.control.bank`:
        ``phi(t) / motor_per_load - phi(0) / motor_per_load`` plus the start reading), so the
        static twist of the real drive train, not the lumped model's, is where it starts.
    """
    t = np.asarray(t, dtype=float)
    pos, spd, trq = {}, {}, {}
    for axis, flat in (("Y", Y), ("A", PHI)):
        mpl = machine.motor_per_load(axis)
        phi = np.asarray(ff[f"phi_{axis}"], dtype=float)
        dphi = np.asarray(ff[f"dphi_{axis}"], dtype=float)
        trq.update(split_axis_torque(machine, axis, ff[f"M_{axis}"]))
        for n in machine.axis_drives(axis):
            direct = machine.drives[n].position_feedback == "direct" and flat is not None
            pos[n] = np.asarray(flat, dtype=float)[0] if direct else phi / mpl
            spd[n] = dphi
    return ExactFeedforward(t, pos, spd, trq)


def drive_setpoint_arrays(machine, pars: Mapping[str, DrivePars], setpoints: AxisSetpoints | None,
                          axis: str, t_pos: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per drive of ``axis``: (x_set (load units), w_ffw (rad/s), i_ffw (A)) at the position ticks ``t_pos``.

    Includes the setpoint transmission delay (``sampling.setpoint_delay`` position cycles), the
    time alignment and the feedforward weights. ``setpoints`` None: hold position 0, no feedforward.
    ``x_set`` is the commanded position (the pose's path); a drive on its motor encoder gets it
    too and the bank offsets it to the drive's reading at switch-on (follow-up,
    :mod:`feeddrive.control.bank`).
    """
    names = machine.axis_drives(axis)
    if setpoints is None:
        setpoints = AxisSetpoints(axis, 0.0, feedforward="none")
    guide = next((g.guide for g in machine.gantry.values() if g.guide in names), None)
    guide = guide or next(n for n in names if pars[n].position_control)
    gp = pars[guide]
    Tp = gp.position.cycle
    timing = setpoints.timing
    if timing == "aligned":
        timing = default_timing(gp)
    elif timing == "none":
        timing = FeedforwardTiming()
    tau = np.asarray(t_pos, dtype=float) - machine.sampling.setpoint_delay * Tp
    t_x = tau - timing.position_delay
    t_v = tau + timing.speed_advance
    t_a = tau + timing.torque_advance
    out = {}
    if setpoints.feedforward == "exact":
        ex = setpoints.exact
        for n in names:
            p = pars[n]
            x = ex.sample("position", n, t_x) if p.position_control else np.zeros_like(tau)
            w = p.speed_ffw * ex.sample("speed", n, t_v) if p.position_control else np.zeros_like(tau)
            i = p.torque_ffw * ex.sample("torque", n, t_a) / p.k_T
            out[n] = (x, w, i)
        return out
    owner = f"setpoints of axis {axis!r}"
    margin = 4.0 * machine.sampling.interpolator_cycle + 2.0 * Tp
    span = (min(t_x.min(), t_v.min(), t_a.min()) - margin, max(t_x.max(), t_v.max(), t_a.max()) + margin)
    ipo = Interpolator(setpoints.position, machine.sampling.interpolator_cycle, span,
                       setpoints.interpolation, owner)
    x = ipo(t_x)
    if setpoints.feedforward == "standard":
        v, _ = ipo.derivatives(t_v, Tp)
        v_a, a = ipo.derivatives(t_a, Tp)
    else:
        v = v_a = a = np.zeros_like(tau)
    lp = machine.lumped()
    law = (CoulombFriction(lp["F_c"], lp["z_F"], lp["d_F"]) if axis == "Y"
           else CoulombFriction(lp["T_c"], lp["z_T"], lp["d_T"]))
    friction = law.along(t_a, [v_a])[0]  # N (Y) or N m (A), load side, from rest at t_a[0]
    J = rigid_axis_inertia(machine, axis)
    shares = axis_torque_shares(machine, axis)
    for n in names:
        p = pars[n]
        mpl = p.motor_per_load
        w_f = machine.drives[n].control.friction_ffw
        out[n] = (x, p.speed_ffw * mpl * v, p.torque_ffw * shares[n] * (J * mpl * a + w_f * friction / mpl) / p.k_T)
    return out
