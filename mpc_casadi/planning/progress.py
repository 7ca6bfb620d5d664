"""A reference by progress along any path, the way a robot gets one from a planner.

A planner (Nav2's planner server, or :mod:`.grid`) publishes a path for ``base_link``
and republishes it from wherever the robot is. A reference timed from the robot's first
pose (``sim/reference.py``) restarts with every plan; this one follows the path by how far
along it the robot has come (docs/planning.md, "Progress"):

* P, epsilon ahead of ``base_link``, is projected onto the path: the nearest point ahead
  of the progress so far, within :attr:`ProgressParams.search` of it, so the progress
  never jumps back (a path that passes the robot twice is taken in order), and what lies
  behind is pruned;
* the MPC's window starts at that point and runs ahead at ``speed``, slowing into the
  end at ``decel`` so that it reaches the end at rest;
* a new plan replaces the old one from where the robot is, whatever its first pose: P is
  projected onto the whole new path;
* P's path is the plan with its last segment extended by epsilon, so P's reference ends
  where P stands when ``base_link`` stands at the plan's end, facing along it; the goal
  is checked at ``base_link`` against ``tolerance``, as Nav2's goal checker reads
  ``xy_goal_tolerance``.

Nothing here knows a scenario: the simulator (``sim/replanning.py``) and a ROS node can
both hold a :class:`ProgressReference`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ProgressParams:
    """How a path is followed (lengths in m, speeds in m/s, times in s)."""

    speed: float
    """Desired speed along the path [m/s]."""
    horizon: int
    """The MPC's N: the window has N+1 points."""
    tau: float
    """Controller period [s]."""
    epsilon: float
    """Distance of P ahead of ``base_link`` [m]."""
    tolerance: float
    """``xy_goal_tolerance``: distance of ``base_link`` to the plan's end that counts as
    reached [m]."""
    decel: float = 0.25
    """Deceleration of the window into the end [m/s^2]: half the default a_max."""
    search: float = 2.0
    """How far ahead of the progress so far P's projection is looked for [m]."""


def _clean(waypoints) -> np.ndarray:
    """The points (M, 2) without repeats, which add no length; at least one point."""
    pts = np.asarray(waypoints, dtype=float).reshape(-1, 2)
    if len(pts) == 0 or not np.isfinite(pts).all():
        raise ValueError("a path needs at least one point, every coordinate finite")
    keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9])
    return pts[keep]


def p_path(base_path: np.ndarray, epsilon: float) -> np.ndarray:
    """P's path for ``base_link``'s (M, 2): its last segment extended by epsilon [m]. A
    one-point plan stays a point (no heading to extend along)."""
    if len(base_path) < 2:
        return base_path.copy()
    last = base_path[-1] - base_path[-2]
    end = base_path[-1] + epsilon * last / np.linalg.norm(last)
    return np.vstack([base_path, end])


def project(points: np.ndarray, arc: np.ndarray, p: np.ndarray, lo: float = 0.0,
            hi: float = math.inf) -> float:
    """Arc length of the point nearest ``p`` on the polyline ``points`` (M, 2) with
    cumulative lengths ``arc`` (M,), among the points with arc length in [lo, hi] [m]
    (the first of equally near ones)."""
    if len(points) == 1:
        return 0.0
    a, d = points[:-1], np.diff(points, axis=0)
    length = np.diff(arc)
    u = np.einsum("ij,ij->i", p - a, d) / (length * length)
    s = np.clip(arc[:-1] + np.clip(u, 0.0, 1.0) * length, lo, hi)
    s = np.clip(s, arc[:-1], arc[1:])  # each segment's own point within [lo, hi]
    near = a + ((s - arc[:-1]) / length)[:, None] * d
    gap = np.einsum("ij,ij->i", near - p, near - p)
    inside = (arc[1:] >= lo) & (arc[:-1] <= hi)
    gap[~inside] = np.inf
    return float(s[int(np.argmin(gap))])


class ProgressReference:
    """A path followed by progress: :meth:`replace` with each plan, :meth:`follow` each
    step. The run state of one robot (the progress, the pruned path)."""

    def __init__(self, params: ProgressParams, base_path, p: np.ndarray) -> None:
        self.params = params
        self.replace(base_path, p)

    def replace(self, base_path, p: np.ndarray) -> None:
        """A new plan for ``base_link`` (M, 2) [m], taken from where P is now (``p``)."""
        self.goal = _clean(base_path)[-1].copy()
        self.points = _clean(p_path(_clean(base_path), self.params.epsilon))
        self._arcs()
        self.progress = project(self.points, self.arc, np.asarray(p, dtype=float))
        self._prune()

    def _arcs(self) -> None:
        seg = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        self.arc = np.concatenate([[0.0], np.cumsum(seg)])

    def _prune(self) -> None:
        """Drop what lies behind the progress: the path starts at P's projection."""
        if len(self.points) == 1 or self.progress <= 0.0:
            return
        here = self.at(np.array([self.progress]))[0]
        ahead = self.arc > self.progress + 1e-9
        self.points = np.vstack([here, self.points[ahead]])
        self._arcs()
        self.progress = 0.0

    @property
    def length(self) -> float:
        """What is left of P's path [m]."""
        return float(self.arc[-1])

    def at(self, s: np.ndarray) -> np.ndarray:
        """Points at arc lengths ``s`` (K,) -> (K, 2), held at the ends."""
        if len(self.points) == 1:
            return np.repeat(self.points, len(s), axis=0)
        out = np.empty((len(s), 2))
        out[:, 0] = np.interp(s, self.arc, self.points[:, 0])
        out[:, 1] = np.interp(s, self.arc, self.points[:, 1])
        return out

    def update(self, p: np.ndarray) -> float:
        """Move the progress to P's projection ahead of it (never back), prune what lies
        behind; the progress along the path as it was before pruning [m]."""
        before = self.progress
        s = project(self.points, self.arc, np.asarray(p, dtype=float), before,
                    before + self.params.search)
        self.progress = max(before, s)
        moved = self.progress - before
        self._prune()
        return moved

    def window_arcs(self) -> np.ndarray:
        """Arc lengths of the window: from the progress, at ``speed`` and slowing into the
        end at ``decel`` (v = min(speed, sqrt(2 decel remaining))) (N+1,) [m]."""
        prm = self.params
        out = np.empty(prm.horizon + 1)
        s, end = self.progress, self.length
        for i in range(prm.horizon + 1):
            out[i] = s
            v = min(prm.speed, math.sqrt(2.0 * prm.decel * max(end - s, 0.0)))
            s = min(s + max(v, 1e-3) * prm.tau, end)
        return out

    def follow(self, p: np.ndarray, base: np.ndarray) -> tuple[np.ndarray, bool]:
        """(the window xi_ref (N+1, 2) [m], whether ``base_link`` at ``base`` is within
        the tolerance of the goal) with P at ``p``."""
        self.update(p)
        done = math.dist(base, self.goal) <= self.params.tolerance
        return self.at(self.window_arcs()), bool(done)

    def remaining(self, lookahead: float, spacing: float) -> np.ndarray:
        """Points of P's path ahead of the progress, up to ``lookahead``, every ``spacing``
        at most [m] (K, 2)."""
        end = min(self.progress + lookahead, self.length)
        count = max(int(math.ceil((end - self.progress) / spacing)), 1) + 1
        return self.at(np.linspace(self.progress, end, count))
