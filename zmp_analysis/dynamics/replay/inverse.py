"""Inverse dynamics through the exudyn model, sample by sample: :func:`inverse_dynamics`.

The prescribed motion leaves the model no free degree of freedom: the strokes,
the spin rates and the contacts fix every body's position, velocity and
acceleration at every sample (:mod:`~zmp_analysis.dynamics.replay.states`).
exudyn's equations of motion, ``M(q) q̈ − f(q, q̇) + Cᵀ λ = 0``, then hold at
each sample on their own, and the constraint forces follow without time
integration from

    ``Cᵀ λ = f(q, q̇) − M(q) q̈``,

with M (mass matrix), f (ODE2 right-hand side: gravity, gyroscopic and
other quadratic-velocity terms) and ``Cᵀ`` (the ODE2-rows × AE-columns block
of the system Jacobian: ∂g/∂q of a position-level constraint, ∂g/∂q̇ of a
velocity-level one such as the rolling discs and the spin drives) evaluated
by exudyn for the model :class:`~zmp_analysis.dynamics.replay.builder.ModelBuilder`
makes. The free axes of the joints (a rolling disc's unconstrained axes, the
rear joint's x and y) have zero columns and λ = 0; the other 35 columns
make a square, regular system. The λ map to the joints' outputs as exudyn
defines them (rolling disc ``ForceLocal = −λ``, spherical joint and
coordinate connector ``Force = λ``, prismatic joint ``ForceLocal = (0, λ0,
λ1)``), and from there to the robot frame as the time-integrated replay's
sensors do (:mod:`~zmp_analysis.dynamics.replay.results`).

Frozen pose. On the flat level floor the forces in the robot frame do not
depend on where the robot stands or which way it heads, and with
axisymmetric wheels (centre of mass on the axle, inertia the same about every
diameter) not on the wheel angles either: every sample can be put at the
world origin, heading along x, wheel angles 0, keeping its velocities and
accelerations. Then M and C depend on the roll alone (the strokes are the
antisymmetric pair ``±(b/2) tan θ``), and so does the operator
``q̈, f ↦ λ``: exudyn evaluates M and C at the Chebyshev nodes of the log's
roll range, and the operator is interpolated in θ (its entries are analytic
in θ, so the interpolant converges geometrically; the degree grows until the
last coefficients are at round-off, and the result is checked against the
exact per-sample solve at the extreme and middle rolls). Per sample exudyn
evaluates only f. :func:`frozen_pose_check` decides whether a robot and a
trajectory allow it; otherwise every sample is solved in its true pose with
M, f and C evaluated there.
"""

from __future__ import annotations

import math
import time
from types import SimpleNamespace
from typing import Callable

import numpy as np
import pandas as pd

import exudyn as exu

from zmp_analysis.dynamics.replay.builder import ModelBuilder, RobotGeometry
from zmp_analysis.dynamics.replay.drive import BodyStart, check_trajectory
from zmp_analysis.dynamics.replay.results import forces_from_sensors
from zmp_analysis.dynamics.replay.settings import ReplaySettings
from zmp_analysis.dynamics.replay.states import body_states, node_coordinates, wheel_contact_points
from zmp_analysis.errors import SolverError
from zmp_analysis.model import BODIES, GRAVITY_M_S2

__all__ = ["FROZEN_POSE_TOLERANCE_N", "POSES", "InverseModel", "frozen_pose_check", "inverse_dynamics"]

SIDES = ("left", "right")

#: Values of :func:`inverse_dynamics`' ``pose``.
POSES = ("auto", "true")

#: Largest force [N] a wheel's unbalance may put at the wrong phase for the
#: frozen pose to be used: the frozen pose keeps a wheel at angle 0, so a
#: centre of mass off the axle or an inertia that differs between diameters
#: would act at a fixed phase instead of turning with the wheel. The limit is
#: the agreement asked of the normal forces' sum against Newton–Euler.
FROZEN_POSE_TOLERANCE_N = 1e-6

