"""The robot as URDF: one link per body, the replay model's joints, the meshes beside it.

``zmp-analyze model --urdf DIR`` writes ``DIR/<robot>.urdf`` and one binary
STL per meshed part (``DIR/<part>.stl``, referenced by its bare file name, so
the tools that look up meshes beside the URDF, MuJoCo's importer among them,
find them). :func:`urdf_text` is the document, :func:`write_urdf` the folder.

Links and joints (docs/model.md, bodies), all axes the robot frame's at
nominal stance (θ = 0, strokes 0):

* ``upper`` — the base link, frame at the robot-frame origin (on the floor
  midway between the front contacts);
* ``leg_left`` / ``leg_right`` — prismatic joints in ``upper``, frame at the
  ball screw's lower end (``leg_*_lower_m``), axis ``(0, 0, −1)``: the joint
  value is the stroke, the leg's extension along −z of the body;
* ``wheel_left`` / ``wheel_right`` — continuous joints on the legs, frame at
  the hub, axis ``(0, 1, 0)``: positive rolling forward.

Each link's ``<inertial>`` is its body's mass, COM and inertia about the COM
(:meth:`~zmp_analysis.model.mass.Robot.body_mass`: the parts' meshes and
point masses), numbers written with 17 significant digits so they read back
exactly. Each meshed part is one ``<visual>`` and one ``<collision>`` of its
body's link, its vertices shifted into the link frame. Point-mass parts have
mass but nothing to draw.

What URDF cannot express: the contacts. The replay's front wheels are rolling
discs on the floor (longitudinal and normal constraints, one lateral condition
at the axle midpoint), the rear omnidirectional wheel a normal-only contact
at a body point whose spin is not modelled (it is a mesh of ``upper``), and
the body's roll is the result of the strokes with all three wheels on the
floor (``tan θ = (s_L − s_R)/b``). A URDF tree has no closed loops and no
contacts: it describes the links, their mass and the joints only, and a tool
that loads it poses the base where it is told to. A ``<mujoco>`` element
(ignored by other readers) keeps MuJoCo's importer from fusing the jointless
base, and its mass, into the world body. The robot description gives
no stroke or wheel-rate limits; the prismatic joints' ``<limit>`` (which URDF
requires) is the ball screw's length either way, with effort and velocity 0,
meaning "not given".
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from zmp_analysis.errors import ModelError
from zmp_analysis.model.mass import BODIES, Robot

__all__ = ["link_origins", "urdf_text", "write_urdf"]

_SIDES = ("left", "right")


def _num(x: float) -> str:
    # 17 significant digits: every float64 reads back exactly
    return repr(float(x)) if x != 0 else "0"


def _vec(v) -> str:
    return " ".join(_num(x) for x in np.asarray(v, dtype=float).reshape(-1))


def link_origins(robot: Robot) -> dict[str, np.ndarray]:
    """Each link frame's origin in the robot frame at nominal stance [m]."""
    origins = {"upper": np.zeros(3)}
    for k, side in enumerate(_SIDES):
        origins[f"leg_{side}"] = np.asarray(robot.leg_lower_m[k], dtype=float)
        origins[f"wheel_{side}"] = np.asarray(robot.wheel_hub_m(side), dtype=float)
    return origins


def _inertial(link: ET.Element, mass, origin: np.ndarray) -> None:
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz=_vec(mass.com_m - origin), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=_num(mass.mass_kg))
    i = mass.inertia_com_kgm2
    # URDF's ixy, ixz, iyz are the tensor's off-diagonal entries (products of inertia negated)
    ET.SubElement(inertial, "inertia", ixx=_num(i[0, 0]), ixy=_num(i[0, 1]), ixz=_num(i[0, 2]),
                  iyy=_num(i[1, 1]), iyz=_num(i[1, 2]), izz=_num(i[2, 2]))


def _geometry(parent: ET.Element, tag: str, name: str, filename: str) -> None:
    element = ET.SubElement(parent, tag, name=name if tag == "visual" else f"{name}_{tag}")
    ET.SubElement(element, "origin", xyz="0 0 0", rpy="0 0 0")
    geometry = ET.SubElement(element, "geometry")
    ET.SubElement(geometry, "mesh", filename=filename)


