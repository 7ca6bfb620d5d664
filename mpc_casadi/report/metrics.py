"""Per-episode metrics of the social-navigation literature (docs/metrics.md).

Computed from the run's log (``log.npz``) and its scenario only, so anyone can recompute
them; ``summary.json`` (:mod:`.summary`) is left as other tools read it. Conventions:

* an episode is the logged steps with t <= ``time_limit`` (default: the scenario's
  duration); shares are fractions of those steps;
* the robot is the circle of ``robot.radius`` about the axle centre (``pose``), each
  pedestrian the circle of its logged radius (``obstacles[..., 4]``);
* ``gap``: centre distance minus both radii [m], negative when the circles overlap.
"""

from __future__ import annotations

import numpy as np

from ..control.controller import Outcome
from ..sim.loop import RunResult
from ..sim.reference import TimedPath

#: Hall's proxemic zones as HuNavSim measures them, on the surface gap [m].
INTIMATE_ZONE = 0.45
PERSONAL_ZONE = 1.2
#: Axle speed below which the robot counts as not moving [m/s] (1 cm/s: the plant's
#: integration of a braked robot leaves speeds far below this; a creep is above it).
STILL_SPEED = 0.01
#: Speed along the direction to a person above which the robot "moves towards" them
#: [m/s]: 5 cm/s, a tenth of walking pace, above the drift of a braking robot.
TOWARDS_SPEED = 0.05
#: Slack on t <= time_limit for float times k * tau [s].
_TIME_EPS = 1e-9


def _none_if_empty(x: np.ndarray, f) -> float | None:
    return float(f(x)) if x.size else None


def goal_time(result: RunResult) -> float | None:
    """Time P first met the run's end condition [s], from the log, as sim/reference.py checks
    it: ``goals``: every goal passed (``goal_index``); ``track``: the timed reference is
    over and P is within ``goal_tolerance`` of its last waypoint. None: never."""
    sc, log = result.scenario, result.log
    if result.steps == 0:
        return None
    ref = sc.reference
    goals = np.asarray(ref.waypoints, dtype=float).reshape(-1, 2)
    if ref.mode == "goals":
        done = log["goal_index"] >= len(goals)
    else:
        duration = TimedPath.from_points(ref.waypoints, ref.speed).duration
        done = (log["t"] >= duration) & (
            np.linalg.norm(log["p"] - goals[-1], axis=1) <= ref.goal_tolerance)
    hits = np.flatnonzero(done)
    return float(log["t"][hits[0]]) if hits.size else None


def gaps(result: RunResult, steps: int | None = None) -> np.ndarray:
    """Surface gaps robot-pedestrian (steps, n_pedestrians) [m]: centre distance minus
    robot radius minus the pedestrian's logged radius."""
    log = result.log
    k = result.steps if steps is None else steps
    obs = log["obstacles"][:k] if result.steps else np.zeros((0, 0, 5))
    if obs.ndim != 3 or obs.shape[1] == 0:
        return np.zeros((k, 0))
    centre = np.linalg.norm(log["pose"][:k, None, :2] - obs[:, :, :2], axis=2)
    return centre - result.scenario.robot.radius - obs[:, :, 4]


def _reference_length(result: RunResult) -> float:
    """Straight-line length from P's start through the goals in order [m]: the last
    waypoint (``track``: the others are the planner's corners), every waypoint
    (``goals``)."""
    ref = result.scenario.reference
    goals = np.asarray(ref.waypoints, dtype=float).reshape(-1, 2)
    if ref.mode != "goals":
        goals = goals[-1:]
    pts = np.vstack([result.log["p"][:1], goals])
    return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))


