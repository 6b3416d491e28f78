"""Read, validate and write experiment logs (CSV) as :class:`LogData`.

A log is a CSV file: optional leading metadata lines ``# key: value``, one header
row, then one row per sample. Column names carry their unit as a suffix
(``roll_rad``, ``wheel_left_rad_s``). Accepted non-SI variants (``_deg``,
``_deg_s``, ``_mm``, ``_ms``, ...) are converted to SI once, on read; every other
suffix is rejected. A column-alias map (a mapping or a TOML file with an
``[aliases]`` table) lets a recorded log with other column names be read.

Every malformed input raises :class:`~zmp_analysis.errors.LogFormatError` with a
one-line message of the form::

    <file>[, line <n> (<where>)][, column '<name>']: <what is wrong>

where ``line`` is the 1-based line number in the file and ``where`` is ``header``
or ``data row <k>`` (1-based count of samples). For logs built in memory the file
is ``<in-memory log>`` and rows are given as ``index <i>`` (0-based, as ``iloc``).

With ``limits=PhysicalLimits()`` a well-formed log that no motion of the robot can
produce (roll beyond ±90°, wheel rates past the drive's limit, a time column in the
wrong unit, a gap too long to interpolate across) is refused the same way; the
bounds are the module constants below, each with its reason (docs/bad_input.md).

Floats are written with :func:`repr` (the shortest text that parses back to the
same double), so :func:`write_log` followed by :func:`read_log` returns
bit-identical samples and the metadata in the same order.
"""

from __future__ import annotations

import codecs
import csv
import math
import os
import re
import stat
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from zmp_analysis.io.files import write_atomic
from zmp_analysis.errors import LogFormatError

__all__ = [
    "REQUIRED_COLUMNS",
    "OPTIONAL_COLUMNS",
    "COLUMNS",
    "UnitSuffix",
    "UNIT_SUFFIXES",
    "split_unit_suffix",
    "LogData",
    "PhysicalLimits",
    "MAX_ABS_ROLL_RAD",
    "MAX_ABS_WHEEL_RATE_RAD_S",
    "MIN_MEDIAN_TIME_STEP_S",
    "MAX_TIME_STEP_S",
    "SNIFF_BYTES",
    "MAX_LINE_BYTES",
    "MAX_METADATA_CHARS",
    "read_log",
    "write_log",
]

REQUIRED_COLUMNS = ("time_s", "roll_rad", "wheel_left_rad_s", "wheel_right_rad_s")
OPTIONAL_COLUMNS = ("roll_rate_rad_s", "actuator_left_m", "actuator_right_m", "tau_Nm")

#: Glossary of the canonical log columns: name -> meaning [unit].
COLUMNS = {
    "time_s": "sample time, strictly increasing, need not be uniform [s]",
    "roll_rad": "roll angle of the upper body about +x (IMU); > 0 tilts the top toward -y [rad]",
    "wheel_left_rad_s": "left driven wheel spin rate, > 0 rolling forward [rad/s]",
    "wheel_right_rad_s": "right driven wheel spin rate, > 0 rolling forward [rad/s]",
    "roll_rate_rad_s": "gyro roll rate [rad/s]",
    "actuator_left_m": "left ball-screw stroke from the nominal stance [m]",
    "actuator_right_m": "right ball-screw stroke from the nominal stance [m]",
    "tau_Nm": "posture control input as a roll moment [N m]",
}


@dataclass(frozen=True)
class UnitSuffix:
    """One accepted column-name unit suffix and its conversion to SI.

    The SI value is ``value * multiplier / divisor``; each operation is applied
    only when its factor differs from one, so a decimal prefix (``divisor=1000``)
    costs one correctly rounded division.

    Parameters
    ----------
    suffix : str
        Suffix as it appears in a file, including the leading underscore (``"_deg_s"``).
    si_suffix : str
        Canonical SI suffix the column is renamed to (``"_rad_s"``).
    quantity : str
        What the unit measures, for messages and documentation.
    multiplier, divisor : float
        Conversion factors to SI (both 1 for an SI suffix).
    """

    suffix: str
    si_suffix: str
    quantity: str
    multiplier: float = 1.0
    divisor: float = 1.0

    @property
    def is_si(self) -> bool:
        """True if values with this suffix are already in SI units."""
        return self.suffix == self.si_suffix

    def to_si(self, values: np.ndarray) -> np.ndarray:
        """Convert values in this unit to SI.

        Parameters
        ----------
        values : (n,) float ndarray
            Values in the unit of :attr:`suffix`.

        Returns
        -------
        (n,) float ndarray
            Values in the unit of :attr:`si_suffix` (the input itself if SI).
        """
        if self.multiplier != 1.0:
            values = values * self.multiplier
        if self.divisor != 1.0:
            values = values / self.divisor
        return values


def _table(*entries: UnitSuffix) -> dict[str, UnitSuffix]:
    return {entry.suffix: entry for entry in entries}


_DEG = math.pi / 180.0

#: Every accepted unit suffix (SI ones and the convertible variants), by suffix.
UNIT_SUFFIXES: dict[str, UnitSuffix] = _table(
    UnitSuffix("_s", "_s", "time"),
    UnitSuffix("_rad", "_rad", "angle"),
    UnitSuffix("_rad_s", "_rad_s", "angular rate"),
    UnitSuffix("_rad_s2", "_rad_s2", "angular acceleration"),
    UnitSuffix("_m", "_m", "length"),
    UnitSuffix("_m_s", "_m_s", "speed"),
    UnitSuffix("_m_s2", "_m_s2", "acceleration"),
    UnitSuffix("_N", "_N", "force"),
    UnitSuffix("_Nm", "_Nm", "moment"),
    UnitSuffix("_kg", "_kg", "mass"),
    UnitSuffix("_kgm2", "_kgm2", "moment of inertia"),
    UnitSuffix("_1", "_1", "dimensionless"),
    UnitSuffix("_ms", "_s", "time", divisor=1000.0),
    UnitSuffix("_deg", "_rad", "angle", multiplier=_DEG),
    UnitSuffix("_deg_s", "_rad_s", "angular rate", multiplier=_DEG),
    UnitSuffix("_deg_s2", "_rad_s2", "angular acceleration", multiplier=_DEG),
    UnitSuffix("_mm", "_m", "length", divisor=1000.0),
    UnitSuffix("_mm_s", "_m_s", "speed", divisor=1000.0),
    UnitSuffix("_mm_s2", "_m_s2", "acceleration", divisor=1000.0),
)

