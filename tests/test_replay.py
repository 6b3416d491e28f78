"""Tests of the exudyn replay against hand-derived rigid-body references.

Every reference below is computed here with numpy from the robot's mass
properties and the prescribed motion; nothing is shared with the replay
package (or with newton_euler.py, except in the slow cross-check that names it).

The model is the paper's Fig. 17 robot: an upper body, two legs that the ball
screws move along the body z axis, and two wheels on the legs. The wheels tilt
with the body (camber). For a roll θ about the floor line through the front
contacts' midpoint the strokes are s = ±(b/2) tan θ, the tilted wheels touch
the floor at (0, ±b/(2 cos θ)), and rolling without slip gives the yaw rate
ω = r cos θ (ωR − ωL)/b.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from zmp_analysis.errors import SolverError
from zmp_analysis.dynamics.kinematics import Trajectory

replay = pytest.importorskip("zmp_analysis.dynamics.replay")

G = 9.81  # [m/s^2], the package's standard gravity
BODIES = ("upper", "leg_left", "leg_right", "wheel_left", "wheel_right")
SIGN = {"left": 1.0, "right": -1.0}
EZ = np.array([0.0, 0.0, 1.0])


# ---------------------------------------------------------------------------
# Robots
# ---------------------------------------------------------------------------
def _box_inertia(mass, size):
    a, b, c = size
    return mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])


def standin_robot():
    """A small robot with the replay's interface, independent of robot.py.

    The upper body and the legs have products of inertia and off-centre COMs
    so that no term of the model can hide behind a symmetry. Totals: 41.5 kg.
    """
    r, b, x_rear = 0.1, 0.4, -0.4
    upper_inertia = _box_inertia(33.5, (0.3, 0.35, 0.8))
    upper_inertia[0, 2] = upper_inertia[2, 0] = 0.05
    upper_inertia[0, 1] = upper_inertia[1, 0] = -0.01
    leg_inertia = _box_inertia(2.0, (0.06, 0.08, 0.25))
    leg_inertia[1, 2] = leg_inertia[2, 1] = 0.002
    wheel_inertia = np.diag([2.0 * (3 * r * r + 0.04**2) / 12, 2.0 * r * r / 2, 2.0 * (3 * r * r + 0.04**2) / 12])

    def mp(mass, com, inertia):
        return SimpleNamespace(mass_kg=mass, com_m=np.array(com, float), inertia_com_kgm2=np.array(inertia, float))

    masses = {
        "upper": mp(33.5, [-0.05, 0.005, 0.62], upper_inertia),
        "leg_left": mp(2.0, [0.01, 0.17, 0.2], leg_inertia),
        "leg_right": mp(2.0, [0.01, -0.17, 0.2], leg_inertia * np.array([[1, -1, 1], [-1, 1, -1], [1, -1, 1]])),
        "wheel_left": mp(2.0, [0.0, b / 2, r], wheel_inertia),
        "wheel_right": mp(2.0, [0.0, -b / 2, r], wheel_inertia),
    }
    return SimpleNamespace(
        name="standin",
        wheel_radius_m=r,
        track_m=b,
        rear_contact_x_m=x_rear,
        roll_axis_height_m=0.0,
        leg_lower_m=np.array([[0.0, b / 2, 0.21], [0.0, -b / 2, 0.21]]),
        body_mass=lambda body: masses[body],
        wheel_hub_m=lambda side: np.array([0.0, (b / 2) * SIGN[side], r]),
        parts=(),
    )


@pytest.fixture(scope="module", params=["standin", "pr1"])
def robot(request):
    """The stand-in above and the bundled PR1 description (robot.py)."""
    if request.param == "standin":
        return standin_robot()
    from zmp_analysis.model import load_robot

    return load_robot()


# ---------------------------------------------------------------------------
# Trajectories filled by hand
# ---------------------------------------------------------------------------
def _trajectory(robot, t, theta, theta_d, theta_dd, v, spin_difference):
    """Trajectory with roll θ(t), constant speed v and constant ωR − ωL.

    Strokes ±(b/2) tan θ with their derivatives by the chain rule; yaw rate
    r cos θ (ωR − ωL)/b; no lateral speed of the origin (the axle midpoint does
    not slip sideways; the wheels slip by ±d/dt (b/(2 cos θ)) as the track on
    the floor widens).
    """
    n = t.size
    zero = np.zeros(n)
    one = np.ones(n)
    r, b = robot.wheel_radius_m, robot.track_m
    wl = (v - 0.5 * r * spin_difference) / r
    wr = (v + 0.5 * r * spin_difference) / r
    tan, sec2 = np.tan(theta), 1.0 / np.cos(theta) ** 2
    s = 0.5 * b * tan
    s_d = 0.5 * b * sec2 * theta_d
    s_dd = 0.5 * b * (sec2 * theta_dd + 2.0 * sec2 * tan * theta_d**2)
    yaw_rate = r * np.cos(theta) * spin_difference / b
    yaw_acc = -r * np.sin(theta) * theta_d * spin_difference / b
    tau = t - t[0]
    dt = float(t[1] - t[0])
    yaw = np.concatenate([[0.0], np.cumsum(0.5 * (yaw_rate[1:] + yaw_rate[:-1]) * dt)])
    return Trajectory(
        time_s=t,
        dt_s=dt,
        cutoff_hz=None,
        roll_rad=theta,
        roll_rate_rad_s=theta_d,
        roll_acc_rad_s2=theta_dd,
        wheel_left_rad=wl * tau,
        wheel_right_rad=wr * tau,
        wheel_left_rad_s=wl * one,
        wheel_right_rad_s=wr * one,
        wheel_left_rad_s2=zero.copy(),
        wheel_right_rad_s2=zero.copy(),
        v_m_s=v * one,
        accel_m_s2=zero.copy(),
        yaw_rad=yaw,
        yaw_rate_rad_s=yaw_rate,
        yaw_acc_rad_s2=yaw_acc,
        x_m=v * tau,
        y_m=zero.copy(),
        v_lateral_m_s=zero.copy(),
        v_lateral_rate_m_s2=zero.copy(),
        actuator_left_m=s,
        actuator_right_m=-s,
        actuator_left_m_s=s_d,
        actuator_right_m_s=-s_d,
        actuator_left_m_s2=s_dd,
        actuator_right_m_s2=-s_dd,
        actuator_common_m=zero.copy(),
        roll_logged_rad=theta.copy(),
    )


def steady_trajectory(robot, v, omega, theta, n=501, dt=1e-3, t0=0.0):
    """Constant lean θ, speed v and yaw rate ω (the spin difference that gives it)."""
    t = t0 + dt * np.arange(n)
    const = np.full(n, float(theta))
    spin_difference = omega * robot.track_m / (robot.wheel_radius_m * math.cos(theta))
    return _trajectory(robot, t, const, np.zeros(n), np.zeros(n), v, spin_difference)


# ---------------------------------------------------------------------------
# Hand-derived references
# ---------------------------------------------------------------------------
def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]], float)


def side_of(body):
    return body.rpartition("_")[2] if body != "upper" else None


def pose(robot, body, theta):
    """COM (robot frame) and inertia (robot axes) of a body in the pose of roll θ.

    The body turns by Rx(θ) about the floor line; legs and wheels also move by
    the stroke s = ±(b/2) tan θ along −(body z). A wheel's inertia is the same
    for every spin angle (axisymmetric).
    """
    mp = robot.body_mass(body)
    rot = rot_x(theta)
    com = np.asarray(mp.com_m, float).copy()
    side = side_of(body)
    if side is not None:
        com = com - SIGN[side] * 0.5 * robot.track_m * math.tan(theta) * EZ
    return rot @ com, rot @ mp.inertia_com_kgm2 @ rot.T


def tilted_com(robot, theta):
    """Composite COM [m] and total mass [kg] in the pose of roll θ."""
    total, moment = 0.0, np.zeros(3)
    for body in BODIES:
        mp = robot.body_mass(body)
        total += mp.mass_kg
        moment += mp.mass_kg * pose(robot, body, theta)[0]
    return moment / total, total


def contact_y(robot, theta):
    """Lateral position of the left front contact: the tilted wheel's lowest point."""
    return 0.5 * robot.track_m / math.cos(theta)


