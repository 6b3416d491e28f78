"""From a log to an :class:`Analysis`: kinematics, contact forces, ZMP.

``analyze`` is the one call notebooks, the CLI and batch runs share::

    from zmp_analysis import analyze
    a = analyze("logs/turning_default.csv")
    a.timeseries[["time_s", "fz_left_N", "zmp_y_m"]]
    a.events.flags

Every log goes through the same chunked computation
(:mod:`zmp_analysis.analysis.chunks`). A log held in memory is one chunk: its
:class:`Analysis` holds the whole timeseries and trajectory. A long log (more
than :data:`~zmp_analysis.analysis.chunks.LONG_LOG_SAMPLES` lines, or any log
longer than the ``chunk_samples`` it is given) is streamed: a file is validated block by block
(:class:`~zmp_analysis.io.blocks.LogStream`), and its :class:`Analysis` holds a
handle that computes the timeseries chunk by chunk each time it is iterated
(:meth:`Analysis.timeseries_blocks`), keeping only the columns events and the
summary read (:data:`LIGHT_COLUMNS`) of every sample.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pandas as pd

from zmp_analysis.analysis import chunks, cutoff, events
from zmp_analysis.dynamics import kinematics
from zmp_analysis.io import MAX_LINE_BYTES, LogData, LogStream, PhysicalLimits, read_log
from zmp_analysis.io.formats import log_format
from zmp_analysis.io.units import MAX_TIME_STEP_S, max_time_step_for
from zmp_analysis.model import Robot, load_robot

__all__ = ["SOLVERS", "LIGHT_COLUMNS", "AnalysisOptions", "Analysis", "analyze", "physical_limits",
           "resolve_options", "is_long_log"]

#: Names accepted for ``AnalysisOptions.solver``.
SOLVERS = ("exudyn", "exudyn-dynamic", "newton-euler")


@dataclass(frozen=True)
class AnalysisOptions:
    """Options of one analysis.

    Attributes
    ----------
    solver : {"exudyn", "exudyn-dynamic", "newton-euler"}
        Contact-force solver: exudyn's multibody model solved for its
        constraint forces at each sample (inverse dynamics), the same model
        integrated in time along the prescribed motion (``exudyn-dynamic``),
        or the vectorised Newton–Euler path (momentum rates; fastest).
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
        Processes the exudyn solve of one log is split over
        (:func:`~zmp_analysis.dynamics.replay.replay_parallel`); 1 solves in this
        process. The parts agree with one solve to round-off (``exudyn``) or
        to the integrator's own accuracy (``exudyn-dynamic``; docs/accuracy.md).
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



#: Timeseries columns that find_events and the summary read; a streamed
#: analysis keeps them for every sample (the others only chunk by chunk).
LIGHT_COLUMNS = (
    "time_s",
    "fz_left_N",
    "fz_right_N",
    "fz_rear_N",
    "zmp_x_m",
    "zmp_y_m",
    "margin_m",
    "lift_off",
    "roll_model_rad",
    "turn_demand_m_s2",
    "roll_residual_rad",
    "tau_Nm",
    "tau_id_Nm",
    "actuator_force_left_N",
    "actuator_force_right_N",
    "actuator_common_m",
    # the closest-to-tipping instant's support edge and phase (analysis.verdict)
    "contact_left_x_m",
    "contact_left_y_m",
    "contact_right_x_m",
    "contact_right_y_m",
    "contact_rear_x_m",
    "contact_rear_y_m",
    "v_m_s",
)

#: The log columns the filter check reads (cutoff.assess), kept for every
#: sample of a streamed log.
_SPECTRUM_COLUMNS = ("roll_rad", "actuator_left_m", "actuator_right_m", "tau_Nm")

#: Share of the progress given to validating a streamed log.
_SCAN_SHARE = 0.1