#: Largest roll angle magnitude a log may hold [rad]. The roll axis lies on the
#: floor (README, Robot model), so beyond ±90° the upper body would be inside the floor: that
#: is no motion the robot can make but a wrong unit (degrees in a ``_rad`` column)
#: or a corrupt column. A roll below this bound but past tip-over is a well-formed
#: record of a fall: it is analysed, and the report flags lift-off and lost margin.
MAX_ABS_ROLL_RAD = math.pi / 2

#: Largest spin rate magnitude of a driven wheel a log may hold [rad/s]. 1000 rad/s
#: is 9,550 rpm, the no-load speed of a small DC drive motor before its reduction
#: gear (the wheel turns slower than the motor), and a rim speed of 100 m/s on the
#: PR1's 0.1 m wheels, whose turning scenario runs at 10 rad/s. A larger value is a
#: column in another unit (rpm, deg/s, encoder counts per second) or corrupt.
MAX_ABS_WHEEL_RATE_RAD_S = 1000.0

#: Shortest median time step a log may have [s], i.e. a 100 kHz log. The IMU and
#: the wheel encoders of a mobile robot are logged at up to a few kHz; a median
#: step of microseconds means the time column is in another unit than its suffix
#: says (seconds in a ``time_ms`` column make a 1 kHz log a 1 MHz one).
MIN_MEDIAN_TIME_STEP_S = 1e-5

#: Longest step between two samples that the replay may interpolate across [s]:
#: half the period of the default 5 Hz low-pass cutoff (kinematics.DEFAULT_CUTOFF_HZ).
#: Within a longer step a whole half-wave of the motion that the analysis resolves
#: can hide, so interpolated reaction forces across it would be invented, not
#: measured. A uniformly sampled log whose rate is above twice the cutoff (which
#: the filter needs anyway) never has such a step; a gap in a log does. The CLI
#: uses ``0.5 / cutoff_hz`` for the cutoff it is given.
MAX_TIME_STEP_S = 0.1


#: Bytes read first, before the rest of a file [B]. A NUL byte, a byte that is not
#: UTF-8 or a line longer than :data:`MAX_LINE_BYTES` anywhere in the file refuses
#: it as soon as the block holding it is read; this first block is small so that
#: an image, an archive or a disk dump is refused after 64 kB, whatever its size.
SNIFF_BYTES = 64 * 1024

#: Longest line of a log [B], without its line break. A data row of the eight
#: canonical columns written with repr() is at most ~200 bytes and a metadata line
#: at most :data:`MAX_METADATA_CHARS` characters (4 bytes each in UTF-8, 16 kB),
#: so 1 MiB is over 60 times the longest legitimate line. A file without a line
#: break in 1 MiB is not a CSV log (a binary blob, one huge pasted value), and
#: refusing it there keeps the memory of a read bounded by the file's lines,
#: not by one line of unbounded length.
MAX_LINE_BYTES = 2**20

#: Longest metadata key or value [characters]. Metadata is provenance (robot,
#: scenario, operator, a note of a few sentences: tens to hundreds of
#: characters); every value is copied into the report page and summary.json.
#: A longer value is a pasted file or a corrupt line and is refused rather than
#: cut, like any other bad input: a cut value would read as if complete.
MAX_METADATA_CHARS = 4096


