"""The global planner's reference: waypoints timed at constant speed, or a list of goals.

A reference is sampled at the controller's period: the MPC at step k tracks
xi_ref(k..k+N) (:class:`Follower`). Past its end, a timed reference stays at its last point.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..base.geometry import point_segment_distance

#: At most this many reference points are sampled ahead (:attr:`Follower._windows`, 1.6 MB).
_MAX_SAMPLES = 100_000


@dataclass(frozen=True)
class TimedPath:
    """A polyline travelled at constant ``speed`` [m/s], starting at t = 0."""

    waypoints: np.ndarray
    """Corners (M, 2) [m]."""
    speed: float
    """[m/s]."""

    @classmethod
    def from_points(cls, waypoints, speed: float) -> TimedPath:
        return cls(np.asarray(waypoints, dtype=float).reshape(-1, 2), float(speed))

    @cached_property  # sampled every step: the polyline's lengths are computed once
    def arc_lengths(self) -> np.ndarray:
        seg = np.linalg.norm(np.diff(self.waypoints, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(seg)])

    @cached_property
    def _knots(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(arc, x, y) without repeated waypoints, which add no length."""
        arc = self.arc_lengths
        keep = np.concatenate([[True], np.diff(arc) > 0])
        return arc[keep], self.waypoints[keep, 0].copy(), self.waypoints[keep, 1].copy()

    @cached_property  # asked every step
    def duration(self) -> float:
        """Time to travel the whole path [s]."""
        return float(self.arc_lengths[-1] / self.speed)

    def at(self, t) -> np.ndarray:
        """Positions at times t (...,) -> (..., 2)."""
        s = np.clip(np.asarray(t, dtype=float) * self.speed, 0.0, self.arc_lengths[-1])
        if len(self.waypoints) == 1 or self.arc_lengths[-1] == 0.0:
            return np.broadcast_to(self.waypoints[0], s.shape + (2,)).copy()
        arc, x, y = self._knots
        out = np.empty(s.shape + (2,))  # what np.stack makes, without its checks
        out[..., 0] = np.interp(s, arc, x)
        out[..., 1] = np.interp(s, arc, y)
        return out

    def window(self, t0: float, horizon: int, tau: float) -> np.ndarray:
        """xi_ref at t0, t0 + tau, ..., t0 + N tau: (N+1, 2)."""
        return self.at(t0 + tau * np.arange(horizon + 1))

    def samples(self, tau: float, t_end: float | None = None) -> np.ndarray:
        """The whole reference sampled every tau from t = 0 to its end (or t_end)."""
        t_end = self.duration if t_end is None else t_end
        return self.at(np.arange(0.0, t_end + 0.5 * tau, tau))

    def distance_to_path(self, points: np.ndarray) -> np.ndarray:
        """Distance of points (K, 2) to the polyline, ignoring time [m]."""
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        if len(self.waypoints) == 1:
            return np.linalg.norm(points - self.waypoints[0], axis=1)
        d = point_segment_distance(points[:, None, :], self.waypoints[None, :-1],
                                   self.waypoints[None, 1:])
        return d.min(axis=1)


@dataclass(frozen=True)
class Follower:
    """What the MPC tracks at each step: the timed path's window (``track``), or the
    current goal held over the horizon (``goals``, thesis 5.3: the reference is the goal
    until P reaches it, then the next)."""

    path: TimedPath
    """The waypoints; timed at their speed in ``track`` mode."""
    goals_mode: bool
    tolerance: float
    """Distance of P to the end (or a goal) that counts as reached [m]."""
    horizon: int
    tau: float
    """Controller period [s]."""

    def _window(self, t: float) -> np.ndarray:
        """``path.window(t, N, tau)``; at t = k tau (the loop's clock) a copy of row k of
        :attr:`_windows`, which holds the same numbers."""
        k = round(t / self.tau)
        if k * self.tau == t and 0 <= k < len(self._windows):
            return self._windows[k].copy()
        return self.path.at(t + self._offsets)

    @cached_property
    def _offsets(self) -> np.ndarray:
        """The window's times after t: 0, tau, ..., N tau."""
        return self.tau * np.arange(self.horizon + 1)

    @cached_property
    def _windows(self) -> np.ndarray:
        """(K, N+1, 2) the windows at t = k tau until the path's end, in one pass: sampling
        them step by step cost more NumPy calls than anything else in the reference. The
        same operations element by element (t = k tau, plus the offsets, then
        :meth:`TimedPath.at`), so the same bits."""
        steps = min(int(self.path.duration / self.tau) + 2, _MAX_SAMPLES // (self.horizon + 1))
        return self.path.at((self.tau * np.arange(steps))[:, None] + self._offsets)

    def follow(self, t: float, p: np.ndarray, goal_index: int
               ) -> tuple[np.ndarray, int, bool]:
        """(xi_ref (N+1, 2), the goal index, whether the end is reached) at time t [s] with
        P at ``p``. A timed path ends when its time is over and P is at its last point."""
        n = self.horizon
        if self.goals_mode:
            goals = self.path.waypoints
            while goal_index < len(goals) and np.linalg.norm(p - goals[goal_index]) <= (
                    self.tolerance):
                goal_index += 1
            target = goals[min(goal_index, len(goals) - 1)]
            return np.tile(target, (n + 1, 1)), goal_index, goal_index >= len(goals)
        window = self._window(t)
        done = t >= self.path.duration and np.linalg.norm(p - self.path.waypoints[-1]) <= (
            self.tolerance)
        return window, goal_index, bool(done)
