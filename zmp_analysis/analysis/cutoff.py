"""The low-pass cutoff of a log, chosen from its data, and what the filter removed.

A kinematic replay differentiates the roll angle twice, so the log is
low-pass filtered first (:mod:`zmp_analysis.dynamics.kinematics`). The filter must not
hide what it removes: a 10 Hz roll oscillation of 2 mrad moves the lateral ZMP
by ±0.25 m, and a 5 Hz filter removes it completely. This module

1. estimates the amplitude spectrum of the roll that drives the model (the
   roll from the ball-screw strokes when the log has them, else the logged
   roll; Welch's method, Hann windows of :data:`SEGMENT_S`, half overlap,
   each segment detrended linearly) and of the logged τ where present;
2. chooses the cutoff when asked for ``"auto"``, by **Winter's residual
   analysis** (Winter, *Biomechanics and Motor Control of Human Movement*,
   4th ed., Wiley 2009, ch. 3): the RMS residual ``R(fc)`` between the
   signal and its filtered version is computed for candidate cutoffs; above
   the signal's band ``R`` falls along a straight line (what is left is
   noise); the line fitted there meets ``fc = 0`` at an estimate of the
   noise RMS, and the chosen cutoff is the lowest candidate whose residual
   is no larger. The residual is computed from the spectrum (Parseval:
   ``R² = ∫ S(f) (1 − G(f))² df`` with ``G = |H|²`` the gain of the
   forward–backward filter), which is exact for a zero-phase filter away from
   the log's ends and costs one spectrum for every candidate;
3. estimates what the filter removed in terms of the ZMP: content counts only
   where the spectrum stands clearly above the noise floor
   (:data:`SIGNIFICANCE` times the median of the upper half of the band, so
   white sensor noise is never mistaken for motion), and each frequency's
   roll amplitude ``A`` moves the lateral ZMP by ``A (J (2πf)² + hMg)/(Mg)``
   — the lumped roll model ``Mg y_zmp = J θ̈ − hMg θ`` with J the roll
   inertia about the roll axis and h the COM height above it. The removed
   part is ``(1 − G(f))`` of it. The result is stated as the amplitude of a
   sinusoid of the same power (``√2`` times the RMS), with the frequency that
   contributes most and the lowest cutoff that would keep that frequency
   (filter gain ≥ :data:`KEEP_GAIN`).

The logged τ gives a second view: in the same lumped model the floor carries
the posture moment, ``y_zmp ≈ τ/(Mg)``. It is shown beside the roll but does
not raise the flag, because the actuator's own friction acts between the same
bodies as τ and can cancel part of it (the paper's friction experiments):
the body's motion, not the commanded moment, is what the floor sees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from zmp_analysis.dynamics.kinematics import FILTER_ORDER, median_grid
from zmp_analysis.model import GRAVITY_M_S2

__all__ = [
    "AUTO",
    "AUTO_MIN_HZ",
    "AUTO_MAX_HZ",
    "AUTO_MAX_NYQUIST_FRACTION",
    "SEGMENT_S",
    "SIGNIFICANCE",
    "KEEP_GAIN",
    "Spectrum",
    "FilterCheck",
    "driving_roll",
    "amplitude_spectrum",
    "filter_gain",
    "winter_cutoff",
    "assess",
    "auto_max_hz",
    "localize",
]

#: Value of ``cutoff_hz`` that asks for the cutoff to be chosen per log.
AUTO = "auto"

#: Lowest cutoff the automatic choice returns [Hz]. The closed-loop roll
#: response and the turning demand of this robot lie below about 3 Hz; below
#: 2 Hz a filter starts to flatten the turn-in transients themselves.
AUTO_MIN_HZ = 2.0

#: Highest cutoff the automatic choice returns [Hz]: beyond the frequencies a
#: wheeled robot's posture loop can produce on purpose (the paper's dither is
#: 10 Hz, its compensator pole 15 Hz) with room for their harmonics.
AUTO_MAX_HZ = 50.0

#: The automatic cutoff stays below this fraction of the grid's Nyquist
#: frequency, where a digital Butterworth still has the analog shape.
AUTO_MAX_NYQUIST_FRACTION = 0.5

#: Length of the Welch segments [s]: 0.25 Hz resolution, and a 10 s log still
#: averages four segments.
SEGMENT_S = 4.0

#: Power ratio over the noise floor above which spectral content counts as
#: motion. With the floor taken as a median, a Welch bin of pure white noise
#: from a single segment (exponentially distributed) passes 100 medians with
#: probability exp(-100 ln 2) ≈ 1e-30, and averaging more segments only
#: lowers that; the motion in the bundled logs stands many decades higher.
SIGNIFICANCE = 100.0

#: Filter gain (of the forward–backward pass) at which a frequency counts as
#: kept when suggesting a cutoff.
KEEP_GAIN = 0.99

_TWO_PI = 2.0 * math.pi


@dataclass
class Spectrum:
    """One-sided spectra of the driving roll (and the logged τ) on a uniform grid.

    Attributes
    ----------
    frequency_hz : (k,) float
        Bin frequencies [Hz], 0 to the Nyquist frequency.
    roll_psd_rad2_hz : (k,) float
        Power spectral density of the driving roll [rad²/Hz].
    tau_psd_Nm2_hz : (k,) float or None
        The same for the logged τ [N m²/Hz] (None without a ``tau_Nm`` column).
    enbw_hz : float
        Equivalent noise bandwidth of one bin [Hz].
    roll_noise_psd_rad2_hz : float
        Noise floor of the roll: median PSD over the upper half of the band [rad²/Hz].
    tau_noise_psd_Nm2_hz : float or None
        Noise floor of τ [N m²/Hz].
    sample_rate_hz : float
        Rate of the uniform grid the spectra were taken on [Hz].
    segments : int
        Welch segments averaged.
    source : str
        Which signal the roll spectrum is of (``"strokes"`` or ``"roll"``).
    start_s : float
        First stamp of the uniform grid [s].
    roll_uniform_rad : (n,) float
        The driving roll on the grid ``start_s + k / sample_rate_hz`` [rad].
    """

    frequency_hz: np.ndarray
    roll_psd_rad2_hz: np.ndarray
    tau_psd_Nm2_hz: np.ndarray | None
    enbw_hz: float
    roll_noise_psd_rad2_hz: float
    tau_noise_psd_Nm2_hz: float | None
    sample_rate_hz: float
    segments: int
    source: str
    start_s: float = 0.0
    roll_uniform_rad: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)

    def amplitude(self, psd):
        """Amplitude a sinusoid at a bin's frequency would need to give the bin's
        power, ``√(2 S Δf_enbw)``, for a PSD ``S`` (array or scalar) of this spectrum."""
        return np.sqrt(2.0 * np.asarray(psd) * self.enbw_hz)

    @property
    def roll_amplitude_rad(self) -> np.ndarray:
        """Sinusoid-equivalent amplitude of the roll per bin [rad], shape (k,)."""
        return self.amplitude(self.roll_psd_rad2_hz)

    @property
    def tau_amplitude_Nm(self) -> np.ndarray | None:
        """Sinusoid-equivalent amplitude of τ per bin [N m], shape (k,), or None."""
        return None if self.tau_psd_Nm2_hz is None else self.amplitude(self.tau_psd_Nm2_hz)

    @property
    def roll_noise_floor_rad(self) -> float:
        """The roll's noise floor as a sinusoid-equivalent amplitude per bin [rad]."""
        return float(self.amplitude(self.roll_noise_psd_rad2_hz))


