"""Regenerate the PR1 meshes from the dimensions in robot.toml.

Usage (from the repository root)::

    python cad/pr1/build_meshes.py              # write the STL files next to robot.toml, print the composite
    python cad/pr1/build_meshes.py --out DIR    # write them elsewhere (e.g. to compare)
    python cad/pr1/build_meshes.py --calibrate  # rebuild, solve the calibrated masses/height, print them

Every part of ``robot.toml`` carries a ``shape`` table (box, cylinder or shell,
dimensions in metres, robot frame at nominal stance); this script meshes each
shape with the primitives below and writes it as a byte-for-byte reproducible
binary STL under the part's ``mesh`` name, so that the committed meshes and the
dimensions in the description cannot drift apart.

The primitives are written out here rather than taken from ``trimesh.creation``:
its box and its cylinder's sides split the rectangles along the other diagonal,
and it orders vertices and faces differently, so the bundled STL files would
change; it has no open-top shell.

``--calibrate`` solves the three free parameters named in the ``[calibration]``
table of robot.toml (the masses of two parts and the height of one of them) so
that the composite of all parts reproduces the paper's total mass M, COM height
h and roll inertia J. It prints the solution; edit robot.toml with it and rebuild.
"""

from __future__ import annotations

import argparse
import os
import struct
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent

try:
    from zmp_analysis.errors import ModelError
except ImportError:  # running from a checkout without the package installed
    sys.path.insert(0, str(HERE.parent.parent))
    from zmp_analysis.errors import ModelError
from zmp_analysis.io.files import write_atomic
from zmp_analysis.model import MESH_UNITS_M, MassProperties, load_robot, read_description

DEFAULT_SECTIONS = 128
"""Default number of sides of a meshed cylinder (``mesh_sections`` of robot.toml overrides it).

A regular N-gon inscribed in a circle of radius r has area (N/2) sin(2π/N) r²,
a relative deficit of about (2π/N)²/6, and its second moment per unit area about
the axis is low by the same order; N = 128 gives 4.0e-4. Because part masses are
given (the density follows from the meshed volume), mass is exact and only the
radius of gyration carries this error.
"""


