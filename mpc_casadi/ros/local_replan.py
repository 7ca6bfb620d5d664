"""Local replanning in the controller node round what blocks its plan (docs/ros2.md,
"Local replanning").

The plan topic stays the source: the node follows the plans it is sent. With
``local_replan: true`` (``plan_mode: progress``) it also runs the planning layer the
simulator runs with ``reference.replan`` (``planning/replan.py``, docs/planning.md) on
what it sees itself: the people it tracks, or is given on ``people_topic``, who have
stood still for ``replan.still_time``, and the lines its laser sees, as walls (the node
has no map). When the plan ahead is blocked by them, or the stall detector fires, it
plans a detour from ``base_link`` to the plan's end and follows that by progress.

The hysteresis is the simulator's (a detour is made with the whole inflation and tested
against half of it; it is replaced only when it is blocked or stalls itself; the stall
detector watches it from scratch), plus one rule for the topic: a plan sent again to the
same end (within ``xy_goal_tolerance``) that is still blocked does not replace the
detour, or a planner republishing its path every second through a standing person
would flip the robot back and forth. A plan to another end, or one that is free, is
taken.
"""

from __future__ import annotations

import math

import numpy as np

from ..planning.progress import ProgressReference
from ..planning.replan import Attempt, Replanner, blocked
from ..sim.config import Scenario
from ..sim.replanning import progress_params, replan_params
from ..sim.stall import Stall
from .following import UNROLLED, Following

#: Spacing of the points of the plan ahead that are checked for a blockage [m].
SPACING = 0.1


class LocalReplan:
    """The node's replanning state: who stands, the detour followed (if any)."""

    def __init__(self, scenario: Scenario) -> None:
        params = replan_params(scenario)
        if params is None:
            raise ValueError("LocalReplan needs the scenario's reference.replan")
        self.scenario = scenario
        self.replanner = Replanner(params, np.zeros(2))
        self.detour: np.ndarray | None = None
        """The detour being followed (K, 2) [m, ``base_link``'s path], None: the topic's
        plan."""

    @property
    def attempts(self) -> list[Attempt]:
        return self.replanner.attempts

    def _ahead(self, reference: ProgressReference, p: np.ndarray) -> np.ndarray:
        """P and the points of P's path ahead of it, up to the lookahead (K, 2) [m]."""
        return np.vstack([p, reference.remaining(self.replanner.params.lookahead, SPACING)])

    def admits(self, waypoints: np.ndarray, p: np.ndarray, walls: np.ndarray) -> bool:
        """Whether a plan (M, 2) [m] that arrived with P at ``p`` replaces what the robot
        follows: always, unless a detour is followed to the same end and the plan is
        still blocked by the people standing (or the walls seen)."""
        end = np.asarray(waypoints, dtype=float).reshape(-1, 2)[-1]
        keep = self.detour is not None and math.dist(end, self.detour[-1]) <= (
            self.scenario.reference.goal_tolerance)
        if keep:
            incoming = ProgressReference(progress_params(self.scenario), waypoints, p)
            if blocked(self._ahead(incoming, p), self.replanner.standing, walls,
                       self.replanner.params):
                return False
        self.detour = None
        self.replanner.goal = end.copy()
        return True

    def step(self, t: float, plan: Following, pose: np.ndarray, p: np.ndarray,
             seen: np.ndarray, walls: np.ndarray, stuck: bool) -> Attempt | None:
        """At time t [s], with the robot at ``pose`` (3,) and P at ``p``, the obstacles
        ``seen`` (n, 5) and the laser's lines (K, 2, 2): plan a detour when one is due
        (and follow it: ``plan`` is changed in place); the attempt, else None."""
        reference = plan.progress
        attempt = self.replanner.step(t, pose[:2].copy(), self._ahead(reference, p), seen,
                                      walls, stuck)
        if attempt is None or attempt.path is None:
            return attempt
        reference.replace(attempt.path, p)
        plan.done = False
        # the stall detector watches the detour from scratch
        plan.stall = Stall(self.scenario.controller.stall, UNROLLED,
                           self.scenario.reference.goal_tolerance)
        plan.travelled = 0.0
        self.detour = attempt.path
        return attempt
