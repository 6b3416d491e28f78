"""Bad input through the command line and the API: one line, exit 2, nothing written.

The corpus is tests/data/bad/ (one small file per kind of bad input, named after
what is wrong) plus cases that only exist at run time: a directory, a missing
file, an unreadable file, robot descriptions derived from the bundled one
(negative mass, a mesh that is not watertight, a missing mesh), and bad
recordings: ROS bags and Parquet files the tests write (tests/bag_fixtures.py),
no committed binaries. docs/bad_input.md
gives the decision for each case; these tests hold the toolkit to it.
"""

import builtins
import errno
import io
import json
import math
import os
import re
import shutil
import subprocess
from types import SimpleNamespace
import sys
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from zmp_analysis.cli.app import main
from zmp_analysis.dynamics.kinematics import DEFAULT_CUTOFF_HZ
from zmp_analysis.errors import LogFormatError
from zmp_analysis.io import (
    MAX_ABS_ROLL_RAD,
    MAX_ABS_WHEEL_RATE_RAD_S,
    MAX_TIME_STEP_S,
    MIN_MEDIAN_TIME_STEP_S,
    LogData,
    PhysicalLimits,
    read_log,
    write_log,
)
from zmp_analysis.model import bundled_robot_path, load_robot
from cli_command import cli_command

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data"
BAD = DATA / "bad"
VALID_LOG = DATA / "valid_small.csv"


