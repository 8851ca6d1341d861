"""``feeddrive modes``: eigenfrequencies of the open-loop machine mechanics at a pose.

    feeddrive modes --machine FILE --pose Y=0.0,A=90 [--model rigid|flexible] [--json] [--max-frequency HZ] [--out DIR]
    python -m feeddrive.cli.modes --machine FILE --pose Y=0.0,A=90

Motors free, no controller (rigid-body modes at 0 Hz, then drive-train and structural
resonances), linearised in the static equilibrium of the pose (Y in m, A in degrees). Model:
``--model rigid`` (default, as every subcommand) or ``flexible`` (modal bodies of slide and
bridge). Text output: one line per mode (frequency in Hz and label, ``unstable`` where the mode
diverges: the bridge's inverted gravity pendulum for A between 0 and 180 deg, its figure the rate
sqrt(-lambda) / 2 pi); ``--json``: a JSON object with ``frequencies_hz`` (list of numbers),
``labels``, ``unstable`` (booleans), ``pose``, ``model``. With ``--out DIR`` the JSON is also written
to ``DIR/modes.json``. Exit codes: 0 success, 1 error (one line on stderr), 2 bad arguments.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .._util.atomicio import atomic_write_json, json_text
from .args import add_machine_argument, add_model_argument, parse_standalone, pose as _pose, positive_float as _positive

__all__ = ["add_modes_parser", "run_modes", "main"]






def _add_arguments(p: argparse.ArgumentParser, with_common: bool) -> None:
    p.add_argument("--pose", type=_pose, default="Y=0,A=0", metavar="Y=..,A=..",
                   help="pose: Y travel in m, A angle in degrees (default Y=0,A=0)")
    add_model_argument(p)
    p.add_argument("--json", action="store_true", help="print a JSON object (frequencies_hz, labels, ...)")
    p.add_argument("--max-frequency", type=_positive, default=None, metavar="HZ",
                   help="list modes up to this frequency only")
    if with_common:
        add_machine_argument(p)
        p.add_argument("--out", metavar="DIR", default=None, help="also write modes.json into this folder")


def add_modes_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``modes`` subcommand to an argparse ``subparsers`` object; returns its parser."""
    p = subparsers.add_parser("modes", help="eigenfrequencies of the open-loop mechanics at a pose",
                              description=__doc__.split("\n\n")[1] if __doc__ else None)
    _add_arguments(p, with_common=True)
    p.set_defaults(_run=run_modes)
    return p


def run_modes(args) -> int:
    """Run ``modes`` for parsed ``args``; prints the result; returns the exit code."""
    from .. import load_machine, reference_machine_path
    from ..mbs_models.linearize import modes

    pose = args.pose if not isinstance(args.pose, str) else _pose(args.pose)
    variant = args.model
    # an error goes to the command line's handler: one line with its log (details: <log>)
    machine = load_machine(args.machine or reference_machine_path())
    result = modes(machine, pose, variant)
    keep = [i for i, f in enumerate(result.frequencies_hz)
            if args.max_frequency is None or f <= args.max_frequency]
    data = result.to_dict()
    data["frequencies_hz"] = [data["frequencies_hz"][i] for i in keep]
    data["labels"] = [data["labels"][i] for i in keep]
    data["energy"] = [data["energy"][i] for i in keep]
    data["unstable"] = [data["unstable"][i] for i in keep]
    data["machine"] = machine.name
    if getattr(args, "out", None):
        from .._util.output_folder import write_output_folder

        write_output_folder(args.out, lambda folder: atomic_write_json(folder / "modes.json", data, indent=2),
                            facts={"machine_digest": machine.digest(), "pose": pose.label(), "model": variant})
    if args.json:
        print(json_text(data, indent=None))
    else:
        print(f"# {machine.name}: open-loop modes at {pose.label()}, {variant} variant"
              f"{f', {result.n_modal_coordinates} modal coordinates' if result.n_modal_coordinates else ''}")
        for f, label, unstable in zip(data["frequencies_hz"], data["labels"], data["unstable"]):
            print(f"{f:12.3f} Hz  {label}{', unstable (diverges at this rate, lambda < 0)' if unstable else ''}")
    return 0


def main(argv=None) -> int:
    args = parse_standalone("python -m feeddrive.cli.modes", "Eigenfrequencies of the open-loop machine mechanics at a pose.",
                            lambda p: _add_arguments(p, with_common=True), argv)
    if isinstance(args, int):
        return args
    from .main import run_guarded

    return run_guarded(run_modes, args)


if __name__ == "__main__":
    sys.exit(main())
