"""Compiled kernels (numba) whose on-disk cache cannot go stale.

numba's own cache (``cache=True``) checks only the source file of the cached function itself: a
kernel that inlines functions or freezes constants of other modules (the fast engine's loop
inlines the bank's current cycles and the friction law) would be loaded from the cache after one
of those modules changed - an upgraded installation or a switched branch running the old code,
without a word.

:func:`cached_njit` makes the cache a function of every source file a kernel can compile in: the
module that defines the kernels and, transitively, every module of the package it imports at
module level (:func:`kernel_sources`; only module-level imports can put code or constants into a
compiled function). Their SHA-256 (with the numba and Python versions) names the cache folder,
``$FEEDDRIVE_CACHE/numba/<digest>``, set as numba's cache folder while the kernels are decorated
(numba reads it then), with a cache locator of its own (:class:`_DigestFolderLocator`): the
folder holds the compilations of those sources wherever the package lies, so another checkout or
installation of the same sources loads them. A changed source gives another folder, hence a
fresh compilation; the folders of other digests not used for :data:`KEEP_DAYS` days are removed.
A cache folder that cannot be written gives kernels without a disk cache (compiled in every
process) and a :class:`~feeddrive._util.cache.CacheWarning`. A kernel is compiled by one process
at a time (a lock per kernel in its cache folder, :mod:`~feeddrive._util.build_lock`): a second
process that needs it meanwhile waits and loads the first one's compilation.

The digest is computed once per module per process (a few source files: well below a
millisecond each).

The kernels' loops allocate nothing (their scratch arrays come from the caller) and are
compiled without numba's reference counting (``cached_njit(__file__, _nrt=False)``): with it every
array a helper inlined into a loop receives is counted up and down per call (atomic operations),
which for the controller bank's cycle costs ten times its arithmetic. Helpers of the loops:

* :data:`njit_inline` -- a helper inlined into its callers at numba's IR level (plain function
  where numba is not installed);
* :func:`matvec` -- a product whose sums may be reassociated (vectorised) and fused
  (:data:`njit_products`); nothing else is relaxed.
"""
from __future__ import annotations

import ast
import contextlib
import hashlib
import os
import shutil
import sys
import tempfile
import time
import warnings
from functools import lru_cache
from pathlib import Path

import numpy as np

__all__ = ["cached_njit", "kernel_sources", "kernel_digest", "kernel_cache_folder", "KEEP_DAYS", "numba",
           "njit_inline", "njit_products", "matvec", "matvec_stream", "line_rows", "padded_rows", "CACHE_LINE",
           "location_independent"]

try:  # numba is a dependency; without it (a broken installation) the kernels stay Python functions
    import numba
except ImportError:  # pragma: no cover - exercised only without numba
    numba = None

#: the package's root folder (the folder of ``feeddrive/__init__.py``)
PACKAGE_ROOT = Path(__file__).resolve().parents[1]
#: cache folders of other source digests are removed after this many days without use
KEEP_DAYS = 30.0


def _module_file(base: Path, name: str) -> Path | None:
    """The source file of the module ``name`` in the package folder ``base`` (or None)."""
    f = base / f"{name}.py"
    if f.is_file():
        return f
    f = base / name / "__init__.py"
    return f if f.is_file() else None


def _imported_files(path: Path) -> set[Path]:
    """The package's source files imported at module level by the source file ``path``."""
    tree = ast.parse(path.read_bytes(), filename=str(path))
    here = path.parent
    found: set[Path] = set()
    for node in tree.body:
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = here
                for _ in range(node.level - 1):
                    base = base.parent
                parts = node.module.split(".") if node.module else []
            elif node.module and node.module.split(".")[0] == "feeddrive":
                base, parts = PACKAGE_ROOT, node.module.split(".")[1:]
            else:
                continue
            for p in parts[:-1]:
                base = base / p
            if parts:
                target = _module_file(base, parts[-1])
                if target is None:
                    continue
                if target.name == "__init__.py":   # from package import names: modules or the package's names
                    pkg = target.parent
                    for alias in node.names:
                        sub = _module_file(pkg, alias.name)
                        found.add(sub if sub is not None else target)
                else:
                    found.add(target)
            else:  # from . import name
                for alias in node.names:
                    sub = _module_file(base, alias.name)
                    if sub is not None:
                        found.add(sub)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "feeddrive" and len(parts) > 1:
                    base = PACKAGE_ROOT.joinpath(*parts[1:-1])
                    target = _module_file(base, parts[-1])
                    if target is not None:
                        found.add(target)
    return {f.resolve() for f in found}