def _meshes(robot: Robot) -> dict[str, tuple[str, str]]:
    """Part name -> (body, mesh file name) of every meshed part."""
    return {p.name: (p.body, f"{p.name}.stl") for p in robot.parts if p.mesh is not None}


def urdf_text(robot: Robot) -> str:
    """The URDF document of ``robot`` (mesh files named ``<part>.stl``, beside it)."""
    origins = link_origins(robot)
    root = ET.Element("robot", name=robot.name)
    root.append(ET.Comment(
        " written by zmp_analysis from its robot description. Not expressed here: the rolling contacts of the "
        "front wheels, the rear omnidirectional wheel's normal-only contact (it is a mesh of the upper body), "
        "and the roll the three contacts impose; stroke limits are not in the description (the prismatic "
        "limits are the screw length, effort and velocity 0 = not given). "))
    # MuJoCo's importer fuses a base with no joint into its world body, mass included: keep it a body
    ET.SubElement(ET.SubElement(root, "mujoco"), "compiler", fusestatic="false", discardvisual="false")
    meshes = _meshes(robot)
    materials = {"upper": "0.24 0.45 0.80 1", "leg": "0.55 0.55 0.59 1", "wheel": "0.18 0.18 0.18 1"}
    for key, rgba in materials.items():
        ET.SubElement(ET.SubElement(root, "material", name=key), "color", rgba=rgba)
    for body in BODIES:
        link = ET.SubElement(root, "link", name=body)
        _inertial(link, robot.body_mass(body), origins[body])
        for part, (owner, filename) in meshes.items():
            if owner == body:
                _geometry(link, "visual", part, filename)
                link[-1].append(ET.Element("material", name=body.split("_")[0]))
                _geometry(link, "collision", part, filename)
    for k, side in enumerate(_SIDES):
        leg, wheel = f"leg_{side}", f"wheel_{side}"
        screw_m = float(np.linalg.norm(robot.leg_upper_m[k] - robot.leg_lower_m[k]))
        joint = ET.SubElement(root, "joint", name=f"{leg}_joint", type="prismatic")
        ET.SubElement(joint, "parent", link="upper")
        ET.SubElement(joint, "child", link=leg)
        ET.SubElement(joint, "origin", xyz=_vec(origins[leg] - origins["upper"]), rpy="0 0 0")
        ET.SubElement(joint, "axis", xyz="0 0 -1")
        ET.SubElement(joint, "limit", lower=_num(-screw_m), upper=_num(screw_m), effort="0", velocity="0")
        joint = ET.SubElement(root, "joint", name=f"{wheel}_joint", type="continuous")
        ET.SubElement(joint, "parent", link=leg)
        ET.SubElement(joint, "child", link=wheel)
        ET.SubElement(joint, "origin", xyz=_vec(origins[wheel] - origins[leg]), rpy="0 0 0")
        ET.SubElement(joint, "axis", xyz="0 1 0")
    ET.indent(root, space="  ")
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def write_urdf(robot: Robot, directory) -> Path:
    """Write ``directory/<robot>.urdf`` and its meshes; returns the URDF's path.

    The directory is written as a whole (a temporary folder swapped in when
    complete): it must not exist, be empty or hold an earlier export of this
    robot (its ``<robot>.urdf``), so nothing else is replaced.

    Raises
    ------
    ModelError
        ``directory`` is a file or a folder holding something else.
    """
    from zmp_analysis.io.files import atomic_dir, write_synced

    directory = Path(directory)
    name = f"{robot.name}.urdf"
    if directory.exists() and (not directory.is_dir() or (any(directory.iterdir())
                                                          and not (directory / name).is_file())):
        raise ModelError(f"--urdf {directory}: exists and is not an empty folder or an earlier export "
                         f"(no {name} in it); give a new folder")
    origins = link_origins(robot)
    directory.parent.mkdir(parents=True, exist_ok=True)
    with atomic_dir(directory) as tmp:
        for part in robot.parts:
            if part.mesh is None:
                continue
            mesh = part.mesh.copy()
            mesh.apply_translation(-origins[part.body])
            write_synced(Path(tmp) / f"{part.name}.stl", mesh.export(file_type="stl"))
        write_synced(Path(tmp) / name, urdf_text(robot))
    return directory / name
