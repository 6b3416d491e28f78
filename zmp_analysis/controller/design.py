"""Frequency-domain design analysis of the roll-rate loop: transfer functions,
closed-loop poles, Nyquist count, margins and the stable gain range.

The linearised roll dynamics of the upper body about the roll axis (paper Eq. 4)
give the plant from the roll moment ``τ`` [N m] to the roll RATE
``θ̇`` [rad/s]::

    P(s) = s / (J s² − h M g)          one unstable pole at +√(hMg/J)

The proposed controller (paper Eq. 8) feeds back the roll rate through a
compensator with one unstable pole::

    C(s) = Kc (s + ω1)/ω1 · (−ω2)/(s − ω2),      τ = C(s) (θ̇_ref − θ̇)

so the loop is ``L = P·C`` with negative feedback and the characteristic
equation is ``1 + L(s) = 0``. Written out (multiply by ``(J s² − hMg)(s − ω2) ω1``)::

    (J s² − hMg)(s − ω2) ω1 − Kc ω2 s (s + ω1) = 0
    J ω1 s³ − ω2 (J ω1 + Kc) s² − ω1 (hMg + Kc ω2) s + hMg ω1 ω2 = 0

Routh–Hurwitz on this cubic (all coefficients positive and a2·a1 > a3·a0)
reduces, with ``K = −Kc``, to the single condition::

    K > J ω1 + hMg/ω2                                           (stability)

The parameters (:class:`PlantParameters`, :class:`ControllerParameters`, the
presets) are defined in :mod:`zmp_analysis.controller.parameters` and are
importable from here too, so a design analysis needs one import; the figures
are drawn by :func:`zmp_analysis.controller.plots.plot_design`.

Conventions of the analysis (also stated in the JSON):

- Nyquist: the full contour (−j∞ … +j∞ closed through the right half plane)
  is mapped by L; ``encirclements_ccw`` counts encirclements of −1 counter-
  clockwise positive, so ``Z = P − N_ccw`` is the number of closed-loop poles in
  the right half plane (P: open-loop RHP poles). python-control's
  ``nyquist_response(...).count`` counts CLOCKWISE encirclements
  (``Z = N_cw + P``); it is converted with ``N_ccw = −N_cw``.
- Gain margins are multipliers k on C at which the Nyquist curve passes
  through −1. For an open loop with unstable poles a value k < 1 is a LOWER
  gain margin: the loop is stable only above that gain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from zmp_analysis.controller.parameters import (
    GRAVITY_M_S2,
    PRESETS,
    ConventionalParameters,
    ControllerParameters,
    PlantParameters,
    preset,
    resolve_controller,
)

if TYPE_CHECKING:
    import control as ct

# python-control is imported where it is called, not here: every ``import
# zmp_analysis`` (each CLI start, each batch worker) would otherwise load it.

__all__ = [
    "GRAVITY_M_S2",
    "PlantParameters",
    "ControllerParameters",
    "ConventionalParameters",
    "PRESETS",
    "preset",
    "resolve_controller",
    "plant_tf",
    "compensator_tf",
    "compensator_ss",
    "characteristic_polynomial",
    "stable_gain_intervals",
    "stick_band_rad",
    "DesignReport",
    "design_report",
    "stability_verdict",
    "format_design",
]


# ---------------------------------------------------------------------------
# transfer functions and polynomials


def _plant_polys(plant: PlantParameters) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator of P(s) (highest power first)."""
    return np.array([1.0, 0.0]), np.array([plant.roll_inertia_kgm2, 0.0, -plant.gravity_moment_Nm])


