"""Figs. 7–10 of the paper page: the controller design on the paper's plant.

:func:`zmp_analysis.controller.design.design_report` for the printed
compensator (preset ``paper``) and the toolkit's default (preset
``default``), on the paper's plant J = 12.8 kg m², M = 41.5 kg, h = 0.5 m,
g = 9.81 m/s² (whatever robot the simulations use).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from zmp_analysis.reporting.paper.claims import (
    PAPER,
    PAPER_PLANT,
    Claim,
    Section,
    bound,
    close,
    equal,
    fmt_poles,
    new_figure,
    paper_plant,
    png,
)

__all__ = ["design_sections"]

_TWO_PI = 2.0 * math.pi

#: Frequency grid of the Bode and gain figures [Hz]: five decades either side
#: of the plant's corner (0.64 Hz), far enough that the asymptotes are reached.
_F_HZ = np.logspace(-3, 4, 1401)

def _slope_db_per_decade(sys_tf, f1_hz: float, f2_hz: float) -> float:
    g1 = 20.0 * math.log10(abs(complex(sys_tf(1j * _TWO_PI * f1_hz))))
    g2 = 20.0 * math.log10(abs(complex(sys_tf(1j * _TWO_PI * f2_hz))))
    return (g2 - g1) / math.log10(f2_hz / f1_hz)


def _phase_deg(sys_tf, f_hz: np.ndarray) -> np.ndarray:
    """Phase of ``sys_tf(j 2π f)`` [deg], unwrapped along the grid from its low end."""
    return np.degrees(np.unwrap(np.angle(sys_tf(1j * _TWO_PI * f_hz))))


_STABLE_GM = 0.5  # lower gain margin ≤ 0.5 (≥ 6 dB): a common minimum for a "sufficient" gain margin
_STABLE_PM_DEG = 30.0  # lag to instability ≥ 30°: the usual minimum phase margin


class _Design(NamedTuple):
    """What every design figure uses: the paper's plant, the printed and the
    default compensator, their design reports and labels, the transfer
    functions, and the frequency grid [Hz] with its angular frequencies [rad/s]."""

    plant: object
    printed: object
    default: object
    reports: dict
    labels: dict
    p_tf: object
    c_tf: dict
    f: np.ndarray
    w: np.ndarray


def design_sections() -> list[Section]:
    """Figs. 7–10: the plant, the compensator, the Nyquist loci and τ/τdis."""
    d = _design()
    return [_fig07(d), _fig08(d), _fig09(d), _fig10(d)]


def _design() -> _Design:
    from zmp_analysis.controller import design as control
    from zmp_analysis.controller.parameters import ControllerParameters, preset

    plant = paper_plant()
    printed = ControllerParameters.from_hz(PAPER["kc_Nm_s_rad"], PAPER["w1_hz"], PAPER["w2_hz"])
    default = preset("default")
    reports = {"printed": control.design_report(printed, plant), "default": control.design_report(default, plant)}
    labels = {
        "printed": f"printed (Kc = {printed.kc_Nm_s_rad:g})",
        "default": f"toolkit default (Kc = {default.kc_Nm_s_rad:g})",
    }
    p_tf = control.plant_tf(plant)
    c_tf = {k: control.compensator_tf(r.controller) for k, r in reports.items()}
    f = _F_HZ
    w = _TWO_PI * f
    return _Design(plant, printed, default, reports, labels, p_tf, c_tf, f, w)


def _fig07(d: _Design) -> Section:
    """Fig. 7: gain and phase of the plant P(s)."""
    plant, p_tf, f, w = d.plant, d.p_tf, d.f, d.w
    corner_hz = plant.unstable_pole_rad_s / _TWO_PI
    slope_low = _slope_db_per_decade(p_tf, corner_hz / 100.0, corner_hz / 10.0)
    slope_high = _slope_db_per_decade(p_tf, corner_hz * 10.0, corner_hz * 100.0)
    phase_p = _phase_deg(p_tf, f)
    phase_dev = float(np.max(np.abs(phase_p + 90.0)))
    gain_p = 20.0 * np.log10(np.abs(p_tf(1j * w)))
    fig = new_figure(figsize=(8.0, 5.2))
    ax_g, ax_p = fig.subplots(2, 1, sharex=True)
    ax_g.semilogx(f, gain_p, color="C0", label="|P(j2πf)|")
    ax_g.semilogx(f, 20 * np.log10(w / plant.gravity_moment_Nm), ":", color="0.5", label="ω/(hMg)  (+20 dB/dec)")
    ax_g.semilogx(f, 20 * np.log10(1.0 / (plant.roll_inertia_kgm2 * w)), "--", color="0.5", label="1/(Jω)  (−20 dB/dec)")
    ax_g.axvline(corner_hz, color="C3", lw=1, label=f"√(hMg/J)/2π = {corner_hz:.3f} Hz")
    ax_g.axvline(PAPER["plant_corner_hz"], color="C2", lw=1, ls="--", label="paper: 0.7 Hz")
    ax_g.set_ylim(gain_p.min() - 5, gain_p.max() + 10)
    ax_g.set_ylabel("gain [dB re 1 rad/(N m s)]")
    ax_g.set_title(f"Fig. 7 — plant P(s) = s/(Js² − hMg), {PAPER_PLANT}")
    ax_g.legend(fontsize=8, loc="lower center")
    ax_p.semilogx(f, phase_p, color="C0")
    ax_p.set_ylim(-180, 0)
    ax_p.set_yticks([-180, -135, -90, -45, 0])
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel("frequency [Hz]")
    for ax in (ax_g, ax_p):
        ax.grid(True, alpha=0.3)
    return Section(
        key="fig07_plant",
        figure=7,
        title="Frequency characteristics of the plant P(s)",
        text=(
            "P(s) = s/(J s² − hMg) maps the roll moment τ [N m] to the roll rate θ̇ [rad/s] (Eq. 4) for the "
            f"paper's plant, {PAPER_PLANT}, g = {plant.gravity_m_s2:g} m/s². The sign of the centrifugal term "
            "(the paper's −hMvω cos θ is +hMvω cos θ with the toolkit's roll axis, θ > 0 toward −y) does not "
            "enter P. On s = jω the denominator −(Jω² + hMg) is negative, so P(jω) = −jω/(Jω² + hMg): the "
            "phase is −90° at every frequency (for the stable s/(Js² + hMg) it would run from +90° to −90°), "
            "and |P| rises as ω/(hMg) and falls as 1/(Jω), the two asymptotes meeting at √(hMg/J). Slopes "
            "are measured over the decade one decade away from that corner."
        ),
        png=png(fig),
        claims=[
            close(
                "gain +20 dB/dec under 0.7 Hz", 20.0, slope_low, 1.0, "dB/dec",
                f"slope over {corner_hz / 100:.3g}–{corner_hz / 10:.3g} Hz; the exact slope there is within "
                "0.2 dB/dec of the asymptote's",
                fmt="{:.2f}",
            ),
            close(
                "gain −20 dB/dec over 0.7 Hz", -20.0, slope_high, 1.0, "dB/dec",
                f"slope over {corner_hz * 10:.3g}–{corner_hz * 100:.3g} Hz, as above", fmt="{:.2f}",
            ),
            close(
                "the corner between the two slopes is at 0.7 Hz", math.log10(PAPER["plant_corner_hz"]),
                math.log10(corner_hz), 0.05, "decade",
                f"√(hMg/J)/2π = {corner_hz:.4f} Hz compared on a log axis, where a corner read off a plot is "
                "good to about 0.05 decade (±12 %); printed to one digit it would read 0.6 Hz",
                fmt="{:.3f}", paper="0.7 Hz (log10: −0.155)",
                toolkit=f"{corner_hz:.4f} Hz (log10: {math.log10(corner_hz):.3f})",
            ),
            close(
                "phase −90° over the entire frequency band", 0.0, phase_dev, 0.01, "deg",
                f"largest |phase + 90°| over {f[0]:g}–{f[-1]:g} Hz (rounding only: P(jω) = −jω/(Jω² + hMg) "
                "is exactly −90°)",
                fmt="{:.2g}", paper="0 deg from −90°",
            ),
        ],
        numbers={
            "plant": {
                "roll_inertia_kgm2": plant.roll_inertia_kgm2,
                "mass_kg": plant.mass_kg,
                "com_height_m": plant.com_height_m,
                "gravity_m_s2": plant.gravity_m_s2,
            },
            "unstable_pole_rad_s": plant.unstable_pole_rad_s,
            "corner_hz": corner_hz,
            "gain_slope_low_db_per_decade": slope_low,
            "gain_slope_high_db_per_decade": slope_high,
            "gain_peak_db": float(gain_p.max()),
            "phase_max_deviation_from_minus_90_deg": phase_dev,
        },
    )


def _fig08(d: _Design) -> Section:
    """Fig. 8: gain and phase of the compensator C(s), printed and default."""
    printed, default, reports, labels = d.printed, d.default, d.reports, d.labels
    p_tf, c_tf, f, w = d.p_tf, d.c_tf, d.f, d.w
    fig = new_figure(figsize=(8.0, 5.2))
    ax_g, ax_p = fig.subplots(2, 1, sharex=True)
    c_numbers, c_claims = {}, []
    for k, style in (("printed", "-"), ("default", "--")):
        resp = c_tf[k](1j * w)
        ph = _phase_deg(c_tf[k], f)
        ax_g.semilogx(f, 20 * np.log10(np.abs(resp)), style, label=labels[k])
        ax_p.semilogx(f, ph, style, label=labels[k])
        ph_pc = _phase_deg(p_tf, f) + ph
        c_numbers[k] = {
            "kc_Nm_s_rad": reports[k].controller.kc_Nm_s_rad,
            "w1_rad_s": reports[k].controller.w1_rad_s,
            "w2_rad_s": reports[k].controller.w2_rad_s,
            "gain_low_db": float(20 * np.log10(abs(resp[0]))),
            "gain_high_db": float(20 * np.log10(abs(resp[-1]))),
            "phase_low_deg": float(ph[0]),
            "phase_high_deg": float(ph[-1]),
            "phase_lead_deg": float(ph[-1] - ph[0]),
            "loop_phase_low_deg": float(ph_pc[0]),
            "loop_phase_high_deg": float(ph_pc[-1]),
        }
    pr = c_numbers["printed"]
    c_claims += [
        close(
            "phase of C at ω = 0 is −180° (Kc negative)", -180.0, pr["phase_low_deg"], 1.0, "deg",
            f"phase at {f[0]:g} Hz, where the zero and pole leave less than 0.2°", fmt="{:.2f}",
        ),
        close(
            "C supplies a phase lead of +180° (zero at ω1, unstable pole at ω2)", 180.0, pr["phase_lead_deg"], 1.0,
            "deg", f"phase at {f[-1]:g} Hz minus phase at {f[0]:g} Hz; each end is within 0.2° of its limit",
            fmt="{:.2f}",
        ),
        close(
            "phase of P·C is −270° at ω = 0 (Section 4.2)", -270.0, pr["loop_phase_low_deg"], 1.0, "deg",
            f"phase of P plus phase of C at {f[0]:g} Hz, as above", fmt="{:.2f}",
        ),
    ]
    ax_g.axvline(PAPER["w1_hz"], color="0.5", ls=":", lw=1)
    ax_g.axvline(PAPER["w2_hz"], color="0.5", ls=":", lw=1)
    ax_g.set_ylabel("gain [dB re 1 N m s/rad]")
    ax_g.set_title("Fig. 8 — compensator C(s) = Kc (s+ω1)/ω1 · (−ω2)/(s−ω2), ω1 = 2π·0.5, ω2 = 2π·15")
    ax_g.legend(fontsize=8)
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_yticks([-180, -135, -90, -45, 0])
    ax_p.set_xlabel("frequency [Hz]")
    for ax in (ax_g, ax_p):
        ax.grid(True, alpha=0.3)
    return Section(
        key="fig08_compensator",
        figure=8,
        title="Frequency characteristics of the compensator C(s)",
        text=(
            "C(s) of Eq. (8) for the printed gain Kc = −30 N m s/rad and for the toolkit's default Kc = "
            f"{default.kc_Nm_s_rad:g} N m s/rad (same ω1, ω2, so the same phase; the gain is "
            f"{20 * math.log10(default.kc_Nm_s_rad / printed.kc_Nm_s_rad):.1f} dB higher). The phase runs from "
            "−180° (C(0) = Kc < 0) up to 0°: +90° from the zero at −ω1 and +90° from the unstable pole at +ω2, "
            "whose factor −ω2/(s − ω2) = ω2/(ω2 − s) leads instead of lagging."
        ),
        png=png(fig),
        claims=c_claims,
        numbers=c_numbers,
    )


def _fig09(d: _Design) -> Section:
    """Fig. 9: Nyquist loci of P·C, printed (left) and default (right)."""
    plant, printed, default, reports = d.plant, d.printed, d.default, d.reports
    fig = new_figure(figsize=(10.0, 5.0))
    axes = fig.subplots(1, 2)
    w_nyq = np.logspace(-3, 6, 6000)
    n_numbers, n_claims = {}, []
    for ax, k in zip(axes, ("printed", "default")):
        n_numbers[k], claims = _nyquist_panel(ax, d, k, w_nyq)
        n_claims += claims
    fall = _printed_controller_falls(printed)
    n_numbers["printed"]["time_simulation"] = fall
    return Section(
        key="fig09_nyquist",
        figure=9,
        title="Nyquist diagram of P·C",
        text=(
            "Nyquist loci of the loop P·C with the printed compensator (left) and the toolkit's default "
            f"(right), on the paper's plant {PAPER_PLANT}. With the toolkit's signs the printed gains do not "
            "give the paper's loop: the locus does not encircle −1, and the closed-loop poles "
            f"{fmt_poles(reports['printed'].closed_loop_poles)} include a pair in the right half plane "
            f"(Routh–Hurwitz needs |Kc| > Jω1 + hMg/ω2 = "
            f"{plant.roll_inertia_kgm2 * printed.w1_rad_s + plant.gravity_moment_Nm / printed.w2_rad_s:.2f} "
            f"N m s/rad). A time simulation of the turn with the printed gains: {fall['message']} The default "
            f"Kc = {default.kc_Nm_s_rad:g} N m s/rad keeps the paper's shape and is stable with margins."
        ),
        png=png(fig),
        claims=n_claims,
        numbers=n_numbers,
    )


def _nyquist_panel(ax, d: _Design, k: str, w_nyq: np.ndarray) -> tuple[dict, list[Claim]]:
    """Draw the Nyquist locus of controller ``k`` on ``ax``; its numbers and claims."""
    reports, labels, p_tf, c_tf = d.reports, d.labels, d.p_tf, d.c_tf
    rep = reports[k]
    loop = p_tf * c_tf[k]
    lj = loop(1j * w_nyq)
    ax.plot(lj.real, lj.imag, color="C0", label="0 < ω < ∞")
    ax.plot(lj.real, -lj.imag, color="C0", ls="--", lw=0.8, label="−∞ < ω < 0")
    i = int(np.argmax(np.abs(lj)))
    ax.annotate("", xy=(lj.real[i + 20], lj.imag[i + 20]), xytext=(lj.real[i], lj.imag[i]),
                arrowprops={"arrowstyle": "->", "color": "C0"})
    ax.plot([-1.0], [0.0], "r+", ms=14, mew=2, label="−1")
    ax.axhline(0, color="0.6", lw=0.7)
    ax.axvline(0, color="0.6", lw=0.7)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.set_xlabel("Re P·C")
    ax.set_ylabel("Im P·C")
    ax.set_title(f"{labels[k]}\nN_ccw = {rep.encirclements_ccw}, open-loop RHP poles = "
                 f"{len(rep.open_loop_rhp_poles)}: {rep.verdict.split(' (')[0]}", fontsize=9)
    ax.legend(fontsize=8, loc="lower left")
    # L(0) = 0 exactly (P(0) = 0) and L(∞) = 0 (relative degree 1): evaluated far out on the axis
    end_mag = max(abs(complex(loop(1j * 1e-6))), abs(complex(loop(1j * 1e8))))
    lags = [m["lag_to_instability_deg"] for m in rep.phase_margin_details]
    lower = [m["value"] for m in rep.gain_margin_details if m["kind"] == "lower"]
    numbers = {
        "verdict": rep.verdict,
        "stable": bool(rep.stable),
        "closed_loop_poles": [[float(z.real), float(z.imag)] for z in rep.closed_loop_poles],
        "open_loop_rhp_poles": [[float(z.real), float(z.imag)] for z in rep.open_loop_rhp_poles],
        "encirclements_ccw": int(rep.encirclements_ccw),
        "gain_margins": list(rep.gain_margins),
        "gain_margin_details": rep.gain_margin_details,
        "phase_margins_deg": list(rep.phase_margins_deg),
        "lag_to_instability_deg": min(lags) if (rep.stable and lags) else None,
        "lower_gain_margin": max(lower) if (rep.stable and lower) else None,
        "modulus_margin": rep.modulus_margin,
        "stable_gain_range": rep.stable_gain_range,
        "loop_magnitude_at_ends": end_mag,
    }
    return numbers, _nyquist_claims(labels[k], rep, numbers, end_mag)


def _nyquist_claims(who: str, rep, nn: dict, end_mag: float) -> list[Claim]:
    """Fig. 9's claims for one controller: encirclements, stability, the ends of the locus, margins."""
    return [
        equal(
            f"{who}: the locus over −∞ < ω < ∞ encircles −1 counter-clockwise twice (P·C has two "
            "unstable poles, so the loop is stable only then)",
            PAPER["encirclements_ccw"], rep.encirclements_ccw,
            f"counted by python-control over the full Nyquist contour (ccw positive); "
            f"Z = P − N_ccw = {len(rep.open_loop_rhp_poles)} − {rep.encirclements_ccw} = "
            f"{rep.nyquist_rhp_closed_loop_poles} closed-loop pole(s) in the right half plane",
        ),
        equal(
            f"{who}: the closed loop is stable",
            1, int(rep.stable),
            f"closed-loop poles (roots of the characteristic polynomial) {fmt_poles(rep.closed_loop_poles)}"
            + (
                "" if rep.stable else
                f"; stable only if C is multiplied by k in {_range(rep.stable_gain_range)}, i.e. "
                f"Kc beyond {rep.controller.kc_Nm_s_rad * rep.stable_gain_range[0]:.4g} N m s/rad"
                if rep.stable_gain_range else ""
            ),
            paper="stable (1)", toolkit=f"{'stable' if rep.stable else 'unstable'} ({int(rep.stable)})",
        ),
        bound(
            f"{who}: the locus is at [0, j0] at ω = 0 and ω = ∞", "0", end_mag, 1e-4, "",
            "largest |P·C| at ω = 1e-6 and 1e8 rad/s (P(0) = 0, and P·C has relative degree 1)",
            fmt="{:.2g}",
        ),
        bound(
            f"{who}: sufficient gain margin", "sufficient",
            nn["lower_gain_margin"], _STABLE_GM, "",
            "lower gain margin k (the loop has unstable open-loop poles, so it stays stable only down to a "
            "gain k·C); k ≤ 0.5 is a 6 dB margin, the usual minimum; no value when the loop is unstable",
            fmt="{:.3g}",
        ),
        bound(
            f"{who}: sufficient phase margin", "sufficient",
            nn["lag_to_instability_deg"], _STABLE_PM_DEG, "deg",
            "smallest extra phase lag at a gain crossover that puts the locus on −1; 30° is the usual "
            "minimum; no value when the loop is unstable",
            fmt="{:.1f}", below=False,
        ),
    ]


