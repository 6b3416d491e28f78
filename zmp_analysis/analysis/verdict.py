"""The verdict of a log and the instant it came closest to tipping.

The **verdict** sums up the flags of :func:`~zmp_analysis.analysis.events.find_events`:

* ``"unsafe"`` — a wheel lifts off, or the support margin is negative (or
  undefined: no net normal force) somewhere;
* ``"marginal"`` — any other flag;
* ``"safe"`` — no flag.

The **closest to tipping** instant is the sample with the smallest support
margin. Its ``edge`` is the edge of the support triangle the ZMP is nearest to
there (outside it: the edge it crossed), named after the wheel *opposite* that
edge, the one that lifts off when the ZMP crosses it: ``"rear"`` for the edge
between the two front wheels (braking hard moves the ZMP there), ``"left"``
for the edge from the right wheel to the rear one (a turn to the left moves the
ZMP towards it), ``"right"`` for the edge from the rear wheel to the left one.

:data:`SEVERITY` orders the flag kinds from the most to the least serious;
:func:`by_severity` sorts flags by it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from zmp_analysis.dynamics.zmp import CONTACTS, contact_points

__all__ = ["VERDICTS", "SEVERITY", "UNSAFE_KINDS", "KIND_WORDS", "ClosestToTipping", "by_severity", "closest_to_tipping",
           "verdict_of",
           "verdict_sentence"]

#: Possible verdicts, from the worst.
VERDICTS = ("unsafe", "marginal", "safe")

#: Flag kinds from the most to the least serious: a wheel off the floor, the
#: ZMP near or past the support edge, then how the ZMP moves inside it, then
#: what the report cannot show or the log contradicts.
SEVERITY = ("lift_off", "margin", "overshoot", "steady_band", "filtered_content", "roll_residual")

#: Kinds that can make a log unsafe (``margin`` only when its value is negative or undefined).
UNSAFE_KINDS = ("lift_off", "margin")

#: Longitudinal acceleration beyond which the closest instant is called braking or
#: accelerating [m/s^2]: a twentieth of the 1 m/s^2 of a firm stop; wheel-encoder
#: noise after the replay's low-pass filter is far smaller.
PHASE_ACCEL_TOL_M_S2 = 0.05


@dataclass
class ClosestToTipping:
    """The sample with the smallest support margin.

    Attributes
    ----------
    time_s : float
        Its time [s].
    margin_m : float
        The support margin there [m], negative outside the support triangle.
    edge : {"left", "right", "rear"} or None
        The nearest edge, named after the wheel opposite it (module notes);
        None when the timeseries has no contact points.
    zmp_x_m, zmp_y_m : float
        The ZMP there (robot frame) [m].
    phase : str or None
        ``"braking"`` or ``"accelerating"`` when the speed changes by more
        than :data:`PHASE_ACCEL_TOL_M_S2`, else the kind of the transient it
        falls in (``"turn-in"``, ...), else ``"steady"``; None when the
        timeseries has no speed.
    """

    time_s: float
    margin_m: float
    edge: str | None
    zmp_x_m: float
    zmp_y_m: float
    phase: str | None = None

    def __repr__(self) -> str:
        edge = f" ({self.edge} edge)" if self.edge else ""
        phase = f", {self.phase}" if self.phase else ""
        return f"ClosestToTipping({self.margin_m * 1e3:.1f} mm{edge} at {self.time_s:.3f} s{phase})"


#: How :func:`verdict_sentence` names one flag of each kind (plural: with an "s").
KIND_WORDS = {"lift_off": "lift-off", "margin": "low margin", "overshoot": "overshoot",
              "steady_band": "steady-band excursion", "filtered_content": "filtered-content warning",
              "roll_residual": "roll residual"}


def by_severity(flags) -> list:
    """``flags`` sorted by :data:`SEVERITY`, then by time."""
    rank = {kind: k for k, kind in enumerate(SEVERITY)}
    return sorted(flags, key=lambda f: (rank.get(f.kind, len(SEVERITY)), f.time_s))


def verdict_of(flags) -> str:
    """``"unsafe"``, ``"marginal"`` or ``"safe"`` for a list of flags (module notes)."""
    for flag in flags:
        if flag.kind == "lift_off":
            return "unsafe"
        if flag.kind == "margin" and not (flag.value >= 0):  # NaN: no net normal force
            return "unsafe"
    return "marginal" if flags else "safe"


def _nearest_edge(point: np.ndarray, triangle: np.ndarray) -> str:
    """Name of the wheel opposite the triangle edge with the smallest signed distance to ``point``."""
    a, b = triangle, np.roll(triangle, -1, axis=0)
    edge = b - a
    area2 = np.sum(a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1])
    rel = point[None, :] - a
    dist = np.sign(area2) * (edge[:, 0] * rel[:, 1] - edge[:, 1] * rel[:, 0]) / np.linalg.norm(edge, axis=1)
    k = int(np.argmin(dist))
    # Edge k runs from vertex k to vertex k+1; the vertex opposite it is k+2.
    return CONTACTS[(k + 2) % len(CONTACTS)]


def _phase(ts: pd.DataFrame, q: int, transients) -> str | None:
    if "v_m_s" not in ts.columns:
        return None
    t = ts["time_s"].to_numpy(dtype=float)
    v = ts["v_m_s"].to_numpy(dtype=float)
    lo, hi = max(q - 1, 0), min(q + 1, len(t) - 1)
    accel = (v[hi] - v[lo]) / (t[hi] - t[lo]) if hi > lo else 0.0
    if accel < -PHASE_ACCEL_TOL_M_S2:
        return "braking"
    if accel > PHASE_ACCEL_TOL_M_S2:
        return "accelerating"
    tq = t[q]
    return next((tr.kind for tr in transients if tr.start_s <= tq <= tr.end_s), "steady")


def closest_to_tipping(ts: pd.DataFrame, transients=()) -> ClosestToTipping | None:
    """The sample of ``ts`` with the smallest finite ``margin_m`` (None if there is none).

    Parameters
    ----------
    ts : DataFrame
        ``time_s``, ``margin_m``, ``zmp_y_m`` (``zmp_x_m`` NaN without it); the contact point
        columns of :func:`~zmp_analysis.dynamics.zmp.contact_points` for the
        edge and ``v_m_s`` for the phase (each None without them).
    transients : sequence of Transient
        For the phase of an instant at constant speed.
    """
    margin = ts["margin_m"].to_numpy(dtype=float)
    if not np.isfinite(margin).any():
        return None
    q = int(np.nanargmin(margin))
    row = ts.iloc[q:q + 1]
    zmp = np.array([float(row[c].iloc[0]) if c in ts.columns else np.nan for c in ("zmp_x_m", "zmp_y_m")])
    has_contacts = all(f"contact_{c}_{d}_m" in ts.columns for c in CONTACTS for d in "xy")
    edge = _nearest_edge(zmp, contact_points(row)[0]) if has_contacts and np.isfinite(zmp).all() else None
    return ClosestToTipping(time_s=float(ts["time_s"].iloc[q]), margin_m=float(margin[q]), edge=edge,
                            zmp_x_m=float(zmp[0]), zmp_y_m=float(zmp[1]), phase=_phase(ts, q, transients))


def verdict_sentence(verdict: str, flags, closest: ClosestToTipping | None) -> str:
    """One sentence: the verdict, the flags by kind (most serious first) and the closest instant.

    E.g. ``"Marginal: 2 overshoots; closest to tipping 57.5 mm inside the edge
    opposite the rear wheel at 10.75 s (braking)."``
    """
    counts: dict[str, int] = {}
    for flag in by_severity(flags):
        counts[flag.kind] = counts.get(flag.kind, 0) + 1
    parts = ", ".join(f"{n} {KIND_WORDS.get(kind, kind)}{'s' if n != 1 else ''}"
                      for kind, n in counts.items()) or "no flags"
    text = f"{verdict.capitalize()}: {parts}"
    if closest is not None:
        where = "outside" if closest.margin_m < 0 else "inside"
        edge = f"the edge opposite the {closest.edge} wheel" if closest.edge else "the support edge"
        phase = f" ({closest.phase})" if closest.phase else ""
        text += (f"; closest to tipping {abs(closest.margin_m) * 1e3:.1f} mm {where} {edge} "
                 f"at {closest.time_s:.2f} s{phase}")
    elif flags or verdict != "safe":
        text += "; the ZMP is undefined throughout (no net normal force)"
    return text + "."
