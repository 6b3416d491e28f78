"""One log of a batch and where it runs.

:func:`process_log` analyses one log and writes its report, turning any error
into a failed :class:`LogOutcome`. The runners call a task of that shape for
each log: on a process pool that survives dying workers (:func:`run_pool`),
one process per log (:func:`run_isolated`), or on a dask.distributed cluster
(:func:`run_dask`). Workers receive only paths and options and build their own
robot model, so nothing unpicklable (and no exudyn object) crosses a process
boundary. The batch itself (:mod:`zmp_analysis.reporting.batch`) chooses the
runner and writes the index.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import multiprocessing.connection
import os
import signal
import sys
import time
import uuid
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

from zmp_analysis.io.files import forking, init_worker, raise_if_interrupted, stop_processes
from zmp_analysis.errors import ZmpError, one_line
from zmp_analysis.analysis.events import FLAG_KINDS
from zmp_analysis.analysis.pipeline import AnalysisOptions, analyze
from zmp_analysis.model import load_robot
from zmp_analysis.reporting.report import safe_name, write_report
from zmp_analysis.reporting.summary import build_summary

__all__ = ["SCHEDULER_CONNECT_TIMEOUT_S", "SUMMARY_COLUMNS", "LogOutcome", "batch_robot", "dask_client",
           "process_log", "progress_bar", "report_stem", "run_dask", "run_isolated", "run_pool"]

#: Seconds allowed to connect to a dask scheduler (an unreachable address is
#: reported after this long, not after dask's default 30 s).
SCHEDULER_CONNECT_TIMEOUT_S = 5.0

#: Columns of ``summary.csv``, in order.
SUMMARY_COLUMNS = (
    "log",
    "status",
    "error",
    "path",
    "report",
    "samples",
    "duration_s",
    "solver",
    "cutoff_hz",
    "zmp_y_min_m",
    "zmp_y_max_m",
    "steady_zmp_y_max_abs_m",
    "max_overshoot_m",
    "min_margin_m",
    "steady_windows",
    "transients",
    "flags",
    *(f"flags_{kind}" for kind in FLAG_KINDS),
    "verdict",
    "closest_margin_m",
    "closest_time_s",
)


@dataclass
class LogOutcome:
    """Result of one log in a batch.

    Attributes
    ----------
    name : str
        Report directory name (the log's stem, made unique within the batch).
    path : str
        The log file.
    ok : bool
        True if the report was written.
    error : str or None
        One-line error message of a failed log.
    error_type : str or None
        Class name of the error (``LogFormatError``, ...).
    report : str or None
        Path of ``report.html`` relative to the batch output directory.
    summary : dict or None
        The log's ``summary.json`` content (see :func:`zmp_analysis.reporting.summary.build_summary`).
    """

    name: str
    path: str
    ok: bool
    error: str | None = None
    error_type: str | None = None
    report: str | None = None
    summary: dict | None = None

    @property
    def flag_count(self) -> int:
        """Number of flags raised (0 for a failed log)."""
        return len(self.summary["flags"]) if self.summary else 0

    def row(self) -> dict:
        """The log's row of ``summary.csv`` (keys :data:`SUMMARY_COLUMNS`)."""
        row = {key: None for key in SUMMARY_COLUMNS}
        row.update(log=self.name, status="ok" if self.ok else "failed", error=self.error, path=self.path,
                   report=self.report)
        s = self.summary
        if s:
            counts = s.get("flag_counts", {})
            row.update(
                samples=s["samples"],
                duration_s=s["duration_s"],
                solver=s["solver"],
                cutoff_hz=s.get("cutoff_hz"),
                zmp_y_min_m=s["zmp_y_m"]["min"],
                zmp_y_max_m=s["zmp_y_m"]["max"],
                steady_zmp_y_max_abs_m=s.get("steady_zmp_y_max_abs_m"),
                max_overshoot_m=s.get("max_overshoot_m"),
                min_margin_m=s["min_margin_m"],
                steady_windows=len(s["steady_windows"]),
                transients=len(s["transients"]),
                flags=len(s["flags"]),
                **{f"flags_{kind}": counts.get(kind, 0) for kind in FLAG_KINDS},
                verdict=s.get("verdict"),
                closest_margin_m=(s.get("closest_to_tipping") or {}).get("margin_m"),
                closest_time_s=(s.get("closest_to_tipping") or {}).get("time_s"),
            )
        return row


def report_stem(stem: str) -> str:
    """A directory name for a log's stem: the stem itself if it is made of
    ASCII letters, digits, ``.``, ``_`` and ``-`` only; else the stem with the
    other characters replaced by ``_`` and 8 hex digits of the stem's SHA-1
    appended, so that stems differing only in those characters (``café``,
    ``cafè``) keep distinct names."""
    safe = safe_name(stem)
    if safe == stem:
        return safe
    digest = hashlib.sha1(stem.encode("utf-8", "surrogateescape")).hexdigest()[:8]
    return f"{safe}-{digest}"


def _robot_key(robot_path) -> tuple:
    """The robot file and its size and modification time (a changed file is loaded again)."""
    if robot_path is None:
        return (None, 0, 0)
    path = Path(robot_path).resolve()
    try:
        st = path.stat()
    except OSError:
        return (str(path), -1, -1)  # let load_robot report it
    return (str(path), st.st_size, st.st_mtime_ns)


@functools.lru_cache(maxsize=4)
def _robot_cached(key: tuple):
    return load_robot(key[0])


def batch_robot(robot_path, payload=None):
    """The robot of a batch, loaded once per process: meshes and mass properties
    are the same for every log, and loading them is most of a short log's cost.
    ``payload``: keyword arguments of :meth:`~zmp_analysis.model.Robot.with_payload`
    (a point mass added to the loaded robot), or None."""
    robot = _robot_cached(_robot_key(robot_path))
    return robot if payload is None else robot.with_payload(**payload)


def process_log(path, out_dir, options: AnalysisOptions | None = None, robot_path=None, name: str | None = None,
                aliases=None, strict: bool = False, payload=None, topics=None,
                timeseries_format: str = "csv", recording: bool = False) -> LogOutcome:
    """Analyse one log and write its report; errors become a failed outcome.

    Parameters
    ----------
    path : path
        Log file.
    out_dir : path
        Output directory; the report goes to ``out_dir/<name>/``.
    options : AnalysisOptions, optional
        Solver, filter and flag thresholds.
    robot_path : path, optional
        Robot description TOML (default the bundled robot); loaded in the
        process that does the work, once per process (:func:`batch_robot`).
    name : str, optional
        Report directory name (default the log's stem).
    aliases : mapping or path-like, optional
        Column aliases for reading the log (:func:`~zmp_analysis.io.logfile.read_log`).
    strict : bool
        Refuse unknown columns and aliases naming no column (``read_log(..., strict=True)``).
    payload : mapping, optional
        Keyword arguments of :meth:`~zmp_analysis.model.Robot.with_payload`: a
        point mass added to the robot.
    topics : TopicMap, mapping or path-like, optional
        The topic map of a bag (ignored for CSV and Parquet logs).
    timeseries_format : {"csv", "parquet"}
        The report's timeseries file (:func:`~zmp_analysis.reporting.report.write_report`).
    recording : bool
        Also write the log's Rerun recording into its report directory
        (``write_report(..., recording=True)``).

    Returns
    -------
    LogOutcome
        Failed (``ok=False``) with the one-line message for any exception
        raised while reading, analysing or writing; a :class:`ZmpError` is the
        expected kind (a malformed log), anything else is reported with its
        class name so it is not mistaken for a bad log.
    """
    path = Path(path)
    name = name or report_stem(path.stem)
    try:
        robot = batch_robot(robot_path, payload)
        analysis = analyze(path, robot=robot, options=options or AnalysisOptions(), aliases=aliases, strict=strict,
                           topics=topics)
        # Events after the report: a streamed log's timeseries is then computed once, while
        # its timeseries file is written, and the summary is the one in summary.json.
        report = write_report(analysis, None, out_dir, name=name, timeseries_format=timeseries_format,
                              recording=recording)
        summ = build_summary(analysis, analysis.events)
        return LogOutcome(
            name=name,
            path=str(path),
            ok=True,
            report=report.relative_to(Path(out_dir)).as_posix(),
            summary=summ,
        )
    except ZmpError as exc:
        return LogOutcome(name=name, path=str(path), ok=False, error=one_line(exc), error_type=type(exc).__name__)
    except Exception as exc:  # a batch over a fleet must not die on one log
        return LogOutcome(
            name=name, path=str(path), ok=False, error=f"{type(exc).__name__}: {one_line(exc)}",
            error_type=type(exc).__name__,
        )


def progress_bar(total: int, enabled: bool):
    """A tqdm bar over ``total`` logs on stderr, or None if not ``enabled`` or stderr is no terminal."""
    if not (enabled and sys.stderr.isatty()):
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc="logs", unit="log", file=sys.stderr, leave=False)


