"""``feeddrive frf``: the FRF study of paper Fig. 3 at a pose (:func:`feeddrive.studies.frf.run_frf_study`).

    feeddrive frf --machine FILE --pose Y=0,A=90 [--flexible] [--no-simulated] [--axes Y,A]
                  [--engine exudyn|lti|fast] [--f-min HZ] [--f-max HZ] [--excite all|guide]
                  [--measured Y:plant=FILE ...] [--n-bits N] [--periods N] [--modal-check DB]
                  [--torque-amplitude Y=NM,A=NM] [--offset-speed Y=M_S,A=RAD_S] --out DIR

Speed-controlled plant, closed speed loop and closed position loop of each axis, linearised (with
the discrete controllers) and from a simulated NC measurement (PRBS, H1 / indirect estimate);
bandwidths, resonance peaks and margins in report.md and summary.json, Bode figures frf_<axis>.png,
FRF tables frf_<axis>_<method>.csv. Default variant rigid; --flexible for the modal bodies (the
Exudyn simulation of the flexible variant takes 40-77 s per simulated second; --engine fast runs
the flexible machine's fast engine instead, far faster, identified from the Exudyn model the
first time; with --no-simulated only the linearised FRFs are computed). The grid ends just below
the speed cycle's Nyquist frequency unless --f-max. With --flexible the modal basis is checked
first: the eigenmodes per body are doubled until the linearised FRFs up to --modal-check-hz
(default 500 Hz) and the loops' margins, peaks and bandwidths over the whole grid change by less
than --modal-check DB (default 1 dB), and every FRF is computed with that count (reported in report.md and summary.json); --no-modal-check takes the machine file's
counts. Exit codes: 0 success, 1 error (one line on stderr), 2 bad
arguments.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from .args import add_engine_argument, add_machine_argument, add_model_argument, parse_standalone, pose as _pose, positive_float as _positive

from ..simulation.engines import DEFAULT_ENGINE, ENGINES
from ..studies.frf.modal_check import MODAL_CHECK_DB, MODAL_CHECK_HZ

__all__ = ["add_frf_parser", "run_frf", "main"]






def _int_range(lo: int, hi: int):
    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"expected {lo}..{hi}, got {v}")
        return v
    return conv


def _axes(text: str) -> tuple:
    axes = tuple(a.strip().upper() for a in text.split(",") if a.strip())
    if not axes or any(a not in ("Y", "A") for a in axes) or len(set(axes)) != len(axes):
        raise argparse.ArgumentTypeError(f"expected a comma list of Y and A, got {text!r}")
    return axes


def _measured(text: str) -> tuple:
    key, sep, path = text.partition("=")
    a, _, kind = key.partition(":")
    from ..studies.frf import KINDS

    if not sep or not path or a.upper() not in ("Y", "A") or kind not in KINDS:
        raise argparse.ArgumentTypeError(f"expected AXIS:KIND=FILE with KIND one of {', '.join(KINDS)}, got {text!r}")
    return f"{a.upper()}:{kind}", path


def _per_axis(positive: bool):
    """``Y=..,A=..`` -> ``{"Y": float, "A": float}`` (either axis may be left out)."""
    def conv(text: str) -> dict:
        out = {}
        for part in text.split(","):
            a, sep, v = part.partition("=")
            a = a.strip().upper()
            try:
                x = float(v)
            except ValueError:
                x = math.nan
            if not sep or a not in ("Y", "A") or a in out or not math.isfinite(x) or (positive and x <= 0):
                raise argparse.ArgumentTypeError(f"expected Y=VALUE,A=VALUE with {'numbers > 0' if positive else 'finite numbers'}, "
                                                 f"got {text!r}")
            out[a] = x
        return out
    return conv


def add_frf_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``frf`` subcommand to an argparse ``subparsers`` object; returns its parser."""
    p = subparsers.add_parser("frf", help="FRFs of the Y and A axes at a pose (paper Fig. 3)",
                              description=__doc__.split("\n\n")[2] if __doc__ else None)
    _add_arguments(p)
    p.set_defaults(_run=run_frf)
    return p


