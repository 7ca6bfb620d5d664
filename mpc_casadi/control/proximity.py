"""Slower past people: the speed falls with the gap to the nearest person, as nav2's
regulated pure pursuit scales its speed by proximity (docs/algorithm.md, "Slower past
people").

Driving at speed v closes on a person at c v, c the cosine between the heading and the
line to them. Two places bound that closing speed, one for the plan and one for the
command:

* the QP's forward-speed row of each stage (problem/parameters.py,
  :func:`~mpc_casadi.problem.parameters.linear_velocity_rows`) gets the bounds of
  :func:`stage_limits`: the axle's forward speed at most v(g) / c of everyone with
  c > 0, ``v(g) = min_speed + (v_top - min_speed) * min(g / zone, 1)`` and g the
  predicted gap over the stage's motion, its backward speed at most v(g) / -c of
  everyone behind; never below what braking reaches (:func:`braking_floor`). Passing
  beside someone, backing away from someone ahead or driving on from someone closing in
  from behind stays free: the position constraints may ask for it;
* the command limiter (controller.py, ``Controller._limit``) keeps the axle's speed
  towards each person slow enough to reach a creep by the time they meet, over a second
  ahead (:func:`approach_rows`), whatever chose the command: the MPC, a recovery, a
  fallback. Moving away or sideways stays free.

Gaps are disc to disc: the axle centre (``epsilon`` behind P) with ``robot_radius``
against each person's predicted disc. With no person within ``zone`` nothing changes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..perception.social import CREEP_SPEED, PERSONAL_ZONE
from ..problem.step_constants import BRAKE_SHARE, LOOKAHEAD, MAX_APPROACH, MIN_ROW
from ..problem.structure import NO_SPEED_LIMIT

#: What the forward-speed row gets where no limit applies: no bound beyond the wheels'.
NO_LIMIT = NO_SPEED_LIMIT
# BRAKE_SHARE (of the limits the braking floor counts on), MAX_APPROACH (people the limiter
# keeps a row for), LOOKAHEAD (steps :func:`approach_rows` looks ahead) and MIN_ROW:
# problem/step_constants.py, shared with the C step.


@dataclass(frozen=True)
class ProximitySpeed:
    """The proximity speed law's numbers."""

    zone: float = PERSONAL_ZONE
    """Gap between the bodies below which the speed falls [m] (Hall's personal zone,
    1.2 m)."""
    min_speed: float = CREEP_SPEED
    """Speed allowed at contact [m/s]: a creep, a tenth of walking pace."""

    def speed(self, gap: np.ndarray, v_top: float) -> np.ndarray:
        """v(g) [m/s] for gaps [m] (a negative gap is contact)."""
        share = np.clip(np.asarray(gap, dtype=float) / self.zone, 0.0, 1.0)
        return self.min_speed + (v_top - self.min_speed) * share


def axle_positions(predicted: np.ndarray, theta: np.ndarray, epsilon: float) -> np.ndarray:
    """Axle centres (N+1, 2) [m] from P's predicted positions (N+1, 2) and the predicted
    headings theta(k..k+N-1) (N,) [rad], the last heading held for the last position."""
    heading = np.append(theta, theta[-1])
    return predicted - epsilon * np.column_stack([np.cos(heading), np.sin(heading)])


def people(obstacles: np.ndarray) -> np.ndarray:
    """The finite rows (n, 5) [x, y, vx, vy, r] with r >= 0 (constraints.py skips the
    same)."""
    obs = np.asarray(obstacles, dtype=float).reshape(-1, 5)
    return obs[np.isfinite(obs).all(axis=1) & (obs[:, 4] >= 0)]


