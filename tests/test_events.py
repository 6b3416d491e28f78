"""Steady windows, transients, step metrics and flags (zmp_analysis.analysis.events, .windows, .steps)."""

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from zmp_analysis.analysis.events import EventOptions, Events, find_events
from zmp_analysis.analysis.steps import step_info
from zmp_analysis.reporting.summary import build_summary

ROOT = Path(__file__).resolve().parents[1]
DT = 1e-3
#: The defaults find_events uses for a bare timeseries.
DEFAULTS = EventOptions()


def _turn_timeseries():
    """A hand-built 12 s record at 1 kHz.

    Demand v·ω: 0, linear ramp 4.0–4.5 s to 0.5 m/s², constant, linear ramp
    8.0–8.5 s back to 0. ZMP y: 0 before, 2 mm during the turn (from the end
    of the ramp), 0 after, plus a Gaussian dip of −30 mm at 4.6 s and a bump of
    +25 mm at 8.7 s (σ·√2 = 0.1 s). Roll follows the demand ramp to −0.05 rad
    with a −5 mm-like extra −0.005 rad bump at 4.8 s (10 % overshoot).
    """
    t = np.round(np.arange(0.0, 12.0 + DT / 2, DT), 9)
    ramp = np.interp(t, [0, 4, 4.5, 8, 8.5, 12], [0, 0, 1, 1, 0, 0])
    demand = 0.5 * ramp
    zy = np.where((t >= 4.5) & (t <= 8.5), 0.002, 0.0)
    zy = zy - 0.030 * np.exp(-(((t - 4.6) / 0.1) ** 2)) + 0.025 * np.exp(-(((t - 8.7) / 0.1) ** 2))
    roll = -0.05 * ramp - 0.005 * np.exp(-(((t - 4.8) / 0.1) ** 2))
    return pd.DataFrame(
        {
            "time_s": t,
            "turn_demand_m_s2": demand,
            "zmp_y_m": zy,
            "roll_model_rad": roll,
            "margin_m": np.full(t.size, 0.12),
            "lift_off": np.zeros(t.size, dtype=bool),
            "fz_left_N": np.full(t.size, 160.0),
            "fz_right_N": np.full(t.size, 160.0),
            "fz_rear_N": np.full(t.size, 87.0),
        }
    )


# --- step_info ---------------------------------------------------------------


def test_step_info_matches_python_control():
    control = pytest.importorskip("control")
    # Underdamped second-order step response, ζ = 0.3, ωn = 4 rad/s (overshoot ≈ 37 %).
    sys = control.tf([16.0], [1.0, 2 * 0.3 * 4.0, 16.0])
    t = np.linspace(0.0, 8.0, 8001)
    _, y = control.step_response(sys, t)
    ref = control.step_info(y, t, SettlingTimeThreshold=0.02, RiseTimeLimits=(0.1, 0.9))
    info = step_info(t, y, initial_value=0.0, final_value=y[-1])
    dt = t[1] - t[0]
    # Same definitions on the same samples: percentages to rounding, times to one sample.
    assert info.overshoot_pct == pytest.approx(ref["Overshoot"], rel=1e-9)
    assert info.rise_time_s == pytest.approx(ref["RiseTime"], abs=dt)
    assert info.settling_time_s == pytest.approx(ref["SettlingTime"], abs=dt)
    assert info.peak_time_s == pytest.approx(ref["PeakTime"], abs=dt)
    assert info.peak == pytest.approx(ref["Peak"], rel=1e-12)
    assert info.settling_min == pytest.approx(ref["SettlingMin"], rel=1e-12)
    assert info.settling_max == pytest.approx(ref["SettlingMax"], rel=1e-12)
    assert info.undershoot_pct == pytest.approx(ref["Undershoot"], abs=1e-12)


def test_step_info_is_invariant_to_offset_and_sign():
    # A step from y0 = 0.3 down by 2 units is the same step shape: percentages
    # and times must equal those of the unit step (exact arithmetic up to rounding).
    t = np.linspace(0.0, 5.0, 5001)
    unit = 1.0 - np.exp(-2.0 * t) * (np.cos(5.0 * t) + 0.4 * np.sin(5.0 * t))
    a = step_info(t, unit, 0.0, 1.0)
    b = step_info(t, 0.3 - 2.0 * unit, 0.3, -1.7)
    assert b.overshoot_pct == pytest.approx(a.overshoot_pct, rel=1e-9)
    assert b.settling_time_s == a.settling_time_s
    assert b.rise_time_s == a.rise_time_s
    assert b.peak_time_s == a.peak_time_s
    assert b.peak == pytest.approx(0.3 - 2.0 * (1 + a.overshoot_pct / 100), rel=1e-9)


