"""Mirror symmetry: a log and its mirror image give mirror-image results.

The reference is the mirror property itself. The robot is symmetric about its
x–z plane (checked first), so reflecting a log (y → −y: roll, roll rate and
roll moment negated; left and right columns swapped) must reflect the floor
reaction: ``zmp_y`` negated, ``zmp_x`` unchanged, ``fz_left`` and ``fz_right``
exchanged. A rigid model cannot say which front wheel slips sideways while the
track on the floor widens with the lean, so the result is mirror-symmetric only
if that choice is: both solvers keep the axle midpoint from slipping sideways
(constraining one wheel instead would favour one side and break the property).
"""

from pathlib import Path

import numpy as np
import pytest

import zmp_analysis as za
from zmp_analysis.dynamics import kinematics, newton_euler, zmp
from zmp_analysis.io.logfile import LogData

LOGS = Path(__file__).resolve().parent.parent / "logs"
CUTOFF_HZ = 5.0

#: Columns that change sign under y → −y (angles and rates about x, moments
#: about x, lateral forces); the yaw rate changes sign too.
NEGATED = (
    "roll_rad",
    "roll_rate_rad_s",
    "tau_Nm",
    "true_roll_rad",
    "true_roll_rate_rad_s",
    "true_yaw_rate_rad_s",
    "true_roll_rate_ref_rad_s",
    "true_tau_friction_Nm",
    "true_force_lateral_N",
)
SWAPPED = (("wheel_left_rad_s", "wheel_right_rad_s"), ("actuator_left_m", "actuator_right_m"))


def mirror(log: LogData) -> LogData:
    """The log of the mirror-image motion (reflection y → −y)."""
    df = log.samples.copy()
    for col in NEGATED:
        if col in df.columns:
            df[col] = -df[col]
    for left, right in SWAPPED:
        if left in df.columns:
            df[left], df[right] = log.samples[right].to_numpy(), log.samples[left].to_numpy()
    return LogData(df, dict(log.metadata), None)


def window(log: LogData, start_s: float, stop_s: float) -> LogData:
    """The log's rows with start_s <= t <= stop_s, as a log of its own."""
    t = log.samples["time_s"]
    df = log.samples[(t >= start_s) & (t <= stop_s)].reset_index(drop=True)
    return LogData(df, dict(log.metadata), None)


@pytest.fixture(scope="module")
def robot():
    return za.load_robot()


def solve(log, robot, solver):
    traj = kinematics.prescribe(log, robot, cutoff_hz=CUTOFF_HZ)
    if solver == "newton-euler":
        forces = newton_euler.solve(traj, robot)
    else:
        from zmp_analysis.dynamics import replay

        # exudyn: its equations solved at each sample; exudyn-dynamic: integrated in time.
        forces = replay.inverse_dynamics(traj, robot) if solver == "exudyn" else replay.replay(traj, robot)
    return traj, forces, zmp.zmp_frame(forces)


def assert_mirror_image(log, robot, solver, atol_m=1e-8, atol_N=1e-5):
    _, forces, z = solve(log, robot, solver)
    _, forces_m, z_m = solve(mirror(log), robot, solver)
    np.testing.assert_allclose(z_m["zmp_y_m"], -z["zmp_y_m"], rtol=0, atol=atol_m)
    np.testing.assert_allclose(z_m["zmp_x_m"], z["zmp_x_m"], rtol=0, atol=atol_m)
    np.testing.assert_allclose(forces_m["fz_left_N"], forces["fz_right_N"], rtol=0, atol=atol_N)
    np.testing.assert_allclose(forces_m["fz_right_N"], forces["fz_left_N"], rtol=0, atol=atol_N)
    np.testing.assert_allclose(forces_m["fz_rear_N"], forces["fz_rear_N"], rtol=0, atol=atol_N)
    np.testing.assert_allclose(forces_m["fy_front_N"], -forces["fy_front_N"], rtol=0, atol=atol_N)
    np.testing.assert_allclose(forces_m["tau_id_Nm"], -forces["tau_id_Nm"], rtol=0, atol=atol_N)
    # the property is not met trivially: the ZMP does move sideways
    assert np.abs(z["zmp_y_m"]).max() > 1e-3


