"""The exudyn model of the robot driven by one trajectory: :func:`build_model` and :class:`ReplayModel`.

:func:`build_model` checks the inputs, extends the drive over the pre-roll,
computes the consistent start (:mod:`~zmp_analysis.dynamics.replay.drive`) and
adds the model's items step by step (:mod:`~zmp_analysis.dynamics.replay.builder`,
which describes the model); :meth:`ReplayModel.run` integrates it with the
settings of :class:`~zmp_analysis.dynamics.replay.ReplaySettings` and returns
the forces of :mod:`~zmp_analysis.dynamics.replay.results`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import pandas as pd

import exudyn as exu

from zmp_analysis.dynamics.replay.builder import ModelBuilder, RobotGeometry
from zmp_analysis.dynamics.replay.drive import body_starts, check_trajectory, extended_drive, substep_trajectory
from zmp_analysis.dynamics.replay.results import forces_from_sensors
from zmp_analysis.dynamics.replay.settings import ReplaySettings
from zmp_analysis.errors import SolverError
from zmp_analysis.model import BODIES, GRAVITY_M_S2

__all__ = ["ReplayModel", "build_model"]

SIDES = ("left", "right")


@dataclass
class ReplayModel:
    """An assembled exudyn model of the robot driven by one trajectory.

    Build it with :func:`build_model`; :meth:`run` integrates it once.

    The model starts ``preroll_steps`` steps before the first sample, on a
    third-order Taylor extension of the trajectory backwards in time (see
    :func:`build_model`); those rows are integrated but not returned. It takes
    ``substeps`` steps per sample and returns the samples' rows.

    Attributes
    ----------
    system_container : exudyn.SystemContainer
        Owner of the system (keep it alive while using ``mbs``).
    mbs : exudyn.MainSystem
        The multibody system.
    dt_s : float
        The trajectory's sample step [s].
    n_samples : int
        Number of trajectory samples (rows of the result).
    preroll_steps : int
        Steps integrated before the first sample.
    time_s : (n,) float
        The trajectory's sample times [s]. exudyn's time is 0 at the start of
        the pre-roll, so sample ``k`` is solved at ``preroll_steps * step_s + k dt_s``.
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
    track_m : float
        Wheel track b [m].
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
    substeps: int = 1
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
            See :func:`~zmp_analysis.dynamics.replay.replay`.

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
        last = self.preroll_steps + (self.n_samples - 1) * self.substeps  # the last step's index = number of steps
        state = {"step": 0, "error": None}
        mbs.SetPreStepUserFunction(self._pre_step_function(last, int(settings.progress_every_steps), progress, state))
        sim = settings.simulation_settings(last, self.step_s)
        solver = exu.MainSolverImplicitSecondOrder()
        start = time.perf_counter()
        try:
            ok = solver.SolveSystem(mbs, sim)
        except Exception as exc:  # exudyn raises its own errors from inside a step
            if state["error"] is not None:
                raise state["error"] from None
            reason = " ".join(str(exc).split()) or type(exc).__name__
            raise SolverError(f"exudyn replay failed {self._where(state['step'] * self.step_s)}: {reason}") from exc
        finally:
            # The closure holds mbs and mbs holds the closure: a reference cycle
            # through exudyn that Python's collector cannot see, which kept every
            # model alive. Dropping the function breaks it.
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
            name: np.asarray(mbs.GetSensorStoredData(idx))[first::self.substeps] for name, idx in self.sensors.items()
        }
        return forces_from_sensors(self.sensor_data, self.time_s, self.track_m)

    def _pre_step_function(self, last: int, every: int, progress, state: dict):
        """exudyn's pre-step user function: the four drive offsets of the step about to be solved.

        It records the step in ``state["step"]``; an exception of ``progress``
        goes to ``state["error"]`` and stops the solve (exudyn cannot carry it).
        """
        dt = self.step_s
        offsets = [(self.drives[name], self._offsets[name]) for name in self._offsets]
        set_parameter = self.mbs.SetObjectParameter

        def pre_step(mbs_, t):
            # exudyn calls this with t = END of the step about to be solved,
            # so the step ends at step round(t / dt).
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

        return pre_step

    @property
    def step_s(self) -> float:
        """The time integration's step [s]: ``dt_s / substeps``."""
        return self.dt_s / self.substeps

    def _where(self, exudyn_time_s: float) -> str:
        """'at t = ... s (sample k of n)' for an exudyn time [s]."""
        k = int(round(exudyn_time_s / self.step_s)) - self.preroll_steps
        t = float(self.time_s[0]) + k * self.step_s
        if k < 0:
            return f"at t = {t:.6g} s (pre-roll step {k + self.preroll_steps} of {self.preroll_steps})"
        return f"at t = {t:.6g} s (sample {-(-k // self.substeps)} of {self.n_samples})"


