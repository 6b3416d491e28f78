"""From a log to an :class:`Analysis`: kinematics, contact forces, ZMP.

``analyze`` is the one call notebooks, the CLI and batch runs share::

    from zmp_analysis import analyze
    a = analyze("logs/turning_default.csv")
    a.timeseries[["time_s", "fz_left_N", "zmp_y_m"]]
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from zmp_analysis.analysis import cutoff, events
from zmp_analysis.dynamics import kinematics, newton_euler, zmp
from zmp_analysis.io import MAX_TIME_STEP_S, LogData, PhysicalLimits, read_log
from zmp_analysis.model import Robot, load_robot

__all__ = ["SOLVERS", "AnalysisOptions", "Analysis", "analyze", "physical_limits"]

#: Names accepted for ``AnalysisOptions.solver``.
SOLVERS = ("exudyn", "newton-euler")


@dataclass(frozen=True)
class AnalysisOptions:
    """Options of one analysis.

    Attributes
    ----------
    solver : {"exudyn", "newton-euler"}
        Contact-force solver: the exudyn multibody replay (constraint forces),
        or the vectorised Newton–Euler path (momentum rates; fast).
    cutoff_hz : float, "auto" or None
        Zero-phase low-pass cutoff applied to the log before differentiation
        [Hz]; ``"auto"`` (default) chooses it per log by Winter's residual
        analysis of the roll (:func:`zmp_analysis.analysis.cutoff.assess`); ``None``:
        no filter.
    rate_hz : float or None
        Uniform replay rate [Hz]; default the log's median rate.
    overshoot_threshold_m : float
        ZMP overshoot beyond the neighbouring steady band that raises an
        ``overshoot`` flag [m]. Default 0.01 m, the paper's steady band.
    margin_threshold_m : float
        Support margin below which a ``margin`` flag is raised [m].
    filtered_threshold_m : float
        ZMP movement of the roll content the filter removed that raises a
        ``filtered_content`` flag [m]. Default 0.005 m, half the steady band.
    replay_jobs : int
        Processes the exudyn replay of one log is split over
        (:func:`~zmp_analysis.dynamics.replay.replay_parallel`); 1 replays in this
        process. The parts agree with one replay to the integrator's own
        accuracy (~1e-9 m of ZMP away from a standstill, 5e-7 m at worst).
    """

    solver: str = "exudyn"
    cutoff_hz: float | str | None = cutoff.AUTO
    rate_hz: float | None = None
    overshoot_threshold_m: float = events.DEFAULT_OVERSHOOT_THRESHOLD_M
    margin_threshold_m: float = events.DEFAULT_MARGIN_THRESHOLD_M
    filtered_threshold_m: float = events.DEFAULT_FILTERED_THRESHOLD_M
    replay_jobs: int = 1

    def __post_init__(self):
        if self.solver not in SOLVERS:
            raise ValueError(f"solver: unknown solver {self.solver!r}; choose one of {', '.join(SOLVERS)}")
        if isinstance(self.cutoff_hz, str):
            if self.cutoff_hz != cutoff.AUTO:
                raise ValueError(f"cutoff_hz: expected a number, None or {cutoff.AUTO!r}, got {self.cutoff_hz!r}")
        elif self.cutoff_hz is not None and (
            isinstance(self.cutoff_hz, bool) or not isinstance(self.cutoff_hz, (int, float))
            or not math.isfinite(self.cutoff_hz) or self.cutoff_hz <= 0
        ):
            raise ValueError(f"cutoff_hz: must be a positive number, None or {cutoff.AUTO!r}, got {self.cutoff_hz!r}")
        if not (isinstance(self.filtered_threshold_m, (int, float)) and self.filtered_threshold_m >= 0):
            raise ValueError(f"filtered_threshold_m: must be >= 0, got {self.filtered_threshold_m!r}")
        if self.overshoot_threshold_m < 0:
            raise ValueError(f"overshoot_threshold_m: must be >= 0, got {self.overshoot_threshold_m!r}")
        if isinstance(self.replay_jobs, bool) or int(self.replay_jobs) != self.replay_jobs or self.replay_jobs < 1:
            raise ValueError(f"replay_jobs: must be an integer >= 1, got {self.replay_jobs!r}")


@dataclass
class Analysis:
    """Result of replaying one log.

    Attributes
    ----------
    log : LogData
        The log as read (SI units).
    robot : Robot
        The robot description used.
    options : AnalysisOptions
        Options used.
    trajectory : Trajectory
        The smoothed, uniformly resampled motion that drove the model.
    timeseries : DataFrame
        One row per replay sample: ``time_s``; normal forces ``fz_left_N``,
        ``fz_right_N``, ``fz_rear_N`` [N]; ZMP ``zmp_x_m``, ``zmp_y_m`` [m] in the
        robot frame; support margin ``margin_m`` [m]; ``lift_off`` (bool);
        longitudinal forces ``fx_left_N``, ``fx_right_N`` and the front
        axle's lateral force ``fy_front_N`` [N]; contact points; the
        ball-screw axial forces ``actuator_force_left_N``,
        ``actuator_force_right_N`` [N] (positive pushing the body up), the
        roll moment of Eq. (1) ``tau_id_Nm`` = (d/2)(F_L − F_R) [N m] and the
        force of the upper body on each leg at its ball-screw joint
        ``joint_{left,right}_f{x,y,z}_N`` [N]; the motion ``roll_rad`` (the
        model's roll, from the strokes), ``roll_logged_rad``,
        ``roll_residual_rad`` (model − logged), ``roll_rate_rad_s``,
        ``roll_acc_rad_s2``, ``v_m_s``, ``yaw_rate_rad_s``,
        ``lateral_accel_m_s2`` (v·ω); the logged ``tau_Nm`` if any; the
        strokes ``actuator_left_m``, ``actuator_right_m`` [m] (logged and
        filtered, or from the roll through the inverse kinematics) and their
        common part ``actuator_common_m`` [m], which the model leaves out.
    solve_seconds : float
        Wall time of the contact-force solve [s].
    filter_check : FilterCheck or None
        The cutoff used (``filter_check.cutoff_hz``), how it was chosen, the
        roll and τ spectra and what the filter removed
        (:class:`zmp_analysis.analysis.cutoff.FilterCheck`).
    """

    log: LogData
    robot: Robot
    options: AnalysisOptions
    trajectory: kinematics.Trajectory
    timeseries: pd.DataFrame
    solve_seconds: float = field(default=0.0)
    filter_check: cutoff.FilterCheck | None = None

    @property
    def cutoff_hz(self) -> float | None:
        """The low-pass cutoff used [Hz] (None: unfiltered)."""
        return self.trajectory.cutoff_hz

    @property
    def name(self) -> str:
        """Name of the analysed log."""
        return self.log.name

    def __repr__(self) -> str:
        ts = self.timeseries
        return (
            f"Analysis({self.name!r}, {len(ts)} samples, {ts['time_s'].iloc[-1] - ts['time_s'].iloc[0]:.3g} s, "
            f"solver={self.options.solver}, zmp_y {ts['zmp_y_m'].min() * 1e3:+.1f}..{ts['zmp_y_m'].max() * 1e3:+.1f} mm, "
            f"min margin {ts['margin_m'].min() * 1e3:.1f} mm)"
        )

    def options_dict(self) -> dict:
        """The options as a plain dict (JSON-ready)."""
        return asdict(self.options)


def _solve(traj, robot, solver: str, progress=None, replay_jobs: int = 1) -> pd.DataFrame:
    if solver == "newton-euler":
        return newton_euler.solve(traj, robot)
    from zmp_analysis.dynamics import replay  # exudyn is imported only when this path is used

    if replay_jobs > 1:
        return replay.replay_parallel(traj, robot, replay_jobs, progress=progress)
    return replay.replay(traj, robot, progress=progress)


def _log_column_on_grid(log: LogData, column: str, grid: np.ndarray) -> np.ndarray | None:
    if column not in log.samples.columns:
        return None
    return np.interp(grid, log.samples["time_s"].to_numpy(), log.samples[column].to_numpy())


def resolve_options(options: AnalysisOptions | None, solver: str | None = None) -> AnalysisOptions:
    """``options`` (default ``AnalysisOptions()``) with ``solver``, if given, in place of its own."""
    options = options or AnalysisOptions()
    if solver is not None and solver != options.solver:
        options = AnalysisOptions(**{**asdict(options), "solver": solver})
    return options


def physical_limits(options: AnalysisOptions) -> PhysicalLimits:
    """Bounds a log must respect to be analysed with ``options``.

    The roll and wheel-rate bounds and the shortest median step are those of
    :class:`~zmp_analysis.io.logfile.PhysicalLimits`; the longest gap between two
    stamps is half the period of the low-pass cutoff, the most that linear
    interpolation across a gap can stand in for (without a filter, the
    default :data:`~zmp_analysis.io.logfile.MAX_TIME_STEP_S`). With ``"auto"`` the
    limit is that of the lowest cutoff the choice can make
    (:data:`~zmp_analysis.analysis.cutoff.AUTO_MIN_HZ`); the choice itself then stays
    below ``0.5 / largest gap``.
    """
    if options.cutoff_hz is None:
        max_step_s = MAX_TIME_STEP_S
    elif options.cutoff_hz == cutoff.AUTO:
        max_step_s = cutoff.max_gap_for(cutoff.AUTO_MIN_HZ)
    else:
        max_step_s = cutoff.max_gap_for(options.cutoff_hz)
    return PhysicalLimits(max_time_step_s=max_step_s)


def analyze(
    log: LogData | str | Path,
    robot: Robot | str | Path | None = None,
    solver: str | None = None,
    options: AnalysisOptions | None = None,
    progress=None,
) -> Analysis:
    """Replay a log and compute reaction forces, ZMP and margin.

    Parameters
    ----------
    log : LogData or path
        The log, or a path to read with :func:`read_log` and the
        :func:`physical_limits` of the options (a log no motion of the robot
        can produce is a :class:`~zmp_analysis.errors.LogFormatError`).
    robot : Robot or path, optional
        Robot description; default the bundled PR1.
    solver : {"exudyn", "newton-euler"}, optional
        Overrides ``options.solver``.
    options : AnalysisOptions, optional
        Filtering, rate, solver and flag thresholds.
    progress : callable, optional
        Called with the fraction done (0..1) during long solves.

    Returns
    -------
    Analysis
    """
    options = resolve_options(options, solver)
    if not isinstance(log, LogData):
        log = read_log(log, limits=physical_limits(options))
    if not isinstance(robot, Robot):
        robot = load_robot(robot)

    check = cutoff.assess(log, robot, options.cutoff_hz, grid_rate_hz=options.rate_hz)
    traj = kinematics.prescribe(log, robot, cutoff_hz=check.cutoff_hz, rate_hz=options.rate_hz)
    start = time.perf_counter()
    forces = _solve(traj, robot, options.solver, progress=progress, replay_jobs=options.replay_jobs)
    solve_seconds = time.perf_counter() - start
    ts = _timeseries(forces, traj, log, robot)
    return Analysis(log=log, robot=robot, options=options, trajectory=traj, timeseries=ts,
                    solve_seconds=solve_seconds, filter_check=check)


def _timeseries(forces: pd.DataFrame, traj, log: LogData, robot: Robot) -> pd.DataFrame:
    """The timeseries of :class:`Analysis` from the solver's forces on ``traj``.

    Shared with :mod:`zmp_analysis.analysis.longlog`, which calls it per chunk (``log``
    then holds the chunk's samples on the trajectory's grid).
    """
    # The rigid model determines the lateral floor force of the front axle
    # only as the sum over both wheels (fy_front_N); the per-wheel split the
    # replay's constraint choice produces is not physical and is left out.
    ts = forces.reset_index(drop=True).drop(columns=["fy_left_N", "fy_right_N"], errors="ignore")
    ts = pd.concat([ts, zmp.zmp_frame(ts)], axis=1)
    grid = traj.time_s
    # The roll the model took from the strokes (the exudyn body's own when
    # available), the logged roll and their difference: a consistency check
    # of a log with both strokes and roll.
    roll_model = ts.pop("roll_model_rad").to_numpy() if "roll_model_rad" in ts.columns else traj.roll_rad
    ts["roll_rad"] = roll_model
    ts["roll_logged_rad"] = traj.roll_logged_rad
    ts["roll_residual_rad"] = roll_model - traj.roll_logged_rad
    ts["roll_rate_rad_s"] = traj.roll_rate_rad_s
    ts["roll_acc_rad_s2"] = traj.roll_acc_rad_s2
    ts["v_m_s"] = traj.v_m_s
    ts["yaw_rate_rad_s"] = traj.yaw_rate_rad_s
    ts["lateral_accel_m_s2"] = traj.lateral_accel_m_s2
    tau = _log_column_on_grid(log, "tau_Nm", grid)
    if tau is not None:
        ts["tau_Nm"] = tau
    ts["actuator_left_m"] = traj.actuator_left_m + traj.actuator_common_m
    ts["actuator_right_m"] = traj.actuator_right_m + traj.actuator_common_m
    ts["actuator_common_m"] = traj.actuator_common_m
    order = ["time_s", "fz_left_N", "fz_right_N", "fz_rear_N", "zmp_x_m", "zmp_y_m", "margin_m", "lift_off"]
    return ts[order + [c for c in ts.columns if c not in order]]
