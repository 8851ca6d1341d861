"""Feedforward study: a joint Y/A rest-to-rest move with the flatness-based exact feedforward.

For a machine's lumped model (docs/lumped_model.md) and drive limits, the study plans a joint
polynomial move (paper eq. 8, r = 4) of ``y`` and ``phi_L``, finds the shortest common transition
time within the velocity, acceleration, motor-speed and torque limits
(:func:`feeddrive.flatness.transition.optimal_transition_time`), computes the exact feedforward
torques and motor angles (paper eq. 7), and checks them by a forward simulation of the nonlinear
lumped model. It writes ``feedforward.csv`` (curves), ``feedforward.json`` (figures) and
``feedforward.png`` into the output folder, each atomically.

The lumped model of a machine is its design model (:meth:`feeddrive.Machine.lumped`: derived from
the detailed data, ``[lumped]`` overrides applied, ``c_N`` in the middle of the move's Y travel);
the figures name its source and every override (``design_model``).

Where the Coulomb friction of a load breaks away (its bristle reaches the pre-sliding range and
the contact slides) the force's rate jumps from ``sigma_0 v`` to 0: the feedforward torque jumps
there and, behind a damped coupling, a transient of the coupling's time constant ``d / c`` (about
50 us) follows. A torque sampled on the move's grid cannot carry either; the forward check
therefore runs on the move's grid refined there (a sample :data:`BREAK_MARGIN` before and one
after the break-away, steps of ``0.05 d / c`` over ``20 d / c``), the torques between the samples
interpolated by quintic splines that break at the break-aways. No sample lies on a break-away
itself: there the stick force equals ``F_c`` only to rounding (the plan's and the feedforward's
bristle, integrated over the samples, differ by some 1e-11 of ``F_c``), so whether the
feedforward's sample there carries the torque before or after the jump is a matter of rounding,
and a spline piece that starts on the torque before the jump smears it over the next step (an
impulse of some 1e-5 N m s, a lasting speed error of the undamped rigid-body motion). The
integration holds the mechanical states to 1e-12 (relative and absolute, rad and m) and the two
bristle deflections to :data:`BRISTLE_ATOL_SHARE` of their pre-sliding ranges: a tighter bound
there takes several times the steps without a smaller tracking error
(``bench/bench_flatness.py forward-check``).
"""
from __future__ import annotations

import io
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .._util.atomicio import atomic_save_figure, atomic_write_json, atomic_write_text
from .._util.output_folder import output_writer
from ..flatness import YAModel
from ..flatness.transition import AxisLimits, TransitionResult, joint_move, optimal_transition_time

__all__ = ["FeedforwardStudyResult", "run_feedforward_study", "CSV_COLUMNS", "BRISTLE_ATOL_SHARE", "BREAK_MARGIN"]

#: The forward check's absolute tolerance of a bristle deflection, a share of its pre-sliding
#: range (5 um and 10 urad on the reference machine: 1e-10 m and 2e-10 rad).
BRISTLE_ATOL_SHARE = 2e-5

#: The forward check's samples either side of a friction break-away, s: the stick force there is
#: ``F_c`` less or more its rate times this (about 1e-7 of ``F_c`` on the machines and moves of
#: ``bench/bench_flatness.py forward-check``), far beyond the feedforward's rounding of it.
BREAK_MARGIN = 1e-9

#: Columns of ``feedforward.csv`` and their units.
CSV_COLUMNS = {
    "t": "s", "y": "m", "dy": "m/s", "ddy": "m/s^2", "phi_L": "rad", "dphi_L": "rad/s",
    "ddphi_L": "rad/s^2", "M_Y": "N m", "M_A": "N m", "phi_Y": "rad", "dphi_Y": "rad/s",
    "phi_A": "rad", "dphi_A": "rad/s", "screw_deflection": "m", "gear_twist": "rad",
}


