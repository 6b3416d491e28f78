"""Contact, screw and joint forces in the robot frame from the replay's stored sensor data (numpy only).

Every quantity comes from exudyn sensors stored in memory at every step: the
rolling discs' ``ForceLocal`` (``[lateral, longitudinal, normal]``, force on
the wheel) and ``Position`` (contact point), the rear joint's ``Force``
(global axes, force on its marker 0, the ground, hence negated for the
robot), the stroke drives' connector forces (the ball-screw axial forces), the
prismatic joints' ``ForceLocal``, the upper body's rotation, which gives the
heading and the roll, and the axle's lateral joint ``ForceLocal``. The robot
frame's origin is the midpoint of the two front contact points. The screw
forces are re-expressed for the even split of the front lateral force (see
:func:`forces_from_sensors`).

Frames: W the world, R the robot frame of each sample (origin midway between
the front contacts, x along the heading, z up), B the upper body.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from zmp_analysis.dynamics.replay.rotations import SCREW_FRAME
from zmp_analysis.dynamics.replay.settings import RESULT_COLUMNS
from zmp_analysis.errors import SolverError

__all__ = ["forces_from_sensors"]

SIDES = ("left", "right")
_EZ = np.array([0.0, 0.0, 1.0])


class _RobotFrame:
    """The robot frame R of every sample, from the upper body's rotation and the front contacts."""

    def __init__(self, R_WB: np.ndarray, p_W_contacts: dict):
        # x along the heading (the body x axis, horizontal: the body only
        # rolls about it), origin midway between the front contacts.
        heading = R_WB[:, :, 0].copy()
        heading[:, 2] = 0.0
        heading /= np.linalg.norm(heading, axis=1, keepdims=True)
        self.R_WR = np.stack([heading, np.cross(_EZ, heading), np.broadcast_to(_EZ, heading.shape)], axis=2)
        self.p_WR = 0.5 * (p_W_contacts["left"] + p_W_contacts["right"])

    def vectors(self, v_W: np.ndarray) -> np.ndarray:
        """(n, 3) vectors in W re-expressed in R."""
        return np.einsum("nji,nj->ni", self.R_WR, v_W)

    def points(self, p_W: np.ndarray) -> np.ndarray:
        """(n, 3) world points as positions from R's origin, in R."""
        return np.einsum("nji,nj->ni", self.R_WR, p_W - self.p_WR)


def _check_rows(data: dict, n: int) -> None:
    for name, values in data.items():
        if values.shape[0] != n:
            raise SolverError(
                f"exudyn replay: sensor {name} stored {values.shape[0]} rows for {n} samples "
                "(expected one per sample)"
            )


def _floor_forces(data: dict, R_WB: np.ndarray, frame: _RobotFrame, out: dict) -> dict:
    """Normal and longitudinal wheel forces, contacts, the rear and the axle's lateral force into ``out``.

    Returns each wheel disc's own lateral force in R (zero: the discs leave the
    lateral free), which the screw forces need.
    """
    # The discs' joint frame: longitudinal w2 = axle x floor normal,
    # lateral = normal x w2; both axles are the body y axis.
    axle = R_WB[:, :, 1]
    w2 = np.cross(axle, _EZ)
    w2 /= np.linalg.norm(w2, axis=1, keepdims=True)
    w_lat = np.cross(_EZ, w2)
    wheel_lateral = {}
    for side in SIDES:
        f = data[f"force_{side}"][:, 1:4]  # [lateral, longitudinal, normal] on the wheel
        f_R = frame.vectors(f[:, [0]] * w_lat + f[:, [1]] * w2 + f[:, [2]] * _EZ)
        out[f"fz_{side}_N"] = f[:, 2]
        out[f"fx_{side}_N"] = f_R[:, 0]
        wheel_lateral[side] = f_R[:, 1]
        p = frame.points(data[f"contact_{side}"][:, 1:4])
        out[f"contact_{side}_x_m"] = p[:, 0]
        out[f"contact_{side}_y_m"] = p[:, 1]
    # Rear joint: force on its marker 0 (the ground), global axes.
    out["fz_rear_N"] = -data["force_rear"][:, 3]
    p = frame.points(data["contact_rear"][:, 1:4])
    out["contact_rear_x_m"] = p[:, 0]
    out["contact_rear_y_m"] = p[:, 1]
    # The axle's lateral condition: the floor's lateral force on the upper
    # body at the origin. Only this sum is determined by the rigid model;
    # it is reported split evenly over the wheels.
    f_axle = data["force_axle"][:, 1:4]
    out["fy_front_N"] = frame.vectors(f_axle[:, [0]] * w_lat)[:, 1] + wheel_lateral["left"] + wheel_lateral["right"]
    even = 0.5 * out["fy_front_N"]
    out["fy_left_N"] = even
    out["fy_right_N"] = even.copy()
    return wheel_lateral