class Analysis:
    """Result of analysing one log.

    Attributes
    ----------
    log : LogData or LogStream
        The log as read (SI units); a :class:`~zmp_analysis.io.blocks.LogStream`
        when the analysis is streamed (its samples are read block by block).
    robot : Robot
        The robot description used.
    options : AnalysisOptions
        Options used (``cutoff_hz`` as given, e.g. ``"auto"``).
    trajectory : Trajectory or None
        The smoothed, uniformly resampled motion that drove the model; None
        when streamed (each chunk's exists only while it is solved).
    filter_check : FilterCheck or None
        The cutoff used (``filter_check.cutoff_hz``), how it was chosen, the
        roll and τ spectra and what the filter removed
        (:class:`zmp_analysis.analysis.cutoff.FilterCheck`).
    chunk_samples : int or None
        Samples kept per chunk (None: one chunk, the analysis is held).
    chunks : int
        Chunks of the last complete pass (1 when held).
    solve_seconds : float
        Wall time of the contact-force solve in the last complete pass [s].

    Notes
    -----
    :attr:`timeseries` has one row per replay sample: ``time_s``; normal
    forces ``fz_left_N``, ``fz_right_N``, ``fz_rear_N`` [N]; ZMP ``zmp_x_m``,
    ``zmp_y_m`` [m] in the robot frame; support margin ``margin_m`` [m];
    ``lift_off`` (bool); longitudinal forces ``fx_left_N``, ``fx_right_N`` and
    the front axle's lateral force ``fy_front_N`` [N]; contact points; the
    ball-screw axial forces ``actuator_force_left_N``,
    ``actuator_force_right_N`` [N] (positive pushing the body up), the roll
    moment of Eq. (1) ``tau_id_Nm`` = (d/2)(F_L − F_R) [N m] and the force of
    the upper body on each leg at its ball-screw joint
    ``joint_{left,right}_f{x,y,z}_N`` [N]; the motion ``roll_model_rad`` (the
    model's roll, from the strokes), ``roll_logged_rad``,
    ``roll_residual_rad`` (model − logged), ``roll_rate_rad_s``,
    ``roll_acc_rad_s2``, ``v_m_s``, ``yaw_rate_rad_s``,
    ``turn_demand_m_s2`` (v·ω); the logged ``tau_Nm`` if any; the strokes
    ``actuator_left_m``, ``actuator_right_m`` [m] (logged and filtered, or
    from the roll through the inverse kinematics) and their common part
    ``actuator_common_m`` [m], which the model leaves out.
    """

    def __init__(self, log, robot: Robot, options: AnalysisOptions, *, filter_check: cutoff.FilterCheck | None,
                 cutoff_hz: float | None, trajectory: kinematics.Trajectory | None = None,
                 timeseries: pd.DataFrame | None = None, solve_seconds: float = 0.0,
                 chunk_samples: int | None = None, progress: Callable[[float], object] | None = None) -> None:
        self.log = log
        self.robot = robot
        self.options = options
        self.filter_check = filter_check
        self.trajectory = trajectory
        self.chunk_samples = chunk_samples
        self.chunks = 1
        self.solve_seconds = solve_seconds
        self._cutoff_hz = cutoff_hz
        self._held = timeseries
        self._light: pd.DataFrame | None = None
        self._by_time: tuple[pd.DataFrame, pd.DataFrame] | None = None
        self._progress = progress

    @property
    def streamed(self) -> bool:
        """True if the timeseries is computed chunk by chunk, not held."""
        return self._held is None

    @property
    def n_samples(self) -> int:
        """Rows of the timeseries (the samples of the replay's grid)."""
        if self._held is not None:
            return len(self._held)
        return chunks.grid_size(self.log, self.options.rate_hz)

    @property
    def timeseries(self) -> pd.DataFrame:
        """The timeseries (see the class notes); when streamed, its :data:`LIGHT_COLUMNS` only.

        Indexed by time: the index (named ``time_s``) holds the ``time_s``
        column's values, so ``a.timeseries["zmp_y_m"].plot()`` draws against
        seconds; the column stays, as in the files. A streamed analysis
        computes them on first access (one pass over the chunks, or the pass
        :meth:`timeseries_blocks` made already).
        """
        if self._held is not None:
            frame = self._held
        else:
            if self._light is None:
                for _ in self.timeseries_blocks():
                    pass
            frame = self._light
        if self._by_time is None or self._by_time[0] is not frame:
            index = pd.Index(frame["time_s"].to_numpy(), name="time_s")
            self._by_time = (frame, frame.set_axis(index, axis=0))
        return self._by_time[1]

    def timeseries_blocks(self) -> Iterator[pd.DataFrame]:
        """The full timeseries in blocks of rows, in order (indexed by grid sample).

        Held: the timeseries as one block. Streamed: one block per chunk,
        computed now (a complete pass also fills the :data:`LIGHT_COLUMNS` of
        :attr:`timeseries`, :attr:`chunks` and :attr:`solve_seconds`).
        """
        if self._held is not None:
            yield self._held
            return
        progress = self._progress
        report = None if progress is None else (lambda f: progress(_SCAN_SHARE + (1 - _SCAN_SHARE) * f))
        timing: dict = {}
        light: dict[str, np.ndarray] | None = None
        for _chunk, ts in chunks.iter_timeseries(
                self.log, self.robot, solver=self.options.solver, cutoff_hz=self._cutoff_hz,
                rate_hz=self.options.rate_hz, chunk_samples=self.chunk_samples,
                replay_jobs=self.options.replay_jobs, progress=report, timing=timing):
            if light is None:
                n = self.n_samples
                light = {c: np.empty(n, dtype=bool if c == "lift_off" else np.float64)
                         for c in LIGHT_COLUMNS if c in ts.columns}
            start, stop = int(ts.index[0]), int(ts.index[-1]) + 1
            for name, target in light.items():
                target[start:stop] = ts[name].to_numpy()
            yield ts
        self._light = pd.DataFrame(light, copy=False)
        self.chunks = int(timing["chunks"])
        self.solve_seconds = float(timing["solve_seconds"])

    @cached_property
    def events(self) -> events.Events:
        """:func:`~zmp_analysis.analysis.events.find_events` of this analysis (computed once)."""
        return events.find_events(self)

    @property
    def cutoff_hz(self) -> float | None:
        """The low-pass cutoff used [Hz] (None: unfiltered)."""
        return self._cutoff_hz

    @property
    def name(self) -> str:
        """Name of the analysed log."""
        return self.log.name

    def with_timeseries(self, timeseries: pd.DataFrame) -> Analysis:
        """This analysis held with another timeseries (e.g. the rows a report draws)."""
        return Analysis(self.log, self.robot, self.options, filter_check=self.filter_check,
                        cutoff_hz=self._cutoff_hz, trajectory=self.trajectory, timeseries=timeseries,
                        solve_seconds=self.solve_seconds, chunk_samples=self.chunk_samples)

    def __repr__(self) -> str:
        ts = self.timeseries
        chunked = f", {self.chunks} chunks of {self.chunk_samples}" if self.streamed else ""
        return (
            f"Analysis({self.name!r}, {len(ts)} samples, {ts['time_s'].iloc[-1] - ts['time_s'].iloc[0]:.3g} s"
            f"{chunked}, solver={self.options.solver}, zmp_y {ts['zmp_y_m'].min() * 1e3:+.1f}.."
            f"{ts['zmp_y_m'].max() * 1e3:+.1f} mm, min margin {ts['margin_m'].min() * 1e3:.1f} mm)"
        )

    def options_dict(self) -> dict:
        """The options as a plain dict (JSON-ready)."""
        return asdict(self.options)


