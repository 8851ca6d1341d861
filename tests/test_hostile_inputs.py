"""Hostile and careless inputs: FE files, physically absurd machine data, input files that are not
regular files or too large, ranges checked against what they mean. Each test states the defect
class it guards against."""
from __future__ import annotations

import copy
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from hostile_support import ref  # noqa: F401 - fixture

# ---------------------------------------------------------------------------------------------
# FE import: bad node numbers, collinear interfaces, Tet10 variants
# ---------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def beam_files(tmp_path_factory):
    from test_fem_import import beam as _beam_fixture, write_ansys

    beam = _beam_fixture.__wrapped__()
    folder = tmp_path_factory.mktemp("ansys")
    return folder, beam, write_ansys(folder, beam)


def test_ansys_elements_with_unknown_node_numbers_name_file_and_node(beam_files):
    from feeddrive.mbs_models.fem_import import FEMImportError, import_ansys

    folder, beam, (nodes, mfile, kfile, mapping, _) = beam_files
    n = beam[0].shape[0]
    elements = folder / "elements.txt"
    elements.write_text("Elementnummer\tTyp\tKnoten\n1\tHex8\t1 2 3 4 5 6 7 8\n"
                        f"2\tHex8\t1 2 3 {n + 7} {n + 9} 6 7 8\n")
    with pytest.raises(FEMImportError, match=rf"elements\.txt: line 3: element 2 refers to node {n + 7}, which is "
                                             rf"not in the nodes file .*nodes\.txt \(nodes 1\.\.{n}\)"):
        import_ansys(nodes, mfile, kfile, mapping, elements)
    elements.write_text("Elementnummer\tTyp\tKnoten\n1\tHex8\t1 2 3 4 5 6 7 x\n")
    with pytest.raises(FEMImportError, match=r"elements\.txt: line 2: non-integer node numbers"):
        import_ansys(nodes, mfile, kfile, mapping, elements)
    elements.write_text("Elementnummer\tTyp\tKnoten\n1\tHex8\t1 2 3 4 0 6 7 8\n")
    with pytest.raises(FEMImportError, match="refers to node 0"):
        import_ansys(nodes, mfile, kfile, mapping, elements)


def test_abaqus_element_with_unknown_node_names_it(tmp_path, beam_files):
    from feeddrive.mbs_models.fem_import import FEMImportError, import_abaqus
    from test_fem_import import write_abaqus

    _, beam, _ = beam_files
    inp, mfile, kfile = write_abaqus(tmp_path, beam)
    n = beam[0].shape[0]
    lines = inp.read_text().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.startswith("*Element")) + 2
    lines[k] = lines[k].rsplit(",", 1)[0] + f", {n + 5}"
    inp.write_text("\n".join(lines) + "\n")
    with pytest.raises(FEMImportError, match=rf"beam\.inp: line {k + 1}: element refers to node {n + 5}, which "
                                             rf"is not in the '\*Node' block \(nodes 1\.\.{n}\)"):
        import_abaqus(inp, mfile, kfile)


def _fem_with_nodes(points):
    from exudyn.FEM import FEMinterface

    fem = FEMinterface()
    fem.nodes = {"Position": np.asarray(points, dtype=float)}
    return fem


def test_collinear_or_coincident_interface_nodes_are_refused():
    from feeddrive.mbs_models.fem_import import set_interfaces

    line = [[0.0, 0.0, z] for z in np.linspace(0.0, 0.1, 5)]  # a rounded end face cut by a thin box
    plane = [[0.0, y, z] for y in (0.0, 0.01) for z in (0.0, 0.05, 0.1)]
    fem = _fem_with_nodes(line + plane + [[1.0, 2.0, 3.0]] * 3)
    with pytest.raises(ValueError, match=r"interface 'tip': its 5 nodes lie on one line \(rank 1 of the centred "
                                         r"node coordinates, 2 or 3 needed\)"):
        set_interfaces(fem, {"root": range(5, 11), "tip": range(0, 5)})
    assert set_interfaces(fem, {"root": range(5, 11)}) == ["root"]
    fem2 = _fem_with_nodes([[1.0, 2.0, 3.0]] * 3 + plane)
    with pytest.raises(ValueError, match="lie on one point"):
        set_interfaces(fem2, {"p": [0, 1, 2]})


