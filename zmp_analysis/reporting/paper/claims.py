"""The parts every section of the paper page shares: the paper's numbers, the
result types, the claim rows whose verdict is computed from two numbers and a
tolerance, and the figures' canvas."""

from __future__ import annotations

import io
import math
from dataclasses import asdict, dataclass, field

from zmp_analysis.analysis.events import jsonable

__all__ = ["PAPER", "PAPER_PLANT", "Claim", "PaperReproduction", "Section", "bound", "close", "equal", "fmt_poles",
           "fmt_value", "new_figure", "paper_plant", "png"]

#: Paper values quoted in the claim tables (Section 4.2, Eq. 8, Eqs. 9–10,
#: Section 5). Numbers only; what each means is in the table that uses it.
PAPER = {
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


def paper_plant():
    """The paper's plant (Section 4.2) as :class:`~zmp_analysis.controller.parameters.PlantParameters`."""
    from zmp_analysis.controller.parameters import PlantParameters

    return PlantParameters(
        roll_inertia_kgm2=PAPER["roll_inertia_kgm2"], mass_kg=PAPER["mass_kg"], com_height_m=PAPER["com_height_m"]
    )


#: Name of the paper's plant (J = 12.8 kg m², M = 41.5 kg, h = 0.5 m, g = 9.81 m/s²).
PAPER_PLANT = "J = 12.8 kg m^2, M = 41.5 kg, h = 0.5 m"


# --- results ---------------------------------------------------------------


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
        return jsonable(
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


# --- claim rows: the verdict always comes from the numbers -------------------


def close(claim, paper_value, toolkit_value, tolerance, unit, why, fmt="{:.4g}", paper=None, toolkit=None) -> Claim:
    """A claim that agrees when |toolkit − paper| ≤ tolerance."""
    ok = bool(
        toolkit_value is not None
        and math.isfinite(toolkit_value)
        and abs(toolkit_value - paper_value) <= tolerance
    )
    return Claim(
        claim=claim,
        paper=paper if paper is not None else f"{fmt.format(paper_value)} {unit}".strip(),
        toolkit=toolkit if toolkit is not None else fmt_value(toolkit_value, fmt, unit),
        agree=ok,
        why=f"tolerance ±{fmt.format(tolerance)} {unit}: {why}".replace(" :", ":"),
        paper_value=float(paper_value),
        toolkit_value=None if toolkit_value is None else float(toolkit_value),
        tolerance=float(tolerance),
        test="|toolkit - paper| <= tolerance",
        unit=unit,
    )


def bound(claim, paper, toolkit_value, limit, unit, why, fmt="{:.4g}", below=True) -> Claim:
    """A claim that agrees when the toolkit's number is on the right side of ``limit``."""
    ok = bool(
        toolkit_value is not None
        and math.isfinite(toolkit_value)
        and (toolkit_value <= limit if below else toolkit_value >= limit)
    )
    return Claim(
        claim=claim,
        paper=paper,
        toolkit=fmt_value(toolkit_value, fmt, unit),
        agree=ok,
        why=f"agree if {'≤' if below else '≥'} {fmt.format(limit)} {unit}: {why}".replace(" :", ":"),
        toolkit_value=None if toolkit_value is None else float(toolkit_value),
        tolerance=float(limit),
        test="toolkit <= tolerance" if below else "toolkit >= tolerance",
        unit=unit,
    )


def equal(claim, paper_value, toolkit_value, why, paper=None, toolkit=None, unit="") -> Claim:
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


def fmt_value(value, fmt="{:.4g}", unit="") -> str:
    """``value`` formatted with its unit; "–" for None, NaN and infinities."""
    if value is None or not math.isfinite(value):
        return "–"
    return f"{fmt.format(value)} {unit}".strip()


def fmt_poles(poles) -> str:
    """Poles as ``a±bj`` (real ones as ``a``) to 4 significant digits, in rad/s."""
    parts = []
    for z in poles:
        z = complex(z)
        if abs(z.imag) < 1e-9 * max(1.0, abs(z.real)):
            parts.append(f"{z.real:.4g}")
        else:
            parts.append(f"{z.real:.4g}{'+' if z.imag >= 0 else '−'}{abs(z.imag):.4g}j")
    return ", ".join(parts) + " rad/s"


# --- figures -----------------------------------------------------------------


def new_figure(**kwargs):
    """A matplotlib figure on an Agg canvas (no pyplot state) at 100 dpi with the page's fixed margins."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    # Fixed margins instead of a layout engine: the engine measures every tick
    # label again, which makes the log-frequency plots slow to draw.
    fig = Figure(dpi=100, **kwargs)
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.11, top=0.9, hspace=0.12, wspace=0.28)
    FigureCanvasAgg(fig)
    return fig


def png(fig) -> bytes:
    """``fig`` as PNG bytes (no software tag, so the file depends on the drawing only)."""
    from matplotlib.ticker import NullFormatter

    for ax in fig.axes:
        if ax.get_xscale() == "log":
            ax.xaxis.set_minor_formatter(NullFormatter())
    buf = io.BytesIO()
    fig.canvas.print_png(buf, metadata={"Software": None})
    return buf.getvalue()
