"""The Exudyn coupling: one pre-step function per machine that runs the controller bank.

Per solver step Exudyn calls the pre-step function with ``t`` = the end of
the step while the state is still the one at its start. The coupling

1. reads the sensors at the step start ``t_k = t - h``: the motor speeds of every drive, and at the
   bank's position ticks (the only cycles a :class:`~feeddrive.control.bank.ControllerBank` reads
   them) the motor angles and the direct measuring systems (linear scale of a Y drive, rotary
   encoder of the bridge side of an A drive; one read per Exudyn sensor, into arrays),
2. runs the bank once, with ``n_cycles = h / bank.cycle`` (the solver step is a whole number of
   current cycles); with a solver step of a whole fraction ``bank.cycle / m`` only at the first of
   the ``m`` steps of each current cycle, the torques then held over the cycle (mechanics
   sub-steps). Where :func:`feeddrive.control.bank_kernel.supports` the bank (numba installed, a
   ControllerBank, with or without measuring-function excitation) and one current cycle per bank
   call, the bank's cycle runs
   compiled on its packed state (the same torques, states and log to the last digit; the bank is
   unpacked when the run ends, :meth:`ExudynCoupling.finish`); otherwise the Python bank runs,
3. converts the motor air-gap torques to load-side loads (force M / k on a Y motor mass, torque
   M i_G on an A rotor and -M i_G on the slide) and writes them with ``mbs.SetLoadParameter``;
   they act over the step [t_k, t_k + h] (zero-order hold; the bank adds its own dead times),
4. stores time, the measured values (angles and load positions as last read) and the torques in
   preallocated arrays,
5. where the screw stiffness follows the nut (``y_axis.screw``, no constant ``screw_stiffness``),
   sets every screw spring at each position tick to ``y_axis.screw_stiffness_at(Y)`` of the slide
   position Y measured there (the mean of the Y scales): a parameter of the compiled connector, no
   user function in the force path; the run ends with the stiffness of the model's pose.

Zero-order hold and the integrator (``hold=``)
----------------------------------------------
Exudyn's generalized-alpha evaluates the loads at the end of the step: a value ``p_n`` written in
the pre-step of step ``n`` is the load at ``t_{n+1}``, and the integrator treats the loads as a
smooth function sampled there. Written as it is (``hold="step"``), a torque held over
[t_k, t_k + h] reaches the velocities with the weights of the integrator's load filter, on the
mean half a step late: the closed loop is first order in the step (and a linearised loop with an
exact hold lags the simulation by half a step). With ``hold="impulse"`` (default) the coupling
writes the values that make the integrator's velocity update over every step equal to the
exact impulse of the held torque, ``v_{n+1} - v_n = h u_n / m`` for a free mass, whatever the
torque sequence: with ``alpha_m = (2 rho - 1)/(rho + 1)``, ``alpha_f = rho/(rho + 1)``,
``gamma = 1/2 + alpha_f - alpha_m`` (``rho`` the spectral radius) the integrator maps loads to
velocity increments by ``h (1 - gamma + gamma z) ((1 - alpha_f) z + alpha_f) / ((1 - alpha_m) z +
alpha_m) z^-1``, and the coupling applies its inverse (:class:`ImpulseHold`, a causal recursion
with poles at ``-rho`` and ``-(1 - gamma)/gamma``, stable for ``rho < 1``; for ``rho = 1``, the
trapezoidal rule, ``p_n = 2 u_n - p_{n-1}``). Position increments then equal the exact
``h^2 u_n / 2m`` up to ``(gamma - 1/2)^2 / 4`` of the change of ``u`` (exactly for ``rho = 1``):
the closed loop becomes second order in the mechanics step and the hold is the exact zero-order
hold that the linearised FRFs use (``G zoh_response(T_c)``, :mod:`feeddrive.studies.frf`).

A non-finite measurement stops the simulation (the pre-step function returns False) and is
recorded in :attr:`ExudynCoupling.failure` for the caller's error message. A trip of the bank's
supervision (:class:`~feeddrive.control.errors.SynchronismError`) stops it the same way and is
kept in :attr:`ExudynCoupling.trip`, for the caller to raise as it is (Exudyn would wrap an
exception raised in its pre-step into its own error).
"""
from __future__ import annotations

import math

import numpy as np

from ..control.errors import SynchronismError

__all__ = ["ExudynCoupling", "check_bank", "CouplingError", "steps_for", "ImpulseHold", "HOLDS"]

#: how a held torque is written to the integrator (see module docstring)
HOLDS = ("impulse", "step")


class CouplingError(ValueError):
    """The controller bank does not fit the machine model or the solver step."""


