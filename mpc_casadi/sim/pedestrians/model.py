"""The interface of a pedestrian model, and what every model is given.

A model is reset with a :class:`Walkers` (every pedestrian's initial state, goal, speed,
schedule and group, plus the walls) and then stepped once per controller period; both
return the states ``(n, 5) [x, y, vx, vy, r]`` the simulator logs and senses
(``sim/loop.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import numpy as np

#: A preferred speed when neither ``preferred_speed`` nor ``velocity`` gives one [m/s]:
#: CrowdNav's v_pref.
DEFAULT_SPEED = 1.0


@dataclass(frozen=True)
class Walkers:
    """What a model is reset with; arrays have one row per pedestrian."""

    position: np.ndarray
    """(n, 2) initial centres [m]."""
    velocity: np.ndarray
    """(n, 2) initial velocities [m/s]; without a goal, the preferred velocity."""
    radius: np.ndarray
    """(n,) radii [m]."""
    goal: np.ndarray
    """(n, 2) goals [m]; NaN rows: none (walk ``velocity``)."""
    speed: np.ndarray
    """(n,) preferred speeds towards the goal [m/s]."""
    stop_at: np.ndarray
    """(n,) when each stops [s]; inf: never."""
    stop_for: np.ndarray
    """(n,) how long it stands then [s]; inf: for good."""
    group: np.ndarray
    """(n,) group numbers; -1: alone."""
    walls: np.ndarray
    """(m, 2, 2) wall segments [m]."""
    robot_radius: float
    """Radius of the robot [m], for models that see it."""

    def __len__(self) -> int:
        return len(self.radius)

    def subset(self, index: np.ndarray) -> Walkers:
        """The pedestrians ``index`` (with every wall)."""
        return Walkers(self.position[index], self.velocity[index], self.radius[index],
                       self.goal[index], self.speed[index], self.stop_at[index],
                       self.stop_for[index], self.group[index], self.walls, self.robot_radius)

    def standing(self, t: float) -> np.ndarray:
        """(n,) who stands at time t: stopped by the schedule, or with nowhere to go."""
        stopped = (self.stop_at <= t) & (t < self.stop_at + self.stop_for)
        return stopped | self._idle

    @cached_property  # asked every substep; the walkers do not change
    def _idle(self) -> np.ndarray:
        """(n,) who has nowhere to go: no goal and no velocity."""
        return np.isnan(self.goal[:, 0]) & ~np.any(self.velocity, axis=1)

    @cached_property
    def group_speed(self) -> np.ndarray:
        """(n,) preferred speeds, a group's members all at its slowest member's: a group
        keeps together."""
        speed = self.speed.copy()
        for members in self.groups():
            speed[members] = speed[members].min()
        return speed

    def groups(self) -> list[list[int]]:
        """Indices of each group of two or more, in group-number order."""
        members = [np.flatnonzero(self.group == g).tolist() for g in np.unique(self.group)
                   if g >= 0]
        return [m for m in members if len(m) > 1]


class PedestrianModel(Protocol):
    """One pedestrian model: reset once, then stepped once per controller period."""

    def reset(self, walkers: Walkers) -> np.ndarray:
        """Start over with ``walkers``; their states at t = 0, (n, 5)."""
        ...

    def step(self, dt: float, robot: np.ndarray) -> np.ndarray:
        """Move on by ``dt`` seconds while the robot ``[x, y, vx, vy, r]`` (its state at
        the start of the step, its velocity over it) moves; the new states, (n, 5)."""
        ...


def substeps(dt: float, max_step: float) -> int:
    """Equal substeps of ``dt`` no longer than ``max_step`` (a float's slack allowed)."""
    return max(1, int(np.ceil(dt / max_step - 1e-9)))


def preferred_velocity(walkers: Walkers, position: np.ndarray, t: float,
                       dt: float, standing: np.ndarray | None = None) -> np.ndarray:
    """(n, 2) where each wants to walk now: towards its goal at its speed (no farther
    than the goal within ``dt``; a group at its slowest member's speed), else its
    ``velocity``; zero while standing (``standing``: ``walkers.standing(t)``, if the caller
    has it already)."""
    speed = walkers.group_speed
    to_goal = walkers.goal - position
    dist = np.linalg.norm(to_goal, axis=1)
    has_goal = ~np.isnan(dist)
    out = walkers.velocity.astype(float).copy()
    moving = has_goal & (dist > 1e-9)
    scale = np.minimum(speed[moving], dist[moving] / dt) / dist[moving]
    out[has_goal] = 0.0
    out[moving] = to_goal[moving] * scale[:, None]
    out[walkers.standing(t) if standing is None else standing] = 0.0
    return out
