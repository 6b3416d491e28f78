"""The closed loop with the preview controller: a sampled controller on the continuous plant.

The controller (:class:`~zmp_analysis.controller.preview.PreviewController`)
runs at its own rate; between two of its samples the posture input is held
and the plant is integrated by the same RK4 and stick–slip state machine as
the other controllers (:func:`zmp_analysis.controller.closed_loop.integrate`),
with the held τ as a constant state of the loop. The friction compensation of
Eq. 10, a function of the measured roll rate, stays continuous as for the
other controllers; the dither (Eq. 9) is a reference motion of the state
feedback.
"""

from __future__ import annotations

import math

import numpy as np

from zmp_analysis.controller.closed_loop import ClosedLoop, integrate
from zmp_analysis.controller.preview import PreviewController, PreviewParameters
from zmp_analysis.errors import SimulationError

__all__ = ["HELD_GAINS", "plan_disturbances", "run_preview_loop"]

HELD_GAINS = (0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
"""Gains of :class:`~zmp_analysis.controller.closed_loop.ClosedLoop` that make its state the held τ:
ẋ = 0 and τ = x (plus the Eq. 10 compensation when switched on)."""

_DIFF_S = 1e-4  # central difference of the planned yaw rate: error ~ δ²·ω⃛/6, below 1e-8 rad/s² here


def plan_disturbances(plan_fn, plant, yaw_coupling_kgm2: float, times_s: np.ndarray):
    """The planned disturbances at ``times_s``: the plant's ``h M v ω`` and the ZMP's ``h M v ω + P_xz ω̇`` [N m].

    ``plan_fn(t) -> (v, ω)`` gives the planned speed [m/s] and yaw rate [rad/s].
    """
    t = np.asarray(times_s, dtype=float)
    hm = plant.com_height_m * plant.mass_kg
    v, w = plan_fn(t)
    _, w_hi = plan_fn(t + _DIFF_S)
    _, w_lo = plan_fn(t - _DIFF_S)
    w_dot = (w_hi - w_lo) / (2.0 * _DIFF_S)
    d_plant = hm * v * w
    return d_plant, d_plant + yaw_coupling_kgm2 * w_dot


def run_preview_loop(params: PreviewParameters, plant, model: ClosedLoop, inputs, t_grid_fn, plan_fn, refs,
                     n_log_intervals: int, n_sub: int, h: float, log_period_s: float, y0, fall_limit: float):
    """Integrate the plant under the sampled preview controller.

    Parameters
    ----------
    params : PreviewParameters
    plant : PlantParameters
    model : ClosedLoop
        Built with :data:`HELD_GAINS` (its state is the held τ).
    inputs : (Q, R, TR) lists on the half-step grid of the whole run (see :func:`integrate`).
    t_grid_fn : callable, the same inputs at arbitrary absolute times.
    plan_fn : callable, ``plan_fn(t) -> (v, ω)``: the planned speed and yaw rate (the preview source).
    refs : callable, ``refs(t) -> (θ̇_ref, θ_ref)``: the dither's reference motion (zeros without dither).
    n_log_intervals, n_sub, h, log_period_s : the log grid and the integration step (see simulate_core).
    y0 : (θ, θ̇) initial state.
    fall_limit : float [rad].

    Returns
    -------
    θ, θ̇, τ_held, stuck, friction sign, d̂ : (n_log_intervals + 1,) arrays on the log grid
    events : int
    """
    T = params.period_s
    ratio = T / log_period_s
    m = int(round(ratio))
    if m < 1 or abs(ratio - m) > 1e-9 * max(1.0, ratio):
        raise ValueError(
            f"simulation option preview_rate_hz {params.rate_hz!r} must divide the log rate "
            f"{1.0 / log_period_s!r} Hz into an integer number of samples per control period"
        )
    ctrl = PreviewController(params, plant)
    n_prev = params.horizon_steps
    causal = n_prev == 0
    n_ctrl = -(-n_log_intervals // m)  # control periods, the last one possibly short
    t_ctrl = np.arange(n_ctrl) * T
    if not causal:
        mid = (np.arange(n_ctrl + n_prev + 1) + 0.5) * T
        _, zmp_plan = plan_disturbances(plan_fn, plant, params.yaw_coupling_kgm2, mid)
        d_plant, _ = plan_disturbances(plan_fn, plant, params.yaw_coupling_kgm2,
                                       np.arange(-1, n_ctrl + 1) * T + 0.5 * T)  # mid-periods from -1
    rate_ref, angle_ref = refs(t_ctrl)

    n = n_log_intervals + 1
    out = {k: np.empty(n) for k in ("th", "om", "x", "sign", "d_hat")}
    stuck_out = np.zeros(n, dtype=bool)
    Q, R, TR = inputs
    th, om = float(y0[0]), float(y0[1])
    events = 0
    k_log = 0
    for k in range(n_ctrl):
        tau = ctrl.step(
            th, om,
            zmp_plan=None if causal else zmp_plan[k:k + n_prev + 1],
            d_prev_Nm=0.0 if causal else float(d_plant[k]),
            d_next_Nm=0.0 if causal else float(d_plant[k + 1]),
            roll_ref_rad=float(angle_ref[k]), roll_rate_ref_rad_s=float(rate_ref[k]),
        )
        n_log = min(m, n_log_intervals - k_log)
        i0 = k_log * n_sub
        n_steps = n_log * n_sub
        t0 = k_log * log_period_s
        seg = (Q[2 * i0:2 * (i0 + n_steps) + 1], R[2 * i0:2 * (i0 + n_steps) + 1],
               TR[2 * i0:2 * (i0 + n_steps) + 1])
        try:
            s_th, s_om, s_x, s_stuck, s_sign, n_ev = integrate(
                model, seg, lambda tt, t0=t0: t_grid_fn(np.asarray(tt) + t0), n_steps, n_sub, h,
                (th, om, tau), fall_limit,
            )
        except SimulationError as exc:
            raise SimulationError(f"{exc} (within the control period from t = {t0:.4f} s)") from None
        if k == 0:
            out["th"][0], out["om"][0], out["x"][0] = s_th[0], s_om[0], s_x[0]
            stuck_out[0], out["sign"][0], out["d_hat"][0] = s_stuck[0], s_sign[0], ctrl.d_hat
        sl = slice(k_log + 1, k_log + 1 + n_log)
        out["th"][sl], out["om"][sl], out["x"][sl] = s_th[1:], s_om[1:], s_x[1:]
        stuck_out[sl], out["sign"][sl] = s_stuck[1:], s_sign[1:]
        out["d_hat"][sl] = ctrl.d_hat
        # the τ logged at a sample is the one held from it on: the next period's, set below
        events += n_ev
        th, om = float(s_th[-1]), float(s_om[-1])
        k_log += n_log
    # the held τ in force from each sample on (the last sample keeps the last period's)
    x = out["x"]
    for k in range(1, n_ctrl):
        x[k * m] = x[k * m + 1] if k * m + 1 < n else x[k * m]
    if not all(math.isfinite(v) for v in (th, om)):
        raise SimulationError("simulation diverged (roll is not finite)")
    return out["th"], out["om"], x, stuck_out, out["sign"], out["d_hat"], events
