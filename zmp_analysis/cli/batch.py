"""``zmp-analyze batch``: analyse many logs and write an index."""

from __future__ import annotations

import sys

from zmp_analysis.cli.common import (
    EXIT_CODES_HELP,
    EXIT_FAILED,
    EXIT_OK,
    Parser,
    add_analysis_options,
    add_timeseries_format_option,
    analysis_options,
    check_out_dir,
    payload_option,
    positive_float,
    positive_int,
    read_options,
)

__all__ = ["build_parser", "run"]


def build_parser() -> Parser:
    """The parser of ``zmp-analyze batch``."""
    p = Parser(prog="zmp-analyze batch", description="Analyse many logs; write an index.", epilog=EXIT_CODES_HELP)
    p.add_argument("paths", nargs="+", metavar="PATH|GLOB", help="log files, directories or glob patterns")
    add_analysis_options(p)
    p.add_argument("--jobs", type=positive_int, default=1, help="worker processes (default 1)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="dask.distributed scheduler address (default: none, local worker processes)")
    p.add_argument(
        "--scheduler-timeout", type=positive_float, default=None, metavar="S",
        help="with --scheduler: seconds to wait for a dask worker, at the start and after all were lost "
             "(default 30)",
    )
    add_timeseries_format_option(p)
    p.add_argument(
        "--rerun", action="store_true",
        help="also write each log's 3D replay as a Rerun recording, <name>/replay.rrd beside its report "
             "(needs the viz extra; default: none)",
    )
    return p


def run(argv) -> int:
    """Run ``zmp-analyze batch`` on ``argv``: 1 if a log failed or (``--fail-on-flag``) was flagged, else 0."""
    args = build_parser().parse_args(argv)

    from zmp_analysis.reporting.batch import DEFAULT_SCHEDULER_TIMEOUT_S, run_batch

    check_out_dir(args.out)
    result = run_batch(
        args.paths,
        args.out,
        options=analysis_options(args),
        robot_path=args.robot,
        payload=payload_option(args),
        jobs=args.jobs,
        scheduler=args.scheduler,
        scheduler_timeout_s=args.scheduler_timeout if args.scheduler_timeout is not None else DEFAULT_SCHEDULER_TIMEOUT_S,
        progress=sys.stderr.isatty(),
        timeseries_format=args.timeseries_format,
        recording=args.rerun,
        **read_options(args),
    )
    print(result.describe())
    if result.failed:
        return EXIT_FAILED
    if args.fail_on_flag and result.flagged:
        return EXIT_FAILED
    return EXIT_OK
