"""Rigid-body mass properties of the robot: parts, bodies and the whole.

:class:`MassProperties` is the value object (mass, centre of mass, inertia
about it; ``+`` combines two bodies), :class:`Part` one homogeneous meshed part
on one rigid body of the replay model, and :class:`Robot` the loaded
description: its parts, the bodies' and the whole robot's mass properties, the
contact and actuator geometry and the actuators' inverse kinematics.
:func:`zmp_analysis.model.load_robot` builds a :class:`Robot` from a
``robot.toml`` and its meshes.

Conventions: robot frame x forward, y left, z up, origin on the floor
midway between the front wheel contacts. Roll θ is right-handed about +x; θ > 0
tilts the top of the upper body toward −y.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from zmp_analysis.errors import ModelError

__all__ = ["GRAVITY_M_S2", "BODIES", "MassProperties", "Part", "Robot"]

GRAVITY_M_S2 = 9.81
"""Standard gravity used throughout the toolkit [m/s^2]."""

BODIES = ("upper", "leg_left", "leg_right", "wheel_left", "wheel_right")
"""Rigid bodies of the replay model (paper Fig. 17), in model order: the upper
body, the two legs that the ball-screw actuators move along the body z axis, and
the two wheels revolute on the legs."""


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
    """One part of the robot, rigidly attached to one body: a homogeneous mesh or a point mass.

    Attributes
    ----------
    name : str
        Unique part name.
    body : str
        Rigid body of the replay model it belongs to, one of :data:`BODIES`.
    mesh_file : pathlib.Path or None
        The STL file it was read from; None for a point mass.
    mesh : trimesh.Trimesh or None
        The mesh in metres, robot frame, nominal stance (θ = 0); None for a
        point mass.
    mass : MassProperties
        Its mass properties (homogeneous for a mesh; a point mass has the
        inertia it was given about its COM, default zero).
    source : str
        Where its dimensions and mass come from ("paper" or "assumed: <reason>").
    """

    name: str
    body: str
    mesh_file: Path | None
    mesh: trimesh.Trimesh | None
    mass: MassProperties
    source: str

    @property
    def is_point_mass(self) -> bool:
        """True for a part given by its mass, COM and inertia instead of a mesh."""
        return self.mesh is None

    def __repr__(self) -> str:
        mesh = "None" if self.mesh_file is None else repr(self.mesh_file.name)
        return f"Part(name={self.name!r}, body={self.body!r}, mesh_file={mesh}, mass={self.mass!r})"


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
    payload_parts : tuple of str
        Names of the parts added by :meth:`with_payload` (empty for a robot as
        loaded).
    """

    name: str
    path: Path
    parts: tuple[Part, ...]
    wheel_radius_m: float
    track_m: float
    rear_contact_x_m: float
    roll_axis_height_m: float
    params: dict[str, dict]
    payload_parts: tuple[str, ...] = ()

    def __repr__(self) -> str:
        return (
            f"Robot(name={self.name!r}, path={str(self.path)!r}, parts={len(self.parts)}, "
            f"wheel_radius_m={self.wheel_radius_m}, track_m={self.track_m}, "
            f"rear_contact_x_m={self.rear_contact_x_m}, roll_axis_height_m={self.roll_axis_height_m})"
        )

    # -- payload -----------------------------------------------------------
    def with_payload(
        self,
        mass_kg: float,
        com_m: Sequence[float] | np.ndarray,
        inertia_kgm2: Sequence | np.ndarray | None = None,
        body: str = "upper",
        name: str = "payload",
    ) -> Robot:
        """A new robot with a point mass added to one body; this robot is unchanged.

        The same as a ``[[parts]]`` table without ``mesh`` (``mass_kg``,
        ``com_m``, ``inertia_kgm2``) in the description, and checked the same way.

        Parameters
        ----------
        mass_kg : float
            Mass of the payload [kg], > 0.
        com_m : (3,) float
            Its centre of mass, robot frame at nominal stance (θ = 0) [m]; it
            moves with ``body``.
        inertia_kgm2 : (3, 3) or (6,) float, optional
            Its inertia about its centre of mass, robot-frame axes [kg m^2], a
            symmetric tensor or ``[Jxx, Jyy, Jzz, Jyz, Jxz, Jxy]``; default zero
            (a point mass).
        body : str, default "upper"
            The body that carries it, one of :data:`BODIES`.
        name : str, default "payload"
            Part name; ``_2``, ``_3`` ... is appended if the robot has a part of
            that name.

        Returns
        -------
        Robot
            With the part appended, its name in :attr:`payload_parts`, and every
            mass property (bodies, composite M, h, J) computed anew.

        Raises
        ------
        ModelError
            A mass, position or inertia out of range or not finite, an inertia
            that is not a body's, an unknown body.
        """
        from zmp_analysis.model.description import check_point_mass

        where = f"{self.path}: with_payload"
        if body not in BODIES:
            raise ModelError(f"{where}: unknown body {body!r} (expected one of {', '.join(BODIES)})")
        mass, com, inertia = check_point_mass(mass_kg, com_m, inertia_kgm2, where)
        names = {p.name for p in self.parts}
        unique, k = name, 1
        while unique in names:
            k += 1
            unique = f"{name}_{k}"
        part = Part(name=unique, body=body, mesh_file=None, mesh=None,
                    mass=MassProperties(mass, com, inertia), source="payload: added with Robot.with_payload")
        return dataclasses.replace(self, parts=(*self.parts, part), payload_parts=(*self.payload_parts, unique))

    def payload(self) -> list[dict[str, Any]]:
        """The parts added by :meth:`with_payload`, JSON-ready.

        Returns
        -------
        list of dict
            One per payload: ``name``, ``body``, ``mass_kg``, ``com_m``,
            ``inertia_com_kgm2``; empty for a robot as loaded.
        """
        by_name = {p.name: p for p in self.parts}
        return [{"name": n, "body": by_name[n].body, **by_name[n].mass.as_dict()} for n in self.payload_parts]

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
            com_m, mesh, volume_m3, density_kg_m3, source; the last three but
            one None for a point mass), ``payload`` (:meth:`payload`) and
            ``params``.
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
            volume = None if p.mesh is None else float(p.mesh.volume)
            parts.append(
                {
                    "name": p.name,
                    "body": p.body,
                    "mass_kg": p.mass.mass_kg,
                    "com_m": p.mass.com_m.tolist(),
                    "mesh": None if p.mesh_file is None else _display_path(p.mesh_file, self.path.parent.resolve()),
                    "volume_m3": volume,
                    "density_kg_m3": None if volume is None else p.mass.mass_kg / volume,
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
            "payload": self.payload(),
            "params": {k: dict(v) for k, v in self.params.items()},
        }

    def format_summary(self) -> str:
        """Human-readable table of the composite, the bodies and the parts.

        :func:`zmp_analysis.model.describe.format_summary` of :meth:`summary`.
        """
        from zmp_analysis.model.describe import format_summary

        return format_summary(self.summary())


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

