"""Kinematic replay of a trajectory through an exudyn multibody model.

This is the only module that imports exudyn. It builds a constrained
multibody model of the robot, prescribes the logged motion, integrates it and
reads the floor reaction forces as constraint forces (Lagrange multipliers).

Model
-----
The paper's Fig. 17 robot: five rigid bodies (:data:`~zmp_analysis.model.robot.BODIES`),
each with the composite mass properties of its parts (``robot.body_mass``) and an
Euler-parameter node (a Tait–Bryan node has a singularity that a spinning wheel
reaches within a fraction of a turn):

``upper``
    Free 6-DOF body (housing, battery, electronics, rear arm, omni wheel);
    reference point at its centre of mass (COM), body axes parallel to the
    robot frame at nominal stance.
``leg_left``, ``leg_right``
    On prismatic joints (``ObjectJointPrismaticX``, the ball screws) along the
    body z axis through ``robot.leg_lower_m``, in the wheel planes;
    reference point at the COM.
``wheel_left``, ``wheel_right``
    On revolute joints (axis: body y) on the legs at the hubs
    ``robot.wheel_hub_m(side)``; reference point at the hub (the rolling-disc
    joint requires the disc centre), COM offset and inertia about the hub
    passed to exudyn. The wheels tilt with the body (camber).

exudyn's ``ObjectRigidBody`` takes the inertia tensor *about the body
reference point* (not about the COM) together with the COM's offset from that
point; for a wheel the inertia about the hub follows from the parallel-axis
theorem.

Drive and contacts
------------------
* Strokes: ``MarkerBodiesRelativeTranslationCoordinate`` (upper → leg, axis
  −z of the upper body) with an ``ObjectConnectorCoordinate`` whose ``offset``
  is the prescribed stroke (position level; positive extends the leg). The
  body's roll is a result: ``tan θ = (s_L − s_R)/b``.
* Wheels: ``MarkerBodiesRelativeRotationCoordinate`` (leg → wheel, axis y)
  with ``velocityLevel=True``; the offset is the prescribed spin rate.
* Front contacts: ``ObjectJointRollingDisc`` on each wheel with
  ``constrainedAxes=[0, 1, 1]``: no longitudinal slip and the normal contact
  (exudyn writes all three conditions at velocity level, for the disc's
  material point at its contact: ``[lateral, longitudinal, normal]``
  components of its velocity). The wheels are free sideways.
* Lateral: one no-slip condition for the whole axle, at its midpoint. Two
  lateral conditions on the common axle would be redundant (and, while the
  body leans and the track on the floor widens by ``b (1/cos θ − 1)``,
  contradictory); one at a wheel would make that wheel's contact stay put and
  the other wheel take up the whole change, so that a log and its mirror
  image would not give mirror-image results. Instead, a third
  ``ObjectJointRollingDisc`` with ``constrainedAxes=[1, 0, 0]`` has its disc
  fixed on the upper body at the midpoint of the hubs, with the wheels'
  radius and axis. That point stays fixed on the body because the strokes are
  antisymmetric, and the disc's contact is the midpoint of the two wheel
  contacts (for parallel discs of equal radius the contacts are the hubs
  shifted by the same vector), i.e. the robot-frame origin. The condition
  is that the upper body's material point there has no lateral velocity, the
  ``v_lat = 0`` of :mod:`zmp_analysis.dynamics.kinematics`; both wheels then slip
  sideways equally and oppositely. This joint carries the front axle's whole
  lateral floor force, applied to the upper body at the origin (where a
  lateral force has no roll or yaw arm about the origin, as at the contacts).
  Only that sum, ``fy_front_N``, is determined by the rigid-body model; it is
  reported split evenly, ``fy_left_N = fy_right_N = fy_front_N / 2``.
* Rear omni wheel: a joint between the ground (marker 0) and the upper-body
  point ``(x_rear, 0, 0)`` constraining only the global z translation; it
  transmits no tangential force. ``ObjectJointSpherical`` with
  ``constrainedAxes=[0, 0, 1]``.
* One pre-step user function writes the four offsets for each step from the
  trajectory arrays. exudyn calls it with ``t`` = the *end* of the step about
  to be solved, so the sample index is ``round(t / dt)``.

Outputs
-------
Every quantity comes from exudyn sensors stored in memory at every step
(``storeInternal=True``): the rolling-disc ``ForceLocal`` (``[lateral,
longitudinal, normal]``, force on the wheel) and ``Position`` (contact point),
the rear joint's ``Force`` (global axes, force on its marker 0, the ground,
hence negated for the robot), the stroke drives' connector forces (the
ball-screw axial forces), the prismatic joints' ``ForceLocal`` and the upper
body's rotation, which gives the heading and the roll, and the axle's
lateral joint ``ForceLocal``. The robot frame's origin is the midpoint of the
two front contact points. The screw forces are re-expressed for the even split
of the front lateral force (see :meth:`ReplayModel._result`).

Solver settings and why (see :class:`ReplaySettings` for each value)
--------------------------------------------------------------------
* Generalized-alpha (index 3) with spectral radius 0.5: the constraint
  forces of a kinematically driven index-3 system carry a high-frequency
  oscillation that the default 0.9 barely damps (about 2.6 mm of ZMP error in
  a probe); Newmark index 3 was unstable.
* Newton relative tolerance 1e-10 and absolute 1e-12: the reaction forces are
  Lagrange multipliers, i.e. part of the Newton unknowns; a loose tolerance
  shows up directly as force noise. Measured in a steady turn against the
  closed-form ZMP: 1.4e-5 m of error at 1e-8, 8e-8 m at 1e-10, 2e-9 m at
  1e-12.
* Fixed step equal to the trajectory step, no adaptive step: the drive
  offsets are defined only on the sample grid.
* Dense linear solver: the system is small (35 coordinates, 41 algebraic
  variables), Eigen's sparse LU was only about 5 % faster in interleaved
  runs, and exudyn adds the initial velocities' terms to the initial
  accelerations only in dense mode.
* No solution file, no rendering, no console output, one thread.

Cost: with a Jacobian reused over steps (modified Newton) exudyn's Newton
converges linearly, so a moving step takes about 6-7 iterations; each
evaluates all joints and drives. exudyn's own timers put 40 % of the solver
time in the constraint reaction terms, 15 % in the constraint residuals and
16 % in the Newton increments; the pre-step drive is 5 %. The five-body model
has 35 coordinates and 35 active constraint equations (41 algebraic variables:
the six of the rolling discs' and the rear joint's free axes are held at zero)
and costs about 1.4 times as much per step as the four-body model before it
(28 and 28). Full Newton, other
contractivity settings, sparse LU and index-2 variants do not change that
materially (see ``benchmarks/RESULTS_replay.md``).

Start
-----
The nodes start with the positions and velocities of the prescribed motion
(speed, yaw rate and lateral speed from the strokes and wheel rates through
:func:`zmp_analysis.dynamics.kinematics.drive_rates`' formulas, so that the rolling
constraints hold). exudyn's initial accelerations ignore the drives' explicit
time dependence (stroke and spin accelerations), and generalized-alpha starts
its algorithmic accelerations at the physical ones; both give a start-up
transient that decays by the spectral radius per step: 77 mm of ZMP in the
first sample of a log that starts with 2 rad/s^2 of roll acceleration, 3e-6 m
for a steady turn. The model therefore starts ``preroll_steps`` steps early
on a Taylor extension of the drive and returns only the trajectory's samples.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import pandas as pd

import exudyn as exu
import exudyn.graphics as exu_graphics
from exudyn.itemInterface import (
    LoadMassProportional,
    MarkerBodiesRelativeRotationCoordinate,
    MarkerBodiesRelativeTranslationCoordinate,
    MarkerBodyMass,
    MarkerBodyPosition,
    MarkerBodyRigid,
    MarkerNodeCoordinate,
    NodePointGround,
    NodeRigidBodyEP,
    ObjectConnectorCoordinate,
    ObjectGround,
    ObjectJointPrismaticX,
    ObjectJointRevoluteZ,
    ObjectJointRollingDisc,
    ObjectJointSpherical,
    ObjectRigidBody,
    SensorBody,
    SensorObject,
)

from zmp_analysis.dynamics import jets
from zmp_analysis.dynamics import kinematics
from zmp_analysis.errors import ModelError, SolverError
from zmp_analysis.model.robot import BODIES, GRAVITY_M_S2

__all__ = [
    "RESULT_COLUMNS",
    "MID_LOG_WARMUP_STEPS",
    "MIN_SAMPLES_PER_PART",
    "ReplaySettings",
    "ReplayModel",
    "build_model",
    "replay",
    "replay_parallel",
]

#: Steps a replay that starts inside a log (a part of :func:`replay_parallel`, a
#: chunk of :mod:`zmp_analysis.analysis.longlog`) integrates through the logged motion
#: before its first kept sample, after the model's own pre-roll. The pre-roll
#: leaves 0.5**40 of the start-up transient; what remains is the Newton-tolerance
#: noise of any replay: starts 0, 100 and 1000 steps before a sample in the
#: turn-out gave 2.1e-6, 7.7e-7 and 5.7e-7 m of ZMP against one replay of the
#: whole log. 100 steps cost 0.15 % of a 65,536-sample chunk.
MID_LOG_WARMUP_STEPS = 100

#: Shortest part worth a process of its own [samples]: below it the model
#: build, the pre-roll and the warm-up outweigh the gain.
MIN_SAMPLES_PER_PART = 2000

#: Columns of the DataFrame returned by :func:`replay`, in order.
RESULT_COLUMNS = (
    "time_s",
    "fz_left_N",
    "fz_right_N",
    "fz_rear_N",
    "fx_left_N",
    "fy_left_N",
    "fx_right_N",
    "fy_right_N",
    "fy_front_N",
    "contact_left_x_m",
    "contact_left_y_m",
    "contact_right_x_m",
    "contact_right_y_m",
    "contact_rear_x_m",
    "contact_rear_y_m",
    "actuator_force_left_N",
    "actuator_force_right_N",
    "tau_id_Nm",
    "joint_left_fx_N",
    "joint_left_fy_N",
    "joint_left_fz_N",
    "joint_right_fx_N",
    "joint_right_fy_N",
    "joint_right_fz_N",
    "roll_model_rad",
)

#: Rotation of the ball-screw joint frame in the body: its x axis (the sliding
#: axis of ObjectJointPrismaticX) along the body z axis.
_SCREW_FRAME = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])

_BODY_COLORS = {
    "upper": (0.20, 0.45, 0.80, 1.0),
    "leg_left": (0.55, 0.55, 0.60, 1.0),
    "leg_right": (0.55, 0.55, 0.60, 1.0),
    "wheel_left": (0.15, 0.15, 0.15, 1.0),
    "wheel_right": (0.15, 0.15, 0.15, 1.0),
}


@dataclass(frozen=True)
class ReplaySettings:
    """Solver settings of the exudyn replay, each with the reason for its value.

    Attributes
    ----------
    spectral_radius : float
        Generalized-alpha spectral radius at infinite frequency, in [0, 0.5].
        0.5 damps the step-to-step oscillation of the constraint forces of the
        kinematically driven index-3 system within a few steps while keeping
        second-order accuracy. On the bundled 12 s turning log against the
        Newton–Euler path the lateral ZMP differs by 7e-8 m at exudyn's
        default 0.9, 3.3e-8 m at 0.5 (5e-8 m at 0.3); with exudyn's default
        tolerances as well, by 4.5e-4 m.
    newton_relative_tolerance : float
        Newton relative tolerance on the residual (relative to the residual
        at the start of the step, ~260 N here). The contact forces are Newton
        unknowns (Lagrange multipliers), so the tolerance sets their noise:
        steady-turn ZMP error 1.4e-5 m at 1e-8, 8e-8 m at 1e-10, 2e-9 m at
        1e-12. On the turning log 1e-11 costs 6 % more iterations and does
        not bring it closer to the Newton–Euler path (3.3e-8 m either way).
    newton_absolute_tolerance : float
        Newton absolute tolerance, for steps whose residual is already tiny
        (e.g. standing still).
    newton_max_iterations : int
        Iteration limit per step before the step counts as failed (there is
        no step-size reduction: the drive is defined on the sample grid only).
    modified_newton : bool
        Reuse the Jacobian over iterations and steps and refresh it only when
        convergence slows; each refresh costs a dense factorisation, several
        times the cost of an iteration.
    modified_newton_contractivity : float
        Error reduction per iteration below which modified Newton keeps its
        Jacobian; above it the Jacobian is refreshed.
    max_modified_newton_iterations : int
        Modified-Newton iterations allowed before the Jacobian is refreshed.
    linear_solver : {"dense", "sparse"}
        exudyn's dense LU or Eigen's SparseLU for the iteration matrix (35
        coordinates and 41 algebraic variables). Interleaved timings on the 4 s turn of the turning log showed
        no difference beyond the machine's noise (median time ratio
        sparse/dense 1.03), and only the dense mode adds the initial
        velocities' terms to exudyn's initial accelerations, so dense it is.
    preroll_steps : int
        Steps integrated before the first sample on a Taylor extension of the
        drive (see :func:`build_model`). The start-up transient of
        generalized-alpha decays by the spectral radius per step; it reached
        77 mm of ZMP at the first sample of a log starting with 2 rad/s^2 of
        roll acceleration, and 40 steps (0.5^40 ~ 1e-12) remove it for a
        negligible 40 extra steps.
    progress_every_steps : int
        The progress callback is called every this many steps.
    """

    spectral_radius: float = 0.5
    newton_relative_tolerance: float = 1e-10
    newton_absolute_tolerance: float = 1e-12
    newton_max_iterations: int = 25
    modified_newton: bool = True
    modified_newton_contractivity: float = 0.5
    max_modified_newton_iterations: int = 8
    linear_solver: str = "dense"
    preroll_steps: int = 40
    progress_every_steps: int = 500

    def __post_init__(self) -> None:
        if not 0.0 <= self.spectral_radius <= 0.5:
            raise ValueError(f"ReplaySettings.spectral_radius: must be in [0, 0.5], got {self.spectral_radius!r}")
        for name in ("newton_relative_tolerance", "newton_absolute_tolerance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"ReplaySettings.{name}: must be finite and > 0, got {value!r}")
        for name in ("newton_max_iterations", "max_modified_newton_iterations", "progress_every_steps"):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise ValueError(f"ReplaySettings.{name}: must be an integer >= 1, got {value!r}")
        if self.linear_solver not in ("sparse", "dense"):
            raise ValueError(f"ReplaySettings.linear_solver: must be 'sparse' or 'dense', got {self.linear_solver!r}")
        if int(self.preroll_steps) != self.preroll_steps or self.preroll_steps < 0:
            raise ValueError(f"ReplaySettings.preroll_steps: must be an integer >= 0, got {self.preroll_steps!r}")

    def simulation_settings(self, n_steps: int, dt_s: float) -> "exu.SimulationSettings":
        """exudyn ``SimulationSettings`` for ``n_steps`` fixed steps of ``dt_s`` [s]."""
        ss = exu.SimulationSettings()
        ti = ss.timeIntegration
        ti.solverType = exu.DynamicSolverType.GeneralizedAlpha
        ti.startTime = 0.0
        ti.endTime = n_steps * dt_s
        ti.numberOfSteps = n_steps
        ti.adaptiveStep = False
        ti.automaticStepSize = False
        ti.verboseMode = 0
        ti.realtime.active = False
        ti.generalizedAlpha.spectralRadius = float(self.spectral_radius)
        ti.generalizedAlpha.useNewmark = False
        ti.generalizedAlpha.useIndex2Constraints = False
        ti.generalizedAlpha.computeInitialAccelerations = True
        newton = ti.newton
        newton.relativeTolerance = float(self.newton_relative_tolerance)
        newton.absoluteTolerance = float(self.newton_absolute_tolerance)
        newton.maxIterations = int(self.newton_max_iterations)
        newton.useModifiedNewton = bool(self.modified_newton)
        newton.modifiedNewtonContractivity = float(self.modified_newton_contractivity)
        newton.maxModifiedNewtonIterations = int(self.max_modified_newton_iterations)
        if self.linear_solver == "sparse":
            ss.linearSolver.solverType = exu.LinearSolverType.EigenSparse
        else:
            ss.linearSolver.solverType = exu.LinearSolverType.EXUdense
        ss.parallel.numberOfThreads = 1
        ss.solution.file.write = False
        ss.solution.restart.write = False
        ss.solution.sensors.active = True
        # Half a step: every step end passes the write period despite round-off.
        ss.solution.sensors.writePeriod = 0.5 * dt_s
        ss.show.computationTime = False
        return ss


def _rot_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _euler_parameters(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternion ``[e0, e1, e2, e3]`` of a rotation matrix (e0 >= 0)."""
    a = np.asarray(rotation, float)
    trace = a[0, 0] + a[1, 1] + a[2, 2]
    e0 = 0.5 * math.sqrt(max(1.0 + trace, 0.0))
    if e0 > 1e-6:
        q = 0.25 / e0
        ep = np.array([e0, (a[2, 1] - a[1, 2]) * q, (a[0, 2] - a[2, 0]) * q, (a[1, 0] - a[0, 1]) * q])
    else:  # rotation by ~pi: use the largest diagonal element
        i = int(np.argmax(np.diag(a)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + a[i, i] - a[j, j] - a[k, k], 0.0))
        ep = np.empty(4)
        ep[0] = (a[k, j] - a[j, k]) / s
        ep[1 + i] = 0.25 * s
        ep[1 + j] = (a[j, i] + a[i, j]) / s
        ep[1 + k] = (a[k, i] + a[i, k]) / s
        if ep[0] < 0:
            ep = -ep
    return ep / np.linalg.norm(ep)


