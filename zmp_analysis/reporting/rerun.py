"""A 3D replay of one analysed log as a Rerun recording (``.rrd``).

``zmp-analyze LOG --rerun FILE.rrd`` (and ``batch --rerun``) write one
recording per log with :func:`write_recording`; the Rerun viewer opens it
(``rerun FILE.rrd``). Needs the optional ``rerun-sdk`` package
(``pip install 'zmp_analysis[viz]'``).

Contents, on the timeline ``time`` (seconds from the log's start), decimated
to about :data:`DEFAULT_RATE_HZ`:

* ``world/robot/<body>``: each body's pose (:mod:`zmp_analysis.reporting.scene`),
  and under it one mesh entity per part, ``world/robot/<body>/<part>``
  (logged once, static, at nominal stance);
* ``world/path``: the floor path of the robot-frame origin (static);
* ``world/forces/{left,right,rear}``: the floor reaction at each contact as an
  arrow from the contact, :data:`~zmp_analysis.reporting.scene.FORCE_SCALE_M_PER_N`
  metres per newton;
* ``world/zmp`` (point), ``world/support`` (the support triangle, a closed
  line strip), ``world/com`` (the COM's projection on the floor);
* ``plots/...``: ``zmp_m/zmp_y`` and ``zmp_m/margin`` [m], ``fz_N/{left,right,rear}``
  [N], ``roll_deg/model`` [deg], ``tau_Nm/tau_id`` and (if logged) ``tau_Nm/tau`` [N m];
* ``flags``: one text entry per flag at its time.

A default blueprint puts the 3D view beside the plots and the flags. The
recording only goes to its file: no viewer is spawned, nothing connects to a
network address, and the SDK sends no usage data. The file is written under a
temporary name beside the target and renamed when complete.
"""

from __future__ import annotations

import os
import uuid
from pathlib import Path

import numpy as np

from zmp_analysis.errors import ZmpError
from zmp_analysis.model.mass import BODIES
from zmp_analysis.reporting.scene import CONTACTS, FORCE_SCALE_M_PER_N, build_scene, frame_indices

__all__ = ["DEFAULT_RATE_HZ", "EXTRA", "BODY_COLORS", "require_rerun", "write_recording"]

#: Frames per second of the recording (about: every k-th sample of the analysis grid).
DEFAULT_RATE_HZ = 100.0

#: The package extra that installs rerun-sdk.
EXTRA = "viz"

#: Colour of each body's meshes (RGBA, 0..255).
BODY_COLORS = {
    "upper": (60, 115, 205, 255),
    "leg_left": (140, 140, 150, 255),
    "leg_right": (140, 140, 150, 255),
    "wheel_left": (40, 40, 40, 255),
    "wheel_right": (40, 40, 40, 255),
}

_CONTACT_COLORS = {"left": (46, 139, 87, 255), "right": (200, 60, 60, 255), "rear": (120, 90, 200, 255)}


def require_rerun():
    """The ``rerun`` module, or a one-line :class:`ZmpError` naming the extra that installs it."""
    try:
        import rerun
    except ImportError:
        raise ZmpError(f"--rerun needs the rerun-sdk package: pip install 'zmp_analysis[{EXTRA}]'") from None
    return rerun


def _blueprint(rr, has_tau: bool):
    import rerun.blueprint as rrb

    plots = [
        rrb.TimeSeriesView(origin="plots/zmp_m", name="ZMP y and margin [m]"),
        rrb.TimeSeriesView(origin="plots/fz_N", name="normal forces [N]"),
        rrb.TimeSeriesView(origin="plots/roll_deg", name="roll [deg]"),
        rrb.TimeSeriesView(origin="plots/tau_Nm", name="τ and τ_id [N m]" if has_tau else "τ_id [N m]"),
        rrb.TextLogView(origin="flags", name="flags"),
    ]
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Spatial3DView(origin="world", name="robot"), rrb.Vertical(*plots), column_shares=[3, 2]),
        collapse_panels=True,
    )


