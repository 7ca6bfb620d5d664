"""Scenario configuration: frozen dataclasses, validated once at load.

One YAML file describes one run (README, "Scenarios"). Every setting is a documented field;
unknown keys, wrong types, non-finite numbers and out-of-range values are rejected by
:func:`load_scenario` with a single line naming the file, the key and what was expected.
Defaults are the thesis's (Chapter 5) unless the field says otherwise.
"""

from __future__ import annotations

import math
from dataclasses import field
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import ConfigDict, Field, ValidationError
from pydantic.dataclasses import dataclass

from ..base.errors import UserError
from ..control.backends import BackendKind
from ..problem.structure import Layout, MpcStructure, VelocityConstraints
from ..solvers.registry import Solver, UnsupportedSolverError, check_structure

_STRICT = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)

Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
Point = tuple[float, float]
Segment = tuple[Point, Point]

PositionConstraints = Literal["none", "plain", "social"]
SensorMode = Literal["ground_truth", "laser"]
PassingSide = Literal["left", "right"]
ReferenceMode = Literal["track", "goals"]


class ScenarioError(UserError):
    """Bad input in a scenario file; ``str(err)`` is the one line shown to the user."""


@dataclass(config=_STRICT)
class RobotConfig:
    """The differential-drive wheelchair (thesis 3.3, 5.4)."""

    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Initial axle-centre pose [x m, y m, theta rad]."""
    radius: Positive = 0.4
    """Radius of the circle enclosing the robot [m] (not given in the thesis; chosen)."""
    wheel_radius: Positive = 0.36
    """Driving-wheel radius R [m] (thesis 5.4)."""
    wheel_distance: Positive = 0.65
    """Distance d between the driving wheels [m] (thesis 5.4)."""
    epsilon: Positive = 0.2
    """Distance of the feedback-linearised point P ahead of the axle [m] (chosen)."""
    v_max: Positive = 0.55
    """Largest wheel rim speed [m/s]; wheel-speed bound is v_max / wheel_radius (Eq. 5.8)."""
    v_min: Annotated[float, Field(lt=0)] = -0.55
    """Smallest (most negative) wheel rim speed [m/s] (Eq. 5.9)."""
    a_max: Positive = 0.5
    """Largest change per second of each component of P's velocity [m/s^2] (chosen)."""


@dataclass(config=_STRICT)
class ControllerConfig:
    """The tracking MPC (thesis 3.2-3.7)."""

    horizon: Annotated[int, Field(ge=1, le=200)] = 20
    """Prediction horizon N [steps]."""
    tau: Positive = 0.2
    """Controller sampling time [s]."""
    Q: Positive = 1.0
    """Tracking weight q, Q = q*I (Eq. 5.11)."""
    R: Positive = 5.0
    """Input weight r, R = r*I (Eq. 5.11)."""
    S: Positive | Literal["riccati"] = 9.67
    """Terminal weight s, S = s*I, or ``riccati`` to solve Eq. 3.13 for it."""
    slack_weight: Positive = 1e9
    """Slack penalty s_p (Eq. 5.12)."""
    feedforward: bool = True
    """Penalise u - u_ref (u_ref: the reference's own velocity) instead of u (Eq. 3.29):
    no steady lag behind a moving reference. Identical to Eq. 3.29 for a fixed goal."""
    velocity_constraints: VelocityConstraints = "linear"
    """``linear``: wheel speeds (Eq. 3.50-3.58); ``quadratic``: ||u|| <= v_max (Eq. 3.45),
    needs ``ipopt``, ``sqpmethod`` or ``superscs``; ``both``: the two together; ``polygon``:
    ||u|| <= v_max replaced by the inscribed regular ``polygon_sides``-gon (linear)."""
    polygon_sides: Annotated[int, Field(ge=3, le=256)] = 16
    """m of the ``polygon`` velocity constraints; top speed lost is at most 1 - cos(pi/m)."""
    acceleration_constraints: bool = True
    """Bound |u(k+i) - u(k+i-1)| <= a_max*tau per component, u(k-1) the last applied input."""
    max_obstacle_constraints: Annotated[int, Field(ge=0, le=64)] = 3
    """Fixed number of half-plane constraint slots (moving obstacles plus walls)."""
    solver: Solver = "daqp"
    """CasADi solver plugin (``mpc_casadi/solvers/registry.py`` lists them): ``daqp``,
    ``osqp``, ``hpipm`` (QP), ``superscs`` (second-order cones), ``ipopt`` or
    ``sqpmethod`` (NLP; sqpmethod solves its QPs with DAQP)."""
    layout: Layout = "auto"
    """How the QP is laid out (docs/codegen.md): ``auto`` is the solver's default
    (compiled: its first registered layout that holds the constraints, e.g. ``positions``
    for DAQP; in-process: ``opti``, HPIPM ``ocp``); or one of the solver's registered
    layouts (``opti``, ``positions``, ``condensed``, ``sparse``, ``ocp``), for both backends."""
    backend: BackendKind = "compiled"
    """``compiled``: the MPC step generated to C and compiled (cached by structure; falls
    back to in-process with one line when no C compiler or no generable solver);
    ``opti``: solved in-process (casadi.Opti, or the chosen ``layout``)."""
    fallback_steps: Annotated[int, Field(ge=0)] = 5
    """How many consecutive failed solves reuse the previous plan before braking."""

    def __post_init__(self) -> None:
        try:
            check_structure(structure_of(self))
        except UnsupportedSolverError as err:
            raise ValueError(str(err)) from None


