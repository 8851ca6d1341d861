"""The on-disk entry of a Craig-Bampton modal model: one sealed NPZ of plain numeric arrays
(exudyn's reduced-order data, interfaces, frequencies) and a JSON ``info`` text, written private
(``0600``) and read with ``allow_pickle=False`` (:func:`feeddrive._util.cache.write_cache_arrays`:
the key and the digest of the arrays are checked on read); an entry that is not exactly that is
reported (``CacheWarning``) and rebuilt. Keys and the format number: :mod:`.fem_modal`."""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from .._util.cache import read_cache_arrays, reject_entry, write_cache_arrays

__all__ = ["save_reduced", "load_reduced"]


#: Arrays of exudyn's ``ObjectFFRFreducedOrderInterface`` that the cache keeps (plain numbers).
_REDUCED_ARRAYS = ("modeBasis", "trigList", "massMatrixReduced", "stiffnessMatrixReduced", "infoList",
                   "xRef", "inertiaLocal", "Mtt", "totalMass", "chiU", "chiUtilde", "mPsiTildePsi",
                   "mPsiTildePsiTilde", "mPhitTPsi", "mPhitTPsiTilde", "mXRefTildePsi",
                   "mXRefTildePsiTilde")


def save_reduced(model, path: Path, fmt: int, key: str) -> Path | None:
    """Write the modal model ``model`` (a :class:`~.fem_modal.ModalModel`) to ``path`` as the sealed
    entry of ``key``: one NPZ of plain numeric arrays plus a JSON ``info`` string (no pickle),
    format number ``fmt``.

    Returns the file, or ``None`` if the model holds data the cache does not keep or the cache
    cannot be written (a warning).
    """
    data = model.reduced.GetDictionary()
    if data.get("postProcessingModes"):
        return None  # stress modes are not cached (not used by the simulation)
    names = list(model.interfaces)
    arrays = {
        "info": np.array(json.dumps({"name": model.name, "interfaces": names, "format": fmt,
                                     "n_eigenmodes": int(model.n_eigenmodes),
                                     "modal_damping": float(model.modal_damping),
                                     "rigid_body_node_type": str(data["rigidBodyNodeType"])},
                                    allow_nan=False)),
        "free_free_frequencies": np.asarray(model.free_free_frequencies, dtype=float),
        "eigen_values": np.asarray(model.fem.eigenValues, dtype=float),
        "triangles": np.asarray(model.fem.GetSurfaceTriangles(), dtype=np.int64),
    }
    for k in _REDUCED_ARRAYS:
        arrays[f"reduced_{k}"] = np.asarray(data[k])
    for i, n in enumerate(names):
        arrays[f"nodes_{i}"] = model.interfaces[n].nodes
        arrays[f"weights_{i}"] = model.interfaces[n].weights
    for k, a in arrays.items():
        if k != "info" and a.dtype.kind not in "fiu":
            return None  # not plain numbers: not cached
    return write_cache_arrays(path, arrays, key)


class _BadEntry(ValueError):
    pass


def _numeric(meta, k: str, kind: str, ndim: int | None = None) -> np.ndarray:
    a = np.array(meta[k])
    if a.dtype.kind not in kind or (ndim is not None and a.ndim != ndim):
        raise _BadEntry(f"array {k!r} is {a.dtype} with {a.ndim} dimension(s)")
    if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
        raise _BadEntry(f"array {k!r} holds NaN or inf")
    return a


def load_reduced(name: str, path: Path, fmt: int, key: str):
    """The parts of the modal model ``name`` cached at ``path`` in format ``fmt``: ``(fem, reduced,
    interfaces, n_eigenmodes, free_free_frequencies, modal_damping, load time, True, path)``, or
    None (absent or unreadable entries are rebuilt).

    The entry is read with ``allow_pickle=False``, its seal checked (sealed for ``key``, the
    arrays matching their digest), then its content (plain numeric arrays of consistent shapes,
    JSON metadata); anything else is reported (``CacheWarning``) and rebuilt.
    """
    from exudyn.FEM import FEMinterface, ObjectFFRFreducedOrderInterface

    if not path.is_file():
        return None
    t0 = time.perf_counter()
    meta = read_cache_arrays(path, key)
    if meta is None:
        return None  # damaged or foreign: reported, rebuilt and overwritten
    try:
        raw = np.array(meta["info"])
        if raw.dtype.kind != "U" or raw.ndim != 0:
            raise _BadEntry("'info' is not a text")
        info = json.loads(str(raw))
        if not isinstance(info, dict) or info.get("format") != fmt:
            raise _BadEntry(f"format {info.get('format') if isinstance(info, dict) else info!r}, "
                            f"expected {fmt}")
        interfaces = info["interfaces"]
        n_eig, damping, node_type = info["n_eigenmodes"], info["modal_damping"], info["rigid_body_node_type"]
        if not (isinstance(interfaces, list) and all(isinstance(n, str) for n in interfaces)
                and isinstance(n_eig, int) and isinstance(damping, float) and 0.0 <= damping < 1.0
                and isinstance(node_type, str) and node_type.startswith("NodeType.")):
            raise _BadEntry("metadata of the wrong types")
        ff = _numeric(meta, "free_free_frequencies", "f", 1)
        ev = _numeric(meta, "eigen_values", "f", 1)
        trigs = _numeric(meta, "triangles", "iu", 2)
        data = {k: _numeric(meta, f"reduced_{k}", "fiu") for k in _REDUCED_ARRAYS}
        sets = [(n, _numeric(meta, f"nodes_{i}", "iu", 1), _numeric(meta, f"weights_{i}", "f", 1))
                for i, n in enumerate(interfaces)]
        n_dof = data["xRef"].size
        if (data["infoList"].shape != (6,) or data["modeBasis"].ndim != 2
                or data["modeBasis"].shape[0] != n_dof or n_dof % 3
                or any(idx.size and (idx.min() < 0 or idx.max() >= n_dof // 3) for _, idx, _ in sets)
                or (trigs.size and (trigs.min() < 0 or trigs.max() >= n_dof // 3))):
            raise _BadEntry("array shapes or node numbers do not fit together")
        reduced = ObjectFFRFreducedOrderInterface()
        data["totalMass"] = float(data["totalMass"])
        data["rigidBodyNodeType"] = node_type
        data["postProcessingModes"] = {}
        data["infoList"] = [int(v) for v in data["infoList"]]
        reduced.SetWithDictionary(data)
        reduced.massMatrixFFRFreduced = np.zeros((reduced.nODE2FFRFreduced, reduced.nODE2FFRFreduced))
        reduced.massMatrixFFRFreduced[0:3, 0:3] = reduced.Mtt
        reduced.massMatrixFFRFreduced[reduced.nODE2rigid:, reduced.nODE2rigid:] = reduced.massMatrixReduced
    except (KeyError, ValueError, TypeError) as exc:
        reject_entry(path, f"{type(exc).__name__}: {exc}")
        return None  # unreadable entry: rebuilt and overwritten
    fem = FEMinterface()
    fem.nodes = {"Position": np.asarray(reduced.xRef).reshape(-1, 3)}
    fem.surface = [{"Name": name, "Trigs": trigs}]
    fem.nodeSets = [{"Name": n, "NodeNumbers": i, "NodeWeights": w, "type": "boundary"} for n, i, w in sets]
    fem.modeBasis = {"matrix": reduced.modeBasis, "type": "HCBmodes"}
    fem.eigenValues = ev
    fem.metaData = {"source": f"feeddrive cache {path.name}"}
    return fem, reduced, interfaces, n_eig, ff, damping, time.perf_counter() - t0, True, path
