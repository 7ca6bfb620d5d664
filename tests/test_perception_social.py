"""Personal space (Eq. 3.82-3.88), Algorithm 1 and the tangent constraint (Eq. 3.89)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from mpc_casadi.perception import social

angle = st.floats(-math.pi, math.pi, allow_nan=False)
speed = st.floats(0.0, 2.0, allow_nan=False)
coord = st.floats(-5.0, 5.0, allow_nan=False)
PS = social.PersonalSpace()


@given(angle, speed, angle, coord, coord, st.sampled_from(["left", "right"]))
def test_boundary_has_value_0_01(alpha, v, heading, cx, cy, side):
    ps = social.PersonalSpace(passing_side=side)
    velocity = v * np.array([math.cos(heading), math.sin(heading)])
    rho = social.boundary_radius(ps, alpha, v)
    theta_po = heading - math.pi / 2 if v >= social.STILL_SPEED else 0.0 - math.pi / 2
    point = np.array([cx, cy]) + rho * np.array([math.cos(alpha + theta_po),
                                                 math.sin(alpha + theta_po)])
    assert social.value(ps, point, [cx, cy], velocity) == pytest.approx(0.01, rel=1e-9)


def test_axes_are_the_thesis_distances():
    """Along each axis the boundary is at d + l_r/2 (Eq. 3.87): front 1.2 + v, rear 0.8,
    right (thesis d_l) 0.8, left (d_s) 0.5, and mirrored for right-hand passing."""
    v = 0.7
    rho = social.boundary_radius(PS, np.array([0, math.pi / 2, math.pi, -math.pi / 2]), v)
    np.testing.assert_allclose(rho, np.array([0.8, 1.2 + v, 0.5, 0.8]) + 0.25)
    right = social.PersonalSpace(passing_side="right")
    rho = social.boundary_radius(right, np.array([0, math.pi]), v)
    np.testing.assert_allclose(rho, np.array([0.5, 0.8]) + 0.25)


@given(coord, coord, coord, coord, angle, speed, speed)
def test_delta_l_sl_is_nonnegative_and_grows_with_speed(rx, ry, px, py, heading, v1, v2):
    """Robot standing still: Delta l_sl >= 0, and a faster pedestrian (same heading) never
    gets a smaller one (d_h = 1.2 + v)."""
    robot, centre = np.array([rx, ry]), np.array([px, py])
    assume(np.linalg.norm(robot - centre) > 1.0)
    v1, v2 = sorted((v1, v2))
    assume(v1 >= 1.01 * social.STILL_SPEED)  # slower: no heading, taken as facing the robot
    d = np.array([math.cos(heading), math.sin(heading)])
    dl1, _ = social.delta_l_sl(PS, robot, [0, 0], centre, v1 * d, 0.3, 0.7)
    dl2, _ = social.delta_l_sl(PS, robot, [0, 0], centre, v2 * d, 0.3, 0.7)
    assert dl1 >= 0 and dl2 >= 0
    assert dl2 >= dl1 - 1e-12


def test_delta_l_sl_head_on_is_the_frontal_distance():
    """A pedestrian walking straight at a still robot: P1 is straight ahead of it, so
    Delta l_sl = (1.2 + v + l_r/2) - r_pedestrian, growing strictly with v."""
    values = []
    for v in (0.5, 1.0, 1.5):
        dl, u = social.delta_l_sl(PS, [0, 0], [0, 0], [5, 0], [-v, 0], 0.3, 0.7)
        np.testing.assert_allclose(u, [-1, 0], atol=1e-12)
        assert dl == pytest.approx(1.2 + v + 0.25 - 0.3)
        values.append(float(dl))
    assert values[0] < values[1] < values[2]


def test_passing_side_sets_the_margin_where_the_robot_passes():
    """A pedestrian walking +y with the robot to its left (-x): the left is the thesis's
    narrow side (d_s = 0.5); with right-hand passing it is the wide one."""
    args = ([-3.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 1.0], 0.3, 0.7)
    left, _ = social.delta_l_sl(social.PersonalSpace(passing_side="left"), *args)
    right, _ = social.delta_l_sl(social.PersonalSpace(passing_side="right"), *args)
    assert left == pytest.approx(0.5 + 0.25 - 0.3)
    assert right == pytest.approx(0.8 + 0.25 - 0.3)


@given(coord, coord, st.floats(-1, 1), st.floats(-1, 1), coord, coord, st.floats(-1, 1),
       st.floats(-1, 1))
def test_tangent_line_touches_the_box_and_keeps_the_robot_out(rx, ry, rvx, rvy, px, py, vx, vy):
    robot, centre = np.array([[rx, ry]]), np.array([[px, py]])
    radius = 0.9
    assume(np.linalg.norm(robot - centre) > radius + 1e-3)
    h, l, dl = social.social_half_planes(centre, [vx, vy], robot, np.array([[rvx, rvy]]), 0.3,
                                         radius, PS)
    assert np.linalg.norm(h[0]) == pytest.approx(1.0)
    # Distance from the centre to the line is the box radius, the centre on the far side.
    assert l[0] - h[0] @ centre[0] == pytest.approx(-radius)
    assert h[0] @ robot[0] <= l[0] + 1e-9
    assert dl[0] >= 0


def test_tangent_point_follows_the_relative_velocity():
    """Robot heading past the pedestrian's side: the tangent is at P1 on that side, not at
    the point nearest the robot (Fig. 3.10)."""
    robot = np.array([[0.0, 0.0]])
    centre = np.array([[4.0, 0.5]])
    h, l, _ = social.social_half_planes(centre, [0, 0], robot, np.array([[1.0, 0.0]]), 0.3, 0.9,
                                        PS)
    p1 = np.array([4.0 - math.sqrt(0.9**2 - 0.5**2), 0.0])  # first hit of the ray y = 0
    u = (p1 - centre[0]) / 0.9
    np.testing.assert_allclose(h[0], -u, atol=1e-12)
    # A ray that misses the box falls back to the nearest point.
    h2, _, _ = social.social_half_planes(centre, [0, 0], robot, np.array([[0.0, -1.0]]), 0.3,
                                         0.9, PS)
    np.testing.assert_allclose(h2[0], centre[0] / np.linalg.norm(centre[0]), atol=1e-12)
