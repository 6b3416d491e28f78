"""Steady windows, transients and flags from an analysed log.

Windows come from the *turning demand*, the lateral acceleration ``v·ω`` of the
robot-frame origin (``lateral_accel_m_s2``), which is derived from the wheel
speeds alone and so is independent of the ZMP it is used to judge:

* **steady** where ``|d(vω)/dt|`` stays below ``demand_rate_tol_m_s3`` for at
  least ``min_steady_s`` (straight running and standing have ``vω = 0`` and are
  steady too); brief rate excursions during which ``vω`` stays within
  ``demand_level_tol_m_s2`` of the level before do not end a steady stretch;
* **transient** between two steady stretches (turn-in, turn-out, reversal),
  extended by ``settle_s`` after the demand has become constant again, because
  the roll loop and with it the ZMP respond after the demand. Steady windows
  therefore start ``settle_s`` after the end of the preceding demand change;
  steady windows and transients tile the log.

For each transient the **band** is the range of ``zmp_y`` over the adjacent
steady windows (before and after). The **peak** is the sample of the transient
window whose ``zmp_y`` lies farthest from the centre of the band; the
**overshoot** is how far that peak lies beyond the band (0 if inside). The roll
response across the transient, from the mean roll of the previous steady window
to that of the next, is summarised like python-control's ``step_info``
(:class:`StepInfo`).

Flags (:class:`Flag`) are raised for

* ``overshoot`` — a transient whose overshoot exceeds ``overshoot_threshold_m``;
* ``margin`` — an episode with the support margin below ``margin_threshold_m``
  (or undefined: no net normal force);
* ``lift_off`` — an episode with a negative normal force at some wheel;
* ``filtered_content`` — the roll content the low-pass filter removed would
  move the ZMP by more than ``filtered_threshold_m``
  (:mod:`zmp_analysis.analysis.cutoff`); the message names the dominant removed
  frequency and the cutoff that would keep it;
* ``roll_residual`` — an episode in which the roll the model takes from the
  logged ball-screw strokes and the logged roll angle differ by more than
  ``roll_residual_threshold_rad`` (the log contradicts itself).

Consecutive samples (with gaps shorter than ``merge_gap_s``) make one episode
and one flag.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd
from scipy.ndimage import uniform_filter1d

__all__ = [
    "FLAG_KINDS",
    "DEFAULT_OVERSHOOT_THRESHOLD_M",
    "DEFAULT_MARGIN_THRESHOLD_M",
    "DEFAULT_DEMAND_RATE_TOL_M_S3",
    "DEFAULT_DEMAND_LEVEL_TOL_M_S2",
    "DEFAULT_MIN_STEADY_S",
    "DEFAULT_SETTLE_S",
    "DEFAULT_SMOOTH_S",
    "DEFAULT_MERGE_GAP_S",
    "DEFAULT_STRAIGHT_TOL_M_S2",
    "DEFAULT_ROLL_RESIDUAL_THRESHOLD_RAD",
    "DEFAULT_FILTERED_THRESHOLD_M",
    "StepInfo",
    "SteadyWindow",
    "Transient",
    "Flag",
    "Events",
    "step_info",
    "find_events",
    "jsonable",
]

#: Kinds of :class:`Flag`.
FLAG_KINDS = ("overshoot", "steady_band", "margin", "lift_off", "filtered_content", "roll_residual")

#: ZMP movement of the roll content the low-pass filter removed that raises a
#: ``filtered_content`` flag [m]: half the paper's steady band of ±0.01 m, so
#: what the report cannot show is smaller than what it judges.
DEFAULT_FILTERED_THRESHOLD_M = 0.005

#: Difference between the roll given by the logged strokes and the logged roll
#: angle that raises a ``roll_residual`` flag [rad]. 0.01 rad tilts the COM by
#: h·0.01 = 5 mm, half the paper's steady ZMP band: beyond it the two signals
#: disagree by enough to change what the report concludes.
DEFAULT_ROLL_RESIDUAL_THRESHOLD_RAD = 0.01

#: Half-width of the band a steady window's ZMP y should stay in [m]: the
#: paper's steady band of ±0.01 m. Leaving it raises a ``steady_band`` flag
#: (a steady offset, as with a controller that holds θ = 0 in a turn, or the
#: response to a push while the turning demand is constant).
DEFAULT_STEADY_BAND_M = 0.01

#: ZMP overshoot beyond the neighbouring steady band that raises a flag [m]:
#: the paper's steady band of ±0.01 m (also the default of AnalysisOptions).
DEFAULT_OVERSHOOT_THRESHOLD_M = 0.01

#: Support margin below which a ``margin`` flag is raised [m] (also the default of
#: AnalysisOptions.margin_threshold_m).
DEFAULT_MARGIN_THRESHOLD_M = 0.05

#: Largest |d(vω)/dt| still counted as a constant demand [m/s^3]. A turn-in of
#: the bundled scenarios changes vω by a few 0.1 m/s^2 within about a second
#: (rates of order 1 m/s^3); wheel-encoder noise after the 8 Hz replay filter
#: gives rates of order 0.01 m/s^3. 0.05 m/s^3 lies well between the two.
DEFAULT_DEMAND_RATE_TOL_M_S3 = 0.05

#: Largest departure of the demand from the preceding steady level that is
#: still "constant" when only the rate test fails [m/s^2] (sensor noise on the
#: wheel speeds makes brief rate blips). 0.05 m/s^2 would move the balanced
#: ZMP by h·Δ/g ≈ 2.5 mm, a quarter of the steady band; the bundled turns
#: change the demand by 0.6 m/s^2.
DEFAULT_DEMAND_LEVEL_TOL_M_S2 = 0.05

#: Shortest stretch of constant demand that is a steady window [s]: shorter
#: pauses in a manoeuvre are part of the transient around them.
DEFAULT_MIN_STEADY_S = 0.5

#: Time after the demand has become constant that still belongs to the
#: transient [s]: the roll loop of the bundled controller settles (2 %) within
#: about a second after the demand stops changing, and the ZMP peak may fall
#: there.
DEFAULT_SETTLE_S = 1.0

#: Length of the centred moving average applied to d(vω)/dt before the
#: tolerance test [s]; suppresses single noisy samples that would split a
#: steady window.
DEFAULT_SMOOTH_S = 0.1

#: |v·ω| below which the robot counts as running straight [m/s^2] (only used to
#: tell a reversal of the turn from a turn-in/turn-out); wheel-encoder noise
#: gives about 1e-3 m/s^2.
DEFAULT_STRAIGHT_TOL_M_S2 = 0.02

#: Flag episodes separated by less than this are merged into one flag [s], so
#: a signal hovering at a threshold gives one flag, not one per crossing.
DEFAULT_MERGE_GAP_S = 0.1


@dataclass
class StepInfo:
    """Step-response metrics of a signal across a transient.

    The shape follows python-control's ``step_info``, generalised to a step from
    ``initial_value`` to ``steady_state_value`` (python-control assumes the step
    starts at 0). Percentages are of the step size ``|Δ|``. All times are
    measured from the start of the transient, except ``peak_time_s`` which, like
    the ZMP peak time, is a log time. Values are NaN when the step is smaller
    than the ``min_step`` given to :func:`step_info`.

    Attributes
    ----------
    initial_value, steady_state_value : float
        Values before and after the transient (signal units, e.g. [rad]).
    rise_time_s : float
        Time from the first crossing of ``rise_time_limits[0]`` to the first
        crossing of ``rise_time_limits[1]`` of the step [s].
    settling_time_s : float
        Time after which the signal stays within ``settling_threshold·|Δ|`` of
        the steady-state value [s] (NaN if it never settles in the record).
    settling_min, settling_max : float
        Range of the signal after the rise, including the steady-state value.
    overshoot_pct, undershoot_pct : float
        Largest excursion beyond the final value / against the step direction
        before the initial value, in percent of ``|Δ|``.
    peak : float
        Signal value of the largest excursion from the initial value.
    peak_time_s : float
        Log time of that peak [s].
    """

    initial_value: float = math.nan
    steady_state_value: float = math.nan
    rise_time_s: float = math.nan
    settling_time_s: float = math.nan
    settling_min: float = math.nan
    settling_max: float = math.nan
    overshoot_pct: float = math.nan
    undershoot_pct: float = math.nan
    peak: float = math.nan
    peak_time_s: float = math.nan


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
    lateral_accel_m_s2 : float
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
    lateral_accel_m_s2: float
    zmp_y_min_m: float
    zmp_y_max_m: float
    zmp_y_max_abs_m: float
    zmp_y_mean_m: float
    roll_mean_rad: float
    min_margin_m: float
    tau_id_mean_Nm: float = math.nan
    tau_logged_mean_Nm: float = math.nan


@dataclass
class Transient:
    """A change of turning demand and the response to it.

    Attributes
    ----------
    kind : {"turn-in", "turn-out", "reversal", "change"}
        ``turn-in`` when |v·ω| grows, ``turn-out`` when it shrinks,
        ``reversal`` when it changes sign, ``change`` at the log's edges
        (no steady window on one side) or when |v·ω| ends where it started.
    start_s : float
        Time the demand starts to change [s].
    demand_end_s : float
        Time the demand is constant again [s].
    end_s : float
        End of the transient window: ``demand_end_s + settle_s``, clipped to
        the log and the next change [s].
    lateral_accel_before_m_s2, lateral_accel_after_m_s2 : float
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
    lateral_accel_before_m_s2: float
    lateral_accel_after_m_s2: float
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

    @classmethod
    def _roll_fields(cls, info: StepInfo) -> dict:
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


