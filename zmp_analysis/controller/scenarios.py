"""The simulated scenarios and the options of a simulation run.

:class:`SimulationOptions` holds everything a run is told (controller,
friction, dither and compensation, timing, the scenarios' parameters);
:func:`resolve_options` checks it and fills in the scenario's defaults;
:func:`scenario_inputs` gives the prescribed inputs (speed, yaw rate, lateral
force, roll-rate reference) on a time grid. :data:`BUNDLED_LOGS` names the
runs whose logs are bundled in ``logs/``.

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
    is calibrated (:func:`zmp_analysis.controller.simulation.calibrate_coulomb_Nm`)
    so that without dither and compensation the default controller's limit
    cycle swings by ±0.075 rad,
    the mean of the paper's +0.07 … −0.08 rad (Fig. 12; the model is symmetric,
    so it cannot give the paper's 0.005 rad asymmetry): brentq on the half
    peak-to-peak roll over 10–20 s, rounded to 0.1 N m. The body comes to rest
    where hMg sin θ and the almost vanished control moment balance the
    friction (θ ≈ asin(Fc/(hMg))), sticks briefly and slips back
    (docs/simulation.md gives the cycle's measured figures). The initial roll
    must exceed the stick band to start the cycle (inside it the body stays at
    rest); 0.1 rad does, and the cycle it reaches does not depend on it. 20 s
    shows the steady cycle over 10–20 s and, with dither and compensation, the
    settled state.
``push`` (8 s)
    Standing; a lateral force of 20 N toward +y on the upper body at the COM
    from 2 s to 5 s, each edge a 20 ms quintic ramp (θ → atan(F/(Mg)) = 2.81°).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

__all__ = [
    "SCENARIOS",
    "CONTROLLERS",
    "FIG12_HALF_AMPLITUDE_RAD",
    "FRICTION_COULOMB_NM",
    "SimulationOptions",
    "check_number",
    "resolve_options",
    "scenario_inputs",
    "BUNDLED_LOGS",
]

SCENARIOS = ("turning", "friction", "push")
CONTROLLERS = ("proposed", "conventional", "preview")

FIG12_HALF_AMPLITUDE_RAD = 0.075
"""Half peak-to-peak roll of the paper's Fig. 12 limit cycle [rad] (it swings between +0.07 and −0.08 rad)."""

FRICTION_COULOMB_NM = 14.6
"""Default Coulomb friction of the ``friction`` scenario [N m]:
:func:`~zmp_analysis.controller.simulation.calibrate_coulomb_Nm` rounded to 0.1 N m."""

_SCENARIO_DURATION_S = {"turning": 12.0, "friction": 20.0, "push": 8.0}
_SCENARIO_COULOMB_NM = {"turning": 0.0, "friction": FRICTION_COULOMB_NM, "push": 0.0}
_SCENARIO_INITIAL_ROLL_RAD = {"turning": 0.0, "friction": 0.1, "push": 0.0}

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class SimulationOptions:
    """Options of one closed-loop simulation; ``None`` takes the scenario's default.

    Parameters
    ----------
    controller : {"proposed", "conventional", "preview"}
        The paper's roll-rate compensator, a PD on the roll angle, or the ZMP
        preview controller (:mod:`zmp_analysis.controller.preview`).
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
        Scale of the sensor noise :data:`~zmp_analysis.controller.simulation.SENSOR_NOISE_STD` added to the logged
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
    preview_s : float
        Preview horizon of the ``preview`` controller [s]: how far ahead it
        reads the planned v(t), ω(t); 0 makes it causal (the lateral
        acceleration unknown, estimated by its observer).
    preview_rate_hz : float
        Control rate of the ``preview`` controller [Hz]; it must divide
        ``rate_hz`` into an integer number of log samples per period.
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
    preview_s: float = 1.5
    preview_rate_hz: float = 200.0



# ---------------------------------------------------------------------------
# option checks


def check_number(name: str, value, *, positive=False, nonnegative=False) -> float:
    """``value`` as a float if it is a finite number (and > 0 or >= 0 if asked), else ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"simulation option {name} must be a finite number, got {value!r}")
    if positive and not value > 0:
        raise ValueError(f"simulation option {name} must be > 0, got {value!r}")
    if nonnegative and not value >= 0:
        raise ValueError(f"simulation option {name} must be >= 0, got {value!r}")
    return float(value)


def resolve_options(scenario: str, options: SimulationOptions) -> SimulationOptions:
    """The options checked, with the scenario's defaults filled in (ValueError with one line on bad input)."""
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; expected one of: {', '.join(SCENARIOS)}")
    if options.controller not in CONTROLLERS:
        raise ValueError(f"unknown controller {options.controller!r}; expected one of: {', '.join(CONTROLLERS)}")
    duration = _SCENARIO_DURATION_S[scenario] if options.duration_s is None else options.duration_s
    coulomb = _SCENARIO_COULOMB_NM[scenario] if options.coulomb_Nm is None else options.coulomb_Nm
    roll0 = _SCENARIO_INITIAL_ROLL_RAD[scenario] if options.initial_roll_rad is None else options.initial_roll_rad
    check_number("duration_s", duration, positive=True)
    check_number("rate_hz", options.rate_hz, positive=True)
    check_number("step_s", options.step_s, positive=True)
    check_number("coulomb_Nm", coulomb, nonnegative=True)
    check_number("noise", options.noise, nonnegative=True)
    check_number("initial_roll_rad", roll0)
    check_number("fall_limit_rad", options.fall_limit_rad, positive=True)
    check_number("dither_amplitude_rad_s", options.dither_amplitude_rad_s, nonnegative=True)
    check_number("dither_frequency_hz", options.dither_frequency_hz, positive=True)
    check_number("push_force_N", options.push_force_N)
    check_number("push_ramp_s", options.push_ramp_s, positive=True)
    check_number("push_start_s", options.push_start_s, nonnegative=True)
    check_number("push_end_s", options.push_end_s, nonnegative=True)
    check_number("turn_speed_m_s", options.turn_speed_m_s)
    check_number("turn_yaw_rate_rad_s", options.turn_yaw_rate_rad_s)
    check_number("preview_s", options.preview_s, nonnegative=True)
    check_number("preview_rate_hz", options.preview_rate_hz, positive=True)
    if options.push_end_s < options.push_start_s:
        raise ValueError(
            f"simulation option push_end_s ({options.push_end_s}) must not be before push_start_s "
            f"({options.push_start_s})"
        )
    check_number("friction_comp_Nm", options.friction_comp_Nm, nonnegative=True)
    check_number("friction_comp_band_rad_s", options.friction_comp_band_rad_s, positive=True)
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



BUNDLED_LOGS: dict[str, tuple[str, SimulationOptions]] = {
    "turning_default.csv": ("turning", SimulationOptions(controller="proposed")),
    "turning_conventional.csv": ("turning", SimulationOptions(controller="conventional")),
    "friction_uncompensated.csv": ("friction", SimulationOptions(rate_hz=500.0)),
    "friction_compensated.csv": ("friction", SimulationOptions(rate_hz=500.0, dither=True, friction_comp=True)),
    "push_default.csv": ("push", SimulationOptions(rate_hz=500.0)),
}
"""The logs bundled in ``logs/``: file name -> (scenario, options). Deterministic (no noise, no timestamps)."""
