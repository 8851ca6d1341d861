"""On-disk cache location shared by the subpackages (derivations, modal models, study cases, the
fast engine, compiled kernels), and the one format of a cache entry.

The folder is ``$FEEDDRIVE_CACHE`` if set, else ``~/.cache/feeddrive``. Nothing here is global
state beyond that environment lookup: every caller passes the sub-folder it owns.

Caches are private: folders ``0700``, files ``0600``, whatever the umask. Cache content is data
only - JSON and NumPy arrays loaded without pickle - never code.

Entries that cannot lie
-----------------------
Every entry is *sealed*: it carries its key and a SHA-256 digest of the key and of its content,
checked on every read (:func:`write_cache_json` / :func:`read_cache_json` for JSON data,
:func:`write_cache_arrays` / :func:`read_cache_arrays` for named arrays in an ``.npz``). An entry
that is damaged (a byte changed, truncated, not JSON or not a zip), foreign (sealed for another
key, or by no seal at all: an older format or someone else's file) or unreadable counts as
absent: it is reported with a :class:`CacheWarning` naming the file (:func:`reject_entry`) and
the caller computes it again and overwrites it.

A cache that cannot be written (a read-only or full disk, a folder that cannot be created) is a
:class:`CacheWarning` - once per folder and process - and the run goes on without caching.

The temporary files of writes that were killed (``.<name>.<pid>.<random>.tmp``, see
:func:`~feeddrive._util.atomicio.atomic_write_bytes`) and the solver-output captures of killed
commands (``logs/solver-<pid>.txt``) are removed the first time a process uses the folder, when
the process that wrote them no longer runs.
"""
from __future__ import annotations

import hashlib
import io
import json
import os
import re
import stat
import time
import warnings
import zipfile
import zlib
from pathlib import Path
from typing import Any, Mapping

from .atomicio import atomic_write_bytes, json_text

__all__ = ["cache_dir", "stable_hash", "CacheWarning", "reject_entry", "read_cache_json",
           "write_cache_json", "read_cache_arrays", "write_cache_arrays", "content_digest",
           "arrays_digest", "SEAL_FORMAT", "remove_leftovers"]

#: format tag of a sealed entry
SEAL_FORMAT = "feeddrive-cache-entry-1"
#: names of the seal's arrays in an ``.npz`` entry
_NPZ_KEY, _NPZ_DIGEST, _NPZ_FORMAT = "__key__", "__sha256__", "__format__"
#: a temporary file of an atomic write: ``.<name>.<pid>.<random>.tmp``
_TMP = re.compile(r"^\..+\.(\d+)\.[A-Za-z0-9_]+\.tmp$")
#: a temporary file without the writer's process id (older versions): removed after this age, s
_OLD_TMP_AGE = 24 * 3600.0

_cleaned: set[str] = set()
_warned_unwritable: set[str] = set()


class CacheWarning(UserWarning):
    """A cache entry was unusable and is recomputed, or the cache cannot be written."""


def _private_folder(d: Path) -> None:
    d.mkdir(mode=0o700, parents=True, exist_ok=True)
    try:
        st = d.stat()
        if st.st_uid == os.getuid() and stat.S_IMODE(st.st_mode) & 0o077:
            os.chmod(d, 0o700)
    except (OSError, AttributeError):  # pragma: no cover - not POSIX
        pass


def _unwritable(where: Path, exc: BaseException) -> None:
    """Warn once per folder and process that the cache cannot be written there."""
    key = str(where)
    if key in _warned_unwritable:
        return
    _warned_unwritable.add(key)
    reason = getattr(exc, "strerror", None) or str(exc)
    warnings.warn(f"cache folder {where} cannot be written ({reason}): the run goes on without caching there",
                  CacheWarning, stacklevel=3)


def cache_dir(kind: str) -> Path:
    """Return (and create, mode ``0700``) the cache sub-folder ``kind`` (e.g. ``"flatness"``).

    A folder that cannot be created is a :class:`CacheWarning` (the path is returned all the
    same: reads find nothing there, writes warn). The leftovers of killed writes in it are
    removed on the first call of a process (:func:`remove_leftovers`).
    """
    root = Path(os.environ.get("FEEDDRIVE_CACHE", Path.home() / ".cache" / "feeddrive"))
    d = root / kind
    try:
        _private_folder(root)
        _private_folder(d)
    except OSError as exc:
        _unwritable(d, exc)
        return d
    if str(d) not in _cleaned:
        _cleaned.add(str(d))
        remove_leftovers(d)
    return d


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True