def check_bank(model, bank) -> None:
    """Check that ``bank`` controls exactly the drives of ``model`` (raises :class:`CouplingError`)."""
    names = tuple(getattr(bank, "drive_names", ()))
    missing = [n for n in names if n not in model.drives]
    extra = [n for n in model.drives if n not in names]
    if missing or extra:
        raise CouplingError(f"controller bank drives {names} do not match the machine model's drives "
                            f"{tuple(model.drives)} (unknown: {missing}, without controller: {extra})")


class ImpulseHold:
    """The load values that make generalized-alpha integrate a zero-order-held input exactly.

    ``p = hold(u)`` per solver step: ``u`` the value held over the step (any shape), ``p`` the value
    to write as the load at the end of the step (see the module docstring for the derivation):

        d2 p_n = c1 u_n + c0 u_{n-1} - d1 p_{n-1} - d0 p_{n-2}

    with ``c1 = 1 - alpha_m``, ``c0 = alpha_m``, ``d2 = gamma (1 - alpha_f)``, ``d1 = gamma alpha_f +
    (1 - gamma)(1 - alpha_f)``, ``d0 = (1 - gamma) alpha_f``; for ``rho = 1`` the common factor
    cancels and ``gamma p_n + (1 - gamma) p_{n-1} = u_n``. DC gain 1: a constant ``u`` is written
    as it is.

    Parameters
    ----------
    spectral_radius : float
        ``rho`` of the generalized-alpha integrator, 0 <= rho <= 1.
    initial : array_like
        The load value at t = 0 (the one the initial accelerations were computed with), taken as
        held before the first step.
    """

    def __init__(self, spectral_radius: float, initial):
        rho = float(spectral_radius)
        if not 0.0 <= rho <= 1.0:
            raise CouplingError(f"spectral_radius: expected 0 <= rho <= 1, got {spectral_radius!r}")
        am, af = (2.0 * rho - 1.0) / (rho + 1.0), rho / (rho + 1.0)
        g = 0.5 + af - am
        if abs(am - af) < 1e-12:
            self.c1, self.c0, self.d1, self.d0 = 1.0 / g, 0.0, (1.0 - g) / g, 0.0
        else:
            d2 = g * (1.0 - af)
            self.c1, self.c0 = (1.0 - am) / d2, am / d2
            self.d1, self.d0 = (g * af + (1.0 - g) * (1.0 - af)) / d2, (1.0 - g) * af / d2
        u = [float(v) for v in np.asarray(initial, float).reshape(-1)]
        self._u1, self._p1, self._p2 = u, u, u

    def __call__(self, u) -> list:
        """The value to write for the held value ``u`` (a sequence of floats); returns a list."""
        c1, c0, d1, d0 = self.c1, self.c0, self.d1, self.d0
        u = [float(v) for v in u]
        p = [c1 * a + c0 * b - d1 * q1 - d0 * q2 for a, b, q1, q2 in zip(u, self._u1, self._p1, self._p2)]
        self._p2, self._p1, self._u1 = self._p1, p, u
        return p


