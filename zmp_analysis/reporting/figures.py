"""Figures of a log's report: PNG bytes drawn from an analysis and its events.

Each ``fig_*`` function draws one figure with matplotlib's Agg canvas through
the object-oriented API (no pyplot state, so reports can be written from
worker threads) and returns the PNG file's bytes. Curves longer than
:data:`~zmp_analysis.reporting.report.MAX_PLOT_POINTS` are drawn reduced by
:func:`~zmp_analysis.reporting.report.decimate`, which keeps each bucket's
minimum and maximum so peaks survive.
"""

from __future__ import annotations

import io
import math
from typing import TYPE_CHECKING

import numpy as np

from zmp_analysis.analysis.events import Events
from zmp_analysis.dynamics.zmp import CONTACTS, contact_points
from zmp_analysis.reporting.html import FLAG_COLORS
from zmp_analysis.reporting.report import MAX_PLOT_POINTS, decimate

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["draw_forces", "draw_margin", "draw_roll", "draw_spectrum", "draw_support", "draw_zmp", "fig_forces",
           "fig_margin", "fig_roll", "fig_spectrum", "fig_support", "fig_zmp", "new_figure", "png"]

_DPI = 100
_COLORS = {"left": "tab:blue", "right": "tab:red", "rear": "tab:green"}
#: Colour of the closest-to-tipping marks.
_CLOSEST_COLOR = "#b00020"
#: Columns of a legend below the axes: more would run past the figure's width.
_LEGEND_COLUMNS = 4


def new_figure(**kwargs) -> Figure:
    # matplotlib is imported on first use, so importing the package stays light
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def _figure(rows: int, height: float) -> tuple[Figure, list]:
    fig = new_figure(figsize=(10.0, height), dpi=_DPI, layout="constrained")
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0].tolist()
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return fig, axes


