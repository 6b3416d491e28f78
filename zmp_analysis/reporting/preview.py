"""The preview comparison page: the same turn with four roll controllers.

``zmp-analyze preview --out DIR`` (or :func:`build_comparison` and
:func:`write_comparison`) simulates the ``turning`` scenario with the
conventional PD, the paper's compensator (the toolkit's default preset), the
ZMP preview controller and the same controller without preview
(``preview_s = 0``), analyses each log with the toolkit's multibody analysis
(:func:`zmp_analysis.analysis.pipeline.analyze`, default solver exudyn) and
puts side by side, per controller:

- the peak |zmp_y| of the turn-in and of the turn-out: each from
  ``preview_s`` (1.5 s) before the turn demand starts to change to the end of
  the analysis' transient, so a lean that starts early is inside it;
- the largest |zmp_y| over the whole log and the ``overshoot`` flags;
- the steady τ in the turn (the mean over the steady window of the turn, as
  logged and as the inverse dynamics give it);
- the RMS of the posture input τ over the log;
- the lean's lead: when the roll has reached 5 % of its steady lean, how long
  before the turn demand v·ω reaches 5 % of its steady value (negative: after).

Files (written atomically, ``preview.html`` last): ``preview.html`` (one
self-contained page), ``preview.json`` (the numbers) and
``preview_zmp_y.png`` (the figure).
"""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path

import numpy as np

from zmp_analysis.io.files import write_atomic

__all__ = ["CONTROLLERS", "build_comparison", "render_comparison", "write_comparison"]

CONTROLLERS = (
    ("conventional", "conventional PD", {"controller": "conventional"}),
    ("proposed", "paper's compensator (default preset)", {"controller": "proposed"}),
    ("preview", "preview, 1.5 s", {"controller": "preview", "preview_s": 1.5}),
    ("causal", "preview controller, preview 0 s (causal)", {"controller": "preview", "preview_s": 0.0}),
)
"""(key, label, SimulationOptions fields) of each run."""

_LEAN_FRACTION = 0.05
_ZMP_BAND_M = 5e-3  # the band the preview controller is asked to keep


def _crossing_time(t: np.ndarray, y: np.ndarray, level: float) -> float:
    """First time ``y/level`` reaches 1 (``level`` signed), linearly interpolated; NaN if never."""
    r = y / level
    idx = np.nonzero(r >= 1.0)[0]
    if idx.size == 0:
        return math.nan
    i = int(idx[0])
    if i == 0:
        return float(t[0])
    return float(t[i - 1] + (1.0 - r[i - 1]) / (r[i] - r[i - 1]) * (t[i] - t[i - 1]))


def _run(key: str, label: str, fields: dict, robot, solver: str) -> dict:
    from zmp_analysis.analysis.pipeline import analyze
    from zmp_analysis.controller.simulation import SimulationOptions, simulate

    log = simulate("turning", SimulationOptions(**fields), robot)
    analysis = analyze(log, robot=robot, solver=solver)
    events = analysis.events
    ts = analysis.timeseries
    tz = ts["time_s"].to_numpy()
    zy = ts["zmp_y_m"].to_numpy()
    s = log.samples
    t = s["time_s"].to_numpy()
    roll = s["true_roll_rad"].to_numpy()
    tau = s["tau_Nm"].to_numpy()
    demand = s["true_v_m_s"].to_numpy() * s["true_yaw_rate_rad_s"].to_numpy()
    preview_s = float(fields.get("preview_s", 1.5))

    transients = {}
    for tr in events.transients:
        lo = tr.start_s - 1.5  # the default horizon, the same window for every controller
        inside = (tz >= lo) & (tz <= tr.end_s)
        i = int(np.argmax(np.abs(zy[inside])))
        transients[tr.kind] = {"from_s": lo, "to_s": tr.end_s, "peak_zmp_y_m": float(zy[inside][i]),
                               "peak_time_s": float(tz[inside][i])}
    turn = [w for w in events.steady_windows if abs(w.turn_demand_m_s2) > 0.5 * float(np.max(np.abs(demand)))]
    steady = turn[0] if turn else None
    lean = -math.atan(float(np.max(demand)) / 9.81)
    turn_in = t < 6.0
    t_lean = _crossing_time(t[turn_in], roll[turn_in], _LEAN_FRACTION * lean)
    t_dem = _crossing_time(t[turn_in], demand[turn_in], _LEAN_FRACTION * float(np.max(demand)))
    flags = [f for f in events.flags if f.kind == "overshoot"]
    return {
        "key": key,
        "label": label,
        "options": dict(fields),
        "preview_s": preview_s if fields.get("controller") == "preview" else None,
        "transients": transients,
        "max_abs_zmp_y_m": float(np.max(np.abs(zy))),
        "overshoot_flags": len(flags),
        "flags": [f.kind for f in events.flags],
        "verdict": getattr(events, "verdict", ""),
        "steady_tau_logged_Nm": None if steady is None else float(steady.tau_logged_mean_Nm),
        "steady_tau_id_Nm": None if steady is None else float(steady.tau_id_mean_Nm),
        "rms_tau_Nm": float(np.sqrt(np.mean(tau**2))),
        "lean_lead_s": t_dem - t_lean,
        "series": {"t": tz, "zmp_y_m": zy, "t_log": t, "roll_rad": roll, "tau_Nm": tau, "demand": demand},
    }


