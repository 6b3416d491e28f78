"""Figs. 12–15 and 18 of the paper page: the simulated experiments.

- Figs. 12–13: the ``friction`` scenario of :func:`zmp_analysis.controller.simulation.simulate`
  with its defaults, once as it is and once with ``dither=True,
  friction_comp=True``; the parameters used are read back from the log header.
- Figs. 14–15 and 18: the ``turning`` scenario with the options of the bundled
  ``logs/turning_default.csv`` (:data:`zmp_analysis.controller.scenarios.BUNDLED_LOGS`),
  analysed by :func:`zmp_analysis.analysis.pipeline.analyze` and
  :func:`zmp_analysis.analysis.events.find_events`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from zmp_analysis.reporting.paper.claims import PAPER, Section, bound, close, new_figure, png

__all__ = ["friction_sections", "turn_sections"]


# --- Figs. 12–13: friction ----------------------------------------------------


def _lowpass(t: np.ndarray, y: np.ndarray, cutoff_hz: float) -> np.ndarray:
    """Zero-phase Butterworth low-pass, like the paper's red line in Fig. 12(b)."""
    from scipy.signal import butter, sosfiltfilt

    fs = 1.0 / float(np.median(np.diff(t)))
    sos = butter(2, cutoff_hz, fs=fs, output="sos")
    return sosfiltfilt(sos, y)


#: Cut-off of the low-pass of τ in Figs. 12(b), 13(b) [Hz]: below the 10 Hz
#: dither, above the friction oscillation.
_TAU_FILTER_HZ = 2.0

_FRICTION_META = (
    "scenario", "controller", "preset", "kc_Nm_s_rad", "w1_hz", "w2_hz", "coulomb_Nm", "dither",
    "dither_amplitude_rad_s", "dither_frequency_hz", "friction_comp", "friction_comp_Nm",
    "friction_comp_band_rad_s", "friction_comp_law", "duration_s", "rate_hz", "initial_roll_rad",
    "integration_step_s", "package_version",
)


def _friction_meta(log) -> dict:
    meta = dict(log.metadata)
    keys = [k for k in _FRICTION_META if k in meta] + sorted(
        k for k in meta if k not in _FRICTION_META and ("friction" in k or "dither" in k or "coulomb" in k)
    )
    return {k: meta[k] for k in keys}


def _extrema(y: np.ndarray) -> np.ndarray:
    """Indices of the turning points of a swing (prominence ≥ a quarter of its range)."""
    from scipy.signal import find_peaks

    span = float(np.ptp(y)) if y.size else 0.0
    if span <= 0:
        return np.array([], dtype=int)
    hi, _ = find_peaks(y, prominence=0.25 * span)
    lo, _ = find_peaks(-y, prominence=0.25 * span)
    return np.sort(np.concatenate([hi, lo]))


def _friction_figure(log, title: str, tau_lp: np.ndarray, extrema: np.ndarray, show_band: bool) -> bytes:
    s = log.samples
    t = s["time_s"].to_numpy()
    roll = s["roll_rad"].to_numpy()
    tau = s["tau_Nm"].to_numpy()
    fig = new_figure(figsize=(9.0, 5.2))
    ax_r, ax_t = fig.subplots(2, 1, sharex=True)
    ax_r.plot(t, roll, color="C0", lw=0.8, label="roll θ")
    if show_band:
        for v in (PAPER["fig12_roll_max_rad"], PAPER["fig12_roll_min_rad"]):
            ax_r.axhline(v, color="C2", ls="--", lw=1)
        ax_r.plot([], [], color="C2", ls="--", label="paper: +0.07 / −0.08 rad")
    else:
        ax_r.axhline(0, color="C2", ls="--", lw=1, label="paper: 0 rad")
    if extrema.size:
        ax_r.plot(t[extrema], roll[extrema], ".", ms=2, color="C3", label="at the extremes (within 5 % of the swing)")
    ax_r.set_ylabel("(a) roll [rad]")
    ax_r.set_title(title)
    ax_r.legend(fontsize=8, loc="upper right")
    ax_t.plot(t, tau, color="C0", lw=0.5, alpha=0.7, label="τ (controller + compensation)")
    ax_t.plot(t, tau_lp, color="C3", lw=1.2, label=f"τ low-passed ({_TAU_FILTER_HZ:g} Hz, zero phase)")
    if extrema.size:
        ax_t.plot(t[extrema], tau[extrema], ".", ms=2, color="k", label="τ while the roll is at its extremes")
    ax_t.axhline(0, color="0.5", lw=0.7)
    ax_t.set_ylabel("(b) τ [N m]")
    ax_t.set_xlabel("time [s]")
    ax_t.legend(fontsize=8, loc="upper right")
    for ax in (ax_r, ax_t):
        ax.grid(True, alpha=0.3)
    return png(fig)


