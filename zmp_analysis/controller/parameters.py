"""Parameters of the roll posture control: the plant, the compensator and its presets.

The plant is the linearised roll dynamics of the upper body (paper Eq. 4) with
roll inertia J, mass M and COM height h above the roll axis; the compensator is
paper Eq. 8, ``C(s) = Kc (s + ω1)/ω1 · (−ω2)/(s − ω2)``
(:mod:`zmp_analysis.controller.design` analyses the loop they form).

Presets
-------
``paper``
    The printed values Kc = −30 N m s/rad, ω1 = 2π·0.5 rad/s, ω2 = 2π·15 rad/s.
    With the toolkit's signs (docs/model.md, Frames and signs) and the nominal
    plant (J = 12.8 kg m², M = 41.5 kg, h = 0.5 m) the bound is
    J ω1 + hMg/ω2 = 42.37 N m s/rad > 30:
    the closed loop is UNSTABLE (a complex pole pair at about 14.2 ± 11.4j rad/s).
    It becomes stable only if C is multiplied by more than 1.412. The preset is
    kept so this can be checked (``zmp-analyze design --preset paper``).
``default``
    The paper's compensator shape (ω1 = 2π·0.5 rad/s, ω2 = 2π·15 rad/s) with the
    gain chosen so that the lower gain margin is one half (−6 dB): Kc =
    −2 (J ω1 + hMg/ω2) = −84.7, rounded to −85 N m s/rad. Flipping the sign of
    the printed gain does not help (Kc > 0 violates the bound for every value).
    A scan of Kc from −50 to −300 showed the trade-off: a larger |Kc| raises
    the phase and modulus margins but pushes the gain crossover (175 rad/s at
    −85) and the fastest closed-loop pole (−99 rad/s at −85) higher and slows
    the slowest pole (≈ −hMg/|Kc|); −85 gives closed-loop poles at about −99
    and −3.0 ± 2.5j rad/s, a lower gain margin 0.50, no upper gain limit, a
    phase margin of 61° against lag at 175 rad/s and a modulus margin
    (min |1 + L|) of 0.79.

The conventional comparison controller is a PD law on the roll angle,
``τ = Kp (θ_ref − θ) + Kd (θ̇_ref − θ̇)`` with ``Kp > hMg``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from zmp_analysis.model import GRAVITY_M_S2

__all__ = [
    "GRAVITY_M_S2",
    "PlantParameters",
    "ControllerParameters",
    "ConventionalParameters",
    "PRESETS",
    "preset",
    "resolve_controller",
]

_TWO_PI = 2.0 * math.pi


def _finite_number(value) -> bool:
    """True for a finite int or float that is not a bool."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class PlantParameters:
    """Parameters of the roll plant (paper Eq. 2 and Eq. 4).

    Parameters
    ----------
    roll_inertia_kgm2 : float
        Roll inertia J of the upper body about the roll axis [kg m²].
    mass_kg : float
        Total mass M [kg].
    com_height_m : float
        Height h of the centre of mass above the roll axis [m].
    gravity_m_s2 : float
        Gravitational acceleration g [m/s²].
    """

    roll_inertia_kgm2: float = 12.8
    mass_kg: float = 41.5
    com_height_m: float = 0.5
    gravity_m_s2: float = GRAVITY_M_S2

    def __post_init__(self):
        for name in ("roll_inertia_kgm2", "mass_kg", "com_height_m", "gravity_m_s2"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"plant parameter {name} must be a positive finite number, got {value!r}")

    @classmethod
    def from_robot(cls, robot) -> "PlantParameters":
        """Plant of a :class:`zmp_analysis.model.robot.Robot`.

        J is the composite roll inertia about the roll axis, M the total mass and
        h the composite COM height above the roll axis (``com_height_m −
        roll_axis_height_m``; the bundled robot has its roll axis on the floor).
        """
        axis_m = float(getattr(robot, "roll_axis_height_m", 0.0))
        return cls(
            roll_inertia_kgm2=float(robot.roll_inertia_kgm2),
            mass_kg=float(robot.total_mass_kg),
            com_height_m=float(robot.com_height_m) - axis_m,
        )

    @property
    def gravity_moment_Nm(self) -> float:
        """Gravity moment coefficient hMg [N m/rad] (roll moment per small roll angle)."""
        return self.com_height_m * self.mass_kg * self.gravity_m_s2

    @property
    def unstable_pole_rad_s(self) -> float:
        """The unstable plant pole √(hMg/J) [rad/s]."""
        return math.sqrt(self.gravity_moment_Nm / self.roll_inertia_kgm2)

    def as_metadata(self) -> dict[str, str]:
        """Parameters as ``name_unit -> repr`` strings for a log header."""
        return {
            "plant_roll_inertia_kgm2": repr(self.roll_inertia_kgm2),
            "plant_mass_kg": repr(self.mass_kg),
            "plant_com_height_m": repr(self.com_height_m),
            "plant_gravity_m_s2": repr(self.gravity_m_s2),
        }


