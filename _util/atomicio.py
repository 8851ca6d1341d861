"""Atomic file writes: write to a temporary file in the target folder, then rename; strict JSON;
bounded reads of small input files.

A reader never sees a half-written file, and an interrupted writer leaves the old file (or none);
a writer that is killed leaves its temporary file ``.<name>.<pid>.<random>.tmp``, which the cache
removes (:func:`feeddrive._util.cache.remove_leftovers`) and an output folder's swap never keeps.

Permissions: a result (the default) gets the mode a plain ``open()`` would give it, ``0666`` minus
the process umask (``0644`` under umask 022), so a result folder can be handed on as it is. A cache
entry (``private=True``, see :mod:`feeddrive._util.cache`) is ``0600`` whatever the umask.

Reads: :func:`read_small_text` is the one reader of every input file (machine and study files,
measured data, fit set files, FE files, study tables): it reads a file only if it is a regular
file of at most the size stated for its kind; a FIFO or a link to ``/dev/zero`` is refused before
reading, and a UTF-8 byte-order mark is dropped.

JSON: every JSON file the package writes goes through :func:`json_text`, which refuses NaN and
infinities (they are not JSON) and names where in the object such a value sits; a declared
:class:`~feeddrive._util.undefined.Undefined` value is written as ``null`` and its reason kept.
"""
from __future__ import annotations

import json
import math
import os
import tempfile
import threading
from pathlib import Path

from .undefined import Undefined

__all__ = ["atomic_write_bytes", "atomic_write_text", "atomic_write_json", "atomic_save_figure",
           "json_text", "current_umask", "new_figure", "read_small_text"]

_UMASK_LOCK = threading.Lock()


def current_umask() -> int:
    """The process umask (read from ``/proc`` where it can be, without changing it)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    with _UMASK_LOCK:
        mask = os.umask(0o077)
        os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike, data: bytes, *, private: bool = False) -> Path:
    """Write ``data`` to ``path`` atomically; parent folders are created. Returns the path.

    ``private=False`` (results): mode ``0666 & ~umask``; ``private=True`` (caches): ``0600``, and a
    missing parent folder is created ``0700``.
    """
    path = Path(path)
    if private:
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    else:
        path.parent.mkdir(parents=True, exist_ok=True)
    # the writer's process id in the name: a leftover of a killed write can be told from a running one
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o600 if private else 0o666 & ~current_umask())
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8", *,
                      private: bool = False) -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write_bytes`)."""
    return atomic_write_bytes(path, text.encode(encoding), private=private)


def _plain(obj):
    """``default`` of :func:`json_text`: numpy scalars and arrays, paths; anything else by repr."""
    try:
        import numpy as np
    except ImportError:  # pragma: no cover - numpy is a dependency
        np = None
    if np is not None:
        if isinstance(obj, np.ndarray):
            return obj.tolist()
        if isinstance(obj, np.generic):
            return obj.item()
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if isinstance(obj, (set, frozenset)):
        return sorted(obj, key=repr)
    return repr(obj)


def _first_non_finite(obj, where: str = ""):
    """``(key path, value)`` of the first NaN/inf in ``obj``, or ``None``."""
    if isinstance(obj, float):
        return None if math.isfinite(obj) else (where or "(top level)", obj)
    if isinstance(obj, dict):
        for k, v in obj.items():
            hit = _first_non_finite(v, f"{where}.{k}" if where else str(k))
            if hit:
                return hit
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            hit = _first_non_finite(v, f"{where}[{i}]")
            if hit:
                return hit
    else:
        plain = _plain(obj) if not isinstance(obj, (str, int, type(None))) else None
        if isinstance(plain, (float, list, dict)):
            return _first_non_finite(plain, where)
    return None


def _nulls(obj, where: str, reasons: dict):
    """Copy of ``obj`` with every :class:`Undefined` replaced by ``None`` (reasons by key path)."""
    if isinstance(obj, Undefined):
        reasons[where or "(top level)"] = obj.reason
        return None
    if isinstance(obj, dict):
        return {k: _nulls(v, f"{where}.{k}" if where else str(k), reasons) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_nulls(v, f"{where}[{i}]", reasons) for i, v in enumerate(obj)]
    return obj