class ExudynCoupling:
    """The pre-step function of one simulation (callable ``(mbs, t) -> bool``).

    Parameters
    ----------
    model : feeddrive.mbs_models.machine_model.MachineModel
    bank : controller bank (see module docstring)
    step : float
        Solver step, s; a whole multiple of ``bank.cycle``, or a whole fraction ``bank.cycle / m``
        (``m`` mechanics sub-steps per current cycle: the bank runs at the first of them and its
        torques are held over the cycle, as the inverter holds them).
    n_steps : int
        Number of solver steps (sizes the arrays).
    predictor : "held" | "inertia"
        How the bank's cycles inside one solver step see the motor (only matters when the step is
        longer than one current cycle): ``"held"`` one ``bank.step(..., n_cycles)`` call (speed held,
        angle extrapolated); ``"inertia"`` one call per cycle with the motor inertia integrated
        over the step (:mod:`feeddrive.control.substep`).
    hold : "impulse" | "step"
        How the held torques are written to the integrator (module docstring): ``"impulse"``
        exact impulse per step (second order), ``"step"`` as they are (first order).
    spectral_radius : float
        The integrator's spectral radius (for ``hold="impulse"``).
    compiled : bool, optional
        Run the bank's cycles compiled (:mod:`feeddrive.control.bank_kernel`): None (default)
        where possible, False never, True always (:class:`CouplingError` where it cannot).
    """

    def __init__(self, model, bank, step: float, n_steps: int, predictor: str = "held", hold: str = "impulse",
                 spectral_radius: float = 0.9, compiled: bool | None = None):
        from ..control import bank_kernel
        from ..mbs_models.sensors import load_position_sensor

        check_bank(model, bank)
        ratio = step / bank.cycle
        inv = bank.cycle / step
        whole = ratio >= 1 - 1e-9 and abs(ratio - round(ratio)) <= 1e-9 * max(1.0, ratio)
        divides = inv >= 2 - 1e-9 and abs(inv - round(inv)) <= 1e-9 * inv
        if not (whole or divides):
            raise CouplingError(f"solver step {step!r} s is neither a whole multiple nor a whole fraction of the "
                                f"controller's current cycle {bank.cycle!r} s")
        if hold not in HOLDS:
            raise CouplingError(f"hold: expected one of {', '.join(HOLDS)}, got {hold!r}")
        self.model = model
        self.bank = bank
        self.mbs = model.mbs
        self.step = float(step)
        self.n_cycles = int(round(ratio)) if whole else 1
        self.substeps = 1 if whole else int(round(inv))
        self.hold = hold
        self.spectral_radius = float(spectral_radius)
        self._hold = None  # ImpulseHold, made at the first call (from the loads at t = 0)
        self._calls = 0
        self.names = tuple(bank.drive_names)
        drives = [model.drives[n] for n in self.names]
        self._drives = drives
        # the loads of each drive: (load, parameter, factor, vector) with load value = factor * torque
        self._loads = []
        for d in drives:
            if d.axis == "Y":
                self._loads.append(((d.loads[0], "load", d.motor_per_load, False),))
            else:
                self._loads.append(((d.loads[0], "loadVector", d.motor_per_load, True),
                                    (d.loads[1], "loadVector", -d.motor_per_load, True)))
        sens = model.sensors
        pos_names = [load_position_sensor(model, n) for n in self.names]
        unique = list(dict.fromkeys(pos_names))  # drives of one side share their bridge encoder
        self._angle_reader = self._reader([sens[f"motor_angle:{n}"] for n in self.names])
        self._speed_reader = self._reader([sens[f"motor_speed:{n}"] for n in self.names])
        self._pos_reader = self._reader([sens[n] for n in unique])
        self._pos_index = [unique.index(n) for n in pos_names]
        # angles and load positions only where the bank reads them (its position ticks)
        self._position_ratio = int(getattr(bank, "position_ratio", 1)) if self.n_cycles == 1 else 1
        n = len(self.names)
        self._ang = [0.0] * n
        self._posv = [0.0] * n
        # the screw stiffness follows the nut: updated at every position tick from the slide
        # position (the mean of the Y drives' load positions) as a parameter of the compiled springs
        ya = model.machine.y_axis
        self._screw_y = [i for i, d in enumerate(drives) if d.axis == "Y"] if ya.stiffness_varies else []
        from ..mbs_models.machine_model import set_screw_stiffness
        self._set_screw = set_screw_stiffness
        # one row per bank call: t, angles, speeds, positions, torques (the attributes are views)
        self._log = np.zeros((n_steps + 1, 1 + 4 * n))
        self.t = self._log[:, 0]
        self.motor_angle = self._log[:, 1:1 + n]
        self.motor_speed = self._log[:, 1 + n:1 + 2 * n]
        self.load_position = self._log[:, 1 + 2 * n:1 + 3 * n]
        self.torque = self._log[:, 1 + 3 * n:]
        self.rows = 0
        self.failure: str | None = None
        self.trip: Exception | None = None
        from ..control.substep import PREDICTORS, SubstepPredictor
        if predictor not in PREDICTORS:
            raise CouplingError(f"predictor: expected one of {', '.join(PREDICTORS)}, got {predictor!r}")
        self.predictor = predictor
        self._substep = None
        if predictor == "inertia" and self.n_cycles > 1:
            hold0 = model.holding_torques if model.holding_torques is not None else np.zeros(n)
            hold0 = {d: float(v) for d, v in zip(model.drives, hold0)}
            self._substep = SubstepPredictor(bank, self.n_cycles,
                                             initial_load_torque=[hold0.get(nm, 0.0) for nm in self.names])
        possible = bank_kernel.supports(bank) and self.n_cycles == 1
        if compiled and not possible:
            raise CouplingError("compiled=True: the compiled bank needs numba "
                                f"({'installed' if bank_kernel.available() else 'not installed'}), a ControllerBank "
                                f"(got {type(bank).__name__}) and one current cycle per bank call (got "
                                f"{self.n_cycles})")
        self.compiled = possible if compiled is None else bool(compiled)
        self._packed = None  # the bank's packed state while it runs compiled
        self._torque = [0.0] * n

    @staticmethod
    def _reader(specs):
        """``[(sensor, component, scale, bias)]`` (the component is used where the sensor is a vector)."""
        return [(s.sensor, s.component, s.scale, s.bias) for s in specs]

    def _read(self, get, reader) -> list:
        out = []
        for sensor, comp, scale, bias in reader:
            raw = get(sensor)
            out.append(scale * (raw if raw.__class__ is float else float(raw[comp])) + bias)
        return out

    def _bank_cycle(self, k: int, ang: list, spd: list, pos: list) -> list:
        """One bank call at cycle ``k``: compiled on the packed state, or the Python bank."""
        if self._substep is not None:
            return self._substep.step(k * self.bank.cycle, np.array(ang), np.array(spd), np.array(pos)).tolist()
        if not self.compiled:
            return self.bank.step(k * self.bank.cycle, np.array(ang), np.array(spd), np.array(pos),
                                  n_cycles=self.n_cycles).tolist()
        from ..control import bank_kernel as bk

        if self._packed is None:
            self._packed = bk.pack(self.bank)
            self._YM = np.zeros((1, 3 * len(self.names)))
            self._TQ = np.zeros((1, len(self.names)))
        self._YM[0] = ang + spd + pos
        if bk.step_packed(self._packed, self.bank.cycle, self._YM, self._TQ) == 1:
            self.finish()
            bk.raise_trip(self.bank, self._last_packed)
        return self._TQ[0].tolist()

    def finish(self) -> None:
        """Write the compiled bank's state back into the bank (its log is filled in place); call
        once the run has ended (:func:`~feeddrive.simulation.exudyn_engine.simulate` does)."""
        if self._packed is not None:
            from ..control.bank_kernel import unpack

            unpack(self.bank, self._packed)
            self._last_packed, self._packed = self._packed, None
        if self._hold is not None and self.rows:
            self._write(self.mbs, self._torque)  # leave the held torques, not the integrator's values
        if self._screw_y:  # the screws as built (at the model's pose) for the next run
            self._set_screw(self.model, self.model.pose.y)

    def _write(self, mbs, values: list) -> None:
        set_load = mbs.SetLoadParameter
        for v, loads in zip(values, self._loads):
            for load, name, factor, vector in loads:
                set_load(load, name, [factor * v, 0.0, 0.0] if vector else factor * v)

    def __call__(self, mbs, t: float) -> bool:
        t_k = t - self.step
        call = self._calls
        self._calls = call + 1
        if self._hold is None and self.hold == "impulse":
            start = self.model.load_values
            start = np.zeros(len(self.model.drives)) if start is None else np.asarray(start, float)
            order = [list(self.model.drives).index(n) for n in self.names]
            self._hold = ImpulseHold(self.spectral_radius, start[order])
        if call % self.substeps:
            # a mechanics sub-step inside a current cycle: the torques stay held
            if self._hold is not None:
                self._write(mbs, self._hold(self._torque))
            return True
        get = mbs.GetSensorValues
        k = int(round(t_k / self.bank.cycle))
        spd = self._read(get, self._speed_reader)
        if k % self._position_ratio == 0:
            self._ang = self._read(get, self._angle_reader)
            pu = self._read(get, self._pos_reader)
            self._posv = [pu[i] for i in self._pos_index]
            if self._screw_y:
                self._set_screw(self.model, sum(self._posv[i] for i in self._screw_y) / len(self._screw_y))
        ang, pos = self._ang, self._posv
        if not math.isfinite(sum(ang) + sum(spd) + sum(pos)):
            self.failure = f"non-finite measurement at t = {t_k:.6g} s"
            return False
        try:
            torque = self._bank_cycle(k, ang, spd, pos)
        except SynchronismError as exc:
            self.trip = exc
            return False
        if not math.isfinite(sum(torque)):
            self.failure = f"controller returned non-finite torques at t = {t_k:.6g} s"
            return False
        self._torque = torque
        self._write(mbs, torque if self._hold is None else self._hold(torque))
        r = self.rows
        if r < self.t.size:
            self._log[r] = [t_k] + ang + spd + pos + torque
            self.rows = r + 1
        return True

    @property
    def last(self) -> dict:
        """The last logged measurements and torques (for error messages)."""
        if self.rows == 0:
            return {}
        r = self.rows - 1
        return {"t": float(self.t[r]),
                **{f"motor_angle:{n}": float(self.motor_angle[r, i]) for i, n in enumerate(self.names)},
                **{f"load_position:{n}": float(self.load_position[r, i]) for i, n in enumerate(self.names)},
                **{f"torque:{n}": float(self.torque[r, i]) for i, n in enumerate(self.names)}}


def steps_for(t_end: float, step: float) -> int:
    """Number of solver steps for ``t_end`` (rounded to the nearest whole step)."""
    n = int(round(t_end / step))
    if n < 1 or not math.isfinite(t_end):
        raise CouplingError(f"t_end = {t_end!r} s is shorter than one step ({step!r} s)")
    return n