@dataclass(frozen=True)
class PhysicalLimits:
    """Bounds beyond which a well-formed log cannot record the robot's motion.

    :func:`read_log` and :meth:`LogData.from_frame` check them when given an
    instance (``limits=PhysicalLimits()``); the file format itself does not bound
    values, so a plain read accepts any finite number.

    Attributes
    ----------
    max_abs_roll_rad : float
        Largest |roll_rad| [rad] (:data:`MAX_ABS_ROLL_RAD`).
    max_abs_wheel_rate_rad_s : float
        Largest |wheel_left_rad_s|, |wheel_right_rad_s| [rad/s]
        (:data:`MAX_ABS_WHEEL_RATE_RAD_S`).
    min_median_time_step_s : float
        Shortest median step of ``time_s`` [s] (:data:`MIN_MEDIAN_TIME_STEP_S`).
    max_time_step_s : float
        Longest single step of ``time_s`` [s] (:data:`MAX_TIME_STEP_S`).
    """

    max_abs_roll_rad: float = MAX_ABS_ROLL_RAD
    max_abs_wheel_rate_rad_s: float = MAX_ABS_WHEEL_RATE_RAD_S
    min_median_time_step_s: float = MIN_MEDIAN_TIME_STEP_S
    max_time_step_s: float = MAX_TIME_STEP_S

    def __post_init__(self) -> None:
        for name in ("max_abs_roll_rad", "max_abs_wheel_rate_rad_s", "min_median_time_step_s",
                     "max_time_step_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
                raise ValueError(f"PhysicalLimits.{name} must be a number > 0, got {value!r}")


# Longest first, so "_rad_s" wins over "_s" and "_deg_s" over "_s".
_SUFFIXES_LONGEST_FIRST = tuple(sorted(UNIT_SUFFIXES, key=len, reverse=True))
_NAME_RE = re.compile(r"[A-Za-z0-9_]+")
_LINE_BREAK_RE = re.compile(r"\r\n|\r|\n")
_IN_MEMORY = "<in-memory log>"


def split_unit_suffix(name: str) -> tuple[str, UnitSuffix] | None:
    """Split a column name into its quantity and its unit suffix.

    The longest matching suffix wins (``roll_rate_rad_s`` is ``_rad_s``, not ``_s``;
    ``time_ms`` is ``_ms``). The quantity before the suffix must not be empty.

    Parameters
    ----------
    name : str
        Column name, e.g. ``"roll_deg"``.

    Returns
    -------
    (str, UnitSuffix) or None
        The quantity (``"roll"``) and the suffix entry, or None if the name does
        not end in a known suffix.
    """
    for suffix in _SUFFIXES_LONGEST_FIRST:
        if name.endswith(suffix) and len(name) > len(suffix):
            return name[: -len(suffix)], UNIT_SUFFIXES[suffix]
    return None


# Every character str.splitlines() breaks at (a column name from an alias map may
# hold any of them), escaped as repr() does, so a message stays one line.
_LINE_BREAKS = {ord(c): repr(c)[1:-1] for c in
                "\n\r\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029"}


def _one_line(text: str) -> str:
    return text.translate(_LINE_BREAKS)


def _error(file: str, problem: str, *, line: int | None = None, where: str | None = None,
           column: str | None = None) -> LogFormatError:
    """Build the one-line LogFormatError ``file, line n (where), column 'c': problem``."""
    parts = [file]
    if line is not None:
        parts.append(f"line {line}" + (f" ({where})" if where else ""))
    elif where is not None:
        parts.append(where)
    if column is not None:
        parts.append(f"column {column!r}")
    return LogFormatError(_one_line(", ".join(parts) + ": " + problem))


def _accepted_names(canonical: str) -> list[str]:
    base, unit = split_unit_suffix(canonical)
    return [base + s for s, u in UNIT_SUFFIXES.items() if u.si_suffix == unit.si_suffix]


class _Rows:
    """Where samples came from, for messages: file lines or in-memory indices."""

    def __init__(self, file: str, header_line: int | None = None,
                 row_lines: list[int] | None = None, first_row: int = 0) -> None:
        self.file = file
        self.header_line = header_line
        self.row_lines = row_lines
        self.first_row = first_row  # data rows before row 0 (a block of a streamed file)

    def error(self, problem: str, *, row: int | None = None, column: str | None = None,
              header: bool = False) -> LogFormatError:
        if header:
            if self.header_line is None:
                return _error(self.file, problem, column=column)
            return _error(self.file, problem, line=self.header_line, where="header",
                          column=column)
        if row is None:
            return _error(self.file, problem, column=column)
        if self.row_lines is None:
            return _error(self.file, problem, where=f"index {row}", column=column)
        return _error(self.file, problem, line=self.row_lines[row],
                      where=f"data row {self.first_row + row + 1}", column=column)

    def describe(self, row: int) -> str:
        if self.row_lines is None:
            return f"index {row}"
        return f"line {self.row_lines[row]}"


def _canonical_columns(names: list[str], rows: _Rows,
                       aliases: Mapping[str, str]) -> list[tuple[str, str, UnitSuffix]]:
    """Map source column names to (source, canonical, unit), checking every rule."""
    plan = []
    by_canonical: dict[str, str] = {}
    seen: dict[str, int] = {}
    for position, source in enumerate(names, 1):
        if not source:
            raise rows.error(f"empty column name (column {position})", header=True)
        if source in seen:
            raise rows.error(f"duplicate column (columns {seen[source]} and {position})",
                             column=source, header=True)
        seen[source] = position
    for source in names:
        name = aliases.get(source, source)
        shown = source if name == source else f"{source} (alias {name})"
        if not _NAME_RE.fullmatch(name):
            raise rows.error("invalid column name: use only letters, digits and '_' "
                             "(map it with an alias)", column=shown, header=True)
        split = split_unit_suffix(name)
        if split is None:
            raise rows.error("unknown unit suffix; known suffixes: "
                             + " ".join(UNIT_SUFFIXES), column=shown, header=True)
        base, unit = split
        canonical = base + unit.si_suffix
        if canonical in by_canonical:
            raise rows.error(f"duplicate column: {by_canonical[canonical]!r} and {source!r} "
                             f"both give {canonical}", column=source, header=True)
        by_canonical[canonical] = source
        plan.append((source, canonical, unit))
    missing = [c for c in REQUIRED_COLUMNS if c not in by_canonical]
    if missing:
        wanted = "; ".join(f"{c} (accepted: {', '.join(_accepted_names(c))})" for c in missing)
        raise rows.error(f"missing required column(s) {wanted}; found columns: "
                         + (", ".join(names) if names else "none"), header=True)
    return plan


def _check_values(plan: list[tuple[str, str, UnitSuffix]], values: dict[str, np.ndarray],
                  rows: _Rows, min_samples: int,
                  cells: dict[str, tuple[str, ...]] | None = None) -> None:
    """Check finiteness, strictly increasing time and the sample count (vectorised)."""
    def cell(source: str, canonical: str, i: int) -> str:
        if cells is not None:
            return repr(cells[source][i])
        return repr(float(values[canonical][i]))

    first_bad = None
    for order, (source, canonical, _unit) in enumerate(plan):
        bad = np.flatnonzero(~np.isfinite(values[canonical]))
        if bad.size and (first_bad is None or (bad[0], order) < first_bad[:2]):
            first_bad = (int(bad[0]), order, source, canonical)
    if first_bad is not None:
        i, _order, source, canonical = first_bad
        raise rows.error(f"NaN or inf value {cell(source, canonical, i)}", row=i, column=source)

    source = next(s for s, c, _u in plan if c == "time_s")
    time_s = values["time_s"]
    bad = np.flatnonzero(~(np.diff(time_s) > 0.0))
    if bad.size:
        i = int(bad[0]) + 1
        raise rows.error(f"time not strictly increasing: {cell(source, 'time_s', i)} follows "
                         f"{cell(source, 'time_s', i - 1)} ({rows.describe(i - 1)})",
                         row=i, column=source)

    n = time_s.size
    if n < min_samples:
        needed = f"at least {min_samples} needed"
        if rows.row_lines is None:
            raise rows.error(f"too few samples to analyse: {n}, {needed}")
        if n == 1:
            raise rows.error(f"too few samples to analyse: 1 data row, {needed}", row=0)
        span = f"lines {rows.row_lines[0]}-{rows.row_lines[-1]}"
        raise _error(rows.file, f"too few samples to analyse: {n} data rows, {needed}",
                     where=span)


def _check_limits(plan: list[tuple[str, str, UnitSuffix]], values: dict[str, np.ndarray],
                  rows: _Rows, limits: PhysicalLimits,
                  cells: dict[str, tuple[str, ...]] | None = None) -> None:
    """Check the physical limits (values already finite, time strictly increasing)."""
    source_of = {c: (s, u) for s, c, u in plan}

    def cell(canonical: str, i: int) -> str:
        source = source_of[canonical][0]
        if cells is not None:
            return repr(cells[source][i])
        return repr(float(values[canonical][i]))

    time_source = source_of["time_s"][0]
    step_s = np.diff(values["time_s"])
    if step_s.size:
        median_s = float(np.median(step_s))
        if median_s > limits.max_time_step_s:
            raise rows.error(f"median time step {median_s:.6g} s ({1.0 / median_s:.3g} Hz) is longer "
                             f"than the {limits.max_time_step_s:g} s the replay may interpolate "
                             "across (half the period of the low-pass cutoff): sampled too slowly, "
                             "or the time column is in another unit than its suffix says "
                             "(milliseconds in a _s column?)", column=time_source)
        if median_s < limits.min_median_time_step_s:
            raise rows.error(f"median time step {median_s:.3g} s ({1.0 / median_s:.3g} Hz) is "
                             f"shorter than {limits.min_median_time_step_s:g} s: no robot log "
                             "runs that fast; the time column is probably in another unit than "
                             "its suffix says", column=time_source)
        gaps = np.flatnonzero(step_s > limits.max_time_step_s)
        if gaps.size:
            i = int(gaps[0]) + 1
            raise rows.error(f"time gap of {float(step_s[i - 1]):.6g} s after {cell('time_s', i - 1)} "
                             f"({rows.describe(i - 1)}), longer than the "
                             f"{limits.max_time_step_s:g} s the replay may interpolate across "
                             "(half the period of the low-pass cutoff); the motion in the gap "
                             "is unknown: split the log at the gap", row=i, column=time_source)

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
                           f"roll {cell('roll_rad', i)} ({value:.4g} rad = {math.degrees(value):.4g} "
                           f"deg) beyond ±{limits.max_abs_roll_rad:.4g} rad: the upper body would "
                           f"be inside the floor ({hint})"))
    for order, canonical in enumerate(("wheel_left_rad_s", "wheel_right_rad_s"), 1):
        i = first_beyond(canonical, limits.max_abs_wheel_rate_rad_s)
        if i is not None:
            value = float(values[canonical][i])
            candidates.append((i, order, canonical,
                               f"wheel spin rate {cell(canonical, i)} ({value:.4g} rad/s) beyond "
                               f"the physical limit ±{limits.max_abs_wheel_rate_rad_s:g} rad/s "
                               f"({limits.max_abs_wheel_rate_rad_s * 30 / math.pi:.0f} rpm): rpm, "
                               "deg/s or encoder counts in a rad/s column, or a corrupt column"))
    if candidates:
        i, _order, canonical, problem = min(candidates)
        raise rows.error(problem, row=i, column=source_of[canonical][0])


