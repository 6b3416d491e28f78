"""The rules every table of log samples obeys, and the one-line messages that refuse it.

Shared by the file reader (:mod:`zmp_analysis.io.blocks`, block by block) and the
in-memory constructor :meth:`zmp_analysis.io.logfile.LogData.from_frame`. Every
problem is a :class:`~zmp_analysis.errors.LogFormatError` with a one-line message::

    <file>[, line <n> (<where>)][, column '<name>']: <what is wrong>

where ``line`` is the 1-based line number in the file and ``where`` is ``header``
or ``data row <k>`` (1-based count of samples). For logs built in memory the file
is ``<in-memory log>`` and rows are given as ``index <i>`` (0-based, as ``iloc``).

A *column plan* is the list of ``(source name, canonical name, UnitSuffix)`` of a
table's columns, in the table's order.
"""

from __future__ import annotations

import math
import os
import re
import sys
import tomllib
from collections.abc import Mapping

import numpy as np
import pandas as pd

from zmp_analysis.errors import LogFormatError
from zmp_analysis.io.units import (
    REQUIRED_COLUMNS,
    UNIT_SUFFIXES,
    PhysicalLimits,
    UnitSuffix,
    accepted_names,
    split_unit_suffix,
)

__all__ = [
    "IN_MEMORY",
    "ColumnPlan",
    "one_line_text",
    "log_error",
    "RowLocator",
    "read_toml",
    "load_aliases",
    "header_plan",
    "print_notice",
    "canonical_columns",
    "check_values",
    "sample_count_error",
    "median_step_error",
    "first_gap_error",
    "first_bound_error",
    "check_limits",
    "column_order",
    "samples_frame",
    "frame_values",
    "check_reader_arguments",
]

#: The file name in messages about a log built in memory.
IN_MEMORY = "<in-memory log>"

#: (source name, canonical SI name, unit) of each column of a table.
ColumnPlan = list[tuple[str, str, UnitSuffix]]

_NAME_RE = re.compile(r"[A-Za-z0-9_]+")

# Every character str.splitlines() breaks at (a column name from an alias map may
# hold any of them), escaped as repr() does, so a message stays one line.
_LINE_BREAKS = {ord(c): repr(c)[1:-1] for c in
                "\n\r\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029"}


def one_line_text(text: str) -> str:
    """``text`` with every line-break character escaped as ``repr`` shows it."""
    return text.translate(_LINE_BREAKS)



def log_error(file: str, problem: str, *, line: int | None = None, where: str | None = None,
           column: str | None = None) -> LogFormatError:
    """Build the one-line LogFormatError ``file, line n (where), column 'c': problem``."""
    parts = [file]
    if line is not None:
        parts.append(f"line {line}" + (f" ({where})" if where else ""))
    elif where is not None:
        parts.append(where)
    if column is not None:
        parts.append(f"column {column!r}")
    return LogFormatError(one_line_text(", ".join(parts) + ": " + problem))



class RowLocator:
    """Where samples came from, for messages: file lines or in-memory indices.

    Parameters
    ----------
    file : str
        File name (or :data:`IN_MEMORY`).
    header_line : int, optional
        1-based file line of the header row.
    row_lines : list of int, optional
        1-based file line of each row (None: rows are in-memory indices).
    first_row : int
        Data rows before row 0 (the rows of the blocks read before this one).
    """

    def __init__(self, file: str, header_line: int | None = None,
                 row_lines: list[int] | None = None, first_row: int = 0) -> None:
        self.file = file
        self.header_line = header_line
        self.row_lines = row_lines
        self.first_row = first_row  # data rows before row 0 (a block of a streamed file)

    def error(self, problem: str, *, row: int | None = None, column: str | None = None,
              header: bool = False) -> LogFormatError:
        """The error ``problem`` at the header, at ``row`` (0-based here) or for the whole table."""
        if header:
            if self.header_line is None:
                return log_error(self.file, problem, column=column)
            return log_error(self.file, problem, line=self.header_line, where="header",
                          column=column)
        if row is None:
            return log_error(self.file, problem, column=column)
        if self.row_lines is None:
            return log_error(self.file, problem, where=f"index {row}", column=column)
        return log_error(self.file, problem, line=self.row_lines[row],
                      where=f"data row {self.first_row + row + 1}", column=column)

    def describe(self, row: int) -> str:
        """Where ``row`` is, for a message: ``line <n>`` or ``index <i>``."""
        if self.row_lines is None:
            return f"index {row}"
        return f"line {self.row_lines[row]}"



