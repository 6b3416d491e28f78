"""exudyn replay against the independent Newton–Euler path on the bundled logs.

The two share only the robot description and the prescribed trajectory: exudyn
solves the constraint forces of the multibody model (rolling-disc and normal
contacts), Newton–Euler sums the momentum rates of the bodies in closed form.
"""

from pathlib import Path

import numpy as np
import pytest

import zmp_analysis as za
from zmp_analysis.dynamics import kinematics, newton_euler, replay, zmp

LOGS = Path(__file__).resolve().parent.parent / "logs"


@pytest.fixture(scope="module")
def robot():
    return za.load_robot()


def _both(log_name, robot, start_s=None, stop_s=None):
    traj = kinematics.prescribe(za.read_log(LOGS / log_name), robot, cutoff_hz=5.0)
    if start_s is not None:
        i0, i1 = np.searchsorted(traj.time_s, [start_s, stop_s])
        traj = traj.slice(i0, i1)
    return traj, replay.replay(traj, robot), newton_euler.solve(traj, robot)


def test_turning_log_exudyn_matches_newton_euler(robot):
    # Acceptance: max |Δ zmp_y| <= 1e-5 m and max |Δ Σfz| <= 1e-3 N on the
    # whole bundled turning log. The residual differences come from the
    # generalized-alpha discretisation of the prescribed accelerations (O(h²) on
    # signals filtered at 5 Hz, three steps per sample) and the Newton tolerance.
    traj, ex, ne = _both("turning_default.csv", robot)
    zx, zn = zmp.zmp_frame(ex), zmp.zmp_frame(ne)
    assert np.abs(zx["zmp_y_m"] - zn["zmp_y_m"]).max() <= 1e-5
    cols = ["fz_left_N", "fz_right_N", "fz_rear_N"]
    assert np.abs(ex[cols].sum(axis=1) - ne[cols].sum(axis=1)).max() <= 1e-3
    # Per wheel, the normal forces agree to 0.01 N of ~160 N (same discretisation
    # argument; the split between wheels is determinate with three contacts).
    for c in cols:
        assert np.abs(ex[c] - ne[c]).max() <= 1e-2, c
    # The longitudinal forces, determinate as well, to 0.01 N.
    for c in ("fx_left_N", "fx_right_N"):
        assert np.abs(ex[c] - ne[c]).max() <= 1e-2, c
    # The lateral force is only determinate as the sum over both front wheels.
    assert np.abs(ex["fy_front_N"] - ne["fy_front_N"]).max() <= 1e-2
    # Ball screws: exudyn's stroke-drive multipliers against the leg+wheel
    # momentum balances, same discretisation argument (measured 6e-4 N and
    # 2.3e-4 N m); 1e-2 N and 5e-3 N m leave margin and are far below the
    # ~13 N m of hMvω in the turn.
    for c in ("actuator_force_left_N", "actuator_force_right_N"):
        assert np.abs(ex[c] - ne[c]).max() <= 1e-2, c
    assert np.abs(ex["tau_id_Nm"] - ne["tau_id_Nm"]).max() <= 5e-3
    for c in ("joint_left_fx_N", "joint_left_fy_N", "joint_left_fz_N", "joint_right_fy_N"):
        assert np.abs(ex[c] - ne[c]).max() <= 1e-2, c
    # The model's roll is the one the logged strokes give.
    assert np.abs(ex["roll_model_rad"] - traj.roll_rad).max() <= 1e-8


def test_replay_starting_in_motion_matches(robot):
    # A log cut in the middle of the turn (moving, leaning, yawing at its first
    # sample): the replay must start consistently, with no start-up transient.
    # Same tolerances as above, on a 1.5 s window.
    traj, ex, ne = _both("turning_default.csv", robot, 3.5, 5.0)
    assert traj.v_m_s[0] > 0.5 and abs(traj.yaw_rate_rad_s[0]) > 0.1
    zx, zn = zmp.zmp_frame(ex), zmp.zmp_frame(ne)
    assert np.abs(zx["zmp_y_m"] - zn["zmp_y_m"]).max() <= 1e-5
    cols = ["fz_left_N", "fz_right_N", "fz_rear_N"]
    assert np.abs(ex[cols].sum(axis=1) - ne[cols].sum(axis=1)).max() <= 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("log_name", ["turning_conventional.csv", "push_default.csv"])
def test_other_bundled_logs_agree(robot, log_name):
    # Same acceptance figures on the remaining bundled logs.
    traj, ex, ne = _both(log_name, robot)
    zx, zn = zmp.zmp_frame(ex), zmp.zmp_frame(ne)
    assert np.abs(zx["zmp_y_m"] - zn["zmp_y_m"]).max() <= 1e-5
    cols = ["fz_left_N", "fz_right_N", "fz_rear_N"]
    assert np.abs(ex[cols].sum(axis=1) - ne[cols].sum(axis=1)).max() <= 1e-3


@pytest.mark.slow
def test_friction_log_agrees_to_the_integrators_order(robot):
    # The friction log (500 Hz) carries the paper's 10 Hz dither, which the
    # 5 Hz filter passes at 1/257 of its amplitude, and starts from 0.1 rad of
    # lean with ~2 rad/s^2 of roll acceleration. Generalized-alpha's error in
    # the driven strokes' accelerations is O(h²) of their fourth derivative:
    # with one step per 2 ms sample it exceeds the acceptance figures
    # (measured 3.3e-5 m and 2.5e-3 N), with the default three it falls by
    # about 3² = 9 (measured 3.7e-6 m and 2.8e-4 N) inside them. A ratio
    # above 6 is the second order; a first-order error would give 3.
    log = za.read_log(LOGS / "friction_compensated.csv")
    cols = ["fz_left_N", "fz_right_N", "fz_rear_N"]
    traj = kinematics.prescribe(log, robot, cutoff_hz=5.0)
    ne = newton_euler.solve(traj, robot)
    zn = zmp.zmp_frame(ne)
    errors = {}
    for substeps in (1, 3):
        ex = replay.replay(traj, robot, replay.ReplaySettings(substeps=substeps))
        errors[substeps] = (np.abs(zmp.zmp_frame(ex)["zmp_y_m"] - zn["zmp_y_m"]).max(),
                            np.abs(ex[cols].sum(axis=1) - ne[cols].sum(axis=1)).max())
    assert errors[3][0] <= 1e-5 and errors[3][1] <= 1e-3
    assert errors[1][0] > 6 * errors[3][0]
