"""Tests of zmp_analysis.io.logfile: reading, validating and writing experiment logs.

The broken inputs are fixture files in tests/data/ (one per error kind); their
expected line numbers were counted by hand in the files.
"""

import math
import os
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zmp_analysis.io import LogStream
from zmp_analysis.errors import LogFormatError
from zmp_analysis.io import (
    COLUMNS,
    MAX_LINE_BYTES,
    MAX_METADATA_CHARS,
    OPTIONAL_COLUMNS,
    REQUIRED_COLUMNS,
    SNIFF_BYTES,
    UNIT_SUFFIXES,
    LogData,
    read_log,
    split_unit_suffix,
    write_log,
)

DATA = Path(__file__).parent / "data"
ALIASES_TOML = DATA / "aliases_example.toml"


def _error_of(path, **kwargs) -> str:
    with pytest.raises(LogFormatError) as info:
        read_log(path, **kwargs)
    message = str(info.value)
    assert "\n" not in message and "\r" not in message, "message must be one line"
    assert str(path) in message, "message must name the file"
    return message


def _bits(frame: pd.DataFrame) -> np.ndarray:
    return frame.to_numpy(dtype=np.float64).view(np.uint64)


# --- one fixture file per error kind -------------------------------------------------

BROKEN = [
    # file, line, column, what the message must say
    ("bad_missing_column.csv", 3, None,
     ["missing required column", "wheel_right_rad_s", "found columns: time_s, roll_rad, "
      "wheel_left_rad_s, actuator_left_m"]),
    ("bad_unknown_suffix.csv", 3, "pitch_degrees", ["unknown unit suffix", "_deg_s"]),
    ("bad_non_numeric.csv", 8, "roll_rad", ["non-numeric cell 'abc'", "data row 5"]),
    ("bad_empty_cell.csv", 10, "wheel_left_rad_s", ["empty cell", "data row 7"]),
    ("bad_nan.csv", 7, "roll_rad", ["NaN or inf", "'nan'"]),
    ("bad_inf.csv", 12, "wheel_right_rad_s", ["NaN or inf", "'inf'"]),
    ("bad_time_not_increasing.csv", 9, "time_s",
     ["not strictly increasing", "'0.04' follows '0.04' (line 8)"]),
    ("bad_duplicate_column.csv", 3, "roll_rad", ["duplicate column", "columns 2 and 5"]),
    ("bad_duplicate_after_conversion.csv", 3, "roll_rad",
     ["duplicate column", "'roll_deg' and 'roll_rad' both give roll_rad"]),
    ("bad_too_few_samples.csv", None, None,
     ["lines 4-8", "too few samples", "5 data rows", "at least 10"]),
    ("bad_empty.csv", None, None, ["empty file"]),
    ("bad_binary.csv", 3, None, ["binary file", "NUL byte"]),
    ("bad_not_utf8.csv", 1, None, ["non-UTF-8", "0xfc"]),
    ("bad_header_only.csv", 3, None, ["header only", "no data rows"]),
    ("bad_ragged_rows.csv", 11, "wheel_right_rad_s",
     ["ragged row", "3 fields, expected 4", "data row 8"]),
    ("bad_metadata_line.csv", 2, None, ["'# key: value'", "'# recorded in the lab'"]),
    ("bad_duplicate_metadata.csv", 3, None, ["duplicate metadata key 'robot'", "line 1"]),
    ("bad_column_name.csv", 3, "roll rad", ["invalid column name", "alias"]),
]


#: Fixtures refused only by a strict read (a plain one drops the unknown column).
STRICT_ONLY = {"bad_unknown_suffix.csv"}


@pytest.mark.parametrize("name, line, column, phrases", BROKEN, ids=[b[0] for b in BROKEN])
def test_broken_fixture_names_file_line_column_and_problem(name, line, column, phrases):
    path = DATA / name
    message = _error_of(path, strict=name in STRICT_ONLY)
    if line is not None:
        assert f"line {line}" in message, message
    if column is not None:
        assert f"column {column!r}" in message, message
    for phrase in phrases:
        assert phrase in message, message