def _log_static(rec, rr, analysis, scene) -> None:
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    for part in analysis.robot.parts:
        if part.mesh is None:
            continue
        mesh = part.mesh
        rec.log(
            f"world/robot/{part.body}/{part.name}",
            rr.Mesh3D(vertex_positions=np.asarray(mesh.vertices, np.float32),
                      triangle_indices=np.asarray(mesh.faces, np.uint32),
                      vertex_normals=np.asarray(mesh.vertex_normals, np.float32),
                      albedo_factor=BODY_COLORS.get(part.body, (128, 128, 128, 255))),
            static=True,
        )
    traj = analysis.trajectory
    path = np.column_stack([traj.x_m, traj.y_m, np.zeros(len(traj))])[:: max(1, len(traj) // 2000)]
    rec.log("world/path", rr.LineStrips3D([path], colors=[(90, 90, 90, 255)], radii=[0.004]), static=True)


def _send_dynamic(rec, rr, analysis, scene, idx) -> None:
    times = rr.TimeColumn("time", duration=scene.time_s)
    for body in BODIES:
        rec.send_columns(f"world/robot/{body}", indexes=[times],
                         columns=rr.Transform3D.columns(translation=scene.translation[body],
                                                        mat3x3=scene.rotation[body]))
    for name in CONTACTS:
        rec.send_columns(f"world/forces/{name}", indexes=[times],
                         columns=rr.Arrows3D.columns(origins=scene.contacts_m[name],
                                                     vectors=scene.forces_N[name] * FORCE_SCALE_M_PER_N))
        rec.log(f"world/forces/{name}", rr.Arrows3D.from_fields(colors=[_CONTACT_COLORS[name]], radii=[0.008]),
                static=True)
    rec.send_columns("world/zmp", indexes=[times], columns=rr.Points3D.columns(positions=scene.zmp_m))
    rec.log("world/zmp", rr.Points3D.from_fields(colors=[(230, 126, 34, 255)], radii=[0.015]), static=True)
    rec.send_columns("world/com", indexes=[times], columns=rr.Points3D.columns(positions=scene.com_floor_m))
    rec.log("world/com", rr.Points3D.from_fields(colors=[(20, 20, 20, 255)], radii=[0.012]), static=True)
    triangle = np.stack([scene.contacts_m["left"], scene.contacts_m["right"], scene.contacts_m["rear"],
                         scene.contacts_m["left"]], axis=1)
    rec.send_columns("world/support", indexes=[times], columns=rr.LineStrips3D.columns(strips=list(triangle)))
    rec.log("world/support", rr.LineStrips3D.from_fields(colors=[(30, 90, 200, 255)], radii=[0.004]), static=True)

    ts = analysis.timeseries
    series = {
        "plots/zmp_m/zmp_y": ts["zmp_y_m"],
        "plots/zmp_m/margin": ts["margin_m"],
        "plots/fz_N/left": ts["fz_left_N"],
        "plots/fz_N/right": ts["fz_right_N"],
        "plots/fz_N/rear": ts["fz_rear_N"],
        "plots/roll_deg/model": np.degrees(ts["roll_model_rad"]),
        "plots/tau_Nm/tau_id": ts["tau_id_Nm"],
    }
    if "tau_Nm" in ts.columns and np.isfinite(ts["tau_Nm"].to_numpy(float)).any():
        series["plots/tau_Nm/tau"] = ts["tau_Nm"]
    for path, values in series.items():
        rec.send_columns(path, indexes=[times],
                         columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)[idx]))
        rec.log(path, rr.SeriesLines(names=path.rsplit("/", 1)[1]), static=True)


def _log_flags(rec, rr, events) -> None:
    flags = sorted((f for f in events.flags_by_severity() if np.isfinite(f.time_s)), key=lambda f: f.time_s)
    if not flags:
        return
    # as columns: on the log's timeline only (rec.log would add the wall-clock log_time)
    rec.send_columns("flags", indexes=[rr.TimeColumn("time", duration=[f.time_s for f in flags])],
                     columns=rr.TextLog.columns(text=[f"{f.kind} at {f.time_s:.3f} s: {f.message}" for f in flags],
                                                level=["WARN"] * len(flags)))


def write_recording(analysis, events, path, rate_hz: float = DEFAULT_RATE_HZ) -> Path:
    """Write the Rerun recording of one analysed log to ``path``.

    Parameters
    ----------
    analysis : Analysis
        A held analysis (it holds the trajectory that poses the bodies).
    events : Events or None
        Its flags (None: ``analysis.events``).
    path : path
        The ``.rrd`` file to write (its directory is created).
    rate_hz : float
        Frames per second kept (:func:`~zmp_analysis.reporting.scene.frame_indices`).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ZmpError
        rerun-sdk is not installed.
    ValueError
        A streamed analysis.
    """
    rr = require_rerun()
    path = Path(path)
    events = analysis.events if events is None else events
    scene = build_scene(analysis, rate_hz=rate_hz)
    idx = frame_indices(analysis.trajectory.time_s, rate_hz)
    has_tau = "tau_Nm" in analysis.timeseries.columns
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{uuid.uuid4().hex[:8]}")
    rec = rr.RecordingStream("zmp_analysis", recording_id=uuid.uuid4(), default_enabled=True)
    try:
        with rec:
            # a file sink only: no spawn, no connect, no serve
            rec.save(tmp, default_blueprint=_blueprint(rr, has_tau))
            rec.send_recording_name(analysis.name)
            _log_static(rec, rr, analysis, scene)
            _send_dynamic(rec, rr, analysis, scene, idx)
            _log_flags(rec, rr, events)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path
