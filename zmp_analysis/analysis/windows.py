"""Steady windows and transients of the turning demand, the first steps of :func:`~zmp_analysis.analysis.events.find_events`.

The turning demand is the lateral acceleration ``v·ω`` of the robot-frame
origin (``turn_demand_m_s2``), derived from the wheel speeds alone and so
independent of the ZMP it is used to judge. The steps, in order:

1. :func:`steady_stretches` segments the demand: stretches in which
   ``|d(vω)/dt|`` (moving-averaged over ``smooth_s``) stays below
   ``demand_rate_tol_m_s3`` for at least ``min_steady_s``, joined across rate
   blips that leave the demand within ``demand_level_tol_m_s2`` of its level;
2. :func:`tile` turns them into steady windows starting ``settle_s`` after the
   preceding demand change, with transients in between: together they tile
   the log;
3. :func:`split_at_disturbances` carves a ``disturbance`` transient out of a
   steady window wherever the roll moves although the demand is constant (a
   push): from the roll rate of the model, not from the ZMP it is judged by;
4. :func:`steady_window` gives each window's statistics (the steady band);
5. :func:`transient` gives each transient's band (the adjacent steady
   windows' range of ``zmp_y``), its ZMP peak and overshoot beyond the band,
   and the roll's step-response metrics (:mod:`zmp_analysis.analysis.steps`).

The thresholds are fields of :class:`~zmp_analysis.analysis.events.EventOptions`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from scipy.ndimage import uniform_filter1d

from zmp_analysis.analysis.steps import StepInfo, step_info

if TYPE_CHECKING:  # for annotations only: events imports this module
    from zmp_analysis.analysis.events import EventOptions

__all__ = [
    "SteadyWindow",
    "Transient",
    "EventSignals",
    "true_runs",
    "merge_close_runs",
    "steady_stretches",
    "tile",
    "split_at_disturbances",
    "steady_window",
    "transient",
]


@dataclass
class SteadyWindow:
    """A stretch of constant turning demand, once the response has settled.

    Attributes
    ----------
    start_s, end_s : float
        Window [s]; ``start_s`` is ``demand_start_s`` or, after a transient,
        the end of that transient's settle allowance.
    demand_start_s : float
        Time the demand became constant [s].
    turn_demand_m_s2 : float
        Mean demand v·ω in the window [m/s^2].
    zmp_y_min_m, zmp_y_max_m, zmp_y_max_abs_m, zmp_y_mean_m : float
        Lateral ZMP statistics over the window [m].
    roll_mean_rad : float
        Mean roll angle [rad].
    min_margin_m : float
        Smallest support margin [m] (NaN if undefined throughout).
    tau_id_mean_Nm : float
        Mean roll moment of the two ball screws, Eq. (1) [N m] (NaN if the
        solver gave none).
    tau_logged_mean_Nm : float
        Mean logged posture input τ [N m] (NaN if the log has none).
    """

    start_s: float
    end_s: float
    demand_start_s: float
    turn_demand_m_s2: float
    zmp_y_min_m: float
    zmp_y_max_m: float
    zmp_y_max_abs_m: float
    zmp_y_mean_m: float
    roll_mean_rad: float
    min_margin_m: float
    tau_id_mean_Nm: float = math.nan
    tau_logged_mean_Nm: float = math.nan

    def __repr__(self) -> str:
        return (f"SteadyWindow({self.start_s:.3f}-{self.end_s:.3f} s, demand {self.turn_demand_m_s2:+.3f} m/s², "
                f"zmp_y {self.zmp_y_min_m * 1e3:+.1f}..{self.zmp_y_max_m * 1e3:+.1f} mm)")


@dataclass
class Transient:
    """A change of turning demand and the response to it.

    Attributes
    ----------
    kind : {"turn-in", "turn-out", "reversal", "change", "disturbance"}
        ``turn-in`` when |v·ω| grows, ``turn-out`` when it shrinks,
        ``reversal`` when it changes sign, ``change`` at the log's edges
        (no steady window on one side) or when |v·ω| ends where it started;
        ``disturbance`` when the demand stayed constant but the roll moved
        (:func:`split_at_disturbances`): there ``demand_end_s`` is the time
        the roll motion fell back below the threshold.
    start_s : float
        Time the demand starts to change [s].
    demand_end_s : float
        Time the demand is constant again [s].
    end_s : float
        End of the transient window: ``demand_end_s + settle_s``, clipped to
        the log and the next change [s].
    turn_demand_before_m_s2, turn_demand_after_m_s2 : float
        Mean demand of the adjacent steady windows [m/s^2] (NaN if none).
    band_low_m, band_high_m : float
        Range of ``zmp_y`` over the adjacent steady windows [m].
    peak_time_s : float
        Time of the ZMP peak [s].
    peak_zmp_y_m : float
        ``zmp_y`` at the peak [m].
    overshoot_m : float
        Distance of the peak beyond the band [m], 0 if inside.
    flagged : bool
        ``overshoot_m > overshoot_threshold_m``.
    roll_initial_rad, roll_final_rad : float
        Mean roll of the previous and next steady window [rad] (at the log's
        edges: the first/last sample of the record).
    roll_overshoot_pct, roll_undershoot_pct : float
        Roll overshoot beyond the final value and undershoot against the step,
        in percent of the roll step (see :class:`StepInfo`).
    roll_peak_rad, roll_peak_time_s : float
        Roll at its largest excursion from the initial value [rad] and the log
        time of it [s].
    roll_rise_time_s, roll_settling_time_s : float
        Rise time (10–90 % by default) and settling time (2 % by default),
        measured from ``start_s`` [s].
    roll_settling_min_rad, roll_settling_max_rad : float
        Roll range after the rise [rad].

    All roll metrics are NaN when the roll step is below ``min_roll_step_rad``.
    """

    kind: str
    start_s: float
    demand_end_s: float
    end_s: float
    turn_demand_before_m_s2: float
    turn_demand_after_m_s2: float
    band_low_m: float
    band_high_m: float
    peak_time_s: float
    peak_zmp_y_m: float
    overshoot_m: float
    flagged: bool
    roll_initial_rad: float = math.nan
    roll_final_rad: float = math.nan
    roll_overshoot_pct: float = math.nan
    roll_undershoot_pct: float = math.nan
    roll_peak_rad: float = math.nan
    roll_peak_time_s: float = math.nan
    roll_rise_time_s: float = math.nan
    roll_settling_time_s: float = math.nan
    roll_settling_min_rad: float = math.nan
    roll_settling_max_rad: float = math.nan

    def __repr__(self) -> str:
        return (f"Transient({self.kind} {self.start_s:.3f}-{self.end_s:.3f} s, zmp_y peak "
                f"{self.peak_zmp_y_m * 1e3:+.1f} mm at {self.peak_time_s:.3f} s, overshoot "
                f"{self.overshoot_m * 1e3:.1f} mm{', flagged' if self.flagged else ''})")

@dataclass(frozen=True)
class EventSignals:
    """The timeseries columns the event steps read, as arrays of one length ``n``.

    Attributes
    ----------
    t : (n,) float
        ``time_s`` [s].
    demand : (n,) float
        ``turn_demand_m_s2``, the turning demand v·ω [m/s^2].
    zy : (n,) float
        ``zmp_y_m`` [m].
    roll : (n,) float
        ``roll_rad`` [rad].
    margin : (n,) float
        ``margin_m`` [m] (NaN where the ZMP is undefined).
    lift : (n,) bool
        ``lift_off``.
    dt : float
        Median sample step [s].
    """

    t: np.ndarray
    demand: np.ndarray
    zy: np.ndarray
    roll: np.ndarray
    margin: np.ndarray
    lift: np.ndarray
    dt: float

    @property
    def n(self) -> int:
        """Number of samples."""
        return self.t.size

    @classmethod
    def from_timeseries(cls, ts: pd.DataFrame) -> EventSignals:
        """The columns of a timeseries (ValueError if one is missing or it has fewer than 2 rows)."""
        t = _column(ts, "time_s").astype(float)
        if t.size < 2:
            raise ValueError(f"find_events: need at least 2 samples, got {t.size}")
        return cls(
            t=t,
            demand=_column(ts, "turn_demand_m_s2").astype(float),
            zy=_column(ts, "zmp_y_m").astype(float),
            roll=_column(ts, "roll_model_rad").astype(float),
            margin=_column(ts, "margin_m").astype(float),
            lift=_column(ts, "lift_off").astype(bool),
            dt=float(np.median(np.diff(t))),
        )


def _column(ts: pd.DataFrame, name: str) -> np.ndarray:
    if name not in ts.columns:
        raise ValueError(f"find_events: timeseries has no column {name!r}")
    return ts[name].to_numpy()


def true_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges ``[i, j)`` of consecutive True values."""
    m = np.concatenate(([False], np.asarray(mask, dtype=bool), [False]))
    d = np.diff(m.astype(np.int8))
    starts = np.flatnonzero(d == 1)
    stops = np.flatnonzero(d == -1)
    return list(zip(starts.tolist(), stops.tolist()))


