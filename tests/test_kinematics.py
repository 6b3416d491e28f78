"""Kinematics: resampling, zero-phase filtering and derivatives against analytic profiles."""

from pathlib import Path

import numpy as np
import pytest
from scipy import signal

import zmp_analysis as za
from zmp_analysis.dynamics import kinematics, newton_euler, zmp
from zmp_analysis.dynamics.kinematics import from_samples

LOGS = Path(__file__).resolve().parent.parent / "logs"

R_M, B_M = 0.1, 0.4  # wheel radius and track of the test drive [m]


def test_constant_turn_follows_the_analytic_circle():
    # Constant wheel speeds: v and ω constant, the origin runs on a circle of
    # radius R = v/ω: x = R sin ωt, y = R (1 - cos ωt), heading ωt.
    t = np.arange(0, 6.0 + 1e-12, 1e-3)
    wl, wr = 9.0, 11.0  # [rad/s]
    traj = from_samples(t, np.zeros_like(t), np.full_like(t, wl), np.full_like(t, wr), R_M, B_M, cutoff_hz=8.0)
    v = R_M * (wl + wr) / 2
    w = R_M * (wr - wl) / B_M
    radius = v / w
    # A constant is a fixed point of the odd-padded zero-phase filter and the
    # splines reproduce it to rounding: 1e-9 is a few hundred ulps of the sums.
    np.testing.assert_allclose(traj.v_m_s, v, atol=1e-9)
    np.testing.assert_allclose(traj.yaw_rate_rad_s, w, atol=1e-9)
    np.testing.assert_allclose(traj.yaw_rad, w * (t - t[0]), atol=1e-9)
    # Position integrates v cos ψ with quintic splines at 1 ms: the error is
    # O(h^6 v ω^5) per unit time, far below 1e-8 m over 6 s.
    np.testing.assert_allclose(traj.x_m, radius * np.sin(w * t), atol=1e-8)
    np.testing.assert_allclose(traj.y_m, radius * (1 - np.cos(w * t)), atol=1e-8)
    np.testing.assert_allclose(traj.wheel_left_rad, wl * t, atol=1e-9)
    np.testing.assert_allclose(traj.accel_m_s2, 0.0, atol=1e-9)


def test_roll_derivatives_of_a_sinusoid():
    # θ = A sin(2π f t), f = 1 Hz, cutoff 8 Hz: the forward-backward 4th-order
    # Butterworth scales 1 Hz by 1/(1+(1/8)^8) ≈ 1 - 6e-8; the spline's second
    # derivative errs by ~(ω h)^4/720 ≈ 2e-12 relative at h = 1 ms. 1e-4 of the
    # amplitude covers both with margin; edges excluded (odd padding is exact for
    # a sine through zero at the start but not at an arbitrary end phase).
    A, f = 0.05, 1.0
    w = 2 * np.pi * f
    t = np.arange(0, 5.0 + 1e-12, 1e-3)
    traj = from_samples(t, A * np.sin(w * t), np.zeros_like(t), np.zeros_like(t), R_M, B_M, cutoff_hz=8.0)
    inner = (t > 0.5) & (t < 4.5)
    np.testing.assert_allclose(traj.roll_rad[inner], A * np.sin(w * t[inner]), atol=1e-4 * A)
    np.testing.assert_allclose(traj.roll_rate_rad_s[inner], A * w * np.cos(w * t[inner]), atol=1e-4 * A * w)
    np.testing.assert_allclose(traj.roll_acc_rad_s2[inner], -A * w**2 * np.sin(w * t[inner]), atol=1e-4 * A * w**2)


def test_non_uniform_time_stamps_are_resampled():
    # Jittered stamps (±0.3 ms around 1 ms): linear interpolation of a 0.5 Hz
    # sine errs by at most A ω² h² / 8 ≈ 2e-8 rad at h = 1.3 ms; 1e-6 rad leaves room
    # for the filter's edge handling inside the compared window.
    rng = np.random.default_rng(1)
    steps = 1e-3 + rng.uniform(-3e-4, 3e-4, 4000)
    t = np.concatenate([[0.0], np.cumsum(steps)])
    A, w = 0.05, 2 * np.pi * 0.5
    traj = from_samples(t, A * np.sin(w * t), np.zeros_like(t), np.zeros_like(t), R_M, B_M, cutoff_hz=8.0)
    assert np.allclose(np.diff(traj.time_s), traj.dt_s)
    # the grid step is the median step stretched so the grid ends on the last stamp
    assert traj.dt_s == pytest.approx(np.median(steps), rel=1e-3)
    assert traj.time_s[-1] == pytest.approx(t[-1], abs=1e-12)
    inner = (traj.time_s > 0.5) & (traj.time_s < traj.time_s[-1] - 0.5)
    np.testing.assert_allclose(traj.roll_rad[inner], A * np.sin(w * traj.time_s[inner]), atol=1e-6)


