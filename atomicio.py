"""Atomic file writes: write to a temporary file in the target folder, then rename.

A reader never sees a half-written file, and an interrupted writer leaves the old file (or none).
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["atomic_write_bytes", "atomic_write_text", "atomic_save_figure", "new_figure"]


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; parent folders are created. Returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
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


def atomic_write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write_bytes`)."""
    return atomic_write_bytes(path, text.encode(encoding))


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