def kernel_sources(module_file: str | os.PathLike) -> list[Path]:
    """Every source file a kernel defined in ``module_file`` can compile in: the file and,
    transitively, the package's modules it imports at module level; sorted."""
    todo = [Path(module_file).resolve()]
    seen: set[Path] = set()
    while todo:
        f = todo.pop()
        if f in seen:
            continue
        seen.add(f)
        todo.extend(_imported_files(f) - seen)
    return sorted(seen)


@lru_cache(maxsize=None)
def kernel_digest(module_file: str) -> str:
    """SHA-256 (hex, 24 digits) of :func:`kernel_sources` of ``module_file`` (their paths relative to
    the package and their bytes), the numba version and the Python version."""
    h = hashlib.sha256()
    h.update(f"numba {getattr(numba, '__version__', 'none')}; python {sys.version}\0".encode())
    for f in kernel_sources(module_file):
        try:
            rel = f.relative_to(PACKAGE_ROOT).as_posix()
        except ValueError:
            rel = f.as_posix()
        h.update(rel.encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()[:24]


def kernel_cache_folder(module_file: str | os.PathLike) -> Path:
    """The numba cache folder of the kernels of ``module_file``: ``$FEEDDRIVE_CACHE/numba/<digest>``."""
    from .cache import cache_dir

    return cache_dir("numba") / kernel_digest(str(Path(module_file).resolve()))


def _prune(root: Path, keep: Path) -> None:
    """Remove the digest folders of ``root`` other than ``keep`` unused for :data:`KEEP_DAYS`."""
    limit = time.time() - KEEP_DAYS * 86400.0
    try:
        entries = list(root.iterdir())
    except OSError:
        return
    for e in entries:
        try:
            if e != keep and e.is_dir() and not e.is_symlink() and e.stat().st_mtime < limit:
                shutil.rmtree(e, ignore_errors=True)
        except OSError:
            continue


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
        os.utime(folder)                 # in use: not pruned
    except OSError:
        return False
    return True


if numba is not None:
    from numba.core.caching import _CacheLocator

    class _DigestFolderLocator(_CacheLocator):
        """numba's cache locator of the kernels: their digest folder itself, whatever the path of
        the package (numba's own locators add a folder per source path and stamp the index with
        the source file's modification time): a copy of the package elsewhere (another checkout
        or installation of the same sources) loads the same compilations. The digest names the
        sources' content, so it is the index's stamp."""

        def __init__(self, py_func, py_file):
            from numba.core import config

            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = str(config.CACHE_DIR)

        def get_cache_path(self):
            return self._cache_path

        def get_source_stamp(self):
            return os.path.basename(self._cache_path)

        def get_disambiguator(self):
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func, py_file):
            from numba.core import config

            if not config.CACHE_DIR:
                return None
            self = cls(py_func, py_file)
            try:
                self.ensure_cache_path()
            except OSError:
                return None
            return self


def location_independent() -> bool:
    """True if the kernels' disk cache is shared by every copy of their sources wherever it lies
    (:class:`_DigestFolderLocator`: numba takes a cache locator of ours); False without numba or
    where numba has no ``CACHE_LOCATOR_CLASSES`` (a folder per source path then)."""
    if numba is None:
        return False
    from numba.core import config

    return hasattr(config, "CACHE_LOCATOR_CLASSES")


@contextlib.contextmanager
def _numba_cache_folder(folder: Path):
    """numba's cache folder and, where numba takes one (``CACHE_LOCATOR_CLASSES``), the locator
    :class:`_DigestFolderLocator` while the kernels are decorated (numba takes them at decoration);
    other numba versions keep their own locator (a folder per source path in ``folder``)."""
    from numba.core import config

    shared = location_independent()
    previous = config.CACHE_DIR, getattr(config, "CACHE_LOCATOR_CLASSES", None)
    config.CACHE_DIR = str(folder)
    if shared:
        config.CACHE_LOCATOR_CLASSES = f"{__name__}._DigestFolderLocator"
    try:
        yield
    finally:
        config.CACHE_DIR = previous[0]
        if shared:
            config.CACHE_LOCATOR_CLASSES = previous[1]