def test_log_starting_in_motion_has_no_start_transient():
    # Wheels already at speed at the first sample and accelerating linearly: the
    # odd padding continues value and slope, so v and v' at the start are exact
    # to the filter's passband ripple (none for a ramp): 1e-6 m/s, 1e-4 m/s^2.
    t = np.arange(0, 2.0 + 1e-12, 1e-3)
    w = 10.0 + 2.0 * t
    traj = from_samples(t, np.zeros_like(t), w, w, R_M, B_M, cutoff_hz=8.0)
    np.testing.assert_allclose(traj.v_m_s[:50], R_M * w[:50], atol=1e-6)
    np.testing.assert_allclose(traj.accel_m_s2[:50], R_M * 2.0, atol=1e-4)


def test_uniform_log_keeps_its_time_stamps():
    # 12 s at 1 kHz written as k/1000: the grid reproduces the stamps to rounding.
    t = np.arange(12001) / 1000.0
    traj = from_samples(t, np.zeros_like(t), np.zeros_like(t), np.zeros_like(t), R_M, B_M)
    np.testing.assert_allclose(traj.time_s, t, rtol=0, atol=1e-12)


def test_cutoff_above_nyquist_is_rejected():
    t = np.arange(0, 1.0, 0.01)
    with pytest.raises(ValueError, match="Nyquist"):
        from_samples(t, np.zeros_like(t), np.zeros_like(t), np.zeros_like(t), R_M, B_M, cutoff_hz=60.0)


def test_strokes_from_roll_and_roll_from_strokes():
    # Without logged strokes they follow from the roll through ±(b/2) tan θ with
    # their derivatives by the chain rule; given strokes, the roll is
    # atan((s_L − s_R)/b). θ = A sin(ωt) by hand; splines at 1 ms: ~1e-11 relative
    # on the second derivative (see above); 1e-4 of the amplitude again.
    A, w = 0.06, 2 * np.pi
    t = np.arange(0, 3.0 + 1e-12, 1e-3)
    th, th_d, th_dd = A * np.sin(w * t), A * w * np.cos(w * t), -A * w * w * np.sin(w * t)
    one = np.ones_like(t)
    traj = from_samples(t, th, 10 * one, 10 * one, R_M, B_M, cutoff_hz=None)
    assert not traj.strokes_logged
    s = 0.5 * B_M * np.tan(th)
    s_d = 0.5 * B_M * th_d / np.cos(th) ** 2
    s_dd = 0.5 * B_M * (th_dd / np.cos(th) ** 2 + 2 * np.tan(th) * th_d**2 / np.cos(th) ** 2)
    inner = slice(10, -10)
    np.testing.assert_allclose(traj.actuator_left_m, s, atol=1e-15)
    np.testing.assert_allclose(traj.actuator_right_m, -s, atol=1e-15)
    np.testing.assert_allclose(traj.actuator_left_m_s[inner], s_d[inner], atol=1e-4 * np.abs(s_d).max())
    np.testing.assert_allclose(traj.actuator_left_m_s2[inner], s_dd[inner], atol=1e-4 * np.abs(s_dd).max())
    np.testing.assert_allclose(traj.roll_rad, th, atol=0)
    # the same motion given as strokes, with the logged roll offset by 0.01 rad
    back = from_samples(t, th + 0.01, 10 * one, 10 * one, R_M, B_M, cutoff_hz=None,
                        actuator_left_m=s, actuator_right_m=-s)
    assert back.strokes_logged
    np.testing.assert_allclose(back.roll_rad, th, atol=1e-12)
    np.testing.assert_allclose(back.roll_logged_rad, th + 0.01, atol=1e-15)
    np.testing.assert_allclose(back.roll_rate_rad_s[inner], th_d[inner], atol=1e-4 * A * w)
    np.testing.assert_allclose(back.actuator_common_m, 0.0, atol=1e-15)
    # a common stroke is kept apart and does not drive the model
    shifted = from_samples(t, th, 10 * one, 10 * one, R_M, B_M, cutoff_hz=None,
                           actuator_left_m=s + 0.003, actuator_right_m=-s + 0.003)
    np.testing.assert_allclose(shifted.actuator_common_m, 0.003, atol=1e-15)
    np.testing.assert_allclose(shifted.actuator_left_m, s, atol=1e-15)
    with pytest.raises(ValueError, match="both actuator strokes"):
        from_samples(t, th, one, one, R_M, B_M, actuator_left_m=s)