#: Samples per block of the per-sample (true-pose) solve: bounds the stacked
#: (block, 35, 35) matrices.
_BLOCK = 512

#: Chebyshev degrees tried for the frozen-pose operator, in turn.
_DEGREES = (12, 16, 24, 32, 48, 64)

#: Largest last coefficient of the interpolant relative to its largest one
#: for it to count as converged (double round-off is ~1e-16 per entry).
_CHEBYSHEV_TAIL = 1e-14

#: Largest difference [N] between the interpolated and the exact per-sample
#: multipliers at the checked samples before the interpolant is rejected.
_CHECK_TOLERANCE_N = 1e-9


def _unbalance(robot, traj) -> list[tuple[str, float, float, float]]:
    """Each wheel's (name, COM distance from the axle [m], inertia asymmetry [kg m^2], misplaced force bound [N])."""
    out = []
    b = float(robot.track_m)
    for side in SIDES:
        body = f"wheel_{side}"
        mp = robot.body_mass(body)
        hub = np.asarray(robot.wheel_hub_m(side), float)
        off = np.asarray(mp.com_m, float) - hub
        e_perp = math.hypot(float(off[0]), float(off[2]))  # the axle is the y axis
        inertia = np.asarray(mp.inertia_about(hub), float)
        # Invariant under rotations about y: Ixx = Izz and no product of inertia.
        asym = max(abs(inertia[0, 0] - inertia[2, 2]), abs(inertia[0, 2]), abs(inertia[0, 1]), abs(inertia[1, 2]))
        spin = np.asarray(getattr(traj, f"wheel_{side}_rad_s"), float)
        spin_acc = np.asarray(getattr(traj, f"wheel_{side}_rad_s2"), float)
        body_rate = np.hypot(np.asarray(traj.roll_rate_rad_s, float), np.asarray(traj.yaw_rate_rad_s, float))
        # Unbalance force m e (φ'² + |φ''|) and the torque of the asymmetry
        # ΔI (φ'² + |φ''| + |φ'| |w|) over the half track; misplaced in phase,
        # either errs by at most twice its size.
        force = 2.0 * float(mp.mass_kg) * e_perp * float(np.max(spin**2 + np.abs(spin_acc)))
        torque = 2.0 * asym * float(np.max(spin**2 + np.abs(spin_acc) + np.abs(spin) * body_rate))
        out.append((body, e_perp, asym, force + torque / (0.5 * b)))
    return out


def frozen_pose_check(robot, traj) -> tuple[bool, str]:
    """Whether ``robot`` driven by ``traj`` allows the frozen pose, and why (one sentence).

    The floor is flat and level in the model, so position and heading never
    matter; the wheel angles do not matter if the wheels are axisymmetric
    about their axles, to the extent the trajectory's spin rates would show:
    the force a wheel's unbalance would put at a wrong phase must stay below
    :data:`FROZEN_POSE_TOLERANCE_N`. The strokes must be the antisymmetric
    pair of the roll, ``s_L = −s_R = (b/2) tan θ`` (what
    :func:`~zmp_analysis.dynamics.kinematics.prescribe` gives), so that M and
    C depend on the roll alone.
    """
    for body, e_perp, asym, bound in _unbalance(robot, traj):
        if not bound <= FROZEN_POSE_TOLERANCE_N:
            return False, (
                f"{body} is not axisymmetric enough for the frozen pose (centre of mass {e_perp:.3g} m off the axle, "
                f"inertia asymmetry {asym:.3g} kg m^2: up to {bound:.3g} N at the wrong phase, limit "
                f"{FROZEN_POSE_TOLERANCE_N:g} N); solved in the true pose"
            )
    s_l, s_r = np.asarray(traj.actuator_left_m, float), np.asarray(traj.actuator_right_m, float)
    half_b_tan = 0.5 * float(robot.track_m) * np.tan(np.asarray(traj.roll_rad, float))
    mismatch = float(max(np.max(np.abs(s_l + s_r)), np.max(np.abs(s_l - half_b_tan))))
    if not mismatch <= 1e-12:
        return False, (
            f"the strokes are not the antisymmetric pair (b/2) tan(roll) (off by {mismatch:.3g} m); "
            "solved in the true pose"
        )
    return True, "frozen pose: flat floor, wheels axisymmetric, strokes antisymmetric"