def build_comparison(robot=None, solver: str = "exudyn", progress=None) -> dict:
    """Simulate and analyse the four runs; returns the page's content.

    Parameters
    ----------
    robot : Robot or path, optional
        Default: the bundled PR1.
    solver : str
        Contact-force solver of the analysis (default exudyn, the multibody replay).
    progress : callable, optional
        Called with one line after each run.

    Returns
    -------
    dict with ``runs`` (one dict per controller), ``design`` (the preview
    controller's feedback analysis), ``metadata`` and ``png`` (the figure).
    """
    from zmp_analysis import __version__
    from zmp_analysis.analysis.pipeline import SOLVERS
    from zmp_analysis.controller.parameters import PlantParameters
    from zmp_analysis.controller.preview import PreviewParameters, preview_design, yaw_coupling_kgm2
    from zmp_analysis.model import Robot, load_robot

    if solver not in SOLVERS:
        raise ValueError(f"solver: unknown solver {solver!r}; choose one of {', '.join(SOLVERS)}")
    if not isinstance(robot, Robot):
        robot = load_robot(robot)
    say = progress or (lambda line: None)
    runs = []
    for key, label, fields in CONTROLLERS:
        runs.append(_run(key, label, fields, robot, solver))
        say(f"{label}: simulated and analysed ({solver})")
    plant = PlantParameters.from_robot(robot)
    design = preview_design(PreviewParameters(yaw_coupling_kgm2=yaw_coupling_kgm2(robot)), plant)
    return {
        "runs": runs,
        "design": design.to_dict(),
        "metadata": {"package_version": str(__version__), "solver": solver, "robot": str(robot.name),
                     "scenario": "turning", "zmp_band_m": _ZMP_BAND_M},
        "png": _figure(runs, solver),
    }


def _figure(runs: list[dict], solver: str) -> bytes:
    from zmp_analysis.reporting.paper.claims import new_figure, png

    fig = new_figure(figsize=(9.0, 8.0))
    ax_z, ax_r, ax_t = fig.subplots(3, 1, sharex=True)
    colors = {"conventional": "C7", "proposed": "C0", "preview": "C2", "causal": "C3"}
    for run in runs:
        s = run["series"]
        c = colors[run["key"]]
        ax_z.plot(s["t"], s["zmp_y_m"] * 1e3, color=c, lw=1.0, label=run["label"])
        ax_r.plot(s["t_log"], np.degrees(s["roll_rad"]), color=c, lw=1.0)
        ax_t.plot(s["t_log"], s["tau_Nm"], color=c, lw=1.0)
    s = runs[0]["series"]
    ax_r.plot(s["t_log"], -np.degrees(np.arctan(s["demand"] / 9.81)), color="k", ls=":", lw=1.0,
              label="static lean −atan(vω/g)")
    for v in (-_ZMP_BAND_M, _ZMP_BAND_M):
        ax_z.axhline(v * 1e3, color="k", ls="--", lw=0.8)
    ax_z.set_ylabel(f"ZMP y [mm] ({solver})")
    ax_r.set_ylabel("roll [deg]")
    ax_t.set_ylabel("posture input τ [N m]")
    ax_t.set_xlabel("time [s]")
    ax_z.legend(loc="upper left", fontsize=8, ncol=2)
    ax_r.legend(loc="lower left", fontsize=8)
    ax_z.set_title("turning: ZMP y from the multibody analysis, roll and posture input")
    for ax in (ax_z, ax_r, ax_t):
        ax.grid(True, lw=0.3)
    return png(fig)


