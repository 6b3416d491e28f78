"""Robot description: TOML parameters and CAD meshes -> rigid-body mass properties.

The bundled robot is the first prototype of the personal robot "PR" (two driven
front wheels, a rear omnidirectional wheel, a ball-screw posture actuator at each
front wheel). Its description lives in ``cad/pr1/robot.toml``: every geometric
parameter with value, unit and source, and the parts, each a watertight STL mesh
(metres, robot frame, nominal stance θ = 0) assigned to one rigid body of the
replay model and given a mass or a density.

The module also holds the mesh primitives (box, cylinder, open-top shell) and the
deterministic binary STL writer that ``cad/pr1/build_meshes.py`` uses to build the
meshes from the dimensions in the TOML, so that the committed meshes and the
dimensions cannot drift apart.

Conventions: robot frame x forward, y left, z up, origin on the floor
midway between the front wheel contacts. Roll θ is right-handed about +x; θ > 0
tilts the top of the upper body toward −y.
"""

from __future__ import annotations

import difflib
import importlib.resources
import math
import os
import re
import struct
import tomllib
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from zmp_analysis.io.files import write_atomic
from zmp_analysis.errors import ModelError

__all__ = [
    "GRAVITY_M_S2",
    "BODIES",
    "MAX_EXTENT_M",
    "MAX_MASS_KG",
    "DENSITY_RANGE_KG_M3",
    "MAX_MESH_FACES",
    "MAX_ASCII_STL_BYTES",
    "DEFAULT_SECTIONS",
    "MassProperties",
    "Part",
    "Robot",
    "load_robot",
    "bundled_robot_path",
    "box_mesh",
    "cylinder_mesh",
    "shell_mesh",
    "mesh_from_shape",
    "stl_bytes",
    "write_stl",
    "build_meshes",
]

GRAVITY_M_S2 = 9.81
"""Standard gravity used throughout the toolkit [m/s^2]."""

BODIES = ("upper", "leg_left", "leg_right", "wheel_left", "wheel_right")
"""Rigid bodies of the replay model (paper Fig. 17), in model order: the upper
body, the two legs that the ball-screw actuators move along the body z axis, and
the two wheels revolute on the legs."""

DEFAULT_SECTIONS = 128
"""Default number of sides of a meshed cylinder.

A regular N-gon inscribed in a circle of radius r has area (N/2) sin(2π/N) r²,
a relative deficit of about (2π/N)²/6, and its second moment per unit area about
the axis is low by the same order; N = 128 gives 4.0e-4. Because part masses are
given (the density follows from the meshed volume), mass is exact and only the
radius of gyration carries this error.
"""

MAX_EXTENT_M = 10.0
"""Bound on every length and coordinate of a description, parts' meshes included [m].

A wheeled personal robot spans about 1 m; anything beyond 10 m from the origin is
a unit mistake (millimetres in a metre field turn every dimension of 10 mm or more
into 10 m or more) or a corrupt number.
"""

MAX_MASS_KG = 1.0e4
"""Bound on the mass of one part and on the paper's total mass [kg].

Ten tonnes is far above any robot this toolkit models (PR1: 41.5 kg); a larger
value is grams in a kilogram field or a corrupt number, and near the float range
(1e308) the inertia would overflow.
"""

DENSITY_RANGE_KG_M3 = (1.0, 25_000.0)
"""Sensible density of a part, given or derived as mass / meshed volume [kg/m^3].

From lighter than air (1.2 kg/m^3, the loosest lumped envelope of foam and air)
to above osmium (22,590 kg/m^3, the densest element). A derived density outside
it means a mesh in another unit than ``mesh_unit`` says (a factor of 1e9 for
millimetres read as metres) or a mass in the wrong unit.
"""

MAX_MESH_FACES = 1_000_000
"""Most triangles one part's mesh may have.

Checked from the STL header (binary) or by counting facets (ASCII) before the
mesh is parsed. Loading and checking a mesh (vertex merging, watertightness,
volume integrals) grows linearly with its faces in time and memory; at this
limit one mesh loads in seconds within about a gigabyte (measurements in
``docs/bad_input.md``). Mass properties need far fewer faces, so a finer CAD
export is decimated, not loaded: the bundled parts have at most 512 faces.
"""

MAX_ASCII_STL_BYTES = 100_000_000
"""Largest ASCII STL file accepted [bytes], checked before the file is read.

ASCII STL parses several times slower than binary and takes more memory per
face; at about 300 bytes per facet this is some 330,000 faces. Larger meshes
are to be stored as binary STL (up to :data:`MAX_MESH_FACES`).
"""

_MAX_SECTIONS = MAX_MESH_FACES // 4  # a meshed cylinder has 4 faces per side
_MESH_UNITS_M = {"m": 1.0, "cm": 0.01, "mm": 0.001}


