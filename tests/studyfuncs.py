"""Test-only study functions (importable by worker processes and Dask workers: the tests put this
folder on ``sys.path`` / ``PYTHONPATH``). Not part of the package."""
from __future__ import annotations

import os
import time
import uuid
from pathlib import Path


def _mark(settings: dict, tag: str) -> None:
    """One marker file per computation, if ``settings["marker_dir"]`` is given."""
    folder = settings.get("marker_dir")
    if folder:
        Path(folder).mkdir(parents=True, exist_ok=True)
        (Path(folder) / f"{tag}-{os.getpid()}-{uuid.uuid4().hex}.mark").write_text(tag)


def inertia_metrics(machine, settings):
    """Metrics that follow exactly from the case: bridge inertia, a Y1 gain and a settings scale."""
    _mark(settings, f"{machine.bridge.inertia!r}")
    scale = float(settings.get("scale", 1.0))
    return {"J_L_scaled": scale * machine.bridge.inertia,
            "K_v_Y1": machine.drives["Y1"].control.K_v,
            "ratio": machine.bridge.inertia / machine.slide.mass}


def fail_above(machine, settings):
    """Raises for a bridge inertia above ``settings["limit"]``."""
    _mark(settings, "f")
    if machine.bridge.inertia > settings["limit"]:
        raise RuntimeError(f"inertia {machine.bridge.inertia:g} above limit {settings['limit']:g}")
    return {"J_L": machine.bridge.inertia}


def bad_return(machine, settings):
    """Returns a value that is not a dict of metrics."""
    return [1.0, 2.0]


def sleepy(machine, settings):
    """Sleeps ``settings["sleep"]`` s per case; one marker per computation."""
    _mark(settings, f"{machine.bridge.inertia!r}")
    time.sleep(float(settings.get("sleep", 0.2)))
    return {"J_L": machine.bridge.inertia, "twice": 2.0 * machine.bridge.inertia}


def crash_above(machine, settings):
    """Kills its own process (as a crash in compiled code would) above ``settings["limit"]``."""
    if machine.bridge.inertia > settings["limit"]:
        os._exit(3)
    return {"J_L": machine.bridge.inertia}


def value_metric(machine, settings):
    """One metric ``settings["name"]`` (default ``"x"``) = ``float(settings["value"])`` ("nan", "inf"...)."""
    _mark(settings, "v")
    return {"J_L": machine.bridge.inertia, settings.get("name", "x"): float(settings.get("value", 1.0))}


def undefined_metric(machine, settings):
    """A declared-undefined metric next to a number."""
    from feeddrive._util.undefined import Undefined

    _mark(settings, "u")
    return {"J_L": machine.bridge.inertia, "pm_deg": Undefined("no gain crossover", float("inf"))}


def exits(machine, settings):
    """Calls ``sys.exit`` above ``settings["limit"]``."""
    import sys

    if machine.bridge.inertia > settings["limit"]:
        sys.exit(4)
    return {"J_L": machine.bridge.inertia}


def sleep_above(machine, settings):
    """Sleeps ``settings["long"]`` s above ``settings["limit"]``, else ``settings["short"]`` s; marks."""
    _mark(settings, f"{machine.bridge.inertia!r}")
    long = machine.bridge.inertia > settings["limit"]
    time.sleep(float(settings["long"] if long else settings.get("short", 0.05)))
    return {"J_L": machine.bridge.inertia}


def crash_or_mark(machine, settings):
    """Kills its process above ``settings["limit"]``; else sleeps ``settings["sleep"]`` s and marks."""
    if machine.bridge.inertia > settings["limit"]:
        os._exit(3)
    time.sleep(float(settings.get("sleep", 0.3)))
    _mark(settings, f"{machine.bridge.inertia!r}")
    return {"J_L": machine.bridge.inertia}


def nap(seconds):
    """Executor-level test function: sleeps and returns ``seconds``."""
    time.sleep(seconds)
    return seconds


def nap_or_die(seconds):
    """Executor-level test function: a negative ``seconds`` kills the process, else :func:`nap`."""
    if seconds < 0:
        os._exit(3)
    return nap(seconds)


def phased_metrics(machine, settings):
    """Marks a part of its work as the simulation phase (:mod:`feeddrive._util.phases`)."""
    from feeddrive._util.phases import phase

    n = int(settings.get("n", 1))
    with phase("simulation"):
        acc = 0.0
        for k in range(20000 * n):
            acc += k
    return {"n": float(n), "acc": acc}


def reusing_metrics(machine, settings):
    """Takes an object from a reuse store of the worker (:mod:`feeddrive._util.reuse`)."""
    from feeddrive._util.reuse import reuse_store

    obj = reuse_store("test study object").get(machine.digest(), lambda: {"digest": machine.digest()})
    return {"n": float(settings.get("n", 1)), "same": float(obj["digest"] == machine.digest())}


def forks(machine, settings):
    """Forks; the child returns from the study function too (a library that forks a helper and
    forgets ``os._exit`` in it). Child and parent return different metrics."""
    pid = os.fork()
    return {"J_L": machine.bridge.inertia, "child": 1.0 if pid == 0 else 0.0}


def prints(machine, settings):
    """Writes a lot to stdout and stderr, by Python and by file descriptor."""
    import sys

    for _ in range(int(settings.get("lines", 2000))):
        print("x" * 200)
        print("y" * 200, file=sys.stderr)
    os.write(1, b"raw stdout\n" * 100)
    os.write(2, b"raw stderr\n" * 100)
    return {"J_L": machine.bridge.inertia}


def prints_then_fails(machine, settings):
    """Prints a line by file descriptor, then raises."""
    os.write(1, b"last words of the study function\n")
    raise RuntimeError("failed after printing")


_OWN_FILES: dict = {}   # path -> descriptor a study function opened itself (scribbles)


def scribbles(machine, settings):
    """Writes garbage into every file descriptor it can (0 .. ``settings["fds"]``): a library that
    mistakes descriptors, or a study function that writes where it should not. Above
    ``settings["limit"]`` only, so that the study's other cases run clean; below it, with
    ``settings["own_file"]``, appends the inertia to that file through a descriptor of its own
    that the worker's first such case opens and the later ones reuse."""
    if machine.bridge.inertia > settings.get("limit", 0.0):
        for fd in range(int(settings.get("fds", 256))):
            try:
                os.write(fd, b"\x80\x04garbage\x00\xff" * 64)
            except OSError:
                pass
    elif settings.get("own_file"):  # a descriptor of its own, opened by the first case and kept
        if settings["own_file"] not in _OWN_FILES:
            _OWN_FILES[settings["own_file"]] = os.open(settings["own_file"], os.O_WRONLY | os.O_APPEND | os.O_CREAT,
                                                       0o600)
        os.write(_OWN_FILES[settings["own_file"]], f"{machine.bridge.inertia:g}\n".encode())
    return {"J_L": machine.bridge.inertia}


def blas_threads(_item):
    """The thread counts of the BLAS libraries loaded in this worker process (threadpoolctl)."""
    import numpy  # noqa: F401 - its BLAS
    from threadpoolctl import threadpool_info

    return sorted({int(i["num_threads"]) for i in threadpool_info() if i["user_api"] == "blas"})