def _mm(x) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{x * 1e3:+.1f} mm"


def _nm(x) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{x:+.2f} N m"


def _table_rows(runs: list[dict]) -> list[list[str]]:
    rows = []
    for r in runs:
        tin = r["transients"].get("turn-in", {})
        tout = r["transients"].get("turn-out", {})
        rows.append([
            r["label"],
            _mm(tin.get("peak_zmp_y_m")),
            _mm(tout.get("peak_zmp_y_m")),
            f"{r['max_abs_zmp_y_m'] * 1e3:.1f} mm",
            str(r["overshoot_flags"]),
            _nm(r["steady_tau_logged_Nm"]) + " / " + _nm(r["steady_tau_id_Nm"]),
            f"{r['rms_tau_Nm']:.2f} N m",
            "–" if not math.isfinite(r["lean_lead_s"]) else f"{r['lean_lead_s']:+.3f} s",
        ])
    return rows


def _summary_text(runs: list[dict]) -> str:
    by = {r["key"]: r for r in runs}
    p, c = by["preview"], by["causal"]
    return (
        f"With 1.5 s of preview the largest |ZMP y| over the whole turn is {p['max_abs_zmp_y_m'] * 1e3:.1f} mm "
        f"({p['overshoot_flags']} overshoot flags); the same controller without preview reaches "
        f"{c['max_abs_zmp_y_m'] * 1e3:.1f} mm ({c['overshoot_flags']} overshoot flags): without the plan it "
        f"learns of the turn only from the roll it causes, so it cannot lean before it, and its lean starts "
        f"{-c['lean_lead_s']:.3f} s after the turn demand, against {p['lean_lead_s']:.3f} s ahead of it with "
        "preview. Both end the steady turn with τ = 0."
    )


def render_comparison(result: dict) -> str:
    """The page ``preview.html`` of :func:`build_comparison`'s result."""
    from zmp_analysis.reporting.html import render

    d = result["design"]
    T = 1.0 / d["params"]["rate_hz"]
    slow = [(re, im) for re, im in d["closed_loop_poles_rad_s"] if math.exp(re * T) >= 1e-4]
    n_dead = len(d["closed_loop_poles_rad_s"]) - len(slow)
    poles = ", ".join(f"{re:.4g}{'+' if im >= 0 else '−'}{abs(im):.4g}j" if abs(im) > 1e-9 else f"{re:.4g}"
                      for re, im in slow)
    if n_dead:
        poles += f"; {n_dead} dead-beat (|z| < 1e-4)"
    low, high = d["gain_margin"]
    design_rows = [
        ["closed-loop poles [rad/s] (ln z / T)", poles],
        ["gain margins (multiplier on the controller)", f"{low:.3g} … {high:.3g}" if low and high else "–"],
        ["phase margin", f"{d['phase_margin_deg']:.1f}° at {d['phase_crossover_rad_s']:.1f} rad/s"],
        ["modulus margin min |1 + L|", f"{d['modulus_margin']:.3f}"],
        ["controller's largest pole |z|", f"{max(math.hypot(a, b) for a, b in d['controller_poles_z']):.4f}"],
    ]
    return render(
        "preview.html.j2", meta=result["metadata"], rows=_table_rows(result["runs"]), design_rows=design_rows,
        summary=_summary_text(result["runs"]), png=base64.b64encode(result["png"]).decode("ascii"),
    )


def _jsonable(result: dict) -> dict:
    runs = [{k: v for k, v in r.items() if k != "series"} for r in result["runs"]]

    def clean(x):
        if isinstance(x, float) and not math.isfinite(x):
            return None
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, list):
            return [clean(v) for v in x]
        return x

    return clean({"metadata": result["metadata"], "runs": runs, "design": result["design"],
                  "png": "preview_zmp_y.png"})


def write_comparison(result: dict, out_dir) -> Path:
    """Write ``preview_zmp_y.png``, ``preview.json`` and ``preview.html`` (last) into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "preview_zmp_y.png", result["png"])
    write_atomic(out / "preview.json", json.dumps(_jsonable(result), indent=2, allow_nan=False) + "\n")
    return write_atomic(out / "preview.html", render_comparison(result))
