"""The text of a log: metadata lines, the header, CSV cells and numbers.

A log is a CSV file: optional leading metadata lines ``# key: value``, one header
row, then one row per sample; every cell of a data row is a plain number. These
functions turn lines of text into metadata, column names and SI values, and
refuse what breaks the format with the one-line messages of
:mod:`zmp_analysis.io.rules`. Each works on any run of whole lines, so a file can
be read in blocks (:mod:`zmp_analysis.io.blocks`).
"""

from __future__ import annotations

import csv
import re
from collections.abc import Mapping

import numpy as np

from zmp_analysis.io.rules import ColumnPlan, RowLocator, log_error

__all__ = [
    "MAX_METADATA_CHARS",
    "LINE_BREAK_RE",
    "split_lines",
    "parse_head",
    "too_long_metadata",
    "checked_metadata",
    "data_lines",
    "csv_fields",
    "csv_problem",
    "split_cells",
    "check_ragged",
    "numeric_values",
    "strict_float",
    "first_non_numeric",
]

#: Longest metadata key or value [characters]. Metadata is provenance (robot,
#: scenario, operator, a note of a few sentences: tens to hundreds of
#: characters); every value is copied into the report page and summary.json.
#: A longer value is a pasted file or a corrupt line and is refused rather than
#: cut, like any other bad input: a cut value would read as if complete.
MAX_METADATA_CHARS = 4096

#: Line breaks of a log: CR LF, CR or LF (as ``str.splitlines`` would, but only these).
LINE_BREAK_RE = re.compile(r"\r\n|\r|\n")


def split_lines(text: str) -> list[str]:
    """Lines of a run of whole lines (CR LF, CR or LF), without the final break's empty tail."""
    lines = text.split("\n") if "\r" not in text else LINE_BREAK_RE.split(text)
    if text.endswith(("\n", "\r")):
        lines.pop()
    return lines


def parse_head(lines: list[str], label: str) -> tuple[dict[str, str], int, list[str]]:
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
                raise log_error(label, f"metadata line must look like '# key: value', got {line!r}",
                             line=index + 1)
            value = value.strip()
            too_long = too_long_metadata(key, value)
            if too_long:
                raise log_error(label, too_long, line=index + 1)
            if key in metadata:
                raise log_error(label, f"duplicate metadata key {key!r} (first on line "
                             f"{metadata_line[key]})", line=index + 1)
            metadata[key] = value
            metadata_line[key] = index + 1
        elif line.strip():
            header_index = index
            break
    if header_index is None:
        raise log_error(label, "no header row and no data (only metadata lines)")
    header_line = header_index + 1
    try:
        header = csv_fields(lines[header_index])
    except csv.Error as exc:
        raise log_error(label, f"malformed CSV header: {csv_problem(exc)}", line=header_line,
                     where="header") from None
    return metadata, header_index, [name.strip() for name in header]


def too_long_metadata(key: str, value: str) -> str | None:
    """The problem of a metadata key or value over :data:`MAX_METADATA_CHARS`, or None."""
    if len(key) > MAX_METADATA_CHARS:
        return (f"metadata key of {len(key)} characters ({key[:40]!r}...), longer than the "
                f"{MAX_METADATA_CHARS} allowed")
    if len(value) > MAX_METADATA_CHARS:
        return (f"metadata {key!r}: value of {len(value)} characters, longer than the "
                f"{MAX_METADATA_CHARS} allowed (a pasted file or a corrupt line?)")
    return None


def data_lines(lines: list[str], start: int, first_line: int | None = None
                ) -> tuple[list[int], list[str]]:
    """The non-blank lines of ``lines[start:]`` and their 1-based file line numbers.

    ``first_line`` is the file line of ``lines[start]`` (default ``start + 1``).
    """
    number0 = start + 1 if first_line is None else first_line
    tail = lines[start:]
    if all(tail) and not any(map(str.isspace, tail)):  # no blank line: the loop below in C
        return list(range(number0, number0 + len(tail))), tail
    row_lines = []
    kept = []
    for number, line in enumerate(tail, number0):
        if line and not line.isspace():
            row_lines.append(number)
            kept.append(line)
    return row_lines, kept


