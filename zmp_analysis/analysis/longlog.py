"""Long logs in bounded memory: streamed reading, chunked kinematics and solve.

An hour at 1 kHz is 3.6 million samples, 0.67 GB of CSV. The in-memory path
(:func:`~zmp_analysis.analysis.pipeline.analyze`) holds the file's text and cells, then
the trajectory, the solver's temporaries and the timeseries of every sample at
once: 7.6 GB at its peak for an hour (2.1 kB per sample). This module gives the
same results, to round-off, from a working set of one chunk:
:func:`analyze_long` and :func:`write_long_report` (the CLI takes this path by
itself above :data:`LONG_LOG_SAMPLES` rows, or with ``--chunk-samples N``).
Measured in ``benchmarks/RESULTS_longlog.md``.

Reading
-------
:class:`LogStream` reads the file twice in blocks of whole lines
(:data:`READ_BLOCK_BYTES`). The first pass validates everything with the
helpers of :func:`~zmp_analysis.io.logfile.read_log` (the same checks, the same
one-line messages with file line and data row; where a file has defects of
several kinds in different blocks, the kind ``read_log`` reports first wins)
and gathers what the resampling grid needs: the sample count, the first and
last time stamp and the exact median step (from a histogram of the distinct
steps: 16 bytes per distinct step, a few kB for a logger's quantised stamps,
at most 16 bytes per sample for stamps that are all different). The second
pass yields the blocks as SI frames. A block whose text holds only digits,
signs, ``.``, ``e``, ``,`` and line breaks is parsed by pandas' C reader
(float64, the correctly rounded conversion, bit-identical to ``float()``);
any other block, or one whose parse, finiteness, time order or physical
limits fail, goes through ``read_log``'s own cell-by-cell path, which
produces its message. Memory of the read: a block's bytes and frame, ~60 MB
(traced) per pass whatever the length of the file.

Kinematics in chunks
--------------------
The grid is the one :func:`~zmp_analysis.dynamics.kinematics.from_samples` builds
(median step stretched to end on the last stamp, or ``rate_hz``), generated
for any index range with the same floating-point operations as ``np.linspace``.
Resampling is linear interpolation, local, so a chunk's raw rows give the
global values bit for bit. The zero-phase Butterworth filter and the cubic
splines are global: a chunk keeps the samples ``[a, b)`` but is computed on
``[a - overlap, b + overlap)``, with :func:`~zmp_analysis.dynamics.kinematics.prescribe`
itself, so whatever it derives (strokes, drive rates, new fields) follows
exactly. The overlap (:func:`overlap_samples`) is the length after which the
filter's impulse response stays below :data:`EDGE_DECAY` (1e-17) of its peak,
plus :data:`SPLINE_EDGE_SAMPLES` for the not-a-knot spline ends (the quintic
spline's end influence decays by 0.43 per knot: 1e-17 after 47 knots). At the
default 5 Hz cutoff and 1 kHz that is 3293 + 64 = 3357 samples (3.36 s); the
slowest pole pair of the 4th-order filter has radius 0.98805 per sample,
i.e. a decay time of 83 ms. A chunk cut that much inside the log differs from
the unchunked filter by the filter's own round-off (measured: 1e-13 of the
signal after ~2000 samples), so the overlap has a margin of ~1.7x. What is
left is round-off, amplified by the spline's second derivative: Newton–Euler
chunked against unchunked differs by 2e-10 m of ZMP over a 120 s log and by
7e-9 m over an hour (the grid's stamps near 3600 s carry 4.5e-13 s ulps). The
heading, wheel angles and position (:data:`INTEGRATED_FIELDS`,
:data:`POSITION_FIELDS`) start at zero in each computed chunk; they are
continued from the previous chunk's values at sample ``a`` (angles by an
offset, the position by the heading offset's rotation and an offset), so the
whole log has one heading and one path.

Solve per chunk
---------------
Newton–Euler is pointwise in time: it solves the kept samples only. The
exudyn replay is a time integration: a chunk replays from
``a - replay.MID_LOG_WARMUP_STEPS`` (inside the overlap, where the kinematics are
already exact), through the replay's own start-up (its pre-roll on a cubic
Taylor extension of the drive, see :mod:`zmp_analysis.dynamics.replay`), and the
warm-up rows are dropped. The first chunk starts at the log's start exactly as
the unchunked replay does. A chunked replay is as close to Newton–Euler as
the unchunked one: they differ by the replay's own noise at its Newton
tolerances (8e-7 m of ZMP on the bundled turning log, exudyn against
Newton–Euler 6e-7 m); on faster turns the integrator's high-frequency
oscillation flares up now and then to 1.1e-5 m, chunked or not, at different
samples. Each chunk's exudyn model is released after its solve (see
:func:`_solve`).

Outputs
-------
Each chunk's timeseries (the same columns as ``analyze``, assembled by the
same code) is appended to ``timeseries.csv`` as it is computed, inside a
locked hidden temporary file that is moved into the report directory, which
itself appears only when complete. Events and ``summary.json`` come from the
full-resolution :data:`LIGHT_COLUMNS` (those :func:`~zmp_analysis.analysis.events.find_events`
and :func:`~zmp_analysis.analysis.events.summary` read; 121 bytes per sample, 0.44 GB
for an hour), so they equal the in-memory path's. The figures get every column
reduced to the minimum and maximum of each of ``MAX_PLOT_POINTS / 2`` buckets
(the buckets :mod:`zmp_analysis.reporting.report` uses for a whole log), so every peak
survives; ``report.py`` reduces that further as it does for any log.

Memory of a chunked run (peak resident set, measured): ~0.3 GB fixed (imports
and one chunk's working set at the default chunk) plus ~0.21 kB per sample
(the light columns, and the events' temporaries over them): 1.1 GB for an
hour with Newton–Euler, against 7.6 GB unchunked.
"""

from __future__ import annotations

import io
import math
import os
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from zmp_analysis.analysis import cutoff
from zmp_analysis.analysis import events as events_mod
from zmp_analysis.dynamics import kinematics
from zmp_analysis.io import logfile as logs
from zmp_analysis.analysis import pipeline
from zmp_analysis.reporting import report
from zmp_analysis.reporting.summary import build_summary
from zmp_analysis.io.files import _new_temp, clean_stale
from zmp_analysis.errors import LogFormatError
from zmp_analysis.io.logfile import LogData
from zmp_analysis.model import Robot, load_robot

__all__ = [
    "DEFAULT_CHUNK_SAMPLES",
    "LONG_LOG_SAMPLES",
    "EDGE_DECAY",
    "SPLINE_EDGE_SAMPLES",
    "READ_BLOCK_BYTES",
    "LIGHT_COLUMNS",
    "INTEGRATED_FIELDS",
    "POSITION_FIELDS",
    "overlap_samples",
    "LogStream",
    "open_log",
    "count_rows",
    "is_long_log",
    "Chunk",
    "iter_trajectories",
    "iter_timeseries",
    "LongAnalysis",
    "analyze_long",
    "write_long_report",
]

#: Samples kept per chunk. 2**16 (65.5 s at 1 kHz) keeps a chunk's working set
#: near 0.2 GB and the overlap's extra kinematics at 2 x 3357 / 65536 = 10 % at
#: the default cutoff; larger chunks gain little speed (writing timeseries.csv
#: and reading the file dominate) and cost memory.
DEFAULT_CHUNK_SAMPLES = 2**16

