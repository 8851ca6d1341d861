"""The poles of the sampled speed loops of a linearised machine, for the Nyquist criterion of the
FRF study's open loop.

The open speed loop of the FRF study is ``L = P C`` with ``P = H_wr / H_Mr`` the speed-controlled
plant as an NC measures it (:mod:`.excitation`: torque excitation ``r`` on every drive of the axis,
all drives speed-controlled; ``w`` the measured drive's speed, ``M`` its torque). Then
``1 + L = 1 / H_Mr``: the zeros of ``1 + L`` are closed-loop poles, and the poles of ``L`` are
the zeros of ``H_Mr``. These are the poles of the machine with the measured drive's torque held at
zero by the excitation, the other excited drives getting their own torque minus the measured
drive's (linear: ``M_j - M_m`` for the common ``r``), every other drive in its speed loop: on a
gantry the measured drive is free and its partner follows its speed. That loop need not be stable
(a non-collocated speed synchronisation across a flexible slide), and where it is not, ``L`` has
right-half-plane poles that its frequency response alone does not tell
(:func:`feeddrive.analysis.metrics.stability_margins`, ``unstable_poles``).

:func:`period_map` gives the exact linear map of the machine's sampled state over one speed cycle
(the position controllers off, speed setpoints 0, the bank's schedule repeats every speed cycle):
the linearised mechanics with the exact zero-order hold at the current cycle
(:func:`feeddrive.simulation.lti_engine.sampled_linear_model`) and the controller bank itself
(:class:`feeddrive.control.bank.ControllerBank`, its state as flat arrays,
:mod:`feeddrive.control.bank_state`), by central differences about its rest (the bank is linear
there: no limit is reached). Its eigenvalues ``z`` are the closed-loop poles sampled over the
speed cycle; ``|z| > 1`` unstable. A state the bank only carries (setpoints, offsets) gives an
eigenvalue exactly 1, which is not counted.
"""
from __future__ import annotations

import numpy as np

__all__ = ["period_map", "loop_poles", "open_loop_unstable_poles"]

#: the bank's state arrays (:data:`feeddrive.control.bank_state.BankArrays`) that the map perturbs
_STATE = ("DS", "FS", "DB", "CS", "GD", "XM", "XA")
#: an eigenvalue this close to 1 is a carried constant of the bank (a setpoint, an offset), not a pole
_CARRIED = 1e-7
#: ``|z| - 1`` above which a pole counts as unstable: well above the central differences' error
#: (about 1e-9 here) and far below a pole's distance from the unit circle over one position cycle
#: at any damping that matters (1e-6: a growth of 1e-3 1/s)
UNSTABLE_TOL = 1e-6


