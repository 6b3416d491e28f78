"""Closed-loop time simulation of the roll posture control -> simulated logs.

The simulation integrates the nonlinear roll equation (paper Eq. 2) with the
package's sign convention (:data:`SIGN_CONVENTION`), extended by the actuator
friction and a lateral push::

    J θ̈ = τ + h M g sin θ + h M v ω cos θ − h F cos θ + τ_f

- ``τ`` [N m]: the posture actuator's roll moment (controller output plus the
  optional friction compensation τ_c of Eq. 10).
- ``v`` [m/s], ``ω`` [rad/s]: forward speed and yaw rate (ω > 0 left turn);
  the steady-turn lean is θ* = −atan(vω/g).
- ``F`` [N]: a lateral force toward +y on the upper body at the COM. The COM is
  at ``r = (0, −h sinθ, h cosθ)``, so the moment about +x is
  ``r_y F_z − r_z F_y = −h F cos θ``; the steady lean is ``tan θ = F/(Mg)``:
  θ > 0, the top leans toward −y, i.e. INTO a push toward +y.
- ``τ_f`` [N m]: Coulomb friction of the ball-screw posture actuator, magnitude
  ``Fc`` (``coulomb_Nm``), as a real stick–slip state machine: while slipping
  ``τ_f = −Fc sgn θ̇``; when θ̇ reaches 0 and the net moment without friction
  ``m`` satisfies ``|m| ≤ Fc``, the body sticks (θ̇ = 0, θ̈ = 0, ``τ_f = −m``)
  until ``|m|`` exceeds Fc, then it slips in the direction of ``m``.

Controllers
-----------
``proposed``
    Roll-rate feedback ``τ = C(s)(θ̇_ref − θ̇)`` with the compensator of paper
    Eq. 8 (an unstable pole at +ω2), realised as a one-state system by
    :func:`zmp_analysis.controller.design.compensator_ss` and integrated together with the
    plant as one coupled system.
``conventional``
    PD on the roll angle ``τ = Kp (θ_ref − θ) + Kd (θ̇_ref − θ̇)``
    (:class:`~zmp_analysis.controller.design.ConventionalParameters`, default Kp = hMg +
    J ωn², Kd = 2ζωnJ with ωn = 2π·2 Hz, ζ = 0.7; θ_ref = ∫θ̇_ref dt).

Dither (paper Eq. 9), on the roll-rate reference::

    θ̇_ref = θ̇_dith = A sin(2π f t),      A = 0.075 rad/s, f = 10 Hz (defaults)

Friction compensation (paper Eq. 10), on the MEASURED roll rate θ̇ and added to
the output of C(s) (``τ = C(s)(θ̇_ref − θ̇) + τ_c``)::

    τ_c = F̂c                 θ̇ > B
    τ_c = (F̂c/B) θ̇           |θ̇| ≤ B          F̂c = 18 N m, B = 0.005 rad/s (defaults)
    τ_c = −F̂c                θ̇ < −B

τ_c is a continuous function of the state θ̇, so it is evaluated inside every
RK4 stage like the gravity moment; while the body sticks θ̇ = 0 and τ_c = 0,
and the stick/slip test uses the net moment with τ_c included. Its two kinks
at |θ̇| = B are located inside a step by bisection like the stick/slip events
(otherwise a kink crossed 40 times a second under the dither costs the
integrator its order). Only this law is kept: it is the one the paper printed
and ran (Fig. 13), so the simulated compensation and its log header mean
exactly Eq. 10; an earlier variant on the sign of θ̇_ref is not the paper's
and was removed.

The paper's values need each other (measured with the defaults, 15–20 s of a
20 s run): the dither alone leaves a ±0.06 rad oscillation that still sticks
at its extremes; Eq. 10 alone holds the roll within 0.005 rad but sticks about
half of the time, with a mean τ of −3.5 N m; together the roll stays within
±0.0021 rad, the body never sticks and the mean τ is 0.016 N m (Fig. 13). The
dither itself is far from small in τ: the closed loop amplifies the 10 Hz
rate reference (|T(j2π·10)| = 1.7 with the default compensator), so τ swings
by about ±126 N m at 10 Hz while its mean is zero.

Integration: classic fixed-step RK4, scalar ``math`` on the three states
(θ, θ̇, compensator state x), at ``step_s`` (default 0.5 ms; the log period is
split into an integer number of equal steps). Against a 0.125 ms reference
the default step is off in roll by at most 1e-14 rad (turning), 4e-12 rad
(push), 5e-9 rad (friction, 20 s, stick–slip events) and 9e-9 rad (friction
with the paper's dither and Eq. 10, 20 s); halving a step cuts the error
about 16-fold (fourth order; 8- to 28-fold with the dither and Eq. 10). Stick/slip transitions and the Eq. 10 kinks
are located inside a step by bisection to 1e-13 s; ``SimulationResult.events``
counts both. A roll beyond ``fall_limit_rad`` (30°) raises
:class:`~zmp_analysis.errors.SimulationError` (the robot falls); it is never
written out as a valid log.

Scenarios
---------
``turning`` (12 s)
    Standing 0.5 s, speed up to 1 m/s (quintic ramp 0.5–2 s), yaw rate ramped
    up 3–4 s to 0.6 rad/s (vω = 0.6 m/s², θ* = −3.50°), steady turn 4–8 s,
    ramped down 8–9 s, straight, slowing to rest 10–11.5 s. Quintic
    (smoothstep) ramps are C2, so every derivative the replay needs exists.
``friction`` (20 s)
    Standing with the actuator friction Fc = 14.6 N m
    (:data:`FRICTION_COULOMB_NM`) and an initial roll of 0.1 rad at rest. Fc
    is calibrated (:func:`calibrate_coulomb_Nm`) so that without dither and
    compensation the default controller's limit cycle swings by ±0.075 rad,
    the mean of the paper's +0.07 … −0.08 rad (Fig. 12; the model is symmetric,
    so it cannot give the paper's 0.005 rad asymmetry): brentq on the half
    peak-to-peak roll over 10–20 s gave 14.603 N m, rounded to 0.1 N m. The
    body comes to rest where hMg sin θ and the almost vanished control moment
    balance the friction (θ ≈ asin(Fc/(hMg)) = 0.072 rad; the cycle reaches
    0.075 rad), sticks for about 33 ms and slips back; the cycle period is
    2.63 s. The initial roll must exceed the stick band to start the cycle
    (inside it the body stays at rest); 0.1 rad does, and the cycle it
    reaches does not depend on it. 20 s shows the steady cycle over 10–20 s
    and, with dither and compensation, the settled state (within 3 s).
``push`` (8 s)
    Standing; a lateral force of 20 N toward +y on the upper body at the COM
    from 2 s to 5 s, each edge a 20 ms quintic ramp (θ → atan(F/(Mg)) = 2.81°).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from zmp_analysis.controller.design import (
    ConventionalParameters,
    PlantParameters,
    compensator_ss,
    resolve_controller,
    stability_verdict,
)
from zmp_analysis.errors import SimulationError

__all__ = [
    "SCENARIOS",
    "CONTROLLERS",
    "SENSOR_NOISE_STD",
    "SIGN_CONVENTION",
    "FIG12_HALF_AMPLITUDE_RAD",
    "FRICTION_COULOMB_NM",
    "SimulationOptions",
    "SimulationResult",
    "limit_cycle_rad",
    "calibrate_coulomb_Nm",
    "scenario_inputs",
    "simulate_core",
    "simulate",
    "BUNDLED_LOGS",
    "regenerate_logs",
]

SCENARIOS = ("turning", "friction", "push")
CONTROLLERS = ("proposed", "conventional")

FIG12_HALF_AMPLITUDE_RAD = 0.075
"""Half peak-to-peak roll of the paper's Fig. 12 limit cycle [rad] (it swings between +0.07 and −0.08 rad)."""