def _euler_parameters_rate(ep: np.ndarray, omega_global: np.ndarray) -> np.ndarray:
    """Time derivative of Euler parameters for a global angular velocity [rad/s].

    With ``G = [-e_v, e0 I + [e_v]x]`` (3x4), ``omega = 2 G ep_t`` and
    ``G G^T = I``, so ``ep_t = G^T omega / 2``.
    """
    e0, e1, e2, e3 = ep
    g = np.array(
        [
            [-e1, e0, -e3, e2],
            [-e2, e3, e0, -e1],
            [-e3, -e2, e1, e0],
        ]
    )
    return 0.5 * g.T @ np.asarray(omega_global, float)


def _inertia6(inertia: np.ndarray) -> list[float]:
    """exudyn's inertia vector [Jxx, Jyy, Jzz, Jyz, Jxz, Jxy] of a (3, 3) tensor."""
    j = np.asarray(inertia, float)
    return [j[0, 0], j[1, 1], j[2, 2], j[1, 2], j[0, 2], j[0, 1]]


def _check_trajectory(traj) -> int:
    n = int(np.asarray(traj.time_s).size)
    if n < 2:
        raise ValueError(f"replay: trajectory needs at least 2 samples, got {n}")
    dt = float(traj.dt_s)
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"replay: trajectory dt_s must be finite and > 0, got {traj.dt_s!r}")
    for name in (
        "time_s",
        "actuator_left_m",
        "actuator_right_m",
        "actuator_left_m_s",
        "actuator_right_m_s",
        "actuator_left_m_s2",
        "actuator_right_m_s2",
        "wheel_left_rad",
        "wheel_right_rad",
        "wheel_left_rad_s",
        "wheel_right_rad_s",
        "wheel_left_rad_s2",
        "wheel_right_rad_s2",
        "yaw_rad",
        "x_m",
        "y_m",
    ):
        values = np.asarray(getattr(traj, name), float)
        if values.shape != (n,):
            raise ValueError(f"replay: trajectory field {name} has shape {values.shape}, expected ({n},)")
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise ValueError(f"replay: trajectory field {name} is not finite at sample {bad[0]}")
    return n