def merge_close_runs(runs: list[tuple[int, int]], t: np.ndarray, gap_s: float) -> list[tuple[int, int]]:
    """Runs whose samples lie at most ``gap_s`` apart joined into one."""
    merged: list[list[int]] = []
    for i, j in runs:
        if merged and t[i] - t[merged[-1][1] - 1] <= gap_s:
            merged[-1][1] = j
        else:
            merged.append([i, j])
    return [(i, j) for i, j in merged]


def steady_stretches(sig: EventSignals, opts: EventOptions) -> list[tuple[int, int]]:
    """Segment the demand: index ranges ``[i, j)`` in which it is constant for at least ``min_steady_s``.

    Parameters
    ----------
    sig : EventSignals
        The demand ``sig.demand`` [m/s^2] over ``sig.t`` [s].
    opts : EventOptions
        ``smooth_s``, ``demand_rate_tol_m_s3``, ``demand_level_tol_m_s2`` and
        ``min_steady_s`` are read.

    Returns
    -------
    list of (int, int)
        Row ranges of constant demand, in order.
    """
    t, demand, dt = sig.t, sig.demand, sig.dt
    rate = np.gradient(demand, t)
    k = int(round(opts.smooth_s / dt)) if dt > 0 else 0
    if k > 1:
        rate = uniform_filter1d(rate, size=k, mode="nearest")
    quiet = np.abs(rate) <= opts.demand_rate_tol_m_s3
    # Rate blips (sensor noise) that leave the demand at its level are no
    # change: join quiet runs across gaps in which the demand stays within
    # demand_level_tol_m_s2 of the level before.
    runs: list[list[int]] = []
    for i, j in true_runs(quiet):
        if runs:
            i0, j0 = runs[-1]
            level = float(np.mean(demand[i0:j0]))
            if np.max(np.abs(demand[j0:j] - level)) <= opts.demand_level_tol_m_s2:
                runs[-1][1] = j
                continue
        runs.append([i, j])
    return [(i, j) for i, j in runs if t[j - 1] - t[i] >= opts.min_steady_s - 0.5 * dt]