def test_step_info_tiny_step_is_nan():
    t = np.linspace(0, 1, 101)
    info = step_info(t, 1e-5 * np.sin(t), 0.0, 1e-5, min_step=1e-3)
    assert math.isnan(info.overshoot_pct) and math.isnan(info.settling_time_s)


# --- windows and transients --------------------------------------------------


def test_synthetic_turn_windows_and_transients():
    ts = _turn_timeseries()
    ev = find_events(ts)
    assert [tr.kind for tr in ev.transients] == ["turn-in", "turn-out"]
    assert len(ev.steady_windows) == 3
    # The moving average (smooth_s) of d(vω)/dt blurs each demand edge
    # by half its length; edges are therefore known to smooth/2 + one sample.
    edge_tol = DEFAULTS.smooth_s / 2 + 2 * DT
    tin, tout = ev.transients
    assert tin.start_s == pytest.approx(4.0, abs=edge_tol)
    assert tin.demand_end_s == pytest.approx(4.5, abs=edge_tol)
    assert tout.start_s == pytest.approx(8.0, abs=edge_tol)
    assert tout.demand_end_s == pytest.approx(8.5, abs=edge_tol)
    # The transient window extends by the settle allowance; the next steady
    # window starts right after it (times to one sample).
    w0, w1, w2 = ev.steady_windows
    assert w1.start_s == pytest.approx(tin.demand_end_s + DEFAULTS.settle_s, abs=DT / 10)
    assert tin.end_s == pytest.approx(w1.start_s - DT, abs=DT / 10)
    assert w0.start_s == 0.0 and w2.end_s == 12.0
    assert w1.demand_start_s == pytest.approx(tin.demand_end_s, abs=DT)
    assert w1.end_s == pytest.approx(tout.start_s - DT, abs=DT / 10)
    assert w1.turn_demand_m_s2 == pytest.approx(0.5, abs=1e-12)

    # Bands and peaks by hand: before the turn zmp_y ≡ 0 (Gaussian tails at
    # 3.95 s are < 1e-50), during the settled turn ≡ 2 mm, after ≡ 0.
    assert w1.zmp_y_min_m == pytest.approx(0.002, abs=1e-12)
    assert w1.zmp_y_max_abs_m == pytest.approx(0.002, abs=1e-12)
    assert (tin.band_low_m, tin.band_high_m) == pytest.approx((0.0, 0.002), abs=1e-12)
    assert tin.peak_time_s == pytest.approx(4.6, abs=DT / 10)
    assert tin.peak_zmp_y_m == pytest.approx(0.002 - 0.030, abs=1e-12)
    assert tin.overshoot_m == pytest.approx(0.028, abs=1e-12)
    assert tout.peak_time_s == pytest.approx(8.7, abs=DT / 10)
    assert tout.peak_zmp_y_m == pytest.approx(0.025, abs=1e-12)
    assert tout.overshoot_m == pytest.approx(0.025 - 0.002, abs=1e-12)
    assert tin.flagged and tout.flagged

    # Roll: from the mean of the window before (0) to that after (−0.05) with
    # a peak of −0.055 at 4.8 s: 10 % overshoot; a linear 0.5 s ramp rises
    # 10→90 % in 0.4 s and enters the 2 % band at 98 % of the ramp.
    assert tin.roll_initial_rad == pytest.approx(0.0, abs=1e-15)
    assert tin.roll_final_rad == pytest.approx(-0.05, abs=1e-12)
    assert tin.roll_overshoot_pct == pytest.approx(10.0, abs=1e-6)
    assert tin.roll_peak_time_s == pytest.approx(4.8, abs=DT / 10)
    # Each crossing is taken at the next sample, so the difference is known to
    # one sample (1.5 dt: the crossings fall exactly on samples here, and
    # rounding may put them on either side).
    assert tin.roll_rise_time_s == pytest.approx(0.4, abs=1.5 * DT)
    # After the bump (tail below 2 % of 0.05 rad from 4.8 + 0.1·√ln(5) s) it settles.
    settle_after_bump = 4.8 + 0.1 * math.sqrt(math.log(0.005 / (0.02 * 0.05)))
    assert tin.start_s + tin.roll_settling_time_s == pytest.approx(settle_after_bump, abs=DT)
    assert tout.roll_overshoot_pct == pytest.approx(0.0, abs=1e-9)
    assert tout.start_s + tout.roll_settling_time_s == pytest.approx(8.0 + 0.98 * 0.5, abs=DT)