def csv_fields(line: str) -> list[str]:
    """Fields of one line of CSV; raises csv.Error on an unclosed or misplaced quote.

    A record is one line: every cell of a log is a number, so a quoted field that
    runs on over a line break is a stray quote, not data (reading on would merge
    the rest of the file into one record and report it at its last line).
    """
    return next(csv.reader([line], strict=True))


def csv_problem(exc: csv.Error) -> str:
    """The problem a csv.Error stands for, in words."""
    text = str(exc)
    if "unexpected end of data" in text:
        return "unclosed quote (a field opened with '\"' does not close on this line)"
    if "expected after" in text:
        return f"text after the closing quote of a field ({text})"
    return text


def split_cells(kept: list[str], rows: RowLocator, names: list[str] | None = None
                 ) -> list[list[str]]:
    """Cells of each data line (CSV quoting honoured when the lines hold quotes).

    Each line is one row (see :func:`csv_fields`); a quote that does not close
    on its line is refused there, naming the column it opened in (from ``names``).
    """
    if not any('"' in line for line in kept):
        return [line.split(",") for line in kept]
    cells_by_row = []
    for k, line in enumerate(kept):
        try:
            cells_by_row.append(csv_fields(line))
        except csv.Error as exc:
            column = None
            if "unexpected end of data" in str(exc) and names:
                # Read leniently, the unclosed field is the last one of the line.
                position = len(next(csv.reader([line]))) - 1
                column = names[position] if position < len(names) else None
            raise rows.error(f"malformed CSV: {csv_problem(exc)}", row=k,
                             column=column) from None
    return cells_by_row


def _is_comment(cells: list[str]) -> bool:
    """True if a row is a comment line (its first cell starts with ``#``)."""
    return bool(cells) and cells[0].lstrip().startswith("#")


def check_ragged(cells_by_row: list[list[str]], names: list[str], rows: RowLocator) -> None:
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


def numeric_values(cells_by_row: list[list[str]], names: list[str],
                    plan: ColumnPlan, rows: RowLocator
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
        bad = None if strict_ok else first_non_numeric(column)
        if bad is None:
            try:
                raw = np.fromiter(map(float, column), dtype=np.float64, count=len(column))
            except ValueError:
                bad = first_non_numeric(column)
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



def checked_metadata(metadata: Mapping, label: str) -> dict[str, str]:
    """Metadata as str -> str that survives a write/read round trip unchanged."""
    result = {}
    for key, value in metadata.items():
        if not isinstance(key, str) or not key or key != key.strip() or ":" in key:
            raise log_error(label, f"metadata key {key!r} must be a non-empty string without "
                         "':' or surrounding whitespace")
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = str(value)
        elif not isinstance(value, str):
            raise log_error(label, f"metadata {key!r} must be a string, got {type(value).__name__}")
        for text in (key, value):
            if "\n" in text or "\r" in text or "\x00" in text:
                raise log_error(label, f"metadata {key!r} contains a line break or NUL")
            try:
                text.encode("utf-8")
            except UnicodeEncodeError:
                raise log_error(label, f"metadata {key!r} is not encodable as UTF-8") from None
        if value != value.strip():
            raise log_error(label, f"metadata {key!r} value must not start or end with whitespace")
        too_long = too_long_metadata(key, value)
        if too_long:
            raise log_error(label, too_long)
        result[key] = value
    return result



def strict_float(cell: str) -> bool:
    """True if ``cell`` is a plain ASCII number (no digit-group underscores)."""
    if not cell.isascii() or "_" in cell:
        return False
    try:
        float(cell)
    except ValueError:
        return False
    return True


def first_non_numeric(column) -> int | None:
    """Index of the first cell that is not a plain number, or None."""
    return next((k for k, c in enumerate(column) if not strict_float(c)), None)