@dataclass
class Flag:
    """Something in the log worth a look.

    Attributes
    ----------
    kind : {"overshoot", "steady_band", "margin", "lift_off", "filtered_content", "roll_residual"}
    time_s : float
        Representative time [s]: the ZMP peak, the smallest margin, the most
        negative normal force.
    value : float
        ``overshoot``: overshoot beyond the band [m]; ``margin``: smallest
        margin [m] (NaN if the ZMP is undefined); ``lift_off``: most negative
        normal force [N]; ``filtered_content``: ZMP movement of the removed
        content [m]; ``roll_residual``: largest roll difference [rad].
    message : str
        One line for a person.
    start_s, end_s : float
        Episode the flag stands for [s].
    unit : str
        Unit of ``value``.
    """

    kind: str
    time_s: float
    value: float
    message: str
    start_s: float
    end_s: float
    unit: str


@dataclass
class Events:
    """Windows, transients and flags of one log.

    Attributes
    ----------
    steady_windows : list of SteadyWindow
    transients : list of Transient
    flags : list of Flag
        Sorted by time.
    parameters : dict
        Thresholds used by :func:`find_events` (name -> value, SI units).
    """

    steady_windows: list[SteadyWindow]
    transients: list[Transient]
    flags: list[Flag]
    parameters: dict

    @property
    def flagged(self) -> bool:
        """True if any flag was raised."""
        return bool(self.flags)

    def flag_counts(self) -> dict[str, int]:
        """Number of flags of each kind in :data:`FLAG_KINDS`."""
        counts = {kind: 0 for kind in FLAG_KINDS}
        for flag in self.flags:
            counts[flag.kind] = counts.get(flag.kind, 0) + 1
        return counts

    def to_dict(self) -> dict:
        """Plain, JSON-ready dict (NaN becomes ``None``)."""
        return jsonable(
            {
                "steady_windows": [asdict(w) for w in self.steady_windows],
                "transients": [asdict(t) for t in self.transients],
                "flags": [asdict(f) for f in self.flags],
                "parameters": dict(self.parameters),
            }
        )

    def to_pandas(self) -> dict[str, pd.DataFrame]:
        """Tables ``steady_windows``, ``transients`` and ``flags``, one row per item."""
        return {
            "steady_windows": pd.DataFrame([asdict(w) for w in self.steady_windows], columns=_names(SteadyWindow)),
            "transients": pd.DataFrame([asdict(t) for t in self.transients], columns=_names(Transient)),
            "flags": pd.DataFrame([asdict(f) for f in self.flags], columns=_names(Flag)),
        }


