"""The command limiter's geometry: the exact projection of a 2-D command onto the polygon
of its linear limits, and scaling into the wheel limits (controller.py,
``Controller._limit``; the C step's ``project`` mirrors it)."""

from __future__ import annotations

import numpy as np


def into_wheels(u: np.ndarray, a: np.ndarray, bound: float) -> np.ndarray:
    """u scaled towards zero until both wheel speeds a @ u are within +-bound [rad/s]."""
    worst = float(np.max(np.abs(a @ u)))
    return u * (bound / worst) if worst > bound else u


def project_onto_polygon(point: np.ndarray, rows: np.ndarray, rhs: np.ndarray,
                         tol: float = 1e-12) -> np.ndarray | None:
    """Euclidean projection of a 2-D point onto {x : rows @ x <= rhs}, or None if empty.

    In 2-D the projection is the point itself, the foot on one edge line, or a vertex
    (two lines meeting): every candidate is tried at once and the closest feasible one
    kept (vectorised: this runs every control step).
    """
    scale = np.linalg.norm(rows, axis=1)
    rows, rhs = rows / scale[:, None], rhs / scale
    bound = rhs + tol * (1 + np.abs(rhs))
    if np.all(rows @ point <= bound):
        return point
    feet = point - (rows @ point - rhs)[:, None] * rows
    i, j = np.triu_indices(len(rows), 1)
    a, b, c, d = rows[i, 0], rows[i, 1], rows[j, 0], rows[j, 1]
    det = a * d - b * c
    ok = np.abs(det) > 1e-12
    safe = np.where(ok, det, 1.0)
    # Cramer's rule for each pair of lines that meet
    vertices = np.column_stack([(rhs[i] * d - b * rhs[j]) / safe,
                                (a * rhs[j] - rhs[i] * c) / safe])[ok]
    candidates = np.vstack([feet, vertices])
    feasible = np.all(candidates @ rows.T <= bound, axis=1)
    if not feasible.any():
        return None
    candidates = candidates[feasible]
    return candidates[np.argmin(np.sum((candidates - point) ** 2, axis=1))]