@pytest.mark.parametrize("etype", ["C3D10H", "C3D10MH", "C3D10HS", "C3D10"])
def test_abaqus_tet10_variants_are_read_as_tet10(tmp_path, etype):
    from feeddrive.mbs_models.fem_import import import_abaqus

    corners = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    edges = [(0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3)]
    p = np.vstack([corners, [(corners[a] + corners[b]) / 2 for a, b in edges]])
    lines = ["*Heading", "*Part, name=tet", "*Node"]
    lines += [f"{i + 1}, {x:.17g}, {y:.17g}, {z:.17g}" for i, (x, y, z) in enumerate(p)]
    lines += [f"*Element, type={etype}", "1, " + ", ".join(str(i + 1) for i in range(10)), "*End Part"]
    inp = tmp_path / "tet.inp"
    inp.write_text("\n".join(lines) + "\n")
    for name in ("MASS1", "STIF1"):
        (tmp_path / f"tet_{name}.mtx").write_text("\n".join(f"{i} {i} 1.0" for i in range(1, 31)) + "\n")
    fem = import_abaqus(inp, tmp_path / "tet_MASS1.mtx", tmp_path / "tet_STIF1.mtx")
    assert fem.NumberOfNodes() == 10
    assert [list(e) for e in fem.elements[0]["Tet10"]] == [list(range(10))]


# ---------------------------------------------------------------------------------------------
# Class 5: physically absurd machine data. Every key has a plausibility bound (hard: error,
# soft: warning), each message names the file and the key; derived structures name the user's key
# ---------------------------------------------------------------------------------------------

def _schema_patterns(cls=None, prefix="") -> set[str]:
    """Every leaf key the machine loader accepts, as a bound pattern (walks the file schema)."""
    import dataclasses
    import typing

    from feeddrive.config import machine as machine_module

    cls = cls or machine_module._FileSchema
    out = set()
    for f in dataclasses.fields(cls):
        if f.name == "source":
            continue
        key = f"{prefix}.{f.name}" if prefix else f.name
        tp = typing.get_type_hints(cls)[f.name]
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1 and type(None) in typing.get_args(tp):  # an optional table: ``X | None``
            tp = args[0]
        inner = machine_module._mapping_value(tp)
        if inner is not None:
            out |= _schema_patterns(inner, f"{key}.*")
        elif typing.get_origin(tp) is tuple:
            elem = typing.get_args(tp)[0]
            out |= _schema_patterns(elem, f"{key}[*]") if dataclasses.is_dataclass(elem) else {f"{key}[*]"}
        elif dataclasses.is_dataclass(tp):
            out |= _schema_patterns(tp, key)
        else:
            out.add(key)
    return out - {f"structure.slide.{k}" for k in machine_module._SLIDE_OWNED}


def test_every_key_of_the_reference_file_and_of_the_schema_has_a_bound():
    import tomllib

    from feeddrive import reference_machine_path
    from feeddrive.config.bounds import BOUNDS, flatten, pattern_of

    file_keys = {pattern_of(k) for k, _ in flatten(tomllib.loads(reference_machine_path().read_text()))}
    schema_keys = _schema_patterns()
    assert file_keys <= schema_keys  # the walk of the schema sees what the file holds
    missing = sorted((file_keys | schema_keys) - set(BOUNDS))
    assert not missing, f"keys without a plausibility bound in feeddrive.config.bounds.BOUNDS: {missing}"
    stale = sorted(set(BOUNDS) - schema_keys)
    assert not stale, f"bounds of keys the loader does not accept: {stale}"


def test_bounds_are_ordered_and_the_reference_machine_is_usual(tmp_path):
    import warnings

    from feeddrive.config.bounds import MachineWarning

    from feeddrive import load_machine, reference_machine_path
    from feeddrive.config.bounds import BOUNDS

    for key, b in BOUNDS.items():
        if b.kind == "number":
            assert b.low <= b.soft_low <= b.soft_high <= b.high, key
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the shipped machine is the usual one: no warning at all
        load_machine(reference_machine_path())
    unusual = tmp_path / "unusual.toml"
    unusual.write_text(reference_machine_path().read_text().replace("gear_ratio = 120.0", "gear_ratio = 5000.0"))
    with pytest.warns(MachineWarning, match=r"unusual.toml: a_axis.gear_ratio: 5000 is unusual"):
        assert load_machine(unusual).a_axis.gear_ratio == 5000.0


