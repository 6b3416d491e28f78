"""Report of one analysed log: ``report.html``, PNG figures, ``timeseries.csv``, ``summary.json``.

The report only formats what :mod:`zmp_analysis.analysis.events` and the analysis
computed. ``report.html`` is one self-contained page: inline CSS, figures
embedded as ``data:image/png;base64`` URIs, no script and no reference to the
network, every piece of text from the log HTML-escaped.

Writes are atomic per report: everything goes into a hidden temporary
directory next to the target, ``.<name>.tmp-<token>``, which replaces
``<out_dir>/<name>/`` in one atomic swap only once it is complete. An
interrupted or killed run leaves either the previous report or the new one,
never a half-written ``<name>/``; partial state lives only under the hidden
temporary name, which the next write of that report (or the next batch in the
same directory) removes.

Figures are drawn with matplotlib's Agg canvas through the object-oriented
API (no pyplot state, so reports can be written from worker threads).
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import os
import re
from pathlib import Path

from typing import TYPE_CHECKING

import numpy as np

from zmp_analysis.io.files import atomic_dir, write_synced
from zmp_analysis.analysis.events import Events
from zmp_analysis.reporting.summary import build_summary
from zmp_analysis.dynamics.zmp import contact_points

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["MAX_PLOT_POINTS", "REPORT_FILES", "report_name", "write_report"]

#: Largest number of points drawn per curve; longer signals are reduced by
#: keeping the minimum and maximum of each bucket, so peaks survive.
MAX_PLOT_POINTS = 4000

#: Files of a complete report directory.
REPORT_FILES = ("report.html", "summary.json", "timeseries.csv", "zmp.png", "forces.png", "roll.png", "support.png",
                "spectrum.png")

_DPI = 100
_COLORS = {"left": "tab:blue", "right": "tab:red", "rear": "tab:green"}
_FLAG_COLORS = {"overshoot": "#c0392b", "steady_band": "#d35400", "margin": "#8e44ad", "lift_off": "#111111",
                "filtered_content": "#b7950b"}

_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,Helvetica,Arial,sans-serif;margin:1.5em auto;
max-width:1100px;color:#222;line-height:1.35;padding:0 1em}
h1{font-size:1.5em;margin-bottom:.2em}h2{font-size:1.15em;margin-top:1.6em;border-bottom:1px solid #ddd}
.sub{color:#666;margin-top:0}
.status{display:inline-block;padding:.35em .8em;border-radius:4px;font-weight:600;margin:.4em 0}
.ok{background:#e3f4e1;color:#1e6b1e}.bad{background:#fbe3e1;color:#9b1c12}
table{border-collapse:collapse;margin:.5em 0;font-size:.9em}
th,td{border:1px solid #ddd;padding:.25em .55em;text-align:left;vertical-align:top}
th{background:#f4f4f4}td.num{text-align:right;font-variant-numeric:tabular-nums}
tr.flagged td{background:#fff1ef}
.kind-overshoot{color:#c0392b;font-weight:600}.kind-steady_band{color:#d35400;font-weight:600}.kind-margin{color:#8e44ad;font-weight:600}
.kind-lift_off{color:#111;font-weight:600}.kind-filtered_content{color:#b7950b;font-weight:600}
figure{margin:1em 0}figure img{max-width:100%;height:auto;border:1px solid #eee}
figcaption{color:#555;font-size:.9em}
code{font-size:.95em}
"""


def report_name(analysis) -> str:
    """Directory name of an analysis's report: the log file's stem (else the log's name),
    with characters other than letters, digits, ``.``, ``_`` and ``-`` replaced by ``_``."""
    log = getattr(analysis, "log", None)
    path = getattr(log, "path", None)
    raw = Path(path).stem if path is not None else str(getattr(analysis, "name", "log"))
    return _safe_name(raw)


def _safe_name(raw: str) -> str:
    name = re.sub(r"[^A-Za-z0-9._-]", "_", str(raw)).lstrip(".")
    return name or "log"


# Unicode bidirectional controls (embeddings, overrides, isolates, marks): in
# text from a log they could reorder the page's text around them (a value that
# displays as something else). Written as their escape text, visibly.
_BIDI_CONTROLS = {c: f"\\u{c:04x}" for c in (0x061C, 0x200E, 0x200F, *range(0x202A, 0x202F),
                                             *range(0x2066, 0x206A))}