def _run_cli(args, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run(cli_command() + [str(a) for a in args], capture_output=True, text=True,
                          timeout=300, cwd=cwd)


def _snapshot(directory: Path) -> dict[str, bytes]:
    """Every file below ``directory`` (hidden ones included) with its content."""
    if not directory.exists():
        return {}
    return {str(p.relative_to(directory)): (p.read_bytes() if p.is_file() else b"<dir>")
            for p in sorted(directory.rglob("*"))}


# --- inputs built at run time -------------------------------------------------------

def _fixture(name, *extra):
    def make(tmp_path):
        path = BAD / name
        return [path, "--solver", "newton-euler", *extra], path
    make.fixture = name
    return make


def _directory(tmp_path):
    path = tmp_path / "a_directory.csv"
    path.mkdir()
    return [path, "--solver", "newton-euler"], path


def _missing_file(tmp_path):
    path = tmp_path / "no_such_log.csv"
    return [path, "--solver", "newton-euler"], path


def _robot_copy(tmp_path) -> Path:
    """A copy of the bundled robot description and its meshes in ``tmp_path/robot``."""
    source = bundled_robot_path().parent
    target = tmp_path / "robot"
    target.mkdir()
    for item in source.iterdir():
        if item.suffix in (".toml", ".stl"):
            shutil.copy(item, target / item.name)
    return target / "robot.toml"


def _last_part(toml_path: Path) -> dict:
    """The last part of the description: every part before it is loaded first."""
    return tomllib.loads(toml_path.read_text())["parts"][-1]


def _negative_mass(tmp_path):
    toml = _robot_copy(tmp_path)
    part = _last_part(toml)
    key = "mass_kg" if "mass_kg" in part else "density_kg_m3"
    text = toml.read_text()
    start = text.index(f'name = "{part["name"]}"')
    match = re.compile(rf"^{key}\s*=\s*", re.M).search(text, start)
    text = text[:match.end()] + "-" + text[match.end():]
    toml.write_text(text)
    assert _last_part(toml)[key] < 0
    return [VALID_LOG, "--robot", toml, "--solver", "newton-euler"], toml


def _not_watertight(tmp_path):
    toml = _robot_copy(tmp_path)
    mesh = toml.parent / _last_part(toml)["mesh"]
    shutil.copy(BAD / "open_box.stl", mesh)
    return [VALID_LOG, "--robot", toml, "--solver", "newton-euler"], mesh.resolve()


def _missing_mesh(tmp_path):
    toml = _robot_copy(tmp_path)
    mesh = toml.parent / _last_part(toml)["mesh"]
    mesh.unlink()
    return [VALID_LOG, "--robot", toml, "--solver", "newton-euler"], mesh.resolve()


def _invalid_toml(tmp_path):
    toml = BAD / "invalid_toml_robot.toml"
    return [VALID_LOG, "--robot", toml, "--solver", "newton-euler"], toml


def _robot_is_directory(tmp_path):
    path = tmp_path / "robot_dir"
    path.mkdir()
    return [VALID_LOG, "--robot", path, "--solver", "newton-euler"], path


# --- recordings written at run time: bags (rosbags' writers) and Parquet ---------------

_TOPIC_MAP = ROOT / "logs" / "topics_example.toml"


def _bag_log(seconds: float = 1.0) -> LogData:
    log = read_log(ROOT / "logs" / "turning_default.csv")
    rows = log.samples[log.samples["time_s"] <= seconds].reset_index(drop=True)
    return LogData(rows, {})


def _bag(name, kind="mcap", topics=None, records=None, damage=None, **every):
    """A bad bag: ``topics`` edits the example topic map's text (old, new), ``records``
    edits the messages, ``damage`` edits the written bag's storage file."""
    def make(tmp_path):
        pytest.importorskip("rosbags")
        from bag_fixtures import _typestore, messages, storage_file, write_records

        typestore = _typestore(kind)
        recs = messages(_bag_log(), typestore, **every)
        if records is not None:
            recs = records(recs, typestore)
        bag = write_records(recs, tmp_path / name, kind, typestore)
        if damage is not None:
            damage(storage_file(bag))
        topic_map = _TOPIC_MAP
        if topics is not None:
            topic_map = tmp_path / "topics.toml"
            topic_map.write_text(_TOPIC_MAP.read_text().replace(*topics))
        return [bag, "--topics", topic_map, "--solver", "newton-euler"], bag
    return make


def _backwards(recs, typestore):
    imu = [r for r in recs if r[0] == "/imu/data"]
    a, b = imu[4][3].header, imu[5][3].header  # messages 5 and 6 swap stamps
    a.stamp, b.stamp = b.stamp, a.stamp
    return recs


_CUSTOM_TAU = "acme_msgs/msg/Tau"


def _custom_tau(recs, typestore):
    from rosbags.typesys import get_types_from_msg

    typestore.register(get_types_from_msg("float64 data", _CUSTOM_TAU))
    tau = typestore.types[_CUSTOM_TAU]
    return [(t, _CUSTOM_TAU, ns, tau(data=msg.data)) if t == "/posture/tau" else (t, m, ns, msg)
            for t, m, ns, msg in recs]


def _drop_definition(db3: Path) -> None:
    import sqlite3

    with sqlite3.connect(db3) as con:
        con.execute("DELETE FROM message_definitions WHERE topic_type = ?", (_CUSTOM_TAU,))
    con.close()


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def _overwrite_middle(path: Path) -> None:
    data = bytearray(path.read_bytes())
    at = len(data) // 3
    data[at:at + 2000] = b"\xff" * 2000
    path.write_bytes(bytes(data))


def _bag_without_topic_map(tmp_path):
    args, bag = _bag("no_map")(tmp_path)
    return [bag, "--solver", "newton-euler"], bag


def _bad_topic_map(tmp_path):
    args, _bag_path = _bag("map_typo", topics=('field = "data"', 'fields = "data"'))(tmp_path)
    return args, args[2]


def _parquet_null(tmp_path):
    pa = pytest.importorskip("pyarrow")
    pq = pytest.importorskip("pyarrow.parquet")
    path = tmp_path / "null_cell.parquet"
    roll = pa.array([0.0] * 5 + [None] + [0.0] * 6, type=pa.float64())
    pq.write_table(pa.table({"time_s": [0.01 * i for i in range(12)], "roll_rad": roll,
                             "wheel_left_rad_s": [1.0] * 12, "wheel_right_rad_s": [1.0] * 12}), path)
    return [path, "--solver", "newton-euler"], path


_LAST_PART = _last_part(bundled_robot_path())
_LAST_PART_NAME = repr(_LAST_PART["name"])
_LAST_PART_MASS_KEY = "'mass_kg'" if "mass_kg" in _LAST_PART else "'density_kg_m3'"


# --- the corpus: case, how to build it, pieces the one-line message must contain -----

CASES = [
    # malformed CSV (docs/log_format.md)
    ("missing_required_column", _fixture("missing_required_column.csv"),
     ["line 3 (header)", "missing required column(s) wheel_right_rad_s",
      "found columns: time_s, roll_rad, wheel_left_rad_s, actuator_left_m"]),
    ("non_numeric_cell", _fixture("non_numeric_cell.csv"),
     ["line 8 (data row 5)", "column 'roll_rad'", "non-numeric cell 'abc'"]),
    ("empty_cell", _fixture("empty_cell.csv"),
     ["line 10 (data row 7)", "column 'wheel_left_rad_s'", "empty cell"]),
    ("nan_cell", _fixture("nan_cell.csv"),
     ["line 7 (data row 4)", "column 'roll_rad'", "NaN or inf value 'nan'"]),
    ("inf_cell", _fixture("inf_cell.csv"),
     ["line 12 (data row 9)", "column 'wheel_right_rad_s'", "NaN or inf value 'inf'"]),
    ("overflowing_number", _fixture("overflowing_number.csv"),
     ["line 8 (data row 5)", "column 'wheel_right_rad_s'", "NaN or inf value '1e400'"]),
    ("time_not_increasing", _fixture("time_not_increasing.csv"),
     ["line 9 (data row 6)", "column 'time_s'", "not strictly increasing",
      "'0.04' follows '0.04' (line 8)"]),
    ("too_few_samples", _fixture("too_few_samples.csv"),
     ["lines 4-8", "too few samples to analyse: 5 data rows, at least 10 needed"]),
    ("one_sample", _fixture("one_sample.csv"),
     ["line 4 (data row 1)", "too few samples to analyse: 1 data row, at least 10 needed"]),
    # Without --strict such a column is dropped with a notice (tests/test_aliases.py).
    ("unknown_unit_suffix", _fixture("unknown_unit_suffix.csv", "--strict"),
     ["line 3 (header)", "column 'pitch_degrees'", "unknown unit suffix", "_deg_s"]),
    ("empty_file", _fixture("empty_file.csv"), ["empty file"]),
    ("binary_file", _fixture("binary_file.csv"),
     ["line 3", "binary file (NUL byte at byte offset 29)"]),
    ("not_utf8", _fixture("not_utf8.csv"),
     ["line 1", "non-UTF-8", "invalid byte 0xfc at byte offset 13"]),
    ("header_only", _fixture("header_only.csv"), ["line 3 (header)", "header only, no data rows"]),
    ("ragged_row", _fixture("ragged_row.csv"),
     ["line 11 (data row 8)", "column 'wheel_right_rad_s'", "ragged row: 3 fields, expected 4"]),
    ("truncated_last_row", _fixture("truncated_last_row.csv"),
     ["line 15 (data row 12)", "column 'wheel_left_rad_s'", "ragged row: 2 fields, expected 4"]),
    ("decimal_comma", _fixture("decimal_comma.csv"),
     ["line 4 (data row 1)", "ragged row: 8 fields, expected 4", "extra field"]),
    ("duplicate_column", _fixture("duplicate_column.csv"),
     ["line 3 (header)", "column 'roll_rad'", "duplicate column (columns 2 and 5)"]),
    ("duplicate_after_unit_conversion", _fixture("duplicate_after_unit_conversion.csv"),
     ["line 3 (header)", "column 'roll_rad'", "'roll_deg' and 'roll_rad' both give roll_rad"]),
    ("space_in_column_name", _fixture("space_in_column_name.csv"),
     ["line 3 (header)", "column 'roll rad'", "invalid column name"]),
    ("semicolon_separator", _fixture("semicolon_separator.csv"),
     ["line 3 (header)", "column 'time_s;roll_rad;wheel_left_rad_s;wheel_right_rad_s'",
      "invalid column name"]),
    ("trailing_comma", _fixture("trailing_comma.csv"),
     ["line 3 (header)", "empty column name (column 5)"]),
    ("metadata_line_without_colon", _fixture("metadata_line_without_colon.csv"),
     ["line 2", "'# key: value'", "'# recorded in the lab'"]),
    ("duplicate_metadata_key", _fixture("duplicate_metadata_key.csv"),
     ["line 3", "duplicate metadata key 'robot' (first on line 1)"]),
    ("concatenated_logs", _fixture("concatenated_logs.csv"),
     ["line 16 (data row 13)", "comment or metadata line among the data rows", "two logs joined"]),
    ("repeated_header", _fixture("repeated_header.csv"),
     ["line 16 (data row 13)", "the header row repeats (first on line 3)"]),
    ("unclosed_quote", _fixture("unclosed_quote.csv"),
     ["line 6 (data row 3)", "column 'roll_rad'", "unclosed quote"]),
    # well-formed, but no motion of the robot produces it (PhysicalLimits)
    ("roll_degrees_in_rad_column", _fixture("roll_degrees_in_rad_column.csv"),
     ["line 9 (data row 6)", "column 'roll_rad'", "roll '-1.75'", "inside the floor", "roll_deg"]),
    ("wheel_rate_implausible", _fixture("wheel_rate_implausible.csv"),
     ["line 4 (data row 1)", "column 'wheel_left_rad_s'", "'100000.0'",
      "beyond the physical limit ±1000 rad/s"]),
    ("time_gap_3s", _fixture("time_gap_3s.csv"),
     ["line 104 (data row 101)", "column 'time_s'", "time gap of 3.001 s after '0.099' (line 103)",
      "split the log at the gap"]),
    ("time_ms_holding_seconds", _fixture("time_ms_holding_seconds.csv"),
     ["column 'time_ms'", "median time step 1e-06 s", "another unit"]),
    ("time_s_holding_milliseconds", _fixture("time_s_holding_milliseconds.csv"),
     ["column 'time_s'", "median time step 1 s (1 Hz)", "milliseconds in a _s column"]),
    # bags and Parquet logs (docs/log_format.md#ros-bags, #parquet-logs)
    ("bag_missing_topic", _bag("missing_topic", topics=('"/imu/data"', '"/imu/data_raw"')),
     ["topic '/imu/data_raw'", "no such topic in the bag", "/imu/data (sensor_msgs/msg/Imu)"]),
    ("bag_field_not_in_type", _bag("no_field", topics=("angular_velocity.x", "angular_velocity.q")),
     ["topic '/imu/data' (sensor_msgs/msg/Imu)", "field 'angular_velocity.q'",
      "geometry_msgs/msg/Vector3 has no field 'q'"]),
    ("bag_joint_not_in_names", _bag("no_joint", topics=("velocity[wheel_left]", "velocity[wheel_middle]")),
     ["topic '/joint_states'", "field 'velocity[wheel_middle]'", "message 1",
      "joint name 'wheel_middle' not in name[] (screw_left, wheel_left, wheel_right, screw_right)"]),
    ("bag_too_few_messages", _bag("few_tau", tau_every=200),
     ["topic '/posture/tau'", "too few messages: 6, at least 10 needed"]),
    ("bag_stamps_backwards", _bag("backwards", records=_backwards),
     ["topic '/imu/data'", "header stamp 0.004000000 s of message 6 is not after 0.005000000 s of message 5",
      "stamps going backwards"]),
    ("bag_truncated", _bag("truncated", damage=_truncate),
     ["cannot read the bag, truncated or corrupt?", "File end magic is invalid"]),
    ("bag_corrupt", _bag("corrupt.bag", kind="ros1", damage=_overwrite_middle),
     ["cannot read the bag, truncated or corrupt?"]),
    ("bag_unknown_type_without_definition", _bag("custom", kind="sqlite3", records=_custom_tau,
                                                 damage=_drop_definition),
     ["topic '/posture/tau'", "message type acme_msgs/msg/Tau has no definition in the bag"]),
    ("bag_without_topic_map", _bag_without_topic_map, ["a bag needs a topic map", "--topics FILE"]),
    ("bad_topic_map", _bad_topic_map, ["[tau_Nm]: unknown key(s) fields"]),
    ("parquet_null_cell", _parquet_null, ["index 5", "column 'roll_rad'", "null (missing) value"]),
    # the path itself
    ("directory", _directory, ["is a directory, not a log file"]),
    ("missing_file", _missing_file, ["file not found"]),
    # the robot description (--robot)
    ("invalid_toml_robot", _invalid_toml, ["TOML syntax error", "line 9, column 13"]),
    ("robot_is_directory", _robot_is_directory, ["cannot read robot description"]),
    ("negative_mass_robot", _negative_mass,
     [f"part {_LAST_PART_NAME}", f"{_LAST_PART_MASS_KEY} must be > 0, got -"]),
    ("not_watertight_mesh", _not_watertight,
     [f"part {_LAST_PART_NAME}", "mesh is not watertight"]),
    ("missing_mesh", _missing_mesh, [f"part {_LAST_PART_NAME}", "mesh file not found"]),
]


def test_corpus_has_every_kind_and_every_fixture_is_used():
    # Fails if a fixture in tests/data/bad/ has no case here (or a case lost its
    # fixture), or if the corpus shrinks below the 20 kinds it must cover.
    assert len(CASES) >= 20
    used = {"open_box.stl", "roll_past_tip_over.csv", "form_feed_in_column_name.csv",
            "invalid_toml_robot.toml"}
    used |= {make.fixture for _id, make, _pieces in CASES if hasattr(make, "fixture")}
    assert used == {p.name for p in BAD.iterdir()}


def _run_in_process(args, capsys) -> SimpleNamespace:
    """The CLI's main() in this process: an exception escaping it fails the test."""
    from zmp_analysis.cli import app as cli

    capsys.readouterr()
    try:
        code = cli.main([str(a) for a in args])
    except SystemExit as exc:  # argparse usage errors
        code = exc.code
    captured = capsys.readouterr()
    return SimpleNamespace(returncode=code, stdout=captured.out, stderr=captured.err)


#: Cases also run through a real ``zmp-analyze`` process in the default suite (the
#: whole corpus runs that way with ``-m slow``): a log format error, a physical
#: limit, a path error, a robot error and a bad bag.
SUBPROCESS_SAMPLE = {"nan_cell", "wheel_rate_implausible", "directory", "negative_mass_robot",
                     "bag_missing_topic"}


@pytest.mark.parametrize("make, pieces", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_through_cli(tmp_path, capsys, make, pieces):
    # A user running zmp-analyze on bad input: fails unless the exit code is 2, stderr is
    # exactly one line naming the file and holding every expected piece (location and
    # problem), no exception escapes (no traceback), and an earlier report of that name
    # is untouched. In this process, for speed; see the subprocess variants below.
    _check_refused(tmp_path, make, pieces, lambda args: _run_in_process(args, capsys))


@pytest.mark.parametrize(
    "make, pieces",
    [pytest.param(*c[1:], id=c[0], marks=() if c[0] in SUBPROCESS_SAMPLE else pytest.mark.slow) for c in CASES],
)
def test_bad_input_through_cli_subprocess(tmp_path, make, pieces):
    # The same through a real zmp-analyze process (its own interpreter start-up, its
    # own stderr): a traceback printed by the interpreter would show here.
    _check_refused(tmp_path, make, pieces, _run_cli)


def _check_refused(tmp_path, make, pieces, run):
    args, named = make(tmp_path)
    out = tmp_path / "out"
    earlier = out / Path(str(args[0])).stem
    earlier.mkdir(parents=True)
    (earlier / "report.html").write_text("earlier report")
    (earlier / "summary.json").write_text("{}")
    before = _snapshot(out)

    proc = run([*args, "--out", out])

    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr + proc.stdout
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and proc.stderr.endswith("\n"), proc.stderr
    line = lines[0]
    assert line.startswith("zmp-analyze: "), line
    assert str(named) in line, line
    for piece in pieces:
        assert piece in line, (piece, line)
    assert _snapshot(out) == before


def test_failed_run_creates_no_output_directory(tmp_path):
    # Fails if a run refused for a bad log or a bad robot leaves an (empty) report
    # tree behind where there was none.
    for make in (_fixture("nan_cell.csv"), _invalid_toml):
        out = tmp_path / f"out_{make.__name__}"
        args, _named = make(tmp_path)
        proc = _run_cli([*args, "--out", out])
        assert proc.returncode == 2, proc.stderr
        assert not out.exists()


# --- the unreadable file ------------------------------------------------------------

def _deny_reading(monkeypatch, target: Path) -> None:
    """Make every open() of ``target`` raise PermissionError, as mode 000 does for non-root."""
    real_open = io.open

    def guarded_open(file, *args, **kwargs):
        if isinstance(file, (str, bytes, os.PathLike)) and os.fsdecode(file) == str(target):
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(target))
        return real_open(file, *args, **kwargs)

    monkeypatch.setattr(io, "open", guarded_open)
    monkeypatch.setattr(builtins, "open", guarded_open)


def test_unreadable_log_in_process(tmp_path, monkeypatch, capsys):
    # Fails if a log that cannot be opened (permission denied) is anything but a one-line
    # LogFormatError naming the file and the OS reason, or an exit-2 one-liner in the CLI.
    log = tmp_path / "locked.csv"
    shutil.copy(VALID_LOG, log)
    _deny_reading(monkeypatch, log)
    with pytest.raises(LogFormatError) as info:
        read_log(log)
    message = str(info.value)
    assert message == f"{log}: cannot read file: Permission denied"

    out = tmp_path / "out"
    code = main([str(log), "--solver", "newton-euler", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 2
    assert captured.err.splitlines() == [f"zmp-analyze: {log}: cannot read file: Permission denied"]
    assert not out.exists()


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0,
                    reason="running as root: root opens a file whatever its mode or its "
                           "directory's, so no file is unreadable to a subprocess; "
                           "test_unreadable_log_in_process covers the case in-process")
def test_unreadable_log_through_cli(tmp_path):
    # Fails if a log in a directory the user may not read gives anything but exit 2
    # and one line naming the file and the permission problem.
    locked = tmp_path / "locked"
    locked.mkdir()
    log = locked / "run.csv"
    shutil.copy(VALID_LOG, log)
    locked.chmod(0)
    try:
        proc = _run_cli([log, "--solver", "newton-euler", "--out", tmp_path / "out"])
    finally:
        locked.chmod(0o755)
    assert proc.returncode == 2
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and str(log) in lines[0] and "Permission denied" in lines[0]
    assert "Traceback" not in proc.stderr


# --- physically impossible but well-formed: analysed and flagged --------------------

def _summary(out: Path, stem: str) -> dict:
    return json.loads((out / stem / "summary.json").read_text())


def test_roll_past_tip_over_is_analysed_and_flagged(tmp_path):
    # A replayed fall (roll ramps to 60 deg, past the static tip-over angle): fails unless
    # the report is written with exit 0, flags lift-off and lost margin, and the
    # timeseries shows the left wheel pulled by the floor once the lean is held.
    out = tmp_path / "out"
    proc = _run_cli([BAD / "roll_past_tip_over.csv", "--solver", "newton-euler", "--out", out])
    assert proc.returncode == 0, proc.stderr
    summary = _summary(out, "roll_past_tip_over")
    kinds = {flag["kind"] for flag in summary["flags"]}
    assert {"lift_off", "margin"} <= kinds
    assert summary["min_margin_m"] < 0
    ts = pd.read_csv(out / "roll_past_tip_over" / "timeseries.csv")
    held = ts[ts["time_s"] > 1.2]
    # Static tip-over: the ground projection of the COM, -h sin(theta), lies beyond
    # the right contact (y = -b/2) once sin(theta) > b / (2 h); 60 deg is far past it.
    robot = load_robot()
    assert math.sin(math.radians(60)) > 0.5 * robot.track_m / robot.com_height_m
    assert (held["fz_left_N"] < 0).all() and held["lift_off"].all()
    assert (held["margin_m"] < 0).all()


def test_roll_past_tip_over_fails_with_fail_on_flag(tmp_path):
    # Fails unless --fail-on-flag turns the flagged fall into exit 1 (still one report).
    out = tmp_path / "out"
    proc = _run_cli([BAD / "roll_past_tip_over.csv", "--solver", "newton-euler", "--out", out,
                     "--fail-on-flag"])
    assert proc.returncode == 1, proc.stderr
    assert (out / "roll_past_tip_over" / "report.html").is_file()


def test_small_lean_of_the_same_log_is_not_flagged(tmp_path, capsys):
    # Control for the two tests above: the same log with the roll scaled down to a
    # 5 deg lean must give no lift-off or margin flag, so those flags come from the lean.
    log = read_log(BAD / "roll_past_tip_over.csv")
    frame = log.samples.copy()
    frame["roll_rad"] *= 5.0 / 60.0
    path = tmp_path / "small_lean.csv"
    write_log(LogData.from_frame(frame, log.metadata), path)
    out = tmp_path / "out"
    code = main([str(path), "--solver", "newton-euler", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    kinds = {flag["kind"] for flag in _summary(out, "small_lean")["flags"]}
    assert not kinds & {"lift_off", "margin"}


# --- the physical limits ------------------------------------------------------------

@pytest.mark.parametrize("name", ["roll_degrees_in_rad_column.csv", "wheel_rate_implausible.csv",
                                  "time_gap_3s.csv", "time_ms_holding_seconds.csv",
                                  "time_s_holding_milliseconds.csv"])
def test_implausible_logs_are_well_formed_and_refused_only_by_the_limits(name):
    # Fails if one of these logs breaks a format rule (then the case would test the
    # format, not the limits) or if the limits let it through.
    assert len(read_log(BAD / name)) >= 10
    with pytest.raises(LogFormatError):
        read_log(BAD / name, limits=PhysicalLimits())


def _log_frame(n=200, step_s=0.01, roll_rad=0.0, wheel_rad_s=5.0):
    t = np.arange(n) * step_s
    return pd.DataFrame({"time_s": t, "roll_rad": np.full(n, roll_rad),
                         "wheel_left_rad_s": np.full(n, wheel_rad_s),
                         "wheel_right_rad_s": np.full(n, wheel_rad_s)})


@pytest.mark.parametrize("column, limit, make", [
    ("roll_rad", MAX_ABS_ROLL_RAD, lambda v: _log_frame(roll_rad=v)),
    ("wheel_left_rad_s", MAX_ABS_WHEEL_RATE_RAD_S, lambda v: _log_frame(wheel_rad_s=v)),
])
def test_value_limits_are_where_the_constants_say(column, limit, make):
    # Fails if a value just inside a documented limit is refused or one just beyond
    # it (either sign) is accepted, i.e. if the code and the constant disagree.
    for sign in (1.0, -1.0):
        LogData.from_frame(make(sign * limit * (1 - 1e-9)), limits=PhysicalLimits())
        with pytest.raises(LogFormatError, match=rf"index 0, column '{column}'"):
            LogData.from_frame(make(sign * limit * (1 + 1e-9)), limits=PhysicalLimits())


def test_time_step_limits_are_where_the_constants_say():
    # Fails if the median-step and gap limits do not sit at their documented values.
    LogData.from_frame(_log_frame(step_s=MIN_MEDIAN_TIME_STEP_S * 1.01), limits=PhysicalLimits())
    with pytest.raises(LogFormatError, match="median time step"):
        LogData.from_frame(_log_frame(step_s=MIN_MEDIAN_TIME_STEP_S * 0.99), limits=PhysicalLimits())
    def with_gap(gap_s):
        frame = _log_frame(step_s=0.001)
        frame.loc[100:, "time_s"] = 0.099 + gap_s + 0.001 * np.arange(100)
        return frame

    LogData.from_frame(with_gap(MAX_TIME_STEP_S * (1 - 1e-6)), limits=PhysicalLimits())
    with pytest.raises(LogFormatError, match=r"index 100, column 'time_s': time gap of 0\.1001 s"):
        LogData.from_frame(with_gap(MAX_TIME_STEP_S * 1.001), limits=PhysicalLimits())


def test_default_gap_limit_is_half_the_period_of_the_default_cutoff():
    # The io layer may not import dynamics, so it restates the kinematics' default
    # cutoff its default gap limit is derived from. Reference: half the period of
    # kinematics.DEFAULT_CUTOFF_HZ, computed here. Fails if the default limits
    # refuse a gap just below it or accept one just above (the two cutoffs drifted
    # apart, or the derivation changed).
    half_period_s = 0.5 / DEFAULT_CUTOFF_HZ

    def with_gap(gap_s):
        frame = _log_frame(step_s=0.001)
        frame.loc[100:, "time_s"] = 0.099 + gap_s + 0.001 * np.arange(100)
        return frame

    LogData.from_frame(with_gap(half_period_s * (1 - 1e-6)), limits=PhysicalLimits())
    with pytest.raises(LogFormatError, match=r"index 100, column 'time_s': time gap"):
        LogData.from_frame(with_gap(half_period_s * (1 + 1e-6)), limits=PhysicalLimits())


def test_cli_gap_limit_follows_the_cutoff(tmp_path, capsys):
    # A 0.15 s gap is too long to interpolate across under a 5 Hz cutoff (limit
    # 0.1 s) but not under a 2 Hz cutoff (limit 0.25 s): fails if the CLI does
    # not derive the limit from the cutoff it is given. The automatic choice
    # accepts it and stays below 0.5 / gap.
    frame = _log_frame(n=600, step_s=0.005)
    frame.loc[300:, "time_s"] += 0.15
    path = tmp_path / "gap_150ms.csv"
    write_log(LogData.from_frame(frame), path)
    code = main([str(path), "--solver", "newton-euler", "--out", str(tmp_path / "a"), "--cutoff-hz", "5"])
    err = capsys.readouterr().err
    assert code == 2 and "time gap of 0.155 s" in err
    code = main([str(path), "--solver", "newton-euler", "--out", str(tmp_path / "b"),
                 "--cutoff-hz", "2"])
    assert code == 0, capsys.readouterr().err
    code = main([str(path), "--solver", "newton-euler", "--out", str(tmp_path / "c")])
    assert code == 0, capsys.readouterr().err
    summ = json.loads((tmp_path / "c" / "gap_150ms" / "summary.json").read_text())
    assert summ["cutoff_hz"] <= 0.5 / 0.155


def test_limits_are_off_for_a_plain_read():
    # The file format bounds no value (the round trip of any finite double is exact);
    # fails if a plain read_log / from_frame started applying the physical limits.
    LogData.from_frame(_log_frame(roll_rad=10.0, wheel_rad_s=1e6))
    with pytest.raises(ValueError):
        PhysicalLimits(max_abs_roll_rad=0.0)
    with pytest.raises(TypeError):
        read_log(VALID_LOG, limits={"max_abs_roll_rad": 1.0})


# --- regressions found by tests/test_fuzz_reader.py ---------------------------------

def test_unclosed_quote_is_reported_where_it_opens():
    # Fuzzing found that a stray quote made the reader merge the rest of the file into
    # one record and report a ragged row at the last line. Fails unless the line and
    # column where the quote opens are named.
    message = str(pytest.raises(LogFormatError, read_log, BAD / "unclosed_quote.csv").value)
    assert message == (f"{BAD / 'unclosed_quote.csv'}, line 6 (data row 3), column 'roll_rad': "
                       "malformed CSV: unclosed quote (a field opened with '\"' does not close "
                       "on this line)")


def test_line_break_characters_in_names_keep_the_message_on_one_line():
    # Fuzzing found that a recorded column name holding a form feed (kept through an
    # alias map) split the message into two lines for str.splitlines() and terminals.
    path = BAD / "form_feed_in_column_name.csv"
    with pytest.raises(LogFormatError) as info:
        read_log(path, aliases={"imu\x0croll": "imu_roll_rad"})
    message = str(info.value)
    assert len(message.splitlines()) == 1
    assert "found columns: time_s, imu\\x0croll, wheel_left_rad_s" in message
    assert message.startswith(f"{path}, line 3 (header): missing required column(s) roll_rad")


def test_batch_and_api_apply_the_physical_limits(tmp_path):
    # Fails if the limits guard only the single-log command: analyze(path) must refuse
    # the implausible log with a LogFormatError naming the column, and a batch must
    # list it as failed (exit 1) while still writing the good log's report.
    import zmp_analysis as za
    from zmp_analysis.reporting.batch import run_batch

    bad = BAD / "wheel_rate_implausible.csv"
    with pytest.raises(za.LogFormatError, match="wheel_"):
        za.analyze(bad, solver="newton-euler")
    result = run_batch([VALID_LOG, bad], tmp_path / "out", options=za.AnalysisOptions(solver="newton-euler"),
                       jobs=1, progress=False)
    assert result.n_ok == 1 and result.n_failed == 1
    (failed,) = result.failed
    assert "wheel_" in failed.error
    assert (tmp_path / "out" / VALID_LOG.stem / "report.html").is_file()


# --- garbage input: bounded work ----------------------------------------------------

_CLI_IN_CHILD = """
import json, resource, subprocess, sys
timing, args = sys.argv[1], json.loads(sys.argv[2])
grandchild = ("import json, sys\\n"
              "from zmp_analysis.cli.app import main\\n"
              "def rchar():\\n"
              "    return int(open('/proc/self/io').read().split('rchar:')[1].split()[0])\\n"
              "begin = rchar()\\n"
              "code = main(sys.argv[2:])\\n"
              "open(sys.argv[1], 'w').write(json.dumps(rchar() - begin))\\n"
              "sys.exit(code)\\n")
proc = subprocess.run([sys.executable, "-c", grandchild, timing, *args], capture_output=True, text=True,
                      timeout=120)
print(json.dumps({"code": proc.returncode, "out": proc.stdout, "err": proc.stderr,
                  "maxrss_mb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024}))
"""


def _measured_cli(args, timing: Path) -> dict:
    """cli.main(args) in a grandchild: exit code, output, bytes main() read and peak RSS [MB].

    The child runs only that one process, so RUSAGE_CHILDREN is the grandchild's own
    peak, not that of an earlier subprocess of the test run. The bytes read are the
    grandchild's ``rchar`` (/proc/self/io: every byte read() returned) during main(),
    after the imports.
    """
    proc = subprocess.run([sys.executable, "-c", _CLI_IN_CHILD, str(timing), json.dumps([str(a) for a in args])],
                          capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr
    run = json.loads(proc.stdout)
    run["bytes_read"] = json.loads(timing.read_text())
    return run


def _bytes_read() -> int:
    """Bytes this process has read so far (``rchar`` of /proc/self/io)."""
    return int(Path("/proc/self/io").read_text().split("rchar:")[1].split()[0])


#: Most a refusal of the 2 GB files below may read [B]: the first SNIFF_BYTES and a
#: few blocks of at most 8 MB, plus modules imported on first use. Reading the file
#: whole, or scanning it for line breaks, reads all 2048 MB.
_REFUSAL_READ_LIMIT = 64 * 2**20


def _sparse_nul_file(path: Path, size: int, head: bytes = b"") -> Path:
    """``head`` followed by NUL bytes up to ``size`` bytes: a sparse file, no disk used."""
    with open(path, "wb") as fh:
        fh.write(head)
        fh.seek(size - 1)
        fh.write(b"\x00")
    return path


_LOG_HEAD = VALID_LOG.read_bytes()[:200]  # metadata, header and a few rows, cut mid-row


def _check_one_line(code, out, err, path, pieces):
    assert code == 2, err
    assert out == "" and "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"zmp-analyze: {path}"), err
    for piece in pieces:
        assert piece in lines[0], (piece, lines[0])


@pytest.mark.parametrize("head, chunked", [
    pytest.param(b"", False, id="nul_only-in_memory"),
    pytest.param(b"", True, id="nul_only-chunked", marks=pytest.mark.slow),
    pytest.param(_LOG_HEAD, False, id="log_head_then_nul-in_memory", marks=pytest.mark.slow),
    pytest.param(_LOG_HEAD, True, id="log_head_then_nul-chunked", marks=pytest.mark.slow),
])
def test_2gb_of_nul_bytes_is_refused_quickly_in_bounded_memory(tmp_path, head, chunked):
    # A 2 GB file of NUL bytes (a disk image, a file preallocated by a logger that
    # died), alone or after the first lines of a log. Reading it whole took 4.3 GB and
    # 11 s per 4 GB before a "binary file" message, or a MemoryError traceback. Fails
    # unless the CLI exits 2 with one line naming the file and the first NUL byte
    # (offset = length of the head), main() reads at most _REFUSAL_READ_LIMIT of it
    # (the work is bounded by what is read, whatever the machine's load) and the
    # process peaks under 600 MB RSS: the imports take ~150 MB and the reader a few
    # blocks of at most 8 MB, while holding the file would take 2048 MB for its bytes alone.
    path = _sparse_nul_file(tmp_path / "zeros.csv", 2 * 2**30, head)
    extra = ["--chunk-samples", "1000"] if chunked else []
    run = _measured_cli([path, "--solver", "newton-euler", "--out", tmp_path / "out", *extra],
                        tmp_path / "timing.json")
    _check_one_line(run["code"], run["out"], run["err"], path,
                    [f"binary file (NUL byte at byte offset {len(head)}), not a CSV log"])
    assert run["bytes_read"] < _REFUSAL_READ_LIMIT, run
    assert run["maxrss_mb"] < 600, run
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("head", [b"", _LOG_HEAD], ids=["nul_only", "log_head_then_nul"])
@pytest.mark.parametrize("chunked", [False, True], ids=["in_memory", "chunked"])
def test_2gb_of_nul_bytes_in_process(tmp_path, capsys, head, chunked):
    # The same file through main() in this process, both reading paths (the
    # subprocess variant above also measures memory). Fails unless it is refused
    # with one line after reading at most _REFUSAL_READ_LIMIT of its 2048 MB.
    path = _sparse_nul_file(tmp_path / "zeros.csv", 2 * 2**30, head)
    extra = ["--chunk-samples", "1000"] if chunked else []
    begin = _bytes_read()
    proc = _run_in_process([path, "--solver", "newton-euler", "--out", tmp_path / "out", *extra], capsys)
    assert _bytes_read() - begin < _REFUSAL_READ_LIMIT
    _check_one_line(proc.returncode, proc.stdout, proc.stderr, path,
                    [f"binary file (NUL byte at byte offset {len(head)}), not a CSV log"])


def _fifo(tmp_path):
    path = tmp_path / "a_fifo.csv"
    os.mkfifo(path)
    return path, "not a regular file (a FIFO)"


def _dev_zero(tmp_path):
    return Path("/dev/zero"), "not a regular file (a character device)"


_POSIX = pytest.mark.skipif(not hasattr(os, "mkfifo") or not os.path.exists("/dev/zero"),
                            reason="needs os.mkfifo and /dev/zero")


@_POSIX
def test_devices_and_fifos_are_refused_before_reading(tmp_path):
    # /dev/zero as a log was read until memory ran out; a FIFO without a writer blocks
    # in open() for ever. Both in one zmp-analyze run (one line per log). Fails unless
    # each is refused with one line naming the file and its kind, exit 2, within the
    # subprocess timeout of 60 s (a hang or an unbounded read hits it; a refusal
    # takes the interpreter start-up, 1-5 s).
    (zero, zero_kind), (fifo, fifo_kind) = _dev_zero(tmp_path), _fifo(tmp_path)
    proc = subprocess.run(cli_command() + [str(zero), str(fifo), "--solver", "newton-euler", "--out",
                                            str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == "" and "Traceback" not in proc.stderr
    assert proc.stderr.splitlines() == [
        f"zmp-analyze: {path}: {kind}, not a log file: save the log to a file first"
        for path, kind in ((zero, zero_kind), (fifo, fifo_kind))]
    assert not (tmp_path / "out").exists()


@_POSIX
@pytest.mark.parametrize("make", [_dev_zero, _fifo], ids=["dev_zero", "fifo"])
@pytest.mark.parametrize("chunked", [False, True], ids=["in_memory", "chunked"])
def test_devices_and_fifos_are_refused_in_process(tmp_path, capsys, make, chunked):
    # Both reading paths in this process, with an alarm after 20 s so that a read
    # without end or a blocking open fails the test instead of hanging it.
    import signal

    path, piece = make(tmp_path)
    extra = ["--chunk-samples", "1000"] if chunked else []

    def hung(signum, frame):
        raise TimeoutError("reading did not stop")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(20)
    try:
        proc = _run_in_process([path, "--solver", "newton-euler", "--out", tmp_path / "out", *extra], capsys)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    _check_one_line(proc.returncode, proc.stdout, proc.stderr, path,
                    [f"{path}: {piece}, not a log file"])


def test_memory_error_while_reading_is_one_line(tmp_path, monkeypatch, capsys):
    # A log too large for the memory left (simulated: the cell split raises
    # MemoryError, as it does under a memory limit). Fails if the MemoryError escapes
    # as a traceback instead of one line naming the file, exit 2, on either path.
    from zmp_analysis.io import blocks

    def no_memory(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(blocks, "split_cells", no_memory)
    for extra in ([], ["--chunk-samples", "1000"]):
        proc = _run_in_process([BAD / "non_numeric_cell.csv", "--solver", "newton-euler",
                                "--out", tmp_path / "out", *extra], capsys)
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.splitlines() == [
            f"zmp-analyze: {BAD / 'non_numeric_cell.csv'}: not enough memory to read the log (0 MB)"
            + ("" if extra else "; a long log is analysed in bounded memory, block by block, by "
               "zmp_analysis.analyze(path, chunk_samples=N) (zmp-analyze --chunk-samples N)")]


@pytest.mark.parametrize("chars, problem", [
    (100_000, "line 2: metadata 'notes': value of 100000 characters, longer than the 4096 allowed "
              "(a pasted file or a corrupt line?)"),
    (20_000_000, "line 2: no line break within 1048576 bytes from byte offset 13: not a CSV log "
                 "(a line of a log is at most 1048576 bytes)"),
], ids=["100k", "20M"])
def test_huge_metadata_value_is_refused_with_line_and_key(tmp_path, capsys, chars, problem):
    # A metadata value of 200 MB (a file pasted into the header) became a 200 MB report
    # page. Fails unless the CLI refuses such a value with one line naming file and
    # line (and the key, while the line is under MAX_LINE_BYTES; beyond it the line
    # limit refuses it first, at the line's start + 1 MiB, without reading the rest),
    # on both reading paths, and writes nothing. Line 2 starts at byte 13, after
    # "# robot: pr1\n" (counted by hand in valid_small.csv).
    lines = VALID_LOG.read_text().splitlines()
    lines.insert(1, "# notes: " + "x" * chars)
    path = tmp_path / "huge_metadata.csv"
    path.write_text("\n".join(lines) + "\n")
    for extra in ([], ["--chunk-samples", "1000"]):
        proc = _run_in_process([path, "--solver", "newton-euler", "--out", tmp_path / "out", *extra], capsys)
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.splitlines() == [f"zmp-analyze: {path}, {problem}"]
    assert not (tmp_path / "out").exists()


_BIDI = "\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069"


def test_bidi_controls_in_metadata_do_not_reach_the_report_raw(tmp_path, capsys):
    # A metadata value with a right-to-left override would display reversed text
    # (and reorder what follows it) in report.html. Fails if any of the embedding,
    # override or isolate controls appears raw in the page, or if it is not shown as
    # its visible escape text instead.
    from zmp_analysis.reporting.html import esc as _esc

    value = "run 7 " + _BIDI + " done"
    log = LogData.from_frame(_log_frame(), {"operator": value})
    path = write_log(log, tmp_path / "bidi.csv")
    assert read_log(path).metadata["operator"] == value  # the log itself keeps the text
    code = main([str(path), "--solver", "newton-euler", "--out", str(tmp_path / "out")])
    assert code == 0, capsys.readouterr().err
    page = (tmp_path / "out" / "bidi" / "report.html").read_text(encoding="utf-8")
    assert not any(c in page for c in _BIDI)
    assert "run 7 \\u202a\\u202b\\u202c\\u202d\\u202e\\u2066\\u2067\\u2068\\u2069 done" in page
    # Hand-written expectation: escapes for the controls, HTML escaping as before.
    assert _esc("a\u202e<b>:\u200f") == "a\\u202e&lt;b&gt;&#58;\\u200f"


# --- a long log still being written ---------------------------------------------------

def _growing_log(tmp_path, n=3000) -> Path:
    return write_log(LogData.from_frame(_log_frame(n=n, step_s=0.001)), tmp_path / "growing.csv")


def _append_rows(path: Path, rows: int = 50) -> None:
    last = float(path.read_text().rstrip("\n").rsplit("\n", 1)[1].split(",")[0])
    with open(path, "a") as fh:
        for k in range(1, rows + 1):
            fh.write(f"{last + 0.001 * k!r},0.0,5.0,5.0\n")


def test_stream_refuses_a_log_appended_during_the_second_pass(tmp_path):
    # A logger still writing while the chunked analysis reads: the reader used to stop
    # at the validated rows and analyse the file as if complete (the change check sat
    # after the last block, which a reader stopping at the rows it needs never asks
    # for). Fails unless the block that completes the validated rows is refused.
    from zmp_analysis.io import LogStream

    path = _growing_log(tmp_path)
    stream = LogStream(path, block_bytes=4096)
    rows = 0
    blocks = stream.blocks()
    rows += len(next(blocks))
    _append_rows(path)
    with pytest.raises(LogFormatError, match="file changed since it was validated") as info:
        for block in blocks:
            rows += len(block)
            if rows >= stream.n_samples:
                break  # as a reader that has all the rows it needs
    assert str(info.value).startswith(f"{path}: file changed")
    assert rows < stream.n_samples


def test_stream_refuses_a_log_appended_between_passes_or_during_the_first(tmp_path):
    # Fails unless a file grown after validation is refused at the first block of the
    # next pass, and a file grown while it is validated is refused at once.
    from zmp_analysis.io import LogStream

    path = _growing_log(tmp_path)
    stream = LogStream(path, block_bytes=4096)
    assert sum(len(b) for b in stream.blocks()) == stream.n_samples == 3000  # unchanged: read whole
    _append_rows(path)
    with pytest.raises(LogFormatError, match="file changed since it was validated"):
        next(stream.blocks())

    path = _growing_log(tmp_path / "..", n=3000)
    appended = []

    def progress(fraction):
        if not appended:
            appended.append(fraction)
            _append_rows(path)

    with pytest.raises(LogFormatError, match="file changed while it was being read"):
        LogStream(path, block_bytes=4096, progress=progress)
