"""Scenario configuration: frozen dataclasses, validated once at load.

One YAML file describes one run (README, "Scenarios"). Every setting is a documented field;
unknown keys, wrong types, non-finite numbers and out-of-range values are rejected by
:func:`load_scenario` with a single line naming the file, the key and what was expected.
Defaults are the thesis's (Chapter 5) unless the field says otherwise.

Types are strict: ``"20"`` is no integer, ``true`` no number and ``1`` no boolean (an
integer is a number, and a list is a tuple). Ranges keep every run finite and well posed;
each bound says why on its field. The file itself is read by ``sim/scenario_file.py``
(size, encoding, YAML nesting, aliases, duplicate keys).
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import field
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, ConfigDict, Field, TypeAdapter, ValidationError
from pydantic.dataclasses import dataclass

from ..base.errors import UserError, short_path
from ..perception.social import CREEP_SPEED, INTIMATE_ZONE, PERSONAL_ZONE
from . import scenario_file
from .controller_config import (  # noqa: F401  (re-exported: the scenario's sections)
    JERK_LIMIT,
    ControllerConfig,
    Weight,
    step_of,
    structure_of,
)
from .faults import FaultKind
from .pedestrian_config import ObstacleConfig, PedestriansConfig, check_pedestrians
from .pedestrians.replay import replay_for
from .replan_config import ReplanConfig
from .scenario_file import ScenarioError

_STRICT = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)

Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
#: A coordinate [m], within 1e6 m of the origin: far beyond any building, and squared
#: distances and half-plane offsets stay finite and precise to well under a millimetre.
Coordinate = Annotated[float, Field(ge=-1e6, le=1e6)]
Point = tuple[Coordinate, Coordinate]
Segment = tuple[Point, Point]
#: A velocity component [m/s], within 100 m/s: no pedestrian or wheelchair is faster.
SignedSpeed = Annotated[float, Field(ge=-100, le=100)]
#: A size of the robot or of an obstacle [m], within 100 m: none is larger.
Size = Annotated[float, Field(gt=0, le=100)]

#: Longest run [controller steps]: the log of every step is kept in memory.
MAX_STEPS = 100_000
#: Most samples of the reference for the anchor-point generator, which samples the whole
#: reference every tau (``sim/adapters.py``, ``anchor_loop``).
MAX_REFERENCE_SAMPLES = 200_000
_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9._-]{0,99}")


def _file_name(name: str) -> str:
    if not _NAME.fullmatch(name):
        raise ValueError("expected a file name: letters, digits, '.', '_', '-', not starting "
                         "with '.' or '-', at most 100 characters")
    return name


#: A scenario's name, used as a file name (the default run folder) and never a path.
Name = Annotated[str, AfterValidator(_file_name)]

PositionConstraints = Literal["none", "plain", "social"]
SensorMode = Literal["ground_truth", "laser"]
PassingSide = Literal["left", "right"]
ObstaclePrediction = Literal["constant_velocity", "held"]
AnchorGeneratorKind = Literal["compiled", "python"]
ReferenceMode = Literal["track", "goals"]
#: A scenario's modes: ``progress`` too (``planning/progress.py``).
ScenarioReferenceMode = Literal["track", "goals", "progress"]


@dataclass(config=_STRICT)
class RobotConfig:
    """The differential-drive wheelchair (thesis 3.3, 5.4)."""

    start: tuple[Coordinate, Coordinate, Annotated[float, Field(ge=-1e3, le=1e3)]] = (
        0.0, 0.0, 0.0)
    """Initial axle-centre pose [x m, y m, theta rad]; |theta| <= 1000 rad, beyond which
    its sine and cosine lose digits."""
    radius: Size = 0.4
    """Radius of the circle enclosing the robot [m] (not given in the thesis; chosen)."""
    wheel_radius: Annotated[float, Field(ge=0.01, le=10)] = 0.36
    """Driving-wheel radius R [m] (thesis 5.4); at least 1 cm, as the wheel-speed bound
    v_max / R and the wheel speeds of the log divide by it."""
    wheel_distance: Annotated[float, Field(ge=0.01, le=100)] = 0.65
    """Distance d between the driving wheels [m] (thesis 5.4); at least 1 cm, as the
    turn rate R (w_r - w_l) / d divides by it."""
    epsilon: Annotated[float, Field(ge=1e-3, le=10)] = 0.2
    """Distance of the feedback-linearised point P ahead of the axle [m] (chosen); at
    least 1 mm, as the linearisation divides by it."""
    v_max: Annotated[float, Field(gt=0, le=100)] = 0.55
    """Largest wheel rim speed [m/s]; wheel-speed bound is v_max / wheel_radius (Eq. 5.8).
    At most 100 m/s: no wheelchair is faster, and the QP's bounds stay well scaled."""
    v_min: Annotated[float, Field(ge=-100, lt=0)] = -0.55
    """Smallest (most negative) wheel rim speed [m/s] (Eq. 5.9), at least -100 m/s."""
    a_max: Annotated[float, Field(gt=0, le=1e3)] = 0.5
    """Largest change per second of each component of P's velocity [m/s^2] (chosen); at
    most 1000 m/s^2 (100 g)."""
    reverse_speed: Size = 0.15
    """Largest backward speed of the axle centre [m/s]: reversing only a little, and only
    slowly (chosen: a quarter of v_max, as wheelchair controllers limit reverse far below
    forward). At -v_min or above, reversing is bounded by the wheel speeds alone; at most
    100 m/s, like every speed."""


