"""Experiment logs (CSV) as :class:`LogData`: read, validate in memory, write.

A log is a CSV file: optional leading metadata lines ``# key: value``, one header
row, then one row per sample. Column names carry their unit as a suffix
(``roll_rad``, ``wheel_left_rad_s``; :mod:`zmp_analysis.io.units`). Accepted
non-SI variants (``_deg``, ``_deg_s``, ``_mm``, ``_ms``, ...) are converted to SI
once, on read. A column with no known unit suffix is dropped with a one-line
notice on stderr (refused with ``strict=True``). A column-alias map (a mapping or
a TOML file with an ``[aliases]`` table) lets a recorded log with other column
names be read.

Every malformed input raises :class:`~zmp_analysis.errors.LogFormatError` with a
one-line message naming the file, the line (or the in-memory index), the column
and the problem (:mod:`zmp_analysis.io.rules`). With ``limits=PhysicalLimits()``
a well-formed log that no motion of the robot can produce (roll beyond ±90°,
wheel rates past the drive's limit, a time column in the wrong unit, a gap too
long to interpolate across) is refused the same way; the bounds are those of
:mod:`zmp_analysis.io.units`, each with its reason (docs/bad_input.md).

:func:`read_log` is the concatenation of the blocks the block reader
(:class:`~zmp_analysis.io.blocks.BlockReader`) yields in one pass; a log too long
to hold is read block by block with :class:`~zmp_analysis.io.blocks.LogStream`.

Floats are written with :func:`repr` (the shortest text that parses back to the
same double), so :func:`write_log` followed by :func:`read_log` returns
bit-identical samples and the metadata in the same order.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from zmp_analysis.io.blocks import BlockReader
from zmp_analysis.io.rawfile import memory_error
from zmp_analysis.io.csvtext import checked_metadata
from zmp_analysis.io.files import write_atomic
from zmp_analysis.io.formats import is_parquet, log_format
from zmp_analysis.io.rules import (
    IN_MEMORY,
    RowLocator,
    accepted_names,
    check_limits,
    check_reader_arguments,
    check_values,
    column_order,
    frame_values,
    load_aliases,
    print_notice,
    samples_frame,
)
from zmp_analysis.io.units import REQUIRED_COLUMNS, UNIT_SUFFIXES, PhysicalLimits, split_unit_suffix

__all__ = ["MEMORY_HINT", "LogData", "read_log", "write_log"]

#: What the message of a log too large to read whole suggests.
MEMORY_HINT = ("; a long log is analysed in bounded memory, block by block, by "
               "zmp_analysis.analyze(path, chunk_samples=N) (zmp-analyze --chunk-samples N)")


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
    source_columns : dict of str to str
        The name each canonical column had where it was read (``{"time_s":
        "t_ms"}``), for messages; a column not listed is named canonically.
    """

    samples: pd.DataFrame
    metadata: dict[str, str] = field(default_factory=dict)
    path: Path | None = None
    source_columns: dict[str, str] = field(default_factory=dict)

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
        check_reader_arguments(min_samples, limits)
        label = IN_MEMORY if path is None else str(path)
        rows = RowLocator(label)
        if not isinstance(frame, pd.DataFrame):
            raise rows.error(f"samples must be a pandas DataFrame, got {type(frame).__name__}")
        plan, values = frame_values(frame, rows)
        check_values(plan, values, rows, min_samples)
        if limits is not None:
            check_limits(plan, values, rows, limits)
        meta = checked_metadata(metadata or {}, label)
        sources = {canonical: source for source, canonical, _u in plan}
        return cls(samples_frame(plan, values), meta, None if path is None else Path(path), sources)

    def check_limits(self, limits: PhysicalLimits) -> None:
        """Refuse samples beyond ``limits`` as reading the file with them would.

        The required columns are checked (finite, time strictly increasing) and
        then held to ``limits`` in the reader's order: the median time step, the
        first gap, the first roll or wheel rate beyond its bound. The messages
        name the file and the columns as read (:attr:`source_columns`); rows
        are given as ``index <i>`` (0-based), not as file lines.

        Raises
        ------
        LogFormatError
            A required column missing or not finite, time not increasing, or a
            value beyond ``limits``.
        """
        check_reader_arguments(1, limits)
        rows = RowLocator(IN_MEMORY if self.path is None else str(self.path))
        missing = [c for c in REQUIRED_COLUMNS if c not in self.samples.columns]
        if missing:
            wanted = "; ".join(f"{c} (accepted: {', '.join(accepted_names(c))})" for c in missing)
            raise rows.error(f"missing required column(s) {wanted}; found columns: "
                             + ", ".join(map(str, self.samples.columns)))
        plan = [(self.source_columns.get(c, c), c, UNIT_SUFFIXES[split_unit_suffix(c)[1].suffix])
                for c in REQUIRED_COLUMNS]
        values = {c: self.samples[c].to_numpy(dtype=np.float64) for c in REQUIRED_COLUMNS}
        check_values(plan, values, rows, 1)
        if limits is not None:
            check_limits(plan, values, rows, limits)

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

    def blocks(self, rows: int = 8192) -> Iterator[pd.DataFrame]:
        """The samples in blocks of ``rows`` rows, in order (as
        :meth:`~zmp_analysis.io.blocks.LogStream.blocks` yields a file's)."""
        for start in range(0, len(self.samples), rows):
            yield self.samples.iloc[start:start + rows]

    def copy(self) -> LogData:
        """Independent copy (samples and metadata copied; same path)."""
        return LogData(self.samples.copy(deep=True), dict(self.metadata), self.path, dict(self.source_columns))


