"""The on-disk cache of the fast engine: the identification at the poses of a grid (keyed on the
digest of the machine without what it does not see, :func:`identified_digest`, the model, the grid,
Y of the poses and :data:`CACHE_VERSION`) and the data derived from it (sampled tables, validity),
keyed on the settings they depend on too. The identification and the tables are built by one
process at a time (:mod:`feeddrive._util.build_lock`): a second process that misses the same entry
waits and reads the first one's.

Every entry is one sealed file (:mod:`feeddrive._util.cache`: its key and the digest of its
content, checked on read): arrays in an ``.npz`` read with ``np.load(allow_pickle=False)``, JSON
for the validity. A damaged, truncated or foreign entry is reported with a ``CacheWarning``
naming the file and computed again; a cache that cannot be written is a warning. Bump
:data:`CACHE_VERSION` when anything the identification computes changes (equilibrium, holding
torques, linearisation).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..._util.atomicio import json_text
from ..._util.build_lock import exclusive_entry
from ..._util.cache import cache_dir, read_cache_arrays, read_cache_json, stable_hash, write_cache_arrays, write_cache_json
from ...config.pose import Pose

__all__ = ["CACHE_VERSION", "identified_digest", "identification_file", "identify_grid", "derived_file", "derived_key", "load_derived",
           "store_derived", "load_validity", "store_validity"]


#: version of the cached identification data (6: one sealed entry per identification; 7: the
#: equilibrium solved with the friction connectors off, their bristles stuck unloaded at it; 8: the
#: velocity-quadratic forces of the rigid motions, ``Q_AA`` and ``Q_AY``)
CACHE_VERSION = 8

#: the identified quantities of one pose, stacked over the grid
POSE_FIELDS = ("M", "K", "D", "B", "C_q", "C_v", "w0", "u0", "y0", "axis_centre", "Q_AA", "Q_AY")


def identified_digest(machine) -> str:
    """The digest of what an identification of ``machine`` depends on: the machine without its
    Coulomb friction and with every drive's position loop on its motor encoder.

    The identification leaves the guides' and bearings' friction contacts out (the static
    equilibrium is solved with them off, the linearisation holds no bristle): the fast engine adds
    the machine's friction elements as channels of its own loop at run time
    (:meth:`~.engine.FastMachine.friction_elements`). Which encoder a position
    loop closes on (``position_feedback``) is the controller bank's choice: the mechanics, the
    equilibrium (the load-side measuring points read the pose either way) and the measured outputs
    are the same. So machines that differ only in these share one identification, its tables and
    its validity check."""
    return machine.without_coulomb_friction().with_values(
        {f"drives.{n}.position_feedback": "motor" for n in machine.drives}).digest()


def _identification_key(machine, model: str, grid, y_ref: float) -> str:
    return stable_hash({"machine": identified_digest(machine), "model": model,
                        "grid_deg": [round(math.degrees(a), 9) for a in grid],
                        "y_ref": y_ref, "version": CACHE_VERSION})


def identification_file(machine, model: str, grid, y_ref: float) -> Path:
    """The cache entry of the identification of ``machine`` at the poses ``grid`` (A, rad) at
    ``y_ref`` (m)."""
    return cache_dir("fast_engine") / f"ident-{_identification_key(machine, model, grid, y_ref)}.npz"


def identify_grid(machine, model: str, grid, y_ref: float):
    """Identification at each pose of ``grid`` (A, rad) at ``y_ref``: stacked arrays and meta data,
    from the cache (a sealed entry of data only) when it holds them."""
    from .identify import identify_pose

    key = _identification_key(machine, model, grid, y_ref)
    path = cache_dir("fast_engine") / f"ident-{key}.npz"

    def read():
        data = read_cache_arrays(path, key)
        return data if data is not None and "info" in data else None

    with exclusive_entry(path, read) as data:   # a second process waits for this one's entry
        if data is not None:
            info = json.loads(str(data.pop("info")))
            return data, info
        ids = [identify_pose(machine, Pose.from_radians(y_ref, float(a)), model) for a in grid]
        data = {k: np.stack([getattr(i, k) for i in ids]) for k in POSE_FIELDS}
        data["rigid_y"] = ids[0].rigid_y
        data["rigid_a"] = ids[0].rigid_a
        data["cond_V"] = np.array([i.cond_V for i in ids])
        info = {"outputs": list(ids[0].outputs), "inputs": list(ids[0].inputs), "names": list(ids[0].names)}
        write_cache_arrays(path, {**data, "info": np.array(json_text(info, indent=None))}, key)
    return data, info


def derived_key(fm, what: str) -> str:
    """The key of the derived data ``what`` ("tables", "validity") of the identified machine ``fm``
    (a :class:`~.engine.FastMachine`) and the settings it depends on."""
    s = fm.settings
    return stable_hash({"what": what, "machine": identified_digest(fm.machine), "model": fm.model,
                        "grid_deg": [round(math.degrees(a), 9) for a in fm.grid], "y_ref": fm.y_ref,
                        "harmonics": s.harmonics, "table_step_deg": s.table_step_deg, "substeps": s.substeps,
                        "a_range": fm.a_range, "reduction": None if fm.reduction is None else fm.reduction.digest(),
                        "version": CACHE_VERSION})


def derived_file(fm, what: str) -> Path:
    """Cache file of derived data ``what`` of ``fm`` (arrays: ``.npz``; the validity: ``.json``)."""
    suffix = ".json" if what == "validity" else ".npz"
    return cache_dir("fast_engine") / f"{what}-{derived_key(fm, what)}{suffix}"


def load_derived(fm, what: str):
    """The arrays stored as ``what`` for ``fm``, or None (absent, or damaged: then recomputed)."""
    return read_cache_arrays(derived_file(fm, what), derived_key(fm, what))


def store_derived(fm, what: str, arrays: dict) -> None:
    """Store ``arrays`` as ``what`` for ``fm`` (a sealed entry; a warning if it cannot be written)."""
    write_cache_arrays(derived_file(fm, what), arrays, derived_key(fm, what))


def load_validity(fm):
    """The stored validity check of ``fm`` (a dict), or None."""
    data = read_cache_json(derived_file(fm, "validity"), derived_key(fm, "validity"))
    return data if isinstance(data, dict) else None


def store_validity(fm, validity: dict) -> None:
    """Store the validity check of ``fm`` (a sealed entry)."""
    write_cache_json(derived_file(fm, "validity"), validity, derived_key(fm, "validity"))
