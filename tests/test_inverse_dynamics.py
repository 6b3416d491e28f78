"""exudyn's inverse dynamics per sample (solver "exudyn") against independent references.

References: the Newton–Euler path (shares only the robot description and the
trajectory), exudyn's own constraint equations and output variables (for the
prescribed states and the mapping of the multipliers), and the time-integrated
replay (for a robot whose wheels are unbalanced, which Newton–Euler does not model).
"""

from pathlib import Path

import numpy as np
import pytest

import exudyn as exu
import zmp_analysis as za
from zmp_analysis.analysis import chunks, pipeline
from zmp_analysis.dynamics import kinematics, newton_euler, replay, zmp
from zmp_analysis.dynamics.replay import inverse

LOGS = Path(__file__).resolve().parent.parent / "logs"
LOG_NAMES = sorted(p.name for p in LOGS.glob("*.csv"))
FZ = ["fz_left_N", "fz_right_N", "fz_rear_N"]
#: Columns both solvers determine (the lateral split and the contact points aside).
FORCES = FZ + ["fx_left_N", "fx_right_N", "fy_front_N", "actuator_force_left_N", "actuator_force_right_N",
               "tau_id_Nm", "joint_left_fx_N", "joint_left_fy_N", "joint_left_fz_N", "joint_right_fx_N",
               "joint_right_fy_N", "joint_right_fz_N"]


@pytest.fixture(scope="module")
def robot():
    return za.load_robot()


_TRAJ = {}


def _traj(name, robot):
    if name not in _TRAJ:
        _TRAJ[name] = kinematics.prescribe(za.read_log(LOGS / name), robot, cutoff_hz=5.0)
    return _TRAJ[name]


def _window(traj, samples=2000):
    """The ``samples`` around the largest roll acceleration (the hardest part of a log)."""
    k = int(np.argmax(np.abs(traj.roll_acc_rad_s2)))
    a = max(0, min(len(traj) - samples, k - samples // 2))
    return traj.slice(a, a + samples)


def _check_against_newton_euler(traj, robot):
    info = {}
    ex = replay.inverse_dynamics(traj, robot, info=info)
    ne = newton_euler.solve(traj, robot)
    # Both are exact for the prescribed motion: what is left is round-off and
    # the wheels' centres of mass, 7e-10 m off the hubs in the bundled robot
    # (Newton–Euler puts them on the hubs): m e φ'² ≈ 1.5 kg · 7e-10 m ·
    # 125 rad²/s² ≈ 1.3e-7 N at the turning logs' spin rates (measured 2.1e-7 N
    # for Σfz, 1.9e-11 m for zmp_y). 1e-9 m and 1e-6 N are the acceptance figures.
    dz = np.abs(zmp.zmp_frame(ex)["zmp_y_m"] - zmp.zmp_frame(ne)["zmp_y_m"]).max()
    dsum = np.abs(ex[FZ].sum(axis=1) - ne[FZ].sum(axis=1)).max()
    assert dz <= 1e-9, dz
    assert dsum <= 1e-6, dsum
    # Every determinate force and τ_id to the same 1e-6 N (N m).
    for c in FORCES:
        assert np.abs(ex[c] - ne[c]).max() <= 1e-6, c
    # The contact points as exudyn's rolling disc puts them (at ±b/(2 cos θ)).
    for c in ("contact_left_y_m", "contact_right_y_m", "contact_left_x_m", "contact_rear_x_m", "contact_rear_y_m"):
        assert np.abs(ex[c] - ne[c]).max() <= 1e-12, c
    assert np.abs(ex["roll_model_rad"] - traj.roll_rad).max() <= 1e-12
    return info


@pytest.mark.parametrize("name", LOG_NAMES)
def test_agrees_with_newton_euler_on_each_bundled_log(robot, name):
    # 2 s around each log's largest roll acceleration; the whole log for the
    # turning log (tolerances in _check_against_newton_euler).
    traj = _traj(name, robot)
    info = _check_against_newton_euler(traj if name == "turning_default.csv" else _window(traj), robot)
    assert info["pose"] == "frozen" and info["degree"] > 0, info


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in LOG_NAMES if n != "turning_default.csv"])
def test_agrees_with_newton_euler_on_each_whole_bundled_log(robot, name):
    _check_against_newton_euler(_traj(name, robot), robot)