def _fig10(d: _Design) -> Section:
    """Fig. 10: gain of τ/τdis = −PC/(1+PC)."""
    reports, labels, p_tf, c_tf, f, w = d.reports, d.labels, d.p_tf, d.c_tf, d.f, d.w
    fig = new_figure(figsize=(8.0, 4.2))
    ax = fig.subplots()
    t_numbers, t_claims = {}, []
    for k, style in (("printed", "-"), ("default", "--")):
        rep = reports[k]
        loop = p_tf * c_tf[k]
        t_dis = -loop / (1 + loop)
        gain = 20 * np.log10(np.abs(t_dis(1j * w)))
        ax.semilogx(f, gain, style, label=labels[k] + ("" if rep.stable else "  (loop unstable)"))
        slope = _slope_db_per_decade(t_dis, 1e-3, 1e-2)
        below = f[gain < -20.0]
        f_atten = float(below[below < 1.0].max()) if np.any(below < 1.0) else math.nan
        t_numbers[k] = {
            "dc_value": rep.tau_over_taudis_dc,
            "gain_at_0p01_hz_db": float(20 * math.log10(abs(complex(t_dis(1j * _TWO_PI * 0.01))))),
            "low_frequency_slope_db_per_decade": slope,
            "attenuated_20db_below_hz": f_atten,
            "peak": rep.tau_over_taudis_peak,
            "peak_frequency_hz": rep.tau_over_taudis_peak_frequency_rad_s / _TWO_PI,
        }
        who = labels[k]
        note = "" if rep.stable else (
            "; the loop is unstable (Fig. 9), so this curve is no steady-state gain: the input does not settle"
        )
        t_claims += [
            bound(
                f"{who}: τ/τdis = −PC/(1+PC) is zero at ω = 0 (−∞ dB: the steady input goes to zero)", "0",
                abs(rep.tau_over_taudis_dc), 1e-12, "",
                "|−PC/(1+PC)| at s = 0 from the polynomials (P(0) = 0)" + note, fmt="{:.2g}",
            ),
            close(
                f"{who}: the gain is attenuated at low frequency", 20.0, slope, 1.0, "dB/dec",
                "slope over 0.001–0.01 Hz, +20 dB/dec toward −∞ at DC (≈ −PC ∝ s Kc/hMg there); "
                f"below 0.01 Hz the gain is < {t_numbers[k]['gain_at_0p01_hz_db']:.0f} dB" + note,
                fmt="{:.2f}", paper="attenuated (+20 dB/dec toward DC)",
            ),
        ]
    ax.axhline(0, color="0.6", lw=0.7)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("|τ/τdis| [dB]")
    ax.set_title("Fig. 10 — gain of −P·C/(1 + P·C): actuator input per disturbance moment")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return Section(
        key="fig10_tau_over_taudis",
        figure=10,
        title="Gain characteristics of −PC/(1+PC)",
        text=(
            "The transfer from a disturbance roll moment to the actuator's roll moment, Eq. (7). Because the "
            "plant feeds back the rate (P(0) = 0), it vanishes at DC for any compensator: the steady input is "
            "driven to zero and gravity balances the disturbance, which is the paper's point. It describes "
            "the response only when the loop is stable, i.e. for the default controller."
        ),
        png=png(fig),
        claims=t_claims,
        numbers=t_numbers,
    )


def _range(rng) -> str:
    if rng is None:
        return "none"
    lo, hi = rng
    return f"({lo:.4g}, {'∞' if math.isinf(hi) else f'{hi:.4g}'})"


def _printed_controller_falls(printed) -> dict:
    """Simulate the turn with the printed compensator; the robot is expected to fall."""
    from zmp_analysis.errors import SimulationError
    from zmp_analysis.controller.scenarios import SimulationOptions
    from zmp_analysis.controller.simulation import simulate_core

    opts = SimulationOptions(
        preset="paper", kc_Nm_s_rad=printed.kc_Nm_s_rad, w1_hz=printed.w1_hz, w2_hz=printed.w2_hz, rate_hz=100.0
    )
    try:
        res = simulate_core("turning", opts, paper_plant())
    except SimulationError as exc:
        return {"falls": True, "message": f"{exc}."}
    return {
        "falls": False,
        "message": f"the robot does not fall within {res.time_s[-1]:.1f} s (largest |roll| "
        f"{float(np.max(np.abs(res.roll_rad))):.3g} rad).",
    }