def structure_of(controller: ControllerConfig) -> MpcStructure:
    """What of the controller's settings is baked into a solver."""
    return MpcStructure(
        horizon=controller.horizon,
        velocity_constraints=controller.velocity_constraints,
        acceleration_constraints=controller.acceleration_constraints,
        n_slots=controller.max_obstacle_constraints,
        solver=controller.solver,
        polygon_sides=controller.polygon_sides,
        layout=controller.layout,
    )


@dataclass(config=_STRICT)
class AvoidanceConfig:
    """Obstacle avoidance."""

    anchor_points: bool = False
    """Feed the MPC from the anchor-point generator (thesis Chapter 4, Algorithm 2): the
    reference is bent behind moving obstacles, with the same ``safety_distance``
    (``track`` references only; see docs/anchor_points.md)."""
    position_constraints: PositionConstraints = "plain"
    """``plain``: tangent half-planes to each enlarged obstacle (Eq. 3.68-3.81);
    ``social``: tangent at the relative velocity's contact point with the personal-space
    margin Delta l_sl of Algorithm 1 (Eq. 3.82-3.89); ``none``."""
    safety_distance: NonNegative = 0.3
    """Margin beyond contact that the slack may relax (Delta l_sl, Eq. 3.75) [m]; for walls,
    and for pedestrians unless ``social``."""
    passing_side: PassingSide = "left"
    """``social`` only: the side of a pedestrian robots pass on, which gets the narrow
    personal-space limit (thesis: ``left``, d_s = 0.5 m against d_l = 0.8 m)."""


@dataclass(config=_STRICT)
class ReferenceConfig:
    """The global planner's output: waypoints timed at a constant speed."""

    waypoints: Annotated[list[Point], Field(min_length=1)]
    """Path corners [[x, y], ...] [m]; the first is where the reference starts."""
    speed: Positive = 0.36
    """Speed along the path [m/s] (``track`` mode)."""
    mode: ReferenceMode = "track"
    """``track``: a timed trajectory; ``goals``: regulate to each waypoint in turn (5.3)."""
    goal_tolerance: Positive = 0.1
    """Distance of P to a goal that counts as reached [m]."""


@dataclass(config=_STRICT)
class ObstacleConfig:
    """A pedestrian moving at constant velocity."""

    position: Point
    """Initial centre [m]."""
    velocity: Point = (0.0, 0.0)
    """Constant velocity [m/s]."""
    radius: Positive = 0.3
    """Radius [m]."""


@dataclass(config=_STRICT)
class SensorConfig:
    """What the robot perceives of the obstacles."""

    mode: SensorMode = "ground_truth"
    """``ground_truth``: exact obstacle states within range, and the map's walls;
    ``laser``: a simulated 360-degree laser scans walls and pedestrians; the controller gets
    tracked objects and line constraints from the scan (thesis 3.1, docs/perception.md)."""
    range: Positive = 10.0
    """Obstacles farther than this from the robot centre are not seen; the laser's maximum
    range [m] (thesis 5.6)."""
    noise_std: NonNegative = 0.0
    """Standard deviation of Gaussian noise [m]: on seen positions (``ground_truth``), on
    each beam's range (``laser``)."""
    resolution_deg: Annotated[float, Field(gt=0, le=360)] = 0.33
    """``laser``: angle between beams [deg] (0.33: a SICK TiM561)."""
    dropout: Annotated[float, Field(ge=0, lt=1)] = 0.0
    """``laser``: probability that a beam returns nothing [0-1)."""
    track_max_age: Positive = 3.0
    """``laser``: a track unseen (hidden or partly hidden) for longer than this expires [s]."""