def friction_sections(robot) -> list[Section]:
    """Figs. 12–13: the friction scenario without, then with dither and compensation."""
    from zmp_analysis.controller.scenarios import SimulationOptions
    from zmp_analysis.controller.simulation import simulate

    # The scenario's own defaults; only the log rate is chosen here (modest, for speed).
    plain = simulate("friction", SimulationOptions(rate_hz=500.0), robot)
    comp = simulate("friction", SimulationOptions(rate_hz=500.0, dither=True, friction_comp=True), robot)
    return [_friction_section(plain, 12), _friction_section(comp, 13)]


def _friction_section(log, fig_no: int) -> Section:
    """The section of Fig. 12 (``fig_no`` 12) or Fig. 13 (13) from its simulated log."""
    s = log.samples
    t = s["time_s"].to_numpy()
    roll = s["roll_rad"].to_numpy()
    tau = s["tau_Nm"].to_numpy()
    tau_lp = _lowpass(t, tau, _TAU_FILTER_HZ)
    meta = _friction_meta(log)
    fc = float(meta.get("coulomb_Nm", "nan"))
    # The first tenth of the run is the response to the initial disturbance.
    settled = t >= t[0] + 0.1 * (t[-1] - t[0])
    second_half = t >= t[0] + 0.5 * (t[-1] - t[0])
    numbers = {"simulation": meta, "samples": len(log), "duration_s": log.duration_s}
    if fig_no == 12:
        claims, text, title, show_band, ext_plot = _fig12_claims(t, roll, tau, settled, numbers)
    else:
        claims, text, title, show_band, ext_plot = _fig13_claims(t, roll, tau, tau_lp, fc, second_half, numbers)
    image = _friction_figure(log, title, tau_lp, ext_plot, show_band)
    return Section(
        key=f"fig{fig_no}_friction" + ("_compensated" if fig_no == 13 else ""),
        figure=fig_no,
        title=title.split(" — ", 1)[1].capitalize(),
        text=text + " Parameters used: " + "; ".join(f"{k} = {v}" for k, v in meta.items()) + ".",
        png=image,
        claims=claims,
        numbers=numbers,
    )


