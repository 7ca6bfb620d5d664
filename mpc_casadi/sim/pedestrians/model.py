"""The interface of a pedestrian model, and what every model is given.

A model is reset with a :class:`Walkers` (every pedestrian's initial state, goal, speed,
schedule and group, plus the walls) and then stepped once per controller period; both
return the states ``(n, 5) [x, y, vx, vy, r]`` the simulator logs and senses
(``sim/loop.py``).
"""

from __future__ import annotations

import math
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

    def standing(self, t: float) -> list[bool]:
        """Who stands at time t: stopped by the schedule, or with nowhere to go (one bool
        per pedestrian)."""
        return [idle or stop <= t < restart for stop, restart, idle in self._schedule]

    @cached_property
    def _schedule(self) -> list[tuple[float, float, bool]]:
        """(stop_at, restart, idle) per pedestrian (idle: no goal and no velocity), in
        Python floats: asked every substep, where NumPy's call overhead on a handful of
        rows would be most of the cost."""
        idle = np.isnan(self.goal[:, 0]) & ~np.any(self.velocity, axis=1)
        return list(zip(self.stop_at.tolist(), (self.stop_at + self.stop_for).tolist(),
                        idle.tolist(), strict=True))

    @cached_property
    def group_speed(self) -> np.ndarray:
        """(n,) preferred speeds, a group's members all at its slowest member's: a group
        keeps together."""
        speed = self.speed.copy()
        for members in self.groups():
            speed[members] = speed[members].min()
        return speed

    @cached_property
    def _aims(self) -> list[tuple[float, float, float, float, float]]:
        """(goal x, goal y, group speed, vx, vy) per pedestrian, Python floats, for
        :func:`preferred_velocity`."""
        return list(zip(*self.goal.T.tolist(), self.group_speed.tolist(),
                        *self.velocity.T.tolist(), strict=True))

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
    return max(1, math.ceil(dt / max_step - 1e-9))


def preferred_velocity(walkers: Walkers, position: list[tuple[float, float]], t: float,
                       dt: float, standing: list[bool] | None = None
                       ) -> list[tuple[float, float]]:
    """Where each wants to walk now (vx, vy), each at ``position`` (x, y): towards its goal
    at its speed (no farther than the goal within ``dt``; a group at its slowest member's
    speed), else its ``velocity``; zero while standing (``standing``:
    ``walkers.standing(t)``, if the caller has it already). In Python floats, the same
    arithmetic as on arrays (a handful of pedestrians, twice a step)."""
    standing = walkers.standing(t) if standing is None else standing
    out = []
    for (x, y), (gx, gy, speed, vx, vy), stands in zip(position, walkers._aims, standing,
                                                        strict=True):
        dx, dy = gx - x, gy - y
        dist = math.sqrt(dx * dx + dy * dy)  # as np.linalg.norm(axis=1) sums and roots
        if stands or dist <= 1e-9:  # standing, or at the goal
            out.append((0.0, 0.0))
        elif math.isnan(dist):  # no goal
            out.append((vx, vy))
        else:
            scale = min(speed, dist / dt) / dist
            out.append((dx * scale, dy * scale))
    return out