def test_overshoot_threshold_is_a_parameter():
    ts = _turn_timeseries()
    assert [f.kind for f in find_events(ts).flags] == ["overshoot", "overshoot"]
    # 28 mm and 23 mm beyond the band: a 25 mm threshold keeps only the turn-in.
    ev = find_events(ts, overshoot_threshold_m=0.025)
    assert [tr.flagged for tr in ev.transients] == [True, False]
    assert [f.time_s for f in ev.flags] == [pytest.approx(4.6, abs=DT / 10)]
    assert find_events(ts, overshoot_threshold_m=0.03).flags == []


def test_overshoot_flag_is_at_the_peak_and_outside_steady_windows():
    ev = find_events(_turn_timeseries())
    for flag, tr in zip(ev.flags, ev.transients):
        assert flag.kind == "overshoot"
        assert flag.time_s == tr.peak_time_s and flag.value == tr.overshoot_m
        assert tr.start_s <= flag.time_s <= tr.end_s
        assert not any(w.start_s <= flag.time_s <= w.end_s for w in ev.steady_windows)
        assert "\n" not in flag.message and "beyond the steady band" in flag.message


def test_peak_inside_band_is_zero_overshoot():
    ts = _turn_timeseries()
    t = ts["time_s"].to_numpy()
    ts["zmp_y_m"] = np.where((t >= 4.5) & (t <= 8.5), 0.002, 0.0) + 0.001 * np.exp(-(((t - 4.6) / 0.1) ** 2))
    ev = find_events(ts)
    # Peak 3 mm with the band [0, 2] mm: 1 mm beyond (exact by construction).
    assert ev.transients[0].overshoot_m == pytest.approx(0.001, abs=1e-12)
    ts["zmp_y_m"] = np.where((t >= 4.5) & (t <= 8.5), 0.002, 0.0)
    ev = find_events(ts)
    assert [tr.overshoot_m for tr in ev.transients] == [0.0, 0.0]
    assert ev.flags == []


def test_constant_demand_is_one_steady_window():
    t = np.arange(0, 5.0, DT)
    ts = pd.DataFrame(
        {
            "time_s": t,
            "turn_demand_m_s2": np.zeros_like(t),
            "zmp_y_m": 0.004 * np.sin(t),
            "roll_model_rad": np.zeros_like(t),
            "margin_m": np.full(t.size, 0.1),
            "lift_off": np.zeros(t.size, bool),
        }
    )
    ev = find_events(ts)
    assert ev.transients == [] and ev.flags == []
    (w,) = ev.steady_windows
    assert (w.start_s, w.end_s) == (t[0], t[-1])
    assert w.zmp_y_max_abs_m == pytest.approx(0.004 * np.abs(np.sin(t)).max(), rel=1e-12)


def test_steady_band_flag_one_per_episode():
    # Constant demand, ZMP held at -15 mm for 1.0-2.0 s and 3.0-3.5 s (a push):
    # two episodes beyond the ±10 mm band, each flagged once at its extreme.
    t = np.arange(0, 5.0, DT)
    zy = np.where((t >= 1.0) & (t < 2.0), -0.015, 0.0) + np.where((t >= 3.0) & (t < 3.5), 0.012, 0.0)
    ts = pd.DataFrame(
        {
            "time_s": t,
            "turn_demand_m_s2": np.zeros_like(t),
            "zmp_y_m": zy,
            "roll_model_rad": np.zeros_like(t),
            "margin_m": np.full(t.size, 0.1),
            "lift_off": np.zeros(t.size, bool),
        }
    )
    ev = find_events(ts)
    band = [f for f in ev.flags if f.kind == "steady_band"]
    assert [round(f.value, 6) for f in band] == [-0.015, 0.012]
    # episode edges to one sample (atol = DT)
    assert band[0].start_s == pytest.approx(1.0, abs=DT) and band[0].end_s == pytest.approx(2.0, abs=DT)
    assert find_events(ts, steady_band_m=0.02).flags == []


