"""Tests of zmp_analysis.controller.simulation: the closed-loop time simulation.

References: analytic steady states of Eq. (2) (hand-solved), the stick band
asin(Fc/(hMg)), the paper's Eqs. (9)-(10) and Figs. 12-13 (section 5.1),
independent scipy solve_ivp integrations of the same equations written out
here, the closed-loop frequency response written out by hand, and the drive
kinematics v = r (wL + wR)/2, w = r (wR - wL)/b.
"""

import io
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from zmp_analysis.controller import simulation as zs
from zmp_analysis.cli.app import main as cli_main
from zmp_analysis.controller.design import stick_band_rad
from zmp_analysis.controller.parameters import PlantParameters
from zmp_analysis.errors import SimulationError
from zmp_analysis.io.logfile import read_log

PLANT = PlantParameters()  # J = 12.8, M = 41.5, h = 0.5, g = 9.81
J, M, H, G = 12.8, 41.5, 0.5, 9.81
HMG = H * M * G
LOGS = Path(__file__).resolve().parents[1] / "logs"


FC = zs.FRICTION_COULOMB_NM  # the friction scenario's default Coulomb friction [N m]
A_DITH, F_DITH = 0.075, 10.0  # paper Eq. (9)
FC_HAT, BAND = 18.0, 0.005  # paper Eq. (10)


def at(res, t_s):
    return int(round(t_s / (res.time_s[1] - res.time_s[0])))


def window(t, t0, t1):
    return (t >= t0) & (t <= t1)


def eq10(roll_rate):
    """Paper Eq. (10), case by case as printed."""
    om = np.asarray(roll_rate, dtype=float)
    return np.where(om > BAND, FC_HAT, np.where(om < -BAND, -FC_HAT, FC_HAT / BAND * om))


def simulate_cli(tmp_path, *args):
    out = tmp_path / "sim.csv"
    assert cli_main(["simulate", *[str(a) for a in args], "--out", str(out)]) == 0
    return read_log(out)


@pytest.mark.parametrize("force_N", [20.0, -35.0])
def test_constant_push_leans_into_the_force_and_input_goes_to_zero(force_N):
    opts = zs.SimulationOptions(push_force_N=force_N, push_start_s=1.0, push_end_s=10.0, duration_s=8.0)
    res = zs.simulate_core("push", opts, PLANT)
    i = at(res, 8.0)
    # hand: hMg sin(th) - h F cos(th) = 0  ->  th = atan(F/(Mg)); theta > 0 (top toward -y) for a +y push.
    expected = math.atan(force_N / (M * G))
    # tol 1e-7 rad: slowest closed-loop pole -3.0 rad/s, 7 s after the push: e^-21 of ~0.05 rad, plus RK4 error ~1e-12.
    assert res.roll_rad[i] == pytest.approx(expected, abs=1e-7)
    assert math.copysign(1.0, res.roll_rad[i]) == math.copysign(1.0, force_N)
    # steady actuator input -> 0 (P has a zero at s = 0); tol from the same decay bound times the loop gain.
    assert abs(res.tau_Nm[i]) < 1e-4


def test_steady_turn_lean_and_zero_input():
    res = zs.simulate_core("turning", zs.SimulationOptions(), PLANT)
    i = at(res, 7.9)
    v, w = res.v_m_s[i], res.yaw_rate_rad_s[i]
    assert v == pytest.approx(1.0) and w == pytest.approx(0.6)
    # hand: hMg sin(th) + hMvw cos(th) = 0 -> th = -atan(v w / g) (leans into the left turn: top toward +y)
    # tol 1e-6 rad: 3.9 s after the ramp ends, the slowest mode (-3.0 rad/s) has decayed to e^-11.7 of 0.06 rad.
    assert res.roll_rad[i] == pytest.approx(-math.atan(v * w / G), abs=1e-6)
    assert abs(res.tau_Nm[i]) < 1e-3  # same decay bound: the input has returned to ~0 N m
    # straight again and at rest at the end: upright within the same decay bound
    assert abs(res.roll_rad[-1]) < 1e-5


