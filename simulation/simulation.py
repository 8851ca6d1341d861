"""The entry point: a machine at a pose, a model kind and an engine; moves on it.

>>> import feeddrive as fd
>>> sim = fd.Simulation(fd.load_machine("reference"), pose=fd.Pose(y=0.0, a_deg=0.0),
...                     model="rigid", engine="exudyn")              # doctest: +SKIP
>>> res = sim.move(y=(0.0, 0.01), a_deg=(0.0, 3.0), feedforward="poly_exact")  # doctest: +SKIP
>>> t, e = res.following_error("Y")                                   # doctest: +SKIP

The machine model is built once, at rest at the pose (static equilibrium, the measuring systems
reading the pose), and reused by every move (a run leaves it as it was). A move plans the
trajectories (:func:`~.moves.plan_moves`), builds the controller bank with its setpoints
(holding torques as the starting torques, the log as long as the run), runs it through the
engine and returns a :class:`MoveResult`. For a bank of your own use :func:`simulate`.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ..config.pose import Pose
from .engines import DEFAULT_ENGINE, check_engine, engine_options, run_engine
from .move_result import MoveResult, TimeSignal
from .moves import DEFAULT_T_PRE, MovePlan, MoveVariant, checked_number, checked_pair, plan_moves, simulate_move, variant_of
from .result import SimulationResult

__all__ = ["MODELS", "Simulation", "MoveResult", "TimeSignal", "simulate", "check_model"]

#: Model kinds: rigid bodies, or Craig-Bampton (floating-frame modal) slide and bridge.
MODELS = ("rigid", "flexible")


def check_model(model: str) -> str:
    """``model`` if it names a model kind (:data:`MODELS`), else ValueError."""
    if model not in MODELS:
        raise ValueError(f"model: expected one of {', '.join(MODELS)}, got {model!r}")
    return model


def simulate(machine_model, bank, t_end: float | None = None, engine: str = DEFAULT_ENGINE, *,
             t_stop: float | None = None, **options) -> SimulationResult:
    """Run your own controller bank on a machine model (the low level of :class:`Simulation`).

    Parameters
    ----------
    machine_model : feeddrive.mbs_models.machine_model.MachineModel
        At rest at its pose (:func:`feeddrive.mbs_models.assembly.build_machine`).
    bank : feeddrive.control.ControllerBank
        Controllers of the model's drives; its log must cover ``t_end``
        (``ControllerBank.from_machine(machine, setpoints, t_end=...)``).
    t_end : float
        Simulated time, s.
    engine : str
        :data:`feeddrive.simulation.engines.ENGINES`.
    t_stop : float, optional
        Deprecated name of ``t_end``.
    **options
        Engine options (:func:`feeddrive.simulation.engines.engine_options`).
    """
    if t_stop is not None:
        import warnings

        if t_end is not None:
            raise TypeError("simulate: give t_end only (t_stop is its deprecated name)")
        warnings.warn("simulate(t_stop=...) is deprecated: the simulated time is t_end", DeprecationWarning,
                      stacklevel=2)
        t_end = t_stop
    if t_end is None:
        raise TypeError("simulate: missing the simulated time t_end (s)")
    return run_engine(engine, machine_model, bank, t_end, **options)



def log_bytes_per_cycle(machine) -> float:
    """Bytes of the controller bank's log per current cycle (one row of float64)."""
    from ..control.bank import DRIVE_LOG_FIELDS

    cols = 1 + len(DRIVE_LOG_FIELDS) * len(machine.drives) + sum(len(g.synchronized) for g in machine.gantry.values()) \
        + 2 * len(machine.main_sub)
    return 8.0 * cols


#: signals of a move result per output sample (an upper bound: every drive's and axis' signals), float64
_SIGNAL_BYTES_PER_SAMPLE = 8.0 * 256


