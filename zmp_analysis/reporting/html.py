"""HTML pages from the jinja2 templates in ``zmp_analysis/reporting/templates/``.

Three pages share one base template and one stylesheet: ``report.html`` of a
log (:func:`render_report`), the batch's ``index.html``
(:mod:`zmp_analysis.reporting.batch`) and ``paper.html``
(:mod:`zmp_analysis.reporting.paper`). Each is self-contained: inline CSS,
figures embedded as ``data:image/png;base64`` URIs, no script and no
reference to the network.

The Python side formats every number into text (:func:`num`, :func:`mm`);
the templates only lay the text out. Autoescaping is on and every value a
template prints goes through :func:`esc`, so text from a log can neither add
markup nor form a link.
"""

from __future__ import annotations

import base64
import functools
import html
import math

import jinja2
from markupsafe import Markup

from zmp_analysis.analysis.events import Events
from zmp_analysis.reporting.scene import FORCE_SCALE_M_PER_N

__all__ = ["FLAG_COLORS", "VERDICT_CLASSES", "esc", "mm", "num", "render", "render_report"]

#: Colour of each flag kind, by severity (most serious first, as
#: :data:`~zmp_analysis.analysis.verdict.SEVERITY`): reds for a wheel off the floor
#: and the ZMP near the support edge, orange and amber for how the ZMP moves
#: inside it, olive and grey-blue for what the report cannot show or the log
#: contradicts. Its name in the report's flag table and its marks in the figures.
FLAG_COLORS = {"lift_off": "#b00020", "margin": "#e53935", "overshoot": "#e67e22", "steady_band": "#d4a017",
               "filtered_content": "#7d8c1e", "roll_residual": "#5d6d7e"}

#: Page class of each verdict's badge.
VERDICT_CLASSES = {"unsafe": "bad", "marginal": "warn", "safe": "ok"}

_DEG_PER_RAD = 180 / math.pi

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


def _escaped(value):
    """The templates' ``finalize``: every printed value through :func:`esc`
    (markup the templates build themselves, such as macro output, is kept)."""
    return value if isinstance(value, Markup) else Markup(esc(value))


@functools.cache
def _environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("zmp_analysis.reporting", "templates"),
        autoescape=True, finalize=_escaped, undefined=jinja2.StrictUndefined,
        trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True,
    )
    env.globals["flag_colors"] = FLAG_COLORS
    return env


def render(template: str, **context) -> str:
    """Render one of the package's templates (``"report.html.j2"``, ...) with ``context``."""
    return _environment().get_template(template).render(**context)


# --- numbers as text --------------------------------------------------------


def num(x, scale: float = 1.0, fmt: str = "{:.3g}", nan: str = "–") -> str:
    """``x * scale`` formatted with ``fmt``; ``nan`` for None, NaN and infinities;
    anything that is not a number as its text."""
    if x is None:
        return nan
    try:
        value = float(x)
    except (TypeError, ValueError):
        return str(x)
    if not math.isfinite(value):
        return nan
    return fmt.format(value * scale)


def mm(x) -> str:
    """A length in metres as signed millimetres to 0.1 mm."""
    return num(x, 1e3, "{:+.1f}")


def _s(x) -> str:
    return num(x, 1.0, "{:.3f}")


def _deg(x, fmt: str = "{:+.2f}") -> str:
    return num(x, _DEG_PER_RAD, fmt)


# --- report.html --------------------------------------------------------------


def render_report(analysis, events: Events, summ: dict, figures: dict[str, bytes],
                  snapshots: list[dict] | None = None) -> str:
    """The page ``report.html`` of one log.

    Parameters
    ----------
    analysis : Analysis
        The analysed log (the page reads everything it shows from ``summ`` and ``events``).
    events : Events
        The log's transients, steady windows and flags.
    summ : dict
        The log's ``summary.json`` content.
    figures : dict of str to bytes
        PNG files by key: ``zmp``, ``forces``, ``roll``, ``support``, ``margin`` and optionally ``spectrum``.
    snapshots : list of dict, optional
        Pose snapshots (:func:`zmp_analysis.reporting.snapshots.snapshots`):
        ``time_s``, ``title``, ``png``.
    """
    params = summ["event_parameters"]
    return render(
        "report.html.j2",
        name=summ["log"],
        head=(f"{summ['path'] or summ['log']} · solver {summ['solver']} · robot {summ['robot']} · "
              f"{summ['samples']} samples · {num(summ['duration_s'], 1, '{:.2f}')} s"),
        timeseries_file=summ.get("timeseries_file") or "timeseries.csv",
        verdict=events.verdict,
        verdict_class=VERDICT_CLASSES.get(events.verdict, "bad"),
        verdict_sentence=events.verdict_sentence(),
        summary_rows=_summary_rows(summ, events),
        flags=[_flag_row(f) for f in events.flags_by_severity()],
        figures={key: base64.b64encode(data).decode("ascii") for key, data in figures.items()},
        snapshots=[{"caption": f"{s['title']} at t = {_s(s['time_s'])} s",
                    "png": base64.b64encode(s["png"]).decode("ascii")} for s in snapshots or ()],
        streamed=bool(getattr(analysis, "streamed", False)),
        force_scale=f"{FORCE_SCALE_M_PER_N * 1e3:g} mm",
        cutoff_reason=summ.get("cutoff_reason") or "",
        transients=_transient_table(events, params),
        steady=_steady_table(events),
        metadata=list(summ["metadata"].items()),
        options=[*summ["options"].items(), *params.items()],
    )


