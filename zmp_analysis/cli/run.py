"""``zmp-analyze LOG ...``: replay logs and write one report each."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from zmp_analysis.cli.common import (
    EXIT_CODES_HELP,
    EXIT_FAILED,
    EXIT_OK,
    MAX_DEFAULT_REPLAY_JOBS,
    Parser,
    UsageError,
    add_analysis_options,
    add_timeseries_format_option,
    analysis_options,
    check_out_dir,
    exit_code_for,
    load_cli_robot,
    positive_int,
    progress_bar,
    read_options,
)
from zmp_analysis.errors import ZmpError, one_line

__all__ = ["COMMANDS", "build_parser", "run"]

COMMANDS = ("batch", "convert", "simulate", "design", "model", "paper", "preview")
"""The subcommands; any other first argument is a log of the run command."""


def build_parser() -> Parser:
    """The run command's parser (its ``--help`` is ``zmp-analyze --help``)."""
    p = Parser(
        prog="zmp-analyze",
        description="Replay logs and write ZMP reports.",
        epilog=f"other commands: zmp-analyze {{{','.join(COMMANDS)}}} --help\n{EXIT_CODES_HELP}",
    )
    p.add_argument("logs", nargs="+", metavar="LOG",
                   help="log file(s): CSV, Parquet, or a ROS bag (rosbag2 directory, .mcap, .db3, "
                        "ROS 1 .bag; with --topics)")
    from zmp_analysis import __version__

    p.add_argument("--version", action="version", version=f"zmp-analyze {__version__}",
                   help="print the installed version and exit")
    add_analysis_options(p)
    p.add_argument(
        "--chunk-samples", type=positive_int, default=None, metavar="N",
        help="analyse in chunks of N samples in bounded memory (default: automatically for a "
             "log longer than zmp_analysis.analysis.chunks.LONG_LOG_SAMPLES rows)",
    )
    p.add_argument(
        "--rerun", default=None, metavar="FILE.rrd",
        help="also write the log's 3D replay as a Rerun recording (one LOG; needs the viz extra; "
             "default: none)",
    )
    add_timeseries_format_option(p)
    return p


def _progress(bar):
    """A ``progress(fraction)`` callback advancing ``bar`` in whole percent (a no-op if None)."""
    last = [0]

    def progress(fraction):
        if bar is not None:
            step = int(fraction * 100)
            if step > last[0]:
                bar.update(step - last[0])
                last[0] = step

    return progress


def _print_result(analysis, events, report_dir) -> None:
    """The lines printed for one analysed log."""
    ts = analysis.timeseries
    print(
        f"{analysis.name}: {len(ts)} samples, zmp_y {ts['zmp_y_m'].min() * 1e3:+.1f}..{ts['zmp_y_m'].max() * 1e3:+.1f} mm, "
        f"min margin {ts['margin_m'].min() * 1e3:.1f} mm, {len(events.flags)} flag(s) -> {report_dir}"
    )
    print(f"  {events.verdict_sentence()}")
    check = getattr(analysis, "filter_check", None)
    if check is not None:
        print(f"  low-pass cutoff: {'none' if check.cutoff_hz is None else f'{check.cutoff_hz:g} Hz'} "
              f"({check.method})")
    if analysis.streamed:
        print(f"  analysed in {analysis.chunks} chunk(s) of {analysis.chunk_samples} samples")
    for flag in events.flags_by_severity():
        print(f"  {flag.kind} at {flag.time_s:.3f} s: {flag.message}")


def _check_rerun(args) -> None:
    """``--rerun FILE``: one log, a file name, rerun-sdk installed; checked before any log is read."""
    from zmp_analysis.reporting.rerun import require_rerun

    if len(args.logs) != 1:
        raise UsageError(f"zmp-analyze: --rerun FILE takes one LOG, got {len(args.logs)} "
                         f"(zmp-analyze batch --rerun writes one recording per log)")
    if args.rerun.endswith(("/", os.sep)) or Path(args.rerun).is_dir():
        raise UsageError(f"zmp-analyze: --rerun {args.rerun} names a directory; give the .rrd file to write")
    require_rerun()


def _write_recording(analysis, events, path: Path) -> Path | None:
    """Write ``--rerun``'s recording; None (with a notice) for a streamed analysis."""
    from zmp_analysis.reporting.rerun import write_recording

    if analysis.streamed:
        print(f"zmp-analyze: {analysis.name}: no Rerun recording: a log analysed in chunks holds no trajectory",
              file=sys.stderr)
        return None
    return write_recording(analysis, events, path)


def run(argv) -> int:
    """Run the command on ``argv`` (the arguments after ``zmp-analyze``); returns the exit code.

    A log that fails sets the exit code (2 bad input, 4 solver failure) and the
    next log is analysed; with ``--fail-on-flag`` a raised flag gives 1 unless a
    log failed.
    """
    args = build_parser().parse_args(argv)

    from zmp_analysis.io.files import raise_if_interrupted
    from zmp_analysis.reporting.batch import report_names
    from zmp_analysis.analysis.pipeline import analyze
    from zmp_analysis.reporting.report import write_report

    if args.rerun is not None:
        _check_rerun(args)
    options = analysis_options(args, default_replay_jobs=max(1, min(os.cpu_count() or 1, MAX_DEFAULT_REPLAY_JOBS)))
    check_out_dir(args.out)
    reading = read_options(args)
    robot = load_cli_robot(args)
    # Two logs with one stem (a/run.csv, b/run.csv) get two reports, as in a batch.
    names = report_names(args.logs)
    status = EXIT_OK
    for path, name in zip(args.logs, names):
        raise_if_interrupted()
        bar = progress_bar(Path(path).name)
        progress = _progress(bar)
        try:
            # analyze refuses a log no motion of the robot can produce (roll beyond
            # 90°, wheel rates past the drive's limit, a time column in the wrong
            # unit, a gap too long to interpolate across for the cutoff in use):
            # bad input, not a result. A long log is streamed in chunks, its
            # timeseries computed while the report writes it.
            analysis = analyze(path, robot=robot, options=options, chunk_samples=args.chunk_samples,
                               progress=progress, **reading)
            report_dir = write_report(analysis, None, args.out, name=name,
                                      timeseries_format=args.timeseries_format)
            events = analysis.events
            recording = None if args.rerun is None else _write_recording(analysis, events, Path(args.rerun))
        except (ZmpError, ValueError, OSError) as exc:
            print(f"zmp-analyze: {one_line(exc)}", file=sys.stderr)
            status = exit_code_for(exc)
            continue
        finally:
            if bar is not None:
                bar.close()
        _print_result(analysis, events, report_dir)
        if recording is not None:
            print(f"  Rerun recording -> {recording}")
        if args.fail_on_flag and events.flags and status == EXIT_OK:
            status = EXIT_FAILED
    return status
