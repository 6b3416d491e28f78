"""Loading a robot: the description file and its meshes -> a :class:`~zmp_analysis.model.Robot`.

:func:`load_robot` reads and checks a ``robot.toml``
(:func:`zmp_analysis.model.description.read_description`), then each part's
mesh: the file is checked as an STL (structure, size, :data:`MAX_MESH_FACES`)
before it is parsed, the mesh must be watertight and enclose a positive volume
within :data:`MAX_EXTENT_M`, and its mass properties follow from the part's
mass or density. Last, the wheels and the ball-screw axes must agree with the
parameters. :func:`bundled_robot_path` finds the bundled PR1 description, the
first prototype of the personal robot "PR" (two driven front wheels, a rear
omnidirectional wheel, a ball-screw posture actuator at each front wheel).
"""

from __future__ import annotations

import importlib.resources
import os
import re
import struct
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from zmp_analysis.errors import ModelError
from zmp_analysis.model.description import (
    DENSITY_RANGE_KG_M3,
    MAX_ASCII_STL_BYTES,
    MAX_EXTENT_M,
    MAX_MASS_KG,
    MAX_MESH_FACES,
    MESH_UNITS_M,
    check_point_mass,
    read_description,
    read_params,
)
from zmp_analysis.model.mass import BODIES, MassProperties, Part, Robot

__all__ = ["BUNDLED_ROBOT_PACKAGE", "bundled_robot_path", "load_robot"]

BUNDLED_ROBOT_PACKAGE = "zmp_analysis.cad_pr1"
"""The package whose data is the bundled robot: ``robot.toml`` and its meshes.

Installed from the repository's ``cad/pr1`` folder (``pyproject.toml`` maps it),
so an editable install reads the folder itself and a wheel carries a copy.
"""

# Wheel meshes must sit at the hub (0, ±b/2, r) with radius r. The meshes are stored
# as float32 (relative resolution 6e-8, i.e. < 1e-7 m at robot scale), so 1e-6 m is
# far above storage rounding and far below any real modelling inconsistency.
_WHEEL_GEOMETRY_TOL_M = 1e-6


def bundled_robot_path() -> Path:
    """Path of the bundled ``robot.toml`` of the PR1 prototype.

    The package data of :data:`BUNDLED_ROBOT_PACKAGE`, found with
    :mod:`importlib.resources`.

    Raises
    ------
    ModelError
        If the package data has no ``robot.toml`` on the file system (an
        install without its data, or one inside a zip archive).
    """
    try:
        resource = importlib.resources.files(BUNDLED_ROBOT_PACKAGE) / "robot.toml"
    except ModuleNotFoundError:
        raise ModelError(f"bundled robot description not found: no package {BUNDLED_ROBOT_PACKAGE}") from None
    path = Path(str(resource))
    if not (resource.is_file() and path.is_file()):
        raise ModelError(f"bundled robot description not found: {BUNDLED_ROBOT_PACKAGE} has no robot.toml at {path}")
    return path


def load_robot(path: str | os.PathLike | None = None) -> Robot:
    """Load a robot description (TOML + meshes) and compute its mass properties.

    The description is checked whole before any mesh is read: every key must be
    known (a misspelt one is refused with the closest known key), every number
    finite and within its sensible range (:data:`MAX_EXTENT_M`,
    :data:`MAX_MASS_KG`, :data:`DENSITY_RANGE_KG_M3`), every ``unit`` the one the
    value is read in. Each mesh file is checked as an STL (structure, size,
    :data:`MAX_MESH_FACES`) before it is parsed. Warnings of the numerical
    libraries are captured, never printed; one during a part's mass properties
    is an error.

    Parameters
    ----------
    path : str or path-like, optional
        The ``robot.toml``; ``None`` loads the bundled PR1 robot
        (:func:`bundled_robot_path`).

    Returns
    -------
    Robot

    Raises
    ------
    ModelError
        TOML unreadable or malformed; a key missing, unknown or of the wrong
        type; a number not finite or out of range; an unknown body; a mesh
        missing, not a valid STL, too large, not watertight, not enclosing a
        positive volume or beyond :data:`MAX_EXTENT_M`; a part density outside
        :data:`DENSITY_RANGE_KG_M3`; wheel meshes that do not match
        ``wheel_radius_m`` / ``track_m``. One line naming the file, the table
        (``params.<name>``, ``part '<name>'``) and the key.
    """
    toml_path = bundled_robot_path() if path is None else Path(path)
    with warnings.catch_warnings():
        # trimesh and numpy warn on degenerate input; the checks below say what is wrong instead
        warnings.simplefilter("ignore")
        return _load_robot(toml_path)


