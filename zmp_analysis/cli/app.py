"""Command-line front end: ``zmp-analyze``.

A thin argparse wrapper around the library: it parses arguments, calls
pipeline/batch/simulate/control/robot functions and maps errors to exit codes.

Exit codes: 0 success; 1 a log failed in a batch, or a flag was raised with
``--fail-on-flag``; 2 bad input or usage (one line on stderr, no traceback);
130, 143, 129 interrupted by SIGINT (Ctrl-C), SIGTERM, SIGHUP (one line on
stderr; worker processes stopped, no half-written output left).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from zmp_analysis.errors import ZmpError, one_line

__all__ = ["main"]

COMMANDS = ("batch", "simulate", "design", "model", "paper")

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


class _UsageError(Exception):
    """Bad command-line usage (exit 2)."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line and exit 2 via the caller."""

    def error(self, message):  # noqa: D401 - argparse API
        raise _UsageError(f"{self.prog}: {message}")


def _checked_number(convert, kind: str, accept, requirement: str):
    """An argparse ``type``: ``convert(text)`` that must satisfy ``accept``."""

    def parse(text: str):
        try:
            value = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {kind}, got {text!r}") from None
        if not accept(value):
            raise argparse.ArgumentTypeError(f"{requirement}, got {text!r}")
        return value

    return parse


_positive_float = _checked_number(float, "a number", lambda v: v > 0, "must be positive")
_nonnegative_float = _checked_number(float, "a number", lambda v: v >= 0, "must be >= 0")
_positive_int = _checked_number(int, "an integer", lambda v: v >= 1, "must be >= 1")


def _cutoff(text: str):
    """``--cutoff-hz``: ``auto`` or a positive number [Hz]."""
    return "auto" if text.strip().lower() == "auto" else _positive_float(text)


def _add_robot_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", default=None, help="robot description TOML (default: the bundled PR1)")


def _add_compensator_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--preset", default="default", help="controller preset: default or paper")
    p.add_argument("--kc", type=float, default=None, help="compensator gain Kc [N m s/rad]")
    p.add_argument("--w1-hz", type=float, default=None, help="compensator zero ω1/2π [Hz]")
    p.add_argument("--w2-hz", type=float, default=None, help="compensator pole ω2/2π [Hz]")


def _add_analysis_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="reports", type=Path, help="output directory (default: reports)")
    _add_robot_option(p)
    p.add_argument("--solver", default="exudyn", choices=("exudyn", "newton-euler"), help="contact-force solver")
    p.add_argument(
        "--cutoff-hz", type=_cutoff, default=None, metavar="F|auto",
        help="low-pass cutoff before differentiation [Hz], or auto (default): chosen per log by Winter's "
             "residual analysis of the roll",
    )
    p.add_argument(
        "--filtered-threshold-m", type=_nonnegative_float, default=None, metavar="X",
        help="flag filtered_content when the roll content the filter removed would move the ZMP by more "
             "than X [m] (default 0.005)",
    )
    p.add_argument(
        "--overshoot-threshold-m", type=_nonnegative_float, default=0.01, help="ZMP overshoot flag threshold [m] (default 0.01)"
    )
    p.add_argument(
        "--margin-threshold-m", type=float, default=None, help="support margin flag threshold [m] (default 0.05)"
    )
    p.add_argument("--fail-on-flag", action="store_true", help="exit 1 when any flag is raised")
    p.add_argument(
        "--replay-jobs", type=_positive_int, default=None, metavar="N",
        help="processes one log's exudyn replay is split over (default: the cores, up to "
             f"{MAX_DEFAULT_REPLAY_JOBS}, for single logs; 1 in a batch)",
    )


#: Most processes a single log's exudyn replay uses unless --replay-jobs says
#: otherwise: each part costs a model build and 140 warm-up steps, so beyond a
#: few parts a 10 s log gains little.
MAX_DEFAULT_REPLAY_JOBS = 4


