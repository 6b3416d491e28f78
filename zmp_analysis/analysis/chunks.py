"""The analysis of a log in chunks of samples: grid, overlap, trajectory, solve, timeseries.

:func:`~zmp_analysis.analysis.pipeline.analyze` runs every log through
:func:`iter_timeseries`. A log held in memory is one chunk: the trajectory is
:func:`~zmp_analysis.dynamics.kinematics.prescribe` of the log itself, exactly
as without chunks. A long log is cut into chunks of ``chunk_samples`` kept
samples, each computed from the raw samples around it, so the working set is
one chunk whatever the length of the log.

Grid
----
The uniform grid is the one :func:`~zmp_analysis.dynamics.kinematics.from_samples`
builds for the whole log (:func:`uniform_grid`: the median step stretched to
end on the last stamp, or ``rate_hz``). Resampling is linear interpolation,
local, so a chunk's raw rows give the whole log's resampled values bit for
bit.

Overlap
-------
The zero-phase Butterworth filter and the interpolating splines are global: a
chunk keeps the samples ``[a, b)`` but is computed on ``[a - overlap, b +
overlap)`` with ``prescribe`` itself, so whatever it derives follows exactly.
The overlap (:func:`overlap_samples`) is the length after which the filter's
impulse response stays below :data:`EDGE_DECAY` of its peak, plus
:data:`SPLINE_EDGE_SAMPLES` for the splines' not-a-knot ends. What is left is
the filter's and the spline's round-off (see ``docs/performance.md`` for the
measured agreement). The heading, the wheel angles and the position
(:data:`INTEGRATED_FIELDS`, :data:`POSITION_FIELDS`) start at zero in each
computed chunk; they are continued from the previous chunk's values at sample
``a`` (angles by an offset, the position by the heading offset's rotation and
an offset), so the whole log has one heading and one path.

Solve
-----
Newton–Euler and exudyn's inverse dynamics (``exudyn``) are pointwise in
time: they solve the kept samples only. The time-integrated exudyn replay
(``exudyn-dynamic``) is not: a chunk replays from ``a - MID_LOG_WARMUP_STEPS``
(inside the overlap, where the kinematics are already exact) through the
replay's own start-up, and the warm-up rows are dropped; the first chunk
starts at the log's start as one replay does. Each chunk's exudyn model is
released after its solve.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from zmp_analysis.dynamics import kinematics, newton_euler, zmp
from zmp_analysis.io import LogData
from zmp_analysis.model import Robot

__all__ = [
    "DEFAULT_CHUNK_SAMPLES",
    "LONG_LOG_SAMPLES",
    "EDGE_DECAY",
    "SPLINE_EDGE_SAMPLES",
    "INTEGRATED_FIELDS",
    "POSITION_FIELDS",
    "overlap_samples",
    "uniform_grid",
    "Chunk",
    "iter_chunks",
    "solve",
    "timeseries_of",
    "warmup_steps",
    "iter_timeseries",
    "grid_size",
]

#: Samples kept per chunk of a long log: 2**16 (65.5 s at 1 kHz), many times
#: the overlap at the default cutoff (so the extra kinematics stay a small
#: share), while one chunk's working set stays small; larger chunks gain
#: little speed and cost memory (docs/performance.md).
DEFAULT_CHUNK_SAMPLES = 2**16

#: Logs with more data lines than this are streamed in chunks by ``analyze``
#: (unless ``chunk_samples`` says otherwise). Held whole, a log's memory grows
#: with its length (its text and cells, then the trajectory, the solver's
#: temporaries and the timeseries of every sample); streamed, it is one
#: chunk's working set plus the columns events read (docs/performance.md). The results agree to round-off, so the
#: threshold only trades memory; below it a log is held, which notebooks want
#: (the whole timeseries and trajectory at hand).
LONG_LOG_SAMPLES = 300_000

#: Relative level below which the filter's edge transient counts as decayed
#: (the kinematics' own, which also sets the filter's end extension).
EDGE_DECAY = kinematics.FILTER_DECAY

#: Samples added to the overlap for the quintic splines' end conditions: their
#: influence decays by 0.4306 per knot (the larger root of the quintic
#: B-spline's interpolation recurrence), below EDGE_DECAY after 47 knots.
SPLINE_EDGE_SAMPLES = 64

#: Trajectory fields integrated from zero at the first sample; a chunk
#: continues them by an offset.
INTEGRATED_FIELDS = ("wheel_left_rad", "wheel_right_rad", "yaw_rad")

#: The floor position of the robot-frame origin (world frame), integrated from
#: the heading; a chunk continues it by the rotation of its heading offset.
POSITION_FIELDS = ("x_m", "y_m")


def overlap_samples(dt_s: float, cutoff_hz: float | None) -> int:
    """Samples computed beyond each side of a chunk so that its kept part is exact.

    Parameters
    ----------
    dt_s : float
        Grid step [s].
    cutoff_hz : float or None
        Low-pass cutoff [Hz] (``None``: no filter, only the spline margin).

    Returns
    -------
    int
        The index after which the impulse response of the filter
        (:data:`kinematics.FILTER_ORDER`, at ``cutoff_hz``) stays below
        :data:`EDGE_DECAY` of its peak, plus :data:`SPLINE_EDGE_SAMPLES`. An
        invalid cutoff gives the spline margin only (the kinematics then
        refuse the cutoff with their own message).
    """
    if cutoff_hz is None or not (math.isfinite(cutoff_hz) and 0 < cutoff_hz < 0.5 / dt_s):
        return SPLINE_EDGE_SAMPLES
    return kinematics.filter_decay_samples(dt_s, cutoff_hz) + SPLINE_EDGE_SAMPLES


def uniform_grid(time_s: np.ndarray, rate_hz: float | None) -> tuple[np.ndarray, float]:
    """The uniform grid :func:`~zmp_analysis.dynamics.kinematics.from_samples` builds for ``time_s``.

    Parameters
    ----------
    time_s : (m,) float ndarray
        The log's stamps [s], strictly increasing, at least 4.
    rate_hz : float or None
        Grid rate [Hz]; None: the median step (:func:`kinematics.median_grid`).

    Returns
    -------
    grid : (n,) float ndarray
        Times [s].
    dt_s : float
        Step [s].

    Notes
    -----
    :func:`kinematics.uniform_grid` itself; a rate that is not positive gives an
    empty grid here, which the caller leaves to the kinematics to refuse with
    their message.
    """
    if rate_hz is not None and not (np.isfinite(rate_hz) and rate_hz > 0):
        return np.empty(0), math.nan
    return kinematics.uniform_grid(time_s, rate_hz)


class _RawWindow:
    """Raw samples of a log's blocks covering a moving time window."""

    def __init__(self, blocks: Iterator[pd.DataFrame], columns: tuple[str, ...]) -> None:
        self._blocks = blocks
        self._columns = columns
        self._data = {c: np.empty(0) for c in columns}
        self._done = False

    def take(self, t_lo: float, t_hi: float) -> dict[str, np.ndarray]:
        """Rows from the last with ``t <= t_lo`` to the first with ``t >= t_hi``."""
        while not self._done and (self._data["time_s"].size == 0 or self._data["time_s"][-1] < t_hi):
            block = next(self._blocks, None)
            if block is None:
                self._done = True
                break
            self._data = {c: np.concatenate([self._data[c], block[c].to_numpy(dtype=np.float64)])
                          for c in self._columns}
        t = self._data["time_s"]
        first = max(int(np.searchsorted(t, t_lo, side="right")) - 1, 0)
        if first:
            self._data = {c: v[first:] for c, v in self._data.items()}
            t = self._data["time_s"]
        last = min(int(np.searchsorted(t, t_hi, side="left")) + 1, t.size)
        return {c: v[:last] for c, v in self._data.items()}


