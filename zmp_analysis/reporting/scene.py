"""The robot's bodies, contacts, forces and ZMP in the world, sample by sample.

What the Rerun recording (:mod:`zmp_analysis.reporting.rerun`) and the pose
snapshots (:mod:`zmp_analysis.reporting.snapshots`) draw, computed once from an
analysis's trajectory and timeseries.

Every part's mesh is given in the robot frame at nominal stance; a body's pose
is the rigid motion ``p_world = R p + t`` that carries those coordinates to
where the body is at a sample (docs/model.md, frames and signs):

* upper body: ``T(x, y, 0) Rz(ψ) Rx(θ)`` — position and heading of the
  robot-frame origin on the floor, roll about the floor line along x;
* leg: the upper body's pose after ``T(0, 0, −s)`` (the stroke extends the leg
  along −z of the body);
* wheel: the leg's pose after the spin ``φ`` about the body-y axis through the
  hub (positive rolling forward).

The robot frame (x forward, y left, z up, on the floor midway between the
front contacts) is the world pose without the roll: ``T(x, y, 0) Rz(ψ)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zmp_analysis.model.mass import BODIES

__all__ = ["FORCE_SCALE_M_PER_N", "Scene", "build_scene", "frame_indices"]

#: Length of a drawn force arrow per newton of floor reaction [m/N]: the
#: robot's weight (407 N) is 0.81 m, a front wheel's share about 0.35 m.
FORCE_SCALE_M_PER_N = 0.002

CONTACTS = ("left", "right", "rear")


def _rotations(axis: int, angle: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations by each of ``angle`` [rad] about axis 0 (x), 1 (y) or 2 (z)."""
    c, s = np.cos(angle), np.sin(angle)
    i, j = (axis + 1) % 3, (axis + 2) % 3  # the plane of the rotation, in cyclic order
    out = np.zeros((angle.size, 3, 3))
    out[:, axis, axis] = 1.0
    out[:, i, i], out[:, i, j] = c, -s
    out[:, j, i], out[:, j, j] = s, c
    return out


def frame_indices(time_s: np.ndarray, rate_hz: float | None) -> np.ndarray:
    """Indices of the samples kept at about ``rate_hz`` (every k-th sample, and the last).

    ``k = max(1, round(1 / (dt rate_hz)))`` with ``dt`` the median step; None keeps all.
    """
    n = int(np.asarray(time_s).size)
    if rate_hz is None or n < 2:
        return np.arange(n)
    dt = float(np.median(np.diff(time_s)))
    step = max(1, int(round(1.0 / (dt * float(rate_hz)))))
    idx = np.arange(0, n, step)
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


