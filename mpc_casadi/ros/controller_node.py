"""The controller as a ROS 2 lifecycle node (docs/ros2.md).

* ``configure``: the parameters are read and validated (``params.py``; a mistake is one
  error line and the transition fails, so the node never activates), the compiled solver
  is built or loaded (one log line says which, or why it runs in-process), the topics
  are created;
* ``activate``: the controller ramps up from rest (a zero was the last command published)
  and the control timer starts at ``controller_frequency`` (with
  ``step_on_scan``, each scan's arrival makes the step, and the timer steps only when
  scans have stopped, to brake);
* ``deactivate``: a zero command is published and the timer stops;
* ``cleanup``: topics, timer and solver are released.

Every way out publishes a zero command: deactivate, shutdown (Ctrl-C, SIGTERM), and an
error in a step (which brakes within the acceleration limit instead, and logs one line).
A message the node cannot use (``inputs.py``) is refused with one log line, and the robot
holds until a usable one comes.

Subscribes ``plan`` (nav_msgs/Path, transient-local unless ``plan_transient_local:
false``), ``odom`` (nav_msgs/Odometry) and ``scan`` (sensor_msgs/LaserScan), both with
sensor-data QoS, and optionally ``people_topic`` (sensor_msgs/PointCloud2, ``convert.py``).
Publishes ``cmd_vel`` (Twist, or TwistStamped with ``enable_stamped_cmd_vel``) and, in the
node's namespace, ``~/predicted_path`` and ``~/reference`` (nav_msgs/Path: P's predicted
positions and the reference it tracked, T_new with anchor points), ``~/markers``
(visualization_msgs/MarkerArray, ``markers.py``) and ``~/status`` (std_msgs/String, one
JSON object a step). The step itself is :class:`~.pilot.Pilot`'s.
"""

from __future__ import annotations

import json
import time

from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry, Path
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import LaserScan, PointCloud2
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from ..control.controller import Outcome
from ..sim import adapters
from ..sim.scenario_file import ScenarioError
from . import convert
from .inputs import refusal
from .markers import markers
from .params import NodeParams, from_parameters, scenario_of
from .pilot import Pilot, Tick
from .status import status

NODE_NAME = "mpc_casadi_controller"
_SUCCESS, _FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE


def solver_line(params: NodeParams, notes: list[str]) -> str:
    """The one log line of ``configure`` saying which solver runs."""
    c = params.controller
    what = f"{c.solver} solver, N={c.horizon}, {c.max_obstacle_constraints} half-plane slots"
    if c.backend == "opti":
        return f"solver: in-process {what} (controller.backend: opti)"
    return f"solver: {what}: " + "; ".join(notes or ["compiled"])