def _numeric_leaves():
    import tomllib

    from feeddrive import reference_machine_path
    from feeddrive.config.bounds import bound_for, flatten, pattern_of

    data = tomllib.loads(reference_machine_path().read_text())
    first = {}  # one key per pattern (drives.Y1.motor.inertia stands for every drive's)
    for k, v in flatten(data):
        b = bound_for(k)  # None: the coverage test names the key
        if isinstance(v, (int, float)) and not isinstance(v, bool) and b is not None and b.kind == "number":
            first.setdefault(pattern_of(k), (k, v, bound_for(k)))
    return list(first.values())


def _set(data, key, value):
    import re

    node = data
    parts = key.split(".")
    for part in parts[:-1]:
        m = re.fullmatch(r"(\w+)\[(\d+)\]", part)
        node = node[m.group(1)][int(m.group(2))] if m else node[part]
    m = re.fullmatch(r"(\w+)\[(\d+)\]", parts[-1])
    if m:
        node[m.group(1)][int(m.group(2))] = value
    else:
        node[parts[-1]] = value


def test_every_numeric_key_outside_its_hard_bound_is_an_error_naming_file_and_key():
    """For each numeric key of the reference file: a value beyond the hard range (ten times past the
    nearer end) is refused with the file, the key and the value in the message; a value between
    the soft and the hard limit gives a warning naming the key (and the file, when loaded)."""
    import tomllib

    from feeddrive import MachineConfigError, reference_machine_path
    from feeddrive.config.machine import machine_from_dict
    from feeddrive.config.bounds import check_values

    base = tomllib.loads(reference_machine_path().read_text())
    checked = warned = 0
    for key, value, b in _numeric_leaves():
        for bad in ([b.high * 10] if math.isfinite(b.high) else []) + ([b.low / 10 if b.low > 0 else b.low - 1]
                                                                       if math.isfinite(b.low) else []):
            if isinstance(value, int):
                bad = int(bad) if bad > b.high else int(math.ceil(b.low)) - 1
            if b.zero_ok and bad == 0:
                continue
            _set(base, key, bad)
            with pytest.raises(MachineConfigError) as exc:
                machine_from_dict(base, source="m.toml")
            _set(base, key, value)
            assert exc.value.key == key and str(exc.value).startswith(f"m.toml: {key}: "), (key, bad)
            assert "outside the possible range" in str(exc.value) or "expected" in str(exc.value), str(exc.value)
            checked += 1
        if math.isfinite(b.soft_high) and b.soft_high < b.high:
            unusual = min(b.soft_high * 2 if b.soft_high > 0 else b.soft_high + 1, b.high)
            _set(base, key, int(unusual) if isinstance(value, int) else float(unusual))
            assert [(i.key, i.severity) for i in check_values(base)] == [(key, "warning")], key
            _set(base, key, value)
            warned += 1
    assert checked > 120 and warned > 60


@pytest.mark.parametrize("key, value, expected", [
    ("main_sub.A_left.tension_torque", 500.0, "peak torque 40 N m"),
    ("a_axis.gear_ratio", 1e6, "possible range"),
    ("a_axis.backlash", 1000.0, "possible range"),
    ("y_axis.screw_stiffness", 1e300, "possible range"),
    ("sampling.setpoint_delay", 1000000, "possible range"),
    ("y_axis.max_jerk", 1e-300, "possible range"),
    ("drives.Y1.control.current_filters", [{"type": "lowpass", "frequency": 1e-300}], "possible range"),
    ("slide.screw_distance", 2.1, "structure.slide.beam_length"),
])
def test_absurd_machine_data_is_refused_naming_the_key_the_user_wrote(ref, key, value, expected):
    from feeddrive import MachineConfigError

    with pytest.raises(MachineConfigError) as exc:
        ref.with_values({key: value})
    assert exc.value.key == key or exc.value.key.startswith(key + "["), str(exc.value)
    assert expected in exc.value.problem and "reference.toml" in str(exc.value)
    assert "SlideStructure" not in str(exc.value)


