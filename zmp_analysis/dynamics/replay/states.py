"""Positions, velocities and accelerations of every body of the exudyn model at each sample (numpy only).

The prescribed motion fixes the state of every body at every sample: the roll
θ and the strokes place the upper body and the legs, the wheel angles turn the
wheels, and the floor pose ``(x, y, ψ)`` of the robot frame R places the
whole. A body point's absolute velocity and acceleration follow from its
motion relative to R (θ and the strokes, as :class:`~zmp_analysis.dynamics.jets.Jet`\\ s)
and R's own motion: origin velocity ``(v, v_lat, 0)``, acceleration
``(v' − ψ' v_lat, v_lat' + ψ' v, 0)``, angular velocity ``Ω = (0, 0, ψ')``.
The upper body and the legs turn with ``w = (θ', 0, ψ')`` (inertial rate
``(θ'', ψ' θ', ψ'')``); a wheel adds its spin φ' about its axle
``e_a = Rx(θ) e_y``.

Two poses: the *true* pose puts R at ``(x, y, ψ)`` and each wheel at its
angle; the *frozen* pose puts R at the world origin with ψ = 0 and each wheel
at angle 0, keeping every velocity and acceleration. On a flat level floor
with axisymmetric wheels the two give the same forces in R (see
:mod:`~zmp_analysis.dynamics.replay.inverse`), and in the frozen pose the
coordinates depend only on θ and the strokes.

The exudyn coordinates of a ``NodeRigidBodyEP`` with reference coordinates
``[p_ref, e_ref]``: ``q = [p − p_ref, e − e_ref]``, ``q̇ = [v, ė]``,
``q̈ = [a, ë]`` with ``ė = ½ G(e)ᵀ ω`` and ``ë = ½ G(ė)ᵀ ω + ½ G(e)ᵀ ω̇``
(ω in world axes), ``G = [−e_v, e0 I + [e_v]×]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zmp_analysis.dynamics import jets

__all__ = ["BodyStates", "body_states", "node_coordinates", "wheel_contact_points"]

SIDES = ("left", "right")


@dataclass(frozen=True)
class BodyStates:
    """One body's state at n samples, world axes.

    Attributes
    ----------
    p_m : (n, 3) float
        Position of the body's reference point [m].
    ep : (n, 4) float
        Euler parameters of its rotation.
    R : (n, 3, 3) float
        Its rotation (body axes to world).
    v_m_s, a_m_s2 : (n, 3) float
        Velocity [m/s] and acceleration [m/s^2] of the reference point.
    w_rad_s, w_dot_rad_s2 : (n, 3) float
        Angular velocity [rad/s] and its inertial rate [rad/s^2].
    """

    p_m: np.ndarray
    ep: np.ndarray
    R: np.ndarray
    v_m_s: np.ndarray
    a_m_s2: np.ndarray
    w_rad_s: np.ndarray
    w_dot_rad_s2: np.ndarray


def _stack(triple, n: int) -> np.ndarray:
    return np.stack([np.broadcast_to(np.asarray(c, float), (n,)) for c in triple], axis=1)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (n, 3) arrays (np.cross is several times slower at this size)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _quat_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product of (n, 4) quaternions ``[w, x, y, z]``."""
    pw, px, py, pz = p.T
    qw, qx, qy, qz = q.T
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=1,
    )


def _axis_quat(angle: np.ndarray, axis: int) -> np.ndarray:
    q = np.zeros((angle.size, 4))
    q[:, 0] = np.cos(0.5 * angle)
    q[:, 1 + axis] = np.sin(0.5 * angle)
    return q