@dataclass
class ReplayModel:
    """An assembled exudyn model of the robot driven by one trajectory.

    Build it with :func:`build_model`; :meth:`run` integrates it once.

    The model starts ``preroll_steps`` steps before the first sample, on a
    third-order Taylor extension of the trajectory backwards in time (see
    :func:`build_model`); those rows are integrated but not returned.

    Attributes
    ----------
    system_container : exudyn.SystemContainer
        Owner of the system (keep it alive while using ``mbs``).
    mbs : exudyn.MainSystem
        The multibody system.
    dt_s : float
        Step [s] (the trajectory's).
    n_samples : int
        Number of trajectory samples (rows of the result).
    preroll_steps : int
        Steps integrated before the first sample.
    time_s : (n,) float
        The trajectory's sample times [s]. exudyn's time is 0 at the start of
        the pre-roll, so sample ``k`` is solved at ``(preroll_steps + k) dt_s``.
    bodies : dict of str to int
        exudyn object index of each body.
    drives : dict of str to int
        Connector object index of the ``stroke_left``, ``stroke_right``,
        ``wheel_left`` and ``wheel_right`` drives.
    contacts : dict of str to int
        Joint object index of the ``left``, ``right`` and ``rear`` contacts and
        of the ``axle`` lateral condition.
    sensors : dict of str to int
        Sensor index by name.
    sensor_data : dict of str to ndarray
        After :meth:`run`: the stored data of every sensor for the trajectory
        samples, (n, 1 + k) with exudyn's time in column 0.
    solver_statistics : dict
        After :meth:`run`: steps, Newton iterations, Jacobian updates, wall time [s].
    """

    system_container: object
    mbs: object
    dt_s: float
    n_samples: int
    preroll_steps: int
    time_s: np.ndarray
    bodies: dict
    drives: dict
    contacts: dict
    sensors: dict
    track_m: float
    _offsets: dict = field(repr=False)
    sensor_data: dict = field(default_factory=dict)
    solver_statistics: dict = field(default_factory=dict)
    _has_run: bool = field(default=False, repr=False)

    def run(
        self,
        settings: ReplaySettings | None = None,
        progress: Callable[[float], object] | None = None,
    ) -> pd.DataFrame:
        """Integrate the model over the trajectory and return the contact forces.

        Parameters
        ----------
        settings : ReplaySettings, optional
            Solver settings; default ``ReplaySettings()``. Its
            ``preroll_steps`` is not used here (it shapes the model, see
            :func:`build_model`).
        progress : callable, optional
            Called with the fraction done in [0, 1] every
            ``settings.progress_every_steps`` steps and once at the end. An
            exception it raises stops the solve and propagates.

        Returns
        -------
        pandas.DataFrame
            See :func:`replay`.

        Raises
        ------
        SolverError
            If exudyn fails (the message gives the time and the reason).
        """
        if self._has_run:
            raise RuntimeError("ReplayModel.run: a model runs once; build a new one with build_model")
        self._has_run = True
        settings = settings or ReplaySettings()
        mbs = self.mbs
        dt = self.dt_s
        last = self.preroll_steps + self.n_samples - 1  # index of the last sample = number of steps
        offsets = [(self.drives[name], self._offsets[name]) for name in self._offsets]
        every = int(settings.progress_every_steps)
        state = {"step": 0, "error": None}
        set_parameter = mbs.SetObjectParameter

        def pre_step(mbs_, t):
            # exudyn calls this with t = END of the step about to be solved,
            # so the step ends at sample round(t / dt).
            k = int(t / dt + 0.5)
            if k > last:
                k = last
            state["step"] = k
            for obj, values in offsets:
                set_parameter(obj, "offset", values[k])
            if progress is not None and k % every == 0:
                try:
                    progress(k / last)
                except BaseException as exc:  # noqa: BLE001 - re-raised after the solver returns
                    state["error"] = exc
                    return False
            return True

        mbs.SetPreStepUserFunction(pre_step)
        sim = settings.simulation_settings(last, dt)
        solver = exu.MainSolverImplicitSecondOrder()
        start = time.perf_counter()
        try:
            ok = solver.SolveSystem(mbs, sim)
        except Exception as exc:  # exudyn raises its own errors from inside a step
            if state["error"] is not None:
                raise state["error"] from None
            reason = " ".join(str(exc).split()) or type(exc).__name__
            raise SolverError(f"exudyn replay failed {self._where(state['step'] * dt)}: {reason}") from exc
        finally:
            # The closure holds mbs and mbs holds the closure: a reference cycle
            # through exudyn that Python's collector cannot see, which kept every
            # model (~0.6 kB per sample) alive. Dropping the function breaks it.
            mbs.SetPreStepUserFunction(0)
        wall = time.perf_counter() - start
        if state["error"] is not None:
            raise state["error"]
        if not ok:
            where = self._where(float(solver.it.currentTime))
            raise SolverError(f"exudyn replay failed {where}: {_failure_reason(solver)}")
        if progress is not None:
            progress(1.0)
        self.solver_statistics = {
            "steps": last,
            "newton_iterations": int(solver.it.newtonStepsCount),
            "jacobian_updates": int(solver.it.newtonJacobiCount),
            "wall_s": wall,
        }
        first = self.preroll_steps
        self.sensor_data = {
            name: np.asarray(mbs.GetSensorStoredData(idx))[first:] for name, idx in self.sensors.items()
        }
        return self._result()

    def _where(self, exudyn_time_s: float) -> str:
        """'at t = ... s (sample k of n)' for an exudyn time [s]."""
        k = int(round(exudyn_time_s / self.dt_s)) - self.preroll_steps
        t = float(self.time_s[0]) + k * self.dt_s
        if k < 0:
            return f"at t = {t:.6g} s (pre-roll step {k + self.preroll_steps} of {self.preroll_steps})"
        return f"at t = {t:.6g} s (sample {k} of {self.n_samples})"

    def _result(self) -> pd.DataFrame:
        data = self.sensor_data
        n = self.n_samples
        for name, values in data.items():
            if values.shape[0] != n:
                raise SolverError(
                    f"exudyn replay: sensor {name} stored {values.shape[0]} rows for {n} samples "
                    "(expected one per sample)"
                )
        rot = data["upper_rotation"][:, 1:10].reshape(n, 3, 3)  # row-major A: body -> global
        ez = np.array([0.0, 0.0, 1.0])
        # Robot frame: origin midway between the front contacts, x along the
        # heading (the body x axis, horizontal: the body only rolls about it).
        heading = rot[:, :, 0].copy()
        heading[:, 2] = 0.0
        heading /= np.linalg.norm(heading, axis=1, keepdims=True)
        frame = np.stack([heading, np.cross(ez, heading), np.broadcast_to(ez, heading.shape)], axis=2)
        contact = {side: data[f"contact_{side}"][:, 1:4] for side in ("left", "right")}
        origin = 0.5 * (contact["left"] + contact["right"])

        def to_robot(vectors, points=False):
            return np.einsum("nji,nj->ni", frame, vectors - origin if points else vectors)

        out = {"time_s": np.asarray(self.time_s, float)}
        roll = np.arctan2(rot[:, 2, 1], rot[:, 2, 2])
        out["roll_model_rad"] = roll
        # The discs' joint frame: longitudinal w2 = axle x floor normal,
        # lateral = normal x w2; both axles are the body y axis.
        axle = rot[:, :, 1]
        w2 = np.cross(axle, ez)
        w2 /= np.linalg.norm(w2, axis=1, keepdims=True)
        w_lat = np.cross(ez, w2)
        wheel_lateral = {}
        for side in ("left", "right"):
            f = data[f"force_{side}"][:, 1:4]  # [lateral, longitudinal, normal] on the wheel
            f_robot = to_robot(f[:, [0]] * w_lat + f[:, [1]] * w2 + f[:, [2]] * ez)
            out[f"fz_{side}_N"] = f[:, 2]
            out[f"fx_{side}_N"] = f_robot[:, 0]
            wheel_lateral[side] = f_robot[:, 1]  # zero: the wheel discs leave the lateral free
            p = to_robot(contact[side], points=True)
            out[f"contact_{side}_x_m"] = p[:, 0]
            out[f"contact_{side}_y_m"] = p[:, 1]
        # Rear joint: force on its marker 0 (the ground), global axes.
        out["fz_rear_N"] = -data["force_rear"][:, 3]
        p = to_robot(data["contact_rear"][:, 1:4], points=True)
        out["contact_rear_x_m"] = p[:, 0]
        out["contact_rear_y_m"] = p[:, 1]
        # The axle's lateral condition: the floor's lateral force on the upper
        # body at the origin. Only this sum is determined by the rigid model;
        # it is reported split evenly over the wheels.
        f_axle = data["force_axle"][:, 1:4]
        out["fy_front_N"] = to_robot(f_axle[:, [0]] * w_lat)[:, 1] + wheel_lateral["left"] + wheel_lateral["right"]
        even = 0.5 * out["fy_front_N"]
        out["fy_left_N"] = even
        out["fy_right_N"] = even.copy()
        # Ball screws. The stroke drive's connector force is the constraint
        # force along the stroke coordinate taken from the leg; its negative
        # is the axial force, positive pushing the leg down and the body up.
        # The prismatic joint's ForceLocal is the rest of the force between
        # upper body and leg. In the model the lateral floor force acts on the
        # upper body; both are re-expressed for the even split (fy_front/2 on
        # each wheel, as in newton_euler): moving a lateral force df onto a
        # wheel changes the force of the body on its leg by -df and the axial
        # force by -e·df, e = R e_z the screw axis.
        sin_t, cos_t = np.sin(roll), np.cos(roll)
        for side in ("left", "right"):
            axial = -data[f"stroke_{side}"][:, 1]
            # ForceLocal: joint-frame components (_SCREW_FRAME in the body) of
            # the force on the body side; the leg receives its negative.
            local_f = -data[f"screw_{side}"][:, 1:4] @ _SCREW_FRAME.T
            joint_perp = np.einsum("nij,nj->ni", rot, local_f)
            joint = to_robot(joint_perp) - axial[:, None] * np.stack([np.zeros(n), -sin_t, cos_t], axis=1)
            df = even - wheel_lateral[side]
            out[f"actuator_force_{side}_N"] = axial - sin_t * df
            out[f"joint_{side}_fx_N"] = joint[:, 0]
            out[f"joint_{side}_fy_N"] = joint[:, 1] - df
            out[f"joint_{side}_fz_N"] = joint[:, 2]
        out["tau_id_Nm"] = 0.5 * self.track_m * (out["actuator_force_left_N"] - out["actuator_force_right_N"])
        return pd.DataFrame({name: out[name] for name in RESULT_COLUMNS})