@dataclass(frozen=True)
class _Range:
    """A closed or half-open interval of sensible values, with the unit they are in."""

    unit: str
    lo: float
    hi: float
    lo_open: bool = False
    hi_open: bool = False
    vector: bool = False  # a list of 3 numbers (a point), each in the interval
    required: bool = False

    def condition(self) -> str:
        lo = f"> {self.lo:g}" if self.lo_open else f">= {self.lo:g}"
        hi = f"< {self.hi:g}" if self.hi_open else f"<= {self.hi:g}"
        return f"{lo} and {hi} {self.unit}"

    def violated_by(self, x: float) -> str | None:
        """The first bound ``x`` violates, as 'must be ...' text; None when inside."""
        if x < self.lo or (self.lo_open and x == self.lo):
            return f"must be {'>' if self.lo_open else '>='} {self.lo:g}"
        if x > self.hi or (self.hi_open and x == self.hi):
            return f"must be {'<' if self.hi_open else '<='} {self.hi:g} {self.unit}"
        return None


_LENGTH = _Range("m", 0.0, MAX_EXTENT_M, lo_open=True)
_COORDINATE = _Range("m", -MAX_EXTENT_M, MAX_EXTENT_M)
_POINT = _Range("m", -MAX_EXTENT_M, MAX_EXTENT_M, vector=True)
_PARAMS: dict[str, _Range] = {
    "wheel_radius_m": _Range("m", 0.0, MAX_EXTENT_M, lo_open=True, required=True),
    "track_m": _Range("m", 0.0, MAX_EXTENT_M, lo_open=True, required=True),
    # behind the front axle
    "rear_contact_x_m": _Range("m", -MAX_EXTENT_M, 0.0, hi_open=True, required=True),
    # the roll axis lies on or above the floor
    "roll_axis_height_m": _Range("m", 0.0, MAX_EXTENT_M, required=True),
    "leg_left_lower_m": _Range("m", -MAX_EXTENT_M, MAX_EXTENT_M, vector=True, required=True),
    "leg_left_upper_m": _Range("m", -MAX_EXTENT_M, MAX_EXTENT_M, vector=True, required=True),
    "leg_right_lower_m": _Range("m", -MAX_EXTENT_M, MAX_EXTENT_M, vector=True, required=True),
    "leg_right_upper_m": _Range("m", -MAX_EXTENT_M, MAX_EXTENT_M, vector=True, required=True),
    "paper_total_mass_kg": _Range("kg", 0.0, MAX_MASS_KG, lo_open=True),
    "paper_com_height_m": _Range("m", 0.0, MAX_EXTENT_M, lo_open=True),
    # M L^2 of the heaviest robot at the largest distance
    "paper_roll_inertia_kgm2": _Range("kg m^2", 0.0, MAX_MASS_KG * MAX_EXTENT_M**2, lo_open=True),
    "wheel_width_m": _LENGTH,
    "rear_wheel_radius_m": _LENGTH,
    "robot_height_m": _LENGTH,
}
_VECTOR_PARAMS = {key for key, rule in _PARAMS.items() if rule.vector}
_PART_MASS = _Range("kg", 0.0, MAX_MASS_KG, lo_open=True)
_PART_DENSITY = _Range("kg/m^3", *DENSITY_RANGE_KG_M3)
_TOP_KEYS = ("name", "mesh_unit", "mesh_sections", "params", "calibration", "parts")
_PARAM_ENTRY_KEYS = ("value", "unit", "source")
_PART_KEYS = ("name", "body", "mesh", "mass_kg", "density_kg_m3", "source", "shape")
_CALIBRATION_KEYS = ("mass_parts", "height_part", "height_range_m")
_SHAPES: dict[str, dict[str, _Range | None]] = {
    # None: not a number (checked by mesh_from_shape)
    "box": {"kind": None, "min_m": _POINT, "max_m": _POINT},
    "cylinder": {"kind": None, "radius_m": _LENGTH, "length_m": _LENGTH, "center_m": _POINT, "axis": None,
                 "sections": None},
    "shell": {"kind": None, "min_m": _POINT, "max_m": _POINT, "wall_m": _LENGTH,
              "cavity_depth_m": _Range("m", 0.0, MAX_EXTENT_M)},
}
# Wheel meshes must sit at the hub (0, ±b/2, r) with radius r. The meshes are stored
# as float32 (relative resolution 6e-8, i.e. < 1e-7 m at robot scale), so 1e-6 m is
# far above storage rounding and far below any real modelling inconsistency.
_WHEEL_GEOMETRY_TOL_M = 1e-6


