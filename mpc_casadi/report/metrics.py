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

import enum

import numpy as np

from ..control.controller import Outcome
from ..perception.social import INTIMATE_ZONE, PERSONAL_ZONE
from ..sim.loop import RunResult
from ..sim.reference import TimedPath

#: Axle speed below which the robot counts as not moving [m/s] (1 cm/s: the plant's
#: integration of a braked robot leaves speeds far below this; a creep is above it).
STILL_SPEED = 0.01
#: Speed along the direction to a person above which the robot "moves towards" them
#: [m/s]: 5 cm/s, a tenth of walking pace, above the drift of a braking robot.
TOWARDS_SPEED = 0.05
#: How long a person must have been tracked before a contact the robot drove into is the
#: robot's fault [s]: 1 s, five controller periods, over which the tracker's velocity has
#: settled and the MPC has planned round them several times.
FAULT_TRACKED = 1.0
#: Slack on t <= time_limit for float times k * tau [s].
_TIME_EPS = 1e-9


class ContactMotion(enum.StrEnum):
    """What the robot was doing at the first step of a contact, along the line of
    centres to the person (docs/metrics.md, "Contacts")."""

    TOWARDS = "towards"
    """Moving towards them faster than ``TOWARDS_SPEED``."""
    AWAY = "away"
    """Moving away from them faster than ``TOWARDS_SPEED``."""
    SIDEWAYS = "sideways"
    """Moving faster than ``TOWARDS_SPEED``, but not along the line of centres."""
    STOPPED = "stopped"
    """Slower than ``TOWARDS_SPEED``."""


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
    gap = centre - result.scenario.robot.radius - obs[:, :, 4]
    return np.where(np.isnan(gap), np.inf, gap)  # absent (a recording's NaN row): far


def _tracked(result: RunResult, steps: int, people: int) -> np.ndarray:
    """(steps, people) whether the controller was given each person (the log's
    ``tracked``; older logs: ``visible``; neither: never)."""
    log = result.log
    for key in ("tracked", "visible"):
        if key in log and np.shape(log[key])[:1] == (result.steps,) and np.ndim(log[key]) == 2:
            return np.asarray(log[key][:steps], dtype=bool).reshape(steps, people)
    return np.zeros((steps, people), dtype=bool)


def contacts(result: RunResult, gap: np.ndarray | None = None) -> list[dict]:
    """Every contact of the run (``gap``: :func:`gaps`), in time order: a run of steps in
    which one person's gap is negative. At its first step k: ``t`` [s], ``pedestrian``
    (the crowd's index), ``speed_towards`` [m/s] (the robot's velocity over the step that
    ended there, w = (c_k - c_{k-1}) / tau, along the line of centres), ``speed`` |w|
    [m/s], ``motion`` (:class:`ContactMotion`), ``tracked_for`` [s] (how long the person
    had been given to the controller without a break, up to step k), ``at_fault``
    (moving towards a person tracked for ``FAULT_TRACKED`` or more) and ``outcome`` (the
    controller's at step k, ``Outcome``'s name: ``RECOVERY`` when the recovery problem
    chose the motion)."""
    gap = gaps(result) if gap is None else gap
    if not gap.size:
        return []
    tau = result.scenario.controller.tau
    inside = gap < 0
    starts = inside & ~np.vstack([np.zeros((1, gap.shape[1]), dtype=bool), inside[:-1]])
    tracked = _tracked(result, len(gap), gap.shape[1])
    log = result.log
    outcome = log.get("outcome", np.zeros(len(gap), dtype=int))
    out = []
    for k, j in sorted(zip(*np.nonzero(starts), strict=True),
                       key=lambda kj: (kj[0], gap[kj])):  # in time, the deepest first
        k, j = int(k), int(j)
        centre = log["pose"][k, :2]
        # The motion that brought the robot there: pose k-1 -> k (at rest before the start).
        w = (centre - log["pose"][k - 1, :2]) / tau if k > 0 else np.zeros(2)
        line = log["obstacles"][k, j, :2] - centre
        norm = float(np.linalg.norm(line))
        towards = float(w @ line / norm) if norm > 0 else 0.0
        speed = float(np.linalg.norm(w))
        motion = (ContactMotion.TOWARDS if towards > TOWARDS_SPEED else
                  ContactMotion.AWAY if towards < -TOWARDS_SPEED else
                  ContactMotion.SIDEWAYS if speed > TOWARDS_SPEED else ContactMotion.STOPPED)
        run = tracked[: k + 1, j][::-1]  # steps k, k-1, ...: the unbroken run ending at k
        held = int(np.argmin(run)) if not run.all() else len(run)
        tracked_for = held * tau
        out.append({"t": float(log["t"][k]), "pedestrian": j, "speed_towards": towards,
                    "speed": speed, "motion": str(motion), "tracked_for": tracked_for,
                    "at_fault": bool(motion is ContactMotion.TOWARDS
                                     and tracked_for >= FAULT_TRACKED - _TIME_EPS),
                    "outcome": Outcome(int(outcome[k])).name})
    return out


def contact_counts(found: list[dict]) -> dict:
    """How many contacts of each kind (``contacts``), and whether one was at fault."""
    out = {"contacts": len(found),
           "contacts_at_fault": sum(c["at_fault"] for c in found)}
    out |= {f"contacts_{m}": sum(c["motion"] == m for c in found) for m in ContactMotion}
    out["contacts_at_fault_recovering"] = sum(
        c["at_fault"] and c["outcome"] == Outcome.RECOVERY.name for c in found)
    out["collision_at_fault"] = out["contacts_at_fault"] > 0
    return out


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


