"""The report's timeseries file, ``timeseries.csv`` or ``timeseries.parquet``, written block by block.

``timeseries.csv`` holds every float to nine significant digits, as
``DataFrame.to_csv(float_format="%.9g")`` would, and reads back
(``pandas.read_csv``) to the same float64 values as that file: each value is
rounded in numpy to the double nearest its nine-digit decimal
(:func:`round_9g`, exactly ``float("%.9g" % x)``) and pyarrow's CSV writer then
prints that double's shortest round-trip form, which is the nine-digit decimal
itself (trailing zeros dropped; the exponent spelled ``1e-7`` where ``%g``
writes ``1e-07``). NaN is an empty cell, booleans ``True``/``False``, lines
end in ``\\n``, the header is unquoted.

``timeseries.parquet`` holds the same columns with every float64 exactly, and
the log's metadata, the robot, the solver and the cutoff in the file's
key-value metadata (:func:`parquet_metadata`).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["TIMESERIES_FORMATS", "parquet_metadata", "round_9g", "timeseries_file", "write_timeseries",
           "write_timeseries_in_background"]

#: Formats of the timeseries file (``--timeseries-format``); the first is the default.
TIMESERIES_FORMATS = ("csv", "parquet")

#: Rows converted at once: a few MB per column, small enough for the cache-bound rounding.
_ROWS = 32768

_SPLIT = 134217729.0  # 2**27 + 1: Veltkamp's splitting constant for doubles
_K_MAX = 300  # largest decimal scale 10**k handled in numpy (values down to ~1e-292)
# 10**k as a double-double hi + lo, k = 0 .. _K_MAX: exact for k <= 22 (lo = 0), to ~2**-106 beyond.
_P10_HI = np.array([float(10**k) for k in range(_K_MAX + 1)])
_P10_LO = np.array([float(10**k - int(float(10**k))) for k in range(_K_MAX + 1)])
#: Half-width of the band around a rounding tie (in units of the 9-digit integer) where a
#: product with an inexact 10**k (error below ~1e-22) cannot decide: left to printf.
_TIE_BAND = 1e-18
_P10_FAST = 10.0 ** np.arange(-30, 31)  # 10**k at index k + 30, for the first, rounded guess
_DEC = 10.0 ** np.arange(-325, 309).astype(np.float64)  # 10**j at index j + 325 (rounded; 0 below 1e-323)


def _decimal_exponent(a: np.ndarray) -> np.ndarray:
    """floor(log10(a)) for positive finite ``a``, from the binary exponent (log10 costs 20 ns a value);
    off by one only next to a power of ten, which the callers' digit-boundary checks catch."""
    e = np.frexp(a)[1].astype(np.int64) - 1  # 2**e <= a < 2**(e + 1)
    j = (e * 0.30102999566398120).astype(np.int64) - (e < 0)  # floor(e * log10(2))
    return j + (a >= _DEC[np.clip(j + 326, 0, _DEC.size - 1)])


def timeseries_file(fmt: str = "csv") -> str:
    """File name of the timeseries in format ``fmt`` (``"csv"`` or ``"parquet"``)."""
    if fmt not in TIMESERIES_FORMATS:
        raise ValueError(f"timeseries format {fmt!r}: expected one of {', '.join(TIMESERIES_FORMATS)}")
    return f"timeseries.{fmt}"


# --- nine significant digits ---------------------------------------------------


