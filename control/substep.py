"""Sub-stepping of the controller bank inside one (longer) mechanics step.

With the mechanics step ``h = n * T_c`` (a whole number of current cycles) the coupling calls the
bank once per current cycle, ``n`` times per mechanics step, with measurements predicted over
the step from the state at its start. The mechanics then see the mean motor torque of the ``n``
cycles over the step (zero-order hold, as with ``bank.step(..., n_cycles=n)``).

Predictors (``predictor=``):

* ``"held"`` -- speed held, angle and load position extrapolated with it: exactly
  ``bank.step(t, angle, speed, position, n_cycles=n)`` (the bank's own scheme).
* ``"inertia"`` -- the motor-side inertia ``J`` of each drive is integrated over the sub-steps
  with the torque the bank computes in each cycle and a load-torque estimate held over the step:

      w(m+1) = w(m) + (M(m) - M_load) T_c / J,     phi(m+1) = phi(m) + (w(m) + w(m+1)) T_c / 2

  ``M_load`` is the mean shaft torque of the previous mechanics step, from the motor's own
  momentum balance, ``M_load = M_applied(k-1) - J (w(k) - w(k-1)) / h`` (encoder speeds and the
  torque that was applied: no extra sensor), the holding torque before the first step. The
  speed loop thus sees the motor's reaction to its own torque within the step (the dominant
  high-frequency dynamics of a speed loop: the motor inertia), which ``"held"`` drops. The load
  position is extrapolated with the predicted motor speed (rigid-drive estimate); when the
  mechanics step divides the position cycle and starts on a position tick, the position loop only
  samples at step starts, where all measurements are the mechanics' own.

The bank is called through its public ``step(..., n_cycles=1)``; nothing of its internals is used.
"""
from __future__ import annotations

import numpy as np

__all__ = ["PREDICTORS", "SubstepPredictor"]

PREDICTORS = ("held", "inertia")


class SubstepPredictor:
    """Runs ``n_cycles`` bank cycles per mechanics step with a motor-inertia speed predictor.

    Parameters
    ----------
    bank : controller bank (``drive_names``, ``cycle``, ``pars[i].inertia``, ``pars[i].motor_per_load``,
        ``step``)
    n_cycles : int
        Current cycles per mechanics step.
    inertia : (n_drives,) array, optional
        Motor-side inertia per drive, kg m^2 (default: the bank's ``pars[i].inertia``).
    initial_load_torque : (n_drives,) array, optional
        Load-torque estimate for the first step (N m, motor side; e.g. the holding torques).
    """

    def __init__(self, bank, n_cycles: int, inertia=None, initial_load_torque=None):
        self.bank = bank
        self.n_cycles = int(n_cycles)
        n = len(bank.drive_names)
        pars = getattr(bank, "pars", ())
        if inertia is None:
            inertia = [p.inertia for p in pars]
        self.inertia = np.asarray(inertia, float).reshape(-1)
        if self.inertia.shape != (n,) or not np.all(self.inertia > 0):
            raise ValueError(f"substep predictor: expected {n} positive motor inertias, got {inertia!r}")
        mpl = [p.motor_per_load for p in pars] if pars else [1.0] * n
        self.inv_mpl = 1.0 / np.asarray(mpl, float)
        self.initial_load_torque = (np.zeros(n) if initial_load_torque is None
                                    else np.asarray(initial_load_torque, float).reshape(-1).copy())
        self.reset()

    def reset(self) -> None:
        self._prev_speed = None
        self._prev_torque = None
        self.load_torque = self.initial_load_torque.copy()

    def step(self, t: float, angle: np.ndarray, speed: np.ndarray, position: np.ndarray) -> np.ndarray:
        """Mean motor torque (N m) over the mechanics step starting at ``t`` (= k * cycle)."""
        bank = self.bank
        Tc = bank.cycle
        h = self.n_cycles * Tc
        J = self.inertia
        if self._prev_speed is not None:
            self.load_torque = self._prev_torque - J * (speed - self._prev_speed) / h
        m_load = self.load_torque
        dw_per_nm = Tc / J
        inv_mpl = self.inv_mpl
        a = np.array(angle, float)
        w = np.array(speed, float)
        p = np.array(position, float)
        acc = np.zeros_like(w)
        step = bank.step
        for m in range(self.n_cycles):
            tq = step(t + m * Tc, a, w, p, n_cycles=1)
            acc += tq
            w_next = w + (tq - m_load) * dw_per_nm
            dphi = 0.5 * (w + w_next) * Tc
            a = a + dphi
            p = p + dphi * inv_mpl
            w = w_next
        mean = acc / self.n_cycles
        self._prev_speed = np.array(speed, float)
        self._prev_torque = mean
        return mean
