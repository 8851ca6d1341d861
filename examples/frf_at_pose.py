"""Paper Fig. 3 at a pose with a measured FRF overlaid.

The A axis at Y = 0, A = 90 deg: the model's plant (motor speed over motor torque), closed speed
loop and closed position loop, linearised with the discrete controllers closed around the MIMO
plant, and a measured plant FRF drawn on top with its deviation from the model.

Run ``python examples/frf_at_pose.py [MEASURED.csv]``. The file holds the measured plant of the A
axis (columns ``frequency_hz, magnitude_db, phase_deg[, coherence]``, ``#`` comment lines;
:mod:`feeddrive.analysis.measurements`). Without one the example makes a stand-in: the simulated
NC measurement (PRBS at the speed cycle on the Exudyn machine, friction and backlash included,
H1 estimate) of the reference machine with a softer A gear, a machine that is not the model,
taken with an offset speed of 0.1 rad/s, so that the bearings slide through it as the
linearisation has them (at rest they stick on their pre-sliding spring, and at the default
amplitude they stick and slip: docs/mbs_model.md, "Coulomb friction").
Prints the model's speed-loop bandwidth and margins and the plant resonance of model and
measurement; writes the study (``report.md``, ``frf_A.png``, ...) to ``results/examples/frf/study``
(on the command line: ``feeddrive frf --pose Y=0,A=90 --no-simulated --measured A:plant=MEASURED.csv``).
"""
import sys
from pathlib import Path

import feeddrive as fd
from feeddrive.analysis.measurements import MeasuredFRF, write_frf_csv
from feeddrive.studies.frf import run_frf_study
from feeddrive.studies.frf.measurement import MeasurementSettings

POSE = fd.Pose(y=0.0, a_deg=90.0)
#: where the A drive train's resonance of the plant lies, Hz
DRIVE_BAND = (80.0, 200.0)
#: the stand-in measurement's settings: the measuring function's offset speed on A (rad/s, load
#: side), its bearings sliding
STAND_IN = MeasurementSettings(offset_speed={"A": 0.1})


def drive_resonance(f, H) -> float:
    """The most prominent resonance of a plant FRF in :data:`DRIVE_BAND`, Hz."""
    from feeddrive.analysis.metrics import plant_resonances

    return max(plant_resonances(f, H, f_range=DRIVE_BAND), key=lambda r: r.prominence_db).f_hz


def stand_in_measurement(path, gear_factor=0.7, settings=STAND_IN):
    """Write the simulated NC measurement of the A plant of the reference machine with its gear
    stiffness times ``gear_factor`` to ``path`` (the measured-FRF format); returns the path."""
    m = fd.load_machine("reference")
    as_built = m.with_values({"a_axis.gear_stiffness": gear_factor * m.a_axis.gear_stiffness})
    plant = fd.frf(as_built, POSE, axis="A", method="simulated", settings=settings).plant
    frf = MeasuredFRF.from_complex(plant.f, plant.H, plant.coherence, name=Path(path).name, drop_nonfinite=True,
                                   metadata={"source": f"simulated NC measurement, gear stiffness x {gear_factor:g}"})
    return write_frf_csv(path, frf)


def main(measured=None, out_dir="results/examples/frf", settings=STAND_IN, show=False):
    out = Path(out_dir)
    if measured is None:
        measured = stand_in_measurement(out / "measured" / "A_plant.csv", settings=settings)
    res = run_frf_study(fd.load_machine("reference"), out / "study", pose=POSE, axes=("A",), methods=("linearised",),
                        measured={"A:plant": measured})
    mt = res.metrics["A"]["linearised"]
    dev = res.deviations["A:plant:linearised"]
    model, meas = res.results["A"]["linearised"].plant, res.measured["A:plant"]
    print(f"A at {POSE.label()} (rigid model): speed loop bandwidth {mt['A_bw_speed_hz']:.1f} Hz, phase margin "
          f"{mt['A_pm_speed_deg']:.1f} deg, gain margin {mt['A_gm_speed_db']:.1f} dB; drive-train resonance of the "
          f"plant: model {drive_resonance(model.f, model.H):.1f} Hz, measured {drive_resonance(meas.f, meas.H):.1f} Hz "
          f"({dev.n_points} lines, model - measured {dev.magnitude_db_rms:.2f} dB RMS)")
    if show:
        import matplotlib.pyplot as plt

        res.plot(axis="A")
        plt.show()
    return res


if __name__ == "__main__":
    main(*sys.argv[1:2])