def cached_njit(module_file: str | os.PathLike, **options):
    """A decorator ``numba.njit(cache=True, **options)`` whose cache is keyed on the sources the
    kernels of ``module_file`` (pass ``__file__``) can compile in (module docstring).

    Without numba the decorated functions stay Python functions. With a cache folder that cannot
    be written, they are compiled without a disk cache (a warning).
    """
    if numba is None:  # pragma: no cover - exercised only without numba
        return lambda f: f
    folder = kernel_cache_folder(module_file)
    if not _writable(folder):
        from .cache import CacheWarning

        warnings.warn(f"numba cache folder {folder} cannot be written: the compiled kernels of "
                      f"{Path(module_file).name} are compiled in every process", CacheWarning, stacklevel=2)
        return numba.njit(cache=False, **options)
    _prune(folder.parent, folder)
    plain = numba.njit(cache=True, **options)

    def decorate(func):
        with _numba_cache_folder(folder):
            dispatcher = plain(func)
        _compile_once(dispatcher, folder / func.__name__)
        return dispatcher
    return decorate


def _compile_once(dispatcher, entry: Path) -> None:
    """Make ``dispatcher``'s compilation of a new signature hold the build lock of ``entry``
    (:func:`~feeddrive._util.build_lock.entry_lock`): a second process that needs the same kernel
    at the same time waits and then loads the first one's compilation from the disk cache (numba
    reads its cache first when it compiles), instead of compiling it too."""
    from .build_lock import entry_lock

    compile_signature = dispatcher.compile

    def compile(sig):
        with entry_lock(entry):
            return compile_signature(sig)
    dispatcher.compile = compile


if numba is not None:
    njit_inline = numba.njit(inline="always", nogil=True)
    #: matvec's own file is all it compiles: numba's own cache check suffices
    njit_products = numba.njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
else:  # pragma: no cover - the kernels stay plain Python functions, and are not used
    def njit_inline(f):
        return f

    njit_products = njit_inline


#: bytes of a cache line: the row length :func:`line_rows` pads a matrix to
CACHE_LINE = 64


def line_rows(n_rows: int, n_cols: int) -> np.ndarray:
    """A zero float64 matrix ``(n_rows, m)`` whose rows start on cache lines: ``m >= n_cols`` the
    next whole number of lines (8 doubles), the base aligned to a line. :func:`matvec` over it
    reads every row in whole lines (a row of 134 doubles straddles lines, and a vector load that
    crosses two costs two); the caller keeps the padding columns, and the vector's, at 0."""
    per_line = CACHE_LINE // 8
    m = -(-int(n_cols) // per_line) * per_line
    buf = np.zeros(int(n_rows) * m + per_line)
    start = (-buf.ctypes.data % CACHE_LINE) // 8
    return buf[start:start + int(n_rows) * m].reshape(int(n_rows), m)


def padded_rows(a) -> np.ndarray:
    """The matrix ``a`` (2-D) in a :func:`line_rows` matrix: its rows in whole cache lines, 0 in
    the padding columns."""
    a = np.asarray(a, float)
    out = line_rows(*a.shape)
    out[:, :a.shape[1]] = a
    return out


@njit_products
def matvec(A, v, out, r0, r1):
    """``out[r0:r1] = A[r0:r1] v`` (rows of ``A``; the sums reassociated, four rows at a time)."""
    C = A.shape[1]
    r4 = r1 - (r1 - r0) % 4
    for r in range(r0, r4, 4):
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        s3 = 0.0
        for c in range(C):
            vc = v[c]
            s0 += A[r, c] * vc
            s1 += A[r + 1, c] * vc
            s2 += A[r + 2, c] * vc
            s3 += A[r + 3, c] * vc
        out[r] = s0
        out[r + 1] = s1
        out[r + 2] = s2
        out[r + 3] = s3
    for r in range(r4, r1):
        s = 0.0
        for c in range(C):
            s += A[r, c] * v[c]
        out[r] = s


@njit_products
def matvec_stream(A, v, out, r0, r1):
    """``out[r0:r1] = A[r0:r1] v`` one row at a time (the sums reassociated): for a matrix beyond
    the first-level cache, read as one stream; on :func:`line_rows` in whole lines. The plant
    product of the fast engine (118 x 136 on the reference machine, 128 kB) takes 0.8 of the time of
    :func:`matvec` this way; a matrix that fits the first-level cache is quicker four rows at a time
    (``bench/bench_fast_engine.py products``)."""
    C = A.shape[1]
    for r in range(r0, r1):
        s = 0.0
        for c in range(C):
            s += A[r, c] * v[c]
        out[r] = s