def png(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.canvas.print_png(buf, metadata={"Software": None})
    return buf.getvalue()


def _legend_below(fig: Figure, ax) -> None:
    """The legend of ``ax`` below the axes, wrapped into rows of at most :data:`_LEGEND_COLUMNS`
    (the constrained layout keeps it inside the figure)."""
    handles, labels = ax.get_legend_handles_labels()
    if labels:
        fig.legend(handles, labels, loc="outside lower center", fontsize=8,
                   ncols=min(len(labels), _LEGEND_COLUMNS), frameon=False)


def _shade_transients(ax, events: Events, label: bool = True):
    """The transients as vertical bands, one artist for all (an hour's log has hundreds)."""
    spans = np.array([(tr.start_s, tr.end_s) for tr in events.transients], dtype=float).reshape(-1, 2)
    if not len(spans):
        return
    from matplotlib.collections import PolyCollection

    # x in data, y in axes coordinates, as axvspan; the x limits take the bands in, as axvspan's do.
    verts = [((a, 0.0), (a, 1.0), (b, 1.0), (b, 0.0)) for a, b in spans]
    ax.add_collection(PolyCollection(verts, transform=ax.get_xaxis_transform(), facecolors="#f5b041",
                                     alpha=0.18, linewidths=0, label="transient" if label else None),
                      autolim=False)
    ax.update_datalim(np.column_stack([spans.ravel(), np.zeros(spans.size)]), updatey=False)
    ax.autoscale_view(scaley=False)


def fig_zmp(ts, events: Events, threshold_m: float) -> bytes:
    """``zmp.png``: the lateral ZMP with the steady band, transients and flags, and the turning demand."""
    return png(draw_zmp(ts, events, threshold_m))


def draw_zmp(ts, events: Events, threshold_m: float) -> Figure:
    """The figure of :func:`fig_zmp`."""
    fig, (ax, axd) = _figure(2, 5.6)
    t = ts["time_s"].to_numpy(dtype=float)
    zy = ts["zmp_y_m"].to_numpy(dtype=float)
    ax.axhspan(-threshold_m * 1e3, threshold_m * 1e3, color="#2e86c1", alpha=0.10, lw=0,
               label=f"±{threshold_m * 1e3:g} mm steady band")
    _shade_transients(ax, events)
    td, yd = decimate(t, zy)
    ax.plot(td, yd * 1e3, color="k", lw=1.0, label="ZMP y")
    # One artist for every transient's two edges (an hour's log has hundreds of transients).
    edges = [(edge, tr.start_s, tr.end_s) for tr in events.transients
             for edge in (tr.band_low_m - threshold_m, tr.band_high_m + threshold_m) if math.isfinite(edge)]
    if edges:
        y, x0, x1 = np.array(edges, dtype=float).T
        ax.hlines(y * 1e3, x0, x1, colors="#c0392b", linestyles="--", lw=0.8, label="band ± threshold")
    labelled = set()
    for flag in events.flags_by_severity():
        color = FLAG_COLORS.get(flag.kind, "k")
        lab = None if flag.kind in labelled else f"{flag.kind} flag"
        labelled.add(flag.kind)
        if flag.kind == "overshoot":
            tr = next((x for x in events.transients if x.peak_time_s == flag.time_s), None)
            y = tr.peak_zmp_y_m * 1e3 if tr is not None else 0.0
            ax.plot([flag.time_s], [y], marker="v" if y < 0 else "^", color=color, ms=9, ls="none", label=lab)
        else:
            ax.axvspan(flag.start_s, max(flag.end_s, flag.start_s + 1e-3), color=color, alpha=0.25, lw=0, label=lab)
    ax.set_ylabel("ZMP y [mm]")
    _legend_below(fig, ax)
    ax.set_title("Lateral ZMP (robot frame, +y left)")
    _shade_transients(axd, events, label=False)
    td, ad = decimate(t, ts["turn_demand_m_s2"].to_numpy(dtype=float))
    axd.plot(td, ad, color="tab:purple", lw=1.0)
    axd.set_ylabel("demand v·ω [m/s²]")
    axd.set_xlabel("time [s]")
    return fig


def fig_forces(ts, events: Events) -> bytes:
    """``forces.png``: the normal force on each wheel, with the lift-off episodes."""
    return png(draw_forces(ts, events))


def draw_forces(ts, events: Events) -> Figure:
    """The figure of :func:`fig_forces`."""
    fig, (ax,) = _figure(1, 3.6)
    t = ts["time_s"].to_numpy(dtype=float)
    _shade_transients(ax, events)
    for wheel in ("left", "right", "rear"):
        col = f"fz_{wheel}_N"
        if col in ts.columns:
            td, fd = decimate(t, ts[col].to_numpy(dtype=float))
            ax.plot(td, fd, color=_COLORS[wheel], lw=1.0, label=f"{wheel}")
    ax.axhline(0.0, color="k", lw=0.8)
    _shade_lift_off(ax, events)
    ax.set_ylabel("normal force [N]")
    ax.set_xlabel("time [s]")
    _legend_below(fig, ax)
    ax.set_title("Floor normal force per wheel")
    return fig


def _shade_lift_off(ax, events: Events) -> None:
    """Shade each lift-off episode (one legend entry for all)."""
    for k, flag in enumerate(f for f in events.flags if f.kind == "lift_off"):
        ax.axvspan(flag.start_s, max(flag.end_s, flag.start_s + 1e-3), color=FLAG_COLORS["lift_off"], alpha=0.25,
                   lw=0, label="lift-off" if k == 0 else None)


def fig_margin(ts, events: Events) -> bytes:
    """``margin.png``: the support margin over time with its flag threshold and its minimum."""
    return png(draw_margin(ts, events))


def draw_margin(ts, events: Events) -> Figure:
    """The figure of :func:`fig_margin`."""
    fig, (ax,) = _figure(1, 3.6)
    t = ts["time_s"].to_numpy(dtype=float)
    _shade_transients(ax, events)
    td, md = decimate(t, ts["margin_m"].to_numpy(dtype=float))
    ax.plot(td, md * 1e3, color="k", lw=1.0, label="support margin")
    threshold = float(events.parameters.get("margin_threshold_m", math.nan))
    if math.isfinite(threshold):
        ax.axhline(threshold * 1e3, color=FLAG_COLORS["margin"], ls="--", lw=1.0,
                   label=f"margin flag threshold {threshold * 1e3:g} mm")
    ax.axhline(0.0, color=FLAG_COLORS["lift_off"], lw=0.8, label="support edge (0)")
    _shade_lift_off(ax, events)
    closest = events.closest_to_tipping
    if closest is not None:
        ax.plot([closest.time_s], [closest.margin_m * 1e3], "o", color=_CLOSEST_COLOR, ms=8, ls="none",
                label=f"minimum {closest.margin_m * 1e3:.1f} mm at {closest.time_s:.2f} s, {_closest_label(closest)}")
    ax.set_ylabel("margin [mm]")
    ax.set_xlabel("time [s]")
    ax.set_title("Support margin: distance of the ZMP to the nearest edge of the support triangle (+ inside)")
    _legend_below(fig, ax)
    return fig


def _closest_label(closest) -> str:
    edge = f"edge opposite the {closest.edge} wheel" if closest.edge else "support edge"
    return edge + (f" ({closest.phase})" if closest.phase else "")


def fig_roll(ts, events: Events) -> bytes:
    """``roll.png``: roll, posture input, strokes and ball-screw forces."""
    return png(draw_roll(ts, events))


def draw_roll(ts, events: Events) -> Figure:
    """The figure of :func:`fig_roll`."""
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
            td, yd = decimate(t, np.degrees(ts["roll_model_rad"].to_numpy(dtype=float)))
            ax.plot(td, yd, color="k", lw=1.0, label="model (from the strokes)")
            if "roll_logged_rad" in ts.columns:
                td, yd = decimate(t, np.degrees(ts["roll_logged_rad"].to_numpy(dtype=float)))
                ax.plot(td, yd, color="tab:red", lw=0.8, ls="--", label="logged")
                ax.legend(loc="upper right", fontsize=8)
            ax.set_ylabel("roll θ [deg]")
            ax.set_title("Roll (θ > 0 tilts the top to the right), posture input, strokes and ball-screw forces")
        elif panel == "tau":
            if "tau_Nm" in ts.columns:
                td, yd = decimate(t, ts["tau_Nm"].to_numpy(dtype=float))
                ax.plot(td, yd, color="tab:orange", lw=1.0, label="τ logged")
            if "tau_id_Nm" in ts.columns:
                td, yd = decimate(t, ts["tau_id_Nm"].to_numpy(dtype=float))
                ax.plot(td, yd, color="tab:purple", lw=1.0, label="τ_id = d/2 (F_L − F_R)")
            ax.set_ylabel("τ [N m]")
            ax.legend(loc="upper right", fontsize=8)
        elif panel == "actuator":
            for side in ("left", "right"):
                col = f"actuator_{side}_m"
                if col in ts.columns:
                    td, yd = decimate(t, ts[col].to_numpy(dtype=float) * 1e3)
                    ax.plot(td, yd, color=_COLORS[side], lw=1.0, label=side)
            ax.set_ylabel("stroke [mm]")
            ax.legend(loc="upper right", fontsize=8)
        else:
            for side in ("left", "right"):
                td, yd = decimate(t, ts[f"actuator_force_{side}_N"].to_numpy(dtype=float))
                ax.plot(td, yd, color=_COLORS[side], lw=1.0, label=side)
            ax.set_ylabel("axial force [N]")
            ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    return fig


def fig_spectrum(check, threshold_m: float) -> bytes:
    """``spectrum.png``: roll (and τ) amplitude spectra with the cutoff, and the ZMP effect per frequency."""
    return png(draw_spectrum(check, threshold_m))


def draw_spectrum(check, threshold_m: float) -> Figure:
    """The figure of :func:`fig_spectrum`."""
    fig = new_figure(figsize=(10.0, 6.0), dpi=_DPI, layout="constrained")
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
    return fig


def _contact_polygon(analysis) -> np.ndarray:
    return np.median(contact_points(analysis.timeseries), axis=0)


def fig_support(analysis, events: Events, threshold_m: float) -> bytes:
    """``support.png``: top view of the support triangle, the ZMP path, the flags and the closest-to-tipping instant."""
    return png(draw_support(analysis, events, threshold_m))


def draw_support(analysis, events: Events, threshold_m: float) -> Figure:
    """The figure of :func:`fig_support`."""
    ts = analysis.timeseries
    fig = new_figure(figsize=(10.0, 5.2), dpi=_DPI, layout="constrained")
    axes = fig.subplots(1, 2)
    poly = _contact_polygon(analysis)
    closed = np.vstack((poly, poly[:1])) * 1e3
    zx = ts["zmp_x_m"].to_numpy(dtype=float) * 1e3
    zy = ts["zmp_y_m"].to_numpy(dtype=float) * 1e3
    step = max(1, int(math.ceil(zx.size / MAX_PLOT_POINTS)))
    t = ts["time_s"].to_numpy(dtype=float)
    marks = []
    for flag in events.flags_by_severity():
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
            ax.plot([y], [x], "X", color=FLAG_COLORS.get(kind, "k"), ms=8, label=lab, ls="none")
        _mark_closest(ax, events.closest_to_tipping, poly)
        ax.set_xlabel("y [mm]  (left ←  → right)")
        ax.set_ylabel("x [mm]  (forward ↑)")
        ax.grid(True, alpha=0.3)
    for (x, y), name in zip(poly * 1e3, ("left", "right", "rear")):
        axes[0].plot([y], [x], "o", color=_COLORS[name])
        axes[0].annotate(name, (y, x), textcoords="offset points", xytext=(6, 6), fontsize=8)
    axes[0].set_aspect("equal", adjustable="datalim")
    axes[0].invert_xaxis()
    axes[0].set_title("Top view: support polygon and ZMP path")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", fontsize=8, ncols=min(len(labels), _LEGEND_COLUMNS),
               frameon=False)
    finite = np.isfinite(zx) & np.isfinite(zy)
    if finite.any():
        span = max(np.ptp(zx[finite]), np.ptp(zy[finite]), 4 * threshold_m * 1e3, 1.0)
        cx, cy = 0.5 * (zx[finite].min() + zx[finite].max()), 0.5 * (zy[finite].min() + zy[finite].max())
        axes[1].set_xlim(cy + 0.6 * span, cy - 0.6 * span)
        axes[1].set_ylim(cx - 0.6 * span, cx + 0.6 * span)
    axes[1].set_aspect("equal", adjustable="box")
    axes[1].set_title("ZMP path, zoomed")
    return fig


def _mark_closest(ax, closest, poly: np.ndarray) -> None:
    """The closest-to-tipping ZMP on a top view, and (thick) the support edge it is nearest to."""
    if closest is None or not (math.isfinite(closest.zmp_x_m) and math.isfinite(closest.zmp_y_m)):
        return
    if closest.edge in CONTACTS:
        ends = poly[[k for k, name in enumerate(CONTACTS) if name != closest.edge]] * 1e3
        ax.plot(ends[:, 1], ends[:, 0], color=_CLOSEST_COLOR, lw=3.0, solid_capstyle="round",
                label=f"nearest edge (opposite {closest.edge})")
    ax.plot([closest.zmp_y_m * 1e3], [closest.zmp_x_m * 1e3], "*", color=_CLOSEST_COLOR, ms=14, ls="none",
            mec="k", mew=0.6, label=f"closest to tipping: {closest.margin_m * 1e3:.1f} mm at {closest.time_s:.2f} s")
