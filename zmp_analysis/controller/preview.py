"""ZMP preview control of the roll: the lean starts before the turn does.

The roll equation (paper Eq. 2, linearised) is an inverted pendulum driven by a
disturbance moment ``d`` [N m]::

    J θ̈ = τ + hMg θ + d,        d = h M v ω  (lumped model; a push adds −h F)

and the lateral ZMP of the whole robot, from its kinematics, is::

    p = (J θ̈ − hMg θ − d_zmp) / (M g),      d_zmp = h M v ω + P_xz ω̇

``P_xz = ∫ x z dm`` [kg m²] (about the robot-frame origin between the front
contacts) is the yaw–roll coupling the lumped model leaves out: the COM sits
behind the front axle, so a yaw acceleration ω̇ accelerates it sideways
(−2.708 kg m² for the PR1, from its meshes). The controller plans the roll
acceleration so that p stays at 0, which needs ``d_zmp`` ahead of time: the
planned v(t), ω(t) of the scenario are that preview.

Controller (discrete, at ``rate_hz``, the posture input held between samples):

1. Disturbance observer: each period's disturbance is measured from the
   roll and roll rate at its two ends and the held τ,
   ``d_meas = J Δθ̇/T − τ − hMg θ̄`` (θ̄ the mean roll of the period), and
   low-passed, ``d̂ ← d̂ + ℓ (d_meas − d̂)``.
2. Preview LQR (Kajita et al., 2003, with a roll acceleration instead of the
   COM jerk): state ``x = [θ, θ̇, a₋]`` (a₋ the last roll-acceleration
   command), input ``Δa`` (its change), output the ZMP ``p`` at the middle of
   the period. It minimises ``Σ (p − r)²/σp² + Δa²/σa²`` with the reference
   ``r = d_zmp/(Mg)`` over the horizon ``N = preview_s·rate_hz`` and ``r``
   held at its last value beyond it (the closed-form tail keeps a steady
   state exact whatever N). The Riccati equation is solved by
   :func:`control.dlqr` (with the cross term the feedthrough of ``Δa`` to
   ``p`` gives). ``Δa = −K x + Σ f_j r_{k+j}``.
3. Computed torque: ``τ = J a − hMg θ_mid − d_next`` (θ_mid the predicted
   mid-period roll, d_next the disturbance expected over the period), so the
   roll accelerates as planned whatever the disturbance.

The plan is corrected by what the observer sees beyond it, ``Δ = d̂ − d̄_plan``
(d̄_plan: the planned plant disturbance through the observer's own filter, so
Δ carries no filter lag): ``r_j = (d_zmp,plan(t_j) + Δ)/(Mg)`` and
``d_next = d_plan(t_next) + Δ``. With ``preview_s = 0``
nothing of the plan is used: ``r = d̂/(Mg)`` for all time and ``d_next = d̂``, a causal controller
whose lateral acceleration is unknown (the paper's setting). In both cases a
constant disturbance ends with τ = 0 and the lean θ = −d/(hMg).

:func:`preview_design` analyses the feedback loop (the same for every horizon,
the preview being a feed-forward): the closed-loop poles, and the gain, phase
and modulus margins of the loop broken at the posture input.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from zmp_analysis.controller.parameters import PlantParameters

__all__ = [
    "PreviewParameters",
    "PreviewGains",
    "PreviewController",
    "PreviewDesign",
    "preview_gains",
    "preview_design",
    "yaw_coupling_kgm2",
    "controller_matrices",
]


def _positive(name: str, value, *, allow_zero=False) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or value < 0 or (value == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"preview parameter {name} must be a finite number {bound}, got {value!r}")
    return float(value)


@dataclass(frozen=True, kw_only=True)
class PreviewParameters:
    """Tuning of the preview controller.

    Parameters
    ----------
    preview_s : float
        Preview horizon [s] (default 1.5, about six times the pendulum's time
        constant √(J/hMg) = 0.25 s, beyond which a preview gain has decayed to
        a few per mille); 0 makes the controller causal (the plan unused).
    rate_hz : float
        Control rate [Hz] (default 200); the posture input is held between samples.
    zmp_scale_m : float
        σp, the ZMP error that costs as much as ``accel_step_scale_rad_s2`` [m].
    accel_step_scale_rad_s2 : float
        σa, the change of the roll-acceleration command per step of the same cost [rad/s²].
    observer_gain : float
        ℓ in (0, 1], the share of a period's disturbance measurement taken into
        the estimate (default 0.25: a time constant of about 4 periods, 17 ms at 200 Hz).
    yaw_coupling_kgm2 : float
        P_xz = ∫ x z dm about the robot-frame origin [kg m²], the yaw–roll
        coupling of the ZMP (0: the lumped model; :func:`yaw_coupling_kgm2`
        gives a robot's).
    """

    preview_s: float = 1.5
    rate_hz: float = 200.0
    zmp_scale_m: float = 1e-3
    accel_step_scale_rad_s2: float = 10.0
    observer_gain: float = 0.25
    yaw_coupling_kgm2: float = 0.0

    def __post_init__(self):
        _positive("preview_s", self.preview_s, allow_zero=True)
        _positive("rate_hz", self.rate_hz)
        _positive("zmp_scale_m", self.zmp_scale_m)
        _positive("accel_step_scale_rad_s2", self.accel_step_scale_rad_s2)
        ell = _positive("observer_gain", self.observer_gain)
        if ell > 1.0:
            raise ValueError(f"preview parameter observer_gain must be in (0, 1], got {self.observer_gain!r}")
        v = self.yaw_coupling_kgm2
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"preview parameter yaw_coupling_kgm2 must be a finite number, got {v!r}")

    @property
    def period_s(self) -> float:
        """Control period T = 1/rate_hz [s]."""
        return 1.0 / self.rate_hz

    @property
    def horizon_steps(self) -> int:
        """N, the preview horizon in control periods."""
        return int(round(self.preview_s * self.rate_hz))

    def as_metadata(self) -> dict[str, str]:
        """Parameters as ``name_unit -> repr`` strings for a log header."""
        return {
            "preview_s": repr(float(self.preview_s)),
            "preview_rate_hz": repr(float(self.rate_hz)),
            "preview_zmp_scale_m": repr(float(self.zmp_scale_m)),
            "preview_accel_step_scale_rad_s2": repr(float(self.accel_step_scale_rad_s2)),
            "preview_observer_gain": repr(float(self.observer_gain)),
            "preview_yaw_coupling_kgm2": repr(float(self.yaw_coupling_kgm2)),
        }


def yaw_coupling_kgm2(robot) -> float:
    """P_xz = ∫ x z dm of a robot about its frame origin [kg m²] (−I_xz of its inertia tensor there)."""
    inertia = robot.composite().inertia_about((0.0, 0.0, 0.0))
    return float(-inertia[0, 2])


@dataclass(frozen=True)
class PreviewGains:
    """The discrete model and the gains of :func:`preview_gains`.

    ``A``, ``B`` (3×3, 3×1): the model of ``[θ, θ̇, a₋]`` with input ``Δa``;
    ``C``, ``D`` (1×3, 1×1): the mid-period ZMP [m]; ``K`` (3,): the state
    feedback; ``f`` (N+1,): the preview gains on r_k … r_{k+N} [rad/s² per m],
    ``f[N]`` including the tail beyond the horizon; ``f_total`` = Σ f, the gain
    of a reference held constant; ``P``: the Riccati solution.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    K: np.ndarray
    f: np.ndarray
    f_total: float
    P: np.ndarray
    period_s: float


def preview_gains(params: PreviewParameters, plant: PlantParameters) -> PreviewGains:
    """Riccati solution, state feedback and preview gains of the controller.

    With ``H = R + DᵀQD + BᵀPB`` and ``A_c = A − BK``, the optimal input for a
    known reference is ``Δa_k = −K x_k + H⁻¹DᵀQ r_k + Σ_{j≥1} H⁻¹Bᵀ(A_cᵀ)^{j−1}(C − DK)ᵀQ r_{k+j}``;
    the terms beyond N, with r held at r_{k+N}, sum to ``H⁻¹Bᵀ(A_cᵀ)^N (I − A_cᵀ)⁻¹ (C − DK)ᵀQ``.
    """
    import control as ct

    T = params.period_s
    J, M, h, g = plant.roll_inertia_kgm2, plant.mass_kg, plant.com_height_m, plant.gravity_m_s2
    A = np.array([[1.0, T, 0.5 * T * T], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    B = np.array([[0.5 * T * T], [T], [1.0]])
    # ZMP at the middle of the period, θ̈ = a there: p = −h θ_mid + J a/(Mg)
    c_a = J / (M * g) - h * T * T / 8.0
    C = np.array([[-h, -h * T / 2.0, c_a]])
    D = np.array([[c_a]])
    Q = np.array([[1.0 / params.zmp_scale_m**2]])
    R = np.array([[1.0 / params.accel_step_scale_rad_s2**2]])
    K, P, _E = ct.dlqr(A, B, C.T @ Q @ C, R + D.T @ Q @ D, C.T @ Q @ D)
    K = np.asarray(K, dtype=float)
    P = np.asarray(P, dtype=float)
    H = float((R + D.T @ Q @ D + B.T @ P @ B)[0, 0])
    Ac = A - B @ K
    n = params.horizon_steps
    f = np.empty(n + 1)
    f[0] = float((D.T @ Q)[0, 0]) / H
    col = (C - D @ K).T @ Q  # (3, 1)
    for j in range(1, n + 1):
        f[j] = float((B.T @ col)[0, 0]) / H
        col = Ac.T @ col
    # after the loop col = (A_cᵀ)^N (C − DK)ᵀQ: the tail beyond the horizon, r held at r_{k+N}
    tail = float((B.T @ np.linalg.solve(np.eye(3) - Ac.T, col))[0, 0]) / H
    f[n] += tail
    return PreviewGains(A=A, B=B, C=C, D=D, K=K.ravel(), f=f, f_total=float(f.sum()), P=P, period_s=T)


class PreviewController:
    """One control step at a time: observer, preview LQR, computed torque.

    Parameters
    ----------
    params : PreviewParameters
    plant : PlantParameters
    gains : PreviewGains, optional
        Default: :func:`preview_gains` of ``params`` and ``plant``.

    The controller keeps its state (last roll, roll rate, τ, the disturbance
    estimate and the acceleration command) between calls of :meth:`step`.
    """

    def __init__(self, params: PreviewParameters, plant: PlantParameters, gains: PreviewGains | None = None):
        self.params = params
        self.plant = plant
        self.gains = gains or preview_gains(params, plant)
        self.T = params.period_s
        self.J = plant.roll_inertia_kgm2
        self.hmg = plant.gravity_moment_Nm
        self.mg = plant.mass_kg * plant.gravity_m_s2
        self.ell = params.observer_gain
        K = self.gains.K
        self.k0, self.k1, self.k2 = float(K[0]), float(K[1]), float(K[2])
        self.f = self.gains.f
        self.f_total = self.gains.f_total
        self.reset()

    def reset(self, d_hat_Nm: float = 0.0) -> None:
        """Start again at rest with a disturbance estimate ``d_hat_Nm`` [N m]."""
        self.d_hat = float(d_hat_Nm)
        self.d_plan_filtered = None  # the plan through the observer's filter
        self.a_prev = 0.0
        self.last = None  # (θ, θ̇, τ) of the previous step

    def step(self, roll_rad: float, roll_rate_rad_s: float, zmp_plan=None, d_prev_Nm: float = 0.0,
             d_next_Nm: float = 0.0, roll_ref_rad: float = 0.0, roll_rate_ref_rad_s: float = 0.0) -> float:
        """The posture input τ [N m] to hold over the next period.

        Parameters
        ----------
        roll_rad, roll_rate_rad_s : float
            Measured θ [rad] and θ̇ [rad/s] now.
        zmp_plan : (N+1,) array, optional
            Planned ``d_zmp`` [N m] at the middle of this and the next N periods
            (None: causal, the plan unknown).
        d_prev_Nm, d_next_Nm : float
            Planned plant disturbance ``d`` [N m] at the middle of the period
            just ended and of the coming one (unused when causal). The first
            goes through the observer's filter, so that the estimate minus the
            filtered plan is what the plan does not know, without the filter's lag.
        roll_ref_rad, roll_rate_ref_rad_s : float
            A small reference motion added to the state feedback (the paper's dither).
        """
        T, J, hmg, ell = self.T, self.J, self.hmg, self.ell
        th, om = roll_rad, roll_rate_rad_s
        if self.last is not None:
            th0, om0, tau0 = self.last
            d_meas = J * (om - om0) / T - tau0 - hmg * 0.5 * (th0 + th)
            self.d_hat += ell * (d_meas - self.d_hat)
        if zmp_plan is None:
            ff = self.f_total * self.d_hat / self.mg
            d_next = self.d_hat
        else:
            if self.d_plan_filtered is None:
                self.d_plan_filtered = self.d_hat
            else:
                self.d_plan_filtered += ell * (d_prev_Nm - self.d_plan_filtered)
            unplanned = self.d_hat - self.d_plan_filtered
            ff = (float(np.dot(self.f, zmp_plan)) + self.f_total * unplanned) / self.mg
            d_next = d_next_Nm + unplanned
        e_th, e_om = th - roll_ref_rad, om - roll_rate_ref_rad_s
        a = self.a_prev - (self.k0 * e_th + self.k1 * e_om + self.k2 * self.a_prev) + ff
        tau = J * a - hmg * (th + 0.5 * T * om + 0.125 * T * T * a) - d_next
        self.a_prev = a
        self.last = (th, om, tau)
        return tau


# ---------------------------------------------------------------------------
# the loop without preview


@dataclass
class PreviewDesign:
    """Feedback analysis of the preview controller (the preview is a feed-forward and does not enter).

    Attributes
    ----------
    params : PreviewParameters
    plant : PlantParameters
    gains : PreviewGains
    closed_loop_poles_z : complex array, the closed loop's eigenvalues (plant held over T, controller)
    closed_loop_poles_rad_s : the same as ln(z)/T [rad/s]
    controller_poles_z : complex array, the controller's own eigenvalues (from θ, θ̇ to τ)
    gain_margin : (lower, upper) multipliers k on the controller at which the loop becomes unstable
        (None: none found within 1e-3 … 1e3)
    phase_margin_deg, phase_crossover_rad_s : smallest |phase margin| of the loop and where [deg], [rad/s]
    modulus_margin : min over the unit circle of |1 + L|
    stable : bool
    """

    params: PreviewParameters
    plant: PlantParameters
    gains: PreviewGains
    closed_loop_poles_z: np.ndarray
    closed_loop_poles_rad_s: np.ndarray
    controller_poles_z: np.ndarray
    gain_margin: tuple
    phase_margin_deg: float
    phase_crossover_rad_s: float
    modulus_margin: float
    stable: bool = field(default=False)

    def to_dict(self) -> dict:
        """JSON-ready numbers."""

        def cl(values):
            return [[float(np.real(v)), float(np.imag(v))] for v in values]

        return {
            "params": {k: float(v) for k, v in self.params.__dict__.items()},
            "state_feedback_K": [float(v) for v in self.gains.K],
            "preview_gain_sum": self.gains.f_total,
            "closed_loop_poles_rad_s": cl(self.closed_loop_poles_rad_s),
            "controller_poles_z": cl(self.controller_poles_z),
            "gain_margin": [None if v is None else float(v) for v in self.gain_margin],
            "phase_margin_deg": self.phase_margin_deg,
            "phase_crossover_rad_s": self.phase_crossover_rad_s,
            "modulus_margin": self.modulus_margin,
            "stable": self.stable,
        }


def _plant_zoh(plant: PlantParameters, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation of ``[θ, θ̇]`` with τ held over T: (Φ 2×2, Γ 2×1)."""
    from scipy.linalg import expm

    lam2 = plant.gravity_moment_Nm / plant.roll_inertia_kgm2
    big = np.zeros((3, 3))
    big[0, 1] = 1.0
    big[1, 0] = lam2
    big[1, 2] = 1.0 / plant.roll_inertia_kgm2
    e = expm(big * T)
    return e[:2, :2], e[:2, 2:3]


def controller_matrices(ctrl: PreviewController) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The controller as a discrete linear system from ``[θ, θ̇]`` to τ (causal feedback part).

    State ``[θ₋, θ̇₋, τ₋, d̂₋, a₋]`` (the previous step's values); returns
    ``(Ak, Bk, Ck, Dk)`` with ``z_{k+1} = Ak z_k + Bk y_k``, ``τ_k = Ck z_k + Dk y_k``,
    obtained by evaluating :meth:`PreviewController.step` on unit vectors (it is linear).
    """
    def run(z, y):
        c = PreviewController(ctrl.params, ctrl.plant, ctrl.gains)
        c.last = (z[0], z[1], z[2])
        c.d_hat = z[3]
        c.a_prev = z[4]
        tau = c.step(y[0], y[1])
        return np.array([c.last[0], c.last[1], c.last[2], c.d_hat, c.a_prev]), tau

    n = 5
    Ak, Bk = np.zeros((n, n)), np.zeros((n, 2))
    Ck, Dk = np.zeros((1, n)), np.zeros((1, 2))
    for i in range(n):
        z = np.zeros(n)
        z[i] = 1.0
        zn, tau = run(z, np.zeros(2))
        Ak[:, i], Ck[0, i] = zn, tau
    for i in range(2):
        y = np.zeros(2)
        y[i] = 1.0
        zn, tau = run(np.zeros(n), y)
        Bk[:, i], Dk[0, i] = zn, tau
    return Ak, Bk, Ck, Dk


def _closed_loop_matrix(Phi, Gam, Ak, Bk, Ck, Dk, k=1.0) -> np.ndarray:
    """State matrix of plant and controller (its output scaled by k) in feedback."""
    # x_{k+1} = Φx + Γτ, τ = k(Ck z + Dk x); z_{k+1} = Ak z + Bk x
    top = np.hstack([Phi + k * Gam @ Dk, k * Gam @ Ck])
    bot = np.hstack([Bk, Ak])
    return np.vstack([top, bot])


def preview_design(params: PreviewParameters | None = None, plant: PlantParameters | None = None) -> PreviewDesign:
    """Closed-loop poles and margins of the preview controller's feedback loop.

    The loop is broken at the posture input: ``L(z) = −K(z) P(z)`` with ``P`` the
    linear plant held over T and ``K`` the controller from ``[θ, θ̇]`` to τ. The
    gain margins are the multipliers k on the controller output at which a
    closed-loop eigenvalue reaches the unit circle (scanned on a log grid and
    bisected), the phase margin the smallest |180° + arg L| where |L| = 1 on the
    unit circle, the modulus margin min |1 + L| there.
    """
    params = params or PreviewParameters()
    plant = plant or PlantParameters()
    ctrl = PreviewController(params, plant)
    T = params.period_s
    Phi, Gam = _plant_zoh(plant, T)
    Ak, Bk, Ck, Dk = controller_matrices(ctrl)
    acl = _closed_loop_matrix(Phi, Gam, Ak, Bk, Ck, Dk)
    poles = np.linalg.eigvals(acl)
    stable = bool(np.max(np.abs(poles)) < 1.0)

    def rho(k):
        return float(np.max(np.abs(np.linalg.eigvals(_closed_loop_matrix(Phi, Gam, Ak, Bk, Ck, Dk, k)))))

    def edge(k_in, k_out):
        for _ in range(60):
            mid = math.sqrt(k_in * k_out)
            if rho(mid) < 1.0:
                k_in = mid
            else:
                k_out = mid
        return k_in

    lower = upper = None
    if stable:
        grid = np.geomspace(1.0, 1e-3, 61)
        for a, b in zip(grid[:-1], grid[1:]):
            if rho(b) >= 1.0:
                lower = edge(a, b)
                break
        grid = np.geomspace(1.0, 1e3, 61)
        for a, b in zip(grid[:-1], grid[1:]):
            if rho(b) >= 1.0:
                upper = edge(a, b)
                break

    # the loop transfer at the plant input on the unit circle
    w = np.geomspace(1e-2, math.pi / T * 0.999, 4000)
    zs = np.exp(1j * w * T)
    L = np.empty(len(w), dtype=complex)
    eye2, eye5 = np.eye(2), np.eye(Ak.shape[0])
    for i, z in enumerate(zs):
        p = np.linalg.solve(z * eye2 - Phi, Gam)  # (2,1): [θ, θ̇] per τ
        kz = Ck @ np.linalg.solve(z * eye5 - Ak, Bk) + Dk  # (1,2): τ per [θ, θ̇]
        L[i] = -(kz @ p)[0, 0]
    mod = float(np.min(np.abs(1.0 + L)))
    mag = np.abs(L)
    cross = np.nonzero(np.diff(np.sign(mag - 1.0)))[0]
    pm, wpm = math.inf, math.nan
    for i in cross:
        ph = math.degrees(np.angle(-L[i]))  # 0 deg when L = −1
        if abs(ph) < abs(pm):
            pm, wpm = abs(ph), float(w[i])
    return PreviewDesign(
        params=params, plant=plant, gains=ctrl.gains,
        closed_loop_poles_z=poles, closed_loop_poles_rad_s=np.log(poles.astype(complex)) / T,
        controller_poles_z=np.linalg.eigvals(Ak),
        gain_margin=(lower, upper), phase_margin_deg=float(pm), phase_crossover_rad_s=wpm,
        modulus_margin=mod, stable=stable,
    )
