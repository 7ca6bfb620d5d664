"""The command limiter honours ``acceleration_constraints`` (thesis Fig. 5.8), and
``avoidance.obstacle_prediction: held`` places every stage's constraint where the
pedestrian is measured (thesis Section 3.7, docs/anchor_points.md)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mpc_casadi.base.model import point_position, wheel_matrix
from mpc_casadi.control.constraints import ConstraintParams, assemble
from mpc_casadi.sim.adapters import build_controller
from mpc_casadi.sim.config import ScenarioError, scenario_from_dict


def _controller(acceleration: bool):
    return build_controller(scenario_from_dict({
        "name": "limiter", "controller": {"horizon": 10, "backend": "opti",
                                          "acceleration_constraints": acceleration},
        "reference": {"mode": "goals", "waypoints": [[20.0, 0.0]]}}))


FREE, BOXED = _controller(False), _controller(True)


def _first_command(ctrl):
    pose = np.zeros(3)
    out, _ = ctrl.step(ctrl.initial_state(), pose, point_position(pose, 0.2),
                       np.tile([20.0, 0.0], (11, 1)), np.zeros((0, 5)), np.zeros((0, 2, 2)))
    return out


def test_without_acceleration_constraints_the_first_command_reaches_full_speed():
    out = _first_command(FREE)
    v_max = FREE.settings.v_max
    assert np.linalg.norm(out.u) >= 0.99 * v_max  # from rest, straight ahead: both wheels at
    assert np.max(np.abs(out.wheels)) <= FREE.settings.omega_max * (1 + 1e-9)  # their bound
    assert not out.limit_conflict


def test_with_acceleration_constraints_the_first_command_stays_in_the_box():
    out = _first_command(BOXED)
    assert np.all(np.abs(out.u) <= BOXED.settings.du_max + 1e-9)
    assert np.linalg.norm(out.u) < 0.5 * BOXED.settings.v_max


@given(st.floats(-np.pi, np.pi), st.floats(-0.6, 0.6), st.floats(-0.6, 0.6),
       st.floats(-3, 3), st.floats(-3, 3))
def test_without_the_box_the_limit_is_the_closest_command_within_the_wheels(theta, ux, uy,
                                                                           wx, wy):
    u_last, wanted = np.array([ux, uy]), np.array([wx, wy])
    st_ = FREE.settings
    u, conflict = FREE._limit(wanted, u_last, theta)
    a = wheel_matrix(theta, st_.epsilon, st_.wheel_radius, st_.wheel_distance)
    bound = min(st_.omega_max, -st_.omega_min)
    heading = np.array([np.cos(theta), np.sin(theta)])
    assert np.all(np.abs(a @ u) <= bound * (1 + 1e-9))
    assert heading @ u >= -st_.v_reverse - 1e-9
    assert not conflict  # zero is always admissible: no heading change can empty the set
    # Brute force over the wheel set (a parallelogram in u): nothing admissible is closer.
    g = np.linspace(-1.2, 1.2, 241)
    grid = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    ok = grid[np.all(np.abs(grid @ a.T) <= bound, axis=1) & (grid @ heading >= -st_.v_reverse)]
    best = np.min(np.linalg.norm(ok - wanted, axis=1))
    assert np.linalg.norm(u - wanted) <= best + 1e-9
    # The same command under the box is never farther from u_last than du_max.
    boxed, boxed_conflict = BOXED._limit(wanted, u_last, theta)
    if not boxed_conflict:
        assert np.all(np.abs(boxed - u_last) <= st_.du_max + 1e-9)


PARAMS = ConstraintParams(n_slots=2, horizon=5, tau=0.2, robot_radius=0.4, epsilon=0.2,
                          margin=0.3)
PRED = np.column_stack([np.linspace(0.0, 0.5, 6), np.zeros(6)])
WALKER = np.array([[3.0, -1.0, 0.0, 1.0, 0.3]])  # crossing the robot's path


def test_held_prediction_puts_every_stage_at_the_measured_position():
    held = assemble(replace(PARAMS, predict_obstacles=False), PRED, WALKER, np.zeros((0, 2, 2)))
    still = assemble(PARAMS, PRED, WALKER * [1, 1, 0, 0, 1], np.zeros((0, 2, 2)))
    moving = assemble(PARAMS, PRED, WALKER, np.zeros((0, 2, 2)))
    np.testing.assert_allclose(held.h, still.h)  # as if the pedestrian stood where seen
    np.testing.assert_allclose(held.l, still.l)
    # Every stage's line touches the contact circle round the measured centre ...
    contact = 0.4 + 0.3 + 0.2
    centre = WALKER[0, :2]
    np.testing.assert_allclose(held.h[0] @ centre - held.l[0], contact, atol=1e-12)
    # ... while the predicted ones follow the pedestrian up (0.2 m a stage).
    centres = centre + np.arange(6)[:, None] * [0.0, 0.2]
    gap = np.einsum("ij,ij->i", moving.h[0], centres) - moving.l[0]
    np.testing.assert_allclose(gap, contact, atol=1e-12)
    assert not np.allclose(moving.l[0], held.l[0])


def test_obstacle_prediction_is_validated():
    good = {"name": "x", "reference": {"waypoints": [[0, 0], [1, 0]]},
            "avoidance": {"obstacle_prediction": "held"}}
    assert scenario_from_dict(good).avoidance.obstacle_prediction == "held"
    bad = {**good, "avoidance": {"obstacle_prediction": "linear"}}
    with pytest.raises(ScenarioError, match="obstacle_prediction"):
        scenario_from_dict(bad, "s.yaml")


def test_without_wheel_rows_in_the_qp_the_command_keeps_the_plans_direction():
    """Baseline: with velocity_constraints none the limiter sent the closest admissible
    command, which kept the speed and dropped the turn; the thesis's linear-only wall runs
    drove through the wall (clearance -0.39 m)."""
    for velocity, keeps in (("none", True), ("linear", False)):
        ctrl = build_controller(scenario_from_dict(
            {"name": "c", "controller": {"velocity_constraints": velocity,
                                         "acceleration_constraints": False,
                                         "solver": "daqp" if velocity == "linear" else "ipopt",
                                         "backend": "opti"},
             "reference": {"waypoints": [[0, 0], [10, 0]]}}, "c"), notify=lambda _: None)
        asked = np.array([0.5, 0.4])  # full speed ahead and a sharp turn, heading 0
        u, _ = ctrl._limit(asked, np.zeros(2), 0.0)
        s = ctrl.settings
        wheels = wheel_matrix(0.0, s.epsilon, s.wheel_radius, s.wheel_distance) @ u
        assert np.all(np.abs(wheels) <= s.omega_max * (1 + 1e-9))
        along = abs(u[0] * asked[1] - u[1] * asked[0]) < 1e-12
        assert along == keeps
