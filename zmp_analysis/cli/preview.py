"""``zmp-analyze preview``: the turn with four roll controllers, side by side."""

from __future__ import annotations

import sys
from pathlib import Path

from zmp_analysis.cli.common import EXIT_CODES_HELP, EXIT_OK, Parser, add_robot_option

__all__ = ["build_parser", "run"]


def build_parser() -> Parser:
    """The parser of ``zmp-analyze preview``."""
    p = Parser(
        prog="zmp-analyze preview",
        description="Simulate the turning scenario with the conventional PD, the paper's compensator and the "
                    "ZMP preview controller (with and without preview), analyse each log and compare them "
                    "on one page.",
        epilog=EXIT_CODES_HELP,
    )
    p.add_argument("--out", required=True, type=Path, metavar="DIR",
                   help="directory for preview.html, preview.json and preview_zmp_y.png")
    add_robot_option(p, payload=False)
    p.add_argument("--solver", default="exudyn", choices=("exudyn", "newton-euler"),
                   help="contact-force solver of the analysis (default: exudyn, the multibody replay)")
    return p


def run(argv) -> int:
    """Run ``zmp-analyze preview`` on ``argv``; returns the exit code."""
    args = build_parser().parse_args(argv)

    from zmp_analysis.reporting.preview import build_comparison, write_comparison

    tty = sys.stderr.isatty()

    def progress(line: str) -> None:
        if tty:
            print(f"zmp-analyze preview: {line}", file=sys.stderr)

    result = build_comparison(robot=args.robot, solver=args.solver, progress=progress)
    path = write_comparison(result, args.out)
    best = {r["key"]: r for r in result["runs"]}["preview"]
    print(f"wrote {path}: 4 controllers; with preview max |zmp_y| {best['max_abs_zmp_y_m'] * 1e3:.1f} mm, "
          f"{best['overshoot_flags']} overshoot flag(s)")
    return EXIT_OK