def test_unknown_column_is_dropped_with_a_notice_unless_strict(capsys):
    # Fails if a plain read refuses the column of no known suffix, keeps it, or says
    # so in anything but one stderr line naming the file, the header line and the column.
    path = DATA / "bad_unknown_suffix.csv"
    log = read_log(path)
    assert list(log.samples.columns) == list(REQUIRED_COLUMNS)
    err = capsys.readouterr().err
    assert err.startswith(f"{path}, line 3 (header): notice: column 'pitch_degrees': dropped")
    assert err.count("\n") == 1 and err.endswith("\n")


def test_every_header_problem_is_in_the_one_message(tmp_path):
    # Fails if a header with several problems is refused at the first only.
    path = tmp_path / "several.csv"
    path.write_text("time_s,roll_rad,wheel_left_rad_s,wheel_right_rad_s,a_x,b_y,roll_deg,c d\n"
                    + "0.0,0,0,0,1,2,0,3\n" * 1)
    message = _error_of(path, strict=True)
    assert message.startswith(f"{path}, line 1 (header): ")
    for piece in ("columns 'a_x', 'b_y': unknown unit suffix", "column 'c d': invalid column name",
                  "'roll_rad' and 'roll_deg' both give roll_rad"):
        assert piece in message, message
    # Not strict: the unknown columns would be dropped, the duplicate still refuses, naming them too.
    assert "columns 'a_x', 'b_y': unknown unit suffix" in _error_of(path)


def test_error_message_format_is_file_line_where_column_problem():
    path = DATA / "bad_non_numeric.csv"
    assert _error_of(path) == (f"{path}, line 8 (data row 5), column 'roll_rad': "
                               "non-numeric cell 'abc'")


def test_nonexistent_file_and_directory_are_log_format_errors(tmp_path):
    missing = tmp_path / "no_such_log.csv"
    assert "file not found" in _error_of(missing)
    assert "directory" in _error_of(tmp_path)
    assert issubclass(LogFormatError, ValueError)


def test_min_samples_is_a_parameter():
    path = DATA / "bad_too_few_samples.csv"
    assert len(read_log(path, min_samples=5)) == 5
    assert "at least 6" in _error_of(path, min_samples=6)
    with pytest.raises(ValueError):
        read_log(path, min_samples=0)


@pytest.mark.parametrize("cell", ["1_000", "0x10", "1.0.0", "--1", "\u0661"])
def test_cells_python_float_would_bend_are_rejected(tmp_path, cell):
    # float() accepts "1_000" and Arabic-Indic digits; a log cell must be a plain number.
    text = (DATA / "valid_small.csv").read_text().replace("\n0.05,0.01,", f"\n0.05,{cell},")
    path = tmp_path / "odd_cell.csv"
    path.write_text(text, encoding="utf-8")
    message = _error_of(path)
    assert f"non-numeric cell {cell!r}" in message and "line 10 (data row 6)" in message


def test_first_bad_cell_in_file_order_is_reported(tmp_path):
    lines = (DATA / "valid_small.csv").read_text().splitlines()
    lines[6] = lines[6].replace("5.0,5.2", "5.0,x2")       # line 7, wheel_right
    lines[9] = lines[9].replace("0.03,0.006", "0.03,x1")   # line 10, roll (earlier column)
    path = tmp_path / "two_bad.csv"
    path.write_text("\n".join(lines) + "\n")
    message = _error_of(path)
    assert "line 7" in message and "'wheel_right_rad_s'" in message and "'x2'" in message


# --- valid logs ----------------------------------------------------------------------

def test_valid_small_fixture():
    log = read_log(DATA / "valid_small.csv")
    assert list(log.samples.columns) == list(REQUIRED_COLUMNS) + list(OPTIONAL_COLUMNS)
    assert all(dtype == np.float64 for dtype in log.samples.dtypes)
    assert isinstance(log.samples.index, pd.RangeIndex)
    assert log.metadata == {"robot": "pr1", "source": "hand-written test fixture",
                            "scenario": "straight_start"}
    assert list(log.metadata) == ["robot", "source", "scenario"]
    # Exact: each cell is parsed by a correctly rounded decimal-to-double conversion,
    # so it equals the Python literal with the same digits.
    assert log.time_s.tolist() == [0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08,
                                   0.09, 0.1, 0.11]
    assert log.samples["tau_Nm"].iloc[-1] == -5.5
    assert log.samples["wheel_right_rad_s"].iloc[3] == 5.3