def test_log_starting_in_a_transient_has_an_edge_transient():
    ts = _turn_timeseries()
    ts = ts[ts["time_s"] >= 4.2].reset_index(drop=True)
    ev = find_events(ts)
    assert ev.transients[0].kind == "change"
    assert ev.transients[0].start_s == pytest.approx(4.2, abs=DT / 10)
    assert ev.transients[1].kind == "turn-out"


def test_short_pause_in_demand_is_part_of_the_transient():
    # Demand ramps to 0.25, pauses 0.3 s (< min_steady_s = 0.5 s), ramps on to 0.5.
    ts = _turn_timeseries()
    t = ts["time_s"].to_numpy()
    ts["turn_demand_m_s2"] = np.interp(t, [0, 4, 4.25, 4.55, 4.8, 8, 8.5, 12], [0, 0, .25, .25, .5, .5, 0, 0])
    ev = find_events(ts)
    assert [tr.kind for tr in ev.transients] == ["turn-in", "turn-out"]
    assert ev.transients[0].demand_end_s == pytest.approx(4.8, abs=DEFAULTS.smooth_s / 2 + 2 * DT)


def test_demand_blip_within_level_tolerance_is_no_transient():
    # A 20 ms, 0.02 m/s² blip of the demand in the middle of the turn: its rate
    # (~2 m/s³) fails the rate test, but the level stays within 0.05 m/s².
    ts = _turn_timeseries()
    t = ts["time_s"].to_numpy()
    ts["turn_demand_m_s2"] += np.interp(t, [6.0, 6.01, 6.02], [0.0, 0.02, 0.0])
    ev = find_events(ts)
    assert [tr.kind for tr in ev.transients] == ["turn-in", "turn-out"]
    # With a tighter level tolerance the blip is a (small) demand change.
    ev = find_events(ts, demand_level_tol_m_s2=0.01)
    assert [tr.kind for tr in ev.transients] == ["turn-in", "change", "turn-out"]


# --- margin and lift-off flags ------------------------------------------------


def test_margin_flags_one_per_episode():
    ts = _turn_timeseries()
    t = ts["time_s"].to_numpy()
    margin = np.full(t.size, 0.12)
    # Episode 1: 1.00–1.20 s below 50 mm, chattering across the threshold
    # every other sample in 1.10–1.15 s; minimum 20 mm at 1.05 s.
    e1 = (t >= 1.0) & (t < 1.2)
    margin[e1] = 0.04
    chatter = (t >= 1.10) & (t < 1.15) & (np.arange(t.size) % 2 == 0)
    margin[chatter] = 0.06
    margin[np.argmin(np.abs(t - 1.05))] = 0.02
    # Episode 2: 2.0–2.5 s, 1 s after episode 1, and one NaN sample (no net normal force) at 3 s.
    margin[(t >= 2.0) & (t < 2.5)] = 0.045
    margin[np.argmin(np.abs(t - 3.0))] = np.nan
    ts["margin_m"] = margin
    ev = find_events(ts, margin_threshold_m=0.05)
    flags = [f for f in ev.flags if f.kind == "margin"]
    assert len(flags) == 3
    f1, f2, f3 = flags
    assert (f1.start_s, f1.end_s) == pytest.approx((1.0, 1.199), abs=DT / 10)
    assert f1.time_s == pytest.approx(1.05, abs=DT / 10) and f1.value == pytest.approx(0.02)
    assert (f2.start_s, f2.end_s) == pytest.approx((2.0, 2.499), abs=DT / 10)
    assert f2.value == pytest.approx(0.045)
    assert math.isnan(f3.value) and "undefined" in f3.message
    # Without merging, the chatter splits episode 1 into many flags.
    many = [f for f in find_events(ts, margin_threshold_m=0.05, merge_gap_s=0.0).flags if f.kind == "margin"]
    assert len(many) > 10


