"""The controller node's parameters, validated once at ``configure`` (docs/ros2.md).

A ROS params file (``ros__parameters``) holds names in Nav2's style where Nav2 has one
(``controller_frequency``, ``odom_topic``, ``robot_radius``, ``xy_goal_tolerance``, ...)
and the scenario file's ``robot``, ``controller`` and ``avoidance`` sections as they are
(nested mappings, ROS parameter names ``robot.radius``, ``controller.horizon``, ...), so a
tuned scenario carries over to the robot unchanged. The sections are checked by the
scenario's own models (``sim/config.py``) with the same strictness, and a mistake is one
line naming the file, the key and what was expected.

Nothing here imports ROS: the node hands :func:`from_parameters` its parameters as a
plain ``{name: value}`` mapping.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import field
from typing import Annotated, Any

from pydantic import ConfigDict, Field, TypeAdapter, ValidationError
from pydantic.dataclasses import dataclass

from ..base.errors import excerpt, short_path
from ..sim import scenario_file
from ..sim.config import (
    AvoidanceConfig,
    ControllerConfig,
    ReferenceConfig,
    RobotConfig,
    Scenario,
    ScenarioReferenceMode,
    SensorConfig,
    Size,
)
from ..sim.replan_config import ReplanConfig
from ..sim.scenario_file import ScenarioError, describe, not_plain

_STRICT = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)

#: Parameters rclpy declares on every node itself; they are its, not ours.
ROS_OWN = ("use_sim_time", "start_type_description_service")
#: Prefixes of parameters that configure ROS itself (QoS overrides).
ROS_OWN_PREFIXES = ("qos_overrides.",)

Topic = Annotated[str, Field(min_length=1, max_length=256)]
Seconds = Annotated[float, Field(gt=0, le=1e3)]


@dataclass(config=_STRICT)
class NodeParams:
    """Everything the controller node is configured with; defaults in brackets."""

    controller_frequency: Annotated[float, Field(ge=0.1, le=1000)] | None = None
    """Rate of the control timer [Hz] (Nav2's name). The MPC's period is its inverse, so it
    sets ``controller.tau``; given with ``controller.tau``, the two must agree. Within
    [0.1, 1000] Hz, as tau is within [1 ms, 10 s]. [1 / controller.tau]"""
    robot_radius: Size | None = None
    """Radius of the circle enclosing the robot [m] (Nav2's costmap name); sets
    ``robot.radius``, and must agree with it when both are given. [robot.radius]"""
    desired_linear_vel: Annotated[float, Field(gt=0, le=100)] = 0.36
    """Speed along the plan [m/s] (Nav2's Regulated Pure Pursuit name; the scenario's
    ``reference.speed``). [0.36]"""
    xy_goal_tolerance: Annotated[float, Field(gt=0, le=100)] = 0.1
    """Distance to the plan's end that counts as reached [m] (Nav2's goal checker name;
    the scenario's ``reference.goal_tolerance``): of ``base_link`` with ``plan_mode:
    progress``, as Nav2 reads it; of P with ``track`` and ``goals``. [0.1]"""
    plan_mode: ScenarioReferenceMode = "progress"
    """``progress``: the plan is ``base_link``'s path, followed by progress along it at
    ``desired_linear_vel``, each new plan taken from where the robot is; ``track``: a
    path timed at ``desired_linear_vel`` from the first control step on it (the thesis's);
    ``goals``: each pose of the plan is a goal in turn (the scenario's ``reference.mode``,
    ``ros/following.py``). [progress]"""
    odom_topic: Topic = "odom"
    """``nav_msgs/Odometry``: the robot's axle pose, in the plan's frame. [odom]"""
    scan_topic: Topic = "scan"
    """``sensor_msgs/LaserScan``, sensor-data QoS: segmented into lines and tracked. [scan]"""
    plan_topic: Topic = "plan"
    """``nav_msgs/Path`` to follow. [plan]"""
    plan_transient_local: bool = True
    """Subscribe to the plan transient-local (latched), as the simulator node publishes
    it; ``false`` to hear a volatile publisher such as Nav2's planner_server. [true]"""
    people_topic: str = ""
    """``sensor_msgs/PointCloud2`` of people tracked elsewhere (fields x, y, vx, vy,
    radius, id): they replace our tracker's moving objects. Empty: none. [""]"""
    cmd_vel_topic: Topic = "cmd_vel"
    """Where the command goes. [cmd_vel]"""
    enable_stamped_cmd_vel: bool = False
    """Publish ``geometry_msgs/TwistStamped`` instead of ``Twist`` (Nav2's name). [false]"""
    robot_base_frame: Topic = "base_link"
    """Frame of a stamped command (Nav2's name). [base_link]"""
    step_on_scan: bool = False
    """Step when a scan arrives instead of on the timer's ticks, which then only brake
    when scans stop: the command follows its scan by our step alone, not by up to a
    timer period. For a laser at ``controller_frequency`` (the MPC's steps stay tau
    apart only if the scans do). [false]"""
    odom_timeout: Seconds = 0.5
    """Odometry older than this makes the node brake [s]. [0.5]"""
    scan_timeout: Seconds = 0.5
    """A scan (or people message) older than this makes the node brake [s]. [0.5]"""
    laser_pose: tuple[Annotated[float, Field(ge=-100, le=100)],
                      Annotated[float, Field(ge=-100, le=100)],
                      Annotated[float, Field(ge=-10, le=10)]] = (0.0, 0.0, 0.0)
    """The laser's pose on the robot [x m, y m, yaw rad] from the axle centre (there is
    no tf here). [0, 0, 0]"""
    scan_noise_std: Annotated[float, Field(ge=0, le=10)] = 0.0
    """Range noise of the laser [m], widening the segmentation's thresholds (the
    scenario's ``sensor.noise_std``). [0]"""
    track_max_age: Seconds = 3.0
    """A track unseen for longer than this expires [s] (``sensor.track_max_age``). [3]"""
    track_moving_hits: Annotated[int, Field(ge=1, le=50)] = 3
    """Consistent velocity measurements in a row before a track is a moving object
    (``sensor.track_moving_hits``). [3]"""
    local_replan: bool = False
    """Replan locally round what blocks the plan: people the node sees standing and the
    lines its laser sees, with the planning layer the simulator's ``reference.replan``
    runs (``ros/local_replan.py``, docs/ros2.md "Local replanning"); needs ``plan_mode:
    progress``. The plan topic stays the source. [false]"""
    replan: ReplanConfig = field(default_factory=ReplanConfig)
    """The planning layer's settings with ``local_replan`` (a scenario's
    ``reference.replan``, docs/planning.md)."""
    cache_dir: str = ""
    """Folder of compiled solvers; empty: ``$MPC_CASADI_CODEGEN_CACHE`` or the cache
    folder. [""]"""
    robot: RobotConfig = field(default_factory=RobotConfig)
    """The scenario's ``robot`` section (its ``start`` is not used: odometry says where
    the robot is)."""
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    """The scenario's ``controller`` section."""
    avoidance: AvoidanceConfig = field(default_factory=AvoidanceConfig)
    """The scenario's ``avoidance`` section."""

    @property
    def frequency(self) -> float:
        """Rate of the control timer [Hz]."""
        return 1.0 / self.controller.tau


_ADAPTER = TypeAdapter(NodeParams)


def _nested(values: dict[str, Any], source: str) -> dict[str, Any]:
    """``{"robot.radius": 0.4}`` -> ``{"robot": {"radius": 0.4}}``; ROS arrays as lists."""
    out: dict[str, Any] = {}
    for name in sorted(values):
        value = values[name]
        if not isinstance(value, str | bytes) and hasattr(value, "__len__"):
            value = list(value)  # array.array of a ROS double or integer array
        *parents, leaf = name.split(".")
        where = out
        for i, part in enumerate(parents):
            where = where.setdefault(part, {})
            if not isinstance(where, dict):
                raise ScenarioError(f"{source}: {'.'.join(parents[:i + 1])}: is a value and "
                                    "a section at once; expected one of them")
        if isinstance(where.get(leaf), dict):
            raise ScenarioError(f"{source}: {name}: is a value and a section at once; "
                                "expected one of them")
        where[leaf] = value
    return out


def flat(nested: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"robot": {"radius": 0.4}}`` -> ``{"robot.radius": 0.4}``: a params file's
    ``ros__parameters`` as ROS names them (the inverse of what :func:`from_parameters`
    reads)."""
    out: dict[str, Any] = {}
    for key, value in nested.items():
        out.update(flat(value, f"{prefix}{key}.") if isinstance(value, dict)
                   else {prefix + key: value})
    return out


#: How an error line names a value given on the command line.
COMMAND_LINE = "-p (command line)"


def _origin(key: str, source: str, cli: frozenset[str]) -> str:
    """Where the value of ``key`` (dotted; a section's key names its section's values
    too) came from: the command line's ``-p`` or ``source`` (the params file)."""
    given = key in cli or any(name.startswith(key + ".") for name in cli) or any(
        key.startswith(name + ".") for name in cli)
    return COMMAND_LINE if key and given else source


def _validated(data: dict[str, Any], source: str, cli: frozenset[str]) -> NodeParams:
    problem = not_plain(data)
    if problem:
        raise ScenarioError(f"{source}: {problem}")
    try:
        return _ADAPTER.validate_json(json.dumps(data), strict=True)
    except ValidationError as err:
        loc = ".".join(str(p) for p in err.errors()[0]["loc"] if isinstance(p, str))
        raise ScenarioError(describe(_origin(loc, source, cli), err)) from None


def from_parameters(values: dict[str, Any], source: str = "parameters",
                    cli: frozenset[str] = frozenset()) -> NodeParams:
    """The node's parameters from ``{name: value}`` (ROS's own dropped); raise
    :class:`~mpc_casadi.sim.scenario_file.ScenarioError` with one line naming where the
    value came from (``-p`` for the names in ``cli``, else ``source``: the params file),
    the key and what was expected."""
    ours = {k: v for k, v in values.items()
            if k not in ROS_OWN and not k.startswith(ROS_OWN_PREFIXES)}
    params = _validated(_nested(ours, source), source, cli)
    if params.avoidance.anchor_points and params.plan_mode != "track":
        origin = COMMAND_LINE if {"avoidance.anchor_points", "plan_mode"} & cli else source
        raise ScenarioError(
            f"{origin}: avoidance.anchor_points: the anchor-point generator bends a timed "
            f"plan, and plan_mode is {params.plan_mode}; expected plan_mode: track, or "
            "anchor_points: false")
    if params.local_replan and params.plan_mode != "progress":
        origin = COMMAND_LINE if {"local_replan", "plan_mode"} & cli else source
        raise ScenarioError(
            f"{origin}: local_replan: a detour is followed by progress, and plan_mode is "
            f"{params.plan_mode}; expected plan_mode: progress, or local_replan: false")
    rate_from = COMMAND_LINE if {"controller_frequency", "controller.tau"} & cli else source
    radius_from = COMMAND_LINE if {"robot_radius", "robot.radius"} & cli else source
    given_tau = "controller.tau" in ours
    if params.controller_frequency is not None:
        tau = 1.0 / params.controller_frequency
        if given_tau and not math.isclose(tau, params.controller.tau, rel_tol=1e-9):
            raise ScenarioError(
                f"{rate_from}: controller_frequency: {params.controller_frequency:g} Hz "
                f"disagrees with controller.tau = {params.controller.tau:g} s; expected "
                "1 / controller.tau, or only one of them")
        params = dataclasses.replace(
            params, controller=dataclasses.replace(params.controller, tau=tau))
    if params.robot_radius is not None:
        if "robot.radius" in ours and params.robot_radius != params.robot.radius:
            raise ScenarioError(
                f"{radius_from}: robot_radius: {params.robot_radius:g} m disagrees with "
                f"robot.radius = {params.robot.radius:g} m; expected the same, or only one")
        params = dataclasses.replace(
            params, robot=dataclasses.replace(params.robot, radius=params.robot_radius))
    return params


def scenario_of(params: NodeParams) -> Scenario:
    """The node's settings as a scenario without a world, for the simulator layer's
    adapters (``sim/adapters.py``); the plan replaces its one-point reference."""
    return Scenario(
        name="ros", reference=ReferenceConfig(
            waypoints=[(0.0, 0.0)], speed=params.desired_linear_vel, mode=params.plan_mode,
            goal_tolerance=params.xy_goal_tolerance,
            replan=params.replan if params.local_replan else None),
        robot=params.robot, controller=params.controller, avoidance=params.avoidance,
        sensor=SensorConfig(mode="laser", noise_std=params.scan_noise_std,
                            track_max_age=params.track_max_age,
                            track_moving_hits=params.track_moving_hits))


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def params_of_scenario(scenario: Scenario, node: str = "mpc_casadi_controller",
                       use_sim_time: bool = True) -> dict[str, Any]:
    """A params file's content for the controller node running ``scenario``'s controller
    (against the simulator node: sim time, people from its ``people`` topic when the
    scenario senses ground truth), ready for ``yaml.safe_dump``."""
    s = scenario.sensor
    values: dict[str, Any] = {
        "use_sim_time": use_sim_time,
        "desired_linear_vel": scenario.reference.speed,
        "xy_goal_tolerance": scenario.reference.goal_tolerance,
        "plan_mode": scenario.reference.mode,
        "people_topic": "people" if s.mode == "ground_truth" else "",
        "scan_noise_std": s.noise_std,
        "track_max_age": s.track_max_age,
        "track_moving_hits": s.track_moving_hits,
        "robot": dataclasses.asdict(scenario.robot),
        # no controller.step when it is left to its default: ROS parameters have no null
        "controller": {k: v for k, v in dataclasses.asdict(scenario.controller).items()
                       if v is not None or k != "step"},
        "avoidance": dataclasses.asdict(scenario.avoidance),
    }
    return {node: {"ros__parameters": _plain(values)}}


def _mixed_list(value: Any, at: str) -> str | None:
    """Where a list mixes value types (ROS parameters need one type per list)."""
    if isinstance(value, dict):
        for key, item in value.items():
            found = _mixed_list(item, f"{at}.{key}" if at else str(key))
            if found:
                return found
    elif isinstance(value, list) and len({type(v) for v in value}) > 1:
        kinds = " and ".join(sorted({type(v).__name__ for v in value}))
        return (f"{at}: {excerpt(value)} mixes {kinds}; a ROS parameter list has one type "
                "(write 0.0, not 0, in a list of numbers)")
    return None


def read_params_file(path: str) -> dict[str, Any]:
    """A ROS params file, checked before ROS reads it (which says less): readable YAML
    within the scenario file's bounds, each list of one type. Returns ``{node: its
    parameters}``; raises :class:`ScenarioError` with one line."""
    where = short_path(path)
    data = scenario_file.read(path)
    if not isinstance(data, dict):
        raise ScenarioError(f"{where}: expected a mapping of node names at the top level")
    out = {}
    for node, section in data.items():
        params = section.get("ros__parameters") if isinstance(section, dict) else None
        if not isinstance(params, dict):
            raise ScenarioError(f"{where}: {excerpt(node)}: expected a ros__parameters mapping")
        problem = _mixed_list(params, "")
        if problem:
            raise ScenarioError(f"{where}: {problem}")
        out[str(node)] = params
    return out


def sections_for(files: dict[str, dict[str, Any]], node: str) -> list[str]:
    """The sections of the params ``files`` (``{file: read_params_file(file)}``) that apply
    to the node whose fully qualified name is ``node`` (ROS's: its name, with or without
    the leading slash, or a wildcard)."""
    names = {node, node.lstrip("/"), "/**", "**"}
    return [f"{f}: {n}" for f, sections in files.items() for n in sections if n in names]