# ---------------------------------------------------------------------------
# Mass properties
# ---------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class MassProperties:
    """Mass, centre of mass and inertia of a rigid body in robot-frame axes.

    A value object in the spirit of exudyn's ``RigidBodyInertia``: ``a + b``
    combines two bodies, :meth:`inertia_about` applies the parallel-axis theorem.

    Parameters
    ----------
    mass_kg : float
        Mass [kg], finite and > 0.
    com_m : (3,) float
        Centre of mass in the robot frame [m].
    inertia_com_kgm2 : (3, 3) float
        Inertia tensor about the centre of mass, robot-frame axes [kg m^2];
        symmetric.
    """

    mass_kg: float
    com_m: np.ndarray
    inertia_com_kgm2: np.ndarray

    def __post_init__(self) -> None:
        mass = float(self.mass_kg)
        com = np.array(self.com_m, dtype=float).reshape(-1)
        inertia = np.array(self.inertia_com_kgm2, dtype=float)
        if not (math.isfinite(mass) and mass > 0.0):
            raise ModelError(f"MassProperties: mass_kg must be finite and > 0, got {mass!r}")
        if com.shape != (3,) or not np.all(np.isfinite(com)):
            raise ModelError(f"MassProperties: com_m must be 3 finite numbers, got {self.com_m!r}")
        if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)):
            raise ModelError("MassProperties: inertia_com_kgm2 must be a finite (3, 3) array")
        inertia = 0.5 * (inertia + inertia.T)
        com.setflags(write=False)
        inertia.setflags(write=False)
        object.__setattr__(self, "mass_kg", mass)
        object.__setattr__(self, "com_m", com)
        object.__setattr__(self, "inertia_com_kgm2", inertia)

    @classmethod
    def from_mesh(
        cls,
        mesh: trimesh.Trimesh,
        mass_kg: float | None = None,
        density_kg_m3: float | None = None,
    ) -> MassProperties:
        """Mass properties of a homogeneous watertight mesh.

        Parameters
        ----------
        mesh : trimesh.Trimesh
            Closed mesh in metres, positive volume.
        mass_kg : float, optional
            Mass [kg]; the density is then ``mass_kg / mesh.volume``.
        density_kg_m3 : float, optional
            Density [kg/m^3]; exactly one of ``mass_kg`` and ``density_kg_m3``.

        Returns
        -------
        MassProperties
        """
        if (mass_kg is None) == (density_kg_m3 is None):
            raise ModelError("MassProperties.from_mesh: give exactly one of mass_kg and density_kg_m3")
        volume_m3 = float(mesh.volume)
        if not volume_m3 > 0.0:
            raise ModelError(f"MassProperties.from_mesh: mesh volume must be > 0, got {volume_m3!r}")
        density = float(density_kg_m3) if mass_kg is None else float(mass_kg) / volume_m3
        mesh = mesh.copy()
        mesh.density = density
        return cls(float(mesh.mass), np.asarray(mesh.center_mass), np.asarray(mesh.moment_inertia))

    def inertia_about(self, point_m: Sequence[float] | np.ndarray) -> np.ndarray:
        """Inertia tensor about a point, robot-frame axes (parallel-axis theorem).

        Parameters
        ----------
        point_m : (3,) float
            Reference point [m].

        Returns
        -------
        (3, 3) float
            ``I_com + m (|d|² E − d dᵀ)`` with ``d = com − point`` [kg m^2].
        """
        d = self.com_m - np.asarray(point_m, dtype=float).reshape(3)
        return self.inertia_com_kgm2 + self.mass_kg * (float(d @ d) * np.eye(3) - np.outer(d, d))

    def translated(self, offset_m: Sequence[float] | np.ndarray) -> MassProperties:
        """The same body moved by ``offset_m`` [m] (inertia about the COM unchanged)."""
        return MassProperties(self.mass_kg, self.com_m + np.asarray(offset_m, dtype=float), self.inertia_com_kgm2)

    def rotated(self, rotation: np.ndarray, about_m: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0)) -> MassProperties:
        """The same body rotated by the matrix ``rotation`` (3, 3) about the point ``about_m`` [m]."""
        rot = np.asarray(rotation, dtype=float)
        about = np.asarray(about_m, dtype=float)
        return MassProperties(self.mass_kg, about + rot @ (self.com_m - about), rot @ self.inertia_com_kgm2 @ rot.T)

    def __add__(self, other: MassProperties) -> MassProperties:
        if not isinstance(other, MassProperties):
            return NotImplemented
        mass = self.mass_kg + other.mass_kg
        com = (self.mass_kg * self.com_m + other.mass_kg * other.com_m) / mass
        return MassProperties(mass, com, self.inertia_about(com) + other.inertia_about(com))

    def __radd__(self, other: Any) -> MassProperties:
        # lets sum(iterable_of_mass_properties) start from the integer 0
        if isinstance(other, int) and other == 0:
            return self
        return NotImplemented

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dict: ``mass_kg``, ``com_m`` (list), ``inertia_com_kgm2`` (nested list)."""
        return {
            "mass_kg": self.mass_kg,
            "com_m": self.com_m.tolist(),
            "inertia_com_kgm2": self.inertia_com_kgm2.tolist(),
        }

    def __repr__(self) -> str:
        com = ", ".join(f"{c:.4g}" for c in self.com_m)
        diag = ", ".join(f"{c:.4g}" for c in np.diag(self.inertia_com_kgm2))
        return f"MassProperties(mass_kg={self.mass_kg:.6g}, com_m=[{com}], diag(inertia_com_kgm2)=[{diag}])"


# ---------------------------------------------------------------------------
# Parts and robot
# ---------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Part:
    """One meshed part of the robot, rigidly attached to one body.

    Attributes
    ----------
    name : str
        Unique part name.
    body : str
        Rigid body of the replay model it belongs to, one of :data:`BODIES`.
    mesh_file : pathlib.Path
        The STL file it was read from.
    mesh : trimesh.Trimesh
        The mesh in metres, robot frame, nominal stance (θ = 0).
    mass : MassProperties
        Its mass properties (homogeneous).
    source : str
        Where its dimensions and mass come from ("paper" or "assumed: <reason>").
    """

    name: str
    body: str
    mesh_file: Path
    mesh: trimesh.Trimesh
    mass: MassProperties
    source: str

    def __repr__(self) -> str:
        return f"Part(name={self.name!r}, body={self.body!r}, mesh_file={self.mesh_file.name!r}, mass={self.mass!r})"


@dataclass(frozen=True, eq=False)
class Robot:
    """A robot description loaded from TOML and meshes.

    Attributes
    ----------
    name : str
        Robot name from the TOML.
    path : pathlib.Path
        The TOML file.
    parts : tuple of Part
        All parts, in file order.
    wheel_radius_m : float
        Front wheel radius r [m].
    track_m : float
        Front wheel track b (the paper's tread d) [m].
    rear_contact_x_m : float
        x of the rear omni-wheel contact (x, 0, 0) [m], < 0.
    roll_axis_height_m : float
        Height of the roll axis, a line along x at y = 0 [m].
    params : dict of str to dict
        Every parameter of the TOML: ``{"value": ..., "unit": ..., "source": ...}``.
    """

    name: str
    path: Path
    parts: tuple[Part, ...]
    wheel_radius_m: float
    track_m: float
    rear_contact_x_m: float
    roll_axis_height_m: float
    params: dict[str, dict]

    def __repr__(self) -> str:
        return (
            f"Robot(name={self.name!r}, path={str(self.path)!r}, parts={len(self.parts)}, "
            f"wheel_radius_m={self.wheel_radius_m}, track_m={self.track_m}, "
            f"rear_contact_x_m={self.rear_contact_x_m}, roll_axis_height_m={self.roll_axis_height_m})"
        )

    # -- mass properties ---------------------------------------------------
    def body_mass(self, body: str) -> MassProperties:
        """Composite mass properties of the parts on ``body`` at nominal stance.

        Parameters
        ----------
        body : str
            One of :data:`BODIES`.
        """
        if body not in BODIES:
            raise ModelError(f"{self.path}: unknown body {body!r} (expected one of {', '.join(BODIES)})")
        if body not in self._body_masses:
            raise ModelError(f"{self.path}: body {body!r} has no parts")
        return self._body_masses[body]

    def composite(self) -> MassProperties:
        """Composite mass properties of all parts at nominal stance."""
        return self._composite

    def roll_inertia_of(self, mass: MassProperties) -> float:
        """Moment of inertia of ``mass`` about the roll axis [kg m^2]."""
        return float(mass.inertia_about(self.roll_axis_point_m)[0, 0])

    # The parts are immutable, so their sums are computed once per robot.
    @cached_property
    def _composite(self) -> MassProperties:
        return sum(p.mass for p in self.parts)

    @cached_property
    def _body_masses(self) -> dict[str, MassProperties]:
        grouped: dict[str, list[MassProperties]] = {}
        for p in self.parts:
            grouped.setdefault(p.body, []).append(p.mass)
        return {body: sum(masses) for body, masses in grouped.items()}

    @property
    def roll_axis_point_m(self) -> np.ndarray:
        """(3,) float: the point (0, 0, roll_axis_height_m) on the roll axis [m]."""
        return np.array([0.0, 0.0, self.roll_axis_height_m])

    @property
    def total_mass_kg(self) -> float:
        """Total mass M [kg]."""
        return self.composite().mass_kg

    @property
    def com_height_m(self) -> float:
        """Height of the composite centre of mass above the floor, h [m]."""
        return float(self.composite().com_m[2])

    @property
    def roll_inertia_kgm2(self) -> float:
        """Composite moment of inertia about the roll axis, J [kg m^2]."""
        return self.roll_inertia_of(self.composite())

    # -- geometry ----------------------------------------------------------
    @property
    def contact_points_m(self) -> np.ndarray:
        """(3, 3) float: contact points at nominal stance, rows left, right, rear [m]."""
        half = 0.5 * self.track_m
        return np.array([[0.0, half, 0.0], [0.0, -half, 0.0], [self.rear_contact_x_m, 0.0, 0.0]])

    def wheel_hub_m(self, side: str) -> np.ndarray:
        """(3,) float: hub centre (0, ±b/2, r) of the ``'left'`` or ``'right'`` wheel [m]."""
        sign = _side_sign(side)
        return np.array([0.0, sign * 0.5 * self.track_m, self.wheel_radius_m])

    @property
    def leg_lower_m(self) -> np.ndarray:
        """(2, 3) float: lower leg ends on the wheel carriers, rows left, right [m]."""
        return np.array([self.params["leg_left_lower_m"]["value"], self.params["leg_right_lower_m"]["value"]], float)

    @property
    def leg_upper_m(self) -> np.ndarray:
        """(2, 3) float: upper leg ends on the upper body at θ = 0, rows left, right [m]."""
        return np.array([self.params["leg_left_upper_m"]["value"], self.params["leg_right_upper_m"]["value"]], float)

    @property
    def actuator_axis_y_m(self) -> float:
        """Lateral offset of the ball-screw axes, ±y [m] (they lie in the wheel planes)."""
        return 0.5 * self.track_m

    def actuator_strokes_m(self, roll_rad: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ball-screw strokes that give a roll angle: the robot's inverse kinematics.

        Each front wheel sits on a leg that its ball screw moves along the body z
        axis; the stroke is the leg's extension (toward −z of the body) from the
        nominal stance. The body rests on the three contacts: the front wheel
        contacts, the lowest points of the wheels (which tilt with the body), are
        the body points ``(0, ±d/2, −s)``, and the rear contact is the body point
        ``(x_rear, 0, 0)``. All three on the floor give

        ``tan θ = (s_L − s_R) / d`` and ``tan φ = c cos θ / x_rear``

        for the roll θ and the pitch φ, with ``c = (s_L + s_R)/2`` the common
        stroke. The strokes returned are the antisymmetric pair, which rolls
        the body about the floor line through the front contacts' midpoint
        without pitch or heave.

        Parameters
        ----------
        roll_rad : float or (n,) float
            Roll angle θ of the upper body [rad].

        Returns
        -------
        left_m, right_m : ndarray, shape of ``roll_rad``
            Stroke of the left and right actuator [m], ``±(d/2) tan θ``;
            θ > 0 (top toward −y) extends the left leg.
        """
        half = self.actuator_axis_y_m * np.tan(np.asarray(roll_rad, dtype=float))
        return half, -half

    def roll_from_strokes_rad(self, left_m, right_m) -> np.ndarray:
        """Roll angle θ = atan((s_L − s_R)/d) the strokes give [rad] (forward kinematics)."""
        return np.arctan((np.asarray(left_m, float) - np.asarray(right_m, float)) / self.track_m)

    # -- reporting -----------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        """JSON-ready description for ``zmp-analyze model --json``.

        Returns
        -------
        dict
            ``name``, ``path``, ``total_mass_kg``, ``com_m``, ``com_height_m``,
            ``roll_inertia_kgm2`` (about the roll axis), ``roll_axis_height_m``,
            ``wheel_radius_m``, ``track_m``, ``rear_contact_x_m``,
            ``contact_points_m`` (left, right, rear), ``paper`` (reference values
            with the composite's relative errors, when the TOML gives them),
            ``bodies`` (per-body composites), ``parts`` (name, body, mass_kg,
            com_m, mesh, volume_m3, density_kg_m3, source) and ``params``.
        """
        reproduced = {
            "total_mass_kg": self.total_mass_kg,
            "com_height_m": self.com_height_m,
            "roll_inertia_kgm2": self.roll_inertia_kgm2,
        }
        paper = {}
        for key, value in reproduced.items():
            ref = self.params.get(f"paper_{key}")
            if ref is not None:
                paper[key] = {
                    "paper": float(ref["value"]),
                    "model": value,
                    "relative_error": value / float(ref["value"]) - 1.0,
                }
        bodies = {}
        for body in BODIES:
            bm = self.body_mass(body)
            bodies[body] = bm.as_dict() | {"roll_inertia_kgm2": self.roll_inertia_of(bm)}
        parts = []
        for p in self.parts:
            volume = float(p.mesh.volume)
            parts.append(
                {
                    "name": p.name,
                    "body": p.body,
                    "mass_kg": p.mass.mass_kg,
                    "com_m": p.mass.com_m.tolist(),
                    "mesh": _display_path(p.mesh_file, self.path.parent.resolve()),
                    "volume_m3": volume,
                    "density_kg_m3": p.mass.mass_kg / volume,
                    "source": p.source,
                }
            )
        return {
            "name": self.name,
            "path": str(self.path),
            **reproduced,
            "com_m": self.composite().com_m.tolist(),
            "roll_axis_height_m": self.roll_axis_height_m,
            "wheel_radius_m": self.wheel_radius_m,
            "track_m": self.track_m,
            "rear_contact_x_m": self.rear_contact_x_m,
            "contact_points_m": {
                k: row.tolist() for k, row in zip(("left", "right", "rear"), self.contact_points_m)
            },
            "paper": paper,
            "bodies": bodies,
            "parts": parts,
            "params": {k: dict(v) for k, v in self.params.items()},
        }

    def format_summary(self) -> str:
        """Human-readable table of the composite, the bodies and the parts."""
        s = self.summary()
        lines = [f"robot {s['name']}  ({s['path']})", ""]
        lines.append(f"{'quantity':<34}{'model':>12}{'paper':>10}{'rel. error':>12}")
        labels = {
            "total_mass_kg": "total mass M [kg]",
            "com_height_m": "COM height h [m]",
            "roll_inertia_kgm2": "roll inertia J [kg m^2]",
        }
        for key, label in labels.items():
            ref = s["paper"].get(key)
            if ref is None:
                lines.append(f"{label:<34}{s[key]:>12.4f}{'-':>10}{'-':>12}")
            else:
                lines.append(f"{label:<34}{s[key]:>12.4f}{ref['paper']:>10.4g}{ref['relative_error']:>+12.2e}")
        lines.append(f"{'COM (x, y, z) [m]':<34}{_fmt_vec(s['com_m'], 4)}")
        lines.append(f"{'wheel radius r [m]':<34}{s['wheel_radius_m']:>12.4f}")
        lines.append(f"{'track b [m]':<34}{s['track_m']:>12.4f}")
        lines.append(f"{'roll axis height [m]':<34}{s['roll_axis_height_m']:>12.4f}")
        for side, p in s["contact_points_m"].items():
            lines.append(f"{'contact ' + side + ' [m]':<34}{_fmt_vec(p, 4)}")
        lines += ["", f"{'body':<14}{'mass [kg]':>10}  {'com (x, y, z) [m]':<28}{'J_roll [kg m^2]':>12}"]
        for body, b in s["bodies"].items():
            lines.append(f"{body:<14}{b['mass_kg']:>10.3f}  {_fmt_vec(b['com_m'], 3):<28}{b['roll_inertia_kgm2']:>12.4f}")
        lines += ["", f"{'part':<18}{'body':<13}{'mass [kg]':>10}  {'com (x, y, z) [m]':<26}{'rho [kg/m^3]':>13}  mesh"]
        for p in s["parts"]:
            lines.append(
                f"{p['name']:<18}{p['body']:<13}{p['mass_kg']:>10.3f}  {_fmt_vec(p['com_m'], 3):<26}"
                f"{p['density_kg_m3']:>13.1f}  {p['mesh']}"
            )
        return "\n".join(lines)


def _fmt_vec(values: Sequence[float], digits: int) -> str:
    # rounding first and adding 0.0 turns -0.0 (from rounding noise) into 0.0
    parts = [f"{round(float(v), digits) + 0.0:+.{digits}f}" for v in values]
    return "(" + ", ".join(parts) + ")"


def _side_sign(side: str) -> float:
    if side == "left":
        return 1.0
    if side == "right":
        return -1.0
    raise ValueError(f"side must be 'left' or 'right', got {side!r}")


def _display_path(path: Path, base: Path) -> str:
    try:
        return path.relative_to(base).as_posix()
    except ValueError:
        return str(path)


# ---------------------------------------------------------------------------
# Loading
# ---------------------------------------------------------------------------
def bundled_robot_path() -> Path:
    """Path of the bundled ``robot.toml`` of the PR1 prototype.

    Looks first in the source tree (``<repo>/cad/pr1/robot.toml`` next to the
    package), then in the installed package data ``zmp_analysis/cad_pr1/``.

    Raises
    ------
    ModelError
        If neither exists.
    """
    repo_toml = Path(__file__).resolve().parents[2] / "cad" / "pr1" / "robot.toml"
    if repo_toml.is_file():
        return repo_toml
    candidates = []
    try:
        candidates.append(importlib.resources.files("zmp_analysis.cad_pr1") / "robot.toml")
    except (ModuleNotFoundError, TypeError):
        pass
    candidates.append(importlib.resources.files("zmp_analysis") / "cad_pr1" / "robot.toml")
    for resource in candidates:
        if resource.is_file():
            path = Path(str(resource))
            if path.is_file():
                return path
    raise ModelError(f"bundled robot description not found: neither {repo_toml} nor package data zmp_analysis/cad_pr1/robot.toml")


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
    doc = _read_toml(toml_path)
    _check_document(doc, toml_path)
    name = doc.get("name", toml_path.parent.name)
    params = _read_params(doc, toml_path)
    unit = doc.get("mesh_unit", "m")
    parts = [_load_part(raw, toml_path, unit) for raw in doc["parts"]]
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


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ModelError(f"{path}: robot description not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"{path}: TOML syntax error: {str(exc).splitlines()[0]}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelError(f"{path}: cannot read robot description: {exc}") from None


# -- checks of the TOML document ---------------------------------------------
def _check_keys(table: Mapping[str, Any], known: Sequence[str], where: str) -> None:
    for key in table:
        if key not in known:
            close = difflib.get_close_matches(key, known, n=1)
            hint = f"did you mean {close[0]!r}?" if close else "known keys: " + ", ".join(known)
            raise ModelError(f"{where}: unknown key {key!r} ({hint})")


def _number(value: Any, where: str, key: str, rule: _Range) -> float:
    """``value`` as a float after checking it is a finite number inside ``rule``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ModelError(f"{where}: {key!r} must be a number [{rule.unit}], got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise ModelError(f"{where}: {key!r} must be a finite number [{rule.unit}], got {value!r}")
    violated = rule.violated_by(x)
    if violated:
        raise ModelError(f"{where}: {key!r} {violated}, got {value!r}")
    return x


def _point(value: Any, where: str, key: str, rule: _Range) -> list[float]:
    if not (isinstance(value, list) and len(value) == 3):
        raise ModelError(f"{where}: {key!r} must be 3 numbers [{rule.unit}], got {value!r}")
    return [_number(v, where, f"{key}[{i}]", rule) for i, v in enumerate(value)]


def _string(table: Mapping[str, Any], key: str, where: str) -> str:
    if key not in table:
        raise ModelError(f"{where}: missing key {key!r}")
    value = table[key]
    if not isinstance(value, str) or not value:
        raise ModelError(f"{where}: {key!r} must be a non-empty string, got {value!r}")
    return value


def _check_document(doc: Mapping[str, Any], path: Path) -> None:
    """Keys, types and ranges of a whole robot.toml, before any mesh is read."""
    _check_keys(doc, _TOP_KEYS, f"{path}: top level")
    if "name" in doc:
        _string(doc, "name", f"{path}: top level")
    unit = doc.get("mesh_unit", "m")
    if unit not in _MESH_UNITS_M:
        raise ModelError(f"{path}: top level: 'mesh_unit' must be one of {sorted(_MESH_UNITS_M)}, got {unit!r}")
    if "mesh_sections" in doc:
        _sections(doc["mesh_sections"], f"{path}: top level", "mesh_sections")

    raw = doc.get("params")
    if not isinstance(raw, Mapping):
        raise ModelError(f"{path}: missing key 'params' (a table of {{value, unit, source}} entries)")
    _check_keys(raw, tuple(_PARAMS), f"{path}: params")
    for key, rule in _PARAMS.items():
        if key not in raw:
            if rule.required:
                raise ModelError(f"{path}: missing key 'params.{key}'")
            continue
        where = f"{path}: params.{key}"
        entry = raw[key]
        if not isinstance(entry, Mapping):
            raise ModelError(f"{where}: must be a table {{value, unit, source}}, got {entry!r}")
        _check_keys(entry, _PARAM_ENTRY_KEYS, where)
        for field in _PARAM_ENTRY_KEYS:
            if field not in entry:
                raise ModelError(f"{where}: missing key {field!r}")
        if entry["unit"] != rule.unit:
            raise ModelError(
                f"{where}: 'unit' must be {rule.unit!r} (values are read in SI units), got {entry['unit']!r}"
            )
        _string(entry, "source", where)
        if rule.vector:
            _point(entry["value"], where, "value", rule)
        else:
            _number(entry["value"], where, "value", rule)

    parts = doc.get("parts")
    if not isinstance(parts, list) or not parts:
        raise ModelError(f"{path}: missing key 'parts' (an array of [[parts]] tables)")
    seen: set[str] = set()
    for index, part in enumerate(parts):
        name = _check_part(part, index, path)
        if name in seen:
            raise ModelError(f"{path}: part {name!r}: duplicate part name")
        seen.add(name)

    if "calibration" in doc:
        _check_calibration(doc["calibration"], seen, path)


def _sections(value: Any, where: str, key: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 3 <= value <= _MAX_SECTIONS:
        raise ModelError(f"{where}: {key!r} must be an integer >= 3 and <= {_MAX_SECTIONS}, got {value!r}")
    return value


def _check_part(raw: Any, index: int, path: Path) -> str:
    where = f"{path}: parts[{index}]"
    if not isinstance(raw, Mapping):
        raise ModelError(f"{where}: must be a table")
    if not isinstance(raw.get("name"), str) or not raw["name"]:
        raise ModelError(f"{where}: missing key 'name'")
    name = raw["name"]
    where = f"{path}: part {name!r}"
    _check_keys(raw, _PART_KEYS, where)
    for key in ("body", "mesh", "source"):
        if key not in raw:
            raise ModelError(f"{where}: missing key {key!r}")
        if not isinstance(raw[key], str):
            raise ModelError(f"{where}: {key!r} must be a string")
    if raw["body"] not in BODIES:
        raise ModelError(f"{where}: unknown body {raw['body']!r} (expected one of {', '.join(BODIES)})")
    has_mass, has_density = "mass_kg" in raw, "density_kg_m3" in raw
    if has_mass == has_density:
        raise ModelError(f"{where}: give exactly one of 'mass_kg' and 'density_kg_m3'")
    if has_mass:
        _number(raw["mass_kg"], where, "mass_kg", _PART_MASS)
    else:
        _number(raw["density_kg_m3"], where, "density_kg_m3", _PART_DENSITY)
    if "shape" in raw:
        _check_shape(raw["shape"], f"{where}: shape")
    return name


def _check_shape(shape: Any, where: str) -> None:
    if not isinstance(shape, Mapping):
        raise ModelError(f"{where}: must be a table")
    kind = shape.get("kind")
    if kind not in _SHAPES:
        raise ModelError(f"{where}: 'kind' must be one of {', '.join(map(repr, _SHAPES))}, got {kind!r}")
    fields = _SHAPES[kind]
    _check_keys(shape, tuple(fields), where)
    for key, rule in fields.items():
        if key not in shape or rule is None:
            continue
        if rule.vector:
            _point(shape[key], where, key, rule)
        else:
            _number(shape[key], where, key, rule)
    if "sections" in shape:
        _sections(shape["sections"], where, "sections")


def _check_calibration(cal: Any, part_names: set[str], path: Path) -> None:
    # the [calibration] table is read by cad/pr1/build_meshes.py --calibrate
    where = f"{path}: calibration"
    if not isinstance(cal, Mapping):
        raise ModelError(f"{where}: must be a table")
    _check_keys(cal, _CALIBRATION_KEYS, where)
    mass_parts = cal.get("mass_parts", [])
    if not (isinstance(mass_parts, list) and all(isinstance(n, str) for n in mass_parts)):
        raise ModelError(f"{where}: 'mass_parts' must be a list of part names, got {mass_parts!r}")
    named = [("mass_parts", n) for n in mass_parts]
    if "height_part" in cal:
        named.append(("height_part", cal["height_part"]))
    for key, n in named:
        if n not in part_names:
            raise ModelError(f"{where}: {key!r} names no part of the description: {n!r}")
    if "height_range_m" in cal:
        bounds = cal["height_range_m"]
        if not (isinstance(bounds, list) and len(bounds) == 2):
            raise ModelError(f"{where}: 'height_range_m' must be [low, high] [m], got {bounds!r}")
        lo, hi = (_number(v, where, f"height_range_m[{i}]", _COORDINATE) for i, v in enumerate(bounds))
        if not lo < hi:
            raise ModelError(f"{where}: 'height_range_m' must be [low, high] with low < high, got {bounds!r}")


def _read_params(doc: Mapping[str, Any], path: Path) -> dict[str, dict]:
    """The checked ``params`` table with numbers as floats (:func:`_check_document` first)."""
    params: dict[str, dict] = {}
    for key, entry in doc["params"].items():
        value = entry["value"]
        value = [float(v) for v in value] if key in _VECTOR_PARAMS else float(value)
        params[key] = {"value": value, "unit": entry["unit"], "source": entry["source"]}
    return params


def _mesh_scale(doc: Mapping[str, Any], path: Path) -> float:
    unit = doc.get("mesh_unit", "m")
    if unit not in _MESH_UNITS_M:
        raise ModelError(f"{path}: 'mesh_unit' must be one of {sorted(_MESH_UNITS_M)}, got {unit!r}")
    return _MESH_UNITS_M[unit]


# -- parts and meshes ----------------------------------------------------------
def _load_part(raw: Mapping[str, Any], toml_path: Path, mesh_unit: str) -> Part:
    """One checked ``[[parts]]`` table: read its mesh and compute its mass properties."""
    name = raw["name"]
    where = f"{toml_path}: part {name!r}"
    key = "mass_kg" if "mass_kg" in raw else "density_kg_m3"
    value = float(raw[key])
    mesh_file = (toml_path.parent / raw["mesh"]).resolve()
    mesh = _read_mesh(mesh_file, name, mesh_unit)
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


def _read_mesh(mesh_file: Path, part_name: str, mesh_unit: str = "m") -> trimesh.Trimesh:
    where = f"{mesh_file}: part {part_name!r}"
    if not mesh_file.is_file():
        raise ModelError(f"{where}: mesh file not found")
    _check_stl(mesh_file, where)
    try:
        mesh = trimesh.load_mesh(mesh_file, process=True)
    except Exception as exc:  # trimesh raises many types for corrupt files
        raise ModelError(f"{where}: cannot read mesh: {type(exc).__name__}: {exc}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ModelError(f"{where}: mesh is empty or unreadable (expected an STL with triangles)")
    scale = _MESH_UNITS_M[mesh_unit]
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
        for part in (p for p in robot.parts if p.body == body):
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
    for k, side in enumerate(("left", "right")):
        lower, upper = robot.leg_lower_m[k], robot.leg_upper_m[k]
        y_plane = _side_sign(side) * robot.actuator_axis_y_m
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


# ---------------------------------------------------------------------------
# Mesh primitives and the deterministic STL writer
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
        The robot description; ``None`` = the bundled one.
    out_dir : path-like, optional
        Where to write the meshes (under their ``mesh`` names); default the
        TOML's directory.

    Returns
    -------
    list of pathlib.Path
        The files written, in part order.
    """
    path = bundled_robot_path() if toml_path is None else Path(toml_path)
    doc = _read_toml(path)
    _check_document(doc, path)
    target = path.parent if out_dir is None else Path(out_dir)
    sections = int(doc.get("mesh_sections", DEFAULT_SECTIONS))
    scale = _mesh_scale(doc, path)
    written = []
    for index, raw in enumerate(_iter_parts(doc, path)):
        name = raw.get("name", f"parts[{index}]")
        shape = raw.get("shape")
        if not isinstance(shape, Mapping) or "mesh" not in raw:
            raise ModelError(f"{path}: part {name!r}: missing key 'shape' or 'mesh'")
        try:
            mesh = mesh_from_shape(shape, sections)
        except ModelError as exc:
            raise ModelError(f"{path}: part {name!r}: {exc}") from None
        if scale != 1.0:
            mesh.apply_scale(1.0 / scale)
        written.append(write_stl(mesh, target / raw["mesh"], label=str(name)))
    return written


def _iter_parts(doc: Mapping[str, Any], path: Path) -> Iterable[Mapping[str, Any]]:
    parts = doc.get("parts")
    if not isinstance(parts, list):
        raise ModelError(f"{path}: missing key 'parts'")
    for raw in parts:
        if not isinstance(raw, Mapping):
            raise ModelError(f"{path}: every entry of 'parts' must be a table")
        yield raw
