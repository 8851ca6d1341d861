"""A speed-loop gain of the A axis over poses: a parameter study of the linearised FRFs.

The axis-level key ``axes.A.control.K_pn`` sets the gain of all four A drives. Run
``python examples/gain_over_poses.py``: prints the table and writes the study's report to
``results/examples/gain``.
"""
import feeddrive as fd


def main(out_dir="results/examples/gain", gains=(2.0, 3.0), angles=(0.0, 90.0), executor="processes"):
    study = fd.ParameterStudy("frf", fd.load_machine("reference"),
                              grid={"axes.A.control.K_pn": list(gains), "settings.a_deg": list(angles)},
                              settings={"axes": ["A"], "n_freqs": 300}, name="A speed gain over poses")
    table, info = study.run(out_dir, executor=executor, progress=False)
    print(table.to_markdown())
    return table


if __name__ == "__main__":
    main()
