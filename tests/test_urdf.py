"""``zmp-analyze model --urdf DIR``: the robot as URDF, read back by yourdfpy (and MuJoCo).

The references are not the writer: the composite computed here from what
yourdfpy parsed (each link's <inertial> and the joint origins) against
``zmp-analyze model --json``; the wheel's lowest point at a stroke against the
pose rule of docs/model.md (body point (0, ±b/2, −s)).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

yourdfpy = pytest.importorskip("yourdfpy")

from zmp_analysis.cli import main  # noqa: E402
from zmp_analysis.model import load_robot  # noqa: E402


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("urdf") / "pr1_urdf"
    assert main(["model", "--urdf", str(out)]) == 0
    return out / "pr1.urdf"


def _model_json(capsys, *extra) -> dict:
    capsys.readouterr()
    assert main(["model", "--json", *extra]) == 0
    return json.loads(capsys.readouterr().out)


def _composite(urdf) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, COM and inertia about the COM (robot frame) from the URDF's links at zero joint values."""
    links = []
    for name, link in urdf.link_map.items():
        frame = urdf.get_transform(name, urdf.base_link)  # the link frame in the base frame
        inertial = link.inertial
        pose = frame @ inertial.origin
        rot = pose[:3, :3]
        links.append((inertial.mass, pose[:3, 3], rot @ inertial.inertia @ rot.T))
    mass = sum(m for m, _, _ in links)
    com = sum(m * c for m, c, _ in links) / mass
    inertia = sum(i + m * (np.dot(c - com, c - com) * np.eye(3) - np.outer(c - com, c - com)) for m, c, i in links)
    return mass, com, inertia


@pytest.mark.parametrize("payload", [(), ("--payload-kg", "5", "--payload-com-m", "-0.15", "0", "0.95")],
                         ids=["pr1", "payload"])
def test_composite_equals_model_json(tmp_path, capsys, payload):
    out = tmp_path / "u"
    assert main(["model", "--urdf", str(out), *payload]) == 0
    urdf = yourdfpy.URDF.load(str(out / "pr1.urdf"), load_meshes=False)
    mass, com, inertia = _composite(urdf)
    ref = _model_json(capsys, *payload)
    # Numbers are written with 17 digits and read back exactly: what is left is the
    # round-off of re-composing five bodies (~1e-15 relative), far inside 1e-9.
    assert mass == pytest.approx(ref["total_mass_kg"], rel=1e-9)
    assert com[2] == pytest.approx(ref["com_height_m"], rel=1e-9)
    np.testing.assert_allclose(com, ref["com_m"], rtol=0, atol=1e-9)
    axis = np.array([0.0, 0.0, ref["roll_axis_height_m"]])
    d = com - axis
    roll = inertia[0, 0] + mass * (d[1] ** 2 + d[2] ** 2)  # about the line along x through `axis`
    assert roll == pytest.approx(ref["roll_inertia_kgm2"], rel=1e-9)


def test_links_joints_and_meshes(exported):
    urdf = yourdfpy.URDF.load(str(exported), load_meshes=True, build_scene_graph=True)
    assert urdf.validate()
    assert urdf.base_link == "upper"
    assert set(urdf.link_map) == {"upper", "leg_left", "leg_right", "wheel_left", "wheel_right"}
    joints = urdf.joint_map
    for side in ("left", "right"):
        leg, wheel = joints[f"leg_{side}_joint"], joints[f"wheel_{side}_joint"]
        assert (leg.type, leg.parent, leg.child) == ("prismatic", "upper", f"leg_{side}")
        np.testing.assert_array_equal(leg.axis, [0, 0, -1])
        assert leg.limit.lower < 0 < leg.limit.upper
        assert (wheel.type, wheel.parent, wheel.child) == ("continuous", f"leg_{side}", f"wheel_{side}")
        np.testing.assert_array_equal(wheel.axis, [0, 1, 0])
    robot = load_robot()
    meshed = {p.name for p in robot.parts if p.mesh is not None}
    visuals = {v.name for link in urdf.link_map.values() for v in link.visuals}
    collisions = {c.name for link in urdf.link_map.values() for c in link.collisions}
    assert visuals == meshed and collisions == {f"{n}_collision" for n in meshed}
    assert {p.name for p in exported.parent.glob("*.stl")} == {f"{n}.stl" for n in meshed}


def test_a_stroke_puts_the_wheel_bottom_at_minus_s(exported):
    # docs/model.md: a front contact, the lowest point of its wheel, is the body point (0, ±b/2, -s).
    urdf = yourdfpy.URDF.load(str(exported), load_meshes=True, build_scene_graph=True)
    robot = load_robot()
    stroke = 0.03
    urdf.update_cfg({"leg_left_joint": stroke, "wheel_left_joint": 0.7, "leg_right_joint": -stroke})
    for side, s in (("left", stroke), ("right", -stroke)):
        frame = urdf.get_transform(f"wheel_{side}", "upper")
        # the mesh file the URDF references, in the link frame
        mesh_file = urdf.link_map[f"wheel_{side}"].visuals[0].geometry.mesh.filename
        vertices = trimesh.load(exported.parent / mesh_file).vertices
        world = vertices @ frame[:3, :3].T + frame[:3, 3]
        # a 128-gon inscribed in the tyre: its lowest vertex is within r (1 - cos(pi/128)) = 3e-5 m
        assert world[:, 2].min() == pytest.approx(-s, abs=4e-5)
        # STL stores float32: 1e-8 of a 0.2 m coordinate
        assert np.mean(world[:, 1]) == pytest.approx((1 if side == "left" else -1) * 0.5 * robot.track_m, abs=1e-6)


def test_mujoco_loads_it_with_the_same_mass(exported):
    mujoco = pytest.importorskip("mujoco")
    model = mujoco.MjModel.from_xml_path(str(exported))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    robot = load_robot()
    # MuJoCo composes the bodies itself: round-off only
    assert model.body_mass.sum() == pytest.approx(robot.total_mass_kg, rel=1e-9)
    np.testing.assert_allclose(data.subtree_com[0], robot.composite().com_m, rtol=0, atol=1e-9)
    assert model.njnt == 4 and model.ngeom == 2 * sum(p.mesh is not None for p in robot.parts)


def test_refuses_a_folder_that_holds_something_else(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    assert main(["model", "--urdf", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--urdf" in err[0] and str(tmp_path) in err[0]
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]


def test_an_earlier_export_is_replaced(exported):
    before = exported.read_text()
    assert main(["model", "--urdf", str(exported.parent)]) == 0
    assert exported.read_text() == before