def test_bundled_robot_is_symmetric(robot):
    # The mirror property needs a robot symmetric about its x–z plane. Mass
    # properties come from meshes summed in double precision: mirrored parts
    # agree to round-off, 1e-12 m and 1e-12 of the largest inertia.
    s = np.diag([1.0, -1.0, 1.0])  # reflection y → −y

    def close(a, b, scale=1.0):
        np.testing.assert_allclose(np.asarray(a, float), np.asarray(b, float), rtol=0, atol=1e-12 * scale)

    upper = robot.body_mass("upper")
    inertia_scale = float(np.abs(upper.inertia_com_kgm2).max())
    close(upper.com_m[1], 0.0)
    close(s @ upper.inertia_com_kgm2 @ s, upper.inertia_com_kgm2, inertia_scale)
    for kind in ("leg", "wheel"):
        left, right = robot.body_mass(f"{kind}_left"), robot.body_mass(f"{kind}_right")
        assert left.mass_kg == pytest.approx(right.mass_kg, rel=1e-12)
        close(s @ left.com_m, right.com_m)
        close(s @ left.inertia_com_kgm2 @ s, right.inertia_com_kgm2, inertia_scale)
    close(s @ robot.wheel_hub_m("left"), robot.wheel_hub_m("right"))
    legs = np.asarray(robot.leg_lower_m, float)
    close(s @ legs[0], legs[1])
    # the front contacts at nominal stance sit at ±b/2 under the hubs
    close(robot.wheel_hub_m("left")[1], 0.5 * robot.track_m)


def test_mirrored_trajectory_is_the_mirror_image(robot):
    # Kinematics alone: the mirror motion rolls and yaws the other way, drives
    # at the same speed, and its origin runs along the reflected path. The
    # filter and splines are linear and the drive formulas odd or even in
    # (θ, ωR − ωL), so this holds to round-off (1e-12 in each unit).
    log = za.read_log(LOGS / "turning_default.csv")
    a = kinematics.prescribe(log, robot, cutoff_hz=CUTOFF_HZ)
    b = kinematics.prescribe(mirror(log), robot, cutoff_hz=CUTOFF_HZ)
    for name, sign in (
        ("roll_rad", -1), ("roll_acc_rad_s2", -1), ("v_m_s", 1), ("accel_m_s2", 1),
        ("yaw_rate_rad_s", -1), ("yaw_rad", -1), ("x_m", 1), ("y_m", -1), ("v_lateral_m_s", -1),
    ):
        np.testing.assert_allclose(getattr(b, name), sign * getattr(a, name), rtol=0, atol=1e-12, err_msg=name)
    np.testing.assert_allclose(b.actuator_left_m, a.actuator_right_m, rtol=0, atol=1e-15)
    # the lean does change during the turn, so the track on the floor widens
    assert np.ptp(a.roll_rad) > 0.01


@pytest.mark.parametrize("log_name", ["turning_default.csv", "push_default.csv"])
def test_newton_euler_gives_mirror_image_zmp(robot, log_name):
    # Whole bundled logs (Newton–Euler takes ~0.1 s each). The solver is
    # closed-form and exactly odd in y: round-off only, so 1e-8 m and 1e-5 N
    # (on ~400 N) are loose bounds.
    assert_mirror_image(za.read_log(LOGS / log_name), robot, "newton-euler")


def test_exudyn_dynamic_gives_mirror_image_zmp(robot):
    # 1 s of the turn-in (yawing, the lean changing by 0.055 rad) through the
    # time-integrated exudyn replay, both ways. Over 1 s the two integrations
    # differ only by the Newton-tolerance noise of the multipliers (1e-10
    # relative: ~1e-9 m of ZMP, ~1e-6 N), inside 1e-8 m and 1e-5 N.
    log = window(za.read_log(LOGS / "turning_default.csv"), 3.5, 4.5)
    assert_mirror_image(log, robot, "exudyn-dynamic")


@pytest.mark.slow
@pytest.mark.parametrize("log_name", ["turning_default.csv", "push_default.csv"])
@pytest.mark.parametrize(("solver", "atol_m", "atol_N"), [
    # Each sample solved on its own, the same linear algebra both ways:
    # round-off only (measured 1.5e-16 m, 4.8e-13 N).
    ("exudyn", 1e-12, 1e-9),
    # Over a whole log the two integrations drift apart, each by at most its
    # integration error, documented against Newton-Euler as 3.3e-8 m of ZMP
    # and 3.5e-5 N of screw force on turning_default: twice that, rounded up
    # (measured 1.8e-8 m, 1.9e-5 N).
    ("exudyn-dynamic", 1e-7, 1e-4),
])
def test_exudyn_gives_mirror_image_zmp_on_whole_logs(robot, log_name, solver, atol_m, atol_N):
    # The whole bundled logs (12 s at 1 kHz, 8 s at 500 Hz).
    assert_mirror_image(za.read_log(LOGS / log_name), robot, solver, atol_m=atol_m, atol_N=atol_N)