def test_unit_variants_are_converted_to_si():
    log = read_log(DATA / "valid_unit_variants.csv")
    assert list(log.samples.columns) == ["time_s", "roll_rad", "wheel_left_rad_s",
                                         "wheel_right_rad_s", "actuator_left_m"]
    k = np.arange(12)
    # Exact: ms -> s and mm -> m are one correctly rounded division by 1000, so
    # 10 k ms gives the double nearest to k/100 s, which is what the literal k/100 is.
    assert log.time_s.tolist() == [i / 100 for i in range(12)]
    assert log.samples["actuator_left_m"].tolist() == [1.5 * i / 1000 for i in range(12)]
    assert log.samples["actuator_left_m"].iloc[1] == 0.0015
    # rtol 1e-15: the hand conversion deg * pi / 180 rounds twice, the reader's
    # deg * (pi/180) also twice; the two differ by at most a few ulp (2.2e-16 each).
    np.testing.assert_allclose(log.samples["roll_rad"], 0.5 * k * math.pi / 180, rtol=1e-15,
                               atol=0)
    np.testing.assert_allclose(log.samples["wheel_left_rad_s"], math.pi / 2, rtol=1e-15)
    assert (log.samples["wheel_right_rad_s"] == -45.0).all()      # SI already: untouched


def test_round_trip_after_unit_conversion_is_bit_exact(tmp_path):
    first = read_log(DATA / "valid_unit_variants.csv")
    out = write_log(first, tmp_path / "si.csv")
    header = out.read_text().splitlines()[1]
    assert header == "time_s,roll_rad,wheel_left_rad_s,wheel_right_rad_s,actuator_left_m"
    again = read_log(out)
    assert np.array_equal(_bits(again.samples), _bits(first.samples))
    assert list(again.samples.columns) == list(first.samples.columns)
    assert again.metadata == first.metadata


@pytest.mark.parametrize("name, quantity, suffix", [
    ("time_s", "time", "_s"),
    ("time_ms", "time", "_ms"),
    ("roll_rad", "roll", "_rad"),
    ("roll_rate_rad_s", "roll_rate", "_rad_s"),
    ("roll_acc_rad_s2", "roll_acc", "_rad_s2"),
    ("wheel_left_deg_s", "wheel_left", "_deg_s"),
    ("roll_deg", "roll", "_deg"),
    ("v_m_s", "v", "_m_s"),
    ("accel_mm_s2", "accel", "_mm_s2"),
    ("actuator_left_mm", "actuator_left", "_mm"),
    ("x_m", "x", "_m"),
    ("tau_Nm", "tau", "_Nm"),
    ("fz_left_N", "fz_left", "_N"),
    ("inertia_kgm2", "inertia", "_kgm2"),
    ("wheel_left_rpm", "wheel_left", "_rpm"),
    ("battery_V", "battery", "_V"),
    ("motor_A", "motor", "_A"),
    ("pitch_degrees", None, None),
    ("time_S", None, None),
    ("_s", None, None),
    ("times", None, None),
])
def test_suffix_matching_takes_the_longest_suffix(name, quantity, suffix):
    split = split_unit_suffix(name)
    if quantity is None:
        assert split is None
    else:
        assert (split[0], split[1].suffix) == (quantity, suffix)


# Each converted unit and its factor to SI, from the units' definitions (the SI
# prefix milli = 1e-3; 1 deg = pi/180 rad), not from the reader's table.
_UNIT_DEFINITIONS = {
    "_ms": ("_s", 1e-3),
    "_mm": ("_m", 1e-3),
    "_mm_s": ("_m_s", 1e-3),
    "_mm_s2": ("_m_s2", 1e-3),
    "_deg": ("_rad", math.radians(1.0)),
    "_deg_s": ("_rad_s", math.radians(1.0)),
    "_deg_s2": ("_rad_s2", math.radians(1.0)),
    "_rpm": ("_rad_s", 2.0 * math.pi / 60.0),  # one turn (2 pi rad) per 60 s
}


