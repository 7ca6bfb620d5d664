"""The plan the controller node follows, by ``plan_mode`` (docs/ros2.md, "Plan modes").

* ``progress`` (the node's default): the plan is ``base_link``'s path, followed by
  progress along it (``planning/progress.py``). A new plan replaces the old one from where
  the robot is: the same plan sent again, or one replanned every second from the current
  pose (as Nav2's planner server does), changes the path and nothing else. The goal is
  reached when ``base_link`` is within ``xy_goal_tolerance`` of the plan's end.
* ``track``: the thesis's reference, timed at ``desired_linear_vel`` from the first step
  on the plan; a new plan starts again from its first pose; P within the tolerance of the
  end, once the timed reference has got there, is the goal.
* ``goals``: each pose a goal for P in turn (thesis 5.3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..anchor.loop import AnchorLoop
from ..planning.progress import ProgressReference
from ..sim import adapters
from ..sim.config import Scenario
from ..sim.reference import Follower
from ..sim.replanning import progress_params
from ..sim.stall import Stall

#: The straight line the progress made so far is laid along, for the stall detector
#: (which reads progress as arc length along a polyline) [m].
UNROLLED = np.array([[0.0, 0.0], [1e9, 0.0]])


@dataclass
class Following:
    """A plan being followed: its reference and where along it the robot is."""

    frame: str
    follower: Follower | None
    """The timed reference or the goals (``track``, ``goals``); None in ``progress``."""
    progress: ProgressReference | None
    """The reference by progress (``progress``); None otherwise."""
    anchor: AnchorLoop | None
    stall: Stall
    """Progress along the plan (sim/stall.py); in ``progress`` mode along every plan
    taken so far, laid end to end."""
    steps: int = 0
    """Control steps taken on this plan (braking steps not counted) [steps]."""
    goal_index: int = 0
    done: bool = False
    travelled: float = 0.0
    """Progress along the plans taken in ``progress`` mode [m]."""

    def follow(self, tau: float, pose: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The MPC's window (N+1, 2) [m] with the robot at ``pose`` (3,) and P at ``p``;
        sets :attr:`done`."""
        if self.progress is not None:
            self.travelled += self.progress.update(p)
            window, self.done = self.progress.follow(p, pose[:2])
            return window
        window, self.goal_index, self.done = self.follower.follow(self.steps * tau, p,
                                                                  self.goal_index)
        return window

    def stalled(self, tau: float, p: np.ndarray) -> bool:
        """The stall detector's verdict now, P at ``p``."""
        t = self.steps * tau
        if self.progress is not None:
            return self.stall.update(t, np.array([self.travelled, 0.0]))
        return self.stall.update(t, p)


def take(scenario: Scenario, current: Following | None, frame: str, waypoints: np.ndarray,
         p: np.ndarray, generate=None) -> Following:
    """What follows a new plan (M, 2) [m] in ``frame`` that arrived with P at ``p``:
    in ``progress`` mode the plan followed so far (in the same frame) takes the new path
    from where the robot is; otherwise a new start on it. ``generate``: the anchor-point
    generator (``avoidance.anchor_points``), built once by the node."""
    config = scenario.controller.stall
    if scenario.reference.mode == "progress":
        if current is not None and current.progress is not None and current.frame == frame:
            current.progress.replace(waypoints, p)
            current.done = False
            return current
        tolerance = scenario.reference.goal_tolerance
        return Following(frame, None, ProgressReference(progress_params(scenario), waypoints,
                                                        p), None,
                         Stall(config, UNROLLED, tolerance))
    follower = adapters.follower(scenario, waypoints)
    anchor = (adapters.anchor_loop(scenario, follower.path, 0, generate)
              if generate is not None and not follower.goals_mode else None)
    return Following(frame, follower, None, anchor,
                     Stall(config, waypoints, follower.tolerance))