def remove_leftovers(folder: str | os.PathLike) -> list[Path]:
    """Remove what killed processes left in the cache folder ``folder``: temporary files of
    atomic writes whose writer no longer runs (or, without its process id, older than a day) and
    solver-output captures ``solver-<pid>.txt`` of commands that no longer run. Returns them."""
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    now = time.time()
    for e in entries:
        try:
            if not e.is_file(follow_symlinks=False):
                continue
            m = _TMP.match(e.name)
            pid = None
            if m:
                pid = int(m.group(1))
            elif e.name.startswith(".") and e.name.endswith(".tmp"):
                if now - e.stat(follow_symlinks=False).st_mtime < _OLD_TMP_AGE:
                    continue
            elif e.name.startswith("solver-") and e.name.endswith(".txt") and e.name[7:-4].isdigit():
                pid = int(e.name[7:-4])
            else:
                continue
            if pid is not None and _pid_alive(pid):
                continue
            os.unlink(e.path)
            removed.append(Path(e.path))
        except OSError:
            continue
    return removed


def stable_hash(obj, length: int = 16) -> str:
    """Deterministic hex digest of a JSON-serialisable object (dict keys sorted, floats by repr)."""
    text = json.dumps(obj, sort_keys=True, default=repr, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:length]


def reject_entry(path: str | os.PathLike, reason: str) -> None:
    """Report the cache entry ``path`` as unusable (a :class:`CacheWarning`); it is recomputed."""
    warnings.warn(f"cache entry {path} ignored and recomputed: {reason}", CacheWarning, stacklevel=3)


# ------------------------------------------------------------------------------ digests ---
def _canonical(data) -> str:
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False, ensure_ascii=False)


def content_digest(key: str, data) -> str:
    """SHA-256 (hex) of the key and the JSON ``data`` (canonical text: keys sorted, no blanks)."""
    return hashlib.sha256(f"{SEAL_FORMAT}\0{key}\0{_canonical(data)}".encode("utf-8")).hexdigest()


def arrays_digest(key: str, arrays: Mapping[str, Any]) -> str:
    """SHA-256 (hex) of the key and the named arrays (names, dtypes, shapes and bytes, by name)."""
    import numpy as np

    h = hashlib.sha256(f"{SEAL_FORMAT}\0{key}\0".encode("utf-8"))
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}\0{a.dtype.str}\0{a.shape}\0".encode("utf-8"))
        h.update(a.tobytes())
    return h.hexdigest()


# ------------------------------------------------------------------------------ entries ---
def _write(path: Path, data: bytes) -> Path | None:
    try:
        return atomic_write_bytes(path, data, private=True)
    except OSError as exc:
        _unwritable(path.parent, exc)
        return None


def write_cache_json(path: str | os.PathLike, obj, key: str, indent: int | None = None) -> Path | None:
    """Write the JSON data ``obj`` as the sealed entry of ``key`` (atomically, ``0600``).

    Returns the path, or None when the cache cannot be written (a :class:`CacheWarning`).
    """
    path = Path(path)
    text = json_text(obj, indent=None, what=str(path))      # strict: no NaN; Undefined -> null
    data = json.loads(text)
    entry = {"format": SEAL_FORMAT, "key": key, "sha256": content_digest(key, data), "data": data}
    return _write(path, json_text(entry, indent=indent, what=str(path)).encode("utf-8"))


def _entry_bytes(path: Path) -> bytes | None:
    """The bytes of the cache entry ``path``; None if absent, or unreadable (then with a
    :class:`CacheWarning` naming it). Only a regular file is read (opened without following a
    symbolic link and without blocking: a FIFO or a link to ``/dev/zero`` in the cache would hang
    or fill the memory)."""
    try:
        return _regular_file_bytes(path)
    except OSError as exc:
        reject_entry(path, f"unreadable ({exc.strerror or exc})")
        return None