def _worker_failed(args, exc: BaseException) -> LogOutcome:
    """The outcome of a task whose worker died or was lost (``args`` as sent to it)."""
    return LogOutcome(name=args[4], path=str(args[0]), ok=False,
                      error=f"worker failed: {one_line(exc)}", error_type=type(exc).__name__)


def _worker_died(args, exitcode) -> LogOutcome:
    """The outcome of a log whose own worker process died while analysing it."""
    if exitcode is None:
        how = "exit status unknown"
    elif exitcode < 0:
        try:
            how = f"killed by signal {signal.Signals(-exitcode).name}"
        except ValueError:
            how = f"killed by signal {-exitcode}"
    else:
        how = f"exit code {exitcode}"
    return LogOutcome(name=args[4], path=str(args[0]), ok=False,
                      error=f"worker process died while analysing this log ({how})", error_type="WorkerDied")


# Set in each pool worker: one slot per task of the round, set to the
# worker's pid when the task starts. Plain shared memory (no lock, no pipe),
# so what a worker wrote survives its sudden death.
_STARTED = None
# Set in each pool worker: the function each task calls (process_log's signature).
_TASK = None


def _init_pool_worker(started, parent_pid: int, task) -> None:
    global _STARTED, _TASK
    init_worker(parent_pid)
    _STARTED, _TASK = started, task


