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
    :func:`zmp_analysis.controller.design.compensator_ss` and integrated
    together with the plant as one coupled system.
``conventional``
    PD on the roll angle ``τ = Kp (θ_ref − θ) + Kd (θ̇_ref − θ̇)``
    (:class:`~zmp_analysis.controller.parameters.ConventionalParameters`,
    default Kp = hMg + J ωn², Kd = 2ζωnJ with ωn = 2π·2 Hz, ζ = 0.7;
    θ_ref = ∫θ̇_ref dt).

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
integrator its order). This is the law the paper printed and ran (Fig. 13),
so the simulated compensation and its log header mean exactly Eq. 10. How
dither and compensation need each other is shown, with measured figures, in
docs/simulation.md.

Integration: classic fixed-step RK4 (:mod:`zmp_analysis.controller.closed_loop`)
on the three states (θ, θ̇, compensator state x), at ``step_s`` (default
0.5 ms; the log period is split into an integer number of equal steps).
Stick/slip transitions and the Eq. 10 kinks are located inside a step by
bisection to 1e-13 s, so halving the step still cuts the error about 16-fold
(fourth order); ``SimulationResult.events`` counts both. A roll beyond
``fall_limit_rad`` (30°) raises :class:`~zmp_analysis.errors.SimulationError`
(the robot falls); it is never written out as a valid log.

The scenarios, their defaults and :class:`SimulationOptions` are defined in
:mod:`zmp_analysis.controller.scenarios` and importable from here too.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from zmp_analysis.controller.closed_loop import ClosedLoop, integrate
from zmp_analysis.controller.design import compensator_ss, stability_verdict
from zmp_analysis.controller.parameters import ConventionalParameters, PlantParameters, resolve_controller
from zmp_analysis.controller.preview import PreviewParameters
from zmp_analysis.controller.preview_loop import HELD_GAINS, run_preview_loop
from zmp_analysis.controller.scenarios import (
    BUNDLED_LOGS,
    CONTROLLERS,
    FIG12_HALF_AMPLITUDE_RAD,
    FRICTION_COULOMB_NM,
    SCENARIOS,
    SimulationOptions,
    check_number,
    resolve_options,
    scenario_inputs,
)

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
    compensator_state : x of the compensator realisation [rad] (0 for conventional; preview: the held
        controller output [N m])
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
# the simulation


def _controller_gains(opts: SimulationOptions, plant: PlantParameters) -> tuple[tuple, dict[str, str]]:
    """Gains ``(ac, bc, cc, dc, kp, kd)`` of the chosen controller (see :class:`ClosedLoop`) and its log-header entries."""
    info: dict[str, str] = {"controller": opts.controller}
    if opts.controller == "preview":
        return HELD_GAINS, info
    if opts.controller == "proposed":
        params = resolve_controller(opts.preset, opts.kc_Nm_s_rad, opts.w1_hz, opts.w2_hz)
        ac, bc, cc, dc = compensator_ss(params)
        gains = (ac, bc, cc, dc, 0.0, 0.0)
        info["preset"] = opts.preset
        info.update(params.as_metadata())
        info["design_verdict"] = stability_verdict(params, plant)
    else:
        base = ConventionalParameters.design(plant)
        kp = base.kp_Nm_rad if opts.kp_Nm_rad is None else check_number("kp_Nm_rad", opts.kp_Nm_rad)
        kd = base.kd_Nm_s_rad if opts.kd_Nm_s_rad is None else check_number("kd_Nm_s_rad", opts.kd_Nm_s_rad)
        gains = (0.0, 0.0, 0.0, 0.0, kp, kd)
        info.update(ConventionalParameters(kp, kd).as_metadata())
    return gains, info


