"""Property-based fuzzing of the log reader: malformed input is a LogFormatError, nothing else.

Three generators feed :func:`zmp_analysis.io.logfile.read_log`: random bytes (alone, or
behind a valid metadata block and header); near-valid CSV files made from a valid log
by a random list of mutations (cells replaced by random text, unicode or huge numbers,
rows dropped, duplicated or truncated, stray or balanced quotes, header columns
renamed, metadata lines garbled, separators changed, BOM, CRLF or bare CR line ends,
random bytes spliced in); and logs with recorded column names of any unicode read
through a random alias map.

The property: ``read_log`` either returns a LogData that obeys every rule of a log
(docs/log_format.md), or raises LogFormatError with a one-line message that starts with the
file name and, where it gives one, a line of the file on which the problem is (the
first text of a reported bad cell is on it). Any other exception, a multi-line
message, a wrong line or an invalid LogData fails.
The reader is also run with the physical limits on, which must obey the same rule.

The default run is quick; ``-m slow`` runs the same properties with many more examples.
"""

import ast
import csv
import math
import re
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from zmp_analysis.errors import LogFormatError
from zmp_analysis.io import (
    REQUIRED_COLUMNS,
    UNIT_SUFFIXES,
    LogData,
    PhysicalLimits,
    read_log,
    split_unit_suffix,
)

QUICK = settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
THOROUGH = settings(max_examples=5000, deadline=None, suppress_health_check=[HealthCheck.too_slow])

HEADER = ["time_s", "roll_rad", "wheel_left_rad_s", "wheel_right_rad_s", "roll_rate_deg_s",
          "actuator_left_mm", "tau_Nm"]
METADATA = ["# robot: pr1", "# source: fuzz", "# scenario: turning"]


_LINE_BREAK = re.compile(r"\r\n|\r|\n")


def _check_location(message: str, path: Path) -> None:
    """The line a message names exists and holds the problem it reports.

    A reported bad cell (its first text) is on that line, and a reported ragged row
    has, parsed alone, the field count the message gives.
    """
    text = path.read_bytes().decode("utf-8-sig", errors="replace")
    lines = _LINE_BREAK.split(text)
    located = re.match(re.escape(str(path)) + r", line (\d+)", message)
    if located is None:
        return
    number = int(located.group(1))
    assert 1 <= number <= len(lines), (number, len(lines), message)
    line = lines[number - 1]
    cell = re.search(r": (?:non-numeric cell|NaN or inf value) ('.*')$", message)
    if cell is not None:
        parts = [part for part in _LINE_BREAK.split(ast.literal_eval(cell.group(1))) if part]
        if parts:
            assert parts[0] in line, (message, line)
    ragged = re.search(r": ragged row: (\d+) fields", message)
    if ragged is not None:
        # The record starts on the named line: parsed alone, that line has the
        # field count the message gives (a quoted field may continue below it).
        assert len(next(csv.reader([line]))) == int(ragged.group(1)), (message, line)


def _check_outcome(path: Path, **kwargs) -> LogData | None:
    """Read ``path``; assert the outcome is a valid LogData or a proper LogFormatError."""
    try:
        log = read_log(path, **kwargs)
    except LogFormatError as exc:
        message = str(exc)
        # One line in every sense a terminal or a log collector knows (U+2028, \x85, ...).
        assert len(message.splitlines()) == 1, repr(message)
        assert message.startswith(str(path)), repr(message)
        _check_location(message, path)
        return None
    _assert_valid_log(log, path, kwargs.get("min_samples", 10))
    return log


def _assert_valid_log(log: LogData, path: Path, min_samples: int) -> None:
    assert isinstance(log, LogData)
    frame = log.samples
    assert isinstance(frame, pd.DataFrame)
    assert isinstance(frame.index, pd.RangeIndex) and frame.index.start == 0
    columns = list(frame.columns)
    assert columns[0] == "time_s"
    assert set(REQUIRED_COLUMNS) <= set(columns)
    assert len(set(columns)) == len(columns)
    for name in columns:
        split = split_unit_suffix(name)
        assert split is not None and split[1].is_si, name
        assert frame[name].dtype == np.float64, name
    values = frame.to_numpy()
    assert np.isfinite(values).all()
    assert len(frame) >= min_samples
    assert (np.diff(frame["time_s"].to_numpy()) > 0).all()
    assert all(isinstance(k, str) and isinstance(v, str) for k, v in log.metadata.items())
    assert log.path == path


def _read_bytes(data: bytes, **kwargs) -> LogData | None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzzed.csv"
        path.write_bytes(data)
        return _check_outcome(path, **kwargs)


# --- random bytes --------------------------------------------------------------------

_prefix = st.sampled_from([
    b"",
    b"# robot: pr1\n",
    ("\n".join(METADATA + [",".join(HEADER)]) + "\n").encode(),
    ("\n".join(METADATA + [",".join(HEADER), "0.0,0.0,1.0,1.0,0.0,0.0,0.0"]) + "\n").encode(),
    b"\xef\xbb\xbf",
])