def _pool_task(slot: int, args) -> LogOutcome:
    _STARTED[slot] = os.getpid()
    return _TASK(*args)


def _isolated_task(conn, task, args, parent_pid: int) -> None:
    init_worker(parent_pid)
    outcome = task(*args)
    conn.send(outcome)
    conn.close()


def run_isolated(task, tasks, indices, jobs: int, ctx, on_done) -> None:
    """Run ``task(*tasks[i])`` for each of ``indices`` in its own process
    (``jobs`` at a time), handing each :class:`LogOutcome` to ``on_done``; a
    task whose process dies is reported as failed with the process's exit status."""
    queue = list(indices)
    running: dict = {}
    try:
        while queue or running:
            raise_if_interrupted()
            while queue and len(running) < jobs:
                i = queue.pop(0)
                recv, send = ctx.Pipe(duplex=False)
                proc = ctx.Process(target=_isolated_task, args=(send, task, tasks[i], os.getpid()),
                                   name=f"zmp-{tasks[i][4]}")
                with forking():
                    proc.start()
                send.close()
                running[recv] = (i, proc)
            for recv in multiprocessing.connection.wait(list(running)):
                i, proc = running.pop(recv)
                try:
                    outcome = recv.recv()
                except (EOFError, OSError):  # the process died before sending its outcome
                    outcome = None
                except Exception as exc:  # a result that does not unpickle
                    outcome = _worker_failed(tasks[i], exc)
                recv.close()
                proc.join()
                on_done(outcome if outcome is not None else _worker_died(tasks[i], proc.exitcode))
    finally:
        stop_processes([proc for _, proc in running.values()])
        for recv in running:
            recv.close()


def run_pool(task, tasks, jobs: int, ctx, on_done) -> None:
    """Run ``task(*args)`` for each ``args`` of ``tasks`` on process pools,
    surviving workers that die; each :class:`LogOutcome` goes to ``on_done``.

    Tasks are submitted as workers free up (``jobs`` in flight), so an
    interrupt has little to cancel: on any exception (KeyboardInterrupt
    included) the pool's workers are terminated before it propagates.

    When a worker dies, ``ProcessPoolExecutor`` fails every unfinished
    future. Results already received are kept; tasks that no worker had
    started go to a fresh pool; tasks that had started (the one whose worker
    died, and the others in flight, whose workers the broken pool kills) are
    suspects and are rerun each in its own process, where only the culprit
    dies again. Every round finishes at least one task, so this ends.
    """
    pending = list(range(len(tasks)))
    while pending:
        started = ctx.RawArray("l", len(pending))
        unfinished = []
        pool = ProcessPoolExecutor(
            max_workers=min(jobs, len(pending)), mp_context=ctx, initializer=_init_pool_worker,
            initargs=(started, os.getpid(), task),
        )
        try:
            queue = list(enumerate(pending))
            queue.reverse()
            futures: dict = {}
            broken = False
            while queue or futures:
                raise_if_interrupted()
                while queue and not broken and len(futures) < jobs:
                    slot, i = queue.pop()
                    try:
                        with forking():  # submit() starts the worker processes
                            futures[pool.submit(_pool_task, slot, tasks[i])] = (slot, i)
                    except BrokenProcessPool:
                        queue.append((slot, i))
                        broken = True
                if not futures:
                    break
                done, _ = wait(futures, return_when=FIRST_COMPLETED)
                for fut in done:
                    slot, i = futures.pop(fut)
                    try:
                        outcome = fut.result()
                    except BrokenProcessPool:
                        unfinished.append((slot, i))
                        broken = True
                        continue
                    except Exception as exc:  # e.g. a result that does not unpickle
                        outcome = _worker_failed(tasks[i], exc)
                    on_done(outcome)
            unfinished.extend(queue)
        except BaseException:
            _abort_pool(pool)
            raise
        pool.shutdown(wait=True)
        unfinished.sort()
        suspects = [i for slot, i in unfinished if started[slot]]
        fresh = [i for slot, i in unfinished if not started[slot]]
        if not suspects:  # the pool broke with no task running: isolate everything left
            suspects, fresh = fresh, []
        run_isolated(task, tasks, suspects, jobs, ctx, on_done)
        pending = fresh


