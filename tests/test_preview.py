"""Tests of the ZMP preview roll controller (zmp_analysis.controller.preview).

References, none taken from the code under test:

- the bounded (non-causal) solution of the linear pendulum J θ̈ − hMg θ = d(t)
  for a quintic ramp of d, in closed form (a polynomial particular solution
  plus exponentials matched at both ends of the ramp), written out here;
- the steady lean of a constant push, tan θ = F/(Mg), and τ = 0 there;
- the equilibrium of the preview LQR for a constant reference (Δa = 0 at
  θ = −r/h), and the mirror pole −√(hMg/J) of a regulator that weights the
  ZMP only;
- the yaw-acceleration moment P_xz ω̇ the lumped plant lacks, from the
  analytic derivative of the scenario's quintic yaw-rate ramp;
- python-control's stability_margins on the loop built here from the
  controller's matrices and the plant's exact discretisation;
- the toolkit's multibody analysis of the simulated log (the issue's judge).
"""

import math

import numpy as np
import pytest

from zmp_analysis.cli.app import main as cli_main
from zmp_analysis.controller import preview as zp
from zmp_analysis.controller.parameters import PlantParameters
from zmp_analysis.controller.simulation import SimulationOptions, simulate, simulate_core
from zmp_analysis.io.logfile import read_log

PLANT = PlantParameters()  # J = 12.8, M = 41.5, h = 0.5, g = 9.81
J, M, H, G = 12.8, 41.5, 0.5, 9.81
LAM = math.sqrt(H * M * G / J)
V, W = 1.0, 0.6  # the turning scenario's cruise speed [m/s] and yaw rate [rad/s]


def quintic_ramp_bounded(t, t0, t1, k):
    """Bounded solution of θ'' − λ²θ = k s(u), s = 10u³ − 15u⁴ + 6u⁵, u = (t − t0)/(t1 − t0) on [0, 1].

    Before the ramp θ = A e^{λ(t−t0)}; inside θ = θp + C1 e^{λ(t−t0)} + C2 e^{−λ(t−t0)} with
    θp = −(k/λ²)(s + s''/λ² + s''''/λ⁴); after it θ = −k/λ² + B e^{−λ(t−t1)}; θ and θ' continuous.
    """
    tr = t1 - t0

    def sder(u, n):  # n-th time derivative of s
        polys = [
            10 * u**3 - 15 * u**4 + 6 * u**5,
            30 * u**2 - 60 * u**3 + 30 * u**4,
            60 * u - 180 * u**2 + 120 * u**3,
            60 - 360 * u + 360 * u**2,
            -360 + 720 * u,
            720 + 0 * u,
        ]
        return polys[n] / tr**n

    def part(tt, n=0):
        u = (tt - t0) / tr
        return -(k / LAM**2) * (sder(u, n) + sder(u, n + 2) / LAM**2 + sder(u, n + 4) / LAM**4)

    e = math.exp(LAM * tr)
    mat = np.array([[1, -1, -1, 0], [LAM, -LAM, LAM, 0], [0, e, 1 / e, -1], [0, LAM * e, -LAM / e, LAM]])
    rhs = np.array([part(t0), part(t0, 1), -part(t1) - k / LAM**2, -part(t1, 1)])
    a, c1, c2, b = np.linalg.solve(mat, rhs)
    t = np.asarray(t, dtype=float)
    tc = np.clip(t, t0, t1)
    inside = part(tc) + c1 * np.exp(LAM * (tc - t0)) + c2 * np.exp(-LAM * (tc - t0))
    return np.where(t < t0, a * np.exp(LAM * (t - t0)), np.where(t > t1, -k / LAM**2 + b * np.exp(-LAM * (t - t1)),
                                                                    inside))


def turning_bounded(t):
    """The zero-τ lean of the turning scenario: d = hMvω is a quintic ramp up over 3-4 s and down over 8-9 s."""
    k = H * M * V * W / J
    return quintic_ramp_bounded(t, 3.0, 4.0, k) - quintic_ramp_bounded(t, 8.0, 9.0, k)


@pytest.fixture(scope="module")
def lumped_runs():
    """The turning scenario on the lumped plant (no yaw coupling), with and without preview."""
    return {ps: simulate_core("turning", SimulationOptions(controller="preview", preview_s=ps), PLANT)
            for ps in (1.5, 0.0)}