def _add_arguments(p: argparse.ArgumentParser) -> None:
    add_machine_argument(p)
    p.add_argument("--out", metavar="DIR", default="results/frf", help="output folder (default results/frf)")
    p.add_argument("--pose", type=_pose, default="Y=0,A=90", metavar="Y=..,A=..",
                   help="pose: Y travel in m, A angle in degrees (default Y=0,A=90)")
    add_model_argument(p)
    add_engine_argument(p, ENGINES, DEFAULT_ENGINE, "the simulated measurement")
    p.add_argument("--no-simulated", action="store_true", help="linearised FRFs only (no time simulation)")
    p.add_argument("--axes", type=_axes, default=("Y", "A"), metavar="Y,A", help="axes (default Y,A)")
    p.add_argument("--f-min", type=_positive, default=1.0, metavar="HZ", help="lowest frequency (default 1)")
    p.add_argument("--f-max", type=_positive, default=None, metavar="HZ",
                   help="highest frequency, at most the speed cycle's Nyquist frequency (default: just below "
                        "it); margins and bandwidths are computed below the Nyquist frequency of each loop")
    p.add_argument("--excite", choices=("all", "guide"), default="all",
                   help="excite every drive of the axis (default) or the guide drive only")
    p.add_argument("--measured", type=_measured, action="append", default=[], metavar="AXIS:KIND=FILE",
                   help="measured FRF (CSV) to overlay and compare, e.g. Y:plant=y_plant.csv (repeatable)")
    p.add_argument("--n-bits", type=_int_range(4, 20), default=11, metavar="N",
                   help="PRBS register length of the speed-cycle measurements (default 11)")
    p.add_argument("--n-bits-position", type=_int_range(4, 20), default=9, metavar="N",
                   help="PRBS register length of the position-loop measurement (default 9)")
    p.add_argument("--substeps", type=_int_range(1, 64), default=1, metavar="N",
                   help="simulated measurement on engine exudyn: mechanics sub-steps per current cycle (default 1)")
    p.add_argument("--periods", type=_int_range(1, 100), default=2, metavar="N",
                   help="PRBS periods averaged (default 2)")
    p.add_argument("--modal-check", type=_positive, default=None, metavar="DB",
                   help="with --flexible: add eigenmodes until the linearised FRFs change by less than DB dB "
                        f"(and the loops' margins, peaks, bandwidths by as much), and compute every FRF with that count "
                        f"(default {MODAL_CHECK_DB:g} dB)")
    p.add_argument("--modal-check-hz", type=_positive, default=None, metavar="HZ",
                   help="with --flexible: top of the band in which the check compares the FRFs themselves "
                        f"(default {MODAL_CHECK_HZ:g} Hz; the margins, peaks and bandwidths: the whole grid)")
    p.add_argument("--no-modal-check", action="store_true",
                   help="with --flexible: the machine file's eigenmode counts, unchecked")
    p.add_argument("--settle-periods", type=_int_range(1, 100), default=3, metavar="N",
                   help="PRBS periods dropped at the start (transient; default 3)")
    p.add_argument("--torque-amplitude", type=_per_axis(True), default=None, metavar="Y=NM,A=NM",
                   help="plant measurement: torque excitation per drive, N m (default Y=5,A=3)")
    p.add_argument("--speed-amplitude", type=_per_axis(True), default=None, metavar="Y=RAD_S,A=RAD_S",
                   help="closed speed loop: speed-setpoint excitation, rad/s motor side (default Y=1,A=0.3)")
    p.add_argument("--position-amplitude", type=_per_axis(True), default=None, metavar="Y=M,A=RAD",
                   help="closed position loop: position-setpoint excitation, m or rad (default Y=5e-6,A=2e-5)")
    p.add_argument("--offset-speed", type=_per_axis(False), default=None, metavar="Y=M_S,A=RAD_S",
                   help="the measuring function's offset: the measured axis travels at this constant speed "
                        "(load side) so that its friction slides; the pose is the one at the middle of the "
                        "averaged periods (default: at rest)")


def _value(x: float, unit: str) -> str:
    """``"12.3 Hz"``, or ``"undefined (reason)"`` for a metric declared undefined."""
    reason = getattr(x, "reason", None)
    return f"undefined ({reason})" if reason is not None else f"{x:.1f} {unit}"


def modal_check_options(args) -> tuple | None:
    """``(modal_tol_db, modal_band_hz)`` of the arguments ``--modal-check``, ``--modal-check-hz``
    and ``--no-modal-check`` (``frf``, ``sweep``): the defaults :data:`~feeddrive.studies.frf.modal_check.MODAL_CHECK_DB`
    and :data:`~feeddrive.studies.frf.modal_check.MODAL_CHECK_HZ`, tolerance None with ``--no-modal-check``. None after
    printing the error when they are given without ``--flexible`` or ``--no-modal-check`` with one
    of the others."""
    check, band = getattr(args, "modal_check", None), getattr(args, "modal_check_hz", None)
    off = getattr(args, "no_modal_check", False)
    if args.model != "flexible" and (check is not None or band is not None or off):
        print("feeddrive: error: --modal-check, --modal-check-hz and --no-modal-check need --flexible (the rigid "
              "model has no modal basis)", file=sys.stderr)
        return None
    if (check is not None or band is not None) and off:
        print("feeddrive: error: --modal-check(-hz) and --no-modal-check exclude each other", file=sys.stderr)
        return None
    return (None if off else (MODAL_CHECK_DB if check is None else check),
            MODAL_CHECK_HZ if band is None else band)


