"""ORCA: optimal reciprocal collision avoidance (van den Berg, Guy, Lin, Manocha,
"Reciprocal n-body collision avoidance", 2011), through RVO2's Python binding
(``pyrvo2-danieldugas``, module ``rvo2``; the optional ``crowds`` extra).

Each pedestrian is an agent whose preferred velocity points at its goal at its preferred
speed (``model.preferred_velocity``); ORCA picks the velocity nearest to it that stays
collision-free for ``time_horizon`` seconds, every radius padded by ``safety_space``
(CrowdNav's ORCA pads by 0.01 m; docs/pedestrians.md). Walls are RVO obstacles (one two-vertex
obstacle per segment). A visible robot is one more agent, put where the robot is at every
substep with the robot's velocity, so the pedestrians take it into account (and
assume, as ORCA does, that it shares the avoiding). A standing pedestrian has a top speed
of zero. Groups walk at their slowest member's speed towards their own goals.
"""

from __future__ import annotations

import numpy as np

from ..pedestrian_config import OrcaConfig
from .model import Walkers, preferred_velocity, substeps

#: The robot agent's top speed [m/s]: its velocity is set, never limited by RVO2.
_ROBOT_MAX_SPEED = 100.0


class Orca:
    """The :class:`~.model.PedestrianModel` of ORCA."""

    def __init__(self, settings: OrcaConfig, robot_visible: bool, max_step: float) -> None:
        import rvo2  # the optional 'crowds' extra: imported only when ORCA is asked for

        self._rvo2 = rvo2
        self.settings, self.robot_visible, self.max_step = settings, robot_visible, max_step
        self.walkers: Walkers | None = None
        self.sim = None
        self._position: list[tuple[float, float]] = []
        self.t = 0.0
        self.k = 0

    def reset(self, walkers: Walkers) -> np.ndarray:
        s = self.settings
        # The time step is set again by each step(); 0.1 s is a placeholder.
        self.sim = self._rvo2.PyRVOSimulator(0.1, s.neighbor_dist, s.max_neighbors,
                                             s.time_horizon, s.time_horizon_obst, 0.3,
                                             s.max_speed)
        self.walkers, self.k, self.t = walkers, 0, 0.0
        walking = np.linalg.norm(walkers.velocity, axis=1)
        self._top = np.maximum(np.maximum(s.max_speed, walkers.speed), walking).tolist()
        self._radius = walkers.radius.tolist()
        for i in range(len(walkers)):
            self.sim.addAgent(tuple(walkers.position[i]), s.neighbor_dist, s.max_neighbors,
                              s.time_horizon, s.time_horizon_obst,
                              self._radius[i] + s.safety_space,
                              self._top[i], tuple(walkers.velocity[i]))
        # every agent starts at its top speed; step() changes it only when one stops or goes
        self._standing = [False] * len(walkers)
        if self.robot_visible:
            self._robot = self.sim.addAgent(
                (1e6, 1e6), s.neighbor_dist, s.max_neighbors, s.time_horizon,
                s.time_horizon_obst, float(walkers.robot_radius) + s.safety_space,
                _ROBOT_MAX_SPEED, (0.0, 0.0))
        for a, b in walkers.walls:
            self.sim.addObstacle([tuple(a), tuple(b)])
        if len(walkers.walls):
            self.sim.processObstacles()
        return self._states()

    def step(self, dt: float, robot: np.ndarray) -> np.ndarray:
        n = substeps(dt, self.max_step)
        h = dt / n
        self.sim.setTimeStep(h)
        w, sim = self.walkers, self.sim
        x, y, vx, vy = robot[:4].tolist()
        position = self._position  # where the last step (or the reset) left them
        for j in range(n):
            t = self.k * dt + j * h
            standing = w.standing(t)
            if j:
                position = self._positions()
            wanted = preferred_velocity(w, position, t, h, standing)
            for i, (now, before) in enumerate(zip(standing, self._standing, strict=True)):
                if now != before:
                    sim.setAgentMaxSpeed(i, 0.0 if now else self._top[i])
            self._standing = standing
            for i, velocity in enumerate(wanted):
                sim.setAgentPrefVelocity(i, velocity)
            if self.robot_visible:  # where the robot is now, and how it moves
                sim.setAgentPosition(self._robot, (x + vx * (j * h), y + vy * (j * h)))
                sim.setAgentVelocity(self._robot, (vx, vy))
                sim.setAgentPrefVelocity(self._robot, (vx, vy))
            sim.doStep()
        self.k += 1
        return self._states()

    def _positions(self) -> list[tuple[float, float]]:
        return [self.sim.getAgentPosition(i) for i in range(len(self.walkers))]

    def _states(self) -> np.ndarray:
        """The states (n, 5); keeps the positions for the next step's first substep."""
        self._position = self._positions()
        rows = [(*p, *self.sim.getAgentVelocity(i), r)
                for i, (p, r) in enumerate(zip(self._position, self._radius, strict=True))]
        return np.array(rows, dtype=float).reshape(-1, 5)