@dataclass
class Chunk:
    """One chunk of a log's trajectory.

    Attributes
    ----------
    index : int
        Chunk number (0-based).
    start, stop : int
        Kept samples ``start:stop`` of the whole log's grid.
    warmup : int
        Samples before ``start`` in :attr:`trajectory` (the exudyn warm-up).
    trajectory : Trajectory
        Samples ``start - warmup:stop``, time stamps and integrals those of the
        whole log.
    log : LogData
        The samples the trajectory was prescribed from (for the timeseries'
        logged columns): the log itself for a single chunk, else the log
        resampled onto the grid over the computed range.
    """

    index: int
    start: int
    stop: int
    warmup: int
    trajectory: kinematics.Trajectory
    log: LogData


def _continue_integrals(traj, anchor: int, state: dict[str, float] | None) -> dict[str, np.ndarray]:
    """``traj``'s integrals continued from ``state`` (their values at ``anchor``)."""
    if state is None:
        return {}
    out = {}
    turn = state["yaw_rad"] - float(traj.yaw_rad[anchor])
    for name in INTEGRATED_FIELDS:
        x = np.asarray(getattr(traj, name))
        out[name] = state[name] + (x - x[anchor])
    dx = np.asarray(getattr(traj, POSITION_FIELDS[0]))
    dy = np.asarray(getattr(traj, POSITION_FIELDS[1]))
    dx = dx - dx[anchor]
    dy = dy - dy[anchor]
    c, s = math.cos(turn), math.sin(turn)
    out[POSITION_FIELDS[0]] = state[POSITION_FIELDS[0]] + (c * dx - s * dy)
    out[POSITION_FIELDS[1]] = state[POSITION_FIELDS[1]] + (s * dx + c * dy)
    return out


