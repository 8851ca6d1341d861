"""A study run from the command line with its report: the study function called on the machine,
then ``report.md`` and ``summary.json`` in the output folder (:func:`run_reported`, shared by
``feeddrive feedforward`` and ``feeddrive demo``)."""
from __future__ import annotations

import importlib
import importlib.util
import shlex
import time
from pathlib import Path
from typing import Sequence

from .. import __version__
from .._util.output_folder import MANIFEST, write_output_folder
from ..config.reader import load_machine

__all__ = ["run_reported", "import_optional"]


def import_optional(module: str):
    """Import ``module``; None if it (or its parent package) does not exist."""
    try:
        if importlib.util.find_spec(module) is None:
            return None
    except ModuleNotFoundError:
        return None
    return importlib.import_module(module)


def file_sha256(path: Path) -> str:
    import hashlib
    return hashlib.sha256(path.read_bytes()).hexdigest()


def run_reported(module: str, function: str, machine_path: Path, out: Path, title: str, argv: Sequence[str],
                  **study_kw) -> int:
    """Run ``module.function(machine, out, **study_kw)`` and leave report.md + summary.json in ``out``:
    the result's ``summary()`` (with its text, ``str(result)``, where it has one) and the files the
    study wrote."""
    mod = import_optional(module)
    if mod is None or not hasattr(mod, function):
        raise ValueError(f"the study is not available in this installation ({module}.{function} is missing)")
    machine = load_machine(machine_path)
    started = time.time()

    def write(folder: Path) -> None:
        result = getattr(mod, function)(machine, folder, **study_kw)
        from .._util.atomicio import json_text

        summary = result.summary()
        if type(result).__str__ is not object.__str__:   # the result's own text: printed, and in the summary
            print(str(result))
            summary = {"summary": str(result), **summary}
        else:
            print(json_text(summary).rstrip("\n"))
        # the folder is this run's own (a fresh staging folder): everything in it was made now
        made = sorted(p for p in folder.rglob("*")
                      if p.is_file() and p.name not in ("report.md", "summary.json", MANIFEST))
        figures = [p for p in made if p.suffix.lower() in (".png", ".svg", ".pdf")]
        files = [p for p in made if p not in figures]
        if not (folder / "report.md").is_file():
            from datetime import datetime, timezone

            from ..config.design_model import describe as describe_design_model
            from ..parameter_study.report import write_run_report
            facts = {
                "study": f"`{module}.{function}`",
                "machine": f"`{machine.name}` ({machine.source})",
                "machine file": f"`{machine_path}` (sha256 `{file_sha256(machine_path)[:16]}`)",
                "machine digest": f"`{machine.digest()}`",
                "design model": describe_design_model(machine),
                "package version": f"feeddrive {__version__}",
                "date (UTC)": datetime.fromtimestamp(started, timezone.utc).replace(microsecond=0).isoformat(),
                "wall time": f"{time.time() - started:.1f} s",
                "executor": "serial (this process)",
                "command": "`feeddrive " + " ".join(shlex.quote(a) for a in argv) + "`",
            }
            write_run_report(folder, title=title, facts=facts, summary=summary, figures=figures, files=files)

    write_output_folder(out, write, facts={"machine_digest": machine.digest()})
    print(f"report: {out / 'report.md'}")
    return 0
