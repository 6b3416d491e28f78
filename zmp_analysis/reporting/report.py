"""Report of one analysed log: ``report.html``, PNG figures, ``timeseries.csv`` (or ``.parquet``), ``summary.json``.

The report only formats what :mod:`zmp_analysis.analysis.events` and the analysis
computed. ``report.html`` is one self-contained page: inline CSS, figures
embedded as ``data:image/png;base64`` URIs, no script and no reference to the
network, every piece of text from the log HTML-escaped.

Writes are atomic per report: everything goes into a hidden temporary
directory next to the target, ``.<name>.tmp-<token>``, which replaces
``<out_dir>/<name>/`` in one atomic swap only once it is complete. An
interrupted or killed run leaves either the previous report or the new one,
never a half-written ``<name>/``; partial state lives only under the hidden
temporary name, which the next write of that report (or the next batch in the
same directory) removes.

The figures are drawn by :mod:`zmp_analysis.reporting.figures`, the page by
:mod:`zmp_analysis.reporting.html`.
"""

from __future__ import annotations

import json
import math
import re
from concurrent.futures import wait
from pathlib import Path

import numpy as np
import pandas as pd

from zmp_analysis.io.files import atomic_dir, write_synced
from zmp_analysis.analysis.events import Events
from zmp_analysis.reporting.summary import build_summary
from zmp_analysis.reporting.html import render_report
from zmp_analysis.reporting.timeseries_file import (TIMESERIES_FORMATS, timeseries_file, write_timeseries,
                                                     write_timeseries_in_background)

__all__ = ["MAX_PLOT_POINTS", "RECORDING_FILE", "REPORT_FILES", "TIMESERIES_FORMATS", "decimate", "PlotRows",
           "report_files", "report_name", "safe_name", "write_report"]

#: Largest number of points drawn per curve; longer signals are reduced by
#: keeping the minimum and maximum of each bucket, so peaks survive.
MAX_PLOT_POINTS = 4000

#: The Rerun recording a report directory holds when asked for (``batch --rerun``).
RECORDING_FILE = "replay.rrd"

#: Files of a complete report directory (with the default ``timeseries.csv``).
REPORT_FILES = ("report.html", "summary.json", "timeseries.csv", "zmp.png", "forces.png", "roll.png", "support.png",
                "margin.png", "spectrum.png")


def report_files(timeseries_format: str = "csv") -> tuple[str, ...]:
    """Files of a complete report directory whose timeseries is in ``timeseries_format``."""
    name = timeseries_file(timeseries_format)
    return tuple(name if f == "timeseries.csv" else f for f in REPORT_FILES)


def report_name(analysis) -> str:
    """Directory name of an analysis's report: the log file's stem (else the log's name),
    with characters other than letters, digits, ``.``, ``_`` and ``-`` replaced by ``_``."""
    log = getattr(analysis, "log", None)
    path = getattr(log, "path", None)
    raw = Path(path).stem if path is not None else str(getattr(analysis, "name", "log"))
    return safe_name(raw)


def safe_name(raw: str) -> str:
    """``raw`` as one directory level: characters other than letters, digits, ``.``,
    ``_`` and ``-`` replaced by ``_``, leading dots removed (``"log"`` if nothing is left)."""
    name = re.sub(r"[^A-Za-z0-9._-]", "_", str(raw)).lstrip(".")
    return name or "log"


