"""Steady windows, transients and flags from an analysed log.

:func:`find_events` splits the log by its *turning demand* v·ω (from the wheel
speeds alone, so independent of the ZMP it judges) into steady windows and
the transients between them (:mod:`zmp_analysis.analysis.windows`): steady
where the demand is constant for at least ``min_steady_s``, transient from
the start of a demand change until ``settle_s`` after its end, because the
roll loop and with it the ZMP respond after the demand. For each transient
the **band** is the range of ``zmp_y`` over the adjacent steady windows, the
**peak** the sample of the transient farthest from the band's centre and the
**overshoot** how far that peak lies beyond the band (0 if inside); the roll
response across it is summarised like python-control's ``step_info``
(:mod:`zmp_analysis.analysis.steps`).

Flags (:class:`Flag`) are raised for

* ``overshoot`` — a transient whose overshoot exceeds ``overshoot_threshold_m``;
* ``steady_band`` — an episode inside a steady window with ``|zmp_y|`` beyond
  ``steady_band_m``;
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
and one flag. Every threshold and tuning constant is a field of
:class:`EventOptions`, stated once with the reason for its value.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

import numpy as np
import pandas as pd

from zmp_analysis.analysis.cutoff import FilterCheck, localize
from zmp_analysis.analysis.verdict import ClosestToTipping, by_severity, closest_to_tipping, verdict_of, verdict_sentence
from zmp_analysis.analysis.windows import (
    EventSignals,
    SteadyWindow,
    Transient,
    merge_close_runs,
    steady_stretches,
    steady_window,
    split_at_disturbances,
    tile,
    transient,
    true_runs,
)

__all__ = [
    "FLAG_KINDS",
    "EventOptions",
    "DEFAULT_OVERSHOOT_THRESHOLD_M",
    "DEFAULT_MARGIN_THRESHOLD_M",
    "DEFAULT_FILTERED_THRESHOLD_M",
    "SteadyWindow",  # from zmp_analysis.analysis.windows, the types of Events' fields
    "Transient",
    "Flag",
    "Events",
    "find_events",
    "jsonable",
]

#: Kinds of :class:`Flag`.
FLAG_KINDS = ("overshoot", "steady_band", "margin", "lift_off", "filtered_content", "roll_residual")


@dataclass(frozen=True)
class EventOptions:
    """Thresholds and tuning constants of :func:`find_events`, each with the reason for its value.

    Attributes
    ----------
    overshoot_threshold_m : float, default 0.01
        ZMP overshoot beyond the neighbouring steady band that raises an
        ``overshoot`` flag [m]: the paper's steady band of ±0.01 m.
    margin_threshold_m : float, default 0.05
        Support margin below which a ``margin`` flag is raised [m].
    demand_rate_tol_m_s3 : float, default 0.05
        Largest |d(vω)/dt| still counted as a constant demand [m/s^3]. A
        turn-in of the bundled scenarios changes vω by a few 0.1 m/s^2 within
        about a second (rates of order 1 m/s^3); wheel-encoder noise, after the
        replay's low-pass filter, gives rates of order 0.01 m/s^3. The
        tolerance lies well between the two.
    demand_level_tol_m_s2 : float, default 0.05
        Largest departure of the demand from the preceding steady level that
        is still "constant" when only the rate test fails [m/s^2] (sensor
        noise on the wheel speeds makes brief rate blips). It would move the
        balanced ZMP by h·Δ/g ≈ 2.5 mm, a quarter of the steady band; the
        bundled turns change the demand by 0.6 m/s^2.
    min_steady_s : float, default 0.5
        Shortest stretch of constant demand that is a steady window [s]:
        shorter pauses in a manoeuvre are part of the transient around them.
    settle_s : float, default 1.0
        Time after the demand has become constant that still belongs to the
        transient [s]: the roll loop of the bundled controller settles (2 %)
        within about a second after the demand stops changing, and the ZMP
        peak may fall there.
    smooth_s : float, default 0.1
        Length of the centred moving average applied to d(vω)/dt before the
        tolerance test [s] (0: none); suppresses single noisy samples that
        would split a steady window.
    merge_gap_s : float, default 0.1
        Flag episodes separated by less than this are merged into one flag
        [s], so a signal hovering at a threshold gives one flag, not one per
        crossing.
    settling_threshold : float, default 0.02
        Roll settling band, as a fraction of the roll step [1] (2 %, as
        python-control's ``step_info``).
    rise_time_limits : (float, float), default (0.1, 0.9)
        Roll rise-time limits, fractions of the roll step [1].
    min_roll_step_rad : float, default 1e-3
        Roll steps at most this large give NaN roll metrics [rad]: a
        percentage of a step within the sensor noise means nothing.
    steady_band_m : float, default 0.01
        Half-width of the band a steady window's ZMP y should stay in [m]:
        the paper's steady band of ±0.01 m. Leaving it raises a
        ``steady_band`` flag (a steady offset, as with a controller that holds
        θ = 0 in a turn, or the ZMP held off-centre by a constant push once the
        roll is still again).
    roll_residual_threshold_rad : float, default 0.01
        Difference between the roll given by the logged strokes and the
        logged roll angle that raises a ``roll_residual`` flag [rad]. It tilts
        the COM by h·0.01 = 5 mm, half the paper's steady ZMP band: beyond it
        the two signals disagree by enough to change what the report
        concludes.
    filtered_threshold_m : float, default 0.005
        ZMP movement of the roll content the low-pass filter removed that
        raises a ``filtered_content`` flag [m]: half the paper's steady band,
        so what the report cannot show is smaller than what it judges.
    disturbance_roll_rate_rad_s : float, default 0.02
        Roll rate (moving-averaged over ``smooth_s``) inside a steady window
        that makes a ``disturbance`` transient [rad/s]: held for
        ``settle_s``, it would tilt the COM (h ≈ 0.5 m) by the steady band of
        0.01 m. The steady windows of the bundled turns stay below 0.002 rad/s;
        a 20 N push reaches 0.08 rad/s. ``inf`` turns the test off.
    straight_tol_m_s2 : float, default 0.02
        |v·ω| below which the robot counts as running straight [m/s^2]; only
        tells a reversal of the turn from a turn-in or turn-out (wheel-encoder
        noise gives about 1e-3 m/s^2). Not among :meth:`parameters`, which
        lists what decides windows and flags.

    Notes
    -----
    ``overshoot_threshold_m``, ``margin_threshold_m`` and
    ``filtered_threshold_m`` are also options of an analysis
    (:class:`~zmp_analysis.analysis.pipeline.AnalysisOptions`);
    :func:`find_events` takes them from there unless told otherwise.
    """

    overshoot_threshold_m: float = 0.01
    margin_threshold_m: float = 0.05
    demand_rate_tol_m_s3: float = 0.05
    demand_level_tol_m_s2: float = 0.05
    min_steady_s: float = 0.5
    settle_s: float = 1.0
    smooth_s: float = 0.1
    merge_gap_s: float = 0.1
    settling_threshold: float = 0.02
    rise_time_limits: tuple[float, float] = (0.1, 0.9)
    min_roll_step_rad: float = 1e-3
    steady_band_m: float = 0.01
    roll_residual_threshold_rad: float = 0.01
    filtered_threshold_m: float = 0.005
    disturbance_roll_rate_rad_s: float = 0.02
    straight_tol_m_s2: float = 0.02

    #: Fields that must be finite and >= 0.
    _NON_NEGATIVE = ("overshoot_threshold_m", "demand_rate_tol_m_s3", "demand_level_tol_m_s2", "min_steady_s",
                     "settle_s", "smooth_s", "merge_gap_s", "steady_band_m", "roll_residual_threshold_rad",
                     "filtered_threshold_m")

    def __post_init__(self):
        for name in self._NON_NEGATIVE:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"find_events: {name} must be finite and >= 0, got {value!r}")
        if not self.disturbance_roll_rate_rad_s > 0:
            raise ValueError("find_events: disturbance_roll_rate_rad_s must be > 0 (inf: off), "
                             f"got {self.disturbance_roll_rate_rad_s!r}")

    #: Fields an analysis's options supply when :func:`find_events` is not given them.
    FROM_ANALYSIS = ("overshoot_threshold_m", "margin_threshold_m", "filtered_threshold_m")

    @classmethod
    def for_analysis(cls, analysis=None) -> EventOptions:
        """The defaults, with the thresholds of :data:`FROM_ANALYSIS` taken from
        ``analysis.options`` where it has them."""
        analysis_options = getattr(analysis, "options", None)
        defaults = cls()
        return replace(defaults, **{name: getattr(analysis_options, name, getattr(defaults, name))
                                    for name in cls.FROM_ANALYSIS})

    def parameters(self) -> dict:
        """The values that decide windows and flags (name -> value, SI units), as ``Events.parameters``."""
        return {
            "overshoot_threshold_m": float(self.overshoot_threshold_m),
            "margin_threshold_m": float(self.margin_threshold_m),
            "demand_rate_tol_m_s3": float(self.demand_rate_tol_m_s3),
            "demand_level_tol_m_s2": float(self.demand_level_tol_m_s2),
            "min_steady_s": float(self.min_steady_s),
            "settle_s": float(self.settle_s),
            "smooth_s": float(self.smooth_s),
            "merge_gap_s": float(self.merge_gap_s),
            "settling_threshold": float(self.settling_threshold),
            "rise_time_limits": [float(x) for x in self.rise_time_limits],
            "min_roll_step_rad": float(self.min_roll_step_rad),
            "steady_band_m": float(self.steady_band_m),
            "roll_residual_threshold_rad": float(self.roll_residual_threshold_rad),
            "filtered_threshold_m": float(self.filtered_threshold_m),
            "disturbance_roll_rate_rad_s": float(self.disturbance_roll_rate_rad_s),
        }


#: Defaults of the thresholds :class:`~zmp_analysis.analysis.pipeline.AnalysisOptions` also holds.
DEFAULT_OVERSHOOT_THRESHOLD_M = EventOptions.overshoot_threshold_m
DEFAULT_MARGIN_THRESHOLD_M = EventOptions.margin_threshold_m
DEFAULT_FILTERED_THRESHOLD_M = EventOptions.filtered_threshold_m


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

    def __repr__(self) -> str:
        return f"Flag({self.kind} at {self.time_s:.3f} s: {_quantity(self.value, self.unit)})"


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
    verdict : {"unsafe", "marginal", "safe"}
        Unsafe: a ``lift_off`` flag, or a ``margin`` flag with a negative or
        undefined margin; marginal: any other flag; safe: no flag
        (:mod:`zmp_analysis.analysis.verdict`).
    closest_to_tipping : ClosestToTipping or None
        The sample with the smallest support margin, with the edge of the
        support triangle the ZMP is nearest to there (None if the margin is
        undefined throughout).
    """

    steady_windows: list[SteadyWindow]
    transients: list[Transient]
    flags: list[Flag]
    parameters: dict
    verdict: str = "safe"
    closest_to_tipping: ClosestToTipping | None = None

    def __repr__(self) -> str:
        flags = ", ".join(f"{f.kind} {f.time_s:.3f} s" for f in self.flags_by_severity())
        closest = self.closest_to_tipping
        tip = "" if closest is None else f"; closest to tipping {closest.margin_m * 1e3:.1f} mm at {closest.time_s:.3f} s"
        return (f"Events({self.verdict}: {len(self.flags)} flag(s)" + (f" [{flags}]" if flags else "")
                + f", {len(self.steady_windows)} steady windows, {len(self.transients)} transients{tip})")

    @property
    def flagged(self) -> bool:
        """True if any flag was raised."""
        return bool(self.flags)

    def flags_by_severity(self) -> list[Flag]:
        """The flags, most serious kind first (``lift_off``, ``margin``, ``overshoot``, ...), then by time."""
        return by_severity(self.flags)

    def verdict_sentence(self) -> str:
        """The verdict in one sentence, e.g. ``"Marginal: 2 overshoots; closest to tipping 57.5 mm inside
        the edge opposite the rear wheel at 10.75 s (braking)."``"""
        return verdict_sentence(self.verdict, self.flags, self.closest_to_tipping)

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
                "verdict": self.verdict,
                "closest_to_tipping": None if self.closest_to_tipping is None else asdict(self.closest_to_tipping),
            }
        )

    def to_pandas(self) -> dict[str, pd.DataFrame]:
        """Tables ``steady_windows``, ``transients`` and ``flags``, one row per item."""
        return {
            "steady_windows": pd.DataFrame([asdict(w) for w in self.steady_windows], columns=_names(SteadyWindow)),
            "transients": pd.DataFrame([asdict(t) for t in self.transients], columns=_names(Transient)),
            "flags": pd.DataFrame([asdict(f) for f in self.flags], columns=_names(Flag)),
        }