def test_unit_conversions_follow_the_units_definitions():
    # Fails if a converted suffix lacks a definition above (a new unit must be
    # checked), maps to the wrong SI suffix or quantity, or converts by another
    # factor. rtol 1e-15: the reader rounds a factor and a product (or one
    # division), the reference a product: a few ulp of 2.2e-16 apart at most.
    values = np.array([0.0, 1.0, -2.5, 180.0, 1234.5, 1e-3])
    converted = {s for s, unit in UNIT_SUFFIXES.items() if not unit.is_si}
    assert converted == set(_UNIT_DEFINITIONS)
    for suffix, (si_suffix, factor) in _UNIT_DEFINITIONS.items():
        unit = UNIT_SUFFIXES[suffix]
        assert unit.si_suffix == si_suffix and UNIT_SUFFIXES[si_suffix].is_si, suffix
        assert unit.quantity == UNIT_SUFFIXES[si_suffix].quantity, suffix
        np.testing.assert_allclose(unit.to_si(values), values * factor, rtol=1e-15, atol=0, err_msg=suffix)
    for unit in UNIT_SUFFIXES.values():
        if unit.is_si:  # SI values pass unchanged, bit for bit
            assert unit.to_si(values) is values or np.array_equal(unit.to_si(values), values)
    # Every canonical column's unit is one the reader accepts.
    assert {split_unit_suffix(c)[1].suffix for c in COLUMNS} <= set(UNIT_SUFFIXES)


def test_tolerated_layout_variants_read_the_same(tmp_path):
    reference = read_log(DATA / "valid_small.csv")
    text = (DATA / "valid_small.csv").read_text()
    lines = text.splitlines()
    variants = {
        "crlf.csv": "\r\n".join(lines) + "\r\n",
        "bom.csv": "\ufeff" + text,
        "blank_lines.csv": "\n".join(lines[:3] + [""] + lines[3:8] + ["  "] + lines[8:]) + "\n\n",
        "quoted_header.csv": text.replace("time_s,roll_rad,", '"time_s","roll_rad",'),
        "spaces.csv": text.replace(",", ", "),
        "compact_metadata.csv": text.replace("# robot: pr1", "#robot:pr1"),
    }
    for name, content in variants.items():
        path = tmp_path / name
        path.write_bytes(content.encode("utf-8"))
        log = read_log(path)
        assert np.array_equal(_bits(log.samples), _bits(reference.samples)), name
        assert log.metadata == reference.metadata, name


def test_blank_lines_keep_file_line_numbers(tmp_path):
    lines = (DATA / "bad_nan.csv").read_text().splitlines()
    path = tmp_path / "blank_then_nan.csv"
    path.write_text("\n".join(lines[:4] + [""] + lines[4:]) + "\n")
    assert "line 8 (data row 4)" in _error_of(path)     # was line 7 before the blank line


# --- aliases -------------------------------------------------------------------------

def _check_recorded(log):
    assert list(log.samples.columns) == list(REQUIRED_COLUMNS)
    # Exact for ms -> s (one correctly rounded division); rtol 1e-15 for degrees
    # (two roundings on each side, see test_unit_variants_are_converted_to_si).
    assert log.time_s.tolist() == [i / 100 for i in range(12)]
    np.testing.assert_allclose(log.samples["roll_rad"], 0.5 * np.arange(12) * math.pi / 180,
                               rtol=1e-15, atol=0)
    np.testing.assert_allclose(log.samples["wheel_left_rad_s"], math.pi, rtol=1e-15)
    assert (log.samples["wheel_right_rad_s"] == 3.0).all()


def test_aliases_from_dict_apply_before_unit_conversion():
    aliases = {"t_ms": "time_ms", "imu_roll_deg": "roll_deg",
               "encoder_left_deg_s": "wheel_left_deg_s", "encoder right": "wheel_right_rad_s",
               "not_in_this_file": "tau_Nm"}
    _check_recorded(read_log(DATA / "recorded_other_names.csv", aliases=aliases))


