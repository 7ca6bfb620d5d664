"""``reference.replan``: the global layer's settings in a scenario (docs/planning.md).

Validated at load like every section (``sim/config.py``); ``sim/replanning.py`` turns
them into the planning layer's own parameters.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import ConfigDict, Field
from pydantic.dataclasses import dataclass

_STRICT = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)

#: The planners there are: A* on an inflated cost grid (``planning/grid.py``).
Planner = Literal["grid_astar"]


@dataclass(config=_STRICT)
class ReplanConfig:
    """Replanning round walls and people who stand (``reference.replan``)."""

    planner: Planner = "grid_astar"
    """``grid_astar``: A* (pyastar2d) on a cost grid of the walls and the standing people,
    inflated as Nav2's costmap inflates them."""
    inflation: Annotated[float, Field(ge=0, le=5)] = 0.5
    """Margin beyond the robot's radius round a standing person's body that the plan
    keeps [m], within [0, 5]: 0.5 m keeps the intimate zone (0.45 m) that the MPC keeps
    round a person (``avoidance.person_clearance``), so the MPC can follow the plan."""
    wall_inflation: Annotated[float, Field(ge=0, le=5)] = 0.1
    """Margin beyond the robot's radius round a wall [m], within [0, 5]: small, so that a
    1.6 m door leaves a way."""
    resolution: Annotated[float, Field(ge=0.02, le=0.5)] = 0.1
    """Cell size of the grid [m], within [0.02, 0.5]: finer costs time as its square;
    coarser than 0.5 m closes doors a wheelchair fits through."""
    cost_distance: Annotated[float, Field(ge=0, le=5)] = 0.8
    """Width of the zone beyond the lethal one where the cost falls off [m]; 0: none."""
    still_speed: Annotated[float, Field(gt=0, le=2)] = 0.1
    """A person slower than this stands [m/s]."""
    still_time: Annotated[float, Field(ge=0, le=60)] = 1.0
    """How long someone must stand to be planned round [s]."""
    lookahead: Annotated[float, Field(ge=0.5, le=100)] = 5.0
    """How far ahead along the plan a blockage is looked for [m]."""
    interval: Annotated[float, Field(ge=0, le=600)] = 2.0
    """Least time between two attempts at a plan [s]: the hysteresis in time."""
    on_stuck: bool = True
    """Replan when the stall detector says stuck (``controller.stall``), blocked or not."""
