"""Zero moment point, support polygon and stability margin from contact forces.

On flat ground the ZMP is the centre of pressure of the normal contact forces,
``p = Σ p_i fz_i / Σ fz_i``. The support polygon of the robot is the triangle of
its three contact points; the margin is the signed distance of the ZMP to the
nearest edge of that triangle, positive inside. A negative normal force means
the floor would have to pull on the wheel: that wheel lifts off.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["CONTACTS", "contact_points", "zmp_from_contacts", "support_margin", "zmp_frame"]

#: Contact names in the order used throughout (left front, right front, rear omni).
CONTACTS = ("left", "right", "rear")


def contact_points(forces: pd.DataFrame) -> np.ndarray:
    """Contact points of the three wheels in the robot frame.

    Parameters
    ----------
    forces : DataFrame
        Columns ``contact_<name>_x_m`` and ``contact_<name>_y_m`` for each name
        in :data:`CONTACTS` [m].

    Returns
    -------
    (n, 3, 2) float
        Floor coordinates ``(x, y)`` of each contact per sample [m].
    """
    cols = [[f"contact_{c}_x_m", f"contact_{c}_y_m"] for c in CONTACTS]
    return np.stack([forces[pair].to_numpy(dtype=float) for pair in cols], axis=1)


def zmp_from_contacts(points_m: np.ndarray, fz_N: np.ndarray) -> np.ndarray:
    """Centre of pressure of the normal contact forces.

    Parameters
    ----------
    points_m : (n, k, 2) float
        Contact points on the floor [m].
    fz_N : (n, k) float
        Normal forces on the robot from the floor [N].

    Returns
    -------
    (n, 2) float
        ZMP ``(x, y)`` [m]; NaN where the total normal force is not positive.
    """
    total = fz_N.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        zmp = np.einsum("nkd,nk->nd", points_m, fz_N) / total[:, None]
    zmp[total <= 0] = np.nan
    return zmp


def support_margin(zmp_m: np.ndarray, polygon_m: np.ndarray) -> np.ndarray:
    """Signed distance of points to the nearest edge of a convex polygon.

    Parameters
    ----------
    zmp_m : (n, 2) float
        Points [m].
    polygon_m : (n, k, 2) or (k, 2) float
        Polygon vertices in either winding order [m].

    Returns
    -------
    (n,) float
        Distance to the nearest edge line [m], positive inside the polygon.
        For a convex polygon the minimum over the edge half-planes is exactly
        the distance to the boundary for points inside, and a lower bound on
        (minus) the distance outside.
    """
    poly = np.broadcast_to(polygon_m, (zmp_m.shape[0],) + np.shape(polygon_m)[-2:])
    a = poly
    b = np.roll(poly, -1, axis=1)
    edge = b - a
    # Orientation: positive signed area means counter-clockwise.
    area2 = np.sum(a[..., 0] * b[..., 1] - b[..., 0] * a[..., 1], axis=1)
    orient = np.sign(area2)[:, None]
    rel = zmp_m[:, None, :] - a
    cross = edge[..., 0] * rel[..., 1] - edge[..., 1] * rel[..., 0]
    dist = orient * cross / np.linalg.norm(edge, axis=2)
    return dist.min(axis=1)


def zmp_frame(forces: pd.DataFrame) -> pd.DataFrame:
    """ZMP, margin and lift-off for a contact-force table.

    Parameters
    ----------
    forces : DataFrame
        Output of the replay or Newton–Euler solver: ``fz_left_N``,
        ``fz_right_N``, ``fz_rear_N`` and the contact point columns.

    Returns
    -------
    DataFrame
        Same index; columns ``zmp_x_m``, ``zmp_y_m``, ``margin_m`` [m] and
        ``lift_off`` (bool: some normal force is negative).
    """
    fz = forces[[f"fz_{c}_N" for c in CONTACTS]].to_numpy(dtype=float)
    points = contact_points(forces)
    zmp = zmp_from_contacts(points, fz)
    margin = support_margin(zmp, points)
    return pd.DataFrame(
        {
            "zmp_x_m": zmp[:, 0],
            "zmp_y_m": zmp[:, 1],
            "margin_m": margin,
            "lift_off": (fz < 0).any(axis=1),
        },
        index=forces.index,
    )