def _failure_reason(solver) -> str:
    conv = solver.conv
    parts = []
    try:
        text = str(solver.GetErrorString()).strip()
    except Exception:  # noqa: BLE001 - diagnostic only
        text = ""
    if conv.linearSolverFailed:
        parts.append(f"linear solver failed (singular Jacobian, causing row {conv.linearSolverCausingRow})")
    if conv.massMatrixNotInvertible:
        parts.append("mass matrix not invertible")
    if conv.newtonSolutionDiverged:
        parts.append("Newton diverged")
    if not conv.newtonConverged and not parts:
        parts.append(f"Newton did not converge (residual {conv.residual:.3g})")
    if text:
        parts.append(" ".join(text.split()))
    return "; ".join(parts) if parts else "solver returned failure"


def _start_derivative(values, dt: float) -> float:
    """Time derivative at the first sample by a one-sided difference [unit/s].

    Second order (``(-3 x0 + 4 x1 - x2) / (2 dt)``) with three or more
    samples, first order with two.
    """
    x = np.asarray(values, float)
    if x.size >= 3:
        return float((-3.0 * x[0] + 4.0 * x[1] - x[2]) / (2.0 * dt))
    return float((x[1] - x[0]) / dt)


def _extended_drive(traj, pre: int) -> tuple[dict, dict]:
    """Drive samples with ``pre`` samples prepended, and the state at the start.

    Before the first sample (``s = -pre dt ... -dt``) each stroke follows its
    third-order Taylor polynomial at the first sample and the spin rates their
    second-order one; the highest derivative (stroke jerk, spin jerk) is a
    one-sided difference of the trajectory's accelerations. The extension thus
    joins the trajectory with continuous stroke, rate, acceleration and jerk: a
    jerk jump at the junction would restart a (smaller) generalized-alpha
    transient there.

    Returns
    -------
    drive : dict of str to (pre + n,) ndarray
        ``stroke_left``, ``stroke_right`` [m], ``wheel_left``, ``wheel_right``
        [rad/s], one value per step end (index 0 = start of the pre-roll).
    start : dict of str to float
        At index 0: the stroke rates ``stroke_{side}_m_s`` [m/s] and the wheel
        angles ``wheel_{side}_rad`` [rad].
    """
    dt = float(traj.dt_s)
    s = -dt * np.arange(pre, 0, -1, dtype=float)
    s0 = -dt * pre
    drive, start = {}, {}
    for side in ("left", "right"):
        acc = np.asarray(getattr(traj, f"actuator_{side}_m_s2"), float)
        x = np.asarray(getattr(traj, f"actuator_{side}_m"), float)
        x0, x_d = float(x[0]), float(getattr(traj, f"actuator_{side}_m_s")[0])
        x_dd, x_ddd = float(acc[0]), _start_derivative(acc, dt)
        before = x0 + x_d * s + x_dd * s**2 / 2.0 + x_ddd * s**3 / 6.0
        drive[f"stroke_{side}"] = np.concatenate([before, x])
        start[f"stroke_{side}_m_s"] = x_d + x_dd * s0 + x_ddd * s0**2 / 2.0
        rate = np.asarray(getattr(traj, f"wheel_{side}_rad_s"), float)
        spin_acc = np.asarray(getattr(traj, f"wheel_{side}_rad_s2"), float)
        w, w_d, w_dd = float(rate[0]), float(spin_acc[0]), _start_derivative(spin_acc, dt)
        drive[f"wheel_{side}"] = np.concatenate([w + w_d * s + w_dd * s**2 / 2.0, rate])
        angle0 = float(np.asarray(getattr(traj, f"wheel_{side}_rad"))[0])
        start[f"wheel_{side}_rad"] = angle0 + w * s0 + w_d * s0**2 / 2.0 + w_dd * s0**3 / 6.0
    return drive, start