def _esc(value) -> str:
    """HTML-escape text from a log. Colons are written as a character
    reference as well, so no text can form a URL scheme (``http:``) that a
    reader would link or fetch; the page shows the text unchanged. Bidi
    control characters are shown as their escape (``\\u202e``), so a value
    cannot reorder the text of the page."""
    text = str(value).translate(_BIDI_CONTROLS)
    return html.escape(text, quote=True).replace(":", "&#58;")


# --- numbers --------------------------------------------------------------


def _num(x, scale: float = 1.0, fmt: str = "{:.3g}", nan: str = "–") -> str:
    if x is None:
        return nan
    try:
        value = float(x)
    except (TypeError, ValueError):
        return _esc(x)
    if not math.isfinite(value):
        return nan
    return fmt.format(value * scale)


def _mm(x) -> str:
    return _num(x, 1e3, "{:+.1f}")


def _s(x) -> str:
    return _num(x, 1.0, "{:.3f}")


# --- figures --------------------------------------------------------------


def _decimate(t: np.ndarray, y: np.ndarray, max_points: int = MAX_PLOT_POINTS):
    """Reduce a curve to at most ``max_points`` points, keeping each bucket's min and max."""
    n = t.size
    if n <= max_points:
        return t, y
    buckets = max(1, max_points // 2)
    size = int(math.ceil(n / buckets))
    m = (n // size) * size
    yb = y[:m].reshape(-1, size)
    filled = np.where(np.isnan(yb), np.inf, yb)
    imin = np.argmin(filled, axis=1)
    imax = np.argmax(np.where(np.isnan(yb), -np.inf, yb), axis=1)
    base = np.arange(yb.shape[0]) * size
    idx = np.sort(np.concatenate((base + imin, base + imax)))
    if m < n:
        idx = np.concatenate((idx, [n - 1]))
    idx = np.unique(idx)
    return t[idx], y[idx]


def _new_figure(**kwargs) -> Figure:
    # matplotlib is imported on first use, so importing the package stays light
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def _figure(rows: int, height: float) -> tuple[Figure, list]:
    fig = _new_figure(figsize=(10.0, height), dpi=_DPI, layout="constrained")
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0].tolist()
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return fig, axes


def _png(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.canvas.print_png(buf, metadata={"Software": None})
    return buf.getvalue()


def _shade_transients(ax, events: Events, label: bool = True):
    for k, tr in enumerate(events.transients):
        ax.axvspan(tr.start_s, tr.end_s, color="#f5b041", alpha=0.18, lw=0,
                   label="transient" if (label and k == 0) else None)


def _fig_zmp(ts, events: Events, threshold_m: float) -> bytes:
    fig, (ax, axd) = _figure(2, 5.2)
    t = ts["time_s"].to_numpy(dtype=float)
    zy = ts["zmp_y_m"].to_numpy(dtype=float)
    ax.axhspan(-threshold_m * 1e3, threshold_m * 1e3, color="#2e86c1", alpha=0.10, lw=0,
               label=f"±{threshold_m * 1e3:g} mm steady band")
    _shade_transients(ax, events)
    td, yd = _decimate(t, zy)
    ax.plot(td, yd * 1e3, color="k", lw=1.0, label="ZMP y")
    for k, tr in enumerate(events.transients):
        for edge, name in ((tr.band_low_m - threshold_m, "low"), (tr.band_high_m + threshold_m, "high")):
            if math.isfinite(edge):
                ax.hlines(edge * 1e3, tr.start_s, tr.end_s, colors="#c0392b", linestyles="--", lw=0.8,
                          label="band ± threshold" if (k == 0 and name == "low") else None)
    labelled = set()
    for flag in events.flags:
        color = _FLAG_COLORS.get(flag.kind, "k")
        lab = None if flag.kind in labelled else f"{flag.kind} flag"
        labelled.add(flag.kind)
        if flag.kind == "overshoot":
            tr = next((x for x in events.transients if x.peak_time_s == flag.time_s), None)
            y = tr.peak_zmp_y_m * 1e3 if tr is not None else 0.0
            ax.plot([flag.time_s], [y], marker="v" if y < 0 else "^", color=color, ms=9, ls="none", label=lab)
        else:
            ax.axvspan(flag.start_s, max(flag.end_s, flag.start_s + 1e-3), color=color, alpha=0.25, lw=0, label=lab)
    ax.set_ylabel("ZMP y [mm]")
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", fontsize=8, ncols=len(labels), frameon=False)
    ax.set_title("Lateral ZMP (robot frame, +y left)")
    _shade_transients(axd, events, label=False)
    td, ad = _decimate(t, ts["lateral_accel_m_s2"].to_numpy(dtype=float))
    axd.plot(td, ad, color="tab:purple", lw=1.0)
    axd.set_ylabel("demand v·ω [m/s²]")
    axd.set_xlabel("time [s]")
    png = _png(fig)
    return png


def _fig_forces(ts, events: Events) -> bytes:
    fig, (ax,) = _figure(1, 3.6)
    t = ts["time_s"].to_numpy(dtype=float)
    _shade_transients(ax, events)
    for wheel in ("left", "right", "rear"):
        col = f"fz_{wheel}_N"
        if col in ts.columns:
            td, fd = _decimate(t, ts[col].to_numpy(dtype=float))
            ax.plot(td, fd, color=_COLORS[wheel], lw=1.0, label=f"{wheel}")
    ax.axhline(0.0, color="k", lw=0.8)
    for k, flag in enumerate(f for f in events.flags if f.kind == "lift_off"):
        ax.axvspan(flag.start_s, max(flag.end_s, flag.start_s + 1e-3), color="k", alpha=0.25, lw=0,
                   label="lift-off" if k == 0 else None)
    ax.set_ylabel("normal force [N]")
    ax.set_xlabel("time [s]")
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", fontsize=8, ncols=len(labels), frameon=False)
    ax.set_title("Floor normal force per wheel")
    return _png(fig)


def _fig_roll(ts, events: Events) -> bytes:
    panels = ["roll"]
    if "tau_Nm" in ts.columns or "tau_id_Nm" in ts.columns:
        panels.append("tau")
    if "actuator_left_m" in ts.columns or "actuator_right_m" in ts.columns:
        panels.append("actuator")
    if "actuator_force_left_N" in ts.columns:
        panels.append("actuator_force")
    fig, axes = _figure(len(panels), 1.9 * len(panels) + 0.8)
    t = ts["time_s"].to_numpy(dtype=float)
    for ax, panel in zip(axes, panels):
        _shade_transients(ax, events, label=False)
        if panel == "roll":
            td, yd = _decimate(t, np.degrees(ts["roll_rad"].to_numpy(dtype=float)))
            ax.plot(td, yd, color="k", lw=1.0, label="model (from the strokes)")
            if "roll_logged_rad" in ts.columns:
                td, yd = _decimate(t, np.degrees(ts["roll_logged_rad"].to_numpy(dtype=float)))
                ax.plot(td, yd, color="tab:red", lw=0.8, ls="--", label="logged")
                ax.legend(loc="upper right", fontsize=8)
            ax.set_ylabel("roll θ [deg]")
            ax.set_title("Roll (θ > 0 tilts the top to the right), posture input, strokes and ball-screw forces")
        elif panel == "tau":
            if "tau_Nm" in ts.columns:
                td, yd = _decimate(t, ts["tau_Nm"].to_numpy(dtype=float))
                ax.plot(td, yd, color="tab:orange", lw=1.0, label="τ logged")
            if "tau_id_Nm" in ts.columns:
                td, yd = _decimate(t, ts["tau_id_Nm"].to_numpy(dtype=float))
                ax.plot(td, yd, color="tab:purple", lw=1.0, label="τ_id = d/2 (F_L − F_R)")
            ax.set_ylabel("τ [N m]")
            ax.legend(loc="upper right", fontsize=8)
        elif panel == "actuator":
            for side in ("left", "right"):
                col = f"actuator_{side}_m"
                if col in ts.columns:
                    td, yd = _decimate(t, ts[col].to_numpy(dtype=float) * 1e3)
                    ax.plot(td, yd, color=_COLORS[side], lw=1.0, label=side)
            ax.set_ylabel("stroke [mm]")
            ax.legend(loc="upper right", fontsize=8)
        else:
            for side in ("left", "right"):
                td, yd = _decimate(t, ts[f"actuator_force_{side}_N"].to_numpy(dtype=float))
                ax.plot(td, yd, color=_COLORS[side], lw=1.0, label=side)
            ax.set_ylabel("axial force [N]")
            ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    return _png(fig)


def _fig_spectrum(check, threshold_m: float) -> bytes:
    """Roll (and τ) amplitude spectra with the cutoff, and the ZMP effect per frequency."""
    fig = _new_figure(figsize=(10.0, 6.0), dpi=_DPI, layout="constrained")
    ax, axz = fig.subplots(2, 1, sharex=True)
    spec = check.spectrum
    f = spec.frequency_hz[1:]
    sl = slice(1, None)
    amp = spec.roll_amplitude_rad[sl]
    floor = spec.roll_noise_floor_rad
    ax.loglog(f, np.maximum(amp, 1e-300), color="k", lw=0.9, label=f"roll ({spec.source}) amplitude")
    if floor > 0:
        ax.axhline(floor, color="0.5", ls=":", lw=1.0, label="noise floor")
    ax.set_ylabel("roll amplitude [rad]")
    ax.set_title("What the low-pass filter keeps and removes")
    zmp = amp * check.zmp_per_rad_m[sl]
    kept = zmp * check.gain[sl]
    removed = np.where(check.significant[sl], zmp * (1.0 - check.gain[sl]), np.nan)
    axz.loglog(f, np.maximum(zmp, 1e-300) * 1e3, color="0.6", lw=0.8, label="roll content, unfiltered")
    axz.loglog(f, np.maximum(kept, 1e-300) * 1e3, color="tab:blue", lw=1.0, label="kept by the filter")
    axz.loglog(f, removed * 1e3, color="#b7950b", lw=1.4, label="removed, above the noise floor")
    if spec.tau_amplitude_Nm is not None and math.isfinite(check.weight_N):
        # The floor carries the posture moment: y_zmp ≈ τ/(Mg) (shown, not flagged: see zmp_analysis.analysis.cutoff).
        axz.loglog(f, np.maximum(spec.tau_amplitude_Nm[sl] / check.weight_N, 1e-300) * 1e3, color="tab:orange",
                   lw=0.8, ls="--", label="logged τ / Mg")
    axz.axhline(threshold_m * 1e3, color="#b7950b", ls="--", lw=0.8, label=f"flag threshold {threshold_m * 1e3:g} mm")
    for a in (ax, axz):
        a.grid(True, which="both", alpha=0.25)
        if check.cutoff_hz is not None:
            a.axvline(check.cutoff_hz, color="tab:red", lw=1.2)
    if check.cutoff_hz is not None:
        ax.text(check.cutoff_hz, 0.98, f" cutoff {check.cutoff_hz:g} Hz ({check.method})", color="tab:red",
                transform=ax.get_xaxis_transform(), va="top", fontsize=8)
    if check.dominant_hz is not None and check.removed_zmp_m > 0:
        axz.axvline(check.dominant_hz, color="#b7950b", lw=0.8, ls=":")
    axz.set_ylabel("ZMP y per frequency [mm]")
    axz.set_xlabel("frequency [Hz]")
    top = np.nanmax(np.maximum(zmp, 1e-12)) * 1e3
    axz.set_ylim(max(top * 1e-8, 1e-6), top * 3)
    ax.set_ylim(bottom=max(np.nanmax(amp) * 1e-12, 1e-300))
    ax.legend(loc="lower left", fontsize=8)
    axz.legend(loc="lower left", fontsize=8)
    return _png(fig)


def _contact_polygon(analysis) -> np.ndarray:
    return np.median(contact_points(analysis.timeseries), axis=0)


def _fig_support(analysis, events: Events, threshold_m: float) -> bytes:
    ts = analysis.timeseries
    fig = _new_figure(figsize=(10.0, 5.2), dpi=_DPI, layout="constrained")
    axes = fig.subplots(1, 2)
    poly = _contact_polygon(analysis)
    closed = np.vstack((poly, poly[:1])) * 1e3
    zx = ts["zmp_x_m"].to_numpy(dtype=float) * 1e3
    zy = ts["zmp_y_m"].to_numpy(dtype=float) * 1e3
    step = max(1, int(math.ceil(zx.size / MAX_PLOT_POINTS)))
    t = ts["time_s"].to_numpy(dtype=float)
    marks = []
    for flag in events.flags:
        q = min(int(np.searchsorted(t, flag.time_s)), t.size - 1)
        if math.isfinite(zx[q]) and math.isfinite(zy[q]):
            marks.append((flag.kind, zx[q], zy[q]))
    # Top view with the robot heading up the page: x up, y to the left.
    for k, ax in enumerate(axes):
        ax.fill(closed[:, 1], closed[:, 0], color="#2e86c1", alpha=0.12, lw=0)
        ax.plot(closed[:, 1], closed[:, 0], color="#2e86c1", lw=1.5, label="support polygon")
        if k == 1:
            ax.axvspan(-threshold_m * 1e3, threshold_m * 1e3, color="#2e86c1", alpha=0.10, lw=0,
                       label=f"±{threshold_m * 1e3:g} mm")
        ax.plot(zy[::step], zx[::step], color="k", lw=0.8, label="ZMP path")
        labelled = set()
        for kind, x, y in marks:
            lab = None if kind in labelled else f"{kind} flag"
            labelled.add(kind)
            ax.plot([y], [x], "X", color=_FLAG_COLORS.get(kind, "k"), ms=8, label=lab, ls="none")
        ax.set_xlabel("y [mm]  (left ←  → right)")
        ax.set_ylabel("x [mm]  (forward ↑)")
        ax.grid(True, alpha=0.3)
    for (x, y), name in zip(poly * 1e3, ("left", "right", "rear")):
        axes[0].plot([y], [x], "o", color=_COLORS[name])
        axes[0].annotate(name, (y, x), textcoords="offset points", xytext=(6, 6), fontsize=8)
    axes[0].set_aspect("equal", adjustable="datalim")
    axes[0].invert_xaxis()
    axes[0].set_title("Top view: support polygon and ZMP path")
    axes[0].legend(loc="lower right", fontsize=8)
    finite = np.isfinite(zx) & np.isfinite(zy)
    if finite.any():
        span = max(np.ptp(zx[finite]), np.ptp(zy[finite]), 4 * threshold_m * 1e3, 1.0)
        cx, cy = 0.5 * (zx[finite].min() + zx[finite].max()), 0.5 * (zy[finite].min() + zy[finite].max())
        axes[1].set_xlim(cy + 0.6 * span, cy - 0.6 * span)
        axes[1].set_ylim(cx - 0.6 * span, cx + 0.6 * span)
    axes[1].set_aspect("equal", adjustable="box")
    axes[1].set_title("ZMP path, zoomed")
    return _png(fig)


# --- HTML -----------------------------------------------------------------


def _table(header: list[str], rows: list[list[str]], classes: list[str] | None = None, numeric: set | None = None) -> str:
    numeric = numeric or set()
    out = ["<table>", "<tr>" + "".join(f"<th>{h}</th>" for h in header) + "</tr>"]
    for k, row in enumerate(rows):
        cls = f' class="{classes[k]}"' if classes and classes[k] else ""
        cells = "".join(f'<td class="num">{c}</td>' if j in numeric else f"<td>{c}</td>" for j, c in enumerate(row))
        out.append(f"<tr{cls}>{cells}</tr>")
    out.append("</table>")
    return "\n".join(out)


def _html(analysis, events: Events, summ: dict, figures: dict[str, bytes]) -> str:
    name = summ["log"]
    counts = summ["flag_counts"]
    total = sum(counts.values())
    if total:
        status = ", ".join(f"{v} {k}" for k, v in counts.items() if v)
        status_html = f'<div class="status bad">{total} flag{"s" if total != 1 else ""}: {_esc(status)}</div>'
    else:
        status_html = '<div class="status ok">No flags</div>'
    params = summ["event_parameters"]
    key_rows = [
        ["ZMP y range", f"{_mm(summ['zmp_y_m']['min'])} … {_mm(summ['zmp_y_m']['max'])} mm"],
        ["largest |ZMP y| in steady windows", f"{_num(summ['steady_zmp_y_max_abs_m'], 1e3, '{:.1f}')} mm"
         f" (steady band ±{params['steady_band_m'] * 1e3:g} mm)"],
        ["largest transient overshoot", f"{_num(summ['max_overshoot_m'], 1e3, '{:.1f}')} mm"
         f" (flag above {params['overshoot_threshold_m'] * 1e3:g} mm)"],
        ["smallest support margin", f"{_num(summ['min_margin_m'], 1e3, '{:.1f}')} mm at t = {_s(summ['min_margin_time_s'])} s"
         f" (flag below {params['margin_threshold_m'] * 1e3:g} mm)"],
        ["smallest normal force", ", ".join(f"{_esc(k)} {_num(v, 1, '{:.1f}')} N" for k, v in summ["fz_min_N"].items())],
        ["samples with lift-off", str(summ["lift_off_samples"])],
        *_filter_rows(summ),
        *_actuator_rows(summ.get("actuators") or {}),
        ["steady windows / transients", f"{len(events.steady_windows)} / {len(events.transients)}"],
    ]
    flag_rows = [
        [f'<span class="kind-{_esc(f.kind)}">{_esc(f.kind)}</span>', _s(f.time_s),
         _num(f.value, 1e3, "{:.1f}") + " mm" if f.unit == "m" else _num(f.value, 1, "{:.1f}") + f" {_esc(f.unit)}",
         _esc(f.message)]
        for f in events.flags
    ]
    flags_html = (
        _table(["kind", "time [s]", "value", "message"], flag_rows, numeric={1, 2}) if flag_rows
        else "<p>None: no transient overshoots the steady band by more than the threshold, "
             "the ZMP stays inside the steady band in the steady windows, "
             "the margin stays above its threshold and no wheel lifts off.</p>"
    )

    def fig(key: str, caption: str) -> str:
        data = base64.b64encode(figures[key]).decode("ascii")
        return (f'<figure><img alt="{_esc(caption)}" src="data:image/png;base64,{data}">'
                f"<figcaption>{caption}</figcaption></figure>")

    tr_rows, tr_classes = [], []
    for tr in events.transients:
        tr_rows.append([
            _esc(tr.kind), _s(tr.start_s), _s(tr.demand_end_s), _s(tr.end_s),
            _num(tr.lateral_accel_before_m_s2, 1, "{:+.3f}") + " → " + _num(tr.lateral_accel_after_m_s2, 1, "{:+.3f}"),
            f"{_mm(tr.band_low_m)} … {_mm(tr.band_high_m)}", _s(tr.peak_time_s), _mm(tr.peak_zmp_y_m),
            _num(tr.overshoot_m, 1e3, "{:.1f}"), "yes" if tr.flagged else "no",
            _num(tr.roll_initial_rad, 180 / math.pi, "{:+.2f}") + " → " + _num(tr.roll_final_rad, 180 / math.pi, "{:+.2f}"),
            _num(tr.roll_overshoot_pct, 1, "{:.1f}"), _s(tr.roll_peak_time_s), _num(tr.roll_settling_time_s, 1, "{:.2f}"),
        ])
        tr_classes.append("flagged" if tr.flagged else "")
    tr_html = _table(
        ["kind", "start [s]", "demand constant [s]", "end [s]", "v·ω [m/s²]", "steady band [mm]", "peak time [s]",
         "peak ZMP y [mm]", "overshoot [mm]", "flagged", "roll [deg]", "roll overshoot [%]", "roll peak [s]",
         f"roll settling ({params['settling_threshold'] * 100:g} %) [s]"],
        tr_rows, tr_classes, numeric={1, 2, 3, 6, 7, 8, 11, 12, 13},
    ) if tr_rows else "<p>No transients: the turning demand is constant throughout.</p>"
    sw_rows = [
        [_s(w.start_s), _s(w.end_s), _s(w.demand_start_s), _num(w.lateral_accel_m_s2, 1, "{:+.3f}"),
         f"{_mm(w.zmp_y_min_m)} … {_mm(w.zmp_y_max_m)}", _num(w.zmp_y_max_abs_m, 1e3, "{:.1f}"),
         _num(w.roll_mean_rad, 180 / math.pi, "{:+.2f}"), _num(w.min_margin_m, 1e3, "{:.1f}"),
         _num(w.tau_id_mean_Nm, 1, "{:+.2f}"), _num(w.tau_logged_mean_Nm, 1, "{:+.2f}")]
        for w in events.steady_windows
    ]
    sw_html = _table(
        ["start [s]", "end [s]", "demand constant since [s]", "v·ω [m/s²]", "ZMP y range [mm]", "max |ZMP y| [mm]",
         "mean roll [deg]", "min margin [mm]", "mean τ_id [N m]", "mean τ logged [N m]"],
        sw_rows, numeric={0, 1, 2, 3, 5, 6, 7, 8, 9},
    ) if sw_rows else "<p>No steady windows.</p>"
    meta = summ["metadata"]
    meta_html = _table(["key", "value"], [[_esc(k), _esc(v)] for k, v in meta.items()]) if meta else "<p>No metadata in the log header.</p>"
    opt_rows = [[_esc(k), _esc(v)] for k, v in summ["options"].items()]
    opt_rows += [[_esc(k), _esc(v)] for k, v in params.items()]
    head = (
        f"{_esc(summ['path'] or name)} · solver {_esc(summ['solver'])} · robot {_esc(summ['robot'])} · "
        f"{summ['samples']} samples · {_num(summ['duration_s'], 1, '{:.2f}')} s"
    )
    return "\n".join([
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>ZMP report: {_esc(name)}</title>",
        f"<style>{_CSS}</style></head><body>",
        f"<h1>ZMP report: {_esc(name)}</h1>",
        f'<p class="sub">{head}</p>',
        status_html,
        '<h2 id="summary">Summary</h2>',
        _table(["quantity", "value"], key_rows),
        '<h2 id="flags">Flags</h2>',
        flags_html,
        '<h2 id="zmp">ZMP trajectory</h2>',
        fig("zmp", "Lateral ZMP with the steady band (blue), transients (orange), the band of the adjacent steady "
                   "windows ± the overshoot threshold (dashed) and the flags; below, the turning demand v·ω "
                   "from the wheel speeds that defines the windows."),
        '<h2 id="forces">Reaction forces</h2>',
        fig("forces", "Normal force on each wheel from the floor; below zero the wheel would lift off."),
        '<h2 id="roll">Roll, posture input and actuators</h2>',
        fig("roll", "Roll angle of the model (from the strokes) and as logged, the posture input: logged τ and "
                    "the ball screws' roll moment τ_id of Eq. (1), the strokes, and the screws' axial forces "
                    "(positive pushing the body up)."),
        '<h2 id="support">Support polygon</h2>',
        fig("support", "Top view of the triangle of contact points with the ZMP path and the flagged instants."),
        *([
            '<h2 id="filter">Low-pass filter: what it kept and removed</h2>',
            f"<p>{_esc(summ.get('cutoff_reason') or '')}.</p>",
            fig("spectrum", "Above: amplitude spectrum of the roll that drives the model, with its noise floor and "
                            "the cutoff. Below: how far each frequency's roll content moves the lateral ZMP "
                            "(A·(J(2πf)² + hMg)/(Mg)), unfiltered, kept by the filter and removed where it stands "
                            "above the noise floor, and the logged τ over Mg where the log has τ; a removed "
                            "content above the dashed threshold raises a filtered_content flag."),
        ] if "spectrum" in figures else []),
        '<h2 id="events">Events</h2>',
        "<h3>Transients</h3>",
        tr_html,
        "<h3>Steady windows</h3>",
        sw_html,
        '<h2 id="metadata">Log metadata</h2>',
        meta_html,
        '<h2 id="options">Options and thresholds</h2>',
        _table(["name", "value"], opt_rows),
        "</body></html>",
        "",
    ])


# --- writing --------------------------------------------------------------


def _filter_rows(summ: dict) -> list[list[str]]:
    """Summary-table rows of the low-pass filter (none without a filter check)."""
    fc = summ.get("filtered_content")
    if not fc:
        return []
    cutoff = "none" if fc.get("cutoff_hz") is None else f"{fc['cutoff_hz']:g} Hz"
    removed = f"{_num(fc.get('removed_zmp_m'), 1e3, '{:.2f}')} mm"
    if fc.get("dominant_hz") is not None and (fc.get("removed_zmp_m") or 0) > 0:
        removed += f", mostly at {fc['dominant_hz']:.2f} Hz"
        if fc.get("keep_cutoff_hz") is not None:
            removed += f" (kept by a cutoff of {fc['keep_cutoff_hz']:g} Hz)"
    return [
        ["low-pass cutoff", f"{_esc(cutoff)} ({_esc(fc.get('method'))})"],
        ["ZMP movement the filter removed", _esc(removed)],
    ]


def _actuator_rows(act: dict) -> list[list[str]]:
    """Summary-table rows of the ball screws (none if the solver gave no actuator forces)."""
    if not act or act.get("tau_id_Nm", {}).get("min") is None:
        return []
    rows = [
        ["ball-screw axial force", f"left {_num(act['force_left_N']['min'], 1, '{:.1f}')} … "
         f"{_num(act['force_left_N']['max'], 1, '{:.1f}')} N, right {_num(act['force_right_N']['min'], 1, '{:.1f}')} … "
         f"{_num(act['force_right_N']['max'], 1, '{:.1f}')} N"],
        ["τ_id = d/2 (F_L − F_R)", f"{_num(act['tau_id_Nm']['min'], 1, '{:+.2f}')} … {_num(act['tau_id_Nm']['max'], 1, '{:+.2f}')} N m"],
    ]
    if act.get("tau_id_rms_difference_Nm") is not None:
        rows.append(["τ_id against the logged τ", f"RMS difference {_num(act['tau_id_rms_difference_Nm'], 1, '{:.3g}')} N m"
                     f" ({_num(act['tau_id_nrms_difference'], 100, '{:.1f}')} % of the logged τ's RMS)"])
    if act.get("roll_residual_max_abs_rad") is not None:
        rows.append(["roll from the strokes − logged roll", f"up to {_num(act['roll_residual_max_abs_rad'], 180 / math.pi, '{:.3g}')} deg"])
    return rows


def _fill(directory: Path, analysis, events: Events, summ: dict, timeseries_file=None) -> None:
    """Write every report file into ``directory``, each flushed to disk (``report.html`` last).

    ``timeseries_file``: a complete ``timeseries.csv`` written elsewhere on the
    same file system, moved in instead of writing ``analysis.timeseries``.
    """
    ts = analysis.timeseries
    threshold = float(events.parameters["overshoot_threshold_m"])
    figures = {
        "zmp": _fig_zmp(ts, events, threshold),
        "forces": _fig_forces(ts, events),
        "roll": _fig_roll(ts, events),
        "support": _fig_support(analysis, events, threshold),
    }
    check = getattr(analysis, "filter_check", None)
    if check is not None:
        figures["spectrum"] = _fig_spectrum(check, float(events.parameters.get("filtered_threshold_m", 0.005)))
    for key, data in figures.items():
        write_synced(directory / f"{key}.png", data)
    if timeseries_file is not None:
        os.replace(timeseries_file, directory / "timeseries.csv")
    else:
        with open(directory / "timeseries.csv", "w", encoding="utf-8", newline="") as fh:
            ts.to_csv(fh, index=False, float_format="%.9g", lineterminator="\n")
            fh.flush()
            os.fsync(fh.fileno())
    write_synced(directory / "summary.json", json.dumps(summ, indent=2, allow_nan=False) + "\n")
    write_synced(directory / "report.html", _html(analysis, events, summ, figures))


def write_report(
    analysis, events: Events, out_dir: Path | str, name: str | None = None, summ: dict | None = None,
    timeseries_file: Path | str | None = None,
) -> Path:
    """Write the report of one analysed log into ``out_dir/<name>/``.

    Parameters
    ----------
    analysis : Analysis
        The analysed log.
    events : Events
        From :func:`~zmp_analysis.analysis.events.find_events` on ``analysis``.
    out_dir : path
        Parent directory (created if missing).
    name : str, optional
        Report directory name; default :func:`report_name` (the log's stem).
    summ : dict, optional
        ``build_summary(analysis, events)`` if the caller already has it.
    timeseries_file : path, optional
        A complete ``timeseries.csv`` already written in ``out_dir`` (a long
        log's, written chunk by chunk); it is moved into the report instead of
        writing ``analysis.timeseries``, which may then be a reduced frame for
        the figures.

    Returns
    -------
    Path
        ``out_dir/<name>/report.html``. Beside it: ``summary.json``,
        ``timeseries.csv`` and the figures ``zmp.png``, ``forces.png``,
        ``roll.png``, ``support.png``.

    Notes
    -----
    The files are written into a hidden temporary directory in ``out_dir``
    (``.<name>.tmp-<token>``) that replaces ``<name>`` in one atomic swap
    only when complete (:func:`zmp_analysis.io.files.atomic_dir`). If anything
    fails, the temporary directory is removed and the previous report is left
    untouched; the leftovers of a killed run are removed by the next write of
    the same report.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = _safe_name(name) if name is not None else report_name(analysis)
    target = out_dir / stem
    with atomic_dir(target) as tmp:
        _fill(tmp, analysis, events, summ if summ is not None else build_summary(analysis, events), timeseries_file)
    return target / "report.html"
