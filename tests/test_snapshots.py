"""Pose snapshots in report.html: which instants, what they show, how they are seen.

References outside the code under test: the flag times the events report,
the robot description (composite COM at nominal stance, the part count), and
the view's handedness read off the rendered pixels (from behind, the robot's
left wheel is on the image's left).
"""

from __future__ import annotations

import io
import re

import numpy as np
import pytest

from zmp_analysis import analyze
from zmp_analysis.io.datasets import log_path
from zmp_analysis.reporting.report import write_report
from zmp_analysis.reporting.scene import build_scene
from zmp_analysis.reporting.snapshots import MAX_SNAPSHOTS, SNAPSHOT_FACES, _simplified, snapshot_instants, snapshots

LOG = log_path("turning_default")


@pytest.fixture(scope="module")
def turning():
    a = analyze(LOG, solver="newton-euler")
    return a, a.events


class _NoFlags:
    def flags_by_severity(self):
        return []


def test_one_snapshot_per_overshoot_flag(turning):
    analysis, events = turning
    instants = snapshot_instants(analysis, events)
    time = analysis.timeseries["time_s"].to_numpy()
    assert [(round(time[i], 3), title) for i, title in instants] == [(3.740, "overshoot"), (8.743, "overshoot")]


def test_without_flags_the_largest_lateral_zmp(turning):
    analysis, _ = turning
    (i, title), = snapshot_instants(analysis, _NoFlags())
    zmp_y = analysis.timeseries["zmp_y_m"].to_numpy()
    assert title == "largest |ZMP y|" and abs(zmp_y[i]) == np.abs(zmp_y).max()


def test_at_most_max_snapshots(turning):
    analysis, events = turning
    flag = events.flags[0]

    class Many:
        def flags_by_severity(self):
            return [type(flag)(**{**flag.__dict__, "time_s": 0.5 + 0.5 * k}) for k in range(20)]

    assert len(snapshot_instants(analysis, Many())) == MAX_SNAPSHOTS


def test_meshes_are_simplified(turning):
    analysis, _ = turning
    parts = _simplified(analysis.robot)
    assert len(parts) == sum(p.mesh is not None for p in analysis.robot.parts)
    assert max(len(faces) for *_, faces in parts) <= SNAPSHOT_FACES


def test_scene_at_nominal_stance_is_the_robot_description(turning):
    # The log starts at rest and upright: the posed COM is the description's composite COM.
    analysis, _ = turning
    scene = build_scene(analysis, indices=[0])
    # the log's first roll is ~1e-7 rad: it moves a 0.5 m high COM by less than 1e-6 m
    np.testing.assert_allclose(scene.com_m[0], analysis.robot.composite().com_m, atol=1e-6)


def test_snapshot_is_seen_from_behind(turning):
    from matplotlib.image import imread

    analysis, events = turning
    shots = snapshots(analysis, events)
    assert len(shots) == 2
    image = imread(io.BytesIO(shots[0]["png"]))[..., :3]

    def column_of(hex_color):
        rgb = np.array([int(hex_color[k:k + 2], 16) / 255 for k in (1, 3, 5)])
        mask = np.abs(image - rgb).max(axis=2) < 0.08
        assert mask.sum() > 20, hex_color
        return np.nonzero(mask)[1].mean()

    # the left wheel's force arrow (green) left of the right wheel's (red) on the image
    assert column_of("#2e8b57") < column_of("#c83c3c") - 50


def test_report_shows_a_snapshot_at_each_overshoot(turning, tmp_path):
    analysis, events = turning
    page = write_report(analysis, events, tmp_path)
    text = page.read_text()
    section = text[text.index('id="poses"'):text.index('id="zmp"')]
    assert re.findall(r"<figcaption>([^<]*)</figcaption>", section) == [
        "overshoot at t = 3.740 s", "overshoot at t = 8.743 s"]
    assert section.count('src="data:image/png;base64,') == 2


def test_a_streamed_analysis_gets_none(tmp_path):
    streamed = analyze(LOG, solver="newton-euler", chunk_samples=6000)
    assert streamed.streamed and snapshots(streamed, streamed.events) == []
    text = write_report(streamed, None, tmp_path).read_text()
    assert "holds no trajectory" in text