def build_model(
    robot,
    traj,
    preroll_steps: int | None = None,
    graphics: bool = False,
    diagnostics: bool = False,
    gravity_m_s2: float = GRAVITY_M_S2,
) -> ReplayModel:
    """Build and assemble the exudyn model of ``robot`` driven by ``traj``.

    Parameters
    ----------
    robot : Robot
        Robot description: ``body_mass(body)`` for the bodies of
        :data:`~zmp_analysis.model.robot.BODIES`; ``wheel_radius_m``, ``track_m``,
        ``rear_contact_x_m``, ``wheel_hub_m(side)``, ``leg_lower_m`` (the
        ball-screw axes); ``parts`` (with ``body`` and ``mesh``) for graphics.
    traj : Trajectory
        Prescribed motion on a uniform grid of ``dt_s`` [s]: the strokes (with
        their rates and accelerations for the start), wheel spin rates (and
        their rates for the start) and the pose ``(x_m, y_m, yaw_rad)`` of the
        first sample. The start velocities follow the rolling constraints of
        :func:`zmp_analysis.dynamics.kinematics.drive_rates`, so the start is consistent.
    preroll_steps : int, optional
        Steps integrated before the first sample (default
        ``ReplaySettings().preroll_steps``). The drive is extended backwards
        by its Taylor polynomial at the first sample (strokes cubic, spin
        rates quadratic), so stroke, rate, acceleration and jerk are
        continuous at the first sample; the model starts in the extension's
        state, with the pose of the first sample (the floor is flat, so the
        robot-frame results do not depend on the pose). Generalized-alpha's
        start-up transient (initial accelerations that ignore the drive
        accelerations; algorithmic accelerations started at the physical
        ones) decays by the spectral radius per step and is gone by the first
        sample. ``0`` starts at the first sample.
    graphics : bool, default False
        Attach the part meshes to the bodies as exudyn graphics data (only
        needed for rendering; costs time for fine meshes).
    diagnostics : bool, default False
        Also record the upper body's angular velocity (``upper_angular_velocity``),
        the velocity of its nominal origin (``origin_velocity``) and the contact
        point of the axle's lateral condition (``contact_axle``), for checking
        the drive and the constraints.
    gravity_m_s2 : float
        Gravitational acceleration [m/s^2], acting along −z.

    Returns
    -------
    ReplayModel
    """
    n = _check_trajectory(traj)
    dt = float(traj.dt_s)
    r = float(robot.wheel_radius_m)
    b = float(robot.track_m)
    x_rear = float(robot.rear_contact_x_m)
    if not (r > 0 and b > 0 and x_rear < 0):
        raise ModelError(
            f"replay: robot needs wheel_radius_m > 0, track_m > 0 and rear_contact_x_m < 0, "
            f"got {r!r}, {b!r}, {x_rear!r}"
        )
    hubs = {side: np.asarray(robot.wheel_hub_m(side), float) for side in ("left", "right")}
    screw_points = {side: np.asarray(robot.leg_lower_m[k], float) for k, side in enumerate(("left", "right"))}
    mass = {body: robot.body_mass(body) for body in BODIES}

    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    ground = mbs.AddObject(ObjectGround())
    m_ground = mbs.AddMarker(MarkerBodyRigid(bodyNumber=ground, localPosition=[0.0, 0.0, 0.0]))
    ground_node = mbs.AddNode(NodePointGround())
    m_ground_coord = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=ground_node, coordinate=0))

    if preroll_steps is None:
        preroll_steps = ReplaySettings().preroll_steps
    if int(preroll_steps) != preroll_steps or preroll_steps < 0:
        raise ValueError(f"replay: preroll_steps must be an integer >= 0, got {preroll_steps!r}")
    pre = int(preroll_steps)
    drive, start = _extended_drive(traj, pre)

    # State at the start of the pre-roll. Robot frame F: origin midway between
    # the front contacts, x along the heading; the body is Rx(θ) in F.
    stroke0 = {side: float(drive[f"stroke_{side}"][0]) for side in ("left", "right")}
    stroke_rate0 = {side: float(start[f"stroke_{side}_m_s"]) for side in ("left", "right")}
    # Roll from the strokes, and the speeds of the rolling constraints, by the
    # trajectory's own formulas (values and first derivatives of jets).
    roll = jets.atan(
        jets.Jet((stroke0["left"] - stroke0["right"]) / b, (stroke_rate0["left"] - stroke_rate0["right"]) / b)
    )
    theta0, theta_rate0 = float(roll.v), float(roll.d)
    spin0 = {"left": drive["wheel_left"][0], "right": drive["wheel_right"][0]}
    phi0 = {"left": start["wheel_left_rad"], "right": start["wheel_right_rad"]}
    v, yaw_rate, v_lat = kinematics.drive_rates(roll, jets.Jet(spin0["left"]), jets.Jet(spin0["right"]), r, b)
    v0, yaw_rate0, v_lat0 = float(v.v), float(yaw_rate.v), float(v_lat.v)
    rz = _rot_z(float(traj.yaw_rad[0]))
    rx = _rot_x(theta0)
    origin0 = np.array([float(traj.x_m[0]), float(traj.y_m[0]), 0.0])
    omega_frame = np.array([0.0, 0.0, yaw_rate0])  # F's angular velocity (F axes)
    omega_body = np.array([theta_rate0, 0.0, yaw_rate0])  # upper body and legs (F axes)
    ez = np.array([0.0, 0.0, 1.0])

    def state_of(point_body, stroke=0.0, stroke_rate=0.0):
        """World position and velocity of a body point displaced by -stroke along body z."""
        rel = np.asarray(point_body, float) - stroke * ez
        r_f = rx @ rel
        rdot_f = np.cross([theta_rate0, 0.0, 0.0], r_f) - stroke_rate * (rx @ ez)
        vel_f = np.array([v0, v_lat0, 0.0]) + np.cross(omega_frame, r_f) + rdot_f
        return origin0 + rz @ r_f, rz @ vel_f

    # (body) -> (reference point at nominal stance, rotation, position, velocity, angular velocity), world
    placement = {}
    c_upper = np.asarray(mass["upper"].com_m, float)
    placement["upper"] = (c_upper, rz @ rx, *state_of(c_upper), rz @ omega_body)
    for side in ("left", "right"):
        c_leg = np.asarray(mass[f"leg_{side}"].com_m, float)
        placement[f"leg_{side}"] = (
            c_leg,
            rz @ rx,
            *state_of(c_leg, stroke0[side], stroke_rate0[side]),
            rz @ omega_body,
        )
        hub = hubs[side]
        omega_w = omega_body + spin0[side] * (rx @ np.array([0.0, 1.0, 0.0]))
        placement[f"wheel_{side}"] = (
            hub,
            rz @ rx @ _rot_y(phi0[side]),
            *state_of(hub, stroke0[side], stroke_rate0[side]),
            rz @ omega_w,
        )

    parts_by_body: dict[str, list] = {}
    if graphics:
        for part in getattr(robot, "parts", ()):
            parts_by_body.setdefault(part.body, []).append(part)

    bodies = {}
    ref_points = {}
    for name in BODIES:
        mp = mass[name]
        ref, rot, pos, vel, omega = placement[name]
        ep = _euler_parameters(rot)
        ep_t = _euler_parameters_rate(ep, omega)
        node = mbs.AddNode(
            NodeRigidBodyEP(
                referenceCoordinates=[*pos, *ep],
                initialCoordinates=[0.0] * 7,
                initialVelocities=[*vel, *ep_t],
            )
        )
        com_local = np.asarray(mp.com_m, float) - ref
        if float(np.linalg.norm(com_local)) < 1e-12:
            com_local = np.zeros(3)
            inertia = np.asarray(mp.inertia_com_kgm2, float)
        else:
            inertia = mp.inertia_about(ref)
        graphics_list = []
        for part in parts_by_body.get(name, ()):
            vertices = np.asarray(part.mesh.vertices, float) - ref
            faces = np.asarray(part.mesh.faces, int)
            graphics_list.append(exu_graphics.FromPointsAndTrigs(vertices, faces, color=list(_BODY_COLORS[name])))
        obj = mbs.AddObject(
            ObjectRigidBody(
                name=name,
                mass=float(mp.mass_kg),
                inertia=_inertia6(inertia),
                centerOfMass=list(com_local),
                nodeNumber=node,
                visualization={"show": True, "graphicsDataUserFunction": 0, "graphicsData": graphics_list},
            )
        )
        m_mass = mbs.AddMarker(MarkerBodyMass(bodyNumber=obj))
        mbs.AddLoad(LoadMassProportional(markerNumber=m_mass, loadVector=[0.0, 0.0, -float(gravity_m_s2)]))
        bodies[name] = obj
        ref_points[name] = ref

    def local(body, point_body):
        """Body-local coordinates of a nominal-stance point (legs and wheels start displaced)."""
        return list(np.asarray(point_body, float) - ref_points[body])

    def rigid_marker(body, point_body, rotation=None):
        if rotation is None:
            return mbs.AddMarker(MarkerBodyRigid(bodyNumber=bodies[body], localPosition=local(body, point_body)))
        return mbs.AddMarker(
            MarkerBodyRigid(bodyNumber=bodies[body], localHT=exu.HT(rotation=rotation, translation=local(body, point_body)))
        )

    drives = {}
    joints = {}
    contacts = {}
    x_to_z = _SCREW_FRAME  # the prismatic joint slides along its marker-0 x axis
    z_to_y = _rot_x(-0.5 * math.pi)  # the revolute joint turns about its z axis
    for side in ("left", "right"):
        leg, wheel = f"leg_{side}", f"wheel_{side}"
        point = screw_points[side]
        # Ball screw: prismatic joint along the body z axis, the stroke
        # prescribed at position level. The leg starts displaced by the first
        # stroke, so its marker sits at the nominal point shifted with it.
        joints[side] = mbs.AddObject(
            ObjectJointPrismaticX(
                name=f"screw_{side}",
                markerNumbers=[
                    rigid_marker("upper", point, x_to_z),
                    rigid_marker(leg, point, x_to_z),
                ],
            )
        )
        m_stroke = mbs.AddMarker(
            MarkerBodiesRelativeTranslationCoordinate(
                bodyNumbers=[bodies["upper"], bodies[leg]],
                localPosition0=local("upper", point),
                localPosition1=local(leg, point),
                axis0=[0.0, 0.0, -1.0],
            )
        )
        drives[f"stroke_{side}"] = mbs.AddObject(
            ObjectConnectorCoordinate(name=f"stroke_{side}_drive", markerNumbers=[m_ground_coord, m_stroke], offset=stroke0[side])
        )
        hub = hubs[side]
        mbs.AddObject(
            ObjectJointRevoluteZ(
                name=f"{wheel}_joint",
                markerNumbers=[rigid_marker(leg, hub, z_to_y), rigid_marker(wheel, hub, z_to_y)],
            )
        )
        m_spin = mbs.AddMarker(
            MarkerBodiesRelativeRotationCoordinate(bodyNumbers=[bodies[leg], bodies[wheel]], axis0=[0.0, 1.0, 0.0])
        )
        drives[wheel] = mbs.AddObject(
            ObjectConnectorCoordinate(
                name=f"{wheel}_drive",
                markerNumbers=[m_ground_coord, m_spin],
                offset=spin0[side],
                velocityLevel=True,
            )
        )
        # Rolling without longitudinal slip, and the normal contact; the
        # lateral condition is the axle's (below), not the wheel's.
        contacts[side] = mbs.AddObject(
            ObjectJointRollingDisc(
                name=f"contact_{side}",
                markerNumbers=[m_ground, rigid_marker(wheel, hub)],
                constrainedAxes=[0, 1, 1],
                discRadius=r,
                discAxis=[0.0, 1.0, 0.0],
                planeNormal=[0.0, 0.0, 1.0],
            )
        )
    # No lateral slip at the axle midpoint: a disc of the wheels' radius and
    # axis fixed on the upper body at the midpoint of the hubs (fixed on the
    # body, as the strokes are antisymmetric) touches the floor at the midpoint
    # of the two wheel contacts, the robot-frame origin; the joint constrains
    # only the lateral velocity of the body's material point there.
    hub_mid = 0.5 * (hubs["left"] + hubs["right"])
    contacts["axle"] = mbs.AddObject(
        ObjectJointRollingDisc(
            name="contact_axle_lateral",
            markerNumbers=[m_ground, rigid_marker("upper", hub_mid)],
            constrainedAxes=[1, 0, 0],
            discRadius=r,
            discAxis=[0.0, 1.0, 0.0],
            planeNormal=[0.0, 0.0, 1.0],
        )
    )
    rear_point = np.array([x_rear, 0.0, 0.0])
    # Only the global z translation: a spherical joint with one constrained
    # axis on position markers. It constrains the same as ObjectJointGeneric
    # with constrainedAxes [0,0,1,0,0,0] (identical forces) but its residual
    # is cheaper (no orientation terms).
    contacts["rear"] = mbs.AddObject(
        ObjectJointSpherical(
            name="contact_rear",
            markerNumbers=[
                mbs.AddMarker(MarkerBodyPosition(bodyNumber=ground, localPosition=[0.0, 0.0, 0.0])),
                mbs.AddMarker(MarkerBodyPosition(bodyNumber=bodies["upper"], localPosition=local("upper", rear_point))),
            ],
            constrainedAxes=[0, 0, 1],
        )
    )

    ovt = exu.OutputVariableType

    def object_sensor(obj, kind):
        return mbs.AddSensor(
            SensorObject(objectNumber=obj, outputVariableType=kind, storeInternal=True, writeToFile=False)
        )

    def body_sensor(body, point_body, kind):
        return mbs.AddSensor(
            SensorBody(
                bodyNumber=bodies[body],
                localPosition=local(body, point_body),
                outputVariableType=kind,
                storeInternal=True,
                writeToFile=False,
            )
        )

    sensors = {
        "force_rear": object_sensor(contacts["rear"], ovt.Force),
        "contact_rear": body_sensor("upper", rear_point, ovt.Position),
        "upper_rotation": body_sensor("upper", ref_points["upper"], ovt.RotationMatrix),
        "force_axle": object_sensor(contacts["axle"], ovt.ForceLocal),
    }
    for side in ("left", "right"):
        sensors[f"force_{side}"] = object_sensor(contacts[side], ovt.ForceLocal)
        sensors[f"contact_{side}"] = object_sensor(contacts[side], ovt.Position)
        sensors[f"stroke_{side}"] = object_sensor(drives[f"stroke_{side}"], ovt.Force)
        sensors[f"screw_{side}"] = object_sensor(joints[side], ovt.ForceLocal)
    if diagnostics:
        sensors["upper_angular_velocity"] = body_sensor("upper", ref_points["upper"], ovt.AngularVelocity)
        sensors["origin_velocity"] = body_sensor("upper", np.zeros(3), ovt.Velocity)
        sensors["contact_axle"] = object_sensor(contacts["axle"], ovt.Position)

    mbs.Assemble()
    offsets = {name: values.tolist() for name, values in drive.items()}
    return ReplayModel(
        system_container=sc,
        mbs=mbs,
        dt_s=dt,
        n_samples=n,
        preroll_steps=pre,
        time_s=np.asarray(traj.time_s, float).copy(),
        bodies=bodies,
        drives=drives,
        contacts=contacts,
        sensors=sensors,
        track_m=b,
        _offsets=offsets,
    )


