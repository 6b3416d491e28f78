"""``zmp-analyze convert IN --out LOG.csv|LOG.parquet``: a bag, CSV or Parquet log as CSV or Parquet."""

from __future__ import annotations

import os
from pathlib import Path

from zmp_analysis.cli.common import EXIT_CODES_HELP, EXIT_OK, Parser, UsageError

__all__ = ["build_parser", "run"]

_OUT_SUFFIXES = (".csv", ".parquet", ".pq")


def build_parser() -> Parser:
    """The parser of ``zmp-analyze convert``."""
    p = Parser(
        prog="zmp-analyze convert",
        description="Convert a log: a ROS bag (with --topics), CSV or Parquet in; CSV or Parquet out "
                    "(by the suffix of --out). The output reads back through read_log exactly.",
        epilog=EXIT_CODES_HELP,
    )
    p.add_argument("source", metavar="IN",
                   help="log: CSV, Parquet, or a ROS bag (rosbag2 directory, .mcap, .db3, ROS 1 .bag)")
    p.add_argument("--out", required=True, metavar="LOG.csv|LOG.parquet",
                   help="output log; its suffix (.csv, .parquet or .pq) chooses the format")
    p.add_argument("--topics", default=None, metavar="TOML",
                   help="topic map of a bag (docs/log_format.md; needed for a bag)")
    p.add_argument("--aliases", default=None, metavar="TOML",
                   help="column aliases of a CSV or Parquet input: a TOML file with a table [aliases]")
    p.add_argument("--strict", action="store_true",
                   help="refuse an input column of no known unit suffix, or an alias naming no column "
                        "(default: dropped and ignored, with a notice on stderr)")
    return p


def run(argv) -> int:
    """Run ``zmp-analyze convert`` on ``argv``; 0 on success (errors exit 2 through the caller)."""
    args = build_parser().parse_args(argv)

    from zmp_analysis.cli.common import read_options
    from zmp_analysis.io import read_log, write_log

    out = args.out
    if os.path.isdir(out) or out.endswith(("/", os.sep)):
        raise UsageError(f"zmp-analyze convert: --out {out} is a directory, not a log file")
    if Path(out).suffix.lower() not in _OUT_SUFFIXES:
        raise UsageError(f"zmp-analyze convert: --out {out}: give a file ending in .csv, .parquet or .pq")
    log = read_log(args.source, **read_options(args))
    written = write_log(log, out)
    print(f"{args.source} -> {written}: {len(log)} samples, {log.duration_s:.6g} s, "
          f"columns {', '.join(log.samples.columns)}")
    return EXIT_OK
