"""A robot's client written against the controller node's topics alone, as an integrator
would from docs/ros2.md: its own unicycle, its own ray-cast laser (a wall along the way)
and the clock, publishing ``/clock``, ``odom``, ``scan`` and ``plan`` and listening to
``cmd_vel`` and ``~/status`` (it uses none of the package's simulator). It feeds the node
junk: non-finite plans, deactivation, scans at range_max, NaN or zero."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy", reason="the 'ros' extra: pip install -e '.[ros]'")

from geometry_msgs.msg import PoseStamped, Twist  # noqa: E402
from nav_msgs.msg import Odometry, Path  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.lifecycle import TransitionCallbackReturn  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from mpc_casadi.ros.controller_node import ControllerNode  # noqa: E402

pytestmark = pytest.mark.ros
TAU, A_MAX, RADIUS, WALL_Y, BEAMS = 0.2, 0.5, 0.4, 0.9, 360
#: Wall-clock guard for one step's answer [s]; the steps are paced by the node.
GUARD = 20.0


def _stamp(msg, t: float, frame: str):
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), int(round((t % 1) * 1e9))
    msg.header.frame_id = frame
    return msg


def _path(t: float, points) -> Path:
    msg = _stamp(Path(), t, "odom")
    for x, y in points:
        pose = _stamp(PoseStamped(), t, "odom")
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


class Client:
    """The robot: a unicycle stepped by tau per controller step, a 360-beam laser."""

    def __init__(self, nodes: list, **params):
        values = {"use_sim_time": True, "controller_frequency": 1 / TAU,
                  "robot_radius": RADIUS, "robot.a_max": A_MAX, "controller.horizon": 10,
                  **params}
        self.ctrl = ControllerNode(parameter_overrides=[Parameter(k, value=v)
                                                        for k, v in values.items()])
        assert self.ctrl.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert self.ctrl.trigger_activate() == TransitionCallbackReturn.SUCCESS
        self.node = rclpy.create_node("client")
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.clock = self.node.create_publisher(Clock, "/clock", reliable)
        self.odom = self.node.create_publisher(Odometry, "odom", reliable)
        self.scan = self.node.create_publisher(LaserScan, "scan", reliable)
        self.plan = self.node.create_publisher(Path, "plan", latched)
        self.status: list[dict] = []
        self.commands: list[tuple[float, float, float]] = []  # (t, v, omega)
        self.node.create_subscription(String, "/mpc_casadi_controller/status",
                                      lambda m: self.status.append(json.loads(m.data)), 100)
        self.node.create_subscription(Twist, "cmd_vel", lambda m: self.commands.append(
            (self.t, m.linear.x, m.angular.z)), 100)
        self.executor = SingleThreadedExecutor()
        for node in (self.ctrl, self.node):
            self.executor.add_node(node)
            nodes.append(node)
        self.pose, self.t, self.clearance = np.array([0.0, 0.0, 0.0]), TAU, []

    def ranges(self, kind: str) -> list[float]:
        if kind != "wall":
            return [{"range_max": 10.0, "nan": math.nan, "zero": 0.0, "inf": math.inf}[kind]
                    ] * BEAMS
        x, y, th = self.pose
        a = th - math.pi + 2 * math.pi * np.arange(BEAMS) / BEAMS
        with np.errstate(divide="ignore"):
            r = np.where(np.sin(a) > 1e-9, (WALL_Y - y) / np.sin(a), np.inf)
        return np.where(r <= 10.0, r, np.inf).astype(np.float32).tolist()

    def step(self, scan: str = "wall", answer: bool = True) -> None:
        """Publish the clock, odometry and a scan at t; wait for the node's step; move
        the robot by tau with the newest command."""
        x, y, th = self.pose
        self.clock.publish(Clock(clock=_stamp(Odometry(), self.t, "").header.stamp))
        odom = _stamp(Odometry(), self.t, "odom")
        odom.child_frame_id = "base_link"
        odom.pose.pose.position.x, odom.pose.pose.position.y = x, y
        odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = (math.sin(th / 2),
                                                                      math.cos(th / 2))
        self.odom.publish(odom)
        msg = _stamp(LaserScan(), self.t, "base_link")
        msg.angle_min, msg.angle_increment = -math.pi, 2 * math.pi / BEAMS
        msg.angle_max = math.pi - msg.angle_increment
        msg.range_min, msg.range_max, msg.ranges = 0.05, 10.0, self.ranges(scan)
        self.scan.publish(msg)
        n, start = len(self.status), time.monotonic()
        while answer and time.monotonic() - start < GUARD and not (
                len(self.status) > n and self.status[-1]["stamp"] >= self.t - 1e-6):
            self.executor.spin_once(timeout_sec=0.05)
        for _ in range(3):
            self.executor.spin_once(timeout_sec=0.0)
        assert not answer or self.status[-1]["stamp"] >= self.t - 1e-6, "no step"
        v, w = self.commands[-1][1:] if self.commands else (0.0, 0.0)
        self.pose = self.pose + TAU * np.array([v * math.cos(th + w * TAU / 2),
                                                v * math.sin(th + w * TAU / 2), w])
        self.clearance.append(WALL_Y - self.pose[1] - RADIUS)
        self.t = round(self.t + TAU, 9)

    def u(self, since: int = 0) -> np.ndarray:
        return np.array([s["u"] for s in self.status[since:]])


@pytest.fixture
def ros():
    rclpy.init()
    nodes: list = []
    yield nodes
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown()


PLAN = [(0.0, 0.0), (3.0, 0.0), (8.0, 0.0)]


def _within_a_max(u: np.ndarray) -> bool:
    return bool(np.all(np.abs(np.diff(u, axis=0)) <= A_MAX * TAU * (1 + 1e-9) + 1e-12))


def test_a_nan_or_inf_plan_is_refused_the_node_stays_alive_and_brakes_to_zero(ros, capfd):
    c = Client(ros)
    c.plan.publish(_path(c.t, PLAN))
    for _ in range(20):
        c.step()
    assert c.status[-1]["outcome"] == "SOLVED" and c.commands[-1][1] > 0.2
    refused_at = len(c.status)
    c.plan.publish(_path(c.t, [(0.0, 0.0), (math.nan, 0.0), (8.0, 0.0)]))
    for _ in range(12):
        c.step()
    c.plan.publish(_path(c.t, [(0.0, 0.0), (math.inf, 1.0)]))
    for _ in range(6):
        c.step()
    held = c.status[refused_at + 1:]
    assert all(s["reason"] == "PLAN_REFUSED" and s["outcome"] == "HOLD" for s in held)
    assert _within_a_max(c.u())
    assert c.commands[-1][1:] == (0.0, 0.0) and np.all(c.u()[-1] == 0.0)  # a zero followed
    c.plan.publish(_path(c.t, [tuple(c.pose[:2]), (8.0, 0.0)]))
    for _ in range(10):
        c.step()
    assert c.status[-1]["outcome"] == "SOLVED" and c.commands[-1][1] > 0.05  # alive: resumes
    err = capfd.readouterr().err
    assert err.count("braking: plan refused: nan at pose 1") == 1, err  # one line


def test_deactivate_then_activate_ramps_up_from_the_zero_published(ros):
    c = Client(ros)
    c.plan.publish(_path(c.t, PLAN))
    for _ in range(20):
        c.step()
    assert c.commands[-1][1] > 0.3
    assert c.ctrl.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
    for _ in range(5):
        c.step(answer=False)
    assert c.commands[-1][1:] == (0.0, 0.0)
    resumed = len(c.status)
    assert c.ctrl.trigger_activate() == TransitionCallbackReturn.SUCCESS
    for _ in range(15):
        c.step()
    u = np.vstack([[0.0, 0.0], c.u(resumed)])  # from the zero published at deactivate
    assert _within_a_max(u) and np.abs(u[-1]).max() > 0.3


def _junk_run(ros, kind: str | None) -> Client:
    c = Client(ros)
    c.plan.publish(_path(c.t, PLAN))
    for k in range(60):
        c.step("wall" if kind is None or not 15 <= k < 30 else kind)
    return c


@pytest.mark.slow
@pytest.mark.parametrize("kind, reason", [("range_max", "SCAN_EMPTY"), ("inf", "SCAN_EMPTY"),
                                          ("nan", "SCAN_INVALID"), ("zero", "SCAN_INVALID")])
def test_junk_scans_are_blind_make_no_track_and_keep_the_wall_clearance(ros, kind, reason):
    clean = _junk_run(ros, None)
    for node in ros:
        node.destroy_node()
    ros.clear()
    c = _junk_run(ros, kind)
    junk = c.status[15:30]
    outcomes = [s["outcome"] for s in junk]
    if reason == "SCAN_INVALID":  # no information at all: blind at once
        assert outcomes == ["BLIND"] * 15 and {s["reason"] for s in junk} == {reason}
    else:  # free space is no blindness until no return has come for scan_timeout
        late = junk[4:]
        assert [s["outcome"] for s in late] == ["BLIND"] * len(late)
        assert {s["reason"] for s in late} == {reason}
    assert all(s["tracks"] == 0 for s in c.status)  # no phantom, on the robot or elsewhere
    assert all(s["tracks"] == 0 for s in clean.status)
    assert _within_a_max(c.u())
    assert np.linalg.norm(c.u()[29]) < np.linalg.norm(c.u()[14])  # it braked
    assert c.status[-1]["outcome"] == "SOLVED" and c.status[-1]["reason"] == "NONE"
    assert min(c.clearance) >= min(clean.clearance) - 0.02  # as without the junk
    assert min(clean.clearance) > 0.3


def test_a_failing_step_brakes_and_the_node_stays_alive_and_shutdown_sends_zero(ros, capfd):
    c = Client(ros)
    c.plan.publish(_path(c.t, PLAN))
    for _ in range(20):
        c.step()
    assert c.commands[-1][1] > 0.3
    failing_at, tick = len(c.status), c.ctrl.pilot.tick

    def broken(now):
        raise RuntimeError("a bug")
    c.ctrl.pilot.tick = broken
    for _ in range(8):
        c.step()
    after = c.status[failing_at:]
    assert all(s["reason"] == "ERROR" and s["outcome"] == "HOLD" for s in after)
    assert _within_a_max(c.u()) and c.commands[-1][1] < c.commands[failing_at - 1][1]
    c.ctrl.pilot.tick = tick
    for _ in range(5):
        c.step()
    assert c.status[-1]["outcome"] == "SOLVED" and c.commands[-1][1] > 0.0  # alive
    assert c.ctrl.trigger_shutdown() is not None
    for _ in range(5):
        c.executor.spin_once(timeout_sec=0.05)
    assert c.commands[-1][1:] == (0.0, 0.0)  # the exit's zero
    err = capfd.readouterr().err
    assert err.count("braking: internal error in the step (RuntimeError: a bug)") == 1, err
