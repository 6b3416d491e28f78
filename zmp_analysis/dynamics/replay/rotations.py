"""Rotation matrices, Euler parameters and exudyn's inertia vector (numpy only)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["rot_x", "rot_y", "rot_z", "euler_parameters", "euler_parameters_rate", "inertia6", "SCREW_FRAME"]

#: Rotation of the ball-screw joint frame in the body: its x axis (the sliding
#: axis of exudyn's ObjectJointPrismaticX) along the body z axis.
SCREW_FRAME = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])


def rot_x(angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` [rad] about x."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` [rad] about y."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` [rad] about z."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def euler_parameters(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternion ``[e0, e1, e2, e3]`` of a (3, 3) rotation matrix (e0 >= 0)."""
    a = np.asarray(rotation, float)
    trace = a[0, 0] + a[1, 1] + a[2, 2]
    e0 = 0.5 * math.sqrt(max(1.0 + trace, 0.0))
    if e0 > 1e-6:
        q = 0.25 / e0
        ep = np.array([e0, (a[2, 1] - a[1, 2]) * q, (a[0, 2] - a[2, 0]) * q, (a[1, 0] - a[0, 1]) * q])
    else:  # rotation by ~pi: use the largest diagonal element
        i = int(np.argmax(np.diag(a)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + a[i, i] - a[j, j] - a[k, k], 0.0))
        ep = np.empty(4)
        ep[0] = (a[k, j] - a[j, k]) / s
        ep[1 + i] = 0.25 * s
        ep[1 + j] = (a[j, i] + a[i, j]) / s
        ep[1 + k] = (a[k, i] + a[i, k]) / s
        if ep[0] < 0:
            ep = -ep
    return ep / np.linalg.norm(ep)


def euler_parameters_rate(ep: np.ndarray, omega_global: np.ndarray) -> np.ndarray:
    """Time derivative of Euler parameters for a global angular velocity [rad/s].

    With ``G = [-e_v, e0 I + [e_v]x]`` (3x4), ``omega = 2 G ep_t`` and
    ``G G^T = I``, so ``ep_t = G^T omega / 2``.
    """
    e0, e1, e2, e3 = ep
    g = np.array(
        [
            [-e1, e0, -e3, e2],
            [-e2, e3, e0, -e1],
            [-e3, -e2, e1, e0],
        ]
    )
    return 0.5 * g.T @ np.asarray(omega_global, float)


def inertia6(inertia: np.ndarray) -> list[float]:
    """exudyn's inertia vector [Jxx, Jyy, Jzz, Jyz, Jxz, Jxy] of a (3, 3) tensor [kg m^2]."""
    j = np.asarray(inertia, float)
    return [j[0, 0], j[1, 1], j[2, 2], j[1, 2], j[0, 2], j[0, 1]]