def replay(traj, robot, settings: ReplaySettings | None = None, progress=None) -> pd.DataFrame:
    """Contact forces of the robot replaying ``traj``, from the exudyn model.

    Parameters
    ----------
    traj : Trajectory
        Prescribed motion on a uniform grid (see :mod:`zmp_analysis.dynamics.kinematics`).
    robot : Robot
        Robot description.
    settings : ReplaySettings, optional
        Solver settings; default ``ReplaySettings()``.
    progress : callable, optional
        Called with the fraction done (0..1) during the solve.

    Returns
    -------
    pandas.DataFrame
        One row per trajectory sample (columns :data:`RESULT_COLUMNS`), robot
        frame (x forward, y left), forces on the robot from the floor [N]:
        ``time_s`` [s]; normal forces ``fz_left_N``, ``fz_right_N``,
        ``fz_rear_N`` (positive pushing up); friction forces ``fx_left_N``,
        ``fy_left_N``, ``fx_right_N``, ``fy_right_N`` (the axle's lateral force
        ``fy_front_N`` split evenly, see the module notes) and ``fy_front_N``; contact points ``contact_{left,right,rear}_{x,y}_m``
        [m]; the ball-screw axial forces ``actuator_force_left_N``,
        ``actuator_force_right_N`` [N] (positive pushing the body up, even
        lateral split), ``tau_id_Nm`` = (b/2)(F_L − F_R) [N m] (paper Eq. 1),
        the force of the upper body on each leg at its screw joint
        ``joint_{left,right}_f{x,y,z}_N`` [N]; and ``roll_model_rad``, the
        roll of the model's upper body [rad].

    Raises
    ------
    SolverError
        If the solver fails; the message gives the time and the reason.
    """
    settings = settings or ReplaySettings()
    model = build_model(robot, traj, preroll_steps=settings.preroll_steps)
    return model.run(settings, progress=progress)


