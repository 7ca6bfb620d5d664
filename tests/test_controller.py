"""The controller never emits a non-finite or out-of-limit command (docs/algorithm.md)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mpc_casadi.base.model import point_position, wheel_matrix
from mpc_casadi.control.controller import Controller, ControllerState, Outcome
from mpc_casadi.problem.structure import StepResult
from mpc_casadi.sim.adapters import build_controller
from mpc_casadi.sim.config import scenario_from_dict

SCENARIO = scenario_from_dict({"name": "c", "controller": {"horizon": 10, "step": "python"},
                               "reference": {"waypoints": [[0, 0], [10, 0]]}})
CTRL = build_controller(SCENARIO)


def assert_within_limits(ctrl: Controller, out, u_last, theta):
    st_ = ctrl.settings
    assert np.all(np.isfinite(out.u)) and np.all(np.isfinite(out.wheels))
    bound = min(st_.omega_max, -st_.omega_min)
    assert np.all(np.abs(out.wheels) <= bound * (1 + 1e-9))
    w = wheel_matrix(theta, st_.epsilon, st_.wheel_radius, st_.wheel_distance) @ out.u
    np.testing.assert_allclose(w, out.wheels, atol=1e-9)
    assert np.all(np.abs(out.u - u_last) <= st_.du_max + 1e-9)


obstacle_rows = st.lists(
    st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-2, 2), st.floats(-2, 2),
              st.floats(0.0, 1.0)), min_size=0, max_size=6)


@given(obstacle_rows, st.floats(-np.pi, np.pi), st.floats(-0.3, 0.3), st.floats(-0.3, 0.3))
def test_any_obstacles_give_a_limited_command(rows, theta, ux, uy):
    pose = np.array([0.0, 0.0, theta])
    # A last input the controller could have commanded at this heading: within the wheel
    # limits and the reverse-speed limit (scaling towards zero keeps both).
    st_ = CTRL.settings
    w = np.abs(wheel_matrix(theta, st_.epsilon, st_.wheel_radius, st_.wheel_distance) @ [ux, uy])
    ux, uy = np.array([ux, uy]) * min(1.0, st_.omega_max / max(w.max(), 1e-12))
    backward = -(np.cos(theta) * ux + np.sin(theta) * uy)
    ux, uy = np.array([ux, uy]) * min(1.0, st_.v_reverse / max(backward, 1e-12))
    state = ControllerState(np.tile([ux, uy], (10, 1)), np.array([ux, uy]))
    ref = np.tile([2.0, 0.0], (11, 1))
    out, new = CTRL.step(state, pose, point_position(pose, 0.2), ref, np.array(rows),
                         np.zeros((0, 2, 2)))
    assert_within_limits(CTRL, out, state.u_last, theta)
    answered = out.outcome in (Outcome.SOLVED, Outcome.RECOVERY)
    assert new.failures == (0 if answered else state.failures + 1)


@pytest.mark.parametrize(
    "obstacles",
    [
        np.array([[0.2, 0.0, 0.0, 0.0, 0.3]]),  # on top of the robot
        np.array([[np.nan, 1.0, 0.0, 0.0, 0.3], [1.0, np.inf, 0.0, 0.0, 0.3]]),  # tracker NaN
        np.array([[1.5, 0.0, -3.0, 0.0, 0.3]]),  # running into the robot
        np.column_stack([np.random.default_rng(0).uniform(-20, 20, (300, 2)),
                         np.zeros((300, 2)), np.full(300, 0.3)]),  # hundreds
    ],
    ids=["on-robot", "nan", "head-on", "hundreds"],
)
def test_hostile_obstacles(obstacles):
    state = CTRL.initial_state()
    pose = np.zeros(3)
    for _ in range(12):
        before = state.u_last
        out, state = CTRL.step(state, pose, point_position(pose, 0.2), np.tile([3.0, 0.0], (11, 1)),
                               obstacles, np.zeros((0, 2, 2)))
        assert_within_limits(CTRL, out, before, pose[2])
        pose = pose + [0.2 * out.u[0], 0.2 * out.u[1], 0.0]


class _FailingBackend:
    """A solver that always fails, to exercise fallback and braking."""

    def __init__(self, n, m):
        self.n, self.m = n, m

    def solve(self, settings, data):
        return StepResult(np.full((self.n, 2), np.nan), np.full((self.n + 1, 2), np.nan),
                          np.full(self.m, np.nan), False, "failed on purpose")


def test_failures_fall_back_then_brake_within_the_acceleration_limit():
    ctrl = Controller(structure=CTRL.structure, settings=CTRL.settings,
                      backend=_FailingBackend(10, 3), robot_radius=0.4, safety_distance=0.3,
                      fallback_steps=3, use_position_constraints=True)
    plan = np.tile([0.4, 0.0], (10, 1))
    state = ControllerState(plan, np.array([0.4, 0.0]))
    outcomes, speeds = [], []
    for _ in range(10):
        before = state.u_last
        out, state = ctrl.step(state, np.zeros(3), np.array([0.2, 0.0]), np.zeros((11, 2)),
                               np.zeros((0, 5)), np.zeros((0, 2, 2)))
        assert_within_limits(ctrl, out, before, 0.0)
        outcomes.append(out.outcome)
        speeds.append(out.u[0])
    assert outcomes[:3] == [Outcome.FALLBACK] * 3
    assert all(o == Outcome.BRAKE for o in outcomes[3:])
    np.testing.assert_allclose(speeds[:3], 0.4)  # the shifted plan
    np.testing.assert_allclose(speeds[3:7], [0.3, 0.2, 0.1, 0.0], atol=1e-12)  # du_max steps
    assert state.failures == 10


@given(st.floats(-np.pi, np.pi), st.floats(-0.6, 0.6), st.floats(-0.6, 0.6),
       st.floats(-3, 3), st.floats(-3, 3))
def test_the_limit_is_the_closest_admissible_command(theta, ux, uy, wx, wy):
    u_last, wanted = np.array([ux, uy]), np.array([wx, wy])
    st_ = CTRL.settings
    u, _ = CTRL._limit(wanted, u_last, theta)
    a = wheel_matrix(theta, st_.epsilon, st_.wheel_radius, st_.wheel_distance)
    bound = min(st_.omega_max, -st_.omega_min)
    assert np.all(np.abs(a @ u) <= bound * (1 + 1e-9))  # the wheels always hold
    heading = np.array([np.cos(theta), np.sin(theta)])
    assert heading @ u >= -st_.v_reverse - 1e-9  # and so does the reverse-speed limit
    # Brute force over a fine grid of the acceleration box: nothing admissible is closer.
    g = np.linspace(-st_.du_max, st_.du_max, 81)
    grid = u_last + np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    ok = np.all(np.abs(grid @ a.T) <= bound, axis=1) & (grid @ heading >= -st_.v_reverse)
    if CTRL.structure.jerk_constraints:  # u(k-2) = u(k-1): the jerk rows, robot frame
        frame = np.array([heading, [-heading[1], heading[0]]])
        ok &= np.all(np.abs((grid - u_last) @ frame.T) <= st_.ddu_max, axis=1)
    ok = grid[ok]
    if len(ok):
        assert np.all(np.abs(u - u_last) <= st_.du_max + 1e-9)
        best = np.min(np.linalg.norm(ok - wanted, axis=1))
        assert np.linalg.norm(u - wanted) <= best + 1e-9


def test_the_jerk_rows_give_way_before_the_acceleration_box():
    """Reversing on a diagonal while turning hard (a faulty run's step): the acceleration
    box allows the last step's change of (-0.1, -0.1) m/s, more than the jerk rows along
    and across the new heading can end at once, and no point meets the wheels, the box and
    the jerk rows. Before, the limiter then dropped the box too (a limit conflict); now
    only the jerk rows give way."""
    u_last, u_last2, theta = np.array([-0.2583, -0.1932]), np.array([-0.1583, -0.0932]), -1.231
    st_ = CTRL.settings
    assert CTRL.structure.jerk_constraints and CTRL.structure.acceleration_constraints
    u, conflict = CTRL._limit(np.array([-0.27, -0.15]), u_last, theta, u_last2)
    assert not conflict
    assert np.all(np.abs(u - u_last) <= st_.du_max + 1e-9)
    a = wheel_matrix(theta, st_.epsilon, st_.wheel_radius, st_.wheel_distance)
    assert np.all(np.abs(a @ u) <= min(st_.omega_max, -st_.omega_min) * (1 + 1e-9))
    heading = np.array([np.cos(theta), np.sin(theta)])
    frame = np.array([heading, [-heading[1], heading[0]]])
    jerk = frame @ (u - 2 * u_last + u_last2)
    assert np.abs(jerk).max() > st_.ddu_max  # the rows gave way: nothing met them all