@dataclass(frozen=True, kw_only=True)
class ControllerParameters:
    """Parameters of the roll-rate compensator C(s) (paper Eq. 8).

    The corner frequencies are given in Hz, as on the command line
    (``--w1-hz``, ``--w2-hz``) and in :class:`~zmp_analysis.controller.scenarios.SimulationOptions`;
    the analysis uses the angular frequencies :attr:`w1_rad_s` = 2π·``w1_hz`` and
    :attr:`w2_rad_s` = 2π·``w2_hz``. The fields are keyword-only:
    ``ControllerParameters(kc_Nm_s_rad=-85.0, w1_hz=0.5, w2_hz=15.0)``;
    :meth:`from_rad_s` builds from angular frequencies.

    Parameters
    ----------
    kc_Nm_s_rad : float
        DC gain Kc = C(0) [N m s/rad] (roll moment per roll-rate error), non-zero.
    w1_hz : float
        Zero ω1/2π (C has its zero at s = −ω1) [Hz], > 0.
    w2_hz : float
        Unstable pole ω2/2π (C has its pole at s = +ω2) [Hz], > 0.
    """

    kc_Nm_s_rad: float
    w1_hz: float
    w2_hz: float

    def __post_init__(self):
        if not _finite_number(self.kc_Nm_s_rad):
            raise ValueError(f"compensator gain kc must be a finite number, got {self.kc_Nm_s_rad!r}")
        if self.kc_Nm_s_rad == 0:
            raise ValueError("compensator gain kc must be non-zero")
        for name in ("w1_hz", "w2_hz"):
            value = getattr(self, name)
            if not (_finite_number(value) and value > 0):
                raise ValueError(f"compensator {name} must be a positive finite frequency, got {value!r} Hz")
        for name in ("kc_Nm_s_rad", "w1_hz", "w2_hz"):  # an int given is stored (and written) as a float
            object.__setattr__(self, name, float(getattr(self, name)))

    @classmethod
    def from_hz(cls, kc: float, w1_hz: float, w2_hz: float) -> "ControllerParameters":
        """Build from Kc [N m s/rad] and the corner frequencies ω1/2π, ω2/2π [Hz] (positional)."""
        return cls(kc_Nm_s_rad=kc, w1_hz=w1_hz, w2_hz=w2_hz)

    @classmethod
    def from_rad_s(cls, kc: float, w1_rad_s: float, w2_rad_s: float) -> "ControllerParameters":
        """Build from Kc [N m s/rad] and the angular corner frequencies ω1, ω2 [rad/s]."""
        for name, value in (("w1_rad_s", w1_rad_s), ("w2_rad_s", w2_rad_s)):
            if not (_finite_number(value) and value > 0):
                raise ValueError(f"compensator {name} must be a positive finite frequency, got {value!r} rad/s")
        return cls(kc_Nm_s_rad=kc, w1_hz=float(w1_rad_s) / _TWO_PI, w2_hz=float(w2_rad_s) / _TWO_PI)

    @property
    def w1_rad_s(self) -> float:
        """ω1 = 2π·``w1_hz`` [rad/s]."""
        return _TWO_PI * float(self.w1_hz)

    @property
    def w2_rad_s(self) -> float:
        """ω2 = 2π·``w2_hz`` [rad/s]."""
        return _TWO_PI * float(self.w2_hz)

    def as_metadata(self) -> dict[str, str]:
        """Parameters as ``name_unit -> repr`` strings for a log header."""
        return {
            "kc_Nm_s_rad": repr(self.kc_Nm_s_rad),
            "w1_rad_s": repr(self.w1_rad_s),
            "w2_rad_s": repr(self.w2_rad_s),
            "w1_hz": f"{self.w1_hz:.12g}",
            "w2_hz": f"{self.w2_hz:.12g}",
        }