# State handed to forked workers of replay_parallel (inherited, not pickled).
_PARALLEL: dict = {}


def _replay_part(index: int) -> pd.DataFrame:
    traj, robot, settings, parts, progress = (
        _PARALLEL[k] for k in ("traj", "robot", "settings", "parts", "progress")
    )
    start, keep, stop = parts[index]

    def report(fraction: float) -> None:
        progress[index] = fraction

    out = replay(traj.slice(start, stop), robot, settings, progress=report)
    return out.iloc[keep - start :].reset_index(drop=True)


def replay_parallel(traj, robot, jobs: int, settings: ReplaySettings | None = None, progress=None) -> pd.DataFrame:
    """:func:`replay` with the trajectory cut into ``jobs`` parts replayed side by side.

    Part k keeps samples ``[a_k, a_{k+1})`` and is replayed from
    ``a_k − MID_LOG_WARMUP_STEPS`` (after its own pre-roll), the warm-up rows
    dropped; the first part starts at the first sample like :func:`replay`. The
    kinematics are the whole trajectory's, so the parts join seamlessly: they
    differ from one replay by the Newton tolerance (see the tests). Each part runs
    in a forked process (the trajectory and robot are inherited, not copied);
    with one job, a trajectory too short for two parts of
    :data:`MIN_SAMPLES_PER_PART`, or no ``fork`` start method, it is :func:`replay`.

    Parameters
    ----------
    traj, robot, settings, progress
        As for :func:`replay`; ``progress`` gets the mean fraction of the parts.
    jobs : int
        Number of parts and processes (>= 1).

    Returns
    -------
    pandas.DataFrame
        As :func:`replay`.
    """
    import multiprocessing as mp
    import os
    from concurrent.futures import ProcessPoolExecutor

    if int(jobs) != jobs or jobs < 1:
        raise ValueError(f"replay_parallel: jobs must be an integer >= 1, got {jobs!r}")
    n = len(traj)
    jobs = min(int(jobs), max(1, n // MIN_SAMPLES_PER_PART))
    if jobs == 1 or "fork" not in mp.get_all_start_methods():
        return replay(traj, robot, settings, progress=progress)
    settings = settings or ReplaySettings()
    bounds = np.linspace(0, n, jobs + 1).round().astype(int)
    parts = [(max(0, int(a) - MID_LOG_WARMUP_STEPS), int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]
    from concurrent.futures import FIRST_EXCEPTION, wait

    from zmp_analysis.io.files import forking, init_worker, raise_if_interrupted, stop_processes

    ctx = mp.get_context("fork")
    shared = ctx.Array("d", jobs, lock=False)
    _PARALLEL.update(traj=traj, robot=robot, settings=settings, parts=parts, progress=shared)
    # Workers ignore Ctrl-C and end with this process (init_worker); on any
    # exception here, KeyboardInterrupt and SIGTERM included, they are
    # terminated at once instead of being waited for.
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=init_worker, initargs=(os.getpid(),))
    try:
        with forking():  # submit() starts the worker processes
            futures = [pool.submit(_replay_part, k) for k in range(jobs)]
        while True:
            raise_if_interrupted()
            _done, running = wait(futures, timeout=0.2, return_when=FIRST_EXCEPTION)
            if progress is not None:
                progress(float(np.mean(shared[:])))
            if not running or any(f.done() and f.exception() is not None for f in futures):
                break
        results = [f.result() for f in futures]
    except BaseException:
        processes = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        stop_processes(processes)
        raise
    else:
        pool.shutdown(wait=True)
    finally:
        _PARALLEL.clear()
    if progress is not None:
        progress(1.0)
    out = pd.concat(results, ignore_index=True)
    out["time_s"] = np.asarray(traj.time_s, float)
    return out