@dataclass(config=_STRICT)
class ProximitySpeedConfig:
    """Slower past people: the axle's speed falls with the gap to the nearest person
    (control/proximity.py, docs/algorithm.md, "Slower past people")."""

    enabled: bool = True
    """False: no such law, the thesis's controller."""
    zone: Annotated[float, Field(ge=0.1, le=5.0)] = PERSONAL_ZONE
    """Gap between the bodies below which the speed falls [m], within [0.1, 5]: 1.2 m is
    Hall's personal zone; below 0.1 m the law would act only in contact, and beyond 5 m
    the chair would crawl across every busy plaza."""
    min_speed: Annotated[float, Field(ge=0.01, le=0.3)] = CREEP_SPEED
    """Speed allowed at contact [m/s], within [0.01, 0.3]: above zero so the chair can
    always creep out of a jam, and at most a slow stroll, or nothing slows."""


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
    safety_distance: Annotated[float, Field(ge=0, le=100)] = 0.3
    """Margin beyond contact that the slack may relax (Delta l_sl, Eq. 3.75) [m]; for walls,
    and for pedestrians unless ``social``. At most 100 m, like every size."""
    margins_yield: bool = True
    """Margins of walls and of standing people (slower than 0.2 m/s) shrink where the
    reference itself passes inside them, down to none where it passes within 0.1 m of
    contact: a door narrower than the robot with both margins, a goal beside someone
    standing (docs/algorithm.md, "Margins that yield"). The contact line never moves.
    False: the thesis's fixed margins."""
    person_clearance: Annotated[float, Field(ge=0, le=2)] = INTIMATE_ZONE
    """A standing person's margin yields to no less than this between the bodies, or not
    at all when ``safety_distance`` is smaller [m], within [0, 2]: 0.45 m is Hall's
    intimate zone; beyond 2 m no door or pavement leaves room. Walls still yield."""
    anchor_generator: AnchorGeneratorKind = "compiled"
    """``anchor_points``' implementation: ``compiled``, the generator compiled from C
    (codegen/anchor.py; where no C compiler is found, one line says so and the Python one
    runs), with the Python one's decisions (docs/anchor_points.md); ``python``, the
    readable reference (anchor/algorithm.py)."""
    passing_side: PassingSide = "left"
    """The side of a pedestrian robots pass on: with ``social`` constraints it gets the
    narrow personal-space limit (thesis: ``left``, d_s = 0.5 m against d_l = 0.8 m); with
    ``plain`` ones a person met exactly head-on is passed on that side (``PASS_TILT``,
    docs/algorithm.md, "Position constraints")."""
    proximity_speed: ProximitySpeedConfig = field(default_factory=ProximitySpeedConfig)
    """Slower past people (:class:`ProximitySpeedConfig`)."""
    obstacle_prediction: ObstaclePrediction = "constant_velocity"
    """Where the position constraints place a pedestrian at stage i: ``constant_velocity``
    predicts it (Eq. 4.3); ``held`` keeps it where it is measured for every stage, as
    Section 3.7 writes the constraints, which reproduces the thesis's collision in 5.6
    (docs/anchor_points.md). The anchor-point generator always predicts."""