def iter_chunks(log, robot: Robot, cutoff_hz: float | None, rate_hz: float | None,
                chunk_samples: int | None, warmup: int = 0) -> Iterator[Chunk]:
    """The trajectory of a log, chunk by chunk (see the module notes).

    Parameters
    ----------
    log : LogData or LogStream
        The log: ``time_s`` (every stamp), ``metadata``, ``path`` and
        ``blocks()`` are read.
    robot : Robot
    cutoff_hz, rate_hz : float or None
        As for :func:`kinematics.prescribe`.
    chunk_samples : int or None
        Samples kept per chunk; None: the whole log is one chunk.
    warmup : int
        Samples before each chunk (but the first) to include in its
        trajectory, computed as exactly as the kept ones.

    Yields
    ------
    Chunk
    """
    time_s = log.time_s
    grid, dt = uniform_grid(time_s, rate_hz) if time_s.size >= 4 else (np.empty(0), math.nan)
    n = grid.size
    if chunk_samples is None or n < 4 or n <= chunk_samples:
        # One chunk: the log itself (a log too short for a grid, or a bad rate,
        # is refused by the kinematics with their message).
        whole = log if isinstance(log, LogData) else LogData(
            pd.concat(list(log.blocks()), ignore_index=True), log.metadata, log.path)
        traj = kinematics.prescribe(whole, robot, cutoff_hz=cutoff_hz, rate_hz=rate_hz)
        yield Chunk(index=0, start=0, stop=len(traj), warmup=0, trajectory=traj, log=whole)
        return
    overlap = overlap_samples(dt, cutoff_hz)
    first_block = log.blocks()
    window = None
    state = None
    for index, start in enumerate(range(0, n, chunk_samples)):
        stop = min(n, start + chunk_samples)
        lead = min(warmup, start)
        lo, hi = max(0, start - lead - overlap), min(n, stop + overlap)
        times = grid[lo:hi]
        if window is None:
            head = next(first_block)
            columns = tuple(head.columns)
            window = _RawWindow(_chain(head, first_block), columns)
        raw = window.take(float(times[0]), float(times[-1]))
        resampled = {"time_s": times} | {c: np.interp(times, raw["time_s"], raw[c]) for c in columns[1:]}
        segment = LogData(pd.DataFrame(resampled), log.metadata, log.path)
        traj = kinematics.prescribe(segment, robot, cutoff_hz=cutoff_hz, rate_hz=None)
        if len(traj) != hi - lo:
            raise RuntimeError(f"{log.path}: chunk grid of {len(traj)} samples, expected {hi - lo}")
        anchor = start - lo
        traj = replace(traj, time_s=times, dt_s=dt, **_continue_integrals(traj, anchor, state))
        if stop < n:
            state = {name: float(np.asarray(getattr(traj, name))[stop - lo])
                     for name in INTEGRATED_FIELDS + POSITION_FIELDS}
        yield Chunk(index=index, start=start, stop=stop, warmup=lead,
                    trajectory=traj.slice(anchor - lead, stop - lo), log=segment)


