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
whose own process dies is marked failed ("worker process died"); how the
logs run is in :mod:`zmp_analysis.reporting.workers`. ``summary.csv`` is deterministic: rows sorted by report name, no
wall-clock quantities, so the same batch gives the same file whatever the
number of workers.

An interrupted batch (Ctrl-C, SIGTERM, SIGHUP) stops at once: no new log is
started, the workers are terminated (they also end by themselves when the
main process dies), the temporaries of unfinished reports are removed, and
neither ``index.html`` nor ``summary.csv`` is written; the reports already
complete stay. On a dask cluster the batch's futures are cancelled.
"""

from __future__ import annotations

import csv
import glob
import io
import math
import multiprocessing
import os
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

from zmp_analysis.io.files import clean_stale, raise_if_interrupted, write_atomic
from zmp_analysis.errors import ZmpError
from zmp_analysis.io.formats import is_bag, is_log_path
from zmp_analysis.io.rules import load_aliases
from zmp_analysis.io.topics import load_topics
from zmp_analysis.analysis.verdict import SEVERITY, VERDICTS
from zmp_analysis.analysis.pipeline import AnalysisOptions
from zmp_analysis.reporting.html import VERDICT_CLASSES, mm, num, render
from zmp_analysis.reporting.timeseries_file import timeseries_file
from zmp_analysis.reporting.workers import (
    SCHEDULER_CONNECT_TIMEOUT_S,
    SUMMARY_COLUMNS,
    LogOutcome,
    batch_robot,
    dask_client,
    process_log,
    progress_bar,
    report_stem,
    run_dask,
    run_pool,
)

__all__ = ["SUMMARY_COLUMNS", "DEFAULT_SCHEDULER_TIMEOUT_S", "SCHEDULER_CONNECT_TIMEOUT_S", "RESERVED_NAMES",
           "LogOutcome", "BatchResult", "expand_paths", "process_log", "report_names", "run_batch"]

#: Seconds a dask batch waits for a worker to join (at the start, and after
#: every worker was lost) before it gives up.
DEFAULT_SCHEDULER_TIMEOUT_S = 30.0

#: Names in a batch output directory that are not reports.
RESERVED_NAMES = frozenset({"index.html", "summary.csv"})

_GLOB_CHARS = set("*?[")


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
    """Log files named by paths, directories (their logs: ``*.csv``, ``*.parquet``, bags) and glob patterns.

    A rosbag2 directory is one log, named or found (by a pattern or in a
    directory given); so are ``.mcap``, ``.db3`` and ROS 1 ``.bag`` files
    (:func:`~zmp_analysis.io.formats.is_log_path`).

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
        if path.is_file() or (path.is_dir() and is_bag(path)):
            found = [path]
        elif path.is_dir():
            found = sorted(p for p in path.iterdir() if is_log_path(p) and not is_output(p))
            if not found:
                raise FileNotFoundError(f"batch: directory {text} contains no *.csv, *.parquet or bag log "
                                        "(*.mcap, *.db3, *.bag, a rosbag2 directory)")
        elif _GLOB_CHARS & set(text):
            found = sorted(Path(p) for p in glob.glob(text, recursive=True)
                           if (Path(p).is_file() or (Path(p).is_dir() and is_bag(p))) and not is_output(Path(p)))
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


def report_names(paths, reserved=RESERVED_NAMES) -> list[str]:
    """Report directory names for ``paths``, distinct from each other and from ``reserved``.

    Each is the log's stem (made safe by :func:`~zmp_analysis.reporting.workers.report_stem`); a name taken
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
        base = report_stem(Path(p).stem)
        name, k = base, 2
        while name.casefold() in used:
            name, k = f"{base}-{k}", k + 1
        used.add(name.casefold())
        names.append(name)
    return names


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
    aliases=None,
    strict: bool = False,
    payload=None,
    topics=None,
    timeseries_format: str = "csv",
    recording: bool = False,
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
    aliases : mapping or path-like, optional
        Column aliases for every log (``read_log``'s; a TOML file is read once,
        here, and its map sent to the workers).
    strict : bool
        Refuse logs with unknown columns or aliases naming no column.
    payload : mapping, optional
        Keyword arguments of :meth:`~zmp_analysis.model.Robot.with_payload` (a
        point mass added to the robot of every log), or None.
    topics : path-like, mapping or TopicMap, optional
        The topic map of every bag (loaded once, here, and sent to the
        workers); CSV and Parquet logs ignore it.
    timeseries_format : {"csv", "parquet"}
        The timeseries file of every report (``timeseries.csv`` or ``timeseries.parquet``).
    recording : bool
        Also write each log's Rerun recording, ``<name>/replay.rrd``
        (:data:`~zmp_analysis.reporting.report.RECORDING_FILE`; needs rerun-sdk, checked
        before any output exists; a log analysed in chunks gets none).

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
        ``jobs < 1``, or an unknown ``timeseries_format``.
    KeyboardInterrupt
        Interrupted (:class:`zmp_analysis.io.files.Interrupted` for SIGTERM and
        SIGHUP under :func:`zmp_analysis.io.files.interruptible`): the workers
        are stopped, unfinished reports' temporaries removed, and no index
        written.
    """
    # Long by its docstring (the batch's whole contract); the steps are _plan and _collect.
    out, files, names, options, tasks = _plan(paths, out_dir, options, jobs, scheduler, robot_path,
                                              (aliases, strict), payload, topics, timeseries_format, recording)
    # A cluster is checked before anything is created: a batch that cannot
    # start leaves no empty output directory behind.
    client, own_client = dask_client(scheduler, scheduler_timeout_s) if scheduler is not None else (None, False)
    try:
        out.mkdir(parents=True, exist_ok=True)
        clean_stale(out)  # what a killed earlier run left under temporary names
    except BaseException:
        if own_client:
            client.close()
        raise
    if client is not None:
        def run(task, on_done):
            run_dask(client, own_client, task, tasks, on_done, scheduler_timeout_s)
    elif jobs == 1 or len(tasks) <= 1:
        def run(task, on_done):
            for args in tasks:
                on_done(task(*args))
    else:
        def run(task, on_done):
            ctx = mp_context if mp_context is not None else multiprocessing.get_context()
            run_pool(task, tasks, int(jobs), ctx, on_done)
    outcomes = _collect(run, out, len(tasks), progress)

    # Paths as given by the caller, not the absolute ones sent to the workers.
    given = {n: str(p) for p, n in zip(files, names)}
    for o in outcomes:
        o.path = given.get(o.name, o.path)
    outcomes.sort(key=lambda o: o.name)
    result = BatchResult(out_dir=out, outcomes=outcomes)
    result.summary_path = write_atomic(out / "summary.csv", _summary_csv(outcomes))
    result.index_path = write_atomic(out / "index.html", _index_html(result, options))
    return result


