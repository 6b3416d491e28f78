"""Newton–Euler path against closed-form rigid-body cases built from the robot's parts."""

import numpy as np
import pytest

from zmp_analysis.dynamics import newton_euler
from zmp_analysis.dynamics.kinematics import from_samples
from zmp_analysis.model import GRAVITY_M_S2, load_robot
from zmp_analysis.dynamics.zmp import zmp_frame


@pytest.fixture(scope="module")
def robot():
    return load_robot()


def _rot_x(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _constant(robot, theta, wl, wr, seconds=0.2, dt=1e-3):
    t = np.arange(0, seconds + 1e-12, dt)
    one = np.ones_like(t)
    return from_samples(t, theta * one, wl * one, wr * one, robot.wheel_radius_m, robot.track_m, cutoff_hz=None)


def _leg_side(body):
    return body.rpartition("_")[2] if body.startswith(("leg_", "wheel_")) else None


def _pose(robot, theta, part):
    """COM of a part in the robot frame with the body rolled by θ, by hand.

    The upper body turns by Rx(θ) about the floor line; a leg part and its wheel
    are also moved by the stroke ±(b/2) tan θ along −(body z), which keeps the
    tilted wheels' lowest points on the floor.
    """
    c = np.asarray(part.mass.com_m, float).copy()
    side = _leg_side(part.body)
    if side is not None:
        c[2] -= (1.0 if side == "left" else -1.0) * 0.5 * robot.track_m * np.tan(theta)
    return _rot_x(theta) @ c


def _parts_com(robot, theta):
    """Composite COM of all parts in the pose of roll θ (by hand)."""
    total, moment = 0.0, np.zeros(3)
    for part in robot.parts:
        total += part.mass.mass_kg
        moment += part.mass.mass_kg * _pose(robot, theta, part)
    return total, moment / total


@pytest.mark.parametrize("theta", [0.0, 0.05, -0.08])
def test_tilted_robot_at_rest(robot, theta):
    traj = _constant(robot, theta, 0.0, 0.0)
    forces = newton_euler.solve(traj, robot)
    z = zmp_frame(forces)
    mass, com = _parts_com(robot, theta)
    weight = mass * GRAVITY_M_S2
    total = forces[["fz_left_N", "fz_right_N", "fz_rear_N"]].sum(axis=1)
    # Static equilibrium is exact; 1e-9 N on ~400 N is rounding of the 3x3 solve.
    np.testing.assert_allclose(total, weight, atol=1e-9)
    # ZMP = ground projection of the COM; 1e-6 m is the required accuracy and
    # the computation is exact to ~1e-15 m.
    np.testing.assert_allclose(z["zmp_x_m"], com[0], atol=1e-6)
    np.testing.assert_allclose(z["zmp_y_m"], com[1], atol=1e-6)
    if theta > 0:
        assert (z["zmp_y_m"] < 0).all()  # positive roll tilts the top toward -y
    np.testing.assert_allclose(forces["fx_left_N"], 0.0, atol=1e-9)
    # Statics of each leg with its wheel, by hand: the floor pushes the wheel up by
    # fz (from the 3-contact statics of the whole robot, here written out), gravity
    # pulls leg and wheel down, and the ball screw takes the rest along its axis,
    # which is tilted by θ: F = cos θ (fz − m_leg+wheel g). Rounding only: 1e-9 N.
    y_front = 0.5 * robot.track_m / np.cos(theta)
    x_rear = robot.rear_contact_x_m
    fz_rear = weight * com[0] / x_rear
    fz_left = 0.5 * (weight - fz_rear) + 0.5 * weight * com[1] / y_front
    fz_right = 0.5 * (weight - fz_rear) - 0.5 * weight * com[1] / y_front
    for side, fz in (("left", fz_left), ("right", fz_right)):
        m_sub = sum(p.mass.mass_kg for p in robot.parts if _leg_side(p.body) == side)
        np.testing.assert_allclose(forces[f"fz_{side}_N"], fz, atol=1e-9)
        np.testing.assert_allclose(
            forces[f"actuator_force_{side}_N"], np.cos(theta) * (fz - m_sub * GRAVITY_M_S2), atol=1e-9
        )
    # tau_id is Eq. (1) of those forces, and at rest it holds the lean: it has the
    # sign of −θ (it opposes gravity's moment h M g sin θ)
    tau = forces["tau_id_Nm"].to_numpy()
    np.testing.assert_allclose(
        tau, 0.5 * robot.track_m * (forces["actuator_force_left_N"] - forces["actuator_force_right_N"]), atol=1e-12
    )
    if theta != 0:
        assert (np.sign(tau) == -np.sign(theta)).all()


def test_steady_turn_closed_form(robot):
    # Steady left turn with the lean that balances it, θ* = -atan(vω/g). Closed form,
    # part by part: the wheels tilt with the body, so their contacts lie at
    # y = ±b/(2 cos θ) and rolling without slip gives ω = r (ωR − ωL) cos θ / b.
    # Every COM fixed in the yawing frame at (x, y, z) accelerates by
    # (−ω² x, vω − ω² y, 0); every part's angular momentum H = I w turns with the
    # frame, Ḣ = Ω × H, the wheels spinning about the tilted axle R e_y.
    # Then M_x = Σ m (g y − z a_y) + Σ (Ω × H)_x and F_z = M g.
    r, b = robot.wheel_radius_m, robot.track_m
    wl, wr = 9.0, 11.0
    v = r * (wl + wr) / 2
    # θ solves θ = −atan(v ω(θ) / g) with ω(θ) = r (wr − wl) cos θ / b: fixed point
    theta = 0.0
    for _ in range(50):
        theta = -np.arctan(v * r * (wr - wl) * np.cos(theta) / b / GRAVITY_M_S2)
    w = r * (wr - wl) * np.cos(theta) / b
    traj = _constant(robot, theta, wl, wr)
    np.testing.assert_allclose(traj.yaw_rate_rad_s, w, rtol=1e-12)
    forces = newton_euler.solve(traj, robot)
    z = zmp_frame(forces)

    g = GRAVITY_M_S2
    rot = _rot_x(theta)
    mass, mx, my = 0.0, 0.0, 0.0
    for part in robot.parts:
        m = part.mass.mass_kg
        c = _pose(robot, theta, part)
        a_x, a_y = -w * w * c[0], v * w - w * w * c[1]
        mass += m
        mx += m * (g * c[1] - c[2] * a_y)
        my += -m * (g * c[0] - c[2] * a_x)
    Omega = np.array([0.0, 0.0, w])
    spin = {"wheel_left": wl, "wheel_right": wr}
    for part in robot.parts:
        # each part's own inertia about its own COM: with the point-mass sum above
        # this is the whole mass distribution, independent of the body grouping
        inertia = rot @ np.asarray(part.mass.inertia_com_kgm2, float) @ rot.T
        h = inertia @ (Omega + spin.get(part.body, 0.0) * (rot @ np.array([0.0, 1.0, 0.0])))
        hdot = np.cross(Omega, h)
        mx += hdot[0]
        my += hdot[1]
    zmp_y = mx / (mass * g)
    zmp_x = -my / (mass * g)
    # The Newton–Euler path takes the wheel COMs at the hubs and the faceted wheels
    # as axisymmetric; with 128 sections their mesh COMs sit within float32
    # rounding (1e-7 m) of the hubs and the inertia is isotropic in the wheel
    # plane to rounding, so 1e-7 m of ZMP on ~400 N bounds both.
    np.testing.assert_allclose(z["zmp_y_m"], zmp_y, atol=1e-7)
    np.testing.assert_allclose(z["zmp_x_m"], zmp_x, atol=1e-7)
    # The lean balances the point-mass pendulum of Eq. (2); what is left is the
    # centripetal correction −ω² y of the tilted COM, the non-rolling parts'
    # centripetal moment and the gyroscopic terms: a few millimetres at most.
    assert abs(zmp_y) < 0.005
    # and it is not zero: the balance of Eq. (2) alone does not describe it
    assert abs(zmp_y) > 1e-5
