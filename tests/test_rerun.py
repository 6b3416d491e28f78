"""The Rerun recording of a log (``zmp-analyze LOG --rerun FILE.rrd``), read back.

The file is opened with rerun's own reader and checked entity by entity: every
part's mesh, the bodies' poses over time, three force arrows, the ZMP, the
support triangle, the plots and the flags. The poses are checked against what
does not come from them: the contact points the solver reports (timeseries
columns) must be where the posed leg puts its wheel's lowest point.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections import defaultdict

import numpy as np
import pytest

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

from zmp_analysis.cli import main  # noqa: E402
from zmp_analysis.io.datasets import log_path  # noqa: E402
from zmp_analysis.model import load_robot  # noqa: E402
from zmp_analysis.model.mass import BODIES  # noqa: E402
from zmp_analysis.reporting.rerun import DEFAULT_RATE_HZ  # noqa: E402
from zmp_analysis.reporting.scene import FORCE_SCALE_M_PER_N  # noqa: E402

LOG = log_path("turning_default")


def _quiet_env(tmp_path) -> dict:
    """The environment of a rerun CLI call that sends nothing: analytics off by its own config
    file (in a private config folder) and by the CI variable it honours."""
    config = tmp_path / "xdg_config" / "rerun"
    config.mkdir(parents=True, exist_ok=True)
    (config / "analytics.json").write_text(
        '{"analytics_enabled": false, "analytics_id": "zmp-analysis-test", "metadata": {}, '
        f'"config_file_path": "{config / "analytics.json"}", "data_dir_path": "{tmp_path / "xdg_data"}"}}')
    return dict(os.environ, CI="1", XDG_CONFIG_HOME=str(tmp_path / "xdg_config"),
                XDG_DATA_HOME=str(tmp_path / "xdg_data"))


def _rerun_cli() -> list[str]:
    exe = os.path.join(os.path.dirname(sys.executable), "rerun")
    return [exe] if os.path.exists(exe) else [sys.executable, "-m", "rerun"]


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rerun")
    path = tmp / "t.rrd"
    # newton-euler: the recording's contents do not depend on the solver, only its numbers
    code = main([str(LOG), "--rerun", str(path), "--out", str(tmp / "reports"), "--solver", "newton-euler"])
    assert code == 0
    entities = defaultdict(list)
    for chunk in RrdReader(path).stream().to_chunks():
        entities[chunk.entity_path].append(chunk)
    return tmp, path, entities


def _column(chunks, name):
    """(times [s], values) of one component over an entity's chunks, in time order."""
    times, values = [], []
    for c in chunks:
        batch = c.to_record_batch().to_pydict()
        if name not in batch:
            continue
        t = batch.get("time")
        times += [None if x is None else x.total_seconds() for x in t] if t is not None else [None] * len(batch[name])
        values += batch[name]
    order = np.argsort([np.inf if t is None else t for t in times], kind="stable")
    return [times[i] for i in order], [values[i] for i in order]


def _mat(values) -> np.ndarray:
    """A Transform3D's mat3x3 as read back: nine values, column-major."""
    return np.asarray(values, dtype=float).reshape(3, 3, order="F")


def test_rrd_verify_accepts_it(recording, tmp_path):
    _, path, _ = recording
    done = subprocess.run([*_rerun_cli(), "rrd", "verify", str(path)], capture_output=True, text=True,
                          env=_quiet_env(tmp_path), timeout=120)
    assert done.returncode == 0, done.stderr
    # a 12 s log at 100 Hz: about a megabyte
    assert path.stat().st_size < 5e6


def test_every_part_has_its_mesh_under_its_body(recording):
    _, _, entities = recording
    robot = load_robot()
    for part in robot.parts:
        chunks = entities[f"/world/robot/{part.body}/{part.name}"]
        _, vertices = _column(chunks, "Mesh3D:vertex_positions")
        assert len(vertices) == 1, part.name  # static: logged once
        # float32 in the file: 1e-7 relative of coordinates below 1.1 m
        np.testing.assert_allclose(np.asarray(vertices[0]), part.mesh.vertices, atol=1e-6)


def test_bodies_are_posed_every_frame(recording):
    _, _, entities = recording
    frames = int(round(12.0 * DEFAULT_RATE_HZ)) + 1
    rolls = {}
    for body in BODIES:
        times, mats = _column(entities[f"/world/robot/{body}"], "Transform3D:mat3x3")
        assert len(times) == frames, body
        assert times[0] == pytest.approx(0.0) and times[-1] == pytest.approx(12.0)
        rolls[body] = np.array([_mat(m) for m in mats])
    # The upper body rolls during the turn (the log's roll reaches -3.6 deg) and the wheels spin:
    # the poses change over the log, they are not one pose repeated.
    assert np.ptp(rolls["upper"][:, 2, 1]) > np.sin(np.radians(2.0))
    # Roll is about the floor line along x: the body x axis stays horizontal.
    assert np.abs(rolls["upper"][:, 2, 0]).max() < 1e-6
    assert np.ptp(rolls["wheel_left"][:, 0, 0]) > 1.0


