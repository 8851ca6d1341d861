"""The output folder of a result: the one function every ``save(dir)`` of a result class and every
study's output folder writes through (:func:`write_output_folder`).

``write(folder)`` writes the result's files into ``folder`` (each one atomically,
:mod:`.atomicio`; sub-folders allowed) and returns what ``save`` returns (a path, or a dict, list
or tuple of paths). ``facts`` say what produced the files (``{"machine_digest": ..., "model": ...}``);
a result's CSV writer writes no such ``#`` lines of its own.
"""
from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TypeVar

__all__ = ["write_output_folder"]

T = TypeVar("T")


def write_output_folder(out: str | os.PathLike, write: Callable[[Path], T], *,
                        facts: Mapping[str, object] | None = None) -> T:
    """Write a result's files into the folder ``out`` through ``write(folder)``.

    Parameters
    ----------
    out : path-like
        The output folder (created with its parents when missing; files of other names in it
        stay).
    write : callable
        ``write(folder) -> paths``: writes the files into ``folder`` and returns what was written
        (a path, or a dict, list or tuple of paths, or None).
    facts : mapping, optional
        What produced the files (values ``str()``-ed). This writer creates the folder and runs
        ``write``; it does not record the facts.

    Returns
    -------
    What ``write`` returned.
    """
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    return write(folder)
