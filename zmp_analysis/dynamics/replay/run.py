"""Replay of a whole trajectory through the exudyn model, in this process."""

from __future__ import annotations

import pandas as pd

from zmp_analysis.dynamics.replay.model import build_model
from zmp_analysis.dynamics.replay.settings import ReplaySettings

__all__ = ["replay"]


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
        One row per trajectory sample (columns
        :data:`~zmp_analysis.dynamics.replay.RESULT_COLUMNS`), robot frame (x
        forward, y left), forces on the robot from the floor [N]: ``time_s``
        [s]; normal forces ``fz_left_N``, ``fz_right_N``, ``fz_rear_N``
        (positive pushing up); friction forces ``fx_left_N``, ``fy_left_N``,
        ``fx_right_N``, ``fy_right_N`` (the axle's lateral force
        ``fy_front_N`` split evenly, see :mod:`~zmp_analysis.dynamics.replay.model`)
        and ``fy_front_N``; contact points ``contact_{left,right,rear}_{x,y}_m``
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
    model = build_model(robot, traj, preroll_steps=settings.preroll_steps, substeps=settings.substeps)
    return model.run(settings, progress=progress)