def _fig12_claims(t, roll, tau, settled, numbers: dict):
    """Fig. 12's claims (sustained stick–slip), text, title, band and marked samples; adds to ``numbers``."""
    ext = _extrema(roll[settled])
    ext = np.flatnonzero(settled)[ext] if ext.size else ext
    r_max = float(roll[settled].max())
    r_min = float(roll[settled].min())
    # "At the extremes": where the roll dwells within 5 % of its swing of its largest or
    # smallest value. The median ignores the few samples after the reversal has begun.
    swing = r_max - r_min
    dwell = settled & ((roll >= r_max - 0.05 * swing) | (roll <= r_min + 0.05 * swing))
    tau_span = float(np.max(np.abs(tau[settled])))
    tau_dwell = float(np.median(np.abs(tau[dwell]))) if dwell.any() else math.nan
    numbers.update({
        "roll_max_rad": r_max,
        "roll_min_rad": r_min,
        "turning_points": int(ext.size),
        "turning_point_times_s": [float(x) for x in t[ext]],
        "period_s": float(np.mean(np.diff(t[ext])) * 2.0) if ext.size > 1 else None,
        "tau_max_abs_Nm": tau_span,
        "tau_at_extremes_median_abs_Nm": tau_dwell,
        "tau_at_extremes_fraction": tau_dwell / tau_span if tau_span > 0 else math.nan,
    })
    claims = [
        close("the roll oscillates up to about 0.07 rad", PAPER["fig12_roll_max_rad"], r_max, 0.01, "rad",
               "the paper prints the extremes to 0.01 rad; largest roll after the first tenth of the run",
               fmt="{:.3f}"),
        close("… and down to about −0.08 rad", PAPER["fig12_roll_min_rad"], r_min, 0.01, "rad",
               "as above, smallest roll", fmt="{:.3f}"),
        bound("the roll keeps oscillating (a sustained stick–slip cycle)", "oscillating",
               float(ext.size), 3.0, "turning points",
               "turning points with a prominence of at least a quarter of the swing after the first tenth "
               "of the run; three make one full cycle", fmt="{:.0f}", below=False),
        bound("τ is zero when the roll is at 0.07 rad and −0.08 rad", "0",
               numbers["tau_at_extremes_fraction"], 0.1, "of max |τ|",
               "median |τ| while the roll dwells within 5 % of its swing of an extreme, over the largest "
               "|τ|; 'zero' on a plot spanning the whole swing of τ is within a tenth of it (the log has "
               "no sensor noise, so τ is used as logged)", fmt="{:.3g}"),
    ]
    ext_plot = np.flatnonzero(dwell)
    text = (
        "The 'friction' scenario with its defaults (no dither, no compensation): Coulomb friction on the "
        "posture actuator as stick–slip under the scenario's default controller. The parameters used "
        "are read back from the simulated log's header."
    )
    title = "Fig. 12 — friction, no compensation"
    show_band = True
    return claims, text, title, show_band, ext_plot


def _fig13_claims(t, roll, tau, tau_lp, fc: float, second_half, numbers: dict):
    """Fig. 13's claims (roll and steady τ at zero), text, title, band and marked samples; adds to ``numbers``."""
    r_mean = float(np.mean(roll[second_half]))
    r_lp = _lowpass(t, roll, _TAU_FILTER_HZ)
    r_max_abs = float(np.max(np.abs(r_lp[second_half])))
    tau_mean = float(np.mean(tau[second_half]))
    tol_tau = 0.1 * fc if math.isfinite(fc) and fc > 0 else 0.1
    numbers.update({
        "roll_mean_second_half_rad": r_mean,
        "roll_lowpass_max_abs_second_half_rad": r_max_abs,
        "roll_max_abs_second_half_rad": float(np.max(np.abs(roll[second_half]))),
        "tau_mean_second_half_Nm": tau_mean,
        "tau_lowpass_range_second_half_Nm": [float(tau_lp[second_half].min()),
                                             float(tau_lp[second_half].max())],
    })
    claims = [
        close("the roll is controlled to 0", 0.0, r_max_abs, 0.01, "rad",
               f"largest |roll| (low-passed at {_TAU_FILTER_HZ:g} Hz, removing the dither) over the second "
               "half of the run; the paper's roll axis resolves 0.01 rad (Fig. 12's printed extremes)",
               fmt="{:.2g}"),
        close("the steady component of τ is 0", 0.0, tau_mean, tol_tau, "N m",
               f"mean τ over the second half of the run (many dither periods); a tenth of the actuator's "
               f"Coulomb friction Fc = {fc:g} N m, the moment τ would otherwise have to hold",
               fmt="{:.3g}"),
    ]
    text = (
        "The same scenario with dither=True and friction_comp=True and otherwise its defaults; the dither "
        "(Eq. 9) and the compensation (Eq. 10) are the simulation's own, read back from the log header."
    )
    title = "Fig. 13 — friction, with dither and compensation"
    show_band = False
    ext_plot = np.array([], dtype=int)
    return claims, text, title, show_band, ext_plot


