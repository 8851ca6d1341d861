"""``feeddrive check``: validate a machine file; prints ``OK`` and a short summary (drives, couplings,
cycles, the lumped design model and its ``[lumped]`` overrides, lumped resonances), or the
one-line error naming the key.

The warnings: the machine's physical consistency (:func:`feeddrive.config.checks.machine_findings`),
current-setpoint notches on no drive-train resonance of the flexible model at the reference pose
(:func:`feeddrive.studies.drive_resonances.notch_findings`) and main-sub tensions below the
per-motor side torque of the default moves
(:func:`feeddrive.simulation.moves.side_torque.tension_findings`)."""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..config.machine import Machine
from ..config.reader import load_machine, machine_file
from .args import common_options, machine_path

__all__ = ["add_check_parser", "run_check", "check_summary"]


def _notch_part(m: Machine) -> tuple[dict, list]:
    """The drive-train resonances (Hz per drive, empty without notches) and the notch findings."""
    from ..config.checks import Finding
    from ..studies.drive_resonances import drive_resonances, notch_findings

    if not any(f.type == "notch" for d in m.drives.values() for f in d.control.current_filters):
        return {}, []
    try:
        res = drive_resonances(m)
    except ValueError as exc:  # a machine whose flexible model cannot be built or linearised
        return {}, [Finding("current_filters", f"the notches are not checked: the flexible model at the "
                                               f"reference pose gave: {exc}")]
    return {n: [round(f, 2) for f in v] for n, v in res.frequencies_hz.items()}, notch_findings(m, res)


def check_summary(m: Machine, path: Path) -> dict[str, Any]:
    from ..config.checks import machine_findings
    from ..simulation.moves.side_torque import side_torques, tension_findings
    from ..studies.lumped_modes import lumped_modes

    s = m.sampling
    drives = {ax: list(m.axis_drives(ax)) for ax in ("Y", "A")}
    from ..config.design_model import describe, override_table

    modes_derived = lumped_modes(m, {"parameters": "derived"})
    modes_lumped = lumped_modes(m, {"parameters": "lumped"})
    resonances, notch_warnings = _notch_part(m)
    try:
        sides = side_torques(m)
        tension_warnings = tension_findings(m, sides)
    except ValueError:  # the default moves cannot be planned: one finding says why
        sides, tension_warnings = {}, tension_findings(m)
    return {
        "file": str(path), "machine": m.name, "digest": m.digest(), "drives": drives,
        "gantry": {k: [g.guide, *g.synchronized] for k, g in m.gantry.items()},
        "main_sub": {k: [p.main, p.sub] for k, p in m.main_sub.items()},
        "sampling_s": {"current": s.current_cycle, "speed": s.speed_cycle, "position": s.position_cycle,
                       "interpolator": s.interpolator_cycle},
        "design_model": describe(m), "lumped_overrides": override_table(m),
        "lumped_modes_derived": modes_derived, "lumped_modes_design": modes_lumped,
        "drive_resonances_hz": resonances,
        "side_torques": {k: {"drive": v.drive, "move": v.move, "torque_nm": v.torque, "t_s": v.t,
                             "tension_nm": v.tension,
                             "ratio": v.ratio if v.tension > 0 else None} for k, v in sides.items()},
        "warnings": [str(f) for f in (*machine_findings(m), *notch_warnings, *tension_warnings)],
    }


def run_check(args: argparse.Namespace) -> int:
    path = machine_file(args.file) if args.file else machine_path(args)
    m = load_machine(path)
    info = check_summary(m, path)
    s = m.sampling
    md, ml = info["lumped_modes_derived"], info["lumped_modes_design"]
    rows = info["lumped_overrides"]
    lines = [
        f"OK {path}: machine {m.name!r}, digest {info['digest']}",
        f"  drives: Y: {', '.join(info['drives']['Y'])}; A: {', '.join(info['drives']['A'])}",
        "  gantry: " + ("; ".join(f"{k}: {' + '.join(v)}" for k, v in info["gantry"].items()) or "none")
        + "; main-sub: " + ("; ".join(f"{k}: {' / '.join(v)}" for k, v in info["main_sub"].items()) or "none"),
        f"  cycles: current {s.current_cycle * 1e6:g} us, speed {s.speed_cycle * 1e6:g} us, "
        f"position {s.position_cycle * 1e3:g} ms, interpolator {s.interpolator_cycle * 1e3:g} ms",
        f"  design model: {info['design_model']}",
    ]
    lines.append(f"  lumped modes (detailed data): Y {md['f_Y_hz']:.1f} Hz, A {md['f_A_hz']:.1f} Hz"
                 + (f"; (design model, overrides applied): Y {ml['f_Y_hz']:.1f} Hz, A {ml['f_A_hz']:.1f} Hz"
                    if rows else ""))
    if info["side_torques"]:
        lines.append("  main-sub tension / largest per-motor side torque of the default moves: " + "; ".join(
            f"{k} {v['tension_nm']:g} / {v['torque_nm']:.2f} N m ({v['drive']}, {v['move']})"
            for k, v in info["side_torques"].items()))
    lines += [f"  warning: {w}" for w in info["warnings"]]
    print("\n".join(lines))
    if args.out:
        from .._util.atomicio import atomic_write_json
        from .._util.output_folder import write_output_folder
        out = write_output_folder(args.out, lambda folder: atomic_write_json(folder / "check.json", info),
                                  facts={"machine_digest": info["digest"]})
        print(f"  written: {out}")
    return 0


def add_check_parser(sub) -> argparse.ArgumentParser:
    """Add the ``check`` subcommand to the subparsers ``sub``; its parser."""
    p = sub.add_parser("check", help="validate a machine file",
                       parents=[common_options(None, "also write check.json there")],
                       description="Validate a machine file: prints OK and a short summary (drives, couplings, "
                                   "cycles, the lumped design model and its [lumped] overrides, lumped resonances), or the one-line "
                                   "error naming the key; exits non-zero on an error. Warns where the machine is "
                                   "inconsistent: holding torques, limits, topology, current-setpoint notches more than "
                                   "10 %% from every drive-train resonance of the flexible model at Y = 0, A = 0, "
                                   "main-sub tensions below the per-motor side torque of the default moves.")
    p.add_argument("file", nargs="?", metavar="FILE", help="machine file (same as --machine)")
    p.set_defaults(_run=run_check)
    return p
