"""The Exudyn coupling: one pre-step function per machine that runs the controller bank.

Per solver step Exudyn calls the pre-step function with ``t`` = the end of
the step while the state is still the one at its start. The coupling

1. reads the sensors at the step start ``t_k = t - h``: motor encoders (angle, speed) of every
   drive and its direct measuring system (linear scale of a Y drive, rotary encoder of the bridge
   side of an A drive),
2. calls ``bank.step(t_k, motor_angle, motor_speed, load_position, n_cycles)`` once, with
   ``n_cycles = h / bank.cycle`` (the solver step is a whole number of current cycles); with a
   solver step of a whole fraction ``bank.cycle / m`` only at the first of the ``m`` steps of
   each current cycle, the loads then held over the cycle (mechanics sub-steps: a check that
   the mechanics' time discretisation has converged, see ``bench/bench_performance.py``),
3. converts the motor air-gap torques to load-side loads (force M / k on a Y motor mass, torque
   M i_G on an A rotor and -M i_G on the slide) and writes them with ``mbs.SetLoadParameter``;
   they act over the step [t_k, t_k + h] (zero-order hold; the bank adds its own dead times),
4. stores time, the measured values and the torques in preallocated arrays.

A non-finite measurement stops the simulation (the pre-step function returns False) and is
recorded in :attr:`ExudynCoupling.failure` for the caller's error message.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["ExudynCoupling", "check_bank", "CouplingError", "steps_for"]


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


class ExudynCoupling:
    """The pre-step function of one simulation (callable ``(mbs, t) -> bool``).

    Parameters
    ----------
    model : feeddrive.mbs_models.assembly.MachineModel
    bank : controller bank (see module docstring)
    step : float
        Solver step, s; a whole multiple of ``bank.cycle``, or a whole fraction ``bank.cycle / m``
        (``m`` mechanics sub-steps per current cycle: the bank runs at the first of them and its
        torques are held over the cycle, as the inverter holds them; for checking that the
        mechanics' own discretisation has converged).
    n_steps : int
        Number of solver steps (sizes the arrays).
    predictor : "held" | "inertia"
        How the bank's cycles inside one solver step see the motor (only matters when the step is
        longer than one current cycle): ``"held"`` one ``bank.step(..., n_cycles)`` call (speed held,
        angle extrapolated); ``"inertia"`` one call per cycle with the motor inertia integrated
        over the step (:mod:`feeddrive.control.substep`).
    """

    def __init__(self, model, bank, step: float, n_steps: int, predictor: str = "held"):
        from ..mbs_models.assembly import apply_motor_torque
        from ..mbs_models.sensors import load_position_sensor

        check_bank(model, bank)
        ratio = step / bank.cycle
        inv = bank.cycle / step
        whole = ratio >= 1 - 1e-9 and abs(ratio - round(ratio)) <= 1e-9 * max(1.0, ratio)
        divides = inv >= 2 - 1e-9 and abs(inv - round(inv)) <= 1e-9 * inv
        if not (whole or divides):
            raise CouplingError(f"solver step {step!r} s is neither a whole multiple nor a whole fraction of the "
                                f"controller's current cycle {bank.cycle!r} s")
        self.model = model
        self.bank = bank
        self.mbs = model.mbs
        self.step = float(step)
        self.n_cycles = int(round(ratio)) if whole else 1
        self.substeps = 1 if whole else int(round(inv))
        self._calls = 0
        self.names = tuple(bank.drive_names)
        drives = [model.drives[n] for n in self.names]
        self._drives = drives
        self._apply = apply_motor_torque
        sens = model.sensors
        self._angle = [sens[f"motor_angle:{n}"] for n in self.names]
        self._speed = [sens[f"motor_speed:{n}"] for n in self.names]
        pos_names = [load_position_sensor(model, n) for n in self.names]
        unique = list(dict.fromkeys(pos_names))  # drives of one side share their bridge encoder
        self._pos_unique = [sens[n] for n in unique]
        self._pos_index = np.array([unique.index(n) for n in pos_names])
        self._pos = [sens[n] for n in pos_names]
        n = len(self.names)
        self.t = np.zeros(n_steps + 1)
        self.torque = np.zeros((n_steps + 1, n))
        self.motor_angle = np.zeros((n_steps + 1, n))
        self.motor_speed = np.zeros((n_steps + 1, n))
        self.load_position = np.zeros((n_steps + 1, n))
        self.rows = 0
        self.failure: str | None = None
        from ..control.substep import PREDICTORS, SubstepPredictor
        if predictor not in PREDICTORS:
            raise CouplingError(f"predictor: expected one of {', '.join(PREDICTORS)}, got {predictor!r}")
        self.predictor = predictor
        self._substep = None
        if predictor == "inertia" and self.n_cycles > 1:
            hold = model.holding_torques if model.holding_torques is not None else np.zeros(n)
            hold = {d: float(v) for d, v in zip(model.drives, hold)}
            self._substep = SubstepPredictor(bank, self.n_cycles,
                                             initial_load_torque=[hold.get(nm, 0.0) for nm in self.names])

    def _read(self, specs) -> np.ndarray:
        get = self.mbs.GetSensorValues
        out = np.empty(len(specs))
        for i, s in enumerate(specs):
            raw = get(s.sensor)
            out[i] = s.scale * (raw[s.component] if np.ndim(raw) else raw) + s.bias
        return out

    def __call__(self, mbs, t: float) -> bool:
        t_k = t - self.step
        call = self._calls
        self._calls = call + 1
        if call % self.substeps:
            return True  # a mechanics sub-step inside a current cycle: the loads stay as they are
        ang, spd = self._read(self._angle), self._read(self._speed)
        pos = self._read(self._pos_unique)[self._pos_index]
        if not (np.all(np.isfinite(ang)) and np.all(np.isfinite(spd)) and np.all(np.isfinite(pos))):
            self.failure = f"non-finite measurement at t = {t_k:.6g} s"
            return False
        k = int(round(t_k / self.bank.cycle))
        if self._substep is not None:
            torque = self._substep.step(k * self.bank.cycle, ang, spd, pos)
        else:
            torque = self.bank.step(k * self.bank.cycle, ang, spd, pos, n_cycles=self.n_cycles)
        if not np.all(np.isfinite(torque)):
            self.failure = f"controller returned non-finite torques at t = {t_k:.6g} s"
            return False
        for M, d in zip(torque, self._drives):
            self._apply(mbs, d, float(M))
        r = self.rows
        if r < self.t.size:
            self.t[r] = t_k
            self.torque[r] = torque
            self.motor_angle[r] = ang
            self.motor_speed[r] = spd
            self.load_position[r] = pos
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
