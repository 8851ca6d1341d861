"""``feeddrive tune``: pose-robust commissioning of the Y and A axes.

    feeddrive tune --machine FILE --axis Y|A|both [--poses GRID] [--measured POSE=CSV ...] --out DIR
                   [--flexible] [--phase-margin DEG] [--gain-margin DB] [--max-peak DB]
                   [--min-bandwidth HZ] [--no-positioning] [--model rigid|flexible|both]

Tunes the speed loops (K_pn, T_nn, a low-pass and notches on the plant resonances) and the position
gain K_v of the axis so that every pose of the grid meets the margins, maximising the worst-pose
speed-loop bandwidth (:mod:`feeddrive.studies.tune`, :mod:`feeddrive.control.autotune`). Writes
``DIR/<machine name>_tuned.toml`` (only controller keys changed), ``report.md`` (margins and
bandwidths per pose before and after, Bode plots of the worst pose, positioning metrics of the
paper Fig. 5 study with the gains before and after tuning), ``summary.json``, ``cases.csv``.

``--poses "Y=0,0.3;A=0,90,180,270"``: Y travel in m x A angle in degrees (cartesian product).
``--measured "Y=0,A=90=meas.csv"``: a measured common-mode plant FRF of the tuned axis at a pose
(speed of the guide drive per torque on every drive of the axis; format of
:func:`feeddrive.analysis.measurements.read_frf_csv`); repeatable; only with a single ``--axis``.
Exit codes: 0 success, 1 error (also: no gains meet the requirements; the message names the pose
and the limiting resonance), 2 bad arguments.
"""
from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from .args import add_machine_argument, add_model_argument, nonnegative_float as _nonneg, parse_standalone

__all__ = ["add_tune_parser", "run_tune", "parse_measured", "main"]




def parse_measured(text: str):
    """``"Y=0,A=90=path.csv"`` -> ``(Pose, Path)`` (the pose spelling of ``feeddrive modes --pose``)."""
    from ..config.pose import Pose

    if "=" not in text:
        raise ValueError(f"--measured {text!r}: expected POSE=CSV, e.g. 'Y=0,A=90=meas.csv'")
    pose_text, path = text.rsplit("=", 1)
    if not path.strip():
        raise ValueError(f"--measured {text!r}: no CSV file after the pose")
    return Pose.parse(pose_text), Path(path.strip())


def pose_grid(text: str):
    """argparse type: a pose grid (:func:`feeddrive.studies.tune.parse_pose_grid`); an empty text is
    the default grid."""
    from ..config.pose import PoseError
    from ..studies.tune import DEFAULT_POSE_GRID, parse_pose_grid

    try:
        return parse_pose_grid(text if str(text).strip() else DEFAULT_POSE_GRID)
    except PoseError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _phase_margin(text: str) -> float:
    v = _nonneg(text)
    if not 0.0 < v < 90.0:
        raise argparse.ArgumentTypeError(f"expected a phase margin between 0 and 90 deg, got {text!r}")
    return v


def _measured_type(text: str):
    try:
        return parse_measured(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _add_arguments(p: argparse.ArgumentParser, with_common: bool) -> None:
    from ..studies.tune import DEFAULT_POSE_GRID

    p.add_argument("--axis", choices=("Y", "A", "both"), default="both",
                   help="axis to tune (default both: Y and A with a common K_v)")
    p.add_argument("--poses", metavar="GRID", type=pose_grid, default=DEFAULT_POSE_GRID,
                   help=f"pose grid, Y in m x A in deg (default {DEFAULT_POSE_GRID!r})")
    p.add_argument("--measured", metavar="POSE=CSV", type=_measured_type, action="append", default=[],
                   help="measured common-mode plant FRF of the axis at a pose (repeatable)")
    add_model_argument(p, both="every pose on the rigid and on the flexible model together")
    p.add_argument("--phase-margin", type=_phase_margin, default=45.0, metavar="DEG", help="default 45")
    p.add_argument("--gain-margin", type=_nonneg, default=6.0, metavar="DB", help="default 6")
    p.add_argument("--max-peak", type=_nonneg, default=3.0, metavar="DB",
                   help="closed speed loop resonance peak, default 3")
    p.add_argument("--min-bandwidth", type=_nonneg, default=0.0, metavar="HZ",
                   help="worst-pose speed bandwidth target (default none)")
    p.add_argument("--no-positioning", action="store_true",
                   help="skip the Fig. 5 positioning runs with the gains before and after tuning")
    if with_common:
        add_machine_argument(p)
        p.add_argument("--out", metavar="DIR", default="results/tune", help="output folder (default results/tune)")


def add_tune_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``tune`` subcommand to an argparse ``subparsers`` object; returns its parser."""
    p = subparsers.add_parser("tune", help="pose-robust tuning of speed loops, filters and K_v",
                              description=__doc__.split("\n\n")[2] if __doc__ else None)
    _add_arguments(p, with_common=True)
    p.set_defaults(_run=run_tune)
    return p


def run_tune(args) -> int:
    """Run ``tune`` for parsed ``args``; returns the exit code."""
    from .. import load_machine, reference_machine_path
    from ..control.tune_data import TuneRequirements
    from ..studies.tune import run_tune_study

    machine = load_machine(args.machine or reference_machine_path())
    poses = pose_grid(args.poses) if isinstance(args.poses, str) else args.poses
    req = TuneRequirements(phase_margin_deg=args.phase_margin, gain_margin_db=args.gain_margin,
                           max_peak_db=args.max_peak, min_bandwidth_hz=args.min_bandwidth)
    axes = ("Y", "A") if args.axis == "both" else (args.axis,)
    measured = None
    if args.measured:
        if len(axes) != 1:
            raise ValueError("--measured needs a single --axis (Y or A): a measured FRF belongs to one axis")
        measured = {axes[0]: dict(parse_measured(t) if isinstance(t, str) else t for t in args.measured)}
        for path in measured[axes[0]].values():
            if not path.is_file():
                raise FileNotFoundError(f"--measured: no such file: {path}")
    argv = getattr(args, "_argv", None)
    command = "feeddrive " + " ".join(shlex.quote(a) for a in argv) if argv else "feeddrive tune"
    mt, files = run_tune_study(machine, args.out, axes=axes, poses=poses, requirements=req,
                               model=args.model, measured=measured,
                               positioning=not args.no_positioning, command=command)
    from ..control.tuning import kv_from_si

    print(f"tuned {machine.name}: K_v {mt.K_v:.2f} 1/s ({kv_from_si(mt.K_v):.3f} (m/min)/mm, {mt.K_v_limit})")
    for a, r in mt.results.items():
        print(f"  {a}: K_pn {r.settings.K_pn:.4g} N m s/rad, T_nn {r.settings.T_nn * 1e3:.3g} ms, "
              f"{len(r.settings.filters)} filters; worst-pose speed bandwidth "
              f"{r.worst_bandwidth_before_hz:.1f} -> {r.worst_bandwidth_hz:.1f} Hz ({r.worst_case})")
    print(f"  machine: {files['machine']}\n  report:  {files['report.md']}")
    return 0


def main(argv=None) -> int:
    args = parse_standalone("python -m feeddrive.cli.tune", "Pose-robust tuning of speed loops, filters and K_v.",
                            lambda p: _add_arguments(p, with_common=True), argv)
    if isinstance(args, int):
        return args
    args._argv = ["tune"] + list(sys.argv[1:] if argv is None else argv)
    from .main import run_guarded

    return run_guarded(run_tune, args)


if __name__ == "__main__":
    sys.exit(main())
