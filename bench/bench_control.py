"""Benchmark of feeddrive.control: cost per ``ControllerBank.step`` for the reference machine.

Plain script, prints figures (microseconds per call); run ``python bench/bench_control.py``.
Measured:

* ``bank.step`` for the six reference drives (gantry, main-sub) with logging every cycle and
  every 16th cycle, and with ``n_cycles = 2, 4`` (per call and per current cycle);
* the split by call type: current loop only, + speed loop (every 2nd), + position loop (16th);
* for comparison, the current-loop cycle alone written vectorised over the drives with numpy
  (the other implementation strategy; the bank uses plain floats per drive);
* the plant-free simulator (bank + linear machine plant) per simulated current cycle;
* the compiled bank (:mod:`feeddrive.control.bank_kernel`, numba) per current cycle, fed the same
  measurements, and its speed-up over ``bank.step`` (skipped without numba).

``bank.step`` figures are the best of five runs (the machine is shared; the load average is
printed); the split is the median over one run.
"""
from __future__ import annotations

import os
import statistics
import time

import numpy as np

from feeddrive import load_machine, reference_machine_path
from feeddrive.control import AxisSetpoints, ControllerBank
from feeddrive.simulation.lumped_plant import machine_plant, simulate_lumped_plant as simulate


def _bank(machine, decimation=1, t_end=2.0):
    sp = [AxisSetpoints("Y", lambda t: 0.05 * np.clip(t, 0.0, 1.0)),
          AxisSetpoints("A", lambda t: 0.2 * np.clip(t, 0.0, 1.0))]
    return ControllerBank.from_machine(machine, sp, t_end=t_end, decimation=decimation, sync_check=False)


def bench_step(machine, decimation=1, n_cycles=1, calls=16000, repeat=5):
    best = float("inf")
    rng = np.random.default_rng(0)
    ang, spd, pos = rng.normal(size=6), rng.normal(size=6), 1e-5 * rng.normal(size=6)
    for _ in range(repeat):
        bank = _bank(machine, decimation)
        Tc = bank.cycle
        step = bank.step
        t0 = time.perf_counter()
        for k in range(calls):
            step(k * n_cycles * Tc, ang, spd, pos, n_cycles)
        best = min(best, (time.perf_counter() - t0) / calls)
    return best * 1e6


def bench_split(machine, calls=32000):
    bank = _bank(machine, 1)
    rng = np.random.default_rng(0)
    ang, spd, pos = rng.normal(size=6), rng.normal(size=6), 1e-5 * rng.normal(size=6)
    Tc = bank.cycle
    times = {"current only": [], "current + speed": [], "current + speed + position": []}
    clock = time.perf_counter_ns
    for k in range(calls):
        t0 = clock()
        bank.step(k * Tc, ang, spd, pos)
        dt = clock() - t0
        key = "current + speed + position" if k % 16 == 0 else ("current + speed" if k % 2 == 0 else "current only")
        times[key].append(dt)
    return {k: statistics.median(v) / 1e3 for k, v in times.items()}


def bench_numpy_current_cycle(n=6, calls=32000):
    """The current-loop cycle (1 + 1 delays, PI with back-calculation, voltage clip, exact RL
    step, cycle mean) vectorised over ``n`` drives with numpy: ~15 array operations."""
    a, b, m, h, kE, kT = (np.full(n, v) for v in (0.9938, 1.24e-4, 0.9969, 6.2e-5, 2.0, 2.0))
    kp, ki, umax = np.full(n, 16.0), np.full(n, 16.0 * 62.5e-6 / 0.01), np.full(n, 734.8)
    i = np.zeros(n); x = np.zeros(n); i_buf = np.zeros(n); u_buf = np.zeros(n)
    i_set, w = np.full(n, 1.0), np.full(n, 0.5)
    t0 = time.perf_counter()
    for _ in range(calls):
        i_m = i_buf.copy(); i_buf[:] = i
        e = i_set - i_m
        u = kp * e + x
        ul = np.clip(u, -umax, umax)
        x += ki * e + (ul - u) * (ki / kp)
        u_app = u_buf.copy(); u_buf[:] = ul
        v = u_app - kE * w
        mean = m * i + h * v
        i = a * i + b * v
        torque = kT * mean
    return (time.perf_counter() - t0) / calls * 1e6


def bench_compiled(machine, decimation=1, calls=16000, repeat=5):
    from feeddrive.control import bank_kernel

    rng = np.random.default_rng(0)
    meas = [np.tile(rng.normal(size=6) * s, (calls, 1)) for s in (1.0, 1.0, 1e-5)]
    bank_kernel.run_measured(_bank(machine, decimation), *(m[:10] for m in meas))  # compile (or load the cache)
    best = float("inf")
    for _ in range(repeat):
        bank = _bank(machine, decimation)
        t0 = time.perf_counter()
        bank_kernel.run_measured(bank, *meas)
        best = min(best, (time.perf_counter() - t0) / calls)
    return best * 1e6


def bench_simulate(machine, t_end=0.5):
    bank = _bank(machine, 1, t_end)
    plant = machine_plant(machine)
    n = int(round(t_end / bank.cycle))
    t0 = time.perf_counter()
    simulate(bank, plant, t_end)
    return (time.perf_counter() - t0) / n * 1e6


def main() -> None:
    machine = load_machine(reference_machine_path())
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print("feeddrive.control bench: reference machine, 6 drives (Y1, Y2 gantry; A 2 x main-sub, gantry)")
    print(f"  bank.step, log every cycle        : {bench_step(machine, 1):6.2f} us/call")
    print(f"  bank.step, log every 16th cycle   : {bench_step(machine, 16):6.2f} us/call")
    for nc in (2, 4):
        us = bench_step(machine, 1, nc, calls=16000 // nc)
        print(f"  bank.step, n_cycles = {nc}           : {us:6.2f} us/call = {us / nc:6.2f} us per current cycle")
    split = bench_split(machine)
    for key, us in split.items():
        print(f"  median, {key:27s}: {us:6.2f} us")
    sched = (8 * split["current only"] + 7 * split["current + speed"] + split["current + speed + position"]) / 16
    print(f"  medians weighted by the schedule  : {sched:6.2f} us/call (8 + 7 + 1 of 16 calls)")
    print(f"  numpy-vectorised current cycle only: {bench_numpy_current_cycle():6.2f} us/cycle (comparison)")
    print(f"  simulate(bank, machine_plant)     : {bench_simulate(machine):6.2f} us per current cycle")
    from feeddrive.control import bank_kernel
    if bank_kernel.available():
        py = bench_step(machine, 1)
        for dec in (1, 16):
            us = bench_compiled(machine, dec)
            print(f"  compiled bank, log every {dec:2d}. cycle: {us:6.3f} us/cycle ({py / us:5.0f} x faster than bank.step)")
    else:
        print("  compiled bank: numba not installed")


if __name__ == "__main__":
    main()
