"""The content of ``summary.json``: one analysed log and its events as plain JSON data.

:func:`build_summary` gathers the ranges of the ZMP, the margin and the
forces, the actuator figures, the steady windows, transients and flags of
:func:`~zmp_analysis.analysis.events.find_events`, the cutoff the filter used
and the options of the analysis. It holds no wall-clock quantities, so the
same log and options always give the same summary, byte for byte. The fields
are described in the project's docs/outputs.md (section ``summary.json``).
"""

from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np
import pandas as pd

from zmp_analysis.analysis.events import Events, jsonable

__all__ = ["build_summary"]

#: Normal-force columns of the timeseries, one per wheel.
_FZ_COLUMNS = ("fz_left_N", "fz_right_N", "fz_rear_N")


def build_summary(analysis, events: Events) -> dict:
    """The content of ``summary.json`` for one analysed log.

    Parameters
    ----------
    analysis : Analysis
        The analysed log (its ``timeseries``, ``log``, ``robot``, ``name``,
        options and ``filter_check`` are read).
    events : Events
        From :func:`~zmp_analysis.analysis.events.find_events` on ``analysis``.

    Returns
    -------
    dict
        JSON-ready (NaN as ``None``): ``log``, ``path``, ``samples``,
        ``duration_s``, ``solver``, ``robot`` (its name), ``robot_model``
        (the mass properties the log was analysed with: ``total_mass_kg``,
        ``com_m``, ``roll_inertia_kgm2`` and the ``payload`` of
        :meth:`~zmp_analysis.model.Robot.payload`), ``zmp_y_m`` and ``zmp_x_m``
        (``min``, ``max``), ``min_margin_m``, ``min_margin_time_s``,
        ``fz_min_N`` (per wheel), ``lift_off_samples``,
        ``steady_zmp_y_max_abs_m`` (largest over the steady windows),
        ``max_overshoot_m`` (largest over the transients), ``actuators``
        (ranges of the ball-screw forces and of τ_id, the largest roll
        residual and common stroke, and the RMS difference of τ_id from the
        logged τ: in N m and normalised by the RMS of the logged τ),
        ``steady_windows``, ``transients``, ``flags``, ``flag_counts``,
        ``event_parameters``, ``cutoff_hz``, ``cutoff_method``,
        ``cutoff_reason``, ``filtered_content``, ``options``, the log
        ``metadata``, the ``verdict`` (``"unsafe"``, ``"marginal"`` or
        ``"safe"``), the ``verdict_sentence`` and ``closest_to_tipping``
        (``time_s``, ``margin_m``, ``edge``, ``zmp_x_m``, ``zmp_y_m``,
        ``phase``; None if the margin is undefined throughout).
    """
    ts = analysis.timeseries
    t = ts["time_s"].to_numpy(dtype=float)
    log = analysis.log
    min_margin, min_margin_t = _min_margin(ts, t)
    options = analysis.options_dict() if hasattr(analysis, "options_dict") else asdict(analysis.options)
    path = getattr(log, "path", None)
    ev = events.to_dict()
    check = getattr(analysis, "filter_check", None)
    check_dict = check.to_dict() if check is not None else {}
    overshoots = [tr.overshoot_m for tr in events.transients if math.isfinite(tr.overshoot_m)]
    steady_abs = [w.zmp_y_max_abs_m for w in events.steady_windows if math.isfinite(w.zmp_y_max_abs_m)]
    out = {
        "log": analysis.name,
        "path": None if path is None else str(path),
        "samples": int(len(ts)),
        "duration_s": float(t[-1] - t[0]),
        "solver": options.get("solver"),
        "robot": getattr(analysis.robot, "name", None),
        "robot_model": _robot_model(analysis.robot),
        "zmp_y_m": _range(ts, "zmp_y_m"),
        "zmp_x_m": _range(ts, "zmp_x_m"),
        "min_margin_m": min_margin,
        "min_margin_time_s": min_margin_t,
        "fz_min_N": {c.removeprefix("fz_").removesuffix("_N"): _range(ts, c)["min"] for c in _FZ_COLUMNS if c in ts.columns},
        "lift_off_samples": int(ts["lift_off"].astype(bool).sum()) if "lift_off" in ts.columns else 0,
        "steady_zmp_y_max_abs_m": max(steady_abs) if steady_abs else None,
        "max_overshoot_m": max(overshoots) if overshoots else None,
        "actuators": _actuator_summary(ts),
        "steady_windows": ev["steady_windows"],
        "transients": ev["transients"],
        "flags": ev["flags"],
        "flag_counts": events.flag_counts(),
        "event_parameters": ev["parameters"],
        "cutoff_hz": check_dict.get("cutoff_hz"),
        "cutoff_method": check_dict.get("method"),
        "cutoff_reason": check_dict.get("reason"),
        "filtered_content": check_dict or None,
        "options": options,
        "metadata": {str(k): str(v) for k, v in dict(getattr(log, "metadata", {}) or {}).items()},
        "verdict": events.verdict,
        "verdict_sentence": events.verdict_sentence(),
        "closest_to_tipping": ev["closest_to_tipping"],
    }
    return rounded(jsonable(out), time_decimals(t))


