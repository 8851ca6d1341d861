"""Model updating: fit machine keys to measured FRFs, and write the fitted machine file.

The measurements here come from an identical twin: the reference machine with a stiffer A gear
and a heavier bridge (the "as built" machine whose keys are known), its A plant and closed speed
loop at one pose as the NC's measuring function would record them while A turns slowly
(the lines of a PRBS of 10 bits, with measurement noise on magnitude and phase). The fit starts
from the reference machine, changes the two keys until the linearised FRFs with the discrete
controllers match, and says how well the measurements determine them. Run
``python examples/fit_to_measurements.py``: prints the fitted values against the truth and
writes ``measured/set.toml`` (the set file and its CSVs) and ``fitted/`` (``fitted.toml``,
``fit.json``, ``report.md``, the figures) to ``results/examples/fit``. With your own measurements:
``feeddrive fit set.toml --parameters a_axis.gear_stiffness,bridge.inertia``
(docs/commissioning.md).
"""
from pathlib import Path

import feeddrive as fd
from feeddrive.fitting import write_measurement_set
from feeddrive.fitting.synthetic import synthesize
from feeddrive.studies.frf.measurement import MeasurementSettings

#: the as-built machine: the reference machine's keys times these factors
TRUTH = {"a_axis.gear_stiffness": 1.25, "bridge.inertia": 1.15}
POSE = fd.Pose(y=0.2, a_deg=30.0)


def main(out_dir="results/examples/fit", noise_db=0.1, noise_deg=1.0, n_bits=10):
    from feeddrive.fitting.parameters import machine_value

    m = fd.load_machine("reference")
    truth = {k: machine_value(m, k) * f for k, f in TRUTH.items()}
    plan = [dict(axis="A", kind=k, pose=POSE, offset_speed=0.1, band=(5.0, 2000.0)) for k in ("plant", "speed_closed")]
    measured = synthesize(m.with_values(truth), plan, method="linearised", settings=MeasurementSettings(n_bits=n_bits),
                          noise_db=noise_db, noise_deg=noise_deg, seed=1)
    set_file = write_measurement_set(Path(out_dir) / "measured" / "set.toml", measured)
    res = fd.fit(m, set_file, parameters=list(TRUTH))
    res.save(Path(out_dir) / "fitted")
    for p in res.parameters:
        print(f"{p.key}: start {p.start:.4g}, fitted {p.value:.4g} (95 % {p.ci95[0]:.4g} .. {p.ci95[1]:.4g}), "
              f"truth {truth[p.key]:.4g}")
    return res, truth


if __name__ == "__main__":
    main()