def _compensator_polys(params: ControllerParameters) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator of C(s) (highest power first)."""
    k = params.kc_Nm_s_rad * (-params.w2_rad_s) / params.w1_rad_s
    return np.array([k, k * params.w1_rad_s]), np.array([1.0, -params.w2_rad_s])


def plant_tf(plant: PlantParameters) -> ct.TransferFunction:
    """P(s) = s/(J s² − hMg): roll rate [rad/s] from roll moment [N m]."""
    import control as ct

    num, den = _plant_polys(plant)
    return ct.tf(num, den)


def compensator_tf(params: ControllerParameters) -> ct.TransferFunction:
    """C(s) = Kc (s+ω1)/ω1 · (−ω2)/(s−ω2): roll moment [N m] from roll-rate error [rad/s]."""
    import control as ct

    num, den = _compensator_polys(params)
    return ct.tf(num, den)


def compensator_ss(params: ControllerParameters) -> tuple[float, float, float, float]:
    """First-order state-space realisation ``(a, b, c, d)`` of C(s).

    ``ẋ = a x + b e``, ``τ = c x + d e`` with ``e = θ̇_ref − θ̇`` [rad/s],
    realised by :func:`control.tf2ss` (minimal: one state, ``a = +ω2``).

    Returns
    -------
    a [1/s], b [-], c [N m s/rad · 1/s], d [N m s/rad] : float
    """
    import control as ct

    sys = ct.tf2ss(compensator_tf(params))
    if sys.nstates != 1:  # pragma: no cover - C(s) is first order by construction
        raise ValueError(f"compensator realisation has {sys.nstates} states, expected 1")
    return float(sys.A[0, 0]), float(sys.B[0, 0]), float(sys.C[0, 0]), float(sys.D[0, 0])


def characteristic_polynomial(
    params: ControllerParameters, plant: PlantParameters, gain: float = 1.0
) -> np.ndarray:
    """Coefficients (highest power first) of ``den(P)den(C) + k·num(P)num(C)``.

    Its roots are the closed-loop poles of the loop ``k·P·C`` [rad/s].
    """
    n, d = _loop_polys(params, plant)
    return np.polyadd(d, gain * n)


def _loop_polys(params: ControllerParameters, plant: PlantParameters) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator (highest power first) of the loop P·C."""
    n_p, d_p = _plant_polys(plant)
    n_c, d_c = _compensator_polys(params)
    return np.polymul(n_p, n_c), np.polymul(d_p, d_c)


def _stable_poly(poly: np.ndarray) -> bool:
    return float(np.max(np.roots(poly).real)) < 0.0


def _verdict(closed_loop_poles: np.ndarray) -> str:
    rhp = int(np.sum(np.real(closed_loop_poles) >= 0.0))
    if rhp == 0:
        return "stable"
    return f"unstable ({rhp} closed-loop pole(s) in the right half plane)"


def stability_verdict(params: ControllerParameters, plant: PlantParameters) -> str:
    """``"stable"``, or ``"unstable (N closed-loop pole(s) in the right half plane)"``.

    The same verdict as :attr:`DesignReport.verdict`, from the closed-loop
    poles alone (no frequency-domain analysis).
    """
    return _verdict(np.roots(characteristic_polynomial(params, plant)))


