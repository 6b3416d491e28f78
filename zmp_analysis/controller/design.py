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
presets) are defined in :mod:`zmp_analysis.controller.parameters` and the
result (:class:`DesignReport`, :func:`format_design`) in
:mod:`zmp_analysis.controller.report`; both are importable from here too, so a
design analysis needs one import. The figures are drawn by
:func:`zmp_analysis.controller.plots.plot_design`.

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
from zmp_analysis.controller.report import DesignReport, format_design, verdict_text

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



def stability_verdict(params: ControllerParameters, plant: PlantParameters) -> str:
    """``"stable"``, or ``"unstable (N closed-loop pole(s) in the right half plane)"``.

    The same verdict as :attr:`DesignReport.verdict`, from the closed-loop
    poles alone (no frequency-domain analysis).
    """
    return verdict_text(np.roots(characteristic_polynomial(params, plant)))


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