def _random_bytes_property(prefix: bytes, payload: bytes) -> None:
    _read_bytes(prefix + payload)
    _read_bytes(prefix + payload, min_samples=1, limits=PhysicalLimits())


@QUICK
@given(_prefix, st.binary(max_size=400))
def test_random_bytes_give_log_format_error_or_valid_log(prefix, payload):
    # Fails if random bytes make read_log raise anything but LogFormatError
    # (UnicodeDecodeError, IndexError, csv.Error, ...) or return an invalid log.
    _random_bytes_property(prefix, payload)


@pytest.mark.slow
@THOROUGH
@given(_prefix, st.binary(max_size=4000))
def test_random_bytes_give_log_format_error_or_valid_log_thorough(prefix, payload):
    # The same property as above with many more and longer inputs.
    _random_bytes_property(prefix, payload)


# --- near-valid CSV ------------------------------------------------------------------

_weird_number = st.sampled_from([
    "1e400", "-1e400", "9" * 400, "1e-400", "nan", "NaN", "-inf", "Infinity", "1_000",
    "0x10", "\u0663", "\uff11", "1,5", "1.2.3", "", " ", "+", "-", "e5", ".", "1e", "--1",
    "\u00a01.0", "1.0\u2028", "\x0c2", "\x1c3", "\x851", '"1.0"', '"1,0"', '"', "1\r2",
    "1.7976931348623157e308", "-0", "5e-324", "1" * 30,
])
_any_text = st.text(max_size=12)
_cell_text = st.one_of(_weird_number, _any_text,
                       st.floats(allow_nan=True, allow_infinity=True).map(repr),
                       st.integers(-10**30, 10**30).map(str))
_header_name = st.one_of(
    _any_text,
    st.sampled_from([f"{base}{suffix}" for base in ("time", "roll", "wheel_left", "x")
                     for suffix in list(UNIT_SUFFIXES) + ["_deg_min", "_S", "", "_"]]),
)


@st.composite
def _valid_rows(draw):
    n = draw(st.integers(1, 25))
    step_s = draw(st.sampled_from([0.001, 0.01, 0.002]))
    rows = []
    for k in range(n):
        # Roll within ±1 rad and wheel rates within ±20 rad/s, so that unmutated
        # rows pass the physical limits too and mutations reach the deep checks.
        rows.append([repr(k * step_s)] + [
            repr(draw(st.floats(-1.0, 1.0))) if name == "roll_rad"
            else repr(draw(st.floats(-20.0, 20.0))) for name in HEADER[1:]
        ])
    return rows


def _mutations():
    cell_edit = st.tuples(st.just("cell"), st.integers(0, 1000), st.integers(0, 20), _cell_text)
    return st.one_of(
        cell_edit,
        st.tuples(st.just("drop_row"), st.integers(0, 1000)),
        st.tuples(st.just("duplicate_row"), st.integers(0, 1000)),
        st.tuples(st.just("truncate_row"), st.integers(0, 1000), st.integers(0, 80)),
        st.tuples(st.just("swap_rows"), st.integers(0, 1000), st.integers(0, 1000)),
        st.tuples(st.just("rename_column"), st.integers(0, 20), _header_name),
        st.tuples(st.just("drop_column"), st.integers(0, 20)),
        st.tuples(st.just("garble_metadata"), st.integers(0, 10), st.text(max_size=20)),
        st.tuples(st.just("metadata_after_header"), st.text(max_size=20)),
        st.tuples(st.just("separator"), st.sampled_from([";", "\t", " ", "|", ", ", ",,"])),
        st.tuples(st.just("blank_line"), st.integers(0, 1000),
                  st.sampled_from(["", " ", "\t", "\u2028", "\x0b", "\x0c", "\x85"])),
        st.tuples(st.just("quote_cell"), st.integers(0, 1000), st.integers(0, 20)),
        st.tuples(st.just("stray_quote"), st.integers(0, 1000), st.integers(0, 80)),
    )


def _render(metadata, header, rows, mutations):
    lines_meta = list(metadata)
    header = list(header)
    rows = [list(r) for r in rows]
    separator = ","
    blank_after: dict[int, str] = {}
    trailing_meta = []
    for mutation in mutations:
        kind = mutation[0]
        if kind == "cell" and rows:
            _, i, j, text = mutation
            row = rows[i % len(rows)]
            if row:
                row[j % len(row)] = text
        elif kind == "drop_row" and rows:
            rows.pop(mutation[1] % len(rows))
        elif kind == "duplicate_row" and rows:
            i = mutation[1] % len(rows)
            rows.insert(i, list(rows[i]))
        elif kind == "truncate_row" and rows:
            i = mutation[1] % len(rows)
            text = ",".join(rows[i])[: mutation[2]]
            rows[i] = text.split(",")
        elif kind == "swap_rows" and rows:
            i, j = mutation[1] % len(rows), mutation[2] % len(rows)
            rows[i], rows[j] = rows[j], rows[i]
        elif kind == "rename_column" and header:
            header[mutation[1] % len(header)] = mutation[2]
        elif kind == "drop_column" and header:
            j = mutation[1] % len(header)
            header.pop(j)
            for row in rows:
                if j < len(row):
                    row.pop(j)
        elif kind == "garble_metadata":
            if lines_meta:
                lines_meta[mutation[1] % len(lines_meta)] = "#" + mutation[2]
            else:
                lines_meta.append("#" + mutation[2])
        elif kind == "metadata_after_header":
            trailing_meta.append("# " + mutation[1])
        elif kind == "separator":
            separator = mutation[1]
        elif kind == "blank_line":
            blank_after[mutation[1] % (len(rows) + 1)] = mutation[2]
        elif kind == "quote_cell" and rows:
            row = rows[mutation[1] % len(rows)]
            if row:
                j = mutation[2] % len(row)
                row[j] = f'"{row[j]}"'
        elif kind == "stray_quote" and rows:
            i = mutation[1] % len(rows)
            text = ",".join(rows[i])
            at = mutation[2] % (len(text) + 1)
            rows[i] = (text[:at] + '"' + text[at:]).split(",")
    lines = lines_meta + [separator.join(header)] + trailing_meta
    for i, row in enumerate(rows):
        if i in blank_after:
            lines.append(blank_after[i])
        lines.append(separator.join(row))
    return lines