class InverseModel:
    """The exudyn model of the robot with its solver data, evaluated at given states.

    The bodies start in the nominal stance (θ = 0, at rest) so that each
    node's reference coordinates are its body's reference point and the
    identity rotation; :func:`~zmp_analysis.dynamics.replay.states.node_coordinates`
    gives the coordinates of any state relative to them. No drive offset is
    set: the Jacobians do not depend on them.

    Attributes
    ----------
    n_ode2 : int
        Number of ODE2 coordinates (7 per body).
    builder : ModelBuilder
        The builder, with the exudyn indices of the bodies, joints, drives and contacts.
    active : (n_ode2,) int
        AE indices of the constrained axes, the columns of the square system.
    free : (k,) int
        AE indices of the free axes (λ = 0).
    outputs : dict of str to list of int
        AE indices of each joint's multipliers, by the names of
        :mod:`~zmp_analysis.dynamics.replay.results`' sensors.
    """

    def __init__(self, robot, gravity_m_s2: float = GRAVITY_M_S2):
        self.geo = RobotGeometry.of(robot)
        self.reference_m = self.geo.reference_points()
        self.system_container = exu.SystemContainer()
        mbs = self.mbs = self.system_container.AddSystem()
        builder = ModelBuilder(mbs)
        for name in BODIES:
            ref = self.reference_m[name]
            start = BodyStart(ref, np.eye(3), ref, np.zeros(3), np.zeros(3))
            builder.add_body(name, self.geo.mass[name], start, (), gravity_m_s2)
        for side in SIDES:
            builder.add_screw(side, self.geo.screw_points_m[side], 0.0)
            builder.add_wheel(side, self.geo.hubs_m[side], 0.0, self.geo.wheel_radius_m)
        builder.add_axle_lateral(0.5 * (self.geo.hubs_m["left"] + self.geo.hubs_m["right"]), self.geo.wheel_radius_m)
        builder.add_rear(np.array([self.geo.rear_contact_x_m, 0.0, 0.0]))
        mbs.Assemble()
        self.builder = builder
        sd = mbs.systemData
        self.n_ode2 = int(sd.ODE2Size())
        n_ae = int(sd.AEsize())
        # Each body's node: its 7 columns in exudyn's ODE2 order.
        self._columns = [list(sd.GetNodeLTGODE2(int(mbs.GetObject(builder.bodies[name])["nodeNumber"])))
                         for name in BODIES]
        free = []
        for obj in builder.contacts.values():
            axes = mbs.GetObjectParameter(obj, "constrainedAxes")
            free.extend(i for i, on in zip(sd.GetObjectLTGAE(obj), axes) if not on)
        self.active = np.asarray([i for i in range(n_ae) if i not in set(free)], int)
        if self.active.size != self.n_ode2:
            raise SolverError(f"exudyn inverse dynamics: {self.active.size} constraints for {self.n_ode2} coordinates")
        self.free = np.asarray(free, int)
        ae = sd.GetObjectLTGAE
        self.outputs = {
            "force_left": list(ae(builder.contacts["left"])),
            "force_right": list(ae(builder.contacts["right"])),
            "force_axle": list(ae(builder.contacts["axle"])),
            "force_rear": list(ae(builder.contacts["rear"])),
            "stroke_left": list(ae(builder.drives["stroke_left"])),
            "stroke_right": list(ae(builder.drives["stroke_right"])),
            "screw_left": list(ae(builder.joints["left"]))[:2],
            "screw_right": list(ae(builder.joints["right"]))[:2],
        }
        self.solver = exu.MainSolverImplicitSecondOrder()
        self.solver.InitializeSolver(mbs, ReplaySettings().simulation_settings(1, 1e-3))
        self._current = exu.ConfigurationType.Current

    def coordinates(self, traj, frozen: bool):
        """Every body's states and the (n, n_ode2) coordinates, velocities, accelerations (exudyn's order) of ``traj``."""
        states = body_states(traj, self.reference_m, self.geo.hubs_m, frozen=frozen)
        q, q_t, q_tt = node_coordinates(states, BODIES, self.reference_m, self._columns)
        return states, q, q_t, q_tt

    def set_state(self, q, q_t) -> None:
        """Write one sample's coordinates and velocities (exudyn's ODE2 order) into the current configuration."""
        sd = self.mbs.systemData
        sd.SetODE2Coordinates(q, self._current)
        sd.SetODE2Coordinates_t(q_t, self._current)

    def mass_rhs_jacobian(self, q, q_t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """M, f and the active columns of the ODE2 × AE Jacobian block (Cᵀ) at one state.

        Raises
        ------
        SolverError
            If a free axis has a non-zero Jacobian column (the layout is not the one assumed).
        """
        solver, mbs, n = self.solver, self.mbs, self.n_ode2
        self.set_state(q, q_t)
        solver.ComputeMassMatrix(mbs)
        mass = solver.GetSystemMassMatrix()
        solver.ComputeODE2RHS(mbs)
        rhs = solver.GetSystemResidual()[:n]
        # ComputeJacobianAE adds into the stored Jacobian: clear it first.
        solver.ComputeJacobianODE2RHS(mbs, 0.0, 0.0, 0.0)
        solver.ComputeJacobianAE(mbs, 1.0, 0.0, 1.0, False)
        block = solver.GetSystemJacobian()[:n, n:]
        if self.free.size and np.any(block[:, self.free]):
            raise SolverError("exudyn inverse dynamics: a free joint axis has a non-zero Jacobian column")
        return mass, rhs, block[:, self.active]

    def rhs_rows(self, q_rows, q_t_rows, progress=None) -> np.ndarray:
        """f at every sample, (n, n_ode2); the only per-sample exudyn evaluation of the frozen pose."""
        solver, mbs, n2 = self.solver, self.mbs, self.n_ode2
        sd = self.mbs.systemData
        set_q, set_q_t, cur = sd.SetODE2Coordinates, sd.SetODE2Coordinates_t, self._current
        compute, residual = solver.ComputeODE2RHS, solver.GetSystemResidual
        out = np.empty((len(q_rows), n2))
        for k, (q, q_t) in enumerate(zip(q_rows, q_t_rows)):
            set_q(q, cur)
            set_q_t(q_t, cur)
            compute(mbs)
            out[k] = residual()[:n2]
            if progress is not None and k % 2000 == 0:
                progress(k / len(q_rows))
        return out

    def multipliers(self, lam_active: np.ndarray) -> np.ndarray:
        """(n, n_ae) multipliers with zeros on the free axes."""
        out = np.zeros((lam_active.shape[0], self.active.size + self.free.size))
        out[:, self.active] = lam_active
        return out

    def solve_exact(self, q_sys, q_t_sys, q_tt_sys, progress=None) -> np.ndarray:
        """All multipliers (n, n_ae) at every sample, M, f and C evaluated at each (rows in exudyn's ODE2 order).

        Raises
        ------
        SolverError
            A singular constraint Jacobian (the message names the samples).
        """
        n = q_sys.shape[0]
        lam = np.empty((n, self.n_ode2))
        for a in range(0, n, _BLOCK):
            b = min(n, a + _BLOCK)
            mats = np.empty((b - a, self.n_ode2, self.n_ode2))
            rhs = np.empty((b - a, self.n_ode2))
            for k in range(a, b):
                mass, f, c_t = self.mass_rhs_jacobian(q_sys[k], q_t_sys[k])
                mats[k - a] = c_t
                rhs[k - a] = f - mass @ q_tt_sys[k]
            try:
                lam[a:b] = np.linalg.solve(mats, rhs[:, :, None])[:, :, 0]
            except np.linalg.LinAlgError as exc:
                raise SolverError(
                    f"exudyn inverse dynamics: singular constraint Jacobian in samples {a}..{b - 1} ({exc})"
                ) from None
            if progress is not None:
                progress(b / n)
        return self.multipliers(lam)

    def sensor_data(self, lam: np.ndarray, states: dict) -> dict:
        """The stored-sensor data :func:`forces_from_sensors` reads, from the multipliers and the states.

        Each entry as a sensor of the time-integrated replay stores it (a
        zero time column first): the joints' outputs as exudyn defines them
        from λ, the contact points and the upper body's rotation from the states.
        """
        n = lam.shape[0]
        col = np.zeros((n, 1))
        o = self.outputs
        data = {
            # Rolling disc ForceLocal = −λ; spherical joint Force = λ; connector Force = λ;
            # prismatic joint ForceLocal = (0, λ0, λ1).
            "force_left": np.hstack([col, -lam[:, o["force_left"]]]),
            "force_right": np.hstack([col, -lam[:, o["force_right"]]]),
            "force_axle": np.hstack([col, -lam[:, o["force_axle"]]]),
            "force_rear": np.hstack([col, lam[:, o["force_rear"]]]),
            "stroke_left": np.hstack([col, lam[:, o["stroke_left"]]]),
            "stroke_right": np.hstack([col, lam[:, o["stroke_right"]]]),
            "screw_left": np.hstack([col, col, lam[:, o["screw_left"]]]),
            "screw_right": np.hstack([col, col, lam[:, o["screw_right"]]]),
        }
        upper = states["upper"]
        data["upper_rotation"] = np.hstack([col, upper.R.reshape(n, 9)])
        rear_local = np.array([self.geo.rear_contact_x_m, 0.0, 0.0]) - self.reference_m["upper"]
        data["contact_rear"] = np.hstack([col, upper.p_m + np.einsum("nij,j->ni", upper.R, rear_local)])
        for side, p in wheel_contact_points(states, self.geo.wheel_radius_m).items():
            data[f"contact_{side}"] = np.hstack([col, p])
        return data


class _Pose(SimpleNamespace):
    """A trajectory-like set of fields (what :func:`body_states` reads)."""

    def __len__(self) -> int:
        return int(np.asarray(self.roll_rad).size)


def _pose_of_roll(theta: np.ndarray, track_m: float) -> _Pose:
    """A motionless trajectory at the rolls ``theta`` (frozen pose; the strokes ``±(b/2) tan θ``)."""
    zero = np.zeros_like(theta)
    stroke = 0.5 * track_m * np.tan(theta)
    fields = dict(roll_rad=theta, actuator_left_m=stroke, actuator_right_m=-stroke)
    for name in ("roll_rate_rad_s", "roll_acc_rad_s2", "yaw_rad", "yaw_rate_rad_s", "yaw_acc_rad_s2", "x_m", "y_m",
                 "v_m_s", "accel_m_s2", "v_lateral_m_s", "v_lateral_rate_m_s2", "actuator_left_m_s",
                 "actuator_right_m_s", "actuator_left_m_s2", "actuator_right_m_s2", "wheel_left_rad",
                 "wheel_right_rad", "wheel_left_rad_s", "wheel_right_rad_s", "wheel_left_rad_s2", "wheel_right_rad_s2"):
        fields[name] = zero
    return _Pose(**fields)


def _chebyshev_basis(x: np.ndarray, degree: int) -> np.ndarray:
    """(n, degree) Chebyshev polynomials T_0..T_{degree-1} at x in [-1, 1]."""
    t = np.empty((x.size, degree))
    t[:, 0] = 1.0
    if degree > 1:
        t[:, 1] = x
    for j in range(2, degree):
        t[:, j] = 2.0 * x * t[:, j - 1] - t[:, j - 2]
    return t


class _RollOperator:
    """The frozen-pose operator ``[f, q̈] ↦ λ_out`` interpolated in θ over [lo, hi] (Chebyshev)."""

    def __init__(self, model: InverseModel, rows: np.ndarray, lo: float, hi: float):
        self.lo, self.hi = lo, hi
        self.coefficients = None
        self.degree = 0
        self.tail = math.inf
        for degree in _DEGREES:
            nodes = np.cos(np.pi * (np.arange(degree) + 0.5) / degree)
            theta = 0.5 * (hi + lo) + 0.5 * (hi - lo) * nodes
            values = self._operator(model, rows, theta)  # (degree, m, 2 n_ode2)
            basis = _chebyshev_basis(nodes, degree)  # basis[k, j] = T_j(x_k)
            coeff = (2.0 / degree) * np.einsum("kj,kab->jab", basis, values)
            coeff[0] *= 0.5
            scale = float(np.max(np.abs(coeff[0]))) or 1.0
            tail = float(max(np.max(np.abs(coeff[-1])), np.max(np.abs(coeff[-2])))) / scale
            self.coefficients, self.degree, self.tail = coeff, degree, tail
            if tail <= _CHEBYSHEV_TAIL:
                break

    @staticmethod
    def _operator(model: InverseModel, rows: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """``[inv(Cᵀ)[rows], −inv(Cᵀ)[rows] M]`` at each roll of ``theta``, exudyn's M and C of the frozen pose."""
        _states, q, q_t, _q_tt = model.coordinates(_pose_of_roll(theta, model.geo.track_m), frozen=True)
        out = []
        for k in range(theta.size):
            mass, _rhs, c_t = model.mass_rhs_jacobian(q[k], q_t[k])
            inv_rows = np.linalg.inv(c_t)[rows]  # λ_out = inv(Cᵀ)[rows] (f − M q̈)
            out.append(np.concatenate([inv_rows, -inv_rows @ mass], axis=1))
        return np.stack(out)

    @property
    def converged(self) -> bool:
        return self.tail <= _CHEBYSHEV_TAIL

    def apply(self, theta: np.ndarray, rhs: np.ndarray, acc: np.ndarray) -> np.ndarray:
        """λ_out at every sample, (n, m)."""
        x = (2.0 * theta - (self.hi + self.lo)) / (self.hi - self.lo)
        basis = _chebyshev_basis(np.clip(x, -1.0, 1.0), self.degree)
        deg, m, width = self.coefficients.shape
        y = np.concatenate([rhs, acc], axis=1) @ self.coefficients.reshape(deg * m, width).T
        return np.einsum("nj,njm->nm", basis, y.reshape(-1, deg, m))


def inverse_dynamics(traj, robot, pose: str = "auto", progress: Callable[[float], object] | None = None,
                     info: dict | None = None) -> pd.DataFrame:
    """Contact forces of the robot following ``traj``, by exudyn's equations of motion at each sample.

    Parameters
    ----------
    traj : Trajectory
        Prescribed motion on a uniform grid (see :mod:`zmp_analysis.dynamics.kinematics`).
    robot : Robot
        Robot description.
    pose : {"auto", "true"}
        ``"auto"``: the frozen pose where :func:`frozen_pose_check` allows it,
        else the true pose; ``"true"``: always the true pose (slower; for
        checking).
    progress : callable, optional
        Called with the fraction done (0..1).
    info : dict, optional
        Receives ``pose`` ("frozen" or "true"), ``reason`` (the check's
        sentence, or why the interpolant was not used), ``degree`` (of the
        Chebyshev interpolant, 0 without one), ``check_error_N`` (the
        interpolant against the exact solve at the checked samples) and
        ``seconds`` (wall time of each phase).

    Returns
    -------
    pandas.DataFrame
        Columns :data:`~zmp_analysis.dynamics.replay.RESULT_COLUMNS`, as
        :func:`~zmp_analysis.dynamics.replay.replay` returns them.

    Raises
    ------
    SolverError
        A singular constraint Jacobian (the message names the samples).
    """
    if pose not in POSES:
        raise ValueError(f"inverse_dynamics: pose must be one of {', '.join(POSES)}, got {pose!r}")
    check_trajectory(traj, min_samples=1)
    info = info if info is not None else {}
    seconds = info["seconds"] = {}
    begin = time.perf_counter()
    model = InverseModel(robot)
    frozen, reason = (False, "true pose requested") if pose == "true" else frozen_pose_check(robot, traj)
    states, q, q_t, q_tt = model.coordinates(traj, frozen)
    time_s = np.asarray(traj.time_s, float)
    seconds["model_and_states"] = time.perf_counter() - begin
    degree = 0
    if frozen:
        lam = _solve_frozen(model, np.asarray(traj.roll_rad, float), q, q_t, q_tt, progress, info)
        degree = info.get("degree", 0)
        if lam is None:
            reason = info["reason"]
            begin = time.perf_counter()
            lam = model.solve_exact(q, q_t, q_tt, progress)
            seconds["exact"] = time.perf_counter() - begin
    else:
        begin = time.perf_counter()
        lam = model.solve_exact(q, q_t, q_tt, progress)
        seconds["exact"] = time.perf_counter() - begin
    info.update(pose="frozen" if frozen else "true", reason=reason, degree=degree)
    begin = time.perf_counter()
    out = forces_from_sensors(model.sensor_data(lam, states), time_s, model.geo.track_m)
    seconds["outputs"] = time.perf_counter() - begin
    if progress is not None:
        progress(1.0)
    return out


def _solve_frozen(model: InverseModel, theta, q, q_t, q_tt, progress, info: dict):
    """All multipliers (n, n_ae) through the roll-interpolated operator, or None if it does not converge or check."""
    rows_ae = sorted({i for idx in model.outputs.values() for i in idx if i in set(model.active.tolist())})
    position = {int(a): k for k, a in enumerate(model.active)}
    rows = np.asarray([position[i] for i in rows_ae], int)
    lo, hi = float(np.min(theta)), float(np.max(theta))
    pad = max(1e-6, 1e-3 * (hi - lo))
    seconds = info.setdefault("seconds", {})
    begin = time.perf_counter()
    try:
        operator = _RollOperator(model, rows, lo - pad, hi + pad)
    except np.linalg.LinAlgError:
        # A singular C at a node: the exact solve names the samples, if any are.
        info["reason"] = "singular constraint Jacobian at a roll node; frozen pose solved sample by sample"
        info["degree"] = 0
        return None
    seconds["operator"] = time.perf_counter() - begin
    info["degree"] = operator.degree
    if not operator.converged:
        info["reason"] = (f"roll interpolant did not converge (tail {operator.tail:.2g} at degree {operator.degree}); "
                          "frozen pose solved sample by sample")
        info["degree"] = 0
        return None
    begin = time.perf_counter()
    rhs = model.rhs_rows(q, q_t, progress)
    seconds["rhs"] = time.perf_counter() - begin
    begin = time.perf_counter()
    lam_out = operator.apply(theta, rhs, q_tt)
    seconds["apply"] = time.perf_counter() - begin
    # Check against the exact solve at the extreme and the middle roll.
    begin = time.perf_counter()
    picks = sorted({int(np.argmin(theta)), int(np.argmax(theta)), int(np.argsort(theta)[theta.size // 2])})
    exact = model.solve_exact(q[picks], q_t[picks], q_tt[picks])[:, rows_ae]
    err = float(np.max(np.abs(exact - lam_out[picks])))
    seconds["check"] = time.perf_counter() - begin
    info["check_error_N"] = err
    if not err <= _CHECK_TOLERANCE_N:
        info["reason"] = f"roll interpolant off by {err:.2g} N at a checked sample; frozen pose solved sample by sample"
        info["degree"] = 0
        return None
    lam = np.zeros((theta.size, model.active.size + model.free.size))
    lam[:, rows_ae] = lam_out
    return lam