def period_map(machine, model, sampled, plan=None, *, torque_gain=None, cycles: int | None = None,
               warm_cycles: int = 64, rel_step: float = 1e-6):
    """The linear map of the machine's sampled state over one speed cycle, speed loops closed.

    Parameters
    ----------
    machine : feeddrive.Machine
    model : MachineModel
        The machine built at the pose (:func:`~.linearised.linear_model`).
    sampled : SampledLinearModel
        Its linearisation sampled at the current cycle.
    plan : dict, optional
        An :func:`~.excitation.excitation_plan`: the measured drive's torque is held at zero by the
        excitation of the plan's ``"plant"`` drives (module docstring): the poles of the open loop
        ``L``. None: the nominal closed loops.
    cycles : int, optional
        Current cycles the map spans; default those of one speed cycle (with the position
        controllers off a position tick changes no torque, so the schedule repeats every speed
        cycle: the map over a position cycle is its power, and its poles are not aliased below the
        speed cycle's Nyquist frequency).
    warm_cycles : int
        Current cycles run from rest before the map is taken (past the bank's start at the first
        position tick); rounded up to whole position cycles.
    rel_step : float
        Central-difference step per state, relative to ``max(|state|, 1)``.

    Returns
    -------
    (M, T) : ndarray (n, n), float
        The map and its period, s.
    """
    from ...control import bank_state
    from ...control.bank import ControllerBank, DriveExcitation
    from ...control.setpoints import AxisSetpoints
    from ...mbs_models.sensors import load_position_sensor

    pose = model.pose
    exc = {n: DriveExcitation(position_loop=False) for n in machine.drives}
    hold = [AxisSetpoints(ax, position=x, feedforward="none")
            for ax, x in (("Y", pose.y), ("A", pose.a)) if machine.axis_drives(ax)]
    bank = ControllerBank.from_machine(machine, hold, t_end=1.0, sync_check=False,
                                       initial_torque=dict(zip(model.drives, model.holding_torques)),
                                       excitation=exc)
    bank.reset()
    names = tuple(bank.drive_names)
    order = [tuple(model.drives).index(n) for n in names]
    nb = len(names)
    idx = ([sampled.output_index(f"motor_angle:{n}") for n in names]
           + [sampled.output_index(f"motor_speed:{n}") for n in names]
           + [sampled.output_index(load_position_sensor(model, n)) for n in names])
    Cm, ym0 = sampled.C[idx], sampled.y0[idx]
    Gb, u0 = sampled.Gamma[:, order], sampled.u0[order]
    for n, k in dict(torque_gain or {}).items():
        Gb[:, names.index(n)] *= float(k)
    Phi = sampled.Phi
    held = None
    if plan is not None:
        im = names.index(plan["measured"][0])
        held = (im, [names.index(n) for n in plan["plant"] if n != plan["measured"][0]])
    Tc = bank.cycle
    N_pos = int(round(machine.sampling.position_cycle / Tc))
    N = int(round(machine.sampling.speed_cycle / Tc)) if cycles is None else int(cycles)

    def run(x, cycles):
        for _ in range(cycles):
            y = ym0 + Cm @ x
            tq = np.array(bank.step(bank.n_calls * Tc, y[:nb], y[nb:2 * nb], y[2 * nb:]))
            if held is not None:
                im, others = held
                tq[others] -= tq[im] - u0[im]
                tq[im] = u0[im]
            x = Phi @ x + Gb @ (tq - u0)
        return x

    x0 = run(np.zeros(Phi.shape[0]), N_pos * max(1, -(-int(warm_cycles) // N_pos)))
    p0 = bank_state.pack(bank)
    base = [np.asarray(getattr(p0, k), float) for k in _STATE]

    def state(p):
        return np.concatenate([np.asarray(getattr(p, k), float).ravel() for k in _STATE])

    def restore(v):
        arrs, o = {}, 0
        for k, b in zip(_STATE, base):
            arrs[k] = v[o:o + b.size].reshape(b.shape).copy()
            o += b.size
        bank_state.unpack(bank, p0._replace(**arrs))

    nx = x0.size
    z0 = np.concatenate([x0, state(p0)])
    h = np.maximum(np.abs(z0), 1.0) * float(rel_step)
    M = np.empty((z0.size, z0.size))
    for i in range(z0.size):
        out = []
        for sign in (1.0, -1.0):
            z = z0.copy()
            z[i] += sign * h[i]
            restore(z[nx:])
            out.append(np.concatenate([run(z[:nx], N), state(bank_state.pack(bank))]))
        M[:, i] = (out[0] - out[1]) / (2.0 * h[i])
    restore(z0[nx:])
    return M, N * Tc


def loop_poles(M: np.ndarray, T: float) -> np.ndarray:
    """The poles of a :func:`period_map` as continuous-time equivalents ``log(z) / T`` (1/s; the
    imaginary part aliased into +-pi/T), the carried constants (``z = 1``) left out."""
    z = np.linalg.eigvals(M)
    z = z[(np.abs(z - 1.0) >= _CARRIED) & (np.abs(z) > 0)]
    return np.log(z.astype(complex)) / T


def open_loop_unstable_poles(machine, model, sampled, plan, f_min: float = 0.0) -> int:
    """Number of unstable poles of the FRF study's open speed loop ``L`` of the plan's measured drive
    (module docstring; a complex pair counts twice) at ``|s| >= 2 pi f_min``: the
    ``unstable_poles`` of its Nyquist criterion on a grid from ``f_min`` (Hz). A pole below the
    grid's lowest line acts on the grid as one at the origin does (the integrators, which the
    criterion does not count either)."""
    M, T = period_map(machine, model, sampled, plan)
    s = loop_poles(M, T)
    unstable = (np.abs(np.exp(s * T)) > 1.0 + UNSTABLE_TOL) & (np.abs(s) >= 2.0 * np.pi * float(f_min))
    return int(np.sum(unstable))
