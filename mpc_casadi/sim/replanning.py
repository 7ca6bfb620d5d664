"""The reference a run follows, step by step: timed, goals or progress, and replanned.

:class:`Guide` is what ``sim/loop.py`` asks for the MPC's window each step. Without
``reference.replan`` and in ``track`` or ``goals`` mode it is the thesis's
``reference.Follower`` and nothing more. ``progress`` follows the path by progress
(``planning/progress.py``). With ``reference.replan`` the planning layer
(``planning/replan.py``) may replace the path from where the robot is; the stall
detector then watches the new path, and a timed reference is timed from that step
(docs/planning.md).
"""

from __future__ import annotations

import numpy as np

from ..planning.grid import GridParams
from ..planning.progress import ProgressParams, ProgressReference
from ..planning.replan import Attempt, Replanner, ReplanParams
from .adapters import follower
from .config import Scenario
from .reference import Follower, TimedPath
from .stall import Stall, stall_of


def replan_params(scenario: Scenario) -> ReplanParams | None:
    """The planning layer's parameters of ``reference.replan``, else None."""
    r = scenario.reference.replan
    if r is None:
        return None
    grid = GridParams(resolution=r.resolution, robot_radius=scenario.robot.radius,
                      inflation=r.inflation, wall_inflation=r.wall_inflation,
                      cost_distance=r.cost_distance)
    return ReplanParams(grid=grid, still_speed=r.still_speed, still_time=r.still_time,
                        lookahead=r.lookahead, interval=r.interval, on_stuck=r.on_stuck)


def progress_params(scenario: Scenario) -> ProgressParams:
    c, r = scenario.controller, scenario.reference
    return ProgressParams(speed=r.speed, horizon=c.horizon, tau=c.tau,
                          epsilon=scenario.robot.epsilon, tolerance=r.goal_tolerance,
                          decel=0.5 * scenario.robot.a_max)


class Guide:
    """The reference of one run: :meth:`follow` once a step, then :meth:`stalled`."""

    def __init__(self, scenario: Scenario, pose: np.ndarray, p: np.ndarray) -> None:
        self.scenario = scenario
        ref = scenario.reference
        self.timed: Follower | None = None
        self.progress: ProgressReference | None = None
        waypoints = np.asarray(ref.waypoints, dtype=float).reshape(-1, 2)
        if ref.mode == "progress":
            self.progress = ProgressReference(progress_params(scenario), waypoints, p)
        else:
            self.timed = follower(scenario)
        self.k0 = 0
        """The step the timed path starts at."""
        self.stall: Stall = stall_of(scenario)
        params = replan_params(scenario)
        self.replanner = None if params is None else Replanner(params, waypoints[-1])
        # the replanner's view of the timed path: how far along it P has come
        self._along = (None if self.replanner is None or self.timed is None else
                       ProgressReference(progress_params(scenario), waypoints, p))

    @property
    def path(self) -> TimedPath | None:
        """The timed path now (None in ``progress`` mode)."""
        return None if self.timed is None else self.timed.path

    @property
    def goals_mode(self) -> bool:
        return self.timed is not None and self.timed.goals_mode

    @property
    def attempts(self) -> list[Attempt]:
        return [] if self.replanner is None else self.replanner.attempts

    def follow(self, k: int, pose: np.ndarray, p: np.ndarray, seen: np.ndarray,
               segments: np.ndarray, goal_index: int, stuck: bool
               ) -> tuple[np.ndarray, int, bool, TimedPath | None]:
        """(xi_ref (N+1, 2), the goal index, whether the goal is reached, the new timed
        path when this step replanned one) at step k, with the robot at ``pose``, P at
        ``p``, the obstacles ``seen`` (n, 5), the map's walls and whether it was stuck
        the step before."""
        tau = self.scenario.controller.tau
        new_path = None
        if self.replanner is not None:
            new_path = self._replan(k * tau, pose, p, seen, segments, stuck)
        if self.progress is not None:
            base = pose[:2]
            window, done = self.progress.follow(p, base)
            return window, goal_index, done, new_path
        window, goal_index, done = self.timed.follow((k - self.k0) * tau, p, goal_index)
        return window, goal_index, done, new_path

    def _replan(self, t: float, pose: np.ndarray, p: np.ndarray, seen: np.ndarray,
                segments: np.ndarray, stuck: bool) -> TimedPath | None:
        along = self.progress if self.progress is not None else self._along
        if along is not self.progress:
            along.update(p)
        ahead = along.remaining(self.replanner.params.lookahead, 0.1)
        # progress mode plans for base_link, the thesis's timed reference for P
        here = pose[:2].copy() if self.progress is not None else np.asarray(p, float)
        ahead = np.vstack([p, ahead])
        attempt = self.replanner.step(t, here, ahead, seen, segments, stuck)
        if attempt is None or attempt.path is None:
            return None
        path = attempt.path
        ref = self.scenario.reference
        self.stall = Stall(self.scenario.controller.stall, path, ref.goal_tolerance)
        if self.progress is not None:
            self.progress.replace(path, p)
            return None
        self.k0 = int(round(t / self.scenario.controller.tau))
        self.timed = follower(self.scenario, path)
        self._along.replace(path, p)
        return self.timed.path

    def stalled(self, t: float, p: np.ndarray) -> bool:
        """The stall detector's verdict at time t [s] on the path now."""
        return self.stall.update(t, p)
