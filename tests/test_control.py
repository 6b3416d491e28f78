"""Tests of zmp_analysis.controller.design: plant, compensator and the design analysis.

References are hand derivations from the symbols (characteristic polynomial,
Routh–Hurwitz bound, compensator partial fractions) and an independent
argument-principle count of the Nyquist encirclements with numpy.
"""

import json
import math

import numpy as np
import pytest

from zmp_analysis.cli.app import main as cli_main
from zmp_analysis.controller import design as zc
from zmp_analysis.controller.plots import plot_design

PLANT = zc.PlantParameters()  # the paper's J = 12.8, M = 41.5, h = 0.5, g = 9.81
J, M, H, G = 12.8, 41.5, 0.5, 9.81
HMG = H * M * G

PARAM_SETS = [
    zc.PRESETS["paper"],
    zc.PRESETS["default"],
    zc.ControllerParameters.from_hz(-20.0, 0.5, 15.0),
    zc.ControllerParameters.from_hz(-45.0, 0.5, 15.0),
    zc.ControllerParameters.from_hz(-200.0, 1.0, 30.0),
    zc.ControllerParameters.from_hz(50.0, 0.5, 15.0),
    zc.ControllerParameters.from_hz(-60.0, 0.2, 5.0),
]


def hand_polynomial(kc, w1, w2):
    """1 + PC = 0 multiplied by (J s^2 - hMg)(s - w2) w1, expanded by hand."""
    return np.array([J * w1, -w2 * (J * w1 + kc), -w1 * (HMG + kc * w2), HMG * w1 * w2])


def hand_loop(s, kc, w1, w2):
    """L(s) = P(s) C(s) from the printed formulas."""
    return s / (J * s**2 - HMG) * kc * (s + w1) / w1 * (-w2) / (s - w2)


def sort_roots(r):
    return np.array(sorted(np.asarray(r, dtype=complex), key=lambda z: (round(z.real, 6), z.imag)))


@pytest.mark.parametrize("params", PARAM_SETS, ids=lambda p: f"kc{p.kc_Nm_s_rad:g}")
def test_closed_loop_poles_are_roots_of_hand_polynomial(params):
    report = zc.design_report(params, PLANT)
    expected = np.roots(hand_polynomial(params.kc_Nm_s_rad, params.w1_rad_s, params.w2_rad_s))
    # rtol 1e-8: both are double-precision roots of the same well-separated cubic.
    np.testing.assert_allclose(sort_roots(report.closed_loop_poles), sort_roots(expected), rtol=1e-8, atol=1e-9)
    assert report.stable == bool(np.all(expected.real < 0))


def test_paper_preset_is_unstable_and_default_stable_by_routh_bound():
    # Routh-Hurwitz on the hand cubic: stable iff -Kc > J w1 + hMg / w2.
    bound = J * 2 * math.pi * 0.5 + HMG / (2 * math.pi * 15.0)
    assert bound == pytest.approx(42.372, abs=1e-3)
    paper = zc.design_report(zc.PRESETS["paper"], PLANT)
    default = zc.design_report(zc.PRESETS["default"], PLANT)
    assert zc.PRESETS["paper"].kc_Nm_s_rad == -30.0
    assert zc.PRESETS["paper"].w1_rad_s == 2 * math.pi * 0.5
    assert zc.PRESETS["paper"].w2_rad_s == 2 * math.pi * 15.0
    assert not paper.stable and paper.closed_loop_rhp_count == 2
    assert default.stable
    # rtol 1e-9: the range end is a root of a polynomial (exact up to rounding).
    assert paper.stable_gain_range[0] == pytest.approx(bound / 30.0, rel=1e-9)
    assert math.isinf(paper.stable_gain_range[1])
    assert default.stable_gain_range[0] == pytest.approx(bound / 85.0, rel=1e-9)
    assert math.isinf(default.stable_gain_range[1])
    # the default was chosen for a lower gain margin of about one half (-6 dB)
    assert default.gain_margins == pytest.approx([bound / 85.0], rel=1e-6)
    assert default.gain_margin_details[0]["kind"] == "lower"


