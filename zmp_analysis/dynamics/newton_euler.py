"""Independent Newton–Euler path: floor reaction and actuator forces from momentum rates.

The robot is five rigid bodies (paper Fig. 17, :data:`~zmp_analysis.model.BODIES`): the upper
body, two legs that the ball screws move along the body z axis, and two wheels
spinning on the legs. Given the prescribed trajectory, the pose of every body is
known in closed form as a function of the strokes, so every centre-of-mass
acceleration and angular-momentum rate follows without solving any constraint:

.. math::

    F = \\sum_i m_i (a_i + g\\,e_z), \\qquad
    M_O = \\sum_i r_i \\times m_i (a_i + g\\,e_z) + \\dot H_i

about the robot-frame origin O on the floor. The zero moment point on the flat
floor is ``p_x = -M_Oy / F_z``, ``p_y = M_Ox / F_z``.

Geometry (robot frame: origin O midway between the front contacts, x along
the heading, z up). The body is rolled by θ about the x axis through O
(``R = Rx(θ)``); a leg is displaced by its stroke s along ``−R e_z``; a wheel
also spins by its angle about ``R e_y``. The wheels tilt with the body, so the
front contacts, the lowest points of the wheels, are the body points
``(0, ±b/2, −s)``: in the robot frame ``(0, ±b/(2 cos θ), 0)`` with
``s = ±(b/2) tan θ``. The rear contact is the body point ``(x_rear, 0, 0)``.
The frame's origin moves with the forward speed ``v``, the lateral speed
``v_lat`` and the yaw rate ``ψ'`` of :mod:`zmp_analysis.dynamics.kinematics`. There
``v_lat = 0``: the axle midpoint does not slip sideways, and as the body leans
and the track on the floor widens to ``b/cos θ`` both wheels slip sideways
equally and oppositely, so a log and its mirror image give mirror-image
results. The exudyn replay imposes the same condition.

Forces. With three contacts the normal forces are statically determinate:
``Σ fz = F_z``, ``Σ y fz = M_Ox``, ``−Σ x fz = M_Oy``. The omni wheel transmits
no tangential force, so the longitudinal forces of the front wheels follow from
``F_x`` and the yaw moment (both front contacts lie on the y axis, so the
lateral forces have no yaw arm); the lateral force is determined only as the
sum over both front wheels (``fy_front_N``). Its split does not change the
motion or the floor reaction, but it does change the leg forces: a lateral force
f on a wheel adds ``−sin θ · f`` to that ball screw's axial force (the screw
tilts with the body). The leg forces below use the even split, ``fy_front/2``
on each wheel, the split that matches the symmetric slip of the kinematics and
treats left and right alike; putting all of it on one wheel would change τ_id
by ``(b/2) sin θ · fy_front``.

Actuators. Each leg with its wheel is a subsystem on which the upper body acts
through the ball-screw (prismatic) joint. Its momentum balance gives the joint
force on the leg, ``F_J = Σ m (a + g e_z) − f_C`` (f_C the floor force on the
wheel), and the actuator's axial force, positive pushing the leg down and the
body up, is ``F_act = −e · F_J`` with ``e = R e_z`` the screw axis. The paper's
Eq. (1) roll moment of the two actuators is ``τ_id = (b/2)(F_L − F_R)``.

Everything is expressed in the robot frame (it moves and yaws with the robot),
vectorised over samples. The wheel centres of mass are taken at the hubs (the
meshes put them there to float32 rounding). Nothing here is shared with the
exudyn replay except the robot description and the trajectory.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from zmp_analysis.dynamics import jets
from zmp_analysis.model import GRAVITY_M_S2

__all__ = ["solve", "body_loads"]

SIDES = ("left", "right")


def _cross(a, b):
    """Cross product of vectors given as component triples of (n,) arrays or floats."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _matvec(m: np.ndarray, v):
    """Constant (3, 3) matrix times a component triple."""
    return tuple(m[i, 0] * v[0] + m[i, 1] * v[1] + m[i, 2] * v[2] for i in range(3))


