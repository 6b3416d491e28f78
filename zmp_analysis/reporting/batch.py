"""Reports for many logs: serial, on a process pool, or on a dask.distributed cluster.

:func:`run_batch` expands paths, directories and glob patterns into log files,
analyses each (:func:`~zmp_analysis.analysis.pipeline.analyze`,
:func:`~zmp_analysis.analysis.events.find_events`,
:func:`~zmp_analysis.reporting.report.write_report`) and writes, next to the report
directories, an ``index.html`` and a ``summary.csv`` across all logs.

A log that fails is listed with its one-line error and does not stop the
others, nor does a worker process that dies (a crash in native code, the
out-of-memory killer, a SIGKILL): on a process pool, the logs that were not
started are resubmitted to a fresh pool, and each log that was being analysed
when the pool broke is rerun alone in its own process, so that only a log
whose own process dies is marked failed ("worker process died"). Workers receive only paths and options and build their own robot
model, so nothing unpicklable (and no exudyn object) crosses a process
boundary. ``summary.csv`` is deterministic: rows sorted by report name, no
wall-clock quantities, so the same batch gives the same file whatever the
number of workers.

An interrupted batch (Ctrl-C, SIGTERM, SIGHUP) stops at once: no new log is
started, the workers are terminated (they also end by themselves when the
main process dies), the temporaries of unfinished reports are removed, and
neither ``index.html`` nor ``summary.csv`` is written; the reports already
complete stay. On a dask cluster the batch's futures are cancelled.
"""

from __future__ import annotations

import contextlib
import csv
import functools
import glob
import hashlib
import io
import math
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import time
import uuid
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field, replace
from pathlib import Path

from zmp_analysis.io.files import clean_stale, forking, init_worker, raise_if_interrupted, stop_processes, write_atomic
from zmp_analysis.errors import ZmpError, one_line
from zmp_analysis.analysis.events import FLAG_KINDS, find_events
from zmp_analysis.reporting.summary import build_summary
from zmp_analysis.analysis.pipeline import AnalysisOptions, analyze
from zmp_analysis.reporting.html import mm, num, render
from zmp_analysis.reporting.report import safe_name, write_report
from zmp_analysis.model import load_robot

__all__ = ["SUMMARY_COLUMNS", "DEFAULT_SCHEDULER_TIMEOUT_S", "LogOutcome", "BatchResult", "expand_paths",
           "process_log", "report_names", "run_batch"]

#: Seconds a dask batch waits for a worker to join (at the start, and after
#: every worker was lost) before it gives up.
DEFAULT_SCHEDULER_TIMEOUT_S = 30.0

#: Seconds allowed to connect to a dask scheduler (an unreachable address is
#: reported after this long, not after dask's default 30 s).
SCHEDULER_CONNECT_TIMEOUT_S = 5.0

#: Names in a batch output directory that are not reports.
RESERVED_NAMES = frozenset({"index.html", "summary.csv"})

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
)

_GLOB_CHARS = set("*?[")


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
            )
        return row


@dataclass
class BatchResult:
    """Outcome of :func:`run_batch`.

    Attributes
    ----------
    out_dir : Path
        Output directory.
    outcomes : list of LogOutcome
        One per log, sorted by name.
    index_path, summary_path : Path
        ``index.html`` and ``summary.csv`` in ``out_dir``.
    """

    out_dir: Path
    outcomes: list[LogOutcome] = field(default_factory=list)
    index_path: Path | None = None
    summary_path: Path | None = None

    @property
    def succeeded(self) -> list[LogOutcome]:
        """Logs whose report was written."""
        return [o for o in self.outcomes if o.ok]

    @property
    def failed(self) -> list[LogOutcome]:
        """Logs that failed (the CLI exits 1 if this is not empty)."""
        return [o for o in self.outcomes if not o.ok]

    @property
    def flagged(self) -> list[LogOutcome]:
        """Logs with at least one flag."""
        return [o for o in self.outcomes if o.flag_count]

    @property
    def n_total(self) -> int:
        return len(self.outcomes)

    @property
    def n_ok(self) -> int:
        return len(self.succeeded)

    @property
    def n_failed(self) -> int:
        return len(self.failed)

    @property
    def n_flagged(self) -> int:
        return len(self.flagged)

    def describe(self) -> str:
        """A few lines for a terminal: counts, the index, and each failure."""
        lines = [
            f"{self.n_total} log(s): {self.n_ok} ok, {self.n_failed} failed, {self.n_flagged} with flags -> {self.index_path}"
        ]
        lines += [f"  failed {o.name}: {o.error}" for o in self.failed]
        return "\n".join(lines)