def _jw_parts(poly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Real polynomials (in ω, highest first) of Re and Im of poly(jω)."""
    deg = len(poly) - 1
    re = np.zeros(deg + 1)
    im = np.zeros(deg + 1)
    for i, a in enumerate(poly):
        m = deg - i  # power of s
        factor = (1.0, 1.0, -1.0, -1.0)[m % 4]
        if m % 2 == 0:
            re[i] = a * factor
        else:
            im[i] = a * factor
    return re, im


def stable_gain_intervals(params: ControllerParameters, plant: PlantParameters) -> list[tuple[float, float]]:
    """All intervals of the gain multiplier k on C for which the loop k·P·C is stable.

    The interval ends are the gains at which a closed-loop pole crosses the
    imaginary axis: ``d(jω) + k n(jω) = 0`` with ``d = den(P)den(C)`` and
    ``n = num(P)num(C)``; k is real there, so ``Im(d(jω)·conj n(jω)) = 0`` — a
    real polynomial in ω whose non-negative real roots give the candidates
    ``k = −d(jω)/n(jω)``. A further candidate is a gain at which the leading
    coefficient vanishes (a pole through infinity). Stability is then tested
    at one interior point of each candidate interval.

    Returns
    -------
    list of (low, high) : float
        Open intervals, sorted; ``±inf`` marks an unbounded end.
    """
    n, d = _loop_polys(params, plant)
    n = np.concatenate([np.zeros(len(d) - len(n)), n]) if len(n) < len(d) else n
    d_re, d_im = _jw_parts(d)
    n_re, n_im = _jw_parts(n)
    cross = np.polysub(np.polymul(d_im, n_re), np.polymul(d_re, n_im))
    candidates: set[float] = set()
    cross = np.trim_zeros(cross, "f")
    omegas = [0.0]
    if cross.size > 1:
        for root in np.roots(cross):
            if abs(root.imag) <= 1e-9 * max(1.0, abs(root.real)) and root.real > 0:
                omegas.append(float(root.real))
    for w in omegas:
        nj = np.polyval(n, 1j * w)
        if abs(nj) > 1e-14 * max(1.0, abs(np.polyval(d, 1j * w))):
            k = -np.polyval(d, 1j * w) / nj
            if abs(k.imag) <= 1e-8 * max(1.0, abs(k.real)):
                candidates.add(float(k.real))
    if n[0] != 0:
        candidates.add(float(-d[0] / n[0]))
    points = sorted(candidates)
    edges = [-math.inf, *points, math.inf]
    stable: list[tuple[float, float]] = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        if math.isinf(lo) and math.isinf(hi):
            mid = 1.0
        elif math.isinf(lo):
            mid = hi - max(1.0, abs(hi))
        elif math.isinf(hi):
            mid = lo + max(1.0, abs(lo))
        else:
            mid = 0.5 * (lo + hi)
        poly = characteristic_polynomial(params, plant, mid)
        if poly[0] == 0 or not _stable_poly(np.trim_zeros(poly, "f")):
            continue
        if stable and stable[-1][1] == lo:
            stable[-1] = (stable[-1][0], hi)  # a tangency: merge
        else:
            stable.append((lo, hi))
    return stable


def stick_band_rad(coulomb_Nm: float, plant: PlantParameters) -> float:
    """Half-width of the roll-angle band in which Coulomb friction holds the body at rest.

    With no control moment the body sticks while ``hMg |sin θ| ≤ Fc``, i.e.
    ``|θ| ≤ asin(Fc/(hMg))`` [rad]; ``π/2`` if ``Fc ≥ hMg``.
    """
    ratio = coulomb_Nm / plant.gravity_moment_Nm
    return math.asin(ratio) if ratio < 1.0 else math.pi / 2.0


# ---------------------------------------------------------------------------
# design report


@dataclass
class DesignReport:
    """Result of :func:`design_report`; every field documents its unit.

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
        return _verdict(self.closed_loop_poles)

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


def _gain_margin_rows(gm, wpc, intervals, stable: bool) -> tuple[list[float], list[dict]]:
    """Gain margins [-] and their table rows from python-control's phase crossovers ``gm`` at ``wpc`` [rad/s]."""
    gains, gain_details = [], []
    for g, w in sorted(zip(np.atleast_1d(gm), np.atleast_1d(wpc)), key=lambda gw: gw[1]):
        if not math.isfinite(g) or w <= 0.0:
            continue
        g = float(g)
        kind = ("lower" if g < 1.0 else "upper") if stable else "crossing"
        edge = None
        for lo, hi in intervals:
            if math.isfinite(lo) and math.isclose(lo, g, rel_tol=1e-6):
                edge = "low"
            if math.isfinite(hi) and math.isclose(hi, g, rel_tol=1e-6):
                edge = "high"
        if stable:
            meaning = (
                f"{'lowering' if kind == 'lower' else 'raising'} the compensator gain by the factor "
                f"{g:.4g} puts L(j{w:.4g}) on -1: the loop is stable only "
                f"{'above' if kind == 'lower' else 'below'} this gain"
            )
        else:
            side = {"low": "stable just above", "high": "stable just below", None: "not a stability bound"}[edge]
            meaning = (
                f"the loop is unstable at k = 1; at k = {g:.4g} a closed-loop pole pair crosses the imaginary axis "
                f"at +-j{w:.4g} rad/s ({side} this gain)"
            )
        gains.append(g)
        gain_details.append(
            {
                "value": g,
                "value_db": 20.0 * math.log10(g),
                "frequency_rad_s": float(w),
                "kind": kind,
                "meaning": meaning,
            }
        )
    return gains, gain_details


def _phase_margin_rows(pm, wgc, stable: bool) -> tuple[list[float], list[dict], float | None]:
    """Phase margins [deg], their table rows and the delay margin [s] (None if unstable)
    from python-control's gain crossovers ``pm`` at ``wgc`` [rad/s]."""
    phases, phase_details, delays = [], [], []
    for p, w in sorted(zip(np.atleast_1d(pm), np.atleast_1d(wgc)), key=lambda pw: pw[1]):
        if not math.isfinite(p) or w <= 0.0:
            continue
        p = float(p)
        lag = p if p > 0 else p + 360.0
        delays.append(math.radians(lag) / float(w))
        if p >= 0:
            meaning = f"an extra phase lag of {p:.1f} deg at {w:.4g} rad/s puts L on -1"
        else:
            meaning = (
                f"an extra phase lead of {-p:.1f} deg (or a lag of {lag:.1f} deg) at {w:.4g} rad/s puts L on -1"
            )
        phases.append(p)
        phase_details.append(
            {"value_deg": p, "frequency_rad_s": float(w), "lag_to_instability_deg": lag, "meaning": meaning}
        )
    delay = min(delays) if (stable and delays) else None
    return phases, phase_details, delay


def _chosen_gain_range(intervals) -> tuple[float, float] | None:
    """The stable interval of k containing 1, else the nearest one with k > 0 (cut at 0), else None."""
    chosen = None
    for lo, hi in intervals:
        if lo < 1.0 < hi:
            chosen = (lo, hi)
    if chosen is None:
        positive = [(lo, hi) for lo, hi in intervals if hi > 0]
        if positive:
            chosen = min(positive, key=lambda iv: min(abs(iv[0] - 1.0), abs(iv[1] - 1.0)))
            chosen = (max(chosen[0], 0.0), chosen[1])
    return chosen


def _frequency_metrics(loop: ct.TransferFunction) -> dict:
    """Modulus margin and the peak of |τ/τ_dis| = |−L/(1+L)| on the report's frequency grid."""
    omega = np.logspace(-2, 4, 3000)
    lj = loop(1j * omega)
    dist = np.abs(1.0 + lj)
    i_ms = int(np.argmin(dist))
    t_dis = np.abs(-lj / (1.0 + lj))
    i_pk = int(np.argmax(t_dis))
    return {
        "modulus_margin": float(dist[i_ms]),
        "modulus_margin_frequency_rad_s": float(omega[i_ms]),
        "tau_over_taudis_peak": float(t_dis[i_pk]),
        "tau_over_taudis_peak_frequency_rad_s": float(omega[i_pk]),
        "frequency_rad_s": omega,
    }


def design_report(params: ControllerParameters, plant: PlantParameters | None = None) -> DesignReport:
    """Frequency-domain design analysis of the roll-rate loop.

    Parameters
    ----------
    params : ControllerParameters
        Compensator C(s).
    plant : PlantParameters, optional
        Roll plant (default: the paper's J, M, h).

    Returns
    -------
    DesignReport
        Open- and closed-loop poles, the stability verdict, the Nyquist
        encirclement count, gain and phase margins, the stable gain range and
        the disturbance-to-actuator transfer ``τ/τ_dis = −PC/(1+PC)``.

    Notes
    -----
    The closed-loop poles are the roots of the characteristic polynomial; the
    Nyquist count comes from :func:`control.nyquist_response` and is reported
    both counter-clockwise positive and as python-control counts it; the
    margins from :func:`control.stability_margins` with ``returnall=True``.
    """
    import control as ct

    plant = plant or PlantParameters()
    loop = plant_tf(plant) * compensator_tf(params)
    ol_poles = np.sort_complex(np.asarray(loop.poles(), dtype=complex))
    ol_rhp = ol_poles[ol_poles.real > 0]
    char = characteristic_polynomial(params, plant)
    cl_poles = np.sort_complex(np.roots(char).astype(complex))
    stable = bool(np.all(cl_poles.real < 0.0))

    n_cw = int(ct.nyquist_response(loop, omega_num=4000).count)
    n_ccw = -n_cw

    intervals = stable_gain_intervals(params, plant)
    gm, pm, _sm, wpc, wgc, _wms = ct.stability_margins(loop, returnall=True)
    gains, gain_details = _gain_margin_rows(gm, wpc, intervals, stable)
    phases, phase_details, delay = _phase_margin_rows(pm, wgc, stable)
    tau_dc = float(-np.polyval(_loop_polys(params, plant)[0], 0.0) / np.polyval(char, 0.0))

    return DesignReport(
        controller=params,
        plant=plant,
        open_loop_poles=ol_poles,
        open_loop_rhp_poles=ol_rhp,
        characteristic_polynomial=char,
        closed_loop_poles=cl_poles,
        stable=stable,
        encirclements_ccw=n_ccw,
        encirclements_cw_python_control=n_cw,
        nyquist_rhp_closed_loop_poles=len(ol_rhp) - n_ccw,
        gain_margins=gains,
        gain_margin_details=gain_details,
        phase_margins_deg=phases,
        phase_margin_details=phase_details,
        delay_margin_s=delay,
        stable_gain_range=_chosen_gain_range(intervals),
        stable_gain_intervals=intervals,
        tau_over_taudis_dc=tau_dc + 0.0,
        **_frequency_metrics(loop),
    )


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
