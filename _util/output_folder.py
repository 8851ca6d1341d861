"""Output folders that hold one run: written into a staging folder beside the target, swapped in
when complete, with a manifest of what was written.

Every file a command or a result's ``save`` writes goes through :func:`write_output_folder` (one
step) or :func:`output_run` (several steps, e.g. a study that writes as it goes; the command line
opens one per command). The guarantees:

* **One run per folder.** The run is written into ``.<name>.writing-<pid>-<token>`` beside the
  target ``<name>``; when it completes, a ``manifest.json`` (the files with their sizes and
  SHA-256, what produced them, ``"status": "complete"``) is added and the staging folder takes the
  target's place in one exchange of two folder entries (``renameat2(RENAME_EXCHANGE)`` where the
  platform has it, else two renames). No file of an earlier run stays beside the new ones.
* **A failed run leaves the previous one whole.** A failure or an interrupt moves what was
  finished to ``<name>.partial`` (its manifest says ``"status": "partial"`` and why); the target is
  not touched. A run that wrote nothing leaves no folder at all.
* **Nothing is deleted that feeddrive did not write.** The target must be absent, an empty
  folder, or a folder whose every file is listed in its feeddrive manifest; anything else (a file,
  ``.``, the home folder, a folder with other files) is refused with :class:`OutputFolderError`
  before any work. The same holds for an existing ``<name>.partial``.
* **Every CSV says what produced it.** Each ``*.csv`` written in a run gets ``# key: value``
  header lines: ``feeddrive`` (the version), the facts given to the call (machine digest, pose,
  model, engine, ...) and those of the enclosing run (the command). Keys the file already states
  in its own leading comment lines are not repeated. Readers of these files skip lines starting
  with ``#``.
* **Leftovers of killed runs** (staging folders of processes that no longer exist) are removed
  when the next run for the same target starts.

Calls nest: a :func:`write_output_folder` (or :func:`output_run`) for the target of an open run,
or for a folder inside it, writes into that run's staging folder and is committed with it.
"""
from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import functools
import inspect
import ctypes
import ctypes.util
import errno
import hashlib
import json
import os
import secrets
import shutil
import signal
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, TypeVar

__all__ = ["OutputFolderError", "OutputRun", "output_run", "write_output_folder", "output_writer",
           "output_facts", "check_output_folder", "final_path", "MANIFEST", "partial_folder"]

T = TypeVar("T")

#: file name of the manifest in every output folder
MANIFEST = "manifest.json"
#: format tag of the manifest
MANIFEST_FORMAT = "feeddrive-output-1"

_ACTIVE: contextvars.ContextVar[tuple["OutputRun", ...]] = contextvars.ContextVar("feeddrive_output_runs",
                                                                                     default=())


class OutputFolderError(ValueError):
    """An output folder cannot be used (a file, or a folder holding files feeddrive did not write)."""


def partial_folder(target: str | os.PathLike) -> Path:
    """Where the finished parts of a failed run for ``target`` go: ``<target>.partial``."""
    target = _absolute(target)
    return target.with_name(target.name + ".partial")


def _absolute(path: str | os.PathLike) -> Path:
    p = Path(path).expanduser()
    return Path(os.path.abspath(p if p.is_absolute() else Path.cwd() / p))


def _read_manifest(folder: Path) -> dict | None:
    """The manifest of ``folder`` if it is a feeddrive manifest, else None."""
    try:
        data = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT or not isinstance(data.get("files"), dict):
        return None
    return data


def _files_below(folder: Path) -> list[str]:
    """Every file (and symbolic link) below ``folder``, as POSIX paths relative to it, sorted."""
    out = []
    for root, dirs, files in os.walk(folder):
        rel = Path(root).relative_to(folder)
        for name in files:
            out.append((rel / name).as_posix())
        for name in dirs:
            if os.path.islink(os.path.join(root, name)):
                out.append((rel / name).as_posix())
    return sorted(out)


def _signatures(folder: Path) -> dict[str, tuple[int, int]]:
    """``(mtime_ns, size)`` of every file below ``folder``, by relative path ({} if absent)."""
    out = {}
    if not folder.is_dir():
        return out
    for rel in _files_below(folder):
        try:
            st = (folder / rel).lstat()
        except OSError:
            continue
        out[rel] = (st.st_mtime_ns, st.st_size)
    return out