def check_move_work(machine, t_end: float, sample_time: float, *, force: bool = False) -> None:
    """Refuse a move of ``t_end`` simulated seconds sampled every ``sample_time`` s beyond the work
    limits of the command line (controller cycles; memory of the controller log and of the result's
    signals), before any work (:func:`feeddrive._util.work_limits.check_work`; ``force``: a
    warning instead)."""
    from .._util.work_limits import WorkEstimate, WorkLimitError, check_work

    cycle = float(machine.sampling.current_cycle)
    cycles = t_end / cycle
    memory = cycles * log_bytes_per_cycle(machine) + (t_end / sample_time) * _SIGNAL_BYTES_PER_SAMPLE
    est = WorkEstimate(f"a move of {t_end:.4g} s (t_pre, t_T, t_settle) at the {cycle * 1e6:g} us current cycle, "
                       f"sampled every {sample_time:g} s (sample_time)", cycles, "samples", memory_bytes=memory)
    try:
        check_work([est], force=force)
    except WorkLimitError as exc:   # the Python API's word for --force
        raise WorkLimitError(str(exc).replace("(--force runs it anyway)", "(force=True runs it anyway)")) from None


class Simulation:
    """A machine at a pose, ready to move.

    Parameters
    ----------
    machine : feeddrive.Machine, str or path-like
        The machine, a machine file or the name of a shipped machine (``"reference"``).
    pose : Pose, optional
        Where the machine rests before a move (default: Y = 0, A = 0).
    model : {"rigid", "flexible"}
        Rigid bodies, or Craig-Bampton slide and bridge (modal models built or taken from the
        cache).
    engine : {"exudyn", "lti"}
        How the mechanics are run (:mod:`feeddrive.simulation.engines`).
    backlash : bool
        Gear dead band per mesh.
    modal_models : mapping, optional
        ``{"slide": ..., "bridge": ...}`` modal models to use instead of building them.
    **options
        Options of the engine for every run (e.g. ``solver="fast"`` for ``exudyn``).
    """

    def __init__(self, machine, pose: Pose | None = None, *, model: str = "rigid", engine: str = DEFAULT_ENGINE,
                 backlash: bool = True, modal_models: Mapping | None = None, **options: Any):
        from ..config.machine import Machine
        from ..config.reader import load_machine

        self.machine = machine if isinstance(machine, Machine) else load_machine(machine)
        if pose is None:
            pose = Pose()
        if not isinstance(pose, Pose):
            raise ValueError(f"pose: expected a feeddrive.Pose, got {type(pose).__name__}")
        self.pose = pose
        self.model = check_model(model)
        self.engine = check_engine(engine)
        unknown = sorted(set(options) - set(engine_options(self.engine)))
        if unknown:
            raise ValueError(f"engine {self.engine!r}: unknown option(s) {', '.join(unknown)}; "
                             f"it takes: {', '.join(engine_options(self.engine))}")
        self.engine_options = dict(options)
        self.backlash = bool(backlash)
        self._modal_models = modal_models
        self._machine_model = None

    def __repr__(self) -> str:
        return (f"Simulation({self.machine.name!r}, pose={self.pose.label()!r}, model={self.model!r}, "
                f"engine={self.engine!r})")

    @property
    def machine_model(self):
        """The machine model at rest at :attr:`pose` (built on first use)."""
        if self._machine_model is None:
            from ..mbs_models.assembly import build_machine

            self._machine_model = build_machine(self.machine, self.pose, model=self.model,
                                                backlash=self.backlash, modal_models=self._modal_models)
        return self._machine_model

    def plan(self, y=None, a_deg=None, *, t_T: float | None = None, t_pre: float = DEFAULT_T_PRE) -> MovePlan:
        """The planned move (common transition time, limit ratios) from the pose.

        ``y``: end (m) or ``(start, end)``; ``a_deg``: end (deg) or ``(start, end)``; a start must
        be the pose's; an axis left out stands still.
        """
        y_move = self._axis_move("y", y, self.pose.y)
        a_move_deg = self._axis_move("a_deg", a_deg, self.pose.a_deg)
        # in radians from the model's own pose angle: the move starts exactly there
        a_move = (self.pose.a, self.pose.a + math.radians(a_move_deg[1] - a_move_deg[0]))
        return plan_moves(self.machine, y_move, a_move, t_T=t_T, t_pre=t_pre)

    def _axis_move(self, name: str, value, start: float) -> tuple[float, float]:
        if value is None:
            return (start, start)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return checked_pair(name, (start, value))
        pair = checked_pair(name, value)
        if abs(pair[0] - start) > 1e-12 * max(1.0, abs(start)):
            raise ValueError(f"{name}: the move starts at {pair[0]:g}, but the simulation rests at "
                             f"{self.pose.label()}: start the move at the pose, or give only its end")
        return (start, pair[1])

    def hold(self, duration: float) -> SimulationResult:
        """The machine resting at the pose for ``duration`` s, its controllers holding it.

        The controller bank holds the pose (position setpoints only, no feedforward) and starts,
        as before a move, from the holding torques of the machine model's static equilibrium (the
        main-sub tension established unless a pair's ``tension_start`` is ``"ramp"``); runs it
        through the engine and returns the engine's result (signals as
        :func:`simulate`). On a machine at rest nothing moves: the linear scales keep reading
        the pose's Y and the bridge encoders its A.
        """
        from ..control import AxisSetpoints, ControllerBank

        duration = checked_number("duration", duration, positive=True)
        m, model = self.machine, self.machine_model
        hold = [AxisSetpoints(ax, position=x, feedforward="none")
                for ax, x in (("Y", self.pose.y), ("A", self.pose.a)) if m.axis_drives(ax)]
        bank = ControllerBank.from_machine(m, hold, t_end=duration + 2 * m.sampling.position_cycle,
                                           initial_torque=dict(zip(model.drives,
                                                                   (float(v) for v in model.holding_torques))))
        return run_engine(self.engine, model, bank, duration, **self.engine_options)

    def move(self, y=None, a_deg=None, feedforward: str | MoveVariant = "poly_exact", *,
             t_T: float | None = None, t_settle: float = 0.3, t_pre: float = DEFAULT_T_PRE,
             sample_time: float = 2.5e-4, force: bool = False, error_estimate=None) -> "MoveResult":
        """Simulate one rest-to-rest move from the pose.

        Parameters
        ----------
        y : float or (float, float), optional
            Y end, m, or (start, end) with start = the pose's Y; None: Y stands still.
        a_deg : float or (float, float), optional
            A end, deg, or (start, end); None: A stands still.
        feedforward : str or MoveVariant
            A name of :data:`feeddrive.simulation.moves.FEEDFORWARD_VARIANTS` (the names
            ``feeddrive move --feedforwards`` takes).
        t_T : float, optional
            Transition time, s (default: the shortest polynomial move within the limits).
        t_settle : float
            Simulated time after the end of the move, s.
        t_pre : float
            Rest before the move, s (the machine rests in its equilibrium, the main-sub tension
            established; default :data:`~feeddrive.simulation.moves.DEFAULT_T_PRE`).
        sample_time : float
            Sample time of the result's signals, s (> 0).
        force : bool
            Run a move beyond the work limits of the command line
            (:mod:`feeddrive._util.work_limits`: controller cycles, memory of the log and the
            signals) with a warning instead of refusing it (``WorkLimitError``) before it starts.
        error_estimate : {"off", "mark", "refine", "refuse"} or ErrorEstimate or None
            The fast engine's own error estimate of the figures (:mod:`.moves.estimate`: the move
            again at twice the plant substeps; :meth:`MoveResult.metrics` then carries its
            columns); None: ``"mark"`` on the fast engine, ``"off"`` on the others.
        """
        variant = variant_of(feedforward)
        t_settle = checked_number("t_settle", t_settle, positive=True)
        sample_time = checked_number("sample_time", sample_time, positive=True)
        plan = self.plan(y, a_deg, t_T=t_T, t_pre=t_pre)
        check_move_work(self.machine, plan.t_S + plan.t_T + t_settle, sample_time, force=force)
        moving = tuple(ax for ax, (s, e) in plan.moves("joint").items() if s != e)
        scenario = {("Y", "A"): "joint", ("Y",): "y_only", ("A",): "a_only"}[moving]
        run = simulate_move(self.machine, self.machine_model, plan, scenario, variant, t_settle=t_settle,
                            sample_time=sample_time, engine=self.engine, simulation=self.engine_options,
                            error_estimate=error_estimate)
        return MoveResult(run=run, plan=plan, machine=self.machine, pose=self.pose, model=self.model)
