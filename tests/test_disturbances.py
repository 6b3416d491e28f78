"""Transients from disturbances: the roll moves although the turning demand is constant.

References: a hand-built record whose push edges are known by construction,
and the push times written in the bundled push log's metadata by the
simulation (not by the event code). The turning logs, which have no
disturbance, must keep exactly the transients of the turning demand.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from zmp_analysis import analyze
from zmp_analysis.analysis.events import find_events

LOGS = Path(__file__).resolve().parents[1] / "logs"
DT = 0.001


def _pushed_record(push_at=(3.0, 7.0), lean_rad=0.02):
    """12 s of constant (zero) demand at 1 kHz. At each push time the roll
    leans by ``lean_rad`` (smooth step over ~0.6 s) and returns at the second;
    the ZMP swings by 30 mm at the middle of each roll step and sits at -5 mm
    between."""
    t = np.round(np.arange(0.0, 12.0 + DT / 2, DT), 9)
    on, off = push_at
    step = 0.5 * (np.tanh((t - on - 0.3) / 0.1) - np.tanh((t - off - 0.3) / 0.1))
    roll = lean_rad * step
    zy = -0.005 * step + 0.030 * np.exp(-(((t - on - 0.3) / 0.1) ** 2)) - 0.030 * np.exp(-(((t - off - 0.3) / 0.1) ** 2))
    return pd.DataFrame({
        "time_s": t, "turn_demand_m_s2": np.zeros_like(t), "zmp_y_m": zy, "roll_model_rad": roll,
        "margin_m": np.full(t.size, 0.12), "lift_off": np.zeros(t.size, dtype=bool),
    })


def _tiles(ev, t_end, dt=DT):
    """Windows and transients cover the record once, in order, without gaps."""
    spans = sorted([(w.start_s, w.end_s) for w in ev.steady_windows] + [(tr.start_s, tr.end_s) for tr in ev.transients])
    assert spans[0][0] == 0.0 and spans[-1][1] == pytest.approx(t_end)
    for (_, a_end), (b_start, _) in zip(spans, spans[1:]):
        assert b_start == pytest.approx(a_end + dt, abs=1e-9)


def test_a_push_is_a_disturbance_transient_with_an_overshoot():
    ts = _pushed_record()
    ev = find_events(ts)
    kinds = [tr.kind for tr in ev.transients]
    assert kinds == ["disturbance", "disturbance"]
    first, second = ev.transients
    # each starts before its push edge's ZMP peak and lasts past the settling of the roll
    assert first.start_s < 3.3 < first.end_s and second.start_s < 7.3 < second.end_s
    # the peak is the Gaussian's centre, moved a few ms by the -5 mm step under it
    assert first.peak_time_s == pytest.approx(3.3, abs=0.01) and second.peak_time_s == pytest.approx(7.3, abs=0.01)
    # bands from the neighbouring steady windows: 0 before, -5 mm while leaning
    assert first.band_low_m == pytest.approx(-0.005, abs=1e-4) and first.band_high_m == pytest.approx(0.0, abs=1e-4)
    assert [f.kind for f in ev.flags] == ["overshoot", "overshoot"]
    assert ev.flags[0].message.startswith("disturbance ")
    _tiles(ev, 12.0)


def test_without_the_roll_test_a_push_is_a_steady_band_excursion():
    ev = find_events(_pushed_record(), disturbance_roll_rate_rad_s=math.inf)
    assert ev.transients == [] and {f.kind for f in ev.flags} == {"steady_band"}


def test_a_slow_lean_below_the_rate_is_no_disturbance():
    # 0.02 rad over ~0.6 s peaks near 0.1 rad/s; 0.002 rad stays at 0.01 rad/s, below 0.02 rad/s
    ev = find_events(_pushed_record(lean_rad=0.002))
    assert [tr.kind for tr in ev.transients] == []


def test_mirror_image_gives_the_same_disturbances():
    ts = _pushed_record()
    mirrored = ts.assign(zmp_y_m=-ts["zmp_y_m"], roll_model_rad=-ts["roll_model_rad"])
    a, b = find_events(ts), find_events(mirrored)
    assert [(tr.start_s, tr.end_s, tr.overshoot_m) for tr in a.transients] == \
        [(tr.start_s, tr.end_s, tr.overshoot_m) for tr in b.transients]


def test_bundled_push_log_has_a_disturbance_at_each_push_edge():
    a = analyze(LOGS / "push_default.csv", solver="newton-euler")
    meta = a.log.metadata
    start, end = float(meta["push_start_s"]), float(meta["push_end_s"])
    ev = a.events
    pushed = [tr for tr in ev.transients if tr.kind == "disturbance"]
    assert len(pushed) == 2
    for tr, edge in zip(pushed, (start, end)):
        # the roll test fires within the push edge's first 0.1 s (the onset
        # walks back to the last quiet sample, within the smoothing window)
        assert tr.start_s <= edge + 0.1 and tr.end_s > edge + 1.0
        assert tr.start_s <= tr.peak_time_s <= tr.end_s and tr.flagged
    # the excursions are overshoot flags now, not steady-band ones at the edges
    assert [f.kind for f in ev.flags_by_severity()][:2] == ["overshoot", "overshoot"]
    _tiles(ev, 8.0, dt=0.002)  # the push log is sampled at 500 Hz


@pytest.mark.parametrize("name", ["turning_default.csv", "turning_conventional.csv"])
def test_turning_logs_have_no_disturbance(name):
    ev = analyze(LOGS / name, solver="newton-euler").events
    assert [tr.kind for tr in ev.transients] == ["turn-in", "turn-out"]