def test_frozen_and_true_pose_agree(robot):
    # The true pose moves, heads and turns the wheels as the log does; the
    # frozen pose keeps the robot at the origin with wheel angles 0. On the
    # flat floor with these wheels they differ by at most the unbalance bound
    # of frozen_pose_check (2.5e-7 N here) and round-off; 1e-6 N, 1e-9 m as above.
    traj = _window(_traj("turning_default.csv", robot), 1500)
    assert abs(traj.yaw_rad[-1] - traj.yaw_rad[0]) > 0.1 and np.abs(traj.wheel_left_rad).max() > 1.0
    info_f, info_t = {}, {}
    frozen = replay.inverse_dynamics(traj, robot, info=info_f)
    true = replay.inverse_dynamics(traj, robot, pose="true", info=info_t)
    assert (info_f["pose"], info_t["pose"]) == ("frozen", "true")
    for c in FORCES:
        assert np.abs(frozen[c] - true[c]).max() <= 1e-6, c
    assert np.abs(zmp.zmp_frame(frozen)["zmp_y_m"] - zmp.zmp_frame(true)["zmp_y_m"]).max() <= 1e-9


def _unbalanced(robot):
    hub = np.asarray(robot.wheel_hub_m("left"), float)
    return robot.with_payload(0.05, hub + np.array([0.03, 0.0, 0.0]), body="wheel_left", name="valve_weight")


def test_fallback_to_the_true_pose_on_an_unbalanced_wheel(robot):
    traj = _window(_traj("turning_default.csv", robot), 600)
    heavy = _unbalanced(robot)
    ok, reason = inverse.frozen_pose_check(heavy, traj)
    assert not ok and reason.startswith("wheel_left is not axisymmetric") and "true pose" in reason, reason
    # An inertia that differs between diameters, the centre of mass on the hub.
    hub = np.asarray(robot.wheel_hub_m("right"), float)
    lopsided = robot.with_payload(0.01, hub, inertia_kgm2=np.diag([1.0e-3, 1.2e-3, 0.5e-3]), body="wheel_right")
    ok, reason = inverse.frozen_pose_check(lopsided, traj)
    assert not ok and reason.startswith("wheel_right"), reason
    # The bundled robot passes, and so does the unbalanced one standing still
    # (a wheel that does not turn has no phase to get wrong).
    assert inverse.frozen_pose_check(robot, traj)[0]
    still = _window(_traj("push_default.csv", robot), 300)
    assert np.abs(still.wheel_left_rad_s).max() == 0.0 and inverse.frozen_pose_check(heavy, still)[0]

    info = {}
    ex = replay.inverse_dynamics(traj, heavy, info=info)
    assert info["pose"] == "true" and info["reason"].startswith("wheel_left is not axisymmetric"), info
    # Reference: the time-integrated replay of the same robot, which turns the
    # wheel with its unbalance as any time integration does. They agree to the
    # integrator's accuracy (1e-5 m, docs/accuracy.md) ...
    dyn = replay.replay(traj, heavy)
    z_ex, z_dyn = zmp.zmp_frame(ex)["zmp_y_m"], zmp.zmp_frame(dyn)["zmp_y_m"]
    assert np.abs(z_ex - z_dyn).max() <= 1e-5
    # ... while the unbalance (0.05 kg at 3 cm, ~0.2 N at 11 rad/s) is far
    # above it, so the test would see a solver that ignored it: Newton–Euler
    # puts the wheel's centre of mass on the hub.
    ne = newton_euler.solve(traj, heavy)
    assert np.abs(ex["fz_left_N"] - ne["fz_left_N"]).max() > 0.05
    assert np.abs(ex["fz_left_N"] - dyn["fz_left_N"]).max() <= 1e-2


def test_strokes_not_the_antisymmetric_pair_use_the_true_pose(robot):
    traj = _window(_traj("turning_default.csv", robot), 50)
    traj.actuator_left_m = traj.actuator_left_m + 1e-6
    ok, reason = inverse.frozen_pose_check(robot, traj)
    assert not ok and "antisymmetric" in reason, reason


