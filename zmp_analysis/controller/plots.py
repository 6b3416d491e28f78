"""Figures of the controller design, like the paper's Figs. 7–10: Bode plots of
the plant and the compensator, the Nyquist curve of the loop and the gain of the
disturbance-to-actuator transfer."""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from zmp_analysis.controller.design import compensator_tf, plant_tf
from zmp_analysis.controller.report import DesignReport
from zmp_analysis.io.files import write_atomic

if TYPE_CHECKING:
    import control as ct

__all__ = ["plot_design"]

_TWO_PI = 2.0 * math.pi


def _save_figure(fig, path: Path) -> Path:
    """Write a matplotlib figure atomically (temporary file, then rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    return write_atomic(path, buffer.getvalue())


def _bode_figure(sys: ct.TransferFunction, omega: np.ndarray, title: str, unit: str):
    from matplotlib.figure import Figure

    resp = sys(1j * omega)
    fig = Figure(figsize=(6.4, 5.0), layout="constrained")
    ax_mag, ax_ph = fig.subplots(2, 1, sharex=True)
    f_hz = omega / _TWO_PI
    ax_mag.semilogx(f_hz, 20.0 * np.log10(np.abs(resp)))
    ax_mag.set_ylabel(f"gain [dB re 1 {unit}]")
    ax_mag.set_title(title)
    ax_mag.grid(True, which="both", alpha=0.4)
    ax_ph.semilogx(f_hz, np.degrees(np.unwrap(np.angle(resp))))
    ax_ph.set_ylabel("phase [deg]")
    ax_ph.set_xlabel("frequency [Hz]")
    ax_ph.grid(True, which="both", alpha=0.4)
    return fig


def plot_design(report: DesignReport, out_dir) -> list[Path]:
    """Figures like the paper's Figs. 7–10 as PNG files in ``out_dir``.

    Returns
    -------
    list of Path
        ``bode_plant.png`` (P), ``bode_compensator.png`` (C),
        ``nyquist_loop.png`` (P·C with −1 marked) and ``tau_over_taudis.png``
        (gain of −PC/(1+PC)).
    """
    from matplotlib.figure import Figure

    out = Path(out_dir)
    omega = report.frequency_rad_s
    p_tf, c_tf = plant_tf(report.plant), compensator_tf(report.controller)
    loop = p_tf * c_tf
    paths = []
    fig = _bode_figure(p_tf, omega, "Plant P(s) = s/(J s² − hMg)  (roll rate / roll moment)", "rad/(N m s)")
    paths.append(_save_figure(fig, out / "bode_plant.png"))
    c = report.controller
    fig = _bode_figure(
        c_tf,
        omega,
        f"Compensator C(s), Kc = {c.kc_Nm_s_rad:.4g}, ω1 = 2π·{c.w1_hz:.3g}, ω2 = 2π·{c.w2_hz:.3g}",
        "N m s/rad",
    )
    paths.append(_save_figure(fig, out / "bode_compensator.png"))

    w_nyq = np.logspace(-3, 5, 4000)
    lj = loop(1j * w_nyq)
    fig = Figure(figsize=(6.0, 6.0), layout="constrained")
    ax = fig.subplots()
    ax.plot(lj.real, lj.imag, color="C0", label="ω > 0")
    ax.plot(lj.real, -lj.imag, color="C0", linestyle="--", label="ω < 0")
    mid = len(w_nyq) // 2
    ax.annotate(
        "",
        xy=(lj.real[mid + 5], lj.imag[mid + 5]),
        xytext=(lj.real[mid], lj.imag[mid]),
        arrowprops={"arrowstyle": "->", "color": "C0"},
    )
    ax.plot([-1.0], [0.0], "r+", markersize=14, mew=2, label="−1")
    ax.set_xlabel("Re L(jω)")
    ax.set_ylabel("Im L(jω)")
    ax.set_title(
        f"Nyquist of P·C: N_ccw = {report.encirclements_ccw}, P = {len(report.open_loop_rhp_poles)} "
        f"→ {report.verdict.split(' (')[0]}"
    )
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.axvline(0.0, color="0.6", lw=0.8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.4)
    ax.legend(loc="best")
    paths.append(_save_figure(fig, out / "nyquist_loop.png"))

    lj = loop(1j * omega)
    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.subplots()
    ax.semilogx(omega / _TWO_PI, 20.0 * np.log10(np.abs(-lj / (1.0 + lj))))
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("|τ/τ_dis| [dB]")
    ax.set_title("Actuator input per disturbance moment, −PC/(1+PC)")
    ax.grid(True, which="both", alpha=0.4)
    paths.append(_save_figure(fig, out / "tau_over_taudis.png"))
    return paths
