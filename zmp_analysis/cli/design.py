"""``zmp-analyze design``: stability analysis of the roll-rate controller."""

from __future__ import annotations

import json
from pathlib import Path

from zmp_analysis.cli.common import (
    EXIT_CODES_HELP,
    EXIT_FAILED,
    EXIT_OK,
    Parser,
    add_compensator_options,
    add_robot_option,
    load_cli_robot,
)

__all__ = ["build_parser", "design_output", "run"]


def build_parser() -> Parser:
    """The parser of ``zmp-analyze design``."""
    p = Parser(prog="zmp-analyze design", description="Stability analysis of the roll-rate controller.",
               epilog=EXIT_CODES_HELP + "\n  with --fail-if-unstable, 1 also: the closed loop is unstable")
    add_robot_option(p)
    add_compensator_options(p)
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="directory to draw the design figures into (default: no figures)")
    p.add_argument("--json", action="store_true", help="print JSON (default: text)")
    p.add_argument("--fail-if-unstable", action="store_true",
                   help="exit 1 when the closed loop is unstable (default: exit 0 whatever the verdict)")
    return p


def design_output(report, figures, as_json: bool) -> str:
    """The text ``zmp-analyze design`` prints for ``report`` and the figure paths written."""
    from zmp_analysis.controller.report import format_design

    if as_json:
        data = report.to_dict()
        data["figures"] = [str(p) for p in figures]
        return json.dumps(data, indent=2, allow_nan=False)
    text = format_design(report)
    if figures:
        text += "\nfigures: " + ", ".join(str(p) for p in figures)
    return text


def run(argv) -> int:
    """Run ``zmp-analyze design`` on ``argv``; returns the exit code.

    The plant is the robot's J, M, h (``--robot``, default the bundled
    robot). 0 once the analysis ran, whatever its verdict (the verdict is in
    the output); 1 for an unstable loop with ``--fail-if-unstable``. Invalid
    parameters raise ValueError (exit 2).
    """
    args = build_parser().parse_args(argv)

    from zmp_analysis.controller.design import design_report
    from zmp_analysis.controller.parameters import PlantParameters, resolve_controller
    from zmp_analysis.controller.plots import plot_design

    params = resolve_controller(args.preset or "default", args.kc, args.w1_hz, args.w2_hz)
    plant = PlantParameters.from_robot(load_cli_robot(args))
    report = design_report(params, plant)
    figures = plot_design(report, args.out) if args.out is not None else []
    print(design_output(report, figures, args.json))
    if args.fail_if_unstable and not report.stable:
        return EXIT_FAILED
    return EXIT_OK