def _abort_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel what a pool has not started and terminate its workers now."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    stop_processes(processes)


def dask_client(scheduler, timeout_s: float):
    """A connected client and whether it is ours to close; a worker must join within ``timeout_s`` [s]."""
    try:
        import distributed
    except ImportError as exc:
        raise ZmpError(
            "batch: --scheduler needs dask.distributed; install it with pip install 'zmp_analysis[distributed]'"
        ) from exc
    if isinstance(scheduler, distributed.Client):
        client, own = scheduler, False
    else:
        try:
            client = distributed.Client(
                scheduler, timeout=min(timeout_s, SCHEDULER_CONNECT_TIMEOUT_S)
            )
        except (OSError, TimeoutError, ValueError) as exc:
            raise ZmpError(f"batch: cannot reach the dask scheduler {scheduler}: {one_line(exc)}") from None
        own = True
    where = scheduler if isinstance(scheduler, str) else getattr(client.scheduler, "address", "")
    try:
        client.wait_for_workers(1, timeout=timeout_s)
    except (TimeoutError, OSError) as exc:
        if own:
            client.close()
        raise ZmpError(
            f"batch: no dask worker joined the scheduler {where} within {timeout_s:g} s "
            f"(--scheduler-timeout)"
        ) from exc
    except BaseException:
        if own:
            client.close()
        raise
    return client, own


def run_dask(client, own: bool, task, tasks, on_done, timeout_s: float):
    """Run ``task(*args)`` for each ``args`` of ``tasks`` on a dask cluster (closing
    ``client`` after if ``own``); give up when it has had no worker for ``timeout_s`` [s]."""
    import distributed

    futures = {}
    try:
        tag = uuid.uuid4().hex[:8]
        for args in tasks:
            fut = client.submit(task, *args, key=f"zmp-{args[4]}-{tag}", pure=False)
            futures[fut] = args
        pending = set(futures)
        no_worker_since = None
        while pending:
            raise_if_interrupted()
            done, pending = _dask_wait(distributed, pending, 1.0)
            for fut in done:
                args = futures[fut]
                try:
                    outcome = fut.result()
                except Exception as exc:  # worker lost, task cancelled
                    outcome = _worker_failed(args, exc)
                on_done(outcome)
            if done or not pending:
                no_worker_since = None
                continue
            if client.scheduler_info().get("workers"):
                no_worker_since = None
            elif no_worker_since is None:
                no_worker_since = time.monotonic()
            elif time.monotonic() - no_worker_since > timeout_s:
                raise ZmpError(
                    f"batch: the dask cluster has had no worker for {timeout_s:g} s (--scheduler-timeout); "
                    f"{len(pending)} log(s) not analysed"
                )
    except BaseException:
        # Interrupted or given up: nothing of this batch may go on writing reports.
        with contextlib.suppress(Exception):
            client.cancel(list(futures), force=True)
        raise
    finally:
        if own:
            with contextlib.suppress(Exception):
                client.close(timeout=2)


def _dask_wait(distributed, pending, timeout_s: float):
    try:
        done, not_done = distributed.wait(list(pending), timeout=timeout_s, return_when="FIRST_COMPLETED")
    except (TimeoutError, distributed.TimeoutError):
        return set(), set(pending)
    return set(done), set(not_done)
