"""Moments of a run that the thesis's snapshots show, read from the log.

Steps are indices into the log; times are the log's ``t`` [s]. "Avoiding j" means the
anchor-point generator bent the reference for obstacle j (0-based) at that step
(``anchor_obstacle``, docs/anchor_points.md).
"""

from __future__ import annotations

import numpy as np

from ..sim.loop import RunResult
from ..sim.reference import TimedPath
from .runs import first_step

#: P this close to the original path is back on it [m].
ON_PATH = 0.05


def avoiding(result: RunResult) -> np.ndarray:
    """(steps, n_obstacles): whether obstacle j was avoided at step k."""
    n = len(result.scenario.obstacles)
    ids = result.log.get("anchor_obstacle", np.full((result.steps, 1), -1))
    return np.stack([np.any(ids == j, axis=1) for j in range(n)], axis=1).reshape(-1, n)


def span(mask: np.ndarray) -> tuple[int, int] | None:
    """First and last step of ``mask``'s first run of True, or None."""
    start = first_step(mask)
    if start is None:
        return None
    stop = first_step(~mask[start:])
    return start, (len(mask) - 1 if stop is None else start + stop - 1)


def path_distance(result: RunResult) -> np.ndarray:
    """Distance of P to the original reference path at every step [m]."""
    r = result.scenario.reference
    return TimedPath.from_points(r.waypoints, r.speed).distance_to_path(result.log["p"])


def back_on_path(result: RunResult, after: int) -> int:
    """First step after ``after`` with P back on the original path (else the last)."""
    hit = first_step(path_distance(result)[after + 1:] <= ON_PATH)
    return result.steps - 1 if hit is None else after + 1 + hit


def first_seen(result: RunResult, j: int = 0) -> int | None:
    """First step at which obstacle j is within sensor range."""
    return first_step(result.log["visible"][:, j])


def t(result: RunResult, step: int | None) -> str:
    return "never" if step is None else f"t = {result.log['t'][step]:.1f} s"


def spread(first: int, last: int, count: int) -> list[int]:
    """``count`` steps spread over [first, last]."""
    return [int(round(s)) for s in np.linspace(first, last, count)]