def test_conventional_controller_holds_upright_with_steady_input():
    res = zs.simulate_core("turning", zs.SimulationOptions(controller="conventional"), PLANT)
    i = at(res, 7.9)
    kp = float(res.controller_info["kp_Nm_rad"])
    q = H * M * 1.0 * 0.6
    # hand steady state of the PD loop: -Kp th + hMg sin th + hMvw cos th = 0 (solved by brentq)
    theta_ss = brentq(lambda th: -kp * th + HMG * math.sin(th) + q * math.cos(th), -0.5, 0.5, xtol=1e-15)
    # tol 1e-8 rad: closed-loop poles at -8.8 +- 9.0j rad/s, 3.9 s after the ramp: e^-34.
    assert res.roll_rad[i] == pytest.approx(theta_ss, abs=1e-8)
    assert abs(res.roll_rad[i]) < 0.11 * math.atan(0.6 / G)  # ~upright compared with the free lean
    assert res.tau_Nm[i] == pytest.approx(-kp * theta_ss, rel=1e-6)
    # |tau| ~ h M v w: exceeds it by the factor Kp/(Kp - hMg) (the residual angle's gravity moment), ~10 %
    assert abs(res.tau_Nm[i]) == pytest.approx(q * kp / (kp - HMG), rel=1e-3)
    assert abs(res.tau_Nm[i]) == pytest.approx(q, rel=0.12)


def test_friction_without_compensation_sustains_an_oscillation_at_the_stick_band():
    res = zs.simulate_core("friction", zs.SimulationOptions(), PLANT)
    assert res.options.coulomb_Nm == FC and res.options.duration_s == 20.0
    band = stick_band_rad(FC, PLANT)
    assert band == pytest.approx(math.asin(FC / HMG))
    late = res.time_s > 10.0
    hi, lo = res.roll_rad[late].max(), res.roll_rad[late].min()
    # The body stops where hMg sin(th) + tau is inside the band; the compensator's small output at that
    # instant shifts the stop angle just past asin(Fc/hMg): expect the band within 10 % (cf. paper Fig. 12).
    assert band <= hi <= 1.1 * band and band <= -lo <= 1.1 * band
    # sustained (a limit cycle): the amplitude of 15-20 s equals that of 10-15 s within 0.1 %
    assert np.ptp(res.roll_rad[window(res.time_s, 15.0, 20.0)]) == pytest.approx(
        np.ptp(res.roll_rad[window(res.time_s, 10.0, 15.0)]), rel=1e-3
    )
    assert res.stuck.any() and (~res.stuck).any()
    # without friction the same loop settles to upright (the oscillation is the friction's)
    free = zs.simulate_core("friction", zs.SimulationOptions(coulomb_Nm=0.0), PLANT)
    assert np.abs(free.roll_rad[free.time_s > 10.0]).max() < 1e-3 * band


def test_fig12_limit_cycle_without_dither_or_compensation(tmp_path):
    # Reference: paper section 5.1 / Fig. 12(a): without the additional compensations the roll
    # oscillates between 0.07 rad and -0.08 rad. Tolerance: each extreme over 10-20 s within
    # 0.065-0.100 rad (the model is symmetric, so one amplitude must cover both of the paper's).
    log = simulate_cli(tmp_path, "friction", "--no-dither", "--no-friction-comp", "--duration", "20")
    s = log.samples
    late = window(s["time_s"].to_numpy(), 10.0, 20.0)
    roll = s["roll_rad"].to_numpy()[late]
    assert 0.065 <= roll.max() <= 0.100
    assert 0.065 <= -roll.min() <= 0.100
    assert log.metadata["dither"] == "false" and log.metadata["friction_comp"] == "false"
    # Fig. 12(b): the control input is ~0 when the roll reaches its extremes (the weight's moment is held
    # by the friction). Checked at the first sample of each rest at an extreme (it then grows through
    # the compensator's unstable pole until it breaks the friction, ~33 ms later). Tolerance: below 5 %
    # of tau's swing over the same window.
    tau = s["tau_Nm"].to_numpy()[late]
    at_rest = s["roll_rate_rad_s"].to_numpy()[late] == 0.0
    arrivals = np.flatnonzero(at_rest[1:] & ~at_rest[:-1]) + 1
    assert len(arrivals) >= 6  # 10 s of a 2.6 s cycle: two rests a cycle
    assert np.all(np.abs(roll[arrivals]) > 0.065)
    assert np.abs(tau[arrivals]).max() < 0.05 * np.abs(tau).max()