def _load_robot(toml_path: Path) -> Robot:
    doc = read_description(toml_path)
    name = doc.get("name", toml_path.parent.name)
    params = read_params(doc)
    unit = doc.get("mesh_unit", "m")
    parts = [_load_part(raw, toml_path, unit) if "mesh" in raw else _point_mass_part(raw, toml_path)
             for raw in doc["parts"]]
    for body in BODIES:
        if not any(p.body == body for p in parts):
            raise ModelError(f"{toml_path}: body {body!r} has no parts (each of {', '.join(BODIES)} needs at least one)")

    robot = Robot(
        name=name,
        path=toml_path,
        parts=tuple(parts),
        wheel_radius_m=float(params["wheel_radius_m"]["value"]),
        track_m=float(params["track_m"]["value"]),
        rear_contact_x_m=float(params["rear_contact_x_m"]["value"]),
        roll_axis_height_m=float(params["roll_axis_height_m"]["value"]),
        params=params,
    )
    _check_geometry(robot)
    return robot


# -- parts and meshes ----------------------------------------------------------
def _point_mass_part(raw: Mapping[str, Any], toml_path: Path) -> Part:
    """One checked ``[[parts]]`` table without ``mesh``: a point mass."""
    where = f"{toml_path}: part {raw['name']!r}"
    mass, com, inertia = check_point_mass(raw["mass_kg"], raw["com_m"], raw.get("inertia_kgm2"), where)
    return Part(name=raw["name"], body=raw["body"], mesh_file=None, mesh=None,
                mass=MassProperties(mass, com, inertia), source=raw["source"])


def _load_part(raw: Mapping[str, Any], toml_path: Path, mesh_unit: str) -> Part:
    """One checked ``[[parts]]`` table: read its mesh and compute its mass properties."""
    name = raw["name"]
    where = f"{toml_path}: part {name!r}"
    key = "mass_kg" if "mass_kg" in raw else "density_kg_m3"
    value = float(raw[key])
    mesh_file = (toml_path.parent / raw["mesh"]).resolve()
    mesh = _read_mesh(mesh_file, name, mesh_unit, _how_to_build(toml_path, raw))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            mass = MassProperties.from_mesh(mesh, **{key: value})
        except (ModelError, ArithmeticError) as exc:
            raise ModelError(f"{where}: mass properties of {mesh_file.name}: {exc}") from None
    numeric = [w for w in caught if issubclass(w.category, RuntimeWarning)]
    if numeric:
        raise ModelError(f"{where}: mass properties of {mesh_file.name} are not finite: {numeric[0].message}")
    volume_m3 = float(mesh.volume)
    density = mass.mass_kg / volume_m3
    lo, hi = DENSITY_RANGE_KG_M3
    if key == "mass_kg" and not lo <= density <= hi:
        raise ModelError(
            f"{where}: 'mass_kg' = {raw[key]!r} over the meshed volume {volume_m3:.4g} m^3 of {mesh_file.name} "
            f"is a density of {density:.4g} kg/m^3, outside [{lo:g}, {hi:g}] kg/m^3 "
            f"(a mesh in another unit than mesh_unit = {mesh_unit!r}, or a mass not in kg?)"
        )
    if key == "density_kg_m3" and not mass.mass_kg <= MAX_MASS_KG:
        raise ModelError(
            f"{where}: 'density_kg_m3' = {raw[key]!r} times the meshed volume {volume_m3:.4g} m^3 of "
            f"{mesh_file.name} is a mass of {mass.mass_kg:.4g} kg, above {MAX_MASS_KG:g} kg"
        )
    return Part(name=name, body=raw["body"], mesh_file=mesh_file, mesh=mesh, mass=mass, source=raw["source"])