def _names(cls) -> list[str]:
    return list(cls.__dataclass_fields__)


def jsonable(obj):
    """Recursively convert numpy scalars to Python, NaN/inf to None and complex to [re, im]."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        value = float(obj)
        return value if math.isfinite(value) else None
    if isinstance(obj, complex):
        return [jsonable(obj.real), jsonable(obj.imag)]
    if obj is None or isinstance(obj, str):
        return obj
    return str(obj)


def step_info(
    time_s,
    y,
    initial_value: float | None = None,
    final_value: float | None = None,
    settling_threshold: float = 0.02,
    rise_time_limits: tuple[float, float] = (0.1, 0.9),
    min_step: float = 0.0,
) -> StepInfo:
    """Step-response metrics of a sampled signal, like python-control's ``step_info``.

    Parameters
    ----------
    time_s : (n,) array_like
        Sample times [s]; ``time_s[0]`` is the start of the step.
    y : (n,) array_like
        Response (any unit).
    initial_value : float, optional
        Value before the step; default ``y[0]``.
    final_value : float, optional
        Steady-state value after the step; default ``y[-1]``.
    settling_threshold : float, default 0.02
        Settling band as a fraction of the step size ``|Δ|`` (2 %).
    rise_time_limits : (float, float), default (0.1, 0.9)
        Fractions of the step between which the rise time is measured.
    min_step : float, default 0
        Steps with ``|Δ| <= min_step`` are not steps: every metric is NaN
        except the initial and steady-state values.

    Returns
    -------
    StepInfo

    Notes
    -----
    With ``u = (y − y0)/Δ`` the normalised response: overshoot
    ``= 100·max(0, max u − 1)``, undershoot ``= 100·max(0, −min u)``, the peak
    is the sample of largest ``u``, the settling time is the time of the first
    sample after the last one with ``|u − 1| >= settling_threshold``. For
    ``y0 = 0`` these equal python-control's definitions.
    """
    t = np.asarray(time_s, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape or t.ndim != 1 or t.size == 0:
        raise ValueError(f"step_info: time_s and y must be 1-D of equal length, got {t.shape} and {y.shape}")
    y0 = float(y[0]) if initial_value is None else float(initial_value)
    y1 = float(y[-1]) if final_value is None else float(final_value)
    step = y1 - y0
    info = StepInfo(initial_value=y0, steady_state_value=y1)
    if not (math.isfinite(step) and abs(step) > min_step and step != 0.0):
        return info
    u = (y - y0) / step
    lo = np.flatnonzero(u >= rise_time_limits[0])
    hi = np.flatnonzero(u >= rise_time_limits[1])
    if lo.size and hi.size:
        info.rise_time_s = float(t[hi[0]] - t[lo[0]])
        after = y[hi[0] :]
        info.settling_min = float(min(after.min(), y1))
        info.settling_max = float(max(after.max(), y1))
    outside = np.flatnonzero(np.abs(u - 1.0) >= settling_threshold)
    settled = 0 if outside.size == 0 else outside[-1] + 1
    if settled < t.size:
        info.settling_time_s = float(t[settled] - t[0])
    info.overshoot_pct = float(100.0 * max(0.0, u.max() - 1.0))
    info.undershoot_pct = float(100.0 * max(0.0, -u.min()))
    k = int(np.argmax(u))
    info.peak = float(y[k])
    info.peak_time_s = float(t[k])
    return info


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges ``[i, j)`` of consecutive True values."""
    m = np.concatenate(([False], np.asarray(mask, dtype=bool), [False]))
    d = np.diff(m.astype(np.int8))
    starts = np.flatnonzero(d == 1)
    stops = np.flatnonzero(d == -1)
    return list(zip(starts.tolist(), stops.tolist()))