# --- Figs. 14, 15, 18: the turn -----------------------------------------------


def _turning_log(robot):
    from zmp_analysis.controller.scenarios import BUNDLED_LOGS, SimulationOptions
    from zmp_analysis.controller.simulation import simulate

    scenario, options = BUNDLED_LOGS.get("turning_default.csv", ("turning", SimulationOptions()))
    return simulate(scenario, options, robot)


def _yaw_ramps(t: np.ndarray, yaw_rad_s: np.ndarray) -> list[tuple[float, float]]:
    """Intervals [s] in which the yaw rate moves between zero and its plateau.

    A sample is inside a ramp when |ω| lies more than 0.01 % of its largest value
    away from both 0 and that largest value (a simulated log has no noise to hide in).
    """
    top = float(np.max(np.abs(yaw_rad_s)))
    if top <= 0:
        return []
    a = np.abs(yaw_rad_s)
    inside = (a > 1e-4 * top) & (a < (1 - 1e-4) * top)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], inside.astype(np.int8), [0]])))
    return [(float(t[i]), float(t[min(j, len(t)) - 1])) for i, j in zip(edges[::2], edges[1::2])]


def _turn_window(events):
    """The steady window of the turn: the one with the largest |v·ω|."""
    windows = [w for w in events.steady_windows if math.isfinite(w.turn_demand_m_s2)]
    if not windows:
        return None
    return max(windows, key=lambda w: abs(w.turn_demand_m_s2))


def turn_sections(robot, solver: str) -> list[Section]:
    """Figs. 14, 15 and 18: the bundled turning run, simulated and analysed with ``solver``."""
    run = _turn_run(robot, solver)
    return [_fig14(run), _fig15(run), _fig18(run)]


class _TurnRun(NamedTuple):
    """The simulated turn, its analysis and events, and the turn's timing from the wheel speeds."""

    robot: object
    solver: str
    log: object
    analysis: object
    events: object
    s: object
    t: np.ndarray
    meta: dict
    window: object
    turn_start: float
    turn_end: float
    ramps: list
    ramps_text: str
    sim_meta: dict


def _turn_run(robot, solver: str) -> _TurnRun:
    from zmp_analysis.analysis.events import find_events
    from zmp_analysis.analysis.pipeline import AnalysisOptions, analyze

    log = _turning_log(robot)
    analysis = analyze(log, robot=robot, options=AnalysisOptions(solver=solver))
    events = find_events(analysis)
    s = log.samples
    t = s["time_s"].to_numpy()
    meta = dict(log.metadata)
    window = _turn_window(events)
    next_tr = None
    if window is not None:
        later = [tr for tr in events.transients if tr.start_s >= window.end_s - 1e-9]
        next_tr = min(later, key=lambda tr: tr.start_s) if later else None
    turn_start = window.demand_start_s if window else math.nan
    turn_end = next_tr.start_s if next_tr else (window.end_s if window else math.nan)
    yaw_rate = robot.wheel_radius_m * (s["wheel_right_rad_s"].to_numpy() - s["wheel_left_rad_s"].to_numpy()) / robot.track_m
    ramps = _yaw_ramps(t, yaw_rate)
    ramps_text = " and ".join(f"{a:.2f}–{b:.2f} s" for a, b in ramps) or "none"
    sim_meta = {k: meta[k] for k in ("scenario", "controller", "preset", "kc_Nm_s_rad", "turn_speed_m_s",
                                      "turn_yaw_rate_rad_s", "duration_s", "rate_hz", "wheel_radius_m", "track_m")
                if k in meta}
    return _TurnRun(robot, solver, log, analysis, events, s, t, meta, window, turn_start, turn_end, ramps,
                    ramps_text, sim_meta)