def expand_paths(specs, exclude_dir=None) -> list[Path]:
    """Log files named by paths, directories (their ``*.csv``) and glob patterns.

    Parameters
    ----------
    specs : path or iterable of paths/patterns
    exclude_dir : path, optional
        A batch output directory: its ``summary.csv`` and the files of its
        report directories are not taken from directories and patterns (a
        file named explicitly still is).

    Returns
    -------
    list of Path
        Each file once, in the order given (directory and pattern matches sorted).

    Raises
    ------
    FileNotFoundError
        A path that does not exist, or a directory or pattern that matches no file.
    """
    if isinstance(specs, (str, Path)):
        specs = [specs]
    seen: set[Path] = set()
    out: list[Path] = []
    own = Path(exclude_dir).resolve() if exclude_dir is not None else None

    def is_output(p: Path) -> bool:
        if own is None:
            return False
        r = p.resolve()
        if r == own / "summary.csv":
            return True
        # A report directory's timeseries.csv, under a recursive pattern.
        return r.parent.parent == own and (r.parent / "report.html").is_file()

    for spec in specs:
        text = str(spec)
        path = Path(text)
        if path.is_dir():
            found = sorted(p for p in path.glob("*.csv") if p.is_file() and not is_output(p))
            if not found:
                raise FileNotFoundError(f"batch: directory {text} contains no *.csv log")
        elif path.is_file():
            found = [path]
        elif _GLOB_CHARS & set(text):
            found = sorted(Path(p) for p in glob.glob(text, recursive=True)
                           if Path(p).is_file() and not is_output(Path(p)))
            if not found:
                raise FileNotFoundError(f"batch: pattern {text!r} matches no file")
        else:
            raise FileNotFoundError(f"batch: no such file or directory: {text}")
        for p in found:
            key = p.resolve()
            if key not in seen:
                seen.add(key)
                out.append(p)
    return out


def _report_stem(stem: str) -> str:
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


def report_names(paths, reserved=RESERVED_NAMES) -> list[str]:
    """Report directory names for ``paths``, distinct from each other and from ``reserved``.

    Each is the log's stem (made safe by :func:`_report_stem`); a name taken
    by an earlier log (two ``run.csv`` in different directories) or reserved
    (``index.html``, ``summary.csv``) gets ``-2``, ``-3``, ... appended.
    Names are compared case-insensitively, so that no two reports share a
    directory on a case-insensitive file system.

    Parameters
    ----------
    paths : iterable of path
        Log files, in the order their names are given out.
    reserved : iterable of str
        Names no report may take.

    Returns
    -------
    list of str
        One name per path, in order.
    """
    names, used = [], {r.casefold() for r in reserved}
    for p in paths:
        base = _report_stem(Path(p).stem)
        name, k = base, 2
        while name.casefold() in used:
            name, k = f"{base}-{k}", k + 1
        used.add(name.casefold())
        names.append(name)
    return names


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


def _robot(robot_path):
    """The robot of a batch, loaded once per process: meshes and mass properties
    are the same for every log, and loading them is most of a short log's cost."""
    return _robot_cached(_robot_key(robot_path))