@pytest.mark.parametrize("params", PARAM_SETS, ids=lambda p: f"kc{p.kc_Nm_s_rad:g}")
def test_nyquist_count_matches_closed_loop_rhp_poles(params):
    report = zc.design_report(params, PLANT)
    rhp = int(np.sum(np.roots(hand_polynomial(params.kc_Nm_s_rad, params.w1_rad_s, params.w2_rad_s)).real > 0))
    p_count = len(report.open_loop_rhp_poles)
    assert p_count == 2  # +sqrt(hMg/J) and +w2
    assert report.nyquist_rhp_closed_loop_poles == p_count - report.encirclements_ccw == rhp
    assert report.encirclements_cw_python_control == -report.encirclements_ccw
    # Independent count (argument principle): the net counter-clockwise turns of
    # 1 + L(jw) for w from -inf to +inf; L -> 0 on the large semicircle. A dense
    # logarithmic grid resolves every phase change (the curve is smooth and
    # does not pass within 0.1 of -1 for these sets), so rounding is exact.
    w = np.logspace(-4, 6, 200001)
    w = np.concatenate([-w[::-1], w])
    ret = 1.0 + hand_loop(1j * w, params.kc_Nm_s_rad, params.w1_rad_s, params.w2_rad_s)
    turns = (np.unwrap(np.angle(ret))[-1] - np.unwrap(np.angle(ret))[0]) / (2 * math.pi)
    assert round(turns) == report.encirclements_ccw
    assert abs(turns - round(turns)) < 1e-3


@pytest.mark.parametrize("name", ["paper", "default"])
def test_gain_range_ends_are_marginal(name):
    params = zc.PRESETS[name]
    report = zc.design_report(params, PLANT)
    low, high = report.stable_gain_range
    kc = params.kc_Nm_s_rad * low
    coeffs = hand_polynomial(kc, params.w1_rad_s, params.w2_rad_s)
    roots = np.roots(coeffs)
    # A marginal cubic a3 s^3 + a2 s^2 + a1 s + a0 with a2 a1 = a3 a0 has roots
    # +-j sqrt(a1/a3); tolerance 1e-6 relative: root sensitivity at a double pair.
    a3, a2, a1, a0 = coeffs
    assert a2 * a1 == pytest.approx(a3 * a0, rel=1e-9)
    w_cross = math.sqrt(a1 / a3)
    closest = roots[np.argmin(np.abs(roots - 1j * w_cross))]
    assert abs(closest - 1j * w_cross) < 1e-6 * w_cross
    # just inside the range stable, just outside unstable
    inside = np.roots(hand_polynomial(params.kc_Nm_s_rad * low * 1.001, params.w1_rad_s, params.w2_rad_s))
    outside = np.roots(hand_polynomial(params.kc_Nm_s_rad * low * 0.999, params.w1_rad_s, params.w2_rad_s))
    assert np.all(inside.real < 0) and np.any(outside.real > 0)
    assert math.isinf(high)
    # the gain margin at the phase crossover is that same gain (Nyquist through -1 at w_cross)
    lj = hand_loop(1j * w_cross, params.kc_Nm_s_rad, params.w1_rad_s, params.w2_rad_s)
    assert low * lj == pytest.approx(-1.0, abs=1e-6)


def test_stable_gain_intervals_agree_with_scan():
    # Every reported interval agrees with a brute-force scan of the hand polynomial over k.
    params = zc.ControllerParameters.from_hz(-85.0, 0.5, 15.0)
    intervals = zc.stable_gain_intervals(params, PLANT)
    ks = np.linspace(-5, 5, 2001)
    d = np.polymul([J, 0, -HMG], [1, -params.w2_rad_s])
    k0 = params.kc_Nm_s_rad * (-params.w2_rad_s) / params.w1_rad_s
    n = np.polymul([1, 0], [k0, k0 * params.w1_rad_s])
    for k in ks:
        stable = np.all(np.roots(np.polyadd(d, k * n)).real < 0)
        inside = any(lo < k < hi for lo, hi in intervals)
        # skip scan points within 1e-9 of an interval end (marginal)
        near = any(abs(k - e) < 1e-9 for iv in intervals for e in iv if math.isfinite(e))
        assert near or stable == inside, k