@dataclass(config=_STRICT)
class MapConfig:
    """Static map: wall segments."""

    segments: list[Segment] = field(default_factory=list)
    """Wall segments [[[x1, y1], [x2, y2]], ...] [m]."""


@dataclass(config=_STRICT)
class SimulationConfig:
    """Plant integration and randomness."""

    substeps: Annotated[int, Field(ge=1, le=1000)] = 10
    """RK4 steps of the plant per controller period."""
    seed: int = 0
    """Seed of every random draw in the run (sensor noise)."""


@dataclass(config=_STRICT)
class Scenario:
    """One closed-loop run."""

    name: str
    """Short identifier, used in outputs."""
    reference: ReferenceConfig
    duration: Positive = 60.0
    """Simulated time [s]."""
    description: str = ""
    """Free text: where the scenario comes from and what is reconstructed."""
    robot: RobotConfig = field(default_factory=RobotConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    avoidance: AvoidanceConfig = field(default_factory=AvoidanceConfig)
    obstacles: list[ObstacleConfig] = field(default_factory=list)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    map: MapConfig = field(default_factory=MapConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)

    def __post_init__(self) -> None:
        if self.controller.tau * self.controller.horizon > 1e4:
            raise ValueError("horizon * tau is unreasonably long")
        for (a, b) in self.map.segments:
            if math.dist(a, b) == 0.0:
                raise ValueError("a map segment has two equal endpoints")


def _is_union_tag(part: object) -> bool:
    return isinstance(part, str) and ("-" in part or "[" in part)


def _format_error(source: str, err: ValidationError) -> str:
    errors = err.errors()
    first = errors[0]
    loc_parts = [p for p in first["loc"] if not _is_union_tag(p)]
    loc = ".".join(str(p) for p in loc_parts)
    kind = first["type"]
    if kind in ("extra_forbidden", "unexpected_keyword_argument"):
        return f"{source}: {loc}: unknown key"
    if kind == "missing":
        if loc_parts and isinstance(loc_parts[-1], int):
            parent = ".".join(str(p) for p in loc_parts[:-1])
            return f"{source}: {parent}: too few items"
        return f"{source}: {loc}: required key is missing"
    # A union (e.g. S: number or "riccati") reports one error per alternative.
    same = [e for e in errors if [p for p in e["loc"] if not _is_union_tag(p)] == loc_parts]
    msg = " or ".join(dict.fromkeys(e["msg"] for e in same))
    if kind == "value_error":
        return f"{source}: {loc + ': ' if loc else ''}{msg.removeprefix('Value error, ')}"
    return f"{source}: {loc + ': ' if loc else ''}{msg} (got {first.get('input')!r})"


def scenario_from_dict(data: Any, source: str = "<scenario>") -> Scenario:
    """Validate a parsed YAML document; raise :class:`ScenarioError` with one line."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: expected a mapping of keys at the top level")
    try:
        return Scenario(**data)
    except ValidationError as err:
        raise ScenarioError(_format_error(source, err)) from None
    except TypeError as err:  # e.g. a non-string key
        raise ScenarioError(f"{source}: {err}") from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ScenarioError(f"{path}: cannot read file ({err.strerror})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        line = f" at line {mark.line + 1}" if mark is not None else ""
        raise ScenarioError(f"{path}: malformed YAML{line}") from None
    return scenario_from_dict(data, str(path))


#: Filled in when a file holds only a ``controller`` (and ``robot``) mapping.
_CONTROLLER_ONLY = {"name": "controller", "reference": {"waypoints": [[0.0, 0.0]]}}


def load_scenario_or_controller(path: str | Path) -> Scenario:
    """A scenario file, or a file holding only its ``controller`` (and ``robot``) mapping
    (completed with a one-point reference), validated by the same rules."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as err:
        raise ScenarioError(f"{path}: cannot read file ({err.strerror})") from None
    except yaml.YAMLError:
        data = None  # load_scenario below reports where the YAML is malformed
    if isinstance(data, dict) and "reference" not in data and "name" not in data:
        return scenario_from_dict(_CONTROLLER_ONLY | data, str(path))
    return load_scenario(path)
