"""``feeddrive sweep``: pose-dependence sweep of the linearised machine (:func:`feeddrive.studies.sweep.run_pose_sweep`).

    feeddrive sweep --machine FILE --a-deg 0:360:5 --y 0 [--flexible] [--executor serial|processes]
                    [--workers N] --out DIR

Per pose (Y x A grid): open-loop eigenfrequencies, plant resonances, speed- and position-loop
bandwidth, peaks and margins per axis; pose_sweep.csv, lines-over-A figures, summary.json (with
the wall time) and report.md in --out. --a-deg takes START:STOP:STEP (STOP excluded, degrees) or
a comma list; --y a comma list in m. Exit codes: 0 success, 1 error (one line on stderr), 2 bad
arguments.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from ..cli_args import add_machine_argument, add_model_argument, parse_standalone

__all__ = ["add_sweep_parser", "run_sweep", "main", "parse_range"]


def parse_range(text: str) -> list[float]:
    """``"0:360:5"`` (stop excluded) or ``"0,90,180"`` -> list of floats."""
    t = text.strip()
    try:
        if ":" in t:
            parts = [float(x) for x in t.split(":")]
            if len(parts) != 3 or parts[2] <= 0 or parts[1] <= parts[0]:
                raise ValueError
            vals = list(np.arange(parts[0], parts[1] - 1e-9 * parts[2], parts[2]))
        else:
            vals = [float(x) for x in t.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected START:STOP:STEP with STOP > START, STEP > 0, or a comma "
                                         f"list of numbers, got {text!r}") from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"expected at least one finite number, got {text!r}")
    return [float(v) for v in vals]


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {v}")
    return v


def _add_arguments(p: argparse.ArgumentParser) -> None:
    add_machine_argument(p)
    p.add_argument("--out", metavar="DIR", default="results/sweep", help="output folder (default results/sweep)")
    p.add_argument("--a-deg", type=parse_range, default="0:360:5", metavar="START:STOP:STEP",
                   help="A angles in degrees (default 0:360:5)")
    p.add_argument("--y", type=parse_range, default="0", metavar="Y1,Y2,..", help="Y travels in m (default 0)")
    add_model_argument(p)
    p.add_argument("--executor", choices=("serial", "processes"), default="processes",
                   help="where the poses run (default processes)")
    p.add_argument("--workers", type=_positive_int, default=2, metavar="N", help="worker processes (default 2)")
    p.add_argument("--no-figures", action="store_true", help="write no figures")


def add_sweep_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to an argparse ``subparsers`` object; returns its parser."""
    p = subparsers.add_parser("sweep", help="pose-dependence sweep (modes, resonances, bandwidth, margins)",
                              description=__doc__.split("\n\n")[2] if __doc__ else None)
    _add_arguments(p)
    p.set_defaults(_run=run_sweep)
    return p


def run_sweep(args) -> int:
    """Run ``sweep`` for parsed ``args``; returns the exit code."""
    from .. import load_machine, reference_machine_path
    from ..machine import MachineConfigError
    from ..mbs_models.machine_model import ModelAssemblyError
    from .sweep import run_pose_sweep

    a = args.a_deg if not isinstance(args.a_deg, str) else parse_range(args.a_deg)
    y = args.y if not isinstance(args.y, str) else parse_range(args.y)
    try:
        machine = load_machine(args.machine or reference_machine_path())
        res = run_pose_sweep(machine, Path(args.out), a_deg=a, y=y, model=args.model,
                             executor=args.executor, workers=args.workers, figures=not args.no_figures)
    except (MachineConfigError, ModelAssemblyError, ValueError, RuntimeError, OSError) as exc:
        print(f"feeddrive: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 1
    print(f"# {machine.name}: pose sweep of {len(res.table)} poses ({res.executor}) in {res.wall_seconds:.2f} s "
          f"-> {args.out}")
    return 0


def main(argv=None) -> int:
    args = parse_standalone("python -m feeddrive.studies.sweep_cli", "Pose-dependence sweep of the linearised machine.",
                            _add_arguments, argv)
    if isinstance(args, int):
        return args
    return run_sweep(args)


if __name__ == "__main__":
    sys.exit(main())
