"""The analysis behaves as pandas users expect: a time index, short reprs.

References: the log's own time column (the index must equal it) and the
events' own fields (each repr must show them); nothing is compared with a
stored result.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from zmp_analysis import analyze  # noqa: E402

LOG = Path(__file__).resolve().parents[1] / "logs" / "turning_default.csv"


@pytest.fixture(scope="module")
def analysis():
    return analyze(LOG, solver="newton-euler")


def test_timeseries_is_indexed_by_time(analysis):
    ts = analysis.timeseries
    assert ts.index.name == "time_s"
    np.testing.assert_array_equal(ts.index.to_numpy(), ts["time_s"].to_numpy())
    # a plot of one column is drawn against seconds, not the sample number
    ax = ts["zmp_y_m"].plot()
    x = ax.get_lines()[0].get_xdata()
    plt.close(ax.figure)
    assert float(x[-1]) == pytest.approx(12.0) and len(x) == len(ts)
    # label-based selection by time works
    assert ts.loc[3.74, "zmp_y_m"] == ts["zmp_y_m"].min()
    # the same object on every access (no copy per call)
    assert analysis.timeseries is ts


def test_streamed_timeseries_is_indexed_by_time():
    a = analyze(LOG, solver="newton-euler", chunk_samples=4000)
    ts = a.timeseries
    assert a.streamed and ts.index.name == "time_s"
    np.testing.assert_array_equal(ts.index.to_numpy(), ts["time_s"].to_numpy())


def test_reprs_are_short_and_say_what_matters(analysis):
    ev = analysis.events
    lines = [repr(analysis), repr(ev), *map(repr, ev.flags), *map(repr, ev.steady_windows),
             *map(repr, ev.transients), repr(ev.closest_to_tipping)]
    for text in lines:
        assert "\n" not in text and len(text) <= 200, text
    assert repr(ev).startswith(f"Events({ev.verdict}: {len(ev.flags)} flag(s)")
    flag = ev.flags[0]
    assert repr(flag) == f"Flag({flag.kind} at {flag.time_s:.3f} s: {flag.value * 1e3:.1f} mm)"
    tr = ev.transients[0]
    assert tr.kind in repr(tr) and f"{tr.peak_zmp_y_m * 1e3:+.1f} mm" in repr(tr)
    closest = ev.closest_to_tipping
    assert f"{closest.margin_m * 1e3:.1f} mm ({closest.edge} edge)" in repr(closest)
