"""``feeddrive demo``: the main job on the reference machine, the paper's studies
(:func:`feeddrive.studies.seed_study.run_seed_study`: the exact feedforward, Fig. 3 FRFs, Fig. 5
positioning), written into the output folder with ``report.md``."""
from __future__ import annotations

import argparse
from pathlib import Path

from .args import common_options, machine_path
from .reported import run_reported

__all__ = ["add_demo_parser", "run_demo"]

STUDY_MODULE = "feeddrive.studies.seed_study"


def run_demo(args: argparse.Namespace) -> int:
    return run_reported(STUDY_MODULE, "run_seed_study", machine_path(args), Path(args.out),
                         "feeddrive demo: the paper's studies (Fig. 3 FRFs, Fig. 5 positioning, exact feedforward) on the "
                         + ("reference machine" if not args.machine else f"machine {args.machine}"), args._argv)


def add_demo_parser(sub) -> argparse.ArgumentParser:
    """Add the ``demo`` subcommand to the subparsers ``sub``; its parser."""
    p = sub.add_parser("demo", help="the main job on the reference machine",
                       parents=[common_options("results/demo", "output folder (default: results/demo)")],
                       description="The paper's studies on the reference machine (the exact feedforward, the "
                                   "Fig. 3 FRFs, the Fig. 5 positioning), written into --out with report.md.")
    p.set_defaults(_run=run_demo)
    return p
