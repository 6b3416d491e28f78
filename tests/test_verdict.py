"""The verdict, the closest-to-tipping instant, the severity order and unclipped figure legends.

References: the verdict rule of docs/outputs.md, the geometry of a triangle worked
by hand (the bundled robot's contact points: front wheels at x = 0, y = ±0.2 m,
rear wheel at x = −0.6 m), and matplotlib's own layout (legend extents against the
figure's bounding box).
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from zmp_analysis.analysis.events import FLAG_KINDS, Flag, find_events
from zmp_analysis.analysis.verdict import SEVERITY, by_severity, closest_to_tipping, verdict_of

# The bundled robot's contact triangle [m].
LEFT, RIGHT, REAR = (0.0, 0.2), (0.0, -0.2), (-0.6, 0.0)


def _flag(kind: str, time_s: float = 1.0, value: float = 0.0) -> Flag:
    return Flag(kind=kind, time_s=time_s, value=value, message=kind, start_s=time_s - 0.1, end_s=time_s + 0.1,
                unit="m")


def _timeseries(zmp_x, zmp_y, t=None) -> pd.DataFrame:
    """A timeseries on the bundled triangle with the given ZMP path; margin from the
    hand-computed edge distances (front edge: −x; sides: by the line through two wheels)."""
    zmp_x, zmp_y = np.asarray(zmp_x, dtype=float), np.asarray(zmp_y, dtype=float)
    n = zmp_x.size
    t = np.arange(n) * 0.01 if t is None else t
    # Side edges: the lines x ∓ 3y + 0.6 = 0 through (0, ±0.2) and (−0.6, 0); distance
    # (x ∓ 3y + 0.6)/√10 = (0.2·(x + 0.6) ∓ 0.6·y)/√(0.6² + 0.2²), positive inside.
    side_left = (0.2 * (zmp_x + 0.6) - 0.6 * zmp_y) / math.hypot(0.6, 0.2)
    side_right = (0.2 * (zmp_x + 0.6) + 0.6 * zmp_y) / math.hypot(0.6, 0.2)
    margin = np.minimum(np.minimum(-zmp_x, side_left), side_right)
    cols = {"time_s": t, "zmp_x_m": zmp_x, "zmp_y_m": zmp_y, "margin_m": margin, "lift_off": margin < 0,
            "roll_model_rad": np.zeros(n), "turn_demand_m_s2": np.zeros(n),
            "fz_left_N": np.full(n, 200.0), "fz_right_N": np.full(n, 200.0), "fz_rear_N": np.full(n, 100.0)}
    for name, (x, y) in zip(("left", "right", "rear"), (LEFT, RIGHT, REAR)):
        cols[f"contact_{name}_x_m"], cols[f"contact_{name}_y_m"] = np.full(n, x), np.full(n, y)
    return pd.DataFrame(cols)


def test_verdict_rule():
    # docs/outputs.md: unsafe for lift-off or a negative/undefined margin, marginal for
    # any other flag, safe for none.
    assert verdict_of([]) == "safe"
    assert verdict_of([_flag("overshoot"), _flag("overshoot")]) == "marginal"
    assert verdict_of([_flag("margin", value=0.01)]) == "marginal"  # low, but inside the triangle
    assert verdict_of([_flag("overshoot"), _flag("margin", value=-0.0066)]) == "unsafe"
    assert verdict_of([_flag("margin", value=math.nan)]) == "unsafe"  # no net normal force
    assert verdict_of([_flag("steady_band"), _flag("lift_off", value=-4.5)]) == "unsafe"


def test_flags_by_severity_then_time():
    flags = [_flag("roll_residual", 0.5), _flag("overshoot", 2.0), _flag("lift_off", 3.0), _flag("overshoot", 1.0),
             _flag("margin", 2.5), _flag("filtered_content", 0.1), _flag("steady_band", 0.2)]
    got = [(f.kind, f.time_s) for f in by_severity(flags)]
    assert got == [("lift_off", 3.0), ("margin", 2.5), ("overshoot", 1.0), ("overshoot", 2.0),
                   ("steady_band", 0.2), ("filtered_content", 0.1), ("roll_residual", 0.5)]
    assert sorted(SEVERITY) == sorted(FLAG_KINDS)  # every kind has a rank


@pytest.mark.parametrize(
    "point, edge, margin",
    [
        # 10 mm behind the front axle: the front edge, named after the rear wheel it lifts.
        ((-0.01, 0.0), "rear", 0.01),
        # 6.6 mm ahead of it (outside): the same edge, margin negative.
        ((0.0066, 0.0), "rear", -0.0066),
        # Near the right-hand side (y < 0): the edge right–rear, opposite the left wheel;
        # distance (0.2·(x + 0.6) + 0.6·y)/√0.4 by hand.
        ((-0.3, -0.09), "left", (0.2 * 0.3 - 0.6 * 0.09) / math.hypot(0.6, 0.2)),
        ((-0.3, 0.09), "right", (0.2 * 0.3 - 0.6 * 0.09) / math.hypot(0.6, 0.2)),
    ],
)
def test_closest_edge_from_the_contact_points(point, edge, margin):
    x = np.array([-0.2, point[0], -0.2])
    y = np.array([0.0, point[1], 0.0])
    closest = closest_to_tipping(_timeseries(x, y))
    assert closest.edge == edge
    # Exact arithmetic on a few floats: 1e-12 m is far below any distance here.
    assert closest.margin_m == pytest.approx(margin, abs=1e-12)
    assert closest.time_s == pytest.approx(0.01) and closest.zmp_x_m == point[0] and closest.zmp_y_m == point[1]
    assert closest.phase is None  # no v_m_s in this timeseries


def test_closest_phase_and_undefined_margin():
    ts = _timeseries(np.linspace(-0.2, -0.02, 101), np.zeros(101))
    ts["v_m_s"] = 1.0 - 0.5 * ts["time_s"]  # decelerating at 0.5 m/s², ten times the 0.05 m/s² tolerance
    assert closest_to_tipping(ts).phase == "braking"
    ts["v_m_s"] = 1.0
    assert closest_to_tipping(ts).phase == "steady"  # no transient given
    ts["margin_m"] = np.nan
    assert closest_to_tipping(ts) is None


def _every_flag_kind_events(ts):
    events = find_events(ts)
    t0 = float(ts["time_s"].iloc[len(ts) // 2])
    flags = [_flag(kind, t0 + 0.01 * k, -0.001) for k, kind in enumerate(FLAG_KINDS)]
    return dataclasses.replace(events, flags=flags, verdict=verdict_of(flags))


def _legends(fig):
    out = list(fig.legends)
    out += [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    return out


def test_no_legend_is_clipped():
    # Every figure of a report, with a flag of every kind (the longest legends),
    # drawn: every legend's extent lies inside the figure's (1 px for rounding).
    from zmp_analysis.reporting import figures

    n = 401
    t = np.arange(n) * 0.01
    ts = _timeseries(-0.1 + 0.09 * np.sin(t), 0.03 * np.sin(3 * t), t)
    ts["v_m_s"] = 1.0
    ts["tau_Nm"] = ts["tau_id_Nm"] = np.sin(t)
    ts["roll_logged_rad"] = 0.01 * np.sin(t)
    ts["actuator_left_m"], ts["actuator_right_m"] = 0.01 * np.sin(t), -0.01 * np.sin(t)
    ts["actuator_force_left_N"], ts["actuator_force_right_N"] = 100 + np.sin(t), 100 - np.sin(t)
    events = _every_flag_kind_events(ts)
    assert {f.kind for f in events.flags} == set(FLAG_KINDS)
    drawn = [figures.draw_zmp(ts, events, 0.01), figures.draw_forces(ts, events), figures.draw_roll(ts, events),
             figures.draw_margin(ts, events), figures.draw_support(SimpleNamespace(timeseries=ts), events, 0.01)]
    for fig in drawn:
        fig.canvas.draw()
        box = fig.bbox
        legends = _legends(fig)
        assert legends, fig.axes[0].get_title()
        for legend in legends:
            ext = legend.get_window_extent()
            assert (ext.x0 >= box.x0 - 1 and ext.y0 >= box.y0 - 1 and ext.x1 <= box.x1 + 1
                    and ext.y1 <= box.y1 + 1), (fig.axes[0].get_title(), ext, box)
    zmp_labels = [t.get_text() for t in drawn[0].legends[0].get_texts()]
    assert all(f"{kind} flag" in zmp_labels for kind in FLAG_KINDS)
