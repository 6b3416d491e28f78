"""``zmp-analyze model``: mass properties of the robot description."""

from __future__ import annotations

import json

from zmp_analysis.cli.common import EXIT_OK, Parser, add_robot_option, load_cli_robot

__all__ = ["build_parser", "run"]


def build_parser() -> Parser:
    """The parser of ``zmp-analyze model``."""
    p = Parser(prog="zmp-analyze model", description="Mass properties of the robot description.")
    add_robot_option(p)
    p.add_argument("--json", action="store_true", help="print JSON (default: text)")
    return p


def run(argv) -> int:
    """Run ``zmp-analyze model`` on ``argv``: print the mass properties; 0."""
    args = build_parser().parse_args(argv)

    from zmp_analysis.errors import ModelError

    robot = load_cli_robot(args)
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