def _chain(first: pd.DataFrame, rest: Iterator[pd.DataFrame]) -> Iterator[pd.DataFrame]:
    yield first
    yield from rest


def solve(traj, robot: Robot, solver: str, progress=None, replay_jobs: int = 1) -> pd.DataFrame:
    """The contact forces of ``traj`` by ``solver`` ("newton-euler", "exudyn" or "exudyn-dynamic").

    "exudyn" is exudyn's inverse dynamics at each sample
    (:func:`~zmp_analysis.dynamics.replay.inverse_dynamics`), "exudyn-dynamic"
    the time-integrated replay (:func:`~zmp_analysis.dynamics.replay.replay`).
    exudyn is imported only when it is the solver; ``replay_jobs > 1`` splits
    either over processes (:func:`~zmp_analysis.dynamics.replay.replay_parallel`).
    """
    if solver == "newton-euler":
        return newton_euler.solve(traj, robot)
    from zmp_analysis.dynamics import replay

    method = "inverse" if solver == "exudyn" else "dynamic"
    if replay_jobs > 1:
        return replay.replay_parallel(traj, robot, replay_jobs, progress=progress, method=method)
    if method == "inverse":
        return replay.inverse_dynamics(traj, robot, progress=progress)
    return replay.replay(traj, robot, progress=progress)


def warmup_steps(solver: str) -> int:
    """Steps a chunk replays before its first kept sample: the time-integrated
    replay's :data:`~zmp_analysis.dynamics.replay.MID_LOG_WARMUP_STEPS`; none for
    Newton–Euler and exudyn's inverse dynamics, which are pointwise in time."""
    if solver != "exudyn-dynamic":
        return 0
    from zmp_analysis.dynamics.replay import MID_LOG_WARMUP_STEPS

    return MID_LOG_WARMUP_STEPS


def _log_column_on_grid(log: LogData, column: str, grid: np.ndarray) -> np.ndarray | None:
    if column not in log.samples.columns:
        return None
    return np.interp(grid, log.samples["time_s"].to_numpy(), log.samples[column].to_numpy())


#: Newton–Euler's total floor wrench columns, not part of the timeseries.
_NE_WRENCH = ("force_x_N", "force_y_N", "force_z_N", "moment_x_Nm", "moment_y_Nm", "moment_z_Nm")