def _plan(paths, out_dir, options, jobs, scheduler, robot_path, reading=(None, False), payload=None,
          topics=None, timeseries_format="csv", recording=False):
    """Check the arguments, the robot and the aliases; the output directory, the log files,
    their report names, the options and one task (``process_log``'s arguments) per log."""
    if int(jobs) != jobs or jobs < 1:
        raise ValueError(f"batch: jobs must be a positive integer, got {jobs!r}")
    out = Path(out_dir)
    if os.path.lexists(out) and not out.is_dir():
        raise ZmpError(f"batch: output directory {out} exists and is not a directory")
    timeseries_file(timeseries_format)  # an unknown format fails the batch before any output exists
    if recording:
        from zmp_analysis.reporting.rerun import require_rerun

        require_rerun()  # as must rerun-sdk for the recordings
    files = expand_paths(paths, exclude_dir=out)
    names = report_names(files)
    options = options or AnalysisOptions()
    if (jobs > 1 or scheduler is not None) and options.replay_jobs > 1:
        # The logs already run side by side: one process per replay.
        options = replace(options, replay_jobs=1)
    # A bad robot description fails the batch once, up front, before any
    # output exists (and the serial path reuses this load for every log).
    batch_robot(robot_path, payload)
    payload = None if payload is None else dict(payload)
    aliases = None if reading[0] is None else load_aliases(reading[0], "batch")
    topics = None if topics is None else load_topics(topics)
    out_abs = str(out.resolve())
    robot_arg = None if robot_path is None else str(Path(robot_path).resolve())
    # Absolute paths: workers of a cluster need not share the caller's cwd.
    tasks = [(str(p.resolve()), out_abs, options, robot_arg, n, aliases, bool(reading[1]), payload, topics,
              timeseries_format, bool(recording))
             for p, n in zip(files, names)]
    return out, files, names, options, tasks


def _collect(run, out: Path, total: int, progress: bool) -> list[LogOutcome]:
    """The outcomes of ``run(process_log, on_done)``, with a progress bar; on an
    interrupt, the temporaries of unfinished reports in ``out`` are removed."""
    outcomes: list[LogOutcome] = []
    bar = progress_bar(total, progress)

    def done(outcome: LogOutcome):
        raise_if_interrupted()
        outcomes.append(outcome)
        if bar is not None:
            bar.update(1)
            if not outcome.ok:
                bar.write(f"failed {outcome.name}: {outcome.error}", file=sys.stderr)

    try:
        # process_log looked up here, at run time (tests replace it to make workers die).
        run(process_log, done)
    except KeyboardInterrupt:
        # The workers are stopped; what they left half-written goes now
        # rather than at the next run (their locks died with them).
        clean_stale(out)
        raise
    finally:
        if bar is not None:
            bar.close()
    return outcomes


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


def _index_order(o: LogOutcome) -> tuple:
    """Failed logs first, then by verdict (unsafe first), then by name."""
    verdict = (o.summary or {}).get("verdict")
    rank = VERDICTS.index(verdict) if verdict in VERDICTS else len(VERDICTS)
    return (o.ok, rank, o.name)


def _index_html(result: BatchResult, options: AnalysisOptions) -> str:
    """The batch's ``index.html``: one row per log (failed first, then unsafe, marginal, safe)
    with its verdict, its flags (most serious first) and key numbers."""
    rows = []
    for o in sorted(result.outcomes, key=_index_order):
        if not o.ok:
            rows.append({"ok": False, "name": o.name, "error": o.error, "path": o.path})
            continue
        r = o.row()
        flags = r["flags"] or 0
        rows.append({
            "ok": True, "name": o.name, "report": o.report, "path": o.path, "flagged": bool(flags),
            "verdict": r["verdict"] or "–", "verdict_class": VERDICT_CLASSES.get(r["verdict"], ""),
            "closest": (f"{num(r['closest_margin_m'], 1e3, '{:.1f}')} mm at {num(r['closest_time_s'], 1, '{:.2f}')} s"
                        if r["closest_margin_m"] is not None else "–"),
            "flags": "none" if not flags else ", ".join(f"{r['flags_' + k]} {k}" for k in SEVERITY if r["flags_" + k]),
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
