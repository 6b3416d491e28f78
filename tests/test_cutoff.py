"""The cutoff chosen from the data and the estimate of what the filter removed."""

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import signal

import zmp_analysis as za
from zmp_analysis.analysis import cutoff
from zmp_analysis.cli.app import main
from zmp_analysis.analysis.events import find_events
from zmp_analysis.dynamics.kinematics import FILTER_ORDER
from zmp_analysis.io.logfile import LogData
from zmp_analysis.model import GRAVITY_M_S2, load_robot
from zmp_analysis.controller.simulation import SimulationOptions, simulate

LOGS = Path(__file__).resolve().parents[1] / "logs"


@pytest.fixture(scope="module")
def robot():
    return load_robot()


def _roll_log(t, roll, **extra):
    frame = {"time_s": t, "roll_rad": roll, "wheel_left_rad_s": np.zeros_like(t), "wheel_right_rad_s": np.zeros_like(t)}
    frame.update(extra)
    return LogData.from_frame(pd.DataFrame(frame))


def _zmp_per_rad(robot, f_hz):
    # Lumped roll model written out here: Mg y_zmp = J θ̈ − hMg θ, so a sinusoid
    # of amplitude A at f moves the ZMP by A (J (2πf)² + hMg) / (Mg).
    mg = robot.total_mass_kg * GRAVITY_M_S2
    h = robot.com_height_m - robot.roll_axis_height_m
    return (robot.roll_inertia_kgm2 * (2 * math.pi * f_hz) ** 2 + h * mg) / mg


def test_filter_gain_is_scipys_forward_backward_butterworth():
    # Reference: scipy's own frequency response of the same design, squared
    # (a forward–backward pass applies |H| twice). 1e-10: the closed form and
    # sosfreqz agree to round-off of tan() near the cutoff.
    fs = 1000.0
    f = np.linspace(0.0, 499.0, 1500)
    for fc in (2.0, 5.0, 21.75, 50.0):
        sos = signal.butter(FILTER_ORDER, fc, fs=fs, output="sos")
        _, h = signal.sosfreqz(sos, worN=f, fs=fs)
        np.testing.assert_allclose(cutoff.filter_gain(f, fc, fs), np.abs(h) ** 2, atol=1e-10)


def test_spectral_residual_matches_the_time_domain_residual():
    # Reference: the RMS of x − sosfiltfilt(x) computed in the time domain on a
    # 1 Hz sinusoid plus white noise, away from the record's ends (the filter's
    # edge transients are no part of a residual spectrum). The spectral
    # (Parseval) form is what the automatic choice uses; 5 %: Welch's estimate
    # of a 60 s noise record scatters by ~2 % per candidate.
    rng = np.random.default_rng(1)
    fs, n = 1000.0, 60000
    t = np.arange(n) / fs
    x = 0.05 * np.sin(2 * math.pi * 1.0 * t) + rng.normal(0.0, 1e-4, n)
    spec = cutoff.amplitude_spectrum(t, x)
    _, cands, residual, intercept = cutoff.winter_cutoff(spec, 50.0)
    for fc in (3.0, 10.0, 40.0):
        sos = signal.butter(FILTER_ORDER, fc, fs=fs, output="sos")
        direct = float(np.sqrt(np.mean((x - signal.sosfiltfilt(sos, x))[5000:-5000] ** 2)))
        k = int(np.argmin(np.abs(cands - fc)))
        assert residual[k] == pytest.approx(direct, rel=0.05)
    # Winter's intercept estimates the noise RMS that was added (1e-4 rad); 10 %.
    assert intercept == pytest.approx(1e-4, rel=0.10)


def test_winter_choice_on_noise_and_on_clean_data(robot):
    # A slow roll with white noise: the residual reaches the noise level as soon
    # as the cutoff clears the 1 Hz motion, so the choice is low (a few Hz);
    # without noise there is no floor to reach and the choice goes to the top.
    rng = np.random.default_rng(2)
    t = np.arange(20000) / 1000.0
    clean = 0.05 * np.sin(2 * math.pi * 0.5 * t)
    noisy = cutoff.assess(_roll_log(t, clean + rng.normal(0.0, 1e-4, t.size)), robot, "auto")
    assert noisy.method == "winter-residual"
    assert cutoff.AUTO_MIN_HZ <= noisy.cutoff_hz <= 6.0
    quiet = cutoff.assess(_roll_log(t, clean), robot, "auto")
    assert quiet.cutoff_hz > 20.0
    assert quiet.cutoff_hz <= cutoff.AUTO_MAX_HZ