def _rms(x: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(x**2))) if x.size else None


def jerk_metrics(u: np.ndarray, wheels: np.ndarray, headings: np.ndarray, tau: float,
                 wheel_radius: float) -> dict:
    """Peak and RMS jerk of P (Euclidean norm) and of the axle's speed [m/s^3], from the
    commanded velocity of P ``u`` (steps, 2), the wheel speeds (steps, 2) and the headings
    the commands were given at (steps,) [rad] (docs/metrics.md, "Smoothness and motion");
    also the largest component of P's jerk along or across the heading, ``max_jerk``, the
    quantity ``controller.jerk_limit`` bounds."""
    _, jerk_p = _derivatives(u, tau)
    c, s = np.cos(headings), np.sin(headings)
    along, across = c * jerk_p[:, 0] + s * jerk_p[:, 1], c * jerk_p[:, 1] - s * jerk_p[:, 0]
    v = wheel_radius * (wheels[:, 0] + wheels[:, 1]) / 2.0
    _, jerk_v = _derivatives(v[:, None], tau)
    norm = np.linalg.norm(jerk_p, axis=1)
    return {"max_jerk": _none_if_empty(np.maximum(np.abs(along), np.abs(across)), np.max),
            "max_jerk_p": _none_if_empty(norm, np.max), "rms_jerk_p": _rms(norm),
            "max_jerk_axle": _none_if_empty(np.abs(jerk_v[:, 0]), np.max),
            "rms_jerk_axle": _rms(jerk_v[:, 0])}


def _first_contact(found: list[dict]) -> dict:
    """The first of the contacts ``found`` (:func:`contacts`; the deepest if several begin
    at once): its time, the pedestrian, and the robot's speed towards them."""
    if not found:
        return {"collision_time": None, "collision_pedestrian": None,
                "collision_robot_speed_towards": None, "collision_robot_moving_towards": None}
    c = found[0]
    return {"collision_time": c["t"], "collision_pedestrian": c["pedestrian"],
            "collision_robot_speed_towards": c["speed_towards"],
            "collision_robot_moving_towards": c["motion"] == ContactMotion.TOWARDS}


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
    found = contacts(result, gap)
    collision = bool(found)
    reached = goal_time(result)
    success = reached is not None and reached <= limit + _TIME_EPS and not collision
    closest = gap.min(axis=1) if gap.shape[1] else np.zeros(0)  # inf: nobody there

    p = log["p"][:k] if k else np.zeros((0, 2))
    path = float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))) if k > 1 else 0.0
    straight = _reference_length(result) if k else 0.0

    u = log["u"][:k] if k else np.zeros((0, 2))
    acc_p, _ = _derivatives(u, tau)
    rob = sc.robot
    wheels = log["wheels"][:k] if k else np.zeros((0, 2))
    v = rob.wheel_radius * (wheels[:, 0] + wheels[:, 1]) / 2.0  # the axle's speed
    acc_v, _ = _derivatives(v[:, None], tau)
    headings = log["pose"][:k, 2] if k else np.zeros(0)
    jerk = jerk_metrics(u, wheels, headings, tau, rob.wheel_radius)
    outcome = log["outcome"][:k] if k else np.zeros(0, dtype=int)

    def count(code: Outcome) -> int:
        return int(np.sum(outcome == code))

    stuck = (np.asarray(log["stuck"][:k], dtype=bool) if "stuck" in log and k
             else np.zeros(k, dtype=bool))

    def share(mask: np.ndarray) -> float | None:
        return float(np.mean(mask)) if mask.size else None

    counts = contact_counts(found)
    return {
        "steps": k,
        "time_limit": limit,
        "success": bool(success),
        "collision": collision,
        "timeout": not success and not collision,
        "goal_missed": reached is None or reached > limit + _TIME_EPS,
        "goal_time": reached if reached is not None and reached <= limit + _TIME_EPS else None,
        "stuck": bool(stuck.any()),
        "first_stuck": float(log["t"][np.argmax(stuck)]) if stuck.any() else None,
        "time_stuck": float(stuck.sum() * tau),
        "timeout_stuck": bool(not success and not collision and stuck.any()),
        "time_to_goal": reached if success else None,
        "path_length": path,
        "path_length_ratio": path / straight if success and straight > 0 else None,
        "min_distance": _none_if_empty(closest[np.isfinite(closest)], np.min),
        "intimate_share": share(closest < INTIMATE_ZONE) if closest.size else None,
        "time_intimate": float(np.sum(closest < INTIMATE_ZONE) * tau),
        "personal_share": share(closest < PERSONAL_ZONE) if closest.size else None,
        "max_acceleration_p": _none_if_empty(np.linalg.norm(acc_p, axis=1), np.max),
        "max_jerk_p": jerk["max_jerk_p"],
        "rms_jerk_p": jerk["rms_jerk_p"],
        "max_acceleration_axle": _none_if_empty(np.abs(acc_v), np.max),
        "max_jerk_axle": jerk["max_jerk_axle"],
        "rms_jerk_axle": jerk["rms_jerk_axle"],
        "still_share": share(np.abs(v) < STILL_SPEED),
        "fallbacks": count(Outcome.FALLBACK),
        "brakes": count(Outcome.BRAKE),
        "recoveries": count(Outcome.RECOVERY),
        "blind_steps": count(Outcome.BLIND),
        **_first_contact(found),
        **counts,
        # the mission's reading: a contact counts against the robot only at its fault
        "fault_free_success": bool(reached is not None and reached <= limit + _TIME_EPS
                                   and not counts["collision_at_fault"]),
    }

