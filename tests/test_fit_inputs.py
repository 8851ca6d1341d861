"""Bad input to a fit: one clear error naming the file, the line or the key; a fit never leaves a
``fitted.toml`` that fails the check."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from feeddrive import Pose, load_machine, reference_machine_path
from feeddrive.fitting import FitInputError, Measurement, read_measurement_set
from feeddrive.fitting.fitted_file import write_fitted_machine
from feeddrive.fitting.parameters import parameter_space
from feeddrive.analysis.measurements import MeasuredFRF, MeasurementFileError

GOOD_CSV = "frequency_hz,magnitude_db,phase_deg,coherence\n10,-20,-90,0.99\n20,-26,-92,0.98\n40,-32,-95,0.97\n"


@pytest.fixture(scope="module")
def machine():
    return load_machine(reference_machine_path())


def _set(tmp_path: Path, entry: str, csv: str = GOOD_CSV) -> Path:
    (tmp_path / "y.csv").write_text(csv)
    p = tmp_path / "set.toml"
    p.write_text("[[measurement]]\n" + entry)
    return p


BASE = 'file = "y.csv"\naxis = "Y"\nkind = "plant"\npose = { y = 0.2, a_deg = 0.0 }\n'


def test_a_good_set_file_is_read(tmp_path, machine):
    ms = read_measurement_set(_set(tmp_path, BASE + "offset_speed = 0.01\nband = [5.0, 100.0]\n"), machine)
    m = ms[0]
    assert (m.axis, m.kind, m.pose, m.offset_speed, m.band) == ("Y", "plant", Pose(y=0.2, a_deg=0.0), 0.01,
                                                                 (5.0, 100.0))
    np.testing.assert_allclose(m.data.f, [10, 20, 40])


@pytest.mark.parametrize("csv, where", [
    ("frequency_hz,magnitude_db,phase_deg\n10,-20,-90\n20,nan,-92\n", "line 3"),
    ("frequency_hz,magnitude_db,phase_deg\n10,-20,-90\n10,-21,-92\n", "line 3"),
    ("frequency_hz,magnitude_db,phase_deg,coherence\n10,-20,-90,0.9\n20,-21,-92,1.2\n", "line 3"),
])
def test_bad_measured_files_name_the_file_and_line(tmp_path, machine, csv, where):
    with pytest.raises(MeasurementFileError, match=rf"y\.csv: {where}"):
        read_measurement_set(_set(tmp_path, BASE, csv), machine)


@pytest.mark.parametrize("extra, message", [
    ('colour = "red"\n', r"measurement\[1\]\.colour: unknown key"),
    ('band = [100.0, 10.0]\n', r"measurement\[1\]\.band"),
    ('excite = "some"\n', r"measurement\[1\]\.excite"),
    ('weight = 0\n', r"measurement\[1\]\.weight"),
    ('noise_nm = 0.05\n', r"measurement\[1\]\.noise_nm: a key of a friction measurement only"),
    ('control = { "drives.Y1.control.K_pm" = 3.0 }\n', r"measurement\[1\]\.control: .*drives\.Y1\.control\.K_pm"),
])
def test_bad_set_file_entries_name_the_entry_and_key(tmp_path, machine, extra, message):
    with pytest.raises(FitInputError, match=message):
        read_measurement_set(_set(tmp_path, BASE + extra), machine)


def test_a_pose_outside_the_travel_is_named(tmp_path, machine):
    entry = BASE.replace("y = 0.2", "y = 1.5")
    with pytest.raises(FitInputError, match=r"measurement\[1\]\.pose: .*Y = 1\.5 m is outside y_axis\.travel"):
        read_measurement_set(_set(tmp_path, entry), machine)


def test_a_missing_key_and_a_bad_kind_are_named(tmp_path, machine):
    with pytest.raises(FitInputError, match=r"measurement\[1\]: missing key 'pose'"):
        read_measurement_set(_set(tmp_path, BASE.replace("pose = { y = 0.2, a_deg = 0.0 }\n", "")), machine)
    with pytest.raises(FitInputError, match=r"measurement\[1\]\.kind: expected one of plant"):
        read_measurement_set(_set(tmp_path, BASE.replace('"plant"', '"plnt"')), machine)


@pytest.mark.parametrize("keys, bounds, message", [
    (["bridge.inertai"], None, r"bridge\.inertai: no such machine key"),
    (["drives.Y1.axis"], None, r"drives\.Y1\.axis: not a number"),
    (["bridge.inertia", "bridge.inertia"], None, r"bridge\.inertia is given twice"),
    (["bridge.inertia"], {"bridge.inertia": (300.0, 400.0)}, r"bridge\.inertia: the start value 250 lies outside"),
    (["bridge.inertia"], {"bridge.mass": (1.0, 2.0)}, r"bounds: bridge\.mass is not a fitted parameter"),
    (["y_axis.screw_stiffness"], None, r"y_axis\.screw_stiffness: the start value is 0"),
])
def test_bad_parameters_and_bounds_name_the_key(machine, keys, bounds, message):
    with pytest.raises(FitInputError, match=message):
        parameter_space(machine, keys, bounds)


def test_the_log_scaling_maps_relative_changes(machine):
    sp = parameter_space(machine, ["bridge.inertia", "a_axis.gear_damping"])
    x = sp.x_of({"bridge.inertia": 500.0, "a_axis.gear_damping": 1000.0})
    np.testing.assert_allclose(x, [np.log(2.0), np.log(0.5)], rtol=1e-12)
    lo, hi = sp.bounds          # gear damping bounded at 0: log scaling down to 1e-3 of the start
    assert hi[0] > 0 > lo[0] and np.isclose(lo[1], np.log(1e-3))


def test_an_unknown_measurement_kind_in_python_is_named():
    d = MeasuredFRF(np.array([1.0, 2.0]), np.zeros(2), np.zeros(2))
    with pytest.raises(FitInputError, match=r"m1\.kind"):
        Measurement(d, "Y", "closed", Pose(y=0.0, a_deg=0.0), where="m1")


def test_a_fitted_file_that_fails_the_check_is_never_written(tmp_path, machine):
    target = tmp_path / "fitted.toml"
    target.write_text("previous")
    bad = machine.with_values({"bridge.inertia": 260.0})
    # a note on a key the file does not have: refused before anything is renamed
    with pytest.raises(FitInputError, match="bridge.inertai"):
        write_fitted_machine(bad, target, {"bridge.inertai": "fitted"})
    assert target.read_text() == "previous" and list(tmp_path.iterdir()) == [target]
    # a good one is written, loads back equal and carries its note
    write_fitted_machine(bad, target, {"bridge.inertia": "fitted (start 250)"})
    assert load_machine(target).digest() == bad.digest()
    assert "inertia = 260.0  # fitted (start 250)" in target.read_text()


def test_a_written_file_that_loads_back_different_is_refused(tmp_path, machine, monkeypatch):
    import feeddrive.fitting.fitted_file as ff

    target = tmp_path / "fitted.toml"
    real = ff.fitted_machine_text
    # a writer that loses the change: the check (load back, compare digests) catches it
    monkeypatch.setattr(ff, "fitted_machine_text", lambda m, notes: real(machine, {}))
    with pytest.raises(ValueError, match="loads back to another machine"):
        write_fitted_machine(machine.with_values({"bridge.inertia": 260.0}), target, {})
    assert not target.exists() and not list(tmp_path.iterdir())
