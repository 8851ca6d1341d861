"""The ``feeddrive`` command line: its one entry point :func:`main` (also ``python -m feeddrive.cli``).

Subcommands
-----------
``check``        validate a machine file; prints ``OK`` and a short summary, or the one-line error
``study``        run a parameter study from a study TOML file (format: :mod:`feeddrive.parameter_study.loader`)
``feedforward``  the feedforward study (:func:`feeddrive.studies.feedforward.run_feedforward_study`)
``demo``         the main job on the reference machine: the paper's studies (feedforward, Fig. 3, Fig. 5)
``modes``        and further subcommands of their own modules (``move``, ``frf``, ``sweep``, ``tune``; see below)

Every subcommand has ``--machine FILE`` (default: the shipped reference machine) and ``--out DIR``.
Exit codes: 0 success; 1 an error (one line ``feeddrive: error: ... (details: LOG)`` on stderr, the
traceback and the solver's output in ``<out>.partial/feeddrive.log``, else ``$FEEDDRIVE_CACHE/logs/``); 2 bad
arguments or an output folder that holds other files; 3 a study ran but some of its cases failed, or a move's
run is flagged ``unstable`` or ``saturated`` (see its report.md); 130 interrupted (Ctrl-C), 143 terminated (SIGTERM). ``--out``
holds one run (:func:`run_guarded`). Work beyond the limits of :mod:`feeddrive._util.work_limits` is refused before it starts (``--force`` overrides).

Extension points
----------------
The subcommands beyond the four built-in ones are registered from the static table :data:`PLUGIN_COMMANDS`:
``(name, module, add_parser_function, run_function)``. When ``module`` exists, the CLI calls
``add_parser_function(subparsers)`` (it adds and returns the subcommand's parser) and runs
``run_function(args) -> int`` for it; when it does not exist, the subcommand is simply absent.
Modules are imported when the parser is built, so they should import heavy dependencies inside
their run function.
"""
from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path
from typing import Callable, Sequence

from .. import __version__
from .._util.atomicio import atomic_write_text
from .args import joined_negative_values
from .check import add_check_parser
from .demo import add_demo_parser
from .errorlog import print_error, print_warning
from .feedforward import add_feedforward_parser
from .reported import import_optional
from .solver_output import SolverOutput
from .study import add_study_parser
from .work import check_command_work

__all__ = ["main", "build_parser", "run_guarded", "PLUGIN_COMMANDS"]

#: Subcommands provided by other modules: (name, module, add-parser function, run function).
PLUGIN_COMMANDS: tuple[tuple[str, str, str, str], ...] = (
    ("modes", "feeddrive.cli.modes", "add_modes_parser", "run_modes"),
    ("move", "feeddrive.cli.move", "add_move_parser", "run_move"),
    ("frf", "feeddrive.cli.frf", "add_frf_parser", "run_frf"),
    ("sweep", "feeddrive.cli.sweep", "add_sweep_parser", "run_sweep"),
    ("tune", "feeddrive.cli.tune", "add_tune_parser", "run_tune"),
    ("fit", "feeddrive.cli.fit", "add_fit_parser", "run_fit"),
)


# ----------------------------------------------------------------------------- parser ---
def _add_plugins(sub, stderr_warnings: bool) -> None:
    for name, module, add_name, run_name in PLUGIN_COMMANDS:
        try:
            mod = import_optional(module)
        except Exception as exc:  # noqa: BLE001 - a broken plugin must not break the CLI
            if stderr_warnings:
                print_warning(f"subcommand {name!r} unavailable: {type(exc).__name__}: {exc}")
            continue
        if mod is None:
            continue
        add: Callable | None = getattr(mod, add_name, None)
        run: Callable | None = getattr(mod, run_name, None)
        if add is None or run is None:
            if stderr_warnings:
                print_warning(f"subcommand {name!r} unavailable: {module} lacks {add_name} or {run_name}")
            continue
        parser = add(sub) or sub.choices.get(name)
        if parser is None:
            if stderr_warnings:
                print_warning(f"subcommand {name!r} unavailable: {module}.{add_name} added no parser {name!r}")
            continue
        for flag, kw in (("--machine", dict(metavar="FILE", default=None,
                                            help="machine description (TOML); default: the reference machine")),
                         ("--out", dict(metavar="DIR", default=f"results/{name}", help="output folder")),
                         ("--force", dict(action="store_true",
                                          help="run even when the estimated work exceeds the limits or the "
                                               "available memory (see the README, 'What is guaranteed')"))):
            try:
                parser.add_argument(flag, **kw)
            except argparse.ArgumentError:
                pass  # the plugin defines it itself
        if parser.get_default("_run") is None:
            parser.set_defaults(_run=run)


def build_parser(*, plugin_warnings: bool = True) -> argparse.ArgumentParser:
    """The ``feeddrive`` argument parser with every available subcommand."""
    parser = argparse.ArgumentParser(
        prog="feeddrive",
        description="Machine-tool feed-drive simulation: machine files, studies, parameter studies.",
        epilog="Run 'feeddrive SUBCOMMAND --help' for the options of a subcommand.")
    parser.add_argument("--version", action="version", version=f"feeddrive {__version__}")
    sub = parser.add_subparsers(title="subcommands", metavar="SUBCOMMAND")

    for add in (add_check_parser, add_study_parser, add_feedforward_parser, add_demo_parser):
        add(sub)
    _add_plugins(sub, plugin_warnings)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``feeddrive`` command line; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(joined_negative_values(sys.argv[1:] if argv is None else argv))
    except SystemExit as exc:  # --help, --version, bad arguments
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    args._argv = list(sys.argv[1:] if argv is None else argv)
    run = getattr(args, "_run", None)
    if run is None:
        parser.print_usage(sys.stderr)
        print_error("a subcommand is required (check, study, feedforward, demo, ...)")
        return 2
    return run_guarded(run, args)


