"""One controller bank per machine: all drives stepped together once per current cycle.

Contract with the Exudyn coupling (:mod:`feeddrive.simulation.exudyn_coupling`)::

    bank = ControllerBank.from_machine(machine, setpoints, t_end=2.0)
    bank.drive_names        # tuple[str, ...] in machine file order
    bank.cycle              # s, the current cycle: step() is called at t = k * cycle, k = 0, 1, ...
    torque = bank.step(t, motor_angle, motor_speed, load_position, n_cycles=1)
    bank.log                # BankLog, preallocated arrays
    bank.reset()

One call of :meth:`ControllerBank.step` is one current cycle ``k``; integer counters schedule the
position loop (every ``T_p / T_c``-th call, first), the speed loop (every ``T_n / T_c``-th
call) and the current loop (every call), each as measure -> feedback -> output -> update, then
the log row is saved. Setpoints and feedforward are precomputed for every position tick up to
``t_end`` (held after it).

Follow-up at switch-on: a position-controlled drive whose loop closes on its motor encoder
(``position_feedback = "motor"``) takes, as an NC does, its measurement at the first position
tick as its position setpoint; the setpoints it is given are offsets from their first value from
there (:meth:`CascadeDrive.start_at`, :attr:`ControllerBank.setpoint_offsets`). On a machine at
rest its following error is then zero although its encoder reads the pose plus the static twist
of its drive train (screw and nut, gear mesh with the main-sub tension and the backlash), which
the setpoints (the pose, the exact feedforward's motor angles of the lumped model) do not know.
A drive with a direct measuring system takes its setpoints as they are: the machine is brought
to rest where that system reads the pose (:func:`feeddrive.mbs_models.equilibrium.bring_to_rest`).
The gantry groups compare the measured positions less these offsets (zero difference at rest).
``follow_up=False`` switches it off (every drive takes its setpoints as they are).

Measuring-function excitation (off by default): ``excitation={drive: DriveExcitation(...)}``
adds, as an NC's measuring function injects them, a torque-setpoint and / or a speed-setpoint
sequence (one value per speed cycle) and / or a position-setpoint sequence (one value per
position cycle) to a drive, and can switch its position controller off (speed control); each
sequence is zero after its end. Without it the bank runs the cascades alone.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Mapping, Sequence

import numpy as np

from .drive import DEFAULT_VOLTAGE_LIMIT_FACTOR, CascadeDrive, DrivePars
from .errors import ControlConfigError
from .feedforward import drive_setpoint_arrays
from .gantry import GantryGroup, GantryPars
from .mainsub import MainSubCoupling, MainSubPars
from .setpoints import AxisSetpoints

__all__ = ["ControllerBank", "BankLog", "DriveSetpoints", "DriveExcitation", "DRIVE_LOG_FIELDS"]

#: per-drive logged quantities (units: load m or rad; motor rad/s; A; N m; V)
DRIVE_LOG_FIELDS = ("position_setpoint", "position_actual", "control_deviation", "speed_setpoint",
                    "speed_actual", "current_setpoint", "current_actual", "torque", "voltage")


@dataclass(frozen=True)
class DriveSetpoints:
    """Setpoints of one drive at the position ticks ``j = 0, 1, ...`` (held after the last).

    ``position`` load units (m or rad), ``speed_ffw`` motor rad/s, ``current_ffw`` A (weighted,
    aligned). A sub drive uses only ``current_ffw``.
    """
    position: np.ndarray
    speed_ffw: np.ndarray
    current_ffw: np.ndarray


@dataclass(frozen=True, eq=False)
class DriveExcitation:
    """Additive excitation of one drive, as an NC's measuring function injects it.

    Parameters
    ----------
    torque : array_like, optional
        N m (motor side), one value per speed cycle ``j_n = 0, 1, ...``: added to the torque
        (current) setpoint after the current-setpoint filters, before the current limit and the
        speed loop's computation delay (so the main-sub equalisation sees it).
    speed : array_like, optional
        rad/s (motor side), one value per speed cycle: added to the speed setpoint before the
        speed-setpoint filter (a sub drive: in addition to its main's command).
    position : array_like, optional
        Load units (m or rad), one value per position cycle ``j = 0, 1, ...``: added to the
        position setpoint of a position-controlled drive.
    position_loop : bool
        False: the drive's position controller is off (speed control; the speed setpoint is the
        speed feedforward plus ``speed``), as for a speed-loop or plant measurement.

    Each sequence counts from t = 0 and is zero after its last value.
    """
    torque: np.ndarray | None = None
    speed: np.ndarray | None = None
    position: np.ndarray | None = None
    position_loop: bool = True

    def __post_init__(self):
        for key in ("torque", "speed", "position"):
            v = getattr(self, key)
            if v is None:
                continue
            a = np.asarray(v, dtype=float).ravel()
            if a.size == 0 or not np.all(np.isfinite(a)):
                raise ControlConfigError("excitation", key, "expected a non-empty finite array")
            object.__setattr__(self, key, a)
        if not isinstance(self.position_loop, (bool, np.bool_)):
            raise ControlConfigError("excitation", "position_loop", f"expected True or False, got {self.position_loop!r}")


def _at(a: list | None, j: int) -> float:
    return a[j] if a is not None and j < len(a) else 0.0


class _Record:
    """Read-only attribute access to a group of logged arrays."""

    def __init__(self, arrays: Mapping[str, np.ndarray]):
        self.__dict__.update(arrays)

    def __repr__(self):
        return f"{type(self).__name__}({', '.join(self.__dict__)})"


class BankLog:
    """Results of a bank, grouped per subsystem, in one preallocated buffer.

    Attributes (views on the filled rows, valid until the next ``step``):

    * ``t`` -- (n,) s
    * ``drive(name)`` / ``drives[name]`` -- fields of :data:`DRIVE_LOG_FIELDS`, (n,) each:
      ``position_setpoint`` and ``position_actual`` (load units, the drive's feedback system; the
      setpoint with the drive's follow-up offset, so their difference is the following error its
      own loop sees; a sub: its main's setpoint and its motor encoder), ``control_deviation``
      (setpoint minus the delayed measurement the controller used), ``speed_setpoint`` (after
      filter and main-sub correction) and ``speed_actual`` (motor, rad/s), ``current_setpoint``
      (applied) and ``current_actual`` (at the cycle start, A), ``torque`` (mean air-gap torque
      of the cycle, N m), ``voltage`` (applied, V)
    * ``gantry[name].sync_difference`` -- (n, n_synchronized) load units (updated per position cycle)
    * ``main_sub[name].torque_difference`` (weighted, N m) and ``.tension`` (N m)

    ``capacity`` rows; a row every ``decimation`` calls; rows beyond the capacity are dropped
    and ``truncated`` is set.
    """

    def __init__(self, drive_names, gantry: Sequence[GantryPars], main_sub: Sequence[MainSubPars],
                 capacity: int, decimation: int):
        self.drive_names = tuple(drive_names)
        self.capacity = int(capacity)
        self.decimation = int(decimation)
        self._gantry = tuple(gantry)
        self._main_sub = tuple(main_sub)
        n_cols = 1 + len(DRIVE_LOG_FIELDS) * len(self.drive_names) + sum(len(g.synchronized) for g in gantry) \
            + 2 * len(main_sub)
        self._buf = np.zeros((self.capacity, n_cols))
        self.rows = 0
        self.truncated = False

    def reset(self) -> None:
        self.rows = 0
        self.truncated = False

    @property
    def t(self) -> np.ndarray:
        return self._buf[:self.rows, 0]

    def drive(self, name: str) -> _Record:
        if name not in self.drive_names:
            raise KeyError(f"unknown drive {name!r}; drives are: {', '.join(self.drive_names)}")
        i = self.drive_names.index(name)
        nf = len(DRIVE_LOG_FIELDS)
        base = 1 + i * nf
        return _Record({k: self._buf[:self.rows, base + j] for j, k in enumerate(DRIVE_LOG_FIELDS)})

    @property
    def drives(self) -> dict[str, _Record]:
        return {n: self.drive(n) for n in self.drive_names}

    @property
    def gantry(self) -> dict[str, _Record]:
        col = 1 + len(DRIVE_LOG_FIELDS) * len(self.drive_names)
        out = {}
        for g in self._gantry:
            n = len(g.synchronized)
            out[g.name] = _Record({"sync_difference": self._buf[:self.rows, col:col + n],
                                   "synchronized": g.synchronized})
            col += n
        return out

    @property
    def main_sub(self) -> dict[str, _Record]:
        col = 1 + len(DRIVE_LOG_FIELDS) * len(self.drive_names) + sum(len(g.synchronized) for g in self._gantry)
        out = {}
        for p in self._main_sub:
            out[p.name] = _Record({"torque_difference": self._buf[:self.rows, col],
                                   "tension": self._buf[:self.rows, col + 1]})
            col += 2
        return out


class ControllerBank:
    """All drive controllers of a machine with their gantry and main-sub couplings.

    Parameters
    ----------
    drives : sequence of DrivePars
        In the order of the step() arrays; all with the same current, speed and position cycles.
    setpoints : mapping drive -> DriveSetpoints
        Per drive; a missing drive holds position 0 without feedforward.
    gantry, main_sub : sequences of GantryPars, MainSubPars
    t_end : float
        Planned duration, s: sizes the log (``t_end / (cycle * decimation) + 1`` rows).
    decimation : int
        Log a row every ``decimation`` calls (>= 1).
    initial_torque : mapping drive -> N m, optional
        Steady holding torque (air-gap torque) to start from: the machine's static solution
        (:attr:`feeddrive.mbs_models.machine_model.MachineModel.holding_torques`, or the closed form
        :func:`feeddrive.config.statics.holding_torques`), the weight of the vertical axis and in a
        main-sub pair the split by the weighting and the tension it starts with. A drive without
        one starts with its pair's tension share alone (main +, sub -; no load), others with 0.
    excitation : mapping drive -> DriveExcitation, optional
        Measuring-function excitation (see :class:`DriveExcitation`); None: none.
    follow_up : bool
        The drives on motor encoders follow up at the first position tick (module docstring);
        False: every drive takes its setpoints as they are (e.g. to identify a loop from a
        setpoint impulse at the first tick).
    """

    def __init__(self, drives: Sequence[DrivePars], setpoints: Mapping[str, DriveSetpoints] | None = None,
                 gantry: Sequence[GantryPars] = (), main_sub: Sequence[MainSubPars] = (), *,
                 t_end: float = 1.0, decimation: int = 1, initial_torque: Mapping[str, float] | None = None,
                 excitation: Mapping[str, DriveExcitation] | None = None, follow_up: bool = True):
        drives = tuple(drives)
        if not drives:
            raise ControlConfigError("bank", "drives", "expected at least one drive")
        self.drive_names = tuple(d.name for d in drives)
        if len(set(self.drive_names)) != len(drives):
            raise ControlConfigError("bank", "drives", f"duplicate drive names in {self.drive_names}")
        d0 = drives[0]
        for d in drives[1:]:
            for loop in ("current", "speed", "position"):
                if getattr(d, loop).cycle != getattr(d0, loop).cycle:
                    raise ControlConfigError(d.owner, f"{loop}.cycle", f"expected the bank's {getattr(d0, loop).cycle!r} s "
                                                                      f"(of drive {d0.name!r}), got {getattr(d, loop).cycle!r}")
        self.pars = drives
        self.cycle = d0.current.cycle
        self.speed_ratio = d0.speed_ratio
        self.position_ratio = d0.position_ratio
        names = self.drive_names
        setpoints = dict(setpoints or {})
        for n in setpoints:
            if n not in names:
                raise ControlConfigError(f"drive {n!r}", "setpoints", f"unknown drive; drives are: {', '.join(names)}")
        if isinstance(decimation, bool) or int(decimation) != decimation or decimation < 1:
            raise ControlConfigError("bank", "decimation", f"expected a whole number >= 1, got {decimation!r}")
        if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 0):
            raise ControlConfigError("bank", "t_end", f"expected > 0, got {t_end!r}")
        self.t_end = float(t_end)
        self.initial_torque = dict(initial_torque or {})
        for n in self.initial_torque:
            if n not in names:
                raise ControlConfigError(f"drive {n!r}", "initial_torque", f"unknown drive; drives are: {', '.join(names)}")

        # couplings ------------------------------------------------------------------------
        self.main_sub_pars = tuple(main_sub)
        self.couplings = []
        subs = {}
        for p in self.main_sub_pars:
            for role in ("main", "sub"):
                if getattr(p, role) not in names:
                    raise ControlConfigError(p.owner, role, f"unknown drive {getattr(p, role)!r}; drives are: {', '.join(names)}")
            if p.T_s != d0.speed.cycle:
                raise ControlConfigError(p.owner, "T_s", f"expected the speed cycle {d0.speed.cycle!r} s, got {p.T_s!r}")
            im, isub = names.index(p.main), names.index(p.sub)
            if drives[isub].position_control:
                raise ControlConfigError(drives[isub].owner, "position_control", f"a sub of {p.owner} must be speed-controlled only")
            if not drives[im].position_control:
                raise ControlConfigError(drives[im].owner, "position_control", f"the main of {p.owner} must be position-controlled")
            subs[isub] = im
            self.couplings.append((MainSubCoupling(p), im, isub))
        for i, d in enumerate(drives):
            if not d.position_control and i not in subs:
                raise ControlConfigError(d.owner, "position_control", "False, but the drive is no sub of a main-sub pair")
        self.gantry_pars = tuple(gantry)
        self.gantry_groups = [GantryGroup(g, names) for g in self.gantry_pars]

        # drives and setpoints -------------------------------------------------------------
        self.drives = [CascadeDrive(p) for p in drives]
        self._pos = [i for i, d in enumerate(drives) if d.position_control]
        self._subs = sorted(subs.items())
        self._direct = [d.position_feedback == "direct" for d in drives]
        if not isinstance(follow_up, (bool, np.bool_)):
            raise ControlConfigError("bank", "follow_up", f"expected True or False, got {follow_up!r}")
        self._follow = [bool(follow_up) and d.position_control and not direct
                        for d, direct in zip(drives, self._direct)]
        self._inv_mpl = [1.0 / d.motor_per_load for d in drives]
        n_ticks = int(math.ceil(self.t_end / d0.position.cycle)) + 2
        zeros = np.zeros(n_ticks)
        self._sp = []
        for n in names:
            s = setpoints.get(n, DriveSetpoints(zeros, zeros, zeros))
            arrs = []
            for key in ("position", "speed_ffw", "current_ffw"):
                a = np.asarray(getattr(s, key), dtype=float).ravel()
                if a.size == 0 or not np.all(np.isfinite(a)):
                    raise ControlConfigError(f"drive {n!r}", f"setpoints.{key}", "expected a non-empty finite array")
                arrs.append(a.tolist())
            self._sp.append(arrs)
        # measuring-function excitation -------------------------------------------------------
        self.excitation = dict(excitation or {})
        self._exc = None
        if self.excitation:
            for n, e in self.excitation.items():
                if n not in names:
                    raise ControlConfigError(f"drive {n!r}", "excitation", f"unknown drive; drives are: {', '.join(names)}")
                if not isinstance(e, DriveExcitation):
                    raise ControlConfigError(f"drive {n!r}", "excitation", f"expected a DriveExcitation, got {type(e).__name__}")
                if e.position is not None and not drives[names.index(n)].position_control:
                    raise ControlConfigError(f"drive {n!r}", "excitation.position",
                                             "a speed-controlled sub has no position setpoint")
            lst = (lambda a: None if a is None else a.tolist())
            self._exc = [(lst(e.torque), lst(e.speed), lst(e.position), bool(e.position_loop)) if e is not None
                         else (None, None, None, True)
                         for e in (self.excitation.get(n) for n in names)]
        self.log = BankLog(names, self.gantry_pars, self.main_sub_pars,
                           int(math.floor(self.t_end / (self.cycle * decimation) + 1e-9)) + 1, decimation)
        self.reset()

    # -- construction from a machine -------------------------------------------------------
    @classmethod
    def from_machine(cls, machine, setpoints: AxisSetpoints | Iterable[AxisSetpoints] | None = None, *,
                     t_end: float = 1.0, decimation: int = 1, sync_check: bool = True,
                     voltage_limit_factor: float = DEFAULT_VOLTAGE_LIMIT_FACTOR,
                     initial_torque: Mapping[str, float] | None = None,
                     drive_overrides: Mapping[str, Mapping] | None = None,
                     excitation: Mapping[str, DriveExcitation] | None = None,
                     follow_up: bool = True) -> "ControllerBank":
        """The bank of ``machine``: its drives in file order, its gantry groups and main-sub pairs.

        Parameters
        ----------
        setpoints : AxisSetpoints or iterable of them (at most one per axis)
            An axis without one holds position 0 without feedforward.
        sync_check : bool
            False: log the gantry synchronism differences without tripping.
        voltage_limit_factor : float
            ``u_max = factor * dc_link_voltage`` (see :mod:`feeddrive.control.drive`).
        drive_overrides : mapping drive -> mapping of DrivePars fields, optional
            E.g. ``{"Y1": {"K_pn": 5.0}}`` for studies.
        excitation : mapping drive -> DriveExcitation, optional
            Measuring-function excitation (see :class:`DriveExcitation`).
        follow_up : bool
            See :class:`ControllerBank`.
        """
        if isinstance(setpoints, AxisSetpoints):
            setpoints = [setpoints]
        by_axis: dict[str, AxisSetpoints] = {}
        for s in setpoints or ():
            if not isinstance(s, AxisSetpoints):
                raise ControlConfigError("bank", "setpoints", f"expected AxisSetpoints, got {type(s).__name__}")
            if s.axis in by_axis:
                raise ControlConfigError("bank", "setpoints", f"axis {s.axis!r} given twice")
            by_axis[s.axis] = s
        overrides = dict(drive_overrides or {})
        for n in overrides:
            if n not in machine.drives:
                raise ControlConfigError(f"drive {n!r}", "drive_overrides", f"unknown drive; drives are: {', '.join(machine.drives)}")
        pars = {n: DrivePars.from_machine(machine, n, voltage_limit_factor=voltage_limit_factor, **overrides.get(n, {}))
                for n in machine.drives}
        Tp = machine.sampling.position_cycle
        t_pos = Tp * np.arange(int(math.ceil(t_end / Tp)) + 2)
        sp = {}
        for axis in ("Y", "A"):
            if machine.axis_drives(axis):
                for n, (x, w, i) in drive_setpoint_arrays(machine, pars, by_axis.get(axis), axis, t_pos).items():
                    sp[n] = DriveSetpoints(x, w, i)
        gantry = [GantryPars.from_machine(machine, g, enabled=sync_check) for g in machine.gantry]
        main_sub = [MainSubPars.from_machine(machine, p) for p in machine.main_sub]
        return cls(tuple(pars.values()), sp, gantry, main_sub, t_end=t_end, decimation=decimation,
                   initial_torque=initial_torque, excitation=excitation, follow_up=follow_up)

    # -- running ---------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the initial state (time 0, log emptied), every drive holding its initial torque.

        A main-sub pair starts with its tension at :attr:`MainSubPars.initial_tension` (established:
        ``M_p``, ramped: 0); a drive's initial torque includes its pair's tension (main +, sub -),
        its speed integrator holds the rest. At the first position tick each drive's position
        measurement buffer is filled with its first measurement (:meth:`CascadeDrive.start_at`):
        the machine was at rest there before, so a machine resting at any pose starts without a
        transient; a motor-feedback drive also follows up there (module docstring), the offsets
        are taken again after every reset.
        """
        tension = [0.0] * len(self.drives)
        for c, im, isub in self.couplings:
            c.reset()
            tension[im] += c.tension
            tension[isub] -= c.tension
        for n, d, tq in zip(self.drive_names, self.drives, tension):
            d.reset(torque=self.initial_torque.get(n, tq), tension=tq)
        for g in self.gantry_groups:
            g.reset()
        self.log.reset()
        self._k = 0
        self._x_meas = [0.0] * len(self.drives)
        self._x_act = [0.0] * len(self.drives)

    @property
    def torques(self) -> np.ndarray:
        """Motor air-gap torque per drive (N m, drive order): of the last current cycle; after
        :meth:`reset` the initial torques."""
        return np.array([d.torque for d in self.drives])

    @property
    def setpoint_offsets(self) -> dict[str, float]:
        """Follow-up offset per drive (load units, m or rad; drive order): a motor-feedback
        position-controlled drive's measurement at the first position tick minus its first
        position setpoint, 0 for the others (module docstring); 0 before the first step."""
        return {n: d.x_offset for n, d in zip(self.drive_names, self.drives)}

    @property
    def n_calls(self) -> int:
        """Current cycles stepped so far."""
        return self._k

    def step(self, t: float, motor_angle, motor_speed, load_position, n_cycles: int = 1) -> np.ndarray:
        """Advance all controllers by ``n_cycles`` current cycles.

        Parameters
        ----------
        t : float
            ``k * cycle`` of this call, s (checked against the internal counter).
        motor_angle, motor_speed : (n_drives,) arrays
            Motor encoders, rad and rad/s (motor side).
        load_position : (n_drives,) array
            Direct measuring system per drive, m (Y) or rad (A), load side.
        n_cycles : int
            Current cycles to run with the mechanics held: the motor speed is held, the motor
            angle and the load position are extrapolated linearly with it (load rate
            ``speed / motor_per_load``, the rigid-drive estimate).

        Returns
        -------
        (n_drives,) ndarray
            Motor air-gap torque, N m: the mean over the ``n_cycles`` cycles.
        """
        k = self._k
        Tc = self.cycle
        if abs(t - k * Tc) > 0.25 * Tc:
            raise ValueError(f"bank.step: t = {t!r} s, but call {k} expects t = k * cycle = {k * Tc!r} s")
        ang = motor_angle.tolist() if isinstance(motor_angle, np.ndarray) else list(motor_angle)
        spd = motor_speed.tolist() if isinstance(motor_speed, np.ndarray) else list(motor_speed)
        pos = load_position.tolist() if isinstance(load_position, np.ndarray) else list(load_position)
        n = len(self.drives)
        if len(ang) != n or len(spd) != n or len(pos) != n:
            raise ValueError(f"bank.step: expected {n} values per input (drives {', '.join(self.drive_names)}), "
                             f"got {len(ang)}, {len(spd)}, {len(pos)}")
        if n_cycles == 1:
            return np.array(self._cycle(t, ang, spd, pos))
        if isinstance(n_cycles, bool) or int(n_cycles) != n_cycles or n_cycles < 1:
            raise ValueError(f"bank.step: n_cycles: expected a whole number >= 1, got {n_cycles!r}")
        acc = [0.0] * n
        inv_mpl = self._inv_mpl
        for m in range(int(n_cycles)):
            dt = m * Tc
            a_m = [a + w * dt for a, w in zip(ang, spd)]
            p_m = [p + w * im * dt for p, w, im in zip(pos, spd, inv_mpl)]
            tq = self._cycle(t + dt, a_m, spd, p_m)
            acc = [s + q for s, q in zip(acc, tq)]
        return np.array(acc) / n_cycles

    def _cycle(self, t: float, ang: list, spd: list, pos: list) -> list:
        """One current cycle (the scheduling of the module docstring)."""
        k = self._k
        drives = self.drives
        x_meas = self._x_meas
        x_act = self._x_act
        exc = self._exc
        if k % self.position_ratio == 0:
            j = k // self.position_ratio
            direct, inv_mpl = self._direct, self._inv_mpl
            for i in self._pos:
                sp = self._sp[i]
                xs = sp[0]
                jj = j if j < len(xs) else len(xs) - 1
                x = pos[i] if direct[i] else ang[i] * inv_mpl[i]
                x_act[i] = x
                if k == 0:  # at rest before: the measurement buffer holds x; motor feedback follows up
                    drives[i].start_at(x, xs[0] if self._follow[i] else None)
                if exc is None:
                    x_meas[i] = drives[i].position_tick(x, xs[jj], sp[1][jj], sp[2][jj])
                else:
                    e = exc[i]
                    x_meas[i] = drives[i].position_tick(x, xs[jj] + _at(e[2], j), sp[1][jj], sp[2][jj], e[3])
            for i, im in self._subs:
                ci = self._sp[i][2]
                main, sub = drives[im], drives[i]
                sub.feed_speed(main.w_cmd, ci[j if j < len(ci) else len(ci) - 1])
                sub.x_set = main.x_set
                x_act[i] = x_meas[i] = ang[i] * inv_mpl[i]
            if self.gantry_groups:  # in the setpoint frame: less the follow-up offsets
                x_sync = [x - d.x_offset for x, d in zip(x_meas, drives)]
                for g in self.gantry_groups:
                    g.check(t, x_sync)
        if k % self.speed_ratio == 0:
            corr = [0.0] * len(drives)
            tens = [0.0] * len(drives)
            for c, im, isub in self.couplings:
                dm, ds = drives[im], drives[isub]
                c.speed_tick(dm.i_cmd * dm.pars.k_T, ds.i_cmd * ds.pars.k_T)
                corr[im] -= c.dn
                corr[isub] += c.dn
                tens[im] += c.tension
                tens[isub] -= c.tension
            if exc is None:
                for i, d in enumerate(drives):
                    d.speed_tick(spd[i], corr[i], tens[i])
            else:
                jn = k // self.speed_ratio
                for i, d in enumerate(drives):
                    e = exc[i]
                    d.speed_tick(spd[i], corr[i], tens[i], _at(e[1], jn), _at(e[0], jn))
        log = self.log
        if k % log.decimation == 0:
            row = [t]
            for i, d in enumerate(drives):
                i_act = d.circuit.i
                tq = d.current_tick(spd[i])
                row += (d.x_set, x_act[i], d.x_set - x_meas[i], d.w_ref, spd[i], d.i_set, i_act, tq, d.u)
            for g in self.gantry_groups:
                row += g.difference
            for c, _, _ in self.couplings:
                row += (c.difference, c.tension)
            r = log.rows
            if r < log.capacity:
                log._buf[r] = row
                log.rows = r + 1
            else:
                log.truncated = True
            torques = [d.torque for d in drives]
        else:
            torques = [d.current_tick(w) for d, w in zip(drives, spd)]
        self._k = k + 1
        return torques