@st.composite
def _near_valid_files(draw):
    rows = draw(_valid_rows())
    mutations = draw(st.lists(_mutations(), max_size=4))
    lines = _render(METADATA, HEADER, rows, mutations)
    line_end = draw(st.sampled_from(["\n", "\r\n", "\r"]))
    text = line_end.join(lines) + draw(st.sampled_from([line_end, "", line_end * 2]))
    if draw(st.booleans()):
        text = "\ufeff" + text
    data = text.encode("utf-8", "surrogatepass")
    action = draw(st.sampled_from(["none", "none", "splice", "cut"]))
    if action == "splice":
        at = draw(st.integers(0, len(data)))
        data = data[:at] + draw(st.binary(min_size=1, max_size=4)) + data[at:]
    elif action == "cut":
        data = data[: draw(st.integers(0, len(data)))]
    return data


def _near_valid_property(data: bytes) -> None:
    _read_bytes(data)
    log = _read_bytes(data, min_samples=1)
    if log is not None:
        _read_bytes(data, min_samples=1, limits=PhysicalLimits())


@QUICK
@given(_near_valid_files())
def test_mutated_logs_give_log_format_error_or_valid_log(data):
    # Fails if a mutated valid log makes read_log raise anything but a one-line
    # LogFormatError naming the file, or return a LogData that breaks a rule of §4.1.
    _near_valid_property(data)


@pytest.mark.slow
@THOROUGH
@given(_near_valid_files())
def test_mutated_logs_give_log_format_error_or_valid_log_thorough(data):
    # The same property as above with many more examples.
    _near_valid_property(data)


_recorded_name = st.text(st.characters(exclude_characters="\n\r,\"\x00"), min_size=1, max_size=10)


@st.composite
def _aliased_files(draw):
    """A log whose header has recorded names, and an alias map for some of them."""
    targets = draw(st.permutations(HEADER))
    names = draw(st.lists(_recorded_name.map(str.strip).filter(bool), min_size=len(HEADER),
                          max_size=len(HEADER), unique=True))
    aliases = {}
    for name, target in zip(names, targets):
        choice = draw(st.sampled_from(["alias", "alias", "keep", "other"]))
        if choice == "alias":
            aliases[name] = target
        elif choice == "other":
            aliases[name] = draw(st.one_of(_header_name, st.just(" ")))
    if draw(st.booleans()):
        aliases[draw(_recorded_name)] = draw(st.sampled_from(HEADER))
    rows = draw(_valid_rows())
    column_of = {target: k for k, target in enumerate(HEADER)}
    ordered = [[row[column_of[t]] for t in targets] for row in rows]
    text = "\n".join(METADATA + [",".join(names)] + [",".join(r) for r in ordered]) + "\n"
    return text.encode("utf-8", "surrogatepass"), aliases


def _aliased_property(data: bytes, aliases: dict) -> None:
    _read_bytes(data, aliases=aliases, min_samples=1)


@QUICK
@given(_aliased_files())
def test_aliased_logs_give_log_format_error_or_valid_log(case):
    # Fails if an alias map over recorded column names (any unicode) makes read_log
    # raise anything but a one-line LogFormatError or return an invalid log.
    _aliased_property(*case)


@pytest.mark.slow
@THOROUGH
@given(_aliased_files())
def test_aliased_logs_give_log_format_error_or_valid_log_thorough(case):
    # The same property as above with many more examples.
    _aliased_property(*case)


def test_unmutated_generator_output_reads_back():
    # Guards the generator: with no mutation it must produce logs the reader accepts,
    # else the properties above would only ever exercise the error paths.
    rows = [[repr(k * 0.01)] + ["0.5", "1.0", "1.0", "0.0", "0.0", "0.0"] for k in range(12)]
    text = "\n".join(_render(METADATA, HEADER, rows, [])) + "\n"
    log = _read_bytes(text.encode())
    assert log is not None and len(log) == 12
    assert math.isclose(log.samples["roll_rad"].iloc[0], 0.5)