#: subcommands that may run the Exudyn solver in this process (its console output goes to the log)
_SOLVER_COMMANDS = ("modes", "move", "frf", "sweep", "tune", "feedforward", "demo", "study", "fit")


def _warning_printer():
    """A ``warnings.showwarning`` that prints each distinct warning once, as one line (a machine
    file read twice in one command, for the work estimate and for the work, warns once)."""
    seen: set[str] = set()

    def show(message, category, filename, lineno, file=None, line=None) -> None:
        text = " ".join(str(message).split())
        if text not in seen:
            seen.add(text)
            print_warning(text)

    return show



def _command_line(argv: Sequence[str]) -> str:
    import shlex

    return "feeddrive " + " ".join(shlex.quote(a) for a in argv)


def run_guarded(run: Callable[[argparse.Namespace], int], args: argparse.Namespace) -> int:
    """Run a subcommand: its exit code, or 1 after one clean line on stderr for any failure.

    The output folder ``--out`` holds one run (:mod:`feeddrive._util.output_folder`): the
    command writes into a staging folder that replaces ``--out`` when the command ends (exit 0 or
    3); a folder holding files feeddrive did not write is refused before any work (exit 2). A
    failure prints ``feeddrive: error: <message> (details: <log>)``; the log (the traceback and
    the solver's output) and whatever the command had finished go to ``<out>.partial``, and
    ``--out`` keeps the previous run. Ctrl-C and SIGTERM, wherever they arrive (the Exudyn
    pre-step included), print one line naming ``<out>.partial`` and exit 130 and 143. Python
    warnings are printed as one line ``feeddrive: warning: ...`` each, a repeated one once.
    """
    import contextlib

    from .._util.output_folder import OutputFolderError, output_run
    from .errorlog import LOG_NAME, log_path, one_line
    from .interrupts import catch_interrupts

    argv = list(getattr(args, "_argv", None) or sys.argv[1:])
    command = argv[0] if argv else ""
    default_out = getattr(args, "_default_out", None)
    if getattr(args, "out", None) is None and callable(default_out):
        args.out = default_out(args)
    out = getattr(args, "out", None)
    orun = None
    with warnings.catch_warnings(), catch_interrupts() as signals:
        warnings.showwarning = _warning_printer()
        stack = contextlib.ExitStack()
        try:
            if out:
                orun = stack.enter_context(output_run(out, facts={"command": _command_line(argv)}))
        except OutputFolderError as exc:
            print_error(one_line(exc))
            return 2
        solver = SolverOutput(command in _SOLVER_COMMANDS and not getattr(args, "list", False))
        output = ""
        try:
            with stack:   # the output folder is swapped in at the end of this block, or kept as partial
                try:
                    check_command_work(command, args)
                    code = int(run(args) or 0)
                    output = solver.close()
                    if output.strip():
                        atomic_write_text(orun.folder / LOG_NAME if orun else log_path(None), output)
                except BaseException as exc:
                    output = solver.close()
                    if signals.signum is None and not isinstance(exc, (KeyboardInterrupt, SystemExit)):
                        _write_log(orun, argv, exc, output)
                    raise
        except KeyboardInterrupt:
            return _interrupted(signals, orun, out)
        except SystemExit as exc:  # a bad argument found after parsing
            return exc.code if isinstance(exc.code, int) else 1
        except Exception as exc:  # noqa: BLE001 - every failure: one line, the detail in the log
            if signals.signum is not None:   # an interrupt that a library reported as its own error
                return _interrupted(signals, orun, out)
            where = ""
            if orun is not None and orun.partial is not None and (orun.partial / LOG_NAME).is_file():
                where = f" (details: {orun.partial / LOG_NAME})"
            elif getattr(exc, "_feeddrive_log", None):
                where = f" (details: {exc._feeddrive_log})"
            print_error(one_line(exc) + where)
            return 1
    if output.strip():
        log = orun.target / LOG_NAME if orun and orun.status == "complete" else log_path(None)
        print_warning(f"the solver printed messages; see {log}")
    return code


def _write_log(orun, argv, exc: BaseException, output: str) -> None:
    """The log of a failed command: into the run's folder (it goes to ``<out>.partial``), else the
    cache's ``logs`` folder; its path is kept on the exception when it is not in the run."""
    from .errorlog import write_failure_log

    try:
        path = write_failure_log(orun.folder if orun is not None else None, argv, exc, output)
    except OSError:
        try:
            path = write_failure_log(None, argv, exc, output)
        except OSError:
            return
    if orun is None or orun.folder not in path.parents:
        try:
            exc._feeddrive_log = path
        except AttributeError:  # pragma: no cover - an exception type without a __dict__
            pass


def _interrupted(signals, orun, out) -> int:
    """The one line of an interrupted command; its exit code."""
    what = "interrupted" if signals.name == "SIGINT" else "terminated"
    line = f"{what} ({signals.name})"
    if orun is not None and orun.partial is not None:
        line += f"; the finished parts are in {orun.partial}"
    if out:
        line += f"; {out} keeps the previous run" if Path(out).exists() else "; nothing was written to " + str(out)
    print_error(line)
    return signals.exit_code