def test_aliases_from_toml_file():
    for aliases in (ALIASES_TOML, str(ALIASES_TOML)):
        _check_recorded(read_log(DATA / "recorded_other_names.csv", aliases=aliases))


def test_without_aliases_the_recorded_log_is_rejected():
    message = _error_of(DATA / "recorded_other_names.csv")
    assert "column 'encoder right'" in message and "invalid column name" in message
    message = _error_of(DATA / "recorded_other_names.csv", aliases={"encoder right": "wr_rad_s"})
    assert "missing required column(s) time_s" in message
    assert "found columns: t_ms, imu_roll_deg, encoder_left_deg_s, encoder right" in message


@pytest.mark.parametrize("toml_name, phrase", [
    ("bad_aliases.toml", "malformed alias TOML"),
    ("bad_aliases_no_table.toml", "[aliases]"),
    ("no_such_aliases.toml", "alias file not found"),
])
def test_malformed_alias_toml_names_the_toml_file(toml_name, phrase):
    toml = DATA / toml_name
    with pytest.raises(LogFormatError) as info:
        read_log(DATA / "recorded_other_names.csv", aliases=toml)
    message = str(info.value)
    assert message.startswith(str(toml)) and phrase in message and "\n" not in message


def test_alias_errors():
    path = DATA / "valid_small.csv"
    message = _error_of(path, aliases={"roll_rate_rad_s": "roll_deg"})
    assert "duplicate column" in message and "both give roll_rad" in message
    message = _error_of(path, aliases={"tau_Nm": "tau_lbft"})
    assert "column 'tau_Nm (alias tau_lbft)'" in message and "unknown unit suffix" in message
    message = _error_of(path, aliases={"tau_Nm": 3})
    assert "aliases argument" in message and "non-empty strings" in message
    swapped = read_log(path, aliases={"actuator_left_m": "actuator_right_m",
                                      "actuator_right_m": "actuator_left_m"})
    plain = read_log(path)
    assert (swapped.samples["actuator_left_m"] == plain.samples["actuator_right_m"]).all()


# --- LogData -------------------------------------------------------------------------

def _frame(n=12, **extra):
    t = np.arange(n) * 0.01
    data = {"time_s": t, "roll_rad": 0.001 * t, "wheel_left_rad_s": np.full(n, 2.0),
            "wheel_right_rad_s": np.full(n, 2.5)}
    data.update(extra)
    return pd.DataFrame(data)


def test_logdata_conveniences():
    log = read_log(DATA / "valid_small.csv")
    assert log.name == "valid_small" and len(log) == 12
    assert isinstance(log.time_s, np.ndarray) and log.time_s.dtype == np.float64
    assert log.duration_s == pytest.approx(0.11, rel=1e-15)   # 0.11 - 0.0, one rounding
    text = repr(log)
    assert "valid_small" in text and "samples=12" in text and "roll_rad" in text
    assert "\n" not in text and len(text) < 200
    copy = log.copy()
    copy.samples.loc[0, "roll_rad"] = 99.0
    copy.metadata["robot"] = "other"
    assert log.samples.loc[0, "roll_rad"] == 0.0 and log.metadata["robot"] == "pr1"
    assert LogData.from_frame(_frame(), {"scenario": "push"}).name == "push"
    assert LogData.from_frame(_frame()).name == "log"