def _friction_info(opts: SimulationOptions) -> dict[str, str]:
    """Log-header entries of the friction, the dither and the compensation."""
    info = {"coulomb_Nm": repr(opts.coulomb_Nm), "dither": str(bool(opts.dither)).lower()}
    if opts.dither:
        info["dither_amplitude_rad_s"] = repr(opts.dither_amplitude_rad_s)
        info["dither_frequency_hz"] = repr(opts.dither_frequency_hz)
        info["dither_law"] = "roll_rate_ref = A sin(2 pi f t) (paper Eq. 9)"
    info["friction_comp"] = str(bool(opts.friction_comp)).lower()
    if opts.friction_comp:
        info["friction_comp_Nm"] = repr(opts.friction_comp_Nm)
        info["friction_comp_band_rad_s"] = repr(opts.friction_comp_band_rad_s)
        info["friction_comp_law"] = (
            "tau_c = Fc_hat for roll_rate > B, (Fc_hat/B) roll_rate for |roll_rate| <= B, -Fc_hat for "
            "roll_rate < -B, on the measured roll rate, added to the compensator output (paper Eq. 10)"
        )
    return info


def _step_grid(opts: SimulationOptions) -> tuple[float, int, float, int]:
    """Log period [s], integration steps per log sample, the step [s] and the number of log intervals."""
    period = 1.0 / opts.rate_hz
    n_sub = max(1, math.ceil(period / opts.step_s * (1.0 - 1e-12)))
    h = period / n_sub
    n_log_intervals = int(math.floor(opts.duration_s * opts.rate_hz + 1e-9))
    return period, n_sub, h, n_log_intervals


def _input_function(scenario: str, opts: SimulationOptions, plant: PlantParameters):
    """``inputs(t) -> (q, θ̇_ref, θ_ref)`` as lists, with ``q = h (M v ω − F)`` [N m], for the integrator."""
    hM = plant.com_height_m * plant.mass_kg

    def inputs(t):
        v, w, force, ref, ref_angle = scenario_inputs(scenario, opts, t)
        return (hM * v * w - plant.com_height_m * force).tolist(), ref.tolist(), ref_angle.tolist()

    return inputs


def _logged_moments(model: ClosedLoop, gains, plant: PlantParameters, profiles, state):
    """τ, its compensation part τ_c and the friction moment τ_f [N m] on the log grid.

    ``profiles`` are the scenario inputs on the log grid, ``state`` the
    integrated ``(θ, θ̇, x, stuck, friction sign)``.
    """
    v, w, force, ref, ref_angle = profiles
    th, om, x, stuck, sgn = state
    comp_nm, band = model.comp_max, model.comp_band
    de = gains[3] + gains[5]
    # Eq. 10 on the logged state, the same expression as in the integrator (0 while stuck: θ̇ = 0)
    tc_log = np.minimum(comp_nm, np.maximum(-comp_nm, (comp_nm / band) * om)) if model.comp_on else np.zeros_like(om)
    tau = gains[2] * x + de * (ref - om) + gains[4] * (ref_angle - th) + tc_log
    q = plant.com_height_m * plant.mass_kg * v * w - plant.com_height_m * force
    m = tau + plant.gravity_moment_Nm * np.sin(th) + q * np.cos(th)
    tau_f = np.where(stuck, -m, -model.fc * sgn)
    return tau, tc_log, tau_f