#: Logs with more lines than this go the chunked way in the CLI. The in-memory
#: path peaks at 2.1 kB per sample (read_log's text and cells, then the
#: trajectory, solver and timeseries; measured, Newton–Euler): 0.8 GB at
#: 300,000 samples (5 min at 1 kHz), growing without bound, against ~0.35 GB
#: chunked. The results agree to round-off, so the threshold only trades memory;
#: below it the CLI keeps the in-memory path, the one notebooks use.
LONG_LOG_SAMPLES = 300_000

#: Relative level below which the filter's edge transient counts as decayed
#: (the kinematics' own, which also sets the filter's end extension).
EDGE_DECAY = kinematics.FILTER_DECAY

#: Samples added to the overlap for the quintic splines' end conditions: their
#: influence decays by 0.4306 per knot (the larger root of the quintic
#: B-spline's interpolation recurrence), below EDGE_DECAY after 47 knots.
SPLINE_EDGE_SAMPLES = 64


#: Bytes of the file read per block.
READ_BLOCK_BYTES = 8 * 2**20

#: Timeseries columns that find_events and summary read; kept for every sample.
LIGHT_COLUMNS = (
    "time_s",
    "fz_left_N",
    "fz_right_N",
    "fz_rear_N",
    "zmp_x_m",
    "zmp_y_m",
    "margin_m",
    "lift_off",
    "roll_rad",
    "lateral_accel_m_s2",
    "roll_residual_rad",
    "tau_Nm",
    "tau_id_Nm",
    "actuator_force_left_N",
    "actuator_force_right_N",
    "actuator_common_m",
)

#: Trajectory fields integrated from zero at the first sample; a chunk
#: continues them by an offset.
INTEGRATED_FIELDS = ("wheel_left_rad", "wheel_right_rad", "yaw_rad")

#: The floor position of the robot-frame origin (world frame), integrated from
#: the heading; a chunk continues it by the rotation of its heading offset.
POSITION_FIELDS = ("x_m", "y_m")

_SCAN_SHARE = 0.1  # share of the progress bar given to the validation pass
_CSV_ROWS = 8192  # rows formatted at once (~40 MB of cell objects and text)
_FAST_BYTES = b"0123456789eE+-.,\n"
_FLOAT_OPTIONS = {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}


# --- overlap ---------------------------------------------------------------


def overlap_samples(dt_s: float, cutoff_hz: float | None) -> int:
    """Samples computed beyond each side of a chunk so that its kept part is exact.

    Parameters
    ----------
    dt_s : float
        Grid step [s].
    cutoff_hz : float or None
        Low-pass cutoff [Hz] (``None``: no filter, only the spline margin).

    Returns
    -------
    int
        The index after which the impulse response of the filter
        (:data:`kinematics.FILTER_ORDER`, at ``cutoff_hz``) stays below
        :data:`EDGE_DECAY` of its peak, plus :data:`SPLINE_EDGE_SAMPLES`. An
        invalid cutoff gives the spline margin only (the kinematics then
        refuse the cutoff with their own message).
    """
    if cutoff_hz is None or not (math.isfinite(cutoff_hz) and 0 < cutoff_hz < 0.5 / dt_s):
        return SPLINE_EDGE_SAMPLES
    return kinematics.filter_decay_samples(dt_s, cutoff_hz) + SPLINE_EDGE_SAMPLES


# --- reading ---------------------------------------------------------------


def _byte_blocks(path: Path, block_bytes: int, label: str | None = None,
                 limit: int | None = None) -> Iterator[tuple[bytes, int]]:
    """Blocks of whole lines of a file and their byte offsets.

    The file is opened as :func:`~zmp_analysis.io.logfile.read_log` opens it (a
    device or a pipe is refused) and every byte read is checked as it checks
    them (NUL, UTF-8, lines of at most :data:`~zmp_analysis.io.logfile.MAX_LINE_BYTES`),
    so a file that is no log is refused at the block that shows it, the first
    read being :data:`~zmp_analysis.io.logfile.SNIFF_BYTES` at most, and the
    unfinished line carried between reads stays bounded. ``limit``: bytes
    read at most (the size of the file when it was validated).
    """
    label = os.fsdecode(path) if label is None else label
    check = logs._ByteCheck(label)
    with logs._open_log(path, label) as fh:
        rest = b""
        offset = 0
        size = min(block_bytes, logs.SNIFF_BYTES)
        remaining = limit
        while True:
            want = size if remaining is None else min(size, remaining)
            data = fh.read(want) if want > 0 else b""
            size = block_bytes
            if remaining is not None:
                remaining -= len(data)
            check.feed(data, final=not data)
            if not data:
                if rest:
                    yield rest, offset
                return
            buf = rest + data
            cut = buf.rfind(b"\n")
            if cut < 0:
                # A bare CR ends a line too, unless it is the buffer's last byte
                # (an LF may follow in the next read).
                cut = buf.rfind(b"\r", 0, len(buf) - 1)
            if cut < 0:
                rest = buf
                continue
            yield buf[: cut + 1], offset
            offset += cut + 1
            rest = buf[cut + 1 :]


def _split_lines(text: str) -> list[str]:
    """Lines of a block as read_log splits them (CR LF, CR or LF), without the final break's empty tail."""
    lines = text.split("\n") if "\r" not in text else logs._LINE_BREAK_RE.split(text)
    if text.endswith(("\n", "\r")):
        lines.pop()
    return lines


