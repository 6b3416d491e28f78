"""The replay of one trajectory cut into parts that worker processes replay side by side.

Two methods: ``"dynamic"``, the time-integrated replay (each part after the
first starts :data:`MID_LOG_WARMUP_STEPS` early and drops those rows), and
``"inverse"``, the per-sample inverse dynamics (samples are independent, so
parts need no warm-up).
"""

from __future__ import annotations

import multiprocessing as mp
import os
from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait
from dataclasses import dataclass

import numpy as np
import pandas as pd

from zmp_analysis.dynamics.replay.inverse import inverse_dynamics
from zmp_analysis.dynamics.replay.run import replay
from zmp_analysis.dynamics.replay.settings import (
    MID_LOG_WARMUP_STEPS,
    MIN_SAMPLES_PER_INVERSE_PART,
    MIN_SAMPLES_PER_PART,
    ReplaySettings,
)
from zmp_analysis.io.files import forking, init_worker, raise_if_interrupted, stop_processes

__all__ = ["METHODS", "ReplayPart", "plan_parts", "replay_parallel"]

#: Values of ``method``: the time-integrated replay, the per-sample inverse dynamics.
METHODS = ("dynamic", "inverse")

#: How often the parent looks at its workers (progress, failures, signals) [s].
_POLL_S = 0.2


@dataclass(frozen=True)
class ReplayPart:
    """One part of a parallel replay, in trajectory samples.

    Attributes
    ----------
    start : int
        First sample replayed: ``keep`` less the warm-up (0 for the first part).
    keep : int
        First sample the part returns; the rows before it are its warm-up.
    stop : int
        End of the part (exclusive), the next part's ``keep``.
    """

    start: int
    keep: int
    stop: int


