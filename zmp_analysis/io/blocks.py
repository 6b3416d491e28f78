"""Reading a log file in blocks of whole lines, each validated as it is read.

:class:`BlockReader` is the one reader of log files: it reads the text in blocks
of whole lines, its bytes checked for what cannot be in a log
(:mod:`zmp_analysis.io.rawfile`), parses the metadata and the header once, and yields
the data rows of each block as SI samples, checked by the rules of
:mod:`zmp_analysis.io.rules` (cells, and the time order across blocks too). A
file with several problems is refused at the first one found in reading order;
the sample count, the median time step and the physical limits are checked
after the last block (a gap or a value beyond a bound is refused then: the
first in the file). Memory: one block's text and cells, plus 8 bytes per sample
of time stamps when ``limits`` are checked (the median step is the whole
file's).

:func:`~zmp_analysis.io.logfile.read_log` is the concatenation of the blocks of
one pass. :class:`LogStream` validates a file in one pass and then reads it
again block by block, for analyses in bounded memory.
"""

from __future__ import annotations

import io
import os
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pandas as pd

from zmp_analysis.errors import LogFormatError
from zmp_analysis.io.csvtext import (
    check_ragged,
    data_lines,
    numeric_values,
    parse_head,
    split_cells,
    split_lines,
)
from zmp_analysis.io.rules import (
    RowLocator,
    check_reader_arguments,
    check_values,
    column_order,
    first_bound_error,
    first_gap_error,
    header_plan,
    load_aliases,
    log_error,
    median_step_error,
    print_notice,
    sample_count_error,
    samples_frame,
)
from zmp_analysis.io.rawfile import READ_BLOCK_BYTES, ByteCheck, file_error, memory_error, text_blocks
from zmp_analysis.io.units import PhysicalLimits

__all__ = ["BlockReader", "LogStream"]

#: The bytes of the rows :class:`BlockReader` parses with pandas' C reader.
_PLAIN_BYTES = b"0123456789eE+-.,\n"

#: pandas' correctly rounded float conversion: the default from pandas 3 on.
_FLOAT_OPTIONS = {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}


def _plain_rows(text: str) -> bytes | None:
    """The bytes of a block's text if it is rows of plain numbers only (:data:`_PLAIN_BYTES`, LF
    line breaks, no blank line), which the C reader parses at once; else None."""
    if not text.isascii():
        return None
    data = text.encode("ascii")
    if data.translate(None, _PLAIN_BYTES) or data.startswith(b"\n") or b"\n\n" in data:
        return None
    return data


