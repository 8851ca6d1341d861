"""``feeddrive feedforward``: the feedforward study (:func:`feeddrive.studies.feedforward.run_feedforward_study`)
on a machine, its tables, figures and ``report.md`` in the output folder."""
from __future__ import annotations

import argparse
from pathlib import Path

from .args import PairAction, common_options, machine_path
from .reported import run_reported

__all__ = ["add_feedforward_parser", "run_feedforward"]

STUDY_MODULE = "feeddrive.studies.feedforward"


def run_feedforward(args: argparse.Namespace) -> int:
    kw = {k: tuple(v) for k, v in (("y_move", args.y_move), ("a_move_deg", args.a_move_deg)) if v is not None}
    return run_reported(STUDY_MODULE, "run_feedforward_study", machine_path(args), Path(args.out),
                         "Feedforward study", args._argv, **kw)


def add_feedforward_parser(sub) -> argparse.ArgumentParser:
    """Add the ``feedforward`` subcommand to the subparsers ``sub``; its parser."""
    p = sub.add_parser("feedforward", help="feedforward study: a joint Y/A move and its exact feedforward",
                       parents=[common_options("results/feedforward", "output folder (default: results/feedforward)")],
                       description="Run the feedforward study of feeddrive.studies.feedforward on the machine "
                                   "and write its tables, figures and report.md into --out.")
    p.add_argument("--y-move", nargs="+", action=PairAction, metavar=("START,END", "END"), default=None,
                   help="slide move y, m (default: the study's own, 0,0.3; also START END)")
    p.add_argument("--a-move-deg", nargs="+", action=PairAction, metavar=("START,END", "END"), default=None,
                   help="bridge move phi_L, degrees (default: the study's own, 0,90; also START END)")
    p.set_defaults(_run=run_feedforward)
    return p