def _fig14(run: _TurnRun) -> Section:
    """Fig. 14: the wheel speeds and the turn's constant stretch."""
    s, t, window, turn_start, turn_end = run.s, run.t, run.window, run.turn_start, run.turn_end
    ramps, ramps_text, sim_meta = run.ramps, run.ramps_text, run.sim_meta
    fig = new_figure(figsize=(9.0, 3.8))
    ax = fig.subplots()
    ax.plot(t, s["wheel_right_rad_s"], color="C3", label="right wheel")
    ax.plot(t, s["wheel_left_rad_s"], color="C0", label="left wheel")
    for x in (PAPER["turn_start_s"], PAPER["turn_end_s"]):
        ax.axvline(x, color="k", ls=":", lw=1)
    if window is not None:
        ax.axvspan(turn_start, turn_end, color="C2", alpha=0.12, label="constant demand (toolkit)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("wheel spin rate [rad/s]")
    ax.set_title("Fig. 14 — angular velocity of the right and left wheels (dotted: the paper's 4.0 s, 8.0 s)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return Section(
        key="fig14_wheels",
        figure=14,
        title="Angular velocity of the right and left wheels",
        text=(
            "The 'turning' scenario simulated with the options of the bundled logs/turning_default.csv "
            "(the toolkit's default controller): " + "; ".join(f"{k} = {v}" for k, v in sim_meta.items()) + ". "
            "The turn's constant stretch is the library's steady window of the turning demand v·ω "
            "(find_events), whose edges come from the wheel speeds alone. The yaw rate from the wheel speeds "
            f"ramps at {ramps_text}."
        ),
        png=png(fig),
        claims=[
            close("steady turning from 4.0 s", PAPER["turn_start_s"], turn_start, 0.1, "s",
                   "the demand-rate test (0.1 s smoothing) places the edge of a constant stretch to about 0.1 s",
                   fmt="{:.3f}"),
            close("… until 8.0 s", PAPER["turn_end_s"], turn_end, 0.1, "s", "as above", fmt="{:.3f}"),
        ],
        numbers={"simulation": sim_meta, "turn_demand_start_s": turn_start, "turn_demand_end_s": turn_end,
                 "yaw_rate_ramps_s": [list(r) for r in ramps],
                 "turn_demand_m_s2": window.turn_demand_m_s2 if window else None},
    )


def _fig15(run: _TurnRun) -> Section:
    """Fig. 15: roll and τ during the turn against the balancing lean θ*."""
    from zmp_analysis.controller.parameters import PlantParameters

    robot, s, t, meta, window = run.robot, run.s, run.t, run.meta, run.window
    plant = PlantParameters.from_robot(robot)
    v = float(meta.get("turn_speed_m_s", "nan"))
    yaw = float(meta.get("turn_yaw_rate_rad_s", "nan"))
    theta_star = -math.atan(v * yaw / plant.gravity_m_s2)
    roll = s["roll_rad"].to_numpy()
    tau = s["tau_Nm"].to_numpy()
    if window is not None:
        mid = 0.5 * (window.start_s + window.end_s)
        late = (t >= mid) & (t <= window.end_s)
    else:
        late = np.zeros_like(t, dtype=bool)
    roll_late = float(np.mean(roll[late])) if late.any() else math.nan
    tau_late = float(np.mean(tau[late])) if late.any() else math.nan
    centrifugal = plant.com_height_m * plant.mass_kg * v * yaw
    fig = new_figure(figsize=(9.0, 5.2))
    ax_r, ax_t = fig.subplots(2, 1, sharex=True)
    ax_r.plot(t, roll, color="C0", label="roll θ")
    ax_r.axhline(theta_star, color="C2", ls="--", lw=1, label=f"θ* = −atan(vω/g) = {theta_star:.4f} rad")
    ax_t.plot(t, tau, color="C0", label="τ")
    ax_t.axhline(0, color="0.5", lw=0.7)
    for ax in (ax_r, ax_t):
        for x in (PAPER["turn_start_s"], PAPER["turn_end_s"]):
            ax.axvline(x, color="k", ls=":", lw=1)
        if late.any():
            ax.axvspan(t[late][0], t[late][-1], color="C2", alpha=0.12)
        ax.grid(True, alpha=0.3)
    ax_r.set_ylabel("(a) roll [rad]")
    ax_r.set_title("Fig. 15 — roll and posture input during the turn (shaded: where the steady values are taken)")
    ax_r.legend(fontsize=8)
    ax_t.set_ylabel("(b) τ [N m]")
    ax_t.set_xlabel("time [s]")
    return Section(
        key="fig15_roll_tau",
        figure=15,
        title="Roll and control input for the turning motion",
        text=(
            "Roll and actuator roll moment of the same run. With the toolkit's signs the lean that balances a "
            "steady turn with τ = 0 is θ* = −atan(vω/g) (into the turn; Eq. 2 with θ > 0 toward −y); v and ω "
            "are the scenario's cruise speed and yaw rate from the log header. Steady values are means over "
            "the second half of the turn's steady window."
        ),
        png=png(fig),
        claims=[
            close("the roll is at its desired steady value during the turn", theta_star, roll_late,
                   0.01 * abs(theta_star), "rad",
                   "1 % of θ*: the slowest closed-loop pole (≈ −3 rad/s) leaves well under 1 % of the roll step "
                   "2.5 s after the turn-in", fmt="{:.5f}",
                   paper=f"θ* = −atan(vω/g) = {theta_star:.5f} rad"),
            close("the steady component of τ is 0 during the turn", 0.0, tau_late, 0.02 * abs(centrifugal), "N m",
                   f"2 % of hMvω = {centrifugal:.3g} N m, the moment a controller holding θ = 0 would need",
                   fmt="{:.3g}"),
        ],
        numbers={"theta_star_rad": theta_star, "turn_speed_m_s": v, "turn_yaw_rate_rad_s": yaw,
                 "roll_steady_rad": roll_late, "tau_steady_Nm": tau_late, "centrifugal_moment_Nm": centrifugal,
                 "roll_steady_deviation_from_theta_star": (roll_late - theta_star) / theta_star},
    )


def _fig18(run: _TurnRun) -> Section:
    """Fig. 18: the lateral ZMP of the turn, its steady band and transient peaks."""
    solver, analysis, events, window, ramps_text = run.solver, run.analysis, run.events, run.window, run.ramps_text
    ts = analysis.timeseries
    tz = ts["time_s"].to_numpy()
    zy = ts["zmp_y_m"].to_numpy()
    band = PAPER["zmp_band_m"]
    literal = (tz >= PAPER["turn_start_s"]) & (tz <= PAPER["turn_end_s"])
    literal_max = float(np.max(np.abs(zy[literal]))) if literal.any() else math.nan
    steady_max = window.zmp_y_max_abs_m if window else math.nan
    turn_in = [tr for tr in events.transients if window is not None and tr.end_s <= window.start_s + 1e-9]
    turn_out = [tr for tr in events.transients if window is not None and tr.start_s >= window.end_s - 1e-9]
    tr_in = max(turn_in, key=lambda tr: tr.start_s) if turn_in else None
    tr_out = min(turn_out, key=lambda tr: tr.start_s) if turn_out else None
    margin = ts["margin_m"].to_numpy()
    min_margin = float(np.nanmin(margin)) if np.isfinite(margin).any() else math.nan
    image = _fig18_figure(tz, zy, solver, band, tr_in, tr_out)
    peak_why = (
        "the paper says 'approximately'; half a second is about half of one of the simulated yaw-rate ramps. "
        f"The simulated yaw rate ramps at {ramps_text}, and the ZMP peaks inside each ramp, where the roll "
        "acceleration it demands is largest; the paper does not print its robot's ramps, so its peak times can "
        "be compared but not reproduced. Signs: a left turn (ω > 0) in the robot frame; the paper gives no "
        "turning direction, so its 'overshoot' and 'undershoot' are compared by time only"
    )
    claims = [
        bound("ZMP y within ±0.01 m during steady turning", "±0.01 m", steady_max, band, "m",
               f"largest |ZMP y| over the library's steady window of the turn "
               f"({window.start_s:.2f}–{window.end_s:.2f} s)" if window else "no steady window found",
               fmt="{:.4f}"),
        bound("… over the literal 4.0–8.0 s", "±0.01 m", literal_max, band, "m",
               "largest |ZMP y| over 4.0–8.0 s; the library's window starts 1 s after the demand settles, "
               "because the roll loop is still responding before that", fmt="{:.4f}"),
        close("overshoot at approximately 3.0 s", PAPER["overshoot_time_s"],
               tr_in.peak_time_s if tr_in else math.nan, 0.5, "s", peak_why, fmt="{:.3f}"),
        close("undershoot at approximately 9.0 s", PAPER["undershoot_time_s"],
               tr_out.peak_time_s if tr_out else math.nan, 0.5, "s", peak_why, fmt="{:.3f}"),
        bound("the stability margin is ensured during the turn", "ZMP inside the support polygon", min_margin,
               0.0, "m", "smallest signed distance of the ZMP to the support triangle's edges over the run",
               fmt="{:.4f}", below=False),
    ]

    def tr_dict(tr):
        return None if tr is None else {
            "kind": tr.kind, "start_s": tr.start_s, "end_s": tr.end_s, "peak_time_s": tr.peak_time_s,
            "peak_zmp_y_m": tr.peak_zmp_y_m, "overshoot_m": tr.overshoot_m, "flagged": tr.flagged,
        }

    return Section(
        key="fig18_zmp_y",
        figure=18,
        title="ZMP trajectory of the y axis",
        text=(
            f"The same run analysed with the {solver} solver (analyze, find_events with their defaults). "
            "Transient peaks are the library's: the sample of each transient farthest from the adjacent steady "
            "band. The toolkit's peaks are "
            + ", ".join(
                f"{tr.kind} {tr.peak_zmp_y_m * 1e3:+.1f} mm at {tr.peak_time_s:.3f} s"
                for tr in (tr_in, tr_out) if tr is not None
            )
            + f"; flags raised: {len(events.flags)} ("
            + ", ".join(sorted({f.kind for f in events.flags})) + ")."
        ),
        png=image,
        claims=claims,
        numbers={
            "solver": solver,
            "samples": int(len(ts)),
            "steady_window": None if window is None else {"start_s": window.start_s, "end_s": window.end_s,
                                                          "zmp_y_max_abs_m": window.zmp_y_max_abs_m},
            "zmp_y_max_abs_4_to_8_s_m": literal_max,
            "zmp_y_min_m": float(np.min(zy)),
            "zmp_y_max_m": float(np.max(zy)),
            "turn_in": tr_dict(tr_in),
            "turn_out": tr_dict(tr_out),
            "min_margin_m": min_margin,
            "flags": [{"kind": f.kind, "time_s": f.time_s, "value": f.value} for f in events.flags],
        },
    )


def _fig18_figure(tz, zy, solver: str, band: float, tr_in, tr_out) -> bytes:
    """Fig. 18's plot: ZMP y over time with the ±band, the paper's times and the toolkit's peaks."""
    fig = new_figure(figsize=(9.0, 4.2))
    ax = fig.subplots()
    ax.plot(tz, zy, color="C0", label=f"ZMP y ({solver})")
    ax.axhspan(-band, band, color="C2", alpha=0.12, label="±0.01 m")
    for x in (PAPER["turn_start_s"], PAPER["turn_end_s"]):
        ax.axvline(x, color="k", ls=":", lw=1)
    for x in (PAPER["overshoot_time_s"], PAPER["undershoot_time_s"]):
        ax.axvline(x, color="C1", ls="--", lw=1)
    ax.plot([], [], color="C1", ls="--", label="paper: peaks ≈ 3.0 s, 9.0 s")
    for tr in (tr_in, tr_out):
        if tr is not None:
            ax.plot([tr.peak_time_s], [tr.peak_zmp_y_m], "v", color="C3", ms=7)
    ax.plot([], [], "v", color="C3", label="toolkit: transient peaks")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("ZMP y [m]")
    ax.set_title("Fig. 18 — lateral ZMP of the turn (robot frame)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    return png(fig)