def normal_forces(robot, theta, fz, mx, my):
    """Three normal forces from F_z and the floor moments about the origin."""
    half = contact_y(robot, theta)
    pts = np.array([[0.0, half], [0.0, -half], [robot.rear_contact_x_m, 0.0]])
    a = np.vstack([np.ones(3), pts[:, 1], -pts[:, 0]])
    return np.linalg.solve(a, np.array([fz, mx, my]))


def actuator_forces(robot, theta, subsystem_f, fz, fx, fy_front):
    """Ball-screw axial forces from the leg+wheel momentum balances, by hand.

    subsystem_f[side] = Σ m (a + g e_z) over leg and wheel; the floor pushes the
    wheel by (fx, fy_front/2, fz) (even lateral split); the screw axis is
    R e_z = (0, −sin θ, cos θ); the axial force pushing the leg down is
    e · (f_floor − Σ m (a + g e_z)).
    """
    e = np.array([0.0, -math.sin(theta), math.cos(theta)])
    out = {}
    for side in ("left", "right"):
        f_floor = np.array([fx[side], 0.5 * fy_front, fz[side]])
        out[side] = float(e @ (f_floor - subsystem_f[side]))
    return out


def steady_turn_reference(robot, v, omega, theta):
    """Floor wrench and leg loads of a steady turn with constant lean θ, by hand.

    The robot frame turns at Ω = ω e_z about the instantaneous centre
    C = (0, v/ω, 0). Every body is rigid in that frame (the lean is constant),
    so each COM accelerates centripetally, a = −ω² (p − C) in the floor plane.
    Angular momentum rates about each COM: Ḣ = Ω × (I Ω) for the upper body and
    the legs; a wheel spins at φ̇ about its tilted axle R e_y and is
    axisymmetric, so H = I (Ω + φ̇ R e_y) is constant in the frame and
    Ḣ = Ω × H (its gyroscopic roll moment is in it). Floor wrench about the
    origin O: F = Σ m (a + g e_z), M = Σ p × m (a + g e_z) + Ḣ.
    """
    r, b = robot.wheel_radius_m, robot.track_m
    big_omega = np.array([0.0, 0.0, omega])
    centre = np.array([0.0, v / omega if omega else 0.0, 0.0])
    difference = omega * b / (r * math.cos(theta))
    spin = {"wheel_left": (v - 0.5 * r * difference) / r, "wheel_right": (v + 0.5 * r * difference) / r}
    axle = rot_x(theta) @ np.array([0.0, 1.0, 0.0])
    force, moment = np.zeros(3), np.zeros(3)
    subsystem = {"left": np.zeros(3), "right": np.zeros(3)}
    for body in BODIES:
        mp = robot.body_mass(body)
        com, inertia = pose(robot, body, theta)
        d = com - centre
        acc = -(omega**2) * np.array([d[0], d[1], 0.0])
        w = big_omega + spin.get(body, 0.0) * axle
        hdot = np.cross(big_omega, inertia @ w)
        f = mp.mass_kg * (acc + np.array([0.0, 0.0, G]))
        force += f
        moment += np.cross(com, f) + hdot
        if side_of(body) is not None:
            subsystem[side_of(body)] += f
    return force, moment, subsystem


