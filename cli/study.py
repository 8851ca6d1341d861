"""``feeddrive study``: run a parameter study from a study TOML file (format:
:mod:`feeddrive.parameter_study.loader`); its cases are cached, so an interrupted study resumes."""
from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from .args import common_options, positive_float, whole_number
from .errorlog import print_error
from .work import CASE_BYTES, WORKER_BYTES

__all__ = ["add_study_parser", "run_study", "MAX_TIMEOUT_S"]


STUDY_EPILOG = """study file example (all tables optional; cases = parameters x grid x random):

  study = "lumped_modes"          # registered name or "package.module:function"
  machine = "reference"           # or a machine file relative to the study file
  [settings]
  parameters = "derived"
  [parameters]                    # zipped lists (equal length)
  "drives.Y1.motor.inertia" = [0.010, 0.014]
  "drives.Y2.motor.inertia" = [0.010, 0.014]
  [grid]                          # cartesian product
  "y_axis.screw_stiffness" = [3e8, 4e8]
  "settings.phi_L" = [0.0, 0.5]
  [random]
  samples = 8
  seed = 1
  "bridge.inertia" = { low = 200.0, high = 300.0 }
  "a_axis.gear_stiffness" = { low = 1e7, high = 1e8, distribution = "loguniform" }
"""


#: longest per-case timeout on the command line, s (about 115 days; longer is no limit but an overflow)
MAX_TIMEOUT_S = 1e7


def timeout_seconds(text: str) -> float:
    v = positive_float(text)
    if v > MAX_TIMEOUT_S:
        raise argparse.ArgumentTypeError(f"expected at most {MAX_TIMEOUT_S:g} s, got {text!r}")
    return v


def run_study(args: argparse.Namespace) -> int:
    from ..parameter_study.study import load_study
    from ..parameter_study.registry import default_registry

    if args.list:
        reg = default_registry()
        for name in reg.names():
            func = reg.resolve(name)
            doc = (func.__doc__ or "").strip().splitlines()
            print(f"{name:20s} {doc[0] if doc else ''}")
        return 0
    if not args.file:
        raise ValueError("study: give a study file (feeddrive study FILE.toml), or --list")
    executor = args.executor or ("dask" if args.scheduler else "processes")
    study = load_study(args.file, machine=args.machine)
    check_study_work(study, args)
    out = Path(args.out) if args.out else Path("results") / Path(args.file).stem
    cache: Any = False if args.no_cache else (args.cache_dir or True)
    result = study.run(out, executor=executor, workers=args.workers, scheduler=args.scheduler, cache=cache,
                       progress=not args.no_progress, figures=not args.no_figures, timeout=args.timeout)
    info = result.info
    print(f"{info.title}: {info.n_cases} cases ({info.n_ok} ok, {info.n_failed} failed, "
          f"{info.n_cached} from the cache) in {info.wall_seconds:.1f} s; executor: {info.executor}")
    print(f"report: {result.files['report.md']}")
    if info.n_failed:
        first = result.table.failed[0]
        from .errorlog import one_line
        print_error(f"{info.n_failed} of {info.n_cases} cases failed (first: case {first.index}: {one_line(first.error)}); "
               f"see {result.files['report.md']}")
        return 3
    return 0


def check_study_work(study, args: argparse.Namespace) -> None:
    """Refuse a study whose case count (zipped x grid x random samples) exceeds the limit."""
    from .._util.work_limits import WorkEstimate, check_work

    space = study.space
    n_zip = len(next(iter(space.parameters.values()))) if space.parameters else 1
    n_grid = math.prod(len(v) for v in space.grid.values()) if space.grid else 1
    n_random = int(space.random.samples) if space.random else 1
    n = n_zip * n_grid * n_random
    estimates = [WorkEstimate(f"{args.file}: {n_zip} zipped x {n_grid} grid x {n_random} random samples", n,
                              "cases", memory_bytes=n * CASE_BYTES)]
    executor = args.executor or "processes"
    if args.workers and not args.scheduler and executor != "serial":
        # the process pool starts no more workers than there are cases; a local Dask cluster all of them
        started = min(args.workers, n) if executor == "processes" else args.workers
        estimates.append(WorkEstimate(f"--workers {args.workers}" + (f" ({started} for {n} cases)" if started < args.workers
                                                                       else ""), 0, "cases",
                                      memory_bytes=started * WORKER_BYTES))
    check_work(estimates, force=bool(args.force))


def add_study_parser(sub) -> argparse.ArgumentParser:
    """Add the ``study`` subcommand to the subparsers ``sub``; its parser."""
    p = sub.add_parser("study", help="run a parameter study from a study TOML file",
                       parents=[common_options(None, "output folder (default: results/<study file name>)",
                                        "machine description (TOML), replacing the study file's 'machine'; "
                                        "default: the study file's machine (itself defaulting to the shipped "
                                        "reference machine)")],
                       description="Run a parameter study declared in a TOML file (see the README, section "
                                   "'Scripting a study'). Finished cases are cached, so an interrupted study "
                                   "resumes; report.md, summary.json, cases.csv and figures go to --out.",
                       epilog=STUDY_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", nargs="?", metavar="FILE", help="study file (TOML)")
    p.add_argument("--executor", choices=("serial", "processes", "dask"), default=None,
                   help="where the cases run (default: processes; dask when --scheduler is given)")
    p.add_argument("--workers", type=whole_number(1, 1024), metavar="N", default=None,
                   help="local worker processes (processes, Dask LocalCluster); default: one per core")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="Dask scheduler address, e.g. tcp://10.0.0.5:8786 (implies --executor dask)")
    p.add_argument("--no-cache", action="store_true", help="compute every case, read and write no cache")
    p.add_argument("--cache-dir", metavar="DIR", default=None,
                   help="case cache folder (default: $FEEDDRIVE_CACHE/study_cases)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-figures", action="store_true", help="write no figures")
    p.add_argument("--timeout", type=timeout_seconds, metavar="S", default=None,
                   help="per-case limit in seconds, replacing the study file's timeout_s: a longer case "
                        "fails (processes: its worker is killed and replaced)")
    p.add_argument("--list", action="store_true", help="list the registered studies and exit")
    p.add_argument("--force", action="store_true",
                   help="run even when the number of cases exceeds the limit or the available memory")
    p.set_defaults(_run=run_study, _default_out=_default_out)
    return p


def _default_out(args: argparse.Namespace) -> str | None:
    """The output folder of a study without ``--out``: ``results/<study file name>``."""
    return str(Path("results") / Path(args.file).stem) if args.file and not args.list else None
