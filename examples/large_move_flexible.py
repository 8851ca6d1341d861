"""A large move of the flexible machine through the fast engine, with its plots.

Y 0.1 -> 0.5 m while A turns 45 -> 200 deg, on the reference machine with its Craig-Bampton
slide and bridge: the s-curve with the standard NC feedforward against the exact feedforward
(the paper's method) and the structure-aware variant aimed at the workpiece. Run
``python examples/large_move_flexible.py [OUT_DIR]``: prints the peak following errors and the
workpiece point's dynamic deviation of each variant and writes, per variant, ``trace.csv``,
``metrics.json`` and ``move.png`` (default ``results/examples/large_move``).

The fast engine identifies the flexible machine from the Exudyn model once (over the travel and
the whole A circle, cached); each move then costs well under a second of CPU time.
"""
import sys
from pathlib import Path

import feeddrive as fd

VARIANTS = ("scurve_standard", "poly_exact", "poly_structural")


def main(out_dir="results/examples/large_move", variants=VARIANTS, show=False):
    m = fd.load_machine("reference")
    sim = fd.Simulation(m, pose=fd.Pose(y=0.1, a_deg=45.0), model="flexible", engine="fast")
    results = {}
    for v in variants:
        res = sim.move(y=0.5, a_deg=200.0, feedforward=v)
        res.save(Path(out_dir) / v)
        print(res)
        results[v] = res
    if show:
        import matplotlib.pyplot as plt

        for res in results.values():
            res.plot()
        plt.show()
    return results


if __name__ == "__main__":
    main(*sys.argv[1:2])