@dataclass
class FilterCheck:
    """The cutoff used for one log, how it was chosen, and what it removed.

    Attributes
    ----------
    cutoff_hz : float or None
        Low-pass cutoff used [Hz]; None: unfiltered.
    method : str
        ``"winter-residual"`` (chosen from the data), ``"fixed"`` (given) or
        ``"none"``.
    reason : str
        One line saying why this cutoff.
    spectrum : Spectrum
    gain : (k,) float
        Gain of the forward–backward filter at each bin (1 without filter).
    zmp_per_rad_m : (k,) float
        Lateral ZMP movement per radian of roll at each bin [m/rad].
    significant : (k,) bool
        Bins whose roll power stands above :data:`SIGNIFICANCE` times the floor.
    removed_zmp_m : float
        Amplitude-equivalent ZMP movement of the significant removed roll
        content [m] (``√2`` × its RMS).
    removed_tau_zmp_m : float or None
        The same from the logged τ's removed content over ``Mg`` [m] (not used
        for the flag; see the module notes).
    dominant_hz : float or None
        Bin contributing most to ``removed_zmp_m`` [Hz].
    keep_cutoff_hz : float or None
        Lowest cutoff whose gain at ``dominant_hz`` is :data:`KEEP_GAIN` [Hz].
    residual_cutoffs_hz, residual_rad : (c,) float
        Winter's residual curve (empty unless ``method == "winter-residual"``).
    residual_intercept_rad : float
        Intercept of the line fitted to its upper half (the noise RMS estimate).
    auto_max_hz : float
        Highest cutoff the choice considered [Hz].
    weight_N : float
        Mg of the robot [N] (the scale from moments to ZMP movement).
    """

    cutoff_hz: float | None
    method: str
    reason: str
    spectrum: Spectrum
    gain: np.ndarray
    zmp_per_rad_m: np.ndarray
    significant: np.ndarray
    removed_zmp_m: float
    removed_tau_zmp_m: float | None
    dominant_hz: float | None
    keep_cutoff_hz: float | None
    residual_cutoffs_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))
    residual_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))
    residual_intercept_rad: float = math.nan
    auto_max_hz: float = math.nan
    weight_N: float = math.nan

    def to_dict(self) -> dict:
        """The scalar part, JSON-ready (NaN as None)."""

        def num(x):
            return None if x is None or not math.isfinite(float(x)) else float(x)

        return {
            "cutoff_hz": num(self.cutoff_hz),
            "method": self.method,
            "reason": self.reason,
            "spectrum_source": self.spectrum.source,
            "spectrum_resolution_hz": num(self.spectrum.enbw_hz),
            "roll_noise_floor_rad": num(self.spectrum.roll_noise_floor_rad),
            "removed_zmp_m": num(self.removed_zmp_m),
            "removed_tau_zmp_m": num(self.removed_tau_zmp_m),
            "dominant_hz": num(self.dominant_hz),
            "keep_cutoff_hz": num(self.keep_cutoff_hz),
            "residual_intercept_rad": num(self.residual_intercept_rad),
            "auto_max_hz": num(self.auto_max_hz),
        }


