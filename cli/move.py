"""``feeddrive move``: the positioning study of paper Fig. 5 from the command line.

    feeddrive move --machine FILE --out DIR [--model rigid|flexible] [--engine exudyn|lti]
                   [--y-move 0,0.1] [--a-move-deg 0,30]
                   [--t-settle S] [--t-pre S] [--t-T S] [--scenarios joint,a_only,y_only]
                   [--feedforwards scurve_standard,poly_exact]
                   [--substeps N] [--spectral-radius R] [--measured a=FILE ...] [--no-progress]
                   [--error-estimate off|mark|refine|refuse] [--error-tolerance SHARE]

Simulates rest-to-rest moves of Y and A on the machine model (default rigid; ``--model flexible``
for the modal bodies) with the s-curve + standard feedforward and the polynomial + exact
feedforward (the paper's method; ``poly_exact_untimed`` is its untimed ablation), and writes ``positioning.png``, ``metrics.csv``, ``metrics.md``,
``traces/*.csv``, ``summary.json`` and ``report.md`` into ``--out`` (see
:mod:`feeddrive.studies.positioning`). A run that fails (diverges, trips the synchronism
supervision) is reported in the summary and the report, and the others are written. With
``--engine fast`` every figure carries the engine's own error estimate (``--error-estimate``,
default ``mark``: the run again at twice the plant substeps; :mod:`feeddrive.simulation.moves.estimate`),
a metric above ``--error-tolerance`` flagged in ``metrics.csv``, ``metrics.md`` and the report. Exit codes:
0 success, 1 an error (one line on stderr), 2 bad arguments, 3 some runs failed. Each simulation
run shows a progress bar (simulated time, percentage, ETA) on stderr when it is a terminal;
``--no-progress``: none.
"""
from __future__ import annotations

import argparse
import shlex
import sys

from .args import add_engine_argument, add_machine_argument, add_model_argument, nonnegative_float as _nonnegative, positive_float as _positive, unit_interval, whole_number
from .args import add_progress_argument, number_pair, progress_setting

from ..simulation.engines import DEFAULT_ENGINE, ENGINES
from ..simulation.moves import DEFAULT_A_MOVE_DEG, DEFAULT_T_PRE, DEFAULT_Y_MOVE

__all__ = ["add_move_parser", "run_move"]


def _names(choices):
    def parse(text: str) -> tuple[str, ...]:
        names = tuple(n.strip() for n in text.split(",") if n.strip())
        bad = [n for n in names if n not in choices]
        if not names or bad:
            raise argparse.ArgumentTypeError(f"expected a comma-separated list of {', '.join(choices)}; "
                                             f"got {text!r}")
        return names
    return parse


def _measured(text: str) -> tuple[str, str]:
    panel, sep, path = text.partition("=")
    if not sep or panel.strip() not in ("a", "b", "c", "d") or not path.strip():
        raise argparse.ArgumentTypeError(f"expected PANEL=FILE with PANEL one of a, b, c, d; got {text!r}")
    return panel.strip(), path.strip()


