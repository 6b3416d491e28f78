"""``zmp-analyze paper``: the paper's figures on one page with claim tables."""

from __future__ import annotations

import sys
from pathlib import Path

from zmp_analysis.cli.common import EXIT_CODES_HELP, Parser, add_robot_option

__all__ = ["build_parser", "run"]


def build_parser() -> Parser:
    """The parser of ``zmp-analyze paper``."""
    p = Parser(
        prog="zmp-analyze paper",
        description="Reproduce the paper's Figs. 7-10, 12-15 and 18 on one page with claim tables.",
        epilog=EXIT_CODES_HELP,
    )
    p.add_argument("--out", required=True, type=Path, metavar="DIR",
                   help="directory for paper.html, paper.json and the figures")
    add_robot_option(p, payload=False)
    p.add_argument("--solver", default="newton-euler", choices=("newton-euler", "exudyn", "exudyn-dynamic"),
                   help="contact-force solver of the Fig. 18 analysis (default: newton-euler)")
    return p


def run(argv) -> int:
    """Run ``zmp-analyze paper`` on ``argv``; returns the exit code."""
    args = build_parser().parse_args(argv)

    from zmp_analysis.reporting.paper import build_paper, write_paper

    command = "zmp-analyze paper --out " + str(args.out)
    if args.solver != "newton-euler":
        command += f" --solver {args.solver}"
    if args.robot:
        command += f" --robot {args.robot}"
    tty = sys.stderr.isatty()

    def progress(line: str) -> None:
        if tty:
            print(f"zmp-analyze paper: {line}", file=sys.stderr)

    rep = build_paper(solver=args.solver, robot=args.robot, command=command, progress=progress)
    path = write_paper(rep, args.out)
    n_ok = sum(1 for _s, c in rep.claims if c.agree)
    print(f"wrote {path}: {len(rep.sections)} figures, {n_ok} of {len(rep.claims)} claims agree")
    return 0