def test_fig13_dither_and_compensation_hold_roll_at_zero(tmp_path):
    # Reference: paper section 5.1 / Fig. 13: with the dither of Eq. (9) and the compensation of
    # Eq. (10) the roll is controlled to 0 and the steady component of the control input is 0.
    # Tolerances: |roll| < 0.01 rad (an eighth of the Fig. 12 swing) and |mean tau| < 2 N m (an
    # eighth of the friction) over 15-20 s (50 whole dither periods, so the dither averages out).
    log = simulate_cli(tmp_path, "friction", "--dither", "--friction-comp", "--duration", "20")
    s = log.samples
    late = window(s["time_s"].to_numpy(), 15.0, 20.0)
    assert np.abs(s["roll_rad"].to_numpy()[late]).max() < 0.01
    assert abs(s["tau_Nm"].to_numpy()[late].mean()) < 2.0
    meta = log.metadata
    assert float(meta["dither_amplitude_rad_s"]) == A_DITH and float(meta["dither_frequency_hz"]) == F_DITH
    assert float(meta["friction_comp_Nm"]) == FC_HAT and float(meta["friction_comp_band_rad_s"]) == BAND
    assert "measured roll rate" in meta["friction_comp_law"]


def test_dither_is_eq9_on_the_rate_reference():
    # Reference: paper Eq. (9), theta_dot_dith = 0.075 sin(2 pi 10 t), evaluated here (rounding only).
    res = zs.simulate_core("friction", zs.SimulationOptions(dither=True, duration_s=1.0), PLANT)
    np.testing.assert_allclose(
        res.roll_rate_ref_rad_s, A_DITH * np.sin(2 * math.pi * F_DITH * res.time_s), rtol=0, atol=1e-15
    )
    off = zs.simulate_core("friction", zs.SimulationOptions(duration_s=1.0), PLANT)
    assert np.all(off.roll_rate_ref_rad_s == 0.0)


def test_frictionless_dither_response_matches_the_closed_loop_frequency_response():
    # Without friction the loop is linear (|roll| ~ 2e-3 rad: sin error ~1e-9), so the steady roll rate
    # under the Eq. (9) reference is |T(jw)| A with T = PC/(1+PC), P and C written out here (paper
    # Eqs. 4 and 8, default preset Kc = -85). The tolerance 1e-5 relative covers RK4 at 0.5 ms
    # (w h = 0.03: phase error ~1e-8) and 10 s of decay of the slowest pole (-3.0 rad/s).
    res = zs.simulate_core("friction", zs.SimulationOptions(coulomb_Nm=0.0, dither=True), PLANT)
    kc, w1, w2 = -85.0, 2 * math.pi * 0.5, 2 * math.pi * 15.0
    s_ = 1j * 2 * math.pi * F_DITH
    loop = s_ / (J * s_**2 - HMG) * kc * (s_ + w1) / w1 * (-w2) / (s_ - w2)
    expected = abs(loop / (1 + loop)) * A_DITH
    late = window(res.time_s, 10.0, 20.0)  # 100 whole periods
    t = res.time_s[late]
    basis = np.column_stack([np.sin(2 * math.pi * F_DITH * t), np.cos(2 * math.pi * F_DITH * t)])
    coef, *_ = np.linalg.lstsq(basis, res.roll_rate_rad_s[late], rcond=None)
    assert math.hypot(*coef) == pytest.approx(expected, rel=1e-5)
    assert expected > A_DITH  # the loop amplifies the 10 Hz reference (|T| = 1.7)


