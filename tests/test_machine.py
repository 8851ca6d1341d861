"""Machine description: loading, validation errors (file + dotted key), round trip, overrides."""
from __future__ import annotations

import math
import re
import tomllib

import pytest

from feeddrive import MachineConfigError, dump_machine, load_machine, reference_machine_path, save_machine
from feeddrive.config.machine import machine_from_dict


@pytest.fixture(scope="module")
def ref():
    return load_machine(reference_machine_path())


@pytest.fixture()
def raw():
    return raw_file()


def raw_file():
    return tomllib.loads(reference_machine_path().read_text())


def _set(data: dict, dotted: str, value):
    *head, last = dotted.split(".")
    node = data
    for part in head:
        node = node[part]
    if value is _DELETE:
        del node[last]
    else:
        node[last] = value
    return data


_DELETE = object()


def _load_modified(tmp_path, raw, dotted, value, name="bad.toml"):
    """Write a modified reference file and load it; return the raised error."""
    _set(raw, dotted, value)
    path = tmp_path / name
    path.write_text(dump_raw(raw))
    with pytest.raises(MachineConfigError) as info:
        load_machine(path)
    assert str(path) in str(info.value) or path.name in str(info.value), "message must name the file"
    return info.value


def dump_raw(data: dict) -> str:
    """Minimal TOML writer for the raw test dicts (independent of feeddrive.dump_machine)."""
    lines: list[str] = []

    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            if math.isnan(v):
                return "nan"
            if math.isinf(v):
                return "inf" if v > 0 else "-inf"
            return repr(v)
        if isinstance(v, int):
            return str(v)
        if isinstance(v, str):
            return '"' + v + '"'
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {val(x)}" for k, x in v.items()) + " }"
        raise TypeError(v)

    def table(name, d):
        lines.append(f"[{name}]")
        for k, v in d.items():
            if not isinstance(v, dict):
                lines.append(f"{k} = {val(v)}")
        for k, v in d.items():
            if isinstance(v, dict):
                table(f"{name}.{k}", v)

    for k, v in data.items():
        if isinstance(v, dict):
            table(k, v)
        else:
            lines.insert(0, f"{k} = {val(v)}")
    return "\n".join(lines) + "\n"


def test_reference_values_match_design(ref):
    # docs/reference_machine.md, the reference machine
    assert ref.sampling.current_cycle == 62.5e-6 and ref.sampling.position_cycle == 1e-3
    assert ref.drives["Y1"].motor.inertia == 0.012 and ref.y_axis.screw.diameter == 0.0435
    assert ref.drives["A_left_main"].motor.peak_torque == 40.0 and ref.a_axis.gear_ratio == 120.0
    assert set(ref.drives) == {"Y1", "Y2", "A_left_main", "A_left_sub", "A_right_main", "A_right_sub"}
    # the design model follows from the detailed data (no [lumped] overrides in the shipped file):
    # c_N of both drives at mid-travel, the coupling dampers of both drives and both sides
    lumped = ref.lumped()
    assert lumped == ref.derived_lumped() and "lumped" not in raw_file()
    assert lumped["J_MY"] == 0.024 and lumped["c_N"] == pytest.approx(2 * ref.y_axis.screw_stiffness_at(0.4), rel=1e-12)
    assert lumped["c_G"] == 5e7 and lumped["J_MA"] == 0.016
    assert lumped["d_N"] == 2 * ref.y_axis.screw_damping == 4e4 and lumped["d_G"] == 2 * ref.a_axis.gear_damping == 4e3


def test_round_trip_is_exact(ref, tmp_path):
    path = save_machine(ref, tmp_path / "copy.toml")
    again = load_machine(path)
    assert again == ref
    assert dump_machine(again) == dump_machine(ref)
    assert again.digest() == ref.digest()


def _renamed(ref, names: dict, machine_name: str | None = None):
    """The reference machine with drives renamed (couplings follow), via the plain dict."""
    data = ref.to_dict()
    data["drives"] = {names.get(k, k): v for k, v in data["drives"].items()}
    for g in data["gantry"].values():
        g["guide"] = names.get(g["guide"], g["guide"])
        g["synchronized"] = [names.get(n, n) for n in g["synchronized"]]
    for p in data["main_sub"].values():
        p["main"], p["sub"] = names.get(p["main"], p["main"]), names.get(p["sub"], p["sub"])
    if machine_name is not None:
        data["machine"]["name"] = machine_name
    return machine_from_dict(data, "renamed")


def test_round_trip_with_names_that_need_quoting(ref, tmp_path):
    # a space, a dot, a quote, a backslash and a non-ASCII letter in drive names: legal names
    # that are not bare TOML keys; a line break in the machine name (which the header shows)
    names = {"Y1": "Y 1", "A_left_main": 'A.left "main"', "A_right_sub": "A\\right sub \u00e4"}
    m = _renamed(ref, names, machine_name="reference\n[drives.X]")
    assert "Y 1" in m.drives and 'A.left "main"' in m.drives
    text = dump_machine(m)
    assert tomllib.loads(text)["drives"]["Y 1"]["axis"] == "Y"      # valid TOML
    path = save_machine(m, tmp_path / "quoted.toml")
    again = load_machine(path)
    assert again.digest() == m.digest()
    assert list(again.drives) == list(m.drives)
    assert again.gantry["Y"].guide == "Y 1" and again.main_sub["A_left"].main == 'A.left "main"'
    assert again.name == "reference\n[drives.X]"
    assert dump_machine(again) == text


