"""The command limiter's geometry: the exact projection of a 2-D command onto the polygon
of its linear limits, and scaling into the wheel limits (controller.py,
``Controller._limit``; the C step's ``project`` mirrors it)."""

from __future__ import annotations

import numpy as np


def into_wheels(u: np.ndarray, a: np.ndarray, bound: float) -> np.ndarray:
    """u scaled towards zero until both wheel speeds a @ u are within +-bound [rad/s]."""
    worst = float(np.max(np.abs(a[:, 0] * u[0] + a[:, 1] * u[1])))  # the C's sums
    return u * (bound / worst) if worst > bound else u


def _normalised(rows: np.ndarray, rhs: np.ndarray, tol: float):
    scale = np.linalg.norm(rows, axis=1)
    rows, rhs = rows / scale[:, None], rhs / scale
    return rows, rhs, rhs + tol * (1 + np.abs(rhs))


def _vertices(rows: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Where each pair of (normalised) lines meets, for the pairs that do (K, 2)."""
    i, j = np.triu_indices(len(rows), 1)
    a, b, c, d = rows[i, 0], rows[i, 1], rows[j, 0], rows[j, 1]
    det = a * d - b * c
    ok = np.abs(det) > 1e-12
    safe = np.where(ok, det, 1.0)
    # Cramer's rule for each pair of lines that meet
    return np.column_stack([(rhs[i] * d - b * rhs[j]) / safe,
                            (a * rhs[j] - rhs[i] * c) / safe])[ok]


def project_onto_polygon(point: np.ndarray, rows: np.ndarray, rhs: np.ndarray,
                         tol: float = 1e-12) -> np.ndarray | None:
    """Euclidean projection of a 2-D point onto {x : rows @ x <= rhs}, or None if empty.

    In 2-D the projection is the point itself, the foot on one edge line, or a vertex
    (two lines meeting): every candidate is tried at once and the closest feasible one
    kept (vectorised: this runs every control step).
    """
    rows, rhs, bound = _normalised(rows, rhs, tol)
    if np.all(rows @ point <= bound):
        return point
    feet = point - (rows @ point - rhs)[:, None] * rows
    candidates = np.vstack([feet, _vertices(rows, rhs)])
    feasible = np.all(candidates @ rows.T <= bound, axis=1)
    if not feasible.any():
        return None
    candidates = candidates[feasible]
    return candidates[np.argmin(np.sum((candidates - point) ** 2, axis=1))]


def polygon_minima(directions: np.ndarray, rows: np.ndarray, rhs: np.ndarray,
                   tol: float = 1e-12) -> np.ndarray | None:
    """The least of d . x over the bounded polygon {x : rows @ x <= rhs} for each row d
    of ``directions`` (K, 2) -> (K,), or None if the polygon is empty. A bounded polygon's
    minimum is at a vertex, so the vertices are all it looks at."""
    rows, rhs, bound = _normalised(rows, rhs, tol)
    vertices = _vertices(rows, rhs)
    vertices = vertices[np.all(vertices @ rows.T <= bound, axis=1)]
    if not len(vertices):
        return None
    # the C's sums (no fused multiply-add, which a matrix product may use)
    values = (directions[:, 0, None] * vertices[None, :, 0]
              + directions[:, 1, None] * vertices[None, :, 1])
    return np.min(values, axis=1)
