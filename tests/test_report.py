"""HTML/PNG/CSV/JSON report of one log (zmp_analysis.reporting.report, .figures, .html)."""

import base64
import html
import json
import os
import re

import numpy as np
import pandas as pd
import pytest

from zmp_analysis.reporting import figures, report
from zmp_analysis.analysis.events import find_events
from zmp_analysis.io.logfile import LogData
from zmp_analysis.analysis.pipeline import analyze
from zmp_analysis.reporting.report import REPORT_FILES, decimate, write_report
from zmp_analysis.controller.simulation import SimulationOptions, simulate

HOSTILE = {
    "note": "<script>alert(1)</script>",
    "a&b": "x & y < z",
    "provenance": "see https://example.org/paper?id=1&v=2",
    "quote": 'say "hi" \'there\'',
}


@pytest.fixture(scope="module")
def turning():
    """A short turning run (6 s at 200 Hz) with hostile metadata, analysed."""
    log = simulate("turning", SimulationOptions(duration_s=6.0, rate_hz=200.0))
    log = LogData.from_frame(log.samples, {**log.metadata, **HOSTILE})
    analysis = analyze(log, solver="newton-euler")
    return analysis, find_events(analysis)


@pytest.fixture(scope="module")
def written(turning, tmp_path_factory):
    """The turning run's report, written once for the tests that only read it."""
    analysis, events = turning
    out = tmp_path_factory.mktemp("report")
    return out, write_report(analysis, events, out)


def _pages(path):
    return path.read_text(encoding="utf-8")


def test_report_files(turning, written):
    analysis, events = turning
    tmp_path, page = written
    assert page == tmp_path / "turning" / "report.html"
    for name in REPORT_FILES:
        assert (page.parent / name).is_file(), name
    # Nothing else is left in the output directory (no temporary directories).
    assert [p.name for p in tmp_path.iterdir()] == ["turning"]

    ts = pd.read_csv(page.parent / "timeseries.csv")
    for col in ("time_s", "fz_left_N", "fz_right_N", "fz_rear_N", "zmp_x_m", "zmp_y_m", "margin_m"):
        assert col in ts.columns
    assert len(ts) == len(analysis.timeseries)
    # %.9g keeps nine significant digits: ZMP to ~1e-10 m.
    np.testing.assert_allclose(ts["zmp_y_m"], analysis.timeseries["zmp_y_m"], rtol=1e-8, atol=1e-12)

    s = json.loads((page.parent / "summary.json").read_text())
    assert s["log"] == "turning" and s["samples"] == len(analysis.timeseries) and s["solver"] == "newton-euler"
    # summary.json rounds lengths to 0.1 µm: half of that is the most a value may move.
    assert s["zmp_y_m"]["min"] == pytest.approx(analysis.timeseries["zmp_y_m"].min(), rel=0, abs=5e-8)
    assert s["zmp_y_m"]["max"] == pytest.approx(analysis.timeseries["zmp_y_m"].max(), rel=0, abs=5e-8)
    assert s["min_margin_m"] == pytest.approx(analysis.timeseries["margin_m"].min(), rel=0, abs=5e-8)
    assert len(s["transients"]) == len(events.transients) and len(s["flags"]) == len(events.flags)
    assert s["metadata"]["note"] == HOSTILE["note"]  # JSON keeps the raw text; only HTML escapes


def test_report_html_is_self_contained(turning, written):
    analysis, events = turning
    page = written[1]
    text = _pages(page)
    assert "http://" not in text.lower() and "https://" not in text.lower()
    assert "<script" not in text.lower() and "<link" not in text.lower() and "@import" not in text
    # Every src is an embedded PNG: each figure identical to the file written beside it, the
    # pose snapshots (one at least: a flag's instant or the largest |ZMP y|) only embedded.
    poses = re.findall(r'src="([^"]*)"', text[text.index('id="poses"'):text.index('id="zmp"')])
    assert len(poses) >= 1
    for src in poses:
        assert base64.b64decode(src.split(",", 1)[1], validate=True)[:8] == b"\x89PNG\r\n\x1a\n"
    srcs = [s for s in re.findall(r'src="([^"]*)"', text) if s not in poses]
    assert len(srcs) == 6
    for src, name in zip(srcs, ("zmp.png", "forces.png", "roll.png", "support.png", "margin.png", "spectrum.png")):
        assert src.startswith("data:image/png;base64,")
        data = base64.b64decode(src.split(",", 1)[1], validate=True)
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        assert data == (page.parent / name).read_bytes()
    # Summary and flags come before the figures.
    assert text.index('id="summary"') < text.index('id="flags"') < text.index('id="zmp"')


def test_report_html_escapes_metadata(turning, written):
    analysis, events = turning
    page = written[1]
    text = _pages(page)
    assert "<script>alert(1)</script>" not in text
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in text
    assert "x &amp; y &lt; z" in text and "a&amp;b" in text
    assert 'say "hi"' not in text  # quotes escaped too (safe inside attributes)
    # What a reader sees is the metadata unchanged.
    shown = html.unescape(text)
    for key, value in HOSTILE.items():
        assert f"<td>{key}</td><td>{value}</td>" in shown


def test_report_flags_listed(turning, written):
    analysis, events = turning
    page = written[1]
    shown = html.unescape(_pages(page))
    assert events.flags, "the turning run overshoots at its turn-in"
    for flag in events.flags:
        assert flag.message in shown


