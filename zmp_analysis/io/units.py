"""Canonical log columns, their unit suffixes, and the bounds of a physical log.

Column names carry their unit as a suffix (``roll_rad``, ``wheel_left_rad_s``).
:data:`UNIT_SUFFIXES` lists every accepted suffix: the SI ones and the non-SI
variants (``_deg``, ``_deg_s``, ``_rpm``, ``_mm``, ``_ms``, ...) that are converted to SI
once, on read. :class:`PhysicalLimits` holds the bounds beyond which a
well-formed log cannot record a motion of the robot, each with its reason
(docs/bad_input.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "REQUIRED_COLUMNS",
    "OPTIONAL_COLUMNS",
    "COLUMNS",
    "UnitSuffix",
    "UNIT_SUFFIXES",
    "split_unit_suffix",
    "accepted_names",
    "PhysicalLimits",
    "MAX_ABS_ROLL_RAD",
    "MAX_ABS_WHEEL_RATE_RAD_S",
    "MIN_MEDIAN_TIME_STEP_S",
    "GAP_REFERENCE_CUTOFF_HZ",
    "max_time_step_for",
    "MAX_TIME_STEP_S",
]

REQUIRED_COLUMNS = ("time_s", "roll_rad", "wheel_left_rad_s", "wheel_right_rad_s")
OPTIONAL_COLUMNS = ("roll_rate_rad_s", "actuator_left_m", "actuator_right_m", "tau_Nm")

#: Glossary of the canonical log columns: name -> meaning [unit].
COLUMNS = {
    "time_s": "sample time, strictly increasing, need not be uniform [s]",
    "roll_rad": "roll angle of the upper body about +x (IMU); > 0 tilts the top toward -y [rad]",
    "wheel_left_rad_s": "left driven wheel spin rate, > 0 rolling forward [rad/s]",
    "wheel_right_rad_s": "right driven wheel spin rate, > 0 rolling forward [rad/s]",
    "roll_rate_rad_s": "gyro roll rate [rad/s]",
    "actuator_left_m": "left ball-screw stroke from the nominal stance [m]",
    "actuator_right_m": "right ball-screw stroke from the nominal stance [m]",
    "tau_Nm": "posture control input as a roll moment [N m]",
}


@dataclass(frozen=True)
class UnitSuffix:
    """One accepted column-name unit suffix and its conversion to SI.

    The SI value is ``value * multiplier / divisor``; each operation is applied
    only when its factor differs from one, so a decimal prefix (``divisor=1000``)
    costs one correctly rounded division.

    Parameters
    ----------
    suffix : str
        Suffix as it appears in a file, including the leading underscore (``"_deg_s"``).
    si_suffix : str
        Canonical SI suffix the column is renamed to (``"_rad_s"``).
    quantity : str
        What the unit measures, for messages and documentation.
    multiplier, divisor : float
        Conversion factors to SI (both 1 for an SI suffix).
    """

    suffix: str
    si_suffix: str
    quantity: str
    multiplier: float = 1.0
    divisor: float = 1.0

    @property
    def is_si(self) -> bool:
        """True if values with this suffix are already in SI units."""
        return self.suffix == self.si_suffix

    def to_si(self, values: np.ndarray) -> np.ndarray:
        """Convert values in this unit to SI.

        Parameters
        ----------
        values : (n,) float ndarray
            Values in the unit of :attr:`suffix`.

        Returns
        -------
        (n,) float ndarray
            Values in the unit of :attr:`si_suffix` (the input itself if SI).
        """
        if self.multiplier != 1.0:
            values = values * self.multiplier
        if self.divisor != 1.0:
            values = values / self.divisor
        return values


def _table(*entries: UnitSuffix) -> dict[str, UnitSuffix]:
    return {entry.suffix: entry for entry in entries}


_DEG = math.pi / 180.0
_RPM = 2.0 * math.pi / 60.0  # one revolution per minute [rad/s]

#: Every accepted unit suffix (SI ones and the convertible variants), by suffix.
UNIT_SUFFIXES: dict[str, UnitSuffix] = _table(
    UnitSuffix("_s", "_s", "time"),
    UnitSuffix("_rad", "_rad", "angle"),
    UnitSuffix("_rad_s", "_rad_s", "angular rate"),
    UnitSuffix("_rad_s2", "_rad_s2", "angular acceleration"),
    UnitSuffix("_m", "_m", "length"),
    UnitSuffix("_m_s", "_m_s", "speed"),
    UnitSuffix("_m_s2", "_m_s2", "acceleration"),
    UnitSuffix("_N", "_N", "force"),
    UnitSuffix("_Nm", "_Nm", "moment"),
    UnitSuffix("_kg", "_kg", "mass"),
    UnitSuffix("_kgm2", "_kgm2", "moment of inertia"),
    UnitSuffix("_1", "_1", "dimensionless"),
    UnitSuffix("_V", "_V", "voltage"),
    UnitSuffix("_A", "_A", "current"),
    UnitSuffix("_ms", "_s", "time", divisor=1000.0),
    UnitSuffix("_deg", "_rad", "angle", multiplier=_DEG),
    UnitSuffix("_deg_s", "_rad_s", "angular rate", multiplier=_DEG),
    UnitSuffix("_deg_s2", "_rad_s2", "angular acceleration", multiplier=_DEG),
    UnitSuffix("_rpm", "_rad_s", "angular rate", multiplier=_RPM),
    UnitSuffix("_mm", "_m", "length", divisor=1000.0),
    UnitSuffix("_mm_s", "_m_s", "speed", divisor=1000.0),
    UnitSuffix("_mm_s2", "_m_s2", "acceleration", divisor=1000.0),
)

#: Largest roll angle magnitude a log may hold [rad]. The roll axis lies on the
#: floor (docs/model.md, frames and signs), so beyond ±90° the upper body would be inside the floor: that
#: is no motion the robot can make but a wrong unit (degrees in a ``_rad`` column)
#: or a corrupt column. A roll below this bound but past tip-over is a well-formed
#: record of a fall: it is analysed, and the report flags lift-off and lost margin.
MAX_ABS_ROLL_RAD = math.pi / 2

#: Largest spin rate magnitude of a driven wheel a log may hold [rad/s]. 1000 rad/s
#: is 9,550 rpm, the no-load speed of a small DC drive motor before its reduction
#: gear (the wheel turns slower than the motor), and a rim speed of 100 m/s on the
#: PR1's 0.1 m wheels, whose turning scenario runs at 10 rad/s. A larger value is a
#: column in another unit (rpm, deg/s, encoder counts per second) or corrupt.
MAX_ABS_WHEEL_RATE_RAD_S = 1000.0

#: Shortest median time step a log may have [s], i.e. a 100 kHz log. The IMU and
#: the wheel encoders of a mobile robot are logged at up to a few kHz; a median
#: step of microseconds means the time column is in another unit than its suffix
#: says (seconds in a ``time_ms`` column make a 1 kHz log a 1 MHz one).
MIN_MEDIAN_TIME_STEP_S = 1e-5


#: The low-pass cutoff the default longest step is derived from [Hz]. It is
#: defined here, in the lowest layer, and the kinematics take their default
#: cutoff from it (``zmp_analysis.dynamics.kinematics.DEFAULT_CUTOFF_HZ``).
GAP_REFERENCE_CUTOFF_HZ = 5.0


def max_time_step_for(cutoff_hz: float) -> float:
    """Longest step between two samples the replay may interpolate across [s].

    Half the period of the low-pass cutoff ``cutoff_hz`` [Hz]: within a longer
    step a whole half-wave of the motion the analysis resolves can hide, so
    interpolated reaction forces across it would be invented, not measured. A
    uniformly sampled log whose rate is above twice the cutoff (which the
    filter needs anyway) never has such a step; a gap in a log does.
    """
    return 0.5 / float(cutoff_hz)


#: Longest step between two samples for the default cutoff [s]
#: (:func:`max_time_step_for` of :data:`GAP_REFERENCE_CUTOFF_HZ`). The CLI and
#: ``analyze`` use the step of the cutoff they are given.
MAX_TIME_STEP_S = max_time_step_for(GAP_REFERENCE_CUTOFF_HZ)


@dataclass(frozen=True)
class PhysicalLimits:
    """Bounds beyond which a well-formed log cannot record the robot's motion.

    :func:`read_log` and :meth:`LogData.from_frame` check them when given an
    instance (``limits=PhysicalLimits()``); the file format itself does not bound
    values, so a plain read accepts any finite number.

    Attributes
    ----------
    max_abs_roll_rad : float
        Largest |roll_rad| [rad] (:data:`MAX_ABS_ROLL_RAD`).
    max_abs_wheel_rate_rad_s : float
        Largest |wheel_left_rad_s|, |wheel_right_rad_s| [rad/s]
        (:data:`MAX_ABS_WHEEL_RATE_RAD_S`).
    min_median_time_step_s : float
        Shortest median step of ``time_s`` [s] (:data:`MIN_MEDIAN_TIME_STEP_S`).
    max_time_step_s : float
        Longest single step of ``time_s`` [s] (:data:`MAX_TIME_STEP_S`).
    """

    max_abs_roll_rad: float = MAX_ABS_ROLL_RAD
    max_abs_wheel_rate_rad_s: float = MAX_ABS_WHEEL_RATE_RAD_S
    min_median_time_step_s: float = MIN_MEDIAN_TIME_STEP_S
    max_time_step_s: float = MAX_TIME_STEP_S

    def __post_init__(self) -> None:
        for name in ("max_abs_roll_rad", "max_abs_wheel_rate_rad_s", "min_median_time_step_s",
                     "max_time_step_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
                raise ValueError(f"PhysicalLimits.{name} must be a number > 0, got {value!r}")


# Longest first, so "_rad_s" wins over "_s" and "_deg_s" over "_s".
_SUFFIXES_LONGEST_FIRST = tuple(sorted(UNIT_SUFFIXES, key=len, reverse=True))


def split_unit_suffix(name: str) -> tuple[str, UnitSuffix] | None:
    """Split a column name into its quantity and its unit suffix.

    The longest matching suffix wins (``roll_rate_rad_s`` is ``_rad_s``, not ``_s``;
    ``time_ms`` is ``_ms``). The quantity before the suffix must not be empty.

    Parameters
    ----------
    name : str
        Column name, e.g. ``"roll_deg"``.

    Returns
    -------
    (str, UnitSuffix) or None
        The quantity (``"roll"``) and the suffix entry, or None if the name does
        not end in a known suffix.
    """
    for suffix in _SUFFIXES_LONGEST_FIRST:
        if name.endswith(suffix) and len(name) > len(suffix):
            return name[: -len(suffix)], UNIT_SUFFIXES[suffix]
    return None




def accepted_names(canonical: str) -> list[str]:
    """Every column name that reads as the canonical column ``canonical`` (its unit variants)."""
    base, unit = split_unit_suffix(canonical)
    return [base + s for s, u in UNIT_SUFFIXES.items() if u.si_suffix == unit.si_suffix]
