"""Smooth prescribed trajectories from a log.

A kinematic replay differentiates the logged roll angle twice and the wheel
speeds once. Raw samples are not fit for that: white noise of 1e-5 rad on the
roll angle turns into ZMP errors of metres once differentiated twice. The log is
therefore

1. resampled onto a uniform grid (linear interpolation; the log's own stamps
   need not be uniform),
2. low-pass filtered with zero phase (Butterworth, forward–backward, so no
   delay is introduced between roll and wheel signals). The signal is extended
   at both ends by its odd reflection over :func:`filter_decay_samples` (the
   length after which the filter's impulse response has decayed to
   :data:`FILTER_DECAY` of its peak, at most the log's length), so the filter's
   start-up transient has died out before it reaches the log and a longer
   extension would not change the result,
3. represented by quintic interpolating splines (not-a-knot ends), whose
   derivatives and antiderivatives give rates, accelerations and wheel angles
   consistently. A cubic spline's second derivative at the knots is only
   second-order accurate (relative error ``(ω h)² / 12`` for a sinusoid of
   angular frequency ω at step h); the quintic's is fourth-order
   (``(ω h)⁴ / 720``).

Posture (paper Fig. 17): each front wheel sits on a leg that a ball screw moves
along the body z axis; the strokes ``s_L``, ``s_R`` (extension from the nominal
stance) set the pose of the body on its three contacts (see
``Robot.actuator_strokes_m``): roll ``tan θ = (s_L − s_R)/b``. The strokes come
from the log when it has them, otherwise from the logged roll through the
inverse kinematics ``s = ±(b/2) tan θ``; the roll that drives the model is the
one the strokes give, and the logged roll is kept for the residual. The model
is driven by the antisymmetric part ``±(s_L − s_R)/2``; a common part
``c = (s_L + s_R)/2`` would heave and pitch the body about the rear contact,
which the model leaves out, and is kept as ``actuator_common_m`` so that a
report can say how large it was.

Drive kinematics with cambered wheels. The robot-frame origin O is the midpoint
of the two front contacts, which lie on the frame's y axis at ``±b/(2 cos θ)``
(the wheels tilt with the body). With ``ωL``, ``ωR`` the spin rates relative
to the legs, no longitudinal slip at either contact gives

* ``v = r (ωL + ωR) / 2`` (forward speed of O),
* ``ω = r cos θ (ωR − ωL) / b`` (yaw rate),

which reduce to the plain differential drive ``v = r (ωL + ωR)/2``,
``ω = r (ωR − ωL)/b`` at θ = 0.

Lateral slip. With ``v_lat`` the lateral speed of O, the material point of a
wheel at its contact moves sideways, in the robot frame, at
``v_lat ± d/dt (b / (2 cos θ))`` (+ left, − right): the left hub, at
``y = (b/2) cos θ − (r − s) sin θ`` with the stroke ``s = (b/2) tan θ``, moves
at the rate of that, and the wheel's roll rate θ' about x moves the contact,
``r`` below the hub in the tilted wheel plane, by a further ``r cos θ θ'``;
the two add up to ``d/dt (b / (2 cos θ))`` (the spin about the axle moves the
contact point forward only). While the body leans the track on the floor
widens by ``b (1/cos θ − 1)``, so at least one wheel must slip sideways; a
rigid model cannot say which. The
neutral choice, the one that gives a log and its mirror image mirror-image
results, is that both wheels slip equally and oppositely and the axle midpoint
does not slip: the material point of the upper body at O (the contact point a
disc at the midpoint of the hubs would have) has no lateral velocity, so

* ``v_lat = 0`` (lateral speed of O in the robot frame).

This is what the exudyn replay constrains (one lateral no-slip condition at
the axle midpoint, none at the wheels) and what the Newton–Euler path
assumes. The heading and the floor position of the origin are integrated from
``v``, ``ω`` and ``v_lat``, starting at zero.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, fields

import numpy as np
from scipy import signal
from scipy.interpolate import BSpline, make_interp_spline

from zmp_analysis.dynamics import jets
from zmp_analysis.io.units import GAP_REFERENCE_CUTOFF_HZ

__all__ = [
    "DEFAULT_CUTOFF_HZ",
    "FILTER_ORDER",
    "FILTER_DECAY",
    "SPLINE_DEGREE",
    "filter_decay_samples",
    "Trajectory",
    "prescribe",
    "from_samples",
    "drive_rates",
    "median_grid",
    "uniform_grid",
]

#: Default low-pass cutoff [Hz]. The closed-loop roll dynamics and the turning
#: demand live below ~3 Hz, so 5 Hz keeps them while it removes most of the
#: sensor noise that the double differentiation of the roll would amplify
#: (what it costs and gains on the bundled logs: docs/accuracy.md). The reader's
#: default gap limit is half its period, so both take it from one place.
DEFAULT_CUTOFF_HZ = GAP_REFERENCE_CUTOFF_HZ

#: Order of the Butterworth low-pass filter (applied twice by ``sosfiltfilt``,
#: so the effective magnitude response is that of order 8 and zero phase).
FILTER_ORDER = 4

#: Relative level [-] below which the filter's impulse response counts as
#: decayed: a transient started that many samples away changes a result by less
#: than the round-off of double precision.
FILTER_DECAY = 1e-17

#: Degree of the interpolating splines that give derivatives and integrals.
SPLINE_DEGREE = 5


@dataclass
class Trajectory:
    """Prescribed motion of the robot on a uniform time grid.

    All arrays have shape ``(n,)``. Angles are in the robot frame (x forward,
    y left, z up; roll positive tilting the top toward −y).

    Attributes
    ----------
    time_s : (n,) float
        Uniform sample times [s], starting at the log's first time stamp.
    dt_s : float
        Time step [s].
    cutoff_hz : float or None
        Low-pass cutoff used [Hz]; ``None`` if the samples were not filtered.
    roll_rad, roll_rate_rad_s, roll_acc_rad_s2 : (n,) float
        Roll angle θ of the upper body [rad] and its derivatives [rad/s], [rad/s^2].
    wheel_left_rad, wheel_right_rad : (n,) float
        Wheel spin angles [rad], zero at the first sample.
    wheel_left_rad_s, wheel_right_rad_s : (n,) float
        Wheel spin rates [rad/s], positive rolling forward.
    wheel_left_rad_s2, wheel_right_rad_s2 : (n,) float
        Wheel spin accelerations [rad/s^2].
    v_m_s, accel_m_s2 : (n,) float
        Forward speed of the robot-frame origin [m/s] and its rate [m/s^2].
    yaw_rad, yaw_rate_rad_s, yaw_acc_rad_s2 : (n,) float
        Heading ψ [rad] (zero at the first sample), yaw rate ω [rad/s] (positive
        turning left), yaw acceleration [rad/s^2].
    x_m, y_m : (n,) float
        Floor position of the robot-frame origin in the world frame [m],
        zero at the first sample.
    v_lateral_m_s, v_lateral_rate_m_s2 : (n,) float
        Lateral speed of the robot-frame origin in the robot frame [m/s] and
        its rate [m/s^2]: zero, no lateral slip at the axle midpoint (see the
        module notes).
    actuator_left_m, actuator_right_m : (n,) float
        Ball-screw strokes that drive the model [m] (extension from the nominal
        stance; the antisymmetric pair ``±(s_L − s_R)/2``).
    actuator_left_m_s, actuator_right_m_s : (n,) float
        Stroke rates [m/s].
    actuator_left_m_s2, actuator_right_m_s2 : (n,) float
        Stroke accelerations [m/s^2].
    actuator_common_m : (n,) float
        Common part of the logged strokes ``(s_L + s_R)/2`` [m], not modelled
        (zero when the strokes come from the roll angle).
    roll_logged_rad : (n,) float
        The logged roll angle on the grid (filtered like the rest) [rad]; equal
        to ``roll_rad`` up to round-off when the strokes were derived from it.
    strokes_logged : bool
        True if the strokes come from the log's ``actuator_*_m`` columns.
    """

    time_s: np.ndarray
    dt_s: float
    cutoff_hz: float | None
    roll_rad: np.ndarray
    roll_rate_rad_s: np.ndarray
    roll_acc_rad_s2: np.ndarray
    wheel_left_rad: np.ndarray
    wheel_right_rad: np.ndarray
    wheel_left_rad_s: np.ndarray
    wheel_right_rad_s: np.ndarray
    wheel_left_rad_s2: np.ndarray
    wheel_right_rad_s2: np.ndarray
    v_m_s: np.ndarray
    accel_m_s2: np.ndarray
    yaw_rad: np.ndarray
    yaw_rate_rad_s: np.ndarray
    yaw_acc_rad_s2: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    v_lateral_m_s: np.ndarray
    v_lateral_rate_m_s2: np.ndarray
    actuator_left_m: np.ndarray
    actuator_right_m: np.ndarray
    actuator_left_m_s: np.ndarray
    actuator_right_m_s: np.ndarray
    actuator_left_m_s2: np.ndarray
    actuator_right_m_s2: np.ndarray
    actuator_common_m: np.ndarray
    roll_logged_rad: np.ndarray
    strokes_logged: bool = False

    def __len__(self) -> int:
        return int(self.time_s.size)

    def __repr__(self) -> str:
        cutoff = "unfiltered" if self.cutoff_hz is None else f"cutoff {self.cutoff_hz:g} Hz"
        return (
            f"Trajectory({len(self)} samples, dt {self.dt_s * 1e3:g} ms, "
            f"{self.time_s[0]:g}..{self.time_s[-1]:g} s, {cutoff})"
        )

    @property
    def turn_demand_m_s2(self) -> np.ndarray:
        """Turning demand v·ω of the robot-frame origin [m/s^2], shape (n,)."""
        return self.v_m_s * self.yaw_rate_rad_s

    def slice(self, start: int, stop: int) -> "Trajectory":
        """Samples ``start:stop`` as a new trajectory (arrays copied)."""
        values = {}
        for f in fields(self):
            value = getattr(self, f.name)
            values[f.name] = value[start:stop].copy() if isinstance(value, np.ndarray) else value
        return Trajectory(**values)


@functools.lru_cache(maxsize=64)
def filter_decay_samples(dt_s: float, cutoff_hz: float) -> int:
    """Length of the low-pass filter's impulse response down to :data:`FILTER_DECAY`.

    Parameters
    ----------
    dt_s : float
        Grid step [s].
    cutoff_hz : float
        Cutoff of the :data:`FILTER_ORDER` Butterworth low-pass [Hz], below the
        Nyquist frequency of the grid.

    Returns
    -------
    int
        The number of samples after which the filter's (one-pass) impulse
        response stays below :data:`FILTER_DECAY` of its peak: how far a start-up
        transient or an edge reaches into a filtered signal. Used for the
        filter's end extension here and for the overlap of chunked kinematics
        (:func:`zmp_analysis.analysis.chunks.overlap_samples`).
    """
    sos = _butter(dt_s, cutoff_hz)
    radius = float(np.max(np.abs(signal.sos2zpk(sos)[1])))
    # Twice the pure pole decay length covers the residues and the polynomial
    # growth of the cascade's response.
    length = int(2 * np.log(FILTER_DECAY) / np.log(radius)) + 64
    impulse = np.zeros(length)
    impulse[0] = 1.0
    h = np.abs(signal.sosfilt(sos, impulse))
    above = np.flatnonzero(h > FILTER_DECAY * h.max())
    return int(above[-1]) + 1


def _butter(dt_s: float, cutoff_hz: float) -> np.ndarray:
    # A copy: scipy's filters want a writable array, and the cached design is shared.
    return _butter_design(dt_s, cutoff_hz).copy()


@functools.lru_cache(maxsize=64)
def _butter_design(dt_s: float, cutoff_hz: float) -> np.ndarray:
    # Designed once per step and cutoff: a long log's chunks and the cutoff choice ask many times.
    return signal.butter(FILTER_ORDER, cutoff_hz, btype="low", fs=1.0 / dt_s, output="sos")


def _lowpass(x: np.ndarray, dt_s: float, cutoff_hz: float) -> np.ndarray:
    sos = _butter(dt_s, cutoff_hz)
    # Odd extension over the filter's decay length (capped by the log): the
    # start-up transient dies out inside it, and ramps and logs that start in
    # motion come through without an edge transient.
    padlen = min(max(3 * (2 * len(sos) + 1), filter_decay_samples(dt_s, cutoff_hz)), x.size - 1)
    return signal.sosfiltfilt(sos, x, padtype="odd", padlen=padlen)


def _spline(grid: np.ndarray, samples: np.ndarray):
    """Interpolating spline of degree :data:`SPLINE_DEGREE` (not-a-knot ends)
    of ``samples - samples[0]``; ``samples`` is (n,) or (n, m), one signal per column.

    Its derivatives are those of the samples' spline; leaving out the first
    value keeps a constant signal's derivatives exactly zero (the spline's
    coefficients carry the round-off of the values they interpolate, which
    its second derivative amplifies by ~1/h² at the ends). A grid too short
    for the degree (fewer than ``SPLINE_DEGREE + 1`` points) gets the cubic.
    Signals on one grid share its collocation matrix: solved together, each
    column's coefficients are those of its own spline, bit for bit, at a
    fraction of the cost.
    """
    degree = SPLINE_DEGREE if grid.size > SPLINE_DEGREE else 3
    return make_interp_spline(grid, samples - samples[0], k=degree)


def _columns(values: np.ndarray) -> list[np.ndarray]:
    """The columns of an (n, m) array, each contiguous."""
    return list(np.ascontiguousarray(values.T))


def _integrals(grid: np.ndarray, *signals: np.ndarray, spline=None) -> list[np.ndarray]:
    """Integral of the spline of each signal from the first grid point, on the grid.

    ``spline`` is the signals' spline when the caller already has it
    (:func:`_spline` of the signals as columns).
    """
    samples = np.column_stack(signals)
    if spline is None:
        spline = _spline(grid, samples)
    values = spline.antiderivative()(grid)
    return _columns(values - values[0] + samples[0] * (grid - grid[0])[:, None])


def median_grid(time_s: np.ndarray) -> tuple[np.ndarray, float]:
    """The uniform grid of a log's stamps at their median step.

    The step is adjusted so that the grid ends on the last stamp: a uniformly
    stamped log keeps its own time stamps.

    Returns
    -------
    grid : (n,) float
        Times [s] from the first stamp to the last.
    dt_s : float
        Step [s].
    """
    t = np.asarray(time_s, dtype=float)
    span = t[-1] - t[0]
    n = int(round(span / float(np.median(np.diff(t))))) + 1
    return np.linspace(t[0], t[-1], n), span / (n - 1)


def drive_rates(roll: jets.Jet, wheel_left: jets.Jet, wheel_right: jets.Jet, wheel_radius_m: float, track_m: float):
    """Forward speed, yaw rate and lateral speed of the robot-frame origin.

    Parameters
    ----------
    roll : Jet
        θ of the body [rad] with its rate [rad/s] and acceleration [rad/s^2].
    wheel_left, wheel_right : Jet
        Spin rates relative to the legs [rad/s] and their rates [rad/s^2].
    wheel_radius_m, track_m : float
        r and b [m].

    Returns
    -------
    v, yaw_rate, v_lateral : Jet
        ``r (ωL + ωR)/2`` [m/s], ``r cos θ (ωR − ωL)/b`` [rad/s] and 0 [m/s]
        (no lateral slip at the axle midpoint, see the module notes); values
        and first derivatives are exact (the second derivatives would need the
        roll's third).
    """
    r, b = float(wheel_radius_m), float(track_m)
    v = (wheel_left + wheel_right) * (0.5 * r)
    yaw_rate = jets.cos(roll) * (wheel_right - wheel_left) * (r / b)
    zero = np.zeros_like(np.asarray(v.v, dtype=float))
    v_lateral = jets.Jet(zero, zero.copy(), 0.0)
    return v, yaw_rate, v_lateral


def _check_samples(t: np.ndarray, actuator_left_m, actuator_right_m, source: str) -> None:
    if t.ndim != 1 or t.size < 4:
        raise ValueError(f"{source}: need at least 4 samples to prescribe a trajectory, got {t.size}")
    if not np.all(np.diff(t) > 0):
        raise ValueError(f"{source}: time_s must strictly increase")
    if (actuator_left_m is None) != (actuator_right_m is None):
        raise ValueError(f"{source}: give both actuator strokes or neither")


def uniform_grid(time_s: np.ndarray, rate_hz: float | None = None) -> tuple[np.ndarray, float]:
    """The uniform grid a trajectory is computed on, for the stamps ``time_s`` [s].

    Parameters
    ----------
    time_s : (m,) float ndarray
        Strictly increasing stamps [s], at least 2.
    rate_hz : float or None
        Grid rate [Hz], positive; None: the stamps' median step (:func:`median_grid`).

    Returns
    -------
    grid : (n,) float ndarray
        ``t0 + dt k`` [s] for the points within the log.
    dt_s : float
        Step [s].
    """
    if rate_hz is None:
        return median_grid(time_s)
    dt = 1.0 / float(rate_hz)
    n = int(np.floor((time_s[-1] - time_s[0]) / dt + 1e-9)) + 1
    return time_s[0] + dt * np.arange(n), dt


def _uniform_grid(t: np.ndarray, rate_hz: float | None, source: str) -> tuple[np.ndarray, float]:
    """:func:`uniform_grid`, refusing a rate that is not positive and a grid of fewer than 4 points."""
    if rate_hz is not None and (not np.isfinite(rate_hz) or rate_hz <= 0):
        raise ValueError(f"{source}: resample rate must be positive, got {rate_hz!r} Hz")
    grid, dt = uniform_grid(t, rate_hz)
    if grid.size < 4:
        raise ValueError(f"{source}: log spans only {grid.size} samples at {1 / dt:g} Hz")
    return grid, dt


def _smoothed(t: np.ndarray, signals: dict, grid: np.ndarray, dt: float, cutoff_hz: float | None, source: str) -> dict:
    """Each signal linearly interpolated onto the grid, then low-pass filtered unless ``cutoff_hz`` is None."""
    on_grid = {k: np.interp(grid, t, np.asarray(x, dtype=float)) for k, x in signals.items()}
    if cutoff_hz is None:
        return on_grid
    nyquist = 0.5 / dt
    if not np.isfinite(cutoff_hz) or cutoff_hz <= 0 or cutoff_hz >= nyquist:
        raise ValueError(
            f"{source}: cutoff {cutoff_hz!r} Hz must be positive and below the "
            f"Nyquist frequency {nyquist:g} Hz of the {1 / dt:g} Hz grid"
        )
    return {k: _lowpass(x, dt, cutoff_hz) for k, x in on_grid.items()}


def _jets(grid: np.ndarray, signals: dict, names: tuple[str, ...]):
    """The signals ``names`` with the first and second derivatives of their spline, and that spline
    (the signals as its columns, in the order of ``names``)."""
    spline = _spline(grid, np.column_stack([signals[k] for k in names]))
    first, second = _columns(spline(grid, 1)), _columns(spline(grid, 2))
    return {k: jets.Jet(signals[k], d, dd) for k, d, dd in zip(names, first, second)}, spline


def _spline_of(spline, names: tuple[str, ...], wanted: tuple[str, ...]):
    """The columns ``wanted`` of ``spline``, the spline of the signals ``names``."""
    columns = [names.index(k) for k in wanted]
    return BSpline(spline.t, spline.c[:, columns], spline.k, extrapolate=spline.extrapolate)


def _roll_and_strokes(jet: dict, signals: dict, grid: np.ndarray, track_m: float):
    """Roll jet that drives the model, the antisymmetric stroke jet ``(s_L − s_R)/2`` and the common part [m].

    From the logged strokes when ``jet`` has them (``sl``, ``sr``): roll
    ``atan((s_L − s_R)/b)``; otherwise from the logged roll through
    ``(b/2) tan θ``, the roll kept as logged (``atan(tan θ) = θ``) and no
    common part.
    """
    b = float(track_m)
    if "sl" in jet:
        half = (jet["sl"] - jet["sr"]) * 0.5
        common = 0.5 * (signals["sl"] + signals["sr"])
        return jets.atan(half * (2.0 / b)), half, common
    roll = jet["roll"]
    return roll, jets.tan(roll) * (0.5 * b), np.zeros(grid.size)


def _pose(grid: np.ndarray, v: jets.Jet, yaw_rate: jets.Jet, v_lat: jets.Jet):
    """Heading [rad] and world position of the origin ``(x, y)`` [m], integrated with the spline antiderivative."""
    (yaw,) = _integrals(grid, yaw_rate.v)
    cos_yaw, sin_yaw = np.cos(yaw), np.sin(yaw)
    x_m, y_m = _integrals(grid, v.v * cos_yaw - v_lat.v * sin_yaw, v.v * sin_yaw + v_lat.v * cos_yaw)
    return yaw, x_m, y_m


def from_samples(
    time_s,
    roll_rad,
    wheel_left_rad_s,
    wheel_right_rad_s,
    wheel_radius_m: float,
    track_m: float,
    cutoff_hz: float | None = DEFAULT_CUTOFF_HZ,
    rate_hz: float | None = None,
    source: str = "samples",
    actuator_left_m=None,
    actuator_right_m=None,
) -> Trajectory:
    """Build a trajectory from sampled roll angle, wheel speeds and strokes.

    The steps of the module notes: resample onto a uniform grid, low-pass
    filter, differentiate and integrate through the splines, then the drive
    kinematics (:func:`drive_rates`) and the pose.

    Parameters
    ----------
    time_s : (m,) array_like
        Strictly increasing sample times [s]; need not be uniform.
    roll_rad : (m,) array_like
        Logged roll angle θ [rad].
    wheel_left_rad_s, wheel_right_rad_s : (m,) array_like
        Driven wheel spin rates relative to the legs [rad/s], positive rolling
        forward.
    wheel_radius_m : float
        Wheel radius r [m].
    track_m : float
        Wheel track b [m] (distance between the front contacts at nominal stance).
    cutoff_hz : float or None, default DEFAULT_CUTOFF_HZ
        Zero-phase low-pass cutoff [Hz]; ``None`` skips filtering (for signals
        that are already smooth, such as analytic test profiles).
    rate_hz : float, optional
        Rate of the uniform grid [Hz]. Default: the inverse of the median step
        of ``time_s``.
    source : str
        Name used in error messages (the log file).
    actuator_left_m, actuator_right_m : (m,) array_like, optional
        Logged ball-screw strokes [m]. Without them the strokes follow from the
        roll angle through the inverse kinematics ``±(b/2) tan θ``.

    Returns
    -------
    Trajectory

    Raises
    ------
    ValueError
        If the grid or cutoff is unusable (fewer than 4 samples, cutoff not
        below the Nyquist frequency of the grid, non-positive rate), or only
        one stroke is given.
    """
    t = np.asarray(time_s, dtype=float)
    _check_samples(t, actuator_left_m, actuator_right_m, source)
    strokes_logged = actuator_left_m is not None
    grid, dt = _uniform_grid(t, rate_hz, source)
    signals = {"roll": roll_rad, "wl": wheel_left_rad_s, "wr": wheel_right_rad_s}
    if strokes_logged:
        signals |= {"sl": actuator_left_m, "sr": actuator_right_m}
    signals = _smoothed(t, signals, grid, dt, cutoff_hz, source)
    # One spline for the signals that are differentiated; the wheel angles integrate its wheel columns.
    names = ("sl", "sr", "wl", "wr") if strokes_logged else ("roll", "wl", "wr")
    jet, spline = _jets(grid, signals, names)
    roll, half, common = _roll_and_strokes(jet, signals, grid, track_m)
    left, right = half, -half
    wl, wr = jet["wl"], jet["wr"]
    wheel_left_rad, wheel_right_rad = _integrals(grid, signals["wl"], signals["wr"],
                                                 spline=_spline_of(spline, names, ("wl", "wr")))
    v, yaw_rate, v_lat = drive_rates(roll, wl, wr, wheel_radius_m, float(track_m))
    yaw, x_m, y_m = _pose(grid, v, yaw_rate, v_lat)
    return Trajectory(
        time_s=grid,
        dt_s=dt,
        cutoff_hz=None if cutoff_hz is None else float(cutoff_hz),
        roll_rad=np.asarray(roll.v, float),
        roll_rate_rad_s=np.asarray(roll.d, float),
        roll_acc_rad_s2=np.asarray(roll.dd, float),
        wheel_left_rad=wheel_left_rad,
        wheel_right_rad=wheel_right_rad,
        wheel_left_rad_s=wl.v,
        wheel_right_rad_s=wr.v,
        wheel_left_rad_s2=wl.d,
        wheel_right_rad_s2=wr.d,
        v_m_s=np.asarray(v.v, float),
        accel_m_s2=np.asarray(v.d, float),
        yaw_rad=yaw,
        yaw_rate_rad_s=np.asarray(yaw_rate.v, float),
        yaw_acc_rad_s2=np.asarray(yaw_rate.d, float),
        x_m=x_m,
        y_m=y_m,
        v_lateral_m_s=np.asarray(v_lat.v, float),
        v_lateral_rate_m_s2=np.asarray(v_lat.d, float),
        actuator_left_m=np.asarray(left.v, float),
        actuator_right_m=np.asarray(right.v, float),
        actuator_left_m_s=np.asarray(left.d, float),
        actuator_right_m_s=np.asarray(right.d, float),
        actuator_left_m_s2=np.asarray(left.dd, float),
        actuator_right_m_s2=np.asarray(right.dd, float),
        actuator_common_m=common,
        roll_logged_rad=signals["roll"],
        strokes_logged=strokes_logged,
    )


def prescribe(log, robot, cutoff_hz: float | None = DEFAULT_CUTOFF_HZ, rate_hz: float | None = None) -> Trajectory:
    """Prescribed trajectory of a log for the robot.

    Parameters
    ----------
    log : LogData
        The log (SI units, canonical columns). ``time_s``, ``roll_rad``, the
        two wheel speeds and, when both are logged, the strokes
        ``actuator_left_m`` / ``actuator_right_m`` are used; the gyro rate, if
        logged, is not, so the roll rate and acceleration are exactly the
        derivatives of the angle that drives the model.
    robot : Robot
        Supplies the wheel radius and the track.
    cutoff_hz : float or None, default DEFAULT_CUTOFF_HZ
        Zero-phase low-pass cutoff [Hz]; ``None`` disables filtering.
    rate_hz : float, optional
        Uniform grid rate [Hz]; default the log's median sample rate.

    Returns
    -------
    Trajectory
    """
    df = log.samples
    have = all(c in df.columns for c in ("actuator_left_m", "actuator_right_m"))
    strokes = (df["actuator_left_m"].to_numpy(), df["actuator_right_m"].to_numpy()) if have else (None, None)
    source = str(log.path) if getattr(log, "path", None) is not None else getattr(log, "name", "log")
    return from_samples(
        df["time_s"].to_numpy(),
        df["roll_rad"].to_numpy(),
        df["wheel_left_rad_s"].to_numpy(),
        df["wheel_right_rad_s"].to_numpy(),
        wheel_radius_m=robot.wheel_radius_m,
        track_m=robot.track_m,
        cutoff_hz=cutoff_hz,
        rate_hz=rate_hz,
        source=source,
        actuator_left_m=strokes[0],
        actuator_right_m=strokes[1],
    )