def _column_order(plan: list[tuple[str, str, UnitSuffix]]) -> list[str]:
    """Canonical column names with ``time_s`` first."""
    return ["time_s"] + [c for _s, c, _u in plan if c != "time_s"]


def _frame(plan: list[tuple[str, str, UnitSuffix]], values: dict[str, np.ndarray]) -> pd.DataFrame:
    order = _column_order(plan)
    return pd.DataFrame({c: values[c] for c in order}, columns=order)


def _frame_values(frame: pd.DataFrame, rows: _Rows, *, require_si: bool = False
                  ) -> tuple[list[tuple[str, str, UnitSuffix]], dict[str, np.ndarray]]:
    """Column plan and SI values (float64 copies) of an in-memory table.

    Checks that the names are strings with known unit suffixes (SI only with
    ``require_si``), that every column is numeric and that there are samples.
    """
    names = list(frame.columns)
    for name in names:
        if not isinstance(name, str):
            raise rows.error(f"column names must be strings, got {name!r}", header=True)
    plan = _canonical_columns(names, rows, {})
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


def _check_limits_type(limits) -> None:
    if limits is not None and not isinstance(limits, PhysicalLimits):
        raise TypeError(f"limits must be a PhysicalLimits or None, got {type(limits).__name__}")


def _check_min_samples(min_samples: int) -> None:
    if isinstance(min_samples, bool) or not isinstance(min_samples, int) or min_samples < 1:
        raise ValueError(f"min_samples must be an integer >= 1, got {min_samples!r}")