def test_failed_write_keeps_previous_report(turning, tmp_path, monkeypatch):
    analysis, events = turning
    page = write_report(analysis, events, tmp_path)
    before = {p.name: p.read_bytes() for p in page.parent.iterdir()}

    def broken(*args, **kwargs):
        raise RuntimeError("disk full (simulated)")

    # Fail in the middle: after the ZMP and force figures, before the rest.
    monkeypatch.setattr(figures, "fig_roll", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        write_report(analysis, events, tmp_path)
    assert [p.name for p in tmp_path.iterdir()] == ["turning"]
    assert {p.name: p.read_bytes() for p in page.parent.iterdir()} == before


def test_failed_first_write_leaves_nothing(turning, tmp_path, monkeypatch):
    analysis, events = turning
    def broken(*args, **kwargs):
        raise OSError("no space left on device (simulated)")

    # Fail at the very end: every other file is already in the temporary directory.
    monkeypatch.setattr(report, "render_report", broken)
    with pytest.raises(OSError):
        write_report(analysis, events, tmp_path / "out")
    assert list((tmp_path / "out").iterdir()) == []


def test_rewrite_replaces_report(turning, tmp_path):
    analysis, events = turning
    page = write_report(analysis, events, tmp_path)
    (page.parent / "stale.txt").write_text("from an older version")
    write_report(analysis, find_events(analysis, overshoot_threshold_m=1.0), tmp_path)
    assert not (page.parent / "stale.txt").exists()
    assert json.loads((page.parent / "summary.json").read_text())["flag_counts"]["overshoot"] == 0
    assert [p.name for p in tmp_path.iterdir()] == ["turning"]


def test_report_name_is_safe():
    # Names come from file stems or metadata; they must stay one directory level.
    assert report.safe_name("../../etc/x y") == "_.._etc_x_y"
    assert report.safe_name("...") == "log"
    assert report.safe_name("run-7_a.b") == "run-7_a.b"


def test_swap_failure_restores_previous_report(turning, tmp_path, monkeypatch):
    analysis, events = turning
    page = write_report(analysis, events, tmp_path)
    before = (page.parent / "summary.json").read_bytes()
    real_rename = os.rename
    calls = []

    def rename(src, dst):
        calls.append((src, dst))
        if len(calls) == 2:  # the old report is aside, the new one fails to move in
            raise OSError("rename failed (simulated)")
        return real_rename(src, dst)

    # The two-rename path (where an atomic exchange is not available): the old
    # report is moved aside, then the new one fails to move in.
    from zmp_analysis.io import files as _files

    monkeypatch.setattr(_files, "_exchange", lambda a, b: False)
    monkeypatch.setattr(os, "rename", rename)
    with pytest.raises(OSError, match="simulated"):
        write_report(analysis, find_events(analysis, overshoot_threshold_m=1.0), tmp_path)
    monkeypatch.undo()
    assert [p.name for p in tmp_path.iterdir()] == ["turning"]
    assert (page.parent / "summary.json").read_bytes() == before


def test_decimate_keeps_extremes():
    t = np.linspace(0, 1, 100_001)
    y = np.sin(40 * t)
    y[12_345] = 5.0
    y[67_890] = -4.0
    td, yd = decimate(t, y, max_points=1000)
    assert td.size <= 1001 and np.all(np.diff(td) > 0)
    assert yd.max() == 5.0 and yd.min() == -4.0
    assert td[0] == t[0] and td[-1] == t[-1]


def test_full_length_report_draws_decimated_curves(tmp_path, monkeypatch):
    # A 12k-sample log must not be plotted sample by sample (several seconds of
    # rendering more): every curve handed to matplotlib has at most
    # MAX_PLOT_POINTS + 2 points (the bucket minima and maxima and both ends).
    from pathlib import Path

    from matplotlib.axes import Axes

    from zmp_analysis.reporting.report import MAX_PLOT_POINTS

    sizes = []
    original = Axes.plot

    def plot(self, *args, **kwargs):
        sizes.extend(np.size(a) for a in args if isinstance(a, (np.ndarray, list)))
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Axes, "plot", plot)
    path = Path(__file__).resolve().parents[1] / "logs" / "turning_default.csv"
    analysis = analyze(path, solver="newton-euler")
    write_report(analysis, find_events(analysis), tmp_path)
    assert sizes and max(sizes) <= MAX_PLOT_POINTS + 2


def test_roll_residual_flag_in_degrees(turning):
    # A roll_residual flag carries its value in rad; the flag table shows it in
    # degrees to 3 significant digits like the summary's roll residual row, and
    # the kind has its own colour. Reference: -0.0123 rad * 180/pi = -0.70474 deg.
    import dataclasses

    from zmp_analysis.analysis.events import Flag
    from zmp_analysis.reporting import html as report_html
    from zmp_analysis.reporting.summary import build_summary

    analysis, events = turning
    flag = Flag(kind="roll_residual", time_s=1.0, value=-0.0123, message="roll differs", start_s=0.9, end_s=1.1,
                unit="rad")
    flagged = dataclasses.replace(events, flags=[flag])
    dummy = {key: b"\x89PNG" for key in ("zmp", "forces", "roll", "support")}
    page = report_html.render_report(analysis, flagged, build_summary(analysis, flagged), dummy)
    assert '<td class="num">-0.705 deg</td>' in page
    assert " rad</td>" not in page
    assert re.search(r"\.kind-roll_residual\{color:#[0-9a-f]{6}", page)
    assert '<span class="kind-roll_residual">roll_residual</span>' in page
