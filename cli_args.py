"""Argument types and the stand-alone entry of the ``feeddrive`` subcommand modules.

Each subcommand module (``mbs_models.modes_cli``, ``studies.frf_cli``, ...) registers itself in
``feeddrive.studies.cli`` and also runs alone (``python -m ...``); the argparse types they share
and that stand-alone entry live here, once.
"""
from __future__ import annotations

import argparse
import math
from typing import Callable, Sequence

__all__ = ["pose", "positive_float", "nonnegative_float", "add_machine_argument", "parse_standalone"]


def pose(text: str):
    """argparse type: a pose ``Y=0.0,A=90`` (A in degrees) as :class:`feeddrive.pose.Pose`."""
    from .pose import Pose, PoseError

    try:
        return Pose.parse(text)
    except PoseError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _finite(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    v = _finite(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return v


def nonnegative_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    v = _finite(text)
    if not v >= 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return v


def add_machine_argument(p: argparse.ArgumentParser) -> None:
    """The ``--machine FILE`` option every subcommand has (default: the reference machine)."""
    p.add_argument("--machine", metavar="FILE", default=None,
                   help="machine description (TOML); default: the reference machine")


def parse_standalone(prog: str, description: str, add_arguments: Callable[[argparse.ArgumentParser], None],
                     argv: Sequence[str] | None):
    """Parse ``argv`` for a subcommand run alone: the namespace, or the exit code of ``--help``
    (0) or of bad arguments (2)."""
    p = argparse.ArgumentParser(prog=prog, description=description)
    add_arguments(p)
    try:
        return p.parse_args(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 0
