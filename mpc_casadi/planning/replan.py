"""When to replan, and round what: people who stand, a plan that is blocked, a stall.

The global layer over the MPC (docs/planning.md, "Replanning"). Its map is the walls
plus the people who have stood still for ``still_time`` (:class:`StillPeople`); people
who move are left to the MPC's constraints and the anchor points. A new plan is asked for

* when the plan ahead (``lookahead``) passes closer to a standing person than half the
  planner's ``inflation`` beyond contact, or within the robot's radius of a wall
  (blocked), or
* when the stall detector says the robot is stuck,

and never within ``interval`` of the last attempt. The hysteresis is in both: a plan is
made with the whole inflation, so the people it goes round do not block it again, and
it is replaced only when it is blocked or stalls itself, never because an older plan has
come free again.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from enum import Enum

import numpy as np

from ..base.geometry import point_segment_distance
from .grid import GridParams, plan


@dataclass(frozen=True)
class ReplanParams:
    """The replanning policy (lengths in m, speeds in m/s, times in s)."""

    grid: GridParams
    still_speed: float = 0.1
    """A person slower than this stands [m/s]."""
    still_time: float = 1.0
    """How long a person must stand to be planned round [s]."""
    lookahead: float = 5.0
    """How far ahead along the plan a blockage is looked for [m]."""
    interval: float = 2.0
    """Least time between two attempts at a plan [s]."""
    on_stuck: bool = True
    """Replan when the stall detector says stuck, blocked or not."""
    match_distance: float = 0.3
    """A person seen within this of where one stood the step before is the same [m]."""


class Trigger(Enum):
    """Why a plan was asked for."""

    BLOCKED = "blocked"
    STUCK = "stuck"


class StillPeople:
    """Who has stood still, and since when: matched step to step by position, so it
    needs no track identities (a laser's tracks or ground truth alike)."""

    def __init__(self, params: ReplanParams) -> None:
        self.params = params
        self.since = np.empty(0)
        self.where = np.empty((0, 2))

    def update(self, t: float, obstacles: np.ndarray) -> np.ndarray:
        """The people (m, 3) [x, y, radius] who have stood for ``still_time`` at time t,
        from what is seen now, (n, 5) [x, y, vx, vy, radius]."""
        obs = np.asarray(obstacles, dtype=float).reshape(-1, 5)
        obs = obs[np.isfinite(obs).all(axis=1)]
        still = obs[np.hypot(obs[:, 2], obs[:, 3]) < self.params.still_speed]
        since = np.full(len(still), t)
        if len(still) and len(self.where):
            gap = np.linalg.norm(still[:, None, :2] - self.where[None], axis=2)
            near = gap.argmin(axis=1)
            same = gap[np.arange(len(still)), near] <= self.params.match_distance
            since[same] = self.since[near[same]]
        self.since, self.where = since, still[:, :2].copy()
        stood = t - since >= self.params.still_time - 1e-9
        return still[stood][:, [0, 1, 4]]


def blocked(ahead: np.ndarray, people: np.ndarray, segments: np.ndarray,
            params: ReplanParams) -> bool:
    """Whether the plan's points ``ahead`` (K, 2), the first where the robot is, pass
    closer to a standing person (m, 3) than half the inflation beyond contact, or within
    the robot's radius of a wall. A plan that leads away from someone the robot already
    stands close to is not blocked by them: only coming closer counts."""
    g = params.grid
    if len(people):
        d = np.linalg.norm(ahead[:, None, :] - people[None, :, :2], axis=2)
        limit = np.minimum(people[:, 2] + g.robot_radius + 0.5 * g.inflation, d[0] - 0.05)
        if (d[1:] < limit[None, :]).any():
            return True
    segs = np.asarray(segments, dtype=float).reshape(-1, 2, 2)
    if len(segs):
        d = point_segment_distance(ahead[:, None, :], segs[None, :, 0], segs[None, :, 1])
        return bool((d < g.robot_radius).any())
    return False


@dataclass
class Attempt:
    """One call of the planner, for the log and the benchmark."""

    t: float
    trigger: Trigger
    path: np.ndarray | None
    """The new plan (K, 2) [m], or None when there was none."""
    seconds: float
    """Wall-clock time of the planner [s]."""


class Replanner:
    """The replanning state of one robot: who stands, when it last tried."""

    def __init__(self, params: ReplanParams, goal: np.ndarray) -> None:
        self.params = params
        self.goal = np.asarray(goal, dtype=float)
        self.people = StillPeople(params)
        self.last = -math.inf
        self.attempts: list[Attempt] = []
        self.standing = np.empty((0, 3))
        """The people (m, 3) [x, y, radius] [m] standing for ``still_time`` at the last
        step."""

    def step(self, t: float, here: np.ndarray, ahead: np.ndarray, seen: np.ndarray,
             segments: np.ndarray, stuck: bool) -> Attempt | None:
        """At time t [s], with the plan's point for the robot at ``here`` (2,) and its
        points ahead (K, 2), the obstacles ``seen`` (n, 5) and the walls (K, 2, 2): the
        attempt at a new plan from ``here`` when one is due, else None."""
        standing = self.standing = self.people.update(t, seen)
        if t - self.last < self.params.interval - 1e-9:
            return None
        if blocked(ahead, standing, segments, self.params):
            trigger = Trigger.BLOCKED
        elif stuck and self.params.on_stuck:
            trigger = Trigger.STUCK
        else:
            return None
        self.last = t
        start = time.perf_counter()
        path = plan(here, self.goal, segments, standing, self.params.grid)
        attempt = Attempt(t, trigger, path, time.perf_counter() - start)
        self.attempts.append(attempt)
        return attempt
