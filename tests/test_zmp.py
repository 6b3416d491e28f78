"""ZMP, support margin and lift-off against hand-computed geometry."""

import numpy as np
import pandas as pd

from zmp_analysis.dynamics.zmp import support_margin, zmp_frame, zmp_from_contacts

TRIANGLE = np.array([[0.0, 0.2], [0.0, -0.2], [-0.6, 0.0]])  # left, right, rear [m]


def test_equal_forces_give_the_centroid():
    fz = np.full((1, 3), 100.0)
    p = zmp_from_contacts(TRIANGLE[None], fz)
    # exact arithmetic on three points; 1e-15 m is rounding
    np.testing.assert_allclose(p[0], TRIANGLE.mean(axis=0), atol=1e-15)


def test_margin_inside_outside_and_winding():
    # Point (-0.1, 0): nearest edge is the front axle x = 0, distance 0.1 m.
    # Point (0.05, 0): 0.05 m in front of the axle, outside: -0.05 m.
    # Rear edges: line from (0, 0.2) to (-0.6, 0); point (-0.3, 0.0) lies at
    # distance |0.2*(-0.3) - (-0.6)*... | computed by hand below.
    pts = np.array([[-0.1, 0.0], [0.05, 0.0], [-0.3, 0.0]])
    # distance of (-0.3, 0) to the line through (0, 0.2) and (-0.6, 0):
    # direction (-0.6, -0.2)/|.|, normal (0.2, -0.6)/|.|, |0.2*(-0.3) - 0.6*(0 - 0.2)| / sqrt(0.4)
    d_rear = abs(0.2 * (-0.3) - 0.6 * (0.0 - 0.2)) / np.sqrt(0.6**2 + 0.2**2)
    expected = np.array([0.1, -0.05, min(0.3, d_rear)])
    for tri in (TRIANGLE, TRIANGLE[::-1]):
        # pure geometry in double precision: 1e-12 m
        np.testing.assert_allclose(support_margin(pts, tri), expected, atol=1e-12)


def test_zmp_frame_flags_lift_off():
    forces = pd.DataFrame(
        {
            "fz_left_N": [150.0, -5.0],
            "fz_right_N": [150.0, 300.0],
            "fz_rear_N": [100.0, 100.0],
            "contact_left_x_m": 0.0,
            "contact_left_y_m": 0.2,
            "contact_right_x_m": 0.0,
            "contact_right_y_m": -0.2,
            "contact_rear_x_m": -0.6,
            "contact_rear_y_m": 0.0,
        }
    )
    out = zmp_frame(forces)
    assert list(out["lift_off"]) == [False, True]
    # row 0: y = 0.2*(150-150)/400 = 0; x = -0.6*100/400 = -0.15 (hand)
    np.testing.assert_allclose(out.loc[0, ["zmp_x_m", "zmp_y_m"]].to_numpy(float), [-0.15, 0.0], atol=1e-15)
    # row 1: a pulling left wheel puts the centre of pressure outside the triangle
    assert out.loc[1, "margin_m"] < 0
