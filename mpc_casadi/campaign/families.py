"""Scenario families: scenes generated from a seed, never written by hand.

Each family turns (settings, seed) into an ordinary scenario document, the same mapping a
scenario file holds, so ``mpc-casadi campaign scene`` can write it and ``mpc-casadi run``
reproduces the episode exactly. Pedestrians walk from a start to a goal at a preferred
speed and stand at the goal (``stop_at``: the time they arrive).

* ``circle_crossing``: CrowdNav's: humans on a circle, each walking to the antipode of
  its start; the robot crosses the circle's diameter.
* ``square_crossing``: CrowdNav's: humans start on one side of a square and walk to a
  random point on the other side.
* ``corridor``: bidirectional flow between two walls, the robot along the centre line.
* ``head_on``: people on the robot's path walking towards it.
* ``overtaking``: slower people ahead on the path walking the same way.
* ``standing``: people standing on and beside the path.
* ``doorway``: a wall across the path with a door; people come through it (each one's
  straight line passes the opening with its body clear of the edges).
* ``slow_crossers``: people crossing the path slowly (``speed``, e.g. 0.05-0.4 m/s),
  square to it or diagonally, timed to meet the robot there.
* ``step_out``: people standing beside the path who start walking across it as the
  robot nears, from 3 m short of them to drawing level (``speed``, e.g. 0.4-1.0 m/s).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..base.errors import UserError

#: Attempts at placing one pedestrian before the density is declared impossible.
PLACEMENT_ATTEMPTS = 200
#: Free radius kept round the robot's start and goal beyond a pedestrian's radius and the
#: separation [m]: the robot's own radius, 0.4 m by default.
ROBOT_CLEARANCE = 0.4


@dataclass(frozen=True)
class FamilySettings:
    """What every family takes (lengths in m, speeds in m/s, times in s)."""

    humans: int = 5
    """Density: the number of pedestrians in the scene."""
    speed: tuple[float, float] = (1.0, 1.0)
    """Range of the pedestrians' preferred speeds."""
    radius: tuple[float, float] = (0.3, 0.3)
    """Range of the pedestrians' radii."""
    size: float = 4.0
    """The scene's size: circle radius, half the square's side, the corridor's length
    beyond the robot's path, the distance to the door."""
    width: float = 3.0
    """Corridor width; door width (``doorway``)."""
    robot_speed: float = 0.4
    """Speed of the robot's reference."""
    time_limit: float = 40.0
    """The episode's duration."""
    separation: float = 0.2
    """Free space kept between pedestrians, and around the robot's start and goal."""
    model: str = "constant_velocity"
    """Pedestrian model (sim/pedestrians/): ``constant_velocity`` walks the straight line
    to the goal and stands there; ``orca`` and ``social_force`` walk to the goal and
    react to each other (and to the robot when ``robot_visible``)."""
    robot_visible: bool = False
    """Pedestrians react to the robot (CrowdNav's default is invisible, the hardest)."""
    robot_start: tuple[float, float] | None = None
    """The robot's start; None: the family's (the circle's bottom, the corridor's start)."""
    robot_goal: tuple[float, float] | None = None
    """The robot's goal; None: the family's."""


class PlacementError(UserError):
    """The density cannot be placed with the required separation."""


@dataclass
class _Scene:
    settings: FamilySettings
    rng: np.random.Generator
    start: np.ndarray
    goal: np.ndarray
    humans: list[dict]
    walls: list

    def free(self, point: np.ndarray, radius: float, others: list[tuple]) -> bool:
        keep = radius + self.settings.separation
        if min(np.linalg.norm(point - self.start), np.linalg.norm(point - self.goal)) < (
                keep + ROBOT_CLEARANCE):
            return False
        return all(np.linalg.norm(point - q) >= keep + r for q, r in others)

    def place(self, draw: Callable[[], tuple[np.ndarray, np.ndarray]],
              goals_apart: bool = True) -> None:
        """Add one pedestrian whose (start, goal) ``draw`` picks, clear of the others at
        its start, and at its goal too when goals lie in the scene (``goals_apart``)."""
        s = self.settings
        for _ in range(PLACEMENT_ATTEMPTS):
            start, goal = draw()
            radius = float(self.rng.uniform(*s.radius))
            starts = [(np.array(h["position"]), h["radius"]) for h in self.humans]
            goals = [(h["_goal"], h["radius"]) for h in self.humans]
            # a pedestrian standing at its goal must not stand on the robot's way in
            if self.free(start, radius, starts) and self.free(goal, radius, []) and (
                    not goals_apart or all(np.linalg.norm(goal - g) >= s.separation + radius
                                           + r for g, r in goals)):
                self.humans.append(walker(start, goal, float(self.rng.uniform(*s.speed)),
                                          radius))
                return
        raise PlacementError(f"settings.humans: cannot place {s.humans} pedestrians of "
                             f"radius {s.radius[1]:g} m {s.separation:g} m apart; expected "
                             "fewer humans or a larger size")