class _Roll:
    """Rx(θ) for component triples: ``apply`` maps body to robot axes, ``apply_t`` back."""

    def __init__(self, theta):
        self.c, self.s = np.cos(theta), np.sin(theta)

    def apply(self, v):
        return (v[0], self.c * v[1] - self.s * v[2], self.s * v[1] + self.c * v[2])

    def apply_t(self, v):
        return (v[0], self.c * v[1] + self.s * v[2], -self.s * v[1] + self.c * v[2])


def _euler(inertia: np.ndarray, rot: _Roll, w, w_dot):
    """Ḣ = R (I ẇ_b + w_b × I w_b) with w_b = Rᵀ w, ẇ_b = Rᵀ ẇ (component triples)."""
    w_b = rot.apply_t(w)
    w_b_dot = rot.apply_t(w_dot)
    iw = _matvec(inertia, w_b)
    iwd = _matvec(inertia, w_b_dot)
    wx = _cross(w_b, iw)
    return rot.apply((iwd[0] + wx[0], iwd[1] + wx[1], iwd[2] + wx[2]))


class _FrameMotion:
    """The robot frame's motion and the body's roll of a trajectory, for the points of the bodies.

    The frame turns with Ω = (0, 0, ψ') and its origin accelerates by
    a_O = (v' − ψ' v_lat, v_lat' + ψ' v, 0); the body and the legs turn with
    ``w = (θ', 0, ψ')``, inertial rate ``ẇ = (θ'', ψ' θ', ψ'')``.
    """

    def __init__(self, traj):
        self.psi_d = traj.yaw_rate_rad_s
        self.psi_dd = traj.yaw_acc_rad_s2
        self.psi_d2 = self.psi_d * self.psi_d
        v_lat = traj.v_lateral_m_s
        self.a_ox = traj.accel_m_s2 - self.psi_d * v_lat
        self.a_oy = traj.v_lateral_rate_m_s2 + traj.v_m_s * self.psi_d
        theta = jets.Jet(traj.roll_rad, traj.roll_rate_rad_s, traj.roll_acc_rad_s2)
        self.cos_t, self.sin_t = jets.cos(theta), jets.sin(theta)
        self.rot = _Roll(traj.roll_rad)
        th_d, th_dd = traj.roll_rate_rad_s, traj.roll_acc_rad_s2
        self.w = (th_d, 0.0, self.psi_d)
        self.w_dot = (th_dd, self.psi_d * th_d, self.psi_dd)

    def position(self, b, stroke=None):
        """Robot-frame position of the body point b (a leg point if stroke is given) as jets."""
        by, bz = jets.const(float(b[1])), jets.const(float(b[2]))
        if stroke is not None:
            bz = bz - stroke
        return (jets.const(float(b[0])), by * self.cos_t - bz * self.sin_t, by * self.sin_t + bz * self.cos_t)

    def absolute_accel(self, p):
        """Position r and absolute acceleration of a point given as a triple of jets (relative motion)."""
        r = tuple(np.asarray(c.v, float) for c in p)
        v_rel = tuple(np.asarray(c.d, float) for c in p)
        a_rel = tuple(np.asarray(c.dd, float) for c in p)
        psi_d, psi_dd, psi_d2 = self.psi_d, self.psi_dd, self.psi_d2
        accel = (
            self.a_ox - psi_dd * r[1] - psi_d2 * r[0] - 2.0 * psi_d * v_rel[1] + a_rel[0],
            self.a_oy + psi_dd * r[0] - psi_d2 * r[1] + 2.0 * psi_d * v_rel[0] + a_rel[1],
            a_rel[2],
        )
        return r, accel