def _derivatives(x: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """Backward differences of a (steps, d) signal: acceleration and jerk, the robot at
    rest before the first step (x(-1) = x(-2) = 0), as summary.json assumes."""
    rest = np.zeros((2, x.shape[1]))
    acc = np.diff(np.vstack([rest, x]), axis=0) / tau  # a(-1), a(0), ...
    jerk = np.diff(acc, axis=0) / tau
    return acc[1:], jerk


def _first_contact(result: RunResult, gap: np.ndarray, tau: float) -> dict:
    """The first step with a gap < 0: its time, the pedestrian (the deepest overlap if
    several), and whether the robot moved towards them over the step that ended there."""
    none = {"collision_time": None, "collision_pedestrian": None,
            "collision_robot_speed_towards": None, "collision_robot_moving_towards": None}
    hit = np.flatnonzero((gap < 0).any(axis=1)) if gap.size else np.zeros(0, dtype=int)
    if not hit.size:
        return none
    k = int(hit[0])
    j = int(np.argmin(gap[k]))
    log = result.log
    centre = log["pose"][k, :2]
    # The motion that brought the robot there: pose k-1 -> k (at rest before the start).
    velocity = (centre - log["pose"][k - 1, :2]) / tau if k > 0 else np.zeros(2)
    towards = log["obstacles"][k, j, :2] - centre
    norm = float(np.linalg.norm(towards))
    speed = float(velocity @ towards / norm) if norm > 0 else 0.0
    return {"collision_time": float(log["t"][k]), "collision_pedestrian": j,
            "collision_robot_speed_towards": speed,
            "collision_robot_moving_towards": bool(speed > TOWARDS_SPEED)}


def episode_metrics(result: RunResult, time_limit: float | None = None) -> dict:
    """The metrics of one episode (docs/metrics.md defines each and gives its source).

    Distances in m, times in s, speeds in m/s, accelerations in m/s^2, jerks in m/s^3,
    shares in [0, 1]; a value that does not exist for the episode (no pedestrian, no
    success, no contact) is None."""
    sc, log = result.scenario, result.log
    tau = sc.controller.tau
    limit = sc.duration if time_limit is None else float(time_limit)
    k = int(np.sum(log["t"] <= limit + _TIME_EPS)) if result.steps else 0

    gap = gaps(result, k)
    collision = bool(gap.size and (gap < 0).any())
    reached = goal_time(result)
    success = reached is not None and reached <= limit + _TIME_EPS and not collision
    closest = gap.min(axis=1) if gap.shape[1] else np.zeros(0)

    p = log["p"][:k] if k else np.zeros((0, 2))
    path = float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))) if k > 1 else 0.0
    straight = _reference_length(result) if k else 0.0

    u = log["u"][:k] if k else np.zeros((0, 2))
    acc_p, jerk_p = _derivatives(u, tau)
    rob = sc.robot
    wheels = log["wheels"][:k] if k else np.zeros((0, 2))
    v = rob.wheel_radius * (wheels[:, 0] + wheels[:, 1]) / 2.0  # the axle's speed
    acc_v, jerk_v = _derivatives(v[:, None], tau)
    outcome = log["outcome"][:k] if k else np.zeros(0, dtype=int)

    def count(code: Outcome) -> int:
        return int(np.sum(outcome == code))

    def share(mask: np.ndarray) -> float | None:
        return float(np.mean(mask)) if mask.size else None

    return {
        "steps": k,
        "time_limit": limit,
        "success": bool(success),
        "collision": collision,
        "timeout": not success and not collision,
        "time_to_goal": reached if success else None,
        "path_length": path,
        "path_length_ratio": path / straight if success and straight > 0 else None,
        "min_distance": _none_if_empty(closest, np.min),
        "intimate_share": share(closest < INTIMATE_ZONE) if closest.size else None,
        "personal_share": share(closest < PERSONAL_ZONE) if closest.size else None,
        "max_acceleration_p": _none_if_empty(np.linalg.norm(acc_p, axis=1), np.max),
        "max_jerk_p": _none_if_empty(np.linalg.norm(jerk_p, axis=1), np.max),
        "max_acceleration_axle": _none_if_empty(np.abs(acc_v), np.max),
        "max_jerk_axle": _none_if_empty(np.abs(jerk_v), np.max),
        "still_share": share(np.abs(v) < STILL_SPEED),
        "fallbacks": count(Outcome.FALLBACK),
        "brakes": count(Outcome.BRAKE),
        "recoveries": count(Outcome.RECOVERY),
        "blind_steps": count(Outcome.BLIND),
        **_first_contact(result, gap, tau),
    }