def check_output_folder(target: str | os.PathLike, what: str = "output folder") -> Path:
    """Check that ``target`` may be replaced by a run of feeddrive; its absolute path.

    Raises
    ------
    OutputFolderError
        ``target`` is a file, the current folder or one that contains it, the home folder or the
        root, or a folder holding a file that no feeddrive manifest in it lists.
    """
    p = _absolute(target)
    cwd = _absolute(Path.cwd())
    if p == Path(p.anchor) or p == _absolute(Path.home()) or p == cwd or p in cwd.parents:
        raise OutputFolderError(f"{what} {os.fspath(target)!r} is {'the current folder or holds it' if p == cwd or p in cwd.parents else 'the home folder or the root'}; "
                                f"expected a folder of its own for the results (e.g. results/run1)")
    if p.is_symlink() or (p.exists() and not p.is_dir()):
        kind = "a symbolic link" if p.is_symlink() else "not a folder"
        raise OutputFolderError(f"{what} {os.fspath(target)!r} is {kind}; expected a folder (new, empty, "
                                f"or written by feeddrive)")
    below = next((q for q in p.parents if q.exists() or q.is_symlink()), None)   # none below a file
    if below is not None and not below.is_dir():
        raise OutputFolderError(f"{what} {os.fspath(target)!r} cannot be made: {str(below)!r} is not a folder")
    if not p.exists():
        return p
    try:
        present = _files_below(p)
    except OSError as exc:
        raise OutputFolderError(f"{what} {os.fspath(target)!r} cannot be read ({exc.strerror or exc})") from None
    if not present:
        return p
    manifest = _read_manifest(p)
    listed = set(manifest["files"]) | {MANIFEST} if manifest else set()
    for rel in {Path(f).parent for f in present if f not in listed and f.endswith("/" + MANIFEST)}:
        inner = _read_manifest(p / rel)   # a run written into a sub-folder of a run: feeddrive's files too
        if inner:
            listed |= {(rel / f).as_posix() for f in (*inner["files"], MANIFEST)}
    foreign = [f for f in present if f not in listed]
    if foreign:
        more = f" and {len(foreign) - 1} more" if len(foreign) > 1 else ""
        why = ("has no feeddrive manifest" if manifest is None else "lists other files in its manifest")
        raise OutputFolderError(f"{what} {os.fspath(target)!r} holds files feeddrive did not write "
                                f"({foreign[0]!r}{more}; the folder {why}); expected a new or empty folder or "
                                f"one written by feeddrive: give another --out or move those files away")
    return p


# ---------------------------------------------------------------------------------- swap ---
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _renameat2():
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        f = libc.renameat2
    except (OSError, AttributeError):
        return None
    f.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    f.restype = ctypes.c_int
    return f


_EXCHANGE = _renameat2()


