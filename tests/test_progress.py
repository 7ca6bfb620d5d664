"""A reference by progress along any path (mpc_casadi/planning/progress.py): P projected
ahead and never back, what lies behind pruned, the window timed from the progress and
slowing into the end, a new plan taken from where the robot is, and the goal checked at
base_link with the tolerance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mpc_casadi.planning.progress import ProgressParams, ProgressReference

EPS, TAU, N, SPEED = 0.2, 0.2, 20, 0.36


def rotation(angle_deg: float) -> np.ndarray:
    a = math.radians(angle_deg)
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def params(tolerance: float = 0.25) -> ProgressParams:
    return ProgressParams(speed=SPEED, horizon=N, tau=TAU, epsilon=EPS, tolerance=tolerance)


FRAMES = [(0.0, (0.0, 0.0)), (37.0, (3.5, -8.25))]


@pytest.mark.parametrize("angle, offset", FRAMES)
def test_progress_never_jumps_back_to_a_leg_that_passes_near(angle, offset):
    rot, off = rotation(angle), np.array(offset)
    world = lambda pts: np.asarray(pts, float) @ rot.T + off  # noqa: E731
    # out along y = 0 and back along y = 0.6: a path that passes the robot twice
    path = world([[0.0, 0.0], [4.0, 0.0], [4.0, 0.6], [0.0, 0.6]])
    ref = ProgressReference(params(), path, world([[0.5, 0.1]])[0])
    assert np.allclose(ref.points[0], world([[0.5, 0.0]])[0])
    walked = 0.5
    for x in np.linspace(0.6, 3.0, 25):  # P drifts to the middle between the legs
        y = 0.1 + 0.2 * (x - 0.6) / 2.4
        walked += ref.update(world([[x, y]])[0])
        # projected on the outward leg, never on the way back, and what is behind pruned
        assert np.allclose(ref.points[0], world([[x, 0.0]])[0], atol=1e-9)
        assert ref.progress == 0.0
        assert ref.length == pytest.approx(4.0 - x + 0.6 + 4.0 + EPS)
    assert walked == pytest.approx(3.0)
    # backing off does not move the progress back
    assert ref.update(world([[2.0, 0.1]])[0]) == 0.0
    assert np.allclose(ref.points[0], world([[3.0, 0.0]])[0])


@pytest.mark.parametrize("angle, offset", FRAMES)
def test_the_window_runs_at_the_speed_and_slows_into_where_p_ends(angle, offset):
    rot, off = rotation(angle), np.array(offset)
    goal = rot @ np.array([5.0, 0.0]) + off
    ref = ProgressReference(params(), np.vstack([off, goal]), off + rot @ [0.0, 0.05])
    window, done = ref.follow(off + rot @ [0.0, 0.05], off - rot @ [EPS, 0.0])
    steps = np.linalg.norm(np.diff(window, axis=0), axis=1)
    assert not done
    assert np.allclose(window[0], off)
    assert np.allclose(steps, SPEED * TAU)  # far from the end: the speed
    p_end = goal + EPS * rot @ [1.0, 0.0]  # where P stands when base_link is at the goal
    for x in np.linspace(0.3, 4.6, 15):  # P walks on, within the projection's search
        p = rot @ np.array([x, 0.0]) + off
        window, _ = ref.follow(p, p - EPS * rot @ [1.0, 0.0])
    steps = np.linalg.norm(np.diff(window, axis=0), axis=1)
    assert np.allclose(window[-1], p_end)
    assert (np.diff(steps[steps > 1e-12]) <= 1e-12).all()  # slowing down, never speeding
    assert steps[steps > 1e-12][-1] < 0.5 * SPEED * TAU  # slowed down
    assert steps[-1] < 1e-9  # at rest at the end


@pytest.mark.parametrize("first", [(-1.0, 0.3), (0.8, -0.2), (2.5, 0.0)])
def test_a_new_plan_is_taken_from_where_the_robot_is_whatever_its_first_pose(first):
    rot, off = rotation(-21.0), np.array([2.0, 1.0])
    world = lambda pts: np.asarray(pts, float) @ rot.T + off  # noqa: E731
    ref = ProgressReference(params(), world([[0.0, 0.0], [6.0, 0.0]]), world([[0.2, 0.0]])[0])
    for x in np.linspace(0.3, 1.5, 7):
        ref.follow(world([[x, 0.0]])[0], world([[x - EPS, 0.0]])[0])
    p = world([[1.5, 0.02]])[0]
    before = ref.at(ref.window_arcs())
    # replanned from a first pose behind, beside or ahead of the robot
    ref.replace(world([first, [6.0, 0.0]]), p)
    window, _ = ref.follow(p, p - rot @ [EPS, 0.0])
    heading = np.diff(window, axis=0)
    along = heading @ (rot @ [1.0, 0.0])
    if first[0] <= 1.5:  # the robot is along the new plan: it goes on, no turn-round
        assert (along > 0).all()
        a, b = world([first, [6.0, 0.0]])
        normal = np.array([-(b - a)[1], (b - a)[0]]) / np.linalg.norm(b - a)
        # the window starts at P's projection on the new plan, beside the old window's
        assert np.linalg.norm(window[0] - p) == pytest.approx(abs((p - a) @ normal))
        assert np.linalg.norm(window[0] - before[0]) < 0.25
    else:  # the plan starts ahead: the window starts at its first point, ahead
        assert np.allclose(window[0], world([first])[0])


def test_the_same_plan_republished_changes_nothing():
    path = np.array([[0.0, 0.0], [3.0, 1.0], [6.0, 1.0]])
    ref = ProgressReference(params(), path, np.array([0.1, 0.0]))
    p = np.array([1.5, 0.55])
    ref.update(p)
    before = ref.at(ref.window_arcs())
    ref.replace(path, p)
    assert np.allclose(ref.at(ref.window_arcs()), before)


@pytest.mark.parametrize("gap, done", [(0.24, True), (0.26, False)])
def test_the_goal_is_checked_at_base_link_with_the_tolerance(gap, done):
    rot, off = rotation(63.0), np.array([-4.0, 2.0])
    goal = off + rot @ [3.0, 0.0]
    ref = ProgressReference(params(0.25), np.vstack([off, goal]), off)
    base = goal - gap * rot @ [1.0, 0.0]
    _, reached = ref.follow(base + EPS * rot @ [1.0, 0.0], base)
    assert reached is done


def test_p_at_the_goal_is_not_base_link_at_the_goal():
    goal = np.array([3.0, 0.0])
    ref = ProgressReference(params(0.1), np.array([[0.0, 0.0], goal]), np.zeros(2))
    _, reached = ref.follow(goal, goal - [EPS, 0.0])  # P on the goal, base_link 0.2 short
    assert not reached


def test_a_non_finite_plan_is_refused():
    with pytest.raises(ValueError, match="finite"):
        ProgressReference(params(), np.array([[0.0, 0.0], [np.nan, 1.0]]), np.zeros(2))