def _quantity(value: float, unit: str) -> str:
    """``value`` for a person: lengths in mm, others in their unit."""
    if unit == "m":
        return f"{value * 1e3:.1f} mm"
    return f"{value:.4g} {unit}"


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


# --- find_events and its steps ---------------------------------------------------


def find_events(analysis_or_timeseries, options: EventOptions | None = None, **overrides) -> Events:
    """Steady windows, transients and flags of an analysed log.

    Parameters
    ----------
    analysis_or_timeseries : Analysis or DataFrame
        An :class:`~zmp_analysis.analysis.pipeline.Analysis`, or a table with its
        timeseries columns: ``time_s``, ``turn_demand_m_s2``, ``zmp_y_m``,
        ``roll_rad``, ``margin_m``, ``lift_off`` (``fz_left_N``,
        ``fz_right_N``, ``fz_rear_N`` optional, for lift-off values;
        ``roll_residual_rad`` optional, for ``roll_residual`` flags).
    options : EventOptions, optional
        Thresholds and tuning constants, used as given. Default
        :meth:`EventOptions.for_analysis`: the defaults, with the overshoot,
        margin and filtered thresholds of ``analysis.options``.
    **overrides
        Fields of :class:`EventOptions` to replace, e.g.
        ``overshoot_threshold_m=0.02``. ``None`` for one of
        :data:`EventOptions.FROM_ANALYSIS` keeps the value of ``options``.

    Returns
    -------
    Events

    Raises
    ------
    TypeError
        For an input that is neither an Analysis nor a DataFrame, or an
        override that is no field of :class:`EventOptions`.
    ValueError
        For a missing column, fewer than 2 samples, or a negative or
        non-finite threshold.
    """
    ts, analysis = _timeseries(analysis_or_timeseries)
    opts = _resolve_options(analysis, options, overrides)
    sig = EventSignals.from_timeseries(ts)
    windows, trans_ranges = tile(sig.t, steady_stretches(sig, opts), opts.settle_s)
    windows, pushed = split_at_disturbances(sig, windows, opts)
    steady = [steady_window(ts, sig, *window) for window in windows]
    transients = sorted(
        [transient(sig, windows, steady, rows, opts) for rows in trans_ranges]
        + [replace(transient(sig, windows, steady, rows, opts), kind="disturbance") for rows in pushed],
        key=lambda tr: tr.start_s)
    flags = [
        *_overshoot_flags(transients, opts),
        *_steady_band_flags(sig, windows, steady, opts),
        *_margin_flags(sig, opts),
        *_lift_off_flags(ts, sig, opts),
        *_roll_residual_flags(ts, sig, opts),
    ]
    check = getattr(analysis, "filter_check", None)
    if check is not None and check.removed_zmp_m > opts.filtered_threshold_m and check.dominant_hz is not None:
        flags.append(_filtered_content_flag(check, opts.filtered_threshold_m))
    flags.sort(key=lambda f: (f.time_s, FLAG_KINDS.index(f.kind) if f.kind in FLAG_KINDS else 99))
    return Events(steady_windows=steady, transients=transients, flags=flags, parameters=opts.parameters(),
                  verdict=verdict_of(flags), closest_to_tipping=closest_to_tipping(ts, transients))


