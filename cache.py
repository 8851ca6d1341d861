"""On-disk cache location shared by the subpackages (derivations, modal models, study cases).

The folder is ``$FEEDDRIVE_CACHE`` if set, else ``~/.cache/feeddrive``. Nothing here is global
state beyond that environment lookup: every caller passes the sub-folder it owns.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

__all__ = ["cache_dir", "stable_hash"]


def cache_dir(kind: str) -> Path:
    """Return (and create) the cache sub-folder ``kind`` (e.g. ``"flatness"``, ``"modal"``)."""
    root = Path(os.environ.get("FEEDDRIVE_CACHE", Path.home() / ".cache" / "feeddrive"))
    d = root / kind
    d.mkdir(parents=True, exist_ok=True)
    return d


def stable_hash(obj, length: int = 16) -> str:
    """Deterministic hex digest of a JSON-serialisable object (dict keys sorted, floats by repr)."""
    text = json.dumps(obj, sort_keys=True, default=repr, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:length]