def _options(args, default_replay_jobs: int = 1):
    from zmp_analysis.analysis.pipeline import AnalysisOptions

    replay_jobs = args.replay_jobs if args.replay_jobs is not None else default_replay_jobs
    kwargs = {"solver": args.solver, "overshoot_threshold_m": args.overshoot_threshold_m, "replay_jobs": replay_jobs}
    if args.cutoff_hz is not None:
        kwargs["cutoff_hz"] = args.cutoff_hz
    if args.margin_threshold_m is not None:
        kwargs["margin_threshold_m"] = args.margin_threshold_m
    if args.filtered_threshold_m is not None:
        kwargs["filtered_threshold_m"] = args.filtered_threshold_m
    return AnalysisOptions(**kwargs)


def _progress_bar(desc: str):
    """A tqdm bar on a terminal, else None."""
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=100, desc=desc, unit="%", leave=False, file=sys.stderr)


def _cmd_analyze(argv) -> int:
    p = _Parser(
        prog="zmp-analyze",
        description="Replay logs and write ZMP reports.",
        epilog="other commands: zmp-analyze {batch,simulate,design,model,paper} --help",
    )
    p.add_argument("logs", nargs="+", metavar="LOG", help="log CSV file(s)")
    _add_analysis_options(p)
    p.add_argument(
        "--chunk-samples", type=_positive_int, default=None, metavar="N",
        help="analyse in chunks of N samples in bounded memory (default: automatically for a "
             "log longer than zmp_analysis.analysis.longlog.LONG_LOG_SAMPLES rows)",
    )
    args = p.parse_args(argv)

    from zmp_analysis.analysis import longlog
    from zmp_analysis.io.files import raise_if_interrupted
    from zmp_analysis.reporting.batch import report_names
    from zmp_analysis.analysis.events import find_events
    from zmp_analysis.io.logfile import read_log
    from zmp_analysis.analysis.pipeline import analyze, physical_limits
    from zmp_analysis.reporting.report import write_report
    from zmp_analysis.model.robot import load_robot

    options = _options(args, default_replay_jobs=max(1, min(os.cpu_count() or 1, MAX_DEFAULT_REPLAY_JOBS)))
    _check_out_dir(args.out)
    robot = load_robot(args.robot)
    # Two logs with one stem (a/run.csv, b/run.csv) get two reports, as in a batch.
    names = report_names(args.logs)
    # A log no motion of the robot can produce (roll beyond 90°, wheel rates past
    # the drive's limit, a time column in the wrong unit, a gap too long to
    # interpolate across for the cutoff in use) is bad input, not a result.
    limits = physical_limits(options)
    status = EXIT_OK
    for path, name in zip(args.logs, names):
        raise_if_interrupted()
        bar = _progress_bar(Path(path).name)
        last = [0]

        def progress(fraction, bar=bar, last=last):
            if bar is not None:
                step = int(fraction * 100)
                if step > last[0]:
                    bar.update(step - last[0])
                    last[0] = step

        try:
            if args.chunk_samples is not None or longlog.is_long_log(path):
                analysis, events, report_dir = longlog.write_long_report(
                    path, args.out, robot=robot, options=options, chunk_samples=args.chunk_samples,
                    progress=progress, name=name,
                )
            else:
                log = read_log(path, limits=limits)
                analysis = analyze(log, robot=robot, options=options, progress=progress)
                events = find_events(analysis)
                report_dir = write_report(analysis, events, args.out, name=name)
        except (ZmpError, ValueError, OSError) as exc:
            print(f"zmp-analyze: {one_line(exc)}", file=sys.stderr)
            status = EXIT_USAGE
            continue
        finally:
            if bar is not None:
                bar.close()
        ts = analysis.timeseries
        print(
            f"{analysis.name}: {len(ts)} samples, zmp_y {ts['zmp_y_m'].min():+.4f}..{ts['zmp_y_m'].max():+.4f} m, "
            f"min margin {ts['margin_m'].min():.4f} m, {len(events.flags)} flag(s) -> {report_dir}"
        )
        check = getattr(analysis, "filter_check", None)
        if check is not None:
            print(f"  low-pass cutoff: {'none' if check.cutoff_hz is None else f'{check.cutoff_hz:g} Hz'} "
                  f"({check.method})")
        if isinstance(analysis, longlog.LongAnalysis):
            print(f"  analysed in {analysis.chunks} chunk(s) of {analysis.chunk_samples} samples")
        for flag in events.flags:
            print(f"  {flag.kind} at {flag.time_s:.3f} s: {flag.message}")
        if args.fail_on_flag and events.flags and status == EXIT_OK:
            status = EXIT_FAILED
    return status