def read_toml(path, source: str, what: str, kind: str) -> dict:
    """The document of a TOML file the reader is given (an alias file, a topic map).

    Its problems are one-line :class:`LogFormatError` s naming ``source``:
    ``what`` names the file in them ("alias file"), ``kind`` its TOML
    ("malformed alias TOML").
    """
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise log_error(source, f"{what} not found") from None
    except IsADirectoryError:
        raise log_error(source, f"{what} is a directory, not a TOML file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise log_error(source, f"cannot read {what}: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise log_error(source, f"malformed {kind} TOML: {exc}") from None


def load_aliases(aliases, label: str) -> dict[str, str]:
    """Alias map from a mapping or a TOML file with an ``[aliases]`` table (None: no aliases).

    ``label`` is the log file the aliases are for (named in messages about a mapping).
    """
    if aliases is None:
        return {}
    if isinstance(aliases, (str, os.PathLike)):
        source = str(aliases)
        document = read_toml(aliases, source, "alias file", "alias")
        table = document.get("aliases")
        if not isinstance(table, dict):
            raise log_error(source, "malformed alias TOML: needs a table [aliases] of "
                         "name_in_file = \"canonical_name\"")
    elif isinstance(aliases, Mapping):
        source, table = f"{label} (aliases argument)", aliases
    else:
        raise TypeError(f"aliases must be a mapping or a TOML path, got {type(aliases).__name__}")
    result = {}
    for key, value in table.items():
        if not isinstance(key, str) or not isinstance(value, str) or not value.strip():
            raise log_error(source, f"alias {key!r} = {value!r}: both sides must be "
                         "non-empty strings")
        result[key.strip()] = value.strip()
    return result



_INVALID_NAME = "invalid column name: use only letters, digits and '_' (map it with an alias)"
_UNKNOWN_SUFFIX = "unknown unit suffix; known suffixes: " + " ".join(UNIT_SUFFIXES)


def _columns_part(columns: list[str], problem: str) -> str:
    """``column 'a': problem`` or ``columns 'a', 'b': problem``."""
    named = ", ".join(repr(c) for c in columns)
    return f"column{'s' if len(columns) > 1 else ''} {named}: {problem}"


def header_plan(names: list[str], rows: RowLocator, aliases: Mapping[str, str], *,
                strict: bool = False) -> tuple[ColumnPlan, str | None]:
    """The column plan of a header, and the notice about what it leaves out (or None).

    A column whose name (after its alias) is not a name with a known unit suffix
    is *unknown*: dropped, and named in the notice, unless ``strict``; so is an
    alias naming no column of the header. Refused, whatever ``strict``: an empty
    or duplicate column name, an alias to a name that cannot be read, two
    columns giving one canonical name, a missing required column. A refused
    header names every problem it has in one line (the unknown columns too).
    """
    problems: list[tuple[str | None, str]] = []  # (column shown, problem)
    unknown: dict[str, list[str]] = {}  # problem -> columns it drops
    seen: dict[str, int] = {}
    for position, source in enumerate(names, 1):
        if not source:
            problems.append((None, f"empty column name (column {position})"))
        elif source in seen:
            problems.append((source, f"duplicate column (columns {seen[source]} and {position})"))
        else:
            seen[source] = position
    plan: ColumnPlan = []
    by_canonical: dict[str, str] = {}
    for source in seen:
        name = aliases.get(source, source)
        shown = source if name == source else f"{source} (alias {name})"
        split = split_unit_suffix(name) if _NAME_RE.fullmatch(name) else None
        if split is None:
            problem = _INVALID_NAME if not _NAME_RE.fullmatch(name) else _UNKNOWN_SUFFIX
            if name != source:  # an alias is written on purpose: to a name the reader reads
                problems.append((shown, problem))
            else:
                unknown.setdefault(problem, []).append(shown)
            continue
        base, unit = split
        canonical = base + unit.si_suffix
        if canonical in by_canonical:
            problems.append((source, f"duplicate column: {by_canonical[canonical]!r} and {source!r} "
                                     f"both give {canonical}"))
            continue
        by_canonical[canonical] = source
        plan.append((source, canonical, unit))
    absent = [a for a in aliases if a not in seen]
    absent_part = (f"alias{'es' if len(absent) > 1 else ''} {', '.join(repr(a) for a in absent)} "
                   f"match{'' if len(absent) > 1 else 'es'} no column") if absent else None
    missing = [c for c in REQUIRED_COLUMNS if c not in by_canonical]
    if missing:
        wanted = "; ".join(f"{c} (accepted: {', '.join(accepted_names(c))})" for c in missing)
        problems.append((None, f"missing required column(s) {wanted}; found columns: "
                               + (", ".join(names) if names else "none")))
    if problems or (strict and (unknown or absent)):
        parts = [(columns, problem) for problem, columns in unknown.items()]
        parts += [([c] if c is not None else [], p) for c, p in problems]
        if len(parts) == 1 and len(parts[0][0]) == 1 and not absent:
            raise rows.error(parts[0][1], column=parts[0][0][0], header=True)
        text = [_columns_part(c, p) if c else p for c, p in parts]
        raise rows.error("; ".join(text + ([absent_part] if absent_part else [])), header=True)
    notice = [_columns_part(c, f"dropped ({p})") for p, c in unknown.items()]
    if absent_part:
        notice.append(absent_part + ", ignored")
    if not notice:
        return plan, None
    return plan, str(rows.error("notice: " + "; ".join(notice), header=True))


def print_notice(text: str) -> None:
    """Write a reader's notice to stderr, as one line."""
    print(one_line_text(text), file=sys.stderr, flush=True)


def canonical_columns(names: list[str], rows: RowLocator,
                       aliases: Mapping[str, str]) -> ColumnPlan:
    """Map source column names to (source, canonical, unit), refusing unknown columns too."""
    return header_plan(names, rows, aliases, strict=True)[0]



def _cell_text(plan: ColumnPlan, values: dict[str, np.ndarray],
               cells: dict[str, tuple[str, ...]] | None, canonical: str, i: int) -> str:
    """How a cell is shown in a message: its text as read (``repr``), else its value."""
    if cells is not None:
        source = next(s for s, c, _u in plan if c == canonical)
        return repr(cells[source][i])
    return repr(float(values[canonical][i]))


def check_values(plan: ColumnPlan, values: dict[str, np.ndarray], rows: RowLocator, min_samples: int,
                 cells: dict[str, tuple[str, ...]] | None = None) -> None:
    """Check finiteness, strictly increasing time and the sample count (vectorised).

    Parameters
    ----------
    plan : ColumnPlan
    values : dict of str to (n,) float ndarray
        SI values by canonical name.
    rows : RowLocator
        Where the rows are, for the message.
    min_samples : int
        Fewest samples accepted (1 for one block of a file: the file's count
        is checked once, at its end, with :func:`sample_count_error`).
    cells : dict of str to tuple of str, optional
        The cells' text by source name (shown in messages instead of the values).

    Raises
    ------
    LogFormatError
        The first non-finite cell (by row, then column), else the first time
        stamp not after its predecessor, else too few samples.
    """
    first_bad = None
    for order, (source, canonical, _unit) in enumerate(plan):
        bad = np.flatnonzero(~np.isfinite(values[canonical]))
        if bad.size and (first_bad is None or (bad[0], order) < first_bad[:2]):
            first_bad = (int(bad[0]), order, source, canonical)
    if first_bad is not None:
        i, _order, source, canonical = first_bad
        raise rows.error(f"NaN or inf value {_cell_text(plan, values, cells, canonical, i)}", row=i,
                         column=source)

    source = next(s for s, c, _u in plan if c == "time_s")
    time_s = values["time_s"]
    bad = np.flatnonzero(~(np.diff(time_s) > 0.0))
    if bad.size:
        i = int(bad[0]) + 1
        raise rows.error(f"time not strictly increasing: {_cell_text(plan, values, cells, 'time_s', i)} "
                         f"follows {_cell_text(plan, values, cells, 'time_s', i - 1)} "
                         f"({rows.describe(i - 1)})", row=i, column=source)
    if time_s.size < min_samples:
        raise sample_count_error(rows, time_s.size, min_samples)


def sample_count_error(rows: RowLocator, n: int, min_samples: int) -> LogFormatError:
    """The error for ``n`` samples, fewer than ``min_samples``.

    ``rows.row_lines`` holds the file lines of the first and the last data row
    (or of the only one), None for a table in memory.
    """
    needed = f"at least {min_samples} needed"
    if rows.row_lines is None:
        return rows.error(f"too few samples to analyse: {n}, {needed}")
    if n == 1:
        return rows.error(f"too few samples to analyse: 1 data row, {needed}", row=0)
    span = f"lines {rows.row_lines[0]}-{rows.row_lines[-1]}"
    return log_error(rows.file, f"too few samples to analyse: {n} data rows, {needed}", where=span)


def median_step_error(plan: ColumnPlan, median_s: float, rows: RowLocator,
                      limits: PhysicalLimits) -> LogFormatError | None:
    """The error for a median time step of ``median_s`` [s] outside ``limits``, or None."""
    time_source = next(s for s, c, _u in plan if c == "time_s")
    if median_s > limits.max_time_step_s:
        return rows.error(f"median time step {median_s:.6g} s ({1.0 / median_s:.3g} Hz) is longer "
                          f"than the {limits.max_time_step_s:g} s the replay may interpolate "
                          "across (half the period of the low-pass cutoff): sampled too slowly, "
                          "or the time column is in another unit than its suffix says "
                          "(milliseconds in a _s column?)", column=time_source)
    if median_s < limits.min_median_time_step_s:
        return rows.error(f"median time step {median_s:.3g} s ({1.0 / median_s:.3g} Hz) is "
                          f"shorter than {limits.min_median_time_step_s:g} s: no robot log "
                          "runs that fast; the time column is probably in another unit than "
                          "its suffix says", column=time_source)
    return None


def first_gap_error(plan: ColumnPlan, values: dict[str, np.ndarray], rows: RowLocator,
                    limits: PhysicalLimits, cells: dict[str, tuple[str, ...]] | None = None
                    ) -> LogFormatError | None:
    """The error for the first step of ``time_s`` longer than ``limits.max_time_step_s``, or None."""
    time_source = next(s for s, c, _u in plan if c == "time_s")
    step_s = np.diff(values["time_s"])
    gaps = np.flatnonzero(step_s > limits.max_time_step_s)
    if not gaps.size:
        return None
    i = int(gaps[0]) + 1
    return rows.error(f"time gap of {float(step_s[i - 1]):.6g} s after "
                      f"{_cell_text(plan, values, cells, 'time_s', i - 1)} "
                      f"({rows.describe(i - 1)}), longer than the "
                      f"{limits.max_time_step_s:g} s the replay may interpolate across "
                      "(half the period of the low-pass cutoff); the motion in the gap "
                      "is unknown: split the log at the gap", row=i, column=time_source)


def first_bound_error(plan: ColumnPlan, values: dict[str, np.ndarray], rows: RowLocator,
                      limits: PhysicalLimits, cells: dict[str, tuple[str, ...]] | None = None
                      ) -> LogFormatError | None:
    """The error for the first roll or wheel rate beyond ``limits`` (by row, then column), or None."""
    source_of = {c: (s, u) for s, c, u in plan}

    def first_beyond(canonical: str, bound: float) -> int | None:
        bad = np.flatnonzero(np.abs(values[canonical]) > bound)
        return int(bad[0]) if bad.size else None

    candidates = []
    i = first_beyond("roll_rad", limits.max_abs_roll_rad)
    if i is not None:
        unit = source_of["roll_rad"][1]
        hint = ("degrees in a _rad column? name it roll_deg" if unit.is_si
                else "a corrupt column")
        value = float(values["roll_rad"][i])
        candidates.append((i, 0, "roll_rad",
                           f"roll {_cell_text(plan, values, cells, 'roll_rad', i)} ({value:.4g} rad = "
                           f"{math.degrees(value):.4g} deg) beyond ±{limits.max_abs_roll_rad:.4g} rad: "
                           f"the upper body would be inside the floor ({hint})"))
    for order, canonical in enumerate(("wheel_left_rad_s", "wheel_right_rad_s"), 1):
        i = first_beyond(canonical, limits.max_abs_wheel_rate_rad_s)
        if i is not None:
            value = float(values[canonical][i])
            candidates.append((i, order, canonical,
                               f"wheel spin rate {_cell_text(plan, values, cells, canonical, i)} "
                               f"({value:.4g} rad/s) beyond "
                               f"the physical limit ±{limits.max_abs_wheel_rate_rad_s:g} rad/s "
                               f"({limits.max_abs_wheel_rate_rad_s * 30 / math.pi:.0f} rpm): rpm, "
                               "deg/s or encoder counts in a rad/s column, or a corrupt column"))
    if not candidates:
        return None
    i, _order, canonical, problem = min(candidates)
    return rows.error(problem, row=i, column=source_of[canonical][0])


def check_limits(plan: ColumnPlan, values: dict[str, np.ndarray], rows: RowLocator,
                 limits: PhysicalLimits, cells: dict[str, tuple[str, ...]] | None = None) -> None:
    """Check a whole table against ``limits`` (values finite, time strictly increasing).

    In this order: the median time step, the first gap, the first value beyond
    a bound (the order a file read in blocks keeps too).
    """
    step_s = np.diff(values["time_s"])
    if step_s.size:
        error = median_step_error(plan, float(np.median(step_s)), rows, limits)
        if error is None:
            error = first_gap_error(plan, values, rows, limits, cells)
        if error is not None:
            raise error
    error = first_bound_error(plan, values, rows, limits, cells)
    if error is not None:
        raise error


def column_order(plan: ColumnPlan) -> list[str]:
    """Canonical column names with ``time_s`` first."""
    return ["time_s"] + [c for _s, c, _u in plan if c != "time_s"]


def samples_frame(plan: ColumnPlan, values: dict[str, np.ndarray]) -> pd.DataFrame:
    """The samples of :class:`~zmp_analysis.io.logfile.LogData`: canonical columns, ``time_s`` first."""
    order = column_order(plan)
    return pd.DataFrame({c: values[c] for c in order}, columns=order)


def frame_values(frame: pd.DataFrame, rows: RowLocator, *, require_si: bool = False
                 ) -> tuple[ColumnPlan, dict[str, np.ndarray]]:
    """Column plan and SI values (float64 copies) of an in-memory table.

    Checks that the names are strings with known unit suffixes (SI only with
    ``require_si``), that every column is numeric and that there are samples.
    """
    names = list(frame.columns)
    for name in names:
        if not isinstance(name, str):
            raise rows.error(f"column names must be strings, got {name!r}", header=True)
    plan = canonical_columns(names, rows, {})
    if require_si:
        for source, canonical, unit in plan:
            if not unit.is_si:
                raise rows.error(f"not an SI column name (would read back as {canonical}); "
                                 "build the log with LogData.from_frame", column=source)
    values = {}
    for position, (source, canonical, unit) in enumerate(plan):
        series = frame.iloc[:, position]
        if series.dtype.kind not in "biuf":
            raise rows.error(f"non-numeric column (dtype {series.dtype})", column=source)
        values[canonical] = unit.to_si(series.to_numpy(dtype=np.float64, na_value=np.nan, copy=True))
    if len(frame) == 0:
        raise rows.error("no samples")
    return plan, values


def check_reader_arguments(min_samples: int, limits) -> None:
    """Refuse a ``min_samples`` that is not an integer >= 1 and ``limits`` not a PhysicalLimits."""
    if isinstance(min_samples, bool) or not isinstance(min_samples, int) or min_samples < 1:
        raise ValueError(f"min_samples must be an integer >= 1, got {min_samples!r}")
    if limits is not None and not isinstance(limits, PhysicalLimits):
        raise TypeError(f"limits must be a PhysicalLimits or None, got {type(limits).__name__}")