def test_compensation_is_eq10_of_the_measured_roll_rate():
    # Reference: paper Eq. (10) case by case (eq10 above) on the logged true roll rate; while the body
    # sticks the rate is 0 and so is tau_c. Exact up to one rounding of (Fc/B) theta_dot.
    for kw in ({"dither": True}, {}):
        res = zs.simulate_core("friction", zs.SimulationOptions(friction_comp=True, duration_s=5.0, **kw), PLANT)
        np.testing.assert_allclose(res.tau_comp_Nm, eq10(res.roll_rate_rad_s), rtol=1e-15, atol=1e-15)
        assert np.all(res.tau_comp_Nm[res.stuck] == 0.0)
        assert (np.abs(res.tau_comp_Nm) == FC_HAT).any() and ((np.abs(res.tau_comp_Nm) < FC_HAT)
                                                                & (res.tau_comp_Nm != 0.0)).any()
    off = zs.simulate_core("friction", zs.SimulationOptions(dither=True, duration_s=1.0), PLANT)
    assert np.all(off.tau_comp_Nm == 0.0)


def test_compensation_inside_the_integration_matches_solve_ivp():
    """Frictionless, Eq. (9) dither and Eq. (10) compensation integrated by scipy with the equations here."""
    kc, w1, w2 = -85.0, 2 * math.pi * 0.5, 2 * math.pi * 15.0
    g0 = -kc * w2 / w1  # C(s) = g0 (s + w1)/(s - w2) = g0 + g0 (w1 + w2)/(s - w2)

    def rhs(t, y):
        th, om, x = y
        e = A_DITH * math.sin(2 * math.pi * F_DITH * t) - om
        tau = g0 * (w1 + w2) * x + g0 * e + float(eq10(om))
        return [om, (tau + HMG * math.sin(th)) / J, w2 * x + e]

    opts = zs.SimulationOptions(coulomb_Nm=0.0, dither=True, friction_comp=True, duration_s=1.0)
    res = zs.simulate_core("friction", opts, PLANT)
    fine = zs.simulate_core("friction", replace(opts, step_s=1.25e-4), PLANT)
    sol = solve_ivp(rhs, (0, 1.0), [0.1, 0.0, 0.0], method="DOP853", rtol=1e-12, atol=1e-14,
                    t_eval=res.time_s, max_step=1e-3)
    # both branches of Eq. (10) and many kinks are exercised (10 Hz dither, |rate| up to 0.2 rad/s)
    assert np.abs(res.tau_comp_Nm).max() == FC_HAT and (np.abs(res.tau_comp_Nm) < FC_HAT).sum() > 20
    # Default step (0.5 ms): measured 6.4e-9 rad from DOP853 on a ~0.1 rad signal, the RK4 error of the
    # fast start-up transient; tol 2e-8. At 0.125 ms RK4 converges onto DOP853 (measured 2.3e-11 rad,
    # tol 1e-10): the compensation sits inside the integration with the right sign and band.
    assert np.abs(res.roll_rad - sol.y[0]).max() < 2e-8
    assert np.abs(fine.roll_rad - sol.y[0]).max() < 1e-10


def test_stick_slip_state_machine_invariants():
    for kw in ({}, {"friction_comp": True}):
        res = zs.simulate_core("friction", zs.SimulationOptions(**kw), PLANT)
        stuck = res.stuck
        assert np.all(res.roll_rate_rad_s[stuck] == 0.0)  # sticking: no motion at all
        net = res.tau_Nm + HMG * np.sin(res.roll_rad)  # moment without friction, tau_c included (no turn, no push)
        assert np.all(np.abs(net[stuck]) <= FC * (1 + 1e-12))  # held only inside the friction band
        assert np.all(np.abs(res.tau_friction_Nm) <= FC * (1 + 1e-12))
        moving = ~stuck & (res.roll_rate_rad_s != 0.0)
        # while slipping the friction opposes the motion with exactly Fc
        assert np.all(res.tau_friction_Nm[moving] == -FC * np.sign(res.roll_rate_rad_s[moving]))
        assert stuck.any() and res.events >= 10


def test_calibrated_coulomb_friction_is_the_scenario_default():
    # The default Fc is calibrate_coulomb_Nm() rounded to 0.1 N m (documented calibration against the
    # paper's Fig. 12 half swing of 0.075 rad). Hand bound: the stop angle lies in [band, 1.1 band]
    # (previous test), so Fc lies between hMg sin(0.075/1.1) and hMg sin(0.075).
    fc = zs.calibrate_coulomb_Nm()
    assert round(fc, 1) == zs.FRICTION_COULOMB_NM
    assert HMG * math.sin(0.075 / 1.1) <= fc <= HMG * math.sin(0.075)
    hi, lo = zs.limit_cycle_rad(fc)
    assert 0.5 * (hi - lo) == pytest.approx(zs.FIG12_HALF_AMPLITUDE_RAD, abs=1e-6)


