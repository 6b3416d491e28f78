"""The paper's figures reproduced by the toolkit, each with a table of its claims.

``zmp-analyze paper --out DIR`` (or :func:`build_paper` and :func:`write_paper`)
recomputes what Hirose et al. show in Figs. 7–10 (the controller design),
Figs. 12–13 (Coulomb friction without and with compensation), Figs. 14–15 (the
turn) and Fig. 18 (the lateral ZMP of the turn) with the toolkit's own
functions, draws each figure and puts under it a table: the paper's printed
claim and number, the toolkit's number, whether they agree, and why. Every
"agree" is computed from the two numbers and a tolerance the table states;
none is written by hand.

Output (all in ``DIR``):

- ``paper.html`` — one self-contained page (figures embedded as base64 PNG,
  inline CSS, no script, nothing fetched from the network; all text
  HTML-escaped), with a header saying how it was made and a verdict list;
- ``paper.json`` — the numbers of every section and every claim;
- ``fig07_plant.png`` … ``fig18_zmp_y.png`` — the figures.

Each file is written atomically (:func:`zmp_analysis.io.files.write_atomic`);
``paper.html`` comes last, so a page that is there has all its files beside it.

What each section runs:

- Figs. 7–10: :func:`zmp_analysis.controller.design.design_report` for the printed
  compensator (preset ``paper``) and the toolkit's default (preset
  ``default``), on the paper's plant J = 12.8 kg m², M = 41.5 kg, h = 0.5 m,
  g = 9.81 m/s² (whatever robot the simulations use).
- Figs. 12–13: the ``friction`` scenario of :func:`zmp_analysis.controller.simulation.simulate`
  with its defaults, once as it is and once with ``dither=True,
  friction_comp=True``; the parameters used are read back from the log header.
- Figs. 14–15 and 18: the ``turning`` scenario with the options of the bundled
  ``logs/turning_default.csv`` (:data:`zmp_analysis.controller.simulation.BUNDLED_LOGS`),
  analysed by :func:`zmp_analysis.analysis.pipeline.analyze` and
  :func:`zmp_analysis.analysis.events.find_events`.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from zmp_analysis.io.files import write_atomic
from zmp_analysis.analysis.events import jsonable as _jsonable

__all__ = [
    "PAPER_PLANT",
    "Claim",
    "Section",
    "PaperReproduction",
    "build_paper",
    "render_html",
    "write_paper",
    "run_cli",
]

_TWO_PI = 2.0 * math.pi

#: Frequency grid of the Bode and gain figures [Hz]: five decades either side
#: of the plant's corner (0.64 Hz), far enough that the asymptotes are reached.
_F_HZ = np.logspace(-3, 4, 1401)

#: Paper values quoted in the claim tables (Section 4.2, Eq. 8, Eqs. 9–10,
#: Section 5). Numbers only; what each means is in the table that uses it.
_PAPER = {
    "roll_inertia_kgm2": 12.8,
    "mass_kg": 41.5,
    "com_height_m": 0.5,
    "plant_corner_hz": 0.7,
    "kc_Nm_s_rad": -30.0,
    "w1_hz": 0.5,
    "w2_hz": 15.0,
    "encirclements_ccw": 2,
    "fig12_roll_max_rad": 0.07,
    "fig12_roll_min_rad": -0.08,
    "turn_start_s": 4.0,
    "turn_end_s": 8.0,
    "zmp_band_m": 0.01,
    "overshoot_time_s": 3.0,
    "undershoot_time_s": 9.0,
}


def _paper_plant():
    from zmp_analysis.controller.design import PlantParameters

    return PlantParameters(
        roll_inertia_kgm2=_PAPER["roll_inertia_kgm2"], mass_kg=_PAPER["mass_kg"], com_height_m=_PAPER["com_height_m"]
    )


#: Name of the paper's plant (J = 12.8 kg m², M = 41.5 kg, h = 0.5 m, g = 9.81 m/s²).
PAPER_PLANT = "J = 12.8 kg m^2, M = 41.5 kg, h = 0.5 m"


# ---------------------------------------------------------------------------
# results


@dataclass
class Claim:
    """One row of a claim table.

    Attributes
    ----------
    claim : str
        What the paper says (quoted or closely paraphrased).
    paper : str
        The paper's number as printed (or the condition it implies).
    toolkit : str
        The toolkit's number, formatted with its unit.
    agree : bool
        Computed from ``paper_value``, ``toolkit_value`` and ``tolerance``.
    why : str
        The tolerance with its reason and, if they disagree, the cause.
    paper_value, toolkit_value : float or None
        The two numbers compared (in ``unit``).
    tolerance : float or None
        Largest accepted difference or the bound (in ``unit``).
    test : str
        How ``agree`` was computed: ``"|toolkit - paper| <= tolerance"``,
        ``"toolkit <= tolerance"``, ``"toolkit >= tolerance"`` or ``"toolkit == paper"``.
    unit : str
    """

    claim: str
    paper: str
    toolkit: str
    agree: bool
    why: str
    paper_value: float | None = None
    toolkit_value: float | None = None
    tolerance: float | None = None
    test: str = ""
    unit: str = ""


@dataclass
class Section:
    """One figure of the page.

    Attributes
    ----------
    key : str
        ``fig07`` … ``fig18``; also the stem of the PNG file and the HTML anchor.
    figure : int
        The paper's figure number.
    title : str
    text : str
        What was computed, in a few sentences (plain text).
    png : bytes
        The figure.
    claims : list of Claim
    numbers : dict
        The section's numbers (JSON-ready, SI units in the key names).
    """

    key: str
    figure: int
    title: str
    text: str
    png: bytes = field(repr=False)
    claims: list[Claim]
    numbers: dict

    @property
    def file(self) -> str:
        """Name of the figure's PNG file."""
        return f"{self.key}.png"


