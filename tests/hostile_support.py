"""Helpers shared by the hostile-input tests (tests/test_hostile_*.py): strict JSON reading, the
reference machine with a private cache, a parameter study of tests/studyfuncs.py, the umask, the
marker files of the study functions."""
from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent


def csv_lines(path) -> list[str]:
    """The lines of a CSV file the package wrote, without its ``#`` header lines."""
    return [ln for ln in Path(path).read_text().splitlines() if not ln.startswith("#")]


def strict_json(path):
    def refuse(constant):
        raise AssertionError(f"{path}: bare {constant} is not JSON")

    return json.loads(Path(path).read_text(), parse_constant=refuse)


@pytest.fixture()
def ref(tmp_path, monkeypatch):
    from feeddrive import load_machine, reference_machine_path

    monkeypatch.setenv("FEEDDRIVE_CACHE", str(tmp_path / "cache"))
    return load_machine(reference_machine_path())


def study_of(ref, func, settings=None, **kw):
    from feeddrive.parameter_study.study import ParameterStudy

    return ParameterStudy(f"studyfuncs:{func}", ref, settings=settings or {},
                          grid=kw.pop("grid", {"bridge.inertia": [250.0, 270.0]}), **kw)


@pytest.fixture()
def umask():
    old = os.umask(0o022)
    yield lambda mask: os.umask(mask)
    os.umask(old)


def mode_of(p) -> int:
    return os.stat(p).st_mode & 0o777




def markers(folder: Path) -> list[tuple[str, int]]:
    """(tag, pid) of the marker files the study functions wrote."""
    out = []
    for f in folder.glob("*.mark") if folder.exists() else ():
        tag, pid, _ = f.name[:-5].rsplit("-", 2)
        out.append((tag, int(pid)))
    return out


def alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