@dataclass(config=_STRICT)
class ReferenceConfig:
    """The global planner's output: waypoints timed at a constant speed."""

    waypoints: Annotated[list[Point], Field(min_length=1)]
    """Path corners [[x, y], ...] [m]; the first is where the reference starts."""
    speed: Annotated[float, Field(gt=0, le=100)] = 0.36
    """Speed along the path [m/s] (``track`` mode), at most 100 m/s. With
    ``avoidance.anchor_points``, path length / (speed * tau) is at most
    ``MAX_REFERENCE_SAMPLES``: the generator keeps that many samples of the path."""
    mode: ScenarioReferenceMode = "track"
    """``track``: a timed trajectory; ``goals``: regulate to each waypoint in turn (5.3);
    ``progress``: the waypoints are ``base_link``'s path, followed by progress along it
    at ``speed`` (docs/planning.md)."""
    goal_tolerance: Positive = 0.1
    """Distance of P to a goal that counts as reached [m]; in ``progress`` mode, of
    ``base_link`` to the path's end (Nav2's ``xy_goal_tolerance``)."""
    replan: ReplanConfig | None = None
    """Replan round walls and standing people (docs/planning.md); null: never."""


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
    noise_std: Annotated[float, Field(ge=0, le=10)] = 0.0
    """Standard deviation of Gaussian noise [m]: on seen positions (``ground_truth``), on
    each beam's range (``laser``); at most 10 m, beyond which nothing is seen at all."""
    resolution_deg: Annotated[float, Field(ge=0.01, le=360)] = 0.33
    """``laser``: angle between beams [deg] (0.33: a SICK TiM561); at least 0.01 deg, so a
    scan has at most 36000 beams (each step casts them all)."""
    dropout: Annotated[float, Field(ge=0, lt=1)] = 0.0
    """``laser``: probability that a beam returns nothing [0-1)."""
    track_max_age: Positive = 3.0
    """``laser``: a track unseen (hidden or partly hidden) for longer than this expires [s]."""
    track_moving_hits: Annotated[int, Field(ge=1, le=50)] = 3
    """``laser``: velocity measurements in a row, each consistent with the track's
    estimate, before a track is a moving object [-] (no phantom walker from the end of a
    wall seen at a grazing angle: docs/perception.md, "Tracking")."""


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
    seed: Annotated[int, Field(ge=0)] = 0
    """Seed of every random draw in the run (sensor noise); NumPy takes seeds >= 0."""


@dataclass(config=_STRICT)
class FaultConfig:
    """A fault injected while running (sim/faults.py lists the kinds)."""

    kind: FaultKind
    """``tracks_nonfinite``, ``tracks_absurd``, ``sensor_silent``, ``localisation_jump``,
    ``solver_failure``, ``solver_garbage`` or ``library_failure``."""
    start: NonNegative
    """When it starts [s]."""
    duration: Positive
    """How long it lasts [s]."""
    offset: tuple[Coordinate, Coordinate, Annotated[float, Field(ge=-10, le=10)]] = (
        0.5, 0.0, 0.0)
    """``localisation_jump``: what is added to the pose the controller is given
    [x m, y m, theta rad]."""


