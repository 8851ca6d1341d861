"""The work a subcommand's arguments imply, estimated before it starts (:func:`work_estimates`,
checked against the limits of :mod:`feeddrive._util.work_limits` by :func:`check_command_work`):
controller cycles of the simulated runs, degrees of freedom of the meshes, poses, cases, the
memory of worker processes."""
from __future__ import annotations

import argparse
import math

from ..config.machine import Machine
from ..config.reader import load_machine
from .args import machine_path

__all__ = ["work_estimates", "check_command_work", "CASE_BYTES", "WORKER_BYTES"]


#: CPU time per current cycle of the engines, s: Exudyn rigid 181 us and flexible 4.8 ms per step
#: with the controller bank (docs/mbs_model.md); lti and fast twice the 0.040 and 0.062 CPU s per
#: simulated second at the 62.5 us cycle that bench/bench_fast_engine.py speed measured at a low
#: load (README, Performance: a loaded or a slower machine takes up to twice as long)
CPU_PER_CYCLE = {("exudyn", "rigid"): 181e-6, ("exudyn", "flexible"): 4.8e-3,
                  ("lti", "rigid"): 5.0e-6, ("lti", "flexible"): 5.0e-6,
                  ("fast", "rigid"): 7.8e-6, ("fast", "flexible"): 7.8e-6}


#: memory of one parameter-study case before it runs (its validated machine and record), bytes
CASE_BYTES = 50e3


#: memory of one worker process with the package, numpy, scipy and Exudyn imported, bytes (117 MB
#: peak resident size measured after these imports)
WORKER_BYTES = 120e6


def _log_bytes_per_cycle(machine: Machine) -> float:
    """Bytes of the controller bank's log per current cycle (one row of float64)."""
    from ..simulation.simulation import log_bytes_per_cycle

    return log_bytes_per_cycle(machine)


def _flexible_estimates(machine: Machine) -> list:
    """Degrees of freedom of the bridge and slide meshes at ``structure.modal.element_size``."""
    from .._util.work_limits import FE_BYTES_PER_DOF, WorkEstimate, hex27_dof_bound
    from ..mbs_models import fem_mesh

    h = machine.structure.modal.element_size
    out = []
    for name, blocks, regions in (
            ("bridge", fem_mesh.bridge_blocks(machine.structure.bridge), fem_mesh._bridge_regions(machine.structure.bridge)),
            ("slide", fem_mesh.slide_blocks(machine.structure.slide), fem_mesh._slide_regions(machine.structure.slide))):
        faces = list(blocks) + [b for region in regions.values() for b in region]
        breaks = [[v for b in faces for v in (b.lower[k], b.upper[k])] for k in range(3)]
        dof = hex27_dof_bound(breaks, h)
        out.append(WorkEstimate(f"structure.modal.element_size = {h:g} m ({name} mesh)", dof, "dof",
                                memory_bytes=dof * FE_BYTES_PER_DOF))
    return out


def _move_time(machine: Machine, args) -> float:
    """Simulated time of one move run, s: rest, transition (given, else a trapezoid estimate), settling."""
    t_T = getattr(args, "t_T", None)
    if t_T is None:
        t_T = 0.0
        for axis, (a, b) in (("Y", args.y_move), ("A", tuple(math.radians(v) for v in args.a_move_deg))):
            cfg = machine.y_axis if axis == "Y" else machine.a_axis
            t_T = max(t_T, abs(b - a) / cfg.max_velocity + cfg.max_velocity / cfg.max_acceleration)
    return args.t_pre + t_T + args.t_settle


def work_estimates(command: str, args: argparse.Namespace) -> list:
    """What a subcommand's arguments imply (:class:`feeddrive._util.work_limits.WorkEstimate` each)."""
    from .._util.work_limits import WorkEstimate

    if command not in ("move", "frf", "sweep", "tune", "modes"):
        return []
    machine = load_machine(machine_path(args))
    out = _flexible_estimates(machine) if getattr(args, "model", "rigid") == "flexible" else []
    cycle = machine.sampling.current_cycle
    rate = CPU_PER_CYCLE.get((getattr(args, "engine", "exudyn"), getattr(args, "model", "rigid")), 181e-6)
    if command == "move":
        runs = len(args.scenarios) * len(args.feedforwards)
        cycles = runs * _move_time(machine, args) / cycle * (args.substeps or 1)
        out.append(WorkEstimate(f"{runs} runs of {_move_time(machine, args):.4g} s (--t-pre, --t-T, --t-settle) at "
                                f"the {cycle * 1e6:g} us current cycle", cycles, "samples",
                                memory_bytes=cycles * _log_bytes_per_cycle(machine), cpu_s=cycles * rate))
    elif command == "frf" and not args.no_simulated:
        s = machine.sampling
        periods = args.periods + args.settle_periods
        per_axis = (2 * (2 ** args.n_bits - 1) * s.ratio("speed_cycle", "current_cycle")
                    + (2 ** args.n_bits_position - 1) * s.ratio("position_cycle", "current_cycle")) * periods
        cycles = per_axis * len(args.axes) * max(1, args.substeps)
        out.append(WorkEstimate("the simulated FRF measurement (--n-bits, --n-bits-position, --periods, "
                                "--settle-periods, --substeps)", cycles, "samples",
                                memory_bytes=cycles * _log_bytes_per_cycle(machine), cpu_s=cycles * rate))
    elif command == "sweep":
        out.append(WorkEstimate(f"--a-deg x --y ({len(args.a_deg)} x {len(args.y)} poses)",
                                len(args.a_deg) * len(args.y), "points"))
        if args.executor == "processes":
            out.append(WorkEstimate(f"--workers {args.workers}", 0, "points",
                                    memory_bytes=args.workers * WORKER_BYTES))
    elif command == "tune" and not isinstance(args.poses, str):
        out.append(WorkEstimate(f"--poses ({len(args.poses)} poses)", len(args.poses), "points"))
    return out


def check_command_work(command: str, args: argparse.Namespace) -> None:
    from .._util.work_limits import check_work

    check_work(work_estimates(command, args), force=bool(getattr(args, "force", False)))