@dataclass(eq=False, repr=False)
class LogData:
    """Samples of one log in SI units with canonical column names.

    Build one with :func:`read_log` or :meth:`from_frame`; both validate. The plain
    constructor does not validate (it is a container); :func:`write_log` validates
    again before writing.

    Attributes
    ----------
    samples : pandas.DataFrame
        One row per sample, default RangeIndex, float64 columns with canonical SI
        names (see :data:`COLUMNS`); the first column is ``time_s`` [s], strictly
        increasing. Extra columns (``true_roll_rad``, ``v_m_s``, ...) are kept.
    metadata : dict of str to str
        The ``# key: value`` header lines, in file order.
    path : pathlib.Path or None
        File the log was read from (None if built in memory).
    """

    samples: pd.DataFrame
    metadata: dict[str, str] = field(default_factory=dict)
    path: Path | None = None

    @classmethod
    def from_frame(cls, frame: pd.DataFrame, metadata: Mapping[str, str] | None = None, *,
                   path: str | os.PathLike | None = None, min_samples: int = 10,
                   limits: PhysicalLimits | None = None) -> LogData:
        """Validate an in-memory table as a log, exactly as :func:`read_log` does.

        Unit variants (``roll_deg``, ``time_ms``, ...) are converted to SI; the
        index is discarded (samples are ordered by row).

        Parameters
        ----------
        frame : pandas.DataFrame
            One row per sample; string column names with unit suffixes; numeric
            (or bool) columns.
        metadata : mapping of str to str, optional
            Metadata, kept in order.
        path : path-like, optional
            File the log belongs to (used by :attr:`name` and in messages).
        min_samples : int
            Fewest samples accepted [-].
        limits : PhysicalLimits, optional
            Also refuse values no motion of the robot can produce (see
            :class:`PhysicalLimits`); default: not checked.

        Returns
        -------
        LogData

        Raises
        ------
        LogFormatError
            On any rule a log file must obey (messages give ``index <i>``, 0-based).
        """
        _check_min_samples(min_samples)
        _check_limits_type(limits)
        label = _IN_MEMORY if path is None else str(path)
        rows = _Rows(label)
        if not isinstance(frame, pd.DataFrame):
            raise rows.error(f"samples must be a pandas DataFrame, got {type(frame).__name__}")
        plan, values = _frame_values(frame, rows)
        _check_values(plan, values, rows, min_samples)
        if limits is not None:
            _check_limits(plan, values, rows, limits)
        meta = _checked_metadata(metadata or {}, label)
        return cls(_frame(plan, values), meta, None if path is None else Path(path))

    @property
    def time_s(self) -> np.ndarray:
        """Sample times, (n,) float64 ndarray [s]."""
        return self.samples["time_s"].to_numpy()

    @property
    def duration_s(self) -> float:
        """Time from the first to the last sample [s]."""
        t = self.time_s
        return float(t[-1] - t[0]) if t.size else 0.0

    @property
    def name(self) -> str:
        """Path stem, else metadata ``scenario``, else ``"log"``."""
        if self.path is not None:
            return Path(self.path).stem
        return self.metadata.get("scenario") or "log"

    def __len__(self) -> int:
        return len(self.samples)

    def __repr__(self) -> str:
        cols = list(self.samples.columns)
        shown = ", ".join(cols[:8]) + (f", ... (+{len(cols) - 8})" if len(cols) > 8 else "")
        return (f"LogData(name={self.name!r}, samples={len(self)}, "
                f"duration_s={self.duration_s:.6g}, columns=[{shown}])")

    def copy(self) -> LogData:
        """Independent copy (samples and metadata copied; same path)."""
        return LogData(self.samples.copy(deep=True), dict(self.metadata), self.path)


def _load_aliases(aliases, label: str) -> dict[str, str]:
    """Alias map from a mapping or a TOML file with an ``[aliases]`` table."""
    if aliases is None:
        return {}
    if isinstance(aliases, (str, os.PathLike)):
        source = str(aliases)
        try:
            with open(aliases, "rb") as fh:
                document = tomllib.load(fh)
        except FileNotFoundError:
            raise _error(source, "alias file not found") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise _error(source, f"cannot read alias file: {exc}") from exc
        except tomllib.TOMLDecodeError as exc:
            raise _error(source, f"malformed alias TOML: {exc}") from exc
        table = document.get("aliases")
        if not isinstance(table, dict):
            raise _error(source, "malformed alias TOML: needs a table [aliases] of "
                         "name_in_file = \"canonical_name\"")
    elif isinstance(aliases, Mapping):
        source, table = f"{label} (aliases argument)", aliases
    else:
        raise TypeError(f"aliases must be a mapping or a TOML path, got {type(aliases).__name__}")
    result = {}
    for key, value in table.items():
        if not isinstance(key, str) or not isinstance(value, str) or not value.strip():
            raise _error(source, f"alias {key!r} = {value!r}: both sides must be "
                         "non-empty strings")
        result[key.strip()] = value.strip()
    return result


def _file_error(exc: OSError, label: str) -> LogFormatError:
    """The one-line error for a log file that cannot be opened or read."""
    if isinstance(exc, FileNotFoundError):
        return _error(label, "file not found")
    if isinstance(exc, IsADirectoryError):
        return _error(label, "is a directory, not a log file")
    return _error(label, f"cannot read file: {exc.strerror or exc}")


