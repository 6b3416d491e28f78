"""Which reader a log path goes to: CSV, Parquet or a ROS bag (by its name, not its bytes).

A path names a bag if it ends in one of :data:`BAG_SUFFIXES` or is a rosbag2
directory (one holding ``metadata.yaml``), a Parquet log if it ends in one of
:data:`PARQUET_SUFFIXES`; anything else is read as CSV, whose reader refuses a
binary file or a directory with its own one-line error.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["BAG_SUFFIXES", "PARQUET_SUFFIXES", "LOG_SUFFIXES", "is_bag", "is_parquet", "log_format",
           "is_log_path"]

#: File suffixes read as bags: rosbag2 storage files (MCAP, SQLite3) and ROS 1 bags.
BAG_SUFFIXES = (".mcap", ".db3", ".bag")

#: File suffixes read and written as Parquet logs.
PARQUET_SUFFIXES = (".parquet", ".pq")

#: Every file suffix of a log: CSV, Parquet, bags.
LOG_SUFFIXES = (".csv", *PARQUET_SUFFIXES, *BAG_SUFFIXES)


def is_bag(path) -> bool:
    """True if ``path`` names a bag file or a rosbag2 directory."""
    p = Path(os.fsdecode(path))
    if p.suffix.lower() in BAG_SUFFIXES:
        return True
    return p.is_dir() and (p / "metadata.yaml").is_file()


def is_parquet(path) -> bool:
    """True if ``path`` ends in one of :data:`PARQUET_SUFFIXES`."""
    return Path(os.fsdecode(path)).suffix.lower() in PARQUET_SUFFIXES


def log_format(path) -> str:
    """``"bag"``, ``"parquet"`` or ``"csv"``: the reader ``path`` goes to."""
    if is_bag(path):
        return "bag"
    if is_parquet(path):
        return "parquet"
    return "csv"


def is_log_path(path) -> bool:
    """True if a directory listing should take ``path`` as a log: a regular file with a
    suffix of :data:`LOG_SUFFIXES`, or a rosbag2 directory."""
    p = Path(os.fsdecode(path))
    if p.is_dir():
        return is_bag(p)
    return p.is_file() and p.suffix.lower() in LOG_SUFFIXES