class BlockReader:
    """One validated pass over a log file, block by block.

    Iterating it reads the file once and yields the samples of each block that
    holds data rows (SI units, canonical columns, ``time_s`` first, as
    :class:`~zmp_analysis.io.logfile.LogData` holds them); the iteration raises
    :class:`~zmp_analysis.errors.LogFormatError` at the first problem found (see
    the module notes), the sample count and the limits after the last block.

    Parameters
    ----------
    path : path-like
        The log file.
    aliases : dict of str to str
        Column aliases, already loaded (:func:`load_aliases`).
    min_samples : int
        Fewest samples accepted [-].
    limits : PhysicalLimits, optional
        Also refuse values beyond these bounds.
    block_bytes : int
        Bytes read per block (whole lines; a longer line makes a longer block).
    size_limit : int, optional
        Bytes read at most (the size of the file when it was validated).
    progress : callable, optional
        Called with the bytes read so far after each block.
    strict : bool
        Refuse unknown columns and aliases naming no column instead of
        dropping and ignoring them (:func:`~zmp_analysis.io.rules.header_plan`).
    notice : callable, optional
        Called with the one-line notice of what the header leaves out, if any,
        once the whole file is accepted (a refused file gives its error alone).

    Attributes
    ----------
    label : str
        The file name as messages give it.
    metadata : dict of str to str
        The ``# key: value`` lines (once the header has been read).
    columns : tuple of str
        Canonical SI column names, ``time_s`` first (once the header has been read).
    source_columns : dict of str to str
        The name in the file of each canonical column (once the header has been read).
    n_samples : int
        Data rows read so far (all of them after the pass).
    bytes_read : int
        Bytes of the file read so far.
    """

    def __init__(self, path, aliases: dict[str, str] | None = None, min_samples: int = 10,
                 limits: PhysicalLimits | None = None, block_bytes: int = READ_BLOCK_BYTES,
                 size_limit: int | None = None, progress: Callable[[int], object] | None = None,
                 strict: bool = False, notice: Callable[[str], object] | None = None) -> None:
        check_reader_arguments(min_samples, limits)
        self.path = path
        self.label = os.fsdecode(path)
        self._aliases = aliases or {}
        self._min_samples = min_samples
        self._limits = limits
        self._block_bytes = int(block_bytes)
        self._size_limit = size_limit
        self._progress = progress
        self._strict = bool(strict)
        self._notice = notice
        self.metadata: dict[str, str] = {}
        self.columns: tuple[str, ...] = ()
        self.source_columns: dict[str, str] = {}
        self.n_samples = 0
        self.bytes_read = 0

    def __iter__(self) -> Iterator[pd.DataFrame]:
        check = ByteCheck(self.label)
        self._head: list[str] = []
        self._plan = None
        self._names: list[str] = []
        self._header_line = 0
        self._lines_before = 0
        self._first_line = self._prev_line = 0
        self._prev = None  # (values, cells) of the last row read
        self._gap = self._bound = None  # the first limit errors, raised after the last block
        self._times: list[np.ndarray] = []
        self._pending_notice = None
        self.n_samples = 0
        for text in text_blocks(self.path, self.label, check, self._block_bytes, self._size_limit):
            self.bytes_read = check.offset
            if self._progress is not None:
                self._progress(check.offset)
            first_line = self._lines_before + 1
            data = _plain_rows(text) if self._plan is not None else None
            frame = None
            if data is not None:
                count = data.count(b"\n") + (not data.endswith(b"\n"))
                self._lines_before += count
                frame = self._plain_block(data, count, first_line)
                if frame is None:  # the line-by-line path finds the problem and words it
                    frame = self._block(split_lines(text), first_line)
            else:
                lines = split_lines(text)
                self._lines_before += len(lines)
                frame = self._block(lines, first_line)
            if frame is not None:
                yield frame
        self.bytes_read = check.offset
        self._finish(check.nonblank)
        if self._pending_notice is not None and self._notice is not None:
            self._notice(self._pending_notice)

    def _block(self, lines: list[str], first_line: int) -> pd.DataFrame | None:
        """The samples of a block's lines (None if it has no data rows); raises at a problem."""
        if self._plan is None:
            self._head.extend(lines)
            if not any(not x.startswith("#") and x.strip() for x in lines):
                return None
            self.metadata, header_index, self._names = parse_head(self._head, self.label)
            self._header_line = header_index + 1
            self._plan, notice = header_plan(self._names, RowLocator(self.label, self._header_line),
                                             self._aliases, strict=self._strict)
            self._pending_notice = notice  # shown once the file is accepted
            self._positions = [self._names.index(source) for source, _c, _u in self._plan]
            self.columns = tuple(column_order(self._plan))
            self.source_columns = {canonical: source for source, canonical, _u in self._plan}
            lines, first_line = self._head[header_index + 1:], header_index + 2
            self._head = []
        row_lines, kept = data_lines(lines, 0, first_line)
        if not kept:
            return None
        rows = RowLocator(self.label, self._header_line, row_lines, self.n_samples)
        values = self._plain_values(kept)
        if values is not None and self._passes(values, rows):
            last_cells = dict(zip(self._names, kept[-1].split(",")))
        else:
            # The cell-by-cell path: it finds the problem and words its message.
            cells = split_cells(kept, rows, self._names)
            check_ragged(cells, self._names, rows)
            values, columns = numeric_values(cells, self._names, self._plan, rows)
            self._check(values, columns, rows)
            last_cells = {s: column[-1] for s, column in columns.items()}
        return self._accept(values, row_lines, last_cells)

    def _plain_block(self, data: bytes, count: int, first_line: int) -> pd.DataFrame | None:
        """The samples of a block of ``count`` plain rows (:func:`_plain_rows`), parsed from its
        bytes at once; None if the C reader refuses them or a check fails (the caller then reads
        the block line by line, which finds and words the problem)."""
        values = self._parse_plain(data, count)
        if values is None:
            return None
        row_lines = list(range(first_line, first_line + count))
        if not self._passes(values, RowLocator(self.label, self._header_line, row_lines, self.n_samples)):
            return None
        last = data[data.rfind(b"\n", 0, len(data) - 1) + 1:].rstrip(b"\n").decode("ascii")
        return self._accept(values, row_lines, dict(zip(self._names, last.split(","))))

    def _accept(self, values: dict[str, np.ndarray], row_lines: list[int],
                last_cells: dict[str, str]) -> pd.DataFrame:
        """Count a checked block's rows in and return its samples."""
        if not self.n_samples:
            self._first_line = row_lines[0]
        self.n_samples += len(row_lines)
        self._prev_line = row_lines[-1]
        self._prev = ({c: float(v[-1]) for c, v in values.items()}, last_cells)
        if self._limits is not None:
            self._times.append(values["time_s"])
        return samples_frame(self._plan, values)

    def _plain_values(self, kept: list[str]) -> dict[str, np.ndarray] | None:
        """SI values of rows of plain numbers only, parsed at once by pandas' C reader; else None.

        Only rows whose text holds nothing but digits, signs, points, ``e``,
        commas and line breaks are parsed this way, each row of the header's
        width; the C reader refuses every such cell ``float()`` refuses, and
        its conversion is correctly rounded like ``float()``'s, so the values
        are those of the cell-by-cell path bit for bit (a test compares them).
        Anything else (quotes, blanks, spaces, other spellings, a parse error)
        is left to that path.
        """
        data = _plain_rows("\n".join(kept))  # kept lines are not blank
        return None if data is None else self._parse_plain(data, len(kept))

    def _parse_plain(self, data: bytes, count: int) -> dict[str, np.ndarray] | None:
        """SI values of ``count`` rows of plain numbers in ``data`` by pandas' C reader; None if it
        refuses them or finds another shape."""
        try:
            frame = pd.read_csv(io.BytesIO(data), header=None, dtype=np.float64, na_filter=False, engine="c",
                                **_FLOAT_OPTIONS)
        except ValueError:  # the C reader's parse errors (ParserError is a ValueError)
            return None
        if frame.shape != (count, len(self._names)):
            return None
        return {canonical: unit.to_si(frame.iloc[:, position].to_numpy(dtype=np.float64, copy=True))
                for position, (_source, canonical, unit) in zip(self._positions, self._plan)}

    def _extended(self, values: dict[str, np.ndarray], cells: dict[str, tuple[str, ...]] | None,
                  rows: RowLocator):
        """Values, cells and rows of a block with the previous block's last row in front.

        The step across the boundary is then checked (and named) like any other.
        """
        if self._prev is None:
            return values, cells, rows
        prev_values, prev_cells = self._prev
        ext_values = {c: np.concatenate(([prev_values[c]], v)) for c, v in values.items()}
        ext_cells = None if cells is None else {s: (prev_cells[s],) + col for s, col in cells.items()}
        ext_rows = RowLocator(self.label, self._header_line, [self._prev_line] + rows.row_lines,
                              rows.first_row - 1)
        return ext_values, ext_cells, ext_rows

    def _passes(self, values: dict[str, np.ndarray], rows: RowLocator) -> bool:
        """True if a block's values pass every check and hold no limit error yet to be noted."""
        ext_values, _cells, ext_rows = self._extended(values, None, rows)
        try:
            check_values(self._plan, ext_values, ext_rows, 1)
        except LogFormatError:
            return False
        if self._limits is None:
            return True
        if self._gap is None and first_gap_error(self._plan, ext_values, ext_rows, self._limits) is not None:
            return False
        return self._bound is not None or first_bound_error(self._plan, values, rows, self._limits) is None

    def _check(self, values: dict[str, np.ndarray], cells: dict[str, tuple[str, ...]], rows: RowLocator) -> None:
        """Finite values and time order (from the previous block's last row on); note the first limit errors."""
        ext_values, ext_cells, ext_rows = self._extended(values, cells, rows)
        check_values(self._plan, ext_values, ext_rows, 1, cells=ext_cells)
        if self._limits is not None:
            if self._gap is None:
                self._gap = first_gap_error(self._plan, ext_values, ext_rows, self._limits, ext_cells)
            if self._bound is None:
                self._bound = first_bound_error(self._plan, values, rows, self._limits, cells)

    def _finish(self, nonblank: bool) -> None:
        """The checks of the whole file, after its last block."""
        if not nonblank:
            raise log_error(self.label, "empty file")
        if self._plan is None:
            parse_head(self._head, self.label)  # raises: a bad metadata line, or no header row
        n = self.n_samples
        if n == 0:
            raise RowLocator(self.label, self._header_line).error("header only, no data rows", header=True)
        if n < self._min_samples:
            span = [self._first_line] if n == 1 else [self._first_line, self._prev_line]
            raise sample_count_error(RowLocator(self.label, self._header_line, span), n, self._min_samples)
        if self._limits is None:
            return
        if n > 1:
            steps = np.diff(np.concatenate(self._times))
            error = median_step_error(self._plan, float(np.median(steps)), RowLocator(self.label), self._limits)
            if error is not None:
                raise error
        for error in (self._gap, self._bound):
            if error is not None:
                raise error