def test_margin_threshold_defaults_to_analysis_options():
    ts = _turn_timeseries()
    ts["margin_m"] = 0.07

    class Options:  # only the two thresholds are read
        overshoot_threshold_m = 0.01
        margin_threshold_m = 0.08

    class AnalysisLike:
        timeseries = ts
        options = Options()

    assert [f.kind for f in find_events(ts).flags if f.kind == "margin"] == []
    assert [f.kind for f in find_events(AnalysisLike()).flags if f.kind == "margin"] == ["margin"]
    assert find_events(AnalysisLike()).parameters["margin_threshold_m"] == 0.08


def test_lift_off_flag_grouped_with_force_value():
    ts = _turn_timeseries()
    t = ts["time_s"].to_numpy()
    lift = (t >= 10.0) & (t < 10.05)
    ts["lift_off"] = lift
    fz = np.full(t.size, 160.0)
    fz[lift] = -3.0
    fz[np.argmin(np.abs(t - 10.02))] = -7.5
    ts["fz_right_N"] = fz
    ev = find_events(ts)
    (flag,) = [f for f in ev.flags if f.kind == "lift_off"]
    assert flag.value == -7.5 and flag.unit == "N"
    assert flag.time_s == pytest.approx(10.02, abs=DT / 10)
    assert "right" in flag.message and "left" not in flag.message


def test_flags_sorted_and_json_ready():
    ts = _turn_timeseries()
    ts.loc[ts["time_s"].between(6.0, 6.1), "margin_m"] = np.nan
    ev = find_events(ts)
    times = [f.time_s for f in ev.flags]
    assert times == sorted(times)
    text = json.dumps(ev.to_dict(), allow_nan=False)  # NaN must have become null
    back = json.loads(text)
    assert set(back) == {"steady_windows", "transients", "flags", "parameters", "verdict", "closest_to_tipping"}
    assert back["transients"][0]["peak_zmp_y_m"] == pytest.approx(-0.028)
    tables = ev.to_pandas()
    assert list(tables["transients"]["kind"]) == ["turn-in", "turn-out"]
    assert len(tables["flags"]) == len(ev.flags)


def test_bad_parameters_raise():
    with pytest.raises(ValueError, match="min_steady_s"):
        find_events(_turn_timeseries(), min_steady_s=-1)
    with pytest.raises(ValueError, match="zmp_y_m"):
        find_events(_turn_timeseries().drop(columns="zmp_y_m"))
    with pytest.raises(TypeError):
        find_events(42)
    with pytest.raises(ValueError, match="settle_s"):
        EventOptions(settle_s=math.nan)


# --- options -----------------------------------------------------------------


def test_options_object_and_keywords_are_the_same_thresholds():
    # The hand-built turn overshoots its band by 28 mm (turn-in) and 23 mm
    # (turn-out): a 25 mm threshold flags only the turn-in, however it is given.
    ts = _turn_timeseries()
    by_object = find_events(ts, EventOptions(overshoot_threshold_m=0.025))
    by_keyword = find_events(ts, overshoot_threshold_m=0.025)
    assert [tr.flagged for tr in by_object.transients] == [True, False]
    assert [tr.flagged for tr in by_keyword.transients] == [True, False]
    assert by_object.parameters == by_keyword.parameters
    assert by_object.parameters["overshoot_threshold_m"] == 0.025
    # Keywords override a given options object.
    both = find_events(ts, EventOptions(overshoot_threshold_m=0.025), overshoot_threshold_m=0.03)
    assert both.flags == []


def test_explicit_options_are_used_as_given_and_none_keeps_the_analysis_value():
    # A margin of 70 mm throughout: flagged below an 80 mm threshold (the
    # analysis's), not below the 50 mm default.
    ts = _turn_timeseries()
    ts["margin_m"] = 0.07

    class Options:
        margin_threshold_m = 0.08

    class AnalysisLike:
        timeseries = ts
        options = Options()

    def margin_flags(ev):
        return [f for f in ev.flags if f.kind == "margin"]

    assert len(margin_flags(find_events(AnalysisLike()))) == 1
    assert len(margin_flags(find_events(AnalysisLike(), margin_threshold_m=None))) == 1
    assert margin_flags(find_events(AnalysisLike(), EventOptions())) == []
    assert margin_flags(find_events(AnalysisLike(), margin_threshold_m=0.06)) == []


