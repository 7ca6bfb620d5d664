"""A robot's client written against the controller node's topics alone, as an integrator
would from docs/ros2.md: its own unicycle, its own ray-cast laser (a wall along the way)
and the clock, publishing ``/clock``, ``odom``, ``scan`` and ``plan`` and listening to
``cmd_vel`` and ``~/status`` (it uses none of the package's simulator). It feeds the node
junk (non-finite plans, deactivation, scans at range_max, NaN or zero), plans as a planner
server sends them (replanned every second from the current pose, the same plan again),
and a person stepping out of a doorway."""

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


#: The wall along the way of the junk cases: y = WALL_Y [m], as segments (K, 2, 2).
WALL = np.array([[[-100.0, WALL_Y], [100.0, WALL_Y]]])


def cast(origin, angles: np.ndarray, walls: np.ndarray, discs: np.ndarray) -> np.ndarray:
    """Ranges [m] of beams at ``angles`` (B,) from ``origin`` to the nearest wall segment
    (K, 2, 2) or disc (J, 3: x, y, radius); inf where a beam hits nothing."""
    o, d = np.asarray(origin, float), np.stack([np.cos(angles), np.sin(angles)], -1)
    r = np.full(len(angles), np.inf)
    for a, b in walls:
        e, w = b - a, a - o
        den = d[:, 0] * e[1] - d[:, 1] * e[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (w[0] * e[1] - w[1] * e[0]) / den
            u = (w[0] * d[:, 1] - w[1] * d[:, 0]) / den
        hit = (np.abs(den) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1)
        r = np.where(hit, np.minimum(r, t), r)
    for x, y, rad in discs:
        oc = o - (x, y)
        bq = d @ oc
        disc = bq * bq - (oc @ oc - rad * rad)
        t = -bq - np.sqrt(np.maximum(disc, 0.0))
        r = np.where((disc >= 0) & (t > 0), np.minimum(r, t), r)
    return r


def wall_distance(p, walls: np.ndarray) -> float:
    """Distance of the point ``p`` to the nearest wall segment [m]."""
    a, e = walls[:, 0], walls[:, 1] - walls[:, 0]
    s = np.clip(np.einsum("ij,ij->i", p - a, e) / np.einsum("ij,ij->i", e, e), 0, 1)
    return float(np.min(np.linalg.norm(a + s[:, None] * e - p, axis=1)))


class Walker:
    """A person, a disc the laser sees (unless not ``visible``), who starts walking at
    ``velocity`` once the robot's ``base_link`` is within ``ahead`` [m] of them along x."""

    def __init__(self, position, velocity, radius: float, ahead: float,
                 visible: bool = True):
        self.position, self.velocity = np.array(position, float), np.array(velocity, float)
        self.radius, self.ahead, self.walking = radius, ahead, False
        self.visible = visible

    def step(self, base: np.ndarray) -> None:
        self.walking = self.walking or self.position[0] - base[0] <= self.ahead
        if self.walking:
            self.position = self.position + TAU * self.velocity


class Client:
    """The robot: a unicycle stepped by tau per controller step, a 360-beam laser, walls
    (``walls``, segments) and people (``walkers``)."""

    def __init__(self, nodes: list, pose=(0.0, 0.0, 0.0), walls: np.ndarray = WALL,
                 walkers: tuple[Walker, ...] = (), **params):
        values = {"use_sim_time": True, "controller_frequency": 1 / TAU,
                  "robot_radius": RADIUS, "robot.a_max": A_MAX, "controller.horizon": 10,
                  **params}
        self.ctrl = ControllerNode(parameter_overrides=[Parameter(k, value=v)
                                                        for k, v in values.items()])
        assert self.ctrl.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert self.ctrl.trigger_activate() == TransitionCallbackReturn.SUCCESS
        self.node = rclpy.create_node("client")
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.clock = self.node.create_publisher(Clock, "/clock", reliable)
        self.odom = self.node.create_publisher(Odometry, "odom", reliable)
        self.scan = self.node.create_publisher(LaserScan, "scan", reliable)
        self.plan = self.latched_plan()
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
        self.pose, self.t, self.clearance = np.array(pose, float), TAU, []
        self.walls, self.walkers = walls, walkers
        self.poses: list[np.ndarray] = []
        self.gaps: list[float] = []
        """Per step: the least distance between the robot's and a person's bodies [m]."""

    def latched_plan(self):
        """A plan publisher, transient-local as the docs say (a new one: a client that
        restarted)."""
        return self.node.create_publisher(Path, "plan", QoSProfile(
            depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))

    def ranges(self, kind: str) -> list[float]:
        if kind != "wall":
            return [{"range_max": 10.0, "nan": math.nan, "zero": 0.0, "inf": math.inf}[kind]
                    ] * BEAMS
        x, y, th = self.pose
        a = th - math.pi + 2 * math.pi * np.arange(BEAMS) / BEAMS
        discs = np.array([[*w.position, w.radius] for w in self.walkers
                          if w.visible]).reshape(-1, 3)
        r = cast((x, y), a, self.walls, discs)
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
        self.clearance.append(wall_distance(self.pose[:2], self.walls) - RADIUS)
        self.poses.append(self.pose.copy())
        for w in self.walkers:
            w.step(self.pose)
        self.gaps.append(min((float(np.linalg.norm(w.position - self.pose[:2])) - RADIUS
                              - w.radius for w in self.walkers), default=math.inf))
        self.t = round(self.t + TAU, 9)

    def u(self, since: int = 0) -> np.ndarray:
        return np.array([s["u"] for s in self.status[since:]])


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


# Plans as a planner server sends them, followed by progress (plan_mode's default).

START = (0.3, -0.2, 0.1)
BENT = np.array([START[:2], (3.2, 0.1), (6.5, -1.4)])
"""A plan with a corner, turning away from the wall."""
TOLERANCE = 0.1  # xy_goal_tolerance's default [m]


def densify(points, spacing: float = 0.05) -> np.ndarray:
    """A planner's dense path through ``points`` (a pose every ``spacing`` m)."""
    out = [np.asarray(points[0], float)]
    for a, b in zip(points[:-1], points[1:], strict=True):
        n = max(int(math.ceil(np.linalg.norm(np.subtract(b, a)) / spacing)), 1)
        out += [np.asarray(a) + (np.subtract(b, a)) * k / n for k in range(1, n + 1)]
    return np.array(out)


def along(path: np.ndarray, p) -> tuple[float, float]:
    """(arc length of the nearest point to ``p`` on ``path`` [m], the heading of its
    segment [rad])."""
    a, e = path[:-1], np.diff(path, axis=0)
    length = np.linalg.norm(e, axis=1)
    s = np.clip(np.einsum("ij,ij->i", p - a, e) / length**2, 0, 1)
    i = int(np.argmin(np.linalg.norm(a + s[:, None] * e - p, axis=1)))
    return float(np.concatenate([[0], np.cumsum(length)])[i] + s[i] * length[i]), float(
        math.atan2(e[i, 1], e[i, 0]))


def replanned(base: np.ndarray) -> np.ndarray:
    """Nav2's planner server's path from ``base_link`` now: by the corner until it is
    passed, then straight to the goal."""
    corner = float(np.linalg.norm(BENT[1] - BENT[0]))
    via = [BENT[1]] if along(BENT, base)[0] < corner - 0.3 else []
    return densify([base, *via, BENT[2]])


def drive(c: Client, plans, steps: int = 300) -> int | None:
    """Step ``c`` with ``plans(k, client)`` -> a path to publish at step k, or None; until
    the goal is declared and the robot at rest. The step the goal was declared at."""
    declared = None
    for k in range(steps):
        path = plans(k, c)
        if path is not None:
            c.plan.publish(_path(c.t, path))
        c.step()
        if declared is None and c.status[-1]["reason"] == "PLAN_END":
            declared = k
        if declared is not None and k > declared + 10:
            break
    return declared


def _fresh(ros) -> None:
    for node in ros:
        node.destroy_node()
    ros.clear()


def _single(ros) -> tuple[int, Client]:
    c = Client(ros, pose=START)
    declared = drive(c, lambda k, _: densify(BENT) if k == 0 else None)
    assert declared is not None
    assert np.linalg.norm(c.poses[declared][:2] - BENT[-1]) <= TOLERANCE
    _fresh(ros)
    return declared, c


@pytest.mark.slow
def test_a_plan_replanned_every_second_from_the_pose_reaches_the_goal_and_declares_it(ros):
    single, _ = _single(ros)
    c = Client(ros, pose=START)
    declared = drive(c, lambda k, cl: replanned(cl.pose[:2]) if k % 5 == 0 else None)
    print(f"single plan: goal declared at {single * TAU:.1f} s; replanned every 1 s: "
          f"{declared * TAU:.1f} s")
    assert declared is not None and declared <= 1.25 * single
    for pose in c.poses[declared:]:  # base_link, as Nav2's goal checker reads it
        assert np.linalg.norm(pose[:2] - BENT[-1]) <= TOLERANCE
    assert c.status[-1]["reason"] == "PLAN_END" and c.commands[-1][1:] == (0.0, 0.0)
    assert min(c.clearance) > 0.3


@pytest.mark.slow
def test_the_same_plan_republished_mid_way_makes_no_turn_round(ros):
    single, _ = _single(ros)
    c = Client(ros, pose=START)

    def plans(k: int, cl: Client):
        if k == 60:  # a restarted client: a new transient-local publisher
            cl.node.destroy_publisher(cl.plan)
            cl.plan = cl.latched_plan()
        return densify(BENT) if k in (0, 35, 60) else None
    declared = drive(c, plans)
    print(f"single plan: goal declared at {single * TAU:.1f} s; republished: "
          f"{declared * TAU:.1f} s")
    assert declared is not None and declared <= 1.1 * single
    progress = np.array([along(BENT, pose[:2])[0] for pose in c.poses])
    assert np.all(progress >= np.maximum.accumulate(progress) - 0.03)  # never back
    for pose in c.poses[5:declared]:  # the heading never reverses against the path
        assert abs(math.remainder(pose[2] - along(BENT, pose[:2])[1], 2 * math.pi)) < 1.0
    assert min(v for _, v, _ in c.commands) >= -0.02
    assert np.linalg.norm(c.poses[-1][:2] - BENT[-1]) <= TOLERANCE


DOORWAY = np.array([[[-5.0, 0.9], [4.0, 0.9]], [[4.0, 0.9], [4.0, 3.5]],
                    [[5.3, 0.9], [5.3, 3.5]], [[5.3, 0.9], [12.0, 0.9]]])
"""A wall along the way with a doorway 1.3 m wide between x = 4.0 and 5.3 m."""


def _doorway(ros, visible: bool) -> tuple[Client, Walker, int | None]:
    person = Walker((4.5, 2.6), (0.0, -1.0), 0.25, ahead=1.5, visible=visible)
    c = Client(ros, pose=(0.0, -0.1, 0.02), walls=DOORWAY, walkers=(person,))
    plan = densify([(0.0, -0.1), (9.0, 0.1)])
    return c, person, drive(c, lambda k, _: plan if k == 0 else None, steps=250)


@pytest.mark.slow
def test_a_person_stepping_out_of_a_doorway_ahead_is_not_touched(ros):
    unseen, _, _ = _doorway(ros, visible=False)
    assert min(unseen.gaps) < -0.05  # a laser that missed them would run them down
    _fresh(ros)
    c, person, declared = _doorway(ros, visible=True)
    print(f"doorway: least gap to the person {min(c.gaps):.3f} m (unseen: "
          f"{min(unseen.gaps):.3f} m), goal at "
          f"{None if declared is None else round(declared * TAU, 1)} s")
    assert person.walking and person.position[1] < -2.0  # they crossed the way
    assert min(c.gaps) > 0.0  # no contact
    assert min(c.clearance) > 0.0
    assert declared is not None