@pytest.mark.parametrize(
    "scenario,kw,tol_rad",
    [
        ("turning", {}, 1e-10),
        ("turning", {"controller": "conventional"}, 1e-10),
        ("push", {}, 1e-9),
        ("friction", {"duration_s": 10.0}, 2e-7),
        ("friction", {"duration_s": 10.0, "dither": True, "friction_comp": True}, 3e-7),
    ],
)
def test_halving_the_step_changes_little(scenario, kw, tol_rad):
    coarse = zs.simulate_core(scenario, zs.SimulationOptions(step_s=1e-3, **kw), PLANT)
    fine = zs.simulate_core(scenario, zs.SimulationOptions(step_s=5e-4, **kw), PLANT)
    assert coarse.step_s == 1e-3 and fine.step_s == 5e-4
    # RK4 error ~ h^4: measured 1e-13 (turning), 5e-11 (push), 3e-8 (friction, event-located
    # stick/slip) and 7e-8 rad (dither and Eq. 10, kinks located) at 1 ms; the tolerances are
    # ~3-5x those and far below any physical scale (the stick band is 0.072 rad).
    assert np.abs(coarse.roll_rad - fine.roll_rad).max() < tol_rad
    assert np.abs(coarse.tau_Nm - fine.tau_Nm).max() < 1e4 * tol_rad + 1e-6


def test_matches_independent_solve_ivp_integration():
    """Frictionless push integrated by scipy (adaptive, tight tolerances) with the equations written here."""
    kc, w1, w2 = -85.0, 2 * math.pi * 0.5, 2 * math.pi * 15.0
    g0 = -kc * w2 / w1  # C(s) = g0 (s + w1)/(s - w2) = g0 + g0 (w1 + w2)/(s - w2)

    def force(t):
        def ramp(t0):
            u = min(max((t - t0) / 0.02, 0.0), 1.0)
            return u**3 * (10 - 15 * u + 6 * u * u)

        return 20.0 * (ramp(2.0) - ramp(5.0))

    def rhs(t, y):
        th, om, x = y
        e = -om
        tau = g0 * (w1 + w2) * x + g0 * e
        return [om, (tau + HMG * math.sin(th) - H * force(t) * math.cos(th)) / J, w2 * x + e]

    t_eval = np.arange(0, 8001) * 1e-3
    sol = solve_ivp(rhs, (0, 8.0), [0.0, 0.0, 0.0], method="DOP853", rtol=1e-11, atol=1e-13,
                    t_eval=t_eval, max_step=5e-3)
    res = zs.simulate_core("push", zs.SimulationOptions(), PLANT)
    # tol 1e-10 rad: DOP853 at rtol 1e-11 on a ~0.05 rad signal and RK4 at 0.5 ms are each good to ~1e-12 rad
    # (measured difference 3e-12 rad); the 20 ms push ramps are resolved by both step sizes.
    assert np.abs(res.roll_rad - sol.y[0]).max() < 1e-10


@pytest.mark.parametrize("scenario", zs.SCENARIOS)
def test_unstable_loops_raise_simulation_error(scenario):
    with pytest.raises(SimulationError, match=r"falls.*t = \d"):
        zs.simulate_core(scenario, zs.SimulationOptions(preset="paper"), PLANT)
    with pytest.raises(SimulationError, match="unstable"):
        zs.simulate_core(scenario, zs.SimulationOptions(kc_Nm_s_rad=85.0), PLANT)  # Kc with the wrong sign