def _rotation(ep: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotation matrices of unit quaternions."""
    w, x, y, z = ep.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1),
        ],
        axis=1,
    )


def _g_transpose_times(e: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``G(e)ᵀ ω`` for (n, 4) e and (n, 3) ω (``G`` as in the module notes)."""
    e0, e1, e2, e3 = e.T
    w0, w1, w2 = w.T
    return np.stack(
        [
            -e1 * w0 - e2 * w1 - e3 * w2,
            e0 * w0 + e3 * w1 - e2 * w2,
            -e3 * w0 + e0 * w1 + e1 * w2,
            e2 * w0 - e1 * w1 + e0 * w2,
        ],
        axis=1,
    )


class _Frame:
    """The robot frame's motion, the roll and the map from robot-frame axes to the world of one pose."""

    def __init__(self, traj, frozen: bool):
        n = len(traj)
        self.n = n
        self.theta = jets.Jet(np.asarray(traj.roll_rad, float), np.asarray(traj.roll_rate_rad_s, float),
                              np.asarray(traj.roll_acc_rad_s2, float))
        self.cos_t, self.sin_t = jets.cos(self.theta), jets.sin(self.theta)
        psi_d = np.asarray(traj.yaw_rate_rad_s, float)
        psi_dd = np.asarray(traj.yaw_acc_rad_s2, float)
        v, v_lat = np.asarray(traj.v_m_s, float), np.asarray(traj.v_lateral_m_s, float)
        zero = np.zeros(n)
        self.omega = _stack((zero, zero, psi_d), n)
        self.omega_dot = _stack((zero, zero, psi_dd), n)
        self.v_o = _stack((v, v_lat, zero), n)
        self.a_o = _stack((np.asarray(traj.accel_m_s2, float) - psi_d * v_lat,
                           np.asarray(traj.v_lateral_rate_m_s2, float) + psi_d * v, zero), n)
        th_d, th_dd = self.theta.d, self.theta.dd
        self.w = _stack((th_d, zero, psi_d), n)
        self.w_dot = _stack((th_dd, psi_d * th_d, psi_dd), n)
        self.q_roll = _axis_quat(np.asarray(traj.roll_rad, float), 0)
        self.frozen = frozen
        if frozen:  # R is the world frame: no yaw, no offset
            self.p_o, self.R_WR, self.q_yaw = 0.0, None, None
            return
        yaw = np.asarray(traj.yaw_rad, float)
        self.p_o = _stack((np.asarray(traj.x_m, float), np.asarray(traj.y_m, float), zero), n)
        c, s = np.cos(yaw), np.sin(yaw)
        self.R_WR = np.zeros((n, 3, 3))
        self.R_WR[:, 0, 0], self.R_WR[:, 0, 1] = c, -s
        self.R_WR[:, 1, 0], self.R_WR[:, 1, 1] = s, c
        self.R_WR[:, 2, 2] = 1.0
        self.q_yaw = _axis_quat(yaw, 2)

    def to_world(self, v_R: np.ndarray) -> np.ndarray:
        return v_R if self.R_WR is None else np.einsum("nij,nj->ni", self.R_WR, v_R)

    def point(self, b, stroke: jets.Jet | None = None):
        """World position, velocity and acceleration of body point ``b`` (nominal stance, robot frame).

        A leg point (``stroke`` given) is displaced by the stroke along −z of the body.
        """
        by, bz = jets.const(float(b[1])), jets.const(float(b[2]))
        if stroke is not None:
            bz = bz - stroke
        y = by * self.cos_t - bz * self.sin_t
        z = by * self.sin_t + bz * self.cos_t
        n = self.n
        r = _stack((float(b[0]), y.v, z.v), n)
        v_rel = _stack((0.0, y.d, z.d), n)
        a_rel = _stack((0.0, y.dd, z.dd), n)
        v = self.v_o + _cross(self.omega, r) + v_rel
        a = (self.a_o + _cross(self.omega_dot, r) + _cross(self.omega, _cross(self.omega, r))
             + 2.0 * _cross(self.omega, v_rel) + a_rel)
        return self.p_o + self.to_world(r), self.to_world(v), self.to_world(a)

    def body(self, p, v, a, q_body: np.ndarray, w_R: np.ndarray, w_dot_R: np.ndarray) -> BodyStates:
        ep = q_body if self.q_yaw is None else _quat_mul(self.q_yaw, q_body)
        return BodyStates(p, ep, _rotation(ep), v, a, self.to_world(w_R), self.to_world(w_dot_R))


def body_states(traj, reference_m: dict, hubs_m: dict, frozen: bool) -> dict:
    """The state of every body of the model at every sample of ``traj``.

    Parameters
    ----------
    traj : Trajectory
        The prescribed motion (n samples).
    reference_m : dict of str to (3,) float
        Each body's reference point at nominal stance, robot frame [m]: the
        COM of the upper body and the legs, a wheel's hub.
    hubs_m : dict of str to (3,) float
        The hubs by side [m] (the wheels' axles pass through them).
    frozen : bool
        The frozen pose (R at the origin, ψ = 0, wheel angles 0) instead of
        the true one; velocities and accelerations are the same.

    Returns
    -------
    dict of str to BodyStates
        By body name, world axes.
    """
    frame = _Frame(traj, frozen)
    n = frame.n
    states = {}
    p, v, a = frame.point(reference_m["upper"])
    states["upper"] = frame.body(p, v, a, frame.q_roll, frame.w, frame.w_dot)
    cos_t, sin_t = np.cos(np.asarray(traj.roll_rad, float)), np.sin(np.asarray(traj.roll_rad, float))
    e_a = _stack((0.0, cos_t, sin_t), n)  # the axle, Rx(θ) e_y, robot axes
    for side in SIDES:
        stroke = jets.Jet(np.asarray(getattr(traj, f"actuator_{side}_m"), float),
                          np.asarray(getattr(traj, f"actuator_{side}_m_s"), float),
                          np.asarray(getattr(traj, f"actuator_{side}_m_s2"), float))
        p, v, a = frame.point(reference_m[f"leg_{side}"], stroke)
        states[f"leg_{side}"] = frame.body(p, v, a, frame.q_roll, frame.w, frame.w_dot)
        spin_d = np.asarray(getattr(traj, f"wheel_{side}_rad_s"), float)[:, None]
        spin_dd = np.asarray(getattr(traj, f"wheel_{side}_rad_s2"), float)[:, None]
        w_wheel = frame.w + spin_d * e_a
        w_wheel_dot = frame.w_dot + spin_dd * e_a + spin_d * _cross(frame.w, e_a)
        p, v, a = frame.point(hubs_m[side], stroke)
        if frozen:  # wheel angle 0
            q_wheel = frame.q_roll
        else:
            q_wheel = _quat_mul(frame.q_roll, _axis_quat(np.asarray(getattr(traj, f"wheel_{side}_rad"), float), 1))
        states[f"wheel_{side}"] = frame.body(p, v, a, q_wheel, w_wheel, w_wheel_dot)
    return states


def node_coordinates(states: dict, bodies, reference_m: dict, columns=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """exudyn's ODE2 coordinates, velocities and accelerations, each (n, 7 · len(bodies)).

    Each node's reference coordinates are its body's reference point and the
    identity rotation ``e_ref = (1, 0, 0, 0)``. ``columns`` gives, per body
    in ``bodies`` order, the 7 output columns of its node (exudyn's ODE2
    indices); default the nodes one after the other in ``bodies`` order.
    """
    n = states[bodies[0]].p_m.shape[0]
    width = 7 * len(bodies)
    if columns is None:
        columns = [list(range(7 * k, 7 * k + 7)) for k in range(len(bodies))]
    q, q_t, q_tt = np.empty((n, width)), np.empty((n, width)), np.empty((n, width))
    for body, cols in zip(bodies, columns):
        s = states[body]
        pos, rot = list(cols[:3]), list(cols[3:])
        ep_t = 0.5 * _g_transpose_times(s.ep, s.w_rad_s)
        q[:, pos] = s.p_m - np.asarray(reference_m[body], float)
        q[:, rot] = s.ep - np.array([1.0, 0.0, 0.0, 0.0])
        q_t[:, pos] = s.v_m_s
        q_t[:, rot] = ep_t
        q_tt[:, pos] = s.a_m_s2
        q_tt[:, rot] = 0.5 * _g_transpose_times(ep_t, s.w_rad_s) + 0.5 * _g_transpose_times(s.ep, s.w_dot_rad_s2)
    return q, q_t, q_tt


def wheel_contact_points(states: dict, wheel_radius_m: float) -> dict:
    """Each front wheel's floor contact [m], (n, 3) world, as exudyn's rolling disc defines it.

    ``p_C = p_hub + r w3`` with ``w1`` the disc axis (the wheel's y axis),
    ``w_fwd = w1 × e_z / |w1 × e_z|`` and ``w3 = w1 × w_fwd``.
    """
    out = {}
    ez = np.array([0.0, 0.0, 1.0])
    for side in SIDES:
        s = states[f"wheel_{side}"]
        w1 = s.R[:, :, 1]
        fwd = _cross(w1, np.broadcast_to(ez, w1.shape))
        fwd /= np.linalg.norm(fwd, axis=1, keepdims=True)
        out[side] = s.p_m + float(wheel_radius_m) * _cross(w1, fwd)
    return out