def test_tau_over_taudis_is_zero_at_dc():
    for name in ("paper", "default"):
        report = zc.design_report(zc.PRESETS[name], PLANT)
        # exact: P has a zero at s = 0, so -PC/(1+PC) vanishes identically there
        assert report.tau_over_taudis_dc == 0.0
    # and rises like |s| at low frequency: |T(jw)| ~ w |Kc|/hMg (hand limit of -PC at s -> 0)
    p = zc.PRESETS["default"]
    w = 1e-4
    lj = hand_loop(1j * w, p.kc_Nm_s_rad, p.w1_rad_s, p.w2_rad_s)
    assert abs(-lj / (1 + lj)) == pytest.approx(w * 85.0 / HMG, rel=1e-3)  # rel: O(w) correction


def test_compensator_realisation_matches_transfer_function():
    p = zc.PRESETS["default"]
    a, b, c, d = zc.compensator_ss(p)
    assert a == pytest.approx(p.w2_rad_s, rel=1e-12)  # the unstable pole at +w2
    for w in (0.0, 0.1, 3.0, 94.0, 1e4):
        s = 1j * w
        realised = d + c * b / (s - a)
        printed = p.kc_Nm_s_rad * (s + p.w1_rad_s) / p.w1_rad_s * (-p.w2_rad_s) / (s - p.w2_rad_s)
        # rtol 1e-12: the same rational function in another form (rounding only)
        assert realised == pytest.approx(printed, rel=1e-12)
    assert d + c * b / (-a) == pytest.approx(p.kc_Nm_s_rad, rel=1e-12)  # C(0) = Kc


def test_phase_margins_are_at_unit_gain():
    p = zc.PRESETS["default"]
    report = zc.design_report(p, PLANT)
    assert len(report.phase_margins_deg) == 2
    for detail in report.phase_margin_details:
        lj = hand_loop(1j * detail["frequency_rad_s"], p.kc_Nm_s_rad, p.w1_rad_s, p.w2_rad_s)
        # abs 1e-6: python-control locates the crossover numerically
        assert abs(lj) == pytest.approx(1.0, abs=1e-6)
        pm = (math.degrees(np.angle(lj)) + 180.0 + 180.0) % 360.0 - 180.0
        assert detail["value_deg"] == pytest.approx(pm, abs=1e-4)
    assert report.delay_margin_s > 0


def test_conventional_gains_place_poles():
    c = zc.ConventionalParameters.design(PLANT, natural_frequency_hz=2.0, damping_ratio=0.7)
    poles = np.roots([J, c.kd_Nm_s_rad, c.kp_Nm_rad - HMG])
    wn = 2 * math.pi * 2.0
    assert np.abs(poles) == pytest.approx([wn, wn], rel=1e-12)
    assert -poles[0].real / wn == pytest.approx(0.7, rel=1e-12)
    assert c.kp_Nm_rad > HMG


def test_stick_band():
    assert zc.stick_band_rad(1.0, PLANT) == pytest.approx(math.asin(1.0 / HMG), rel=1e-15)
    assert zc.stick_band_rad(1e4, PLANT) == pytest.approx(math.pi / 2)