def read_log(path: str | os.PathLike, aliases: Mapping[str, str] | str | os.PathLike | None = None,
             min_samples: int = 10, limits: PhysicalLimits | None = None, *,
             strict: bool = False, topics=None) -> LogData:
    """Read and validate a log file.

    Parameters
    ----------
    path : path-like
        CSV log (UTF-8): ``# key: value`` metadata lines, a header row, one row
        per sample. A path ending in ``.parquet`` or ``.pq`` is a Parquet log
        (:func:`~zmp_analysis.io.parquet.read_parquet_log`, same rules); a
        rosbag2 directory, ``.mcap``, ``.db3`` or ROS 1 ``.bag`` is a bag read
        through ``topics`` (:func:`~zmp_analysis.io.bags.read_bag`).
    aliases : mapping of str to str, or path-like, optional
        ``{name_in_file: canonical_or_variant_name}``, or a TOML file holding that
        mapping as a table ``[aliases]``. Applied before unit conversion, so
        ``{"imu_roll_deg": "roll_deg"}`` works. An alias naming no column of the
        file is ignored, with a notice (refused if ``strict``).
    min_samples : int
        Fewest samples accepted [-] (shorter logs cannot be analysed).
    limits : PhysicalLimits, optional
        Also refuse a well-formed log that no motion of the robot can produce: a
        roll beyond ±90°, wheel spin rates beyond the drive's limit, a median time
        step of microseconds (time column in the wrong unit), a gap in the time
        stamps too long to interpolate across (see :class:`PhysicalLimits`).
        Default: not checked (any finite value is accepted).
    strict : bool
        Refuse a column with no known unit suffix and an alias naming no
        column. Default: such a column is dropped and the alias ignored, with
        one notice line on stderr naming them.
    topics : path-like, mapping or TopicMap, optional
        The topic map of a bag (:mod:`zmp_analysis.io.topics`); needed for a
        bag, ignored for CSV and Parquet logs (which ignore it, as a bag
        ignores ``aliases`` and ``strict``).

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
        alias TOML, bad header (empty, duplicate or missing required column, an
        alias to a name that cannot be read; with ``strict`` an unknown unit
        suffix or an alias naming no column; every problem of the header in the
        one message), header only, ragged row, non-numeric / NaN / inf cell, time not
        strictly increasing, fewer than ``min_samples`` samples, with ``limits`` a
        value beyond them, and a file too large for the memory left. One-line
        message naming the file, line, column and problem. The file is read
        in blocks (:class:`~zmp_analysis.io.blocks.BlockReader`): a binary file
        is refused at the block holding its first NUL or non-UTF-8 byte (the
        first :data:`~zmp_analysis.io.rawfile.SNIFF_BYTES`, then blocks of a few
        MB), not after reading it all; a file with several problems is refused
        at the first one in reading order (the sample count and the physical
        limits after the last block).
    """
    check_reader_arguments(min_samples, limits)
    kind = log_format(path)
    if kind == "bag":
        from zmp_analysis.io.bags import read_bag

        return read_bag(path, topics, min_samples=min_samples, limits=limits)
    if kind == "parquet":
        from zmp_analysis.io.parquet import read_parquet_log

        return read_parquet_log(path, aliases, min_samples, limits, strict=strict)
    label = os.fsdecode(path)
    reader = BlockReader(Path(label), load_aliases(aliases, label), min_samples, limits,
                         strict=strict, notice=print_notice)
    try:
        frames = list(reader)
        samples = frames[0] if len(frames) == 1 else pd.concat(frames, ignore_index=True)
    except MemoryError:
        raise memory_error(label, MEMORY_HINT) from None
    return LogData(samples, reader.metadata, Path(label), dict(reader.source_columns))


def writable(log: LogData, label: str) -> tuple[list[str], dict[str, np.ndarray], dict[str, str]]:
    """The columns in file order, their values and the metadata of a log that reads back as it is.

    The checks every log writer makes before writing; ``label`` names the
    target in the messages.

    Raises
    ------
    LogFormatError
        As :func:`write_log` says.
    """
    rows = RowLocator(label)
    plan, values = frame_values(log.samples, rows, require_si=True)
    check_values(plan, values, rows, 1)
    return column_order(plan), values, checked_metadata(log.metadata, label)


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
        Target file; one ending in ``.parquet`` or ``.pq`` is written as Parquet
        (:func:`~zmp_analysis.io.parquet.write_parquet_log`).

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
    if is_parquet(path):
        from zmp_analysis.io.parquet import write_parquet_log

        return write_parquet_log(log, path)
    target = Path(path)
    order, values, metadata = writable(log, str(target))
    lines = [f"# {key}: {value}".rstrip() for key, value in metadata.items()]
    lines.append(",".join(order))
    as_text = float.__repr__
    columns = [values[c].tolist() for c in order]
    lines.extend(",".join(map(as_text, row)) for row in zip(*columns))
    payload = ("\n".join(lines) + "\n").encode("utf-8")

    return write_atomic(target, payload)