def _summary_rows(summ: dict, events: Events) -> list[list[str]]:
    params = summ["event_parameters"]
    return [
        ["ZMP y range", f"{mm(summ['zmp_y_m']['min'])} … {mm(summ['zmp_y_m']['max'])} mm"],
        ["largest |ZMP y| in steady windows", f"{num(summ['steady_zmp_y_max_abs_m'], 1e3, '{:.1f}')} mm"
         f" (steady band ±{params['steady_band_m'] * 1e3:g} mm)"],
        ["largest transient overshoot", f"{num(summ['max_overshoot_m'], 1e3, '{:.1f}')} mm"
         f" (flag above {params['overshoot_threshold_m'] * 1e3:g} mm)"],
        ["smallest support margin", f"{num(summ['min_margin_m'], 1e3, '{:.1f}')} mm at t = {_s(summ['min_margin_time_s'])} s"
         f" (flag below {params['margin_threshold_m'] * 1e3:g} mm)"],
        ["closest to tipping", _closest_text(summ.get("closest_to_tipping"))],
        ["smallest normal force", ", ".join(f"{k} {num(v, 1, '{:.1f}')} N" for k, v in summ["fz_min_N"].items())],
        ["samples with lift-off", str(summ["lift_off_samples"])],
        *_filter_rows(summ),
        *_actuator_rows(summ.get("actuators") or {}),
        ["steady windows / transients", f"{len(events.steady_windows)} / {len(events.transients)}"],
    ]


def _closest_text(closest: dict | None) -> str:
    """The summary-table cell of the closest-to-tipping instant."""
    if not closest:
        return "– (the ZMP is undefined throughout)"
    edge = f"edge opposite the {closest['edge']} wheel" if closest.get("edge") else "support edge"
    phase = f", {closest['phase']}" if closest.get("phase") else ""
    return (f"{num(closest['margin_m'], 1e3, '{:.1f}')} mm from the {edge} at t = {_s(closest['time_s'])} s{phase}; "
            f"ZMP x {mm(closest['zmp_x_m'])} mm, y {mm(closest['zmp_y_m'])} mm")


def _flag_value(value, unit: str) -> str:
    """A flag's value in the unit the summary uses for its quantity: lengths in
    mm to 0.1 mm, angles in degrees to 3 significant digits (as the summary's
    roll residual), anything else to one decimal in its own unit."""
    if unit == "m":
        return num(value, 1e3, "{:.1f}") + " mm"
    if unit == "rad":
        return _deg(value, "{:.3g}") + " deg"
    return num(value, 1, "{:.1f}") + f" {unit}"


def _flag_row(flag) -> dict:
    return {"kind": flag.kind, "time": _s(flag.time_s), "value": _flag_value(flag.value, flag.unit),
            "message": flag.message}


def _transient_table(events: Events, params: dict) -> dict:
    """Header, rows, numeric columns and row classes of the transients table."""
    rows = [
        [tr.kind, _s(tr.start_s), _s(tr.demand_end_s), _s(tr.end_s),
         num(tr.turn_demand_before_m_s2, 1, "{:+.3f}") + " → " + num(tr.turn_demand_after_m_s2, 1, "{:+.3f}"),
         f"{mm(tr.band_low_m)} … {mm(tr.band_high_m)}", _s(tr.peak_time_s), mm(tr.peak_zmp_y_m),
         num(tr.overshoot_m, 1e3, "{:.1f}"), "yes" if tr.flagged else "no",
         _deg(tr.roll_initial_rad) + " → " + _deg(tr.roll_final_rad),
         num(tr.roll_overshoot_pct, 1, "{:.1f}"), _s(tr.roll_peak_time_s), num(tr.roll_settling_time_s, 1, "{:.2f}")]
        for tr in events.transients
    ]
    header = ["kind", "start [s]", "demand constant [s]", "end [s]", "v·ω [m/s²]", "steady band [mm]",
              "peak time [s]", "peak ZMP y [mm]", "overshoot [mm]", "flagged", "roll [deg]", "roll overshoot [%]",
              "roll peak [s]", f"roll settling ({params['settling_threshold'] * 100:g} %) [s]"]
    return {"header": header, "rows": rows, "numeric": {1, 2, 3, 6, 7, 8, 11, 12, 13},
            "classes": ["flagged" if tr.flagged else "" for tr in events.transients]}


def _steady_table(events: Events) -> dict:
    """Header, rows and numeric columns of the steady-windows table."""
    rows = [
        [_s(w.start_s), _s(w.end_s), _s(w.demand_start_s), num(w.turn_demand_m_s2, 1, "{:+.3f}"),
         f"{mm(w.zmp_y_min_m)} … {mm(w.zmp_y_max_m)}", num(w.zmp_y_max_abs_m, 1e3, "{:.1f}"),
         _deg(w.roll_mean_rad), num(w.min_margin_m, 1e3, "{:.1f}"),
         num(w.tau_id_mean_Nm, 1, "{:+.2f}"), num(w.tau_logged_mean_Nm, 1, "{:+.2f}")]
        for w in events.steady_windows
    ]
    header = ["start [s]", "end [s]", "demand constant since [s]", "v·ω [m/s²]", "ZMP y range [mm]",
              "max |ZMP y| [mm]", "mean roll [deg]", "min margin [mm]", "mean τ_id [N m]", "mean τ logged [N m]"]
    return {"header": header, "rows": rows, "numeric": {0, 1, 2, 3, 5, 6, 7, 8, 9}}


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
        ["low-pass cutoff", f"{cutoff} ({fc.get('method')})"],
        ["ZMP movement the filter removed", removed],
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
        rows.append(["roll from the strokes − logged roll", f"up to {_deg(act['roll_residual_max_abs_rad'], '{:.3g}')} deg"])
    return rows