@dataclass(frozen=True)
class FeedforwardStudyResult:
    """Result of :func:`run_feedforward_study`.

    Attributes
    ----------
    machine_name : str
    t : (N,) ndarray
        Time, s (the move runs from ``t_S`` to ``t_S + t_T``).
    Y, PHI : (5, N) ndarrays
        Planned ``y`` (m) and ``phi_L`` (rad) with derivatives 0..4.
    feedforward : dict of ndarrays
        :meth:`YAModel.feedforward` output.
    transition : TransitionResult
        Optimised transition time and binding constraint.
    limits : dict
        ``{"Y": AxisLimits, "A": AxisLimits}``.
    t_S : float
        Start of the move, s.
    tracking : dict
        Forward-simulation check: max ``|y_sim - y|`` (m) and ``|phi_L,sim - phi_L|`` (rad);
        empty if not simulated.
    files : dict
        Paths of the written files by kind (``"csv"``, ``"json"``, ``"png"``).
    design_model : dict
        Where the lumped model came from: ``source`` (a sentence) and ``overrides`` (key ->
        ``{"value", "derived"}``, the machine file's ``[lumped]`` keys).
    """

    machine_name: str
    t: np.ndarray
    Y: np.ndarray
    PHI: np.ndarray
    feedforward: dict
    transition: TransitionResult
    limits: dict
    t_S: float
    tracking: dict = field(default_factory=dict)
    files: dict = field(default_factory=dict)
    design_model: dict = field(default_factory=dict)

    @property
    def t_T(self) -> float:
        """Optimised transition time, s."""
        return self.transition.t_T

    def summary(self) -> dict:
        """JSON-ready: the move, the transition time and what binds it, the peak and holding
        torques (N m), the forward check's tracking error and the design model's source (the
        content of ``feedforward.json``)."""
        ff = self.feedforward
        return {
            "machine": self.machine_name, "t_T": self.t_T, "binding": self.transition.binding,
            "kinematic_bound": self.transition.kinematic_bound, "ratios": dict(self.transition.ratios),
            "y_move": [float(self.Y[0, 0]), float(self.Y[0, -1])],
            "phi_move_deg": [math.degrees(self.PHI[0, 0]), math.degrees(self.PHI[0, -1])],
            "peak_M_Y": float(np.max(np.abs(ff["M_Y"]))), "peak_M_A": float(np.max(np.abs(ff["M_A"]))),
            "hold_M_Y": float(ff["M_Y"][0]), "hold_M_A": float(ff["M_A"][0]),
            "tracking": dict(self.tracking), "design_model": dict(self.design_model),
        }

    def figures(self) -> dict:
        """Deprecated name of :meth:`summary`."""
        import warnings

        warnings.warn("FeedforwardStudyResult.figures() is deprecated: use summary()", DeprecationWarning,
                      stacklevel=2)
        return self.summary()

    def __str__(self) -> str:
        ff = self.feedforward
        text = (f"{self.machine_name}: y {self.Y[0, 0]:g}->{self.Y[0, -1]:g} m, "
                f"A {math.degrees(self.PHI[0, 0]):g}->{math.degrees(self.PHI[0, -1]):g} deg in "
                f"t_T = {self.t_T:.4f} s (binding {self.transition.binding}); peak |M_Y| "
                f"{np.max(np.abs(ff['M_Y'])):.1f}/{self.limits['Y'].torque:g} N m, peak |M_A| "
                f"{np.max(np.abs(ff['M_A'])):.1f}/{self.limits['A'].torque:g} N m")
        if self.tracking:
            text += (f"; simulated tracking error {self.tracking['y']:.1e} m, "
                     f"{self.tracking['phi_L']:.1e} rad")
        if self.design_model:
            text += f"; design model {self.design_model['source']}"
        return text

    def plot(self, ax=None):
        """Positions, torques and motor speeds of both axes over time, with the limits dashed.

        Parameters
        ----------
        ax : (3, 2) matplotlib Axes, optional
            Rows position, torque, motor speed; columns Y, A. None: a new pyplot figure.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from .._util.atomicio import new_figure

        ff, t = self.feedforward, self.t
        if ax is None:
            axes = new_figure(False, figsize=(10, 7.5), layout="constrained").subplots(3, 2, sharex=True)
        else:
            axes = np.asarray(ax, dtype=object)
            if axes.size != 6:
                raise ValueError(f"ax: expected six axes (3 rows x Y, A), got {axes.size}")
            axes = axes.reshape(3, 2)
        rows = [
            ((self.Y[0] * 1e3, "y (mm)"), (np.degrees(self.PHI[0]), "phi_L (deg)")),
            ((ff["M_Y"], "M_Y (N m)"), (ff["M_A"], "M_A (N m)")),
            ((ff["dphi_Y"], "dphi_Y (rad/s)"), (ff["dphi_A"], "dphi_A (rad/s)")),
        ]
        limits = [(None, None), (self.limits["Y"].torque, self.limits["A"].torque),
                  (self.limits["Y"].speed, self.limits["A"].speed)]
        for i, row in enumerate(rows):
            for j, (values, label) in enumerate(row):
                a = axes[i, j]
                a.plot(t, values, lw=1.2)
                if limits[i][j] is not None:
                    for sign in (1, -1):
                        a.axhline(sign * limits[i][j], color="0.5", ls="--", lw=0.8)
                a.set_ylabel(label)
                a.grid(True, lw=0.3)
        for a in axes[-1]:
            a.set_xlabel("t (s)")
        fig = axes[0, 0].figure
        fig.suptitle(f"{self.machine_name}: exact feedforward, t_T = {self.t_T:.4f} s "
                     f"(binding {self.transition.binding})")
        return fig

    def to_pandas(self):
        """The curves of ``feedforward.csv`` (:data:`CSV_COLUMNS`, SI units) as a
        :class:`pandas.DataFrame` indexed by time."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("FeedforwardStudyResult.to_pandas needs pandas (pip install pandas)") from None
        df = pd.DataFrame(self.table(), columns=list(CSV_COLUMNS)).set_index("t")
        df.index.name = "t"
        return df

    def save(self, out_dir: str | os.PathLike) -> dict[str, Path]:
        """Write ``feedforward.csv`` (:meth:`table`, with a units line), ``feedforward.json``
        (:meth:`summary`) and ``feedforward.png`` (:meth:`plot`) into ``out_dir``. Returns the
        paths by kind (``"csv"``, ``"json"``, ``"png"``)."""
        from .._util.atomicio import new_figure
        from .._util.output_folder import write_output_folder

        buf = io.StringIO()
        header = ",".join(CSV_COLUMNS) + "\n# units: " + ",".join(CSV_COLUMNS.values())
        np.savetxt(buf, self.table(), delimiter=",", header=header, comments="", fmt="%.17g")
        fig = new_figure(True, figsize=(10, 7.5), layout="constrained")
        self.plot(fig.subplots(3, 2, sharex=True))
        def write(out: Path) -> dict[str, Path]:
            return {"csv": atomic_write_text(out / "feedforward.csv", buf.getvalue()),
                    "json": atomic_write_json(out / "feedforward.json", self.summary()),
                    "png": atomic_save_figure(fig, out / "feedforward.png")}
        return write_output_folder(out_dir, write, facts={"machine": self.machine_name,
                                                           "design_model": self.design_model.get("source", "")})

    def table(self) -> np.ndarray:
        """The CSV curves, shape (N, len(CSV_COLUMNS))."""
        ff = self.feedforward
        cols = {"t": self.t, "y": self.Y[0], "dy": self.Y[1], "ddy": self.Y[2], "phi_L": self.PHI[0],
                "dphi_L": self.PHI[1], "ddphi_L": self.PHI[2]}
        cols.update({k: ff[k] for k in CSV_COLUMNS if k not in cols})
        return np.column_stack([cols[k] for k in CSV_COLUMNS])