def test_cambered_wheels_turn_slower_and_widen_the_track():
    # With the body (and the wheels) leaning by θ, the contacts lie at
    # ±b/(2 cos θ): the same spin difference yaws the robot at r cos θ Δω / b.
    t = np.arange(0, 2.0 + 1e-12, 1e-3)
    one = np.ones_like(t)
    theta = -0.06
    traj = from_samples(t, theta * one, 9 * one, 11 * one, R_M, B_M, cutoff_hz=None)
    np.testing.assert_allclose(traj.yaw_rate_rad_s, R_M * np.cos(theta) * 2 / B_M, rtol=1e-12)
    np.testing.assert_allclose(traj.v_m_s, R_M * 10, rtol=1e-12)
    np.testing.assert_allclose(traj.v_lateral_m_s, 0.0, atol=1e-15)


def test_widening_track_moves_both_contacts_out_equally():
    # Driving straight while the lean ramps up, the track on the floor widens to
    # b / cos θ. With no lateral slip at the axle midpoint (the symmetric choice)
    # the origin, midway between the contacts, keeps its floor line y = 0 and
    # each contact moves out by (b/2)(1/cos θ − 1): 0.5 mm at the end here.
    # Constraining one wheel instead would move the origin by that much.
    t = np.arange(0, 2.0 + 1e-12, 1e-3)
    one = np.ones_like(t)
    th = 0.05 * t
    traj = from_samples(t, th, 9 * one, 9 * one, R_M, B_M, cutoff_hz=None)
    np.testing.assert_allclose(traj.v_lateral_m_s, 0.0, atol=1e-15)
    np.testing.assert_allclose(traj.v_lateral_rate_m_s2, 0.0, atol=1e-15)
    np.testing.assert_allclose(traj.yaw_rad, 0.0, atol=1e-15)
    np.testing.assert_allclose(traj.y_m, 0.0, atol=1e-15)
    np.testing.assert_allclose(traj.x_m, R_M * 9 * t, atol=1e-12)
    widening = 0.5 * B_M * (1 / np.cos(th[-1]) - 1)
    assert widening > 4e-4  # what a one-sided choice would have moved the origin


# --- derivatives ------------------------------------------------------------


def _second_difference(x, h, points):
    """Central second difference of order points - 1 at the inner samples."""
    if points == 5:
        c = np.array([-1, 16, -30, 16, -1]) / 12.0
    else:
        c = np.array([2, -27, 270, -490, 270, -27, 2]) / 180.0
    m = len(c) // 2
    n = x.size
    return sum(c[k] * x[k : n - 2 * m + k] for k in range(len(c))) / (h * h), m


def test_second_derivative_of_a_sinusoid_is_fourth_order():
    # Reference: θ = A sin ωt by hand. For an interpolating quintic spline on a
    # uniform grid the second derivative at the knots of e^{iωt} is, away from
    # the ends, exactly the B-spline symbol ratio
    #   S''/f'' = (1 − (2/3) cos u − (1/3) cos 2u) / (u² (66 + 52 cos u + 2 cos 2u)/120),
    # u = ω h, whose expansion is 1 + u⁴/720 + O(u⁶): fourth order (a cubic
    # spline's is 1 − u²/12). 10 Hz at 1 ms: 2.2e-8 relative, well above the
    # round-off of the resampled stamps (~1e-11 relative here). The inner
    # samples (50 from the ends, where the not-a-knot end's influence has
    # decayed by 0.43⁵⁰) must match the symbol to 2 %, and halving the step
    # must cut their error by 2⁴ (to the O(u⁶) term: 15 to 17). The ends have
    # a larger error of their own, which must shrink at least as fast.
    A, w = 0.05, 2 * np.pi * 10.0

    def errors(h):
        t = h * np.arange(int(round(2.0 / h)) + 1)
        traj = from_samples(t, A * np.sin(w * t), np.zeros_like(t), np.zeros_like(t), R_M, B_M, cutoff_hz=None)
        err = np.abs(traj.roll_acc_rad_s2 + A * w * w * np.sin(w * t)) / (A * w * w)
        u = w * h
        symbol = (1 - (2 / 3) * np.cos(u) - (1 / 3) * np.cos(2 * u)) / (u * u * (66 + 52 * np.cos(u) + 2 * np.cos(2 * u)) / 120)
        assert symbol - 1 == pytest.approx(u**4 / 720, rel=0.02)
        assert err[50:-50].max() == pytest.approx(symbol - 1, rel=0.02)
        # the rate is a derivative order more accurate
        rate_err = np.abs(traj.roll_rate_rad_s - A * w * np.cos(w * t)) / (A * w)
        assert rate_err[50:-50].max() < 0.1 * (symbol - 1)
        return err[50:-50].max(), err.max()

    (inner_2, end_2), (inner_1, end_1) = errors(2e-3), errors(1e-3)
    assert 15 < inner_2 / inner_1 < 17
    assert end_2 / end_1 > 16