@pytest.mark.parametrize(
    "scenario,kw,message",
    [
        ("walk", {}, "unknown scenario 'walk'"),
        ("turning", {"duration_s": -1.0}, "duration_s must be > 0"),
        ("turning", {"duration_s": 0.0}, "duration_s must be > 0"),
        ("turning", {"rate_hz": 0.0}, "rate_hz must be > 0"),
        ("turning", {"rate_hz": float("nan")}, "rate_hz must be a finite number"),
        ("turning", {"step_s": -1e-3}, "step_s must be > 0"),
        ("friction", {"coulomb_Nm": -1.0}, "coulomb_Nm must be >= 0"),
        ("turning", {"controller": "lqr"}, "unknown controller 'lqr'"),
        ("turning", {"preset": "fast"}, "unknown controller preset 'fast'"),
        ("turning", {"w1_hz": 0.0}, "w1_hz must be a positive"),
        ("turning", {"seed": -3}, "seed must be a non-negative integer"),
        ("friction", {"friction_comp_band_rad_s": 0.0}, "friction_comp_band_rad_s must be > 0"),
        ("friction", {"friction_comp_Nm": -18.0}, "friction_comp_Nm must be >= 0"),
        ("friction", {"dither_frequency_hz": 0.0}, "dither_frequency_hz must be > 0"),
        ("push", {"push_start_s": 3.0, "push_end_s": 2.0}, "push_end_s"),
    ],
)
def test_invalid_options_raise_value_error(scenario, kw, message):
    with pytest.raises(ValueError, match=message) as info:
        zs.simulate_core(scenario, zs.SimulationOptions(**kw), PLANT)
    assert "\n" not in str(info.value)
    assert not isinstance(info.value, SimulationError)


@pytest.fixture(scope="module")
def robot():
    from zmp_analysis.model import load_robot

    return load_robot()


def test_simulate_log_columns_kinematics_and_metadata(robot):
    log = zs.simulate("turning", zs.SimulationOptions(duration_s=6.0, rate_hz=200.0), robot)
    s = log.samples
    for col in ("time_s", "roll_rad", "roll_rate_rad_s", "wheel_left_rad_s", "wheel_right_rad_s", "tau_Nm",
                "actuator_left_m", "actuator_right_m", "true_roll_rad", "true_v_m_s", "true_yaw_rate_rad_s",
                "true_tau_friction_Nm", "true_force_lateral_N"):
        assert col in s.columns
    assert len(log) == 6 * 200 + 1 and s["time_s"].iloc[-1] == pytest.approx(6.0)
    r, b = robot.wheel_radius_m, robot.track_m
    # drive kinematics: v = r (wL + wR)/2, w = r (wR - wL)/b (rounding only)
    v = r * (s["wheel_left_rad_s"] + s["wheel_right_rad_s"]) / 2
    w = r * (s["wheel_right_rad_s"] - s["wheel_left_rad_s"]) / b
    np.testing.assert_allclose(v, s["true_v_m_s"], atol=1e-12)
    np.testing.assert_allclose(w, s["true_yaw_rate_rad_s"], atol=1e-12)
    left, right = robot.actuator_strokes_m(s["roll_rad"].to_numpy())
    np.testing.assert_array_equal(s["actuator_left_m"], left)
    np.testing.assert_array_equal(s["actuator_right_m"], right)
    meta = log.metadata
    assert meta["source"] == "simulate" and meta["scenario"] == "turning" and meta["controller"] == "proposed"
    for key in ("kc_Nm_s_rad", "w1_hz", "w2_hz", "seed", "package_version", "integration_step_s",
                "sign_convention", "plant_roll_inertia_kgm2", "plant_mass_kg", "plant_com_height_m",
                "wheel_radius_m", "track_m", "design_verdict"):
        assert key in meta
    assert float(meta["kc_Nm_s_rad"]) == -85.0


def test_noise_is_seeded(robot):
    opts = zs.SimulationOptions(duration_s=1.0, rate_hz=200.0, noise=1.0, seed=7)
    a = zs.simulate("push", opts, robot).samples
    b = zs.simulate("push", opts, robot).samples
    c = zs.simulate("push", zs.SimulationOptions(duration_s=1.0, rate_hz=200.0, noise=1.0, seed=8), robot).samples
    assert a.equals(b) and not a["roll_rad"].equals(c["roll_rad"])
    # noise on the measurement only: the truth is untouched; std close to the nominal 1e-4 rad
    assert a["true_roll_rad"].equals(c["true_roll_rad"])
    assert np.std(a["roll_rad"] - a["true_roll_rad"]) == pytest.approx(1e-4, rel=0.2)  # 201 samples: ~5 % sd


