"""``zmp-analyze simulate``: simulate the closed loop and write a log."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from zmp_analysis.cli.common import (
    EXIT_CODES_HELP,
    EXIT_OK,
    Parser,
    UsageError,
    add_compensator_options,
    add_robot_option,
    checked_number,
    load_cli_robot,
    nonnegative_float,
    positive_float,
)

nonnegative_int = checked_number(int, "an integer", lambda v: v >= 0, "must be >= 0")

__all__ = ["OPTION_FIELDS", "SCENARIO_ONLY", "build_parser", "simulation_options", "check_out_file", "run"]

OPTION_FIELDS = (
    ("controller", "controller"),
    ("preset", "preset"),
    ("kc", "kc_Nm_s_rad"),
    ("w1_hz", "w1_hz"),
    ("w2_hz", "w2_hz"),
    ("kp", "kp_Nm_rad"),
    ("kd", "kd_Nm_s_rad"),
    ("coulomb", "coulomb_Nm"),
    ("dither", "dither"),
    ("dither_amplitude", "dither_amplitude_rad_s"),
    ("dither_hz", "dither_frequency_hz"),
    ("friction_comp", "friction_comp"),
    ("friction_comp_nm", "friction_comp_Nm"),
    ("friction_comp_band", "friction_comp_band_rad_s"),
    ("initial_roll", "initial_roll_rad"),
    ("fall_limit", "fall_limit_rad"),
    ("duration", "duration_s"),
    ("rate", "rate_hz"),
    ("step", "step_s"),
    ("seed", "seed"),
    ("push_force", "push_force_N"),
    ("push_start", "push_start_s"),
    ("push_end", "push_end_s"),
    ("push_ramp", "push_ramp_s"),
    ("turn_speed", "turn_speed_m_s"),
    ("turn_yaw_rate", "turn_yaw_rate_rad_s"),
    ("preview_s", "preview_s"),
    ("preview_rate", "preview_rate_hz"),
)
"""Parsed argument -> :class:`~zmp_analysis.controller.scenarios.SimulationOptions` field
(``noise`` comes from ``--noise``/``--noise-scale``)."""

SCENARIO_ONLY = {
    "push_force": ("push", "--push-force-N"),
    "push_start": ("push", "--push-start-s"),
    "push_end": ("push", "--push-end-s"),
    "push_ramp": ("push", "--push-ramp-s"),
    "turn_speed": ("turning", "--turn-speed-m-s"),
    "turn_yaw_rate": ("turning", "--turn-yaw-rate-rad-s"),
}
"""Options that only one scenario uses: parsed argument -> (scenario, flag). Given with another
scenario they are refused (exit 2) rather than silently ignored."""

_CONTROLLER_ONLY = {
    "kc": ("proposed", "--kc"), "w1_hz": ("proposed", "--w1-hz"), "w2_hz": ("proposed", "--w2-hz"),
    "kp": ("conventional", "--kp-Nm-rad"), "kd": ("conventional", "--kd-Nm-s-rad"),
    "preview_s": ("preview", "--preview-s"), "preview_rate": ("preview", "--preview-rate-hz"),
}


def _add_preview_options(p) -> None:
    """``--preview-s`` and ``--preview-rate-hz``: the ZMP preview controller."""
    from zmp_analysis.controller.scenarios import SimulationOptions as O

    p.add_argument(
        "--preview-s", dest="preview_s", type=nonnegative_float, default=None, metavar="S",
        help=f"preview controller: how far ahead it reads the planned speed and yaw rate [s] (default "
             f"{O.preview_s:g}; 0: causal, the lateral acceleration unknown)",
    )
    p.add_argument(
        "--preview-rate-hz", dest="preview_rate", type=positive_float, default=None, metavar="HZ",
        help=f"preview controller: control rate [Hz], a divisor of --rate-hz (default {O.preview_rate_hz:g})",
    )


def _add_scenario_options(p) -> None:
    """``--push-*`` and ``--turn-*``: the parameters of the push and turning scenarios."""
    from zmp_analysis.controller.scenarios import SimulationOptions as O

    g = p.add_argument_group("scenario parameters")
    g.add_argument(
        "--push-force-N", dest="push_force", type=float, default=None, metavar="F",
        help=f"push: lateral force toward +y at the COM [N] (default {O.push_force_N:g}; negative pushes "
             "toward -y)",
    )
    g.add_argument("--push-start-s", dest="push_start", type=nonnegative_float, default=None, metavar="T",
                   help=f"push: time the force starts [s] (default {O.push_start_s:g})")
    g.add_argument("--push-end-s", dest="push_end", type=nonnegative_float, default=None, metavar="T",
                   help=f"push: time the force ends [s], not before the start (default {O.push_end_s:g})")
    g.add_argument("--push-ramp-s", dest="push_ramp", type=positive_float, default=None, metavar="T",
                   help=f"push: duration of each quintic edge of the force [s] (default {O.push_ramp_s:g})")
    g.add_argument("--turn-speed-m-s", dest="turn_speed", type=float, default=None, metavar="V",
                   help=f"turning: cruise speed [m/s] (default {O.turn_speed_m_s:g})")
    g.add_argument(
        "--turn-yaw-rate-rad-s", dest="turn_yaw_rate", type=float, default=None, metavar="W",
        help=f"turning: steady yaw rate [rad/s], > 0 a left turn (default {O.turn_yaw_rate_rad_s:g})",
    )


def _add_friction_options(p) -> None:
    """Friction, dither (paper Eq. 9) and friction compensation (paper Eq. 10)."""
    from zmp_analysis.controller.scenarios import FRICTION_COULOMB_NM
    from zmp_analysis.controller.scenarios import SimulationOptions as O

    g = p.add_argument_group("friction, dither and compensation")
    g.add_argument(
        "--coulomb-Nm", "--coulomb", dest="coulomb", type=nonnegative_float, default=None, metavar="FC",
        help=f"actuator Coulomb friction [N m] (default: friction scenario {FRICTION_COULOMB_NM:g}, "
             "calibrated to paper Fig. 12; other scenarios 0)",
    )
    g.add_argument("--dither", action=argparse.BooleanOptionalAction, default=None,
                   help="add the dither A sin(2 pi f t) to the roll-rate reference (paper Eq. 9; default off)")
    g.add_argument("--dither-amplitude-rad-s", dest="dither_amplitude", type=nonnegative_float, default=None,
                   metavar="A", help=f"dither amplitude A [rad/s] (default {O.dither_amplitude_rad_s:g}, paper Eq. 9)")
    g.add_argument("--dither-hz", dest="dither_hz", type=positive_float, default=None, metavar="F",
                   help=f"dither frequency f [Hz] (default {O.dither_frequency_hz:g}, paper Eq. 9)")
    g.add_argument("--friction-comp", action=argparse.BooleanOptionalAction, default=None,
                   help="add the friction compensation of paper Eq. 10 on the measured roll rate (default off)")
    g.add_argument("--friction-comp-Nm", dest="friction_comp_nm", type=nonnegative_float, default=None,
                   metavar="T", help=f"saturation level of the compensation [N m] (default {O.friction_comp_Nm:g}, "
                                     "paper Eq. 10)")
    g.add_argument(
        "--friction-comp-band-rad-s", dest="friction_comp_band", type=positive_float, default=None, metavar="B",
        help=f"roll-rate band of the compensation's linear part [rad/s] (default {O.friction_comp_band_rad_s:g}, "
             "paper Eq. 10)",
    )


def _add_run_options(p) -> None:
    """Initial state, fall limit, timing and sensor noise."""
    import math

    from zmp_analysis.controller.scenarios import SimulationOptions as O

    g = p.add_argument_group("initial state, timing and noise")
    g.add_argument("--initial-roll-rad", dest="initial_roll", type=float, default=None, metavar="X",
                   help="initial roll at rest [rad] (default: friction scenario 0.1, other scenarios 0)")
    g.add_argument(
        "--fall-limit-rad", dest="fall_limit", type=positive_float, default=None, metavar="X",
        help=f"|roll| beyond which the robot has fallen and no log is written [rad] (default "
             f"{O.fall_limit_rad:.4g}, i.e. {math.degrees(O.fall_limit_rad):g} deg)",
    )
    g.add_argument("--duration-s", "--duration", dest="duration", type=float, default=None, metavar="S",
                   help="simulated time [s] (default: turning 12, friction 20, push 8)")
    g.add_argument("--rate-hz", "--rate", dest="rate", type=float, default=None, metavar="HZ",
                   help=f"log sample rate [Hz] (default {O.rate_hz:g})")
    g.add_argument(
        "--step-s", dest="step", type=positive_float, default=None, metavar="H",
        help=f"largest RK4 integration step [s]; the log period is split into equal steps (default {O.step_s:g})",
    )
    g.add_argument("--noise", action=argparse.BooleanOptionalAction, default=None,
                   help="add sensor noise at its nominal level to the logged measurements (default off)")
    g.add_argument(
        "--noise-scale", type=nonnegative_float, default=None, metavar="X",
        help="sensor noise as a multiple of the nominal standard deviations [-] (default 0; --noise is 1)",
    )
    g.add_argument("--seed", type=nonnegative_int, default=None, metavar="N",
                   help=f"seed of the noise generator (default {O.seed})")


def build_parser() -> Parser:
    """The parser of ``zmp-analyze simulate``."""
    from zmp_analysis.controller.scenarios import SCENARIOS

    p = Parser(prog="zmp-analyze simulate", description="Simulate the closed loop and write a log.",
               epilog=EXIT_CODES_HELP)
    p.add_argument("scenario", metavar="SCENARIO", help=f"one of: {', '.join(SCENARIOS)}")
    p.add_argument("--out", required=True, metavar="LOG.csv",
                   help="log file to write (not a directory; an existing file is replaced)")
    add_robot_option(p)
    p.add_argument("--controller", default="proposed", choices=("proposed", "conventional", "preview"),
                   help="roll controller: the paper's roll-rate compensator, a PD on the roll angle, or ZMP "
                        "preview control from the scenario's planned speed and yaw rate (default proposed)")
    add_compensator_options(p)
    p.add_argument(
        "--kp-Nm-rad", dest="kp", type=float, default=None, metavar="KP",
        help="conventional controller: angle gain Kp [N m/rad] (default hMg + J wn^2, wn = 2 pi 2 Hz: "
             "2225 for the bundled robot)",
    )
    p.add_argument(
        "--kd-Nm-s-rad", dest="kd", type=float, default=None, metavar="KD",
        help="conventional controller: rate gain Kd [N m s/rad] (default 2 zeta wn J, zeta = 0.7: "
             "225 for the bundled robot)",
    )
    _add_preview_options(p)
    _add_scenario_options(p)
    _add_friction_options(p)
    _add_run_options(p)
    return p


def _check_applies(args) -> None:
    """Refuse an option the chosen scenario or controller would ignore (UsageError, exit 2)."""
    for attr, (scenario, flag) in SCENARIO_ONLY.items():
        if getattr(args, attr, None) is not None and args.scenario != scenario:
            raise UsageError(f"zmp-analyze simulate: {flag} applies to the {scenario} scenario only, "
                             f"not {args.scenario}")
    for attr, (controller, flag) in _CONTROLLER_ONLY.items():
        if getattr(args, attr, None) is not None and args.controller != controller:
            raise UsageError(f"zmp-analyze simulate: {flag} applies to --controller {controller} only")


def simulation_options(args):
    """:class:`~zmp_analysis.controller.scenarios.SimulationOptions` from parsed arguments (None = default)."""
    from zmp_analysis.controller.scenarios import SimulationOptions

    kwargs = {}
    for attr, name in OPTION_FIELDS:
        value = getattr(args, attr, None)
        if value is not None:
            kwargs[name] = value
    if getattr(args, "noise_scale", None) is not None:
        kwargs["noise"] = float(args.noise_scale)
    elif args.noise is not None:
        kwargs["noise"] = float(args.noise)
    return SimulationOptions(**kwargs)


def check_out_file(out: str) -> Path:
    """``--out`` as a Path; a path ending in a separator or an existing directory is refused (exit 2)."""
    seps = tuple({"/", os.sep, os.altsep} - {None})
    if out.endswith(seps):
        raise UsageError(f"zmp-analyze simulate: --out {out} ends in a separator; give a file name, e.g. "
                         f"{out}log.csv")
    path = Path(out)
    if path.is_dir():
        raise UsageError(f"zmp-analyze simulate: --out {out} is a directory; give a file name, e.g. "
                         f"{path / 'log.csv'}")
    return path


def run(argv) -> int:
    """Run ``zmp-analyze simulate`` on ``argv``: write the log, print one line; 0.

    Invalid options raise ValueError and an unstable loop SimulationError, for
    :func:`zmp_analysis.cli.app.main` to map to exit code 2.
    """
    args = build_parser().parse_args(argv)
    out = check_out_file(args.out)
    _check_applies(args)
    if args.noise is not None and args.noise_scale is not None:
        raise UsageError("zmp-analyze simulate: give --noise or --noise-scale, not both")

    from zmp_analysis.controller.simulation import simulate
    from zmp_analysis.io.logfile import write_log

    robot = load_cli_robot(args)
    log = simulate(args.scenario, simulation_options(args), robot)
    path = write_log(log, out)
    print(
        f"wrote {path}: {len(log)} samples, {log.duration_s:.6g} s, scenario {args.scenario}, "
        f"controller {log.metadata.get('controller')}"
    )
    return EXIT_OK
