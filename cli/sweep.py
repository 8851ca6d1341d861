"""``feeddrive sweep``: pose-dependence sweep of the linearised machine (:func:`feeddrive.studies.sweep.run_pose_sweep`).

    feeddrive sweep --machine FILE --a-deg 0:360:5 --y 0 [--flexible] [--executor serial|processes]
                    [--workers N] [--no-track] [--figures all|lines|maps] [--modal-check DB]
                    [--modal-check-hz HZ] [--no-modal-check] --out DIR

Per pose (Y x A grid): open-loop eigenfrequencies, the modes tracked by their shapes (stable
labels T1, T2, ...; frequency, damping, MAC; a repeated eigenvalue followed as a subspace,
subspace MAC), plant resonances, speed- and position-loop
bandwidth, peaks and margins per axis, up to the speed cycle's Nyquist frequency;
pose_sweep.csv, lines-over-A figures, maps over Y x A (with several Y and A: frequency, damping,
bandwidth, margins), summary.json (with the wall time) and report.md in --out. With --flexible the
modal basis is checked first at the grid's first and last pose (eigenmodes per body doubled until
the FRFs up to --modal-check-hz, default 500 Hz, and the loops' margins, peaks and bandwidths up to
the Nyquist frequency change by less than --modal-check DB, default 1 dB) and every pose uses
that count; --no-modal-check takes the machine file's counts. --a-deg takes START:STOP:STEP (STOP excluded, degrees) or
a comma list; --y a comma list in m. Exit codes: 0 success, 1 error (one line on stderr), 2 bad
arguments.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


from .args import (add_machine_argument, add_model_argument, parse_number_range, parse_standalone, positive_float,
                        whole_number)

__all__ = ["add_sweep_parser", "run_sweep", "main", "parse_range"]


def parse_range(text: str) -> list[float]:
    """``"0:360:5"`` (stop excluded) or ``"0,90,180"`` -> list of floats
    (:func:`feeddrive.cli.args.parse_number_range`: at most ``WorkLimits.max_range_values``)."""
    return parse_number_range(text)


def _add_arguments(p: argparse.ArgumentParser) -> None:
    add_machine_argument(p)
    p.add_argument("--out", metavar="DIR", default="results/sweep", help="output folder (default results/sweep)")
    p.add_argument("--a-deg", type=parse_range, default="0:360:5", metavar="START:STOP:STEP",
                   help="A angles in degrees (default 0:360:5)")
    p.add_argument("--y", type=parse_range, default="0", metavar="Y1,Y2,..", help="Y travels in m (default 0)")
    add_model_argument(p)
    p.add_argument("--executor", choices=("serial", "processes"), default="processes",
                   help="where the poses run (default processes)")
    p.add_argument("--workers", type=whole_number(1, 1024), default=2, metavar="N", help="worker processes (default 2)")
    p.add_argument("--no-figures", action="store_true", help="write no figures")
    p.add_argument("--figures", choices=("all", "lines", "maps"), default="all",
                   help="which figures: lines over A, maps over Y x A, or all (default)")
    p.add_argument("--no-track", action="store_true", help="no mode tracking (saves one linearisation per pose)")
    p.add_argument("--modal-check", type=positive_float, default=None, metavar="DB",
                   help="with --flexible: double the eigenmodes until the linearised FRFs at the grid's first "
                        "and last pose up to --modal-check-hz and their loop margins, peaks and bandwidths change "
                        "by less than DB dB, and sweep with that count (default 1 dB)")
    p.add_argument("--modal-check-hz", type=positive_float, default=None, metavar="HZ",
                   help="with --flexible: top of the band of the check's FRF comparison (default 500 Hz)")
    p.add_argument("--no-modal-check", action="store_true",
                   help="with --flexible: the machine file's eigenmode counts, unchecked")


def _figures(args):
    if args.no_figures:
        return False
    kind = getattr(args, "figures", "all")
    return True if kind == "all" else (kind,)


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
    from ..studies.sweep import run_pose_sweep

    a = args.a_deg if not isinstance(args.a_deg, str) else parse_range(args.a_deg)
    y = args.y if not isinstance(args.y, str) else parse_range(args.y)
    from .frf import modal_check_options

    modal = modal_check_options(args)
    if modal is None:
        return 2
    machine = load_machine(args.machine or reference_machine_path())
    res = run_pose_sweep(machine, Path(args.out), a_deg=a, y=y, model=args.model,
                         executor=args.executor, workers=args.workers, figures=_figures(args),
                         track=not getattr(args, "no_track", False),
                         modal_tol_db=modal[0], modal_band_hz=modal[1])
    modal = "".join(f"; modal basis {mc.n_eigenmodes} eigenmodes per body at {mc.pose.label()} "
                    f"({'converged' if mc.converged else 'not converged'} to {mc.tol_db:g} dB)" for mc in res.modal)
    print(f"# {machine.name}: pose sweep of {len(res.table)} poses ({res.executor}) in {res.wall_seconds:.2f} s"
          f"{modal} -> {args.out}")
    return 0


def main(argv=None) -> int:
    args = parse_standalone("python -m feeddrive.cli.sweep", "Pose-dependence sweep of the linearised machine.",
                            _add_arguments, argv)
    if isinstance(args, int):
        return args
    from .main import run_guarded

    return run_guarded(run_sweep, args)


if __name__ == "__main__":
    sys.exit(main())
