"""Regenerate the PR1 meshes from the dimensions in robot.toml.

Usage (from the repository root)::

    python cad/pr1/build_meshes.py              # write the STL files next to robot.toml, print the composite
    python cad/pr1/build_meshes.py --out DIR    # write them elsewhere (e.g. to compare)
    python cad/pr1/build_meshes.py --calibrate  # rebuild, solve the calibrated masses/height, print them

Every part of ``robot.toml`` carries a ``shape`` table (box, cylinder or shell,
dimensions in metres, robot frame at nominal stance); this script meshes each
shape with the primitives of :mod:`zmp_analysis.model.robot` and writes it as a
byte-for-byte reproducible binary STL under the part's ``mesh`` name.

``--calibrate`` solves the three free parameters named in the ``[calibration]``
table of robot.toml (the masses of two parts and the height of one of them) so
that the composite of all parts reproduces the paper's total mass M, COM height
h and roll inertia J. It prints the solution; edit robot.toml with it and rebuild.
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path

HERE = Path(__file__).resolve().parent

try:
    from zmp_analysis.model import robot as robot_mod
except ImportError:  # running from a checkout without the package installed
    sys.path.insert(0, str(HERE.parent.parent))
    from zmp_analysis.model import robot as robot_mod


def _calibrate(toml_path: Path) -> int:
    """Print the calibrated parameters; returns a process exit code."""
    import numpy as np
    from scipy.optimize import brentq

    with open(toml_path, "rb") as fh:
        doc = tomllib.load(fh)
    cal = doc["calibration"]
    mass_a, mass_b = cal["mass_parts"]
    moving = cal["height_part"]
    if moving not in (mass_a, mass_b):
        raise SystemExit("calibration.height_part must be one of calibration.mass_parts")
    fixed_name = mass_b if moving == mass_a else mass_a

    robot_mod.build_meshes(toml_path)  # the solve uses the meshes of the current dimensions
    robot = robot_mod.load_robot(toml_path)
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

    def per_kg(name: str) -> robot_mod.MassProperties:
        return robot_mod.MassProperties.from_mesh(by_name[name].mesh, mass_kg=1.0)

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
    written = robot_mod.build_meshes(args.toml, args.out)
    if args.quiet:
        return 0
    for path in written:
        print(f"wrote {path}")
    if args.out is None:
        print(robot_mod.load_robot(args.toml).format_summary())
    return 0


if __name__ == "__main__":
    sys.exit(main())
