"""``zmp-analyze simulate``: simulate the closed loop and write a log."""

from __future__ import annotations

import argparse
from pathlib import Path

from zmp_analysis.cli.common import (
    EXIT_CODES_HELP,
    EXIT_OK,
    Parser,
    add_compensator_options,
    add_robot_option,
    nonnegative_float,
    positive_float,
)

__all__ = ["OPTION_FIELDS", "build_parser", "simulation_options", "run"]

OPTION_FIELDS = (
    ("controller", "controller"),
    ("preset", "preset"),
    ("kc", "kc_Nm_s_rad"),
    ("w1_hz", "w1_hz"),
    ("w2_hz", "w2_hz"),
    ("coulomb", "coulomb_Nm"),
    ("dither", "dither"),
    ("dither_amplitude", "dither_amplitude_rad_s"),
    ("dither_hz", "dither_frequency_hz"),
    ("friction_comp", "friction_comp"),
    ("friction_comp_nm", "friction_comp_Nm"),
    ("friction_comp_band", "friction_comp_band_rad_s"),
    ("initial_roll", "initial_roll_rad"),
    ("duration", "duration_s"),
    ("rate", "rate_hz"),
    ("seed", "seed"),
)
"""Parsed argument -> :class:`~zmp_analysis.controller.scenarios.SimulationOptions` field."""


def build_parser() -> Parser:
    """The parser of ``zmp-analyze simulate``."""
    from zmp_analysis.controller.scenarios import SCENARIOS

    p = Parser(prog="zmp-analyze simulate", description="Simulate the closed loop and write a log.",
               epilog=EXIT_CODES_HELP)
    p.add_argument("scenario", metavar="SCENARIO", help=f"one of: {', '.join(SCENARIOS)}")
    p.add_argument("--out", required=True, type=Path, metavar="LOG.csv", help="log file to write")
    add_robot_option(p)
    p.add_argument("--controller", default="proposed", choices=("proposed", "conventional"))
    add_compensator_options(p)
    p.add_argument(
        "--coulomb", type=float, default=None, metavar="NM",
        help="actuator Coulomb friction [N m] (friction scenario: 14.6, calibrated to paper Fig. 12; else 0)",
    )
    p.add_argument(
        "--dither", action=argparse.BooleanOptionalAction, default=None,
        help="add the dither A sin(2 pi f t) to the roll-rate reference (paper Eq. 9; default off)",
    )
    p.add_argument(
        "--dither-amplitude-rad-s", dest="dither_amplitude", type=nonnegative_float, default=None, metavar="A",
        help="dither amplitude A [rad/s] (default 0.075, paper Eq. 9)",
    )
    p.add_argument(
        "--dither-hz", dest="dither_hz", type=positive_float, default=None, metavar="F",
        help="dither frequency f [Hz] (default 10, paper Eq. 9)",
    )
    p.add_argument(
        "--friction-comp", action=argparse.BooleanOptionalAction, default=None,
        help="add the friction compensation of paper Eq. 10 on the measured roll rate (default off)",
    )
    p.add_argument(
        "--friction-comp-Nm", dest="friction_comp_nm", type=nonnegative_float, default=None, metavar="T",
        help="saturation level of the compensation [N m] (default 18, paper Eq. 10)",
    )
    p.add_argument(
        "--friction-comp-band-rad-s", dest="friction_comp_band", type=positive_float, default=None, metavar="B",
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
    return p


def simulation_options(args):
    """:class:`~zmp_analysis.controller.scenarios.SimulationOptions` from parsed arguments (None = default)."""
    from zmp_analysis.controller.scenarios import SimulationOptions

    kwargs = {}
    for attr, name in OPTION_FIELDS:
        value = getattr(args, attr, None)
        if value is not None:
            kwargs[name] = value
    if args.noise is not None:
        kwargs["noise"] = float(args.noise)
    return SimulationOptions(**kwargs)


def run(argv) -> int:
    """Run ``zmp-analyze simulate`` on ``argv``: write the log, print one line; 0.

    Invalid options raise ValueError and an unstable loop SimulationError, for
    :func:`zmp_analysis.cli.app.main` to map to exit code 2.
    """
    args = build_parser().parse_args(argv)

    from zmp_analysis.controller.simulation import simulate
    from zmp_analysis.io.logfile import write_log
    from zmp_analysis.model import load_robot

    robot = load_robot(args.robot)
    log = simulate(args.scenario, simulation_options(args), robot)
    path = write_log(log, args.out)
    print(
        f"wrote {path}: {len(log)} samples, {log.duration_s:.6g} s, scenario {args.scenario}, "
        f"controller {log.metadata.get('controller')}"
    )
    return EXIT_OK