def _merge_runs(runs: list[tuple[int, int]], t: np.ndarray, gap_s: float) -> list[tuple[int, int]]:
    merged: list[list[int]] = []
    for i, j in runs:
        if merged and t[i] - t[merged[-1][1] - 1] <= gap_s:
            merged[-1][1] = j
        else:
            merged.append([i, j])
    return [(i, j) for i, j in merged]


def _timeseries(source) -> tuple[pd.DataFrame, object]:
    if isinstance(source, pd.DataFrame):
        return source, None
    ts = getattr(source, "timeseries", None)
    if not isinstance(ts, pd.DataFrame):
        raise TypeError(f"find_events: expected an Analysis or a DataFrame, got {type(source).__name__}")
    return ts, source


def _column(ts: pd.DataFrame, name: str) -> np.ndarray:
    if name not in ts.columns:
        raise ValueError(f"find_events: timeseries has no column {name!r}")
    return ts[name].to_numpy()


def _mean_of(ts: pd.DataFrame, name: str, rows: slice) -> float:
    """Mean of an optional column over ``rows`` (NaN if the column is absent)."""
    if name not in ts.columns:
        return math.nan
    return float(np.mean(ts[name].to_numpy(dtype=float)[rows]))


def _transient_kind(before: float, after: float, tol: float) -> str:
    if not (math.isfinite(before) and math.isfinite(after)) or abs(abs(after) - abs(before)) <= tol:
        return "change"
    if abs(before) > tol and abs(after) > tol and np.sign(before) != np.sign(after):
        return "reversal"
    return "turn-in" if abs(after) > abs(before) else "turn-out"


def _mm(x: float) -> str:
    return "nan" if not math.isfinite(x) else f"{x * 1e3:+.1f}"