def test_the_closed_form_is_a_bounded_solution():
    # The reference itself: the ODE residual by finite differences, and the steady lean −a/g.
    t = np.linspace(0.0, 12.0, 120001)
    th = turning_bounded(t)
    dt = t[1] - t[0]
    resid = (th[2:] - 2 * th[1:-1] + th[:-2]) / dt**2 - LAM**2 * th[1:-1]
    k = H * M * V * W / J
    u = np.clip(t[1:-1] - 3.0, 0, 1)
    s = 10 * u**3 - 15 * u**4 + 6 * u**5
    u2 = np.clip(t[1:-1] - 8.0, 0, 1)
    s2 = 10 * u2**3 - 15 * u2**4 + 6 * u2**5
    # central differences at 0.1 ms: error ~ dt²θ''''/12, below 1e-6 rad/s² here
    assert np.max(np.abs(resid - k * (s - s2))) < 1e-5
    # mid-turn the lean is −vω/g, up to the two ramps' exponential tails e^{−2λ} ~ 3e-4 of their size
    assert th[np.searchsorted(t, 6.0)] == pytest.approx(-V * W / G, abs=1e-5)


def test_preview_follows_the_bounded_pendulum_solution(lumped_runs):
    res = lumped_runs[1.5]
    ref = turning_bounded(res.time_s)
    # Tolerance 3e-4 rad (0.5 % of the 0.061 rad lean): the plant integrated is the nonlinear Eq. (2),
    # whose steady lean atan(vω/g) differs from the linear vω/g by 7.6e-5 rad; the held input
    # and the weight on the acceleration steps add less than that.
    assert np.max(np.abs(res.roll_rad - ref)) < 3e-4
    # and leans before the turn begins: at 2.75 s the bounded solution is at −2.0 mrad
    i = int(round(2.75 / (res.time_s[1] - res.time_s[0])))
    assert ref[i] < -1.5e-3
    assert res.roll_rad[i] == pytest.approx(ref[i], rel=0.05)
    # with the plan exact the posture input stays near zero: 0.1 N m is 0.25 mm of ZMP
    assert np.max(np.abs(res.tau_Nm)) < 0.1


def test_causal_controller_does_not_know_the_turn(lumped_runs):
    res = lumped_runs[0.0]
    t = res.time_s
    before = t < 3.0
    # nothing moves the roll before the lateral acceleration does (it is never read from the plan)
    assert np.max(np.abs(res.roll_rad[before])) == 0.0
    # the transient needs a real input: the ZMP τ/(Mg) goes beyond 10 mm
    assert np.max(np.abs(res.tau_Nm)) / (M * G) > 10e-3
    # the steady turn still ends with zero input and the lean −atan(vω/g) (4-8 s: settled by 7 s)
    steady = (t > 7.0) & (t < 8.0)
    assert np.max(np.abs(res.tau_Nm[steady])) < 1e-3
    assert np.mean(res.roll_rad[steady]) == pytest.approx(-math.atan(V * W / G), abs=1e-5)


def test_preview_model_adds_the_yaw_acceleration_moment():
    coupling = -2.7
    res = simulate_core("turning", SimulationOptions(controller="preview"), PLANT, yaw_coupling_kgm2=coupling)
    t = res.time_s
    # The lumped plant lacks P_xz ω̇, so to hold the true ZMP at zero it needs τ = P_xz ω̇
    # (ω̇ from the quintic: W (30u² − 60u³ + 30u⁴) per second over 3-4 s, minus the same over 8-9 s).
    def wdot(t0):
        u = np.clip(t - t0, 0, 1)
        return W * (30 * u**2 - 60 * u**3 + 30 * u**4)

    expected = coupling * (wdot(3.0) - wdot(8.0))
    # 0.1 N m: the 0.03 N m of the exact plan above, plus the observer's share of a 3 N m ramp
    assert np.max(np.abs(res.tau_Nm - expected)) < 0.1
    assert np.max(np.abs(expected)) > 2.5  # the term is real: 3.0 N m at the steepest yaw acceleration