@dataclass(frozen=True)
class ConventionalParameters:
    """PD roll-angle controller ``τ = Kp (θ_ref − θ) + Kd (θ̇_ref − θ̇)``.

    Parameters
    ----------
    kp_Nm_rad : float
        Angle gain Kp [N m/rad]; must exceed hMg for stability.
    kd_Nm_s_rad : float
        Rate gain Kd [N m s/rad], > 0.
    """

    kp_Nm_rad: float
    kd_Nm_s_rad: float

    def __post_init__(self):
        for name in ("kp_Nm_rad", "kd_Nm_s_rad"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"conventional controller {name} must be a finite number, got {value!r}")

    @classmethod
    def design(
        cls, plant: PlantParameters, natural_frequency_hz: float = 2.0, damping_ratio: float = 0.7
    ) -> "ConventionalParameters":
        """Place the closed-loop poles of ``J s² + Kd s + (Kp − hMg)``.

        Parameters
        ----------
        plant : PlantParameters
        natural_frequency_hz : float
            Closed-loop natural frequency [Hz] (default 2 Hz).
        damping_ratio : float
            Closed-loop damping ratio [-] (default 0.7).

        Notes
        -----
        ``Kp = hMg + J ωn²`` and ``Kd = 2 ζ ωn J`` with ``ωn = 2π f``. The default
        gives Kp ≈ 2225 N m/rad, Kd ≈ 225 N m s/rad for the nominal plant.
        """
        wn = _TWO_PI * natural_frequency_hz
        return cls(
            kp_Nm_rad=plant.gravity_moment_Nm + plant.roll_inertia_kgm2 * wn * wn,
            kd_Nm_s_rad=2.0 * damping_ratio * wn * plant.roll_inertia_kgm2,
        )

    def as_metadata(self) -> dict[str, str]:
        """Parameters as ``name_unit -> repr`` strings for a log header."""
        return {"kp_Nm_rad": repr(self.kp_Nm_rad), "kd_Nm_s_rad": repr(self.kd_Nm_s_rad)}


PRESETS: dict[str, ControllerParameters] = {
    "paper": ControllerParameters(kc_Nm_s_rad=-30.0, w1_hz=0.5, w2_hz=15.0),
    "default": ControllerParameters(kc_Nm_s_rad=-85.0, w1_hz=0.5, w2_hz=15.0),
}
"""Named compensator parameter sets (see the module docstring for how each was chosen)."""


def preset(name: str) -> ControllerParameters:
    """The compensator preset ``name`` (``"paper"`` or ``"default"``)."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown controller preset {name!r}; expected one of: {', '.join(PRESETS)}") from None


def resolve_controller(
    preset_name: str = "default", kc: float | None = None, w1_hz: float | None = None, w2_hz: float | None = None
) -> ControllerParameters:
    """Compensator from a preset with any of Kc [N m s/rad], ω1 [Hz], ω2 [Hz] overridden."""
    base = preset(preset_name)
    return ControllerParameters.from_hz(
        base.kc_Nm_s_rad if kc is None else kc,
        base.w1_hz if w1_hz is None else w1_hz,
        base.w2_hz if w2_hz is None else w2_hz,
    )