class ControllerNode(LifecycleNode):
    """The MPC on a robot's topics; ``source`` names the params file in error lines."""

    def __init__(self, name: str = NODE_NAME, source: str = "parameters",
                 cli: frozenset[str] = frozenset(), **kwargs):
        super().__init__(name, automatically_declare_parameters_from_overrides=True,
                         **kwargs)
        self.source = source
        self.cli = cli
        """Parameters given on the command line (``-p``), named so in error lines."""
        self._failing = False
        self.error: str | None = None
        """Why ``configure`` failed (one line), for the command's exit status."""
        self.params: NodeParams | None = None
        self.pilot: Pilot | None = None
        self._control_timer = None
        self._subs: list = []
        self._pubs: dict = {}
        self._scan_arrival: tuple[float, float, float] | None = None
        self._last_step = -float("inf")  # when the last step ran [s, node clock]

    # -- lifecycle ------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        values = {name: p.value for name, p in self.get_parameters_by_prefix("").items()}
        try:
            params = from_parameters(values, self.source, self.cli)
        except ScenarioError as err:
            self.error = str(err)
            self.get_logger().error(self.error)
            return _FAILURE
        notes: list[str] = []
        try:
            controller = adapters.build_controller(scenario_of(params),
                                                   cache_dir=params.cache_dir or None,
                                                   notify=notes.append)
        except Exception as err:  # one line, and the node stays unconfigured
            self.error = f"{self.source}: cannot build the controller ({type(err).__name__}: {err})"
            self.get_logger().error(self.error)
            return _FAILURE
        self.get_logger().info(solver_line(params, notes))
        self.params, self.pilot, self.error = params, Pilot(params, controller), None
        self._create_topics(params)
        return super().on_configure(state)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        result = super().on_activate(state)
        self.pilot.restart()  # deactivate published zero: ramp up from it
        self._control_timer = self.create_timer(1.0 / self.params.frequency, self._tick)
        self.get_logger().info(f"active: control timer at {self.params.frequency:g} Hz")
        return result

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop_timer()
        self._publish_command(0.0, 0.0)
        self.get_logger().info("inactive: zero command published, control timer stopped")
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release()
        return super().on_cleanup(state)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self._control_timer is not None:
            self._stop_timer()
            self._publish_command(0.0, 0.0)
        self._release()
        return super().on_shutdown(state)

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self._control_timer is not None:
            self._stop_timer()
            self._publish_command(0.0, 0.0)
        return super().on_error(state)

    def _stop_timer(self) -> None:
        if self._control_timer is not None:
            self.destroy_timer(self._control_timer)
            self._control_timer = None

    def _release(self) -> None:
        """Topics and the solver go (the compiled library is unloaded with its object)."""
        self._stop_timer()
        for sub in self._subs:
            self.destroy_subscription(sub)
        for pub in self._pubs.values():
            self.destroy_lifecycle_publisher(pub)
        self._subs, self._pubs, self.pilot = [], {}, None

    # -- topics ---------------------------------------------------------------------------
    def _create_topics(self, prm: NodeParams) -> None:
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL
                             if prm.plan_transient_local else DurabilityPolicy.VOLATILE)
        # Created in the order the executor serves what arrived together: the plan, the
        # pose and the people before the scan that may make the step (step_on_scan).
        self._subs = [
            self.create_subscription(Path, prm.plan_topic,
                                     lambda m: self._guarded("plan", self._on_plan, m),
                                     latched),
            self.create_subscription(Odometry, prm.odom_topic,
                                     lambda m: self._guarded("odometry", self._on_odom, m),
                                     qos_profile_sensor_data)]
        if prm.people_topic:
            self._subs.append(self.create_subscription(
                PointCloud2, prm.people_topic, self._on_people, qos_profile_sensor_data))
        self._subs.append(self.create_subscription(
            LaserScan, prm.scan_topic, lambda m: self._guarded("scan", self._on_scan, m),
            qos_profile_sensor_data))
        kind = TwistStamped if prm.enable_stamped_cmd_vel else Twist
        self._pubs = {
            "cmd_vel": self.create_lifecycle_publisher(kind, prm.cmd_vel_topic, 1),
            "predicted": self.create_lifecycle_publisher(Path, "~/predicted_path", 1),
            "reference": self.create_lifecycle_publisher(Path, "~/reference", 1),
            "markers": self.create_lifecycle_publisher(MarkerArray, "~/markers", 1),
            "status": self.create_lifecycle_publisher(String, "~/status", 10),
        }

    def _guarded(self, topic: str, handler, msg) -> None:
        """Hand ``msg`` to ``handler``; if that raises, the message is refused (the robot
        holds, the tick's "braking:" line says why) and the node goes on."""
        try:
            handler(msg)
        except Exception as err:
            self.pilot.refuse(topic, f"{topic} refused: {type(err).__name__}: {err}")

    def _on_odom(self, msg: Odometry) -> None:
        self.pilot.odometry(convert.seconds(msg.header.stamp), msg.header.frame_id,
                            convert.odometry_pose(msg))

    def _on_scan(self, msg: LaserScan) -> None:
        try:
            spec, ranges = convert.scan_ranges(msg, self.params.scan_noise_std)
        except ValueError as err:  # the tick's "braking:" line says why, once
            self.pilot.refuse("scan", str(err))
            return
        stamp = convert.seconds(msg.header.stamp)
        age = self.get_clock().now().nanoseconds * 1e-9 - stamp  # transit, on one clock
        self._scan_arrival = (stamp, time.perf_counter(), 1e3 * age)
        self.pilot.scan(stamp, spec, ranges)
        if self.params.step_on_scan and self._control_timer is not None:
            self._step()

    def _on_people(self, msg: PointCloud2) -> None:
        try:
            people, ids = convert.people_of(msg)
        except ValueError as err:
            self.get_logger().warning(f"people ignored: {err}", throttle_duration_sec=10.0)
            return
        self.pilot.people(convert.seconds(msg.header.stamp), msg.header.frame_id, people, ids)

    def _on_plan(self, msg: Path) -> None:
        points = convert.path_points(msg)
        self.pilot.plan(msg.header.frame_id, points)
        if refusal(points, "plan") is None:  # a refused one: the tick's "braking:" line
            self.get_logger().info(f"plan of {len(points)} poses in frame "
                                   f"{msg.header.frame_id!r}")

    # -- the step -------------------------------------------------------------------------
    def _publish_command(self, v: float, omega: float) -> None:
        pub = self._pubs.get("cmd_vel")
        if pub is not None:
            pub.publish(convert.command(v, omega, self.params.enable_stamped_cmd_vel,
                                        self.get_clock().now().nanoseconds,
                                        self.params.robot_base_frame))

    def _tick(self) -> None:
        """The timer's tick: a step, unless scans make them and one came in time."""
        period = 1.0 / self.params.frequency
        now = self.get_clock().now().nanoseconds * 1e-9
        if not self.params.step_on_scan or now - self._last_step > 1.5 * period:
            self._step()

    def _step(self) -> None:
        now = self.get_clock().now().nanoseconds
        self._last_step = now * 1e-9
        try:
            tick = self.pilot.tick(now * 1e-9)
            self._failing = False
        except Exception as err:  # brake, say so once, and stay alive
            tick = self._failed(now, err)
            if tick is None:
                return
        if tick.log is not None and tick.log.startswith("braking: internal error"):
            self.get_logger().error(tick.log)
        elif tick.log is not None and tick.log.startswith("braking"):
            self.get_logger().warning(tick.log)
        elif tick.log is not None:  # rclpy wants one severity per call site
            self.get_logger().info(tick.log)
        if tick.publish:
            self._publish_command(tick.v, tick.omega)
        latency = transit = None
        if tick.perception_ms > 0 and self._scan_arrival is not None and (
                self._scan_arrival[0] == tick.scan_stamp):
            latency = 1e3 * (time.perf_counter() - self._scan_arrival[1])
            transit = self._scan_arrival[2]
        if tick.out is not None:
            self._publish_views(now, tick)
        self._pubs["status"].publish(String(data=json.dumps(status(tick, now, latency,
                                                                   transit))))

    def _failed(self, now: int, err: Exception) -> Tick | None:
        """After a step raised: the braking tick, or None with a zero command published
        when even braking fails (no odometry yet, say)."""
        first, self._failing = not self._failing, True
        try:
            return self.pilot.failed(now * 1e-9, err)  # its "braking:" line says why, once
        except Exception:
            if first:
                self.get_logger().error(f"internal error in the step ({type(err).__name__}: "
                                        f"{err}); zero command")
            self._publish_command(0.0, 0.0)
            return None

    def _publish_views(self, now: int, tick: Tick) -> None:
        frame = self.pilot.frame
        out = tick.out
        solved = out.outcome in (Outcome.SOLVED, Outcome.RECOVERY)
        self._pubs["predicted"].publish(
            convert.path(now, frame, out.result.xi if solved else out.predicted))
        if tick.window is not None:
            self._pubs["reference"].publish(convert.path(now, frame, tick.window))
        self._pubs["markers"].publish(markers(now, frame, tick.obstacles, out.planes,
                                              tick.p, tick.record))