def tile(t: np.ndarray, stretches: list[tuple[int, int]], settle_s: float):
    """Steady windows and transients that tile the log.

    Each stretch becomes a steady window starting ``settle_s`` after the end
    of the preceding demand change; a stretch swallowed by that allowance is
    no steady window and the changes around it form one transient.

    Returns
    -------
    windows : list of (start, stop, demand_start)
        Index range ``[start, stop)`` of each steady window and the index at
        which its demand became constant.
    transients : list of (start, demand_end, stop)
        Index range ``[start, stop)`` of each transient and the index at
        which its demand became constant.
    """
    n = t.size
    windows: list[tuple[int, int, int]] = []
    for i, j in stretches:
        start = i
        if i > 0:
            start = int(np.searchsorted(t, t[i] + settle_s - 1e-9 * max(1.0, abs(t[i]))))
        if start < j:
            windows.append((start, j, i))
    transients: list[tuple[int, int, int]] = []
    prev_stop = 0
    for start, stop, demand_start in windows:
        if start > prev_stop:
            transients.append((prev_stop, max(prev_stop, min(demand_start, start)), start))
        prev_stop = stop
    if prev_stop < n:
        transients.append((prev_stop, n, n))
    return windows, transients


def _roll_rate(sig: EventSignals, opts: EventOptions) -> np.ndarray:
    """|dθ/dt| of the model's roll, moving-averaged over ``smooth_s`` [rad/s]."""
    rate = np.abs(np.gradient(sig.roll, sig.t))
    k = int(round(opts.smooth_s / sig.dt)) if sig.dt > 0 else 0
    return uniform_filter1d(rate, size=k, mode="nearest") if k > 1 else rate