def resolve_options(options: AnalysisOptions | None, solver: str | None = None) -> AnalysisOptions:
    """``options`` (default ``AnalysisOptions()``) with ``solver``, if given, in place of its own."""
    options = options or AnalysisOptions()
    if solver is not None and solver != options.solver:
        options = AnalysisOptions(**{**asdict(options), "solver": solver})
    return options


def physical_limits(options: AnalysisOptions) -> PhysicalLimits:
    """Bounds a log must respect to be analysed with ``options``.

    The roll and wheel-rate bounds and the shortest median step are those of
    :class:`~zmp_analysis.io.units.PhysicalLimits`; the longest gap between two
    stamps is half the period of the low-pass cutoff
    (:func:`~zmp_analysis.io.units.max_time_step_for`), the most that linear
    interpolation across a gap can stand in for (without a filter, the
    default :data:`~zmp_analysis.io.units.MAX_TIME_STEP_S`). With ``"auto"`` the
    limit is that of the lowest cutoff the choice can make
    (:data:`~zmp_analysis.analysis.cutoff.AUTO_MIN_HZ`); the choice itself then stays
    below ``0.5 / largest gap``.
    """
    if options.cutoff_hz is None:
        max_step_s = MAX_TIME_STEP_S
    elif options.cutoff_hz == cutoff.AUTO:
        max_step_s = max_time_step_for(cutoff.AUTO_MIN_HZ)
    else:
        max_step_s = max_time_step_for(options.cutoff_hz)
    return PhysicalLimits(max_time_step_s=max_step_s)


def is_long_log(path, threshold: int | None = None) -> bool:
    """True if the file has more lines than ``threshold`` (default
    :data:`~zmp_analysis.analysis.chunks.LONG_LOG_SAMPLES`): ``analyze`` streams it.

    Lines are counted at disk speed, and only for files of more than 16 bytes
    per line at the threshold; counting stops at a block of more than
    :data:`~zmp_analysis.io.rawfile.MAX_LINE_BYTES` without a line break (no log
    has such a line: the reader refuses the file there). A file that cannot
    be read counts as short (reading it then gives the error).
    """
    threshold = chunks.LONG_LOG_SAMPLES if threshold is None else threshold
    try:
        if os.path.getsize(path) <= 16 * threshold:
            return False
        count = 0
        with open(path, "rb") as fh:
            while data := fh.read(8 * 2**20):
                found = data.count(b"\n")
                if not found and len(data) > MAX_LINE_BYTES:
                    break
                count += found
                if count > threshold:
                    return True
        return False
    except OSError:
        return False