def rolling_reference(robot, theta_of_t, t):
    """Floor wrench and leg loads at standstill while the body rolls θ(t); by hand.

    Positions of the COMs are the closed-form pose of each body; their
    accelerations are fourth-order central differences of those positions
    (step 1e-3 s: truncation ~1e-10 m/s², far below the tolerances). The
    robot-frame origin, midway between the front contacts, stays in place: the
    axle midpoint does not slip sideways, and as the track on the floor widens
    to b / cos θ both wheels slip outwards by the same amount.
    Bodies turn with ω = θ̇ e_x, α = θ̈ e_x (wheels do not spin):
    Ḣ = I α + ω × I ω.
    """
    h = 1e-3
    n = t.size
    force, moment = np.zeros((n, 3)), np.zeros((n, 3))
    subsystem = {"left": np.zeros((n, 3)), "right": np.zeros((n, 3))}
    ex = np.array([1.0, 0.0, 0.0])
    for i, ti in enumerate(t):
        ths = [theta_of_t(ti + k * h) for k in (-2, -1, 0, 1, 2)]
        th = ths[2]
        th_d = (ths[0] - 8 * ths[1] + 8 * ths[3] - ths[4]) / (12 * h)
        th_dd = (-ths[0] + 16 * ths[1] - 30 * th + 16 * ths[3] - ths[4]) / (12 * h * h)
        for body in BODIES:
            mp = robot.body_mass(body)
            p = [pose(robot, body, a)[0] for a in ths]
            com, inertia = pose(robot, body, th)
            acc = (-p[0] + 16 * p[1] - 30 * p[2] + 16 * p[3] - p[4]) / (12 * h * h)
            w, alpha = th_d * ex, th_dd * ex
            hdot = inertia @ alpha + np.cross(w, inertia @ w)
            f = mp.mass_kg * (acc + np.array([0.0, 0.0, G]))
            force[i] += f
            moment[i] += np.cross(com, f) + hdot
            if side_of(body) is not None:
                subsystem[side_of(body)][i] += f
    return force, moment, subsystem


def zmp_of(df):
    fz = df[["fz_left_N", "fz_right_N", "fz_rear_N"]].to_numpy()
    x = df[["contact_left_x_m", "contact_right_x_m", "contact_rear_x_m"]].to_numpy()
    y = df[["contact_left_y_m", "contact_right_y_m", "contact_rear_y_m"]].to_numpy()
    total = fz.sum(axis=1)
    return (fz * x).sum(axis=1) / total, (fz * y).sum(axis=1) / total, total


def _sinusoid(amp, f, phase):
    w = 2 * math.pi * f

    def theta_of_t(t):
        return amp * np.cos(w * t + phase)

    def derivatives(t):
        arg = w * t + phase
        return amp * np.cos(arg), -amp * w * np.sin(arg), -amp * w * w * np.cos(arg)

    return theta_of_t, derivatives


# ---------------------------------------------------------------------------
# Tests
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("theta", [0.0, 0.06, -0.09])
def test_tilted_at_rest_weight_zmp_and_actuators(robot, theta):
    traj = steady_trajectory(robot, 0.0, 0.0, theta, n=201)
    df = replay.replay(traj, robot)
    assert list(df.columns) == list(replay.RESULT_COLUMNS)
    assert len(df) == len(traj)
    zx, zy, total = zmp_of(df)
    com, mass = tilted_com(robot, theta)
    # Static equilibrium, to round-off: the multipliers of the position-level
    # constraints carry it amplified by 1/step^2 (measured 3e-10 relative at
    # one step per sample, 2.5e-9 at the default three); 1e-8 leaves margin.
    np.testing.assert_allclose(total, mass * G, rtol=1e-8)
    # ZMP = ground projection of the composite COM; the force noise of the
    # Newton tolerance moves it by ~1e-10 m, so the required 1e-6 m is
    # conservative.
    np.testing.assert_allclose(zx, com[0], atol=1e-6)
    np.testing.assert_allclose(zy, com[1], atol=1e-6)
    # Camber: the rolling discs' contact points are the tilted wheels' lowest
    # points, at ±b/(2 cos θ) (round-off only). A contact model that kept the
    # contact under the hub or at the nominal track would be off by
    # r sin θ = 6 mm or b(1/cos θ − 1)/2 = 0.4 mm at θ = 0.06.
    np.testing.assert_allclose(df["contact_left_y_m"], contact_y(robot, theta), atol=1e-12)
    np.testing.assert_allclose(df["contact_right_y_m"], -contact_y(robot, theta), atol=1e-12)
    np.testing.assert_allclose(df["contact_left_x_m"], 0.0, atol=1e-12)
    np.testing.assert_allclose(df["contact_rear_x_m"], robot.rear_contact_x_m, atol=1e-12)
    np.testing.assert_allclose(df["roll_model_rad"], theta, atol=1e-12)
    # No tangential force at rest, up to the multipliers' round-off, which
    # grows as 1/step^2 (measured 1.4e-7 N at one step per sample, 1.5e-6 N
    # at the default three; 1e-5 N bounds it).
    for col in ("fx_left_N", "fy_left_N", "fx_right_N", "fy_right_N"):
        np.testing.assert_allclose(df[col], 0.0, atol=1e-5)
    # Statics of each leg with its wheel: the screw carries the normal force
    # minus the weight below it, projected on its tilted axis,
    # F = cos θ (fz − m g); the multipliers' round-off as above (~1e-7 N at
    # one step per sample, ~1.5e-6 N at three), bound 1e-5 N.
    for side in ("left", "right"):
        m_sub = robot.body_mass(f"leg_{side}").mass_kg + robot.body_mass(f"wheel_{side}").mass_kg
        expected = math.cos(theta) * (df[f"fz_{side}_N"] - m_sub * G)
        np.testing.assert_allclose(df[f"actuator_force_{side}_N"], expected, atol=1e-5)
        # the rest of the leg's load at the screw joint: what holds the leg
        # and wheel up, total −(fz − m g) e_z
        np.testing.assert_allclose(df[f"joint_{side}_fz_N"], -(df[f"fz_{side}_N"] - m_sub * G), atol=1e-5)
        np.testing.assert_allclose(df[f"joint_{side}_fy_N"], 0.0, atol=1e-5)
    b = robot.track_m
    np.testing.assert_allclose(
        df["tau_id_Nm"], 0.5 * b * (df["actuator_force_left_N"] - df["actuator_force_right_N"]), atol=1e-12
    )


