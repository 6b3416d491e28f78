"""Kinematic replay of a trajectory through an exudyn multibody model.

This package is the only place that imports exudyn (and ``import
zmp_analysis`` does not import it). It builds a constrained multibody model of
the robot and reads the floor reaction forces as its constraint forces
(Lagrange multipliers), in one of two ways: :func:`inverse_dynamics` solves
exudyn's equations of motion at each sample of the prescribed motion for the
multipliers (the ``exudyn`` solver); :func:`replay` prescribes the motion
through drives and integrates it in time (the ``exudyn-dynamic`` solver).

Modules, in the order a replay uses them:

:mod:`~zmp_analysis.dynamics.replay.settings`
    :class:`ReplaySettings` (the solver settings, each with its reason) and the
    constants the callers share.
:mod:`~zmp_analysis.dynamics.replay.drive`
    The drive over the pre-roll and the trajectory, and the consistent start.
:mod:`~zmp_analysis.dynamics.replay.model`
    The bodies, joints, drives, contacts and sensors (:func:`build_model`) and
    the integration (:meth:`ReplayModel.run`).
:mod:`~zmp_analysis.dynamics.replay.states`, :mod:`~zmp_analysis.dynamics.replay.inverse`
    Every body's state at every sample, and :func:`inverse_dynamics` from it.
:mod:`~zmp_analysis.dynamics.replay.results`
    The robot-frame forces from the sensors' stored data.
:mod:`~zmp_analysis.dynamics.replay.run`, :mod:`~zmp_analysis.dynamics.replay.parallel`
    :func:`replay` of a whole trajectory, :func:`replay_parallel` in parts
    side by side.

How the model relates to the Newton–Euler path: ``docs/model.md`` ("How the
reaction forces are computed"); what accuracy it reaches: ``docs/accuracy.md``.
"""

from zmp_analysis.dynamics.replay.inverse import frozen_pose_check, inverse_dynamics
from zmp_analysis.dynamics.replay.model import ReplayModel, build_model
from zmp_analysis.dynamics.replay.parallel import ReplayPart, plan_parts, replay_parallel
from zmp_analysis.dynamics.replay.run import replay
from zmp_analysis.dynamics.replay.settings import (
    MID_LOG_WARMUP_STEPS,
    MIN_SAMPLES_PER_INVERSE_PART,
    MIN_SAMPLES_PER_PART,
    RESULT_COLUMNS,
    ReplaySettings,
)

__all__ = [
    "RESULT_COLUMNS",
    "MID_LOG_WARMUP_STEPS",
    "MIN_SAMPLES_PER_PART",
    "MIN_SAMPLES_PER_INVERSE_PART",
    "ReplaySettings",
    "ReplayModel",
    "build_model",
    "replay",
    "inverse_dynamics",
    "frozen_pose_check",
    "replay_parallel",
    "ReplayPart",
    "plan_parts",
]