def _check_chunk_samples(chunk_samples) -> None:
    if chunk_samples is not None and (isinstance(chunk_samples, bool) or not isinstance(chunk_samples, int)
                                      or chunk_samples < 1):
        raise ValueError(f"chunk_samples must be an integer >= 1 or None, got {chunk_samples!r}")


def analyze(
    log: LogData | str | Path,
    *,
    robot: Robot | str | Path | None = None,
    options: AnalysisOptions | None = None,
    solver: str | None = None,
    aliases=None,
    strict: bool = False,
    topics=None,
    min_samples: int = 10,
    chunk_samples: int | None = None,
    progress: Callable[[float], object] | None = None,
) -> Analysis:
    """Replay a log and compute reaction forces, ZMP and margin.

    Parameters
    ----------
    log : LogData or path
        The log, or a path to read; either is held to the :func:`physical_limits`
        of the options (a log no motion of the robot can produce is a
        :class:`~zmp_analysis.errors.LogFormatError`, with the message reading
        the path gives; :meth:`~zmp_analysis.io.logfile.LogData.check_limits`). A path to a file of
        more than :data:`~zmp_analysis.analysis.chunks.LONG_LOG_SAMPLES` lines
        is streamed (see the module notes).
    robot : Robot or path, optional
        Robot description; default the bundled PR1.
    options : AnalysisOptions, optional
        Filtering, rate, solver and flag thresholds.
    solver : {"exudyn", "exudyn-dynamic", "newton-euler"}, optional
        Overrides ``options.solver``.
    aliases : mapping or path-like, optional
        Column aliases for reading a path (:func:`~zmp_analysis.io.logfile.read_log`).
    strict : bool
        Reading a path: refuse unknown columns and aliases naming no column
        (default: dropped and ignored, with a notice on stderr).
    topics : path-like, mapping or TopicMap, optional
        The topic map of a bag (a rosbag2 directory, ``.mcap``, ``.db3`` or
        ROS 1 ``.bag``; :func:`~zmp_analysis.io.bags.read_bag`); ignored for
        CSV and Parquet logs. A bag or a Parquet log is read whole.
    min_samples : int
        Fewest samples a log read from a path may have [-].
    chunk_samples : int, optional
        Stream the log in chunks of this many kept samples (a log of at most
        that many grid samples is one chunk, held). Default: one chunk, or
        :data:`~zmp_analysis.analysis.chunks.DEFAULT_CHUNK_SAMPLES` for a long
        file.
    progress : callable, optional
        Called with the fraction done (0..1) during the solve (a streamed
        analysis: during the validation and each pass over the chunks).

    Returns
    -------
    Analysis
        Held (one chunk: the whole timeseries) or streamed.
    """
    options = resolve_options(options, solver)
    _check_chunk_samples(chunk_samples)
    limits = physical_limits(options)
    if isinstance(log, LogData):
        log.check_limits(limits)  # as a read of the path does
    else:
        if log_format(log) != "csv" or (chunk_samples is None and not is_long_log(log)):
            log = read_log(log, aliases=aliases, min_samples=min_samples, limits=limits, strict=strict,
                           topics=topics)
        else:
            scan = None if progress is None else (lambda f: progress(_SCAN_SHARE * f))
            log = LogStream(log, aliases=aliases, min_samples=min_samples, limits=limits, progress=scan,
                            keep_columns=_SPECTRUM_COLUMNS, strict=strict)
            chunk_samples = chunks.DEFAULT_CHUNK_SAMPLES if chunk_samples is None else chunk_samples
    if not isinstance(robot, Robot):
        robot = load_robot(robot)
    spectrum_log = log if isinstance(log, LogData) else LogData(log.kept, log.metadata, log.path)
    check = cutoff.assess(spectrum_log, robot, options.cutoff_hz, grid_rate_hz=options.rate_hz)
    del spectrum_log
    if not isinstance(log, LogData):
        log.release_kept()  # the spectrum's columns: 32 bytes a sample, read by the check only
    if chunk_samples is not None and chunks.grid_size(log, options.rate_hz) > chunk_samples:
        return Analysis(log, robot, options, filter_check=check, cutoff_hz=check.cutoff_hz,
                        chunk_samples=chunk_samples, progress=progress)
    if not isinstance(log, LogData):
        log = LogData(pd.concat(list(log.blocks()), ignore_index=True), log.metadata, log.path)
    timing: dict = {}
    ((chunk, ts),) = chunks.iter_timeseries(
        log, robot, solver=options.solver, cutoff_hz=check.cutoff_hz, rate_hz=options.rate_hz,
        chunk_samples=None, replay_jobs=options.replay_jobs, progress=progress, timing=timing)
    return Analysis(log, robot, options, filter_check=check, cutoff_hz=check.cutoff_hz,
                    trajectory=chunk.trajectory, timeseries=ts, solve_seconds=timing["solve_seconds"])