@dataclass
class PaperReproduction:
    """Everything :func:`write_paper` writes.

    Attributes
    ----------
    sections : list of Section
        In the paper's order.
    metadata : dict
        How the page was made: package version, command, solver, robot, versions.
    """

    sections: list[Section]
    metadata: dict

    @property
    def claims(self) -> list[tuple[Section, Claim]]:
        """Every claim with its section, in page order."""
        return [(s, c) for s in self.sections for c in s.claims]

    def to_dict(self) -> dict:
        """The content of ``paper.json`` (NaN and inf as ``null``)."""
        agree = sum(1 for _s, c in self.claims if c.agree)
        return _jsonable(
            {
                "metadata": self.metadata,
                "verdict": {"claims": len(self.claims), "agree": agree, "disagree": len(self.claims) - agree},
                "figures": {
                    s.key: {
                        "figure": s.figure,
                        "title": s.title,
                        "png": s.file,
                        "text": s.text,
                        "numbers": s.numbers,
                        "claims": [asdict(c) for c in s.claims],
                    }
                    for s in self.sections
                },
            }
        )


# ---------------------------------------------------------------------------
# claim rows: the verdict always comes from the numbers


def _close(claim, paper_value, toolkit_value, tolerance, unit, why, fmt="{:.4g}", paper=None, toolkit=None) -> Claim:
    """A claim that agrees when |toolkit − paper| ≤ tolerance."""
    ok = bool(
        toolkit_value is not None
        and math.isfinite(toolkit_value)
        and abs(toolkit_value - paper_value) <= tolerance
    )
    return Claim(
        claim=claim,
        paper=paper if paper is not None else f"{fmt.format(paper_value)} {unit}".strip(),
        toolkit=toolkit if toolkit is not None else _fmt(toolkit_value, fmt, unit),
        agree=ok,
        why=f"tolerance ±{fmt.format(tolerance)} {unit}: {why}".replace(" :", ":"),
        paper_value=float(paper_value),
        toolkit_value=None if toolkit_value is None else float(toolkit_value),
        tolerance=float(tolerance),
        test="|toolkit - paper| <= tolerance",
        unit=unit,
    )


def _bound(claim, paper, toolkit_value, limit, unit, why, fmt="{:.4g}", below=True) -> Claim:
    """A claim that agrees when the toolkit's number is on the right side of ``limit``."""
    ok = bool(
        toolkit_value is not None
        and math.isfinite(toolkit_value)
        and (toolkit_value <= limit if below else toolkit_value >= limit)
    )
    return Claim(
        claim=claim,
        paper=paper,
        toolkit=_fmt(toolkit_value, fmt, unit),
        agree=ok,
        why=f"agree if {'≤' if below else '≥'} {fmt.format(limit)} {unit}: {why}".replace(" :", ":"),
        toolkit_value=None if toolkit_value is None else float(toolkit_value),
        tolerance=float(limit),
        test="toolkit <= tolerance" if below else "toolkit >= tolerance",
        unit=unit,
    )


def _equal(claim, paper_value, toolkit_value, why, paper=None, toolkit=None, unit="") -> Claim:
    """A claim on a count or a yes/no that agrees only on equality."""
    return Claim(
        claim=claim,
        paper=paper if paper is not None else str(paper_value),
        toolkit=toolkit if toolkit is not None else str(toolkit_value),
        agree=bool(paper_value == toolkit_value),
        why=f"exact: {why}",
        paper_value=float(paper_value),
        toolkit_value=float(toolkit_value),
        tolerance=0.0,
        test="toolkit == paper",
        unit=unit,
    )


def _fmt(value, fmt="{:.4g}", unit="") -> str:
    if value is None or not math.isfinite(value):
        return "–"
    return f"{fmt.format(value)} {unit}".strip()


def _fmt_poles(poles) -> str:
    parts = []
    for z in poles:
        z = complex(z)
        if abs(z.imag) < 1e-9 * max(1.0, abs(z.real)):
            parts.append(f"{z.real:.4g}")
        else:
            parts.append(f"{z.real:.4g}{'+' if z.imag >= 0 else '−'}{abs(z.imag):.4g}j")
    return ", ".join(parts) + " rad/s"


# ---------------------------------------------------------------------------
# figures


def _new_figure(**kwargs):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    # Fixed margins instead of a layout engine: the engine measures every tick
    # label again, which doubles the drawing time of the log-frequency plots.
    fig = Figure(dpi=100, **kwargs)
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.11, top=0.9, hspace=0.12, wspace=0.28)
    FigureCanvasAgg(fig)
    return fig


def _png(fig) -> bytes:
    from matplotlib.ticker import NullFormatter

    for ax in fig.axes:
        if ax.get_xscale() == "log":
            ax.xaxis.set_minor_formatter(NullFormatter())
    buf = io.BytesIO()
    fig.canvas.print_png(buf, metadata={"Software": None})
    return buf.getvalue()