def test_prescribed_states_satisfy_exudyns_constraints(robot):
    # The states come from the trajectory's own formulas; exudyn's constraint
    # equations of the builder's model must vanish there, at position and
    # velocity level, in the true pose (moving, heading, wheels turned).
    # Round-off of O(1) coordinates: 1e-12.
    traj = _window(_traj("turning_default.csv", robot), 200)
    model = inverse.InverseModel(robot)
    _states, q, q_t, _q_tt = model.coordinates(traj, frozen=False)
    mbs, solver, n = model.mbs, model.solver, model.n_ode2
    drives = model.builder.drives
    worst = 0.0
    for k in (0, 77, 199):
        for side in ("left", "right"):
            mbs.SetObjectParameter(drives[f"stroke_{side}"], "offset", float(getattr(traj, f"actuator_{side}_m")[k]))
            mbs.SetObjectParameter(drives[f"wheel_{side}"], "offset", float(getattr(traj, f"wheel_{side}_rad_s")[k]))
        model.set_state(q[k], q_t[k])
        solver.ComputeAlgebraicEquations(mbs, False)
        worst = max(worst, float(np.abs(solver.GetSystemResidual()[n:]).max()))
    assert worst <= 1e-12, worst


def test_multipliers_map_to_exudyns_outputs(robot):
    # The joints' outputs as exudyn computes them from the multipliers (set as
    # the system's AE coordinates) against the mapping inverse_dynamics uses.
    traj = _window(_traj("turning_default.csv", robot), 20)
    model = inverse.InverseModel(robot)
    states, q, q_t, q_tt = model.coordinates(traj, frozen=False)
    lam = model.solve_exact(q, q_t, q_tt)
    data = model.sensor_data(lam, states)
    ovt, b = exu.OutputVariableType, model.builder
    items = {"force_left": (b.contacts["left"], ovt.ForceLocal), "force_right": (b.contacts["right"], ovt.ForceLocal),
             "force_axle": (b.contacts["axle"], ovt.ForceLocal), "force_rear": (b.contacts["rear"], ovt.Force),
             "stroke_left": (b.drives["stroke_left"], ovt.Force), "screw_right": (b.joints["right"], ovt.ForceLocal),
             "contact_left": (b.contacts["left"], ovt.Position), "contact_right": (b.contacts["right"], ovt.Position)}
    for k in (0, 13):
        model.set_state(q[k], q_t[k])
        model.mbs.systemData.SetAECoordinates(list(lam[k]), exu.ConfigurationType.Current)
        for name, (obj, kind) in items.items():
            got = np.asarray(model.mbs.GetObjectOutput(obj, kind), float)
            np.testing.assert_allclose(data[name][k, 1:], got, rtol=0, atol=1e-12, err_msg=name)


def test_samples_are_independent(robot):
    # A slice solves to the same forces as those samples of the whole: no
    # warm-up, no history. Each solve interpolates over its own roll range,
    # so the two differ by round-off only (1e-10 N of ~200 N).
    traj = _traj("turning_default.csv", robot)
    whole = replay.inverse_dynamics(traj, robot)
    part = replay.inverse_dynamics(traj.slice(4000, 4300), robot)
    one = replay.inverse_dynamics(traj.slice(5000, 5001), robot)
    for c in FORCES:
        assert np.abs(part[c].to_numpy() - whole[c].to_numpy()[4000:4300]).max() <= 1e-10, c
        assert abs(one[c].iloc[0] - whole[c].iloc[5000]) <= 1e-10, c


def test_parts_over_processes_equal_one_pass(robot):
    # replay_jobs=2 with inverse dynamics: two parts without warm-up (samples
    # independent), equal to one pass to round-off as above. A 12 s log is
    # not worth a second process by default; the test asks for parts of 2000.
    traj = _traj("turning_default.csv", robot)
    assert replay.MIN_SAMPLES_PER_INVERSE_PART > len(traj)
    parts = replay.plan_parts(len(traj), 2, warmup_steps=0, min_part_samples=2000)
    assert [(p.start, p.keep) for p in parts] == [(0, 0), (6000, 6000)]
    one = replay.inverse_dynamics(traj, robot)
    two = replay.replay_parallel(traj, robot, 2, method="inverse", min_part_samples=2000)
    assert len(two) == len(one)
    np.testing.assert_array_equal(two["time_s"].to_numpy(), one["time_s"].to_numpy())
    for c in FORCES:
        assert np.abs(two[c] - one[c]).max() <= 1e-10, c


