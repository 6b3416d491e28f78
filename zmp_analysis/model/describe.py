"""The robot described for people: the table ``zmp-analyze model`` prints."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["format_summary"]


def format_summary(summary: Mapping[str, Any]) -> str:
    """Human-readable table of a robot: the composite, the bodies and the parts.

    The text ``zmp-analyze model`` prints (``--json`` prints ``summary`` itself).

    Parameters
    ----------
    summary : mapping
        :meth:`zmp_analysis.model.Robot.summary` of the robot.

    Returns
    -------
    str
        Lines separated by ``\\n``, no trailing newline.
    """
    lines = [f"robot {summary['name']}  ({summary['path']})", ""]
    lines.append(f"{'quantity':<34}{'model':>12}{'paper':>10}{'rel. error':>12}")
    labels = {
        "total_mass_kg": "total mass M [kg]",
        "com_height_m": "COM height h [m]",
        "roll_inertia_kgm2": "roll inertia J [kg m^2]",
    }
    for key, label in labels.items():
        ref = summary["paper"].get(key)
        if ref is None:
            lines.append(f"{label:<34}{summary[key]:>12.4f}{'-':>10}{'-':>12}")
        else:
            lines.append(f"{label:<34}{summary[key]:>12.4f}{ref['paper']:>10.4g}{ref['relative_error']:>+12.2e}")
    lines.append(f"{'COM (x, y, z) [m]':<34}{_fmt_vec(summary['com_m'], 4)}")
    lines.append(f"{'wheel radius r [m]':<34}{summary['wheel_radius_m']:>12.4f}")
    lines.append(f"{'track b [m]':<34}{summary['track_m']:>12.4f}")
    lines.append(f"{'roll axis height [m]':<34}{summary['roll_axis_height_m']:>12.4f}")
    for side, p in summary["contact_points_m"].items():
        lines.append(f"{'contact ' + side + ' [m]':<34}{_fmt_vec(p, 4)}")
    lines += ["", f"{'body':<14}{'mass [kg]':>10}  {'com (x, y, z) [m]':<28}{'J_roll [kg m^2]':>12}"]
    for body, b in summary["bodies"].items():
        lines.append(f"{body:<14}{b['mass_kg']:>10.3f}  {_fmt_vec(b['com_m'], 3):<28}{b['roll_inertia_kgm2']:>12.4f}")
    lines += ["", f"{'part':<18}{'body':<13}{'mass [kg]':>10}  {'com (x, y, z) [m]':<26}{'rho [kg/m^3]':>13}  mesh"]
    for p in summary["parts"]:
        density = "-" if p["density_kg_m3"] is None else f"{p['density_kg_m3']:.1f}"
        mesh = "(point mass)" if p["mesh"] is None else p["mesh"]
        lines.append(
            f"{p['name']:<18}{p['body']:<13}{p['mass_kg']:>10.3f}  {_fmt_vec(p['com_m'], 3):<26}"
            f"{density:>13}  {mesh}"
        )
    return "\n".join(lines)


def _fmt_vec(values: Sequence[float], digits: int) -> str:
    # rounding first and adding 0.0 turns -0.0 (from rounding noise) into 0.0
    parts = [f"{round(float(v), digits) + 0.0:+.{digits}f}" for v in values]
    return "(" + ", ".join(parts) + ")"

