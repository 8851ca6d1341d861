"""Where the time of a study went: the CPU seconds of its cases split into set-up, simulation and
metrics (:mod:`feeddrive._util.phases`), for ``summary.json`` (:func:`time_split`) and
``report.md`` (:func:`time_split_lines`).

The first case a worker process runs builds what the later ones reuse (models, the fast engine's
identification, compiled code; :mod:`feeddrive._util.reuse`), so the split is given for the
first case of every worker and for the other cases apart. Cases read from the case cache took no
time in this run and are left out.
"""
from __future__ import annotations

from typing import Any, Mapping, Sequence

from .._util.phases import PHASES

__all__ = ["time_split", "time_split_lines"]


def _stats(rows: Sequence[Mapping[str, float]]) -> dict[str, Any]:
    out: dict[str, Any] = {"cases": len(rows)}
    for p in (*PHASES, "total"):
        vals = [float(r.get(p, 0.0)) for r in rows]
        out[p] = {"sum": sum(vals), "mean": sum(vals) / len(vals) if vals else 0.0,
                  "max": max(vals) if vals else 0.0}
    return out


def time_split(cases: Sequence[Any]) -> dict[str, Any]:
    """The CPU split of the ``cases`` (:class:`~.results.CaseResult`) computed in this run.

    Returns
    -------
    dict
        ``{"unit": "CPU s", "workers": n, "all": S, "first_of_worker": S, "later": S}``, each ``S``
        ``{"cases": n, "<phase>": {"sum", "mean", "max"}, ..., "total": {...}}`` for the phases
        :data:`~feeddrive._util.phases.PHASES`; empty groups have ``cases`` 0.
    """
    timed = [c for c in cases if not c.cached and c.timing.get("cpu")]
    first: dict[str, tuple[int, int]] = {}
    for c in timed:
        w, n = str(c.timing.get("worker", "")), int(c.timing.get("worker_case", 0))
        if w not in first or n < first[w][0]:
            first[w] = (n, c.index)
    firsts = {i for _, i in first.values()}
    rows = {c.index: {**{p: float(c.timing["cpu"].get(p, 0.0)) for p in PHASES},
                      "total": sum(float(v) for v in c.timing["cpu"].values())} for c in timed}
    return {"unit": "CPU s", "workers": len(first), "all": _stats(list(rows.values())),
            "first_of_worker": _stats([r for i, r in rows.items() if i in firsts]),
            "later": _stats([r for i, r in rows.items() if i not in firsts])}


def time_split_lines(split: Mapping[str, Any]) -> list[str]:
    """Markdown lines of the report's section on the time split (``split`` from :func:`time_split`)."""
    if not split or not split["all"]["cases"]:
        return ["No case was computed in this run (all from the cache, or none reached a worker)."]
    lines = [f"CPU seconds per case, {split['all']['cases']} cases computed on {split['workers']} worker"
             f"{'s' if split['workers'] != 1 else ''}; the first case of a worker builds what the later "
             "ones reuse.", "",
             "| cases | n | " + " | ".join(f"{p} mean" for p in PHASES) + " | total mean | total max | total sum |",
             "|:---|---:|" + "---:|" * (len(PHASES) + 3)]
    for key, label in (("first_of_worker", "first of a worker"), ("later", "later"), ("all", "all")):
        g = split[key]
        if not g["cases"]:
            continue
        lines.append(f"| {label} | {g['cases']} | " + " | ".join(f"{g[p]['mean']:.3f}" for p in PHASES)
                     + f" | {g['total']['mean']:.3f} | {g['total']['max']:.3f} | {g['total']['sum']:.1f} |")
    lines += ["", "Per case: `summary.json`, `cases[].timing` (CPU and wall seconds per phase, worker, what "
              "the case built)."]
    return lines
