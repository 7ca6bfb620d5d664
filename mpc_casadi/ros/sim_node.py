"""The simulator as a ROS 2 node: a scenario's world on topics (docs/ros2.md).

Publishes ``/clock`` (rosgraph_msgs/Clock), ``odom`` (nav_msgs/Odometry, frame ``odom``,
the axle pose), ``scan`` (sensor_msgs/LaserScan from the axle centre, the scenario's
laser), ``plan`` (nav_msgs/Path of the scenario's waypoints, transient-local) and, when
the scenario senses ground truth, ``people`` (the visible pedestrians as the controller
node reads them, ``convert.py``); consumes ``cmd_vel`` (Twist, or TwistStamped with
``enable_stamped_cmd_vel``), which drives the plant as ``mpc-casadi run`` does: wheel
speeds saturated at the motors, the unicycle integrated with RK4 (``sim/world.py``).

Time, ``clock``:

* ``lockstep`` (the default): one controller period per command: the clock steps by tau
  as soon as a command arrives, or after ``answer_timeout`` wall seconds without one
  (the last command held). The clock starts at one period, so a controller activated
  before the simulator (at time 0) ticks at once; until the first command the world
  holds at t = 0 (a scenario's pedestrians are timed from the robot's start) while the
  clock still steps every ``answer_timeout``. Deterministic with a controller that
  answers each step, and as fast as the two can go.
* ``real_time``: one period every tau / ``real_time_factor`` wall seconds, the latest
  command held.
* ``wall``: as ``real_time`` at factor 1, stamped with the system clock and no
  ``/clock``: a stand-in for a robot (the controller runs without ``use_sim_time``).

The run ends where ``mpc-casadi run`` ends it (the goal, or ``duration``); its
``summary.json`` (the world's side: collisions, clearances, goal) and ``log.npz`` go to
``out`` if given. The parameters ``odom_enabled`` and ``scan_enabled`` can be set while it
runs to mute a sensor, and the scenario's ``sensor_silent`` and ``localisation_jump``
faults act on what is published.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Literal

import numpy as np
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan, PointCloud2

from ..base.model import unicycle_to_wheels
from ..perception import laser
from ..report.output import staged, write_log, write_summary
from ..report.summary import world_summary
from ..sim import adapters
from ..sim.config import Scenario
from ..sim.faults import Faults
from ..sim.loop import RunResult
from ..sim.world import World
from . import convert

NODE_NAME = "mpc_casadi_sim"
ClockMode = Literal["lockstep", "real_time", "wall"]
#: Frames of what is published.
ODOM_FRAME, BASE_FRAME = "odom", "base_link"


class SimNode(Node):
    """A scenario's world stepped by the commands it receives."""

    def __init__(self, scenario: Scenario, *, name: str = NODE_NAME,
                 clock: ClockMode = "lockstep", real_time_factor: float = 1.0,
                 answer_timeout: float = 2.0, stamped: bool = False,
                 out: Path | None = None, **kwargs):
        super().__init__(name, **kwargs)
        self.scenario, self.clock_mode, self.out = scenario, clock, out
        self.declare_parameter("odom_enabled", True)
        self.declare_parameter("scan_enabled", True)
        self.world = World(scenario)
        self.follower = adapters.follower(scenario)
        self.faults = Faults(adapters.faults(scenario))
        self.exact = scenario.sensor.mode == "ground_truth"
        self.spec = adapters.laser_spec(scenario, exact=self.exact)
        self.tau_ns = round(scenario.controller.tau * 1e9)
        self.steps = int(round(scenario.duration / scenario.controller.tau))
        self.answer_timeout = answer_timeout
        self.clock_ns = self.tau_ns if clock == "lockstep" else 0
        self.started = clock != "lockstep"
        self.finished = False
        self.held = 0
        """Lockstep periods stepped without an answer (``answer_timeout``)."""
        self.result: RunResult | None = None
        self._goal_index, self._time_to_goal = 0, None
        self._command = (0.0, 0.0)
        self._waiting_since = time.monotonic()
        self._log: dict[str, list] = {k: [] for k in ("t", "pose", "p", "obstacles", "cmd")}
        self._sensed: tuple | None = None  # this step's sensor readings, drawn once

        reliable = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._clock_pub = (self.create_publisher(Clock, "/clock", reliable)
                           if clock != "wall" else None)
        self._odom_pub = self.create_publisher(Odometry, "odom", qos_profile_sensor_data)
        self._scan_pub = self.create_publisher(LaserScan, "scan", qos_profile_sensor_data)
        self._people_pub = (self.create_publisher(PointCloud2, "people", qos_profile_sensor_data)
                        if self.exact else None)
        self._plan_pub = self.create_publisher(PathMsg, "plan", latched)
        self.create_subscription(TwistStamped if stamped else Twist, "cmd_vel",
                                 self._on_command, reliable)
        period = (scenario.controller.tau if clock == "lockstep"
                  else scenario.controller.tau / (1.0 if clock == "wall" else real_time_factor))
        self._step_timer = self.create_timer(period, self._on_timer)
        self._plan_pub.publish(convert.path(self._now(), ODOM_FRAME, scenario.reference.waypoints))
        self._publish()

    # -- time ---------------------------------------------------------------------------
    def _now(self) -> int:
        if self.clock_mode == "wall":
            return self.get_clock().now().nanoseconds
        return self.clock_ns

    def _on_timer(self) -> None:
        if self.finished:
            return
        if self.clock_mode != "lockstep":
            self._step()
        elif time.monotonic() - self._waiting_since <= self.answer_timeout:
            return
        elif not self.started:  # no controller yet: time runs, the world holds
            self.clock_ns += self.tau_ns
            self._publish()
        else:  # no answer: the last command held
            self.held += 1
            self.get_logger().warning(
                f"no command for {self.answer_timeout:g} s: the last one held "
                f"({self.held} step(s) so far)", throttle_duration_sec=10.0)
            self._step()

    def _on_command(self, msg: Twist | TwistStamped) -> None:
        self._command = convert.command_values(msg)
        if self.clock_mode == "lockstep" and not self.finished:
            self.started = True
            self._step()

    # -- the world ----------------------------------------------------------------------
    def _step(self) -> None:
        """One controller period under the last command, then publish what is sensed."""
        rob = self.scenario.robot
        wheels = np.array(unicycle_to_wheels(*self._command, rob.wheel_radius,
                                             rob.wheel_distance))
        _, v, omega = self.world.wheels(wheels)
        self._log["cmd"].append([v, omega])
        self.world.advance(v, omega)
        self._sensed = None
        if self.clock_mode != "wall":
            self.clock_ns += self.tau_ns
        self._publish()

    def _sense(self):
        """This step's readings (drawn once, however often they are published)."""
        w = self.world
        if self._sensed is None:
            people, ids = w.ground_truth() if self.exact else (np.zeros((0, 5)), np.zeros(0))
            scan = w.scan(self.spec)
            people, ids, _, silent = self.faults.sense(w.t, w.pose, people,
                                                       np.asarray(ids, dtype=int),
                                                       np.zeros((0, 2, 2)))
            self._sensed = (people, ids, scan, silent, self.faults.localise(w.t, w.pose))
        return self._sensed

    def _publish(self) -> None:
        w = self.world
        if w.k >= self.steps:  # the scenario's duration is over
            self._finish(None)
            return
        _, self._goal_index, done = self.follower.follow(w.t, w.p, self._goal_index)
        if len(self._log["t"]) == w.k:  # record each world step once
            for key, value in (("t", w.t), ("pose", w.pose), ("p", w.p),
                               ("obstacles", w.obstacles)):
                self._log[key].append(np.array(value, dtype=float))
        if done:  # as mpc-casadi run: the step at the goal is the log's last
            self._finish(w.t)
            return
        now = self._now()
        people, ids, scan, silent, measured = self._sense()
        v, omega = self._command
        if self.get_parameter("odom_enabled").value:
            self._odom_pub.publish(convert.odometry(now, ODOM_FRAME, BASE_FRAME, measured, v,
                                                omega))
        if not silent and self.get_parameter("scan_enabled").value:
            ranges = laser.sensor_ranges(self.spec, w.pose[2], scan)
            self._scan_pub.publish(convert.laser_scan(now, BASE_FRAME, self.spec, ranges))
            if self._people_pub is not None:
                self._people_pub.publish(convert.people_cloud(now, ODOM_FRAME, people, ids))
        if self._clock_pub is not None:
            self._clock_pub.publish(Clock(clock=convert.stamp_of(now)))
        self._waiting_since = time.monotonic()

    def _finish(self, time_to_goal: float | None) -> None:
        self.finished = True
        self.destroy_timer(self._step_timer)
        log = {k: np.array(v, dtype=float) for k, v in self._log.items() if k != "cmd"}
        log["cmd"] = np.array(self._log["cmd"], dtype=float).reshape(-1, 2)
        self.result = RunResult(self.scenario, log, time_to_goal is not None, time_to_goal)
        summary = world_summary(self.result)
        if self.out is not None:
            with staged(self.out) as folder:
                write_log(self.result, folder / "log.npz")
                write_summary(summary, folder / "summary.json")
        self.get_logger().info(
            f"{self.scenario.name}: {summary['steps']} steps, goal reached: "
            f"{summary['goal_reached']}, collisions: {summary['collisions']}, min clearance "
            f"{summary['min_clearance']}, min wall clearance {summary['min_wall_clearance']}")