def _regular_file_bytes(path: Path) -> bytes | None:
    """The bytes of the regular file ``path``, None if absent; ``OSError`` saying what it is else."""
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
    try:
        fd = os.open(path, flags)
    except (FileNotFoundError, NotADirectoryError):
        return None
    except OSError as exc:
        if os.path.islink(path):
            raise OSError(exc.errno, "a symbolic link, not a cache entry") from None
        raise
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = "a directory" if stat.S_ISDIR(st.st_mode) else "a FIFO" if stat.S_ISFIFO(st.st_mode) else \
                "a device or socket"
            raise OSError(0, f"{kind}, not a regular file")
        with os.fdopen(fd, "rb", closefd=False) as fh:
            return fh.read()
    finally:
        os.close(fd)


def read_cache_json(path: str | os.PathLike, key: str):
    """The data of the sealed JSON entry of ``key`` at ``path``; None if absent, or unusable
    (damaged, foreign, unreadable: then with a :class:`CacheWarning` naming the file)."""
    path = Path(path)
    raw = _entry_bytes(path)
    if raw is None:
        return None

    def refuse(constant):
        raise ValueError(f"{constant} is not JSON")

    try:
        entry = json.loads(raw.decode("utf-8"), parse_constant=refuse)
    except (ValueError, RecursionError) as exc:   # UnicodeDecodeError is a ValueError
        reject_entry(path, f"not valid JSON ({' '.join(str(exc).split())[:200]})")
        return None
    if not isinstance(entry, dict) or entry.get("format") != SEAL_FORMAT or "data" not in entry:
        reject_entry(path, "not a sealed feeddrive cache entry (an older format, or another program's file)")
        return None
    if entry.get("key") != key:
        reject_entry(path, f"sealed for another key ({str(entry.get('key'))[:40]!r}, expected {key!r})")
        return None
    try:
        digest = content_digest(key, entry["data"])
    except (ValueError, TypeError) as exc:
        reject_entry(path, f"content not canonical JSON ({exc})")
        return None
    if entry.get("sha256") != digest:
        reject_entry(path, "its content does not match its digest (the file was changed or damaged)")
        return None
    return entry["data"]


def write_cache_arrays(path: str | os.PathLike, arrays: Mapping[str, Any], key: str) -> Path | None:
    """Write the named numeric or text arrays as the sealed ``.npz`` entry of ``key``
    (atomically, ``0600``; no object arrays). Returns the path, or None when the cache cannot
    be written (a :class:`CacheWarning`)."""
    import numpy as np

    path = Path(path)
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    bad = [k for k, a in arrays.items() if a.dtype.kind not in "biufcUS" or k.startswith("__")]
    if bad:
        raise ValueError(f"cache entry {path}: array {bad[0]!r} is not plain data (dtype "
                         f"{arrays[bad[0]].dtype}) or uses a reserved name")
    seal = {_NPZ_FORMAT: np.array(SEAL_FORMAT), _NPZ_KEY: np.array(key),
            _NPZ_DIGEST: np.array(arrays_digest(key, arrays))}
    buf = io.BytesIO()
    np.savez(buf, **arrays, **seal)
    return _write(path, buf.getvalue())


def read_cache_arrays(path: str | os.PathLike, key: str) -> dict | None:
    """The arrays of the sealed ``.npz`` entry of ``key`` at ``path`` (read without pickle);
    None if absent, or unusable (then with a :class:`CacheWarning` naming the file)."""
    import numpy as np

    path = Path(path)
    raw = _entry_bytes(path)
    if raw is None:
        return None
    try:
        with np.load(io.BytesIO(raw), allow_pickle=False) as f:
            arrays = {k: f[k].copy() for k in f.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        reject_entry(path, f"unreadable ({type(exc).__name__}: {' '.join(str(exc).split())[:200]})")
        return None
    fmt, stored, digest = (arrays.pop(k, None) for k in (_NPZ_FORMAT, _NPZ_KEY, _NPZ_DIGEST))
    if fmt is None or stored is None or digest is None or str(fmt) != SEAL_FORMAT:
        reject_entry(path, "not a sealed feeddrive cache entry (an older format, or another program's file)")
        return None
    if str(stored) != key:
        reject_entry(path, f"sealed for another key ({str(stored)[:40]!r}, expected {key!r})")
        return None
    if str(digest) != arrays_digest(key, arrays):
        reject_entry(path, "its content does not match its digest (the file was changed or damaged)")
        return None
    return arrays