def test_cross_checks_tension_torque_and_dead_times(ref):
    """Tension torque against the smaller peak torque of the pair (40 N m on the reference machine):
    half of it warns, all of it is refused; dead times in samples times the position cycle."""
    from feeddrive import MachineConfigError
    from feeddrive.config.bounds import cross_checks

    def issues(values):
        return [(i.key, i.severity) for i in cross_checks(ref.with_values(values).to_dict())]

    assert issues({}) == []
    assert issues({"main_sub.A_left.tension_torque": 21.0}) == [("main_sub.A_left.tension_torque", "warning")]
    with pytest.raises(MachineConfigError, match="main_sub.A_right.tension_torque"):
        ref.with_values({"main_sub.A_right.tension_torque": 40.0})
    assert issues({"sampling.setpoint_delay": 30}) == [("sampling.setpoint_delay", "warning")]  # 30 ms
    with pytest.raises(MachineConfigError, match=r"sampling.measurement_delay: .*dead time of 1.02 s"):
        ref.with_values({"sampling.position_cycle": 0.02, "sampling.interpolator_cycle": 0.02,
                         "sampling.measurement_delay": 50})


def test_machine_file_that_is_not_a_regular_file_is_refused_before_reading(tmp_path):
    from feeddrive import MachineConfigError, load_machine, reference_machine_path
    from feeddrive.config.reader import MAX_MACHINE_FILE_BYTES

    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)  # reading it would block forever
    zero = tmp_path / "zero.toml"
    zero.symlink_to("/dev/zero")  # reading it would fill the memory
    huge = tmp_path / "huge.toml"
    with open(huge, "wb") as fh:
        fh.truncate(MAX_MACHINE_FILE_BYTES + 1)  # sparse: no disk space
    for path, what in ((fifo, "a FIFO"), (zero, "a device"), (huge, "bytes"), (tmp_path, "a directory")):
        with pytest.raises(MachineConfigError, match=what) as exc:
            load_machine(path)
        assert str(path) in str(exc.value)
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + reference_machine_path().read_bytes())
    assert load_machine(bom).digest() == load_machine(reference_machine_path()).digest()
    deep = tmp_path / "deep.toml"
    deep.write_text(reference_machine_path().read_text() + "\n[extra]\nx = " + "[" * 100000 + "]" * 100000 + "\n")
    with pytest.raises(MachineConfigError, match="deep.toml"):
        load_machine(deep)


def test_study_file_that_is_not_a_regular_file_is_refused_before_reading(tmp_path):
    """As machine files: a FIFO, a link to /dev/zero, a huge file are refused naming the file; a
    UTF-8 byte-order mark is read through."""
    from feeddrive.parameter_study.loader import MAX_STUDY_FILE_BYTES
    from feeddrive.parameter_study.study import StudyConfigError, load_study

    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    zero = tmp_path / "zero.toml"
    zero.symlink_to("/dev/zero")
    huge = tmp_path / "huge.toml"
    with open(huge, "wb") as fh:
        fh.truncate(MAX_STUDY_FILE_BYTES + 1)
    for path, what in ((fifo, "a FIFO"), (zero, "a device"), (huge, "bytes")):
        with pytest.raises(StudyConfigError, match=what) as exc:
            load_study(path)
        assert str(path) in str(exc.value)
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + b'study = "lumped_modes"\nmachine = "reference"\n[grid]\n"bridge.inertia" = [200.0, 250.0]\n')
    assert len(load_study(bom).cases()) == 2


# ---------------------------------------------------------------------------------------------
# Measured-data files through the one bounded reader; --f-max checked against the sampled loops
# ---------------------------------------------------------------------------------------------

MOVE_TINY = ["--y-move", "0,0.002", "--a-move-deg", "0,0.5", "--t-pre", "0.03", "--t-settle", "0.05",
             "--scenarios", "y_only", "--feedforwards", "poly_exact"]


def _cli(capsys, *argv):
    from feeddrive.cli.main import main

    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, [ln for ln in err.splitlines() if ln.strip()]


