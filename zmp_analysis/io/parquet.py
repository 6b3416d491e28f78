"""Parquet logs: the same columns, units and checks as a CSV log, in a Parquet file (pyarrow).

A Parquet log holds one numeric column per log column, named as in a CSV
header (``time_s``, ``roll_deg``, ...; unit variants converted to SI on read,
unknown suffixes dropped with a notice or refused with ``strict``, aliases
applied first), and the log's metadata as the file's key-value metadata, in
order. Keys the Parquet writers keep for themselves (``pandas``, ``ARROW:*``)
are not metadata of the log. A null cell is refused like an empty CSV cell;
every other rule is the CSV's (:mod:`zmp_analysis.io.rules`), with rows given
as ``index <i>`` (0-based).

:func:`write_parquet_log` writes SI columns (``time_s`` first) as float64, so
reading the file back returns the samples bit for bit and the metadata in the
same order.
"""

from __future__ import annotations

import io
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from zmp_analysis.io.csvtext import checked_metadata
from zmp_analysis.io.files import write_atomic
from zmp_analysis.io.formats import PARQUET_SUFFIXES, is_parquet
from zmp_analysis.io.logfile import LogData, writable
from zmp_analysis.io.rawfile import open_log_file
from zmp_analysis.io.rules import (
    RowLocator,
    check_limits,
    check_reader_arguments,
    check_values,
    header_plan,
    load_aliases,
    log_error,
    print_notice,
    samples_frame,
)
from zmp_analysis.io.units import PhysicalLimits

__all__ = ["PARQUET_SUFFIXES", "is_parquet", "read_parquet_log", "write_parquet_log"]

# Key-value metadata that Parquet writers store for themselves, not the log's.
_OWN_KEYS = ("pandas",)
_OWN_PREFIXES = ("ARROW:", "org.apache.spark.")


def _pyarrow(label: str):
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise log_error(label, "reading or writing a Parquet log needs pyarrow: "
                               "pip install 'zmp_analysis[parquet]'") from None
    return pa, pq


def _metadata(schema, label: str) -> dict[str, str]:
    raw = schema.metadata or {}
    meta = {}
    for key, value in raw.items():
        try:
            key_text, value_text = key.decode("utf-8"), value.decode("utf-8")
        except UnicodeDecodeError:
            raise log_error(label, f"metadata key {key[:60]!r}: not UTF-8") from None
        if key_text in _OWN_KEYS or key_text.startswith(_OWN_PREFIXES):
            continue
        meta[key_text] = value_text
    return checked_metadata(meta, label)


def read_parquet_log(path: str | os.PathLike, aliases: Mapping[str, str] | str | os.PathLike | None = None,
                     min_samples: int = 10, limits: PhysicalLimits | None = None, *,
                     strict: bool = False) -> LogData:
    """Read and validate a Parquet log (the arguments are :func:`~zmp_analysis.io.logfile.read_log`'s).

    Raises
    ------
    LogFormatError
        One line naming the file, the row (``index <i>``), the column and the
        problem: not a regular file, not Parquet or truncated, a bad header (as a
        CSV's), a column that is not numbers, a null, NaN or inf value, time not
        strictly increasing, too few samples, metadata a CSV could not hold; with
        ``limits`` a value beyond them.
    """
    check_reader_arguments(min_samples, limits)
    label = os.fsdecode(path)
    alias_map = load_aliases(aliases, label)
    pa, pq = _pyarrow(label)
    rows = RowLocator(label)
    with open_log_file(label, label) as fh:
        try:
            table = pq.read_table(fh)
        except (pa.ArrowException, OSError, ValueError) as exc:
            raise log_error(label, f"not a Parquet file, or truncated or corrupt ({' '.join(str(exc).split())})") from None
    plan, notice = header_plan([str(n) for n in table.column_names], rows, alias_map, strict=strict)
    if notice:
        print_notice(notice)
    if table.num_rows == 0:
        raise log_error(label, "header only, no data rows")
    values = {}
    for source, canonical, unit in plan:
        column = table.column(source)
        kind = column.type
        if not (pa.types.is_floating(kind) or pa.types.is_integer(kind) or pa.types.is_boolean(kind)):
            raise rows.error(f"not a column of numbers (Parquet type {kind})", column=source)
        if column.null_count:
            first = int(np.flatnonzero(column.is_null().to_numpy(zero_copy_only=False))[0])
            raise rows.error("null (missing) value", row=first, column=source)
        raw = column.to_numpy().astype(np.float64, copy=True)
        values[canonical] = unit.to_si(raw)
    check_values(plan, values, rows, min_samples)
    if limits is not None:
        check_limits(plan, values, rows, limits)
    metadata = _metadata(table.schema, label)
    sources = {canonical: source for source, canonical, _u in plan}
    return LogData(samples_frame(plan, values), metadata, Path(label), sources)


def write_parquet_log(log: LogData, path: str | os.PathLike) -> Path:
    """Write a log as Parquet, atomically, so that reading it back returns it bit for bit.

    Parameters and errors are :func:`~zmp_analysis.io.logfile.write_log`'s: SI
    column names, finite values, strictly increasing time, metadata a CSV could
    hold (it goes into the file's key-value metadata, in order).
    """
    target = Path(path)
    label = str(target)
    order, values, metadata = writable(log, label)
    pa, pq = _pyarrow(label)
    table = pa.table({c: pa.array(values[c], type=pa.float64()) for c in order})
    table = table.replace_schema_metadata({k.encode("utf-8"): v.encode("utf-8") for k, v in metadata.items()})
    buffer = io.BytesIO()
    pq.write_table(table, buffer)
    return write_atomic(target, buffer.getvalue())
