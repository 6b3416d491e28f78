"""Kinematics: resampling, zero-phase filtering and derivatives against analytic profiles."""

import numpy as np
import pytest

from zmp_analysis.kinematics import from_samples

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
    # Position integrates v cos ψ with cubic splines at 1 ms: the local error is
    # O(h^4 v ω^3), far below 1e-8 m over 6 s.
    np.testing.assert_allclose(traj.x_m, radius * np.sin(w * t), atol=1e-8)
    np.testing.assert_allclose(traj.y_m, radius * (1 - np.cos(w * t)), atol=1e-8)
    np.testing.assert_allclose(traj.wheel_left_rad, wl * t, atol=1e-9)
    np.testing.assert_allclose(traj.accel_m_s2, 0.0, atol=1e-9)


def test_roll_derivatives_of_a_sinusoid():
    # θ = A sin(2π f t), f = 1 Hz, cutoff 8 Hz: the forward-backward 4th-order
    # Butterworth scales 1 Hz by 1/(1+(1/8)^8) ≈ 1 - 6e-8; the cubic-spline second
    # derivative errs by ~(ω h)^2/12 ≈ 3e-6 relative at h = 1 ms. 1e-4 of the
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
    # atan((s_L − s_R)/b). θ = A sin(ωt) by hand; splines at 1 ms: 1e-6 relative
    # on the second derivative (see above), so 1e-4 of the amplitude again.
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
    # ±b/(2 cos θ): the same spin difference yaws the robot at r cos θ Δω / b,
    # and while θ changes the origin (midway between the contacts) moves
    # sideways at −d/dt (b/(2 cos θ)) because the left contact stays put.
    t = np.arange(0, 2.0 + 1e-12, 1e-3)
    one = np.ones_like(t)
    theta = -0.06
    traj = from_samples(t, theta * one, 9 * one, 11 * one, R_M, B_M, cutoff_hz=None)
    np.testing.assert_allclose(traj.yaw_rate_rad_s, R_M * np.cos(theta) * 2 / B_M, rtol=1e-12)
    np.testing.assert_allclose(traj.v_m_s, R_M * 10, rtol=1e-12)
    np.testing.assert_allclose(traj.v_lateral_m_s, 0.0, atol=1e-15)
    th = 0.05 * t  # a roll ramp: d/dt (b/(2 cos θ)) = (b/2) tan θ sec θ θ'
    traj = from_samples(t, th, 9 * one, 9 * one, R_M, B_M, cutoff_hz=None)
    expected = -0.5 * B_M * np.tan(th) / np.cos(th) * 0.05
    np.testing.assert_allclose(traj.v_lateral_m_s[5:-5], expected[5:-5], atol=1e-10)