def test_force_arrows_start_at_the_solver_contacts(recording):
    tmp, _, entities = recording
    import pandas as pd

    ts = pd.read_csv(tmp / "reports" / "turning_default" / "timeseries.csv")
    track = load_robot().track_m
    for side, y in (("left", 0.5 * track), ("right", -0.5 * track)):
        times, origins = _column(entities[f"/world/forces/{side}"], "Arrows3D:origins")
        _, vectors = _column(entities[f"/world/forces/{side}"], "Arrows3D:vectors")
        _, rot = _column(entities[f"/world/robot/leg_{side}"], "Transform3D:mat3x3")
        _, trans = _column(entities[f"/world/robot/leg_{side}"], "Transform3D:translation")
        origins = np.array([o[0] for o in origins])
        # The posed leg carries its wheel's lowest point, the body point (0, ±b/2, 0) at nominal
        # stance, to the arrow's origin: the contact the solver reports, on the floor.
        posed = np.array([_mat(r) @ [0.0, y, 0.0] + np.asarray(t).reshape(3) for r, t in zip(rot, trans)])
        # float32 in the file: positions of a few metres to ~1e-6 m
        np.testing.assert_allclose(posed, origins, atol=2e-6)
        assert np.abs(origins[:, 2]).max() < 1e-6
        # The arrow is the normal force at the stated scale (the robot-frame z is the world z).
        rows = np.searchsorted(ts["time_s"].to_numpy(), np.asarray(times) - 1e-9)
        fz = ts[f"fz_{side}_N"].to_numpy()[rows]
        np.testing.assert_allclose(np.array([v[0][2] for v in vectors]), fz * FORCE_SCALE_M_PER_N,
                                   rtol=1e-6, atol=1e-6)
    assert len(_column(entities["/world/forces/rear"], "Arrows3D:vectors")[1]) > 1000


def test_zmp_support_com_and_plots(recording):
    _, _, entities = recording
    times, zmp = _column(entities["/world/zmp"], "Points3D:positions")
    assert len(times) > 1000 and all(abs(p[0][2]) < 1e-9 for p in zmp)
    _, strips = _column(entities["/world/support"], "LineStrips3D:strips")
    strip = np.asarray(strips[0][0])
    assert strip.shape == (4, 3) and np.allclose(strip[0], strip[-1])  # closed triangle
    assert len(_column(entities["/world/com"], "Points3D:positions")[1]) == len(times)
    for path in ("zmp_m/zmp_y", "zmp_m/margin", "fz_N/left", "fz_N/right", "fz_N/rear", "roll_deg/model",
                 "tau_Nm/tau", "tau_Nm/tau_id"):
        t, v = _column(entities[f"/plots/{path}"], "Scalars:scalars")
        assert len([x for x in t if x is not None]) == len(times), path
    # The lateral ZMP plot holds the overshoot peaks (about 18 mm on this log; decimated to 100 Hz).
    _, zmp_y = _column(entities["/plots/zmp_m/zmp_y"], "Scalars:scalars")
    assert max(abs(v[0]) for v in zmp_y if v) > 0.015


def test_both_overshoot_flags_at_their_times(recording):
    _, _, entities = recording
    times, texts = _column(entities["/flags"], "TextLog:text")
    overshoots = [(t, x[0]) for t, x in zip(times, texts) if x[0].startswith("overshoot")]
    assert [round(t, 3) for t, _ in overshoots] == [3.740, 8.743]


def test_it_has_a_default_blueprint(recording):
    _, path, _ = recording
    assert len(RrdReader(path).blueprints()) == 1


def test_missing_rerun_names_the_extra(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "rerun", None)  # import rerun now raises ImportError
    code = main([str(LOG), "--rerun", str(tmp_path / "t.rrd"), "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "zmp_analysis[viz]" in err[0]
    assert not (tmp_path / "r").exists() and not (tmp_path / "t.rrd").exists()


def test_rerun_refuses_a_directory_and_several_logs(tmp_path, capsys):
    assert main([str(LOG), "--rerun", str(tmp_path) + os.sep]) == 2
    assert main([str(LOG), str(LOG), "--rerun", str(tmp_path / "t.rrd")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "directory" in err[0] and "one LOG" in err[1]


def test_batch_writes_one_recording_beside_each_report(tmp_path):
    out = tmp_path / "batch"
    push = log_path("push_default")
    assert main(["batch", str(LOG), str(push), "--rerun", "--solver", "newton-euler", "--out", str(out)]) == 0
    for name in ("turning_default", "push_default"):
        path = out / name / "replay.rrd"
        chunks = [c for c in RrdReader(path).stream().to_chunks() if c.entity_path == "/world/robot/upper"]
        assert sum(c.num_rows for c in chunks) > 100, name
    flags = [c for c in RrdReader(out / "turning_default" / "replay.rrd").stream().to_chunks()
             if c.entity_path == "/flags"]
    assert sum(c.num_rows for c in flags) == 2


def test_batch_without_rerun_sdk_stops_before_any_output(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "rerun", None)
    assert main(["batch", str(LOG), "--rerun", "--out", str(tmp_path / "b")]) == 2
    assert "zmp_analysis[viz]" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()


def test_a_log_analysed_in_chunks_gets_a_notice_not_a_recording(tmp_path, capsys):
    path = tmp_path / "t.rrd"
    assert main([str(LOG), "--rerun", str(path), "--chunk-samples", "6000", "--solver", "newton-euler",
                 "--out", str(tmp_path / "r")]) == 0
    assert not path.exists() and "no Rerun recording" in capsys.readouterr().err
