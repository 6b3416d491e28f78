"""The robot: parts, mass properties and the robot description file.

- :mod:`~zmp_analysis.model.mass`: :class:`MassProperties`, :class:`Part`,
  :class:`Robot` (mass properties of bodies and the whole, contact and actuator
  geometry), :data:`GRAVITY_M_S2`, :data:`BODIES`;
- :mod:`~zmp_analysis.model.description`: the ``robot.toml`` format, its limits
  and its checks;
- :mod:`~zmp_analysis.model.loading`: :func:`load_robot` (description and meshes
  to a :class:`Robot`), :func:`bundled_robot_path`;
- :mod:`~zmp_analysis.model.describe`: the table ``zmp-analyze model`` prints.

A part is a mesh or a point mass (``mass_kg`` at ``com_m``);
:meth:`Robot.with_payload` adds one to a loaded robot. The meshes of the bundled robot are built from the ``shape`` tables of its
description by ``cad/pr1/build_meshes.py``.
"""

from zmp_analysis.model.mass import BODIES, GRAVITY_M_S2, MassProperties, Part, Robot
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
from zmp_analysis.model.loading import BUNDLED_ROBOT_PACKAGE, bundled_robot_path, load_robot
from zmp_analysis.model.describe import format_summary

__all__ = [
    "GRAVITY_M_S2",
    "BODIES",
    "MassProperties",
    "Part",
    "Robot",
    "MAX_EXTENT_M",
    "MAX_MASS_KG",
    "DENSITY_RANGE_KG_M3",
    "MAX_MESH_FACES",
    "MAX_ASCII_STL_BYTES",
    "MESH_UNITS_M",
    "check_point_mass",
    "read_description",
    "read_params",
    "BUNDLED_ROBOT_PACKAGE",
    "bundled_robot_path",
    "load_robot",
    "format_summary",
]