def test_solver_names_and_warm_up(robot):
    assert pipeline.SOLVERS == ("exudyn", "exudyn-dynamic", "newton-euler")
    assert pipeline.AnalysisOptions().solver == "exudyn"
    # Only the time integration needs a warm-up before a chunk's first sample.
    assert chunks.warmup_steps("exudyn") == 0 and chunks.warmup_steps("newton-euler") == 0
    assert chunks.warmup_steps("exudyn-dynamic") == replay.MID_LOG_WARMUP_STEPS
    # exudyn-dynamic is the time-integrated replay, unchanged, and still within
    # 1e-5 m of Newton–Euler (its integration error; docs/accuracy.md).
    traj = _traj("turning_default.csv", robot).slice(3500, 4500)
    dyn = chunks.solve(traj, robot, "exudyn-dynamic")
    np.testing.assert_array_equal(dyn.to_numpy(), replay.replay(traj, robot).to_numpy())
    ne = newton_euler.solve(traj, robot)
    assert np.abs(zmp.zmp_frame(dyn)["zmp_y_m"] - zmp.zmp_frame(ne)["zmp_y_m"]).max() <= 1e-5
    ex = chunks.solve(traj, robot, "exudyn")
    np.testing.assert_array_equal(ex.to_numpy(), replay.inverse_dynamics(traj, robot).to_numpy())


def test_chunked_analysis_equals_one_pass(robot):
    # A long-log analysis in chunks of 3000 samples (the last chunk a single
    # sample) against one pass: the chunked kinematics differ from one pass by
    # their own round-off, which Newton–Euler shows as well; exudyn's inverse
    # dynamics may add only round-off to it (1e-12 m). A dropped or shifted
    # row would be off by millimetres.
    log = za.read_log(LOGS / "turning_default.csv")
    ts = {}
    for solver in ("exudyn", "newton-euler"):
        options = pipeline.AnalysisOptions(solver=solver, cutoff_hz=5.0)
        one = pipeline.analyze(log, robot=robot, options=options).timeseries
        cut = pipeline.analyze(log, robot=robot, options=options, chunk_samples=3000).timeseries
        assert len(cut) == len(one)
        ts[solver] = (one, cut)
    kinematic = np.abs(ts["newton-euler"][1]["zmp_y_m"] - ts["newton-euler"][0]["zmp_y_m"]).max()
    chunked = np.abs(ts["exudyn"][1]["zmp_y_m"] - ts["exudyn"][0]["zmp_y_m"]).max()
    assert chunked <= kinematic + 1e-12, (chunked, kinematic)


def test_mirror_image_log_gives_mirror_image_forces(robot):
    # Reflection y -> -y of the turning log (roll, its rate, τ and the yaw
    # negated through the swapped wheel rates and strokes): the ZMP must be
    # mirrored and the front normal forces exchanged. The model is symmetric
    # and the roll interpolant's nodes are too, so round-off only: 1e-10 m and
    # 1e-8 N on ~200 N.
    from zmp_analysis.io.logfile import LogData

    log = za.read_log(LOGS / "turning_default.csv")
    df = log.samples.copy()
    for col in df.columns:
        if col in ("roll_rad", "roll_rate_rad_s", "tau_Nm") or col.startswith("true_roll") or col in (
                "true_yaw_rate_rad_s", "true_tau_friction_Nm", "true_force_lateral_N"):
            df[col] = -df[col]
    for left, right in (("wheel_left_rad_s", "wheel_right_rad_s"), ("actuator_left_m", "actuator_right_m")):
        if left in df.columns:
            df[left], df[right] = log.samples[right].to_numpy(), log.samples[left].to_numpy()
    mirrored = LogData(df, dict(log.metadata), None)
    a = replay.inverse_dynamics(kinematics.prescribe(log, robot, cutoff_hz=5.0).slice(3000, 6000), robot)
    b = replay.inverse_dynamics(kinematics.prescribe(mirrored, robot, cutoff_hz=5.0).slice(3000, 6000), robot)
    za_, zb = zmp.zmp_frame(a), zmp.zmp_frame(b)
    assert np.abs(za_["zmp_y_m"]).max() > 1e-3  # the ZMP does move sideways
    np.testing.assert_allclose(zb["zmp_y_m"], -za_["zmp_y_m"], rtol=0, atol=1e-10)
    np.testing.assert_allclose(b["fz_left_N"], a["fz_right_N"], rtol=0, atol=1e-8)
    np.testing.assert_allclose(b["fz_rear_N"], a["fz_rear_N"], rtol=0, atol=1e-8)
    np.testing.assert_allclose(b["tau_id_Nm"], -a["tau_id_Nm"], rtol=0, atol=1e-8)