class LogStream:
    """A log file validated in one pass, then read block by block as often as needed.

    Parameters
    ----------
    path : path-like
        The log file (the format of :func:`~zmp_analysis.io.logfile.read_log`).
    aliases : mapping or path-like, optional
        Column aliases, as for ``read_log``.
    min_samples : int
        Fewest samples accepted [-].
    limits : PhysicalLimits, optional
        Also refuse values beyond these bounds, as ``read_log(..., limits=...)``.
    block_bytes : int
        Bytes read per block.
    progress : callable, optional
        Called with the fraction of the file validated (0..1).
    keep_columns : iterable of str
        Canonical columns gathered for every sample during the validation
        (those present), in :attr:`kept`; ``time_s`` always is.
    strict : bool
        Refuse unknown columns, as ``read_log(..., strict=True)``.
    notice : callable, optional
        Called once, during the validation, with the notice of the columns
        dropped and the aliases ignored; default: printed on stderr, as
        ``read_log`` does (None: not shown).

    Attributes
    ----------
    path : pathlib.Path
    metadata : dict of str to str
    columns : tuple of str
        Canonical SI column names, ``time_s`` first.
    n_samples : int
        Data rows.
    kept : DataFrame
        The ``keep_columns`` of every sample (8 bytes per sample and column);
        ``time_s`` only after :meth:`release_kept`.

    Raises
    ------
    LogFormatError
        As ``read_log`` would for the file; or if the file changes while it
        is validated.
    """

    def __init__(self, path, aliases=None, min_samples: int = 10, limits: PhysicalLimits | None = None,
                 block_bytes: int = READ_BLOCK_BYTES, progress: Callable[[float], object] | None = None,
                 keep_columns=(), strict: bool = False,
                 notice: Callable[[str], object] | None = print_notice) -> None:
        check_reader_arguments(min_samples, limits)
        self.label = os.fsdecode(path)
        self.path = Path(self.label)
        self._aliases = load_aliases(aliases, self.label)
        self._min_samples = min_samples
        self._block_bytes = int(block_bytes)
        self._strict = bool(strict)
        try:
            self._signature = self._stat()
        except OSError as exc:
            raise file_error(exc, self.label) from None
        size = self._signature[0]
        report = None if progress is None else (lambda done: progress(min(1.0, done / size) if size else 1.0))
        reader = self._reader(report, limits, notice)
        wanted = ("time_s", *keep_columns)
        parts: dict[str, list[np.ndarray]] = {}
        try:
            for frame in reader:
                for name in wanted:
                    if name in frame.columns:
                        parts.setdefault(name, []).append(frame[name].to_numpy(copy=True))
        except MemoryError:
            raise memory_error(self.label) from None
        if self._changed():
            raise log_error(self.label, "file changed while it was being read (still being written?); "
                            "analyse it when it is complete")
        self.metadata = reader.metadata
        self.columns = reader.columns
        self.n_samples = reader.n_samples
        self.kept = pd.DataFrame({name: np.concatenate(p) for name, p in parts.items()}, copy=False)

    def release_kept(self) -> None:
        """Let go of the kept columns but ``time_s`` (their memory), once nothing reads them."""
        self.kept = pd.DataFrame({"time_s": self.kept["time_s"].to_numpy(copy=True)}, copy=False)

    def _reader(self, progress=None, limits: PhysicalLimits | None = None, notice=None) -> BlockReader:
        return BlockReader(self.path, self._aliases, self._min_samples, limits, self._block_bytes,
                           size_limit=self._signature[0], progress=progress, strict=self._strict,
                           notice=notice)

    def _stat(self) -> tuple[int, int]:
        st = os.stat(self.path)
        return st.st_size, st.st_mtime_ns

    def _changed(self) -> bool:
        try:
            return self._stat() != self._signature
        except OSError:
            return True

    def _refuse_if_changed(self, rows: int | None = None) -> None:
        if self._changed() or (rows is not None and rows != self.n_samples):
            raise log_error(self.label, "file changed since it was validated (still being written?); "
                            "analyse it when it is complete")

    @property
    def name(self) -> str:
        """Path stem (as :attr:`LogData.name`)."""
        return self.path.stem

    @property
    def time_s(self) -> np.ndarray:
        """Sample times, (n,) float64 ndarray [s]."""
        return self.kept["time_s"].to_numpy()

    @property
    def duration_s(self) -> float:
        """Time from the first to the last sample [s]."""
        t = self.time_s
        return float(t[-1] - t[0])

    def __len__(self) -> int:
        return self.n_samples

    def __repr__(self) -> str:
        return (f"LogStream(name={self.name!r}, samples={self.n_samples}, "
                f"duration_s={self.duration_s:.6g}, columns={list(self.columns)})")

    def blocks(self) -> Iterator[pd.DataFrame]:
        """The samples in SI units, block by block (canonical columns, ``time_s`` first).

        The file's size and modification time are compared with those of the
        validation before the first block and again before the block that
        completes the validated row count is yielded (a reader may stop there,
        not asking for the end), and the read stops at the validated size, so
        rows appended in the meantime are refused, never analysed in part.

        Raises
        ------
        LogFormatError
            If the file changed since it was validated.
        """
        self._refuse_if_changed()
        rows = 0
        # The limits held at the validation; an unchanged file keeps them.
        frames = iter(self._reader())
        while True:
            try:
                frame = next(frames, None)
            except MemoryError:
                raise memory_error(self.label) from None
            except LogFormatError as exc:
                # Validated before: a problem now means the file was rewritten.
                raise log_error(self.label, f"file changed since it was validated ({exc})") from None
            if frame is None:
                break
            rows += len(frame)
            if rows >= self.n_samples:
                self._refuse_if_changed(rows=rows)
            yield frame
        self._refuse_if_changed(rows=rows)