#: Decimals kept per unit suffix of a key, most specific first: lengths to
#: 0.1 µm, angles to 0.1 µrad, forces and moments to 1 mN (m), rates and
#: accelerations to 1e-6 of their unit. A ``_s`` key is a time, rounded by
#: :func:`time_decimals`; a key without a known suffix keeps its digits.
_DECIMALS = (
    ("_m_s3", 6), ("_m_s2", 6), ("_m_s", 6), ("_rad_s2", 6), ("_rad_s", 6), ("_s", None),
    ("_kgm2", 6), ("_kg", 6), ("_Nm", 3), ("_N", 3), ("_rad", 7), ("_m", 7), ("_pct", 3),
    ("_hz", 6), ("_Hz", 6),
)

#: Flag ``unit`` -> the suffix whose rule rounds its ``value``.
_UNIT_SUFFIX = {"m": "_m", "N": "_N", "Nm": "_Nm", "rad": "_rad", "s": "_s"}


def time_decimals(t: np.ndarray) -> int:
    """Decimals that resolve every sample of the grid ``t`` [s] (3 for 1 kHz, 2 for 50 Hz)."""
    if t.size < 2 or not t[-1] > t[0]:
        return 6
    step = (t[-1] - t[0]) / (t.size - 1)
    return max(0, math.ceil(math.log10(1.0 / step) - 1e-9))


def _rule(key: str, inherited: int | None | bool, time_dec: int):
    for suffix, decimals in _DECIMALS:
        if key.endswith(suffix):
            return time_dec if decimals is None else decimals
    return inherited


def rounded(obj, time_dec: int, _decimals=False):
    """``obj`` (JSON-ready) with every float rounded to what its key's unit means.

    A dict's values follow their own key's rule, or their parent's when the key
    has no unit (``{"min", "max"}`` of ``zmp_y_m``); a flag's ``value`` follows
    its ``unit``. ``False`` (the default) leaves a number as it is.
    """
    if isinstance(obj, dict):
        out = {}
        for key, value in obj.items():
            rule = _rule(key, _decimals, time_dec)
            if key == "value" and isinstance(obj.get("unit"), str) and obj["unit"] in _UNIT_SUFFIX:
                rule = _rule(_UNIT_SUFFIX[obj["unit"]], False, time_dec)
            out[key] = rounded(value, time_dec, rule)
        return out
    if isinstance(obj, list):
        return [rounded(v, time_dec, _decimals) for v in obj]
    if isinstance(obj, float) and _decimals is not False and _decimals is not None:
        return round(obj, _decimals) + 0.0  # + 0.0: no "-0.0"
    return obj


def _robot_model(robot) -> dict | None:
    """The mass properties of the analysed robot and its payload (None for an object that is no Robot)."""
    if not hasattr(robot, "composite"):
        return None
    return {
        "total_mass_kg": robot.total_mass_kg,
        "com_m": robot.composite().com_m.tolist(),
        "roll_inertia_kgm2": robot.roll_inertia_kgm2,
        "payload": robot.payload(),
    }


def _range(ts: pd.DataFrame, col: str) -> dict:
    """``{"min", "max"}`` of a column over its finite values (None for both if it has none or is absent)."""
    x = ts[col].to_numpy(dtype=float) if col in ts.columns else np.array([])
    if not np.isfinite(x).any():
        return {"min": None, "max": None}
    return {"min": float(np.nanmin(x)), "max": float(np.nanmax(x))}


def _min_margin(ts: pd.DataFrame, t: np.ndarray) -> tuple[float, float]:
    """Smallest support margin [m] and its time [s] (NaN, NaN if the margin is undefined throughout)."""
    margin = ts["margin_m"].to_numpy(dtype=float)
    if not np.isfinite(margin).any():
        return math.nan, math.nan
    q = int(np.nanargmin(margin))
    return float(margin[q]), float(t[q])


def _actuator_summary(ts: pd.DataFrame) -> dict:
    """The ``actuators`` part of :func:`build_summary` (None where the timeseries lacks a column)."""

    def max_abs(col):
        return float(np.max(np.abs(ts[col].to_numpy(dtype=float)))) if col in ts.columns else None

    out = {
        "force_left_N": _range(ts, "actuator_force_left_N"),
        "force_right_N": _range(ts, "actuator_force_right_N"),
        "tau_id_Nm": _range(ts, "tau_id_Nm"),
        "roll_residual_max_abs_rad": max_abs("roll_residual_rad"),
        "common_stroke_max_abs_m": max_abs("actuator_common_m"),
        "tau_id_rms_difference_Nm": None,
        "tau_id_nrms_difference": None,
    }
    if "tau_id_Nm" in ts.columns and "tau_Nm" in ts.columns:
        logged = ts["tau_Nm"].to_numpy(dtype=float)
        diff = ts["tau_id_Nm"].to_numpy(dtype=float) - logged
        rms_diff = float(np.sqrt(np.mean(diff**2)))
        rms_logged = float(np.sqrt(np.mean(logged**2)))
        out["tau_id_rms_difference_Nm"] = rms_diff
        out["tau_id_nrms_difference"] = rms_diff / rms_logged if rms_logged > 0 else None
    return out