_STL_HEADER_BYTES = 84  # 80 bytes of free text, then the face count as uint32
_STL_RECORD = np.dtype([("normal", "<f4", (3,)), ("vertices", "<f4", (3, 3)), ("attr", "<u2")])


def _check_stl(mesh_file: Path, where: str) -> None:
    """Refuse a file that is not a well-formed STL of at most :data:`MAX_MESH_FACES` faces.

    Done before trimesh sees the file: trimesh takes any file whose size does not
    match a binary header for ASCII and, for bytes that are not UTF-8, reaches for
    an optional text-encoding package, so a truncated binary STL was reported as
    a missing module. The checks read at most the file once.
    """
    if mesh_file.suffix.lower() != ".stl":
        raise ModelError(f"{where}: mesh must be an STL file (.stl), got {mesh_file.name!r}")
    try:
        size = mesh_file.stat().st_size
        with open(mesh_file, "rb") as fh:
            head = fh.read(_STL_HEADER_BYTES)
            declared = struct.unpack_from("<I", head, 80)[0] if len(head) == _STL_HEADER_BYTES else None
            expected = None if declared is None else _STL_HEADER_BYTES + _STL_RECORD.itemsize * declared
            if expected == size:
                if declared == 0:
                    raise ModelError(f"{where}: binary STL with no faces")
                if declared > MAX_MESH_FACES:
                    raise ModelError(
                        f"{where}: mesh has {declared:,} faces, above the limit of {MAX_MESH_FACES:,} "
                        f"faces per mesh (decimate it; mass properties need far fewer)"
                    )
                records = np.fromfile(fh, dtype=_STL_RECORD, count=declared)
                if not np.all(np.isfinite(records["vertices"])):
                    face = int(np.flatnonzero(~np.isfinite(records["vertices"]).all(axis=(1, 2)))[0])
                    raise ModelError(f"{where}: binary STL face {face} has a non-finite vertex coordinate")
                return
            if head.lstrip().startswith(b"solid") and size <= MAX_ASCII_STL_BYTES:
                text = head + fh.read()
            else:
                text = None
    except OSError as exc:
        raise ModelError(f"{where}: cannot read mesh: {exc}") from None

    declares = f"expected {expected} for the {declared:,} faces its header declares" if declared is not None else ""
    if not head.lstrip().startswith(b"solid"):
        if expected is None:
            problem = f"not a valid STL: {size} bytes, shorter than the {_STL_HEADER_BYTES}-byte header of a binary STL"
        else:
            problem = (f"not a valid binary STL: {size} bytes, {declares} "
                       f"({_STL_HEADER_BYTES} + {_STL_RECORD.itemsize} per face; truncated or corrupt?)")
        raise ModelError(f"{where}: {problem}, and not an ASCII STL (it does not start with 'solid')")
    if text is None:
        raise ModelError(
            f"{where}: ASCII STL of {size:,} bytes, above the limit of {MAX_ASCII_STL_BYTES:,} bytes "
            f"(store large meshes as binary STL, at most {MAX_MESH_FACES:,} faces)"
        )
    if not text.isascii():
        offset = re.search(rb"[\x80-\xff]", text).start()
        binary = f" ({size} bytes, {declares})" if declares else f" ({size} bytes)"
        raise ModelError(
            f"{where}: neither a binary STL{binary} nor an ASCII STL (it starts with 'solid' but "
            f"byte 0x{text[offset]:02x} at offset {offset} is not ASCII)"
        )
    facets = text.count(b"endfacet")
    if facets == 0:
        raise ModelError(f"{where}: ASCII STL without a single 'facet ... endfacet'")
    if facets > MAX_MESH_FACES:
        raise ModelError(f"{where}: mesh has {facets:,} faces, above the limit of {MAX_MESH_FACES:,} faces per mesh")


def _how_to_build(toml_path: Path, raw: Mapping[str, Any]) -> str:
    """What a missing mesh error tells to do: the build script beside the TOML, if any."""
    point_mass = "give the part 'mass_kg' and 'com_m' instead of 'mesh' to model it as a point mass"
    script = toml_path.parent / "build_meshes.py"
    if "shape" in raw and script.is_file():
        try:
            shown = script.resolve().relative_to(Path.cwd().resolve()).as_posix()
        except ValueError:
            shown = str(script)
        return f"build it from its 'shape' with `python {shown}`, or {point_mass}"
    return f"build it (export the part as STL), or {point_mass}"