def find_events(
    analysis_or_timeseries,
    overshoot_threshold_m: float | None = None,
    margin_threshold_m: float | None = None,
    demand_rate_tol_m_s3: float = DEFAULT_DEMAND_RATE_TOL_M_S3,
    demand_level_tol_m_s2: float = DEFAULT_DEMAND_LEVEL_TOL_M_S2,
    min_steady_s: float = DEFAULT_MIN_STEADY_S,
    settle_s: float = DEFAULT_SETTLE_S,
    smooth_s: float = DEFAULT_SMOOTH_S,
    merge_gap_s: float = DEFAULT_MERGE_GAP_S,
    settling_threshold: float = 0.02,
    rise_time_limits: tuple[float, float] = (0.1, 0.9),
    min_roll_step_rad: float = 1e-3,
    steady_band_m: float = DEFAULT_STEADY_BAND_M,
    roll_residual_threshold_rad: float = DEFAULT_ROLL_RESIDUAL_THRESHOLD_RAD,
    filtered_threshold_m: float | None = None,
) -> Events:
    """Steady windows, transients and flags of an analysed log.

    Parameters
    ----------
    analysis_or_timeseries : Analysis or DataFrame
        An :class:`~zmp_analysis.analysis.pipeline.Analysis`, or a table with its
        timeseries columns: ``time_s``, ``lateral_accel_m_s2``, ``zmp_y_m``,
        ``roll_rad``, ``margin_m``, ``lift_off`` (``fz_left_N``,
        ``fz_right_N``, ``fz_rear_N`` optional, for lift-off values).
    overshoot_threshold_m : float, optional
        Overshoot beyond the steady band that raises an ``overshoot`` flag [m].
        Default ``analysis.options.overshoot_threshold_m``, else 0.01 m.
    margin_threshold_m : float, optional
        Margin below which a ``margin`` flag is raised [m]. Default
        ``analysis.options.margin_threshold_m``, else 0.05 m.
    demand_rate_tol_m_s3 : float, default 0.05
        Largest |d(vω)/dt| counted as constant demand [m/s^3].
    demand_level_tol_m_s2 : float, default 0.05
        A stretch where only the rate test fails but the demand stays within
        this of the preceding steady level is still steady [m/s^2].
    min_steady_s : float, default 0.5
        Shortest constant-demand stretch that is a steady window [s].
    settle_s : float, default 1.0
        Settle allowance after each demand change, part of the transient [s].
    smooth_s : float, default 0.1
        Moving-average length applied to d(vω)/dt [s] (0: none).
    merge_gap_s : float, default 0.1
        Flag episodes closer than this are merged [s].
    settling_threshold : float, default 0.02
        Roll settling band, fraction of the roll step (2 %).
    rise_time_limits : (float, float), default (0.1, 0.9)
        Roll rise-time limits, fractions of the roll step.
    min_roll_step_rad : float, default 1e-3
        Roll steps at most this large give NaN roll metrics [rad] (a
        percentage of a step within the sensor noise means nothing).
    steady_band_m : float, default 0.01
        Inside a steady window, |zmp_y| beyond this raises a ``steady_band``
        flag [m] (one per episode).
    roll_residual_threshold_rad : float, default 0.01
        |roll_residual_rad| beyond this raises a ``roll_residual`` flag [rad]
        (only if the timeseries has that column).
    filtered_threshold_m : float, optional
        ZMP movement of the removed roll content that raises a
        ``filtered_content`` flag [m] (only for an analysis with a
        ``filter_check``). Default ``analysis.options.filtered_threshold_m``,
        else 0.005 m.

    Returns
    -------
    Events
    """
    ts, analysis = _timeseries(analysis_or_timeseries)
    opts = getattr(analysis, "options", None)
    if overshoot_threshold_m is None:
        overshoot_threshold_m = getattr(opts, "overshoot_threshold_m", DEFAULT_OVERSHOOT_THRESHOLD_M)
    if margin_threshold_m is None:
        margin_threshold_m = getattr(opts, "margin_threshold_m", DEFAULT_MARGIN_THRESHOLD_M)
    if filtered_threshold_m is None:
        filtered_threshold_m = getattr(opts, "filtered_threshold_m", DEFAULT_FILTERED_THRESHOLD_M)
    for name, value in (
        ("overshoot_threshold_m", overshoot_threshold_m),
        ("demand_rate_tol_m_s3", demand_rate_tol_m_s3),
        ("demand_level_tol_m_s2", demand_level_tol_m_s2),
        ("min_steady_s", min_steady_s),
        ("settle_s", settle_s),
        ("smooth_s", smooth_s),
        ("merge_gap_s", merge_gap_s),
        ("steady_band_m", steady_band_m),
        ("roll_residual_threshold_rad", roll_residual_threshold_rad),
        ("filtered_threshold_m", filtered_threshold_m),
    ):
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"find_events: {name} must be finite and >= 0, got {value!r}")
    parameters = {
        "overshoot_threshold_m": float(overshoot_threshold_m),
        "margin_threshold_m": float(margin_threshold_m),
        "demand_rate_tol_m_s3": float(demand_rate_tol_m_s3),
        "demand_level_tol_m_s2": float(demand_level_tol_m_s2),
        "min_steady_s": float(min_steady_s),
        "settle_s": float(settle_s),
        "smooth_s": float(smooth_s),
        "merge_gap_s": float(merge_gap_s),
        "settling_threshold": float(settling_threshold),
        "rise_time_limits": [float(x) for x in rise_time_limits],
        "min_roll_step_rad": float(min_roll_step_rad),
        "steady_band_m": float(steady_band_m),
        "roll_residual_threshold_rad": float(roll_residual_threshold_rad),
        "filtered_threshold_m": float(filtered_threshold_m),
    }

    t = _column(ts, "time_s").astype(float)
    n = t.size
    if n < 2:
        raise ValueError(f"find_events: need at least 2 samples, got {n}")
    demand = _column(ts, "lateral_accel_m_s2").astype(float)
    zy = _column(ts, "zmp_y_m").astype(float)
    roll = _column(ts, "roll_rad").astype(float)
    margin = _column(ts, "margin_m").astype(float)
    lift = _column(ts, "lift_off").astype(bool)
    dt = float(np.median(np.diff(t)))

    # --- steady stretches of the demand -------------------------------------
    rate = np.gradient(demand, t)
    k = int(round(smooth_s / dt)) if dt > 0 else 0
    if k > 1:
        rate = uniform_filter1d(rate, size=k, mode="nearest")
    quiet = np.abs(rate) <= demand_rate_tol_m_s3
    # Rate blips (sensor noise) that leave the demand at its level are no
    # change: join quiet runs across gaps in which the demand stays within
    # demand_level_tol_m_s2 of the level before.
    runs: list[list[int]] = []
    for i, j in _runs(quiet):
        if runs:
            i0, j0 = runs[-1]
            level = float(np.mean(demand[i0:j0]))
            if np.max(np.abs(demand[j0:j] - level)) <= demand_level_tol_m_s2:
                runs[-1][1] = j
                continue
        runs.append([i, j])
    stretches = [(i, j) for i, j in runs if t[j - 1] - t[i] >= min_steady_s - 0.5 * dt]

    # --- tile: transients between stretches, settle allowance ---------------
    # Each stretch becomes a steady window starting settle_s after the end of
    # the preceding demand change; a stretch swallowed by that allowance is no
    # steady window and the changes around it form one transient.
    windows: list[tuple[int, int, int]] = []  # (settled start, stop, demand start)
    for i, j in stretches:
        start = i
        if i > 0:
            start = int(np.searchsorted(t, t[i] + settle_s - 1e-9 * max(1.0, abs(t[i]))))
        if start < j:
            windows.append((start, j, i))
    trans_ranges: list[tuple[int, int, int]] = []  # (start, demand end, stop)
    prev_stop = 0
    for start, stop, demand_start in windows:
        if start > prev_stop:
            trans_ranges.append((prev_stop, max(prev_stop, min(demand_start, start)), start))
        prev_stop = stop
    if prev_stop < n:
        trans_ranges.append((prev_stop, n, n))

    steady: list[SteadyWindow] = []
    for start, stop, demand_start in windows:
        sl = slice(start, stop)
        seg_zy, seg_margin = zy[sl], margin[sl]
        finite_zy = np.isfinite(seg_zy).any()
        steady.append(
            SteadyWindow(
                start_s=float(t[start]),
                end_s=float(t[stop - 1]),
                demand_start_s=float(t[demand_start]),
                lateral_accel_m_s2=float(np.mean(demand[sl])),
                zmp_y_min_m=float(np.nanmin(seg_zy)) if finite_zy else math.nan,
                zmp_y_max_m=float(np.nanmax(seg_zy)) if finite_zy else math.nan,
                zmp_y_max_abs_m=float(np.nanmax(np.abs(seg_zy))) if finite_zy else math.nan,
                zmp_y_mean_m=float(np.nanmean(seg_zy)) if finite_zy else math.nan,
                roll_mean_rad=float(np.mean(roll[sl])),
                min_margin_m=float(np.nanmin(seg_margin)) if np.isfinite(seg_margin).any() else math.nan,
                tau_id_mean_Nm=_mean_of(ts, "tau_id_Nm", sl),
                tau_logged_mean_Nm=_mean_of(ts, "tau_Nm", sl),
            )
        )

    transients: list[Transient] = []
    for start, demand_end, stop in trans_ranges:
        before = next((w for w, (s0, s1, _) in zip(steady, windows) if s1 == start), None)
        after_idx = next((q for q, (s0, s1, _) in enumerate(windows) if s0 == stop), None)
        after = steady[after_idx] if after_idx is not None else None
        # Band from the adjacent steady windows; at the log's edges, from the
        # transient's own first/last sample.
        neighbours = [w for w in (before, after) if w is not None]
        if neighbours:
            band_lo = min(w.zmp_y_min_m for w in neighbours)
            band_hi = max(w.zmp_y_max_m for w in neighbours)
        else:
            ends = zy[[start, stop - 1]]
            band_lo, band_hi = float(np.nanmin(ends)), float(np.nanmax(ends))
        seg = zy[start:stop]
        centre = 0.5 * (band_lo + band_hi)
        half = 0.5 * (band_hi - band_lo)
        excursion = np.abs(seg - centre)
        if np.isfinite(excursion).any():
            p = int(np.nanargmax(excursion))
            overshoot = max(0.0, float(excursion[p]) - half)
            peak_time, peak_value = float(t[start + p]), float(seg[p])
        else:
            p, overshoot, peak_time, peak_value = 0, math.nan, float(t[start]), math.nan
        flagged = bool(math.isfinite(overshoot) and overshoot > overshoot_threshold_m)
        # Roll from the previous steady value to the next, over the transient
        # and the following steady window (so settling can be observed).
        roll_stop = windows[after_idx][1] if after_idx is not None else stop
        roll_info = step_info(
            t[start:roll_stop],
            roll[start:roll_stop],
            initial_value=before.roll_mean_rad if before is not None else None,
            final_value=after.roll_mean_rad if after is not None else None,
            settling_threshold=settling_threshold,
            rise_time_limits=rise_time_limits,
            min_step=min_roll_step_rad,
        )
        a_before = before.lateral_accel_m_s2 if before is not None else math.nan
        a_after = after.lateral_accel_m_s2 if after is not None else math.nan
        demand_end_i = min(max(demand_end, start), n - 1)
        transients.append(
            Transient(
                kind=_transient_kind(a_before, a_after, DEFAULT_STRAIGHT_TOL_M_S2),
                start_s=float(t[start]),
                demand_end_s=float(t[demand_end_i]),
                end_s=float(t[stop - 1]),
                lateral_accel_before_m_s2=a_before,
                lateral_accel_after_m_s2=a_after,
                band_low_m=float(band_lo),
                band_high_m=float(band_hi),
                peak_time_s=peak_time,
                peak_zmp_y_m=peak_value,
                overshoot_m=float(overshoot),
                flagged=flagged,
                **Transient._roll_fields(roll_info),
            )
        )

    # --- flags ----------------------------------------------------------------
    flags: list[Flag] = []
    for tr in transients:
        if tr.flagged:
            flags.append(
                Flag(
                    kind="overshoot",
                    time_s=tr.peak_time_s,
                    value=tr.overshoot_m,
                    message=(
                        f"{tr.kind} {tr.start_s:.2f}-{tr.end_s:.2f} s: ZMP y peaks at {_mm(tr.peak_zmp_y_m)} mm "
                        f"at t={tr.peak_time_s:.3f} s, {tr.overshoot_m * 1e3:.1f} mm beyond the steady band "
                        f"[{_mm(tr.band_low_m)}, {_mm(tr.band_high_m)}] mm "
                        f"(threshold {overshoot_threshold_m * 1e3:.1f} mm)"
                    ),
                    start_s=tr.start_s,
                    end_s=tr.end_s,
                    unit="m",
                )
            )
    def episode_flag(kind: str, i: int, j: int, q: int, value: float, unit: str, message: str) -> Flag:
        """A flag for the episode of samples i..j-1, marked at sample q."""
        return Flag(kind=kind, time_s=float(t[q]), value=value, message=message,
                    start_s=float(t[i]), end_s=float(t[j - 1]), unit=unit)

    for (w_start, w_stop, _), window in zip(windows, steady):
        outside = np.zeros(n, dtype=bool)
        outside[w_start:w_stop] = np.abs(zy[w_start:w_stop]) > steady_band_m
        for i, j in _merge_runs(_runs(outside), t, merge_gap_s):
            q = i + int(np.nanargmax(np.abs(zy[i:j])))
            flags.append(
                episode_flag(
                    "steady_band", i, j, q, float(zy[q]), "m",
                    f"steady window {window.start_s:.2f}-{window.end_s:.2f} s: ZMP y at {_mm(zy[q])} mm "
                    f"at t={t[q]:.3f} s, outside the steady band of ±{steady_band_m * 1e3:.1f} mm "
                    f"from {t[i]:.3f} to {t[j - 1]:.3f} s",
                )
            )
    low = ~(margin >= margin_threshold_m)  # NaN margin (no net normal force) counts as lost
    for i, j in _merge_runs(_runs(low), t, merge_gap_s):
        seg = margin[i:j]
        if np.isfinite(seg).any():
            q = i + int(np.nanargmin(seg))
            value = float(margin[q])
            text = f"support margin {value * 1e3:.1f} mm at t={t[q]:.3f} s"
        else:
            q, value = i, math.nan
            text = "ZMP undefined (no net normal force)"
        flags.append(
            episode_flag(
                "margin", i, j, q, value, "m",
                f"{text}, below {margin_threshold_m * 1e3:.1f} mm from {t[i]:.3f} to {t[j - 1]:.3f} s",
            )
        )
    fz_cols = [c for c in ("fz_left_N", "fz_right_N", "fz_rear_N") if c in ts.columns]
    fz = ts[fz_cols].to_numpy(dtype=float) if fz_cols else None
    for i, j in _merge_runs(_runs(lift), t, merge_gap_s):
        if fz is not None:
            seg = fz[i:j]
            r, c = np.unravel_index(int(np.nanargmin(seg)), seg.shape)
            q, value = i + int(r), float(seg[r, c])
            wheels = [fz_cols[m].removeprefix("fz_").removesuffix("_N") for m in range(len(fz_cols)) if (seg[:, m] < 0).any()]
            text = f"{', '.join(wheels) or 'a'} wheel lifts off; normal force down to {value:.1f} N at t={t[q]:.3f} s"
        else:
            q, value = i, math.nan
            text = "a wheel lifts off"
        flags.append(episode_flag("lift_off", i, j, q, value, "N", f"{text} ({t[i]:.3f}-{t[j - 1]:.3f} s)"))
    if "roll_residual_rad" in ts.columns:
        residual = ts["roll_residual_rad"].to_numpy(dtype=float)
        for i, j in _merge_runs(_runs(np.abs(residual) > roll_residual_threshold_rad), t, merge_gap_s):
            q = i + int(np.argmax(np.abs(residual[i:j])))
            flags.append(
                episode_flag(
                    "roll_residual", i, j, q, float(residual[q]), "rad",
                    f"roll from the logged strokes differs from the logged roll by "
                    f"{math.degrees(residual[q]):+.2f} deg at t={t[q]:.3f} s (beyond "
                    f"±{math.degrees(roll_residual_threshold_rad):.2f} deg from {t[i]:.3f} to {t[j - 1]:.3f} s)",
                )
            )
    check = getattr(analysis, "filter_check", None)
    if check is not None and check.removed_zmp_m > filtered_threshold_m and check.dominant_hz is not None:
        flags.append(_filtered_content_flag(analysis, check, filtered_threshold_m))
    flags.sort(key=lambda f: (f.time_s, FLAG_KINDS.index(f.kind) if f.kind in FLAG_KINDS else 99))
    return Events(steady_windows=steady, transients=transients, flags=flags, parameters=parameters)


def _filtered_content_flag(analysis, check, threshold_m: float) -> Flag:
    """The ``filtered_content`` flag of an analysis whose filter removed too much."""
    from zmp_analysis.analysis.cutoff import localize

    start, peak, end, _ = localize(check, threshold_m)
    keep = (f"a cutoff of at least {check.keep_cutoff_hz:g} Hz keeps it (--cutoff-hz {math.ceil(check.keep_cutoff_hz):d})"
            if check.keep_cutoff_hz is not None else "no cutoff below the grid's Nyquist frequency keeps it")
    message = (
        f"the {check.cutoff_hz:g} Hz low-pass removed roll content at {check.dominant_hz:.2f} Hz that moves the "
        f"ZMP by about ±{check.removed_zmp_m * 1e3:.1f} mm (threshold {threshold_m * 1e3:.1f} mm), strongest at "
        f"t={peak:.3f} s; {keep}. The ZMP, forces and margin of this report do not contain it."
    )
    return Flag(kind="filtered_content", time_s=peak, value=float(check.removed_zmp_m), message=message,
                start_s=start, end_s=end, unit="m")
