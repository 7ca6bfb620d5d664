"""Algorithm 2 and the anchor-point trajectories (thesis Chapter 4), property-based."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from mpc_casadi.anchor import AnchorKind, AnchorParams, modify_trajectory, shift, window
from mpc_casadi.anchor.collision import CONTACT_TOL
from mpc_casadi.anchor.effective import effective_obstacles

TAU, SPEED = 0.2, 0.36
NO_MAP = np.zeros((0, 2, 2))


def params(margin: float = 0.3) -> AnchorParams:
    return AnchorParams(tau=TAU, speed=SPEED, robot_radius=0.4, safety_distance=margin,
                        point_offset=0.2)


def straight_reference(n: int = 300) -> np.ndarray:
    return np.column_stack([SPEED * TAU * np.arange(n), np.zeros(n)])


@st.composite
def crossing(draw):
    """A pedestrian meeting a straight reference from the robot at (0, 0) heading +x."""
    x_c = draw(st.floats(2.0, 15.0))
    lag = draw(st.floats(-3.0, 3.0))  # the pedestrian reaches x_c this much later [s]
    side = draw(st.sampled_from([-1.0, 1.0]))
    angle = side * draw(st.floats(0.3, np.pi - 0.3))
    speed = draw(st.floats(0.3, 1.5))
    v = speed * np.array([np.cos(angle), np.sin(angle)])
    p = np.array([x_c, 0.0]) - v * (x_c / SPEED + lag)
    r = draw(st.floats(0.2, 0.4))
    return np.array([[*p, *v, r]])


def transform(points, angle, offset, mirror):
    c, s = np.cos(angle), np.sin(angle)
    m = np.array([[c, -s], [s, c]]) @ (np.diag([1.0, -1.0]) if mirror else np.eye(2))
    return points @ m.T + offset, m


def d_s(obs, margin=0.3):
    return obs[:, 4] + 0.4 + margin + 0.2


@settings(max_examples=150, deadline=None)
@given(crossing(), st.floats(-np.pi, np.pi), st.tuples(st.floats(-50, 50), st.floats(-50, 50)),
       st.booleans())
def test_invariant_under_rotation_translation_mirror(obs, angle, offset, mirror):
    ref = straight_reference()
    base = modify_trajectory(ref, ref[0], obs, NO_MAP, params())
    ref2, m = transform(ref, angle, np.array(offset), mirror)
    obs2 = obs.copy()
    obs2[:, :2] = transform(obs[:, :2], angle, np.array(offset), mirror)[0]
    obs2[:, 2:4] = obs[:, 2:4] @ m.T
    moved = modify_trajectory(ref2, ref2[0], obs2, NO_MAP, params())
    assert moved.avoided == base.avoided
    assert moved.t_new.shape == base.t_new.shape
    expect = transform(base.t_new, angle, np.array(offset), mirror)[0]
    assert np.allclose(moved.t_new, expect, atol=1e-6)
    assert np.allclose(moved.t_ref, transform(base.t_ref, angle, np.array(offset), mirror)[0],
                       atol=1e-6)


@settings(max_examples=200, deadline=None)
@given(crossing())
def test_avoidance_trajectory_is_outside_E_when_the_obstacle_is_there(obs):
    ref = straight_reference()
    res = modify_trajectory(ref, ref[0], obs, NO_MAP, params())
    assume(res.avoidances and res.avoidances[0].kind is AnchorKind.TANGENT)
    a = res.avoidances[0]
    assume(a.k_c + a.n_c < len(ref))  # the reference leaves the corridor before its end
    # T_A is T_new up to the merging point; sample i is where the robot is at i*tau.
    stop = int(np.flatnonzero(np.all(np.isclose(res.t_new, a.merging_point), axis=1))[0])
    t = TAU * np.arange(stop)
    where = obs[0, :2] + t[:, None] * obs[0, 2:4]
    dist = np.linalg.norm(res.t_new[:stop] - where, axis=1)
    assert np.all(dist >= d_s(obs)[0] - 1e-6)


@settings(max_examples=200, deadline=None)
@given(crossing())
def test_anchor_point_lies_on_the_back_line(obs):
    ref = straight_reference()
    # the thesis's case: crossing fast enough to be passed behind (not as standing)
    assume(np.array_equal(effective_obstacles(obs, ref, ref[0], params().crossing_speed), obs))
    res = modify_trajectory(ref, ref[0], obs, NO_MAP, params())
    v = obs[0, 2:4] / np.linalg.norm(obs[0, 2:4])
    p_b = obs[0, :2] - d_s(obs)[0] * v
    for a in res.avoidances:
        for p in (a.anchor_point, a.start_point, a.finish_point):
            assert abs((p - p_b) @ v) <= 1e-9 * (1 + np.linalg.norm(p))  # on l_b (Eq. 4.17)
        # P_A,s and P_A,f are where l_s and l_f meet l_b (d_s either side of P_b).
        assert np.isclose(np.linalg.norm(a.start_point - a.finish_point), 2 * d_s(obs)[0])


def static_clearance(corners, centre):
    a, b = corners[:-1], corners[1:]
    ab = b - a
    t = np.clip(np.sum((centre - a) * ab, 1) / np.maximum(np.sum(ab * ab, 1), 1e-300), 0, 1)
    return np.min(np.linalg.norm(a + t[:, None] * ab - centre, axis=1))


@settings(max_examples=150, deadline=None)
@given(crossing(), st.floats(0.0, 0.5), st.floats(0.0, 0.5))
def test_larger_safety_distance_never_closer(obs, m1, extra):
    ref = straight_reference()
    small = modify_trajectory(ref, ref[0], obs, NO_MAP, params(m1))
    large = modify_trajectory(ref, ref[0], obs, NO_MAP, params(m1 + extra))
    assume(small.avoidances and large.avoidances)
    assume(small.avoidances[0].kind is AnchorKind.TANGENT)
    assume(large.avoidances[0].kind is AnchorKind.TANGENT)
    assume(max(r.avoidances[0].k_c + r.avoidances[0].n_c for r in (small, large)) < len(ref))
    c_small = static_clearance(small.avoidances[0].corners, obs[0, :2])
    c_large = static_clearance(large.avoidances[0].corners, obs[0, :2])
    # Both touch their own E (the tangent and l_b), so the larger never comes closer.
    assert c_small >= d_s(obs, m1)[0] - 1e-9
    assert c_large >= d_s(obs, m1 + extra)[0] - 1e-9
    assert c_large >= c_small - 1e-9


@pytest.mark.parametrize("velocity", [(0.0, 0.0), (1e-12, 0.0), (1e-3, -1e-3), (0.0, -0.06),
                                      (0.15, 0.0), (0.05, 0.1)])
def test_standing_slow_and_same_direction_obstacles_are_passed(velocity):
    """Standing, slow and same-direction people are passed as standing ones (anchor/
    effective.py): T_new goes round their disc, and rejoins the reference beyond it."""
    ref = straight_reference()
    obs = np.array([[3.0, 0.1, *velocity, 0.3]])
    res = modify_trajectory(ref, ref[0], obs, NO_MAP, params())
    assert np.all(np.isfinite(res.t_new)) and np.all(np.isfinite(res.t_ref))
    assert res.avoided == (0,)
    clearance = np.linalg.norm(res.t_new - obs[0, :2], axis=1).min()
    assert clearance >= d_s(obs)[0] - 1e-6
    assert np.allclose(res.t_new[-1], ref[-1])


@pytest.mark.parametrize("offset", [(0.0, 0.0), (0.3, 0.0), (-0.5, 0.2), (0.0, 1e-14)])
@pytest.mark.parametrize("velocity", [(-1.0, 0.0), (0.0, 1.0), (1.0, 0.0), (0.7, -0.7)])
def test_obstacle_on_the_robot_gives_a_defined_result(offset, velocity):
    ref = straight_reference()
    obs = np.array([[*offset, *velocity, 0.3]])
    res = modify_trajectory(ref, ref[0], obs, NO_MAP, params())
    assert np.all(np.isfinite(res.t_new)) and np.all(np.isfinite(res.t_ref))
    assert len(res.t_new) >= 1
    for a in res.avoidances:
        assert a.kind in (AnchorKind.ESCAPE, AnchorKind.CORNER)


def test_repeated_reference_points_give_a_defined_result():
    ref = np.repeat(straight_reference(40), 3, axis=0)  # the reference waits at each point
    obs = np.array([[2.0, 3.0, 0.0, -0.6, 0.3], [1.0, 1.0, 0.5, 0.5, 0.3]])
    for r in (ref, np.zeros((60, 2)), ref[:1]):
        res = modify_trajectory(r, r[0], obs, NO_MAP, params())
        assert np.all(np.isfinite(res.t_new)) and np.all(np.isfinite(res.t_ref))


def test_non_finite_obstacles_are_ignored_and_bad_inputs_rejected():
    ref = straight_reference()
    obs = np.array([[np.nan, 1.0, 0.0, -1.0, 0.3], [np.inf, 0, 0, 0, 0.3]])
    res = modify_trajectory(ref, ref[0], obs, NO_MAP, params())
    assert res.avoided == () and np.array_equal(res.t_new, ref)
    with pytest.raises(ValueError, match="finite"):
        modify_trajectory(ref, [np.nan, 0.0], obs, NO_MAP, params())
    with pytest.raises(ValueError, match=r"shape \(M, 2\)"):
        modify_trajectory(np.zeros((0, 2)), [0.0, 0.0], obs, NO_MAP, params())
    with pytest.raises(ValueError, match="AnchorParams.tau must be a positive number"):
        AnchorParams(tau=0.0, speed=SPEED, robot_radius=0.4)


def test_crossing_pedestrian_is_avoided_behind_and_reference_merged():
    # Thesis 5.5 at t = 2 s: the pedestrian would cross ~0.3 m from the reference.
    t = TAU * np.arange(300)
    ref = np.column_stack([t, t]) * SPEED / np.sqrt(2)
    k = 10
    obs = np.array([[-1 + 0.3 * k * TAU, 11 - 0.4 * k * TAU, 0.3, -0.4, 0.3]])
    res = modify_trajectory(ref[k:], ref[k], obs, NO_MAP, params())
    assert res.avoided == (0,)
    a = res.avoidances[0]
    v = obs[0, 2:4] / 0.5
    # The anchor is behind the obstacle (on l_b), on the robot's side of its path.
    assert (a.anchor_point - obs[0, :2]) @ v == pytest.approx(-d_s(obs)[0])
    normal = np.array([-v[1], v[0]])
    assert np.sign((a.anchor_point - obs[0, :2]) @ normal) == np.sign(
        (ref[k] - obs[0, :2]) @ normal)
    # T_new starts at the robot; T_ref goes straight from the robot to P_f, then the
    # original reference from P_f on.
    assert np.allclose(res.t_new[0], ref[k]) and np.allclose(res.t_ref[0], ref[k])
    tail = ref[k:][a.ref_index:]
    assert np.allclose(res.t_ref[-len(tail):], tail)
    assert np.allclose(res.merging_point, a.merging_point)
    # Sample spacing is the reference's (re-timed at its speed).
    steps = np.linalg.norm(np.diff(res.t_new[:50], axis=0), axis=1)
    assert np.all(steps <= SPEED * TAU + 1e-9)


def test_wall_across_the_avoidance_stops_algorithm_2():
    t = TAU * np.arange(300)
    ref = np.column_stack([t, t]) * SPEED / np.sqrt(2)
    obs = np.array([[-0.4, 10.2, 0.3, -0.4, 0.3]])
    wall = np.array([[[-3.0, 4.0], [2.0, 4.0]]])  # between the robot and the anchor
    res = modify_trajectory(ref[10:], ref[10], obs, wall, params())
    assert res.avoided == () and res.rejected == (0,)
    assert np.array_equal(res.t_new, ref[10:])


def test_two_pedestrians_from_opposite_sides_are_both_avoided():
    ref = straight_reference(300)
    first = np.array([[4.0, 6.0, 0.0, -0.6, 0.3]])  # crosses x = 4 at t = 10 s
    alone = modify_trajectory(ref, ref[0], first, NO_MAP, params())
    assert alone.avoided == (0,)
    # A second pedestrian, from the other side, reaches T_new (after the first merging
    # point) exactly when T_new does.
    i = int(np.flatnonzero(alone.t_new[:, 0] > 12.0)[0])
    second = np.array([[*(alone.t_new[i] - np.array([0.0, 0.6]) * TAU * i), 0.0, 0.6, 0.3]])
    both = modify_trajectory(ref, ref[0], np.vstack([first, second]), NO_MAP, params())
    assert both.avoided == (0, 1)
    a0, a1 = both.avoidances
    # The second avoidance starts at the first's merging point (GetClosestRefPoint),
    # and the anchors lie on opposite sides of the reference.
    assert np.allclose(a1.reference_point, a0.merging_point, atol=SPEED * TAU)
    assert np.sign(a0.anchor_point[1]) == -np.sign(a1.anchor_point[1])
    # Each avoidance trajectory keeps clear of its pedestrian at the predicted times.
    t = TAU * np.arange(len(both.t_new))
    for obs in (first, second):
        where = obs[0, :2] + t[:, None] * obs[0, 2:4]
        assert np.min(np.linalg.norm(both.t_new - where, axis=1)) >= d_s(obs)[0] - 1e-6


def test_shift_and_window():
    ref = straight_reference(5)
    assert np.array_equal(shift(ref), ref[1:])
    assert np.array_equal(shift(ref[:1]), ref[:1])
    w = window(ref, 7)
    assert w.shape == (8, 2) and np.array_equal(w[5:], np.repeat(ref[-1:], 3, axis=0))
    assert CONTACT_TOL < 1e-3


def test_a_crowd_is_bounded_by_max_avoidances():
    rng = np.random.default_rng(1)
    ref = straight_reference(300)
    hit = rng.integers(5, 150, 200)
    angle = rng.uniform(0, 2 * np.pi, 200)
    v = 0.8 * np.column_stack([np.cos(angle), np.sin(angle)])
    obs = np.column_stack([ref[hit] - v * (TAU * hit)[:, None], v, np.full(200, 0.3)])
    res = modify_trajectory(ref, ref[0], obs, NO_MAP, params())
    assert 1 <= len(res.avoided) <= params().max_avoidances
    assert np.all(np.isfinite(res.t_new)) and np.all(np.isfinite(res.t_ref))