@pytest.mark.parametrize("kind", ["device", "fifo", "oversize", "folder"])
def test_measured_data_file_is_checked_before_reading(tmp_path, capsys, monkeypatch, kind):
    """``--measured a=/dev/zero`` grew to 24 GB until the kernel killed it: measured files go
    through the reader of the machine and study files (a regular file of at most 64 MiB), and the
    command fails with one line naming the file before the simulation starts."""
    from feeddrive.analysis.measurements import (MAX_MEASUREMENT_FILE_BYTES, MeasurementFileError, read_frf_csv,
                                                 read_trace_csv)

    monkeypatch.setenv("FEEDDRIVE_CACHE", str(tmp_path / "cache"))
    if kind == "device":
        path, expect = Path("/dev/zero"), "expected a regular file"
    elif kind == "fifo":
        path, expect = tmp_path / "pipe.csv", "expected a regular file"
        os.mkfifo(path)
    elif kind == "folder":
        path, expect = tmp_path, "expected a regular file"
    else:
        path, expect = tmp_path / "big.csv", f"expected at most {MAX_MEASUREMENT_FILE_BYTES} bytes"
        with open(path, "wb") as fh:                  # sparse: no disk used
            fh.truncate(MAX_MEASUREMENT_FILE_BYTES + 1)
    for reader in (read_trace_csv, read_frf_csv):
        with pytest.raises(MeasurementFileError, match=expect) as info:
            reader(path)
        assert str(path) in str(info.value)
    code, _, err = _cli(capsys, "move", "--out", str(tmp_path / "o"), "--measured", f"a={path}", *MOVE_TINY)
    assert code == 1 and len(err) == 1 and str(path) in err[0] and expect in err[0], err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("f_max", ["1e12", "8000", "4000.5"])
def test_frf_f_max_above_the_speed_cycle_nyquist_frequency_is_refused(tmp_path, capsys, monkeypatch, f_max):
    """``frf --f-max 1e12`` gave an A gain margin of 9.2 dB instead of 17.8 dB and ``8000`` ended in
    "Singular matrix"; now one line with the reason, exit 2, nothing computed. The Python API the
    same."""
    from feeddrive import load_machine, reference_machine_path
    from feeddrive.studies.frf.linearised import check_f_max

    monkeypatch.setenv("FEEDDRIVE_CACHE", str(tmp_path / "cache"))
    code, _, err = _cli(capsys, "frf", "--no-simulated", "--f-max", f_max, "--out", str(tmp_path / "o"))
    assert code == 2 and len(err) == 1 and "Nyquist frequency 4000 Hz" in err[0], err
    assert not (tmp_path / "o").exists()
    machine = load_machine(reference_machine_path())
    with pytest.raises(ValueError, match="Nyquist"):
        check_f_max(machine, float(f_max))
    assert check_f_max(machine, 4000.0) == 4000.0


def test_margins_and_bandwidths_come_from_the_lines_below_each_loops_nyquist_frequency():
    """Whatever the grid (one reaching 1e12 Hz, one ending just below twice the Nyquist frequency),
    the margins and bandwidths are those of the default grid (which ends below the speed cycle's
    Nyquist frequency): 0.01 dB / 0.01 deg / 0.01 Hz, the crossover interpolation on other lines.
    The position loop's lines are cut at the position cycle's Nyquist frequency (500 Hz), the speed
    loop's at the speed cycle's (4000 Hz)."""
    from feeddrive import load_machine, reference_machine_path
    from feeddrive.config.pose import Pose
    from feeddrive.studies.frf.linearised import axis_frfs
    from feeddrive.studies.frf.result import frf_metrics

    machine = load_machine(reference_machine_path())
    pose = Pose.from_radians(0.0, math.pi / 2)
    ref_frfs = axis_frfs(machine, pose, "A")
    assert ref_frfs.speed_open.nyquist_hz == 0.5 / machine.sampling.speed_cycle == 4000.0
    assert ref_frfs.position_open.nyquist_hz == 0.5 / machine.sampling.position_cycle == 500.0
    assert ref_frfs.plant.nyquist_hz == 4000.0
    base = frf_metrics(ref_frfs)
    assert base["A_gm_speed_db"] == pytest.approx(17.8, abs=0.05)   # the figure the command line prints
    keys = [k for k in base if any(t in k for t in ("_gm_", "_pm_", "_bw_"))]
    for freqs in (np.geomspace(1.0, 1e12, 3000), np.geomspace(1.0, 7999.0, 2000)):
        got = frf_metrics(axis_frfs(machine, pose, "A", freqs=freqs))
        for k in keys:
            assert got[k] == pytest.approx(base[k], abs=0.01), k


