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


def wall_line(p_a, p_b, position) -> tuple[np.ndarray, float]:
    """Maximally-violated line of segment (p_a, p_b) seen from ``position`` (Section 3.7.2).

    Returns a unit normal h and offset l with h . position <= l, the segment on the far side
    (touching the line). A position on the segment gets the segment's own normal.
    """
    p_a, p_b, pos = (np.asarray(v, dtype=float) for v in (p_a, p_b, position))
    ab = p_b - p_a
    outside = np.dot(pos - p_a, ab) <= 0 or np.dot(pos - p_b, -ab) <= 0
    if outside:
        closest = p_a if np.linalg.norm(pos - p_a) <= np.linalg.norm(pos - p_b) else p_b
        h = closest - pos
        if np.linalg.norm(h) < 1e-12:  # standing on the endpoint: the segment's normal
            h = np.array([p_a[1] - p_b[1], p_b[0] - p_a[0]])
        h = h / np.linalg.norm(h)
        return h, float(h @ closest)
    h = np.array([p_a[1] - p_b[1], p_b[0] - p_a[0]])
    l = p_b[0] * p_a[1] - p_a[0] * p_b[1]
    norm = np.linalg.norm(h)
    h, l = h / norm, l / norm
    if h @ pos > l:  # Eq. 3.70: take the half-plane that holds the robot
        h, l = -h, -l
    return h, float(l)


def segment_distance(points: np.ndarray, p_a, p_b) -> np.ndarray:
    """Distance of points (..., 2) to the segment (p_a, p_b)."""
    p_a, p_b = np.asarray(p_a, dtype=float), np.asarray(p_b, dtype=float)
    ab = p_b - p_a
    t = np.clip(((points - p_a) @ ab) / max(float(ab @ ab), 1e-300), 0.0, 1.0)
    return np.linalg.norm(points - (p_a + t[..., None] * ab), axis=-1)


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
) -> HalfPlanes:
    """Fill ``n_slots`` slots with the constraints closest to the robot.

    robot_pred: predicted positions of P (N+1, 2), row 0 the current one;
    obstacles: seen obstacles (n, 5) [x, y, vx, vy, radius]; segments: walls (m, 2, 2).
    Obstacles are predicted at constant velocity (Eq. 4.3). Non-finite obstacle rows are
    ignored.
    """
    robot_pred = np.asarray(robot_pred, dtype=float)
    obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 5)
    segments = np.asarray(segments, dtype=float).reshape(-1, 2, 2)
    steps = np.arange(horizon + 1)[:, None] * tau
    pos = robot_pred[0]
    candidates = []  # (clearance, source, h, l, dl)
    for j, (x, y, vx, vy, r) in enumerate(obstacles):
        if not np.all(np.isfinite([x, y, vx, vy, r])) or r < 0:
            continue
        centres = np.array([x, y]) + steps * np.array([vx, vy])
        contact = robot_radius + r + epsilon
        h, l, dl = obstacle_half_planes(centres, robot_pred, contact, margin)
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