def _check_out_dir(out: Path) -> None:
    """``--out`` must be a directory or not exist yet."""
    if os.path.lexists(out) and not out.is_dir():
        raise _UsageError(f"zmp-analyze: --out {out} exists and is not a directory")


def _cmd_batch(argv) -> int:
    p = _Parser(prog="zmp-analyze batch", description="Analyse many logs; write an index.")
    p.add_argument("paths", nargs="+", metavar="PATH|GLOB", help="log files, directories or glob patterns")
    _add_analysis_options(p)
    p.add_argument("--jobs", type=_positive_int, default=1, help="worker processes (default 1)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="dask.distributed scheduler address")
    p.add_argument(
        "--scheduler-timeout", type=_positive_float, default=None, metavar="S",
        help="with --scheduler: seconds to wait for a dask worker, at the start and after all were lost "
             "(default 30)",
    )
    args = p.parse_args(argv)

    from zmp_analysis.reporting.batch import DEFAULT_SCHEDULER_TIMEOUT_S, run_batch

    _check_out_dir(args.out)
    result = run_batch(
        args.paths,
        args.out,
        options=_options(args),
        robot_path=args.robot,
        jobs=args.jobs,
        scheduler=args.scheduler,
        scheduler_timeout_s=args.scheduler_timeout if args.scheduler_timeout is not None else DEFAULT_SCHEDULER_TIMEOUT_S,
        progress=sys.stderr.isatty(),
    )
    print(result.describe())
    if result.failed:
        return EXIT_FAILED
    if args.fail_on_flag and result.flagged:
        return EXIT_FAILED
    return EXIT_OK


def _cmd_simulate(argv) -> int:
    from zmp_analysis.controller import simulation as simulate

    p = _Parser(prog="zmp-analyze simulate", description="Simulate the closed loop and write a log.")
    p.add_argument("scenario", metavar="SCENARIO", help=f"one of: {', '.join(simulate.SCENARIOS)}")
    p.add_argument("--out", required=True, type=Path, metavar="LOG.csv", help="log file to write")
    _add_robot_option(p)
    p.add_argument("--controller", default="proposed", choices=("proposed", "conventional"))
    _add_compensator_options(p)
    p.add_argument(
        "--coulomb", type=float, default=None, metavar="NM",
        help="actuator Coulomb friction [N m] (friction scenario: 14.6, calibrated to paper Fig. 12; else 0)",
    )
    p.add_argument(
        "--dither", action=argparse.BooleanOptionalAction, default=None,
        help="add the dither A sin(2 pi f t) to the roll-rate reference (paper Eq. 9; default off)",
    )
    p.add_argument(
        "--dither-amplitude-rad-s", dest="dither_amplitude", type=_nonnegative_float, default=None, metavar="A",
        help="dither amplitude A [rad/s] (default 0.075, paper Eq. 9)",
    )
    p.add_argument(
        "--dither-hz", dest="dither_hz", type=_positive_float, default=None, metavar="F",
        help="dither frequency f [Hz] (default 10, paper Eq. 9)",
    )
    p.add_argument(
        "--friction-comp", action=argparse.BooleanOptionalAction, default=None,
        help="add the friction compensation of paper Eq. 10 on the measured roll rate (default off)",
    )
    p.add_argument(
        "--friction-comp-Nm", dest="friction_comp_nm", type=_nonnegative_float, default=None, metavar="T",
        help="saturation level of the compensation [N m] (default 18, paper Eq. 10)",
    )
    p.add_argument(
        "--friction-comp-band-rad-s", dest="friction_comp_band", type=_positive_float, default=None, metavar="B",
        help="roll-rate band of the compensation's linear part [rad/s] (default 0.005, paper Eq. 10)",
    )
    p.add_argument(
        "--initial-roll-rad", dest="initial_roll", type=float, default=None, metavar="X",
        help="initial roll at rest [rad] (friction scenario: 0.1, else 0)",
    )
    p.add_argument(
        "--duration", type=float, default=None, metavar="S", help="duration [s] (turning 12, friction 20, push 8)"
    )
    p.add_argument("--rate", type=float, default=None, metavar="HZ", help="log rate [Hz]")
    p.add_argument("--noise", action=argparse.BooleanOptionalAction, default=None, help="sensor noise")
    p.add_argument("--seed", type=int, default=None)
    args = p.parse_args(argv)
    return simulate.run_cli(args)


def _cmd_design(argv) -> int:
    from zmp_analysis.controller import design as control

    p = _Parser(prog="zmp-analyze design", description="Stability analysis of the roll-rate controller.")
    _add_robot_option(p)
    _add_compensator_options(p)
    p.add_argument("--out", type=Path, default=None, help="directory for the figures")
    p.add_argument("--json", action="store_true", help="print JSON")
    args = p.parse_args(argv)
    return control.run_cli(args)


def _cmd_model(argv) -> int:
    p = _Parser(prog="zmp-analyze model", description="Mass properties of the robot description.")
    _add_robot_option(p)
    p.add_argument("--json", action="store_true", help="print JSON")
    args = p.parse_args(argv)

    from zmp_analysis.errors import ModelError
    from zmp_analysis.model.robot import load_robot

    robot = load_robot(args.robot)
    if args.json:
        try:
            # allow_nan=False: a bare NaN or Infinity is not JSON; load_robot refuses
            # what would produce one, so this guards against a check that was missed
            text = json.dumps(robot.summary(), indent=2, allow_nan=False)
        except ValueError as exc:
            raise ModelError(f"{robot.path}: mass properties are not finite numbers ({exc})") from None
        print(text)
    else:
        print(robot.format_summary())
    return EXIT_OK


def _cmd_paper(argv) -> int:
    p = _Parser(
        prog="zmp-analyze paper",
        description="Reproduce the paper's Figs. 7-10, 12-15 and 18 on one page with claim tables.",
    )
    p.add_argument("--out", required=True, type=Path, metavar="DIR",
                   help="directory for paper.html, paper.json and the figures")
    _add_robot_option(p)
    p.add_argument("--solver", default="newton-euler", choices=("newton-euler", "exudyn"),
                   help="contact-force solver of the Fig. 18 analysis (default: newton-euler)")
    args = p.parse_args(argv)

    from zmp_analysis.reporting import paper

    return paper.run_cli(args)


def main(argv=None) -> int:
    """Entry point of ``zmp-analyze``; returns the exit code."""
    from zmp_analysis.io.files import interruptible

    argv = list(sys.argv[1:] if argv is None else argv)
    handlers = {"batch": _cmd_batch, "simulate": _cmd_simulate, "design": _cmd_design, "model": _cmd_model,
                "paper": _cmd_paper}
    try:
        # SIGTERM and SIGHUP unwind like Ctrl-C: every cleanup on the way runs.
        with interruptible():
            if argv and argv[0] in handlers:
                return handlers[argv[0]](argv[1:])
            if not argv:
                raise _UsageError(
                    "zmp-analyze: give a LOG file, or one of the commands: " + ", ".join(COMMANDS) + " (see --help)"
                )
            return _cmd_analyze(argv)
    except _UsageError as exc:
        print(one_line(exc), file=sys.stderr)
        return EXIT_USAGE
    except (ZmpError, ValueError, OSError) as exc:
        print(f"zmp-analyze: {one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt as exc:
        import signal

        signum = getattr(exc, "signum", signal.SIGINT)
        print(f"zmp-analyze: interrupted ({signal.Signals(signum).name})", file=sys.stderr)
        return 128 + signum


if __name__ == "__main__":
    sys.exit(main())