FRICTION_COULOMB_NM = 14.6
"""Default Coulomb friction of the ``friction`` scenario [N m]: :func:`calibrate_coulomb_Nm` to 0.1 N m."""

_SCENARIO_DURATION_S = {"turning": 12.0, "friction": 20.0, "push": 8.0}
_SCENARIO_COULOMB_NM = {"turning": 0.0, "friction": FRICTION_COULOMB_NM, "push": 0.0}
_SCENARIO_INITIAL_ROLL_RAD = {"turning": 0.0, "friction": 0.1, "push": 0.0}

SENSOR_NOISE_STD = {
    "roll_rad": 1e-4,
    "roll_rate_rad_s": 2e-3,
    "wheel_left_rad_s": 2e-2,
    "wheel_right_rad_s": 2e-2,
    "tau_Nm": 5e-2,
    "actuator_left_m": 1e-5,
    "actuator_right_m": 1e-5,
}
"""Standard deviations of the white sensor noise at ``noise = 1`` (column -> SI value)."""

SIGN_CONVENTION = (
    "robot frame x forward y left z up; roll theta right-handed about +x (theta > 0 tilts the top toward -y); "
    "yaw rate > 0 left turn; v = r (wL + wR)/2, yaw rate = r (wR - wL)/b; "
    "J theta_dd = tau + h M g sin(theta) + h M v yaw_rate cos(theta) - h F cos(theta) + tau_friction "
    "(F lateral force toward +y at the COM)"
)

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class SimulationOptions:
    """Options of one closed-loop simulation; ``None`` takes the scenario's default.

    Parameters
    ----------
    controller : {"proposed", "conventional"}
    preset : {"default", "paper"}
        Compensator preset whose values fill the unset kc/w1/w2.
    kc_Nm_s_rad : float, optional
        Compensator gain Kc [N m s/rad].
    w1_hz, w2_hz : float, optional
        Compensator zero ω1/2π and pole ω2/2π [Hz].
    kp_Nm_rad, kd_Nm_s_rad : float, optional
        PD gains of the conventional controller [N m/rad], [N m s/rad]
        (default: :meth:`ConventionalParameters.design`).
    coulomb_Nm : float, optional
        Actuator Coulomb friction Fc as a roll moment [N m] (friction:
        :data:`FRICTION_COULOMB_NM` = 14.6, else 0).
    dither : bool
        Add the dither ``A sin(2π f t)`` to the roll-rate reference (paper Eq. 9).
    dither_amplitude_rad_s : float
        Dither amplitude A [rad/s] (paper: 0.075).
    dither_frequency_hz : float
        Dither frequency f [Hz] (paper: 10).
    friction_comp : bool
        Add the friction compensation τ_c of paper Eq. 10 on the measured roll
        rate to the compensator output.
    friction_comp_Nm : float
        F̂c, the saturation level of τ_c [N m] (paper: 18).
    friction_comp_band_rad_s : float
        B, the roll-rate band of the linear part of τ_c [rad/s] (paper: 0.005).
    duration_s : float, optional
        Simulated time [s] (turning 12, friction 20, push 8).
    rate_hz : float
        Log sample rate [Hz].
    step_s : float
        Largest internal integration step [s]; the log period is divided into
        ``ceil(period/step_s)`` equal steps.
    noise : float
        Scale of the sensor noise :data:`SENSOR_NOISE_STD` added to the logged
        measurements (0: none; the controller always sees the true state).
    seed : int
        Seed of the noise generator (:func:`numpy.random.default_rng`).
    initial_roll_rad : float, optional
        Initial roll θ0 [rad] at rest (friction: 0.1, outside the stick band so
        the cycle starts; else 0).
    fall_limit_rad : float
        |θ| beyond which the robot has fallen [rad].
    push_force_N, push_start_s, push_end_s, push_ramp_s : float
        The ``push`` force toward +y [N], its start and end [s] and edge ramp time [s].
    turn_speed_m_s, turn_yaw_rate_rad_s : float
        Cruise speed [m/s] and steady yaw rate [rad/s] of ``turning``.
    """

    controller: str = "proposed"
    preset: str = "default"
    kc_Nm_s_rad: float | None = None
    w1_hz: float | None = None
    w2_hz: float | None = None
    kp_Nm_rad: float | None = None
    kd_Nm_s_rad: float | None = None
    coulomb_Nm: float | None = None
    dither: bool = False
    dither_amplitude_rad_s: float = 0.075
    dither_frequency_hz: float = 10.0
    friction_comp: bool = False
    friction_comp_Nm: float = 18.0
    friction_comp_band_rad_s: float = 0.005
    duration_s: float | None = None
    rate_hz: float = 1000.0
    step_s: float = 5e-4
    noise: float = 0.0
    seed: int = 0
    initial_roll_rad: float | None = None
    fall_limit_rad: float = math.radians(30.0)
    push_force_N: float = 20.0
    push_start_s: float = 2.0
    push_end_s: float = 5.0
    push_ramp_s: float = 0.02
    turn_speed_m_s: float = 1.0
    turn_yaw_rate_rad_s: float = 0.6