def add_move_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``move`` subcommand to an argparse ``subparsers`` object; returns its parser."""
    from ..studies.positioning import DEFAULT_FEEDFORWARDS, FEEDFORWARD_VARIANTS, SCENARIOS

    p = subparsers.add_parser(
        "move", help="positioning study: rest-to-rest moves of Y and A (paper Fig. 5)",
        description=__doc__.split("\n\n")[2].replace("\n", " ") if __doc__ else None)
    add_machine_argument(p)
    p.add_argument("--out", metavar="DIR", default="results/move", help="output folder (default: results/move)")
    add_model_argument(p)
    add_engine_argument(p, ENGINES, DEFAULT_ENGINE, "the moves")
    p.add_argument("--y-move", type=number_pair, default=DEFAULT_Y_MOVE, metavar="START,END",
                   help="Y move, m (default {:g},{:g})".format(*DEFAULT_Y_MOVE))
    p.add_argument("--a-move-deg", type=number_pair, default=DEFAULT_A_MOVE_DEG, metavar="START,END",
                   help="A move, degrees (default {:g},{:g}), as written: 330,390 crosses 360 deg forwards, "
                        "350,10 turns back 340 deg; a negative angle as -30,-120".format(*DEFAULT_A_MOVE_DEG))
    p.add_argument("--t-settle", type=_positive, default=0.3, metavar="S",
                   help="simulated time after the end of the move, s (default 0.3)")
    p.add_argument("--t-pre", type=_nonnegative, default=DEFAULT_T_PRE, metavar="S",
                   help=f"rest before the move, s (default {DEFAULT_T_PRE:g}; the machine starts at rest)")
    p.add_argument("--t-T", dest="t_T", type=_positive, default=None, metavar="S",
                   help="common transition time, s (default: the optimised one of the polynomial move)")
    p.add_argument("--keep-contact", action="store_true",
                   help="optimise the transition time also for both meshes of every A main-sub side "
                        "staying in contact (the tension covers each motor's share of the move torque)")
    p.add_argument("--scenarios", type=_names(tuple(SCENARIOS)), default=tuple(SCENARIOS),
                   metavar="LIST", help=f"comma-separated, of {', '.join(SCENARIOS)} (default: all)")
    p.add_argument("--feedforwards", type=_names(tuple(FEEDFORWARD_VARIANTS)),
                   default=DEFAULT_FEEDFORWARDS, metavar="LIST",
                   help=f"comma-separated, of {', '.join(FEEDFORWARD_VARIANTS)} "
                        f"(default: {','.join(DEFAULT_FEEDFORWARDS)})")
    p.add_argument("--substeps", type=whole_number(1, 64), default=None, metavar="N",
                   help="engine exudyn: mechanics sub-steps per current cycle (default 1; the discretisation "
                        "error falls about 4x per doubling)")
    p.add_argument("--spectral-radius", type=unit_interval, default=None, metavar="R",
                   help="spectral radius of the generalized-alpha solver, 0..1 (default: the simulator's 0.9; "
                        "0.6 damps the highest modal frequencies of the flexible variant more)")
    p.add_argument("--measured", type=_measured, action="append", default=[], metavar="PANEL=FILE",
                   help="measured trace for a panel of paper Fig. 5 (a joint/Y, b joint/A, c A moves/Y, "
                        "d Y moves/A), time 0 at the move start; repeatable")
    from ..simulation.moves.estimate import DEFAULT_TOLERANCE, ESTIMATE_MODES

    p.add_argument("--error-estimate", choices=ESTIMATE_MODES, default=None,
                   help="engine fast: its own error estimate of every figure (the run again at twice the plant "
                        "substeps): off; mark (default) the figures above the tolerance in metrics.csv, metrics.md and "
                        "the report; refine: rerun a flagged run at finer steps and report that; refuse: a flagged run "
                        "fails, naming the metric, its estimate and the tolerance")
    p.add_argument("--error-tolerance", type=unit_interval, default=None, metavar="SHARE",
                   help=f"the estimate's tolerance, share of the figure (default {DEFAULT_TOLERANCE:g}; at least 0.2 %% "
                        "of the s-curve's figure of the same scenario and axis)")
    add_progress_argument(p)
    p.set_defaults(_run=run_move)
    return p


def run_move(args) -> int:
    """Run ``move`` for parsed ``args``; prints the summary; returns the exit code."""
    from .. import load_machine, reference_machine_path
    from .errorlog import one_line
    from ..studies.positioning import run_positioning_study
    from ..simulation.progress import progress_default

    argv = getattr(args, "_argv", None)
    command = "feeddrive " + " ".join(shlex.quote(a) for a in argv) if argv is not None else None
    options = {}
    if args.spectral_radius is not None:
        options["spectral_radius"] = args.spectral_radius
    if args.substeps is not None:
        if args.substeps < 1 or args.engine != "exudyn":
            print(f"feeddrive: error: --substeps {args.substeps}: expected a whole number >= 1, with --engine exudyn",
                  file=sys.stderr)
            return 2
        options["substeps"] = args.substeps
    if options and args.engine != "exudyn":
        print("feeddrive: error: --spectral-radius and --substeps are options of --engine exudyn", file=sys.stderr)
        return 2
    if args.engine != "fast" and args.error_estimate not in (None, "off"):
        print(f"feeddrive: error: --error-estimate {args.error_estimate}: the error estimate is the fast engine's "
              "(--engine fast)", file=sys.stderr)
        return 2
    if args.error_tolerance is not None and not 0 < args.error_tolerance < 1:
        print(f"feeddrive: error: --error-tolerance {args.error_tolerance:g}: expected a share between 0 and 1 "
              "(0.02 = 2 %)", file=sys.stderr)
        return 2
    path = args.machine or reference_machine_path()
    machine = load_machine(path)
    with progress_default(progress_setting(args)):
        result = run_positioning_study(
            machine, args.out, model=args.model, engine=args.engine,
            y_move=args.y_move, a_move_deg=args.a_move_deg, scenarios=args.scenarios,
            feedforwards=args.feedforwards, t_T=args.t_T, t_settle=args.t_settle, t_pre=args.t_pre,
            keep_contact=args.keep_contact, measured=dict(args.measured), command=command, machine_file=path,
            simulation=options, error_estimate=args.error_estimate, error_tolerance=args.error_tolerance)
    print(result)
    print(f"report: {result.files['report.md']}")
    for (sc, vn), msg in result.failed.items():
        print(f"feeddrive: run {sc}/{vn} failed: {one_line(msg)}", file=sys.stderr)
    for line in result.flag_lines():
        print(f"feeddrive: {line}", file=sys.stderr)
    for line in result.error_lines():
        print(f"feeddrive: estimated error above the tolerance: {line}", file=sys.stderr)
    return 3 if result.failed or result.flagged else 0