def _slope_db_per_decade(sys_tf, f1_hz: float, f2_hz: float) -> float:
    g1 = 20.0 * math.log10(abs(complex(sys_tf(1j * _TWO_PI * f1_hz))))
    g2 = 20.0 * math.log10(abs(complex(sys_tf(1j * _TWO_PI * f2_hz))))
    return (g2 - g1) / math.log10(f2_hz / f1_hz)


def _phase_deg(sys_tf, f_hz: np.ndarray) -> np.ndarray:
    """Phase of ``sys_tf(j 2π f)`` [deg], unwrapped along the grid from its low end."""
    return np.degrees(np.unwrap(np.angle(sys_tf(1j * _TWO_PI * f_hz))))


# ---------------------------------------------------------------------------
# Figs. 7–10: the design


_STABLE_GM = 0.5  # lower gain margin ≤ 0.5 (≥ 6 dB): a common minimum for a "sufficient" gain margin
_STABLE_PM_DEG = 30.0  # lag to instability ≥ 30°: the usual minimum phase margin


def _design_sections() -> list[Section]:
    from zmp_analysis.controller import design as control

    plant = _paper_plant()
    printed = control.ControllerParameters.from_hz(_PAPER["kc_Nm_s_rad"], _PAPER["w1_hz"], _PAPER["w2_hz"])
    default = control.preset("default")
    reports = {"printed": control.design_report(printed, plant), "default": control.design_report(default, plant)}
    labels = {
        "printed": f"printed (Kc = {printed.kc_Nm_s_rad:g})",
        "default": f"toolkit default (Kc = {default.kc_Nm_s_rad:g})",
    }
    p_tf = control.plant_tf(plant)
    c_tf = {k: control.compensator_tf(r.controller) for k, r in reports.items()}
    f = _F_HZ
    w = _TWO_PI * f

    # --- Fig. 7: the plant
    corner_hz = plant.unstable_pole_rad_s / _TWO_PI
    slope_low = _slope_db_per_decade(p_tf, corner_hz / 100.0, corner_hz / 10.0)
    slope_high = _slope_db_per_decade(p_tf, corner_hz * 10.0, corner_hz * 100.0)
    phase_p = _phase_deg(p_tf, f)
    phase_dev = float(np.max(np.abs(phase_p + 90.0)))
    gain_p = 20.0 * np.log10(np.abs(p_tf(1j * w)))
    fig = _new_figure(figsize=(8.0, 5.2))
    ax_g, ax_p = fig.subplots(2, 1, sharex=True)
    ax_g.semilogx(f, gain_p, color="C0", label="|P(j2πf)|")
    ax_g.semilogx(f, 20 * np.log10(w / plant.gravity_moment_Nm), ":", color="0.5", label="ω/(hMg)  (+20 dB/dec)")
    ax_g.semilogx(f, 20 * np.log10(1.0 / (plant.roll_inertia_kgm2 * w)), "--", color="0.5", label="1/(Jω)  (−20 dB/dec)")
    ax_g.axvline(corner_hz, color="C3", lw=1, label=f"√(hMg/J)/2π = {corner_hz:.3f} Hz")
    ax_g.axvline(_PAPER["plant_corner_hz"], color="C2", lw=1, ls="--", label="paper: 0.7 Hz")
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
    fig7 = Section(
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
        png=_png(fig),
        claims=[
            _close(
                "gain +20 dB/dec under 0.7 Hz", 20.0, slope_low, 1.0, "dB/dec",
                f"slope over {corner_hz / 100:.3g}–{corner_hz / 10:.3g} Hz; the exact slope there is within "
                "0.2 dB/dec of the asymptote's",
                fmt="{:.2f}",
            ),
            _close(
                "gain −20 dB/dec over 0.7 Hz", -20.0, slope_high, 1.0, "dB/dec",
                f"slope over {corner_hz * 10:.3g}–{corner_hz * 100:.3g} Hz, as above", fmt="{:.2f}",
            ),
            _close(
                "the corner between the two slopes is at 0.7 Hz", math.log10(_PAPER["plant_corner_hz"]),
                math.log10(corner_hz), 0.05, "decade",
                f"√(hMg/J)/2π = {corner_hz:.4f} Hz compared on a log axis, where a corner read off a plot is "
                "good to about 0.05 decade (±12 %); printed to one digit it would read 0.6 Hz",
                fmt="{:.3f}", paper="0.7 Hz (log10: −0.155)",
                toolkit=f"{corner_hz:.4f} Hz (log10: {math.log10(corner_hz):.3f})",
            ),
            _close(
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

    # --- Fig. 8: the compensator
    fig = _new_figure(figsize=(8.0, 5.2))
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
        _close(
            "phase of C at ω = 0 is −180° (Kc negative)", -180.0, pr["phase_low_deg"], 1.0, "deg",
            f"phase at {f[0]:g} Hz, where the zero and pole leave less than 0.2°", fmt="{:.2f}",
        ),
        _close(
            "C supplies a phase lead of +180° (zero at ω1, unstable pole at ω2)", 180.0, pr["phase_lead_deg"], 1.0,
            "deg", f"phase at {f[-1]:g} Hz minus phase at {f[0]:g} Hz; each end is within 0.2° of its limit",
            fmt="{:.2f}",
        ),
        _close(
            "phase of P·C is −270° at ω = 0 (Section 4.2)", -270.0, pr["loop_phase_low_deg"], 1.0, "deg",
            f"phase of P plus phase of C at {f[0]:g} Hz, as above", fmt="{:.2f}",
        ),
    ]
    ax_g.axvline(_PAPER["w1_hz"], color="0.5", ls=":", lw=1)
    ax_g.axvline(_PAPER["w2_hz"], color="0.5", ls=":", lw=1)
    ax_g.set_ylabel("gain [dB re 1 N m s/rad]")
    ax_g.set_title("Fig. 8 — compensator C(s) = Kc (s+ω1)/ω1 · (−ω2)/(s−ω2), ω1 = 2π·0.5, ω2 = 2π·15")
    ax_g.legend(fontsize=8)
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_yticks([-180, -135, -90, -45, 0])
    ax_p.set_xlabel("frequency [Hz]")
    for ax in (ax_g, ax_p):
        ax.grid(True, alpha=0.3)
    fig8 = Section(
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
        png=_png(fig),
        claims=c_claims,
        numbers=c_numbers,
    )

    # --- Fig. 9: Nyquist
    fig = _new_figure(figsize=(10.0, 5.0))
    axes = fig.subplots(1, 2)
    w_nyq = np.logspace(-3, 6, 6000)
    n_numbers, n_claims = {}, []
    for ax, k in zip(axes, ("printed", "default")):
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
        lags = [d["lag_to_instability_deg"] for d in rep.phase_margin_details]
        lower = [d["value"] for d in rep.gain_margin_details if d["kind"] == "lower"]
        n_numbers[k] = {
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
        nn = n_numbers[k]
        who = labels[k]
        n_claims += [
            _equal(
                f"{who}: the locus over −∞ < ω < ∞ encircles −1 counter-clockwise twice (P·C has two "
                "unstable poles, so the loop is stable only then)",
                _PAPER["encirclements_ccw"], rep.encirclements_ccw,
                f"counted by python-control over the full Nyquist contour (ccw positive); "
                f"Z = P − N_ccw = {len(rep.open_loop_rhp_poles)} − {rep.encirclements_ccw} = "
                f"{rep.nyquist_rhp_closed_loop_poles} closed-loop pole(s) in the right half plane",
            ),
            _equal(
                f"{who}: the closed loop is stable",
                1, int(rep.stable),
                f"closed-loop poles (roots of the characteristic polynomial) {_fmt_poles(rep.closed_loop_poles)}"
                + (
                    "" if rep.stable else
                    f"; stable only if C is multiplied by k in {_range(rep.stable_gain_range)}, i.e. "
                    f"Kc beyond {rep.controller.kc_Nm_s_rad * rep.stable_gain_range[0]:.4g} N m s/rad"
                    if rep.stable_gain_range else ""
                ),
                paper="stable (1)", toolkit=f"{'stable' if rep.stable else 'unstable'} ({int(rep.stable)})",
            ),
            _bound(
                f"{who}: the locus is at [0, j0] at ω = 0 and ω = ∞", "0", end_mag, 1e-4, "",
                "largest |P·C| at ω = 1e-6 and 1e8 rad/s (P(0) = 0, and P·C has relative degree 1)",
                fmt="{:.2g}",
            ),
            _bound(
                f"{who}: sufficient gain margin", "sufficient",
                nn["lower_gain_margin"], _STABLE_GM, "",
                "lower gain margin k (the loop has unstable open-loop poles, so it stays stable only down to a "
                "gain k·C); k ≤ 0.5 is a 6 dB margin, the usual minimum; no value when the loop is unstable",
                fmt="{:.3g}",
            ),
            _bound(
                f"{who}: sufficient phase margin", "sufficient",
                nn["lag_to_instability_deg"], _STABLE_PM_DEG, "deg",
                "smallest extra phase lag at a gain crossover that puts the locus on −1; 30° is the usual "
                "minimum; no value when the loop is unstable",
                fmt="{:.1f}", below=False,
            ),
        ]
    fall = _printed_controller_falls(printed)
    n_numbers["printed"]["time_simulation"] = fall
    fig9 = Section(
        key="fig09_nyquist",
        figure=9,
        title="Nyquist diagram of P·C",
        text=(
            "Nyquist loci of the loop P·C with the printed compensator (left) and the toolkit's default "
            f"(right), on the paper's plant {PAPER_PLANT}. With the toolkit's signs the printed gains do not "
            "give the paper's loop: the locus does not encircle −1, and the closed-loop poles "
            f"{_fmt_poles(reports['printed'].closed_loop_poles)} include a pair in the right half plane "
            f"(Routh–Hurwitz needs |Kc| > Jω1 + hMg/ω2 = "
            f"{plant.roll_inertia_kgm2 * printed.w1_rad_s + plant.gravity_moment_Nm / printed.w2_rad_s:.2f} "
            f"N m s/rad). A time simulation of the turn with the printed gains: {fall['message']} The default "
            f"Kc = {default.kc_Nm_s_rad:g} N m s/rad keeps the paper's shape and is stable with margins."
        ),
        png=_png(fig),
        claims=n_claims,
        numbers=n_numbers,
    )

    # --- Fig. 10: tau / tau_dis
    fig = _new_figure(figsize=(8.0, 4.2))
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
            _bound(
                f"{who}: τ/τdis = −PC/(1+PC) is zero at ω = 0 (−∞ dB: the steady input goes to zero)", "0",
                abs(rep.tau_over_taudis_dc), 1e-12, "",
                "|−PC/(1+PC)| at s = 0 from the polynomials (P(0) = 0)" + note, fmt="{:.2g}",
            ),
            _close(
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
    fig10 = Section(
        key="fig10_tau_over_taudis",
        figure=10,
        title="Gain characteristics of −PC/(1+PC)",
        text=(
            "The transfer from a disturbance roll moment to the actuator's roll moment, Eq. (7). Because the "
            "plant feeds back the rate (P(0) = 0), it vanishes at DC for any compensator: the steady input is "
            "driven to zero and gravity balances the disturbance, which is the paper's point. It describes "
            "the response only when the loop is stable, i.e. for the default controller."
        ),
        png=_png(fig),
        claims=t_claims,
        numbers=t_numbers,
    )
    return [fig7, fig8, fig9, fig10]


def _range(rng) -> str:
    if rng is None:
        return "none"
    lo, hi = rng
    return f"({lo:.4g}, {'∞' if math.isinf(hi) else f'{hi:.4g}'})"


def _printed_controller_falls(printed) -> dict:
    """Simulate the turn with the printed compensator; the robot is expected to fall."""
    from zmp_analysis.errors import SimulationError
    from zmp_analysis.controller.simulation import SimulationOptions, simulate_core

    opts = SimulationOptions(
        preset="paper", kc_Nm_s_rad=printed.kc_Nm_s_rad, w1_hz=printed.w1_hz, w2_hz=printed.w2_hz, rate_hz=100.0
    )
    try:
        res = simulate_core("turning", opts, _paper_plant())
    except SimulationError as exc:
        return {"falls": True, "message": f"{exc}."}
    return {
        "falls": False,
        "message": f"the robot does not fall within {res.time_s[-1]:.1f} s (largest |roll| "
        f"{float(np.max(np.abs(res.roll_rad))):.3g} rad).",
    }


# ---------------------------------------------------------------------------
# Figs. 12–13: friction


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
    fig = _new_figure(figsize=(9.0, 5.2))
    ax_r, ax_t = fig.subplots(2, 1, sharex=True)
    ax_r.plot(t, roll, color="C0", lw=0.8, label="roll θ")
    if show_band:
        for v in (_PAPER["fig12_roll_max_rad"], _PAPER["fig12_roll_min_rad"]):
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
    return _png(fig)


def _friction_sections(robot) -> list[Section]:
    from zmp_analysis.controller.simulation import SimulationOptions, simulate

    # The scenario's own defaults; only the log rate is chosen here (modest, for speed).
    plain = simulate("friction", SimulationOptions(rate_hz=500.0), robot)
    comp = simulate("friction", SimulationOptions(rate_hz=500.0, dither=True, friction_comp=True), robot)
    sections = []
    for log, fig_no in ((plain, 12), (comp, 13)):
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
                _close("the roll oscillates up to about 0.07 rad", _PAPER["fig12_roll_max_rad"], r_max, 0.01, "rad",
                       "the paper prints the extremes to 0.01 rad; largest roll after the first tenth of the run",
                       fmt="{:.3f}"),
                _close("… and down to about −0.08 rad", _PAPER["fig12_roll_min_rad"], r_min, 0.01, "rad",
                       "as above, smallest roll", fmt="{:.3f}"),
                _bound("the roll keeps oscillating (a sustained stick–slip cycle)", "oscillating",
                       float(ext.size), 3.0, "turning points",
                       "turning points with a prominence of at least a quarter of the swing after the first tenth "
                       "of the run; three make one full cycle", fmt="{:.0f}", below=False),
                _bound("τ is zero when the roll is at 0.07 rad and −0.08 rad", "0",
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
        else:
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
                _close("the roll is controlled to 0", 0.0, r_max_abs, 0.01, "rad",
                       f"largest |roll| (low-passed at {_TAU_FILTER_HZ:g} Hz, removing the dither) over the second "
                       "half of the run; the paper's roll axis resolves 0.01 rad (Fig. 12's printed extremes)",
                       fmt="{:.2g}"),
                _close("the steady component of τ is 0", 0.0, tau_mean, tol_tau, "N m",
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
        png = _friction_figure(log, title, tau_lp, ext_plot, show_band)
        sections.append(Section(
            key=f"fig{fig_no}_friction" + ("_compensated" if fig_no == 13 else ""),
            figure=fig_no,
            title=title.split(" — ", 1)[1].capitalize(),
            text=text + " Parameters used: " + "; ".join(f"{k} = {v}" for k, v in meta.items()) + ".",
            png=png,
            claims=claims,
            numbers=numbers,
        ))
    return sections


# ---------------------------------------------------------------------------
# Figs. 14, 15, 18: the turn


def _turning_log(robot):
    from zmp_analysis.controller.simulation import BUNDLED_LOGS, SimulationOptions, simulate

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
    windows = [w for w in events.steady_windows if math.isfinite(w.lateral_accel_m_s2)]
    if not windows:
        return None
    return max(windows, key=lambda w: abs(w.lateral_accel_m_s2))


def _turn_sections(robot, solver: str) -> list[Section]:
    from zmp_analysis.controller.design import PlantParameters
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

    # --- Fig. 14: wheel speeds
    fig = _new_figure(figsize=(9.0, 3.8))
    ax = fig.subplots()
    ax.plot(t, s["wheel_right_rad_s"], color="C3", label="right wheel")
    ax.plot(t, s["wheel_left_rad_s"], color="C0", label="left wheel")
    for x in (_PAPER["turn_start_s"], _PAPER["turn_end_s"]):
        ax.axvline(x, color="k", ls=":", lw=1)
    if window is not None:
        ax.axvspan(turn_start, turn_end, color="C2", alpha=0.12, label="constant demand (toolkit)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("wheel spin rate [rad/s]")
    ax.set_title("Fig. 14 — angular velocity of the right and left wheels (dotted: the paper's 4.0 s, 8.0 s)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig14 = Section(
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
        png=_png(fig),
        claims=[
            _close("steady turning from 4.0 s", _PAPER["turn_start_s"], turn_start, 0.1, "s",
                   "the demand-rate test (0.1 s smoothing) places the edge of a constant stretch to about 0.1 s",
                   fmt="{:.3f}"),
            _close("… until 8.0 s", _PAPER["turn_end_s"], turn_end, 0.1, "s", "as above", fmt="{:.3f}"),
        ],
        numbers={"simulation": sim_meta, "turn_demand_start_s": turn_start, "turn_demand_end_s": turn_end,
                 "yaw_rate_ramps_s": [list(r) for r in ramps],
                 "lateral_accel_m_s2": window.lateral_accel_m_s2 if window else None},
    )

    # --- Fig. 15: roll and tau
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
    fig = _new_figure(figsize=(9.0, 5.2))
    ax_r, ax_t = fig.subplots(2, 1, sharex=True)
    ax_r.plot(t, roll, color="C0", label="roll θ")
    ax_r.axhline(theta_star, color="C2", ls="--", lw=1, label=f"θ* = −atan(vω/g) = {theta_star:.4f} rad")
    ax_t.plot(t, tau, color="C0", label="τ")
    ax_t.axhline(0, color="0.5", lw=0.7)
    for ax in (ax_r, ax_t):
        for x in (_PAPER["turn_start_s"], _PAPER["turn_end_s"]):
            ax.axvline(x, color="k", ls=":", lw=1)
        if late.any():
            ax.axvspan(t[late][0], t[late][-1], color="C2", alpha=0.12)
        ax.grid(True, alpha=0.3)
    ax_r.set_ylabel("(a) roll [rad]")
    ax_r.set_title("Fig. 15 — roll and posture input during the turn (shaded: where the steady values are taken)")
    ax_r.legend(fontsize=8)
    ax_t.set_ylabel("(b) τ [N m]")
    ax_t.set_xlabel("time [s]")
    fig15 = Section(
        key="fig15_roll_tau",
        figure=15,
        title="Roll and control input for the turning motion",
        text=(
            "Roll and actuator roll moment of the same run. With the toolkit's signs the lean that balances a "
            "steady turn with τ = 0 is θ* = −atan(vω/g) (into the turn; Eq. 2 with θ > 0 toward −y); v and ω "
            "are the scenario's cruise speed and yaw rate from the log header. Steady values are means over "
            "the second half of the turn's steady window."
        ),
        png=_png(fig),
        claims=[
            _close("the roll is at its desired steady value during the turn", theta_star, roll_late,
                   0.01 * abs(theta_star), "rad",
                   "1 % of θ*: the slowest closed-loop pole (≈ −3 rad/s) leaves well under 1 % of the roll step "
                   "2.5 s after the turn-in", fmt="{:.5f}",
                   paper=f"θ* = −atan(vω/g) = {theta_star:.5f} rad"),
            _close("the steady component of τ is 0 during the turn", 0.0, tau_late, 0.02 * abs(centrifugal), "N m",
                   f"2 % of hMvω = {centrifugal:.3g} N m, the moment a controller holding θ = 0 would need",
                   fmt="{:.3g}"),
        ],
        numbers={"theta_star_rad": theta_star, "turn_speed_m_s": v, "turn_yaw_rate_rad_s": yaw,
                 "roll_steady_rad": roll_late, "tau_steady_Nm": tau_late, "centrifugal_moment_Nm": centrifugal,
                 "roll_steady_deviation_from_theta_star": (roll_late - theta_star) / theta_star},
    )

    # --- Fig. 18: ZMP y
    ts = analysis.timeseries
    tz = ts["time_s"].to_numpy()
    zy = ts["zmp_y_m"].to_numpy()
    band = _PAPER["zmp_band_m"]
    literal = (tz >= _PAPER["turn_start_s"]) & (tz <= _PAPER["turn_end_s"])
    literal_max = float(np.max(np.abs(zy[literal]))) if literal.any() else math.nan
    steady_max = window.zmp_y_max_abs_m if window else math.nan
    turn_in = [tr for tr in events.transients if window is not None and tr.end_s <= window.start_s + 1e-9]
    turn_out = [tr for tr in events.transients if window is not None and tr.start_s >= window.end_s - 1e-9]
    tr_in = max(turn_in, key=lambda tr: tr.start_s) if turn_in else None
    tr_out = min(turn_out, key=lambda tr: tr.start_s) if turn_out else None
    margin = ts["margin_m"].to_numpy()
    min_margin = float(np.nanmin(margin)) if np.isfinite(margin).any() else math.nan
    fig = _new_figure(figsize=(9.0, 4.2))
    ax = fig.subplots()
    ax.plot(tz, zy, color="C0", label=f"ZMP y ({solver})")
    ax.axhspan(-band, band, color="C2", alpha=0.12, label="±0.01 m")
    for x in (_PAPER["turn_start_s"], _PAPER["turn_end_s"]):
        ax.axvline(x, color="k", ls=":", lw=1)
    for x in (_PAPER["overshoot_time_s"], _PAPER["undershoot_time_s"]):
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
    peak_why = (
        "the paper says 'approximately'; half a second is about half of one of the simulated yaw-rate ramps. "
        f"The simulated yaw rate ramps at {ramps_text}, and the ZMP peaks inside each ramp, where the roll "
        "acceleration it demands is largest; the paper does not print its robot's ramps, so its peak times can "
        "be compared but not reproduced. Signs: a left turn (ω > 0) in the robot frame; the paper gives no "
        "turning direction, so its 'overshoot' and 'undershoot' are compared by time only"
    )
    claims = [
        _bound("ZMP y within ±0.01 m during steady turning", "±0.01 m", steady_max, band, "m",
               f"largest |ZMP y| over the library's steady window of the turn "
               f"({window.start_s:.2f}–{window.end_s:.2f} s)" if window else "no steady window found",
               fmt="{:.4f}"),
        _bound("… over the literal 4.0–8.0 s", "±0.01 m", literal_max, band, "m",
               "largest |ZMP y| over 4.0–8.0 s; the library's window starts 1 s after the demand settles, "
               "because the roll loop is still responding before that", fmt="{:.4f}"),
        _close("overshoot at approximately 3.0 s", _PAPER["overshoot_time_s"],
               tr_in.peak_time_s if tr_in else math.nan, 0.5, "s", peak_why, fmt="{:.3f}"),
        _close("undershoot at approximately 9.0 s", _PAPER["undershoot_time_s"],
               tr_out.peak_time_s if tr_out else math.nan, 0.5, "s", peak_why, fmt="{:.3f}"),
        _bound("the stability margin is ensured during the turn", "ZMP inside the support polygon", min_margin,
               0.0, "m", "smallest signed distance of the ZMP to the support triangle's edges over the run",
               fmt="{:.4f}", below=False),
    ]

    def tr_dict(tr):
        return None if tr is None else {
            "kind": tr.kind, "start_s": tr.start_s, "end_s": tr.end_s, "peak_time_s": tr.peak_time_s,
            "peak_zmp_y_m": tr.peak_zmp_y_m, "overshoot_m": tr.overshoot_m, "flagged": tr.flagged,
        }

    fig18 = Section(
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
        png=_png(fig),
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
    return [fig14, fig15, fig18]


# ---------------------------------------------------------------------------
# build and write


def build_paper(solver: str = "newton-euler", robot=None, command: str | None = None, progress=None):
    """Recompute every figure of the page.

    Parameters
    ----------
    solver : {"newton-euler", "exudyn"}
        Contact-force solver of the Fig. 18 analysis (default: the fast Newton–Euler path).
    robot : Robot or path, optional
        Robot description of the simulations and the analysis (default: the bundled PR1).
        The design figures always use the paper's plant.
    command : str, optional
        The command line shown in the page's header.
    progress : callable, optional
        Called with one line of text after each group of sections.

    Returns
    -------
    PaperReproduction
    """
    import control as python_control

    from zmp_analysis import __version__
    from zmp_analysis.analysis.pipeline import SOLVERS
    from zmp_analysis.model import Robot, load_robot

    if solver not in SOLVERS:
        raise ValueError(f"solver: unknown solver {solver!r}; choose one of {', '.join(SOLVERS)}")
    if not isinstance(robot, Robot):
        robot = load_robot(robot)
    say = progress or (lambda line: None)
    sections = _design_sections()
    say("Figs. 7-10: design analysis done")
    turn = _turn_sections(robot, solver)
    say(f"Figs. 14, 15, 18: turn simulated and analysed ({solver})")
    friction = _friction_sections(robot)
    say("Figs. 12-13: friction simulated")
    sections = sections + friction + turn
    metadata = {
        "title": "The paper's figures reproduced by zmp_analysis",
        "paper": "Hirose et al., Personal Robot Assisting Transportation to Support Active Human Life: "
        "Posture Stabilization based on Zeroing Control Input of Actuator",
        "package_version": str(__version__),
        "command": command or f"zmp-analyze paper --out DIR --solver {solver}",
        "solver": solver,
        "robot": str(robot.name),
        "python_control_version": str(python_control.__version__),
        "numpy_version": np.__version__,
    }
    return PaperReproduction(sections=sorted(sections, key=lambda s: s.figure), metadata=metadata)


_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,Helvetica,Arial,sans-serif;margin:1.5em auto;
max-width:1100px;color:#222;line-height:1.4;padding:0 1em}
h1{font-size:1.5em;margin-bottom:.2em}h2{font-size:1.15em;margin-top:1.8em;border-bottom:1px solid #ddd}
.sub{color:#555;margin-top:0}
table{border-collapse:collapse;margin:.5em 0;font-size:.88em}
th,td{border:1px solid #ddd;padding:.25em .5em;text-align:left;vertical-align:top}
th{background:#f4f4f4}
td.yes{background:#e3f4e1;color:#1e6b1e;font-weight:600}td.no{background:#fbe3e1;color:#9b1c12;font-weight:600}
ul.verdicts li.yes::marker{color:#1e6b1e}ul.verdicts li.no::marker{color:#9b1c12}
span.yes{color:#1e6b1e;font-weight:600}span.no{color:#9b1c12;font-weight:600}
figure{margin:1em 0}figure img{max-width:100%;height:auto;border:1px solid #eee}
figcaption{color:#555;font-size:.9em}
"""


def _esc(value) -> str:
    """HTML-escape text; colons as a character reference, so no text forms a URL scheme."""
    return html.escape(str(value), quote=True).replace(":", "&#58;")


def _yes(ok: bool) -> str:
    return "agree" if ok else "disagree"


def render_html(rep: PaperReproduction) -> str:
    """The page ``paper.html`` of a :class:`PaperReproduction` (one self-contained document)."""
    meta = rep.metadata
    claims = rep.claims
    n_ok = sum(1 for _s, c in claims if c.agree)
    out = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{_esc(meta['title'])}</title>",
        f"<style>{_CSS}</style></head><body>",
        f"<h1>{_esc(meta['title'])}</h1>",
        f'<p class="sub">{_esc(meta["paper"])}</p>',
        "<p>Each figure of the paper's design, friction, turning and ZMP results, recomputed by the toolkit "
        "and drawn again, with a table of the paper's claims under it: the paper's number, the toolkit's, "
        "whether they agree within the tolerance stated in the last column, and why. Made by "
        f"<code>{_esc(meta['command'])}</code> with zmp_analysis {_esc(meta['package_version'])} "
        f"(python-control {_esc(meta['python_control_version'])}, numpy {_esc(meta['numpy_version'])}), "
        f"robot {_esc(meta['robot'])}, contact-force solver {_esc(meta['solver'])}. The numbers are also in "
        "<code>paper.json</code>.</p>",
        f"<h2 id=\"verdicts\">Verdicts: {n_ok} of {len(claims)} claims agree</h2>",
        '<ul class="verdicts">',
    ]
    for sec, c in claims:
        cls = "yes" if c.agree else "no"
        out.append(
            f'<li class="{cls}"><a href="#{_esc(sec.key)}">Fig. {sec.figure}</a>: {_esc(c.claim)} — '
            f'<span class="{cls}">{_yes(c.agree)}</span> (paper {_esc(c.paper)}; toolkit {_esc(c.toolkit)})</li>'
        )
    out.append("</ul>")
    for sec in rep.sections:
        data = base64.b64encode(sec.png).decode("ascii")
        out += [
            f'<section class="figure" id="{_esc(sec.key)}" data-figure="{sec.figure}">',
            f"<h2>Fig. {sec.figure} — {_esc(sec.title)}</h2>",
            f"<p>{_esc(sec.text)}</p>",
            f'<figure><img alt="Fig. {sec.figure}: {_esc(sec.title)}" src="data:image/png;base64,{data}">'
            f"<figcaption>Fig. {sec.figure} as recomputed ({_esc(sec.file)}).</figcaption></figure>",
            f'<table class="claims" data-figure="{sec.figure}">',
            "<tr><th>paper's claim</th><th>paper</th><th>toolkit</th><th>agree</th><th>why</th></tr>",
        ]
        for c in sec.claims:
            cls = "yes" if c.agree else "no"
            out.append(
                f"<tr><td>{_esc(c.claim)}</td><td>{_esc(c.paper)}</td><td>{_esc(c.toolkit)}</td>"
                f'<td class="{cls}">{_yes(c.agree)}</td><td>{_esc(c.why)}</td></tr>'
            )
        out += ["</table>", "</section>"]
    out += ["</body></html>", ""]
    return "\n".join(out)


def write_paper(rep: PaperReproduction, out_dir) -> Path:
    """Write ``paper.html``, ``paper.json`` and the figures into ``out_dir``.

    Parameters
    ----------
    rep : PaperReproduction
    out_dir : path-like
        Directory (created if missing). Other files in it are left alone.

    Returns
    -------
    Path
        ``out_dir/paper.html``.

    Notes
    -----
    Every file is written atomically (temporary file, then rename), the
    figures first, then ``paper.json``, then ``paper.html``: a reader never
    sees a partial file, and a page that exists has its figures and numbers.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for sec in rep.sections:
        write_atomic(out / sec.file, sec.png)
    write_atomic(out / "paper.json", json.dumps(rep.to_dict(), indent=2, allow_nan=False, ensure_ascii=False) + "\n")
    return write_atomic(out / "paper.html", render_html(rep))


def run_cli(args) -> int:
    """``zmp-analyze paper`` from parsed arguments (``out``, ``solver``, ``robot``); returns 0."""
    command = "zmp-analyze paper --out " + str(args.out)
    if args.solver != "newton-euler":
        command += f" --solver {args.solver}"
    if getattr(args, "robot", None):
        command += f" --robot {args.robot}"
    tty = sys.stderr.isatty()

    def progress(line: str) -> None:
        if tty:
            print(f"zmp-analyze paper: {line}", file=sys.stderr)

    rep = build_paper(solver=args.solver, robot=getattr(args, "robot", None), command=command, progress=progress)
    path = write_paper(rep, args.out)
    n_ok = sum(1 for _s, c in rep.claims if c.agree)
    print(f"wrote {path}: {len(rep.sections)} figures, {n_ok} of {len(rep.claims)} claims agree")
    return 0