@dataclass
class SimulationResult:
    """Ground-truth time series of :func:`simulate_core`, all (n,) float arrays on the log grid.

    Attributes
    ----------
    scenario, controller : str
    options : SimulationOptions
        The options with every scenario default filled in.
    plant : PlantParameters
    time_s : [s]
    roll_rad : θ [rad]
    roll_rate_rad_s : θ̇ [rad/s]
    compensator_state : x of the compensator realisation [rad] (0 for conventional)
    tau_Nm : actuator roll moment τ (controller + compensation) [N m]
    tau_comp_Nm : friction-compensation part τ_c of τ (Eq. 10) [N m]
    tau_friction_Nm : actuator friction moment τ_f [N m]
    stuck : (n,) bool, the actuator is sticking
    v_m_s : forward speed [m/s]
    yaw_rate_rad_s : yaw rate ω [rad/s]
    force_lateral_N : lateral force F toward +y at the COM [N]
    roll_rate_ref_rad_s : θ̇_ref [rad/s]
    step_s : internal integration step actually used [s]
    events : number of stick/slip transitions and Eq. 10 kinks located
    controller_info : dict of str to str
        Controller parameters with units (for the log header).
    """

    scenario: str
    controller: str
    options: SimulationOptions
    plant: PlantParameters
    time_s: np.ndarray
    roll_rad: np.ndarray
    roll_rate_rad_s: np.ndarray
    compensator_state: np.ndarray
    tau_Nm: np.ndarray
    tau_comp_Nm: np.ndarray
    tau_friction_Nm: np.ndarray
    stuck: np.ndarray
    v_m_s: np.ndarray
    yaw_rate_rad_s: np.ndarray
    force_lateral_N: np.ndarray
    roll_rate_ref_rad_s: np.ndarray
    step_s: float
    events: int
    controller_info: dict[str, str] = field(default_factory=dict)


# ---------------------------------------------------------------------------
# scenario profiles


