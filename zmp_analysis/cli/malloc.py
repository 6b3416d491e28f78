"""Freed large arrays given back to the system at once (glibc), for the command line's long runs.

glibc serves an allocation above its mmap threshold by a mapping of its own and
unmaps it when it is freed, but it raises the threshold to the size of every
such block freed (up to 32 MiB). After the first few chunks of a long log, its
arrays then come from the heap, whose freed pages mostly stay with the process:
the resident memory grows well past what the live arrays need. A fixed
threshold keeps it near them. The library itself changes nothing of the
process it is imported into; only :func:`zmp_analysis.cli.main` calls this.
"""

from __future__ import annotations

import ctypes
import sys

__all__ = ["MMAP_THRESHOLD_BYTES", "fix_mmap_threshold"]

#: Allocations from this size up get a mapping of their own [bytes]: the arrays of
#: a long log's chunks (half a MiB a column) and everything larger.
MMAP_THRESHOLD_BYTES = 1 << 20

_M_MMAP_THRESHOLD = -3  # glibc's <malloc.h>


def fix_mmap_threshold() -> bool:
    """Set glibc's mmap threshold to :data:`MMAP_THRESHOLD_BYTES` (fixed); True if it was set.

    Elsewhere (no glibc, another system) nothing is done and False returned.
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    return mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES) == 1