def test_unknown_option_and_wrong_options_type_raise():
    ts = _turn_timeseries()
    with pytest.raises(TypeError, match="overshot_threshold_m"):
        find_events(ts, overshot_threshold_m=0.02)
    with pytest.raises(TypeError, match="EventOptions"):
        find_events(ts, 0.02)  # the overshoot threshold is no longer positional


def test_event_parameters_are_the_documented_ones():
    # summary.json's event_parameters: the fifteen names the output documents,
    # in this order (the turn-kind tolerance straight_tol_m_s2 is not among them).
    assert list(find_events(_turn_timeseries()).parameters) == [
        "overshoot_threshold_m", "margin_threshold_m", "demand_rate_tol_m_s3", "demand_level_tol_m_s2",
        "min_steady_s", "settle_s", "smooth_s", "merge_gap_s", "settling_threshold", "rise_time_limits",
        "min_roll_step_rad", "steady_band_m", "roll_residual_threshold_rad", "filtered_threshold_m",
        "disturbance_roll_rate_rad_s",
    ]


# --- summary -----------------------------------------------------------------


def test_summary_fields():
    ts = _turn_timeseries()
    ts["zmp_x_m"] = -0.12

    class Log:
        path = Path("/data/run7.csv")
        metadata = {"scenario": "turning", "note": "x & y"}
        name = "run7"

    class Robot:
        name = "pr1"

    class AnalysisLike:
        timeseries = ts
        log = Log()
        robot = Robot()
        name = "run7"

        class options:  # noqa: N801 - stands in for AnalysisOptions
            overshoot_threshold_m = 0.01
            margin_threshold_m = 0.05

        def options_dict(self):
            return {"solver": "newton-euler", "overshoot_threshold_m": 0.01, "margin_threshold_m": 0.05}

    a = AnalysisLike()
    ev = find_events(a)
    s = build_summary(a, ev)
    json.dumps(s, allow_nan=False)
    for key in ("log", "samples", "duration_s", "solver", "zmp_y_m", "min_margin_m", "steady_windows",
                "transients", "flags", "metadata", "options"):
        assert key in s
    assert s["log"] == "run7" and s["samples"] == len(ts) and s["solver"] == "newton-euler"
    assert s["duration_s"] == pytest.approx(12.0, abs=1e-9)
    # lengths are rounded to 0.1 µm in the summary
    assert s["zmp_y_m"] == {"min": round(ts["zmp_y_m"].min(), 7), "max": round(ts["zmp_y_m"].max(), 7)}
    assert s["min_margin_m"] == pytest.approx(0.12)
    assert s["max_overshoot_m"] == pytest.approx(0.028, abs=1e-12)
    assert s["steady_zmp_y_max_abs_m"] == pytest.approx(0.002, abs=1e-12)
    assert s["flag_counts"] == {"overshoot": 2, "steady_band": 0, "margin": 0, "lift_off": 0, "filtered_content": 0,
                                "roll_residual": 0}
    assert s["metadata"]["note"] == "x & y"
    for w in s["steady_windows"]:
        assert {"start_s", "end_s", "zmp_y_max_abs_m"} <= set(w)
    for tr in s["transients"]:
        assert {"start_s", "end_s", "peak_time_s", "peak_zmp_y_m", "overshoot_m", "flagged"} <= set(tr)
    for f in s["flags"]:
        assert {"kind", "time_s", "value", "message"} <= set(f)


# --- acceptance on the bundled logs ---------------------------------------------


def _bundled(name, solver="newton-euler"):
    from zmp_analysis.analysis.pipeline import analyze

    return analyze(ROOT / "logs" / name, solver=solver)


