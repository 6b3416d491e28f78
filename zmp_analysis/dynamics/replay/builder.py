"""The items of the exudyn model: bodies, joints, drives, contacts and sensors, added step by step.

Model
-----
The paper's Fig. 17 robot: five rigid bodies (:data:`~zmp_analysis.model.BODIES`),
each with the composite mass properties of its parts (``robot.body_mass``) and an
Euler-parameter node (a Tait–Bryan node has a singularity that a spinning wheel
reaches within a fraction of a turn):

``upper``
    Free 6-DOF body (housing, battery, electronics, rear arm, omni wheel);
    reference point at its centre of mass (COM), body axes parallel to the
    robot frame at nominal stance.
``leg_left``, ``leg_right``
    On prismatic joints (``ObjectJointPrismaticX``, the ball screws) along the
    body z axis through ``robot.leg_lower_m``, in the wheel planes;
    reference point at the COM.
``wheel_left``, ``wheel_right``
    On revolute joints (axis: body y) on the legs at the hubs
    ``robot.wheel_hub_m(side)``; reference point at the hub (the rolling-disc
    joint requires the disc centre), COM offset and inertia about the hub
    passed to exudyn. The wheels tilt with the body (camber).

exudyn's ``ObjectRigidBody`` takes the inertia tensor *about the body
reference point* (not about the COM) together with the COM's offset from that
point; for a wheel the inertia about the hub follows from the parallel-axis
theorem.

Drive and contacts
------------------
* Strokes: ``MarkerBodiesRelativeTranslationCoordinate`` (upper → leg, axis
  −z of the upper body) with an ``ObjectConnectorCoordinate`` whose ``offset``
  is the prescribed stroke (position level; positive extends the leg). The
  body's roll is a result: ``tan θ = (s_L − s_R)/b``.
* Wheels: ``MarkerBodiesRelativeRotationCoordinate`` (leg → wheel, axis y)
  with ``velocityLevel=True``; the offset is the prescribed spin rate.
* Front contacts: ``ObjectJointRollingDisc`` on each wheel with
  ``constrainedAxes=[0, 1, 1]``: no longitudinal slip and the normal contact
  (exudyn writes all three conditions at velocity level, for the disc's
  material point at its contact: ``[lateral, longitudinal, normal]``
  components of its velocity). The wheels are free sideways.
* Lateral: one no-slip condition for the whole axle, at its midpoint. Two
  lateral conditions on the common axle would be redundant (and, while the
  body leans and the track on the floor widens by ``b (1/cos θ − 1)``,
  contradictory); one at a wheel would make that wheel's contact stay put and
  the other wheel take up the whole change, so that a log and its mirror
  image would not give mirror-image results. Instead, a third
  ``ObjectJointRollingDisc`` with ``constrainedAxes=[1, 0, 0]`` has its disc
  fixed on the upper body at the midpoint of the hubs, with the wheels'
  radius and axis. That point stays fixed on the body because the strokes are
  antisymmetric, and the disc's contact is the midpoint of the two wheel
  contacts (for parallel discs of equal radius the contacts are the hubs
  shifted by the same vector), i.e. the robot-frame origin. The condition
  is that the upper body's material point there has no lateral velocity, the
  ``v_lat = 0`` of :mod:`zmp_analysis.dynamics.kinematics`; both wheels then slip
  sideways equally and oppositely. This joint carries the front axle's whole
  lateral floor force, applied to the upper body at the origin (where a
  lateral force has no roll or yaw arm about the origin, as at the contacts).
  Only that sum, ``fy_front_N``, is determined by the rigid-body model; it is
  reported split evenly, ``fy_left_N = fy_right_N = fy_front_N / 2``.
* Rear omni wheel: a joint between the ground (marker 0) and the upper-body
  point ``(x_rear, 0, 0)`` constraining only the global z translation; it
  transmits no tangential force. ``ObjectJointSpherical`` with
  ``constrainedAxes=[0, 0, 1]``.
* One pre-step user function writes the four offsets for each step from the
  trajectory arrays. exudyn calls it with ``t`` = the *end* of the step about
  to be solved, so the sample index is ``round(t / dt)``.

:func:`~zmp_analysis.dynamics.replay.build_model` calls the steps of
:class:`ModelBuilder` in order; the solver and the reasons for its settings:
:class:`~zmp_analysis.dynamics.replay.ReplaySettings`; the outputs:
:mod:`zmp_analysis.dynamics.replay.results`; the start:
:mod:`zmp_analysis.dynamics.replay.drive`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import exudyn as exu
import exudyn.graphics as exu_graphics
from exudyn.itemInterface import (
    LoadMassProportional,
    MarkerBodiesRelativeRotationCoordinate,
    MarkerBodiesRelativeTranslationCoordinate,
    MarkerBodyMass,
    MarkerBodyPosition,
    MarkerBodyRigid,
    MarkerNodeCoordinate,
    NodePointGround,
    NodeRigidBodyEP,
    ObjectConnectorCoordinate,
    ObjectGround,
    ObjectJointPrismaticX,
    ObjectJointRevoluteZ,
    ObjectJointRollingDisc,
    ObjectJointSpherical,
    ObjectRigidBody,
    SensorBody,
    SensorObject,
)

from zmp_analysis.dynamics.replay.drive import BodyStart
from zmp_analysis.dynamics.replay.rotations import SCREW_FRAME, euler_parameters, euler_parameters_rate, inertia6, rot_x
from zmp_analysis.errors import ModelError
from zmp_analysis.model import BODIES, GRAVITY_M_S2

__all__ = ["RobotGeometry", "ModelBuilder"]

SIDES = ("left", "right")

_BODY_COLORS = {
    "upper": (0.20, 0.45, 0.80, 1.0),
    "leg_left": (0.55, 0.55, 0.60, 1.0),
    "leg_right": (0.55, 0.55, 0.60, 1.0),
    "wheel_left": (0.15, 0.15, 0.15, 1.0),
    "wheel_right": (0.15, 0.15, 0.15, 1.0),
}


@dataclass(frozen=True)
class RobotGeometry:
    """What the model needs of the robot, checked: r, b, x_rear [m], hubs and screw points [m], mass properties."""

    wheel_radius_m: float
    track_m: float
    rear_contact_x_m: float
    hubs_m: dict
    screw_points_m: dict
    mass: dict

    @classmethod
    def of(cls, robot) -> "RobotGeometry":
        r = float(robot.wheel_radius_m)
        b = float(robot.track_m)
        x_rear = float(robot.rear_contact_x_m)
        if not (r > 0 and b > 0 and x_rear < 0):
            raise ModelError(
                f"replay: robot needs wheel_radius_m > 0, track_m > 0 and rear_contact_x_m < 0, "
                f"got {r!r}, {b!r}, {x_rear!r}"
            )
        hubs = {side: np.asarray(robot.wheel_hub_m(side), float) for side in SIDES}
        screw_points = {side: np.asarray(robot.leg_lower_m[k], float) for k, side in enumerate(SIDES)}
        mass = {body: robot.body_mass(body) for body in BODIES}
        return cls(r, b, x_rear, hubs, screw_points, mass)

    def reference_points(self) -> dict:
        """Each body's reference point at nominal stance [m]: the COM, a wheel's hub."""
        refs = {body: np.asarray(self.mass[body].com_m, float) for body in ("upper", "leg_left", "leg_right")}
        refs.update({f"wheel_{side}": self.hubs_m[side] for side in SIDES})
        return refs


class ModelBuilder:
    """Adds the model's items to ``mbs`` in a fixed order; keeps the indices the later steps need."""

    def __init__(self, mbs):
        self.mbs = mbs
        self.ground = mbs.AddObject(ObjectGround())
        self.m_ground = mbs.AddMarker(MarkerBodyRigid(bodyNumber=self.ground, localPosition=[0.0, 0.0, 0.0]))
        ground_node = mbs.AddNode(NodePointGround())
        self.m_ground_coord = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=ground_node, coordinate=0))
        self.bodies: dict = {}
        self.ref_points: dict = {}
        self.drives: dict = {}
        self.joints: dict = {}
        self.contacts: dict = {}

    def local(self, body: str, point_body) -> list:
        """Body-local coordinates of a nominal-stance point (legs and wheels start displaced)."""
        return list(np.asarray(point_body, float) - self.ref_points[body])

    def rigid_marker(self, body: str, point_body, rotation=None) -> int:
        """A rigid marker on ``body`` at a nominal-stance point, optionally rotated in the body."""
        if rotation is None:
            return self.mbs.AddMarker(MarkerBodyRigid(bodyNumber=self.bodies[body], localPosition=self.local(body, point_body)))
        local_ht = exu.HT(rotation=rotation, translation=self.local(body, point_body))
        return self.mbs.AddMarker(MarkerBodyRigid(bodyNumber=self.bodies[body], localHT=local_ht))

    def add_body(self, name: str, mp, start: BodyStart, parts=(), gravity_m_s2: float = GRAVITY_M_S2) -> None:
        """Node, rigid body (mass properties about its reference point, part meshes) and its weight."""
        ref = start.reference_m
        ep = euler_parameters(start.R_WB)
        ep_t = euler_parameters_rate(ep, start.w_WB_rad_s)
        node = self.mbs.AddNode(
            NodeRigidBodyEP(
                referenceCoordinates=[*start.p_WB_m, *ep],
                initialCoordinates=[0.0] * 7,
                initialVelocities=[*start.v_WB_m_s, *ep_t],
            )
        )
        com_local = np.asarray(mp.com_m, float) - ref
        if float(np.linalg.norm(com_local)) < 1e-12:
            com_local = np.zeros(3)
            inertia = np.asarray(mp.inertia_com_kgm2, float)
        else:
            inertia = mp.inertia_about(ref)
        graphics_list = []
        for part in parts:
            if part.mesh is None:  # a point mass has no shape to draw
                continue
            vertices = np.asarray(part.mesh.vertices, float) - ref
            faces = np.asarray(part.mesh.faces, int)
            graphics_list.append(exu_graphics.FromPointsAndTrigs(vertices, faces, color=list(_BODY_COLORS[name])))
        obj = self.mbs.AddObject(
            ObjectRigidBody(
                name=name,
                mass=float(mp.mass_kg),
                inertia=inertia6(inertia),
                centerOfMass=list(com_local),
                nodeNumber=node,
                visualization={"show": True, "graphicsDataUserFunction": 0, "graphicsData": graphics_list},
            )
        )
        m_mass = self.mbs.AddMarker(MarkerBodyMass(bodyNumber=obj))
        self.mbs.AddLoad(LoadMassProportional(markerNumber=m_mass, loadVector=[0.0, 0.0, -float(gravity_m_s2)]))
        self.bodies[name] = obj
        self.ref_points[name] = ref

    def add_screw(self, side: str, point, stroke0: float) -> None:
        """Ball screw: a prismatic joint along the body z axis, the stroke prescribed at position level.

        The leg starts displaced by the first stroke, so its marker sits at
        the nominal point shifted with it.
        """
        mbs, leg = self.mbs, f"leg_{side}"
        x_to_z = SCREW_FRAME  # the prismatic joint slides along its marker-0 x axis
        self.joints[side] = mbs.AddObject(
            ObjectJointPrismaticX(
                name=f"screw_{side}",
                markerNumbers=[self.rigid_marker("upper", point, x_to_z), self.rigid_marker(leg, point, x_to_z)],
            )
        )
        m_stroke = mbs.AddMarker(
            MarkerBodiesRelativeTranslationCoordinate(
                bodyNumbers=[self.bodies["upper"], self.bodies[leg]],
                localPosition0=self.local("upper", point),
                localPosition1=self.local(leg, point),
                axis0=[0.0, 0.0, -1.0],
            )
        )
        self.drives[f"stroke_{side}"] = mbs.AddObject(
            ObjectConnectorCoordinate(
                name=f"stroke_{side}_drive", markerNumbers=[self.m_ground_coord, m_stroke], offset=stroke0
            )
        )

    def add_wheel(self, side: str, hub, spin0: float, wheel_radius_m: float) -> None:
        """Revolute joint on the leg, the spin rate prescribed at velocity level, and the wheel's floor contact.

        The contact rolls without longitudinal slip and keeps the normal
        contact; the lateral condition is the axle's (:meth:`add_axle_lateral`).
        """
        mbs, leg, wheel = self.mbs, f"leg_{side}", f"wheel_{side}"
        z_to_y = rot_x(-0.5 * math.pi)  # the revolute joint turns about its z axis
        mbs.AddObject(
            ObjectJointRevoluteZ(
                name=f"{wheel}_joint",
                markerNumbers=[self.rigid_marker(leg, hub, z_to_y), self.rigid_marker(wheel, hub, z_to_y)],
            )
        )
        m_spin = mbs.AddMarker(
            MarkerBodiesRelativeRotationCoordinate(bodyNumbers=[self.bodies[leg], self.bodies[wheel]], axis0=[0.0, 1.0, 0.0])
        )
        self.drives[wheel] = mbs.AddObject(
            ObjectConnectorCoordinate(
                name=f"{wheel}_drive", markerNumbers=[self.m_ground_coord, m_spin], offset=spin0, velocityLevel=True
            )
        )
        self.contacts[side] = mbs.AddObject(
            ObjectJointRollingDisc(
                name=f"contact_{side}",
                markerNumbers=[self.m_ground, self.rigid_marker(wheel, hub)],
                constrainedAxes=[0, 1, 1],
                discRadius=wheel_radius_m,
                discAxis=[0.0, 1.0, 0.0],
                planeNormal=[0.0, 0.0, 1.0],
            )
        )

    def add_axle_lateral(self, hub_mid, wheel_radius_m: float) -> None:
        """No lateral slip at the axle midpoint.

        A disc of the wheels' radius and axis fixed on the upper body at the
        midpoint of the hubs (fixed on the body, as the strokes are
        antisymmetric) touches the floor at the midpoint of the two wheel
        contacts, the robot-frame origin; the joint constrains only the
        lateral velocity of the body's material point there.
        """
        self.contacts["axle"] = self.mbs.AddObject(
            ObjectJointRollingDisc(
                name="contact_axle_lateral",
                markerNumbers=[self.m_ground, self.rigid_marker("upper", hub_mid)],
                constrainedAxes=[1, 0, 0],
                discRadius=wheel_radius_m,
                discAxis=[0.0, 1.0, 0.0],
                planeNormal=[0.0, 0.0, 1.0],
            )
        )

    def add_rear(self, rear_point) -> None:
        """The omni wheel: only the global z translation of the upper-body point ``rear_point``.

        A spherical joint with one constrained axis on position markers. It
        constrains the same as ObjectJointGeneric with constrainedAxes
        [0,0,1,0,0,0] (identical forces) but its residual is cheaper (no
        orientation terms).
        """
        mbs = self.mbs
        self.contacts["rear"] = mbs.AddObject(
            ObjectJointSpherical(
                name="contact_rear",
                markerNumbers=[
                    mbs.AddMarker(MarkerBodyPosition(bodyNumber=self.ground, localPosition=[0.0, 0.0, 0.0])),
                    mbs.AddMarker(
                        MarkerBodyPosition(bodyNumber=self.bodies["upper"], localPosition=self.local("upper", rear_point))
                    ),
                ],
                constrainedAxes=[0, 0, 1],
            )
        )

    def add_sensors(self, rear_point, diagnostics: bool) -> dict:
        """Sensors stored in memory at every step, by name (see :mod:`~zmp_analysis.dynamics.replay.results`)."""
        mbs, ovt = self.mbs, exu.OutputVariableType

        def object_sensor(obj, kind):
            return mbs.AddSensor(SensorObject(objectNumber=obj, outputVariableType=kind, storeInternal=True, writeToFile=False))

        def body_sensor(body, point_body, kind):
            return mbs.AddSensor(
                SensorBody(
                    bodyNumber=self.bodies[body],
                    localPosition=self.local(body, point_body),
                    outputVariableType=kind,
                    storeInternal=True,
                    writeToFile=False,
                )
            )

        sensors = {
            "force_rear": object_sensor(self.contacts["rear"], ovt.Force),
            "contact_rear": body_sensor("upper", rear_point, ovt.Position),
            "upper_rotation": body_sensor("upper", self.ref_points["upper"], ovt.RotationMatrix),
            "force_axle": object_sensor(self.contacts["axle"], ovt.ForceLocal),
        }
        for side in SIDES:
            sensors[f"force_{side}"] = object_sensor(self.contacts[side], ovt.ForceLocal)
            sensors[f"contact_{side}"] = object_sensor(self.contacts[side], ovt.Position)
            sensors[f"stroke_{side}"] = object_sensor(self.drives[f"stroke_{side}"], ovt.Force)
            sensors[f"screw_{side}"] = object_sensor(self.joints[side], ovt.ForceLocal)
        if diagnostics:
            sensors["upper_angular_velocity"] = body_sensor("upper", self.ref_points["upper"], ovt.AngularVelocity)
            sensors["origin_velocity"] = body_sensor("upper", np.zeros(3), ovt.Velocity)
            sensors["contact_axle"] = object_sensor(self.contacts["axle"], ovt.Position)
        return sensors
