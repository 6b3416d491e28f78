"""What every ``zmp-analyze`` subcommand shares: exit codes, the one-line-error
parser, argument types and the option groups used by more than one command."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from zmp_analysis.errors import SolverError

__all__ = [
    "EXIT_OK",
    "EXIT_FAILED",
    "EXIT_USAGE",
    "EXIT_SOLVER",
    "EXIT_CODES_HELP",
    "MAX_DEFAULT_REPLAY_JOBS",
    "UsageError",
    "Parser",
    "exit_code_for",
    "checked_number",
    "positive_float",
    "nonnegative_float",
    "positive_int",
    "cutoff",
    "add_robot_option",
    "payload_option",
    "load_cli_robot",
    "add_compensator_options",
    "add_analysis_options",
    "analysis_options",
    "read_options",
    "check_out_dir",
    "progress_bar",
]

#: Success.
EXIT_OK = 0
#: A log failed in a batch, or a flag was raised with ``--fail-on-flag``
#: (``design``: the loop is unstable with ``--fail-if-unstable``).
EXIT_FAILED = 1
#: Bad input or usage: one line on stderr, no traceback.
EXIT_USAGE = 2
#: The multibody solver failed on input that was accepted (a
#: :class:`~zmp_analysis.errors.SolverError`): not the user's input, so not 2.
EXIT_SOLVER = 4

EXIT_CODES_HELP = """exit codes:
  0              success
  1              a log failed in a batch, or a flag was raised with --fail-on-flag
  2              bad input or usage (one line on stderr)
  4              the solver failed on accepted input (one line on stderr)
  130, 143, 129  interrupted by SIGINT, SIGTERM, SIGHUP"""
"""The exit codes as the ``--help`` epilog lists them."""

#: Most processes a single log's exudyn replay uses unless --replay-jobs says
#: otherwise: each part costs a model build and 140 warm-up steps, so beyond a
#: few parts a 10 s log gains little.
MAX_DEFAULT_REPLAY_JOBS = 4


class UsageError(Exception):
    """Bad command-line usage (exit 2)."""


class Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line and exit 2 via the caller.

    The epilog is printed as written (it holds the exit-code table).
    """

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", argparse.RawDescriptionHelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message):  # noqa: D401 - argparse API
        raise UsageError(f"{self.prog}: {message}")


def exit_code_for(exc: BaseException) -> int:
    """The exit code of an error that stopped a command: 4 for a solver failure, else 2."""
    return EXIT_SOLVER if isinstance(exc, SolverError) else EXIT_USAGE


def checked_number(convert, kind: str, accept, requirement: str):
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


positive_float = checked_number(float, "a number", lambda v: v > 0, "must be positive")
nonnegative_float = checked_number(float, "a number", lambda v: v >= 0, "must be >= 0")
positive_int = checked_number(int, "an integer", lambda v: v >= 1, "must be >= 1")


def cutoff(text: str):
    """``--cutoff-hz``: ``auto`` or a positive number [Hz]."""
    return "auto" if text.strip().lower() == "auto" else positive_float(text)


def add_robot_option(p: argparse.ArgumentParser, payload: bool = True) -> None:
    """``--robot TOML`` and (``payload``) a payload added to it: ``--payload-kg``,
    ``--payload-com-m``, ``--payload-inertia-kgm2`` (read by :func:`load_cli_robot`)."""
    p.add_argument("--robot", default=None, help="robot description TOML (default: the bundled PR1)")
    if not payload:
        return
    p.add_argument(
        "--payload-kg", type=positive_float, default=None, metavar="M",
        help="add a point mass of M kg to the upper body (needs --payload-com-m; default: none)",
    )
    p.add_argument(
        "--payload-com-m", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
        help="the payload's centre of mass, robot frame at nominal stance [m]",
    )
    p.add_argument(
        "--payload-inertia-kgm2", type=float, nargs=6, default=None,
        metavar=("JXX", "JYY", "JZZ", "JYZ", "JXZ", "JXY"),
        help="the payload's inertia about its centre of mass [kg m^2] (default: 0, a point mass)",
    )


def payload_option(args) -> dict | None:
    """The keyword arguments of :meth:`~zmp_analysis.model.Robot.with_payload` the payload
    options give, or None without ``--payload-kg``."""
    if args.payload_kg is None:
        if args.payload_com_m is not None or args.payload_inertia_kgm2 is not None:
            raise UsageError("zmp-analyze: --payload-com-m and --payload-inertia-kgm2 need --payload-kg")
        return None
    if args.payload_com_m is None:
        raise UsageError("zmp-analyze: --payload-kg needs --payload-com-m X Y Z (its centre of mass [m])")
    return {"mass_kg": args.payload_kg, "com_m": list(args.payload_com_m),
            "inertia_kgm2": None if args.payload_inertia_kgm2 is None else list(args.payload_inertia_kgm2)}


def load_cli_robot(args):
    """The robot of ``--robot`` with the payload of the payload options added (a ModelError if bad)."""
    from zmp_analysis.model import load_robot

    payload = payload_option(args)
    robot = load_robot(args.robot)
    return robot if payload is None else robot.with_payload(**payload)