def test_from_frame_validates_like_read_log():
    frame = _frame(roll_rate_deg_s=np.full(12, 180.0))
    frame.index = np.arange(100, 112)
    log = LogData.from_frame(frame[["roll_rad", "time_s", "wheel_left_rad_s",
                                    "wheel_right_rad_s", "roll_rate_deg_s"]])
    assert list(log.samples.columns)[:2] == ["time_s", "roll_rad"]
    assert isinstance(log.samples.index, pd.RangeIndex)
    np.testing.assert_allclose(log.samples["roll_rate_rad_s"], math.pi, rtol=1e-15)

    bad = _frame()
    bad.loc[3, "roll_rad"] = np.nan
    with pytest.raises(LogFormatError, match=r"^<in-memory log>, index 3, column 'roll_rad': "
                                             r"NaN or inf"):
        LogData.from_frame(bad)
    bad = _frame()
    bad.loc[5, "time_s"] = bad.loc[4, "time_s"]
    with pytest.raises(LogFormatError, match=r"index 5, column 'time_s': time not strictly"):
        LogData.from_frame(bad)
    with pytest.raises(LogFormatError, match=r"non-numeric column"):
        LogData.from_frame(_frame(mode_1=["a"] * 12))
    with pytest.raises(LogFormatError, match=r"missing required column\(s\) roll_rad"):
        LogData.from_frame(_frame().drop(columns="roll_rad"))
    with pytest.raises(LogFormatError, match=r"too few samples to analyse: 4"):
        LogData.from_frame(_frame(4))
    assert len(LogData.from_frame(_frame(4), min_samples=4)) == 4


# --- writing -------------------------------------------------------------------------

def test_write_rejects_what_would_not_read_back(tmp_path):
    target = tmp_path / "out.csv"
    good = LogData.from_frame(_frame())
    cases = [
        (LogData(good.samples, {"note": "two\nlines"}), "line break"),
        (LogData(good.samples, {"note": " padded"}), "whitespace"),
        (LogData(good.samples, {"a:b": "x"}), "without ':'"),
        (LogData(_frame(roll_rate_deg_s=np.zeros(12))), "not an SI column name"),
        (LogData(_frame(roll_rate_rad_s=np.r_[np.inf, np.zeros(11)])), "NaN or inf"),
        (LogData(_frame().iloc[::-1]), "time not strictly increasing"),
        (LogData(_frame(0)), "no samples"),
    ]
    for log, phrase in cases:
        with pytest.raises(LogFormatError) as info:
            write_log(log, target)
        assert phrase in str(info.value) and str(target) in str(info.value)
        assert list(tmp_path.iterdir()) == []


def test_write_converts_number_metadata_to_text(tmp_path):
    log = LogData(_frame().astype({"roll_rad": np.float32}), {"kc": -30.0, "runs": 3})
    back = read_log(write_log(log, tmp_path / "m.csv"))
    assert back.metadata == {"kc": "-30.0", "runs": "3"}
    assert back.samples["roll_rad"].dtype == np.float64


def test_write_is_atomic_when_replace_fails(tmp_path, monkeypatch):
    target = tmp_path / "log.csv"
    write_log(read_log(DATA / "valid_small.csv"), target)
    before = target.read_bytes()

    def fail(*args, **kwargs):
        raise OSError("simulated failure while renaming")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="simulated"):
        write_log(LogData.from_frame(_frame(50)), target)
    assert target.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["log.csv"]