def test_compensator_frequencies_are_given_in_hz_and_used_in_rad_s():
    # The Python API takes Hz like the command line (--w1-hz, --w2-hz); the
    # analysis uses omega = 2 pi f. Exact equality: a product by 2 pi is one
    # rounding, the same one the reference below makes.
    p = zc.ControllerParameters(kc_Nm_s_rad=-85, w1_hz=0.5, w2_hz=15)
    assert (p.w1_rad_s, p.w2_rad_s) == (math.pi, 2 * math.pi * 15.0)
    assert p.kc_Nm_s_rad == -85.0 and isinstance(p.kc_Nm_s_rad, float)
    assert p == zc.ControllerParameters.from_hz(-85.0, 0.5, 15.0) == zc.PRESETS["default"]
    assert p == zc.resolve_controller("default", w1_hz=0.5, w2_hz=15.0)
    # from rad/s: back to Hz to within one rounding each way (rel 1e-15)
    q = zc.ControllerParameters.from_rad_s(-85.0, 3.0, 90.0)
    assert q.w1_hz == pytest.approx(3.0 / (2 * math.pi), rel=1e-15)
    assert q.w2_rad_s == pytest.approx(90.0, rel=1e-15)
    # positional construction is refused, so an old rad/s call cannot be read as Hz
    with pytest.raises(TypeError):
        zc.ControllerParameters(-85.0, 3.0, 90.0)


def test_invalid_parameters():
    with pytest.raises(ValueError, match="w1"):
        zc.ControllerParameters.from_hz(-85.0, 0.0, 15.0)
    with pytest.raises(ValueError, match="w2"):
        zc.ControllerParameters.from_rad_s(-85.0, 3.0, -1.0)
    with pytest.raises(ValueError, match="kc"):
        zc.ControllerParameters.from_rad_s(0.0, 3.0, 90.0)
    with pytest.raises(ValueError, match="preset"):
        zc.preset("fast")
    with pytest.raises(ValueError, match="roll_inertia_kgm2"):
        zc.PlantParameters(roll_inertia_kgm2=-1.0)


def _design_cli(args, capsys):
    capsys.readouterr()
    code = cli_main(["design", *args])
    return code, capsys.readouterr().out


def test_design_command_json_and_exit_codes(capsys):
    # The paper preset is unstable by the Routh-Hurwitz bound (module docstring): the
    # analysis runs (exit 0) unless --fail-if-unstable asks for 1; the default preset is
    # stable, so the same flag leaves 0. Both codes are checked, so a constant fails.
    code, text = _design_cli(["--preset", "paper", "--json"], capsys)
    assert code == 0
    data = json.loads(text)
    for key in (
        "open_loop_rhp_poles",
        "closed_loop_poles",
        "stable",
        "encirclements_ccw",
        "gain_margins",
        "phase_margins_deg",
        "stable_gain_range",
        "tau_over_taudis_dc",
        "explanations",
    ):
        assert key in data
    assert data["stable"] is False
    assert data["stable_gain_range"][1] is None  # unbounded above
    assert all(len(pole) == 2 for pole in data["closed_loop_poles"])
    code, _text = _design_cli(["--preset", "paper", "--fail-if-unstable"], capsys)
    assert code == 1
    code, text = _design_cli(["--kc", "-85", "--w1-hz", "0.5", "--w2-hz", "15", "--fail-if-unstable"], capsys)
    assert code == 0 and "verdict: stable" in text


def test_design_command_plant_is_the_bundled_robot(capsys):
    # Without --robot the plant is the bundled robot's J, M, h as load_robot computes
    # them from the meshes (not the paper's literals); exact: the same floats pass through.
    from zmp_analysis.model import load_robot

    robot = load_robot()
    _code, text = _design_cli(["--json"], capsys)
    plant = json.loads(text)["plant"]
    assert plant["roll_inertia_kgm2"] == robot.roll_inertia_kgm2
    assert plant["mass_kg"] == robot.total_mass_kg
    assert plant["com_height_m"] == robot.com_height_m - robot.roll_axis_height_m
    _code, text_with_file = _design_cli(["--json", "--robot", str(robot.path)], capsys)
    assert json.loads(text_with_file)["plant"] == plant


def test_plot_design(tmp_path):
    report = zc.design_report(zc.PRESETS["default"], PLANT)
    paths = plot_design(report, tmp_path / "fig")
    assert [p.name for p in paths] == [
        "bode_plant.png",
        "bode_compensator.png",
        "nyquist_loop.png",
        "tau_over_taudis.png",
    ]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list((tmp_path / "fig").glob(".*"))  # no temporary files left