def test_auto_cutoff_respects_the_largest_gap(robot):
    # A gap of 50 ms can stand for motion below 10 Hz only (half its period):
    # the automatic choice must not go above 0.5 / 0.05 s = 10 Hz.
    t = np.arange(12000) / 1000.0
    t[6000:] += 0.049
    log = _roll_log(t, 0.05 * np.sin(2 * math.pi * 0.5 * t))
    assert cutoff.assess(log, robot, "auto").cutoff_hz <= 10.0


def test_removed_sinusoid_is_estimated_from_the_lumped_roll_model(robot):
    # A 10 Hz roll oscillation of 2 mrad under a fixed 5 Hz filter: the removed
    # ZMP movement is A (1 − G(10 Hz)) (J (2π 10)² + hMg)/(Mg), written out in
    # _zmp_per_rad; 3 %: the Hann window spreads the line over a few bins,
    # whose power sum is exact only to the window's scalloping.
    t = np.arange(10001) / 1000.0
    a = 2e-3
    log = _roll_log(t, 0.02 * np.sin(2 * math.pi * 0.3 * t) + a * np.sin(2 * math.pi * 10.0 * t))
    check = cutoff.assess(log, robot, 5.0)
    g10 = 1.0 / (1.0 + (math.tan(math.pi * 10 / 1000) / math.tan(math.pi * 5 / 1000)) ** 8)
    expected = a * (1 - g10) * _zmp_per_rad(robot, 10.0)
    assert check.removed_zmp_m == pytest.approx(expected, rel=0.03)
    assert check.dominant_hz == pytest.approx(10.0, abs=0.5)
    # The cutoff that keeps 10 Hz at gain 0.99: 10 Hz / (1/0.99 − 1)^(1/8) = 17.76 Hz (analog formula).
    assert 17.7 <= check.keep_cutoff_hz <= 18.0


def test_the_lumped_estimate_agrees_with_newton_euler(robot):
    # Independent check of the factor the estimate uses: the Newton–Euler
    # solver's lateral ZMP for an unfiltered 10 Hz roll oscillation about zero.
    # 5 %: the lumped model leaves out the legs and wheels riding on the floor
    # (they do not roll with the body) and the camber of the contacts.
    t = np.arange(4001) / 1000.0
    a = 1e-3
    log = _roll_log(t, a * np.sin(2 * math.pi * 10.0 * t))
    res = za.analyze(log, robot=robot, options=za.AnalysisOptions(solver="newton-euler", cutoff_hz=None))
    zy = res.timeseries["zmp_y_m"].to_numpy()[1000:-1000]
    assert np.max(np.abs(zy)) == pytest.approx(a * _zmp_per_rad(robot, 10.0), rel=0.05)


def test_white_noise_is_not_content(robot):
    # Pure sensor noise (1e-4 rad at 1 kHz, the simulated IMU's) under the lowest
    # cutoff: nothing stands 100x above the floor, so nothing counts as removed.
    rng = np.random.default_rng(3)
    t = np.arange(12000) / 1000.0
    for n_seed in range(3):
        noise = np.random.default_rng(n_seed).normal(0.0, 1e-4, t.size)
        check = cutoff.assess(_roll_log(t, noise), robot, 2.0)
        assert check.removed_zmp_m == 0.0 and check.dominant_hz is None
    del rng


def test_options_accept_auto_numbers_and_none_only():
    assert za.AnalysisOptions().cutoff_hz == "auto"
    za.AnalysisOptions(cutoff_hz=5.0)
    za.AnalysisOptions(cutoff_hz=None)
    for bad in ("fast", -1.0, 0.0, float("nan"), True):
        with pytest.raises(ValueError, match="cutoff_hz"):
            za.AnalysisOptions(cutoff_hz=bad)
    with pytest.raises(ValueError, match="filtered_threshold_m"):
        za.AnalysisOptions(filtered_threshold_m=-0.001)