@pytest.mark.parametrize("name", sorted(zs.BUNDLED_LOGS))
def test_bundled_logs_regenerate_byte_for_byte(name, robot, tmp_path):
    bundled = LOGS / name
    if not bundled.exists():
        pytest.skip(f"{bundled} not generated yet (python logs/regenerate.py)")
    from zmp_analysis.io.logfile import write_log

    scenario, options = zs.BUNDLED_LOGS[name]
    out = write_log(zs.simulate(scenario, options, robot), tmp_path / name)

    def split(data):  # header (without the package version, which may differ) and data rows
        lines = [line for line in data.split(b"\n") if not line.startswith(b"# package_version:")]
        header = [line for line in lines if line.startswith(b"#")]
        return header, [line for line in lines if not line.startswith(b"#")]

    (head_new, rows_new), (head_old, rows_old) = split(out.read_bytes()), split(bundled.read_bytes())
    assert head_new == head_old and len(rows_new) == len(rows_old)
    if rows_new == rows_old:
        return
    # numpy's tan (the strokes, b/2·tanθ) is vectorised per CPU: builds with AVX-512
    # use another kernel than AVX2 ones, up to a few ulp apart. Everything else must be
    # bit for bit; the strokes within 4 ulp.
    new, old = pd.read_csv(io.BytesIO(b"\n".join(rows_new))), pd.read_csv(io.BytesIO(b"\n".join(rows_old)))
    assert list(new.columns) == list(old.columns)
    for name in new.columns:
        if name.startswith("actuator_"):
            np.testing.assert_array_max_ulp(new[name].to_numpy(), old[name].to_numpy(), maxulp=4)
        else:
            assert new[name].equals(old[name]), name


def test_cli_friction_flags_reach_the_simulation(tmp_path):
    # The simulate subcommand's flags land in the options (read back from the log header) and in the
    # signals: the reference is Eq. (9) with the given A and f, the compensation Eq. (10) with T and B.
    log = simulate_cli(
        tmp_path, "friction", "--dither", "--dither-amplitude-rad-s", "0.05", "--dither-hz", "8",
        "--friction-comp", "--friction-comp-Nm", "16", "--friction-comp-band-rad-s", "0.01",
        "--initial-roll-rad", "0.12", "--coulomb", "12", "--duration", "1", "--rate", "500",
    )
    meta, s = log.metadata, log.samples
    assert float(meta["dither_amplitude_rad_s"]) == 0.05 and float(meta["dither_frequency_hz"]) == 8.0
    assert float(meta["friction_comp_Nm"]) == 16.0 and float(meta["friction_comp_band_rad_s"]) == 0.01
    assert float(meta["initial_roll_rad"]) == 0.12 and float(meta["coulomb_Nm"]) == 12.0
    assert s["roll_rad"].iloc[0] == 0.12
    t = s["time_s"].to_numpy()
    np.testing.assert_allclose(s["true_roll_rate_ref_rad_s"], 0.05 * np.sin(2 * math.pi * 8.0 * t), atol=1e-15)


@pytest.mark.parametrize("flag,value", [("--dither-hz", "0"), ("--friction-comp-band-rad-s", "-1"),
                                        ("--friction-comp-Nm", "abc"), ("--dither-amplitude-rad-s", "-0.1")])