@pytest.mark.parametrize("preview_s", [1.5, 0.0])
def test_unplanned_push_ends_with_zero_input_and_the_lean_into_it(preview_s):
    opts = SimulationOptions(controller="preview", preview_s=preview_s, push_force_N=20.0, push_end_s=7.0)
    res = simulate_core("push", opts, PLANT)
    t = res.time_s
    steady = (t > 5.0) & (t < 7.0)
    assert np.max(np.abs(res.tau_Nm[steady])) < 1e-3
    # tan θ = F/(Mg): the plant is the nonlinear Eq. (2); 1e-6 rad is the settling left after 3 s
    assert np.mean(res.roll_rad[steady]) == pytest.approx(math.atan(20.0 / (M * G)), abs=1e-6)


def test_lqr_equilibrium_and_mirror_pole():
    params = zp.PreviewParameters()
    gains = zp.preview_gains(params, PLANT)
    # For a constant ZMP reference r the equilibrium is θ = −r/h with Δa = 0: Σf = K·[−1/h, 0, 0].
    assert gains.f_total == pytest.approx(-gains.K[0] / H, rel=1e-9)
    # With the cost on the ZMP only (the acceleration steps cheap) the regulator mirrors the
    # unstable pole: two closed-loop poles at −√(hMg/J) = −3.99 rad/s (within 0.1 rad/s).
    design = zp.preview_design(params, PLANT)
    s = design.closed_loop_poles_rad_s
    near = s[np.abs(s + LAM) < 0.1]
    assert len(near) == 2
    assert design.stable and np.max(np.abs(design.closed_loop_poles_z)) < 1.0
    # the controller that zeroes τ in a steady state with an unknown disturbance has an unstable pole
    assert np.max(np.abs(design.controller_poles_z)) > 1.0


def _linear_loop_peak(k=1.0, delay_steps=0, steps=4000):
    """|θ| at the end of a run of the linear plant, held over T (written out: the matrix exponential of
    [[0, 1], [λ², 0]]), under the controller's step() with its output scaled by k and delayed."""
    params = zp.PreviewParameters()
    T = params.period_s
    ctrl = zp.PreviewController(params, PLANT)
    ch, sh = math.cosh(LAM * T), math.sinh(LAM * T)
    phi = np.array([[ch, sh / LAM], [LAM * sh, ch]])
    gam = np.array([(ch - 1) / (LAM**2 * J), sh / (LAM * J)])
    x = np.array([0.01, 0.0])
    queue = [0.0] * delay_steps
    for _ in range(steps):
        queue.append(k * ctrl.step(float(x[0]), float(x[1])))
        x = phi @ x + gam * queue.pop(0)
    return abs(float(x[0]))


def test_margins_hold_in_time():
    design = zp.preview_design(zp.PreviewParameters(), PLANT)
    low, high = design.gain_margin
    assert 0.3 < low < 0.7 and 2.0 < high < 10.0
    # Inside the gain margins the loop decays from a 10 mrad roll, 5 % outside them it grows;
    # the runs step the controller itself on the plant written out, not the analysis' matrices.
    assert _linear_loop_peak() < 1e-6
    assert _linear_loop_peak(k=1.05 * low) < 1e-3 and _linear_loop_peak(k=0.95 * low) > 1e-2
    assert _linear_loop_peak(k=0.95 * high) < 1e-3 and _linear_loop_peak(k=1.05 * high) > 1e-2
    # The phase margin at the upper crossover is the lag a delay may add there: one period (5 ms)
    # adds 0.005·ω_c rad, below the margin, so the loop stays stable; three periods exceed it.
    lag_deg_per_step = math.degrees(design.params.period_s * design.phase_crossover_rad_s)
    assert lag_deg_per_step < design.phase_margin_deg < 3 * lag_deg_per_step
    assert _linear_loop_peak(delay_steps=1) < 1e-3
    assert _linear_loop_peak(delay_steps=3) > 1e-2
    assert design.phase_margin_deg > 40.0 and design.modulus_margin > 0.7


def test_bad_parameters_are_refused_in_one_line():
    for kwargs in ({"preview_s": -1.0}, {"rate_hz": 0.0}, {"observer_gain": 1.5}, {"yaw_coupling_kgm2": math.nan}):
        with pytest.raises(ValueError, match="preview parameter"):
            zp.PreviewParameters(**kwargs)
    with pytest.raises(ValueError, match="preview_rate_hz"):
        simulate_core("turning", SimulationOptions(controller="preview", rate_hz=500.0), PLANT)