def _machine_inputs(machine, y_move):
    """Lumped keywords, limits, name and the design model's source from a Machine or a plain mapping."""
    if isinstance(machine, Mapping):
        try:
            lumped, limits = dict(machine["lumped"]), machine["limits"]
        except KeyError as exc:
            raise ValueError(f"machine mapping lacks key {exc.args[0]!r} (expected 'lumped', "
                             "'limits' and optionally 'name')") from None
        name = str(machine.get("name", "machine"))
        lim = {ax: AxisLimits.from_object(limits[ax] if ax in limits else {}, ax) for ax in ("Y", "A")}
        return lumped, lim, name, {"source": "given as YAModel keywords", "overrides": {}}
    from ..config.design_model import describe, override_table

    lim = {ax: AxisLimits.from_object(machine.axis_limits(ax), ax) for ax in ("Y", "A")}
    source = {"source": describe(machine),
              "overrides": {r["key"]: {"value": r["value"], "derived": r["derived"]} for r in override_table(machine)}}
    return machine.lumped(y_pos=0.5 * (y_move[0] + y_move[1])), lim, machine.name, source


def _friction_crossings(model, plan, t) -> list[tuple[float, float]]:
    """``(time, coupling time constant d / c)`` of every break-away of a friction element along its
    load's planned motion: where the stick force from rest, ``sigma_0 (x - x(t_0)) + sigma_1 v``,
    first reaches ``+-F_c`` (to 1e-15 s by Brent's method on the plan); a rest-to-rest move does
    not reverse, so the element slides from there to the end."""
    from scipy.optimize import brentq

    par = model.parameters
    out = []
    for row, element, tau in ((0, model.friction[0], par["d_N"] / par["c_N"]),
                              (1, model.friction[1], par["d_G"] / par["c_G"])):
        if not element.active:
            continue
        x0 = float(plan(t[:1])[row][0][0])

        def excess(jet):
            return np.abs(element.stiffness * (jet[0] - x0) + element.damping * jet[1]) - element.force

        g = excess(plan(t)[row])
        first = np.flatnonzero(np.sign(g[:-1]) * np.sign(g[1:]) < 0)
        if first.size:
            i = int(first[0])
            out.append((brentq(lambda s: float(excess(plan(np.array([s]))[row])[0]), t[i], t[i + 1], xtol=1e-15),
                        tau))
    return out