# ---------------------------------------------------------------------------------------------
# The Python API's work guard: Simulation.move checks sample_time, t_settle, t_T like the command line
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kw, expect", [
    ({"sample_time": 0.0}, "sample_time: expected a finite number > 0, got 0.0"),
    ({"sample_time": float("nan")}, "sample_time: expected a finite number > 0, got nan"),
    ({"sample_time": -1e-3}, "sample_time: expected a finite number > 0"),
    ({"t_settle": float("nan")}, "t_settle: expected a finite number > 0, got nan"),
    ({"t_settle": 0.0}, "t_settle: expected a finite number > 0"),
    ({"t_T": float("inf")}, "t_T: expected a finite number > 0, got inf"),
])
def test_simulation_move_refuses_meaningless_times_before_running(ref, monkeypatch, kw, expect):
    """``Simulation.move(sample_time=0)`` silently became one solver step and ``nan`` failed after
    the whole run: each is refused before any work, naming the argument."""
    import feeddrive as fd
    from feeddrive.simulation import simulation

    monkeypatch.setattr(simulation, "simulate_move", lambda *a, **k: pytest.fail("the move ran"))
    sim = fd.Simulation(ref, pose=fd.Pose(y=0.3, a_deg=0.0), model="rigid", engine="lti")
    with pytest.raises(ValueError, match=expect.replace("(", r"\(").replace(")", r"\)")):
        sim.move(y=0.31, **kw)


@pytest.mark.parametrize("kw, what", [
    ({"t_settle": 1e12}, "controller cycles, above the limit"),
    ({"t_T": 1e6}, "controller cycles, above the limit"),
    ({"sample_time": 1e-15}, "of memory"),
])
def test_simulation_move_has_the_work_limits_of_the_command_line(ref, monkeypatch, kw, what):
    """``t_settle=1e12`` in the Python API ended in numpy's "Unable to allocate 114 PiB": the
    limits of the command line apply (a WorkLimitError naming the inputs), ``force=True`` passes
    them with a warning."""
    import feeddrive as fd
    from feeddrive._util.work_limits import WorkLimitError, WorkWarning
    from feeddrive.simulation import simulation

    ran = []
    monkeypatch.setattr(simulation, "simulate_move", lambda *a, **k: ran.append(k) or pytest.skip("ran"))
    sim = fd.Simulation(ref, pose=fd.Pose(y=0.3, a_deg=0.0), model="rigid", engine="lti")
    with pytest.raises(WorkLimitError, match=what) as info:
        sim.move(y=0.31, **kw)
    assert "t_settle" in str(info.value) and "sample_time" in str(info.value)
    assert str(info.value).endswith("(force=True runs it anyway)")
    assert not ran
    with pytest.warns(WorkWarning, match=what):
        with pytest.raises(pytest.skip.Exception):
            sim.move(y=0.31, force=True, **kw)
    assert len(ran) == 1


def test_simulation_move_within_the_limits_is_not_refused(ref):
    """The default move and the command line's estimate agree: a usual move passes both."""
    import feeddrive as fd

    r = fd.Simulation(ref, pose=fd.Pose(y=0.3, a_deg=0.0), model="rigid", engine="lti").move(
        y=0.302, t_settle=0.05, sample_time=1e-3)
    assert r.plan.t_T > 0


def test_fast_engine_without_numba_names_the_extra(ref, tmp_path, capsys, monkeypatch):
    """Without numba (an optional dependency: the extra ``fast``) the fast engine failed with
    "expected a ControllerBank, got ControllerBank, and numba (not installed)"; now one line
    saying which extra to install, from the Python API and the command line, before any work."""
    import feeddrive as fd
    from feeddrive.control import bank_kernel
    from feeddrive.simulation.engines import EngineError

    monkeypatch.setattr(bank_kernel, "numba", None)
    monkeypatch.setenv("FEEDDRIVE_CACHE", str(tmp_path / "cache"))
    with pytest.raises(EngineError, match=r"^engine 'fast' needs numba, which is not installed: "
                                          r"pip install 'feeddrive\[fast\]'"):
        fd.Simulation(ref, pose=fd.Pose(y=0.3, a_deg=0.0), engine="fast")
    code, _, err = _cli(capsys, "move", "--engine", "fast", "--out", str(tmp_path / "o"), *MOVE_TINY)
    assert code == 1 and len(err) == 1 and "pip install 'feeddrive[fast]'" in err[0], err
    fd.Simulation(ref, pose=fd.Pose(y=0.3, a_deg=0.0), engine="lti")      # the other engines need no numba