def walker(start: np.ndarray, goal: np.ndarray, speed: float, radius: float) -> dict:
    """A pedestrian walking from start to goal at ``speed``, standing at the goal."""
    leg = goal - start
    length = float(np.hypot(*leg))
    velocity = leg / length * speed if length > 1e-9 and speed > 0 else np.zeros(2)
    out = {"position": _pair(start), "velocity": _pair(velocity), "radius": round(radius, 6),
           "_goal": goal}
    if length > 1e-9 and speed > 0:
        out["stop_at"] = round(length / speed, 6)
    return out


def _pair(v) -> list[float]:
    return [round(float(v[0]), 6), round(float(v[1]), 6)]


def _circle_crossing(scene: _Scene) -> None:
    s, rng = scene.settings, scene.rng

    def draw():
        angle = rng.uniform(0, 2 * math.pi)
        noise = rng.uniform(-0.5, 0.5, 2)  # CrowdNav's jitter of the start
        start = s.size * np.array([math.cos(angle), math.sin(angle)]) + noise
        return start, -start

    for _ in range(s.humans):
        scene.place(draw)


def _square_crossing(scene: _Scene) -> None:
    s, rng = scene.settings, scene.rng

    def draw():
        side = rng.choice([-1.0, 1.0])
        start = np.array([side * s.size, rng.uniform(-s.size, s.size)])
        goal = np.array([-side * s.size, rng.uniform(-s.size, s.size)])
        return start, goal

    for _ in range(s.humans):
        scene.place(draw)


def _corridor(scene: _Scene) -> None:
    s, rng = scene.settings, scene.rng
    half = s.width / 2
    length = float(np.linalg.norm(scene.goal - scene.start)) + s.size
    scene.walls += [[[-s.size, half], [length, half]], [[-s.size, -half], [length, -half]]]

    def draw():
        lane = rng.uniform(-half + s.radius[1], half - s.radius[1])
        x = rng.uniform(0.0, length)
        direction = rng.choice([-1.0, 1.0])
        goal_x = -s.size if direction < 0 else length
        return np.array([x, lane]), np.array([goal_x, lane])

    for _ in range(s.humans):
        scene.place(draw, goals_apart=False)


def _head_on(scene: _Scene) -> None:
    s, rng = scene.settings, scene.rng
    length = float(np.linalg.norm(scene.goal - scene.start))

    def draw():
        x = rng.uniform(0.5 * length, length + s.size)
        y = rng.uniform(-0.3, 0.3)
        return np.array([x, y]), np.array([-s.size, y])

    for _ in range(s.humans):
        scene.place(draw, goals_apart=False)


def _overtaking(scene: _Scene) -> None:
    s, rng = scene.settings, scene.rng
    length = float(np.linalg.norm(scene.goal - scene.start))
    slow = (min(s.speed[0], 0.5 * s.robot_speed), min(s.speed[1], 0.7 * s.robot_speed))

    def draw():
        x = rng.uniform(1.5, 0.5 * length)
        y = rng.uniform(-0.2, 0.2)
        return np.array([x, y]), np.array([length + s.size, y])

    for _ in range(s.humans):
        scene.place(draw, goals_apart=False)
    for h in scene.humans:  # slower than the robot: to be overtaken
        speed = float(rng.uniform(*slow))
        h.update(walker(np.array(h["position"]), h["_goal"], speed, h["radius"]))


def _standing(scene: _Scene) -> None:
    s, rng = scene.settings, scene.rng
    length = float(np.linalg.norm(scene.goal - scene.start))

    def draw():
        point = np.array([rng.uniform(1.5, length - 1.0), rng.uniform(-1.0, 1.0)])
        return point, point

    for _ in range(s.humans):
        scene.place(draw)


def _doorway(scene: _Scene) -> None:
    s, rng = scene.settings, scene.rng
    door, half = s.size, s.width / 2
    far = float(np.linalg.norm(scene.goal - scene.start)) + s.size
    scene.walls += [[[door, half], [door, half + 6.0]], [[door, -half], [door, -half - 6.0]]]

    room = half - s.radius[1]  # the body clear of the door's edges
    if room <= 0:
        raise PlacementError(f"settings.width: a door of {s.width:g} m lets no pedestrian "
                             f"of radius {s.radius[1]:g} m through; expected a width above "
                             f"{2 * s.radius[1]:g} m")

    def draw():
        # the straight line through the opening: a constant-velocity pedestrian, which
        # ignores walls, would otherwise walk through the wall beside the door
        for _ in range(PLACEMENT_ATTEMPTS):
            start = np.array([rng.uniform(door + 1.0, far), rng.uniform(-2.5, 2.5)])
            goal = np.array([rng.uniform(-s.size, 0.0), rng.uniform(-2.5, 2.5)])
            at_door = start[1] + (start[0] - door) / (start[0] - goal[0]) * (goal[1] - start[1])
            if abs(at_door) <= room:
                return start, goal
        raise PlacementError(f"settings.width: no pedestrian's line through the door of "
                             f"{s.width:g} m in {PLACEMENT_ATTEMPTS} draws; expected a wider door")

    for _ in range(s.humans):
        scene.place(draw)


