"""``feeddrive fit``: fit machine keys to the measurements of a set file (:func:`feeddrive.fitting.fit`).

    feeddrive fit SET.toml [--machine FILE] --parameters KEY[,KEY...] [--model rigid|flexible]
                  [--bounds KEY=LO:HI ...] [--strategy continuation|lm] [--executor serial|processes|dask]
                  [--workers N] [--scheduler ADDRESS] [--coherence-min C] [--sensitivities auto|matrix|differences]
                  [--no-figures] [--no-progress] [--out DIR]

Writes DIR/fitted.toml (the complete machine file with only the fitted keys changed, each with a
comment giving its start value and 95 % interval; written under a temporary name, loaded back and
checked, then renamed into place), DIR/fit.json (parameters with start, value, ci95; residual per
measurement before and after; the identifiability) and DIR/report.md with Bode overlays before and
after per measurement. A progress bar on stderr when it is a terminal (the solver's steps and
the model evaluations, :mod:`feeddrive.fitting.progress`; --no-progress: none). Exit codes: 0
success, 1 an error (one line naming the file, line or key), 2 bad arguments.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .args import (add_machine_argument, add_model_argument, add_progress_argument, parse_standalone,
                   progress_setting, unit_interval, whole_number)

__all__ = ["add_fit_parser", "run_fit", "main"]


def _keys(text: str) -> list[str]:
    keys = [k.strip() for k in text.split(",") if k.strip()]
    if not keys:
        raise argparse.ArgumentTypeError(f"expected KEY[,KEY...], got {text!r}")
    return keys


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("set_file", metavar="SET.toml", help="the set file listing the measured FRFs and their poses")
    add_machine_argument(p)
    p.add_argument("--parameters", type=_keys, required=True, metavar="KEY[,KEY...]",
                   help="machine keys to fit, dotted (axes.A.control.K_pn sets every drive of the axis)")
    add_model_argument(p)
    p.add_argument("--bounds", action="append", default=[], metavar="KEY=LO:HI",
                   help="bounds of a fitted key replacing its plausibility bounds (repeatable)")
    p.add_argument("--strategy", choices=("continuation", "lm"), default="continuation",
                   help="band continuation with multi-start (default), or plain Levenberg-Marquardt")
    p.add_argument("--executor", choices=("serial", "processes", "dask"), default="serial",
                   help="where the sensitivities run (default serial: this process)")
    p.add_argument("--workers", type=whole_number(1, 1024), default=None, metavar="N",
                   help="workers of the processes or local Dask executor")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None, help="Dask scheduler address")
    p.add_argument("--coherence-min", type=unit_interval, default=0.5, metavar="C",
                   help="lines of a lower coherence are left out (default 0.5)")
    p.add_argument("--sensitivities", choices=("auto", "matrix", "differences"), default="auto",
                   help="the Jacobian's columns: matrix derivatives for the keys that enter the linearised "
                        "machine's M, D, K, finite differences for the others (auto, matrix; the default), or "
                        "finite differences for all")
    p.add_argument("--no-figures", action="store_true", help="write no figures")
    add_progress_argument(p)
    p.add_argument("--out", metavar="DIR", default="results/fit", help="output folder (default results/fit)")


def add_fit_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``fit`` subcommand to an argparse ``subparsers`` object; returns its parser."""
    p = subparsers.add_parser("fit", help="fit the model to measured FRFs (model updating)",
                              description=__doc__.split("\n\n")[2] if __doc__ else None)
    _add_arguments(p)
    p.set_defaults(_run=run_fit)
    return p


def run_fit(args) -> int:
    """Run ``fit`` for parsed ``args``; prints the parameter table; returns the exit code."""
    from .. import load_machine, reference_machine_path
    from ..fitting.run import fit
    from ..fitting.solver import SolverSettings

    machine = load_machine(args.machine or reference_machine_path())
    res = fit(machine, Path(args.set_file), args.parameters, model=args.model, bounds=args.bounds or None,
              coherence_min=args.coherence_min,
              solver=SolverSettings(strategy=args.strategy, sensitivities=args.sensitivities),
              executor=args.executor, workers=args.workers, scheduler=args.scheduler,
              progress=progress_setting(args))
    files = res.save(Path(args.out), figures=not args.no_figures)
    print(f"# {machine.name}: {len(res.measurements)} measurements, {res.model} model, {res.strategy} "
          f"-> {args.out} ({res.cpu_seconds:.1f} s CPU)")
    for p in res.parameters:
        unit = f" {p.unit}" if p.unit and p.unit != "-" else ""
        print(f"{p.key}: {p.start:.5g} -> {p.value:.5g}{unit} ({100 * p.change:+.1f} %), 95 % [{p.ci95[0]:.5g}, "
              f"{p.ci95[1]:.5g}]{'' if p.determined else '  NOT DETERMINED'}")
    for label, b, a in zip(res.labels, res.residual_start, res.residual_fit):
        print(f"residual {label}: {b['magnitude_rms_db']:.2f} -> {a['magnitude_rms_db']:.2f} dB rms, "
              f"{b['phase_rms_deg']:.1f} -> {a['phase_rms_deg']:.1f} deg rms")
    for s in res.identifiability.sentences:
        print(f"identifiability: {s}")
    for w in res.warnings:
        print(f"warning: {w}")
    print(f"written: {files['fitted']}, {files['json']}, {files['report']}")
    return 0


def main(argv=None) -> int:
    args = parse_standalone("python -m feeddrive.cli.fit", "Fit the model to measured FRFs.", _add_arguments, argv)
    if isinstance(args, int):
        return args
    from .main import run_guarded

    return run_guarded(run_fit, args)


if __name__ == "__main__":
    sys.exit(main())