def driving_roll(log, track_m: float) -> tuple[np.ndarray, np.ndarray, str]:
    """Time stamps and the roll that drives the model.

    The roll the strokes give, ``atan((s_L − s_R)/b)``, when the log has both
    ``actuator_left_m`` and ``actuator_right_m``, else ``roll_rad``.

    Returns
    -------
    time_s : (m,) float [s]
    roll_rad : (m,) float [rad]
    source : {"strokes", "roll"}
    """
    df = log.samples
    t = df["time_s"].to_numpy(dtype=float)
    if "actuator_left_m" in df.columns and "actuator_right_m" in df.columns:
        diff = df["actuator_left_m"].to_numpy(dtype=float) - df["actuator_right_m"].to_numpy(dtype=float)
        return t, np.arctan(diff / float(track_m)), "strokes"
    return t, df["roll_rad"].to_numpy(dtype=float), "roll"


def _welch(x: np.ndarray, fs: float, nperseg: int):
    f, psd = signal.welch(x, fs=fs, window="hann", nperseg=nperseg, noverlap=nperseg // 2,
                          detrend="linear", scaling="density")
    return f, psd


def _floor(f: np.ndarray, psd: np.ndarray) -> float:
    upper = psd[f >= 0.5 * f[-1]]
    return float(np.median(upper)) if upper.size else 0.0