def stage_limits(law: ProximitySpeed, axle: np.ndarray, theta: np.ndarray,
                 obstacles: np.ndarray, tau: float, robot_radius: float, v_top: float,
                 predict: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The law's bounds (N,), (N,) [m/s] on the axle's speed ahead and back at each stage,
    from the axle centres (N+1, 2) and headings theta(k..k+N-1) (N,): driving at v
    closes on a person at c v, c the cosine between the heading and the line to them at
    the stage's start, so the speed ahead is at most v(g) / c of everyone with c > 0,
    and back v(g) / -c of everyone with c < 0, g the least gap at the stage's start and
    end; :data:`NO_LIMIT` with nobody that way. People are predicted at constant velocity
    (``predict``) or held."""
    obs = people(obstacles)
    horizon = len(axle) - 1
    if not len(obs):
        return np.full(horizon, NO_LIMIT), np.full(horizon, NO_LIMIT)
    t = (tau if predict else 0.0) * np.arange(horizon + 1)[:, None, None]
    centres = obs[None, :, :2] + t * obs[None, :, 2:4]
    line = centres - axle[:, None, :]
    dist = np.linalg.norm(line, axis=2)
    speed = law.speed(np.minimum(dist[:-1], dist[1:]) - obs[None, :, 4] - robot_radius,
                      v_top)  # (N, n)
    e = np.column_stack([np.cos(theta), np.sin(theta)])
    c = np.einsum("inj,ij->in", line[:-1], e) / np.where(dist[:-1] > 0, dist[:-1], 1.0)
    ahead = np.where(c > MIN_ROW, speed / np.where(c > MIN_ROW, c, 1.0), NO_LIMIT)
    back = np.where(c < -MIN_ROW, speed / np.where(c < -MIN_ROW, -c, 1.0), NO_LIMIT)
    return (np.minimum(np.min(ahead, axis=1), NO_LIMIT),
            np.minimum(np.min(back, axis=1), NO_LIMIT))


def braking_floor(u_last: np.ndarray, u_last2: np.ndarray, horizon: int, du_max: float,
                  ddu_max: float | None) -> np.ndarray:
    """The speeds (N,) [m/s] that braking reaches at each stage from |u_last|, each step
    slowing by at most ``BRAKE_SHARE * du_max`` and, with a jerk limit, changing its
    slowing by at most ``BRAKE_SHARE * ddu_max`` from the last step's."""
    speed = float(np.hypot(u_last[0], u_last[1]))
    rate = speed - float(np.hypot(u_last2[0], u_last2[1]))  # the last step's change
    out = np.empty(horizon)
    for i in range(horizon):
        rate = (-BRAKE_SHARE * du_max if ddu_max is None
                else max(rate - BRAKE_SHARE * ddu_max, -BRAKE_SHARE * du_max))
        speed = max(speed + rate, 0.0)
        out[i] = speed
    return out


def approach_rows(law: ProximitySpeed | None, axle: np.ndarray, theta: float,
                  obstacles: np.ndarray, tau: float, robot_radius: float, v_top: float,
                  du_max: float, u_last: np.ndarray, predict: bool = True
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Rows (k, 2) and bounds (k,) [m/s] of ``rows @ u <= rhs`` on P's velocity u: the
    axle's velocity e (e . u), e = (cos theta, sin theta), along the unit vector to where
    each person within ``zone`` will be after a step of ``tau``, at most
    min over j of v(g_j) + (j - 1) BRAKE_SHARE du_max, g_j the gap they leave after j
    steps with the robot standing or driving on at its last speed (P's ``u_last``),
    whichever is less (j = 0 .. :data:`LOOKAHEAD`): slow enough now to be at a creep by
    the time they meet. The :data:`MAX_APPROACH` nearest."""
    obs = people(obstacles)
    if law is None or not len(obs):
        return np.zeros((0, 2)), np.zeros(0)
    e = np.array([np.cos(theta), np.sin(theta)])
    step = tau if predict else 0.0
    allowed = np.full(len(obs), np.inf)
    gap = np.full(len(obs), np.inf)  # the least over the look-ahead, for the order
    drift = tau * e * float(e @ u_last)  # the axle's motion a step at its last speed
    for j in range(LOOKAHEAD + 1):
        there = obs[:, :2] + j * step * obs[:, 2:4]
        g = np.minimum(np.linalg.norm(there - axle, axis=1),
                       np.linalg.norm(there - (axle + j * drift), axis=1)) - obs[:, 4]
        g = g - robot_radius
        slack = max(j - 1, 0) * BRAKE_SHARE * du_max
        allowed = np.minimum(allowed, law.speed(g, v_top) + slack)
        gap = np.minimum(gap, g)
    line = obs[:, :2] + step * obs[:, 2:4] - axle
    norm = np.linalg.norm(line, axis=1)
    along = (line @ e) / np.where(norm > 0, norm, 1.0)  # n . e
    keep = np.flatnonzero((gap < law.zone) & (np.abs(along) > MIN_ROW) & (norm > 0))
    keep = keep[np.argsort(gap[keep], kind="stable")[:MAX_APPROACH]]
    rows = along[keep, None] * e[None, :]
    return rows, allowed[keep]