class _StepHistogram:
    """Exact median of the time steps from (distinct value, count) pairs."""

    def __init__(self) -> None:
        self._parts: list[tuple[np.ndarray, np.ndarray]] = []
        self._merged = 0

    def add(self, steps: np.ndarray) -> None:
        if steps.size:
            self._parts.append(np.unique(steps, return_counts=True))
            size = sum(v.size for v, _ in self._parts)
            if size > max(2 * self._merged, 1 << 16):
                self._merge()

    def _merge(self) -> None:
        values = np.concatenate([v for v, _ in self._parts])
        counts = np.concatenate([c for _, c in self._parts])
        merged, inverse = np.unique(values, return_inverse=True)
        self._parts = [(merged, np.bincount(inverse, weights=counts).astype(np.int64))]
        self._merged = merged.size

    def median(self) -> float:
        """``np.median`` of all steps added (NaN if none)."""
        if not self._parts:
            return math.nan
        self._merge()
        values, counts = self._parts[0]
        total = int(counts.sum())
        ends = np.cumsum(counts)

        def at(k: int) -> float:
            return float(values[int(np.searchsorted(ends, k, side="right"))])

        if total % 2:
            return at(total // 2)
        return float(np.mean(np.array([at(total // 2 - 1), at(total // 2)])))


class _DataError(Exception):
    """A validation error of a data block, with its rank in read_log's order."""

    def __init__(self, rank: int, error: LogFormatError) -> None:
        super().__init__(str(error))
        self.rank = rank
        self.error = error


# Ranks of data-row errors in the order read_log raises them.
_RANK_CSV, _RANK_RAGGED, _RANK_NUMERIC, _RANK_NAN, _RANK_TIME, _RANK_NONE = range(6)
# Ranks of physical-limit errors (checked after every format rule).
_RANK_GAP, _RANK_BOUNDS = range(2)


class LogStream:
    """A CSV log validated in one streamed pass and read block by block.

    Parameters
    ----------
    path : path-like
        The log file (format of :func:`~zmp_analysis.io.logfile.read_log`).
    aliases : mapping or path-like, optional
        Column aliases, as for ``read_log``.
    min_samples : int
        Fewest samples accepted [-].
    block_bytes : int
        Bytes read per block (whole lines; a longer line makes a longer block).
    progress : callable, optional
        Called with the fraction of the file validated (0..1).
    limits : PhysicalLimits, optional
        Also refuse values beyond these bounds, as ``read_log(..., limits=...)``.

    Attributes
    ----------
    path : pathlib.Path
    metadata : dict of str to str
    columns : tuple of str
        Canonical SI column names, ``time_s`` first.
    n_samples : int
        Data rows.
    time_first_s, time_last_s : float
        First and last time stamp [s].
    median_step_s : float
        ``np.median(np.diff(time_s))`` of the whole log [s].

    Raises
    ------
    LogFormatError
        As ``read_log`` would for the file.
    """

    def __init__(self, path, aliases=None, min_samples: int = 10, block_bytes: int = READ_BLOCK_BYTES,
                 progress: Callable[[float], object] | None = None,
                 limits: logs.PhysicalLimits | None = None) -> None:
        logs._check_min_samples(min_samples)
        logs._check_limits_type(limits)
        self._limits = limits
        # Per block, the median step is not checked (it is the whole log's).
        self._block_limits = None if limits is None else replace(limits, min_median_time_step_s=sys.float_info.min)
        self.label = os.fsdecode(path)
        self.path = Path(self.label)
        self._aliases = logs._load_aliases(aliases, self.label)
        self._min_samples = min_samples
        self._block_bytes = int(block_bytes)
        self.metadata: dict[str, str] = {}
        try:
            self._signature = self._stat()
        except (FileNotFoundError, NotADirectoryError) as exc:
            raise logs._file_error(exc, self.label) from None
        except OSError as exc:
            raise logs._file_error(exc, self.label) from exc
        try:
            self._scan(progress)
        except MemoryError:
            raise logs._memory_error(self.label, streamed=True) from None

    # -- properties shared with LogData --

    @property
    def name(self) -> str:
        """Path stem (as :attr:`LogData.name`)."""
        return self.path.stem

    @property
    def duration_s(self) -> float:
        """Time from the first to the last sample [s]."""
        return float(self.time_last_s - self.time_first_s)

    def __len__(self) -> int:
        return self.n_samples

    def __repr__(self) -> str:
        return (f"LogStream(name={self.name!r}, samples={self.n_samples}, "
                f"duration_s={self.duration_s:.6g}, columns={list(self.columns)})")

    # -- reading --

    def _stat(self) -> tuple[int, int]:
        st = os.stat(self.path)
        return st.st_size, st.st_mtime_ns

    def _check_unchanged(self, rows: int | None = None) -> None:
        """Refuse the file if its size or mtime differ from the validated ones (or its row count)."""
        try:
            now = self._stat()
        except OSError:
            now = None
        if now != self._signature or (rows is not None and rows != self.n_samples):
            raise logs._error(self.label, "file changed since it was validated (still being "
                              "written?); analyse it when it is complete")

    def _texts(self, progress=None) -> Iterator[tuple[bytes, int, int]]:
        """Raw blocks of whole lines: (bytes, line of the first byte by LF count, byte offset).

        Reads the bytes the file had when the first pass began, no more.
        """
        try:
            size = self._signature[0]
            blocks = _byte_blocks(self.path, self._block_bytes, self.label, limit=size)
            newlines = 0
            for data, offset in blocks:
                line = newlines + 1
                newlines += data.count(b"\n")
                if progress is not None and size:
                    progress(min(1.0, (offset + len(data)) / size))
                yield data, line, offset
        except (FileNotFoundError, IsADirectoryError) as exc:
            raise logs._file_error(exc, self.label) from None
        except OSError as exc:
            raise logs._file_error(exc, self.label) from exc

    def _scan(self, progress) -> None:
        label = self.label
        nonblank = False
        decode_error: LogFormatError | None = None
        head_error: LogFormatError | None = None
        data_error: _DataError | None = None
        head_lines: list[str] = []
        lines_before = 0
        self._plan = None
        state = _BlockState()
        steps = _StepHistogram()
        self._limit_error: _DataError | None = None
        for data, byte_line, offset in self._texts(progress):
            if not nonblank and data.strip():
                nonblank = True
            error = logs._nul_error(data, label, offset, byte_line)
            if error is not None:
                raise error
            if decode_error is not None:
                continue
            if self._plan is not None and head_error is None:
                plain = self._plain_values(data, state)
                if plain is not None:
                    values, count, last_text = plain
                    state.note_lines(lines_before + 1, count, last_text)
                    lines_before += count
                    if data_error is None:
                        self._note_steps(values["time_s"], state, steps)
                    state.commit(values)
                    continue
            try:
                text = logs._decode(data, label, offset, byte_line)
            except LogFormatError as exc:
                decode_error = exc
                continue
            lines = _split_lines(text)
            first_line = lines_before + 1
            lines_before += len(lines)
            if head_error is not None:
                continue
            if self._plan is None:
                head_lines.extend(lines)
                if not any(not x.startswith("#") and x.strip() for x in lines):
                    continue
                try:
                    self.metadata, header_index, names = logs._parse_head(head_lines, label)
                    self._header_line = header_index + 1
                    self._names = names
                    self._plan = logs._canonical_columns(
                        names, logs._Rows(label, self._header_line, None), self._aliases)
                except LogFormatError as exc:
                    head_error = exc
                    continue
                lines = head_lines[header_index + 1:]
                first_line = header_index + 2
                head_lines = []
            if data_error is not None and data_error.rank <= _RANK_CSV:
                continue  # nothing later can take precedence over it
            rank = _RANK_NONE if data_error is None else data_error.rank
            try:
                values = self._block_values(lines, first_line, state, rank)
            except _DataError as exc:
                data_error, values = exc, None
            if values is not None and data_error is None:
                self._note_steps(values["time_s"], state, steps)
            state.commit(values)
        try:
            unchanged = self._stat() == self._signature
        except OSError:
            unchanged = False
        if not unchanged:
            raise logs._error(label, "file changed while it was being read (still being written?); "
                              "analyse it when it is complete")
        if not nonblank:
            raise logs._error(label, "empty file")
        if decode_error is not None:
            raise decode_error
        if head_error is not None:
            raise head_error
        if self._plan is None:
            logs._parse_head(head_lines, label)  # raises: no header row
        rows = logs._Rows(label, self._header_line, state.row_lines_seen())
        if state.rows == 0:
            raise rows.error("header only, no data rows", header=True)
        if data_error is not None:
            raise data_error.error
        if state.rows < self._min_samples:
            filler = {c: np.arange(state.rows, dtype=float) for _s, c, _u in self._plan}
            logs._check_values(self._plan, filler, rows, self._min_samples)
        if self._limits is not None:
            median = steps.median()
            if math.isfinite(median):
                # Two samples one median step apart give read_log's median message.
                pair = {c: np.array([0.0, median if c == "time_s" else 0.0]) for _s, c, _u in self._plan}
                error = None
                try:
                    logs._check_limits(self._plan, pair, logs._Rows(label, self._header_line, [0, 0]), self._limits)
                except LogFormatError as exc:
                    error = exc
                if error is not None and "median time step" in str(error):
                    raise error
            if self._limit_error is not None:
                raise self._limit_error.error
        self.columns = tuple(logs._column_order(self._plan))
        self.n_samples = state.rows
        self.time_last_s = float(state.prev_time)
        self.median_step_s = steps.median()

    def _note_steps(self, t: np.ndarray, state: "_BlockState", steps: _StepHistogram) -> None:
        if state.rows == 0:
            self.time_first_s = float(t[0])
        else:
            steps.add(np.array([t[0] - state.prev_time]))
        steps.add(np.diff(t))

    def _block_values(self, lines: list[str], first_line: int, state: "_BlockState",
                      rank: int) -> dict[str, np.ndarray] | None:
        """SI values of a block's data rows, checked for the errors ranked before ``rank``.

        The rows are noted in ``state`` (the caller commits them). Returns None
        if the block has no data rows or its values were not needed; raises
        :class:`_DataError`.
        """
        fast = self._fast_values(lines, state)
        if fast is not None:
            state.note_lines(first_line, len(lines), lines[-1])
            return fast
        row_lines, kept = logs._data_lines(lines, 0, first_line)
        if not kept:
            return None
        state.note_rows(row_lines, kept)
        label = self.label
        rows = logs._Rows(label, self._header_line, row_lines, state.rows)
        try:
            cells_by_row = logs._split_cells(kept, rows, self._names)
        except LogFormatError as exc:
            raise _DataError(_RANK_CSV, exc) from None
        if rank > _RANK_RAGGED:
            try:
                logs._check_ragged(cells_by_row, self._names, rows)
            except LogFormatError as exc:
                raise _DataError(_RANK_RAGGED, exc) from None
        if rank <= _RANK_NUMERIC:
            return None
        try:
            values, columns = logs._numeric_values(cells_by_row, self._names, self._plan, rows)
        except LogFormatError as exc:
            raise _DataError(_RANK_NUMERIC, exc) from None
        if rank > _RANK_NAN:
            finite = all(np.isfinite(v).all() for v in values.values())
            if not finite:
                try:
                    logs._check_values(self._plan, values, rows, 1, cells=columns)
                except LogFormatError as exc:
                    raise _DataError(_RANK_NAN, exc) from None
            if rank > _RANK_TIME:
                if state.rows:
                    self._check_boundary(state, values, columns, row_lines[0])
                try:
                    logs._check_values(self._plan, values, rows, 1, cells=columns)
                except LogFormatError as exc:
                    raise _DataError(_RANK_TIME, exc) from None
                if self._limits is not None:
                    self._check_block_limits(state, values, columns, rows, row_lines[0])
        return values

    def _check_block_limits(self, state, values, columns, rows, line) -> None:
        """Record the block's first gap or value beyond the limits (read_log's order: gaps first)."""
        known = self._limit_error.rank if self._limit_error is not None else _RANK_NONE
        if known <= _RANK_GAP:
            return
        t = values["time_s"]
        if state.rows and t[0] - state.prev_time > self._limits.max_time_step_s:
            pair_values, pair_cells = self._pair(state, values, columns)
            pair_rows = logs._Rows(self.label, self._header_line, [state.prev_line, line], state.rows - 1)
            error = self._limits_error(pair_values, pair_cells, pair_rows)
            if error is not None:
                self._limit_error = _DataError(_RANK_GAP, error)
                return
        error = self._limits_error(values, columns, rows)
        if error is not None:
            gap = bool((np.diff(t) > self._limits.max_time_step_s).any())
            if gap or known > _RANK_BOUNDS:
                self._limit_error = _DataError(_RANK_GAP if gap else _RANK_BOUNDS, error)

    def _limits_error(self, values, cells, rows) -> LogFormatError | None:
        """read_log's gap or bound error for a block's rows (None if they keep the limits).

        The median step is the whole log's, checked at the end: the rows are
        followed by more rows one ulp apart (inside every limit), so that the
        median of this check is never the block's own.
        """
        t = values["time_s"]
        extra = t.size + 1
        step = max(float(np.spacing(t[-1])), self._block_limits.min_median_time_step_s)
        tail = t[-1] + step * np.arange(1, extra + 1)
        padded = {c: np.concatenate([v, tail if c == "time_s" else np.zeros(extra)]) for c, v in values.items()}
        try:
            logs._check_limits(self._plan, padded, rows, self._block_limits, cells=cells)
        except LogFormatError as exc:
            return exc
        return None

    def _pair(self, state, values, columns):
        """Values and cells of the previous block's last row and this block's first.

        The previous row passed every check; only its time matters, the other
        values are set to 0 (inside every limit).
        """
        prev_cells = logs._split_cells([state.prev_text], logs._Rows(self.label, self._header_line, [0]),
                                       self._names)[0]
        pair_cells = {s: (prev_cells[self._names.index(s)], columns[s][0]) for s, _c, _u in self._plan}
        pair_values = {c: np.array([state.prev_time if c == "time_s" else 0.0, values[c][0]])
                       for _s, c, _u in self._plan}
        return pair_values, pair_cells

    def _check_boundary(self, state, values, columns, line) -> None:
        """Time order between the previous block's last row and this block's first."""
        if values["time_s"][0] > state.prev_time:
            return
        pair_values, pair_cells = self._pair(state, values, columns)
        rows = logs._Rows(self.label, self._header_line, [state.prev_line, line], state.rows - 1)
        try:
            logs._check_values(self._plan, pair_values, rows, 1, cells=pair_cells)
        except LogFormatError as exc:
            raise _DataError(_RANK_TIME, exc) from None

    def _fast_values(self, lines: list[str], state: "_BlockState") -> dict[str, np.ndarray] | None:
        """Values of a block of plain numeric lines via pandas, or None to take the exact path."""
        text = "\n".join(lines)
        if not lines or not all(lines) or not text.isascii():
            return None
        plain = self._plain_values(text.encode("ascii"), state)
        return None if plain is None else plain[0]

    def _plain_values(self, data: bytes, state: "_BlockState"):
        """(values, lines, last line) of data rows holding only digits, signs, '.', 'e', ',' and LF.

        None if the block holds anything else, a blank line, or a row that
        fails a check: the exact path then finds the problem and its message.
        """
        if (not data or data.translate(None, _FAST_BYTES) or b"\n\n" in data
                or data.startswith(b"\n")):
            return None
        count = data.count(b"\n") + (not data.endswith(b"\n"))
        try:
            frame = pd.read_csv(io.BytesIO(data), header=None, dtype=np.float64, na_filter=False,
                                engine="c", **_FLOAT_OPTIONS)
        except Exception:  # noqa: BLE001 - any parse problem: the exact path reports it
            return None
        if frame.shape != (count, len(self._names)):
            return None
        values = {}
        for position, (_source, canonical, unit) in enumerate(self._plan):
            x = unit.to_si(frame.iloc[:, position].to_numpy(dtype=np.float64, copy=True))
            if not np.isfinite(x).all():
                return None
            values[canonical] = x
        t = values["time_s"]
        if not (np.diff(t) > 0).all() or (state.rows and not t[0] > state.prev_time):
            return None
        if self._limits is not None and self._beyond_limits(values, state):
            return None
        last = data[data.rfind(b"\n", 0, len(data) - 1) + 1:].rstrip(b"\n").decode("ascii")
        return values, count, last

    def _beyond_limits(self, values, state) -> bool:
        """True if a block's values break a physical limit (gap or bound)."""
        lim = self._limits
        t = values["time_s"]
        if (np.diff(t) > lim.max_time_step_s).any() or (state.rows and t[0] - state.prev_time > lim.max_time_step_s):
            return True
        if (np.abs(values["roll_rad"]) > lim.max_abs_roll_rad).any():
            return True
        return any((np.abs(values[c]) > lim.max_abs_wheel_rate_rad_s).any()
                   for c in ("wheel_left_rad_s", "wheel_right_rad_s"))

    def blocks(self) -> Iterator[pd.DataFrame]:
        """The samples in SI units, block by block (canonical columns, ``time_s`` first).

        The file's size and modification time are compared with those of the
        validation pass before the first block and again before the block that
        completes the validated row count is yielded (a reader may stop there,
        not asking for the end), and the read stops at the validated size, so
        rows appended in the meantime are refused, never analysed in part.

        Raises
        ------
        LogFormatError
            If the file changed since it was validated.
        """
        self._check_unchanged()
        rows = 0
        try:
            for values, rows in self._values():
                if rows >= self.n_samples:
                    self._check_unchanged(rows=rows)
                yield logs._frame(self._plan, values)
        except MemoryError:
            raise logs._memory_error(self.label, streamed=True) from None
        self._check_unchanged(rows=rows)

    def _values(self) -> Iterator[tuple[dict[str, np.ndarray], int]]:
        """SI values of each block with data rows, and the rows read up to its end."""
        lines_before = 0
        state = _BlockState()
        in_head = True
        for data, _byte_line, offset in self._texts():
            if not in_head:
                plain = self._plain_values(data, state)
                if plain is not None:
                    values, count, last_text = plain
                    state.note_lines(lines_before + 1, count, last_text)
                    lines_before += count
                    state.commit(values)
                    yield values, state.rows
                    continue
            lines = _split_lines(logs._decode(data, self.label, offset, _byte_line))
            first_line = lines_before + 1
            lines_before += len(lines)
            if in_head:
                if first_line + len(lines) - 1 < self._header_line:
                    continue
                lines = lines[self._header_line - first_line + 1:]
                first_line = self._header_line + 1
                in_head = False
            try:
                values = self._block_values(lines, first_line, state, _RANK_NONE)
            except _DataError as exc:
                raise logs._error(self.label, f"file changed since it was validated ({exc})") from None
            state.commit(values)
            if values is not None:
                yield values, state.rows


class _BlockState:
    """What the next block needs of the previous ones: row count, last row, line span."""

    def __init__(self) -> None:
        self.rows = 0
        self.prev_time = math.nan
        self.prev_text: str | None = None
        self.prev_line = 0
        self.first_line: int | None = None
        self._pending: tuple[int, str, int] | None = None
        self._pending_count = 0

    def note_lines(self, first_line: int, count: int, last_text: str | None) -> None:
        """A block of ``count`` data lines without blanks, from ``first_line``."""
        self._pending = (first_line + count - 1, last_text, first_line)
        self._pending_count = count

    def note_rows(self, row_lines: list[int], kept: list[str]) -> None:
        self._pending = (row_lines[-1], kept[-1], row_lines[0])
        self._pending_count = len(kept)

    def commit(self, values: dict[str, np.ndarray] | None) -> None:
        if self._pending is None:
            return
        last_line, last_text, first = self._pending
        if self.first_line is None:
            self.first_line = first
        self.rows += self._pending_count
        self.prev_line, self.prev_text = last_line, last_text
        if values is not None:
            self.prev_time = float(values["time_s"][-1])
        self._pending = None

    def row_lines_seen(self) -> list[int]:
        """First and last data line (what the sample-count message needs)."""
        if self.first_line is None:
            return []
        return [self.first_line] if self.rows == 1 else [self.first_line, self.prev_line]


class _FrameSource:
    """An in-memory :class:`LogData` with the reading interface of :class:`LogStream`."""

    def __init__(self, log: LogData, block_rows: int = 8192) -> None:
        self._log = log
        self.path = log.path
        self.label = str(log.path) if log.path is not None else log.name
        self.metadata = log.metadata
        self.columns = tuple(log.samples.columns)
        self.n_samples = len(log.samples)
        t = log.samples["time_s"].to_numpy()
        self.time_first_s = float(t[0])
        self.time_last_s = float(t[-1])
        self.median_step_s = float(np.median(np.diff(t))) if t.size > 1 else math.nan
        self._block_rows = int(block_rows)

    @property
    def name(self) -> str:
        return self._log.name

    @property
    def duration_s(self) -> float:
        return float(self.time_last_s - self.time_first_s)

    def __len__(self) -> int:
        return self.n_samples

    def blocks(self) -> Iterator[pd.DataFrame]:
        samples = self._log.samples
        for start in range(0, self.n_samples, self._block_rows):
            yield samples.iloc[start:start + self._block_rows]


def open_log(source, aliases=None, min_samples: int = 10, block_bytes: int = READ_BLOCK_BYTES,
             progress: Callable[[float], object] | None = None, limits: logs.PhysicalLimits | None = None):
    """A log to read block by block: a :class:`LogStream` for a path, an adapter for a LogData.

    A :class:`LogStream` (or adapter) is returned as is; ``limits`` apply to a
    path only (as :func:`~zmp_analysis.analysis.pipeline.analyze` checks them).
    """
    if isinstance(source, (LogStream, _FrameSource)):
        return source
    if isinstance(source, LogData):
        return _FrameSource(source)
    return LogStream(source, aliases=aliases, min_samples=min_samples, block_bytes=block_bytes,
                     progress=progress, limits=limits)


def count_rows(path, block_bytes: int = READ_BLOCK_BYTES) -> int:
    """Line breaks in a file: an upper bound of its data rows, counted at disk speed.

    Counting stops at a block longer than :data:`~zmp_analysis.io.logfile.MAX_LINE_BYTES`
    without an LF: no log has such a line, the readers refuse the file there,
    and a multi-GB binary file is not read to its end just to be counted.
    """
    count = 0
    with open(path, "rb") as fh:
        while data := fh.read(block_bytes):
            found = data.count(b"\n")
            if not found and len(data) > logs.MAX_LINE_BYTES:
                break
            count += found
    return count


def is_long_log(path, threshold: int | None = None) -> bool:
    """True if the file has more than ``threshold`` lines (default :data:`LONG_LOG_SAMPLES`).

    Files shorter than 16 bytes per line at the threshold are not counted.
    """
    threshold = LONG_LOG_SAMPLES if threshold is None else threshold
    try:
        if os.path.getsize(path) <= 16 * threshold:
            return False
        return count_rows(path) > threshold
    except OSError:
        return False


# --- grid and chunks --------------------------------------------------------


@dataclass(frozen=True)
class _Grid:
    """The uniform grid of :func:`kinematics.from_samples`, generated piecewise."""

    t0_s: float
    t_last_s: float
    n: int
    dt_s: float
    linspace: bool

    @classmethod
    def of(cls, source, rate_hz: float | None, label: str) -> "_Grid":
        t0, t_last = source.time_first_s, source.time_last_s
        span = np.float64(t_last) - np.float64(t0)
        if rate_hz is None:
            n = int(round(span / source.median_step_s)) + 1
            dt = float(span / (n - 1))
            linspace = True
        else:
            if not np.isfinite(rate_hz) or rate_hz <= 0:
                raise ValueError(f"{label}: resample rate must be positive, got {rate_hz!r} Hz")
            dt = 1.0 / float(rate_hz)
            n = int(np.floor(span / dt + 1e-9)) + 1
            linspace = False
        if n < 4:
            raise ValueError(f"{label}: log spans only {n} samples at {1 / dt:g} Hz")
        return cls(float(t0), float(t_last), n, dt, linspace)

    def times(self, start: int, stop: int) -> np.ndarray:
        """Grid times of samples ``start:stop`` [s], bit-identical to the whole grid's."""
        if self.linspace:
            y = np.arange(start, stop, dtype=np.float64)
            y *= np.float64(self.dt_s)
            y += np.float64(self.t0_s)
            if stop == self.n and stop > start:
                y[-1] = self.t_last_s
            return y
        return self.t0_s + self.dt_s * np.arange(start, stop)


class _RawWindow:
    """Raw samples of a stream covering a moving time window."""

    def __init__(self, source) -> None:
        self._blocks = source.blocks()
        self._columns = list(source.columns)
        self._data = {c: np.empty(0) for c in self._columns}
        self._done = False

    def take(self, t_lo: float, t_hi: float) -> dict[str, np.ndarray]:
        """Rows from the last with ``t <= t_lo`` to the first with ``t >= t_hi``."""
        while not self._done and (self._data["time_s"].size == 0 or self._data["time_s"][-1] < t_hi):
            block = next(self._blocks, None)
            if block is None:
                self._done = True
                break
            self._data = {c: np.concatenate([self._data[c], block[c].to_numpy(dtype=np.float64)])
                          for c in self._columns}
        t = self._data["time_s"]
        first = max(int(np.searchsorted(t, t_lo, side="right")) - 1, 0)
        if first:
            self._data = {c: v[first:] for c, v in self._data.items()}
            t = self._data["time_s"]
        last = min(int(np.searchsorted(t, t_hi, side="left")) + 1, t.size)
        return {c: v[:last] for c, v in self._data.items()}


@dataclass
class Chunk:
    """One chunk of a long log's trajectory.

    Attributes
    ----------
    index : int
        Chunk number (0-based).
    start, stop : int
        Kept samples ``start:stop`` of the whole log's grid.
    warmup : int
        Samples before ``start`` in :attr:`trajectory` (the exudyn warm-up).
    trajectory : Trajectory
        Samples ``start - warmup:stop``, time stamps and integrals those of the
        whole log.
    log : LogData
        The log resampled onto the grid over the computed range (for the
        timeseries' logged columns).
    """

    index: int
    start: int
    stop: int
    warmup: int
    trajectory: kinematics.Trajectory
    log: LogData


def _continue_integrals(traj, anchor: int, state: dict[str, float] | None):
    """``traj`` with its integrals continued from ``state`` (their values at ``anchor``)."""
    if state is None:
        return {}
    out = {}
    yaw = np.asarray(getattr(traj, "yaw_rad"))
    turn = state["yaw_rad"] - float(yaw[anchor])
    for name in INTEGRATED_FIELDS:
        x = np.asarray(getattr(traj, name))
        out[name] = state[name] + (x - x[anchor])
    dx = np.asarray(getattr(traj, POSITION_FIELDS[0]))
    dy = np.asarray(getattr(traj, POSITION_FIELDS[1]))
    dx = dx - dx[anchor]
    dy = dy - dy[anchor]
    c, s = math.cos(turn), math.sin(turn)
    out[POSITION_FIELDS[0]] = state[POSITION_FIELDS[0]] + (c * dx - s * dy)
    out[POSITION_FIELDS[1]] = state[POSITION_FIELDS[1]] + (s * dx + c * dy)
    return out


def iter_trajectories(source, robot: Robot, cutoff_hz: float | None = kinematics.DEFAULT_CUTOFF_HZ,
                      rate_hz: float | None = None, chunk_samples: int = DEFAULT_CHUNK_SAMPLES,
                      warmup: int = 0) -> Iterator[Chunk]:
    """The trajectory of a log, chunk by chunk (see the module notes).

    Parameters
    ----------
    source : LogStream, LogData or path
        The log.
    robot : Robot
    cutoff_hz, rate_hz : float or None
        As for :func:`kinematics.prescribe`.
    chunk_samples : int
        Samples kept per chunk.
    warmup : int
        Samples before each chunk (but the first) to include in its
        trajectory, computed as exactly as the kept ones.

    Yields
    ------
    Chunk
    """
    source = open_log(source)
    if isinstance(chunk_samples, bool) or int(chunk_samples) != chunk_samples or chunk_samples < 1:
        raise ValueError(f"chunk_samples must be an integer >= 1, got {chunk_samples!r}")
    chunk_samples = int(chunk_samples)
    label = source.label
    if source.n_samples < 4:
        # Too short for a grid: let the kinematics refuse it with their message.
        kinematics.prescribe(LogData(next(source.blocks()), source.metadata, source.path), robot,
                             cutoff_hz=cutoff_hz, rate_hz=rate_hz)
    grid = _Grid.of(source, rate_hz, label)
    overlap = overlap_samples(grid.dt_s, cutoff_hz)
    window = _RawWindow(source)
    state = None
    n = grid.n
    for index, start in enumerate(range(0, n, chunk_samples)):
        stop = min(n, start + chunk_samples)
        lead = min(warmup, start)
        lo = max(0, start - lead - overlap)
        hi = min(n, stop + overlap)
        times = grid.times(lo, hi)
        raw = window.take(float(times[0]), float(times[-1]))
        t_raw = raw["time_s"]
        columns = {"time_s": times}
        for name in source.columns[1:]:
            columns[name] = np.interp(times, t_raw, raw[name])
        segment_log = LogData(pd.DataFrame(columns), source.metadata, source.path)
        traj = kinematics.prescribe(segment_log, robot, cutoff_hz=cutoff_hz, rate_hz=None)
        if len(traj) != hi - lo:
            raise RuntimeError(f"{label}: chunk grid of {len(traj)} samples, expected {hi - lo}")
        anchor = start - lo
        fixed = _continue_integrals(traj, anchor, state)
        traj = replace(traj, time_s=times, dt_s=grid.dt_s, **fixed)
        if stop < n:
            k = stop - lo
            state = {name: float(np.asarray(getattr(traj, name))[k]) for name in INTEGRATED_FIELDS + POSITION_FIELDS}
        yield Chunk(index=index, start=start, stop=stop, warmup=lead,
                    trajectory=traj.slice(anchor - lead, stop - lo), log=segment_log)


def _warmup_steps(options: pipeline.AnalysisOptions) -> int:
    """Steps a chunk replays before its first kept sample: exudyn's
    :data:`~zmp_analysis.dynamics.replay.MID_LOG_WARMUP_STEPS`; none for Newton–Euler,
    which is pointwise in time (exudyn is imported only when it is the solver)."""
    if options.solver != "exudyn":
        return 0
    from zmp_analysis.dynamics.replay import MID_LOG_WARMUP_STEPS

    return MID_LOG_WARMUP_STEPS


def iter_timeseries(source, robot: Robot, options: pipeline.AnalysisOptions | None = None,
                    chunk_samples: int = DEFAULT_CHUNK_SAMPLES,
                    progress: Callable[[float], object] | None = None,
                    timing: dict | None = None) -> Iterator[pd.DataFrame]:
    """The timeseries of :func:`~zmp_analysis.analysis.pipeline.analyze`, chunk by chunk.

    Parameters
    ----------
    source : LogStream, LogData or path
    robot : Robot
    options : AnalysisOptions, optional
        With ``cutoff_hz="auto"`` the cutoff is chosen from the whole log
        first (:func:`filter_check`).
    chunk_samples : int
    progress : callable, optional
        Called with the fraction of samples done (0..1).
    timing : dict, optional
        Receives ``solve_seconds`` (wall time in the solver) and ``chunks``.

    Yields
    ------
    DataFrame
        The kept rows of each chunk, in order (columns as ``analyze``).
    """
    source = open_log(source)
    options = options or pipeline.AnalysisOptions()
    if options.cutoff_hz == cutoff.AUTO:
        options = replace(options, cutoff_hz=filter_check(source, robot, options).cutoff_hz)
    warmup = _warmup_steps(options)
    timing = timing if timing is not None else {}
    timing.setdefault("solve_seconds", 0.0)
    timing["chunks"] = 0
    n_total = None
    done = 0
    for chunk in iter_trajectories(source, robot, cutoff_hz=options.cutoff_hz, rate_hz=options.rate_hz,
                                   chunk_samples=chunk_samples, warmup=warmup):
        if n_total is None:
            n_total = _Grid.of(source, options.rate_hz, source.label).n
        kept = chunk.stop - chunk.start

        def chunk_progress(fraction, done=done, kept=kept):
            if progress is not None:
                progress((done + fraction * kept) / n_total)

        begin = time.perf_counter()
        forces = pipeline._solve(chunk.trajectory, robot, options.solver, progress=chunk_progress,
                                 replay_jobs=options.replay_jobs)
        timing["solve_seconds"] += time.perf_counter() - begin
        traj = chunk.trajectory
        if chunk.warmup:
            forces = forces.iloc[chunk.warmup:].reset_index(drop=True)
            traj = traj.slice(chunk.warmup, len(traj))
        ts = pipeline._timeseries(forces, traj, chunk.log, robot)
        ts.index = pd.RangeIndex(chunk.start, chunk.stop)
        done += kept
        timing["chunks"] += 1
        if progress is not None:
            progress(done / n_total)
        yield ts


# --- results ----------------------------------------------------------------


class _MinMaxFrame:
    """Rows holding every column's minimum and maximum per plot bucket.

    The buckets are those :func:`zmp_analysis.reporting.report.decimate` uses for the
    whole log (``MAX_PLOT_POINTS // 2`` of equal size, plus the last sample).
    """

    def __init__(self, n_total: int, max_points: int = report.MAX_PLOT_POINTS) -> None:
        self.n = n_total
        self.keep_all = n_total <= max_points
        buckets = max(1, max_points // 2)
        self.size = int(math.ceil(n_total / buckets))
        self.full = (n_total // self.size) * self.size
        self._parts: list[pd.DataFrame] = []
        self._pending: pd.DataFrame | None = None
        self._last: pd.DataFrame | None = None

    def add(self, ts: pd.DataFrame) -> None:
        if self.keep_all:
            self._parts.append(ts)
            return
        self._last = ts.iloc[-1:]
        data = ts if self._pending is None else pd.concat([self._pending, ts])
        start = int(data.index[0])
        usable = min(int(data.index[-1]) + 1, self.full) - start
        complete = max(0, usable // self.size)
        rows = complete * self.size
        if complete:
            head = data.iloc[:rows]
            picks = []
            for name in head.columns:
                x = head[name].to_numpy()
                if x.dtype.kind != "f":
                    continue
                block = x.reshape(complete, self.size)
                base = np.arange(complete) * self.size
                nan = np.isnan(block)
                picks.append(base + np.argmin(np.where(nan, np.inf, block), axis=1))
                picks.append(base + np.argmax(np.where(nan, -np.inf, block), axis=1))
            if picks:
                self._parts.append(head.iloc[np.unique(np.concatenate(picks))])
        self._pending = data.iloc[rows:] if start + rows < self.full else None

    def frame(self) -> pd.DataFrame:
        parts = list(self._parts)
        if not self.keep_all and self._last is not None:
            parts.append(self._last)
        if not parts:
            return pd.DataFrame()
        out = pd.concat(parts)
        out = out[~out.index.duplicated()]
        return out.reset_index(drop=True)


def _csv_text(ts: pd.DataFrame, header: bool) -> str:
    """``ts.to_csv(index=False, header=header, float_format="%.9g", lineterminator="\\n")``, faster.

    The format of ``timeseries.csv`` in :mod:`zmp_analysis.reporting.report`, character
    for character: floats ``%.9g`` (NaN empty), booleans ``True``/``False``,
    integers as such; one ``%`` over the whole chunk instead of a call per cell.
    Other column types go through pandas.
    """
    formats, columns = [], []
    for name in ts.columns:
        x = ts[name].to_numpy()
        if x.dtype.kind == "f":
            if np.isnan(x).any():
                formats.append("%s")
                columns.append(["%.9g" % v if v == v else "" for v in x.tolist()])
                continue
            formats.append("%.9g")
        elif x.dtype.kind == "b":
            formats.append("%s")
        elif x.dtype.kind in "iu":
            formats.append("%d")
        else:
            return ts.to_csv(index=False, header=header, float_format="%.9g", lineterminator="\n")
        columns.append(x)
    cells = np.empty((len(ts), len(columns)), dtype=object)
    for j, column in enumerate(columns):
        cells[:, j] = column
    body = ((",".join(formats) + "\n") * len(ts)) % tuple(cells.ravel().tolist())
    return ",".join(ts.columns) + "\n" + body if header else body


@dataclass
class LongAnalysis:
    """Result of a chunked analysis of a long log.

    Attributes
    ----------
    log : LogStream
        The log (metadata, path, sample count); its samples are not held.
    robot : Robot
    options : AnalysisOptions
    timeseries : DataFrame
        The :data:`LIGHT_COLUMNS` of every sample (those present), enough for
        :func:`~zmp_analysis.analysis.events.find_events` and
        :func:`~zmp_analysis.analysis.events.summary`.
    plot_timeseries : DataFrame
        Every column at the rows holding a column's minimum or maximum of a
        plot bucket (for the figures).
    columns : tuple of str
        Columns of the full timeseries (``timeseries.csv``).
    chunk_samples, overlap_samples, warmup_steps, chunks : int
        Samples kept per chunk, computed on each side, replayed before an
        exudyn chunk, and the number of chunks.
    solve_seconds : float
        Wall time spent in the solver [s].
    wall_seconds : float
        Wall time of the whole analysis (reading, kinematics, solve, output) [s].
    filter_check : FilterCheck or None
        The cutoff used and what it removed, from the whole log's spectrum
        (:func:`zmp_analysis.analysis.cutoff.assess`).
    """

    log: object
    robot: Robot
    options: pipeline.AnalysisOptions
    timeseries: pd.DataFrame
    plot_timeseries: pd.DataFrame
    columns: tuple[str, ...]
    chunk_samples: int
    overlap_samples: int
    warmup_steps: int
    chunks: int
    solve_seconds: float = 0.0
    wall_seconds: float = 0.0
    filter_check: cutoff.FilterCheck | None = None

    @property
    def name(self) -> str:
        """Name of the analysed log."""
        return self.log.name

    def options_dict(self) -> dict:
        """The options as a plain dict (JSON-ready)."""
        return asdict(self.options)

    def __repr__(self) -> str:
        ts = self.timeseries
        return (
            f"LongAnalysis({self.name!r}, {len(ts)} samples in {self.chunks} chunks of {self.chunk_samples}, "
            f"solver={self.options.solver}, zmp_y {ts['zmp_y_m'].min() * 1e3:+.1f}..{ts['zmp_y_m'].max() * 1e3:+.1f} mm, "
            f"min margin {ts['margin_m'].min() * 1e3:.1f} mm)"
        )


@dataclass
class _ReportView:
    """What report.write_report needs of an analysis, with the reduced plot frame."""

    log: object
    name: str
    timeseries: pd.DataFrame
    options: pipeline.AnalysisOptions
    robot: Robot
    filter_check: cutoff.FilterCheck | None = None

    def options_dict(self) -> dict:
        return asdict(self.options)


_SPECTRUM_COLUMNS = ("time_s", "roll_rad", "actuator_left_m", "actuator_right_m", "tau_Nm")


@dataclass
class _SpectrumLog:
    """The columns :func:`zmp_analysis.analysis.cutoff.assess` reads, gathered from a source's blocks."""

    samples: pd.DataFrame


def filter_check(source, robot: Robot, options: pipeline.AnalysisOptions) -> cutoff.FilterCheck:
    """The cutoff of a streamed log and what it removes, from the whole log.

    Reads the source once more for the five columns the spectrum needs (40
    bytes per sample), so the automatic cutoff of a chunked analysis is the
    one the whole log gives, as in :func:`~zmp_analysis.analysis.pipeline.analyze`.
    """
    parts: dict[str, list[np.ndarray]] = {}
    for block in source.blocks():
        for name in _SPECTRUM_COLUMNS:
            if name in block.columns:
                parts.setdefault(name, []).append(block[name].to_numpy(dtype=np.float64))
    frame = pd.DataFrame({name: np.concatenate(chunks) for name, chunks in parts.items()}, copy=False)
    return cutoff.assess(_SpectrumLog(frame), robot, options.cutoff_hz, grid_rate_hz=options.rate_hz)


def _resolve(log, robot, options, solver, aliases, min_samples, progress):
    """Source, robot and options of a chunked analysis."""
    if not isinstance(robot, Robot):
        robot = load_robot(robot)
    options = pipeline.resolve_options(options, solver)
    scan = None if progress is None else (lambda f: progress(_SCAN_SHARE * f))
    source = open_log(log, aliases=aliases, min_samples=min_samples, progress=scan,
                      limits=pipeline.physical_limits(options))
    return source, robot, options


def analyze_long(
    log,
    robot: Robot | str | Path | None = None,
    options: pipeline.AnalysisOptions | None = None,
    *,
    solver: str | None = None,
    chunk_samples: int | None = None,
    timeseries_csv=None,
    progress: Callable[[float], object] | None = None,
    aliases=None,
    min_samples: int = 10,
) -> LongAnalysis:
    """Analyse a log chunk by chunk in bounded memory.

    Parameters
    ----------
    log : path, LogStream or LogData
        The log (a path is streamed, see :class:`LogStream`).
    robot : Robot or path, optional
        Default the bundled PR1.
    options : AnalysisOptions, optional
    solver : {"exudyn", "newton-euler"}, optional
        Overrides ``options.solver``.
    chunk_samples : int, optional
        Samples kept per chunk (default :data:`DEFAULT_CHUNK_SAMPLES`).
    timeseries_csv : writable text file, optional
        Receives the full timeseries as CSV (header first), chunk by chunk, in
        the format of ``report.py``'s ``timeseries.csv``.
    progress : callable, optional
        Called with the fraction done (0..1).
    aliases, min_samples
        As for :func:`~zmp_analysis.io.logfile.read_log`.

    Returns
    -------
    LongAnalysis
    """
    begin = time.perf_counter()
    source, robot, options = _resolve(log, robot, options, solver, aliases, min_samples, progress)
    check = filter_check(source, robot, options)
    resolved = replace(options, cutoff_hz=check.cutoff_hz)
    chunk_samples = DEFAULT_CHUNK_SAMPLES if chunk_samples is None else chunk_samples
    solve_progress = None if progress is None else (lambda f: progress(_SCAN_SHARE + (1 - _SCAN_SHARE) * f))
    grid = _Grid.of(source, options.rate_hz, source.label) if source.n_samples >= 4 else None
    timing: dict = {}
    light: dict[str, np.ndarray] = {}
    plots = None
    columns: tuple[str, ...] = ()
    for ts in iter_timeseries(source, robot, resolved, chunk_samples, progress=solve_progress, timing=timing):
        if plots is None:
            columns = tuple(ts.columns)
            plots = _MinMaxFrame(grid.n)
            light = {c: np.empty(grid.n, dtype=bool if c == "lift_off" else np.float64)
                     for c in LIGHT_COLUMNS if c in ts.columns}
        if timeseries_csv is not None:
            for row in range(0, len(ts), _CSV_ROWS):
                timeseries_csv.write(_csv_text(ts.iloc[row:row + _CSV_ROWS], header=ts.index[row] == 0))
        start, stop = int(ts.index[0]), int(ts.index[-1]) + 1
        for name, target in light.items():
            target[start:stop] = ts[name].to_numpy()
        plots.add(ts)
    if progress is not None:
        progress(1.0)
    return LongAnalysis(
        log=source,
        robot=robot,
        options=options,
        timeseries=pd.DataFrame(light, copy=False),
        plot_timeseries=plots.frame(),
        columns=columns,
        chunk_samples=int(chunk_samples),
        overlap_samples=overlap_samples(grid.dt_s, check.cutoff_hz),
        warmup_steps=_warmup_steps(resolved),
        chunks=int(timing.get("chunks", 0)),
        solve_seconds=float(timing.get("solve_seconds", 0.0)),
        wall_seconds=time.perf_counter() - begin,
        filter_check=check,
    )


def write_long_report(
    log,
    out_dir,
    robot: Robot | str | Path | None = None,
    options: pipeline.AnalysisOptions | None = None,
    *,
    solver: str | None = None,
    chunk_samples: int | None = None,
    name: str | None = None,
    progress: Callable[[float], object] | None = None,
    aliases=None,
    min_samples: int = 10,
):
    """Analyse a long log chunk by chunk and write its report (as ``zmp-analyze`` does).

    ``timeseries.csv`` is written while the chunks are solved, into a locked
    hidden temporary file in ``out_dir`` that is moved into the report
    directory; the directory appears only when every file is complete
    (:func:`zmp_analysis.reporting.report.write_report`).

    Parameters
    ----------
    log, robot, options, solver, chunk_samples, progress, aliases, min_samples
        As for :func:`analyze_long`.
    out_dir : path
        Parent directory of the report (created if missing).
    name : str, optional
        Report directory name (default: the log's stem).

    Returns
    -------
    (LongAnalysis, Events, Path)
        The analysis, its events and the path of ``report.html``.
    """
    source, robot, options = _resolve(log, robot, options, solver, aliases, min_samples, progress)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = report.safe_name(name) if name is not None else report.safe_name(source.name)
    csv_name = f"{stem}.timeseries.csv"
    clean_stale(out_dir, csv_name)
    tmp, fd = _new_temp(out_dir, csv_name, directory=False)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            analysis = analyze_long(source, robot, options, chunk_samples=chunk_samples, timeseries_csv=fh,
                                    progress=progress)
            fh.flush()
            os.fsync(fh.fileno())
            found = events_mod.find_events(analysis)
            summ = build_summary(analysis, found)
            view = _ReportView(log=source, name=analysis.name, timeseries=analysis.plot_timeseries,
                               options=options, robot=robot, filter_check=analysis.filter_check)
            html = report.write_report(view, found, out_dir, name=stem, summ=summ, timeseries_file=tmp)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return analysis, found, html