def test_cli_writes_a_preview_log_and_refuses_flags_of_other_controllers(tmp_path, capsys):
    out = tmp_path / "p.csv"
    assert cli_main(["simulate", "turning", "--controller", "preview", "--preview-s", "0.5",
                     "--duration-s", "2", "--out", str(out)]) == 0
    meta = read_log(out).metadata
    assert meta["controller"] == "preview" and float(meta["preview_s"]) == 0.5
    assert float(meta["preview_yaw_coupling_kgm2"]) == pytest.approx(-2.708, abs=1e-3)
    assert cli_main(["simulate", "turning", "--preview-s", "1", "--out", str(tmp_path / "q.csv")]) == 2
    assert "--preview-s applies to --controller preview only" in capsys.readouterr().err
    assert not (tmp_path / "q.csv").exists()


def _judge(solver):
    import zmp_analysis as za

    log = simulate("turning", SimulationOptions(controller="preview"))
    a = za.analyze(log, solver=solver)
    ev = a.events
    zmp = a.timeseries["zmp_y_m"].to_numpy()
    return zmp, ev


def _check_judge(zmp, ev):
    # the bar: |zmp_y| <= 5 mm over the whole log, no overshoot flag, steady τ in the turn < 1 N m
    assert np.max(np.abs(zmp)) <= 5e-3
    assert "overshoot" not in {f.kind for f in ev.flags}
    turn = [w for w in ev.steady_windows if abs(w.turn_demand_m_s2) > 0.5]
    assert turn and all(abs(w.tau_id_mean_Nm) < 1.0 and abs(w.tau_logged_mean_Nm) < 1.0 for w in turn)


def test_turning_with_preview_passes_the_multibody_judge_newton_euler():
    _check_judge(*_judge("newton-euler"))


@pytest.mark.slow
def test_turning_with_preview_passes_the_multibody_judge_exudyn():
    _check_judge(*_judge("exudyn"))


@pytest.mark.slow
def test_comparison_page(tmp_path):
    # The page's numbers are the analysis' own (exudyn): preview within the 5 mm band with no
    # overshoot flag, the causal variant and the paper's compensator beyond 10 mm with flags.
    import json

    out = tmp_path / "page"
    assert cli_main(["preview", "--out", str(out)]) == 0
    data = json.loads((out / "preview.json").read_text(encoding="utf-8"))
    runs = {r["key"]: r for r in data["runs"]}
    assert set(runs) == {"conventional", "proposed", "preview", "causal"}
    assert runs["preview"]["max_abs_zmp_y_m"] <= 5e-3 and runs["preview"]["overshoot_flags"] == 0
    for key in ("causal", "proposed"):
        assert runs[key]["max_abs_zmp_y_m"] > 10e-3 and runs[key]["overshoot_flags"] == 2
        assert runs[key]["lean_lead_s"] < 0 < runs["preview"]["lean_lead_s"]
    for key in ("preview", "causal", "proposed"):
        assert abs(runs[key]["steady_tau_logged_Nm"]) < 1.0 and abs(runs[key]["steady_tau_id_Nm"]) < 1.0
    text = (out / "preview.html").read_text(encoding="utf-8")
    assert 'src="data:image/png;base64,' in text and "preview controller, preview 0 s (causal)" in text
    assert (out / "preview_zmp_y.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_right_turn_mirrors_a_left_turn():
    # Mirror symmetry: the plant, the observer and the LQR are odd in (θ, d), so a right turn
    # gives the left turn's roll and input with the sign flipped (to rounding, 1e-12).
    left = simulate_core("turning", SimulationOptions(controller="preview"), PLANT, yaw_coupling_kgm2=-2.7)
    right = simulate_core("turning", SimulationOptions(controller="preview", turn_yaw_rate_rad_s=-W), PLANT,
                          yaw_coupling_kgm2=-2.7)
    assert np.max(np.abs(left.roll_rad + right.roll_rad)) < 1e-12
    assert np.max(np.abs(left.tau_Nm + right.tau_Nm)) < 1e-9
