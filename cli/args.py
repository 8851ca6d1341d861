"""Argument types and the stand-alone entry of the ``feeddrive`` subcommand modules.

Each subcommand module (``cli.modes``, ``cli.frf``, ...) registers itself in
``feeddrive.cli.main`` and also runs alone (``python -m ...``); the argparse types they share
and that stand-alone entry live here, once.
"""
from __future__ import annotations

import argparse
import math
import re
import sys
from typing import Callable, Sequence

__all__ = ["pose", "finite_float", "unit_interval", "positive_float", "nonnegative_float", "whole_number",
           "number_range", "parse_number_range", "add_machine_argument", "add_progress_argument", "progress_setting",
           "parse_standalone", "machine_path", "common_options", "joined_negative_values", "number_pair",
           "PairAction"]


def pose(text: str):
    """argparse type: a pose ``Y=0.0,A=90`` (A in degrees) as :class:`feeddrive.config.pose.Pose`."""
    from ..config.pose import Pose, PoseError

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


def finite_float(text: str) -> float:
    """argparse type: a finite number (``nan``, ``inf`` and numbers beyond the float range are refused)."""
    return _finite(text)


def whole_number(low: int = 1, high: int = 10**9):
    """argparse type factory: a whole number in ``[low, high]`` (a huge count is a bad argument,
    not a request for unbounded work)."""
    def parse(text: str) -> int:
        try:
            v = int(str(text).strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if not low <= v <= high:
            raise argparse.ArgumentTypeError(f"expected a whole number in [{low}, {high}], got {text!r}")
        return v
    parse.__name__ = "whole number"
    return parse


def number_pair(text: str) -> tuple[float, float]:
    """argparse type: ``START,END``, two finite numbers (a move: ``--y-move 0,0.1``)."""
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        a, b = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected START,END (two numbers), got {text!r}") from None
    if not all(math.isfinite(v) for v in (a, b)):
        raise argparse.ArgumentTypeError(f"expected finite numbers, got {text!r}")
    return a, b


class PairAction(argparse.Action):
    """``--option START,END`` (the spelling of every move option) or ``--option START END``: the
    pair as a tuple of two floats (add with ``nargs="+"``)."""

    def __call__(self, parser, namespace, values, option_string=None):
        try:
            if len(values) == 1:
                pair = number_pair(values[0])
            elif len(values) == 2:
                pair = tuple(_finite(v) for v in values)
            else:
                raise argparse.ArgumentTypeError(f"expected START,END (two numbers), got {' '.join(values)!r}")
        except argparse.ArgumentTypeError as exc:
            raise argparse.ArgumentError(self, str(exc)) from None
        setattr(namespace, self.dest, pair)


def parse_number_range(text: str, limit: float | None = None) -> list[float]:
    """``"START:STOP:STEP"`` (STOP excluded, STEP > 0) or a comma list ``"0,90,180"`` -> list of floats.

    The number of values is counted from the text before any list is built; more than ``limit``
    (default :attr:`feeddrive._util.work_limits.WorkLimits.max_range_values`) raises
    ``argparse.ArgumentTypeError`` naming the value, the count and the limit (``--force`` does not
    lift it; the work a list below it implies is checked later, :mod:`feeddrive._util.work_limits`).
    """
    from .._util.work_limits import WorkLimits

    limit = WorkLimits().max_range_values if limit is None else float(limit)
    t = str(text).strip()
    usage = f"expected START:STOP:STEP with STOP > START, STEP > 0, or a comma list of numbers, got {text!r}"
    if ":" in t:
        try:
            start, stop, step = (float(x) for x in t.split(":"))
        except ValueError:
            raise argparse.ArgumentTypeError(usage) from None
        if not all(math.isfinite(v) for v in (start, stop, step)):
            raise argparse.ArgumentTypeError(f"expected finite START, STOP and STEP, got {text!r}")
        if not (step > 0 and stop > start):
            raise argparse.ArgumentTypeError(usage)
        count = math.ceil((stop - start) / step - 1e-9)
        if not count <= limit:
            raise argparse.ArgumentTypeError(f"{text!r} gives {count:.3g} values, above the limit of {limit:.0e} "
                                             f"(take a larger STEP or a shorter range)")
        return [start + step * i for i in range(count)]
    count = t.count(",") + 1
    if count > limit:
        raise argparse.ArgumentTypeError(f"a list of {count} values, above the limit of {limit:.0e}")
    try:
        vals = [float(x) for x in t.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(usage) from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"expected at least one finite number, got {text!r}")
    return vals


def number_range(limit: float | None = None):
    """argparse type factory: :func:`parse_number_range` with ``limit``."""
    def parse(text: str) -> list[float]:
        return parse_number_range(text, limit)
    parse.__name__ = "range"
    return parse


def unit_interval(text: str) -> float:
    """argparse type: a number in [0, 1] (a coherence, a spectral radius)."""
    v = _finite(text)
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}")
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


