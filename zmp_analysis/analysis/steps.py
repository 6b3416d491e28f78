"""Step-response metrics of a sampled signal, shaped like python-control's ``step_info``.

:func:`~zmp_analysis.analysis.events.find_events` summarises the roll response
across each transient with :func:`step_info`, from the mean roll of the steady
window before to that of the window after.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["StepInfo", "step_info"]


@dataclass
class StepInfo:
    """Step-response metrics of a signal across a transient.

    The shape follows python-control's ``step_info``, generalised to a step from
    ``initial_value`` to ``steady_state_value`` (python-control assumes the step
    starts at 0). Percentages are of the step size ``|Δ|``. All times are
    measured from the start of the transient, except ``peak_time_s`` which, like
    the ZMP peak time, is a log time. Values are NaN when the step is smaller
    than the ``min_step`` given to :func:`step_info`.

    Attributes
    ----------
    initial_value, steady_state_value : float
        Values before and after the transient (signal units, e.g. [rad]).
    rise_time_s : float
        Time from the first crossing of ``rise_time_limits[0]`` to the first
        crossing of ``rise_time_limits[1]`` of the step [s].
    settling_time_s : float
        Time after which the signal stays within ``settling_threshold·|Δ|`` of
        the steady-state value [s] (NaN if it never settles in the record).
    settling_min, settling_max : float
        Range of the signal after the rise, including the steady-state value.
    overshoot_pct, undershoot_pct : float
        Largest excursion beyond the final value / against the step direction
        before the initial value, in percent of ``|Δ|``.
    peak : float
        Signal value of the largest excursion from the initial value.
    peak_time_s : float
        Log time of that peak [s].
    """

    initial_value: float = math.nan
    steady_state_value: float = math.nan
    rise_time_s: float = math.nan
    settling_time_s: float = math.nan
    settling_min: float = math.nan
    settling_max: float = math.nan
    overshoot_pct: float = math.nan
    undershoot_pct: float = math.nan
    peak: float = math.nan
    peak_time_s: float = math.nan


def step_info(
    time_s,
    y,
    initial_value: float | None = None,
    final_value: float | None = None,
    settling_threshold: float = 0.02,
    rise_time_limits: tuple[float, float] = (0.1, 0.9),
    min_step: float = 0.0,
) -> StepInfo:
    """Step-response metrics of a sampled signal, like python-control's ``step_info``.

    Parameters
    ----------
    time_s : (n,) array_like
        Sample times [s]; ``time_s[0]`` is the start of the step.
    y : (n,) array_like
        Response (any unit).
    initial_value : float, optional
        Value before the step; default ``y[0]``.
    final_value : float, optional
        Steady-state value after the step; default ``y[-1]``.
    settling_threshold : float, default 0.02
        Settling band as a fraction of the step size ``|Δ|`` (2 %).
    rise_time_limits : (float, float), default (0.1, 0.9)
        Fractions of the step between which the rise time is measured.
    min_step : float, default 0
        Steps with ``|Δ| <= min_step`` are not steps: every metric is NaN
        except the initial and steady-state values.

    Returns
    -------
    StepInfo

    Notes
    -----
    With ``u = (y − y0)/Δ`` the normalised response: overshoot
    ``= 100·max(0, max u − 1)``, undershoot ``= 100·max(0, −min u)``, the peak
    is the sample of largest ``u``, the settling time is the time of the first
    sample after the last one with ``|u − 1| >= settling_threshold``. For
    ``y0 = 0`` these equal python-control's definitions.
    """
    t = np.asarray(time_s, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape or t.ndim != 1 or t.size == 0:
        raise ValueError(f"step_info: time_s and y must be 1-D of equal length, got {t.shape} and {y.shape}")
    y0 = float(y[0]) if initial_value is None else float(initial_value)
    y1 = float(y[-1]) if final_value is None else float(final_value)
    step = y1 - y0
    info = StepInfo(initial_value=y0, steady_state_value=y1)
    if not (math.isfinite(step) and abs(step) > min_step and step != 0.0):
        return info
    u = (y - y0) / step
    lo = np.flatnonzero(u >= rise_time_limits[0])
    hi = np.flatnonzero(u >= rise_time_limits[1])
    if lo.size and hi.size:
        info.rise_time_s = float(t[hi[0]] - t[lo[0]])
        after = y[hi[0] :]
        info.settling_min = float(min(after.min(), y1))
        info.settling_max = float(max(after.max(), y1))
    outside = np.flatnonzero(np.abs(u - 1.0) >= settling_threshold)
    settled = 0 if outside.size == 0 else outside[-1] + 1
    if settled < t.size:
        info.settling_time_s = float(t[settled] - t[0])
    info.overshoot_pct = float(100.0 * max(0.0, u.max() - 1.0))
    info.undershoot_pct = float(100.0 * max(0.0, -u.min()))
    k = int(np.argmax(u))
    info.peak = float(y[k])
    info.peak_time_s = float(t[k])
    return info