def _broken_spline(t, values, breaks):
    """A quintic spline through ``values`` ((N,) or (N, k)) at ``t`` in pieces that end at the
    ``breaks`` (s): each break starts a new piece, so that a jump between a break's two samples
    stays a jump."""
    from scipy.interpolate import make_interp_spline

    starts = np.concatenate([[t[0]], np.sort(breaks)])
    pieces = []
    for i, a in enumerate(starts):
        sel = (t >= a) & (t < starts[i + 1]) if i + 1 < starts.size else t >= a
        pieces.append(make_interp_spline(t[sel], values[sel], k=min(5, int(sel.sum()) - 1)))

    def f(s):
        return pieces[max(0, int(np.searchsorted(starts, s, side="right")) - 1)](s)

    return f


def _forward_check(model, plan, t) -> dict[str, float]:
    """Max tracking error of the lumped model's forward simulation under its own feedforward, on
    ``t`` refined at the friction crossings (module docstring)."""
    crossings = [(t_k, tau) for t_k, tau in _friction_crossings(model, plan, t) if t[0] + 1e-6 < t_k < t[-1] - 1e-6]
    # the torque's jump between two samples, each on its side by far more than rounding
    extra = [np.array([t_k - BREAK_MARGIN, t_k + BREAK_MARGIN]) for t_k, _ in crossings]
    extra += [t_k + np.arange(1, 401) * 0.05 * tau for t_k, tau in crossings if tau > 0]
    t_c = np.union1d(t, np.concatenate(extra)) if extra else t
    t_c = t_c[t_c <= t[-1]]
    Y, PHI = plan(t_c)
    ff = model.feedforward(t_c, Y[:5], PHI[:5])
    breaks = [t_k for t_k, _ in crossings]
    torques = _broken_spline(t_c, np.column_stack([ff["M_Y"], ff["M_A"]]), breaks)   # (M_Y, M_A) at once
    atol = np.full(10, 1e-12)
    atol[8:] = [BRISTLE_ATOL_SHARE * f.presliding_range for f in model.friction]
    sim = model.simulate(t_c, torques, None, ff["x"][:, 0], rtol=1e-12, atol=atol)
    return {"y": float(np.max(np.abs(sim["y"] - Y[0]))), "phi_L": float(np.max(np.abs(sim["phi_L"] - PHI[0])))}


@output_writer("out_dir")
def run_feedforward_study(machine, out_dir, y_move=(0.0, 0.3), a_move_deg=(0.0, 90.0), *,
                          r: int = 4, samples: int = 4001, t_pad: float = 0.1,
                          simulate: bool = True) -> FeedforwardStudyResult:
    """Plan a joint Y/A move with the optimised transition time and its exact feedforward.

    Parameters
    ----------
    machine : feeddrive.Machine or mapping
        A machine (its design model ``machine.lumped()``, ``machine.axis_limits("Y" | "A")``), or a mapping with
        ``"lumped"`` (YAModel keywords), ``"limits"`` (``{"Y": {...}, "A": {...}}`` with
        ``torque``, ``speed``, ``velocity``, ``acceleration``) and optionally ``"name"``.
    out_dir : path-like or None
        Folder for ``feedforward.csv``, ``feedforward.json``, ``feedforward.png``
        (:meth:`FeedforwardStudyResult.save`); None: nothing written.
    y_move : (float, float)
        Start and end of the slide position ``y``, m.
    a_move_deg : (float, float)
        Start and end of the bridge angle ``phi_L``, degrees.
    r : int
        Order parameter of the polynomials (4: continuous torques with the exact feedforward).
    samples : int
        Samples of the move itself (the pads add proportionally more).
    t_pad : float
        Rest before and after the move, s.
    simulate : bool
        Check the feedforward by a forward simulation of the lumped model (adds ~2 s).
    """
    y_move = tuple(float(v) for v in y_move)
    lumped, limits, name, source = _machine_inputs(machine, y_move)
    if not (math.isfinite(t_pad) and t_pad >= 0):
        raise ValueError(f"t_pad must be finite and >= 0, got {t_pad}")
    model = YAModel(**lumped)
    phi_move = tuple(math.radians(float(v)) for v in a_move_deg)
    transition = optimal_transition_time(model, y_move, phi_move, limits["Y"], limits["A"], r=r)
    t_T = transition.t_T
    n = int(samples * (t_T + 2 * t_pad) / t_T) + 1
    t = np.linspace(0.0, t_T + 2 * t_pad, n)
    def plan(tt):
        return joint_move(tt, t_T, y_move, phi_move, r=r, t_S=t_pad)

    Y, PHI = plan(t)
    ff = model.feedforward(t, Y[:5], PHI[:5])
    tracking = _forward_check(model, plan, t) if simulate else {}
    result = FeedforwardStudyResult(name, t, Y[:5], PHI[:5], ff, transition, limits, t_pad, tracking,
                                    design_model=source)
    return result if out_dir is None else replace(result, files=result.save(out_dir))