def _crossing_point(scene: _Scene) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """A point on the robot's path between 1.5 m from the start and 1 m from the goal:
    (the point, the path's direction, its left normal, the robot's time to get there
    at the reference's speed [s])."""
    leg = scene.goal - scene.start
    length = float(np.hypot(*leg))
    along = leg / length
    x = scene.rng.uniform(1.5, length - 1.0)
    return (scene.start + x * along, along, np.array([-along[1], along[0]]),
            x / scene.settings.robot_speed)


def _slow_crossers(scene: _Scene) -> None:
    s, rng = scene.settings, scene.rng

    def draw():
        point, along, normal, when = _crossing_point(scene)
        side = rng.choice([-1.0, 1.0])
        slant = rng.choice([0.0, rng.uniform(-1.0, 1.0)])  # square, or up to 45 degrees
        direction = -side * normal + slant * along
        direction /= np.hypot(*direction)
        speed = float(rng.uniform(*s.speed))
        reach = min(max(speed * when * rng.uniform(0.7, 1.3), 0.8), s.size)
        start = point - direction * reach
        return start, point + direction * reach

    for _ in range(s.humans):
        scene.place(draw)


def _step_out(scene: _Scene) -> None:
    s, rng = scene.settings, scene.rng
    waits = []

    def draw():
        point, along, normal, when = _crossing_point(scene)
        side = rng.choice([-1.0, 1.0])
        start = point + side * rng.uniform(0.9, 1.5) * normal
        # they start as the robot is 0-3 m short of them: up to drawing level
        waits.append(max(0.0, when - rng.uniform(0.0, 3.0) / s.robot_speed))
        return start, point - side * s.size * normal

    for _ in range(s.humans):
        scene.place(draw, goals_apart=False)
        wait = round(waits[-1], 6)
        waits.clear()
        h = scene.humans[-1]
        h.pop("stop_at", None)  # they walk on across and away, never standing at the goal
        if wait > 0:  # stands, then walks
            h["stop_at"], h["stop_for"], h["_wait"] = 0.0, wait, True


@dataclass(frozen=True)
class Family:
    """A family's robot start and goal, and how it places its pedestrians."""

    start: Callable[[FamilySettings], tuple[float, float]]
    goal: Callable[[FamilySettings], tuple[float, float]]
    place: Callable[[_Scene], None]


FAMILIES: dict[str, Family] = {
    "circle_crossing": Family(lambda s: (0.0, -s.size), lambda s: (0.0, s.size),
                              _circle_crossing),
    "square_crossing": Family(lambda s: (0.0, -s.size), lambda s: (0.0, s.size),
                              _square_crossing),
    "corridor": Family(lambda s: (0.0, 0.0), lambda s: (2.0 * s.size, 0.0), _corridor),
    "head_on": Family(lambda s: (0.0, 0.0), lambda s: (2.0 * s.size, 0.0), _head_on),
    "overtaking": Family(lambda s: (0.0, 0.0), lambda s: (3.0 * s.size, 0.0), _overtaking),
    "standing": Family(lambda s: (0.0, 0.0), lambda s: (2.0 * s.size, 0.0), _standing),
    "doorway": Family(lambda s: (0.0, 0.0), lambda s: (2.0 * s.size, 0.0), _doorway),
    "slow_crossers": Family(lambda s: (0.0, 0.0), lambda s: (3.0 * s.size, 0.0),
                            _slow_crossers),
    "step_out": Family(lambda s: (0.0, 0.0), lambda s: (3.0 * s.size, 0.0), _step_out),
}


def generate(family: str, settings: FamilySettings, seed: int) -> dict:
    """The scenario document of one episode (plain data, as a scenario file holds)."""
    if family not in FAMILIES:
        raise UserError(f"family: unknown family {family!r}; expected one of "
                        f"{', '.join(FAMILIES)}")
    spec = FAMILIES[family]
    start = np.array(settings.robot_start or spec.start(settings), dtype=float)
    goal = np.array(settings.robot_goal or spec.goal(settings), dtype=float)
    scene = _Scene(settings, np.random.default_rng(seed), start, goal, [], [])
    spec.place(scene)
    heading = math.atan2(*(goal - start)[::-1])
    if settings.model == "constant_velocity":
        humans = [{k: v for k, v in h.items() if not k.startswith("_")} for h in scene.humans]
    else:  # the model walks them to their goals (after their wait, if they have one)
        humans = [{"position": h["position"], "radius": h["radius"], "goal": _pair(h["_goal"]),
                   "preferred_speed": round(float(np.hypot(*h["velocity"])), 6),
                   **({"stop_at": h["stop_at"], "stop_for": h["stop_for"]} if "_wait" in h
                      else {})}
                  for h in scene.humans]
    return {
        "name": f"{family}-{seed}",
        "description": f"Generated: family {family}, seed {seed} (mpc_casadi/campaign/"
                       "families.py).",
        "duration": settings.time_limit,
        "robot": {"start": [*_pair(start), round(heading, 9)]},
        "reference": {"waypoints": [_pair(start), _pair(goal)],
                      "speed": settings.robot_speed},
        "obstacles": humans,
        "map": {"segments": scene.walls},
        "pedestrians": {"model": settings.model, "robot_visible": settings.robot_visible},
    }