def split_at_disturbances(sig: EventSignals, windows: list[tuple[int, int, int]], opts: EventOptions):
    """Steady windows with the stretches in which the roll moved taken out as ``disturbance`` transients.

    Inside a steady window the demand, and so the lean the controller aims
    for, is constant: a roll rate above ``disturbance_roll_rate_rad_s``
    (moving-averaged over ``smooth_s``) is a response to something else, such
    as a push. Each such episode (episodes closer than ``settle_s`` joined)
    becomes a transient from the last quiet sample before it (rate below a
    tenth of the threshold, at most ``settle_s`` earlier) to ``settle_s``
    after the motion ends. What is left of the window stays steady if it
    lasts ``min_steady_s``; a shorter rest joins the disturbance.

    Parameters
    ----------
    sig : EventSignals
        The roll ``sig.roll`` over ``sig.t``.
    windows : list of (start, stop, demand_start)
        Steady windows from :func:`tile`.
    opts : EventOptions
        ``disturbance_roll_rate_rad_s``, ``smooth_s``, ``settle_s`` and
        ``min_steady_s`` are read.

    Returns
    -------
    windows : list of (start, stop, demand_start)
        The steady windows left, in order.
    disturbances : list of (start, motion_end, stop)
        Index ranges of the disturbance transients and the row where the roll
        motion ended.
    """
    threshold = opts.disturbance_roll_rate_rad_s
    if not math.isfinite(threshold) or not windows:
        return windows, []
    t = sig.t
    rate = _roll_rate(sig, opts)
    min_len = opts.min_steady_s - 0.5 * sig.dt
    kept: list[tuple[int, int, int]] = []
    found: list[list[int]] = []
    for start, stop, demand_start in windows:
        runs = merge_close_runs([(start + i, start + j) for i, j in true_runs(rate[start:stop] > threshold)],
                                t, opts.settle_s)
        cursor, level_start = start, demand_start
        for i, j in runs:
            onset = i
            floor = int(np.searchsorted(t, t[i] - opts.settle_s))
            while onset > max(cursor, floor) and rate[onset - 1] > 0.1 * threshold:
                onset -= 1
            end = min(stop, int(np.searchsorted(t, t[j - 1] + opts.settle_s - 1e-9 * max(1.0, abs(t[j - 1])))))
            if onset > cursor and t[onset - 1] - t[cursor] >= min_len:
                kept.append((cursor, onset, level_start))
            elif found and found[-1][2] == cursor:
                onset = found[-1][0]  # too short to be steady: one disturbance with the previous one
                found.pop()
            else:
                onset = cursor
            found.append([onset, j, end])
            cursor = level_start = end
        if cursor < stop:
            if not runs or t[stop - 1] - t[cursor] >= min_len:
                kept.append((cursor, stop, level_start))
            elif found and found[-1][2] == cursor:
                found[-1][2] = stop
    return kept, [(a, b, c) for a, b, c in found if c > a]


def _mean_of(ts: pd.DataFrame, name: str, rows: slice) -> float:
    """Mean of an optional column over ``rows`` (NaN if the column is absent)."""
    if name not in ts.columns:
        return math.nan
    return float(np.mean(ts[name].to_numpy(dtype=float)[rows]))


def steady_window(ts: pd.DataFrame, sig: EventSignals, start: int, stop: int, demand_start: int) -> SteadyWindow:
    """The statistics of one steady window.

    Parameters
    ----------
    ts : DataFrame
        The timeseries (its optional ``tau_id_Nm`` and ``tau_Nm`` are averaged).
    sig : EventSignals
        Its columns as arrays.
    start, stop : int
        Rows ``[start, stop)`` of the window.
    demand_start : int
        Row at which the window's demand became constant.
    """
    t = sig.t
    sl = slice(start, stop)
    seg_zy, seg_margin = sig.zy[sl], sig.margin[sl]
    finite_zy = np.isfinite(seg_zy).any()
    return SteadyWindow(
        start_s=float(t[start]),
        end_s=float(t[stop - 1]),
        demand_start_s=float(t[demand_start]),
        turn_demand_m_s2=float(np.mean(sig.demand[sl])),
        zmp_y_min_m=float(np.nanmin(seg_zy)) if finite_zy else math.nan,
        zmp_y_max_m=float(np.nanmax(seg_zy)) if finite_zy else math.nan,
        zmp_y_max_abs_m=float(np.nanmax(np.abs(seg_zy))) if finite_zy else math.nan,
        zmp_y_mean_m=float(np.nanmean(seg_zy)) if finite_zy else math.nan,
        roll_mean_rad=float(np.mean(sig.roll[sl])),
        min_margin_m=float(np.nanmin(seg_margin)) if np.isfinite(seg_margin).any() else math.nan,
        tau_id_mean_Nm=_mean_of(ts, "tau_id_Nm", sl),
        tau_logged_mean_Nm=_mean_of(ts, "tau_Nm", sl),
    )


def _transient_kind(before: float, after: float, tol: float) -> str:
    if not (math.isfinite(before) and math.isfinite(after)) or abs(abs(after) - abs(before)) <= tol:
        return "change"
    if abs(before) > tol and abs(after) > tol and np.sign(before) != np.sign(after):
        return "reversal"
    return "turn-in" if abs(after) > abs(before) else "turn-out"