def test_positive_roll_moves_zmp_to_minus_y(robot):
    # Sign convention: θ > 0 tilts the top toward −y, so the ZMP moves toward −y, and
    # the ball screws hold it with a negative roll moment.
    out = {}
    for theta in (0.0, 0.05):
        df = replay.replay(steady_trajectory(robot, 0.0, 0.0, theta, n=11), robot)
        out[theta] = (zmp_of(df)[1][-1], df["tau_id_Nm"].iloc[-1])
    assert out[0.05][0] < out[0.0][0] - 0.01
    assert out[0.05][1] < -1.0


@pytest.mark.parametrize(
    "v, omega, theta",
    [
        (0.5, 0.5, -math.atan(0.25 / G)),  # the lean θ* = −atan(vω/g) that balances the turn
        (0.8, -0.6, 0.04),  # right turn, leaning out of the turn
    ],
)
def test_steady_turn_matches_closed_form(robot, v, omega, theta):
    traj = steady_trajectory(robot, v, omega, theta, n=801, t0=2.0)
    model = replay.build_model(robot, traj, diagnostics=True)
    df = model.run()
    np.testing.assert_allclose(df["time_s"], traj.time_s, rtol=0, atol=1e-12)
    # Camber in the rolling contact: with the wheels tilted by θ the yaw rate
    # exudyn's discs produce from the spin rates is r cos θ (ωR − ωL)/b, to
    # the velocity constraints' solver accuracy (measured 3e-8 relative);
    # without the cos θ it would be off by 1 − cos θ = 3e-4..8e-4.
    yaw_rate = model.sensor_data["upper_angular_velocity"][:, 3]
    np.testing.assert_allclose(yaw_rate, omega, rtol=1e-7)
    force, moment, subsystem = steady_turn_reference(robot, v, omega, theta)
    zx, zy, total = zmp_of(df)
    # The rigid-body reference leaves no term out (wheel COMs at the hubs,
    # axisymmetric wheels), so what remains is the solver's noise (measured
    # 3e-9 m of ZMP and 3e-6 N per wheel at three steps per sample and relative
    # tolerance 1e-12; 5e-9 m and 5e-6 N at one step and 1e-10). 3e-7 m bounds
    # it with margin, inside the required 1e-6 m. The pre-roll removes the
    # start-up transient, so this holds from row 0.
    np.testing.assert_allclose(zx, -moment[1] / force[2], atol=3e-7)
    np.testing.assert_allclose(zy, moment[0] / force[2], atol=3e-7)
    # Individual normal forces (statically determinate from F_z, M_x, M_y);
    # same Newton-tolerance noise: bound 5e-4 N.
    fz_ref = normal_forces(robot, theta, force[2], moment[0], moment[1])
    for col, ref in zip(("fz_left_N", "fz_right_N", "fz_rear_N"), fz_ref):
        np.testing.assert_allclose(df[col].to_numpy(), ref, atol=5e-4)
    # Tangential forces in the robot frame: lateral sum = F_y (the omni wheel
    # takes none); longitudinal from F_x and the yaw moment about O.
    y_c = contact_y(robot, theta)
    np.testing.assert_allclose(df["fy_front_N"].to_numpy(), force[1], atol=5e-4)
    # Only the sum is determined; it is reported split evenly (round-off only).
    np.testing.assert_allclose(df["fy_left_N"], 0.5 * df["fy_front_N"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(df["fy_right_N"], 0.5 * df["fy_front_N"], rtol=0, atol=1e-12)
    fx = {"left": 0.5 * (force[0] - moment[2] / y_c), "right": 0.5 * (force[0] + moment[2] / y_c)}
    np.testing.assert_allclose(df["fx_left_N"].to_numpy(), fx["left"], atol=5e-4)
    np.testing.assert_allclose(df["fx_right_N"].to_numpy(), fx["right"], atol=5e-4)
    # Ball screws from the leg+wheel balances (even lateral split); the same
    # 5e-4 N of multiplier noise, and 1e-4 N m in τ_id = (b/2)(F_L − F_R).
    fz = {"left": fz_ref[0], "right": fz_ref[1]}
    act = actuator_forces(robot, theta, subsystem, fz, fx, force[1])
    for side in ("left", "right"):
        np.testing.assert_allclose(df[f"actuator_force_{side}_N"].to_numpy(), act[side], atol=5e-4)
    tau_ref = 0.5 * robot.track_m * (act["left"] - act["right"])
    np.testing.assert_allclose(df["tau_id_Nm"].to_numpy(), tau_ref, atol=2e-4)
    # Contacts stay at their robot-frame points while the robot drives
    # around the circle (checks the pose transform; round-off only).
    np.testing.assert_allclose(df["contact_left_x_m"], 0.0, atol=1e-9)
    np.testing.assert_allclose(df["contact_right_y_m"], -y_c, atol=1e-9)


def test_wheel_gyroscopic_term_is_present(robot):
    # The wheels' gyroscopic roll moment −ω I_yy (φ̇L + φ̇R) e_x shifts the
    # lateral ZMP by about 3e-5 m here; dropping it from the reference must
    # break the 3e-7 m agreement, so the check above really tests it.
    v, omega, theta = 0.8, 0.8, 0.0
    df = replay.replay(steady_trajectory(robot, v, omega, theta, n=101), robot)
    zy = zmp_of(df)[1][-1]
    force, moment, _ = steady_turn_reference(robot, v, omega, theta)
    r = robot.wheel_radius_m
    iyy = robot.body_mass("wheel_left").inertia_com_kgm2[1, 1]
    gyro = -omega * iyy * 2 * v / r
    assert abs(zy - moment[0] / force[2]) < 3e-7
    assert abs(zy - (moment[0] - gyro) / force[2]) > 1e-5


def test_rolling_body_at_standstill(robot):
    # θ(t) = A cos(2π f t + φ) starts with θ̈ ≠ 0 and a roll jerk of ~9 rad/s³
    # (both must be matched by the pre-roll) and exercises the position-level
    # stroke drives over a whole period, with the legs sliding and the wheels
    # rolling sideways on their rims (camber changing).
    dt, n = 1e-3, 1001
    theta_of_t, derivatives = _sinusoid(0.05, 1.0, 0.7)
    t = dt * np.arange(n)
    traj = _trajectory(robot, t, *derivatives(t), 0.0, 0.0)
    df = replay.replay(traj, robot)
    every = 10  # the by-hand reference is a Python loop: every 10th row
    rows = slice(None, None, every)
    force, moment, subsystem = rolling_reference(robot, theta_of_t, t[rows])
    zx, zy, total = zmp_of(df.iloc[rows])
    # Generalized-alpha's accelerations of position-driven coordinates are
    # second-order accurate: of the order of 1e-6 m of lateral ZMP at
    # h = 1 ms (a quarter of it at 0.5 ms, ratio 4 = h²). 2e-6 m bounds it
    # from the first row on (the pre-roll removes the start-up transient).
    np.testing.assert_allclose(zy, moment[:, 0] / force[:, 2], atol=2e-6)
    np.testing.assert_allclose(zx, -moment[:, 1] / force[:, 2], atol=2e-6)
    # Vertical force: the same O(h²) error, ~1e-4 N of 408 N.
    np.testing.assert_allclose(total, force[:, 2], rtol=1e-6)
    # Ball screws: same O(h²) error (~1e-3 N of ~130 N).
    theta = traj.roll_rad[rows]
    fz = {}
    for k, side in enumerate(("left", "right")):
        fz[side] = df.iloc[rows][f"fz_{side}_N"].to_numpy()
    fx = {side: df.iloc[rows][f"fx_{side}_N"].to_numpy() for side in ("left", "right")}
    fy = df.iloc[rows]["fy_front_N"].to_numpy()
    np.testing.assert_allclose(fy, force[:, 1], atol=1e-3)
    for i in range(theta.size):
        act = actuator_forces(
            robot, theta[i], {s: subsystem[s][i] for s in subsystem},
            {s: fz[s][i] for s in fz}, {s: fx[s][i] for s in fx}, force[i, 1],
        )
        for side in ("left", "right"):
            assert df.iloc[rows][f"actuator_force_{side}_N"].iloc[i] == pytest.approx(act[side], abs=5e-3)


def test_axle_midpoint_does_not_slip_sideways(robot):
    # The lateral condition sits at the axle midpoint, and the wheels share the
    # widening of the track. At standstill with the body rolling, θ(t) =
    # A cos(2π f t + φ), there is no yaw, so world and robot y coincide. By
    # hand: the tilted wheels' lowest points are at ±b/(2 cos θ) from the
    # origin, which does not move; the disc of the lateral condition touches
    # the floor at their midpoint; the upper body's point there has no lateral
    # velocity. exudyn's rolling conditions are velocity-level, which the step
    # ends satisfy to round-off (measured 7e-15 m/s; bound 1e-12 m/s, against
    # the wheels' own lateral slip of up to (b/2) tan θ sec θ θ' = 1.6e-3 m/s
    # here); the positions follow through generalized-alpha's update, which
    # lets them drift by O(h²) (measured 2e-10 m; bound 1e-9 m). The disc's
    # contact is the midpoint by geometry: round-off (1e-12 m).
    dt, n = 1e-3, 501
    _, derivatives = _sinusoid(0.05, 1.0, 0.7)
    t = dt * np.arange(n)
    traj = _trajectory(robot, t, *derivatives(t), 0.0, 0.0)
    model = replay.build_model(robot, traj, diagnostics=True)
    model.run()
    data = model.sensor_data
    theta = traj.roll_rad
    half = 0.5 * robot.track_m / np.cos(theta)
    left, right = data["contact_left"][:, 1:4], data["contact_right"][:, 1:4]
    origin0 = 0.5 * (left[0] + right[0])
    np.testing.assert_allclose(left[:, 1] - origin0[1], half, rtol=0, atol=1e-9)
    np.testing.assert_allclose(right[:, 1] - origin0[1], -half, rtol=0, atol=1e-9)
    np.testing.assert_allclose(data["contact_axle"][:, 1:4], 0.5 * (left + right), rtol=0, atol=1e-12)
    np.testing.assert_allclose(data["origin_velocity"][:, 2], 0.0, rtol=0, atol=1e-12)
    slip = 0.5 * robot.track_m * np.tan(theta) / np.cos(theta) * traj.roll_rate_rad_s
    assert np.abs(slip).max() > 1e-3


def test_substeps_shrink_the_integration_error_by_their_square(robot):
    # The rolling body at standstill of the test above, against the by-hand
    # reference: generalized-alpha's error is second order in the step, so two
    # steps per sample leave about a quarter of one step's (first order would
    # leave half). Between the samples the drive follows the trajectory's own
    # rates and accelerations (the Hermite interpolants).
    dt, n = 1e-3, 301
    theta_of_t, derivatives = _sinusoid(0.05, 1.0, 0.7)
    t = dt * np.arange(n)
    traj = _trajectory(robot, t, *derivatives(t), 0.0, 0.0)
    force, moment, _ = rolling_reference(robot, theta_of_t, t[::10])
    errors = {}
    for substeps in (1, 2):
        df = replay.replay(traj, robot, settings=replay.ReplaySettings(substeps=substeps))
        errors[substeps] = np.abs(zmp_of(df.iloc[::10])[1] - moment[:, 0] / force[:, 2]).max()
    assert errors[1] > 1e-7  # an error to shrink, not round-off
    assert 3.0 < errors[1] / errors[2] < 5.0


def test_substep_trajectory_interpolates_the_drive_exactly():
    # A quintic stroke and a cubic spin rate are their own Hermite
    # interpolants: between the samples the drive equals the polynomials and
    # their derivatives to round-off, and the samples are kept bit for bit.
    # The round-off: the samples' divided by h per derivative (measured below
    # 1e-10 of each field's largest value at h = 2 ms; 1e-9 bounds it). The
    # wheel angles and the pose, read only at the first sample, are
    # interpolated linearly (the angle is not checked between the samples).
    from types import SimpleNamespace

    from zmp_analysis.dynamics.replay.drive import substep_trajectory

    dt, n, substeps = 2e-3, 51, 4
    t = 0.3 + dt * np.arange(n)
    stroke = np.polynomial.Polynomial([1e-3, 0.02, -0.3, 2.0, -5.0, 4.0])
    spin = np.polynomial.Polynomial([3.0, -1.0, 4.0, -2.0])

    def fields(times):
        s, w = stroke, spin
        out = {"time_s": times}
        for side, sign in (("left", 1.0), ("right", -1.0)):
            out |= {f"actuator_{side}_m": sign * s(times), f"actuator_{side}_m_s": sign * s.deriv()(times),
                    f"actuator_{side}_m_s2": sign * s.deriv(2)(times), f"wheel_{side}_rad_s": sign * w(times),
                    f"wheel_{side}_rad_s2": sign * w.deriv()(times), f"wheel_{side}_rad": sign * w.integ()(times)}
        return out | {"yaw_rad": 0.1 * times, "x_m": times, "y_m": -times}

    traj = SimpleNamespace(dt_s=dt, **fields(t))
    fine = substep_trajectory(traj, substeps)
    assert fine.dt_s == dt / substeps and fine.time_s.size == (n - 1) * substeps + 1
    for name, values in fields(fine.time_s).items():
        assert np.array_equal(getattr(fine, name)[::substeps], getattr(traj, name)), name
        if not name.endswith("_rad"):
            bound = 1e-9 * np.abs(values).max()
            np.testing.assert_allclose(getattr(fine, name), values, rtol=0, atol=bound, err_msg=name)
    assert substep_trajectory(traj, 1) is traj


def test_start_without_preroll_has_transient(robot):
    # What the pre-roll is for: exudyn's initial accelerations ignore the
    # drives' stroke accelerations, so a replay started at the first sample
    # carries a start-up transient of centimetres of ZMP.
    dt, n = 1e-3, 31
    theta_of_t, derivatives = _sinusoid(0.05, 1.0, 0.0)
    t = dt * np.arange(n)
    traj = _trajectory(robot, t, *derivatives(t), 0.0, 0.0)
    force, moment, _ = rolling_reference(robot, theta_of_t, t)
    errors = {}
    for pre in (0, 40):
        df = replay.replay(traj, robot, settings=replay.ReplaySettings(preroll_steps=pre))
        errors[pre] = np.abs(zmp_of(df)[1] - moment[:, 0] / force[:, 2])
    assert errors[0][0] > 1e-2
    assert errors[40].max() < 2e-6


def test_drive_uses_sample_at_end_of_step(robot):
    # The pre-step function must apply sample k = round(t/h) to the step that
    # ends at t: the model's roll (from its strokes, position level) equals
    # traj.roll_rad row by row (exact to the Newton tolerance), and the yaw
    # rate follows the wheel speeds of the same row (velocity level).
    dt, n = 1e-3, 301
    t = dt * np.arange(n)
    w = 2 * math.pi * 2.0
    theta, theta_d, theta_dd = 0.05 * np.sin(w * t), 0.05 * w * np.cos(w * t), -0.05 * w * w * np.sin(w * t)
    traj = _trajectory(robot, t, theta, theta_d, theta_dd, 0.3, 0.0)
    # A left-wheel speed ramp: the yaw rate changes every sample.
    ramp = np.linspace(0.0, 2.0, n)
    traj.wheel_left_rad_s = traj.wheel_left_rad_s - ramp
    traj.yaw_rate_rad_s = (
        robot.wheel_radius_m * np.cos(theta) * (traj.wheel_right_rad_s - traj.wheel_left_rad_s) / robot.track_m
    )
    model = replay.build_model(robot, traj, diagnostics=True)
    df = model.run()
    # Constraint satisfied to ~1e-12 rad; the one-step shift would be 6e-4 rad.
    np.testing.assert_allclose(df["roll_model_rad"], theta, atol=1e-9)
    yaw_rate = model.sensor_data["upper_angular_velocity"][:, 3]
    # Velocity-level constraint, to the integrator's accuracy at every row
    # (measured 5e-8 rad/s while the roll, and with it cos θ, changes); a
    # one-row shift would be off by ~0.002 rad/s.
    np.testing.assert_allclose(yaw_rate, traj.yaw_rate_rad_s, atol=2e-7)


def test_start_in_motion_has_no_transient(robot):
    # Initial node velocities from the first sample: if they were not
    # consistent, the first step would carry a velocity jump of order v/h,
    # i.e. forces of hundreds of newtons. With them, the first rows differ
    # from the steady state only by the sub-micrometre start-up transient.
    v, omega, theta = 0.6, 0.4, -math.atan(0.24 / G)
    df = replay.replay(steady_trajectory(robot, v, omega, theta, n=21), robot)
    force, moment, _ = steady_turn_reference(robot, v, omega, theta)
    fz_ref = normal_forces(robot, theta, force[2], moment[0], moment[1])
    for col, ref in zip(("fz_left_N", "fz_right_N", "fz_rear_N"), fz_ref):
        np.testing.assert_allclose(df[col], ref, atol=1e-2)


def test_solver_failure_raises_solver_error(robot):
    # One Newton iteration cannot reach a 1e-10 tolerance in a moving step;
    # with no step-size reduction the solver gives up at the first step.
    traj = steady_trajectory(robot, 0.5, 0.5, 0.0, n=11, t0=3.0)
    settings = replay.ReplaySettings(newton_max_iterations=1, preroll_steps=0, substeps=1)
    with pytest.raises(SolverError, match=r"failed at t = 3\.001 s \(sample 1 of 11\): Newton did not converge"):
        replay.replay(traj, robot, settings=settings)
    # Three steps per sample: the first step ends a third of the way to sample 1.
    settings = replay.ReplaySettings(newton_max_iterations=1, preroll_steps=0, substeps=3)
    with pytest.raises(SolverError, match=r"failed at t = 3\.00033 s \(sample 1 of 11\): Newton did not converge"):
        replay.replay(traj, robot, settings=settings)
    # With the pre-roll the failure is reported in it, before the first sample.
    settings = replay.ReplaySettings(newton_max_iterations=1, preroll_steps=5, substeps=1)
    with pytest.raises(SolverError, match=r"t = 2\.996 s \(pre-roll step 1 of 5\)"):
        replay.replay(traj, robot, settings=settings)


def test_progress_is_reported(robot):
    calls = []
    traj = steady_trajectory(robot, 0.3, 0.0, 0.0, n=101)
    replay.replay(traj, robot, settings=replay.ReplaySettings(progress_every_steps=25), progress=calls.append)
    # (40 pre-roll + 3 x 100 steps) / 25 -> 13 calls plus the final 1.0.
    assert calls == sorted(calls)
    assert 0.0 < calls[0] < 0.25
    assert calls[-1] == 1.0
    assert len(calls) == 14


def test_progress_exception_propagates(robot):
    class Stop(Exception):
        pass

    def stop(fraction):
        if fraction >= 0.5:
            raise Stop

    traj = steady_trajectory(robot, 0.3, 0.0, 0.0, n=41)
    with pytest.raises(Stop):
        replay.replay(traj, robot, settings=replay.ReplaySettings(progress_every_steps=10), progress=stop)


def test_settings_are_validated():
    with pytest.raises(ValueError, match="spectral_radius"):
        replay.ReplaySettings(spectral_radius=0.9)
    with pytest.raises(ValueError, match="newton_relative_tolerance"):
        replay.ReplaySettings(newton_relative_tolerance=0.0)
    with pytest.raises(ValueError, match="newton_max_iterations"):
        replay.ReplaySettings(newton_max_iterations=0)
    with pytest.raises(ValueError, match="substeps"):
        replay.ReplaySettings(substeps=0)


def test_model_runs_once(robot):
    model = replay.build_model(robot, steady_trajectory(robot, 0.0, 0.0, 0.0, n=3))
    model.run()
    with pytest.raises(RuntimeError, match="runs once"):
        model.run()


def test_bad_trajectory_is_rejected(robot):
    traj = steady_trajectory(robot, 0.0, 0.0, 0.0, n=5)
    traj.actuator_left_m = traj.actuator_left_m.copy()
    traj.actuator_left_m[3] = np.nan
    with pytest.raises(ValueError, match="actuator_left_m.*sample 3"):
        replay.build_model(robot, traj)


def test_graphics_attach_part_meshes():
    # graphics=True puts every part's mesh, moved into its body's frame, on
    # the body; the replay results do not change (graphics carry no physics).
    from zmp_analysis.model import load_robot

    robot = load_robot()
    traj = steady_trajectory(robot, 0.2, 0.1, 0.01, n=6)
    model = replay.build_model(robot, traj, graphics=True)
    for body in BODIES:
        # exudyn merges a body's graphics into one triangle list with three
        # float32 points per triangle.
        (graphics,) = model.mbs.GetObject(model.bodies[body], addGraphicsData=True)["VgraphicsData"]
        parts = [p for p in robot.parts if p.body == body]
        ref = robot.wheel_hub_m(body.split("_")[1]) if body.startswith("wheel_") else robot.body_mass(body).com_m
        points = np.asarray(graphics["points"], float).reshape(-1, 3)
        vertices = np.vstack([np.asarray(p.mesh.vertices) for p in parts]) - ref
        assert points.shape[0] == 3 * sum(len(p.mesh.faces) for p in parts)
        # Same extent in the body frame, to float32 precision.
        np.testing.assert_allclose(points.min(axis=0), vertices.min(axis=0), atol=1e-6)
        np.testing.assert_allclose(points.max(axis=0), vertices.max(axis=0), atol=1e-6)
    plain = replay.build_model(robot, traj).run()
    np.testing.assert_allclose(model.run().to_numpy(), plain.to_numpy(), rtol=0, atol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("log_name", ["turning_default.csv", "push_default.csv"])
def test_bundled_log_agrees_with_newton_euler(log_name):
    # Whole bundled logs (12 s at 1 kHz; 8 s at 500 Hz) against the
    # independent Newton–Euler path (closed-form momentum rates of the same
    # trajectory, no constraints). The difference is generalized-alpha's
    # second-order error in the accelerations of the driven strokes: measured
    # 3.3e-8 m (turning, h = 1 ms) and 3.6e-6 m (push, h = 2 ms) at one step
    # per sample, 1.1e-8 m and 4.0e-7 m at the default three; 5e-6 m bounds
    # both. The ZMP band of interest is 10 mm.
    from pathlib import Path

    from zmp_analysis.dynamics import kinematics, newton_euler
    from zmp_analysis.io.logfile import read_log
    from zmp_analysis.model import load_robot

    robot = load_robot()
    log = read_log(Path(__file__).resolve().parents[1] / "logs" / log_name)
    traj = kinematics.prescribe(log, robot, cutoff_hz=5.0)
    ours = replay.replay(traj, robot)
    ref = newton_euler.solve(traj, robot)
    zx, zy, total = zmp_of(ours)
    rx, ry, rtotal = zmp_of(ref)
    np.testing.assert_allclose(zy, ry, atol=5e-6)
    np.testing.assert_allclose(zx, rx, atol=5e-6)
    np.testing.assert_allclose(total, rtotal, rtol=1e-5)
    np.testing.assert_allclose(ours["fy_front_N"], ref["fy_front_N"], atol=5e-3)
    # The ball screws: the same trajectory error in the multipliers, measured
    # 6e-4 N and 2.3e-4 N m on the turning log; 5e-3 N and 2e-3 N m bound them.
    for side in ("left", "right"):
        np.testing.assert_allclose(ours[f"actuator_force_{side}_N"], ref[f"actuator_force_{side}_N"], atol=5e-3)
    np.testing.assert_allclose(ours["tau_id_Nm"], ref["tau_id_Nm"], atol=2e-3)


def test_parallel_replay_joins_its_parts_seamlessly():
    # A 6 s stretch of the bundled turning log (turn-in, steady turn) replayed in
    # three parts side by side against one replay. Each part starts 100 steps early
    # through the logged motion (after its pre-roll), so away from the joins the
    # parts follow the same integration and agree to the Newton tolerance; the
    # bound 1e-7 m of ZMP and 1e-3 N is far below the ZMP band of interest
    # (10 mm) and would catch a part offset by one sample (~1e-4 m) or a join
    # without warm-up (the start-up transient).
    from pathlib import Path

    from zmp_analysis.dynamics import kinematics
    from zmp_analysis.io.logfile import read_log
    from zmp_analysis.model import load_robot

    robot = load_robot()
    log = read_log(Path(__file__).resolve().parents[1] / "logs" / "turning_default.csv")
    traj = kinematics.prescribe(log, robot, cutoff_hz=5.0).slice(2000, 8000)
    one = replay.replay(traj, robot)
    parts = replay.replay_parallel(traj, robot, 3)
    assert list(parts.columns) == list(one.columns) and len(parts) == len(one)
    np.testing.assert_array_equal(parts["time_s"], traj.time_s)
    np.testing.assert_allclose(zmp_of(parts)[1], zmp_of(one)[1], atol=1e-7)
    for col in ("fz_left_N", "fz_right_N", "fz_rear_N", "actuator_force_left_N", "tau_id_Nm"):
        np.testing.assert_allclose(parts[col], one[col], atol=1e-3, err_msg=col)
    # The workers get their inputs as arguments, not from state the parent
    # sets before forking: started by spawn (nothing inherited) they compute
    # the same parts from the same numbers, bit for bit.
    spawned = replay.replay_parallel(traj, robot, 3, start_method="spawn")
    np.testing.assert_array_equal(spawned.to_numpy(), parts.to_numpy())
    # too short for two parts of MIN_SAMPLES_PER_PART: the plain replay
    short = traj.slice(0, replay.MIN_SAMPLES_PER_PART + 10)
    np.testing.assert_array_equal(replay.replay_parallel(short, robot, 4).to_numpy(), replay.replay(short, robot).to_numpy())
    with pytest.raises(ValueError, match="jobs"):
        replay.replay_parallel(traj, robot, 0)


def test_parallel_parts_follow_the_documented_rule():
    # The rule by hand: min(jobs, n // 2000) parts of nearly equal length,
    # each replayed from 100 samples (MID_LOG_WARMUP_STEPS) before the first
    # sample it keeps; one part means the plain replay in this process.
    Part = replay.ReplayPart
    assert replay.MIN_SAMPLES_PER_PART == 2000 and replay.MID_LOG_WARMUP_STEPS == 100
    assert replay.plan_parts(6000, 3) == [Part(0, 0, 2000), Part(1900, 2000, 4000), Part(3900, 4000, 6000)]
    assert replay.plan_parts(5000, 8) == [Part(0, 0, 2500), Part(2400, 2500, 5000)]
    assert replay.plan_parts(3999, 2) == [Part(0, 0, 3999)]
    assert replay.plan_parts(12001, 1) == [Part(0, 0, 12001)]
    for jobs in (0, 1.5, -2):
        with pytest.raises(ValueError, match="jobs"):
            replay.plan_parts(6000, jobs)
