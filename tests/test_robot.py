"""Tests of zmp_analysis.model (mass properties, the description file, loading, the PR1 robot)
and of the mesh primitives of cad/pr1/build_meshes.py."""

from __future__ import annotations

import importlib.util
import json
import math
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

from zmp_analysis.errors import ModelError
from zmp_analysis.model import BODIES, MassProperties, format_summary, load_robot

REPO = Path(__file__).resolve().parent.parent
PR1_DIR = REPO / "cad" / "pr1"
PR1_TOML = PR1_DIR / "robot.toml"


def _load_build_script():
    """cad/pr1/build_meshes.py as a module (a script of the repository, not of the package)."""
    spec = importlib.util.spec_from_file_location("pr1_build_meshes", PR1_DIR / "build_meshes.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


BUILD_SCRIPT = _load_build_script()
box_mesh = BUILD_SCRIPT.box_mesh
build_meshes = BUILD_SCRIPT.build_meshes
cylinder_mesh = BUILD_SCRIPT.cylinder_mesh
shell_mesh = BUILD_SCRIPT.shell_mesh
stl_bytes = BUILD_SCRIPT.stl_bytes
write_stl = BUILD_SCRIPT.write_stl

# Paper values (Fig. 17 / Table of the PR prototype): M, h, J; tread d = 0.4 m.
PAPER_M_KG = 41.5
PAPER_H_M = 0.5
PAPER_J_KGM2 = 12.8
PAPER_TREAD_M = 0.4


@pytest.fixture(scope="module")
def pr1():
    return load_robot(PR1_TOML)


# ---------------------------------------------------------------------------
# primitives against analytic mass properties
# ---------------------------------------------------------------------------
def test_box_mesh_exact_inertia():
    lo, hi = np.array([-0.1, 0.2, 0.3]), np.array([0.3, 0.25, 0.9])
    a, b, c = hi - lo
    mesh = box_mesh(lo, hi)
    assert mesh.is_watertight and mesh.is_volume
    mp = MassProperties.from_mesh(mesh, mass_kg=2.5)
    # a box is a polyhedron: trimesh's surface integrals are exact, so only float64
    # rounding of the corner coordinates remains (relative ~1e-15; 1e-12 leaves margin)
    assert mesh.volume == pytest.approx(a * b * c, rel=1e-12)
    np.testing.assert_allclose(mp.com_m, 0.5 * (lo + hi), rtol=1e-12, atol=1e-15)
    expected = 2.5 / 12.0 * np.diag([b**2 + c**2, a**2 + c**2, a**2 + b**2])
    np.testing.assert_allclose(mp.inertia_com_kgm2, expected, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("axis", ["x", "y", "z"])
@pytest.mark.parametrize("sections", [16, 128])
def test_cylinder_mesh_polygon_and_circle(axis, sections):
    r, length, mass = 0.1, 0.05, 1.5
    centre = np.array([0.3, -0.2, 0.1])
    mesh = cylinder_mesh(r, length, centre, axis=axis, sections=sections)
    assert mesh.is_watertight and mesh.is_volume
    k = "xyz".index(axis)
    mp = MassProperties.from_mesh(mesh, mass_kg=mass)
    alpha = 2.0 * math.pi / sections
    # 1) exact for the meshed prism: regular N-gon of circumradius r has area
    #    (N/2) sin(2π/N) r² and polar moment per unit area r² (2 + cos(2π/N)) / 6
    #    (sum of the centre triangles' moments); transverse = half of it + L²/12.
    #    Polyhedron integrals are exact, so the tolerance is float rounding.
    area = 0.5 * sections * math.sin(alpha) * r**2
    assert mesh.volume == pytest.approx(area * length, rel=1e-12)
    polar = r**2 * (2.0 + math.cos(alpha)) / 6.0
    expected = np.full(3, mass * (0.5 * polar + length**2 / 12.0))
    expected[k] = mass * polar
    np.testing.assert_allclose(np.diag(mp.inertia_com_kgm2), expected, rtol=1e-10)
    np.testing.assert_allclose(mp.inertia_com_kgm2 - np.diag(np.diag(mp.inertia_com_kgm2)), 0.0, atol=1e-15)
    np.testing.assert_allclose(mp.com_m, centre, atol=1e-15)
    # 2) against the true circular cylinder: faceting lowers the area by
    #    ≈ (2π/N)²/6 and the axial radius of gyration² by ≈ (2/3) sin²(π/N), the same
    #    order (4.0e-4 for N = 128, 2.6e-2 for N = 16); bound both by 1.05 (2π/N)²/6
    #    (the next term of the series is positive, so the leading term bounds them)
    bound = 1.05 * alpha**2 / 6.0
    deficit_area = 1.0 - mesh.volume / (math.pi * r**2 * length)
    deficit_axial = 1.0 - mp.inertia_com_kgm2[k, k] / (0.5 * mass * r**2)
    assert 0.0 < deficit_area < bound
    assert 0.0 < deficit_axial < bound
    # the extreme rim points lie on the true circle (sections is a multiple of 4)
    lo, hi = mesh.bounds
    transverse = [i for i in range(3) if i != k]
    np.testing.assert_allclose(hi[transverse] - lo[transverse], 2 * r, rtol=1e-15)


def test_shell_mesh_is_difference_of_boxes():
    lo, hi = np.array([-0.3, -0.2, 0.4]), np.array([0.1, 0.2, 1.1])
    wall, depth = 0.01, 0.25
    mesh = shell_mesh(lo, hi, wall, depth)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.is_volume
    # independent path: homogeneous solid = outer box − open cavity − closed compartment,
    # each analytic; all polyhedra, so agreement to float rounding (1e-12)
    rho = 700.0
    cavity = (np.array([lo[0] + wall, lo[1] + wall, hi[2] - depth]), np.array([hi[0] - wall, hi[1] - wall, hi[2]]))
    compartment = (lo + wall, np.array([hi[0] - wall, hi[1] - wall, hi[2] - depth - wall]))
    boxes = [((lo, hi), +1.0), (cavity, -1.0), (compartment, -1.0)]

    def box_about_origin(b_lo, b_hi):
        e = b_hi - b_lo
        m = rho * np.prod(e)
        c = 0.5 * (b_lo + b_hi)
        own = m / 12.0 * np.diag([e[1] ** 2 + e[2] ** 2, e[0] ** 2 + e[2] ** 2, e[0] ** 2 + e[1] ** 2])
        return m, m * c, own + m * (c @ c * np.eye(3) - np.outer(c, c))

    mass = sum(s * box_about_origin(*b)[0] for b, s in boxes)
    first = sum(s * box_about_origin(*b)[1] for b, s in boxes)
    inertia_o = sum(s * box_about_origin(*b)[2] for b, s in boxes)
    mp = MassProperties.from_mesh(mesh, density_kg_m3=rho)
    assert mp.mass_kg == pytest.approx(mass, rel=1e-12)
    np.testing.assert_allclose(mp.com_m, first / mass, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(mp.inertia_about([0, 0, 0]), inertia_o, rtol=1e-11, atol=1e-14)


# ---------------------------------------------------------------------------
# MassProperties algebra against a hand computation
# ---------------------------------------------------------------------------
def test_mass_properties_combination_and_parallel_axis():
    # two small boxes (edge 0.02 m) at (1, 0, 0) and (0, 2, 0), masses 2 and 3 kg
    e = 0.02
    a = MassProperties.from_mesh(box_mesh([1 - e / 2, -e / 2, -e / 2], [1 + e / 2, e / 2, e / 2]), mass_kg=2.0)
    b = MassProperties.from_mesh(box_mesh([-e / 2, 2 - e / 2, -e / 2], [e / 2, 2 + e / 2, e / 2]), mass_kg=3.0)
    total = a + b
    # by hand: com = (2·(1,0,0) + 3·(0,2,0)) / 5 = (0.4, 1.2, 0)
    # offsets d_a = (0.6, −1.2, 0), d_b = (−0.4, 0.8, 0); Σ m(|d|²E − d dᵀ):
    #   Ixx = 2·1.44 + 3·0.64 = 4.8, Iyy = 2·0.36 + 3·0.16 = 1.2, Izz = 4.8 + 1.2 = 6.0,
    #   Ixy = −(2·0.6·(−1.2) + 3·(−0.4)·0.8) = 2.4; plus own cube inertia m e²/6 on the diagonal
    own = (2.0 + 3.0) * e**2 / 6.0
    expected = np.array([[4.8 + own, 2.4, 0.0], [2.4, 1.2 + own, 0.0], [0.0, 0.0, 6.0 + own]])
    # the boxes are polyhedra (exact integrals), the hand numbers are exact decimals: float rounding only
    assert total.mass_kg == pytest.approx(5.0, rel=1e-14)
    np.testing.assert_allclose(total.com_m, [0.4, 1.2, 0.0], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(total.inertia_com_kgm2, expected, rtol=1e-12, atol=1e-12)
    # parallel axis to the origin: Ixx = 3·4 + own, Iyy = 2·1 + own, Izz = 2 + 12 + own, no products
    np.testing.assert_allclose(
        total.inertia_about([0, 0, 0]), np.diag([12.0 + own, 2.0 + own, 14.0 + own]), rtol=1e-12, atol=1e-12
    )
    # sum() works from the integer start and the order of addition does not matter
    np.testing.assert_allclose(sum([b, a]).inertia_com_kgm2, expected, rtol=1e-12, atol=1e-12)
    moved = total.translated([0.0, 0.0, 1.0])
    np.testing.assert_allclose(moved.com_m, [0.4, 1.2, 1.0], atol=1e-14)
    rot = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # +90° about x
    turned = total.rotated(rot)
    np.testing.assert_allclose(turned.com_m, [0.4, 0.0, 1.2], atol=1e-14)
    np.testing.assert_allclose(turned.inertia_com_kgm2[2, 2], expected[1, 1], rtol=1e-12)


def test_mass_properties_rejects_bad_values():
    with pytest.raises(ModelError, match="mass_kg"):
        MassProperties(0.0, np.zeros(3), np.eye(3))
    with pytest.raises(ModelError, match="com_m"):
        MassProperties(1.0, np.zeros(2), np.eye(3))


# ---------------------------------------------------------------------------
# the bundled PR1 robot
# ---------------------------------------------------------------------------
def test_pr1_composite_reproduces_paper(pr1):
    # contract: within 0.5 % of the paper's M, h, J (the calibration reaches ~1e-5;
    # float32 STL storage changes mass properties by ~1e-7 relative)
    assert pr1.total_mass_kg == pytest.approx(PAPER_M_KG, rel=5e-3)
    assert pr1.com_height_m == pytest.approx(PAPER_H_M, rel=5e-3)
    assert pr1.roll_inertia_kgm2 == pytest.approx(PAPER_J_KGM2, rel=5e-3)
    # independent path: J from the per-part masses with the parallel-axis theorem
    # written out here, Ixx about the x axis = Σ (Ixx_com + m (y² + z²))
    j = sum(p.mass.inertia_com_kgm2[0, 0] + p.mass.mass_kg * (p.mass.com_m[1] ** 2 + p.mass.com_m[2] ** 2)
            for p in pr1.parts)
    assert j == pytest.approx(pr1.roll_inertia_kgm2, rel=1e-12)  # same sum, different order: rounding
    # symmetric robot: lateral COM at 0 to float32 storage resolution
    assert abs(pr1.composite().com_m[1]) < 1e-7


def test_pr1_geometry_and_bodies(pr1):
    assert pr1.track_m == PAPER_TREAD_M
    assert 0.08 <= pr1.wheel_radius_m <= 0.15
    assert -0.7 <= pr1.rear_contact_x_m <= -0.5
    assert pr1.roll_axis_height_m == 0.0
    np.testing.assert_allclose(
        pr1.contact_points_m, [[0, 0.2, 0], [0, -0.2, 0], [pr1.rear_contact_x_m, 0, 0]], atol=0
    )
    np.testing.assert_allclose(pr1.wheel_hub_m("left"), [0, 0.2, pr1.wheel_radius_m])
    np.testing.assert_allclose(pr1.wheel_hub_m("right"), [0, -0.2, pr1.wheel_radius_m])
    # the meshes touch the floor exactly at the contacts (float32 storage: < 1e-7 m)
    by_body = {b: [p for p in pr1.parts if p.body == b] for b in BODIES}
    def floor_contact(mesh):
        # the lowest rim vertices (one on each face of the wheel): their midpoint
        v = mesh.vertices
        lowest = v[v[:, 2] < v[:, 2].min() + 1e-9]
        assert len(lowest) == 2
        return lowest.mean(axis=0)

    for body, row in (("wheel_left", 0), ("wheel_right", 1)):
        (wheel,) = by_body[body]
        np.testing.assert_allclose(floor_contact(wheel.mesh), pr1.contact_points_m[row], atol=1e-7)
    rear = next(p for p in pr1.parts if p.name == "rear_omni_wheel")
    assert rear.body == "upper"
    np.testing.assert_allclose(floor_contact(rear.mesh), pr1.contact_points_m[2], atol=1e-7)
    # leg meshes end at the attachment points
    for i, name in enumerate(("leg_left", "leg_right")):
        leg = next(p for p in pr1.parts if p.name == name)
        lo, hi = leg.mesh.bounds
        np.testing.assert_allclose(0.5 * (lo[:2] + hi[:2]), pr1.leg_lower_m[i][:2], atol=1e-7)
        np.testing.assert_allclose([lo[2], hi[2]], [pr1.leg_lower_m[i][2], pr1.leg_upper_m[i][2]], atol=1e-7)
    # the descriptive parameters agree with the meshes (float32 storage: < 1e-7 m)
    lo, hi = by_body["wheel_left"][0].mesh.bounds
    assert hi[1] - lo[1] == pytest.approx(pr1.params["wheel_width_m"]["value"], abs=1e-7)
    lo, hi = rear.mesh.bounds
    assert 0.5 * (hi[2] - lo[2]) == pytest.approx(pr1.params["rear_wheel_radius_m"]["value"], abs=1e-7)
    top = max(p.mesh.bounds[1][2] for p in pr1.parts)
    assert top == pytest.approx(pr1.params["robot_height_m"]["value"], abs=1e-7)
    assert 1.0 <= top <= 1.2
    # every body has mass; masses add up; plausible proportions
    assert sum(pr1.body_mass(b).mass_kg for b in BODIES) == pytest.approx(pr1.total_mass_kg, rel=1e-12)
    for p in pr1.parts:
        assert p.mesh.is_watertight and p.mesh.is_volume, p.name
        if p.body.startswith("wheel_"):
            assert 1.5 <= p.mass.mass_kg <= 2.5
    # every parameter documents unit and source
    for key, entry in pr1.params.items():
        assert entry["unit"], key
        assert entry["source"].startswith(("paper", "assumed:")), key


def test_pr1_summary_is_json_and_table(pr1):
    summary = pr1.summary()
    text = json.dumps(summary)
    back = json.loads(text)
    for key in ("total_mass_kg", "com_height_m", "roll_inertia_kgm2", "parts", "bodies"):
        assert key in back
    assert {p["name"] for p in back["parts"]} == {p.name for p in pr1.parts}
    assert set(back["bodies"]) == set(BODIES)
    for p in back["parts"]:
        assert set(p) >= {"name", "body", "mass_kg", "com_m", "mesh"}
        assert (PR1_DIR / p["mesh"]).is_file()
    table = format_summary(summary)
    assert "roll inertia" in table and all(p.name in table for p in pr1.parts)


def test_load_robot_default_is_bundled_pr1():
    robot = load_robot()
    assert robot.path.resolve() == PR1_TOML.resolve()


def test_an_installed_package_carries_the_bundled_robot():
    # load_robot() finds the bundled robot only as package data (importlib.resources),
    # so a wheel must carry robot.toml and every mesh it names. The reference is
    # pyproject.toml's own mapping and globs, matched here against the files the
    # description names (an editable install reads cad/pr1 itself and would not notice).
    import fnmatch
    import tomllib

    setuptools = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert "zmp_analysis.cad_pr1" in setuptools["packages"]
    assert setuptools["package-dir"]["zmp_analysis.cad_pr1"] == "cad/pr1"
    assert (PR1_DIR / "__init__.py").is_file()  # a regular package: importlib.resources finds it
    globs = setuptools["package-data"]["zmp_analysis.cad_pr1"]
    names = ["robot.toml", *(p.mesh_file.name for p in load_robot(PR1_TOML).parts)]
    for name in names:
        assert (PR1_DIR / name).is_file(), name
        assert any(fnmatch.fnmatch(name, g) for g in globs), (name, globs)


# ---------------------------------------------------------------------------
# actuator stroke geometry
# ---------------------------------------------------------------------------
def test_actuator_strokes_put_all_three_contacts_on_the_floor(pr1):
    left0, right0 = pr1.actuator_strokes_m(0.0)
    assert float(left0) == 0.0 and float(right0) == 0.0
    theta = np.array([-0.2, -0.05, 0.05, 0.2])
    left, right = pr1.actuator_strokes_m(theta)
    assert left.shape == right.shape == theta.shape
    # Independent check of the inverse kinematics: rotate the body by Rx(θ) and move each
    # leg by its stroke along −(body z); the wheel's lowest point (hub − r·body z, the
    # wheel tilting with the body) and the rear contact must then lie on the floor.
    # Float rounding only: 1e-15 m.
    b, r = pr1.track_m, pr1.wheel_radius_m
    for k, th in enumerate(theta):
        rot = np.array([[1, 0, 0], [0, np.cos(th), -np.sin(th)], [0, np.sin(th), np.cos(th)]])
        body_z = rot @ [0.0, 0.0, 1.0]
        for side, stroke in (("left", left[k]), ("right", right[k])):
            hub = rot @ (pr1.wheel_hub_m(side) - stroke * np.array([0.0, 0.0, 1.0]))
            assert (hub - r * body_z)[2] == pytest.approx(0.0, abs=1e-15)
        assert (rot @ pr1.contact_points_m[2])[2] == pytest.approx(0.0, abs=1e-15)
    # θ > 0 tilts the top toward −y: the left (+y) leg extends, the right one shortens
    assert np.all(left[theta > 0] > 0) and np.all(right[theta > 0] < 0)
    assert np.all(left[theta < 0] < 0) and np.all(right[theta < 0] > 0)
    # forward kinematics inverts it (float rounding)
    np.testing.assert_allclose(pr1.roll_from_strokes_rad(left, right), theta, rtol=0, atol=1e-15)
    # the ball-screw axes lie in the wheel planes, through the hubs
    for k, side in enumerate(("left", "right")):
        assert pr1.leg_lower_m[k][1] == pytest.approx(pr1.wheel_hub_m(side)[1])


def test_error_screw_axis_off_the_wheel_plane(tmp_path):
    path = _mini_robot(tmp_path)
    path.write_text(path.read_text().replace("value = [0.0, 0.2, 0.21]", "value = [0.0, 0.15, 0.21]"))
    _expect_model_error(path, "robot.toml", "leg_left_lower_m", "must pass through the hub")


# ---------------------------------------------------------------------------
# the committed meshes equal what build_meshes.py regenerates
# ---------------------------------------------------------------------------
def _stl_arrays(path: Path) -> tuple[bytes, np.ndarray]:
    data = path.read_bytes()
    (count,) = struct.unpack("<I", data[80:84])
    assert len(data) == 84 + 50 * count
    record = np.dtype([("normal", "<f4", (3,)), ("vertices", "<f4", (3, 3)), ("attr", "<u2")])
    return data[:80], np.frombuffer(data, dtype=record, offset=84, count=count)


def test_committed_meshes_match_generator(tmp_path):
    first = build_meshes(PR1_TOML, tmp_path / "a")
    second = build_meshes(PR1_TOML, tmp_path / "b")
    committed = {p.mesh_file.name for p in load_robot(PR1_TOML).parts}
    assert {p.name for p in first} == committed
    for a, b in zip(first, second):
        # deterministic: the same bytes on every run
        assert a.read_bytes() == b.read_bytes(), a.name
        header_new, new = _stl_arrays(a)
        header_old, old = _stl_arrays(PR1_DIR / a.name)
        assert header_new == header_old and len(new) == len(old), a.name
        # same triangles; a libm on another platform may differ by one float64 ulp in
        # sin/cos, which can flip the last float32 bit: allow 2 float32 ulps at 1 m (2.4e-7)
        np.testing.assert_allclose(new["vertices"], old["vertices"], rtol=0, atol=2.4e-7, err_msg=a.name)


def test_build_script_runs(tmp_path):
    assert BUILD_SCRIPT.main(["--out", str(tmp_path), "--quiet"]) == 0
    assert (tmp_path / "battery.stl").read_bytes() == (PR1_DIR / "battery.stl").read_bytes()


# ---------------------------------------------------------------------------
# ModelError for every kind of broken description
# ---------------------------------------------------------------------------
_MINI_TOML = """\
name = "mini"
[params]
wheel_radius_m = {{ value = 0.1, unit = "m", source = "assumed: test" }}
track_m = {{ value = 0.4, unit = "m", source = "assumed: test" }}
rear_contact_x_m = {{ value = -0.5, unit = "m", source = "assumed: test" }}
roll_axis_height_m = {{ value = 0.0, unit = "m", source = "assumed: test" }}
leg_left_lower_m = {{ value = [0.0, 0.2, 0.21], unit = "m", source = "assumed: test" }}
leg_left_upper_m = {{ value = [0.0, 0.2, 0.36], unit = "m", source = "assumed: test" }}
leg_right_lower_m = {{ value = [0.0, -0.2, 0.21], unit = "m", source = "assumed: test" }}
leg_right_upper_m = {{ value = [0.0, -0.2, 0.36], unit = "m", source = "assumed: test" }}

[[parts]]
name = "wl"
body = "wheel_left"
mesh = "wl.stl"
mass_kg = 2.0
source = "assumed: test"

[[parts]]
name = "wr"
body = "wheel_right"
mesh = "wr.stl"
mass_kg = 2.0
source = "assumed: test"

[[parts]]
name = "lr"
body = "leg_right"
mesh = "lr.stl"
mass_kg = 1.0
source = "assumed: test"

[[parts]]
name = "frame"
body = "{frame_body}"
mesh = "frame.stl"
{frame_mass}
source = "assumed: test"

[[parts]]
name = "top"
body = "upper"
mesh = "top.stl"
mass_kg = 30.0
source = "assumed: test"
"""


def _mini_robot(tmp_path: Path, frame_body: str = "leg_left", frame_mass: str = "mass_kg = 5.0") -> Path:
    write_stl(cylinder_mesh(0.1, 0.05, [0, 0.2, 0.1], axis="y", sections=16), tmp_path / "wl.stl")
    write_stl(cylinder_mesh(0.1, 0.05, [0, -0.2, 0.1], axis="y", sections=16), tmp_path / "wr.stl")
    write_stl(box_mesh([-0.05, 0.1, 0.05], [0.05, 0.17, 0.15]), tmp_path / "frame.stl")
    write_stl(box_mesh([-0.05, -0.17, 0.05], [0.05, -0.1, 0.15]), tmp_path / "lr.stl")
    write_stl(box_mesh([-0.3, -0.2, 0.4], [0.1, 0.2, 1.0]), tmp_path / "top.stl")
    path = tmp_path / "robot.toml"
    path.write_text(_MINI_TOML.format(frame_body=frame_body, frame_mass=frame_mass))
    return path


def _expect_model_error(path: Path, *fragments: str) -> str:
    with pytest.raises(ModelError) as info:
        load_robot(path)
    message = str(info.value)
    assert "\n" not in message
    for fragment in fragments:
        assert fragment in message, message
    return message


def test_mini_robot_loads(tmp_path):
    robot = _mini_robot(tmp_path)
    r = load_robot(robot)
    assert r.total_mass_kg == pytest.approx(40.0, rel=1e-12)  # given masses: float rounding only


def test_error_missing_mesh(tmp_path):
    path = _mini_robot(tmp_path)
    (tmp_path / "frame.stl").unlink()
    _expect_model_error(path, "frame", "frame.stl", "not found")


def test_error_mesh_not_watertight(tmp_path):
    path = _mini_robot(tmp_path)
    box = box_mesh([-0.5, -0.1, 0.05], [0.0, 0.1, 0.15])
    open_box = trimesh.Trimesh(box.vertices, box.faces[:-1], process=False)  # one face removed
    write_stl(open_box, tmp_path / "frame.stl")
    _expect_model_error(path, "'frame'", "frame.stl", "not watertight")


def test_error_mesh_inverted(tmp_path):
    path = _mini_robot(tmp_path)
    box = box_mesh([-0.5, -0.1, 0.05], [0.0, 0.1, 0.15])
    write_stl(trimesh.Trimesh(box.vertices, box.faces[:, ::-1], process=False), tmp_path / "frame.stl")
    _expect_model_error(path, "'frame'", "frame.stl", "positive volume")


def test_error_mesh_unreadable(tmp_path):
    path = _mini_robot(tmp_path)
    (tmp_path / "frame.stl").write_bytes(b"not an stl file at all" * 3)
    _expect_model_error(path, "'frame'", "frame.stl")


def test_error_toml_syntax(tmp_path):
    path = _mini_robot(tmp_path)
    path.write_text(path.read_text().replace('name = "frame"', 'name = "frame'))
    _expect_model_error(path, "robot.toml", "TOML syntax error")


def test_error_missing_keys(tmp_path):
    path = _mini_robot(tmp_path)
    text = path.read_text()
    path.write_text(text.replace('mesh = "frame.stl"\n', ""))
    _expect_model_error(path, "robot.toml", "'frame'", "missing key 'mesh'")
    path.write_text("\n".join(line for line in text.splitlines() if not line.startswith("wheel_radius_m")))
    _expect_model_error(path, "robot.toml", "wheel_radius_m")
    path.write_text(text.replace('mass_kg = 5.0\n', ""))
    _expect_model_error(path, "robot.toml", "'frame'", "mass_kg")
    (tmp_path / "other.toml").write_text('name = "x"\n')
    _expect_model_error(tmp_path / "other.toml", "other.toml", "params")
    _expect_model_error(tmp_path / "absent.toml", "absent.toml", "not found")


def test_error_unknown_body(tmp_path):
    path = _mini_robot(tmp_path, frame_body="tail")
    _expect_model_error(path, "robot.toml", "'frame'", "unknown body 'tail'")


@pytest.mark.parametrize(
    "frame_mass, problem",
    [("mass_kg = 0.0", "must be > 0"), ("mass_kg = -1.0", "must be > 0"),
     # densities start at 1 kg/m^3 (DENSITY_RANGE_KG_M3), so 0 fails the lower bound
     ("density_kg_m3 = 0", "must be >= 1")],
)
def test_error_non_positive_mass(tmp_path, frame_mass, problem):
    path = _mini_robot(tmp_path, frame_mass=frame_mass)
    _expect_model_error(path, "robot.toml", "'frame'", f"{frame_mass.split()[0]}' {problem}")


def test_error_body_without_parts_and_wheel_mismatch(tmp_path):
    path = _mini_robot(tmp_path, frame_body="upper")
    _expect_model_error(path, "robot.toml", "'leg_left'", "has no parts")
    path = _mini_robot(tmp_path)
    path.write_text(path.read_text().replace("value = 0.4,", "value = 0.5,"))
    _expect_model_error(path, "wl.stl", "'wl'", "does not match")


def test_density_given_instead_of_mass(tmp_path):
    path = _mini_robot(tmp_path, frame_mass="density_kg_m3 = 1000.0")
    robot = load_robot(path)
    frame = next(p for p in robot.parts if p.name == "frame")
    # 0.1 x 0.07 x 0.1 m box of 1000 kg/m^3 = 0.7 kg; float32 corners: ~1e-7 relative
    assert frame.mass.mass_kg == pytest.approx(0.7, rel=1e-6)


def test_stl_bytes_layout():
    mesh = box_mesh([0, 0, 0], [1, 2, 3])
    data = stl_bytes(mesh, "label")
    assert len(data) == 84 + 50 * 12 and not data.startswith(b"solid")


# ---------------------------------------------------------------------------
# strict description files: every bad input refused in one line naming file, table and key
# ---------------------------------------------------------------------------
BAD_ROBOTS = REPO / "tests" / "data" / "bad_robots"
SMALL_TOML = BAD_ROBOTS / "valid_small.toml"

# fixture -> fragments the one-line message must hold: the file at fault, the table
# (params.<name>, part '<name>', top level), the key and the value or the cause
_BAD_ROBOT_CASES = {
    "bad_nan_roll_axis_height.toml": ["params.roll_axis_height_m", "'value' must be a finite number", "got nan"],
    "bad_nan_leg_point.toml": ["params.leg_left_upper_m", "'value[2]' must be a finite number", "got nan"],
    "bad_nan_paper_value.toml": ["params.paper_total_mass_kg", "'value' must be a finite number", "got nan"],
    "bad_mass_typo.toml": ["part 'battery'", "unknown key 'mass_kq'", "did you mean 'mass_kg'?"],
    "bad_unknown_key.toml": ["top level", "unknown key 'mesh_units'", "did you mean 'mesh_unit'?"],
    "bad_huge_mass.toml": ["part 'battery'", "'mass_kg' must be <= 10000 kg", "got 1e+308"],
    # 84-byte header + 50 bytes per face (the binary STL layout) for the wheel's 4 x 128
    # faces is 25,684 bytes; the fixture keeps the first 1000
    "bad_truncated_stl.toml": ["truncated.stl", "part 'wheel_left'",
                               "not a valid binary STL: 1000 bytes, expected 25684 for the 512 faces"],
    "bad_garbage_stl.toml": ["garbage.stl", "part 'battery'", "not a valid binary STL: 1000 bytes",
                             "not an ASCII STL (it does not start with 'solid')"],
}


def _model_cli(path: Path, capsys) -> tuple[int, str, str, list]:
    """Run ``zmp-analyze model --robot PATH --json`` in-process; also return the warnings it raised."""
    from zmp_analysis.cli.app import main

    with warnings.catch_warnings(record=True) as caught:
        # pytest records warnings itself, so they would not reach capsys' stderr: record them here
        warnings.simplefilter("always")
        code = main(["model", "--robot", str(path), "--json"])
    out, err = capsys.readouterr()
    return code, out, err, list(caught)


def _expect_refused(path: Path, capsys, *fragments: str) -> str:
    code, out, err, caught = _model_cli(path, capsys)
    assert code == 2 and out == "", (code, out)
    assert len(err.splitlines()) == 1, err
    assert not caught, [str(w.message) for w in caught]
    for fragment in fragments:
        assert fragment in err, err
    # the API raises the same one-line message
    message = _expect_model_error(path, *fragments)
    assert message in err
    return err


def test_bad_robot_fixtures_are_the_valid_one_with_one_line_changed():
    # Fails if a fixture carries a second defect (the test of one check would then pass
    # on another) or if a fixture in the folder has no case.
    assert load_robot(SMALL_TOML).total_mass_kg == pytest.approx(7.0, rel=1e-12)  # given masses: rounding only
    assert {p.name for p in BAD_ROBOTS.glob("bad_*.toml")} == set(_BAD_ROBOT_CASES)
    base = SMALL_TOML.read_text().splitlines()
    for name in _BAD_ROBOT_CASES:
        lines = (BAD_ROBOTS / name).read_text().splitlines()
        assert len(lines) == len(base), name
        assert sum(a != b for a, b in zip(base, lines)) == 1, name


@pytest.mark.parametrize("fixture", sorted(_BAD_ROBOT_CASES))
def test_bad_robot_fixture_refused(fixture, capsys):
    path = BAD_ROBOTS / fixture
    fragments = _BAD_ROBOT_CASES[fixture]
    if not fixture.endswith("_stl.toml"):
        fragments = [fixture, *fragments]  # the TOML is the file at fault
    _expect_refused(path, capsys, *fragments)


def _small_copy(tmp_path: Path, text: str | None = None) -> Path:
    """valid_small.toml in ``tmp_path`` with absolute mesh paths (optionally other text)."""
    text = SMALL_TOML.read_text() if text is None else text
    path = tmp_path / "robot.toml"
    path.write_text(text.replace("../../../cad/pr1/", PR1_DIR.as_posix() + "/"))
    return path


def _small_with(tmp_path: Path, old: str, new: str) -> Path:
    text = SMALL_TOML.read_text()
    assert text.count(old) == 1, old
    return _small_copy(tmp_path, text.replace(old, new))


@pytest.mark.parametrize(
    "old, new, fragments",
    [
        # the reported case: the typo beside the right key
        ("mass_kg = 2.2", "mass_kg = 2.2\nmass_kq = 2.2", ["part 'battery'", "'mass_kq' (did you mean 'mass_kg'?)"]),
        ("track_m = {", "trak_m = {", ["params", "unknown key 'trak_m' (did you mean 'track_m'?)"]),
        ("track_m = { value", "track_m = { vaule", ["params.track_m", "unknown key 'vaule' (did you mean 'value'?)"]),
        ("track_m = { value = 0.4,", "track_m = { value = inf,", ["params.track_m", "finite", "got inf"]),
        # millimetres in a metre field, and the unit written but not converted
        ("track_m = { value = 0.4,", "track_m = { value = 400,",
         ["params.track_m", "'value' must be <= 10 m", "got 400"]),
        ('track_m = { value = 0.4, unit = "m"', 'track_m = { value = 400, unit = "mm"',
         ["params.track_m", "'unit' must be 'm'", "got 'mm'"]),
        # a zero reference value divided the relative error by zero
        ("paper_total_mass_kg = { value = 7.0,", "paper_total_mass_kg = { value = 0,",
         ["params.paper_total_mass_kg", "'value' must be > 0, got 0"]),
        ("value = [0.0, 0.2, 0.36]", "value = [0.0, 0.2]", ["params.leg_left_upper_m", "must be 3 numbers"]),
        ('name = "battery"', 'name = "battery"\nmass = 2.0', ["part 'battery'", "unknown key 'mass'"]),
        ("mass_kg = 2.2", "mass_kg = true", ["part 'battery'", "'mass_kg' must be a number"]),
    ],
)
def test_bad_robot_keys_and_numbers(tmp_path, capsys, old, new, fragments):
    _expect_refused(_small_with(tmp_path, old, new), capsys, "robot.toml", *fragments)


def test_unknown_key_in_a_shape_and_calibration_of_the_bundled_robot(tmp_path):
    copy = tmp_path / "pr1"
    copy.mkdir()
    for item in PR1_DIR.iterdir():
        if item.suffix in (".toml", ".stl"):
            (copy / item.name).write_bytes(item.read_bytes())
    toml = copy / "robot.toml"
    text = toml.read_text()
    toml.write_text(text.replace("length_m = 0.05,", "lenght_m = 0.05,", 1))
    _expect_model_error(toml, "part 'wheel_left': shape", "unknown key 'lenght_m' (did you mean 'length_m'?)")
    toml.write_text(text.replace('height_part = "battery"', 'height_part = "batery"'))
    _expect_model_error(toml, "calibration", "'height_part' names no part", "'batery'")
    # build_meshes checks the description the same way before writing any mesh
    toml.write_text(text.replace("radius_m = 0.1,", "radius_m = nan,", 1))
    with pytest.raises(ModelError, match="part 'wheel_left': shape: 'radius_m' must be a finite number"):
        build_meshes(toml, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_mesh_in_another_unit_refused(tmp_path, capsys):
    # metre meshes read as millimetres: the 1.5 kg wheel (volume 1.57e-3 m^3 as a
    # 128-gon, hand formula in test_cylinder_mesh_polygon_and_circle) gets a volume 1e9
    # times smaller, a density of ~1e12 kg/m^3, far outside DENSITY_RANGE_KG_M3
    path = _small_with(tmp_path, 'mesh_unit = "m"', 'mesh_unit = "mm"')
    _expect_refused(path, capsys, "robot.toml", "part 'wheel_left'", "'mass_kg' = 1.5", "e+11 kg/m^3",
                    "mesh_unit = 'mm'")
    # millimetre mesh read as metres: the base plate spans 380 m
    write_stl(box_mesh([-320.0, -180.0, 360.0], [60.0, 180.0, 380.0]), tmp_path / "plate_mm.stl")
    path = _small_with(tmp_path, 'mesh = "../../../cad/pr1/base_plate.stl"', 'mesh = "plate_mm.stl"')
    _expect_refused(path, capsys, "plate_mm.stl", "part 'battery'", "mesh reaches 380 m from the origin")


def test_corrupt_meshes_named_with_their_cause(tmp_path, capsys):
    plate = tmp_path / "plate.stl"
    path = _small_with(tmp_path, 'mesh = "../../../cad/pr1/base_plate.stl"', 'mesh = "plate.stl"')
    good = (PR1_DIR / "base_plate.stl").read_bytes()
    # a NaN vertex coordinate in a well-formed binary STL (face 3, first vertex x)
    bad = bytearray(good)
    struct.pack_into("<f", bad, 84 + 3 * 50 + 12, float("nan"))
    plate.write_bytes(bytes(bad))
    _expect_refused(path, capsys, "plate.stl", "part 'battery'", "face 3 has a non-finite vertex coordinate")
    # shorter than a binary header
    plate.write_bytes(b"not a mesh")
    _expect_refused(path, capsys, "plate.stl", "not a valid STL: 10 bytes, shorter than the 84-byte header")
    # 'solid' but not text: trimesh would look for a text-encoding module here
    plate.write_bytes(b"solid plate\n" + bytes(range(128, 256)))
    _expect_refused(path, capsys, "plate.stl", "neither a binary STL", "byte 0x80 at offset 12 is not ASCII")
    # only STL files are read
    (tmp_path / "plate.obj").write_bytes(good)
    _expect_refused(_small_with(tmp_path, 'mesh = "../../../cad/pr1/base_plate.stl"', 'mesh = "plate.obj"'),
                    capsys, "plate.obj", "mesh must be an STL file")


def test_ascii_stl_loads_like_the_binary_one(tmp_path):
    # reference: the same triangles as binary STL (ASCII export prints the float32
    # coordinates in full, so only the float64 summation order may differ: 1e-12)
    mesh = trimesh.load_mesh(PR1_DIR / "base_plate.stl")
    (tmp_path / "plate.stl").write_text(trimesh.exchange.stl.export_stl_ascii(mesh))
    path = _small_with(tmp_path, 'mesh = "../../../cad/pr1/base_plate.stl"', 'mesh = "plate.stl"')
    ascii_part = next(p for p in load_robot(path).parts if p.name == "battery")
    binary_part = next(p for p in load_robot(SMALL_TOML).parts if p.name == "battery")
    np.testing.assert_allclose(ascii_part.mass.com_m, binary_part.mass.com_m, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ascii_part.mass.inertia_com_kgm2, binary_part.mass.inertia_com_kgm2,
                               rtol=1e-12, atol=1e-15)


def test_oversized_mesh_refused_before_it_is_loaded(tmp_path, capsys, monkeypatch):
    # a binary STL whose header declares 5 million faces and whose size matches them
    # (84 + 50 * 5e6 bytes) as a sparse file: nothing but the header is written
    faces = 5_000_000
    big = tmp_path / "big.stl"
    with open(big, "wb") as fh:
        fh.write(b"binary STL, fake face count".ljust(80) + struct.pack("<I", faces))
        fh.truncate(84 + 50 * faces)

    real_load = trimesh.load_mesh

    def load_but_not_big(path, *args, **kwargs):
        assert Path(path).name != "big.stl", "trimesh.load_mesh called on the oversized mesh"
        return real_load(path, *args, **kwargs)

    monkeypatch.setattr(trimesh, "load_mesh", load_but_not_big)
    path = _small_with(tmp_path, 'mesh = "../../../cad/pr1/base_plate.stl"', 'mesh = "big.stl"')
    _expect_refused(path, capsys, "big.stl", "part 'battery'",
                    "mesh has 5,000,000 faces, above the limit of 1,000,000 faces per mesh")


def test_mesh_face_limit_is_the_face_count(monkeypatch):
    # the wheel mesh has 4 x 128 = 512 faces (cylinder_mesh): a limit of 511 refuses it, 512 not
    from zmp_analysis.model import loading

    monkeypatch.setattr(loading, "MAX_MESH_FACES", 511)
    _expect_model_error(SMALL_TOML, "wheel_left.stl", "mesh has 512 faces, above the limit of 511")
    monkeypatch.setattr(loading, "MAX_MESH_FACES", 512)
    assert load_robot(SMALL_TOML).total_mass_kg == pytest.approx(7.0, rel=1e-12)


def test_numerical_warning_in_mass_properties_is_an_error(tmp_path, capsys, monkeypatch):
    # No valid number reaches an overflow any more, so one is injected into the mass
    # computation: a real numpy overflow warning must become a one-line ModelError
    # naming the part, and nothing may reach stderr.
    original = MassProperties.from_mesh

    def overflowing(mesh, **kwargs):
        np.float64(1e308) * np.float64(10.0)  # RuntimeWarning: overflow encountered
        return original(mesh, **kwargs)

    monkeypatch.setattr(MassProperties, "from_mesh", staticmethod(overflowing))
    _expect_refused(SMALL_TOML, capsys, "valid_small.toml", "part 'wheel_left'",
                    "mass properties of wheel_left.stl are not finite: overflow")


def test_model_json_of_the_bundled_robot_is_strict_json(capsys):
    def no_constants(name):
        raise AssertionError(f"{name} in model --json")

    code, out, err, caught = _model_cli(PR1_TOML, capsys)
    assert code == 0 and err == "" and not caught
    back = json.loads(out, parse_constant=no_constants)
    # the same numbers as the API (the JSON round-trips doubles exactly)
    assert back == json.loads(json.dumps(load_robot(PR1_TOML).summary()))


# ---------------------------------------------------------------------------
# point-mass parts and payloads (references: the composite's hand formulas)
# ---------------------------------------------------------------------------
PAYLOAD_KG = 5.0
PAYLOAD_COM_M = (-0.15, 0.0, 0.95)
# sums of a few products of O(1) numbers: double rounding, far below 1e-9
PAYLOAD_TOL = 1e-9


def test_with_payload_composite_by_hand(pr1):
    loaded = pr1.with_payload(PAYLOAD_KG, PAYLOAD_COM_M)
    m0, c0 = pr1.total_mass_kg, pr1.composite().com_m
    m = m0 + PAYLOAD_KG
    assert loaded.total_mass_kg == pytest.approx(46.5, abs=PAYLOAD_TOL)
    for k in range(3):  # the weighted mean of the two centres of mass
        assert loaded.composite().com_m[k] == pytest.approx((m0 * c0[k] + PAYLOAD_KG * PAYLOAD_COM_M[k]) / m,
                                                            abs=PAYLOAD_TOL)
    assert loaded.com_height_m == pytest.approx((41.5 * pr1.com_height_m + 5.0 * 0.95) / 46.5, abs=PAYLOAD_TOL)
    # J is about the roll axis, the line along x at y = 0, z = roll_axis_height_m (0 for PR1):
    # a point mass adds m (y² + (z − z_axis)²), here 5 (0² + 0.95²)
    assert pr1.roll_axis_height_m == 0.0
    assert loaded.roll_inertia_kgm2 - pr1.roll_inertia_kgm2 == pytest.approx(5.0 * (0.95**2 + 0.0**2),
                                                                             abs=PAYLOAD_TOL)
    # on the upper body only; the original robot is unchanged
    assert loaded.body_mass("upper").mass_kg == pytest.approx(pr1.body_mass("upper").mass_kg + 5.0, abs=PAYLOAD_TOL)
    for body in BODIES[1:]:
        assert loaded.body_mass(body).mass_kg == pr1.body_mass(body).mass_kg
    assert pr1.total_mass_kg == pytest.approx(PAPER_M_KG, rel=1e-9) and len(loaded.parts) == len(pr1.parts) + 1
    assert pr1.payload() == [] and loaded.payload()[0]["mass_kg"] == 5.0
    assert loaded.payload()[0]["com_m"] == list(PAYLOAD_COM_M)
    # a second payload gets a name of its own
    twice = loaded.with_payload(1.0, (0.0, 0.0, 1.0), body="leg_left")
    assert [p["name"] for p in twice.payload()] == ["payload", "payload_2"]
    assert twice.body_mass("leg_left").mass_kg == pytest.approx(pr1.body_mass("leg_left").mass_kg + 1.0, abs=1e-12)


def test_with_payload_inertia_adds_to_the_composite(pr1):
    # A payload with inertia about its own COM adds it unchanged to the composite's
    # inertia about the same point (Steiner: the offsets are the same as without it).
    j6 = [0.2, 0.25, 0.3, 0.01, -0.02, 0.03]  # Jxx, Jyy, Jzz, Jyz, Jxz, Jxy
    tensor = [[0.2, 0.03, -0.02], [0.03, 0.25, 0.01], [-0.02, 0.01, 0.3]]
    point = pr1.with_payload(PAYLOAD_KG, PAYLOAD_COM_M)
    six = pr1.with_payload(PAYLOAD_KG, PAYLOAD_COM_M, j6)
    full = pr1.with_payload(PAYLOAD_KG, PAYLOAD_COM_M, np.array(tensor))
    diff = six.composite().inertia_com_kgm2 - point.composite().inertia_com_kgm2
    assert np.allclose(diff, tensor, rtol=0, atol=PAYLOAD_TOL)
    assert np.array_equal(six.composite().inertia_com_kgm2, full.composite().inertia_com_kgm2)
    assert six.roll_inertia_kgm2 - point.roll_inertia_kgm2 == pytest.approx(0.2, abs=PAYLOAD_TOL)


@pytest.mark.parametrize("kwargs, fragments", [
    ({"mass_kg": -1.0}, ["with_payload", "'mass_kg' must be > 0, got -1.0"]),
    ({"com_m": (0.0, 0.95)}, ["'com_m' must be 3 numbers [m]"]),
    ({"com_m": (0.0, 0.0, 950.0)}, ["'com_m[2]' must be <= 10 m, got 950.0"]),
    ({"body": "head"}, ["unknown body 'head'"]),
    ({"inertia_kgm2": [1.0, 0.1, 0.1, 0.0, 0.0, 0.0]}, ["'inertia_kgm2' is not the inertia of a body"]),
    ({"inertia_kgm2": [[1, 0, 0], [0.5, 1, 0], [0, 0, 1]]}, ["'inertia_kgm2' must be symmetric"]),
    ({"inertia_kgm2": [1.0, 1.0]}, ["'inertia_kgm2' must be a 3x3 table of numbers or 6 numbers"]),
])
def test_with_payload_refuses_bad_values(pr1, kwargs, fragments):
    args = {"mass_kg": PAYLOAD_KG, "com_m": PAYLOAD_COM_M} | kwargs
    with pytest.raises(ModelError) as info:
        pr1.with_payload(**args)
    for fragment in fragments:
        assert fragment in str(info.value), str(info.value)


def _pr1_copy(tmp_path: Path, extra: str = "") -> Path:
    """The bundled robot's TOML, meshes and build script in ``tmp_path``, with ``extra`` appended."""
    for f in PR1_DIR.iterdir():
        if f.suffix in (".toml", ".stl") or f.name == "build_meshes.py":
            (tmp_path / f.name).write_bytes(f.read_bytes())
    toml = tmp_path / "robot.toml"
    toml.write_text(toml.read_text() + extra)
    return toml


_POINT_PART = """
[[parts]]
name = "crate"
body = "upper"
mass_kg = 5.0
com_m = [-0.15, 0.0, 0.95]
source = "assumed: a 5 kg crate in the baggage space"
"""


def test_point_mass_part_in_toml_equals_with_payload(pr1, tmp_path):
    from_toml = load_robot(_pr1_copy(tmp_path, _POINT_PART + "inertia_kgm2 = [0.15, 0.2, 0.3, 0.0, 0.0, 0.0]\n"))
    from_api = pr1.with_payload(PAYLOAD_KG, PAYLOAD_COM_M, [0.15, 0.2, 0.3, 0.0, 0.0, 0.0])
    a, b = from_toml.composite(), from_api.composite()
    # the same parts summed in the same order: equal to the last bit
    assert a.mass_kg == b.mass_kg and np.array_equal(a.com_m, b.com_m)
    assert np.array_equal(a.inertia_com_kgm2, b.inertia_com_kgm2)
    assert from_toml.roll_inertia_kgm2 == from_api.roll_inertia_kgm2
    crate = next(p for p in from_toml.parts if p.name == "crate")
    assert crate.is_point_mass and crate.mesh is None and from_toml.payload() == []
    table = from_toml.format_summary()
    assert "crate" in table and "(point mass)" in table
    # the build script skips it (nothing to mesh)
    assert len(build_meshes(tmp_path / "robot.toml", tmp_path / "built")) == len(pr1.parts)


@pytest.mark.parametrize("change, fragments", [
    ("mass_kg = 5.0\n", ["part 'crate'", "'mass_kg' must be <= 10000 kg"], ),
    ("com_m = [-0.15, 0.0, 0.95]\n", ["part 'crate'", "'com_m' must be 3 numbers [m], got [-0.15, 0.95]"]),
    ("body = \"upper\"\n", ["part 'crate'", "unknown body 'uper'"]),
])
def test_point_mass_part_refused(tmp_path, capsys, change, fragments):
    bad = {"mass_kg = 5.0\n": "mass_kg = 5e6\n", "com_m = [-0.15, 0.0, 0.95]\n": "com_m = [-0.15, 0.95]\n",
           "body = \"upper\"\n": "body = \"uper\"\n"}[change]
    toml = _pr1_copy(tmp_path, _POINT_PART.replace(change, bad))
    _expect_refused(toml, capsys, "robot.toml", *fragments)


@pytest.mark.parametrize("extra, fragments", [
    ("density_kg_m3 = 500.0\n", ["'density_kg_m3': a part without 'mesh' is a point mass"]),
    ("inertia_kgm2 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 5.0]]\n",
     ["'inertia_kgm2' is not the inertia of a body"]),
    ("inertia_kgm2 = [1.0, 1.0, 1.0, 0.0, nan, 0.0]\n", ["'inertia_kgm2[4]' must be a finite number"]),
    ("shape = { kind = \"box\", min_m = [0.0, 0.0, 0.0], max_m = [0.1, 0.1, 0.1] }\n",
     ["'shape': a part without 'mesh' is a point mass"]),
])
def test_point_mass_part_extra_key_refused(tmp_path, capsys, extra, fragments):
    _expect_refused(_pr1_copy(tmp_path, _POINT_PART + extra), capsys, "part 'crate'", *fragments)


def test_part_without_mesh_or_com_and_meshed_part_with_com_refused(tmp_path, capsys):
    no_com = _POINT_PART.replace("com_m = [-0.15, 0.0, 0.95]\n", "")
    _expect_refused(_pr1_copy(tmp_path, no_com), capsys, "part 'crate'",
                    "missing key 'mesh' (or give 'mass_kg' and 'com_m' for a part without a mesh)")
    meshed = _POINT_PART.replace("body =", "mesh = \"battery.stl\"\nbody =")
    _expect_refused(_pr1_copy(tmp_path, meshed), capsys, "part 'crate'",
                    "'com_m' is for a point-mass part (one without 'mesh')")


def test_missing_mesh_names_the_build_command(tmp_path, monkeypatch):
    toml = _pr1_copy(tmp_path)
    (tmp_path / "battery.stl").unlink()
    monkeypatch.chdir(tmp_path)
    message = _expect_model_error(toml, "battery.stl", "part 'battery'", "mesh file not found")
    assert "`python build_meshes.py`" in message and "'mass_kg' and 'com_m' instead of 'mesh'" in message
    # without a build script beside the description: export it, or a point mass
    (tmp_path / "build_meshes.py").unlink()
    message = _expect_model_error(toml, "mesh file not found")
    assert "build it (export the part as STL)" in message and "'com_m'" in message


def test_payload_robot_analyses_a_log_newton_euler(pr1):
    # The loaded robot's ZMP equals the unloaded robot's plus the payload's d'Alembert
    # force, by hand: a point on the upper body at (x0, 0, z0) rolled by θ sits at
    # r = (x0, −z0 sin θ, z0 cos θ) in the robot frame, which turns at ψ' and whose
    # origin accelerates by (v', ψ' v, 0); its lateral acceleration is
    # a_y = ψ' v + ψ'' x0 − ψ'² r_y + r_y'', vertical a_z = r_z''. With f = m (a + g e_z)
    # the floor's moment about x grows by r_y f_z − r_z f_y, so
    # y_zmp = (y0 F_z0 + r_y f_z − r_z f_y) / (F_z0 + f_z).
    from zmp_analysis.analysis.pipeline import AnalysisOptions, analyze

    log = REPO / "logs" / "turning_default.csv"
    loaded = pr1.with_payload(PAYLOAD_KG, PAYLOAD_COM_M)
    options = AnalysisOptions(solver="newton-euler")
    a = analyze(log, robot=pr1, options=options).timeseries
    b = analyze(log, robot=loaded, options=options).timeseries
    m, (x0, _, z0), g = PAYLOAD_KG, PAYLOAD_COM_M, 9.81
    t, th = a["time_s"].to_numpy(), a["roll_model_rad"].to_numpy()
    thd, thdd = a["roll_rate_rad_s"].to_numpy(), a["roll_acc_rad_s2"].to_numpy()
    v, psid = a["v_m_s"].to_numpy(), a["yaw_rate_rad_s"].to_numpy()
    ry, rz = -z0 * np.sin(th), z0 * np.cos(th)
    a_y = psid * v + np.gradient(psid, t) * x0 - psid**2 * ry - z0 * (np.cos(th) * thdd - np.sin(th) * thd**2)
    a_z = -z0 * (np.sin(th) * thdd + np.cos(th) * thd**2)
    f_y, f_z = m * a_y, m * (a_z + g)
    fz0 = (a["fz_left_N"] + a["fz_right_N"] + a["fz_rear_N"]).to_numpy()
    expected = (a["zmp_y_m"].to_numpy() * fz0 + ry * f_z - rz * f_y) / (fz0 + f_z)
    # ψ'' by finite differences (np.gradient, second order at the 1 ms step) of a
    # filtered signal: measured 9e-9 m off; 1e-7 m is 1/1000 of the payload's
    # smallest effect in the steady turn (0.17 mm)
    assert np.max(np.abs(b["zmp_y_m"].to_numpy() - expected)) < 1e-7
    total_fz = (b["fz_left_N"] + b["fz_right_N"] + b["fz_rear_N"]).to_numpy()
    assert np.allclose(total_fz, fz0 + f_z, rtol=0, atol=1e-9)  # N, rounding of ~450 N sums
    # Direction: the heavier robot with the higher COM swings its ZMP further for the
    # same roll motion; the turn's largest |zmp_y| grows (17.9 -> 19.8 mm measured), and
    # in the steady turn the residual lean moment τ_id grows with M h (0.20 -> 0.30 N m)
    assert np.abs(b["zmp_y_m"]).max() > np.abs(a["zmp_y_m"]).max() + 1e-3
    steady = (t > 5.5) & (t < 8.0)
    assert abs(b["tau_id_Nm"][steady].mean()) > abs(a["tau_id_Nm"][steady].mean())


def test_payload_options_of_the_model_command(capsys):
    from zmp_analysis.cli.app import main

    code = main(["model", "--payload-kg", "5", "--payload-com-m", "-0.15", "0", "0.95", "--json"])
    out, err = capsys.readouterr()
    assert code == 0 and err == ""
    back = json.loads(out)
    assert back["total_mass_kg"] == pytest.approx(46.5, abs=PAYLOAD_TOL)
    assert back["payload"][0]["com_m"] == [-0.15, 0.0, 0.95]
    assert main(["model", "--payload-kg", "5"]) == 2
    assert "--payload-kg needs --payload-com-m" in capsys.readouterr().err
    assert main(["model", "--payload-com-m", "0", "0", "1"]) == 2
    assert main(["model", "--payload-kg", "-5", "--payload-com-m", "0", "0", "1"]) == 2