def _smoothstep(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """Quintic 0→1 ramp between t0 and t1 (C2: zero slope and curvature at both ends)."""
    u = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


def scenario_inputs(scenario: str, options: SimulationOptions, time_s: np.ndarray):
    """Prescribed inputs of a scenario on a time grid.

    Parameters
    ----------
    scenario : str
        One of :data:`SCENARIOS`.
    options : SimulationOptions
    time_s : (n,) float
        Times [s].

    Returns
    -------
    v_m_s, yaw_rate_rad_s, force_lateral_N, roll_rate_ref_rad_s, roll_ref_rad : (n,) float
        Forward speed [m/s], yaw rate [rad/s], lateral force toward +y [N],
        roll-rate reference [rad/s] and its integral, the roll reference [rad].
    """
    t = np.asarray(time_s, dtype=float)
    zero = np.zeros_like(t)
    if scenario == "turning":
        v = options.turn_speed_m_s * (_smoothstep(t, 0.5, 2.0) - _smoothstep(t, 10.0, 11.5))
        w = options.turn_yaw_rate_rad_s * (_smoothstep(t, 3.0, 4.0) - _smoothstep(t, 8.0, 9.0))
        force = zero
    elif scenario == "push":
        v, w = zero, zero
        ramp = options.push_ramp_s
        force = options.push_force_N * (
            _smoothstep(t, options.push_start_s, options.push_start_s + ramp)
            - _smoothstep(t, options.push_end_s, options.push_end_s + ramp)
        )
    elif scenario == "friction":
        v, w, force = zero, zero, zero
    else:
        raise ValueError(f"unknown scenario {scenario!r}; expected one of: {', '.join(SCENARIOS)}")
    if options.dither:
        wd = _TWO_PI * options.dither_frequency_hz
        a = options.dither_amplitude_rad_s
        ref = a * np.sin(wd * t)
        ref_angle = (a / wd) * (1.0 - np.cos(wd * t))
    else:
        ref, ref_angle = zero, zero
    return v, w, force, ref, ref_angle


# ---------------------------------------------------------------------------
# option checks


def _check_number(name: str, value, *, positive=False, nonnegative=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"simulation option {name} must be a finite number, got {value!r}")
    if positive and not value > 0:
        raise ValueError(f"simulation option {name} must be > 0, got {value!r}")
    if nonnegative and not value >= 0:
        raise ValueError(f"simulation option {name} must be >= 0, got {value!r}")
    return float(value)


def _resolved(scenario: str, options: SimulationOptions) -> SimulationOptions:
    """Check the options and fill the scenario defaults (ValueError with one line on bad input)."""
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; expected one of: {', '.join(SCENARIOS)}")
    if options.controller not in CONTROLLERS:
        raise ValueError(f"unknown controller {options.controller!r}; expected one of: {', '.join(CONTROLLERS)}")
    duration = _SCENARIO_DURATION_S[scenario] if options.duration_s is None else options.duration_s
    coulomb = _SCENARIO_COULOMB_NM[scenario] if options.coulomb_Nm is None else options.coulomb_Nm
    roll0 = _SCENARIO_INITIAL_ROLL_RAD[scenario] if options.initial_roll_rad is None else options.initial_roll_rad
    _check_number("duration_s", duration, positive=True)
    _check_number("rate_hz", options.rate_hz, positive=True)
    _check_number("step_s", options.step_s, positive=True)
    _check_number("coulomb_Nm", coulomb, nonnegative=True)
    _check_number("noise", options.noise, nonnegative=True)
    _check_number("initial_roll_rad", roll0)
    _check_number("fall_limit_rad", options.fall_limit_rad, positive=True)
    _check_number("dither_amplitude_rad_s", options.dither_amplitude_rad_s, nonnegative=True)
    _check_number("dither_frequency_hz", options.dither_frequency_hz, positive=True)
    _check_number("push_force_N", options.push_force_N)
    _check_number("push_ramp_s", options.push_ramp_s, positive=True)
    _check_number("push_start_s", options.push_start_s, nonnegative=True)
    _check_number("push_end_s", options.push_end_s, nonnegative=True)
    _check_number("turn_speed_m_s", options.turn_speed_m_s)
    _check_number("turn_yaw_rate_rad_s", options.turn_yaw_rate_rad_s)
    if options.push_end_s < options.push_start_s:
        raise ValueError(
            f"simulation option push_end_s ({options.push_end_s}) must not be before push_start_s "
            f"({options.push_start_s})"
        )
    _check_number("friction_comp_Nm", options.friction_comp_Nm, nonnegative=True)
    _check_number("friction_comp_band_rad_s", options.friction_comp_band_rad_s, positive=True)
    if isinstance(options.seed, bool) or not isinstance(options.seed, (int, np.integer)) or options.seed < 0:
        raise ValueError(f"simulation option seed must be a non-negative integer, got {options.seed!r}")
    if abs(roll0) >= options.fall_limit_rad:
        raise ValueError(f"initial roll {roll0!r} rad is beyond the fall limit {options.fall_limit_rad!r} rad")
    n_log = duration * options.rate_hz
    if n_log < 1.0:
        raise ValueError(
            f"duration_s {duration!r} at rate_hz {options.rate_hz!r} gives no sample after t = 0"
        )
    if n_log > 5e7:
        raise ValueError(f"duration_s {duration!r} at rate_hz {options.rate_hz!r} gives too many samples")
    if options.rate_hz * math.ceil((1.0 / options.rate_hz) / options.step_s) * duration > 2e8:
        raise ValueError(f"step_s {options.step_s!r} is too small for duration_s {duration!r}")
    return replace(options, duration_s=float(duration), coulomb_Nm=float(coulomb), initial_roll_rad=float(roll0))


# ---------------------------------------------------------------------------
# the integrator


class _Model:
    """Coefficients of the closed loop (scalars) and the RK4 steps (pure ``math``)."""

    def __init__(self, plant, gains, coulomb_Nm, comp_Nm=0.0, comp_band_rad_s=1.0):
        self.J = plant.roll_inertia_kgm2
        self.hmg = plant.gravity_moment_Nm
        self.ac, self.bc, self.cc, self.dc, self.kp, self.kd = gains
        self.fc = coulomb_Nm
        self.comp_on = comp_Nm > 0.0
        self.comp_max = comp_Nm
        self.comp_slope = comp_Nm / comp_band_rad_s
        self.comp_band = comp_band_rad_s

    def comp(self, om: float) -> float:
        """Friction compensation of Eq. 10 at the roll rate ``om`` [N m] (0 when switched off)."""
        if not self.comp_on:
            return 0.0
        cm = self.comp_max
        return min(cm, max(-cm, self.comp_slope * om))

    def comp_region(self, om: float) -> int:
        """Branch of Eq. 10 at ``om``: +1 above the band, −1 below it, 0 inside (or compensation off)."""
        if not self.comp_on:
            return 0
        band = self.comp_band
        return (om > band) - (om < -band)

    def slip_moment(self, sgn: float) -> float:
        """Friction moment while slipping in direction ``sgn`` [N m]."""
        return -self.fc * sgn

    def net_moment(self, th, om, x, q, r, tr):
        """Roll moment without friction [N m]: τ + τ_c(θ̇) + hMg sinθ + q cosθ (q = h(Mvω − F))."""
        tau = self.cc * x + self.dc * (r - om) + self.kp * (tr - th) + self.kd * (r - om) + self.comp(om)
        return tau + self.hmg * math.sin(th) + q * math.cos(th)

    def slip_step(self, th, om, x, h, q0, r0, tr0, q1, r1, tr1, q2, r2, tr2, ff):
        """One RK4 step while slipping with friction moment ``ff`` [N m] (constant over the step).

        The compensation τ_c(θ̇) of Eq. 10 is evaluated at every stage: it is a
        continuous function of the state, so RK4 integrates it like any other term.
        """
        J, hmg, ac, bc, cc, de, kp = self.J, self.hmg, self.ac, self.bc, self.cc, self.dc + self.kd, self.kp
        sin, cos = math.sin, math.cos
        comp_on, cm, ck = self.comp_on, self.comp_max, self.comp_slope
        e = r0 - om
        tc = min(cm, max(-cm, ck * om)) if comp_on else 0.0
        k1t = om
        k1o = (cc * x + de * e + kp * (tr0 - th) + tc + hmg * sin(th) + q0 * cos(th) + ff) / J
        k1x = ac * x + bc * e
        hh = 0.5 * h
        th2, om2, x2 = th + hh * k1t, om + hh * k1o, x + hh * k1x
        e = r1 - om2
        tc = min(cm, max(-cm, ck * om2)) if comp_on else 0.0
        k2t = om2
        k2o = (cc * x2 + de * e + kp * (tr1 - th2) + tc + hmg * sin(th2) + q1 * cos(th2) + ff) / J
        k2x = ac * x2 + bc * e
        th3, om3, x3 = th + hh * k2t, om + hh * k2o, x + hh * k2x
        e = r1 - om3
        tc = min(cm, max(-cm, ck * om3)) if comp_on else 0.0
        k3t = om3
        k3o = (cc * x3 + de * e + kp * (tr1 - th3) + tc + hmg * sin(th3) + q1 * cos(th3) + ff) / J
        k3x = ac * x3 + bc * e
        th4, om4, x4 = th + h * k3t, om + h * k3o, x + h * k3x
        e = r2 - om4
        tc = min(cm, max(-cm, ck * om4)) if comp_on else 0.0
        k4t = om4
        k4o = (cc * x4 + de * e + kp * (tr2 - th4) + tc + hmg * sin(th4) + q2 * cos(th4) + ff) / J
        k4x = ac * x4 + bc * e
        h6 = h / 6.0
        return (
            th + h6 * (k1t + 2.0 * (k2t + k3t) + k4t),
            om + h6 * (k1o + 2.0 * (k2o + k3o) + k4o),
            x + h6 * (k1x + 2.0 * (k2x + k3x) + k4x),
        )

    def stick_step(self, x, h, r0, r1, r2):
        """One RK4 step of the compensator state while the body sticks (θ̇ = 0)."""
        ac, bc = self.ac, self.bc
        k1 = ac * x + bc * r0
        k2 = ac * (x + 0.5 * h * k1) + bc * r1
        k3 = ac * (x + 0.5 * h * k2) + bc * r1
        k4 = ac * (x + h * k3) + bc * r2
        return x + h / 6.0 * (k1 + 2.0 * (k2 + k3) + k4)


def _bisect(g, h: float, tol_s: float = 1e-13) -> float:
    """Smallest-found root of ``g`` on (0, h] with ``g(0+) > 0`` and ``g(h) <= 0`` (returns the h side)."""
    lo, hi = 0.0, h
    while hi - lo > tol_s:
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if g(mid) > 0.0:
            lo = mid
        else:
            hi = mid
    return hi


def _integrate(model: _Model, inputs, t_grid_fn, n_steps: int, n_sub: int, h: float, y0, fall_limit):
    """Fixed-step RK4 over ``n_steps`` steps with the stick–slip state machine.

    Returns arrays on the log grid (every ``n_sub`` steps): θ, θ̇, x, stuck, friction sign.
    """
    Q, R, TR = inputs  # lists on the half-step grid, length 2 n_steps + 1
    th, om, x = y0
    fc = model.fc
    friction = fc > 0.0 or model.comp_on  # the event path also locates the kinks of Eq. 10
    n_log = n_steps // n_sub + 1
    out_th = np.empty(n_log)
    out_om = np.empty(n_log)
    out_x = np.empty(n_log)
    out_stuck = np.zeros(n_log, dtype=bool)
    out_sign = np.zeros(n_log)
    stuck = False
    sgn = 0.0
    if friction:
        if om != 0.0:
            sgn = math.copysign(1.0, om)
        else:
            m0 = model.net_moment(th, om, x, Q[0], R[0], TR[0])
            if abs(m0) <= fc:
                stuck = True
            else:
                sgn = math.copysign(1.0, m0)
    out_th[0], out_om[0], out_x[0], out_stuck[0], out_sign[0] = th, om, x, stuck, sgn
    events = 0
    slip_step, stick_step, net_moment = model.slip_step, model.stick_step, model.net_moment
    comp_on, comp_region = model.comp_on, model.comp_region
    k_log = 1
    for i in range(n_steps):
        j = 2 * i
        if not friction:
            th, om, x = slip_step(
                th, om, x, h, Q[j], R[j], TR[j], Q[j + 1], R[j + 1], TR[j + 1], Q[j + 2], R[j + 2], TR[j + 2], 0.0
            )
        else:
            fast = False
            if not stuck:
                trial = slip_step(
                    th, om, x, h, Q[j], R[j], TR[j], Q[j + 1], R[j + 1], TR[j + 1], Q[j + 2], R[j + 2], TR[j + 2],
                    model.slip_moment(sgn),
                )
                if sgn * trial[1] > 0.0 and (not comp_on or comp_region(trial[1]) == comp_region(om)):
                    th, om, x = trial
                    fast = True
            elif abs(net_moment(th, 0.0, x, Q[j], R[j], TR[j])) <= fc:
                x_new = stick_step(x, h, R[j], R[j + 1], R[j + 2])
                if abs(net_moment(th, 0.0, x_new, Q[j + 2], R[j + 2], TR[j + 2])) <= fc:
                    x = x_new
                    fast = True
            if not fast:
                th, om, x, stuck, sgn, n_ev = _advance_events(model, t_grid_fn, i * h, h, (th, om, x), stuck, sgn)
                events += n_ev
        if not (abs(th) <= fall_limit):
            t_now = (i + 1) * h
            if not math.isfinite(th):
                raise SimulationError(f"simulation diverged (roll is not finite) at t = {t_now:.4f} s")
            raise SimulationError(
                f"robot falls: |roll| = {math.degrees(abs(th)):.1f} deg exceeds the fall limit "
                f"{math.degrees(fall_limit):.1f} deg at t = {t_now:.4f} s (roll {th:.4f} rad); "
                "the closed loop is unstable"
            )
        if (i + 1) % n_sub == 0:
            out_th[k_log], out_om[k_log], out_x[k_log] = th, om, x
            out_stuck[k_log], out_sign[k_log] = stuck, sgn
            k_log += 1
    return out_th, out_om, out_x, out_stuck, out_sign, events


def _advance_events(model: _Model, t_grid_fn, t0: float, h: float, y, stuck: bool, sgn: float):
    """Advance one step of length h from t0 through any stick/slip transitions inside it."""
    fc = model.fc
    band = model.comp_band
    th, om, x = y
    t_a, t_b = t0, t0 + h
    events = 0

    def inp(ta, dt):
        q, r, tr = t_grid_fn(np.array([ta, ta + 0.5 * dt, ta + dt]))
        return q, r, tr

    while t_b - t_a > 1e-15:
        if events > 200:
            raise SimulationError(f"stick-slip chattering: more than 200 transitions in one step at t = {t0:.6f} s")
        if stuck:
            q, r, tr = t_grid_fn(np.array([t_a]))
            m = model.net_moment(th, 0.0, x, q[0], r[0], tr[0])
            if abs(m) > fc:
                stuck, sgn, om = False, math.copysign(1.0, m), 0.0
                events += 1
                continue

            def stick_to(dt):
                q, r, tr = inp(t_a, dt)
                xn = model.stick_step(x, dt, r[0], r[1], r[2])
                return xn, model.net_moment(th, 0.0, xn, q[2], r[2], tr[2])

            x_end, m_end = stick_to(t_b - t_a)
            if abs(m_end) <= fc:
                x, om = x_end, 0.0
                t_a = t_b
                continue
            dt = _bisect(lambda d: fc - abs(stick_to(d)[1]), t_b - t_a)
            x, m = stick_to(dt)
            t_a += dt
            stuck, sgn, om = False, math.copysign(1.0, m), 0.0
            events += 1
            continue

        def slip_to(dt, sgn=sgn):
            q, r, tr = inp(t_a, dt)
            return model.slip_step(
                th, om, x, dt, q[0], r[0], tr[0], q[1], r[1], tr[1], q[2], r[2], tr[2], model.slip_moment(sgn)
            )

        end = slip_to(t_b - t_a)
        reg_a, reg_b = model.comp_region(om), model.comp_region(end[1])
        if reg_a != 0 and reg_b != reg_a:
            # Eq. 10 leaves its saturated branch (|θ̇| falls to B): locate the kink, step to it
            dt = _bisect(lambda d, s=reg_a: s * slip_to(d)[1] - band, t_b - t_a)
            th, om, x = slip_to(dt)
            t_a += dt
            events += 1
            continue
        if sgn * end[1] > 0.0:
            if reg_a == 0 and reg_b != 0:
                # Eq. 10 enters its saturated branch (|θ̇| rises to B): locate the kink
                dt = _bisect(lambda d, s=reg_b: band - s * slip_to(d)[1], t_b - t_a)
                th, om, x = slip_to(dt)
                t_a += dt
                events += 1
                continue
            th, om, x = end
            t_a = t_b
            continue
        dt = _bisect(lambda d: sgn * slip_to(d)[1], t_b - t_a)
        th, _om, x = slip_to(dt)
        om = 0.0
        t_a += dt
        events += 1
        q, r, tr = t_grid_fn(np.array([t_a]))
        m = model.net_moment(th, 0.0, x, q[0], r[0], tr[0])
        if abs(m) <= fc:
            stuck, sgn = True, 0.0
        else:
            sgn = math.copysign(1.0, m)
    return th, om, x, stuck, sgn, events


def simulate_core(scenario: str, options: SimulationOptions | None = None, plant: PlantParameters | None = None):
    """Simulate a scenario; no robot geometry needed.

    Parameters
    ----------
    scenario : str
        One of :data:`SCENARIOS`.
    options : SimulationOptions, optional
    plant : PlantParameters, optional
        Roll plant (default: the paper's J, M, h).

    Returns
    -------
    SimulationResult

    Raises
    ------
    ValueError
        Invalid options (one-line message).
    SimulationError
        The loop is unstable: the roll leaves the fall limit.
    """
    opts = _resolved(scenario, options or SimulationOptions())
    plant = plant or PlantParameters()
    info: dict[str, str] = {"controller": opts.controller}
    if opts.controller == "proposed":
        params = resolve_controller(opts.preset, opts.kc_Nm_s_rad, opts.w1_hz, opts.w2_hz)
        ac, bc, cc, dc = compensator_ss(params)
        gains = (ac, bc, cc, dc, 0.0, 0.0)
        info["preset"] = opts.preset
        info.update(params.as_metadata())
        info["design_verdict"] = stability_verdict(params, plant)
    else:
        base = ConventionalParameters.design(plant)
        kp = base.kp_Nm_rad if opts.kp_Nm_rad is None else _check_number("kp_Nm_rad", opts.kp_Nm_rad)
        kd = base.kd_Nm_s_rad if opts.kd_Nm_s_rad is None else _check_number("kd_Nm_s_rad", opts.kd_Nm_s_rad)
        gains = (0.0, 0.0, 0.0, 0.0, kp, kd)
        info.update(ConventionalParameters(kp, kd).as_metadata())
    fc = opts.coulomb_Nm
    comp_nm = opts.friction_comp_Nm if opts.friction_comp else 0.0
    band = opts.friction_comp_band_rad_s
    model = _Model(plant, gains, fc, comp_nm, band)

    period = 1.0 / opts.rate_hz
    n_sub = max(1, math.ceil(period / opts.step_s * (1.0 - 1e-12)))
    h = period / n_sub
    n_log_intervals = int(math.floor(opts.duration_s * opts.rate_hz + 1e-9))
    n_steps = n_log_intervals * n_sub

    hM = plant.com_height_m * plant.mass_kg

    def grid_inputs(t):
        v, w, force, ref, ref_angle = scenario_inputs(scenario, opts, t)
        return (hM * v * w - plant.com_height_m * force).tolist(), ref.tolist(), ref_angle.tolist()

    t_half = np.arange(2 * n_steps + 1) * (0.5 * h)
    Q, R, TR = grid_inputs(t_half)
    y0 = (opts.initial_roll_rad, 0.0, 0.0)
    th, om, x, stuck, sgn, events = _integrate(
        model, (Q, R, TR), grid_inputs, n_steps, n_sub, h, y0, opts.fall_limit_rad
    )

    time_s = np.arange(n_log_intervals + 1) * period
    v, w, force, ref, ref_angle = scenario_inputs(scenario, opts, time_s)
    de = gains[3] + gains[5]
    # Eq. 10 on the logged state, the same expression as in the integrator (0 while stuck: θ̇ = 0)
    tc_log = np.minimum(comp_nm, np.maximum(-comp_nm, (comp_nm / band) * om)) if model.comp_on else np.zeros_like(om)
    tau = gains[2] * x + de * (ref - om) + gains[4] * (ref_angle - th) + tc_log
    q = hM * v * w - plant.com_height_m * force
    m = tau + plant.gravity_moment_Nm * np.sin(th) + q * np.cos(th)
    tau_f = np.where(stuck, -m, -fc * sgn)
    info["coulomb_Nm"] = repr(fc)
    info["dither"] = str(bool(opts.dither)).lower()
    if opts.dither:
        info["dither_amplitude_rad_s"] = repr(opts.dither_amplitude_rad_s)
        info["dither_frequency_hz"] = repr(opts.dither_frequency_hz)
        info["dither_law"] = "roll_rate_ref = A sin(2 pi f t) (paper Eq. 9)"
    info["friction_comp"] = str(bool(opts.friction_comp)).lower()
    if opts.friction_comp:
        info["friction_comp_Nm"] = repr(opts.friction_comp_Nm)
        info["friction_comp_band_rad_s"] = repr(band)
        info["friction_comp_law"] = (
            "tau_c = Fc_hat for roll_rate > B, (Fc_hat/B) roll_rate for |roll_rate| <= B, -Fc_hat for "
            "roll_rate < -B, on the measured roll rate, added to the compensator output (paper Eq. 10)"
        )
    return SimulationResult(
        scenario=scenario,
        controller=opts.controller,
        options=opts,
        plant=plant,
        time_s=time_s,
        roll_rad=th,
        roll_rate_rad_s=om,
        compensator_state=x,
        tau_Nm=tau,
        tau_comp_Nm=tc_log,
        tau_friction_Nm=tau_f,
        stuck=stuck,
        v_m_s=v,
        yaw_rate_rad_s=w,
        force_lateral_N=force,
        roll_rate_ref_rad_s=ref,
        step_s=h,
        events=events,
        controller_info=info,
    )


# ---------------------------------------------------------------------------
# calibration of the friction scenario against the paper's Fig. 12


def limit_cycle_rad(
    coulomb_Nm: float,
    options: SimulationOptions | None = None,
    plant: PlantParameters | None = None,
    window_s: tuple[float, float] = (10.0, 20.0),
) -> tuple[float, float]:
    """Largest and smallest roll of the ``friction`` scenario inside a time window.

    Parameters
    ----------
    coulomb_Nm : float
        Actuator Coulomb friction Fc [N m].
    options : SimulationOptions, optional
        Everything else (default: the scenario's defaults, no dither, no
        compensation); its ``duration_s`` is raised to the window's end.
    plant : PlantParameters, optional
    window_s : (float, float)
        Start and end of the window [s].

    Returns
    -------
    max_rad, min_rad : float
        Extremes of θ [rad] over the window.
    """
    opts = options or SimulationOptions()
    duration = max(window_s[1], opts.duration_s or 0.0)
    res = simulate_core("friction", replace(opts, coulomb_Nm=float(coulomb_Nm), duration_s=duration), plant)
    inside = (res.time_s >= window_s[0]) & (res.time_s <= window_s[1])
    return float(res.roll_rad[inside].max()), float(res.roll_rad[inside].min())


def calibrate_coulomb_Nm(
    target_half_amplitude_rad: float = FIG12_HALF_AMPLITUDE_RAD,
    options: SimulationOptions | None = None,
    plant: PlantParameters | None = None,
    bracket_Nm: tuple[float, float] = (5.0, 20.0),
) -> float:
    """Coulomb friction whose uncompensated limit cycle has a given half peak-to-peak roll.

    Solves ``(max θ − min θ)/2 = target`` over 10–20 s of the ``friction``
    scenario (:func:`limit_cycle_rad`) for Fc with :func:`scipy.optimize.brentq`.
    The body stops where ``hMg sin θ`` and the small control moment balance the
    friction, so the half amplitude grows monotonically with Fc (about
    ``asin(Fc/(hMg))``) and the root in the bracket is unique.

    Parameters
    ----------
    target_half_amplitude_rad : float
        Half of the roll's peak-to-peak swing [rad] (default: the paper's Fig. 12).
    options : SimulationOptions, optional
        Controller and initial roll (default: the scenario's); dither and
        compensation should be off.
    plant : PlantParameters, optional
    bracket_Nm : (float, float)
        Interval of Fc searched [N m].

    Returns
    -------
    float
        Fc [N m] (to 1e-6 N m).
    """
    from scipy.optimize import brentq

    def excess(fc: float) -> float:
        hi, lo = limit_cycle_rad(fc, options, plant)
        return 0.5 * (hi - lo) - target_half_amplitude_rad

    return float(brentq(excess, *bracket_Nm, xtol=1e-6))


# ---------------------------------------------------------------------------
# logs


def _package_version() -> str:
    from zmp_analysis import __version__

    return str(__version__)


def simulate(scenario: str, options: SimulationOptions | None = None, robot=None):
    """Simulate a scenario and return it as a log.

    Parameters
    ----------
    scenario : str
        One of :data:`SCENARIOS`.
    options : SimulationOptions, optional
    robot : Robot, optional
        Robot description (default: the bundled one, :func:`zmp_analysis.model.robot.load_robot`);
        gives J, M, h, the wheel radius and track and the actuator strokes.

    Returns
    -------
    LogData
        Columns ``time_s, roll_rad, roll_rate_rad_s, wheel_left_rad_s,
        wheel_right_rad_s, tau_Nm, actuator_left_m, actuator_right_m`` (the
        measurements, with noise if asked) and the ground truth
        ``true_roll_rad, true_roll_rate_rad_s, true_v_m_s, true_yaw_rate_rad_s,
        true_roll_rate_ref_rad_s, true_tau_friction_Nm, true_force_lateral_N``;
        metadata with the scenario, every controller and robot parameter (with
        units), the seed, the package version, the step and the sign convention.

    Raises
    ------
    ValueError
        Invalid options.
    SimulationError
        Unstable loop (the robot falls).
    """
    from zmp_analysis.io.logfile import LogData

    if robot is None:
        from zmp_analysis.model import load_robot

        robot = load_robot()
    plant = PlantParameters.from_robot(robot)
    res = simulate_core(scenario, options, plant)
    opts = res.options
    r, b = float(robot.wheel_radius_m), float(robot.track_m)
    wheel_left = (res.v_m_s - 0.5 * b * res.yaw_rate_rad_s) / r
    wheel_right = (res.v_m_s + 0.5 * b * res.yaw_rate_rad_s) / r
    act_left, act_right = robot.actuator_strokes_m(res.roll_rad)
    measured = {
        "roll_rad": res.roll_rad,
        "roll_rate_rad_s": res.roll_rate_rad_s,
        "wheel_left_rad_s": wheel_left,
        "wheel_right_rad_s": wheel_right,
        "tau_Nm": res.tau_Nm,
        "actuator_left_m": np.asarray(act_left, dtype=float),
        "actuator_right_m": np.asarray(act_right, dtype=float),
    }
    if opts.noise > 0.0:
        rng = np.random.default_rng(opts.seed)
        for name in measured:
            measured[name] = measured[name] + rng.normal(0.0, opts.noise * SENSOR_NOISE_STD[name], len(res.time_s))
    columns = {"time_s": res.time_s, **measured}
    columns.update(
        {
            "true_roll_rad": res.roll_rad,
            "true_roll_rate_rad_s": res.roll_rate_rad_s,
            "true_v_m_s": res.v_m_s,
            "true_yaw_rate_rad_s": res.yaw_rate_rad_s,
            "true_roll_rate_ref_rad_s": res.roll_rate_ref_rad_s,
            "true_tau_friction_Nm": res.tau_friction_Nm,
            "true_force_lateral_N": res.force_lateral_N,
        }
    )
    frame = pd.DataFrame({k: np.asarray(v, dtype=np.float64) + 0.0 for k, v in columns.items()})
    meta = {
        "source": "simulate",
        "scenario": scenario,
        "robot": str(robot.name),
        **res.controller_info,
        "duration_s": repr(opts.duration_s),
        "rate_hz": repr(float(opts.rate_hz)),
        "integration": (
            "fixed-step RK4, stick-slip transitions and the kinks of Eq. 10 located by bisection"
            if opts.friction_comp and opts.friction_comp_Nm > 0.0
            else "fixed-step RK4, stick-slip transitions located by bisection"
        ),
        "integration_step_s": repr(res.step_s),
        "initial_roll_rad": repr(opts.initial_roll_rad),
        "fall_limit_rad": repr(opts.fall_limit_rad),
        "noise_scale": repr(float(opts.noise)),
        "seed": str(int(opts.seed)),
        **res.plant.as_metadata(),
        "wheel_radius_m": repr(r),
        "track_m": repr(b),
        "package_version": _package_version(),
        "sign_convention": SIGN_CONVENTION,
    }
    if scenario == "turning":
        meta["turn_speed_m_s"] = repr(opts.turn_speed_m_s)
        meta["turn_yaw_rate_rad_s"] = repr(opts.turn_yaw_rate_rad_s)
    if scenario == "push":
        meta["push_force_N"] = repr(opts.push_force_N)
        meta["push_start_s"] = repr(opts.push_start_s)
        meta["push_end_s"] = repr(opts.push_end_s)
        meta["push_ramp_s"] = repr(opts.push_ramp_s)
    return LogData.from_frame(frame, meta)


BUNDLED_LOGS: dict[str, tuple[str, SimulationOptions]] = {
    "turning_default.csv": ("turning", SimulationOptions(controller="proposed")),
    "turning_conventional.csv": ("turning", SimulationOptions(controller="conventional")),
    "friction_uncompensated.csv": ("friction", SimulationOptions(rate_hz=500.0)),
    "friction_compensated.csv": ("friction", SimulationOptions(rate_hz=500.0, dither=True, friction_comp=True)),
    "push_default.csv": ("push", SimulationOptions(rate_hz=500.0)),
}
"""The logs bundled in ``logs/``: file name -> (scenario, options). Deterministic (no noise, no timestamps)."""


def regenerate_logs(out_dir, robot=None) -> list[Path]:
    """Write the :data:`BUNDLED_LOGS` into ``out_dir`` (byte for byte reproducible).

    Parameters
    ----------
    out_dir : path-like
        Target directory (created if missing).
    robot : Robot, optional
        Default: the bundled robot.

    Returns
    -------
    list of Path
    """
    from zmp_analysis.io.logfile import write_log

    if robot is None:
        from zmp_analysis.model import load_robot

        robot = load_robot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, (scenario, options) in BUNDLED_LOGS.items():
        paths.append(write_log(simulate(scenario, options, robot), out / name))
    return paths