@dataclass(frozen=True)
class Scene:
    """Poses and floor quantities at the chosen samples (``n`` of them), world frame.

    Attributes
    ----------
    time_s : (n,) float
        Sample times [s].
    rotation : dict of str to (n, 3, 3) float
        Per body (:data:`~zmp_analysis.model.mass.BODIES`), the rotation of its pose.
    translation : dict of str to (n, 3) float
        Per body, the translation of its pose [m].
    frame_rotation : (n, 3, 3) float
        The robot frame's rotation ``Rz(ψ)``.
    origin_m : (n, 3) float
        The robot-frame origin on the floor [m].
    contacts_m : dict of str to (n, 3) float
        Contact points ``left``, ``right``, ``rear`` on the floor [m].
    forces_N : dict of str to (n, 3) float
        Floor reaction at each contact, world axes [N]: longitudinal, lateral
        (the front axle's ``fy_front_N`` split evenly; none at the omni wheel)
        and normal.
    zmp_m : (n, 3) float
        ZMP on the floor [m] (NaN where undefined).
    com_m : (n, 3) float
        Composite centre of mass [m]; ``com_floor_m`` is its projection on the floor.
    """

    time_s: np.ndarray
    rotation: dict
    translation: dict
    frame_rotation: np.ndarray
    origin_m: np.ndarray
    contacts_m: dict
    forces_N: dict
    zmp_m: np.ndarray
    com_m: np.ndarray

    def __len__(self) -> int:
        return int(self.time_s.size)

    @property
    def com_floor_m(self) -> np.ndarray:
        """(n, 3) float: the COM's projection on the floor [m]."""
        out = self.com_m.copy()
        out[:, 2] = 0.0
        return out

    def to_robot_frame(self, points_m: np.ndarray, i: int) -> np.ndarray:
        """World points ``(..., 3)`` at sample ``i`` in the robot frame of that sample [m]."""
        return (np.asarray(points_m) - self.origin_m[i]) @ self.frame_rotation[i]

    def pose(self, body: str, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Rotation (3, 3) and translation (3,) of ``body`` at sample ``i``."""
        return self.rotation[body][i], self.translation[body][i]


def _column(ts, name: str, idx: np.ndarray) -> np.ndarray:
    return np.asarray(ts[name].to_numpy(dtype=float))[idx]


def build_scene(analysis, rate_hz: float | None = None, indices=None) -> Scene:
    """The :class:`Scene` of a held analysis at every sample, at about ``rate_hz``, or at ``indices``.

    Parameters
    ----------
    analysis : Analysis
        Held (its ``trajectory`` and ``timeseries`` on the same grid).
    rate_hz : float, optional
        Decimate to about this rate (:func:`frame_indices`); default every sample.
    indices : array of int, optional
        The samples to take (overrides ``rate_hz``).

    Raises
    ------
    ValueError
        A streamed analysis (it holds no trajectory).
    """
    traj = analysis.trajectory
    if traj is None:
        raise ValueError(f"{analysis.name}: a streamed analysis holds no trajectory to pose the robot from; "
                         f"analyse it held (without --chunk-samples) for a 3D view")
    ts = analysis.timeseries
    if len(ts) != len(traj):
        raise ValueError(f"{analysis.name}: timeseries ({len(ts)} rows) and trajectory ({len(traj)}) differ")
    idx = frame_indices(traj.time_s, rate_hz) if indices is None else np.asarray(indices, dtype=int)
    robot = analysis.robot
    n = idx.size

    yaw = _rotations(2, traj.yaw_rad[idx])
    origin = np.column_stack([traj.x_m[idx], traj.y_m[idx], np.zeros(n)])
    upper_r = yaw @ _rotations(0, traj.roll_rad[idx])
    rotation = {"upper": upper_r}
    translation = {"upper": origin.copy()}
    for side in ("left", "right"):
        stroke = getattr(traj, f"actuator_{side}_m")[idx]
        offset = np.zeros((n, 3))
        offset[:, 2] = -stroke
        leg_t = origin + np.einsum("nij,nj->ni", upper_r, offset)
        rotation[f"leg_{side}"], translation[f"leg_{side}"] = upper_r, leg_t
        spin = _rotations(1, getattr(traj, f"wheel_{side}_rad")[idx])
        hub = robot.wheel_hub_m(side)
        # about the hub: p -> R_leg (hub + Ry (p - hub)) + t_leg
        rotation[f"wheel_{side}"] = upper_r @ spin
        translation[f"wheel_{side}"] = leg_t + np.einsum("nij,j->ni", upper_r, hub) - np.einsum(
            "nij,j->ni", upper_r @ spin, hub)

    contacts, forces = {}, {}
    for name in CONTACTS:
        local = np.column_stack([_column(ts, f"contact_{name}_x_m", idx), _column(ts, f"contact_{name}_y_m", idx),
                                 np.zeros(n)])
        contacts[name] = origin + np.einsum("nij,nj->ni", yaw, local)
        if name == "rear":
            f_local = np.column_stack([np.zeros(n), np.zeros(n), _column(ts, "fz_rear_N", idx)])
        else:
            f_local = np.column_stack([_column(ts, f"fx_{name}_N", idx), 0.5 * _column(ts, "fy_front_N", idx),
                                       _column(ts, f"fz_{name}_N", idx)])
        forces[name] = np.einsum("nij,nj->ni", yaw, f_local)
    zmp_local = np.column_stack([_column(ts, "zmp_x_m", idx), _column(ts, "zmp_y_m", idx), np.zeros(n)])
    zmp = origin + np.einsum("nij,nj->ni", yaw, zmp_local)

    total = 0.0
    com = np.zeros((n, 3))
    for body in BODIES:
        mass = robot.body_mass(body)
        com += mass.mass_kg * (np.einsum("nij,j->ni", rotation[body], mass.com_m) + translation[body])
        total += mass.mass_kg
    return Scene(time_s=traj.time_s[idx].copy(), rotation=rotation, translation=translation, frame_rotation=yaw,
                 origin_m=origin, contacts_m=contacts, forces_N=forces, zmp_m=zmp, com_m=com / total)