def _leg_and_wheel_loads(traj, robot, motion: _FrameMotion, side: str) -> dict:
    """Loads of ``leg_{side}`` and ``wheel_{side}`` (see :func:`body_loads`), in that order."""
    rot, w, w_dot = motion.rot, motion.w, motion.w_dot
    e_y = (0.0, rot.c, rot.s)
    stroke = jets.Jet(
        getattr(traj, f"actuator_{side}_m"),
        getattr(traj, f"actuator_{side}_m_s"),
        getattr(traj, f"actuator_{side}_m_s2"),
    )
    loads = {}
    mp = robot.body_mass(f"leg_{side}")
    r, a = motion.absolute_accel(motion.position(mp.com_m, stroke))
    loads[f"leg_{side}"] = (mp.mass_kg, r, a, _euler(np.asarray(mp.inertia_com_kgm2, float), rot, w, w_dot))

    mp = robot.body_mass(f"wheel_{side}")
    r, a = motion.absolute_accel(motion.position(robot.wheel_hub_m(side), stroke))
    spin_d = getattr(traj, f"wheel_{side}_rad_s")
    spin_dd = getattr(traj, f"wheel_{side}_rad_s2")
    w_wheel = tuple(w[k] + spin_d * e_y[k] for k in range(3))
    w_x_ey = _cross(w, e_y)
    w_wheel_dot = tuple(w_dot[k] + spin_dd * e_y[k] + spin_d * w_x_ey[k] for k in range(3))
    # Axisymmetric wheel: its inertia in robot axes depends only on the axle's
    # direction, so R = Rx(θ) stands for the wheel's rotation.
    hdot = _euler(np.asarray(mp.inertia_com_kgm2, float), rot, w_wheel, w_wheel_dot)
    loads[f"wheel_{side}"] = (mp.mass_kg, r, a, hdot)
    return loads


def body_loads(traj, robot):
    """Inertial loads of each body, in the robot frame.

    Vectors are component triples ``(x, y, z)`` of (n,) arrays (or floats for
    constant components), which keeps the computation free of (n, 3, 3)
    temporaries.

    Parameters
    ----------
    traj : Trajectory
        Prescribed motion (n samples).
    robot : Robot
        Mass properties of the bodies ``upper``, ``leg_left``, ``leg_right``,
        ``wheel_left``, ``wheel_right`` (nominal stance, robot frame).

    Returns
    -------
    dict
        ``{body: (m, r, a, hdot)}`` with mass [kg], the COM position relative to
        the origin [m], the absolute COM acceleration [m/s^2] and the rate of
        angular momentum about the COM [N m], each a triple in robot-frame axes;
        in the order upper, then leg and wheel of the left and the right side.

    Notes
    -----
    The robot frame turns with Ω = (0, 0, ψ') and its origin accelerates by
    a_O = (v' − ψ' v_lat, v_lat' + ψ' v, 0). A point at r with velocity v_rel
    and acceleration a_rel relative to that frame accelerates by
    ``a_O + Ω' × r + Ω × (Ω × r) + 2 Ω × v_rel + a_rel``; r, v_rel and a_rel of
    every COM come from its position written as a :class:`~zmp_analysis.dynamics.jets.Jet`
    of the roll angle and the strokes. The body and the legs turn with
    ``w = (θ', 0, ψ')``, inertial rate ``ẇ = (θ'', ψ' θ', ψ'')``; a wheel adds
    its spin φ' about ``e_y = R e_y``: ``w + φ' e_y``, rate
    ``ẇ + φ'' e_y + φ' (w × e_y)``.
    """
    motion = _FrameMotion(traj)
    loads = {}
    mp = robot.body_mass("upper")
    r, a = motion.absolute_accel(motion.position(mp.com_m))
    loads["upper"] = (mp.mass_kg, r, a, _euler(np.asarray(mp.inertia_com_kgm2, float), motion.rot, motion.w, motion.w_dot))
    for side in SIDES:
        loads.update(_leg_and_wheel_loads(traj, robot, motion, side))
    return loads


def _wrench(traj, robot, g: float):
    """Total force and moment about the origin that the floor must supply, and each leg+wheel subsystem's force.

    Sums ``m (a + g e_z)``, ``r × m (a + g e_z) + Ḣ`` over the bodies, and
    ``m (a + g e_z)`` over each side's leg and wheel (component triples).
    """
    n = len(traj)
    force = [np.zeros(n), np.zeros(n), np.zeros(n)]
    moment = [np.zeros(n), np.zeros(n), np.zeros(n)]
    subsystem = {side: [np.zeros(n), np.zeros(n), np.zeros(n)] for side in SIDES}
    for body, (m, r, a, hd) in body_loads(traj, robot).items():
        f = (m * a[0], m * a[1], m * (a[2] + g))
        rf = _cross(r, f)
        for k in range(3):
            force[k] += f[k]
            moment[k] += rf[k] + hd[k]
        side = body.rpartition("_")[2]
        if side in subsystem:
            for k in range(3):
                subsystem[side][k] += f[k]
    return force, moment, subsystem