def test_with_values_validates(ref):
    m = ref.with_values({"drives.Y1.control.K_v": 30.0})
    assert m.drives["Y1"].control.K_v == 30.0 and ref.drives["Y1"].control.K_v == 29.0
    assert m.digest() != ref.digest()
    with pytest.raises(MachineConfigError, match=r"drives\.Y1\.control\.K_v"):
        ref.with_values({"drives.Y1.control.K_v": -1.0})
    with pytest.raises(MachineConfigError, match=r"drives\.Y1\.control\.nope"):
        ref.with_values({"drives.Y1.control.nope": 1.0})
    with pytest.raises(MachineConfigError, match=r"drives\.Y9"):
        ref.with_values({"drives.Y9.control.K_v": 1.0})


@pytest.mark.parametrize("dotted, value, pattern", [
    ("slide.mass", -1.0, r"slide\.mass: expected a positive"),
    ("slide.mass", 0.0, r"slide\.mass: expected a positive"),
    ("bridge.inertia", float("nan"), r"bridge\.inertia: expected a finite"),
    ("y_axis.screw_stiffness", float("inf"), r"y_axis\.screw_stiffness: expected a finite"),
    ("y_axis.pitch", "20 mm", r"y_axis\.pitch: expected a number, got str"),
    ("y_axis.pitch", True, r"y_axis\.pitch: expected a number"),
    ("drives.Y1.motor.inertia", -0.012, r"drives\.Y1\.motor\.inertia: expected a positive"),
    ("drives.Y1.axis", "Z", r"drives\.Y1\.axis: expected one of 'Y', 'A'"),
    ("drives.Y1.control.speed_ffw", 1.5, r"drives\.Y1\.control\.speed_ffw: expected a finite number in \[0, 1\]"),
    ("sampling.current_cycle", 0.0, r"sampling\.current_cycle: expected a positive"),
    ("sampling.position_cycle", 1.1e-3, r"sampling\.position_cycle: expected a whole multiple"),
    ("sampling.speed_cycle", 100e-6, r"sampling\.speed_cycle: expected a whole multiple"),
    ("sampling.measurement_delay", 1.5, r"sampling\.measurement_delay: expected a whole number"),
    ("sampling.measurement_delay", -1, r"sampling\.measurement_delay: expected a non-negative"),
    ("slide.colour", "red", r"slide\.colour: unknown key"),
    ("slide.mass", _DELETE, r"slide\.mass: missing key"),
    ("drives.Y1.motor", _DELETE, r"drives\.Y1\.motor: missing key"),
    ("gantry.Y.guide", "Y7", r"gantry\.Y\.guide: unknown drive 'Y7'"),
    ("gantry.A.synchronized", ["Y2"], r"gantry\.A\.synchronized\[0\]: drive 'Y2' is already in gantry group"),
    ("main_sub.A_left.sub", "A_left_main", r"main_sub\.A_left\.sub: expected a drive other than the main"),
    ("main_sub.A_left.main", "nobody", r"main_sub\.A_left\.main: unknown drive 'nobody'"),
    ("structure.bridge.wall", 0.3, r"structure\.bridge\.wall: expected < half"),
    ("structure.modal.bridge_eigenmodes", 0, r"structure\.modal\.bridge_eigenmodes"),
    ("structure.slide.mass", 10.0, r"structure\.slide\.mass: set it once, as slide\.mass"),
    ("machine", "x", r"machine: expected a table"),
])
def test_bad_input_names_key(tmp_path, raw, dotted, value, pattern):
    err = _load_modified(tmp_path, raw, dotted, value)
    assert isinstance(err, ValueError)
    assert re.search(pattern, str(err)), str(err)


def test_filter_above_nyquist(tmp_path, raw):
    raw["drives"]["Y2"]["control"]["current_filters"] = [{"type": "notch", "frequency": 5000.0, "damping": 0.3}]
    err = _load_modified(tmp_path, raw, "machine.name", "reference")
    assert "drives.Y2.control.current_filters[0].frequency" in str(err) and "Nyquist" in str(err)


def test_filter_unknown_type(tmp_path, raw):
    raw["drives"]["Y2"]["control"]["current_filters"] = [{"type": "bandpass", "frequency": 500.0}]
    err = _load_modified(tmp_path, raw, "machine.name", "reference")
    assert "drives.Y2.control.current_filters[0].type" in str(err)


def test_unreadable_and_invalid_files(tmp_path):
    with pytest.raises(MachineConfigError, match="missing.toml: no such file"):
        load_machine(tmp_path / "missing.toml")
    bad = tmp_path / "broken.toml"
    bad.write_text("[machine\nname = 1\n")
    with pytest.raises(MachineConfigError, match=r"broken\.toml: invalid TOML"):
        load_machine(bad)
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(MachineConfigError, match="UTF-8"):
        load_machine(binary)


def test_no_other_exception_type_escapes(tmp_path, raw):
    """Type confusion anywhere (a scalar for a table, a table for a scalar) is a MachineConfigError."""
    cases = [("drives", 3), ("drives.Y1", [1, 2]), ("drives.Y1.control.current_filters", "lowpass"),
             ("drives.Y1.control.current_filters", [3.0]), ("gantry.Y.synchronized", "Y2"),
             ("sampling", {"current_cycle": 1e-4}), ("lumped", {"J_MY": {"a": 1}}), ("lumped", 3),
             ("structure", 5)]
    for dotted, value in cases:
        data = tomllib.loads(reference_machine_path().read_text())
        _set(data, dotted, value)
        with pytest.raises(MachineConfigError):
            machine_from_dict(data, source="x.toml")


def test_axis_limits(ref):
    y = ref.axis_limits("Y")
    assert y.torque == 140.0 and y.speed == pytest.approx(3000 * 2 * math.pi / 60)
    assert ref.axis_limits("A").torque == 160.0
    assert ref.motor_per_load("Y") == pytest.approx(2 * math.pi / 0.02)