def _read_mesh(mesh_file: Path, part_name: str, mesh_unit: str = "m", how_to_build: str | None = None) -> trimesh.Trimesh:
    where = f"{mesh_file}: part {part_name!r}"
    if not mesh_file.is_file():
        raise ModelError(f"{where}: mesh file not found" + (f" ({how_to_build})" if how_to_build else ""))
    _check_stl(mesh_file, where)
    try:
        mesh = trimesh.load_mesh(mesh_file, process=True)
    except Exception as exc:  # trimesh raises many types for corrupt files
        raise ModelError(f"{where}: cannot read mesh: {type(exc).__name__}: {exc}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ModelError(f"{where}: mesh is empty or unreadable (expected an STL with triangles)")
    scale = MESH_UNITS_M[mesh_unit]
    if scale != 1.0:
        mesh.apply_scale(scale)
    vertices = np.asarray(mesh.vertices)
    if not np.all(np.isfinite(vertices)):
        raise ModelError(f"{where}: mesh has a non-finite vertex coordinate (NaN or inf)")
    reach = float(np.abs(vertices).max())
    if reach > MAX_EXTENT_M:
        raise ModelError(
            f"{where}: mesh reaches {reach:.4g} m from the origin, beyond the {MAX_EXTENT_M:g} m a robot "
            f"description spans (is it in another unit than mesh_unit = {mesh_unit!r}?)"
        )
    if not mesh.is_watertight:
        raise ModelError(f"{where}: mesh is not watertight (open edges or non-manifold edges)")
    if not mesh.is_winding_consistent:
        raise ModelError(f"{where}: mesh face winding is inconsistent")
    if not (mesh.is_volume and mesh.volume > 0.0):
        raise ModelError(f"{where}: mesh does not enclose a positive volume (inverted normals?)")
    return mesh


def _check_geometry(robot: Robot) -> None:
    r = robot.wheel_radius_m
    for side, body in (("left", "wheel_left"), ("right", "wheel_right")):
        for part in (p for p in robot.parts if p.body == body and not p.is_point_mass):
            lo, hi = part.mesh.bounds
            centre = 0.5 * (lo + hi)
            hub = robot.wheel_hub_m(side)
            if (
                abs(centre[1] - hub[1]) > _WHEEL_GEOMETRY_TOL_M
                or abs(centre[2] - hub[2]) > _WHEEL_GEOMETRY_TOL_M
                or abs(0.5 * (hi[2] - lo[2]) - r) > _WHEEL_GEOMETRY_TOL_M
            ):
                raise ModelError(
                    f"{part.mesh_file}: part {part.name!r}: wheel mesh (centre y={centre[1]:.6g} m, "
                    f"z={centre[2]:.6g} m, radius {0.5 * (hi[2] - lo[2]):.6g} m) does not match "
                    f"hub (0, {hub[1]:+.6g}, {r:.6g}) m from track_m/wheel_radius_m"
                )
    # The replay's kinematics (Robot.actuator_strokes_m) need each ball-screw
    # axis parallel to the body z axis in its wheel plane, through the hub.
    for k, (side, sign) in enumerate((("left", 1.0), ("right", -1.0))):
        lower, upper = robot.leg_lower_m[k], robot.leg_upper_m[k]
        y_plane = sign * robot.actuator_axis_y_m
        for key, end in ((f"leg_{side}_lower_m", lower), (f"leg_{side}_upper_m", upper)):
            if abs(end[0]) > _WHEEL_GEOMETRY_TOL_M or abs(end[1] - y_plane) > _WHEEL_GEOMETRY_TOL_M:
                raise ModelError(
                    f"{robot.path}: params.{key}: the ball-screw axis must pass through the hub, at "
                    f"x = 0 and y = {y_plane:+.6g} m (track_m/2), got ({end[0]:.6g}, {end[1]:.6g}) m"
                )
        if not upper[2] > lower[2]:
            raise ModelError(
                f"{robot.path}: params.leg_{side}_upper_m: upper end (z = {upper[2]:.6g} m) must lie "
                f"above the lower end (z = {lower[2]:.6g} m)"
            )