def _product_error(a: np.ndarray, b: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``a*b - p`` exactly, for ``p = a*b`` rounded (Dekker's product, no FMA needed)."""
    c = _SPLIT * a
    ah = c - (c - a)
    al = a - ah
    c = _SPLIT * b
    bh = c - (c - b)
    bl = b - bh
    return ((ah * bh - p) + ah * bl + al * bh) + al * bl


def _round_exact(v: np.ndarray) -> np.ndarray:
    """``float("%.9g" % v)`` for positive finite ``v``, from the exact product ``v * 10**k``."""
    out = np.empty_like(v)
    k = 8 - _decimal_exponent(v)
    fits = (k >= 0) & (k <= _K_MAX)
    i = np.flatnonzero(fits)
    w, k = v[i], k[i]
    for _ in range(3):  # log10 may miss the digit count by one next to a power of ten
        ph, pl = _P10_HI[k], _P10_LO[k]
        hi = w * ph
        lo = _product_error(w, ph, hi) + w * pl  # hi + lo: the product, exact where pl == 0
        low = (hi < 1e8) | ((hi == 1e8) & (lo < 0))
        high = (hi > 1e9) | ((hi == 1e9) & (lo >= 0))
        if not (low.any() or high.any()):
            break
        k = np.clip(k + low - high, 0, _K_MAX)
    # Round hi + lo to an integer, ties to even (as printf does): compare the
    # exact fraction hi - floor(hi) - 0.5 with -lo.
    n0 = np.floor(hi)
    d = (hi - n0) - 0.5
    n = n0 + ((d > -lo) | ((d == -lo) & (np.fmod(n0, 2) == 1)))
    exact = k <= 22
    unsure = low | high | (~exact & ((np.abs(d + lo) < _TIE_BAND) | (np.abs(hi - 1e8) < 1)
                                     | (np.abs(hi - 1e9) < 1)))
    j = np.flatnonzero(exact)
    out[i[j]] = n[j] / ph[j]  # n and 10**k exact: one correctly rounded division
    j = np.flatnonzero(~exact)
    if j.size:
        y, doubt = _nearest_double(n[j], ph[j], pl[j])
        out[i[j]] = y
        unsure[j] |= doubt
    rest = np.concatenate([np.flatnonzero(~fits), i[unsure]])
    if rest.size:  # the extremes and the undecidable: rare in a timeseries, left to printf
        out[rest] = [float("%.9g" % x) for x in v[rest].tolist()]
    return out


def _nearest_double(n: np.ndarray, ph: np.ndarray, pl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The double nearest ``n / 10**k`` (``10**k = ph + pl``, not exact), and where that is in doubt.

    ``n / ph`` is within an ulp; the residual ``c * 10**k - n`` (double-double)
    against half the gap to each neighbour picks the nearest of ``c`` and them.
    """
    c = n / ph
    p = c * ph
    r = (p - n) + _product_error(c, ph, p) + c * pl  # c * 10**k - n, to ~1e-22
    down, up = np.nextafter(c, 0.0), np.nextafter(c, np.inf)
    half_down, half_up = 0.5 * (c - down) * ph, 0.5 * (up - c) * ph
    y = np.where(r > half_down, down, np.where(-r > half_up, up, c))
    doubt = ((np.abs(r - half_down) < _TIE_BAND) | (np.abs(r + half_up) < _TIE_BAND)
             | (r > 3 * half_down) | (-r > 3 * half_up))
    return y, doubt


def _round_small(v: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``float("%.9g" % v)`` for positive ``v`` below 1e-14 (``10**k`` not exact, 22 < k <= _K_MAX),
    and where that is decided.

    ``v * 10**k`` rounded is within 2e-7 of the exact product, so away from a
    tie and a digit boundary its nearest integer is ``n``; the nearest double to
    ``n / 10**k`` is then that of :func:`_round_exact`, without its exact product.
    """
    ph, pl = _P10_HI[k], _P10_LO[k]
    m = v * ph
    y, doubt = _nearest_double(np.rint(m), ph, pl)
    decided = ~doubt & (np.abs(m - np.floor(m) - 0.5) >= 1e-6) & (m >= 1e8) & (m < 1e9 - 1)
    return y, decided


def round_9g(x) -> np.ndarray:
    """Each value of ``x`` as the float64 nearest its ``%.9g`` decimal: ``float("%.9g" % v)``.

    Rounds at numpy speed: ``|v| * 10**k`` with ``10**8 <= |v| * 10**k < 10**9``,
    to the nearest integer ``n``, then ``n / 10**k``; below 1e-14, where ``10**k``
    is not exact, the nearest double to ``n / 10**k`` from the residual
    (:func:`_round_small`); where the rounded product lies near a tie or a
    digit boundary the exact product (Dekker's error-free multiplication)
    decides. NaN, infinities and signed zeros pass through.
    """
    x = np.asarray(x, dtype=np.float64)
    a = np.abs(x)
    finite = np.isfinite(a) & (a > 0)
    k = 8 - _decimal_exponent(np.where(finite, a, 1.0))
    ki = np.clip(k, -30, 30) + 30
    p = _P10_FAST[ki]
    with np.errstate(invalid="ignore", over="ignore"):
        m = a * p
        y = np.rint(m) / p
        near = np.abs(m - np.floor(m) - 0.5) < 1e-6  # the product's error is below 1e-7
    hard = finite & (near | (m < 1e8) | (m >= 1e9 - 1) | (ki < 30) | (ki > 52))
    idx = np.flatnonzero(hard)
    if idx.size:
        # Filtered signals that settle decay to far below 1e-14: many such cells in a timeseries.
        k = k[idx]
        small = np.flatnonzero((k > 22) & (k <= _K_MAX))
        rest = np.flatnonzero((k <= 22) | (k > _K_MAX))
        if small.size:
            y[idx[small]], decided = _round_small(a[idx[small]], k[small])
            rest = np.concatenate([rest, small[~decided]])
        if rest.size:
            y[idx[rest]] = _round_exact(a[idx[rest]])
    return np.where(finite, np.copysign(y, x), x)


# --- writers ---------------------------------------------------------------


def _csv_rows(names: list[str], columns: list[np.ndarray]) -> bytes:
    """CSV lines of rows given as numpy columns (float, bool or integer), printed like ``%.9g``."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.csv as pcsv

    arrays = []
    for x in columns:
        if x.dtype.kind == "f":
            arrays.append(pa.array(round_9g(x), from_pandas=True))  # NaN: null, an empty cell
        elif x.dtype.kind == "b":
            arrays.append(pc.if_else(pa.array(x), "True", "False"))
        else:
            arrays.append(pa.array(x))
    sink = pa.BufferOutputStream()
    options = pcsv.WriteOptions(include_header=False, quoting_style="none", batch_size=_ROWS)
    pcsv.write_csv(pa.Table.from_arrays(arrays, names=names), sink, options)
    return sink.getvalue().to_pybytes()


#: Threads formatting rows (numpy and pyarrow release the GIL): on a streamed log they
#: also run while the next chunk is analysed.
_THREADS = max(1, min(2, os.cpu_count() or 1))


class _Columns:
    """A block's columns as numpy arrays, taken in the thread that owns the frame (the writers
    then touch no pandas object); ``frame`` kept for column types only pandas prints."""

    def __init__(self, block: pd.DataFrame) -> None:
        self.names = [str(c) for c in block.columns]
        self.arrays = [block[c].to_numpy() for c in block.columns]
        self.plain = all(x.dtype.kind in "fbiu" for x in self.arrays)
        self.frame = None if self.plain else block
        self.rows = len(block)


class _CsvWriter:
    """``timeseries.csv`` through pyarrow's CSV writer, :data:`_ROWS` rows at a time formatted
    on :data:`_THREADS` threads and written in order (other column types through pandas)."""

    def __init__(self, fh) -> None:
        from collections import deque
        from concurrent.futures import ThreadPoolExecutor

        self._fh = fh
        self._header = True
        self._pool = ThreadPoolExecutor(_THREADS, thread_name_prefix="timeseries-csv")
        self._pending = deque()

    def _drain(self, keep: int) -> None:
        while len(self._pending) > keep:
            self._fh.write(self._pending.popleft().result())

    def write(self, block: _Columns) -> None:
        if self._header:  # written here: pyarrow before 23 quotes every column name
            self._fh.write((",".join(block.names) + "\n").encode("utf-8"))
            self._header = False
        for row in range(0, block.rows, _ROWS):
            if block.plain:
                part = [x[row:row + _ROWS] for x in block.arrays]
                self._pending.append(self._pool.submit(_csv_rows, block.names, part))
                self._drain(_THREADS)  # bounded memory: a block of text in flight per thread
            else:
                self._drain(0)
                text = block.frame.iloc[row:row + _ROWS].to_csv(index=False, header=False, float_format="%.9g",
                                                                lineterminator="\n")
                self._fh.write(text.encode("utf-8"))

    def close(self) -> None:
        try:
            self._drain(0)
        finally:
            self._pool.shutdown(wait=True, cancel_futures=True)


def parquet_metadata(analysis) -> dict[str, str]:
    """Key-value metadata of ``timeseries.parquet``: ``log``, ``solver``, ``robot``, ``cutoff_hz``
    (``"none"`` unfiltered), ``cutoff_method`` and ``metadata`` (the log's metadata lines as a JSON object)."""
    log = analysis.log
    check = getattr(analysis, "filter_check", None)
    cutoff = getattr(analysis, "cutoff_hz", None)
    return {
        "log": str(analysis.name),
        "solver": str(analysis.options.solver),
        "robot": str(getattr(analysis.robot, "name", None)),
        "cutoff_hz": "none" if cutoff is None else repr(float(cutoff)),
        "cutoff_method": str(getattr(check, "method", None)),
        "metadata": json.dumps({str(k): str(v) for k, v in dict(getattr(log, "metadata", {}) or {}).items()}),
    }


class _ParquetWriter:
    """``timeseries.parquet``: one row group per block of up to 65536 rows, floats exact."""

    def __init__(self, fh, metadata: dict[str, str]) -> None:
        self._fh = fh
        self._metadata = metadata
        self._writer = None

    def write(self, block: _Columns) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        if block.plain:
            table = pa.Table.from_arrays([pa.array(x) for x in block.arrays], names=block.names)
        else:
            table = pa.Table.from_pandas(block.frame, preserve_index=False)
        table = table.replace_schema_metadata(self._metadata)
        if self._writer is None:
            self._writer = pq.ParquetWriter(self._fh, table.schema)
        self._writer.write_table(table, row_group_size=2 * _ROWS)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()


def _write(path: Path, blocks, fmt: str, metadata: dict[str, str] | None, on_block=None) -> Path:
    """Write the blocks (DataFrames) to ``path``, flushed to disk; ``on_block(frame)`` after each."""
    with open(path, "wb") as fh:
        writer = _CsvWriter(fh) if fmt == "csv" else _ParquetWriter(fh, metadata)
        try:
            for block in blocks:
                writer.write(block if isinstance(block, _Columns) else _Columns(block))
                if on_block is not None:
                    on_block(block)
        finally:
            writer.close()
        fh.flush()
        os.fsync(fh.fileno())
    return path


def _blocks(analysis):
    return analysis.timeseries_blocks() if hasattr(analysis, "timeseries_blocks") else [analysis.timeseries]


def write_timeseries(path: Path | str, analysis, fmt: str = "csv", on_block=None) -> Path:
    """Write ``analysis``'s timeseries to ``path`` in ``fmt``, block by block, flushed to disk.

    Parameters
    ----------
    path : path
        The file (normally inside a report's temporary directory, which makes the write atomic).
    analysis : Analysis
        Held or streamed; a streamed one is computed block by block while written.
    fmt : {"csv", "parquet"}
    on_block : callable, optional
        Called with each block after it is written (the report's plot rows).
    """
    timeseries_file(fmt)  # refuses an unknown format before anything is written
    return _write(Path(path), _blocks(analysis), fmt, parquet_metadata(analysis) if fmt == "parquet" else None,
                  on_block)


def write_timeseries_in_background(path: Path | str, analysis, fmt: str = "csv"):
    """:func:`write_timeseries` of a held analysis on a thread of its own: a ``Future`` of the path.

    The columns are taken here, in the caller's thread, so the writer shares no
    pandas object with it; the caller draws the figures meanwhile and must wait
    for the result before the report is complete. A streamed analysis (computed
    while written) is written here and now.
    """
    from concurrent.futures import Future, ThreadPoolExecutor

    timeseries_file(fmt)
    metadata = parquet_metadata(analysis) if fmt == "parquet" else None
    if getattr(analysis, "streamed", False):
        done = Future()
        done.set_result(_write(Path(path), _blocks(analysis), fmt, metadata))
        return done
    blocks = [_Columns(b) for b in _blocks(analysis)]
    pool = ThreadPoolExecutor(1, thread_name_prefix="timeseries-file")
    try:
        return pool.submit(_write, Path(path), blocks, fmt, metadata)
    finally:
        pool.shutdown(wait=False)
