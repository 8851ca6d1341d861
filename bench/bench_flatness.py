"""Benchmark of feeddrive.flatness: derivation (cold / warm cache), feedforward, t_T optimisation.

Plain script, prints figures; run ``python bench/bench_flatness.py``. The cold derivation uses an
empty temporary cache folder; the warm start reads the code that the cold run stored there.

``python bench/bench_flatness.py forward-check`` measures the feedforward study's forward check
(:func:`feeddrive.studies.feedforward.run_feedforward_study`) on the reference machine and two
machines of its class (``bench/bench_fast_fidelity.py``'s ``heavy`` and ``light``) over three
moves, with the bristle deflections held to :data:`~feeddrive.studies.feedforward.BRISTLE_ATOL_SHARE`
of their pre-sliding ranges and, for comparison, to 1e-12 like the mechanical states: CPU s of
the check and its tracking errors.
"""
from __future__ import annotations

import contextlib
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import feeddrive
from feeddrive.studies import feedforward as feedforward_study
from feeddrive.flatness import YAModel, rest_to_rest
from feeddrive.flatness.codegen import CodeCache
from feeddrive.flatness.transition import optimal_transition_time


def best_of(func, repeats: int) -> float:
    """Shortest wall time of ``repeats`` calls, s."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        func()
        times.append(time.perf_counter() - start)
    return min(times)


FRESH_PROCESS = """
import time
start = time.perf_counter()
import feeddrive
from feeddrive.flatness import YAModel
m = feeddrive.load_machine(feeddrive.reference_machine_path())
YAModel(**m.lumped())
print(time.perf_counter() - start)
"""


def fresh_process_start(cache_folder: str) -> float:
    """Seconds from a new interpreter to a ready YAModel (imports included), given cache folder."""
    env = dict(os.environ, FEEDDRIVE_CACHE=cache_folder)
    out = subprocess.run([sys.executable, "-c", FRESH_PROCESS], env=env, check=True,
                         capture_output=True, text=True)
    return float(out.stdout.strip().splitlines()[-1])


#: the forward check's moves: (Y start, end m; A start, end deg)
FORWARD_MOVES = {"demo": ((0.0, 0.3), (0.0, 90.0)), "issue": ((0.2, 0.35), (60.0, 100.0)),
                 "y_down": ((0.6, 0.15), (120.0, 170.0))}


@contextlib.contextmanager
def _all_states_at_1e_12():
    """The forward check with the bristle deflections held to 1e-12 like the mechanical states."""
    original = feedforward_study.YAModel.simulate

    def tight(self, t, m_y, m_a, x0, rtol=1e-12, atol=1e-12, method="DOP853"):
        return original(self, t, m_y, m_a, x0, rtol=rtol, atol=1e-12, method=method)
    feedforward_study.YAModel.simulate = tight
    try:
        yield
    finally:
        feedforward_study.YAModel.simulate = original


def forward_check() -> None:
    """CPU s and tracking errors of the feedforward study's forward check (module docstring)."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from bench_fast_fidelity import machine_of

    share = feedforward_study.BRISTLE_ATOL_SHARE
    print(f"load {os.getloadavg()[0]:.2f}")
    print(f"{'machine':10s} {'move':7s} {'bristle atol':>22s} {'CPU s':>7s} {'y (m)':>9s} {'phi_L (rad)':>11s}")
    for name in ("reference", "heavy", "light"):
        machine = machine_of(name)
        for move, (y_move, a_move) in FORWARD_MOVES.items():
            for label, bound in ((f"{share:g} of the range", contextlib.nullcontext), ("1e-12", _all_states_at_1e_12)):
                with bound():
                    start = time.process_time()
                    res = feedforward_study.run_feedforward_study(machine, None, y_move, a_move)
                    cpu = time.process_time() - start
                print(f"{name:10s} {move:7s} {label:>22s} {cpu:7.2f} {res.tracking['y']:9.2e} "
                      f"{res.tracking['phi_L']:11.2e}")
    print(f"load {os.getloadavg()[0]:.2f}")


def main() -> None:
    if sys.argv[1:] == ["forward-check"]:
        forward_check()
        return
    with tempfile.TemporaryDirectory() as folder:
        cold = fresh_process_start(folder)
        warm = fresh_process_start(folder)
    print(f"new process to ready YAModel (imports included): cold cache {cold:.2f} s, "
          f"warm cache {warm:.2f} s")
    machine = feeddrive.load_machine(feeddrive.reference_machine_path())
    lumped = machine.lumped()
    damped = dict(lumped, d_N=4e4, d_G=4e3)
    with tempfile.TemporaryDirectory() as folder:
        cache = CodeCache(folder)
        for label, params in (("d_N = d_G = 0", lumped), ("d_N, d_G > 0", damped)):
            start = time.perf_counter()
            model = YAModel(**params, cache=cache)
            cold = time.perf_counter() - start
            start = time.perf_counter()
            degrees = model.relative_degree
            cold_analysis = time.perf_counter() - start
            warm = best_of(lambda: YAModel(**params, cache=cache), 5)
            warm_analysis = best_of(lambda: YAModel(**params, cache=cache).relative_degree, 3)
            print(f"[{label}] cold derivation (EOM, flat parametrisation, code): {cold:.2f} s; "
                  f"relative degree analysis {degrees}: {cold_analysis:.2f} s")
            print(f"[{label}] warm start from cache: {warm * 1e3:.1f} ms "
                  f"(with analysis {warm_analysis * 1e3:.1f} ms)")
            t = np.linspace(0.0, 0.6, 8000)
            Y = rest_to_rest(4, t, 0.05, 0.55, 0.0, 0.3)
            PHI = rest_to_rest(4, t, 0.05, 0.55, 0.0, math.pi / 2)
            evaluation = best_of(lambda: model.feedforward(t, Y, PHI), 20)
            print(f"[{label}] feedforward, 8000 samples: {evaluation * 1e3:.2f} ms")
    model = YAModel(**lumped)
    start = time.perf_counter()
    res = optimal_transition_time(model, (0.0, 0.3), (0.0, math.pi / 2),
                                  machine.axis_limits("Y"), machine.axis_limits("A"))
    elapsed = time.perf_counter() - start
    print(f"demo move y 0 -> 0.3 m, A 0 -> 90 deg (reference machine): t_T = {res.t_T:.6f} s, "
          f"binding {res.binding}, kinematic bound {res.kinematic_bound:.6f} s ({elapsed * 1e3:.0f} ms)")
    lim_a = machine.axis_limits("A")
    fast_a = type(lim_a)(torque=lim_a.torque, speed=lim_a.speed, velocity=50.0, acceleration=500.0,
                         jerk=lim_a.jerk)
    res = optimal_transition_time(model, (0.0, 0.3), (0.0, 0.1), machine.axis_limits("Y"), fast_a)
    print(f"torque-bound move y 0 -> 0.3 m, A 0 -> 0.1 rad (A kinematic limits lifted): "
          f"t_T = {res.t_T:.6f} s, binding {res.binding}")


if __name__ == "__main__":
    main()