def _screw_forces(data: dict, R_WB: np.ndarray, frame: _RobotFrame, roll: np.ndarray, wheel_lateral: dict, out: dict):
    """Ball-screw axial forces and the upper body's force on each leg into ``out``, for the even lateral split.

    The stroke drive's connector force is the constraint force along the
    stroke coordinate taken from the leg; its negative is the axial force,
    positive pushing the leg down and the body up. The prismatic joint's
    ForceLocal is the rest of the force between upper body and leg. In the
    model the lateral floor force acts on the upper body; both are
    re-expressed for the even split (fy_front/2 on each wheel, as in
    newton_euler): moving a lateral force df onto a wheel changes the force of
    the body on its leg by -df and the axial force by -e·df, e = R e_z the
    screw axis.
    """
    n = roll.size
    even = out["fy_left_N"]
    sin_t, cos_t = np.sin(roll), np.cos(roll)
    for side in SIDES:
        axial = -data[f"stroke_{side}"][:, 1]
        # ForceLocal: joint-frame components (SCREW_FRAME in the body) of the
        # force on the body side; the leg receives its negative.
        local_f = -data[f"screw_{side}"][:, 1:4] @ SCREW_FRAME.T
        joint_perp_W = np.einsum("nij,nj->ni", R_WB, local_f)
        joint = frame.vectors(joint_perp_W) - axial[:, None] * np.stack([np.zeros(n), -sin_t, cos_t], axis=1)
        df = even - wheel_lateral[side]
        out[f"actuator_force_{side}_N"] = axial - sin_t * df
        out[f"joint_{side}_fx_N"] = joint[:, 0]
        out[f"joint_{side}_fy_N"] = joint[:, 1] - df
        out[f"joint_{side}_fz_N"] = joint[:, 2]


def forces_from_sensors(data: dict, time_s: np.ndarray, track_m: float) -> pd.DataFrame:
    """The replay's result table from its sensors' stored data.

    Parameters
    ----------
    data : dict of str to (n, 1 + k) ndarray
        Stored data of each sensor of the model for the trajectory samples
        (exudyn's time in column 0), named as in
        :attr:`~zmp_analysis.dynamics.replay.ReplayModel.sensors`.
    time_s : (n,) float
        The trajectory's sample times [s].
    track_m : float
        Wheel track b [m], the arm of ``tau_id_Nm = (b/2)(F_L − F_R)``.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`~zmp_analysis.dynamics.replay.RESULT_COLUMNS`, see
        :func:`~zmp_analysis.dynamics.replay.replay`.

    Raises
    ------
    SolverError
        If a sensor did not store one row per sample.
    """
    n = int(np.asarray(time_s).size)
    _check_rows(data, n)
    R_WB = data["upper_rotation"][:, 1:10].reshape(n, 3, 3)  # row-major: body -> global
    frame = _RobotFrame(R_WB, {side: data[f"contact_{side}"][:, 1:4] for side in SIDES})
    out = {"time_s": np.asarray(time_s, float)}
    roll = np.arctan2(R_WB[:, 2, 1], R_WB[:, 2, 2])
    out["roll_model_rad"] = roll
    wheel_lateral = _floor_forces(data, R_WB, frame, out)
    _screw_forces(data, R_WB, frame, roll, wheel_lateral, out)
    out["tau_id_Nm"] = 0.5 * track_m * (out["actuator_force_left_N"] - out["actuator_force_right_N"])
    return pd.DataFrame({name: out[name] for name in RESULT_COLUMNS})