def test_second_derivative_matches_seven_point_differences_on_a_log():
    # The 500 Hz push log, filtered at 5 Hz: the stroke acceleration the
    # trajectory carries against central differences of the same filtered
    # stroke. Their leading errors, all proportional to the sixth derivative:
    # spline +h⁴/720, 5-point −h⁴/90, 7-point −h⁶/560 (negligible). So the
    # spline's distance to the 7-point difference is 1/8 of the 5-point one's;
    # 1/4 bounds it. A cubic spline's O(h²) error is ~2000 times larger here.
    log = za.read_log(LOGS / "push_default.csv")
    robot = za.load_robot()
    traj = kinematics.prescribe(log, robot, cutoff_hz=5.0)
    h = traj.dt_s
    x = traj.actuator_left_m  # the filtered (s_L − s_R)/2 on the grid
    d7, m7 = _second_difference(x, h, 7)
    d5, m5 = _second_difference(x, h, 5)
    d5 = d5[m7 - m5 : d5.size - (m7 - m5)]
    spline = traj.actuator_left_m_s2[m7:-m7]
    far = slice(50, -50)  # away from the spline's not-a-knot ends
    five_vs_seven = np.abs(d5 - d7)[far].max()
    assert np.abs(spline - d7)[far].max() <= 0.25 * five_vs_seven
    # and small on the signal's scale: 1e-7 of the peak acceleration
    assert np.abs(spline - d7)[far].max() <= 1e-7 * np.abs(d7).max()


# --- filter end extension ---------------------------------------------------


def test_filter_decay_length_matches_the_impulse_response():
    # Reference: the analog Butterworth's slowest pole pair decays as
    # exp(−2π fc sin(π/2N) t), reaching FILTER_DECAY after
    # ln(1/FILTER_DECAY) / (2π fc sin(π/2N)); the discrete response's residues
    # add a little (under 10 %). The response beyond the length stays below
    # FILTER_DECAY of its peak.
    for dt, fc in ((1e-3, 5.0), (2e-3, 5.0), (1e-3, 2.0)):
        n = kinematics.filter_decay_samples(dt, fc)
        rate = 2 * np.pi * fc * np.sin(np.pi / (2 * kinematics.FILTER_ORDER))
        analog = np.log(1 / kinematics.FILTER_DECAY) / rate / dt
        assert analog < n < 1.1 * analog
        sos = signal.butter(kinematics.FILTER_ORDER, fc, btype="low", fs=1 / dt, output="sos")
        h = np.abs(signal.sosfilt(sos, np.r_[1.0, np.zeros(3 * n)]))
        assert h[n:].max() < kinematics.FILTER_DECAY * h.max()


def test_filter_extension_is_long_enough(monkeypatch):
    # The odd extension at the log's ends is as long as the filter's impulse
    # response takes to decay to 1e-17, so a longer one must not change the
    # result: Newton–Euler ZMP of the turning log (12 s; it ends in motion)
    # with the derived extension against three times it, within 1e-9 m
    # (measured: round-off, ~4e-12 m). The former extension of four cutoff
    # periods (0.8 s) moved zmp_x by ~9e-7 m at the end: the check sees that.
    log = za.read_log(LOGS / "turning_default.csv")
    robot = za.load_robot()
    decay = kinematics.filter_decay_samples

    def zmp_with(extension):
        monkeypatch.setattr(kinematics, "filter_decay_samples", extension)
        traj = kinematics.prescribe(log, robot, cutoff_hz=5.0)
        return zmp.zmp_frame(newton_euler.solve(traj, robot))

    derived = zmp_with(decay)
    longer = zmp_with(lambda dt, fc: 3 * decay(dt, fc))
    shorter = zmp_with(lambda dt, fc: int(round(4.0 / (fc * dt))))
    for col in ("zmp_x_m", "zmp_y_m"):
        np.testing.assert_allclose(derived[col], longer[col], rtol=0, atol=1e-9)
    assert np.abs(shorter["zmp_x_m"] - longer["zmp_x_m"]).max() > 1e-7


def test_short_log_caps_the_extension():
    # A log shorter than the filter's decay length (40 samples at 1 kHz against
    # ~3300) is extended by what it has; a constant passes unchanged.
    t = np.arange(40) * 1e-3
    one = np.ones_like(t)
    traj = from_samples(t, 0.02 * one, 5 * one, 5 * one, R_M, B_M, cutoff_hz=5.0)
    np.testing.assert_allclose(traj.roll_rad, 0.02, atol=1e-12)
    np.testing.assert_allclose(traj.roll_acc_rad_s2, 0.0, atol=1e-6)
    # the smallest grid (4 samples) falls back to the cubic spline
    short = from_samples(t[:4], 0.02 * one[:4], 5 * one[:4], 5 * one[:4], R_M, B_M, cutoff_hz=None)
    np.testing.assert_allclose(short.wheel_left_rad, 5 * t[:4], atol=1e-12)
