"""One move of the reference machine with plots: paper Fig. 5 style, joint Y and A move.

Run ``python examples/move_with_plots.py [OUT_DIR]``: prints the peak following errors and writes
``trace.csv``, ``metrics.json`` and ``move.png`` (default ``results/examples/move``).
"""
import sys

import feeddrive as fd


def main(out_dir="results/examples/move", y_end=0.01, a_end_deg=3.0, model="rigid"):
    m = fd.load_machine("reference")
    sim = fd.Simulation(m, pose=fd.Pose(y=0.0, a_deg=0.0), model=model)
    res = sim.move(y=y_end, a_deg=a_end_deg, feedforward="poly_exact", t_settle=0.15)
    t, e = res.following_error("Y")
    print(f"Y peak following error {1e6 * abs(e).max():.3f} um, "
          f"A {res.metrics()['A']['peak_following_error'] * 206264.8:.3f} arcsec, engine {res.engine}")
    res.save(out_dir)
    return res


if __name__ == "__main__":
    main(*sys.argv[1:2])
