"""HTML of a log's report: ``report.html``, one self-contained page.

Inline CSS, figures embedded as ``data:image/png;base64`` URIs, no script and
no reference to the network, every piece of text from the log HTML-escaped
(:func:`esc`).
"""

from __future__ import annotations

import base64
import html
import math

from zmp_analysis.analysis.events import Events

__all__ = ["CSS", "esc", "mm", "num", "render_report"]

CSS = """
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


# Unicode bidirectional controls (embeddings, overrides, isolates, marks): in
# text from a log they could reorder the page's text around them (a value that
# displays as something else). Written as their escape text, visibly.
_BIDI_CONTROLS = {c: f"\\u{c:04x}" for c in (0x061C, 0x200E, 0x200F, *range(0x202A, 0x202F),
                                             *range(0x2066, 0x206A))}


def esc(value) -> str:
    """HTML-escape text from a log. Colons are written as a character
    reference as well, so no text can form a URL scheme (``http:``) that a
    reader would link or fetch; the page shows the text unchanged. Bidi
    control characters are shown as their escape (``\\u202e``), so a value
    cannot reorder the text of the page."""
    text = str(value).translate(_BIDI_CONTROLS)
    return html.escape(text, quote=True).replace(":", "&#58;")


def num(x, scale: float = 1.0, fmt: str = "{:.3g}", nan: str = "–") -> str:
    if x is None:
        return nan
    try:
        value = float(x)
    except (TypeError, ValueError):
        return esc(x)
    if not math.isfinite(value):
        return nan
    return fmt.format(value * scale)


def mm(x) -> str:
    return num(x, 1e3, "{:+.1f}")


def _s(x) -> str:
    return num(x, 1.0, "{:.3f}")


def _table(header: list[str], rows: list[list[str]], classes: list[str] | None = None, numeric: set | None = None) -> str:
    numeric = numeric or set()
    out = ["<table>", "<tr>" + "".join(f"<th>{h}</th>" for h in header) + "</tr>"]
    for k, row in enumerate(rows):
        cls = f' class="{classes[k]}"' if classes and classes[k] else ""
        cells = "".join(f'<td class="num">{c}</td>' if j in numeric else f"<td>{c}</td>" for j, c in enumerate(row))
        out.append(f"<tr{cls}>{cells}</tr>")
    out.append("</table>")
    return "\n".join(out)


def render_report(analysis, events: Events, summ: dict, figures: dict[str, bytes]) -> str:
    name = summ["log"]
    counts = summ["flag_counts"]
    total = sum(counts.values())
    if total:
        status = ", ".join(f"{v} {k}" for k, v in counts.items() if v)
        status_html = f'<div class="status bad">{total} flag{"s" if total != 1 else ""}: {esc(status)}</div>'
    else:
        status_html = '<div class="status ok">No flags</div>'
    params = summ["event_parameters"]
    key_rows = [
        ["ZMP y range", f"{mm(summ['zmp_y_m']['min'])} … {mm(summ['zmp_y_m']['max'])} mm"],
        ["largest |ZMP y| in steady windows", f"{num(summ['steady_zmp_y_max_abs_m'], 1e3, '{:.1f}')} mm"
         f" (steady band ±{params['steady_band_m'] * 1e3:g} mm)"],
        ["largest transient overshoot", f"{num(summ['max_overshoot_m'], 1e3, '{:.1f}')} mm"
         f" (flag above {params['overshoot_threshold_m'] * 1e3:g} mm)"],
        ["smallest support margin", f"{num(summ['min_margin_m'], 1e3, '{:.1f}')} mm at t = {_s(summ['min_margin_time_s'])} s"
         f" (flag below {params['margin_threshold_m'] * 1e3:g} mm)"],
        ["smallest normal force", ", ".join(f"{esc(k)} {num(v, 1, '{:.1f}')} N" for k, v in summ["fz_min_N"].items())],
        ["samples with lift-off", str(summ["lift_off_samples"])],
        *_filter_rows(summ),
        *_actuator_rows(summ.get("actuators") or {}),
        ["steady windows / transients", f"{len(events.steady_windows)} / {len(events.transients)}"],
    ]
    flag_rows = [
        [f'<span class="kind-{esc(f.kind)}">{esc(f.kind)}</span>', _s(f.time_s),
         num(f.value, 1e3, "{:.1f}") + " mm" if f.unit == "m" else num(f.value, 1, "{:.1f}") + f" {esc(f.unit)}",
         esc(f.message)]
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
        return (f'<figure><img alt="{esc(caption)}" src="data:image/png;base64,{data}">'
                f"<figcaption>{caption}</figcaption></figure>")

    tr_rows, tr_classes = [], []
    for tr in events.transients:
        tr_rows.append([
            esc(tr.kind), _s(tr.start_s), _s(tr.demand_end_s), _s(tr.end_s),
            num(tr.lateral_accel_before_m_s2, 1, "{:+.3f}") + " → " + num(tr.lateral_accel_after_m_s2, 1, "{:+.3f}"),
            f"{mm(tr.band_low_m)} … {mm(tr.band_high_m)}", _s(tr.peak_time_s), mm(tr.peak_zmp_y_m),
            num(tr.overshoot_m, 1e3, "{:.1f}"), "yes" if tr.flagged else "no",
            num(tr.roll_initial_rad, 180 / math.pi, "{:+.2f}") + " → " + num(tr.roll_final_rad, 180 / math.pi, "{:+.2f}"),
            num(tr.roll_overshoot_pct, 1, "{:.1f}"), _s(tr.roll_peak_time_s), num(tr.roll_settling_time_s, 1, "{:.2f}"),
        ])
        tr_classes.append("flagged" if tr.flagged else "")
    tr_html = _table(
        ["kind", "start [s]", "demand constant [s]", "end [s]", "v·ω [m/s²]", "steady band [mm]", "peak time [s]",
         "peak ZMP y [mm]", "overshoot [mm]", "flagged", "roll [deg]", "roll overshoot [%]", "roll peak [s]",
         f"roll settling ({params['settling_threshold'] * 100:g} %) [s]"],
        tr_rows, tr_classes, numeric={1, 2, 3, 6, 7, 8, 11, 12, 13},
    ) if tr_rows else "<p>No transients: the turning demand is constant throughout.</p>"
    sw_rows = [
        [_s(w.start_s), _s(w.end_s), _s(w.demand_start_s), num(w.lateral_accel_m_s2, 1, "{:+.3f}"),
         f"{mm(w.zmp_y_min_m)} … {mm(w.zmp_y_max_m)}", num(w.zmp_y_max_abs_m, 1e3, "{:.1f}"),
         num(w.roll_mean_rad, 180 / math.pi, "{:+.2f}"), num(w.min_margin_m, 1e3, "{:.1f}"),
         num(w.tau_id_mean_Nm, 1, "{:+.2f}"), num(w.tau_logged_mean_Nm, 1, "{:+.2f}")]
        for w in events.steady_windows
    ]
    sw_html = _table(
        ["start [s]", "end [s]", "demand constant since [s]", "v·ω [m/s²]", "ZMP y range [mm]", "max |ZMP y| [mm]",
         "mean roll [deg]", "min margin [mm]", "mean τ_id [N m]", "mean τ logged [N m]"],
        sw_rows, numeric={0, 1, 2, 3, 5, 6, 7, 8, 9},
    ) if sw_rows else "<p>No steady windows.</p>"
    meta = summ["metadata"]
    meta_html = _table(["key", "value"], [[esc(k), esc(v)] for k, v in meta.items()]) if meta else "<p>No metadata in the log header.</p>"
    opt_rows = [[esc(k), esc(v)] for k, v in summ["options"].items()]
    opt_rows += [[esc(k), esc(v)] for k, v in params.items()]
    head = (
        f"{esc(summ['path'] or name)} · solver {esc(summ['solver'])} · robot {esc(summ['robot'])} · "
        f"{summ['samples']} samples · {num(summ['duration_s'], 1, '{:.2f}')} s"
    )
    return "\n".join([
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>ZMP report: {esc(name)}</title>",
        f"<style>{CSS}</style></head><body>",
        f"<h1>ZMP report: {esc(name)}</h1>",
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
            f"<p>{esc(summ.get('cutoff_reason') or '')}.</p>",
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


def _filter_rows(summ: dict) -> list[list[str]]:
    """Summary-table rows of the low-pass filter (none without a filter check)."""
    fc = summ.get("filtered_content")
    if not fc:
        return []
    cutoff = "none" if fc.get("cutoff_hz") is None else f"{fc['cutoff_hz']:g} Hz"
    removed = f"{num(fc.get('removed_zmp_m'), 1e3, '{:.2f}')} mm"
    if fc.get("dominant_hz") is not None and (fc.get("removed_zmp_m") or 0) > 0:
        removed += f", mostly at {fc['dominant_hz']:.2f} Hz"
        if fc.get("keep_cutoff_hz") is not None:
            removed += f" (kept by a cutoff of {fc['keep_cutoff_hz']:g} Hz)"
    return [
        ["low-pass cutoff", f"{esc(cutoff)} ({esc(fc.get('method'))})"],
        ["ZMP movement the filter removed", esc(removed)],
    ]


def _actuator_rows(act: dict) -> list[list[str]]:
    """Summary-table rows of the ball screws (none if the solver gave no actuator forces)."""
    if not act or act.get("tau_id_Nm", {}).get("min") is None:
        return []
    rows = [
        ["ball-screw axial force", f"left {num(act['force_left_N']['min'], 1, '{:.1f}')} … "
         f"{num(act['force_left_N']['max'], 1, '{:.1f}')} N, right {num(act['force_right_N']['min'], 1, '{:.1f}')} … "
         f"{num(act['force_right_N']['max'], 1, '{:.1f}')} N"],
        ["τ_id = d/2 (F_L − F_R)", f"{num(act['tau_id_Nm']['min'], 1, '{:+.2f}')} … {num(act['tau_id_Nm']['max'], 1, '{:+.2f}')} N m"],
    ]
    if act.get("tau_id_rms_difference_Nm") is not None:
        rows.append(["τ_id against the logged τ", f"RMS difference {num(act['tau_id_rms_difference_Nm'], 1, '{:.3g}')} N m"
                     f" ({num(act['tau_id_nrms_difference'], 100, '{:.1f}')} % of the logged τ's RMS)"])
    if act.get("roll_residual_max_abs_rad") is not None:
        rows.append(["roll from the strokes − logged roll", f"up to {num(act['roll_residual_max_abs_rad'], 180 / math.pi, '{:.3g}')} deg"])
    return rows
