"""How the machine changes over its working space: a pose sweep, drawn as maps over Y x A.

At every pose of the grid the machine is built at rest and linearised; its open-loop modes are
tracked from pose to pose by their shapes (a mode keeps its label where two cross), and the
closed loops' bandwidths, peaks and margins are computed per axis. Run
``python examples/pose_sweep_map.py``: prints where the Y and the A drive mode are lowest and highest and
writes ``pose_sweep.csv``, ``map_<name>.png``, ``sweep_<name>.png`` and ``report.md`` to
``results/examples/sweep`` (the same as ``feeddrive sweep --y 0,0.4,0.8 --a-deg 0:180:30``).
"""
import numpy as np

import feeddrive as fd
from feeddrive.studies.sweep import run_pose_sweep


def main(out_dir="results/examples/sweep", y=(0.0, 0.4, 0.8), a_deg=tuple(range(0, 181, 30)), executor="processes",
         show=False):
    res = run_pose_sweep(fd.load_machine("reference"), out_dir, y=y, a_deg=a_deg, executor=executor)
    for axis in ("Y", "A"):
        f = res.grid(f"f_{axis}_drive_tracked_hz")
        (i_lo, j_lo), (i_hi, j_hi) = (np.unravel_index(k, f.shape) for k in (np.nanargmin(f), np.nanargmax(f)))
        print(f"{axis} drive mode (tracked): {f[i_lo, j_lo]:.1f} Hz at Y = {res.y[i_lo]:g} m, A = {res.a_deg[j_lo]:g} "
              f"deg to {f[i_hi, j_hi]:.1f} Hz at Y = {res.y[i_hi]:g} m, A = {res.a_deg[j_hi]:g} deg")
    if show:
        import matplotlib.pyplot as plt

        res.plot(metrics=["f_A_drive_tracked_hz", "A_bw_speed_hz"])
        plt.show()
    return res


if __name__ == "__main__":
    main()
