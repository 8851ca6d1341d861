"""FRFs of the A axis at a pose (paper Fig. 3), linearised, with the loop figures.

Run ``python examples/frf_at_pose.py``: prints the closed speed-loop bandwidth and margins and
shows the plant, the closed speed loop and the closed position loop.
"""
import feeddrive as fd
from feeddrive.studies.frf import frf_metrics


def main(model="rigid", a_deg=90.0, show=True):
    r = fd.frf("reference", fd.Pose(y=0.0, a_deg=a_deg), axis="A", model=model)
    mt = frf_metrics(r)
    print(f"A at A = {a_deg:g} deg ({model}): speed loop bandwidth {mt['A_bw_speed_hz']:.1f} Hz, "
          f"phase margin {mt['A_pm_speed_deg']:.1f} deg, gain margin {mt['A_gm_speed_db']:.1f} dB")
    if show:
        import matplotlib.pyplot as plt

        r.plot()
        plt.show()
    return mt


if __name__ == "__main__":
    main()