def _bucket_size(n: int, max_points: int) -> int:
    """Samples per plot bucket of a signal of ``n`` samples: ``max_points // 2`` buckets."""
    return int(math.ceil(n / max(1, max_points // 2)))


def _extremes(blocks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index of the minimum and the maximum in each row of ``blocks`` (NaN ignored, all-NaN: 0)."""
    nan = np.isnan(blocks)
    return np.argmin(np.where(nan, np.inf, blocks), axis=1), np.argmax(np.where(nan, -np.inf, blocks), axis=1)


def decimate(t: np.ndarray, y: np.ndarray, max_points: int = MAX_PLOT_POINTS):
    """Reduce a curve to at most ``max_points`` points, keeping each bucket's min and max.

    The buckets are ``max_points // 2`` runs of equal length from the start; the
    samples after the last whole bucket are represented by the last sample.
    """
    n = t.size
    if n <= max_points:
        return t, y
    size = _bucket_size(n, max_points)
    m = (n // size) * size
    imin, imax = _extremes(y[:m].reshape(-1, size))
    base = np.arange(m // size) * size
    idx = np.sort(np.concatenate((base + imin, base + imax)))
    if m < n:
        idx = np.concatenate((idx, [n - 1]))
    idx = np.unique(idx)
    return t[idx], y[idx]


class PlotRows:
    """The rows of a timeseries fed in blocks that :func:`decimate` would keep of any column.

    For each float column, the rows holding its minimum and maximum in each
    of :func:`decimate`'s buckets over the whole signal, and the last row:
    every point the figures draw of a timeseries too long to hold survives
    (the figures then reduce these rows further with ``decimate``).

    Parameters
    ----------
    n_total : int
        Rows of the whole timeseries.
    max_points : int
        As for :func:`decimate`.
    """

    def __init__(self, n_total: int, max_points: int = MAX_PLOT_POINTS) -> None:
        self.keep_all = n_total <= max_points
        self.size = _bucket_size(n_total, max_points)
        self.full = (n_total // self.size) * self.size
        self._parts: list = []
        self._pending = None
        self._last = None

    def add(self, block) -> None:
        """Feed the next rows (a DataFrame indexed by row number, in order)."""
        if self.keep_all:
            self._parts.append(block)
            return
        self._last = block.iloc[-1:]
        data = block if self._pending is None else pd.concat([self._pending, block])
        start = int(data.index[0])
        complete = max(0, (min(int(data.index[-1]) + 1, self.full) - start) // self.size)
        rows = complete * self.size
        if complete:
            head = data.iloc[:rows]
            base = np.arange(complete) * self.size
            picks = [base + i for name in head.columns if head[name].dtype.kind == "f"
                     for i in _extremes(head[name].to_numpy().reshape(complete, self.size))]
            if picks:
                self._parts.append(head.iloc[np.unique(np.concatenate(picks))])
        self._pending = data.iloc[rows:] if start + rows < self.full else None

    def frame(self):
        """The kept rows, in order, with a fresh RangeIndex."""
        parts = list(self._parts)
        if not self.keep_all and self._last is not None:
            parts.append(self._last)
        out = pd.concat(parts)
        return out[~out.index.duplicated()].reset_index(drop=True)


# --- writing --------------------------------------------------------------


def _fill(directory: Path, analysis, events: Events | None, summ: dict | None, recording: bool = False,
          timeseries_format: str = "csv") -> None:
    """Write every report file into ``directory``, each flushed to disk (``report.html`` last).

    The timeseries file comes first: a streamed analysis computes its
    timeseries while it is written (and then has the columns the events and
    the summary read); its figures get the rows :class:`PlotRows` keeps. A
    held one's file is written on other threads while the figures are drawn.
    """
    # Imported here, not at the top: figures draws its curves through this module's decimate.
    from zmp_analysis.reporting import figures as fig
    from zmp_analysis.reporting.rerun import write_recording
    from zmp_analysis.reporting.snapshots import snapshots

    streamed = getattr(analysis, "streamed", False)
    plot = PlotRows(analysis.n_samples) if streamed else None
    ts_name = timeseries_file(timeseries_format)
    if streamed:
        write_timeseries(directory / ts_name, analysis, timeseries_format, on_block=plot.add)
        writing = None
    else:  # held: the file is written on threads of its own while the figures are drawn
        writing = write_timeseries_in_background(directory / ts_name, analysis, timeseries_format)
    try:
        if events is None:
            events = analysis.events
        if summ is None:
            summ = build_summary(analysis, events)
        summ = {**summ, "timeseries_file": ts_name}
        drawn = analysis.with_timeseries(plot.frame()) if streamed else analysis
        ts = drawn.timeseries
        threshold = float(events.parameters["overshoot_threshold_m"])
        figures = {
            "zmp": fig.fig_zmp(ts, events, threshold),
            "forces": fig.fig_forces(ts, events),
            "roll": fig.fig_roll(ts, events),
            "support": fig.fig_support(drawn, events, threshold),
            "margin": fig.fig_margin(ts, events),
        }
        check = getattr(analysis, "filter_check", None)
        if check is not None:
            figures["spectrum"] = fig.fig_spectrum(check, float(events.parameters.get("filtered_threshold_m", 0.005)))
        for key, data in figures.items():
            write_synced(directory / f"{key}.png", data)
        poses = snapshots(analysis, events)  # none for a streamed analysis: it holds no trajectory
        if recording and not streamed:
            write_recording(analysis, events, directory / RECORDING_FILE)
    finally:
        if writing is not None:
            wait([writing])  # the writer is done with the directory, whatever happened here
    if writing is not None:
        writing.result()
    write_synced(directory / "summary.json", json.dumps(summ, indent=2, allow_nan=False) + "\n")
    write_synced(directory / "report.html", render_report(analysis, events, summ, figures, snapshots=poses))


def write_report(
    analysis, events: Events | None, out_dir: Path | str, name: str | None = None, summ: dict | None = None,
    recording: bool = False, timeseries_format: str = "csv",
) -> Path:
    """Write the report of one analysed log into ``out_dir/<name>/``.

    Parameters
    ----------
    analysis : Analysis
        The analysed log, held or streamed (:func:`~zmp_analysis.analysis.pipeline.analyze`).
        Its timeseries is written block by block
        (:meth:`~zmp_analysis.analysis.pipeline.Analysis.timeseries_blocks`),
        so a streamed one is computed once, while its timeseries file is written.
    events : Events or None
        From :func:`~zmp_analysis.analysis.events.find_events` on ``analysis``;
        None: ``analysis.events``, found after the timeseries is written.
    out_dir : path
        Parent directory (created if missing).
    name : str, optional
        Report directory name; default :func:`report_name` (the log's stem).
    summ : dict, optional
        ``build_summary(analysis, events)`` if the caller already has it.
    recording : bool, default False
        Also write the Rerun recording :data:`RECORDING_FILE` into the report
        directory (:func:`zmp_analysis.reporting.rerun.write_recording`; needs
        rerun-sdk). A streamed analysis holds no trajectory and gets none.
    timeseries_format : {"csv", "parquet"}
        ``timeseries.csv`` (nine significant digits, as ``%.9g``) or
        ``timeseries.parquet`` (every float64 exact, the log's metadata in
        the file's key-value metadata): :mod:`zmp_analysis.reporting.timeseries_file`.

    Returns
    -------
    Path
        ``out_dir/<name>/report.html``. Beside it: ``summary.json`` (naming the
        timeseries file in ``timeseries_file``), the timeseries file and the figures ``zmp.png``, ``forces.png``,
        ``roll.png``, ``support.png``, ``margin.png`` (and ``spectrum.png`` with a filter check).

    Notes
    -----
    The files are written into a hidden temporary directory in ``out_dir``
    (``.<name>.tmp-<token>``) that replaces ``<name>`` in one atomic swap
    only when complete (:func:`zmp_analysis.io.files.atomic_dir`). If anything
    fails, the temporary directory is removed and the previous report is left
    untouched; the leftovers of a killed run are removed by the next write of
    the same report.
    """
    timeseries_file(timeseries_format)  # an unknown format is refused before anything is written
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = safe_name(name) if name is not None else report_name(analysis)
    target = out_dir / stem
    with atomic_dir(target) as tmp:
        _fill(tmp, analysis, events, summ, recording, timeseries_format)
    return target / "report.html"
