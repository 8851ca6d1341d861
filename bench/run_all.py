"""Run every benchmark script in this folder, one after the other, in fresh processes.

Usage: ``python bench/run_all.py [name ...]`` (names without ``bench_`` and ``.py``).
Each script prints its own figures; nothing here asserts on time.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def main(argv: list[str]) -> int:
    here = Path(__file__).resolve().parent
    scripts = sorted(here.glob("bench_*.py"))
    if argv:
        wanted = {f"bench_{a}.py" for a in argv}
        scripts = [s for s in scripts if s.name in wanted]
    status = 0
    for script in scripts:
        print(f"=== {script.name}", flush=True)
        status |= subprocess.call([sys.executable, str(script)])
    return status


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
