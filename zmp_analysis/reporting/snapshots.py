"""Pose snapshots: the robot drawn in 3D at the instants a report points to.

For each flag (most serious first, at most :data:`MAX_SNAPSHOTS`), or at the
largest |ZMP y| when there is none, :func:`snapshots` renders the meshes of
every part posed at that sample (:mod:`zmp_analysis.reporting.scene`), the
floor reaction at each contact as an arrow
(:data:`~zmp_analysis.reporting.scene.FORCE_SCALE_M_PER_N`), the ZMP, the
support triangle and the COM with its projection on the floor. The view looks
forward along the robot's x axis from behind it (the robot's left on the
image's left), orthographic, in the robot frame of that instant (heading and
position removed, so every snapshot is framed alike).

Drawn with matplotlib's Agg canvas (no display, no GPU). Meshes are reduced
to at most :data:`SNAPSHOT_FACES` triangles each by quadric decimation
(trimesh with fast-simplification when installed); a convex part that keeps
more (a slender cylinder) is drawn as the hull of a subset of its vertices. A
cylinder of 128 sides reduced to 64 faces still reads as a wheel.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import trimesh

from zmp_analysis.reporting.scene import CONTACTS, FORCE_SCALE_M_PER_N, build_scene

__all__ = ["MAX_SNAPSHOTS", "SNAPSHOT_FACES", "snapshot_instants", "snapshots", "render_snapshot"]

#: Snapshots per report at most (the most serious flags first).
MAX_SNAPSHOTS = 8

#: Triangles per part mesh at most in a snapshot.
SNAPSHOT_FACES = 64

_BODY_RGB = {
    "upper": (0.24, 0.45, 0.80),
    "leg_left": (0.55, 0.55, 0.59),
    "leg_right": (0.55, 0.55, 0.59),
    "wheel_left": (0.18, 0.18, 0.18),
    "wheel_right": (0.18, 0.18, 0.18),
}
_CONTACT_RGB = {"left": "#2e8b57", "right": "#c83c3c", "rear": "#785ac8"}
#: The housing is drawn see-through so the battery and electronics inside show.
_SEE_THROUGH = {"upper_shell": 0.22}
_LIGHT = np.array([-0.5, 0.35, 0.8]) / np.linalg.norm([-0.5, 0.35, 0.8])


@functools.lru_cache(maxsize=8)
def _simplified(robot) -> tuple:
    """(part name, body, vertices, faces) of each meshed part, reduced to SNAPSHOT_FACES."""
    out = []
    for part in robot.parts:
        if part.mesh is None:
            continue
        mesh = part.mesh
        if len(mesh.faces) > SNAPSHOT_FACES:
            try:
                mesh = mesh.simplify_quadric_decimation(face_count=SNAPSHOT_FACES)
            except (ImportError, ValueError):  # fast-simplification missing: draw the mesh as it is
                mesh = part.mesh
            if len(mesh.faces) > SNAPSHOT_FACES and part.mesh.is_convex:
                # decimation keeps the long thin side faces of a slender cylinder; the hull of
                # every k-th vertex of a convex part is the same shape with fewer sides
                k = int(math.ceil(len(part.mesh.faces) / SNAPSHOT_FACES))
                mesh = trimesh.convex.convex_hull(part.mesh.vertices[::k])
        out.append((part.name, part.body, np.asarray(mesh.vertices, float), np.asarray(mesh.faces, int)))
    return tuple(out)


def snapshot_instants(analysis, events) -> list[tuple[int, str]]:
    """(sample index, title) of each snapshot: one per flag, most serious first.

    Flags at one sample share a snapshot; at most :data:`MAX_SNAPSHOTS`.
    Without a flag, the sample of the largest |ZMP y|; none if the ZMP is
    undefined throughout.
    """
    ts = analysis.timeseries
    time = ts["time_s"].to_numpy(float)
    chosen: dict[int, list[str]] = {}
    for flag in events.flags_by_severity():
        if not math.isfinite(flag.time_s):
            continue
        i = int(np.argmin(np.abs(time - flag.time_s)))
        if i not in chosen and len(chosen) >= MAX_SNAPSHOTS:
            continue
        chosen.setdefault(i, []).append(flag.kind)
    if not chosen:
        zmp_y = np.abs(ts["zmp_y_m"].to_numpy(float))
        if not np.isfinite(zmp_y).any():
            return []
        chosen[int(np.nanargmax(zmp_y))] = ["largest |ZMP y|"]
    return [(i, " + ".join(dict.fromkeys(kinds))) for i, kinds in chosen.items()]


def _shade(rgb, normals: np.ndarray, alpha: float) -> np.ndarray:
    lit = 0.45 + 0.55 * np.clip(np.abs(normals @ _LIGHT), 0.0, 1.0)
    colors = np.empty((normals.shape[0], 4))
    colors[:, :3] = np.asarray(rgb)[None, :] * lit[:, None]
    colors[:, 3] = alpha
    return colors


def render_snapshot(analysis, scene, k: int, title: str) -> bytes:
    """PNG bytes of the robot at the ``k``-th sample of ``scene``, with ``title`` above."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from zmp_analysis.reporting.figures import new_figure, png

    # a fixed layout: constrained layout of a 3D axes costs as much as drawing it
    fig = new_figure(figsize=(5.6, 5.8), dpi=100)
    ax = fig.add_axes((0.0, 0.1, 1.0, 0.8), projection="3d", computed_zorder=False)
    # drawn in order: the meshes, then the forces, the ZMP and the COM over them
    ax.set_proj_type("ortho")
    polys, colors = [], []
    for name, body, vertices, faces in _simplified(analysis.robot):
        rot, trans = scene.pose(body, k)
        world = vertices @ rot.T + trans
        local = scene.to_robot_frame(world, k)
        tri = local[faces]
        normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
        polys.append(tri)
        colors.append(_shade(_BODY_RGB.get(body, (0.5, 0.5, 0.5)), normals, _SEE_THROUGH.get(name, 1.0)))
    ax.add_collection3d(Poly3DCollection(np.concatenate(polys), facecolors=np.concatenate(colors),
                                         edgecolors="none", zorder=1))

    contacts = {c: scene.to_robot_frame(scene.contacts_m[c][k], k) for c in CONTACTS}
    triangle = np.array([contacts["left"], contacts["right"], contacts["rear"], contacts["left"]])
    ax.plot(triangle[:, 0], triangle[:, 1], triangle[:, 2], color="#1e5ac8", lw=1.5, label="support triangle", zorder=3)
    for c in CONTACTS:
        force = scene.forces_N[c][k] @ scene.frame_rotation[k] * FORCE_SCALE_M_PER_N
        p = contacts[c]
        ax.quiver(p[0], p[1], p[2], force[0], force[1], force[2], color=_CONTACT_RGB[c], lw=2.0,
                  arrow_length_ratio=0.12, label=f"floor force {c}", zorder=4)
    zmp = scene.to_robot_frame(scene.zmp_m[k], k)
    com = scene.to_robot_frame(scene.com_m[k], k)
    ax.scatter([zmp[0]], [zmp[1]], [zmp[2]], color="#e67e22", s=40, depthshade=False, label="ZMP", zorder=5)
    ax.plot([com[0], com[0]], [com[1], com[1]], [com[2], 0.0], color="k", lw=0.8, ls="--", zorder=3)
    ax.scatter([com[0]], [com[1]], [0.0], color="k", marker="x", s=30, depthshade=False, label="COM on the floor",
               zorder=5)

    ts = analysis.timeseries
    i = int(np.argmin(np.abs(ts["time_s"].to_numpy(float) - scene.time_s[k])))
    row = ts.iloc[i]
    fig.suptitle(f"{title} at t = {scene.time_s[k]:.3f} s\nroll {math.degrees(row['roll_model_rad']):+.2f}°, "
                 f"ZMP y {row['zmp_y_m'] * 1e3:+.1f} mm, margin {row['margin_m'] * 1e3:.1f} mm", fontsize=10, y=0.97)
    robot = analysis.robot
    half = 0.5 * robot.track_m + 0.25
    ax.set_xlim(robot.rear_contact_x_m - 0.1, 0.25)
    ax.set_ylim(-half, half)
    top = float(robot.params.get("robot_height_m", {}).get("value", 1.1)) + 0.05
    ax.set_zlim(0.0, top)
    ax.set_box_aspect((0.35 + abs(robot.rear_contact_x_m), 2 * half, top))
    ax.view_init(elev=10.0, azim=180.0)
    ax.set_xticks([])
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    fig.legend(loc="lower center", ncol=3, fontsize=8, frameon=False)
    return png(fig)


def snapshots(analysis, events) -> list[dict]:
    """The report's pose snapshots: ``[{"time_s", "title", "png"}, ...]``; empty for a streamed analysis."""
    if getattr(analysis, "trajectory", None) is None:
        return []
    instants = snapshot_instants(analysis, events)
    if not instants:
        return []
    scene = build_scene(analysis, indices=[i for i, _ in instants])
    return [{"time_s": float(scene.time_s[k]), "title": title, "png": render_snapshot(analysis, scene, k, title)}
            for k, (_, title) in enumerate(instants)]
