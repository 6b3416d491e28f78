"""The robot description file (``robot.toml``): its format, its limits and its checks.

A description gives the robot's geometric parameters (each a table with
``value``, ``unit`` and ``source``) and its parts, each a watertight mesh file
(robot frame, nominal stance θ = 0) on one rigid body of the replay model with
a mass or a density, or a point mass (``mass_kg`` at ``com_m``, optional
``inertia_kgm2``, no mesh); the bundled ``cad/pr1/robot.toml`` is the worked example.
Parts may carry the ``shape`` their mesh is built from and the file a
``[calibration]`` table; both are read by ``cad/pr1/build_meshes.py`` and only
checked here.

:func:`read_description` reads a file and checks it whole before any mesh is
read: every key must be known (a misspelt one is refused with the closest known
key), every number finite and within its sensible range, every ``unit`` the one
the value is read in. Each refusal is a one-line :class:`~zmp_analysis.errors.ModelError`
naming the file, the table and the key.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from zmp_analysis.errors import ModelError
from zmp_analysis.model.mass import BODIES

__all__ = [
    "MAX_EXTENT_M",
    "MAX_MASS_KG",
    "DENSITY_RANGE_KG_M3",
    "MAX_MESH_FACES",
    "MAX_ASCII_STL_BYTES",
    "MESH_UNITS_M",
    "read_description",
    "read_params",
    "check_point_mass",
]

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
volume integrals) grows linearly with its faces in time and memory, so the
limit bounds both (what it costs is measured in ``docs/bad_input.md``). Mass
properties need far fewer faces, so a finer CAD export is decimated, not
loaded: the bundled parts have at most 512 faces.
"""

MAX_ASCII_STL_BYTES = 100_000_000
"""Largest ASCII STL file accepted [bytes], checked before the file is read.

ASCII STL parses several times slower than binary and takes more memory per
face; at about 300 bytes per facet this is some 330,000 faces. Larger meshes
are to be stored as binary STL (up to :data:`MAX_MESH_FACES`).
"""

MESH_UNITS_M = {"m": 1.0, "cm": 0.01, "mm": 0.001}
"""The units a description's ``mesh_unit`` may name, with their length in metres."""

_MAX_SECTIONS = MAX_MESH_FACES // 4  # a meshed cylinder has 4 faces per side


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
_PART_KEYS = ("name", "body", "mesh", "mass_kg", "density_kg_m3", "source", "shape", "com_m", "inertia_kgm2")
# an inertia entry: M L^2 of the heaviest part at the largest distance, either sign (products of inertia)
_INERTIA_ENTRY = _Range("kg m^2", -MAX_MASS_KG * MAX_EXTENT_M**2, MAX_MASS_KG * MAX_EXTENT_M**2)
# relative slack of the symmetry and realisability checks of an inertia tensor: far above
# the rounding of values typed with 15 digits, far below any real error
_INERTIA_REL_TOL = 1e-9
_CALIBRATION_KEYS = ("mass_parts", "height_part", "height_range_m")
_SHAPES: dict[str, dict[str, _Range | None]] = {
    # None: not a number (checked by the mesh builder, cad/pr1/build_meshes.py)
    "box": {"kind": None, "min_m": _POINT, "max_m": _POINT},
    "cylinder": {"kind": None, "radius_m": _LENGTH, "length_m": _LENGTH, "center_m": _POINT, "axis": None,
                 "sections": None},
    "shell": {"kind": None, "min_m": _POINT, "max_m": _POINT, "wall_m": _LENGTH,
              "cavity_depth_m": _Range("m", 0.0, MAX_EXTENT_M)},
}


# ---------------------------------------------------------------------------
# Reading
# ---------------------------------------------------------------------------
def read_description(path: str | Path) -> dict[str, Any]:
    """Read a ``robot.toml`` and check it whole (keys, types, ranges), reading no mesh.

    Parameters
    ----------
    path : path-like
        The description file.

    Returns
    -------
    dict
        The TOML document as parsed (numbers not yet converted; see
        :func:`read_params`).

    Raises
    ------
    ModelError
        File missing or unreadable, TOML syntax error, a key missing, unknown
        or of the wrong type, a number not finite or out of range, a ``unit``
        other than the one the value is read in, an unknown body, a duplicate
        part name, a calibration naming no part.
    """
    path = Path(path)
    doc = _read_toml(path)
    _check_document(doc, path)
    return doc


def read_params(doc: Mapping[str, Any]) -> dict[str, dict]:
    """The ``params`` table of a checked description with numbers as floats.

    Parameters
    ----------
    doc : mapping
        A document returned by :func:`read_description`.

    Returns
    -------
    dict of str to dict
        ``{name: {"value": float or [x, y, z], "unit": str, "source": str}}``.
    """
    params: dict[str, dict] = {}
    for key, entry in doc["params"].items():
        value = entry["value"]
        value = [float(v) for v in value] if key in _VECTOR_PARAMS else float(value)
        params[key] = {"value": value, "unit": entry["unit"], "source": entry["source"]}
    return params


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
    if unit not in MESH_UNITS_M:
        raise ModelError(f"{path}: top level: 'mesh_unit' must be one of {sorted(MESH_UNITS_M)}, got {unit!r}")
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
    for key in ("body", "source"):
        if key not in raw:
            raise ModelError(f"{where}: missing key {key!r}")
    for key in ("body", "mesh", "source"):
        if key in raw and not isinstance(raw[key], str):
            raise ModelError(f"{where}: {key!r} must be a string")
    if raw["body"] not in BODIES:
        raise ModelError(f"{where}: unknown body {raw['body']!r} (expected one of {', '.join(BODIES)})")
    if "mesh" not in raw:
        _check_point_mass_part(raw, where)
        return name
    for key in ("com_m", "inertia_kgm2"):
        if key in raw:
            raise ModelError(
                f"{where}: {key!r} is for a point-mass part (one without 'mesh'); a meshed part's "
                f"mass properties come from its mesh"
            )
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