def test_write_is_atomic_when_interrupted_mid_write(tmp_path, monkeypatch):
    target = tmp_path / "log.csv"
    write_log(read_log(DATA / "valid_small.csv"), target)
    before = target.read_bytes()

    def interrupted(fd):
        raise KeyboardInterrupt   # after the bytes went to the temp file, before the rename

    monkeypatch.setattr(os, "fsync", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_log(LogData.from_frame(_frame(50)), target)
    assert target.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["log.csv"]
    monkeypatch.undo()
    new = tmp_path / "new.csv"
    monkeypatch.setattr(os, "replace", lambda *a: (_ for _ in ()).throw(OSError("boom")))
    with pytest.raises(OSError):
        write_log(LogData.from_frame(_frame()), new)
    assert [p.name for p in tmp_path.iterdir()] == ["log.csv"]


def test_write_keeps_the_mode_of_a_replaced_file(tmp_path):
    target = tmp_path / "log.csv"
    target.write_text("old")
    target.chmod(0o600)
    write_log(LogData.from_frame(_frame()), target)
    assert target.stat().st_mode & 0o777 == 0o600
    assert read_log(target).metadata == {}


# --- property-based round trip -------------------------------------------------------

_finite = st.floats(allow_nan=False, allow_infinity=False)   # incl. +-0, subnormals, 1.8e308
_no_break = st.characters(codec="utf-8", exclude_characters="\n\r\x00")
_key = st.text(_no_break.filter(lambda c: c != ":"), min_size=1, max_size=12).map(str.strip)
_value = st.text(_no_break, max_size=30).map(str.strip)
_EXTRA = OPTIONAL_COLUMNS + ("true_roll_rad", "v_m_s", "fz_left_N", "accel_m_s2", "flag_1")


@st.composite
def _logs(draw):
    n = draw(st.integers(1, 40))
    # Sorted distinct finite floats: strictly increasing, non-uniform, any magnitude.
    times = sorted(draw(st.lists(_finite, min_size=n, max_size=n, unique=True)))
    others = draw(st.permutations(list(REQUIRED_COLUMNS[1:])
                                  + draw(st.lists(st.sampled_from(_EXTRA), unique=True))))
    data = {"time_s": np.array(times, dtype=np.float64)}
    for name in others:
        data[name] = np.array(draw(st.lists(_finite, min_size=n, max_size=n)), dtype=np.float64)
    metadata = draw(st.dictionaries(_key.filter(bool), _value, max_size=5))
    return LogData(pd.DataFrame(data), metadata)


@settings(max_examples=50, deadline=None)
@given(_logs())
def test_write_read_round_trip_is_bit_exact(log):
    with tempfile.TemporaryDirectory() as tmp:
        back = read_log(write_log(log, Path(tmp) / "random.csv"), min_samples=1)
    assert list(back.samples.columns) == list(log.samples.columns)
    # Bit-exact (compares the IEEE-754 bit patterns, so -0.0 must stay -0.0).
    assert np.array_equal(_bits(back.samples), _bits(log.samples))
    assert list(back.metadata.items()) == list(log.metadata.items())


@settings(max_examples=50, deadline=None)
@given(st.lists(st.integers(-10**9, 10**9), min_size=1, max_size=30, unique=True))
def test_millisecond_times_become_exact_seconds(ms):
    ms = sorted(ms)
    frame = pd.DataFrame({"time_ms": np.array(ms, dtype=np.float64), "roll_rad": 0.0,
                          "wheel_left_rad_s": 0.0, "wheel_right_rad_s": 0.0})
    log = LogData.from_frame(frame, min_samples=1)
    # Exact: integer ms are exact doubles and one division by 1000 is correctly rounded,
    # as is Python's int/int true division used for the reference.
    assert log.time_s.tolist() == [k / 1000 for k in ms]


# --- bounds on garbage input ---------------------------------------------------------


def _both_readers(path, block_sizes=(7, 4096, MAX_LINE_BYTES + 3)):
    """read_log's outcome; fails unless the streamed reader's is the same at each block size."""
    def outcome(fn):
        try:
            fn()
            return "ok"
        except LogFormatError as exc:
            return str(exc)

    ref = outcome(lambda: read_log(path))
    for block_bytes in block_sizes:
        got = outcome(lambda: list(LogStream(path, block_bytes=block_bytes).blocks()))
        assert got == ref, block_bytes
    return ref


def _valid_lines():
    return (DATA / "valid_small.csv").read_text().splitlines()


@pytest.mark.parametrize("newline", ["\n", "\r\n", "\r"], ids=["lf", "crlf", "cr"])
def test_line_limit_is_where_the_constant_says(tmp_path, newline):
    # The time cell of data row 1 (line 5) padded with zeros so that its line holds
    # exactly MAX_LINE_BYTES bytes (still the same number), then one byte more. Fails
    # unless the first reads as a log and the second is refused at line 5, at the byte
    # MAX_LINE_BYTES after the line's start, by both readers, with any line break.
    lines = _valid_lines()
    row = lines[4].split(",")
    row[0] = "0.0"
    rest = "," + ",".join(row[1:])
    start = sum(len(x) + len(newline) for x in lines[:4])
    for length, ok in ((MAX_LINE_BYTES, True), (MAX_LINE_BYTES + 1, False)):
        lines[4] = "0." + "0" * (length - 2 - len(rest)) + rest
        assert len(lines[4]) == length
        path = tmp_path / f"line_{length}.csv"
        path.write_bytes(newline.join(lines).encode() + newline.encode())
        # (7-byte blocks would copy the 1 MiB line 150,000 times: the carried line
        # grows by concatenation, fine for real blocks of MBs.)
        outcome = _both_readers(path, (4096, MAX_LINE_BYTES + 3))
        if ok:
            assert outcome == "ok"
        else:
            assert outcome == (f"{path}, line {5 if newline != chr(13) else 1}: no line break within "
                               f"{MAX_LINE_BYTES} bytes from byte offset {start}: not a CSV log (a line "
                               f"of a log is at most {MAX_LINE_BYTES} bytes)")


@pytest.mark.parametrize("first, second, reported", [
    (b"\x00", b"\xff", "binary file (NUL byte at byte offset {a}), not a CSV log"),
    (b"\xff", b"\x00", "binary or non-UTF-8 file: invalid byte 0xff at byte offset {a}"),
    (b"\xc3", b"\x00", "binary or non-UTF-8 file: invalid byte 0xc3 at byte offset {a}"),
])
def test_first_offending_byte_is_reported_whatever_the_blocks(tmp_path, first, second, reported):
    # A NUL byte and a non-UTF-8 byte 100 kB apart (beyond the first SNIFF_BYTES
    # block). Fails unless the earlier one is named, at its offset and line, by both
    # readers and every block size (reading stops there, so a later one cannot win).
    lines = _valid_lines()
    head = ("\n".join(lines) + "\n").encode()
    a = len(head) + 10
    data = head + b"0" * 10 + first + b"1\n" * 50_000 + second + b"\n"
    path = tmp_path / "two_defects.csv"
    path.write_bytes(data)
    assert a < SNIFF_BYTES < a + 100_000
    assert _both_readers(path) == f"{path}, line {len(lines) + 1}: " + reported.format(a=a)


def test_a_character_cut_off_at_the_end_of_the_file_is_reported(tmp_path):
    # The first byte of a two-byte UTF-8 character as the file's last byte. Fails
    # unless both readers name it (the incremental check must not drop it at the end).
    data = (DATA / "valid_small.csv").read_bytes() + b"\xc3"
    path = tmp_path / "cut.csv"
    path.write_bytes(data)
    lines = data.count(b"\n")
    assert _both_readers(path) == (f"{path}, line {lines + 1}: binary or non-UTF-8 file: invalid byte 0xc3 "
                                   f"at byte offset {len(data) - 1}")


def test_metadata_limit_is_where_the_constant_says(tmp_path):
    # Fails unless a metadata value (and a key) of exactly MAX_METADATA_CHARS
    # characters reads, writes and reads back, and one character more is refused
    # on reading (file, line, key, length) and on writing (file, key), so that
    # write_log never writes what read_log refuses. Non-ASCII characters count once.
    lines = _valid_lines()
    for size, ok in ((MAX_METADATA_CHARS, True), (MAX_METADATA_CHARS + 1, False)):
        for key, value in (("note", "é" * size), ("k" * size, "v")):
            text = "\n".join([lines[0], f"# {key}: {value}", *lines[1:]]) + "\n"
            path = tmp_path / "meta.csv"
            path.write_text(text, encoding="utf-8")
            samples = _frame()
            if ok:
                assert read_log(path).metadata[key] == value
                written = write_log(LogData.from_frame(samples, {key: value}), tmp_path / "w.csv")
                assert read_log(written).metadata == {key: value}
                continue
            message = _error_of(path)
            assert message.startswith(f"{path}, line 2: metadata ")
            assert f"{MAX_METADATA_CHARS + 1} characters" in message and f"the {MAX_METADATA_CHARS} allowed" in message
            if key == "note":
                assert "metadata 'note': value of" in message
            with pytest.raises(LogFormatError, match="allowed"):
                LogData.from_frame(samples, {key: value})
            with pytest.raises(LogFormatError, match="allowed"):
                write_log(LogData(LogData.from_frame(samples).samples, {key: value}), tmp_path / "w2.csv")