def _band(zy: np.ndarray, start: int, stop: int, neighbours: list[SteadyWindow]) -> tuple[float, float]:
    """Range of ``zmp_y`` over the adjacent steady windows; at the log's edges,
    of the transient's own first and last sample [m]."""
    if neighbours:
        return min(w.zmp_y_min_m for w in neighbours), max(w.zmp_y_max_m for w in neighbours)
    ends = zy[[start, stop - 1]]
    return float(np.nanmin(ends)), float(np.nanmax(ends))


def _peak(sig: EventSignals, start: int, stop: int, band_lo: float, band_hi: float) -> tuple[float, float, float]:
    """Time [s] and ``zmp_y`` [m] of the sample farthest from the band's centre,
    and how far it lies beyond the band [m] (NaN without a finite ZMP)."""
    seg = sig.zy[start:stop]
    centre = 0.5 * (band_lo + band_hi)
    half = 0.5 * (band_hi - band_lo)
    excursion = np.abs(seg - centre)
    if not np.isfinite(excursion).any():
        return float(sig.t[start]), math.nan, math.nan
    p = int(np.nanargmax(excursion))
    return float(sig.t[start + p]), float(seg[p]), max(0.0, float(excursion[p]) - half)


def _roll_fields(info: StepInfo) -> dict:
    """The ``roll_*`` fields of a :class:`Transient` from the roll's step metrics."""
    return {
        "roll_initial_rad": info.initial_value,
        "roll_final_rad": info.steady_state_value,
        "roll_overshoot_pct": info.overshoot_pct,
        "roll_undershoot_pct": info.undershoot_pct,
        "roll_peak_rad": info.peak,
        "roll_peak_time_s": info.peak_time_s,
        "roll_rise_time_s": info.rise_time_s,
        "roll_settling_time_s": info.settling_time_s,
        "roll_settling_min_rad": info.settling_min,
        "roll_settling_max_rad": info.settling_max,
    }


def transient(sig: EventSignals, windows: list[tuple[int, int, int]], steady: list[SteadyWindow],
              rows: tuple[int, int, int], opts: EventOptions) -> Transient:
    """One transient: its band, ZMP peak and overshoot, and the roll's step metrics.

    Parameters
    ----------
    sig : EventSignals
        The timeseries columns as arrays.
    windows : list of (start, stop, demand_start)
        The steady windows' rows, from :func:`tile`.
    steady : list of SteadyWindow
        Their statistics, in the same order.
    rows : (start, demand_end, stop)
        The transient's rows ``[start, stop)`` and the row at which its
        demand became constant, from :func:`tile`.
    opts : EventOptions
        ``overshoot_threshold_m``, ``straight_tol_m_s2`` and the roll metrics'
        ``settling_threshold``, ``rise_time_limits`` and ``min_roll_step_rad``
        are read.
    """
    start, demand_end, stop = rows
    t = sig.t
    before = next((w for w, (s0, s1, _) in zip(steady, windows) if s1 == start), None)
    after_idx = next((q for q, (s0, s1, _) in enumerate(windows) if s0 == stop), None)
    after = steady[after_idx] if after_idx is not None else None
    band_lo, band_hi = _band(sig.zy, start, stop, [w for w in (before, after) if w is not None])
    peak_time, peak_value, overshoot = _peak(sig, start, stop, band_lo, band_hi)
    # Roll from the previous steady value to the next, over the transient
    # and the following steady window (so settling can be observed).
    roll_stop = windows[after_idx][1] if after_idx is not None else stop
    roll_info = step_info(
        t[start:roll_stop],
        sig.roll[start:roll_stop],
        initial_value=before.roll_mean_rad if before is not None else None,
        final_value=after.roll_mean_rad if after is not None else None,
        settling_threshold=opts.settling_threshold,
        rise_time_limits=opts.rise_time_limits,
        min_step=opts.min_roll_step_rad,
    )
    a_before = before.turn_demand_m_s2 if before is not None else math.nan
    a_after = after.turn_demand_m_s2 if after is not None else math.nan
    return Transient(
        kind=_transient_kind(a_before, a_after, opts.straight_tol_m_s2),
        start_s=float(t[start]),
        demand_end_s=float(t[min(max(demand_end, start), sig.n - 1)]),
        end_s=float(t[stop - 1]),
        turn_demand_before_m_s2=a_before,
        turn_demand_after_m_s2=a_after,
        band_low_m=float(band_lo),
        band_high_m=float(band_hi),
        peak_time_s=peak_time,
        peak_zmp_y_m=peak_value,
        overshoot_m=float(overshoot),
        flagged=bool(math.isfinite(overshoot) and overshoot > opts.overshoot_threshold_m),
        **_roll_fields(roll_info),
    )