def _exchange(a: Path, b: Path) -> bool:
    """Exchange the folder entries ``a`` and ``b`` atomically; False where the platform cannot."""
    if _EXCHANGE is None:
        return False
    if _EXCHANGE(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _replace_folder(new: Path, target: Path) -> None:
    """Put the folder ``new`` in the place of ``target`` (absent, empty or feeddrive's)."""
    if not target.exists():
        os.rename(new, target)
        return
    if _exchange(new, target):
        shutil.rmtree(new, ignore_errors=True)   # ``new`` now names the previous run
        return
    old = target.with_name(f".{target.name}.old-{os.getpid()}-{secrets.token_hex(4)}")
    os.rename(target, old)
    try:
        os.rename(new, target)
    except BaseException:
        os.rename(old, target)
        raise
    shutil.rmtree(old, ignore_errors=True)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove_leftovers(target: Path) -> None:
    """Remove staging and swap folders beside ``target`` left by processes that no longer exist."""
    parent = target.parent
    try:
        entries = list(parent.iterdir())
    except OSError:
        return
    for e in entries:
        for tag in (".writing-", ".old-"):
            prefix = f".{target.name}{tag}"
            if e.name.startswith(prefix) and e.is_dir() and not e.is_symlink():
                pid = e.name[len(prefix):].split("-", 1)[0]
                if pid.isdigit() and int(pid) != os.getpid() and not _pid_alive(int(pid)):
                    if tag == ".old-" or _read_manifest(e) is not None:
                        shutil.rmtree(e, ignore_errors=True)


# ---------------------------------------------------------------------------------- runs ---
def _version() -> str:
    try:
        from .. import __version__
    except ImportError:  # pragma: no cover - the package is always importable here
        return "unknown"
    return __version__


def _fact_text(value: Any) -> str:
    return " ".join(str(value).split())


@dataclass
class OutputRun:
    """One run being written: ``folder`` is where to write (the staging folder, or a sub-folder of
    an enclosing run's), ``target`` where it will be."""

    target: Path
    folder: Path
    facts: dict = field(default_factory=dict)
    parent: "OutputRun | None" = None
    status: str = "writing"
    partial: Path | None = None
    _headed: dict = field(default_factory=dict, repr=False)
    _target_before: dict = field(default_factory=dict, repr=False)
    _file_facts: dict = field(default_factory=dict, repr=False)

    @property
    def root(self) -> "OutputRun":
        return self if self.parent is None else self.parent.root

    def final(self, path: Path) -> Path:
        """``path`` (inside :attr:`folder`) re-pointed to where it will be after the swap."""
        try:
            return self.target / Path(path).relative_to(self.folder)
        except ValueError:
            return Path(path)

    def all_facts(self) -> dict:
        return {**(self.parent.all_facts() if self.parent else {}), **self.facts}

    # -- CSV headers -------------------------------------------------------------------------
    def signatures(self) -> dict[str, tuple[int, int]]:
        """``(mtime_ns, size)`` of every file below :attr:`folder`, by relative path."""
        return _signatures(self.folder)

    def head_csv_files(self, facts: Mapping[str, Any] | None = None,
                       since: Mapping[str, tuple[int, int]] | None = None) -> None:
        """Give every CSV below :attr:`folder` not yet headed (or rewritten since) the header lines
        of this run's facts and ``facts``; with ``since`` (:meth:`signatures`), only the files
        written after it. The facts of each such file are kept for the manifest."""
        root = self.root
        merged = {"feeddrive": _version(), **self.all_facts(), **dict(facts or {})}
        for rel, sig in self.signatures().items():
            if since is not None and since.get(rel) == sig:
                continue
            path = self.folder / rel
            if root._headed.get(str(path)) == sig:
                continue
            if rel.endswith(".csv"):
                _head_csv(path, merged)
            st = path.stat()
            root._headed[str(path)] = (st.st_mtime_ns, st.st_size)
            root._file_facts[str(path)] = {k: _fact_text(v) for k, v in merged.items()}

    # -- end of the run -----------------------------------------------------------------------
    def _manifest(self, status: str, reason: str | None = None) -> dict:
        files = {}
        for rel in _files_below(self.folder):
            if rel == MANIFEST:
                continue
            p = self.folder / rel
            h = hashlib.sha256()
            with open(p, "rb") as fh:
                for chunk in iter(lambda: fh.read(1 << 20), b""):
                    h.update(chunk)
            files[rel] = {"bytes": p.stat().st_size, "sha256": h.hexdigest()}
            own = {k: v for k, v in self._file_facts.get(str(p), {}).items()
                   if k != "feeddrive" and (k not in self.facts or _fact_text(self.facts[k]) != v)}
            if own:
                files[rel]["facts"] = own
        data = {"format": MANIFEST_FORMAT, "status": status, "feeddrive": _version(),
                "facts": {k: _fact_text(v) for k, v in self.all_facts().items()}, "files": files}
        if reason:
            data["reason"] = _fact_text(reason)
        return data

    def _write_manifest(self, status: str, reason: str | None = None) -> int:
        from .atomicio import atomic_write_json

        data = self._manifest(status, reason)
        atomic_write_json(self.folder / MANIFEST, data, indent=1)
        return len(data["files"])

    def commit(self) -> None:
        """Swap the finished run in place of the target (a run that wrote nothing changes nothing)."""
        with _signals_held():
            self.head_csv_files()
            n = self._write_manifest("complete")
            if n == 0:
                shutil.rmtree(self.folder, ignore_errors=True)
                self.status = "empty"
                return
            check_output_folder(self.target)          # nothing foreign appeared meanwhile
            now = _signatures(self.target)
            if now != self._target_before:
                changed = sorted(set(now.items()) ^ set(self._target_before.items()))[0][0]
                raise OutputFolderError(f"output folder {str(self.target)!r} was changed while the run was "
                                        f"written ({changed!r}): another writer uses it; the run is kept in "
                                        f"{str(partial_folder(self.target))!r}")
            _replace_folder(self.folder, self.target)
            part = partial_folder(self.target)
            if part.is_dir() and _read_manifest(part) is not None:
                try:
                    check_output_folder(part, "folder")
                    shutil.rmtree(part, ignore_errors=True)   # the parts of an earlier failed run
                except OutputFolderError:
                    pass
            self.status = "complete"

    def abort(self, reason: str) -> Path | None:
        """Keep what was finished in ``<target>.partial`` (returned), or nothing if nothing was."""
        with _signals_held():
            try:
                self.head_csv_files()
                n = self._write_manifest("partial", reason)
            except OSError:
                n = 1
            if n == 0:
                shutil.rmtree(self.folder, ignore_errors=True)
                self.status = "empty"
                return None
            part = partial_folder(self.target)
            try:
                check_output_folder(part, "folder")
                _replace_folder(self.folder, part)
            except (OutputFolderError, OSError):
                part = self.folder                      # leave it where it is, under its own name
            self.status = "partial"
            self.partial = part
            return part


@contextlib.contextmanager
def _signals_held():
    """Hold SIGINT and SIGTERM while a run is swapped in (a few renames), then deliver them."""
    held = {signal.SIGINT, signal.SIGTERM}
    try:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    except (AttributeError, OSError, ValueError):  # pragma: no cover - not POSIX, or not the main thread
        old = None
    try:
        yield
    finally:
        if old is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _head_csv(path: Path, facts: Mapping[str, Any]) -> None:
    """Prepend ``# key: value`` lines for the ``facts`` the file's leading comments do not state."""
    from .atomicio import atomic_write_bytes

    raw = path.read_bytes()
    text = raw.decode("utf-8", errors="surrogateescape")
    bom = text.startswith("\ufeff")
    body = text[1:] if bom else text
    stated = set()
    for line in body.splitlines():
        s = line.strip()
        if not s.startswith("#"):
            break
        key, sep, _ = s[1:].partition(":")
        if sep:
            stated.add(key.strip())
    lines = [f"# {k}: {_fact_text(v)}" for k, v in facts.items() if k not in stated]
    if not lines:
        return
    new = "\n".join(lines) + "\n" + body
    atomic_write_bytes(path, new.encode("utf-8", errors="surrogateescape"))


def _active_for(target: Path) -> "tuple[OutputRun, Path, Path] | None":
    """The innermost open run that ``target`` lies in, by its final path or inside its staging
    folder: ``(run, folder to write, final path)``."""
    for run in reversed(_ACTIVE.get()):
        if target == run.target or run.target in target.parents:
            return run, run.folder / target.relative_to(run.target), target
        if target == run.folder or run.folder in target.parents:
            return run, target, run.final(target)
    return None


def final_path(path: str | os.PathLike) -> Path:
    """Where ``path`` will be once the open runs are swapped in (``path`` itself outside them)."""
    p = _absolute(path)
    hit = _active_for(p)
    return p if hit is None else hit[2]


@contextlib.contextmanager
def output_run(out: str | os.PathLike, *, facts: Mapping[str, Any] | None = None) -> Iterator[OutputRun]:
    """Open a run for the output folder ``out`` (see the module docstring); yields an
    :class:`OutputRun` whose ``folder`` is where to write.

    On a normal exit the run is swapped in; on an exception (an interrupt included) the finished
    parts go to ``<out>.partial`` (``run.partial``) and the exception propagates. Inside an open
    run for ``out`` or a folder holding it, the run joins the enclosing one.

    Raises
    ------
    OutputFolderError
        ``out`` cannot be replaced (:func:`check_output_folder`); raised before anything is written.
    """
    target = _absolute(out)
    hit = _active_for(target)
    if hit is not None:
        outer, folder, final = hit
        folder.mkdir(parents=True, exist_ok=True)
        run = OutputRun(target=final, folder=folder, facts=dict(facts or {}), parent=outer)
        token = _ACTIVE.set(_ACTIVE.get() + (run,))
        try:
            yield run
            run.head_csv_files()
        finally:
            _ACTIVE.reset(token)
        return
    target = check_output_folder(out)
    target.parent.mkdir(parents=True, exist_ok=True)
    _remove_leftovers(target)
    staging = target.with_name(f".{target.name}.writing-{os.getpid()}-{secrets.token_hex(4)}")
    staging.mkdir()
    run = OutputRun(target=target, folder=staging, facts=dict(facts or {}), _target_before=_signatures(target))
    try:
        run._write_manifest("writing")
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    token = _ACTIVE.set(_ACTIVE.get() + (run,))
    try:
        try:
            yield run
        finally:
            _ACTIVE.reset(token)
        run.commit()
    except BaseException as exc:
        if run.status == "writing":
            run.abort(f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__)
        raise


def _repoint(obj, run: OutputRun, depth: int = 0):
    """``obj`` with every path into the run's folder re-pointed to its final place: a path, the
    items of dicts, lists and tuples, and the fields of dataclass instances (``obj`` itself when
    nothing in it points into the folder)."""
    if depth > 6:
        return obj
    if isinstance(obj, Path):
        new = run.final(obj)
        return obj if new == obj else new
    if isinstance(obj, dict):
        items = {k: _repoint(v, run, depth + 1) for k, v in obj.items()}
        if all(items[k] is v for k, v in obj.items()):
            return obj
        try:
            return type(obj)(items)
        except TypeError:
            return items
    if isinstance(obj, (list, tuple)) and not hasattr(obj, "_fields"):
        items = [_repoint(v, run, depth + 1) for v in obj]
        return obj if all(a is b for a, b in zip(items, obj)) else type(obj)(items)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        changes = {}
        for f in dataclasses.fields(obj):
            if f.init:
                v = getattr(obj, f.name, None)
                nv = _repoint(v, run, depth + 1)
                if nv is not v:
                    changes[f.name] = nv
        if changes:
            try:
                return dataclasses.replace(obj, **changes)
            except (TypeError, ValueError):  # a dataclass that cannot be rebuilt: left as it is
                return obj
    return obj


def write_output_folder(out: str | os.PathLike, write: Callable[[Path], T], *,
                        facts: Mapping[str, Any] | None = None) -> T:
    """Write one result into the output folder ``out`` through ``write(folder)``.

    Parameters
    ----------
    out : path-like
        The output folder. Afterwards it holds exactly this run (see the module docstring).
    write : callable
        ``write(folder)`` writes the files into ``folder`` (any writer; sub-folders allowed) and
        returns what the caller should return: a :class:`~pathlib.Path`, a dict/list/tuple of
        them, or anything else.
    facts : mapping, optional
        What produced the files (machine digest, pose, model, engine, ...): the header lines of
        every CSV ``write`` leaves, and the manifest's ``facts``.

    Returns
    -------
    What ``write`` returned, every path into ``folder`` re-pointed to the same name under ``out``
    (unless ``out`` itself is a folder being written: a writer called by another writer with the
    folder it was given gets the paths it can read back).

    Raises
    ------
    OutputFolderError
        ``out`` is a file or holds files feeddrive did not write (nothing is written then).
    """
    hit = _active_for(_absolute(out))
    in_staging = hit is not None and hit[1] == _absolute(out) and hit[2] != hit[1]
    with output_run(out) as run:
        before = run.signatures()
        result = write(run.folder)
        run.head_csv_files(facts, since=before)
        if run.parent is None:
            run.facts.update(facts or {})   # a run of its own: the facts are the run's
    # a caller writing inside a staging folder (a writer called by a writer) keeps its own paths
    return result if in_staging else _repoint(result, run)


def output_facts(folder: str | os.PathLike, **facts: Any) -> None:
    """Record what produced the files being written into ``folder`` (the folder a writer was
    given): they head the CSVs written there by the present call."""
    p = _absolute(folder)
    for run in reversed(_ACTIVE.get()):
        if p == run.folder or run.folder in p.parents:
            run.facts.update(facts)
            return


def output_writer(argument: str = "out_dir"):
    """Decorator: the function writes an output folder given as its parameter ``argument``.

    The decorated function is called through :func:`write_output_folder`: its ``argument`` is
    the folder to write into, and the paths it returns (also in the ``files`` dict of a returned
    dataclass) are re-pointed to the output folder. ``None`` for ``argument`` calls it unchanged.
    """
    def decorate(func):
        sig = inspect.signature(func)

        @functools.wraps(func)
        def wrapper(*args, **kwargs):
            bound = sig.bind(*args, **kwargs)
            out = bound.arguments.get(argument)
            if out is None:
                return func(*args, **kwargs)

            def write(folder: Path):
                bound.arguments[argument] = folder
                return func(*bound.args, **bound.kwargs)

            return write_output_folder(out, write)
        return wrapper
    return decorate