_FILE_KINDS = ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
               (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"))


_O_NONBLOCK = getattr(os, "O_NONBLOCK", 0)  # POSIX; Windows has no FIFOs to open


def _nonblocking(path, flags):
    # Opening a FIFO without O_NONBLOCK waits for a writer, possibly for ever.
    return os.open(path, flags | _O_NONBLOCK)


def _open_log(path, label: str):
    """The log file opened for binary reading; one-line error unless it is a regular file.

    A device or a pipe is refused before anything is read: ``/dev/zero`` has no
    end, a pipe can be read only once (a long log is read twice) and a FIFO
    without a writer would block.
    """
    try:
        fh = open(path, "rb", opener=_nonblocking)
    except (FileNotFoundError, IsADirectoryError) as exc:
        raise _file_error(exc, label) from None
    except OSError as exc:
        raise _file_error(exc, label) from exc
    try:
        mode = os.fstat(fh.fileno()).st_mode
        if not stat.S_ISREG(mode):
            kind = next((name for test, name in _FILE_KINDS if test(mode)), "not a plain file")
            raise _error(label, f"not a regular file ({kind}), not a log file: save the log "
                         "to a file first")
        if _O_NONBLOCK:
            os.set_blocking(fh.fileno(), True)
    except BaseException:
        fh.close()
        raise
    return fh


class _ByteCheck:
    """Bytes of a file, fed in order, checked for what cannot be in a log.

    Refuses the first of: a NUL byte, a byte that is not UTF-8, a line longer
    than :data:`MAX_LINE_BYTES` (line breaks LF, CR). The first offending byte
    of the file is reported whatever the blocks it is fed in, so both readers
    give the same message. :meth:`feed` returns the block's text (UTF-8, a
    leading BOM dropped; a character split between blocks comes with the next).
    """

    def __init__(self, label: str) -> None:
        self.label = label
        self.offset = 0  # bytes fed so far
        self.lines = 0  # LF seen so far
        self.nonblank = False  # any byte other than ASCII whitespace
        self._line_start = 0  # offset of the current line's first byte
        self._decoder = codecs.getincrementaldecoder("utf-8")()

    def feed(self, data: bytes, final: bool = False) -> str:
        off, n, line = self.offset, len(data), self.lines + 1
        errors = []  # (offset in the file, error)
        nul = data.find(b"\x00")
        if nul >= 0:
            errors.append((off + nul, _nul_error(data, self.label, off, line)))
        pending = self._decoder.getstate()[0]
        try:
            text = self._decoder.decode(data, final)
        except UnicodeDecodeError:
            # The first undecodable byte of the pending bytes and this block (a
            # character cut off at the end is one only when final).
            both = pending + data
            try:
                str(both, "utf-8")
            except UnicodeDecodeError as exc:
                bad = exc.start
            at = off - len(pending) + bad
            errors.append((at, _bad_byte_error(self.label, both[bad], at,
                                               line + data.count(b"\n", 0, max(0, at - off)))))
            text = ""
        long_at = self._long_line(data, off)
        if long_at is not None:
            errors.append((long_at, _error(
                self.label, f"no line break within {MAX_LINE_BYTES} bytes from byte offset "
                f"{long_at - MAX_LINE_BYTES}: not a CSV log (a line of a log is at most "
                f"{MAX_LINE_BYTES} bytes)", line=line + data.count(b"\n", 0, long_at - off))))
        if errors:
            raise min(errors, key=lambda e: e[0])[1]
        if off == 0 and data.startswith(b"\xef\xbb\xbf"):
            text = text[1:]
        if not self.nonblank and data.strip():
            self.nonblank = True
        self.offset += n
        self.lines += data.count(b"\n")
        return text

    def _long_line(self, data: bytes, off: int) -> int | None:
        """File offset of the first byte beyond :data:`MAX_LINE_BYTES` of a line, or None.

        Each step looks for the last line break within ``MAX_LINE_BYTES + 1``
        bytes of a line start, so a block costs a few searches, not one per
        line. The start of the unfinished last line is carried to the next block.
        """
        pos = self._line_start  # no line break in [pos, off)
        end = off + len(data)
        while pos + MAX_LINE_BYTES < end:
            lo, hi = max(pos, off) - off, pos + MAX_LINE_BYTES + 1 - off
            k = data.rfind(b"\n", lo, hi)
            k = max(k, data.rfind(b"\r", max(lo, k + 1), hi))
            if k < 0:
                return pos + MAX_LINE_BYTES
            pos = off + k + 1
        lo = max(pos, off) - off
        k = data.rfind(b"\n", lo)
        k = max(k, data.rfind(b"\r", max(lo, k + 1)))
        self._line_start = off + k + 1 if k >= 0 else pos
        return None


#: Bytes read per block after the first :data:`SNIFF_BYTES`.
_READ_BYTES = 4 * 2**20


def _read_text(path: Path, label: str) -> str:
    """The text of a log file, refused at the first block that shows it is not a log."""
    check = _ByteCheck(label)
    pieces = []
    with _open_log(path, label) as fh:
        size = SNIFF_BYTES
        while True:
            try:
                data = fh.read(size)
            except OSError as exc:
                raise _file_error(exc, label) from exc
            if not data:
                break
            pieces.append(check.feed(data))
            size = _READ_BYTES
    pieces.append(check.feed(b"", final=True))
    if not check.nonblank:
        raise _error(label, "empty file")
    return "".join(pieces)


def _nul_error(data: bytes, label: str, offset: int = 0, line: int = 1) -> LogFormatError | None:
    """The error for the first NUL byte of ``data`` (a binary file), or None.

    ``offset`` and ``line`` are the byte offset and the 1-based line of ``data[0]``
    in the file (lines counted by ``\\n``).
    """
    nul = data.find(b"\x00")
    if nul < 0:
        return None
    return _error(label, f"binary file (NUL byte at byte offset {offset + nul}), not a CSV log",
                  line=line + data.count(b"\n", 0, nul))


def _decode(data: bytes, label: str, offset: int = 0, line: int = 1) -> str:
    """``data`` decoded as UTF-8 (a BOM at file offset 0 is dropped); one-line error if invalid.

    ``offset`` and ``line`` as for :func:`_nul_error`; the message gives the
    offending byte and its offset in the file.
    """
    start = 3 if offset == 0 and data.startswith(b"\xef\xbb\xbf") else 0
    try:
        return str(memoryview(data)[start:], "utf-8")
    except UnicodeDecodeError as exc:
        bad = start + exc.start
        raise _bad_byte_error(label, data[bad], offset + bad,
                              line + data.count(b"\n", 0, bad)) from None


def _bad_byte_error(label: str, byte: int, offset: int, line: int) -> LogFormatError:
    """The error for a byte that is not UTF-8 at file ``offset``, on ``line``."""
    return _error(label, f"binary or non-UTF-8 file: invalid byte 0x{byte:02x} "
                  f"at byte offset {offset}", line=line)


def _strict_float(cell: str) -> bool:
    """True if ``cell`` is a plain ASCII number (no digit-group underscores)."""
    if not cell.isascii() or "_" in cell:
        return False
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _first_non_numeric(column) -> int | None:
    """Index of the first cell that is not a plain number, or None."""
    return next((k for k, c in enumerate(column) if not _strict_float(c)), None)


def read_log(path: str | os.PathLike, aliases: Mapping[str, str] | str | os.PathLike | None = None,
             min_samples: int = 10, limits: PhysicalLimits | None = None) -> LogData:
    """Read and validate a log file.

    Parameters
    ----------
    path : path-like
        CSV log (UTF-8): ``# key: value`` metadata lines, a header row, one row
        per sample.
    aliases : mapping of str to str, or path-like, optional
        ``{name_in_file: canonical_or_variant_name}``, or a TOML file holding that
        mapping as a table ``[aliases]``. Applied before unit conversion, so
        ``{"imu_roll_deg": "roll_deg"}`` works. Aliases naming absent columns are
        ignored.
    min_samples : int
        Fewest samples accepted [-] (shorter logs cannot be analysed).
    limits : PhysicalLimits, optional
        Also refuse a well-formed log that no motion of the robot can produce: a
        roll beyond ±90°, wheel spin rates beyond the drive's limit, a median time
        step of microseconds (time column in the wrong unit), a gap in the time
        stamps too long to interpolate across (see :class:`PhysicalLimits`).
        Default: not checked (any finite value is accepted).

    Returns
    -------
    LogData
        Samples in SI units with canonical names, ``time_s`` first.

    Raises
    ------
    LogFormatError
        Missing file, not a regular file (a device, a pipe), empty or binary
        file, a line longer than :data:`MAX_LINE_BYTES`, malformed metadata or a
        metadata key or value longer than :data:`MAX_METADATA_CHARS`, malformed
        alias TOML, bad header (unknown unit suffix, duplicate or missing required
        column), header only, ragged row, non-numeric / NaN / inf cell, time not
        strictly increasing, fewer than ``min_samples`` samples, with ``limits`` a
        value beyond them, and a file too large for the memory left. One-line
        message naming the file, line, column and problem. A binary file is
        refused at the block holding its first NUL or non-UTF-8 byte (the first
        :data:`SNIFF_BYTES`, then blocks of a few MB), not after reading it all.
    """
    _check_min_samples(min_samples)
    _check_limits_type(limits)
    label = os.fsdecode(path)
    alias_map = _load_aliases(aliases, label)
    try:
        return _read(label, alias_map, min_samples, limits)
    except MemoryError:
        raise _memory_error(label) from None


def _memory_error(label: str, streamed: bool = False) -> LogFormatError:
    """The one-line error for a log too large for the memory left."""
    try:
        size = f" ({os.path.getsize(label) / 1e6:.0f} MB)"
    except OSError:
        size = ""
    hint = ("" if streamed else "; a long log is read in bounded memory by zmp_analysis.analysis.longlog "
            "(zmp-analyze --chunk-samples N)")
    return _error(label, f"not enough memory to read the log{size}{hint}")


def _read(label: str, alias_map: dict[str, str], min_samples: int,
          limits: PhysicalLimits | None) -> LogData:
    """:func:`read_log` after its arguments are checked."""
    text = _read_text(Path(label), label)
    lines = _LINE_BREAK_RE.split(text)

    metadata, header_index, names = _parse_head(lines, label)
    header_line = header_index + 1
    row_lines, kept = _data_lines(lines, header_index + 1)
    rows = _Rows(label, header_line, row_lines)
    plan = _canonical_columns(names, rows, alias_map)
    if not kept:
        raise rows.error("header only, no data rows", header=True)

    cells_by_row = _split_cells(kept, rows, names)
    _check_ragged(cells_by_row, names, rows)
    values, columns = _numeric_values(cells_by_row, names, plan, rows)
    _check_values(plan, values, rows, min_samples, cells=columns)
    if limits is not None:
        _check_limits(plan, values, rows, limits, cells=columns)
    return LogData(_frame(plan, values), metadata, Path(label))


def _parse_head(lines: list[str], label: str) -> tuple[dict[str, str], int, list[str]]:
    """Metadata lines and header row at the start of a file's ``lines``.

    Returns the metadata, the index of the header line in ``lines`` and the
    header's column names (stripped). ``lines[0]`` is line 1 of the file.
    """
    metadata: dict[str, str] = {}
    metadata_line: dict[str, int] = {}
    header_index = None
    for index, line in enumerate(lines):
        if line.startswith("#"):
            key, sep, value = line[1:].partition(":")
            key = key.strip()
            if not sep or not key:
                raise _error(label, f"metadata line must look like '# key: value', got {line!r}",
                             line=index + 1)
            value = value.strip()
            too_long = _too_long_metadata(key, value)
            if too_long:
                raise _error(label, too_long, line=index + 1)
            if key in metadata:
                raise _error(label, f"duplicate metadata key {key!r} (first on line "
                             f"{metadata_line[key]})", line=index + 1)
            metadata[key] = value
            metadata_line[key] = index + 1
        elif line.strip():
            header_index = index
            break
    if header_index is None:
        raise _error(label, "no header row and no data (only metadata lines)")
    header_line = header_index + 1
    try:
        header = _csv_fields(lines[header_index])
    except csv.Error as exc:
        raise _error(label, f"malformed CSV header: {_csv_problem(exc)}", line=header_line,
                     where="header") from None
    return metadata, header_index, [name.strip() for name in header]


def _too_long_metadata(key: str, value: str) -> str | None:
    """The problem of a metadata key or value over :data:`MAX_METADATA_CHARS`, or None."""
    if len(key) > MAX_METADATA_CHARS:
        return (f"metadata key of {len(key)} characters ({key[:40]!r}...), longer than the "
                f"{MAX_METADATA_CHARS} allowed")
    if len(value) > MAX_METADATA_CHARS:
        return (f"metadata {key!r}: value of {len(value)} characters, longer than the "
                f"{MAX_METADATA_CHARS} allowed (a pasted file or a corrupt line?)")
    return None


def _data_lines(lines: list[str], start: int, first_line: int | None = None
                ) -> tuple[list[int], list[str]]:
    """The non-blank lines of ``lines[start:]`` and their 1-based file line numbers.

    ``first_line`` is the file line of ``lines[start]`` (default ``start + 1``).
    """
    row_lines = []
    kept = []
    number0 = start + 1 if first_line is None else first_line
    for number, line in enumerate(lines[start:], number0):
        if line and not line.isspace():
            row_lines.append(number)
            kept.append(line)
    return row_lines, kept


def _csv_fields(line: str) -> list[str]:
    """Fields of one line of CSV; raises csv.Error on an unclosed or misplaced quote.

    A record is one line: every cell of a log is a number, so a quoted field that
    runs on over a line break is a stray quote, not data (reading on would merge
    the rest of the file into one record and report it at its last line).
    """
    return next(csv.reader([line], strict=True))


def _csv_problem(exc: csv.Error) -> str:
    text = str(exc)
    if "unexpected end of data" in text:
        return "unclosed quote (a field opened with '\"' does not close on this line)"
    if "expected after" in text:
        return f"text after the closing quote of a field ({text})"
    return text


def _split_cells(kept: list[str], rows: _Rows, names: list[str] | None = None
                 ) -> list[list[str]]:
    """Cells of each data line (CSV quoting honoured when the lines hold quotes).

    Each line is one row (see :func:`_csv_fields`); a quote that does not close
    on its line is refused there, naming the column it opened in (from ``names``).
    """
    if not any('"' in line for line in kept):
        return [line.split(",") for line in kept]
    cells_by_row = []
    for k, line in enumerate(kept):
        try:
            cells_by_row.append(_csv_fields(line))
        except csv.Error as exc:
            column = None
            if "unexpected end of data" in str(exc) and names:
                # Read leniently, the unclosed field is the last one of the line.
                position = len(next(csv.reader([line]))) - 1
                column = names[position] if position < len(names) else None
            raise rows.error(f"malformed CSV: {_csv_problem(exc)}", row=k,
                             column=column) from None
    return cells_by_row


def _is_comment(cells: list[str]) -> bool:
    return bool(cells) and cells[0].lstrip().startswith("#")


def _check_ragged(cells_by_row: list[list[str]], names: list[str], rows: _Rows) -> None:
    """Refuse the first row whose field count differs from the header's.

    A comment line or a repeat of the header among the rows (two logs joined
    with ``cat``) is named as such when it comes first.
    """
    width = len(names)
    lengths = np.fromiter(map(len, cells_by_row), dtype=np.int64, count=len(cells_by_row))
    ragged = np.flatnonzero(lengths != width)
    first_name = names[0]
    foreign = next((k for k, cells in enumerate(cells_by_row)
                    if _is_comment(cells) or (cells[0].strip() == first_name
                                              and [c.strip() for c in cells] == names)), None)
    if foreign is not None and (not ragged.size or foreign <= ragged[0]):
        if _is_comment(cells_by_row[foreign]):
            raise rows.error("comment or metadata line among the data rows (metadata lines go "
                             "before the header; two logs joined?)", row=foreign)
        raise rows.error(f"the header row repeats (first on line {rows.header_line}); two logs "
                         "joined?", row=foreign)
    if ragged.size:
        i = int(ragged[0])
        count = int(lengths[i])
        problem = (f"ragged row: {count} fields, expected {width} as in the header "
                   f"(line {rows.header_line})")
        if count < width:
            raise rows.error(problem + "; field missing", row=i, column=names[count])
        raise rows.error(problem + "; extra field after the last column", row=i)


def _numeric_values(cells_by_row: list[list[str]], names: list[str],
                    plan: list[tuple[str, str, UnitSuffix]], rows: _Rows
                    ) -> tuple[dict[str, np.ndarray], dict[str, tuple[str, ...]]]:
    """SI values of every column, and the cells by source column name.

    Refuses the first cell (by row, then column) that is not a plain number.
    """
    columns = dict(zip(names, zip(*cells_by_row)))
    values: dict[str, np.ndarray] = {}
    failed = None
    for order, (source, canonical, unit) in enumerate(plan):
        column = columns[source]
        text = "".join(column)
        strict_ok = text.isascii() and "_" not in text
        # Fast path: float() on every cell. It accepts a few spellings a log
        # must not use (digit separators, non-ASCII digits), so cells are
        # checked one by one when the text has such characters or float fails.
        bad = None if strict_ok else _first_non_numeric(column)
        if bad is None:
            try:
                raw = np.fromiter(map(float, column), dtype=np.float64, count=len(column))
            except ValueError:
                bad = _first_non_numeric(column)
                if bad is None:
                    raise
        if bad is not None:
            if failed is None or (bad, order) < failed[:2]:
                failed = (bad, order, source)
            continue
        values[canonical] = unit.to_si(raw)
    if failed is not None:
        i, _order, source = failed
        text_cell = columns[source][i]
        problem = "empty cell" if not text_cell.strip() else f"non-numeric cell {text_cell!r}"
        raise rows.error(problem, row=i, column=source)
    return values, columns


def _checked_metadata(metadata: Mapping, label: str) -> dict[str, str]:
    """Metadata as str -> str that survives a write/read round trip unchanged."""
    result = {}
    for key, value in metadata.items():
        if not isinstance(key, str) or not key or key != key.strip() or ":" in key:
            raise _error(label, f"metadata key {key!r} must be a non-empty string without "
                         "':' or surrounding whitespace")
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = str(value)
        elif not isinstance(value, str):
            raise _error(label, f"metadata {key!r} must be a string, got {type(value).__name__}")
        for text in (key, value):
            if "\n" in text or "\r" in text or "\x00" in text:
                raise _error(label, f"metadata {key!r} contains a line break or NUL")
            try:
                text.encode("utf-8")
            except UnicodeEncodeError:
                raise _error(label, f"metadata {key!r} is not encodable as UTF-8") from None
        if value != value.strip():
            raise _error(label, f"metadata {key!r} value must not start or end with whitespace")
        too_long = _too_long_metadata(key, value)
        if too_long:
            raise _error(label, too_long)
        result[key] = value
    return result


def write_log(log: LogData, path: str | os.PathLike) -> Path:
    """Write a log atomically so that :func:`read_log` returns it bit for bit.

    The file is written to a temporary file in the target directory and renamed
    over ``path`` (``os.replace``); on any error the temporary file is removed
    and an existing ``path`` is left untouched. A replaced file keeps its
    permission bits; a new file gets mode 0o644.

    Parameters
    ----------
    log : LogData
        Samples with canonical SI names (``time_s`` is written first), finite
        values, strictly increasing time; metadata of strings without line breaks.
    path : path-like
        Target file.

    Returns
    -------
    pathlib.Path
        The written file.

    Raises
    ------
    LogFormatError
        If the log would not read back (non-SI or unknown column name, NaN, time
        not increasing, metadata with a line break, no samples).
    OSError
        If the file cannot be written.
    """
    target = Path(path)
    label = str(target)
    rows = _Rows(label)
    plan, values = _frame_values(log.samples, rows, require_si=True)
    _check_values(plan, values, rows, 1)
    metadata = _checked_metadata(log.metadata, label)

    order = _column_order(plan)
    lines = [f"# {key}: {value}".rstrip() for key, value in metadata.items()]
    lines.append(",".join(order))
    as_text = float.__repr__
    columns = [values[c].tolist() for c in order]
    lines.extend(",".join(map(as_text, row)) for row in zip(*columns))
    payload = ("\n".join(lines) + "\n").encode("utf-8")

    return write_atomic(target, payload)
