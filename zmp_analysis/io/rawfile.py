"""A log file's bytes: opened safely, read in blocks of whole lines, checked as they come.

:func:`open_log_file` refuses what is not a regular file (a device, a pipe)
before anything is read; :class:`ByteCheck` refuses the first NUL byte, byte
that is not UTF-8 or line longer than :data:`MAX_LINE_BYTES`, whatever the
block size; :func:`text_blocks` yields the text in runs of whole lines,
:data:`SNIFF_BYTES` first, then :data:`READ_BLOCK_BYTES` at a time. What the
lines mean is :mod:`zmp_analysis.io.blocks`'s concern.
"""

from __future__ import annotations

import codecs
import os
import stat
from collections.abc import Iterator

from zmp_analysis.errors import LogFormatError
from zmp_analysis.io.rules import log_error

__all__ = [
    "SNIFF_BYTES",
    "MAX_LINE_BYTES",
    "READ_BLOCK_BYTES",
    "file_error",
    "open_log_file",
    "memory_error",
    "ByteCheck",
    "text_blocks",
]

#: Bytes read first, before the rest of a file [B]. A NUL byte, a byte that is not
#: UTF-8 or a line longer than :data:`MAX_LINE_BYTES` refuses a file
#: as soon as the block holding it is read; this first block is small so that
#: an image, an archive or a disk dump is refused after 64 kB, whatever its size.
SNIFF_BYTES = 64 * 1024

#: Longest line of a log [B], without its line break. A data row of the eight
#: canonical columns written with repr() is at most ~200 bytes and a metadata line
#: at most :data:`~zmp_analysis.io.csvtext.MAX_METADATA_CHARS` characters (4 bytes each in UTF-8, 16 kB),
#: so 1 MiB is over 60 times the longest legitimate line. A file without a line
#: break in 1 MiB is not a CSV log (a binary blob, one huge pasted value), and
#: refusing it there keeps the memory of a read bounded by the file's lines,
#: not by one line of unbounded length.
MAX_LINE_BYTES = 2**20



#: Bytes read per block after the first :data:`SNIFF_BYTES` [B]: a block's text
#: and cells are the reader's working set, a small multiple of this.
READ_BLOCK_BYTES = 4 * 2**20


def file_error(exc: OSError, label: str) -> LogFormatError:
    """The one-line error for a log file that cannot be opened or read."""
    if isinstance(exc, FileNotFoundError):
        return log_error(label, "file not found")
    if isinstance(exc, IsADirectoryError):
        return log_error(label, "is a directory, not a log file")
    return log_error(label, f"cannot read file: {exc.strerror or exc}")


_FILE_KINDS = ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
               (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"))


_O_NONBLOCK = getattr(os, "O_NONBLOCK", 0)  # POSIX; Windows has no FIFOs to open


def _nonblocking(path, flags):
    # Opening a FIFO without O_NONBLOCK waits for a writer, possibly for ever.
    return os.open(path, flags | _O_NONBLOCK)


def open_log_file(path, label: str):
    """The log file opened for binary reading; one-line error unless it is a regular file.

    A device or a pipe is refused before anything is read: ``/dev/zero`` has no
    end, a pipe can be read only once (a long log is read twice) and a FIFO
    without a writer would block.
    """
    try:
        fh = open(path, "rb", opener=_nonblocking)
    except (FileNotFoundError, IsADirectoryError) as exc:
        raise file_error(exc, label) from None
    except OSError as exc:
        raise file_error(exc, label) from exc
    try:
        mode = os.fstat(fh.fileno()).st_mode
        if not stat.S_ISREG(mode):
            kind = next((name for test, name in _FILE_KINDS if test(mode)), "not a plain file")
            raise log_error(label, f"not a regular file ({kind}), not a log file: save the log "
                         "to a file first")
        if _O_NONBLOCK:
            os.set_blocking(fh.fileno(), True)
    except BaseException:
        fh.close()
        raise
    return fh


class ByteCheck:
    """Bytes of a file, fed in order, checked for what cannot be in a log.

    Refuses the first of: a NUL byte, a byte that is not UTF-8, a line longer
    than :data:`MAX_LINE_BYTES` (line breaks LF, CR). The first offending byte
    of the file is reported whatever the blocks it is fed in, whatever the
    block size. :meth:`feed` returns the block's text (UTF-8, a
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
            errors.append((long_at, log_error(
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




def _nul_error(data: bytes, label: str, offset: int = 0, line: int = 1) -> LogFormatError | None:
    """The error for the first NUL byte of ``data`` (a binary file), or None.

    ``offset`` and ``line`` are the byte offset and the 1-based line of ``data[0]``
    in the file (lines counted by ``\\n``).
    """
    nul = data.find(b"\x00")
    if nul < 0:
        return None
    return log_error(label, f"binary file (NUL byte at byte offset {offset + nul}), not a CSV log",
                  line=line + data.count(b"\n", 0, nul))



def _bad_byte_error(label: str, byte: int, offset: int, line: int) -> LogFormatError:
    """The error for a byte that is not UTF-8 at file ``offset``, on ``line``."""
    return log_error(label, f"binary or non-UTF-8 file: invalid byte 0x{byte:02x} "
                  f"at byte offset {offset}", line=line)



def memory_error(label: str, hint: str = "") -> LogFormatError:
    """The one-line error for a log too large for the memory left (``hint``: what to do)."""
    try:
        size = f" ({os.path.getsize(label) / 1e6:.0f} MB)"
    except OSError:
        size = ""
    return log_error(label, f"not enough memory to read the log{size}{hint}")


def text_blocks(path, label: str, check: ByteCheck, block_bytes: int = READ_BLOCK_BYTES,
                limit: int | None = None) -> Iterator[str]:
    """The text of a log file in runs of whole lines (the last one may lack its line break).

    The file is opened with :func:`open_log_file` (a device or a pipe is
    refused) and every byte is fed to ``check`` as it is read, so a file that
    is no log is refused at the block that shows it; the first read is
    :data:`SNIFF_BYTES` at most, and the unfinished line carried between reads
    stays below :data:`MAX_LINE_BYTES`. ``limit``: bytes read at most.
    """
    with open_log_file(path, label) as fh:
        rest = ""
        size = min(block_bytes, SNIFF_BYTES)
        remaining = limit
        while True:
            want = size if remaining is None else min(size, remaining)
            try:
                data = fh.read(want) if want > 0 else b""
            except OSError as exc:
                raise file_error(exc, label) from exc
            size = block_bytes
            if remaining is not None:
                remaining -= len(data)
            text = check.feed(data, final=not data)
            if not data:
                rest += text
                if rest:
                    yield rest
                return
            buf = rest + text
            cut = buf.rfind("\n")
            if cut < 0:
                # A bare CR ends a line too, unless it is the text's last character
                # (an LF may follow in the next read).
                cut = buf.rfind("\r", 0, len(buf) - 1)
            if cut < 0:
                rest = buf
                continue
            yield buf[: cut + 1]
            rest = buf[cut + 1:]