def _leg_forces(subsystem: dict, contact_force: dict, sin_t, cos_t, n: int):
    """Joint force of the upper body on each leg (columns) and the screws' axial forces (module notes)."""
    axis = (0.0, -sin_t, cos_t)  # R e_z
    columns = {}
    actuator = {}
    for side in SIDES:
        joint = tuple(subsystem[side][k] - contact_force[side][k] for k in range(3))
        actuator[side] = -_dot(axis, joint)
        for k, name in enumerate("xyz"):
            columns[f"joint_{side}_f{name}_N"] = joint[k] + np.zeros(n)
    return columns, actuator


def solve(traj, robot, gravity_m_s2: float = GRAVITY_M_S2) -> pd.DataFrame:
    """Floor reaction and actuator forces from the momentum rates of all bodies.

    Parameters
    ----------
    traj : Trajectory
        Prescribed motion (n samples).
    robot : Robot
        Robot description.
    gravity_m_s2 : float
        Gravitational acceleration [m/s^2].

    Returns
    -------
    pandas.DataFrame
        n rows, robot-frame axes: ``time_s``; normal forces ``fz_left_N``,
        ``fz_right_N``, ``fz_rear_N`` on the robot from the floor [N];
        longitudinal forces ``fx_left_N``, ``fx_right_N`` [N]; the summed
        lateral force ``fy_front_N`` [N]; the contact points
        ``contact_*_x_m``, ``contact_*_y_m`` [m]; the ball-screw axial forces
        ``actuator_force_left_N``, ``actuator_force_right_N`` [N] (positive
        pushing the body up) and ``tau_id_Nm`` = (b/2)(F_L − F_R) [N m]; the
        force of the upper body on each leg at the ball-screw joint
        ``joint_{left,right}_f{x,y,z}_N`` [N]; and the total wrench
        ``force_x_N``, ``force_y_N``, ``force_z_N``, ``moment_x_Nm``,
        ``moment_y_Nm``, ``moment_z_Nm`` about the origin.
    """
    n = len(traj)
    force, moment, subsystem = _wrench(traj, robot, float(gravity_m_s2))
    b = float(robot.track_m)
    x_rear = float(robot.rear_contact_x_m)
    cos_t, sin_t = np.cos(traj.roll_rad), np.sin(traj.roll_rad)
    y_front = 0.5 * b / cos_t  # contacts at (0, ±y_front, 0)
    # Normal forces: Σ fz = F_z, y_f (fz_l − fz_r) = M_x, −x_rear fz_rear = M_y.
    fz_rear = -moment[1] / x_rear
    front = force[2] - fz_rear
    diff = moment[0] / y_front
    fz_left, fz_right = 0.5 * (front + diff), 0.5 * (front - diff)
    # Longitudinal: fx_l + fx_r = F_x and y_f (fx_r − fx_l) = M_z.
    fx_diff = moment[2] / y_front
    fx_left, fx_right = 0.5 * (force[0] - fx_diff), 0.5 * (force[0] + fx_diff)
    fy_each = 0.5 * force[1]  # the even split (module notes)
    contact_force = {"left": (fx_left, fy_each, fz_left), "right": (fx_right, fy_each, fz_right)}
    columns, actuator = _leg_forces(subsystem, contact_force, sin_t, cos_t, n)
    return pd.DataFrame(
        {
            "time_s": traj.time_s,
            "fz_left_N": fz_left,
            "fz_right_N": fz_right,
            "fz_rear_N": fz_rear,
            "fx_left_N": fx_left,
            "fx_right_N": fx_right,
            "fy_front_N": force[1],
            "contact_left_x_m": 0.0,
            "contact_left_y_m": y_front,
            "contact_right_x_m": 0.0,
            "contact_right_y_m": -y_front,
            "contact_rear_x_m": x_rear,
            "contact_rear_y_m": 0.0,
            "actuator_force_left_N": actuator["left"],
            "actuator_force_right_N": actuator["right"],
            "tau_id_Nm": 0.5 * b * (actuator["left"] - actuator["right"]),
            **columns,
            "force_x_N": force[0],
            "force_y_N": force[1],
            "force_z_N": force[2],
            "moment_x_Nm": moment[0],
            "moment_y_Nm": moment[1],
            "moment_z_Nm": moment[2],
        }
    )