def add_compensator_options(p: argparse.ArgumentParser) -> None:
    """``--preset``, ``--kc``, ``--w1-hz``, ``--w2-hz``: the roll-rate compensator."""
    from zmp_analysis.controller.parameters import PRESETS

    d = PRESETS["default"]
    p.add_argument(
        "--preset", default="default", choices=tuple(PRESETS),
        help=f"compensator preset whose values fill the unset --kc, --w1-hz, --w2-hz (default: default, "
             f"Kc {d.kc_Nm_s_rad:g}, {d.w1_hz:g} Hz, {d.w2_hz:g} Hz; paper: the printed Kc "
             f"{PRESETS['paper'].kc_Nm_s_rad:g}, unstable)",
    )
    p.add_argument("--kc", type=float, default=None,
                   help=f"compensator gain Kc [N m s/rad] (default: the preset's, {d.kc_Nm_s_rad:g})")
    p.add_argument("--w1-hz", type=float, default=None,
                   help=f"compensator zero ω1/2π [Hz] (default: the preset's, {d.w1_hz:g})")
    p.add_argument("--w2-hz", type=float, default=None,
                   help=f"compensator pole ω2/2π [Hz] (default: the preset's, {d.w2_hz:g})")


def add_analysis_options(p: argparse.ArgumentParser) -> None:
    """The options of a log analysis, shared by the run command and ``batch``."""
    p.add_argument("--out", default="reports", type=Path, help="output directory (default: reports)")
    add_robot_option(p)
    p.add_argument(
        "--aliases", default=None, metavar="TOML",
        help="column aliases: a TOML file with a table [aliases] of name_in_file = \"canonical_name\" "
             "(docs/log_format.md)",
    )
    p.add_argument(
        "--topics", default=None, metavar="TOML",
        help="topic map of ROS bags: which topic and field feeds which log column "
             "(docs/log_format.md; needed for a bag, ignored for CSV and Parquet logs)",
    )
    p.add_argument(
        "--strict", action="store_true",
        help="refuse a log with a column of no known unit suffix, or an alias naming no column "
             "(default: dropped and ignored, with a notice on stderr)",
    )
    p.add_argument("--solver", default="exudyn", choices=("exudyn", "exudyn-dynamic", "newton-euler"),
                   help="contact-force solver: exudyn's multibody model solved at each sample (exudyn), the same "
                        "model integrated in time (exudyn-dynamic) or the Newton-Euler path (default exudyn)")
    p.add_argument(
        "--cutoff-hz", type=cutoff, default=None, metavar="F|auto",
        help="low-pass cutoff before differentiation [Hz], or auto (default): chosen per log by Winter's "
             "residual analysis of the roll",
    )
    p.add_argument(
        "--filtered-threshold-m", type=nonnegative_float, default=None, metavar="X",
        help="flag filtered_content when the roll content the filter removed would move the ZMP by more "
             "than X [m] (default 0.005)",
    )
    p.add_argument(
        "--overshoot-threshold-m", type=nonnegative_float, default=0.01, help="ZMP overshoot flag threshold [m] (default 0.01)"
    )
    p.add_argument(
        "--margin-threshold-m", type=float, default=None, help="support margin flag threshold [m] (default 0.05)"
    )
    p.add_argument("--fail-on-flag", action="store_true", help="exit 1 when any flag is raised (default: exit 0)")
    p.add_argument(
        "--replay-jobs", type=positive_int, default=None, metavar="N",
        help="processes one log's exudyn solve is split over (default: the cores, up to "
             f"{MAX_DEFAULT_REPLAY_JOBS}, for single logs; 1 in a batch)",
    )


def analysis_options(args, default_replay_jobs: int = 1):
    """:class:`~zmp_analysis.analysis.pipeline.AnalysisOptions` from the parsed analysis options."""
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


def read_options(args) -> dict:
    """``aliases`` (the alias file loaded once, or None), ``strict`` and ``topics`` (the
    topic map loaded once, or None) from the parsed options.

    A bad alias file or topic map is a :class:`~zmp_analysis.errors.LogFormatError` naming it.
    """
    from zmp_analysis.io.rules import load_aliases
    from zmp_analysis.io.topics import load_topics

    aliases = None if args.aliases is None else load_aliases(args.aliases, args.aliases)
    topics = None if getattr(args, "topics", None) is None else load_topics(args.topics)
    return {"aliases": aliases, "strict": bool(args.strict), "topics": topics}


def check_out_dir(out: Path) -> None:
    """``--out`` must be a directory or not exist yet."""
    if os.path.lexists(out) and not out.is_dir():
        raise UsageError(f"zmp-analyze: --out {out} exists and is not a directory")


def progress_bar(desc: str):
    """A tqdm bar on a terminal, else None."""
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=100, desc=desc, unit="%", leave=False, file=sys.stderr)


def add_timeseries_format_option(p: argparse.ArgumentParser) -> None:
    """``--timeseries-format csv|parquet`` of the commands that write reports."""
    p.add_argument(
        "--timeseries-format", default="csv", choices=("csv", "parquet"),
        help="file of every sample in each report: timeseries.csv (nine significant digits) or "
             "timeseries.parquet (exact float64, the log's metadata in the file) (default csv)",
    )