# ---------------------------------------------------------------------------
# Mesh primitives
# ---------------------------------------------------------------------------
def _box_arrays(lo: np.ndarray, hi: np.ndarray, inward: bool = False) -> tuple[np.ndarray, np.ndarray]:
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    vertices = np.array(
        [
            [x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
            [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1],
        ],
        dtype=float,
    )
    faces = np.array(
        [
            [0, 2, 1], [0, 3, 2],  # bottom (-z)
            [4, 5, 6], [4, 6, 7],  # top (+z)
            [0, 1, 5], [0, 5, 4],  # y0 side (-y)
            [2, 3, 7], [2, 7, 6],  # y1 side (+y)
            [1, 2, 6], [1, 6, 5],  # x1 side (+x)
            [3, 0, 4], [3, 4, 7],  # x0 side (-x)
        ],
        dtype=np.int64,
    )
    if inward:
        faces = faces[:, ::-1]
    return vertices, faces


def _limits(min_m: Sequence[float], max_m: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    lo = np.asarray(min_m, dtype=float).reshape(3)
    hi = np.asarray(max_m, dtype=float).reshape(3)
    if not np.all(hi > lo):
        raise ModelError(f"box: max_m {hi.tolist()} must exceed min_m {lo.tolist()} on every axis")
    return lo, hi


def _trimesh(vertices: np.ndarray, faces: np.ndarray) -> trimesh.Trimesh:
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False)


def box_mesh(min_m: Sequence[float], max_m: Sequence[float]) -> trimesh.Trimesh:
    """Closed axis-aligned box, 8 vertices and 12 outward-wound triangles.

    Parameters
    ----------
    min_m, max_m : (3,) float
        Opposite corners [m].
    """
    return _trimesh(*_box_arrays(*_limits(min_m, max_m)))


def cylinder_mesh(
    radius_m: float,
    length_m: float,
    center_m: Sequence[float],
    axis: str = "z",
    sections: int = DEFAULT_SECTIONS,
) -> trimesh.Trimesh:
    """Closed right prism with a regular ``sections``-gon inscribed in the circle.

    Parameters
    ----------
    radius_m : float
        Circumradius r [m]: every rim vertex lies on the true circle.
    length_m : float
        Length along the axis [m].
    center_m : (3,) float
        Centre [m].
    axis : {'x', 'y', 'z'}
        Axis direction.
    sections : int
        Number of sides N (a multiple of 4 puts vertices at the extreme points of
        the circle along both transverse axes, e.g. the contact point of a wheel).

    Notes
    -----
    Area of the section (N/2) sin(2π/N) r²; see :data:`DEFAULT_SECTIONS` for the
    faceting error.
    """
    if axis not in ("x", "y", "z"):
        raise ModelError(f"cylinder: axis must be 'x', 'y' or 'z', got {axis!r}")
    if not (radius_m > 0 and length_m > 0):
        raise ModelError(f"cylinder: radius_m and length_m must be > 0, got {radius_m!r}, {length_m!r}")
    n = int(sections)
    if n < 3:
        raise ModelError(f"cylinder: sections must be >= 3, got {sections!r}")
    angle = 2.0 * np.pi * np.arange(n) / n
    u = radius_m * np.cos(angle)
    v = radius_m * np.sin(angle)
    half = 0.5 * length_m
    # local frame (u, v, w) with w along the axis; ring k at w = -half, ring n+k at +half
    ring = np.concatenate([np.column_stack([u, v, np.full(n, -half)]), np.column_stack([u, v, np.full(n, half)])])
    local = np.vstack([ring, [[0.0, 0.0, -half], [0.0, 0.0, half]]])
    k = np.arange(n)
    k1 = (k + 1) % n
    bottom_c, top_c = 2 * n, 2 * n + 1
    faces = np.vstack(
        [
            np.column_stack([k, k1, n + k1]),
            np.column_stack([k, n + k1, n + k]),
            np.column_stack([np.full(n, bottom_c), k1, k]),
            np.column_stack([np.full(n, top_c), n + k, n + k1]),
        ]
    ).astype(np.int64)
    # cyclic permutations of (u, v, w) keep the orientation (determinant +1)
    order = {"z": (0, 1, 2), "x": (2, 0, 1), "y": (1, 2, 0)}[axis]
    vertices = local[:, order] + np.asarray(center_m, dtype=float).reshape(3)
    return _trimesh(vertices, faces)


def _open_box_arrays(lo: np.ndarray, hi: np.ndarray, wall_m: float, depth_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Box with an open-top rectangular cavity (walls ``wall_m``, ``depth_m`` deep): genus 0."""
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    a0, b0, a1, b1 = x0 + wall_m, y0 + wall_m, x1 - wall_m, y1 - wall_m
    zc = z1 - depth_m
    vertices = np.array(
        [
            [x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],  # 0-3 outer bottom
            [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1],  # 4-7 outer top rim
            [a0, b0, z1], [a1, b0, z1], [a1, b1, z1], [a0, b1, z1],  # 8-11 inner top rim
            [a0, b0, zc], [a1, b0, zc], [a1, b1, zc], [a0, b1, zc],  # 12-15 cavity floor
        ],
        dtype=float,
    )
    faces = np.array(
        [
            [0, 2, 1], [0, 3, 2],  # outer bottom (-z)
            [0, 1, 5], [0, 5, 4],  # outer -y
            [2, 3, 7], [2, 7, 6],  # outer +y
            [1, 2, 6], [1, 6, 5],  # outer +x
            [3, 0, 4], [3, 4, 7],  # outer -x
            # top rim ring between the outer and inner rectangles (+z)
            [4, 5, 9], [4, 9, 8],
            [5, 6, 10], [5, 10, 9],
            [6, 7, 11], [6, 11, 10],
            [7, 4, 8], [7, 8, 11],
            # cavity walls, normals pointing into the cavity
            [8, 9, 13], [8, 13, 12],  # wall at b0, normal +y
            [10, 11, 15], [10, 15, 14],  # wall at b1, normal -y
            [9, 10, 14], [9, 14, 13],  # wall at a1, normal -x
            [11, 8, 12], [11, 12, 15],  # wall at a0, normal +x
            [12, 13, 14], [12, 14, 15],  # cavity floor, normal +z
        ],
        dtype=np.int64,
    )
    return vertices, faces


def shell_mesh(
    min_m: Sequence[float],
    max_m: Sequence[float],
    wall_m: float,
    cavity_depth_m: float = 0.0,
) -> trimesh.Trimesh:
    """Hollow box: walls of thickness ``wall_m``, optionally an open-top cavity.

    With ``cavity_depth_m > 0`` the top ``cavity_depth_m`` of the box is an
    open-top cavity (the baggage space) and below it, separated by a shelf of
    thickness ``wall_m``, is a closed interior compartment. The mesh is two
    closed surfaces — the outer surface (genus 0, outward normals) and the
    compartment (a box with inward normals) — so it is watertight and its volume
    is the material of walls, floor and shelf.

    Parameters
    ----------
    min_m, max_m : (3,) float
        Outer corners [m].
    wall_m : float
        Wall, floor, lid and shelf thickness [m].
    cavity_depth_m : float
        Depth of the open-top cavity below the top face [m]; 0 = closed box.
    """
    lo, hi = _limits(min_m, max_m)
    extent = hi - lo
    if not 0.0 < wall_m < 0.5 * min(extent[0], extent[1]):
        raise ModelError(f"shell: wall_m {wall_m!r} must be > 0 and below half the footprint")
    if not 0.0 <= cavity_depth_m < extent[2] - 3.0 * wall_m:
        raise ModelError(f"shell: cavity_depth_m {cavity_depth_m!r} leaves no room for the compartment")
    if cavity_depth_m > 0.0:
        outer_v, outer_f = _open_box_arrays(lo, hi, wall_m, cavity_depth_m)
        inner_top = hi[2] - cavity_depth_m - wall_m
    else:
        outer_v, outer_f = _box_arrays(lo, hi)
        inner_top = hi[2] - wall_m
    inner_lo = lo + wall_m
    inner_hi = np.array([hi[0] - wall_m, hi[1] - wall_m, inner_top])
    inner_v, inner_f = _box_arrays(inner_lo, inner_hi, inward=True)
    vertices = np.vstack([outer_v, inner_v])
    faces = np.vstack([outer_f, inner_f + len(outer_v)])
    return _trimesh(vertices, faces)


def mesh_from_shape(shape: Mapping[str, Any], sections: int = DEFAULT_SECTIONS) -> trimesh.Trimesh:
    """Mesh described by a ``shape`` table of robot.toml.

    Parameters
    ----------
    shape : mapping
        ``kind = "box"`` with ``min_m``, ``max_m``; ``kind = "cylinder"`` with
        ``radius_m``, ``length_m``, ``center_m``, ``axis`` and optional
        ``sections``; ``kind = "shell"`` with ``min_m``, ``max_m``, ``wall_m`` and
        optional ``cavity_depth_m`` (see :func:`shell_mesh`).
    sections : int
        Default number of cylinder sides.
    """
    kind = shape.get("kind")
    try:
        if kind == "box":
            return box_mesh(shape["min_m"], shape["max_m"])
        if kind == "cylinder":
            return cylinder_mesh(
                float(shape["radius_m"]),
                float(shape["length_m"]),
                shape["center_m"],
                axis=shape.get("axis", "z"),
                sections=int(shape.get("sections", sections)),
            )
        if kind == "shell":
            return shell_mesh(
                shape["min_m"], shape["max_m"], float(shape["wall_m"]), float(shape.get("cavity_depth_m", 0.0))
            )
    except KeyError as exc:
        raise ModelError(f"shape {kind!r}: missing key {exc.args[0]!r}") from None
    except ModelError:
        raise
    except (TypeError, ValueError) as exc:
        raise ModelError(f"shape {kind!r}: bad value: {exc}") from None
    raise ModelError(f"shape: unknown kind {kind!r} (expected 'box', 'cylinder' or 'shell')")



# ---------------------------------------------------------------------------
# The deterministic STL writer and the build
# ---------------------------------------------------------------------------
_STL_HEADER_PREFIX = b"binary STL, metres, robot frame: "


def stl_bytes(mesh: trimesh.Trimesh, label: str = "") -> bytes:
    """Binary STL of a mesh, byte-for-byte reproducible.

    The 80-byte header holds a fixed text and ``label`` (never starting with
    ``solid``, which some readers take for ASCII STL); normals are unit normals of
    the float64 triangles; all values are little-endian float32.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Mesh in metres.
    label : str
        Text appended to the header (ASCII, truncated to fit).
    """
    triangles = np.asarray(mesh.vertices, dtype=float)[np.asarray(mesh.faces)]
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    lengths = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, lengths, out=np.zeros_like(normals), where=lengths > 0)
    header = (_STL_HEADER_PREFIX + label.encode("ascii", "replace"))[:80].ljust(80, b" ")
    record = np.dtype([("normal", "<f4", (3,)), ("vertices", "<f4", (3, 3)), ("attr", "<u2")])
    data = np.zeros(len(triangles), dtype=record)
    data["normal"] = normals
    data["vertices"] = triangles
    return header + struct.pack("<I", len(triangles)) + data.tobytes()


def write_stl(mesh: trimesh.Trimesh, path: str | os.PathLike, label: str = "") -> Path:
    """Write :func:`stl_bytes` atomically (temporary file in the same directory, then rename)."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    return write_atomic(target, stl_bytes(mesh, label))



def build_meshes(
    toml_path: str | os.PathLike | None = None,
    out_dir: str | os.PathLike | None = None,
) -> list[Path]:
    """Build every part's STL mesh from the ``shape`` tables of a robot.toml.

    Parameters
    ----------
    toml_path : path-like, optional
        The robot description; ``None`` = the ``robot.toml`` beside this script.
    out_dir : path-like, optional
        Where to write the meshes (under their ``mesh`` names); default the
        TOML's directory.

    Returns
    -------
    list of pathlib.Path
        The files written, in part order.
    """
    path = HERE / "robot.toml" if toml_path is None else Path(toml_path)
    doc = read_description(path)  # checked whole before any mesh is written
    target = path.parent if out_dir is None else Path(out_dir)
    sections = int(doc.get("mesh_sections", DEFAULT_SECTIONS))
    scale = MESH_UNITS_M[doc.get("mesh_unit", "m")]
    written = []
    for raw in doc["parts"]:
        name = raw["name"]
        if "mesh" not in raw:
            continue  # a point mass (mass_kg at com_m) has no mesh to build
        shape = raw.get("shape")
        if shape is None:
            raise ModelError(f"{path}: part {name!r}: missing key 'shape' (its mesh is built from it)")
        try:
            mesh = mesh_from_shape(shape, sections)
        except ModelError as exc:
            raise ModelError(f"{path}: part {name!r}: {exc}") from None
        if scale != 1.0:
            mesh.apply_scale(1.0 / scale)
        written.append(write_stl(mesh, target / raw["mesh"], label=str(name)))
    return written


# ---------------------------------------------------------------------------
# Calibration and command line
# ---------------------------------------------------------------------------
def _calibrate(toml_path: Path) -> int:
    """Print the calibrated parameters; returns a process exit code."""
    from scipy.optimize import brentq

    cal = read_description(toml_path)["calibration"]
    mass_a, mass_b = cal["mass_parts"]
    moving = cal["height_part"]
    if moving not in (mass_a, mass_b):
        raise SystemExit("calibration.height_part must be one of calibration.mass_parts")
    fixed_name = mass_b if moving == mass_a else mass_a

    build_meshes(toml_path)  # the solve uses the meshes of the current dimensions
    robot = load_robot(toml_path)
    target_m = robot.params["paper_total_mass_kg"]["value"]
    target_h = robot.params["paper_com_height_m"]["value"]
    target_j = robot.params["paper_roll_inertia_kgm2"]["value"]
    axis_point = robot.roll_axis_point_m
    by_name = {p.name: p for p in robot.parts}
    others = [p.mass for p in robot.parts if p.name not in (mass_a, mass_b)]
    rest = sum(others)
    m0 = rest.mass_kg
    s0 = rest.mass_kg * rest.com_m[2]
    j0 = rest.inertia_about(axis_point)[0, 0]

    def per_kg(name: str) -> MassProperties:
        return MassProperties.from_mesh(by_name[name].mesh, mass_kg=1.0)

    unit_fixed = per_kg(fixed_name)
    unit_moving = per_kg(moving)
    z_f = unit_fixed.com_m[2]
    j_f = unit_fixed.inertia_about(axis_point)[0, 0]
    i_m = unit_moving.inertia_com_kgm2[0, 0]
    y_m = unit_moving.com_m[1]
    lo, hi = cal["height_range_m"]

    def masses(z_m: float) -> tuple[float, float]:
        # mass and first-moment balance, linear in the two masses
        a = np.array([[1.0, 1.0], [z_f, z_m]])
        b = np.array([target_m - m0, target_m * target_h - s0])
        m_fixed, m_moving = np.linalg.solve(a, b)
        return m_fixed, m_moving

    def residual(z_m: float) -> float:
        m_fixed, m_moving = masses(z_m)
        j = j0 + m_fixed * j_f + m_moving * (i_m + y_m**2 + (z_m - axis_point[2]) ** 2)
        return j - target_j

    try:
        z_sol = brentq(residual, lo, hi, xtol=1e-9)
    except ValueError:
        print(f"no solution: J residual {residual(lo):+.4f} .. {residual(hi):+.4f} kg m^2 over "
              f"{moving} COM height {lo} .. {hi} m; change the fixed parts", file=sys.stderr)
        return 1
    m_fixed, m_moving = masses(z_sol)
    shape = by_name[moving].mesh.bounds
    half = 0.5 * (shape[1][2] - shape[0][2])
    print(f"{fixed_name}.mass_kg = {m_fixed:.4f}")
    print(f"{moving}.mass_kg = {m_moving:.4f}")
    print(f"{moving} COM z = {z_sol:.5f} m -> shape z from {z_sol - half:.5f} to {z_sol + half:.5f} m")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--toml", type=Path, default=HERE / "robot.toml", help="robot description (default: %(default)s)")
    parser.add_argument("--out", type=Path, default=None, help="output directory (default: next to the TOML)")
    parser.add_argument("--calibrate", action="store_true", help="solve the [calibration] unknowns and print them")
    parser.add_argument("--quiet", action="store_true", help="do not print the composite")
    args = parser.parse_args(argv)
    if args.calibrate:
        return _calibrate(args.toml)
    written = build_meshes(args.toml, args.out)
    if args.quiet:
        return 0
    for path in written:
        print(f"wrote {path}")
    if args.out is None:
        print(load_robot(args.toml).format_summary())
    return 0


if __name__ == "__main__":
    sys.exit(main())
