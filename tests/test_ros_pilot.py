"""The controller node's step without ROS (``mpc_casadi/ros/pilot.py``): the plan's end
stops the robot within the acceleration limit, a scan is placed at its own stamp, and a
sensor-order scan is the simulator's scan."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mpc_casadi.base.model import point_position, rk4_unicycle
from mpc_casadi.codegen.anchor import CAnchorGenerator
from mpc_casadi.control.c_step import CController
from mpc_casadi.control.controller import Outcome
from mpc_casadi.perception import laser
from mpc_casadi.ros.inputs import Reason
from mpc_casadi.ros.params import from_parameters, scenario_of
from mpc_casadi.ros.pilot import Pilot, PoseHistory
from mpc_casadi.sim import adapters

SPEC = laser.LaserSpec(range_max=10.0, resolution_deg=1.0)


def _pilot(**values) -> Pilot:
    params = from_parameters(values)
    return Pilot(params, adapters.build_controller(scenario_of(params), notify=lambda m: None))


@pytest.mark.parametrize("mode", ["progress", "track"])
def test_the_plans_end_stops_the_robot_within_the_acceleration_limit_and_says_so_once(mode):
    pilot = _pilot(**{"controller.horizon": 10, "plan_mode": mode})
    tau, a_max = pilot.ctrl.settings.tau, pilot.params.robot.a_max
    pose = np.array([-0.2, 0.0, 0.0])  # P at the plan's start
    pilot.plan("odom", np.array([[0.0, 0.0], [2.0, 0.0]]))
    ticks = []
    for k in range(120):
        t = k * tau
        pilot.odometry(t, "odom", pose)
        pilot.scan(t, SPEC, np.full(SPEC.n_beams, np.inf))  # free space
        tick = pilot.tick(t)
        ticks.append(tick)
        pose = rk4_unicycle(pose, tick.v, tick.omega, tau, 10)
    u = np.array([t.out.u for t in ticks])
    assert np.all(np.abs(np.diff(u, axis=0)) <= a_max * tau * (1 + 1e-9))
    ends = [i for i, t in enumerate(ticks) if t.reason is Reason.PLAN_END]
    assert ends and ends == list(range(ends[0], len(ticks)))  # it stays stopped
    assert all(ticks[i].outcome == Outcome.HOLD for i in ends)
    assert [t.log for t in ticks if t.log] == ["braking: the plan's end is reached"]
    assert np.linalg.norm(u[-1]) == 0.0 and not ticks[-1].publish  # at rest: silent
    assert ticks[ends[0]].publish  # ... after commanding the stop
    p = point_position(pose, pilot.params.robot.epsilon)
    tol = pilot.params.xy_goal_tolerance
    if mode == "track":  # the tolerance at P: base_link stands epsilon short
        assert np.linalg.norm(p - [2.0, 0.0]) <= tol + 0.05
    else:  # at base_link, as Nav2's goal checker reads it
        assert np.linalg.norm(pose[:2] - [2.0, 0.0]) <= tol


def test_without_odometry_nothing_is_commanded():
    pilot = _pilot()
    pilot.plan("odom", np.array([[0.0, 0.0], [2.0, 0.0]]))
    tick = pilot.tick(0.0)
    assert tick.outcome is None and not tick.publish and tick.log == "braking: no odometry yet"


def test_a_scan_is_placed_where_the_robot_was_at_its_stamp():
    history = PoseHistory()
    history.add(0.0, np.array([0.0, 0.0, 3.1]))
    history.add(1.0, np.array([1.0, 2.0, -3.1]))
    mid = history.at(0.5)
    assert mid[:2] == pytest.approx([0.5, 1.0])
    assert math.remainder(mid[2] - math.pi, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    assert history.at(2.0)[0] == 1.0 and history.at(-1.0)[0] == 0.0  # the ends held
    history.add(0.5, np.zeros(3))  # time went back: the history starts again
    assert history.at(10.0)[0] == 0.0 and history.at(-10.0)[0] == 0.0


@pytest.mark.parametrize("theta", [0.0, 0.7, -2.9, 3.14159])
def test_a_scan_in_the_sensors_order_placed_at_the_pose_is_the_simulators(theta):
    pose = np.array([1.0, -2.0, theta])
    segments = np.array([[[-5.0, 3.0], [5.0, 3.0]], [[4.0, -5.0], [4.0, 5.0]]])
    circles = np.array([[0.0, 0.0, 0.3]])
    world = laser.scan(SPEC, pose, segments, circles, None)
    again = laser.placed(SPEC, pose, laser.sensor_ranges(SPEC, theta, world))
    assert np.array_equal(again.angles, world.angles)
    assert np.array_equal(again.ranges, world.ranges) and np.isfinite(world.ranges).any()


def _drive(step: str, anchor_points: bool) -> tuple[Pilot, np.ndarray]:
    """60 ticks along a plan between walls, a person crossing it northwards at 0.5 m/s."""
    segments = np.array([[[-1.0, 0.9], [4.0, 0.9]], [[1.5, -0.5], [1.5, -0.2]]])
    generator = "compiled" if step == "c" else "python"
    pilot = _pilot(**{"controller.horizon": 10, "controller.step": step,
                      "avoidance.anchor_generator": generator,
                      "avoidance.anchor_points": anchor_points, "people_topic": "people",
                      "plan_mode": "track"})
    tau, pose, u = pilot.ctrl.settings.tau, np.array([-0.2, 0.0, 0.0]), []
    pilot.plan("odom", np.array([[0.0, 0.0], [3.0, 0.0]]))
    for k in range(60):
        t = k * tau
        pilot.odometry(t, "odom", pose)
        world = laser.scan(SPEC, pose, segments, np.zeros((0, 3)), None)
        pilot.scan(t, SPEC, laser.sensor_ranges(SPEC, pose[2], world))
        pilot.people(t, "odom", np.array([[2.0, -2.0 + 0.5 * t, 0.0, 0.5, 0.3]]), np.array([7]))
        tick = pilot.tick(t)
        u.append((*tick.out.u, int(tick.outcome)))
        pose = rk4_unicycle(pose, tick.v, tick.omega, tau, 10)
    return pilot, np.array(u)


def test_the_node_runs_the_c_step_when_asked_and_commands_what_the_python_step_does():
    """With anchor points the compiled generator (run with the C step here) is built once
    per node."""
    runs = {}
    for anchor_points in (False, True):
        for step in ("python", "c"):
            pilot, runs[step, anchor_points] = _drive(step, anchor_points)
            assert isinstance(pilot.ctrl, CController) == (step == "c")
            assert (pilot.anchor_generator is None) == (not anchor_points)
            if anchor_points:
                assert isinstance(pilot.anchor_generator, CAnchorGenerator) == (step == "c")
        np.testing.assert_allclose(runs["c", anchor_points], runs["python", anchor_points],
                                   rtol=0, atol=1e-9)
    assert np.max(np.abs(runs["c", False][:, :2])) > 0.1  # it moved
    # the generator did bend the reference
    assert np.max(np.abs(runs["c", True] - runs["c", False])) > 0.1


def test_non_finite_odometry_is_refused_and_an_error_in_the_step_brakes():
    pilot = _pilot(**{"controller.horizon": 10})
    tau, a_max = pilot.ctrl.settings.tau, pilot.params.robot.a_max
    pose, ticks = np.array([-0.2, 0.0, 0.0]), []
    pilot.plan("odom", np.array([[0.0, 0.0], [4.0, 0.0]]))
    for k in range(45):
        t = k * tau
        pilot.odometry(t, "odom", pose if not 20 <= k < 25 else pose + [np.nan, 0, 0])
        pilot.scan(t, SPEC, np.full(SPEC.n_beams, np.inf))
        if k >= 35:  # the controller step raises: the node asks the pilot to brake
            ticks.append(pilot.failed(t, RuntimeError("boom")))
        else:
            ticks.append(pilot.tick(t))
        pose = rk4_unicycle(pose, ticks[-1].v, ticks[-1].omega, tau, 10)
    u = np.array([t.out.u for t in ticks])
    assert np.all(np.abs(np.diff(u, axis=0)) <= a_max * tau * (1 + 1e-9))
    assert [t.reason for t in ticks[20:25]] == [Reason.ODOMETRY_REFUSED] * 5
    assert ticks[20].log.startswith("braking: odometry refused: nan")
    assert ticks[25].reason is Reason.NONE and ticks[30].outcome == Outcome.SOLVED
    assert all(t.reason is Reason.ERROR and t.outcome == Outcome.HOLD for t in ticks[35:])
    assert np.linalg.norm(u[34]) > 0.2 and np.linalg.norm(u[-1]) < np.linalg.norm(u[34])


@pytest.mark.parametrize("clock", [0.0, 1.798e9])
def test_odometry_on_a_wall_clock_is_taken_and_a_non_finite_stamp_refused(clock):
    """A robot's stamps are seconds since 1970 (1.8e9), far beyond the 1e6 m that bounds a
    pose: only the pose is held to that bound; the stamp needs to be finite."""
    pilot = _pilot(**{"controller.horizon": 10})
    tau = pilot.ctrl.settings.tau
    pilot.plan("odom", np.array([[0.0, 0.0], [4.0, 0.0]]))
    pose, ticks = np.array([-0.2, 0.0, 0.0]), []
    for k in range(8):
        t = clock + k * tau
        pilot.odometry(t if k != 5 else math.nan, "odom", pose)
        pilot.scan(t, SPEC, np.full(SPEC.n_beams, np.inf))
        ticks.append(pilot.tick(t))
    assert ticks[3].reason is Reason.NONE and ticks[3].outcome == Outcome.SOLVED
    assert ticks[5].reason is Reason.ODOMETRY_REFUSED
    assert ticks[5].log.startswith("braking: odometry refused: stamp nan")