def _failure_reason(solver) -> str:
    """What exudyn's solver reports about a failed step, in one line."""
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


def _check_preroll(preroll_steps) -> int:
    if preroll_steps is None:
        preroll_steps = ReplaySettings().preroll_steps
    if int(preroll_steps) != preroll_steps or preroll_steps < 0:
        raise ValueError(f"replay: preroll_steps must be an integer >= 0, got {preroll_steps!r}")
    return int(preroll_steps)


def build_model(
    robot,
    traj,
    preroll_steps: int | None = None,
    graphics: bool = False,
    diagnostics: bool = False,
    gravity_m_s2: float = GRAVITY_M_S2,
    substeps: int | None = None,
) -> ReplayModel:
    """Build and assemble the exudyn model of ``robot`` driven by ``traj``.

    Parameters
    ----------
    robot : Robot
        Robot description: ``body_mass(body)`` for the bodies of
        :data:`~zmp_analysis.model.BODIES`; ``wheel_radius_m``, ``track_m``,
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
    substeps : int, optional
        Time-integration steps per sample (default ``ReplaySettings().substeps``);
        between the samples the drive follows
        :func:`~zmp_analysis.dynamics.replay.drive.substep_trajectory`.

    Returns
    -------
    ReplayModel
    """
    n = check_trajectory(traj)
    geo = RobotGeometry.of(robot)
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    builder = ModelBuilder(mbs)
    pre = _check_preroll(preroll_steps)
    if substeps is None:
        substeps = ReplaySettings().substeps
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"replay: substeps must be an integer >= 1, got {substeps!r}")
    steps = substep_trajectory(traj, int(substeps))
    drive, start = extended_drive(steps, pre)
    starts = body_starts(steps, drive, start, geo.reference_points(), geo.wheel_radius_m, geo.track_m)

    parts_by_body: dict[str, list] = {}
    if graphics:
        for part in getattr(robot, "parts", ()):
            parts_by_body.setdefault(part.body, []).append(part)
    for name in BODIES:
        builder.add_body(name, geo.mass[name], starts[name], parts_by_body.get(name, ()), gravity_m_s2)
    for side in SIDES:
        builder.add_screw(side, geo.screw_points_m[side], float(drive[f"stroke_{side}"][0]))
        builder.add_wheel(side, geo.hubs_m[side], drive[f"wheel_{side}"][0], geo.wheel_radius_m)
    builder.add_axle_lateral(0.5 * (geo.hubs_m["left"] + geo.hubs_m["right"]), geo.wheel_radius_m)
    rear_point = np.array([geo.rear_contact_x_m, 0.0, 0.0])
    builder.add_rear(rear_point)
    sensors = builder.add_sensors(rear_point, diagnostics)

    mbs.Assemble()
    return ReplayModel(
        system_container=sc,
        mbs=mbs,
        dt_s=float(traj.dt_s),
        n_samples=n,
        preroll_steps=pre,
        time_s=np.asarray(traj.time_s, float).copy(),
        bodies=builder.bodies,
        drives=builder.drives,
        contacts=builder.contacts,
        sensors=sensors,
        track_m=geo.track_m,
        _offsets={name: values.tolist() for name, values in drive.items()},
        substeps=int(substeps),
    )