def _amplitudes(args) -> dict:
    """The ``MeasurementSettings`` keywords of ``--torque-amplitude``, ``--speed-amplitude``,
    ``--position-amplitude`` and ``--offset-speed`` (an axis left out keeps its default)."""
    from ..studies.frf.measurement import MeasurementSettings

    d = MeasurementSettings()
    out = {}
    for flag, key in (("torque_amplitude", "torque_amplitude"), ("speed_amplitude", "speed_amplitude"),
                      ("position_amplitude", "position_amplitude"), ("offset_speed", "offset_speed")):
        given = getattr(args, flag, None)
        if given:
            out[key] = {**dict(getattr(d, key)), **given}
    return out


def run_frf(args) -> int:
    """Run ``frf`` for parsed ``args``; prints a summary; returns the exit code."""
    from .. import load_machine, reference_machine_path
    from ..studies.frf import MeasurementSettings, run_frf_study

    pose = args.pose if not isinstance(args.pose, str) else _pose(args.pose)
    if args.substeps < 1 or (args.substeps > 1 and args.engine != "exudyn"):
        print(f"feeddrive: error: --substeps {args.substeps}: expected a whole number >= 1, with --engine exudyn",
              file=sys.stderr)
        return 2
    if args.engine == "fast" and args.model != "flexible" and not args.no_simulated:
        print(f"feeddrive: error: --engine fast: the fast engine runs the flexible machine, the model is "
              f"{args.model!r}: add --flexible (or use --engine exudyn or lti for the rigid machine)", file=sys.stderr)
        return 2
    if args.f_max is not None and args.f_min >= args.f_max:
        print("feeddrive: error: --f-min must be below --f-max", file=sys.stderr)
        return 2
    modal = modal_check_options(args)
    if modal is None:
        return 2
    modal_tol, modal_band = modal
    machine = load_machine(args.machine or reference_machine_path())
    if args.f_max is not None:
        from ..studies.frf.linearised import check_f_max
        try:
            check_f_max(machine, args.f_max, "--f-max")
        except ValueError as exc:
            print(f"feeddrive: error: {exc}", file=sys.stderr)
            return 2
    res = run_frf_study(machine, Path(args.out), pose=pose, model=args.model,
                        axes=args.axes, f_min=args.f_min, f_max=args.f_max,
                        methods=("linearised",) if args.no_simulated else ("linearised", "simulated"),
                        measured=dict(args.measured), excite=args.excite, modal_tol_db=modal_tol,
                        modal_band_hz=modal_band,
                        measurement=MeasurementSettings(n_bits=args.n_bits, n_bits_position=args.n_bits_position,
                                                        periods=args.periods, **_amplitudes(args),
                                                        settle_periods=args.settle_periods,
                                                        engine=args.engine,
                                                        step=(None if args.substeps == 1 else
                                                              machine.sampling.current_cycle / args.substeps)))
    engine = f", simulated on engine {args.engine}" if not args.no_simulated else ""
    print(f"# {machine.name}: FRFs at {pose.label()}, {res.model} model{engine} -> {args.out}")
    for a, d in res.metrics.items():
        for meth, mt in d.items():
            v = lambda name, unit: _value(mt[f"{a}_{name}"], unit)  # noqa: E731
            print(f"{a} {meth:10s}: speed loop bw {v('bw_speed_hz', 'Hz')}, gm {v('gm_speed_db', 'dB')}, "
                  f"pm {v('pm_speed_deg', 'deg')}; position loop bw {v('bw_position_hz', 'Hz')}, "
                  f"gm {v('gm_position_db', 'dB')}, pm {v('pm_position_deg', 'deg')}")
    for k, dv in res.deviations.items():
        print(f"deviation {k}: magnitude max {dv.magnitude_db_max:.2f} dB, phase max {dv.phase_deg_max:.1f} deg")
    if res.modal is not None:
        mc = res.modal
        last = f"{mc.changes_db[-1]:.2f} dB" if mc.changes_db else "-"
        print(f"modal basis: {'converged at' if mc.converged else 'not converged up to'} {mc.n_eigenmodes} eigenmodes "
              f"per body, used (counts {', '.join(str(n) for n in mc.counts)}; last FRF change {last} up to "
              f"{mc.band_hz:.0f} Hz, loop metrics up to {mc.f_max_hz:.0f} Hz; tolerance {mc.tol_db:g} dB)")
    print(f"wall time {res.wall_seconds:.1f} s")
    return 0


def main(argv=None) -> int:
    args = parse_standalone("python -m feeddrive.cli.frf", "FRFs of the Y and A axes at a pose (paper Fig. 3).",
                            _add_arguments, argv)
    if isinstance(args, int):
        return args
    from .main import run_guarded

    return run_guarded(run_frf, args)


if __name__ == "__main__":
    sys.exit(main())
