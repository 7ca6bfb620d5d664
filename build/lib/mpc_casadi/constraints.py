"""Half-plane position constraints h . xi <= l - dl (1 - s) for the MPC (thesis 3.7).

All constraints act on P, which is ``epsilon`` ahead of the axle centre; keeping P at
``rho + epsilon`` from an obstacle keeps the centre at least ``rho`` away, so every contact
radius below includes ``epsilon``. The slack may relax only the margin ``dl`` (the safety
distance), never the contact line itself.

* Moving obstacles: at step i, the tangent to the circle of radius
  r_robot + r_obstacle + epsilon around the predicted centre, facing the robot's predicted
  position from the previous plan.
* Wall segments: the maximally-violated line of Section 3.7.2 (closest endpoint when the
  projection falls outside the segment, the segment's own line when inside), with its
  side chosen so the current position satisfies it (Eq. 3.69-3.70).

The MPC has a fixed number of slots; :func:`assemble` fills them with the closest
constraints and leaves the rest inactive (h = 0, l = 1, dl = 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .anchor.geometry import point_segment_distance
from .perception.social import social_half_planes


@dataclass(frozen=True)
class HalfPlanes:
    """Constraints of one slot set: arrays (M, N+1, 2), (M, N+1), (M, N+1)."""

    h: np.ndarray
    l: np.ndarray
    dl: np.ndarray
    source: np.ndarray
    """(M,) what fills each slot: obstacle index >= 0, -1 - segment index for walls,
    and ``INACTIVE`` for an empty slot."""


INACTIVE = np.iinfo(np.int64).min


def _unit(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    ok = norm > 1e-9
    return np.where(ok, v / np.where(ok, norm, 1.0), fallback)


def obstacle_half_planes(
    centres: np.ndarray, robot_pred: np.ndarray, contact_radius: float, margin: float
):
    """Tangent half-planes to one moving obstacle along the horizon.

    centres: predicted obstacle centres (N+1, 2); robot_pred: predicted P (N+1, 2);
    contact_radius: r_robot + r_obstacle + epsilon [m]; margin: slack-relaxable dl [m].
    Returns (h, l, dl) with unit normals h pointing from the robot towards the obstacle.
    """
    centres = np.asarray(centres, dtype=float)
    away = np.asarray(robot_pred, dtype=float) - centres
    # Robot exactly on the centre: any direction is as good; use the first valid one, else +x.
    n = _unit(away, np.array([1.0, 0.0]))
    h = -n
    l = -(np.einsum("ij,ij->i", n, centres) + contact_radius)
    return h, l, np.full(len(centres), margin)


def wall_lines(p_a, p_b, position) -> tuple[np.ndarray, np.ndarray]:
    """Maximally-violated lines of segments (p_a, p_b) seen from ``position`` (Section 3.7.2).

    p_a, p_b: endpoints (m, 2); position (2,). Returns unit normals h (m, 2) and offsets
    l (m,) with h . position <= l, each segment on the far side (touching its line):
    the closest endpoint's line when the projection falls outside the segment, the
    segment's own line when inside. A position on a segment gets the segment's own normal;
    a degenerate segment (p_a == p_b) under the position gets +x.
    """
    p_a = np.asarray(p_a, dtype=float).reshape(-1, 2)
    p_b = np.asarray(p_b, dtype=float).reshape(-1, 2)
    pos = np.asarray(position, dtype=float).reshape(2)
    ab = p_b - p_a
    outside = (np.einsum("ij,ij->i", pos - p_a, ab) <= 0) | (
        np.einsum("ij,ij->i", pos - p_b, -ab) <= 0)
    normal = np.stack([p_a[:, 1] - p_b[:, 1], p_b[:, 0] - p_a[:, 0]], axis=1)
    unit_normal = _unit(normal, np.array([1.0, 0.0]))

    near_a = np.linalg.norm(pos - p_a, axis=1) <= np.linalg.norm(pos - p_b, axis=1)
    closest = np.where(near_a[:, None], p_a, p_b)
    h_out = _unit(closest - pos, unit_normal)  # on the endpoint: the segment's normal
    l_out = np.einsum("ij,ij->i", h_out, closest)

    h_in = unit_normal
    norm = np.maximum(np.linalg.norm(normal, axis=1), 1e-300)
    l_in = (p_b[:, 0] * p_a[:, 1] - p_a[:, 0] * p_b[:, 1]) / norm
    flip = h_in @ pos > l_in  # Eq. 3.70: take the half-plane that holds the robot
    h_in = np.where(flip[:, None], -h_in, h_in)
    l_in = np.where(flip, -l_in, l_in)
    return np.where(outside[:, None], h_out, h_in), np.where(outside, l_out, l_in)


def wall_line(p_a, p_b, position) -> tuple[np.ndarray, float]:
    """Maximally-violated line of segment (p_a, p_b) seen from ``position`` (Section 3.7.2).

    Returns a unit normal h and offset l with h . position <= l, the segment on the far side
    (touching the line). A position on the segment gets the segment's own normal.
    One-segment form of :func:`wall_lines`.
    """
    h, l = wall_lines(p_a, p_b, position)
    return h[0], float(l[0])


def segment_distance(points: np.ndarray, p_a, p_b) -> np.ndarray:
    """Distance of points (..., 2) to the segment (p_a, p_b)."""
    return point_segment_distance(np.asarray(points, dtype=float), np.asarray(p_a, dtype=float),
                                  np.asarray(p_b, dtype=float))


def _plan_velocity(robot_pred: np.ndarray, tau: float) -> np.ndarray:
    """Velocity of P along its prediction (N+1, 2) [m/s], the last one held."""
    vel = np.diff(robot_pred, axis=0) / tau
    return np.vstack([vel, vel[-1:]]) if len(vel) else np.zeros_like(robot_pred)


def assemble(
    n_slots: int,
    horizon: int,
    tau: float,
    robot_pred: np.ndarray,
    obstacles: np.ndarray,
    segments: np.ndarray,
    robot_radius: float,
    epsilon: float,
    margin: float,
    personal_space=None,
) -> HalfPlanes:
    """Fill ``n_slots`` slots with the constraints closest to the robot.

    robot_pred: predicted positions of P (N+1, 2), row 0 the current one;
    obstacles: seen obstacles (n, 5) [x, y, vx, vy, radius]; segments: walls (m, 2, 2).
    Obstacles are predicted at constant velocity (Eq. 4.3). Non-finite obstacle rows are
    ignored. With a ``personal_space`` (:class:`mpc_casadi.perception.social.PersonalSpace`)
    obstacles get the socially-compliant half-planes (Eq. 3.89) and their margin is
    Delta l_sl (Algorithm 1) instead of ``margin``.
    """
    robot_pred = np.asarray(robot_pred, dtype=float)
    obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 5)
    segments = np.asarray(segments, dtype=float).reshape(-1, 2, 2)
    steps = np.arange(horizon + 1)[:, None] * tau
    robot_vel = None if personal_space is None else _plan_velocity(robot_pred, tau)
    pos = robot_pred[0]
    candidates = []  # (clearance, source, h, l, dl)
    for j, (x, y, vx, vy, r) in enumerate(obstacles):
        if not np.all(np.isfinite([x, y, vx, vy, r])) or r < 0:
            continue
        centres = np.array([x, y]) + steps * np.array([vx, vy])
        contact = robot_radius + r + epsilon
        if personal_space is None:
            h, l, dl = obstacle_half_planes(centres, robot_pred, contact, margin)
        else:
            h, l, dl = social_half_planes(centres, (vx, vy), robot_pred, robot_vel, r, contact,
                                          personal_space)
        clearance = np.min(np.linalg.norm(robot_pred - centres, axis=1)) - contact
        candidates.append((clearance, j, h, l, dl))
    for j, (a, b) in enumerate(segments):
        h, l = wall_line(a, b, pos)
        contact = robot_radius + epsilon
        clearance = float(segment_distance(pos[None], a, b)[0]) - contact
        candidates.append(
            (clearance, -1 - j, np.tile(h, (horizon + 1, 1)), np.full(horizon + 1, l - contact),
             np.full(horizon + 1, margin))
        )
    candidates.sort(key=lambda c: c[0])
    h_all = np.zeros((n_slots, horizon + 1, 2))
    l_all = np.ones((n_slots, horizon + 1))
    dl_all = np.zeros((n_slots, horizon + 1))
    source = np.full(n_slots, INACTIVE, dtype=np.int64)
    for k, (_, src, h, l, dl) in enumerate(candidates[:n_slots]):
        h_all[k], l_all[k], dl_all[k], source[k] = h, l, dl, src
    return HalfPlanes(h_all, l_all, dl_all, source)