# --- the bundled logs ---------------------------------------------------------


def _ne(path, **options):
    return za.analyze(path, options=za.AnalysisOptions(solver="newton-euler", **options))


def test_paper_dither_log_is_not_reported_safe():
    # The paper's Fig. 13 run (dither Eq. 9, 0.075 rad/s at 10 Hz, compensation
    # Eq. 10): the paper itself calls it unfit "from the viewpoint of the
    # stability margin". With all defaults the verdict must show it: a wheel
    # lifts off, the margin goes negative, or a filtered_content flag names 10 Hz.
    a = _ne(LOGS / "friction_compensated.csv")
    flags = find_events(a).flags
    kinds = {f.kind for f in flags}
    unsafe = "lift_off" in kinds or a.timeseries["margin_m"].min() < 0
    named = any(f.kind == "filtered_content" and "10.00 Hz" in f.message for f in flags)
    assert unsafe or named, [f.message for f in flags]
    # With a cutoff far above the dither, the ZMP leaves the support polygon.
    assert _ne(LOGS / "friction_compensated.csv", cutoff_hz=40.0).timeseries["margin_m"].min() < 0


def test_a_fixed_low_cutoff_on_the_dither_log_raises_filtered_content():
    # Under a 5 Hz filter the 10 Hz dither is gone from the ZMP; the flag must
    # say so, name 10 Hz and a cutoff above it.
    a = _ne(LOGS / "friction_compensated.csv", cutoff_hz=5.0)
    (flag,) = [f for f in find_events(a).flags if f.kind == "filtered_content"]
    assert "10.00 Hz" in flag.message and flag.value > 0.005
    assert a.filter_check.keep_cutoff_hz > 10.0


def test_noisy_turning_log_raises_no_filtered_content(robot):
    # Sensor noise alone (the simulation's noise model) must not look like removed motion.
    log = simulate("turning", SimulationOptions(noise=1.0, seed=7), robot)
    a = za.analyze(log, robot=robot, options=za.AnalysisOptions(solver="newton-euler"))
    assert not [f for f in find_events(a).flags if f.kind == "filtered_content"]


def test_turning_default_under_auto_matches_the_5_hz_result():
    # The bundled turn is smooth: a higher cutoff changes its ZMP by what the
    # 5 Hz filter distorted (well under 0.5 mm) and keeps its two overshoot flags.
    auto = _ne(LOGS / "turning_default.csv")
    fixed = _ne(LOGS / "turning_default.csv", cutoff_hz=5.0)
    diff = np.max(np.abs(auto.timeseries["zmp_y_m"].to_numpy() - fixed.timeseries["zmp_y_m"].to_numpy()))
    assert diff < 0.5e-3
    assert [f.kind for f in find_events(auto).flags] == ["overshoot", "overshoot"]
    assert [f.kind for f in find_events(fixed).flags] == ["overshoot", "overshoot"]


def test_cli_reports_the_chosen_cutoff(tmp_path, capsys):
    code = main([str(LOGS / "turning_default.csv"), "--solver", "newton-euler", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0 and "low-pass cutoff:" in out
    summ = json.loads((tmp_path / "turning_default" / "summary.json").read_text())
    assert summ["cutoff_method"] == "winter-residual" and summ["cutoff_hz"] > 5.0
    assert summ["filtered_content"]["removed_zmp_m"] < 0.005
    assert summ["options"]["cutoff_hz"] == "auto"
    html = (tmp_path / "turning_default" / "report.html").read_text()
    assert 'id="filter"' in html and "Winter" in html
    assert (tmp_path / "turning_default" / "spectrum.png").stat().st_size > 0
    assert main([str(LOGS / "turning_default.csv"), "--cutoff-hz", "fast", "--out", str(tmp_path)]) == 2
    assert "--cutoff-hz" in capsys.readouterr().err