@pytest.mark.parametrize("solver", ["newton-euler", pytest.param("exudyn", marks=pytest.mark.slow)])
def test_turning_default_flags_each_turn_transient(solver):
    analysis = _bundled("turning_default.csv", solver)
    ev = find_events(analysis)
    # The scenario ramps the yaw rate up over 3–4 s and down over 8–9 s
    # (controller/simulation.py, scenario 'turning'); the smooth-step ramps start and end
    # with zero slope, so the detected edges lie inside these intervals
    # (up to the smoothing half-length).
    assert [tr.kind for tr in ev.transients] == ["turn-in", "turn-out"]
    tin, tout = ev.transients
    pad = DEFAULTS.smooth_s / 2
    assert 3.0 - pad <= tin.start_s and tin.demand_end_s <= 4.0 + pad
    assert 8.0 - pad <= tout.start_s and tout.demand_end_s <= 9.0 + pad
    over = [f for f in ev.flags if f.kind == "overshoot"]
    assert len(over) == 2
    for flag, tr in zip(over, ev.transients):
        assert tr.flagged and tr.start_s <= flag.time_s <= tr.end_s
        assert not any(w.start_s <= flag.time_s <= w.end_s for w in ev.steady_windows)
    # The paper's steady band: |zmp_y| <= 10 mm wherever the demand is steady.
    assert len(ev.steady_windows) == 3
    for w in ev.steady_windows:
        assert w.zmp_y_max_abs_m <= 0.01
    assert [f.kind for f in ev.flags] == ["overshoot", "overshoot"]


def test_turning_conventional_steady_offset_is_h_v_omega_over_g():
    analysis = _bundled("turning_conventional.csv")
    ev = find_events(analysis)
    robot = analysis.robot
    turn = [w for w in ev.steady_windows if abs(w.turn_demand_m_s2) > 0.1]
    assert len(turn) == 1
    w = turn[0]
    # Reference from the log's own wheel speeds (not the replay): v = r(ωL+ωR)/2,
    # ω = r(ωR−ωL)/b, averaged over the steady window; h is the robot's COM height.
    s = analysis.log.samples
    inside = s["time_s"].between(w.start_s, w.end_s)
    r, b = robot.wheel_radius_m, robot.track_m
    v = r * (s.loc[inside, "wheel_left_rad_s"] + s.loc[inside, "wheel_right_rad_s"]) / 2
    omega = r * (s.loc[inside, "wheel_right_rad_s"] - s.loc[inside, "wheel_left_rad_s"]) / b
    g = 9.81
    h = robot.com_height_m
    v_omega = float(np.mean(v * omega))
    reference = -h * v_omega / g  # centrifugal load moves the ZMP out of the (left) turn, to −y
    zmp = w.zmp_y_mean_m
    # 1) "about h·v·ω/g": within 15 %. The PD controller of the conventional
    #    scheme is a finite stiffness; the body leans OUT of the turn by the
    #    logged roll θ (≈ +0.35°), which moves the COM a further h·sinθ ≈ 3 mm
    #    (10 % of the offset) to −y.
    assert zmp == pytest.approx(reference, rel=0.15)
    # 2) With that lean: −h(vω/g·cosθ + sinθ) within 1 mm. What remains is
    #    neglected by the point-mass formula: the gyroscopic roll moment of the
    #    spinning wheels precessing with ω, and that only the upper body leans
    #    (estimated well below 1 mm).
    theta = float(np.mean(s.loc[inside, "roll_rad"]))
    assert zmp == pytest.approx(-h * (v_omega / g * math.cos(theta) + math.sin(theta)), abs=1e-3)
    assert isinstance(ev, Events)
    # The report shows the offset: one steady_band flag inside the turn window,
    # none elsewhere (the straight windows stay centred).
    band = [f for f in ev.flags if f.kind == "steady_band"]
    assert len(band) == 1
    assert w.start_s <= band[0].start_s <= band[0].end_s <= w.end_s
    assert band[0].value < -0.01


def test_noisy_turning_log_keeps_its_windows():
    # Three times the nominal sensor noise of controller/simulation.py on every logged
    # signal: rate blips must not split the steady windows. The yaw ramps of
    # the scenario span 3–4 s and 8–9 s; the smoothing half-length and the
    # noise move the detected edges by a few samples only (0.1 s allowed).
    from zmp_analysis.analysis.pipeline import analyze
    from zmp_analysis.controller.simulation import SimulationOptions, simulate

    log = simulate("turning", SimulationOptions(noise=3.0, seed=1))
    ev = find_events(analyze(log, solver="newton-euler"))
    assert [tr.kind for tr in ev.transients] == ["turn-in", "turn-out"]
    assert len(ev.steady_windows) == 3
    tin, tout = ev.transients
    assert 2.9 <= tin.start_s and tin.demand_end_s <= 4.1
    assert 7.9 <= tout.start_s and tout.demand_end_s <= 9.1
    assert [f.kind for f in ev.flags] == ["overshoot", "overshoot"]
