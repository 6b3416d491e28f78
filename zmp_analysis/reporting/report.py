"""Report of one analysed log: ``report.html``, PNG figures, ``timeseries.csv``, ``summary.json``.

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
import os
import re
from pathlib import Path

import numpy as np

from zmp_analysis.io.files import atomic_dir, write_synced
from zmp_analysis.analysis.events import Events
from zmp_analysis.reporting.summary import build_summary
from zmp_analysis.reporting.html import render_report

__all__ = ["MAX_PLOT_POINTS", "REPORT_FILES", "decimate", "report_name", "safe_name", "write_report"]

#: Largest number of points drawn per curve; longer signals are reduced by
#: keeping the minimum and maximum of each bucket, so peaks survive.
MAX_PLOT_POINTS = 4000

#: Files of a complete report directory.
REPORT_FILES = ("report.html", "summary.json", "timeseries.csv", "zmp.png", "forces.png", "roll.png", "support.png",
                "spectrum.png")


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


def decimate(t: np.ndarray, y: np.ndarray, max_points: int = MAX_PLOT_POINTS):
    """Reduce a curve to at most ``max_points`` points, keeping each bucket's min and max."""
    n = t.size
    if n <= max_points:
        return t, y
    buckets = max(1, max_points // 2)
    size = int(math.ceil(n / buckets))
    m = (n // size) * size
    yb = y[:m].reshape(-1, size)
    filled = np.where(np.isnan(yb), np.inf, yb)
    imin = np.argmin(filled, axis=1)
    imax = np.argmax(np.where(np.isnan(yb), -np.inf, yb), axis=1)
    base = np.arange(yb.shape[0]) * size
    idx = np.sort(np.concatenate((base + imin, base + imax)))
    if m < n:
        idx = np.concatenate((idx, [n - 1]))
    idx = np.unique(idx)
    return t[idx], y[idx]


# --- writing --------------------------------------------------------------


def _fill(directory: Path, analysis, events: Events, summ: dict, timeseries_file=None) -> None:
    """Write every report file into ``directory``, each flushed to disk (``report.html`` last).

    ``timeseries_file``: a complete ``timeseries.csv`` written elsewhere on the
    same file system, moved in instead of writing ``analysis.timeseries``.
    """
    # Imported here, not at the top: figures draws its curves through this module's decimate.
    from zmp_analysis.reporting import figures as fig

    ts = analysis.timeseries
    threshold = float(events.parameters["overshoot_threshold_m"])
    figures = {
        "zmp": fig.fig_zmp(ts, events, threshold),
        "forces": fig.fig_forces(ts, events),
        "roll": fig.fig_roll(ts, events),
        "support": fig.fig_support(analysis, events, threshold),
    }
    check = getattr(analysis, "filter_check", None)
    if check is not None:
        figures["spectrum"] = fig.fig_spectrum(check, float(events.parameters.get("filtered_threshold_m", 0.005)))
    for key, data in figures.items():
        write_synced(directory / f"{key}.png", data)
    if timeseries_file is not None:
        os.replace(timeseries_file, directory / "timeseries.csv")
    else:
        with open(directory / "timeseries.csv", "w", encoding="utf-8", newline="") as fh:
            ts.to_csv(fh, index=False, float_format="%.9g", lineterminator="\n")
            fh.flush()
            os.fsync(fh.fileno())
    write_synced(directory / "summary.json", json.dumps(summ, indent=2, allow_nan=False) + "\n")
    write_synced(directory / "report.html", render_report(analysis, events, summ, figures))


def write_report(
    analysis, events: Events, out_dir: Path | str, name: str | None = None, summ: dict | None = None,
    timeseries_file: Path | str | None = None,
) -> Path:
    """Write the report of one analysed log into ``out_dir/<name>/``.

    Parameters
    ----------
    analysis : Analysis
        The analysed log.
    events : Events
        From :func:`~zmp_analysis.analysis.events.find_events` on ``analysis``.
    out_dir : path
        Parent directory (created if missing).
    name : str, optional
        Report directory name; default :func:`report_name` (the log's stem).
    summ : dict, optional
        ``build_summary(analysis, events)`` if the caller already has it.
    timeseries_file : path, optional
        A complete ``timeseries.csv`` already written in ``out_dir`` (a long
        log's, written chunk by chunk); it is moved into the report instead of
        writing ``analysis.timeseries``, which may then be a reduced frame for
        the figures.

    Returns
    -------
    Path
        ``out_dir/<name>/report.html``. Beside it: ``summary.json``,
        ``timeseries.csv`` and the figures ``zmp.png``, ``forces.png``,
        ``roll.png``, ``support.png``.

    Notes
    -----
    The files are written into a hidden temporary directory in ``out_dir``
    (``.<name>.tmp-<token>``) that replaces ``<name>`` in one atomic swap
    only when complete (:func:`zmp_analysis.io.files.atomic_dir`). If anything
    fails, the temporary directory is removed and the previous report is left
    untouched; the leftovers of a killed run are removed by the next write of
    the same report.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = safe_name(name) if name is not None else report_name(analysis)
    target = out_dir / stem
    with atomic_dir(target) as tmp:
        _fill(tmp, analysis, events, summ if summ is not None else build_summary(analysis, events), timeseries_file)
    return target / "report.html"