def _check_point_mass_part(raw: Mapping[str, Any], where: str) -> None:
    """A part without ``mesh``: a point mass (``mass_kg``, ``com_m``, optional ``inertia_kgm2``)."""
    if "com_m" not in raw:
        raise ModelError(
            f"{where}: missing key 'mesh' (or give 'mass_kg' and 'com_m' for a part without a mesh)"
        )
    for key, why in (("density_kg_m3", "has no volume: give 'mass_kg'"),
                     ("shape", "has no mesh to build from a 'shape' (give 'mesh' too, or drop 'shape')")):
        if key in raw:
            raise ModelError(f"{where}: {key!r}: a part without 'mesh' is a point mass and {why}")
    if "mass_kg" not in raw:
        raise ModelError(f"{where}: missing key 'mass_kg' (a part without 'mesh' is a point mass)")
    check_point_mass(raw["mass_kg"], raw["com_m"], raw.get("inertia_kgm2"), where)


def check_point_mass(
    mass_kg: Any, com_m: Any, inertia_kgm2: Any = None, where: str = "point mass"
) -> tuple[float, list[float], np.ndarray]:
    """Check a point-mass part: its mass, its position and its inertia about its COM.

    The checks of a ``[[parts]]`` table without ``mesh``, also used by
    :meth:`zmp_analysis.model.Robot.with_payload`.

    Parameters
    ----------
    mass_kg : float
        Mass [kg], > 0 and <= :data:`MAX_MASS_KG`.
    com_m : (3,) float
        Position of its centre of mass, robot frame at nominal stance [m], each
        coordinate within :data:`MAX_EXTENT_M`.
    inertia_kgm2 : (3, 3) or (6,) float, optional
        Inertia about its centre of mass, robot-frame axes [kg m^2]: a
        symmetric 3×3 tensor or the six values ``[Jxx, Jyy, Jzz, Jyz, Jxz,
        Jxy]`` (exudyn's order); its principal moments must be >= 0 and each at
        most the sum of the other two (the inertia of some body). Default zero.
    where : str
        Prefix of the error message (file and part).

    Returns
    -------
    mass_kg : float
    com_m : list of 3 float
    inertia_kgm2 : (3, 3) float

    Raises
    ------
    ModelError
        One line: ``where``, the key and what is wrong.
    """
    mass = _number(mass_kg, where, "mass_kg", _PART_MASS)
    com = _point(list(com_m) if isinstance(com_m, (tuple, np.ndarray)) else com_m, where, "com_m", _POINT)
    if inertia_kgm2 is None:
        return mass, com, np.zeros((3, 3))
    return mass, com, _inertia(inertia_kgm2, where)


def _inertia(value: Any, where: str) -> np.ndarray:
    key = "inertia_kgm2"
    if isinstance(value, np.ndarray):
        value = value.tolist()
    rows = value if isinstance(value, (list, tuple)) else None
    if rows is not None and len(rows) == 3 and all(isinstance(r, (list, tuple)) and len(r) == 3 for r in rows):
        j = np.array([[_number(x, where, f"{key}[{i}][{k}]", _INERTIA_ENTRY) for k, x in enumerate(r)]
                      for i, r in enumerate(rows)])
    elif rows is not None and len(rows) == 6:
        xx, yy, zz, yz, xz, xy = (_number(x, where, f"{key}[{i}]", _INERTIA_ENTRY) for i, x in enumerate(rows))
        j = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    else:
        raise ModelError(
            f"{where}: {key!r} must be a 3x3 table of numbers or 6 numbers [Jxx, Jyy, Jzz, Jyz, Jxz, Jxy] "
            f"[kg m^2], got {value!r}"
        )
    scale = max(float(np.abs(j).max()), np.finfo(float).tiny)
    if float(np.abs(j - j.T).max()) > _INERTIA_REL_TOL * scale:
        raise ModelError(f"{where}: {key!r} must be symmetric, got {value!r}")
    moments = np.linalg.eigvalsh(0.5 * (j + j.T))
    slack = _INERTIA_REL_TOL * scale
    if moments[0] < -slack or moments[2] > moments[0] + moments[1] + slack:
        shown = ", ".join(f"{m:.6g}" for m in moments)
        raise ModelError(
            f"{where}: {key!r} is not the inertia of a body: its principal moments ({shown}) kg m^2 must be "
            f">= 0 and each at most the sum of the other two"
        )
    return j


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