def test_cli_rejects_bad_friction_flags(tmp_path, capsys, flag, value):
    code = cli_main(["simulate", "friction", flag, value, "--out", str(tmp_path / "x.csv")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.csv").exists()


def test_bundled_fig13_log_keeps_the_dither_visible():
    # The dither (10 Hz, paper Eq. 9) must be resolved in the bundled Fig. 13 log: >= 50 samples a
    # period, and its 10 Hz roll-rate content (|T| A = 0.13 rad/s, frequency-response test above) is
    # there in the logged measurement over 15-20 s.
    path = LOGS / "friction_compensated.csv"
    if not path.exists():
        pytest.skip(f"{path} not generated yet (python logs/regenerate.py)")
    log = read_log(path)
    assert float(log.metadata["rate_hz"]) >= 500.0
    s = log.samples
    late = window(s["time_s"].to_numpy(), 15.0, 20.0)
    t = s["time_s"].to_numpy()[late]
    basis = np.column_stack([np.sin(2 * math.pi * F_DITH * t), np.cos(2 * math.pi * F_DITH * t)])
    coef, *_ = np.linalg.lstsq(basis, s["roll_rate_rad_s"].to_numpy()[late], rcond=None)
    assert math.hypot(*coef) > A_DITH


def test_cli_push_flags_reach_the_simulation(tmp_path):
    # --push-force-N/-start-s/-end-s/-ramp-s land in the header and in the force column: zero before the
    # start, F on the plateau, zero after end + ramp (exact: the quintic ramp is clipped to 0 and 1).
    log = simulate_cli(tmp_path, "push", "--push-force-N", "40", "--push-start-s", "0.5", "--push-end-s", "2.5",
                       "--push-ramp-s", "0.05", "--duration-s", "3", "--rate-hz", "200")
    meta, s = log.metadata, log.samples
    assert [float(meta[k]) for k in ("push_force_N", "push_start_s", "push_end_s", "push_ramp_s")] == [
        40.0, 0.5, 2.5, 0.05]
    t, f = s["time_s"].to_numpy(), s["true_force_lateral_N"].to_numpy()
    assert np.all(f[t <= 0.5] == 0.0) and np.all(f[window(t, 0.55, 2.5)] == 40.0) and np.all(f[t >= 2.55] == 0.0)
    # hand: the lean settles at atan(F/(Mg)) = 5.6 deg; tol 1e-4 rad: 1.95 s after the ramp the slowest
    # closed-loop mode (-3.0 rad/s) has decayed to e^-5.9 of the 0.1 rad step, ~3e-4 -> bounded by 1e-3
    assert s["true_roll_rad"].to_numpy()[at_time(t, 2.5)] == pytest.approx(math.atan(40.0 / (M * G)), abs=1e-3)


def at_time(t, t_s):
    return int(np.argmin(np.abs(t - t_s)))


def test_cli_turning_flags_reach_the_simulation(tmp_path):
    # --turn-speed-m-s and --turn-yaw-rate-rad-s set the cruise speed and the steady yaw rate (header,
    # ground-truth columns) and so the steady lean -atan(v w / g) (hand, as in the default turn above).
    log = simulate_cli(tmp_path, "turning", "--turn-speed-m-s", "2", "--turn-yaw-rate-rad-s", "1.2",
                       "--duration-s", "7.9", "--rate-hz", "100")
    meta, s = log.metadata, log.samples
    assert float(meta["turn_speed_m_s"]) == 2.0 and float(meta["turn_yaw_rate_rad_s"]) == 1.2
    t = s["time_s"].to_numpy()
    i = at_time(t, 7.9)
    assert s["true_v_m_s"].iloc[i] == 2.0 and s["true_yaw_rate_rad_s"].iloc[i] == 1.2  # exact: plateau of the ramp
    # tol 1e-5 rad: 3.9 s after the ramp the slowest mode (-3.0 rad/s) has decayed to e^-11.7 of 0.24 rad
    assert s["true_roll_rad"].iloc[i] == pytest.approx(-math.atan(2.0 * 1.2 / G), abs=1e-5)


@pytest.mark.parametrize("args,flag", [
    (["turning", "--push-force-N", "40"], "--push-force-N"),
    (["push", "--turn-yaw-rate-rad-s", "1"], "--turn-yaw-rate-rad-s"),
    (["push", "--kp-Nm-rad", "3000"], "--kp-Nm-rad"),
    (["push", "--controller", "conventional", "--kc", "-90"], "--kc"),
    (["push", "--noise", "--noise-scale", "2"], "--noise-scale"),
])
def test_cli_refuses_an_option_the_run_would_ignore(tmp_path, capsys, args, flag):
    code = cli_main(["simulate", *args, "--out", str(tmp_path / "x.csv")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and flag in err
    assert not (tmp_path / "x.csv").exists()


def test_every_simulation_option_has_a_flag():
    # Each SimulationOptions field is reachable from the command line (noise through --noise/--noise-scale).
    from dataclasses import fields

    from zmp_analysis.cli.simulate import OPTION_FIELDS

    assert {f.name for f in fields(zs.SimulationOptions)} == {name for _a, name in OPTION_FIELDS} | {"noise"}