def plan_parts(n_samples: int, jobs: int, warmup_steps: int = MID_LOG_WARMUP_STEPS,
               min_part_samples: int = MIN_SAMPLES_PER_PART) -> list[ReplayPart]:
    """How :func:`replay_parallel` cuts ``n_samples`` samples for ``jobs`` processes.

    Parameters
    ----------
    n_samples : int
        Length of the trajectory [samples].
    jobs : int
        Processes asked for (>= 1).
    warmup_steps : int
        Samples a part after the first replays before its first kept one
        (:data:`MID_LOG_WARMUP_STEPS` for the time integration, 0 for the
        inverse dynamics).
    min_part_samples : int
        Shortest part (:data:`MIN_SAMPLES_PER_PART` for the time integration,
        :data:`MIN_SAMPLES_PER_INVERSE_PART` for the inverse dynamics).

    Returns
    -------
    list of ReplayPart
        ``min(jobs, n_samples // min_part_samples)`` parts (at least one)
        of nearly equal length that keep consecutive samples. A single part
        means one replay in the calling process: ``jobs`` was 1, or the
        trajectory is shorter than two parts of ``min_part_samples``.
        A caller that wants to say how a replay ran can report ``len`` of this.

    Raises
    ------
    ValueError
        If ``jobs`` is not an integer >= 1.
    """
    if int(jobs) != jobs or jobs < 1:
        raise ValueError(f"replay_parallel: jobs must be an integer >= 1, got {jobs!r}")
    n = int(n_samples)
    jobs = min(int(jobs), max(1, n // max(1, int(min_part_samples))))
    if jobs == 1:
        return [ReplayPart(0, 0, n)]
    bounds = np.linspace(0, n, jobs + 1).round().astype(int)
    return [ReplayPart(max(0, int(a) - int(warmup_steps)), int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]


# A worker's inputs, set in the worker process by _init_part_worker from the
# arguments the pool hands it (inherited with fork, pickled otherwise); the
# parent process never sets it.
_worker_inputs: dict = {}


def _init_part_worker(parent_pid: int, traj, robot, settings: ReplaySettings, progress, method: str = "dynamic") -> None:
    init_worker(parent_pid)
    _worker_inputs.update(traj=traj, robot=robot, settings=settings, progress=progress, method=method)


def _solve_one(traj, robot, settings, method: str, progress=None):
    if method == "inverse":
        return inverse_dynamics(traj, robot, progress=progress)
    return replay(traj, robot, settings, progress=progress)


def _replay_part(index: int, part: ReplayPart) -> pd.DataFrame:
    traj, robot, settings, progress = (_worker_inputs[k] for k in ("traj", "robot", "settings", "progress"))

    def report(fraction: float) -> None:
        progress[index] = fraction

    out = _solve_one(traj.slice(part.start, part.stop), robot, settings, _worker_inputs["method"], progress=report)
    return out.iloc[part.keep - part.start :].reset_index(drop=True)


def _context(start_method: str | None):
    methods = mp.get_all_start_methods()
    if start_method is None:
        # fork: the workers inherit the trajectory and the robot without
        # pickling them; otherwise the platform's default.
        start_method = "fork" if "fork" in methods else methods[0]
    if start_method not in methods:
        raise ValueError(f"replay_parallel: start method {start_method!r} is not available here ({', '.join(methods)})")
    return mp.get_context(start_method)


def replay_parallel(
    traj,
    robot,
    jobs: int,
    settings: ReplaySettings | None = None,
    progress=None,
    *,
    start_method: str | None = None,
    method: str = "dynamic",
    min_part_samples: int | None = None,
) -> pd.DataFrame:
    """:func:`~zmp_analysis.dynamics.replay.replay` with the trajectory cut into parts replayed side by side.

    Part k keeps samples ``[a_k, a_{k+1})`` and is replayed from
    ``a_k − MID_LOG_WARMUP_STEPS`` (after its own pre-roll), the warm-up rows
    dropped; the first part starts at the first sample like ``replay``. The
    kinematics are the whole trajectory's, so the parts join seamlessly: they
    differ from one replay by the Newton tolerance (see the tests). The parts
    are those of :func:`plan_parts`: when that gives one part (``jobs`` is 1,
    or the trajectory is shorter than two parts of ``min_part_samples``)
    this is one solve in the calling process, and no worker is started.

    Parameters
    ----------
    traj, robot, settings, progress
        As for ``replay``; ``progress`` gets the mean fraction of the parts.
    jobs : int
        Number of parts and processes asked for (>= 1).
    start_method : str, optional
        ``multiprocessing`` start method of the workers. Default: ``"fork"``
        where the platform has it (the workers inherit the inputs), else the
        platform's default. The workers get their inputs as arguments either way.
    method : {"dynamic", "inverse"}
        The time-integrated replay (parts with a warm-up, as above) or the
        per-sample inverse dynamics
        (:func:`~zmp_analysis.dynamics.replay.inverse.inverse_dynamics`; parts
        without warm-up, ``settings`` unused). Each inverse-dynamics part
        interpolates over its own roll range, so the parts equal one solve to
        round-off.
    min_part_samples : int, optional
        Shortest part; default :data:`MIN_SAMPLES_PER_PART` (dynamic) or
        :data:`MIN_SAMPLES_PER_INVERSE_PART` (inverse).

    Returns
    -------
    pandas.DataFrame
        As ``replay``.
    """
    if method not in METHODS:
        raise ValueError(f"replay_parallel: method must be one of {', '.join(METHODS)}, got {method!r}")
    if min_part_samples is None:
        min_part_samples = MIN_SAMPLES_PER_PART if method == "dynamic" else MIN_SAMPLES_PER_INVERSE_PART
    parts = plan_parts(len(traj), jobs, MID_LOG_WARMUP_STEPS if method == "dynamic" else 0, min_part_samples)
    if len(parts) == 1:
        return _solve_one(traj, robot, settings, method, progress=progress)
    settings = settings or ReplaySettings()
    ctx = _context(start_method)
    shared = ctx.Array("d", len(parts), lock=False)
    # Workers ignore Ctrl-C and end with this process (init_worker); on any
    # exception here, KeyboardInterrupt and SIGTERM included, they are
    # terminated at once instead of being waited for.
    pool = ProcessPoolExecutor(
        max_workers=len(parts),
        mp_context=ctx,
        initializer=_init_part_worker,
        initargs=(os.getpid(), traj, robot, settings, shared, method),
    )
    try:
        with forking():  # submit() starts the worker processes
            futures = [pool.submit(_replay_part, k, part) for k, part in enumerate(parts)]
        while True:
            raise_if_interrupted()
            _done, running = wait(futures, timeout=_POLL_S, return_when=FIRST_EXCEPTION)
            if progress is not None:
                progress(float(np.mean(shared[:])))
            if not running or any(f.done() and f.exception() is not None for f in futures):
                break
        results = [f.result() for f in futures]
    except BaseException:
        processes = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        stop_processes(processes)
        raise
    else:
        pool.shutdown(wait=True)
    if progress is not None:
        progress(1.0)
    out = pd.concat(results, ignore_index=True)
    out["time_s"] = np.asarray(traj.time_s, float)
    return out