def process_log(path, out_dir, options: AnalysisOptions | None = None, robot_path=None, name: str | None = None) -> LogOutcome:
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
        process that does the work, once per process (:func:`_robot`).
    name : str, optional
        Report directory name (default the log's stem).

    Returns
    -------
    LogOutcome
        Failed (``ok=False``) with the one-line message for any exception
        raised while reading, analysing or writing; a :class:`ZmpError` is the
        expected kind (a malformed log), anything else is reported with its
        class name so it is not mistaken for a bad log.
    """
    path = Path(path)
    name = name or _report_stem(path.stem)
    try:
        robot = _robot(robot_path)
        analysis = analyze(path, robot=robot, options=options or AnalysisOptions())
        events = find_events(analysis)
        summ = build_summary(analysis, events)
        report = write_report(analysis, events, out_dir, name=name, summ=summ)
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


def _progress(total: int, enabled: bool):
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


def _init_pool_worker(started, parent_pid: int) -> None:
    global _STARTED
    init_worker(parent_pid)
    _STARTED = started


def _pool_task(slot: int, args) -> LogOutcome:
    _STARTED[slot] = os.getpid()
    return process_log(*args)


def _isolated_task(conn, args, parent_pid: int) -> None:
    init_worker(parent_pid)
    outcome = process_log(*args)
    conn.send(outcome)
    conn.close()


def _run_isolated(tasks, indices, jobs: int, ctx, on_done) -> None:
    """Run each task in its own process (``jobs`` at a time); a task whose
    process dies is reported as failed with the process's exit status."""
    queue = list(indices)
    running: dict = {}
    try:
        while queue or running:
            raise_if_interrupted()
            while queue and len(running) < jobs:
                i = queue.pop(0)
                recv, send = ctx.Pipe(duplex=False)
                proc = ctx.Process(target=_isolated_task, args=(send, tasks[i], os.getpid()),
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


def _run_pool(tasks, jobs: int, ctx, on_done) -> None:
    """Run the tasks on process pools, surviving workers that die.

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
            initargs=(started, os.getpid()),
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
        _run_isolated(tasks, suspects, jobs, ctx, on_done)
        pending = fresh


def _abort_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel what a pool has not started and terminate its workers now."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    stop_processes(processes)


def _dask_client(scheduler, timeout_s: float):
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


def _dask(client, own: bool, tasks, on_done, timeout_s: float):
    """Run the tasks on a dask cluster; give up when it has had no worker for ``timeout_s`` [s]."""
    import distributed

    futures = {}
    try:
        tag = uuid.uuid4().hex[:8]
        for args in tasks:
            fut = client.submit(process_log, *args, key=f"zmp-{args[4]}-{tag}", pure=False)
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


def run_batch(
    paths,
    out_dir,
    options: AnalysisOptions | None = None,
    jobs: int = 1,
    scheduler=None,
    progress: bool = True,
    robot_path=None,
    mp_context=None,
    scheduler_timeout_s: float = DEFAULT_SCHEDULER_TIMEOUT_S,
) -> BatchResult:
    """Analyse many logs and write their reports, an ``index.html`` and a ``summary.csv``.

    Parameters
    ----------
    paths : path, pattern, or iterable of them
        Log files, directories (their ``*.csv``) and glob patterns.
    out_dir : path
        Output directory (created if missing, once the work can start):
        ``<name>/report.html`` per log (names from :func:`report_names`),
        ``index.html`` and ``summary.csv``.
    options : AnalysisOptions, optional
        Analysis options and flag thresholds for every log.
    jobs : int, default 1
        Worker processes (``concurrent.futures.ProcessPoolExecutor`` if > 1).
        A worker that dies fails only the log it was analysing (found by
        rerunning the logs in flight each in its own process), with
        ``error_type`` ``"WorkerDied"`` and its exit code or signal.
    scheduler : str or distributed.Client or cluster, optional
        A dask.distributed scheduler address (or a client, or a cluster such
        as ``LocalCluster``): one task per log on that cluster; ``jobs`` is
        then ignored. Needs the ``distributed`` extra, and workers that can
        import zmp_analysis and reach the logs and ``out_dir`` on a shared
        file system.
    progress : bool, default True
        Show a progress bar (only when stderr is a terminal).
    robot_path : path, optional
        Robot description TOML for every log (default the bundled robot).
    mp_context : multiprocessing context, optional
        Start method of the worker processes with ``jobs > 1`` (default
        multiprocessing's default).
    scheduler_timeout_s : float, default DEFAULT_SCHEDULER_TIMEOUT_S
        With ``scheduler``: how long [s] to wait for a worker to join, at the
        start and whenever the cluster has lost all its workers, before
        failing with a :class:`ZmpError`. Connecting to the scheduler itself
        is given at most :data:`SCHEDULER_CONNECT_TIMEOUT_S`.

    Returns
    -------
    BatchResult

    Raises
    ------
    FileNotFoundError
        A path or pattern matches no file.
    ZmpError
        ``scheduler`` given but dask.distributed is not installed, the
        scheduler cannot be reached or has no worker in time, or ``out_dir``
        is not a directory.
    ValueError
        ``jobs < 1``.
    KeyboardInterrupt
        Interrupted (:class:`zmp_analysis.io.files.Interrupted` for SIGTERM and
        SIGHUP under :func:`zmp_analysis.io.files.interruptible`): the workers
        are stopped, unfinished reports' temporaries removed, and no index
        written.
    """
    if int(jobs) != jobs or jobs < 1:
        raise ValueError(f"batch: jobs must be a positive integer, got {jobs!r}")
    out = Path(out_dir)
    if os.path.lexists(out) and not out.is_dir():
        raise ZmpError(f"batch: output directory {out} exists and is not a directory")
    files = expand_paths(paths, exclude_dir=out)
    names = report_names(files)
    options = options or AnalysisOptions()
    if (jobs > 1 or scheduler is not None) and options.replay_jobs > 1:
        # The logs already run side by side: one process per replay.
        options = replace(options, replay_jobs=1)
    # A bad robot description fails the batch once, up front, before any
    # output exists (and the serial path reuses this load for every log).
    _robot(robot_path)
    out_abs = str(out.resolve())
    robot_arg = None if robot_path is None else str(Path(robot_path).resolve())
    # Absolute paths: workers of a cluster need not share the caller's cwd.
    tasks = [(str(p.resolve()), out_abs, options, robot_arg, n) for p, n in zip(files, names)]

    outcomes: list[LogOutcome] = []
    # A cluster is checked before anything is created: a batch that cannot
    # start leaves no empty output directory behind.
    client, own_client = _dask_client(scheduler, scheduler_timeout_s) if scheduler is not None else (None, False)
    try:
        out.mkdir(parents=True, exist_ok=True)
        clean_stale(out)  # what a killed earlier run left under temporary names
    except BaseException:
        if own_client:
            client.close()
        raise
    bar = _progress(len(tasks), progress)

    def done(outcome: LogOutcome):
        raise_if_interrupted()
        outcomes.append(outcome)
        if bar is not None:
            bar.update(1)
            if not outcome.ok:
                bar.write(f"failed {outcome.name}: {outcome.error}", file=sys.stderr)

    try:
        if client is not None:
            _dask(client, own_client, tasks, done, scheduler_timeout_s)
        elif jobs == 1 or len(tasks) <= 1:
            for args in tasks:
                done(process_log(*args))
        else:
            ctx = mp_context if mp_context is not None else multiprocessing.get_context()
            _run_pool(tasks, int(jobs), ctx, done)
    except KeyboardInterrupt:
        # The workers are stopped; what they left half-written goes now
        # rather than at the next run (their locks died with them).
        clean_stale(out)
        raise
    finally:
        if bar is not None:
            bar.close()

    # Paths as given by the caller, not the absolute ones sent to the workers.
    given = {n: str(p) for p, n in zip(files, names)}
    for o in outcomes:
        o.path = given.get(o.name, o.path)
    outcomes.sort(key=lambda o: o.name)
    result = BatchResult(out_dir=out, outcomes=outcomes)
    result.summary_path = write_atomic(out / "summary.csv", _summary_csv(outcomes))
    result.index_path = write_atomic(out / "index.html", _index_html(result, options))
    return result


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    return str(value)


def _summary_csv(outcomes: list[LogOutcome]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(SUMMARY_COLUMNS)
    for o in outcomes:
        row = o.row()
        writer.writerow([_cell(row[c]) for c in SUMMARY_COLUMNS])
    return buf.getvalue()


def _index_html(result: BatchResult, options: AnalysisOptions) -> str:
    """The batch's ``index.html``: one row per log with its flags and key numbers."""
    rows = []
    for o in result.outcomes:
        if not o.ok:
            rows.append({"ok": False, "name": o.name, "error": o.error, "path": o.path})
            continue
        r = o.row()
        flags = r["flags"] or 0
        rows.append({
            "ok": True, "name": o.name, "report": o.report, "path": o.path, "flagged": bool(flags),
            "flags": "none" if not flags else ", ".join(f"{r['flags_' + k]} {k}" for k in FLAG_KINDS if r["flags_" + k]),
            "zmp_range": f"{mm(r['zmp_y_min_m'])} … {mm(r['zmp_y_max_m'])}",
            "steady": num(r["steady_zmp_y_max_abs_m"], 1e3, "{:.1f}"),
            "overshoot": num(r["max_overshoot_m"], 1e3, "{:.1f}"),
            "margin": num(r["min_margin_m"], 1e3, "{:.1f}"),
        })
    return render(
        "batch_index.html.j2", rows=rows, n_failed=result.n_failed,
        status=(f"{result.n_total} log(s): {result.n_ok} ok, {result.n_failed} failed, "
                f"{result.n_flagged} with flags"),
        sub=(f"solver {options.solver} · overshoot flag above {options.overshoot_threshold_m * 1e3:g} mm · "
             f"margin flag below {options.margin_threshold_m * 1e3:g} mm"),
    )
