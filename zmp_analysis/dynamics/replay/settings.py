"""Solver settings of the exudyn replay and the constants its callers share."""

from __future__ import annotations

import math
from dataclasses import dataclass

import exudyn as exu

__all__ = [
    "RESULT_COLUMNS",
    "MID_LOG_WARMUP_STEPS",
    "MIN_SAMPLES_PER_PART",
    "MIN_SAMPLES_PER_INVERSE_PART",
    "ReplaySettings",
]

#: Samples a replay that starts inside a log (a part of
#: :func:`~zmp_analysis.dynamics.replay.replay_parallel`, a chunk of
#: :mod:`zmp_analysis.analysis.chunks`) integrates through the logged motion
#: before its first kept sample, after the model's own pre-roll. The pre-roll
#: has already removed the start-up transient (0.5**40 of it is left); the
#: warm-up lets the Newton iterations settle on the logged motion, so that what
#: remains against one replay of the whole log is the Newton-tolerance noise
#: that any replay has. It costs a small fraction of a part's steps.
MID_LOG_WARMUP_STEPS = 100

#: Shortest part worth a process of its own [samples]: below it the model
#: build, the pre-roll and the warm-up outweigh the gain.
MIN_SAMPLES_PER_PART = 2000

#: The same for the per-sample inverse dynamics, which solves a sample about
#: ten times faster than the time integration: a part shorter than this
#: costs more in starting a process and sending its rows back than it saves
#: (a 12 s log at 1 kHz took longer over two processes than in one).
MIN_SAMPLES_PER_INVERSE_PART = 50_000

#: Columns of the DataFrame returned by :func:`~zmp_analysis.dynamics.replay.replay`, in order.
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


@dataclass(frozen=True)
class ReplaySettings:
    """Solver settings of the exudyn replay, each with the reason for its value.

    Attributes
    ----------
    spectral_radius : float
        Generalized-alpha spectral radius at infinite frequency, in [0, 0.5].
        The constraint forces of a kinematically driven index-3 system carry
        a step-to-step oscillation; exudyn's default 0.9 barely damps it,
        0.5 removes it within a few steps while keeping second-order accuracy.
        (Newmark, the other index-3 scheme, was unstable on this model.)
    newton_relative_tolerance : float
        Newton relative tolerance on the residual (relative to the residual
        at the start of the step). The contact forces are Newton unknowns
        (Lagrange multipliers), so the tolerance sets their noise directly.
        With ``substeps`` steps per sample a step's starting residual is
        smaller and modified Newton can stop early on an old Jacobian: at
        1e-10 single steps of a turning log left mN of error in Σfz, 1e-12
        keeps that noise below the integration error.
    newton_absolute_tolerance : float
        Newton absolute tolerance, for steps whose residual is already tiny
        (e.g. standing still).
    newton_max_iterations : int
        Iteration limit per step before the step counts as failed (there is
        no step-size reduction: the drive is given at the fixed steps only).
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
        exudyn's dense LU or Eigen's SparseLU for the iteration matrix. The
        system is small (five bodies), so sparse LU gains nothing that
        matters, and only the dense mode adds the initial velocities' terms
        to exudyn's initial accelerations: dense it is.
    preroll_steps : int
        Steps integrated before the first sample on a Taylor extension of the
        drive (see :func:`~zmp_analysis.dynamics.replay.build_model`). The
        start-up transient of generalized-alpha (which can reach centimetres
        of ZMP for a log that starts with a roll acceleration) decays by the
        spectral radius per step; 40 steps leave 0.5^40 ~ 1e-12 of it.
    substeps : int
        Time-integration steps per sample. Generalized-alpha's error in the
        contact forces is second order in the step: at one step per sample
        it reached 3e-5 m of ZMP against the Newton–Euler solution on a log
        that starts with a sharp roll transient, at three about a ninth of that
        (each step costs the same, so three take three times as long). The
        drive between the samples: :func:`~zmp_analysis.dynamics.replay.drive.substep_trajectory`.
    progress_every_steps : int
        The progress callback is called every this many steps.
    """

    spectral_radius: float = 0.5
    newton_relative_tolerance: float = 1e-12
    newton_absolute_tolerance: float = 1e-12
    newton_max_iterations: int = 25
    modified_newton: bool = True
    modified_newton_contractivity: float = 0.5
    max_modified_newton_iterations: int = 8
    linear_solver: str = "dense"
    preroll_steps: int = 40
    substeps: int = 3
    progress_every_steps: int = 500

    def __post_init__(self) -> None:
        if not 0.0 <= self.spectral_radius <= 0.5:
            raise ValueError(f"ReplaySettings.spectral_radius: must be in [0, 0.5], got {self.spectral_radius!r}")
        for name in ("newton_relative_tolerance", "newton_absolute_tolerance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"ReplaySettings.{name}: must be finite and > 0, got {value!r}")
        for name in ("newton_max_iterations", "max_modified_newton_iterations", "substeps", "progress_every_steps"):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise ValueError(f"ReplaySettings.{name}: must be an integer >= 1, got {value!r}")
        if self.linear_solver not in ("sparse", "dense"):
            raise ValueError(f"ReplaySettings.linear_solver: must be 'sparse' or 'dense', got {self.linear_solver!r}")
        if int(self.preroll_steps) != self.preroll_steps or self.preroll_steps < 0:
            raise ValueError(f"ReplaySettings.preroll_steps: must be an integer >= 0, got {self.preroll_steps!r}")

    def simulation_settings(self, n_steps: int, dt_s: float) -> "exu.SimulationSettings":
        """exudyn ``SimulationSettings`` for ``n_steps`` fixed steps of ``dt_s`` [s].

        Fixed steps (the drive offsets are given at the step ends, see
        ``substeps``), sensors stored in memory at every step, no solution
        file, no rendering, no console output, one thread.
        """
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
