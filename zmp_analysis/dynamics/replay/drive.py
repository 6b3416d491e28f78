"""The replay's drive: the trajectory's strokes and spin rates, extended back over the pre-roll, and the start.

Start
-----
The nodes start with the positions and velocities of the prescribed motion
(speed, yaw rate and lateral speed from the strokes and wheel rates through
:func:`zmp_analysis.dynamics.kinematics.drive_rates`' formulas, so that the
rolling constraints hold). exudyn's initial accelerations ignore the drives'
explicit time dependence (stroke and spin accelerations), and
generalized-alpha starts its algorithmic accelerations at the physical ones;
both give a start-up transient that decays by the spectral radius per step,
large for a log that starts with a roll acceleration, small for a steady
turn. The model therefore starts ``preroll_steps`` steps early on a Taylor
extension of the drive (:func:`extended_drive`) and returns only the
trajectory's samples.

Frames (Drake-style names): W the world, F the robot frame at the start of
the pre-roll (origin midway between the front contacts, x along the heading,
z up), B a body; the upper body and the legs are ``R_FB = Rx(θ)`` in F.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from zmp_analysis.dynamics import jets, kinematics
from zmp_analysis.dynamics.replay.rotations import rot_x, rot_y, rot_z

__all__ = ["DRIVES", "TRAJECTORY_FIELDS", "BodyStart", "check_trajectory", "extended_drive", "body_starts",
           "substep_trajectory"]

SIDES = ("left", "right")

#: Names of the four drives, the keys of :func:`extended_drive`'s offsets.
DRIVES = ("stroke_left", "stroke_right", "wheel_left", "wheel_right")

#: Trajectory fields the replay reads; each must be (n,) and finite.
TRAJECTORY_FIELDS = (
    "time_s",
    "actuator_left_m",
    "actuator_right_m",
    "actuator_left_m_s",
    "actuator_right_m_s",
    "actuator_left_m_s2",
    "actuator_right_m_s2",
    "wheel_left_rad",
    "wheel_right_rad",
    "wheel_left_rad_s",
    "wheel_right_rad_s",
    "wheel_left_rad_s2",
    "wheel_right_rad_s2",
    "yaw_rad",
    "x_m",
    "y_m",
)


def check_trajectory(traj, min_samples: int = 2) -> int:
    """Number of samples of ``traj`` after checking what the replay reads.

    ``min_samples`` is 2 for the time integration (it needs a step), 1 for the
    per-sample inverse dynamics.

    Raises
    ------
    ValueError
        Fewer than ``min_samples`` samples, a step that is not finite and positive, or a
        field of :data:`TRAJECTORY_FIELDS` of the wrong shape or not finite
        (the message names the field and the first bad sample).
    """
    n = int(np.asarray(traj.time_s).size)
    if n < min_samples:
        raise ValueError(f"replay: trajectory needs at least {min_samples} samples, got {n}")
    dt = float(traj.dt_s)
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"replay: trajectory dt_s must be finite and > 0, got {traj.dt_s!r}")
    for name in TRAJECTORY_FIELDS:
        values = np.asarray(getattr(traj, name), float)
        if values.shape != (n,):
            raise ValueError(f"replay: trajectory field {name} has shape {values.shape}, expected ({n},)")
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise ValueError(f"replay: trajectory field {name} is not finite at sample {bad[0]}")
    return n


def _quintic_hermite(y, d, dd, h: float, u: float):
    """Value, rate and acceleration at ``u`` in [0, 1) of each interval ``[k, k + 1]`` of the samples'
    quintic Hermite interpolant (the one polynomial of degree 5 that matches value, rate and
    acceleration at both ends); ``h`` is the step [s]."""
    u2, u3, u4, u5 = u * u, u**3, u**4, u**5
    basis = (
        (1 - 10 * u3 + 15 * u4 - 6 * u5, -30 * u2 + 60 * u3 - 30 * u4, -60 * u + 180 * u2 - 120 * u3),
        (u - 6 * u3 + 8 * u4 - 3 * u5, 1 - 18 * u2 + 32 * u3 - 15 * u4, -36 * u + 96 * u2 - 60 * u3),
        ((u2 - 3 * u3 + 3 * u4 - u5) / 2, (2 * u - 9 * u2 + 12 * u3 - 5 * u4) / 2, (2 - 18 * u + 36 * u2 - 20 * u3) / 2),
        (10 * u3 - 15 * u4 + 6 * u5, 30 * u2 - 60 * u3 + 30 * u4, 60 * u - 180 * u2 + 120 * u3),
        (-4 * u3 + 7 * u4 - 3 * u5, -12 * u2 + 28 * u3 - 15 * u4, -24 * u + 84 * u2 - 60 * u3),
        ((u3 - 2 * u4 + u5) / 2, (3 * u2 - 8 * u3 + 5 * u4) / 2, (6 * u - 24 * u2 + 20 * u3) / 2),
    )
    ends = (y[:-1], h * d[:-1], h * h * dd[:-1], y[1:], h * d[1:], h * h * dd[1:])
    scale = (1.0, 1.0 / h, 1.0 / (h * h))
    return [sum(b[order] * e for b, e in zip(basis, ends)) * scale[order] for order in range(3)]


def _cubic_hermite(y, d, h: float, u: float):
    """Value and rate at ``u`` in [0, 1) of each interval of the samples' cubic Hermite
    interpolant (value and rate matched at both ends); ``h`` is the step [s]."""
    u2, u3 = u * u, u**3
    basis = ((1 - 3 * u2 + 2 * u3, -6 * u + 6 * u2), (u - 2 * u2 + u3, 1 - 4 * u + 3 * u2),
             (3 * u2 - 2 * u3, 6 * u - 6 * u2), (-u2 + u3, -2 * u + 3 * u2))
    ends = (y[:-1], h * d[:-1], y[1:], h * d[1:])
    scale = (1.0, 1.0 / h)
    return [sum(b[order] * e for b, e in zip(basis, ends)) * scale[order] for order in range(2)]


def substep_trajectory(traj, substeps: int):
    """``traj`` itself for one step per sample, else the fields of :data:`TRAJECTORY_FIELDS` on a
    grid ``substeps`` times finer (every ``substeps``-th row a sample) and its ``dt_s``.

    The strokes (driven by position) follow the quintic Hermite interpolant of
    their value, rate and acceleration, the spin rates (driven by velocity)
    the cubic one of rate and acceleration: the rates and accelerations are
    the interpolants' derivatives, and the samples are kept bit for bit. The
    wheel angles and the pose, read only at the first sample, are interpolated
    linearly. Generalized-alpha's error in the contact forces is second order
    in the step: ``substeps`` steps per sample divide it by about ``substeps**2``.
    """
    substeps = int(substeps)
    if substeps == 1:
        return traj
    n = np.asarray(traj.time_s).size  # checked by the caller (check_trajectory)
    h = float(traj.dt_s)
    fine = (n - 1) * substeps + 1
    time_s = np.asarray(traj.time_s, float)
    fields = {"time_s": np.empty(fine)}
    fields["time_s"][::substeps] = time_s
    for j in range(1, substeps):
        fields["time_s"][j::substeps] = time_s[:-1] + (j / substeps) * h
    groups = [((f"actuator_{side}_m", f"actuator_{side}_m_s", f"actuator_{side}_m_s2"), _quintic_hermite)
              for side in SIDES]
    groups += [((f"wheel_{side}_rad_s", f"wheel_{side}_rad_s2"), _cubic_hermite) for side in SIDES]
    for names, interpolant in groups:
        samples = [np.asarray(getattr(traj, name), float) for name in names]
        out = [np.empty(fine) for _ in names]
        for o, values in zip(out, samples):  # the samples themselves, bit for bit
            o[::substeps] = values
        for j in range(1, substeps):
            for o, values in zip(out, interpolant(*samples, h, j / substeps)):
                o[j::substeps] = values
        fields.update(zip(names, out))
    for name in ("wheel_left_rad", "wheel_right_rad", "yaw_rad", "x_m", "y_m"):
        fields[name] = np.interp(fields["time_s"], time_s, np.asarray(getattr(traj, name), float))
    return SimpleNamespace(dt_s=h / substeps, **fields)


def _start_derivative(values, dt: float) -> float:
    """Time derivative at the first sample by a one-sided difference [unit/s].

    Second order (``(-3 x0 + 4 x1 - x2) / (2 dt)``) with three or more
    samples, first order with two.
    """
    x = np.asarray(values, float)
    if x.size >= 3:
        return float((-3.0 * x[0] + 4.0 * x[1] - x[2]) / (2.0 * dt))
    return float((x[1] - x[0]) / dt)


def extended_drive(traj, pre: int) -> tuple[dict, dict]:
    """Drive samples with ``pre`` samples prepended, and the state at the start.

    Before the first sample (``s = -pre dt ... -dt``) each stroke follows its
    third-order Taylor polynomial at the first sample and the spin rates their
    second-order one; the highest derivative (stroke jerk, spin jerk) is a
    one-sided difference of the trajectory's accelerations. The extension thus
    joins the trajectory with continuous stroke, rate, acceleration and jerk: a
    jerk jump at the junction would restart a (smaller) generalized-alpha
    transient there.

    Returns
    -------
    drive : dict of str to (pre + n,) ndarray
        ``stroke_left``, ``stroke_right`` [m], ``wheel_left``, ``wheel_right``
        [rad/s], one value per step end (index 0 = start of the pre-roll).
    start : dict of str to float
        At index 0: the stroke rates ``stroke_{side}_m_s`` [m/s] and the wheel
        angles ``wheel_{side}_rad`` [rad].
    """
    dt = float(traj.dt_s)
    s = -dt * np.arange(pre, 0, -1, dtype=float)
    s0 = -dt * pre
    drive, start = {}, {}
    for side in SIDES:
        acc = np.asarray(getattr(traj, f"actuator_{side}_m_s2"), float)
        x = np.asarray(getattr(traj, f"actuator_{side}_m"), float)
        x0, x_d = float(x[0]), float(getattr(traj, f"actuator_{side}_m_s")[0])
        x_dd, x_ddd = float(acc[0]), _start_derivative(acc, dt)
        before = x0 + x_d * s + x_dd * s**2 / 2.0 + x_ddd * s**3 / 6.0
        drive[f"stroke_{side}"] = np.concatenate([before, x])
        start[f"stroke_{side}_m_s"] = x_d + x_dd * s0 + x_ddd * s0**2 / 2.0
        rate = np.asarray(getattr(traj, f"wheel_{side}_rad_s"), float)
        spin_acc = np.asarray(getattr(traj, f"wheel_{side}_rad_s2"), float)
        w, w_d, w_dd = float(rate[0]), float(spin_acc[0]), _start_derivative(spin_acc, dt)
        drive[f"wheel_{side}"] = np.concatenate([w + w_d * s + w_dd * s**2 / 2.0, rate])
        angle0 = float(np.asarray(getattr(traj, f"wheel_{side}_rad"))[0])
        start[f"wheel_{side}_rad"] = angle0 + w * s0 + w_d * s0**2 / 2.0 + w_dd * s0**3 / 6.0
    return drive, start


@dataclass(frozen=True)
class BodyStart:
    """Where one body starts, in the world frame W.

    Attributes
    ----------
    reference_m : (3,) float
        The body's reference point at nominal stance, in robot-frame axes [m]
        (its COM; a wheel's hub).
    R_WB : (3, 3) float
        Rotation from the body's axes to W.
    p_WB_m : (3,) float
        World position of the reference point [m].
    v_WB_m_s : (3,) float
        Its velocity in W [m/s].
    w_WB_rad_s : (3,) float
        The body's angular velocity in W [rad/s].
    """

    reference_m: np.ndarray
    R_WB: np.ndarray
    p_WB_m: np.ndarray
    v_WB_m_s: np.ndarray
    w_WB_rad_s: np.ndarray


def body_starts(traj, drive: dict, start: dict, reference_m: dict, wheel_radius_m: float, track_m: float) -> dict:
    """State of every body at the start of the pre-roll, consistent with the drive.

    Parameters
    ----------
    traj : Trajectory
        Gives the pose ``(x_m, y_m, yaw_rad)`` of the first sample (the floor
        is flat, so the robot-frame results do not depend on the pose).
    drive, start : dict
        Of :func:`extended_drive`: the strokes and spin rates at index 0, the
        stroke rates and wheel angles there.
    reference_m : dict of str to (3,) float
        Reference point of each body of :data:`~zmp_analysis.model.BODIES`
        at nominal stance [m].
    wheel_radius_m, track_m : float
        r and b [m].

    Returns
    -------
    dict of str to BodyStart
        The roll follows from the strokes, ``tan θ = (s_L − s_R)/b``, the
        speeds of the rolling constraints from
        :func:`~zmp_analysis.dynamics.kinematics.drive_rates` (values and first
        derivatives of jets, the trajectory's own formulas); a leg and its
        wheel are displaced by the stroke along −z of the body.
    """
    r, b = float(wheel_radius_m), float(track_m)
    stroke0 = {side: float(drive[f"stroke_{side}"][0]) for side in SIDES}
    stroke_rate0 = {side: float(start[f"stroke_{side}_m_s"]) for side in SIDES}
    roll = jets.atan(
        jets.Jet((stroke0["left"] - stroke0["right"]) / b, (stroke_rate0["left"] - stroke_rate0["right"]) / b)
    )
    theta0, theta_rate0 = float(roll.v), float(roll.d)
    spin0 = {side: drive[f"wheel_{side}"][0] for side in SIDES}
    v, yaw_rate, v_lat = kinematics.drive_rates(roll, jets.Jet(spin0["left"]), jets.Jet(spin0["right"]), r, b)
    v0, yaw_rate0, v_lat0 = float(v.v), float(yaw_rate.v), float(v_lat.v)
    R_WF = rot_z(float(traj.yaw_rad[0]))
    R_FB = rot_x(theta0)
    p_WF = np.array([float(traj.x_m[0]), float(traj.y_m[0]), 0.0])
    w_WF_F = np.array([0.0, 0.0, yaw_rate0])
    w_WB_F = np.array([theta_rate0, 0.0, yaw_rate0])  # upper body and legs
    ez = np.array([0.0, 0.0, 1.0])

    def point_state(point_body, stroke=0.0, stroke_rate=0.0):
        """World position and velocity of a body point displaced by -stroke along body z."""
        rel = np.asarray(point_body, float) - stroke * ez
        p_FP = R_FB @ rel
        v_rel_F = np.cross([theta_rate0, 0.0, 0.0], p_FP) - stroke_rate * (R_FB @ ez)
        v_FP = np.array([v0, v_lat0, 0.0]) + np.cross(w_WF_F, p_FP) + v_rel_F
        return p_WF + R_WF @ p_FP, R_WF @ v_FP

    starts = {"upper": BodyStart(reference_m["upper"], R_WF @ R_FB, *point_state(reference_m["upper"]), R_WF @ w_WB_F)}
    for side in SIDES:
        leg, wheel = f"leg_{side}", f"wheel_{side}"
        starts[leg] = BodyStart(
            reference_m[leg], R_WF @ R_FB, *point_state(reference_m[leg], stroke0[side], stroke_rate0[side]), R_WF @ w_WB_F
        )
        w_wheel_F = w_WB_F + spin0[side] * (R_FB @ np.array([0.0, 1.0, 0.0]))
        starts[wheel] = BodyStart(
            reference_m[wheel],
            R_WF @ R_FB @ rot_y(start[f"wheel_{side}_rad"]),
            *point_state(reference_m[wheel], stroke0[side], stroke_rate0[side]),
            R_WF @ w_wheel_F,
        )
    return starts