def amplitude_spectrum(time_s, roll_rad, tau_Nm=None, source: str = "roll") -> Spectrum:
    """Welch spectra of the roll (and τ) after resampling at the median step.

    Parameters
    ----------
    time_s : (m,) array_like
        Strictly increasing stamps [s].
    roll_rad : (m,) array_like
        Roll [rad].
    tau_Nm : (m,) array_like, optional
        Logged posture moment [N m].
    source : str
        Label of the roll signal.

    Returns
    -------
    Spectrum
    """
    t = np.asarray(time_s, dtype=float)
    grid, dt = median_grid(t)  # the replay's own grid rule
    roll = np.interp(grid, t, np.asarray(roll_rad, dtype=float))
    fs = 1.0 / dt
    nperseg = int(min(roll.size, max(8, round(SEGMENT_S * fs))))
    window = signal.get_window("hann", nperseg)
    enbw = fs * float(np.sum(window**2)) / float(np.sum(window)) ** 2
    f, psd = _welch(roll, fs, nperseg)
    segments = max(1, 1 + (roll.size - nperseg) // (nperseg - nperseg // 2))
    tau_psd = tau_floor = None
    if tau_Nm is not None:
        _, tau_psd = _welch(np.interp(grid, t, np.asarray(tau_Nm, dtype=float)), fs, nperseg)
        tau_floor = _floor(f, tau_psd)
    return Spectrum(
        frequency_hz=f,
        roll_psd_rad2_hz=psd,
        tau_psd_Nm2_hz=tau_psd,
        enbw_hz=enbw,
        roll_noise_psd_rad2_hz=_floor(f, psd),
        tau_noise_psd_Nm2_hz=tau_floor,
        sample_rate_hz=fs,
        segments=segments,
        source=source,
        start_s=float(t[0]),
        roll_uniform_rad=roll,
    )


def filter_gain(frequency_hz, cutoff_hz: float | None, sample_rate_hz: float) -> np.ndarray:
    """Gain ``|H(f)|²`` of the replay's forward–backward Butterworth at each frequency.

    Parameters
    ----------
    frequency_hz : (k,) float [Hz]
    cutoff_hz : float or None
        None: no filter (gain 1).
    sample_rate_hz : float [Hz]

    Notes
    -----
    The digital Butterworth of ``scipy.signal.butter`` is the bilinear
    transform of the analog one with the cutoff pre-warped, so its magnitude
    is ``|H|² = 1 / (1 + (tan(πf/fs) / tan(πfc/fs))^(2N))`` exactly; passed
    forward and backward, the gain is that ``|H|²``.
    """
    f = np.asarray(frequency_hz, dtype=float)
    if cutoff_hz is None:
        return np.ones_like(f)
    fs = float(sample_rate_hz)
    ratio = np.tan(np.pi * np.minimum(f, 0.5 * fs * (1 - 1e-9)) / fs) / math.tan(math.pi * float(cutoff_hz) / fs)
    return 1.0 / (1.0 + ratio ** (2 * FILTER_ORDER))


def auto_max_hz(sample_rate_hz: float, max_step_s: float | None = None) -> float:
    """Highest cutoff the automatic choice may return for a grid and a log's largest step [Hz]."""
    top = min(AUTO_MAX_HZ, AUTO_MAX_NYQUIST_FRACTION * 0.5 * sample_rate_hz)
    if max_step_s is not None and max_step_s > 0:
        top = min(top, 0.5 / max_step_s)
    return max(top, AUTO_MIN_HZ)


def winter_cutoff(spec: Spectrum, max_hz: float, step_hz: float = 0.25):
    """Winter's residual analysis on the spectrum.

    Parameters
    ----------
    spec : Spectrum
    max_hz : float
        Highest candidate [Hz].
    step_hz : float
        Candidate spacing [Hz].

    Returns
    -------
    cutoff_hz : float
    candidates_hz, residual_rad : (c,) float
        The residual curve ``R(fc)`` [rad].
    intercept_rad : float
        Where the line fitted to the upper half of the curve meets fc = 0 [rad].
    """
    f, psd = spec.frequency_hz, spec.roll_psd_rad2_hz
    df = float(f[1] - f[0]) if f.size > 1 else 1.0
    candidates = np.arange(AUTO_MIN_HZ, max_hz + 0.5 * step_hz, step_hz)
    residual = np.empty(candidates.size)
    for k, fc in enumerate(candidates):
        g = filter_gain(f, float(fc), spec.sample_rate_hz)
        residual[k] = math.sqrt(max(float(np.sum(psd * (1.0 - g) ** 2) * df), 0.0))
    upper = candidates >= 0.5 * (candidates[0] + candidates[-1])
    if upper.sum() >= 2:
        slope, intercept = np.polyfit(candidates[upper], residual[upper], 1)
    else:
        intercept = float(residual[-1])
    below = np.nonzero(residual <= intercept)[0]
    chosen = float(candidates[below[0]]) if below.size else float(candidates[-1])
    return chosen, candidates, residual, float(intercept)


def _removed_power(psd: np.ndarray, floor: float, removed_share, df: float):
    """Bins standing :data:`SIGNIFICANCE` above the floor, and the power per bin
    of their excess over it scaled by ``removed_share`` (the mean bin excluded)."""
    significant = psd > SIGNIFICANCE * floor
    significant[0] = False  # the mean is no motion
    return significant, np.where(significant, psd - floor, 0.0) * removed_share**2 * df


def _removed(spec: Spectrum, gain: np.ndarray, zmp_per_rad: np.ndarray, mg_N: float):
    """Significant removed content: ZMP amplitude, dominant bin, τ view."""
    f = spec.frequency_hz
    df = float(f[1] - f[0]) if f.size > 1 else 1.0
    significant, contribution = _removed_power(
        spec.roll_psd_rad2_hz, spec.roll_noise_psd_rad2_hz, (1.0 - gain) * zmp_per_rad, df
    )  # m² per bin
    total = float(np.sum(contribution))
    removed = math.sqrt(2.0 * total)
    dominant = float(f[int(np.argmax(contribution))]) if total > 0 else None
    tau_removed = None
    if spec.tau_psd_Nm2_hz is not None:
        _, tau_power = _removed_power(spec.tau_psd_Nm2_hz, spec.tau_noise_psd_Nm2_hz or 0.0, 1.0 - gain, df)
        tau_removed = math.sqrt(2.0 * float(np.sum(tau_power))) / mg_N
    return significant, removed, dominant, tau_removed


def _keep_cutoff(frequency_hz: float, sample_rate_hz: float) -> float | None:
    """Lowest cutoff whose forward–backward gain at ``frequency_hz`` reaches KEEP_GAIN [Hz]."""
    nyquist = 0.5 * sample_rate_hz
    # Analog Butterworth: G = 1/(1 + (f/fc)^(2N)) -> fc = f (1/G - 1)^(-1/(2N)); refine on the digital filter.
    fc = frequency_hz * (1.0 / KEEP_GAIN - 1.0) ** (-1.0 / (2 * FILTER_ORDER))
    for _ in range(60):
        if fc >= nyquist * 0.999:
            return None
        if filter_gain(np.array([frequency_hz]), fc, sample_rate_hz)[0] >= KEEP_GAIN:
            return float(math.ceil(fc * 10.0) / 10.0)
        fc *= 1.02
    return None


def _choose_cutoff(cutoff_hz, spec: Spectrum, top_hz: float):
    """The cutoff to use, its method and reason, and Winter's residual curve if it was chosen by it.

    Returns
    -------
    chosen_hz : float or None
    method : {"winter-residual", "fixed", "none"}
    reason : str
    residual : (candidates_hz, residual_rad, intercept_rad)
        Empty arrays and NaN unless ``cutoff_hz`` is :data:`AUTO`.
    """
    if isinstance(cutoff_hz, str):
        if cutoff_hz != AUTO:
            raise ValueError(f"cutoff_hz: expected a number, None or {AUTO!r}, got {cutoff_hz!r}")
        chosen, residual_f, residual_r, intercept = winter_cutoff(spec, top_hz)
        at_top = chosen >= residual_f[-1] - 1e-9
        reason = (
            f"Winter's residual analysis of the {spec.source} roll: the residual falls to the noise estimate "
            f"{intercept:.2g} rad at {chosen:g} Hz"
            + (f" (the highest candidate, {top_hz:g} Hz: no noise floor within reach)" if at_top else "")
        )
        return chosen, "winter-residual", reason, (residual_f, residual_r, intercept)
    nothing = (np.zeros(0), np.zeros(0), math.nan)
    if cutoff_hz is None:
        return None, "none", "no filter (cutoff_hz=None)", nothing
    return float(cutoff_hz), "fixed", f"given: {float(cutoff_hz):g} Hz", nothing


def assess(log, robot, cutoff_hz, grid_rate_hz: float | None = None) -> FilterCheck:
    """Choose (or take) the cutoff of a log and estimate what it removes.

    Parameters
    ----------
    log : LogData
        The log (SI columns).
    robot : Robot
        Gives the track (for the roll from the strokes) and J, M, h.
    cutoff_hz : float, None or "auto"
        A given cutoff [Hz], no filter, or the choice by Winter's residual
        analysis between :data:`AUTO_MIN_HZ` and :func:`auto_max_hz`.
    grid_rate_hz : float, optional
        Rate of the replay's grid when it is not the log's own [Hz]; the
        automatic cutoff stays below its Nyquist frequency too.

    Returns
    -------
    FilterCheck
    """
    t, roll, source = driving_roll(log, robot.track_m)
    tau = log.samples["tau_Nm"].to_numpy(dtype=float) if "tau_Nm" in log.samples.columns else None
    spec = amplitude_spectrum(t, roll, tau, source=source)
    mass = float(robot.total_mass_kg)
    h = float(robot.com_height_m) - float(getattr(robot, "roll_axis_height_m", 0.0))
    inertia = float(robot.roll_inertia_kgm2)
    mg = mass * GRAVITY_M_S2
    zmp_per_rad = (inertia * (_TWO_PI * spec.frequency_hz) ** 2 + h * mg) / mg
    rate = spec.sample_rate_hz if grid_rate_hz is None else min(spec.sample_rate_hz, float(grid_rate_hz))
    top = auto_max_hz(rate, float(np.max(np.diff(t))))
    chosen, method, reason, (residual_f, residual_r, intercept) = _choose_cutoff(cutoff_hz, spec, top)
    gain = filter_gain(spec.frequency_hz, chosen, spec.sample_rate_hz)
    significant, removed, dominant, tau_removed = _removed(spec, gain, zmp_per_rad, mg)
    keep = _keep_cutoff(dominant, spec.sample_rate_hz) if dominant is not None and chosen is not None else None
    return FilterCheck(
        cutoff_hz=chosen,
        method=method,
        reason=reason,
        spectrum=spec,
        gain=gain,
        zmp_per_rad_m=zmp_per_rad,
        significant=significant,
        removed_zmp_m=removed,
        removed_tau_zmp_m=tau_removed,
        dominant_hz=dominant,
        keep_cutoff_hz=keep,
        residual_cutoffs_hz=residual_f,
        residual_rad=residual_r,
        residual_intercept_rad=intercept,
        auto_max_hz=top,
        weight_N=mg,
    )


def localize(check: FilterCheck, threshold_m: float) -> tuple[float, float, float, float]:
    """When the removed content at the dominant frequency is strongest.

    The driving roll is band-passed around ``check.dominant_hz`` (zero-phase,
    half an octave each side); its Hilbert envelope times the removed share
    ``1 − G`` and the ZMP factor at that frequency is the ZMP movement the
    filter took out, sample by sample.

    Returns
    -------
    start_s, peak_s, end_s : float
        First and last time the envelope exceeds ``threshold_m`` (the whole
        log if it never does) and the time of its maximum [s].
    peak_m : float
        The envelope's maximum [m].
    """
    spec = check.spectrum
    x = spec.roll_uniform_rad
    fs = spec.sample_rate_hz
    grid = spec.start_s + np.arange(x.size) / fs
    t = grid[[0, -1]]
    f0 = float(check.dominant_hz)
    lo, hi = f0 / math.sqrt(2.0), min(f0 * math.sqrt(2.0), 0.45 * fs)
    if not lo < hi or x.size < 16:
        return float(t[0]), float(t[0]), float(t[-1]), float(check.removed_zmp_m)
    sos = signal.butter(2, [lo, hi], btype="bandpass", fs=fs, output="sos")
    band = signal.sosfiltfilt(sos, x - np.mean(x))
    k = int(np.argmin(np.abs(spec.frequency_hz - f0)))
    scale = (1.0 - check.gain[k]) * check.zmp_per_rad_m[k]
    envelope = np.abs(signal.hilbert(band)) * scale
    q = int(np.argmax(envelope))
    above = np.nonzero(envelope > threshold_m)[0]
    if above.size:
        return float(grid[above[0]]), float(grid[q]), float(grid[above[-1]]), float(envelope[q])
    return float(t[0]), float(grid[q]), float(t[-1]), float(envelope[q])
