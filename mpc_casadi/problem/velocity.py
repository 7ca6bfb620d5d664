"""Velocity constraint families (thesis 3.5).

* ``linear`` - wheel speeds within their bounds (Eq. 3.50-3.58), heading predicted: a QP.
* ``quadratic`` - ||u|| <= v_max (Eq. 3.45-3.49): a smooth inequality ``u'u <= v_max^2``
  for NLP solvers, or the second-order cone ``||u||_2 <= v_max`` for a conic solver.
* ``polygon`` - the disc replaced by the inscribed regular m-gon: m half-planes
  n_j . u <= v_max cos(pi/m), n_j = (cos(2 pi j/m), sin(2 pi j/m)). Linear (a QP), never above
  v_max, and it gives up at most a share 1 - cos(pi/m) of the top speed (in the directions of
  the edges' midpoints).
* ``both`` - linear and quadratic together.

Which solver may solve which family is the solver registry's business
(:func:`mpc_casadi.solvers.registry.check_solver`).
"""

from __future__ import annotations

import math

import numpy as np


def needs_cone(velocity_constraints: str) -> bool:
    """Whether the family contains ||u|| <= v_max."""
    return velocity_constraints in ("quadratic", "both")


def polygon_normals(sides: int) -> np.ndarray:
    """Unit outward normals (m, 2) of the inscribed regular m-gon's edges."""
    if sides < 3:
        raise ValueError(f"a polygon needs at least 3 sides, got {sides}")
    angles = 2.0 * np.pi * np.arange(sides) / sides
    return np.column_stack([np.cos(angles), np.sin(angles)])


def polygon_offset(sides: int) -> float:
    """Distance of each edge from the centre, as a share of v_max: cos(pi/m)."""
    return math.cos(math.pi / sides)


def polygon_conservatism(sides: int) -> float:
    """Largest share of top speed the m-gon gives up against the disc: 1 - cos(pi/m)."""
    return 1.0 - polygon_offset(sides)
