"""The result of the design analysis: :class:`DesignReport`, its JSON form
(with an explanation of every field) and its text form.

:func:`zmp_analysis.controller.design.design_report` computes it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from zmp_analysis.controller.parameters import ControllerParameters, PlantParameters

__all__ = ["DesignReport", "verdict_text", "format_design"]


def verdict_text(closed_loop_poles: np.ndarray) -> str:
    """``"stable"``, or ``"unstable (N closed-loop pole(s) in the right half plane)"`` for these poles [rad/s]."""
    rhp = int(np.sum(np.real(closed_loop_poles) >= 0.0))
    if rhp == 0:
        return "stable"
    return f"unstable ({rhp} closed-loop pole(s) in the right half plane)"



@dataclass
class DesignReport:
    """Result of :func:`~zmp_analysis.controller.design.design_report`; every field documents its unit.

    Attributes
    ----------
    controller : ControllerParameters
    plant : PlantParameters
    open_loop_poles : (n,) complex
        Poles of L = P·C [rad/s].
    open_loop_rhp_poles : (p,) complex
        Those with a positive real part [rad/s].
    characteristic_polynomial : (4,) float
        Coefficients of ``den(P)den(C) + num(P)num(C)`` (highest power first).
    closed_loop_poles : (3,) complex
        Its roots [rad/s].
    stable : bool
        All closed-loop poles strictly in the left half plane.
    encirclements_ccw : int
        Encirclements of −1 by the full Nyquist contour of L, counter-clockwise positive.
    encirclements_cw_python_control : int
        The same count as python-control reports it (clockwise positive).
    nyquist_rhp_closed_loop_poles : int
        ``Z = P − N_ccw`` from the Nyquist criterion.
    gain_margins : list of float
        Gain multipliers k on C at the phase crossovers (L(jω) on the negative real axis) [-].
    gain_margin_details : list of dict
        ``value``, ``value_db``, ``frequency_rad_s``, ``kind`` (``lower``/``upper``) and ``meaning``.
    phase_margins_deg : list of float
        ``180° + arg L(jω)`` at each gain crossover |L(jω)| = 1 [deg].
    phase_margin_details : list of dict
        ``value_deg``, ``frequency_rad_s``, ``lag_to_instability_deg`` and ``meaning``.
    delay_margin_s : float or None
        Smallest pure time delay in the loop that destabilises it [s] (None if unstable).
    modulus_margin : float
        ``min |1 + L(jω)|`` (distance of the Nyquist curve to −1) [-].
    modulus_margin_frequency_rad_s : float
    stable_gain_range : (low, high) or None
        The interval of k (containing 1 if the loop is stable, else the nearest
        interval with k > 0) keeping the loop stable; ``inf`` = unbounded.
    stable_gain_intervals : list of (low, high)
        Every interval of k (also negative) that keeps the loop stable.
    tau_over_taudis_dc : float
        ``−PC/(1+PC)`` at s = 0: steady actuator input per constant disturbance moment [-].
    tau_over_taudis_peak : float
        Peak of ``|−PC/(1+PC)|`` over frequency [-].
    tau_over_taudis_peak_frequency_rad_s : float
    frequency_rad_s : (m,) float
        Grid of the frequency responses used for the figures [rad/s].
    """

    controller: ControllerParameters
    plant: PlantParameters
    open_loop_poles: np.ndarray
    open_loop_rhp_poles: np.ndarray
    characteristic_polynomial: np.ndarray
    closed_loop_poles: np.ndarray
    stable: bool
    encirclements_ccw: int
    encirclements_cw_python_control: int
    nyquist_rhp_closed_loop_poles: int
    gain_margins: list[float]
    gain_margin_details: list[dict]
    phase_margins_deg: list[float]
    phase_margin_details: list[dict]
    delay_margin_s: float | None
    modulus_margin: float
    modulus_margin_frequency_rad_s: float
    stable_gain_range: tuple[float, float] | None
    stable_gain_intervals: list[tuple[float, float]]
    tau_over_taudis_dc: float
    tau_over_taudis_peak: float
    tau_over_taudis_peak_frequency_rad_s: float
    frequency_rad_s: np.ndarray = field(repr=False)

    @property
    def closed_loop_rhp_count(self) -> int:
        """Number of closed-loop poles with a non-negative real part."""
        return int(np.sum(self.closed_loop_poles.real >= 0.0))

    @property
    def verdict(self) -> str:
        """``"stable"`` or ``"unstable"`` with the count of RHP closed-loop poles."""
        return verdict_text(self.closed_loop_poles)

    def to_dict(self) -> dict:
        """JSON-ready dict (``null`` stands for an unbounded gain-range end)."""

        def pairs(values):
            return [[float(z.real), float(z.imag)] for z in values]

        def finite(x):
            return None if x is None or not math.isfinite(x) else float(x)

        return {
            "controller": {
                "kc_Nm_s_rad": self.controller.kc_Nm_s_rad,
                "w1_rad_s": self.controller.w1_rad_s,
                "w2_rad_s": self.controller.w2_rad_s,
                "w1_hz": self.controller.w1_hz,
                "w2_hz": self.controller.w2_hz,
            },
            "plant": {
                "roll_inertia_kgm2": self.plant.roll_inertia_kgm2,
                "mass_kg": self.plant.mass_kg,
                "com_height_m": self.plant.com_height_m,
                "gravity_m_s2": self.plant.gravity_m_s2,
                "unstable_pole_rad_s": self.plant.unstable_pole_rad_s,
            },
            "open_loop_poles": pairs(self.open_loop_poles),
            "open_loop_rhp_poles": pairs(self.open_loop_rhp_poles),
            "characteristic_polynomial": [float(c) for c in self.characteristic_polynomial],
            "closed_loop_poles": pairs(self.closed_loop_poles),
            "stable": bool(self.stable),
            "verdict": self.verdict,
            "encirclements_ccw": int(self.encirclements_ccw),
            "encirclements_cw_python_control": int(self.encirclements_cw_python_control),
            "nyquist_rhp_closed_loop_poles": int(self.nyquist_rhp_closed_loop_poles),
            "gain_margins": [float(g) for g in self.gain_margins],
            "gain_margin_details": self.gain_margin_details,
            "phase_margins_deg": [float(p) for p in self.phase_margins_deg],
            "phase_margin_details": self.phase_margin_details,
            "delay_margin_s": finite(self.delay_margin_s),
            "modulus_margin": float(self.modulus_margin),
            "modulus_margin_frequency_rad_s": float(self.modulus_margin_frequency_rad_s),
            "stable_gain_range": (
                None
                if self.stable_gain_range is None
                else [finite(self.stable_gain_range[0]), finite(self.stable_gain_range[1])]
            ),
            "stable_gain_intervals": [[finite(lo), finite(hi)] for lo, hi in self.stable_gain_intervals],
            "tau_over_taudis_dc": float(self.tau_over_taudis_dc),
            "tau_over_taudis_peak": float(self.tau_over_taudis_peak),
            "tau_over_taudis_peak_frequency_rad_s": float(self.tau_over_taudis_peak_frequency_rad_s),
            "explanations": _EXPLANATIONS,
        }


_EXPLANATIONS = {
    "loop": "L(s) = P(s) C(s), P = s/(J s^2 - hMg) (roll rate from roll moment), "
    "C = Kc (s+w1)/w1 * (-w2)/(s-w2); negative feedback of the roll rate: tau = C (rate_ref - rate).",
    "open_loop_rhp_poles": "poles of L with positive real part [rad/s] as [re, im]: the plant pole "
    "+sqrt(hMg/J) and the compensator pole +w2 (P in the Nyquist criterion).",
    "closed_loop_poles": "roots of the characteristic polynomial den(P) den(C) + num(P) num(C) [rad/s] as [re, im].",
    "stable": "true if every closed-loop pole has a negative real part.",
    "encirclements_ccw": "encirclements of -1 by L over the full Nyquist contour, counter-clockwise positive; "
    "Z = P - N_ccw closed-loop poles lie in the right half plane (stable needs N_ccw = P). "
    "python-control counts clockwise (Z = N_cw + P); encirclements_cw_python_control = -encirclements_ccw.",
    "gain_margins": "multipliers k on C at which k L(jw) passes through -1 (phase crossovers); kind 'lower' "
    "(k < 1): the gain may fall to k before the loop destabilises, typical for an open loop with "
    "unstable poles (stable only above a gain); 'upper' (k > 1): the gain may rise to k. If the loop is "
    "unstable, kind is 'crossing': the gain at which a pole pair crosses the imaginary axis. "
    "The degenerate crossing at w = 0 (L(0) = 0, margin infinite) is not listed.",
    "phase_margins_deg": "180 + arg L(jw) at each gain crossover |L(jw)| = 1; positive: a phase lag of "
    "that size at that frequency puts the curve through -1; negative: a phase lead of |value| does "
    "(or a lag of 360 - |value|). For an open loop with unstable poles the negative values do not mean "
    "instability.",
    "delay_margin_s": "smallest pure delay in the loop that makes a stable loop marginal: min over gain "
    "crossovers of (lag to instability) / w.",
    "modulus_margin": "min |1 + L(jw)| over w: the distance of the Nyquist curve to -1.",
    "stable_gain_range": "[low, high] multiplier k on C (k C) keeping the closed loop stable, computed "
    "exactly from the characteristic polynomial (imaginary-axis crossings); null = unbounded; "
    "the interval containing k = 1, or the nearest one with k > 0 if k = 1 is unstable.",
    "tau_over_taudis_dc": "-PC/(1+PC) at s = 0, the steady actuator roll moment per constant disturbance "
    "roll moment; 0 because P(0) = 0 (rate feedback: the steady input is driven to zero and gravity "
    "balances the disturbance). Frequency-response values are physical only for a stable loop.",
}


def _fmt_complex(z: complex) -> str:
    if abs(z.imag) < 1e-12 * max(1.0, abs(z.real)):
        return f"{z.real:.4g}"
    return f"{z.real:.4g}{'+' if z.imag >= 0 else '-'}{abs(z.imag):.4g}j"


def _fmt_range(rng) -> str:
    if rng is None:
        return "none (no gain multiplier k > 0 stabilises the loop)"
    lo, hi = rng
    return f"[{lo:.4g}, {'inf' if math.isinf(hi) else f'{hi:.4g}'}]"


def format_design(report: DesignReport) -> str:
    """Human-readable summary of a :class:`DesignReport` (several lines, no trailing newline)."""
    c, p = report.controller, report.plant
    lines = [
        f"compensator: Kc = {c.kc_Nm_s_rad:.6g} N m s/rad, w1 = 2pi*{c.w1_hz:.6g} Hz = {c.w1_rad_s:.6g} rad/s, "
        f"w2 = 2pi*{c.w2_hz:.6g} Hz = {c.w2_rad_s:.6g} rad/s",
        f"plant: J = {p.roll_inertia_kgm2:.6g} kg m^2, M = {p.mass_kg:.6g} kg, h = {p.com_height_m:.6g} m, "
        f"g = {p.gravity_m_s2:.6g} m/s^2; unstable plant pole +{p.unstable_pole_rad_s:.4g} rad/s",
        "characteristic polynomial (s^3 ... s^0): " + ", ".join(f"{a:.6g}" for a in report.characteristic_polynomial),
        "open-loop RHP poles [rad/s]: " + ", ".join(_fmt_complex(z) for z in report.open_loop_rhp_poles),
        "closed-loop poles [rad/s]: " + ", ".join(_fmt_complex(z) for z in report.closed_loop_poles),
        f"verdict: {report.verdict}",
        f"Nyquist: {report.encirclements_ccw} counter-clockwise encirclement(s) of -1 "
        f"(python-control clockwise count {report.encirclements_cw_python_control}); "
        f"Z = P - N_ccw = {len(report.open_loop_rhp_poles)} - {report.encirclements_ccw} = "
        f"{report.nyquist_rhp_closed_loop_poles} closed-loop RHP pole(s)",
    ]
    if report.gain_margin_details:
        for g in report.gain_margin_details:
            lines.append(
                f"gain margin ({g['kind']}): k = {g['value']:.4g} ({g['value_db']:.2f} dB) at "
                f"{g['frequency_rad_s']:.4g} rad/s: {g['meaning']}"
            )
    else:
        lines.append("gain margin: no phase crossover at w > 0 (no finite gain puts L on -1)")
    for ph in report.phase_margin_details:
        lines.append(f"phase margin: {ph['value_deg']:.1f} deg at {ph['frequency_rad_s']:.4g} rad/s: {ph['meaning']}")
    if report.delay_margin_s is not None:
        lines.append(f"delay margin: {report.delay_margin_s * 1e3:.3g} ms")
    lines += [
        f"modulus margin min|1+L|: {report.modulus_margin:.3g} at {report.modulus_margin_frequency_rad_s:.4g} rad/s",
        f"stable gain range (multiplier on C): {_fmt_range(report.stable_gain_range)}",
        f"tau/tau_dis at DC: {report.tau_over_taudis_dc:.3g} (steady actuator input per constant "
        f"disturbance moment); peak |tau/tau_dis| = {report.tau_over_taudis_peak:.3g} at "
        f"{report.tau_over_taudis_peak_frequency_rad_s:.4g} rad/s",
    ]
    return "\n".join(lines)
