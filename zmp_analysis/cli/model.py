"""``zmp-analyze model``: mass properties of the robot description."""

from __future__ import annotations

import json
import sys

from zmp_analysis.cli.common import EXIT_OK, Parser, add_robot_option, load_cli_robot

__all__ = ["build_parser", "run"]


def build_parser() -> Parser:
    """The parser of ``zmp-analyze model``."""
    p = Parser(prog="zmp-analyze model", description="Mass properties of the robot description.")
    add_robot_option(p)
    p.add_argument("--json", action="store_true", help="print JSON (default: text)")
    p.add_argument(
        "--urdf", default=None, metavar="DIR",
        help="also write DIR/<robot>.urdf and its meshes (DIR new, empty or an earlier export; default: none)",
    )
    return p


def run(argv) -> int:
    """Run ``zmp-analyze model`` on ``argv``: print the mass properties (and write the URDF); 0."""
    args = build_parser().parse_args(argv)

    from zmp_analysis.errors import ModelError

    robot = load_cli_robot(args)
    if args.urdf is not None:
        from zmp_analysis.model.urdf import write_urdf

        written = write_urdf(robot, args.urdf)
        # with --json the JSON alone goes to stdout
        print(f"URDF -> {written}", file=sys.stderr if args.json else sys.stdout)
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