def json_text(obj, *, indent: int | None = 1, sort_keys: bool = False, what: str = "JSON") -> str:
    """Strict JSON text of ``obj`` plus a newline (``indent=None``: one line, no newline).

    A declared :class:`~feeddrive._util.undefined.Undefined` value becomes ``null``; when ``obj`` is a
    dict, the reasons go into its key ``"undefined"`` (key path -> reason). Any other NaN or
    infinity raises ``ValueError`` naming ``what`` and the key path of the value.
    """
    reasons: dict[str, str] = {}
    obj = _nulls(obj, "", reasons)
    if reasons and isinstance(obj, dict):
        key = "undefined" if "undefined" not in obj else "undefined_values"
        obj = {**obj, key: reasons}
    try:
        text = json.dumps(obj, indent=indent, sort_keys=sort_keys, allow_nan=False, default=_plain)
    except ValueError:
        hit = _first_non_finite(obj)
        if hit is None:
            raise
        raise ValueError(f"{what}: {hit[0]} is {hit[1]!r}, which JSON cannot hold "
                         f"(expected a finite number or null)") from None
    return text if indent is None else text + "\n"


def atomic_write_json(path: str | os.PathLike, obj, *, indent: int | None = 1,
                      sort_keys: bool = False, private: bool = False) -> Path:
    """Write ``obj`` as strict JSON (:func:`json_text`) to ``path`` atomically."""
    return atomic_write_text(path, json_text(obj, indent=indent, sort_keys=sort_keys, what=str(path)),
                             private=private)


def atomic_save_figure(fig, path: str | os.PathLike, dpi: int = 110, format: str = "png") -> Path:
    """Render the matplotlib figure ``fig`` (``format``, ``dpi``) and write it to ``path`` atomically."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format=format, dpi=dpi)
    return atomic_write_bytes(path, buf.getvalue())


def new_figure(to_file: bool, **kwargs):
    """A matplotlib figure: for a file a plain :class:`~matplotlib.figure.Figure` (no pyplot
    state, any backend, nothing to close), else a pyplot figure that ``plt.show()`` displays.

    The backend is never switched: that is the user's (``MPLBACKEND``, ``matplotlib.use``).
    ``kwargs`` go to the figure (``figsize``, ``layout``, ...).
    """
    if to_file:
        from matplotlib.figure import Figure

        return Figure(**kwargs)
    import matplotlib.pyplot as plt

    return plt.figure(**kwargs)


def read_small_text(path: str | os.PathLike, max_bytes: int, what: str = "file") -> str:
    """The UTF-8 text of a regular file of at most ``max_bytes`` bytes, without a byte-order mark.

    Raises
    ------
    ValueError
        No such file, not a regular file (a directory, FIFO, device or socket), larger than
        ``max_bytes``, unreadable, or not UTF-8; the message says which, without the path (the
        caller names it).
    """
    import stat

    try:
        try:
            st = os.stat(path)
        except FileNotFoundError:
            raise ValueError(f"no such file (expected a {what})") from None
        if not stat.S_ISREG(st.st_mode):
            kind = ("a directory" if stat.S_ISDIR(st.st_mode) else "a FIFO" if stat.S_ISFIFO(st.st_mode)
                    else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else "a socket")
            raise ValueError(f"expected a regular file, got {kind}")
        if st.st_size > max_bytes:
            raise ValueError(f"file of {st.st_size} bytes, expected at most {max_bytes} bytes for a {what}")
        with open(path, "rb") as fh:
            raw = fh.read(max_bytes + 1)
    except OSError as exc:
        raise ValueError(f"cannot read file ({exc.strerror or exc})") from None
    if len(raw) > max_bytes:
        raise ValueError(f"expected at most {max_bytes} bytes for a {what}")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"not UTF-8 text ({exc})") from None
    return text[1:] if text.startswith("\ufeff") else text