def timeseries_of(forces: pd.DataFrame, traj, log: LogData, robot: Robot) -> pd.DataFrame:
    """The timeseries of :class:`~zmp_analysis.analysis.pipeline.Analysis` from the solver's forces on ``traj``.

    ``log`` holds the samples ``traj`` was prescribed from (a chunk's
    :attr:`Chunk.log`); its logged τ is interpolated onto the grid.
    """
    # The rigid model determines the lateral floor force of the front axle
    # only as the sum over both wheels (fy_front_N); the per-wheel split the
    # replay's constraint choice produces is not physical and is left out.
    # Newton–Euler's total floor wrench is the sum of the contact forces it
    # gives already; dropped so that every solver returns the same columns.
    ts = forces.reset_index(drop=True).drop(columns=["fy_left_N", "fy_right_N", *_NE_WRENCH], errors="ignore")
    ts = pd.concat([ts, zmp.zmp_frame(ts)], axis=1)
    grid = traj.time_s
    # The roll the model took from the strokes (the exudyn body's own when
    # available), the logged roll and their difference: a consistency check
    # of a log with both strokes and roll.
    roll_model = ts.pop("roll_model_rad").to_numpy() if "roll_model_rad" in ts.columns else traj.roll_rad
    ts["roll_model_rad"] = roll_model
    ts["roll_logged_rad"] = traj.roll_logged_rad
    ts["roll_residual_rad"] = roll_model - traj.roll_logged_rad
    ts["roll_rate_rad_s"] = traj.roll_rate_rad_s
    ts["roll_acc_rad_s2"] = traj.roll_acc_rad_s2
    ts["v_m_s"] = traj.v_m_s
    ts["yaw_rate_rad_s"] = traj.yaw_rate_rad_s
    ts["turn_demand_m_s2"] = traj.turn_demand_m_s2
    tau = _log_column_on_grid(log, "tau_Nm", grid)
    if tau is not None:
        ts["tau_Nm"] = tau
    ts["actuator_left_m"] = traj.actuator_left_m + traj.actuator_common_m
    ts["actuator_right_m"] = traj.actuator_right_m + traj.actuator_common_m
    ts["actuator_common_m"] = traj.actuator_common_m
    order = ["time_s", "fz_left_N", "fz_right_N", "fz_rear_N", "zmp_x_m", "zmp_y_m", "margin_m", "lift_off"]
    return ts[order + [c for c in ts.columns if c not in order]]


def iter_timeseries(log, robot: Robot, *, solver: str, cutoff_hz: float | None, rate_hz: float | None,
                    chunk_samples: int | None, replay_jobs: int = 1,
                    progress: Callable[[float], object] | None = None,
                    timing: dict | None = None) -> Iterator[tuple[Chunk, pd.DataFrame]]:
    """Each chunk of a log and its timeseries (the kept rows, indexed by grid sample).

    Parameters
    ----------
    log : LogData or LogStream
    robot : Robot
    solver, replay_jobs
        As :class:`~zmp_analysis.analysis.pipeline.AnalysisOptions`.
    cutoff_hz : float or None
        The cutoff in use (already chosen, not ``"auto"``) [Hz].
    rate_hz : float or None
        Grid rate [Hz]; None: the log's median rate.
    chunk_samples : int or None
        Samples kept per chunk; None: one chunk.
    progress : callable, optional
        Called with the fraction of samples done (0..1).
    timing : dict, optional
        Receives ``solve_seconds`` (wall time in the solver) and ``chunks``.

    Yields
    ------
    (Chunk, DataFrame)
        The chunk and the timeseries of its kept samples, in order.
    """
    timing = timing if timing is not None else {}
    timing["solve_seconds"] = 0.0
    timing["chunks"] = 0
    warmup = warmup_steps(solver)
    total = max(1, grid_size(log, rate_hz))
    done = 0
    for chunk in iter_chunks(log, robot, cutoff_hz, rate_hz, chunk_samples, warmup):
        kept = chunk.stop - chunk.start

        def chunk_progress(fraction, done=done, kept=kept):
            if progress is not None:
                progress((done + fraction * kept) / total)

        begin = time.perf_counter()
        forces = solve(chunk.trajectory, robot, solver, progress=chunk_progress, replay_jobs=replay_jobs)
        timing["solve_seconds"] += time.perf_counter() - begin
        traj = chunk.trajectory
        if chunk.warmup:
            forces = forces.iloc[chunk.warmup:].reset_index(drop=True)
            traj = traj.slice(chunk.warmup, len(traj))
        ts = timeseries_of(forces, traj, chunk.log, robot)
        if chunk.start:
            ts.index = pd.RangeIndex(chunk.start, chunk.stop)
        done += kept
        timing["chunks"] += 1
        if progress is not None:
            progress(done / total)
        yield chunk, ts


def grid_size(log, rate_hz: float | None) -> int:
    """Samples of the log's grid (0 for a log too short for one)."""
    time_s = log.time_s
    return uniform_grid(time_s, rate_hz)[0].size if time_s.size >= 4 else 0