def add_progress_argument(p: argparse.ArgumentParser) -> None:
    """``--no-progress``: no progress bar of a long simulation run (shown on stderr when it is a terminal)."""
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar of the simulation runs (shown on stderr when it is a terminal)")


def progress_setting(args: argparse.Namespace):
    """The progress default of a run from parsed ``args`` (:func:`feeddrive.simulation.progress.progress_default`):
    False with ``--no-progress``, else "auto" (a bar when stderr is a terminal)."""
    return False if getattr(args, "no_progress", False) else "auto"


#: the model kinds on the command line (``--model``) and their default, the same for every subcommand
MODEL_CHOICES = ("rigid", "flexible")
DEFAULT_MODEL = "rigid"


def add_model_argument(p: argparse.ArgumentParser, both: str = "") -> None:
    """``--model rigid|flexible`` (default rigid), with ``--rigid`` / ``--flexible`` as aliases;
    with ``both`` (its help text) also ``--model both``."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--model", choices=MODEL_CHOICES + (("both",) if both else ()), default=DEFAULT_MODEL,
                   help=f"machine model: rigid bodies or flexible (Craig-Bampton slide and bridge)"
                        f"{'; both: ' + both if both else ''}; default {DEFAULT_MODEL}")
    g.add_argument("--rigid", dest="model", action="store_const", const="rigid", help="same as --model rigid")
    g.add_argument("--flexible", dest="model", action="store_const", const="flexible",
                   help="same as --model flexible")


def add_engine_argument(p: argparse.ArgumentParser, engines: Sequence[str], default: str, what: str = "") -> None:
    """``--engine NAME`` of ``engines`` (the names of :mod:`feeddrive.simulation.engines`)."""
    p.add_argument("--engine", choices=tuple(engines), default=default,
                   help=f"simulation engine{' of ' + what if what else ''}: {', '.join(engines)} (default {default}); "
                        "exudyn = the nonlinear machine, lti = its linearisation at the pose, fast = the flexible "
                        "machine through large moves, identified from the Exudyn model")


#: a value that starts with a minus sign and a digit: a negative number, pair, list or range
#: (``-30,-120``, ``-90:90:10``); no option of the command line starts so
_NEGATIVE_VALUE = re.compile(r"-\.?\d")
#: what argparse itself reads as a negative number (also as one of several values of an option)
_ARGPARSE_NUMBER = re.compile(r"^-\d+$|^-\d*\.\d+$")


def joined_negative_values(argv: Sequence[str]) -> list[str]:
    """``argv`` with each negative value joined to the long option before it (``--a-move-deg
    -30,-120`` -> ``--a-move-deg=-30,-120``), as argparse takes a token that starts with ``-``
    and is not a plain number for an option ("expected one argument"); a plain number
    (``-30``, ``-.5``) argparse reads itself, also as one of several values of an option
    (``feedforward --a-move-deg -30 -120``). Nothing after ``--`` is touched."""
    out: list[str] = []
    options = True
    for tok in argv:
        prev = out[-1] if out else ""
        if (options and _NEGATIVE_VALUE.match(tok) and not _ARGPARSE_NUMBER.match(tok)
                and prev.startswith("--") and len(prev) > 2 and "=" not in prev):
            out[-1] = f"{prev}={tok}"
        else:
            out.append(tok)
            options = options and tok != "--"
    return out


def parse_standalone(prog: str, description: str, add_arguments: Callable[[argparse.ArgumentParser], None],
                     argv: Sequence[str] | None):
    """Parse ``argv`` for a subcommand run alone: the namespace, or the exit code of ``--help``
    (0) or of bad arguments (2)."""
    p = argparse.ArgumentParser(prog=prog, description=description)
    add_arguments(p)
    try:
        return p.parse_args(joined_negative_values(sys.argv[1:] if argv is None else argv))
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 0


def machine_path(args: argparse.Namespace):
    """The machine file of parsed ``args`` (``--machine``: a file or a shipped machine's name),
    default the shipped reference machine."""
    from pathlib import Path

    from ..config.reader import machine_file, reference_machine_path

    return machine_file(args.machine) if getattr(args, "machine", None) else Path(reference_machine_path())


def common_options(out_default: str | None, out_help: str,
                   machine_help: str = "machine description (TOML); default: the shipped reference machine"
                   ) -> argparse.ArgumentParser:
    """The parent parser of ``--machine FILE`` and ``--out DIR`` of the built-in subcommands."""
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--machine", metavar="FILE", default=None, help=machine_help)
    p.add_argument("--out", metavar="DIR", default=out_default, help=out_help)
    return p