def _timeseries(source) -> tuple[pd.DataFrame, object]:
    if isinstance(source, pd.DataFrame):
        return source, None
    ts = getattr(source, "timeseries", None)
    if not isinstance(ts, pd.DataFrame):
        raise TypeError(f"find_events: expected an Analysis or a DataFrame, got {type(source).__name__}")
    return ts, source


def _resolve_options(analysis, options: EventOptions | None, overrides: dict) -> EventOptions:
    """``options`` (default: :meth:`EventOptions.for_analysis`) with the overrides applied."""
    if options is None:
        options = EventOptions.for_analysis(analysis)
    elif not isinstance(options, EventOptions):
        raise TypeError(f"find_events: options must be an EventOptions, got {type(options).__name__}")
    known = {f.name for f in fields(EventOptions)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise TypeError(f"find_events: unknown option(s) {', '.join(unknown)}; EventOptions has {', '.join(sorted(known))}")
    given = {k: v for k, v in overrides.items() if not (v is None and k in EventOptions.FROM_ANALYSIS)}
    return replace(options, **given) if given else options


# --- flags -------------------------------------------------------------------------


def _mm(x: float) -> str:
    return "nan" if not math.isfinite(x) else f"{x * 1e3:+.1f}"


def _episode_flag(t: np.ndarray, kind: str, i: int, j: int, q: int, value: float, unit: str, message: str) -> Flag:
    """A flag for the episode of samples ``i..j-1``, marked at sample ``q``."""
    return Flag(kind=kind, time_s=float(t[q]), value=value, message=message,
                start_s=float(t[i]), end_s=float(t[j - 1]), unit=unit)


def _overshoot_flags(transients: list[Transient], opts: EventOptions) -> list[Flag]:
    """One ``overshoot`` flag per flagged transient, at its ZMP peak."""
    return [
        Flag(
            kind="overshoot",
            time_s=tr.peak_time_s,
            value=tr.overshoot_m,
            message=(
                f"{tr.kind} {tr.start_s:.2f}-{tr.end_s:.2f} s: ZMP y peaks at {_mm(tr.peak_zmp_y_m)} mm "
                f"at t={tr.peak_time_s:.3f} s, {tr.overshoot_m * 1e3:.1f} mm beyond the steady band "
                f"[{_mm(tr.band_low_m)}, {_mm(tr.band_high_m)}] mm "
                f"(threshold {opts.overshoot_threshold_m * 1e3:.1f} mm)"
            ),
            start_s=tr.start_s,
            end_s=tr.end_s,
            unit="m",
        )
        for tr in transients
        if tr.flagged
    ]


def _steady_band_flags(sig: EventSignals, windows, steady: list[SteadyWindow], opts: EventOptions) -> list[Flag]:
    """``steady_band`` flags: episodes inside steady windows with |zmp_y| beyond ``steady_band_m``."""
    t, zy, band = sig.t, sig.zy, opts.steady_band_m
    flags = []
    for (w_start, w_stop, _), window in zip(windows, steady):
        # The window's own rows only (an hour's log has hundreds of windows).
        runs = [(w_start + i, w_start + j) for i, j in true_runs(np.abs(zy[w_start:w_stop]) > band)]
        for i, j in merge_close_runs(runs, t, opts.merge_gap_s):
            q = i + int(np.nanargmax(np.abs(zy[i:j])))
            flags.append(
                _episode_flag(
                    t, "steady_band", i, j, q, float(zy[q]), "m",
                    f"steady window {window.start_s:.2f}-{window.end_s:.2f} s: ZMP y at {_mm(zy[q])} mm "
                    f"at t={t[q]:.3f} s, outside the steady band of ±{band * 1e3:.1f} mm "
                    f"from {t[i]:.3f} to {t[j - 1]:.3f} s",
                )
            )
    return flags


def _margin_flags(sig: EventSignals, opts: EventOptions) -> list[Flag]:
    """``margin`` flags: episodes with the margin below its threshold or undefined."""
    t, margin, threshold = sig.t, sig.margin, opts.margin_threshold_m
    flags = []
    low = ~(margin >= threshold)  # NaN margin (no net normal force) counts as lost
    for i, j in merge_close_runs(true_runs(low), t, opts.merge_gap_s):
        seg = margin[i:j]
        if np.isfinite(seg).any():
            q = i + int(np.nanargmin(seg))
            value = float(margin[q])
            text = f"support margin {value * 1e3:.1f} mm at t={t[q]:.3f} s"
        else:
            q, value = i, math.nan
            text = "ZMP undefined (no net normal force)"
        flags.append(
            _episode_flag(
                t, "margin", i, j, q, value, "m",
                f"{text}, below {threshold * 1e3:.1f} mm from {t[i]:.3f} to {t[j - 1]:.3f} s",
            )
        )
    return flags


def _lift_off_flags(ts: pd.DataFrame, sig: EventSignals, opts: EventOptions) -> list[Flag]:
    """``lift_off`` flags: episodes of lift-off, with the wheels and the most negative normal force."""
    t = sig.t
    fz_cols = [c for c in ("fz_left_N", "fz_right_N", "fz_rear_N") if c in ts.columns]
    fz = ts[fz_cols].to_numpy(dtype=float) if fz_cols else None
    flags = []
    for i, j in merge_close_runs(true_runs(sig.lift), t, opts.merge_gap_s):
        if fz is not None:
            seg = fz[i:j]
            r, c = np.unravel_index(int(np.nanargmin(seg)), seg.shape)
            q, value = i + int(r), float(seg[r, c])
            wheels = [fz_cols[m].removeprefix("fz_").removesuffix("_N") for m in range(len(fz_cols)) if (seg[:, m] < 0).any()]
            text = f"{', '.join(wheels) or 'a'} wheel lifts off; normal force down to {value:.1f} N at t={t[q]:.3f} s"
        else:
            q, value = i, math.nan
            text = "a wheel lifts off"
        flags.append(_episode_flag(t, "lift_off", i, j, q, value, "N", f"{text} ({t[i]:.3f}-{t[j - 1]:.3f} s)"))
    return flags


def _roll_residual_flags(ts: pd.DataFrame, sig: EventSignals, opts: EventOptions) -> list[Flag]:
    """``roll_residual`` flags (only when the timeseries has ``roll_residual_rad``)."""
    if "roll_residual_rad" not in ts.columns:
        return []
    t, threshold = sig.t, opts.roll_residual_threshold_rad
    residual = ts["roll_residual_rad"].to_numpy(dtype=float)
    flags = []
    for i, j in merge_close_runs(true_runs(np.abs(residual) > threshold), t, opts.merge_gap_s):
        q = i + int(np.argmax(np.abs(residual[i:j])))
        flags.append(
            _episode_flag(
                t, "roll_residual", i, j, q, float(residual[q]), "rad",
                f"roll from the logged strokes differs from the logged roll by "
                f"{math.degrees(residual[q]):+.2f} deg at t={t[q]:.3f} s (beyond "
                f"±{math.degrees(threshold):.2f} deg from {t[i]:.3f} to {t[j - 1]:.3f} s)",
            )
        )
    return flags


def _filtered_content_flag(check: FilterCheck, threshold_m: float) -> Flag:
    """The ``filtered_content`` flag of an analysis whose filter removed too much."""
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