def simulate_core(scenario: str, options: SimulationOptions | None = None, plant: PlantParameters | None = None,
                  yaw_coupling_kgm2: float = 0.0):
    """Simulate a scenario; no robot geometry needed.

    Parameters
    ----------
    scenario : str
        One of :data:`SCENARIOS`.
    options : SimulationOptions, optional
    plant : PlantParameters, optional
        Roll plant (default: the paper's J, M, h).
    yaw_coupling_kgm2 : float
        ∫ x z dm of the robot [kg m²], the yaw–roll coupling of the ZMP that
        the ``preview`` controller's model includes (default 0, the lumped
        model; :func:`simulate` passes the robot's). The plant integrated is
        Eq. (2) whatever this is.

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
    opts = resolve_options(scenario, options or SimulationOptions())
    plant = plant or PlantParameters()
    gains, info = _controller_gains(opts, plant)
    comp_nm = opts.friction_comp_Nm if opts.friction_comp else 0.0
    model = ClosedLoop(plant, gains, opts.coulomb_Nm, comp_nm, opts.friction_comp_band_rad_s)

    period, n_sub, h, n_log_intervals = _step_grid(opts)
    n_steps = n_log_intervals * n_sub
    inputs = _input_function(scenario, opts, plant)
    half_step_inputs = inputs(np.arange(2 * n_steps + 1) * (0.5 * h))
    y0 = (opts.initial_roll_rad, 0.0, 0.0)
    if opts.controller == "preview":
        params = PreviewParameters(preview_s=opts.preview_s, rate_hz=opts.preview_rate_hz,
                                   yaw_coupling_kgm2=float(yaw_coupling_kgm2))
        info.update(params.as_metadata())
        info["preview_source"] = (
            "none: causal, the lateral acceleration estimated by the observer" if params.horizon_steps == 0
            else "the scenario's planned speed and yaw rate"
        )

        def plan(t):
            v, w, *_ = scenario_inputs(scenario, opts, t)
            return v, w

        def refs(t):
            _v, _w, _f, ref, ref_angle = scenario_inputs(scenario, opts, t)
            return ref, ref_angle

        th, om, x, stuck, sgn, _d_hat, events = run_preview_loop(
            params, plant, model, half_step_inputs, inputs, plan, refs, n_log_intervals, n_sub, h, period,
            y0[:2], opts.fall_limit_rad,
        )
    else:
        th, om, x, stuck, sgn, events = integrate(
            model, half_step_inputs, inputs, n_steps, n_sub, h, y0, opts.fall_limit_rad
        )

    time_s = np.arange(n_log_intervals + 1) * period
    profiles = scenario_inputs(scenario, opts, time_s)
    tau, tc_log, tau_f = _logged_moments(model, gains, plant, profiles, (th, om, x, stuck, sgn))
    info.update(_friction_info(opts))
    v, w, force, ref, _ref_angle = profiles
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


def _log_columns(res: SimulationResult, robot) -> dict[str, np.ndarray]:
    """The measured columns (with noise if asked) and the ground truth of a log, in order."""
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
    return {
        "time_s": res.time_s,
        **measured,
        "true_roll_rad": res.roll_rad,
        "true_roll_rate_rad_s": res.roll_rate_rad_s,
        "true_v_m_s": res.v_m_s,
        "true_yaw_rate_rad_s": res.yaw_rate_rad_s,
        "true_roll_rate_ref_rad_s": res.roll_rate_ref_rad_s,
        "true_tau_friction_Nm": res.tau_friction_Nm,
        "true_force_lateral_N": res.force_lateral_N,
    }


def _payload_metadata(robot) -> dict[str, str]:
    """``payload``: the point masses added to the robot (``Robot.with_payload``), as JSON; none: no line."""
    payload = robot.payload() if hasattr(robot, "payload") else []
    return {"payload": json.dumps(payload, separators=(",", ":"))} if payload else {}


def _log_metadata(scenario: str, res: SimulationResult, robot) -> dict[str, str]:
    """The log header: scenario, controller and robot parameters with units, provenance."""
    opts = res.options
    meta = {
        "source": "simulate",
        "scenario": scenario,
        "robot": str(robot.name),
        **_payload_metadata(robot),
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
        "wheel_radius_m": repr(float(robot.wheel_radius_m)),
        "track_m": repr(float(robot.track_m)),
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
    return meta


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
    coupling = 0.0
    if options is not None and options.controller == "preview":
        from zmp_analysis.controller.preview import yaw_coupling_kgm2

        coupling = yaw_coupling_kgm2(robot)
    res = simulate_core(scenario, options, PlantParameters.from_robot(robot), yaw_coupling_kgm2=coupling)
    columns = _log_columns(res, robot)
    frame = pd.DataFrame({k: np.asarray(v, dtype=np.float64) + 0.0 for k, v in columns.items()})
    return LogData.from_frame(frame, _log_metadata(scenario, res, robot))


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