@dataclass(config=_STRICT)
class Scenario:
    """One closed-loop run."""

    name: Name
    """Short identifier, used in outputs and as the default run folder's name: a file
    name of letters, digits, ``.``, ``_`` and ``-`` (not starting with ``.`` or ``-``), at
    most 100 characters, so the folder is always inside the runs folder."""
    reference: ReferenceConfig
    duration: Positive = 60.0
    """Simulated time [s]: at least one ``controller.tau``, at most ``MAX_STEPS`` of them
    (the log of every step is kept)."""
    description: str = ""
    """Free text: where the scenario comes from and what is reconstructed."""
    robot: RobotConfig = field(default_factory=RobotConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    avoidance: AvoidanceConfig = field(default_factory=AvoidanceConfig)
    obstacles: list[ObstacleConfig] = field(default_factory=list)
    """The pedestrians (``sim/pedestrian_config.py``)."""
    pedestrians: PedestriansConfig = field(default_factory=PedestriansConfig)
    """How the pedestrians move: the model, whether they see the robot (docs/pedestrians.md)."""
    sensor: SensorConfig = field(default_factory=SensorConfig)
    map: MapConfig = field(default_factory=MapConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    faults: list[FaultConfig] = field(default_factory=list)
    """Faults injected while running, each at its own time (sim/faults.py)."""

    def __post_init__(self) -> None:
        if self.avoidance.anchor_points and self.reference.mode == "goals":
            raise ValueError("avoidance.anchor_points: the anchor-point generator bends a "
                             "timed reference; expected reference.mode: track, or "
                             "anchor_points: false with goals")
        ref = self.reference
        if ref.replan is not None and ref.mode == "goals":
            raise ValueError("reference.replan: replanning replaces a path; expected "
                             "reference.mode: track or progress")
        if self.avoidance.anchor_points and ref.mode == "progress":
            raise ValueError("avoidance.anchor_points: the anchor-point generator bends a "
                             "timed reference; expected reference.mode: track")
        tau = self.controller.tau
        if tau * self.controller.horizon > 1e4:
            raise ValueError("horizon * tau is unreasonably long")
        for (a, b) in self.map.segments:
            if math.dist(a, b) == 0.0:
                raise ValueError("map.segments: a segment has two equal endpoints")
        check_pedestrians(self.pedestrians, self.obstacles)
        if self.duration < tau:
            raise ValueError(f"duration: {self.duration:g} s is shorter than one controller "
                             f"step; expected at least controller.tau = {tau:g} s")
        if self.duration / tau > MAX_STEPS:
            raise ValueError(f"duration: {self.duration:g} s is more than {MAX_STEPS} steps "
                             f"of {tau:g} s; expected a shorter run or a longer tau")
        if self.avoidance.anchor_points and ref.mode == "track":
            length = sum(map(math.dist, ref.waypoints[:-1], ref.waypoints[1:]))
            if length / (ref.speed * tau) > MAX_REFERENCE_SAMPLES:
                raise ValueError(
                    f"reference.speed: {ref.speed:g} m/s takes more than "
                    f"{MAX_REFERENCE_SAMPLES} steps of {tau:g} s along the {length:g} m "
                    "reference, which anchor_points samples whole; expected a faster speed")


_ADAPTER = TypeAdapter(Scenario)
def scenario_from_dict(data: Any, source: str = "<scenario>") -> Scenario:
    """Validate a parsed YAML document; raise :class:`ScenarioError` with one line.

    Validation is pydantic's strict mode on the document as JSON, where a mapping is a
    dataclass and a list a tuple, but no string is a number and no number a boolean. A
    recording to replay is read and its window checked here too."""
    source = short_path(source)
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: expected a mapping of keys at the top level")
    problem = scenario_file.not_plain(data)
    if problem:
        raise ScenarioError(f"{source}: {problem}")
    try:
        scenario = _ADAPTER.validate_json(json.dumps(data), strict=True)
    except ValidationError as err:
        raise ScenarioError(scenario_file.describe(source, err)) from None
    if scenario.pedestrians.replay is not None:
        try:
            replay_for(scenario.pedestrians.replay, scenario.duration)
        except UserError as err:
            raise ScenarioError(f"{source}: pedestrians.replay: {err}") from None
    return scenario


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file (a recording it replays is found relative
    to the file's folder)."""
    data = scenario_file.resolve_files(scenario_file.read(path), Path(path).parent)
    return scenario_from_dict(data, str(path))


#: Filled in when a file holds only a ``controller`` (and ``robot``) mapping.
_CONTROLLER_ONLY = {"name": "controller", "reference": {"waypoints": [[0.0, 0.0]]}}


def load_scenario_or_controller(path: str | Path) -> Scenario:
    """A scenario file, or a file holding only its ``controller`` (and ``robot``) mapping
    (completed with a one-point reference), validated by the same rules."""
    data = scenario_file.read(path)
    if isinstance(data, dict) and "reference" not in data and "name" not in data:
        data = _CONTROLLER_ONLY | data
    return scenario_from_dict(data, str(path))
