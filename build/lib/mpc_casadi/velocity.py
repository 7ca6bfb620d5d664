"""Velocity constraint families and which solver can handle which (thesis 3.5, issue 5).

* ``linear`` - wheel speeds within their bounds (Eq. 3.50-3.58), heading predicted: a QP.
* ``quadratic`` - ||u|| <= v_max (Eq. 3.45-3.49). Written as the quadratic inequality
  ``u'u <= v_max^2`` for NLP solvers (IPOPT, SQP), or as the second-order cone
  ``||u||_2 <= v_max`` for a conic plugin that really handles cones.
* ``polygon`` - the disc replaced by the inscribed regular m-gon: m half-planes
  n_j . u <= v_max cos(pi/m), n_j = (cos(2 pi j/m), sin(2 pi j/m)). Linear (a QP), never above
  v_max, and it gives up at most a share 1 - cos(pi/m) of the top speed (in the directions of
  the edges' midpoints).
* ``both`` - linear and quadratic together.

Some CasADi conic plugins accept a cone constraint and drop it without a word (OSQP does:
with v_max = 0.5 it returns the unconstrained ||u|| = 1.28); most others raise an unclear
"does not support psd constraints". :func:`check_solver` refuses every such pairing up front
with one line.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import UserError

#: Conic plugins that solve QPs (linear constraints only).
QP_SOLVERS = ("daqp", "osqp", "qrqp", "hpipm")
#: Conic plugins that handle second-order cones: superscs (checked here, in the casadi
#: wheel); gurobi and cplex when CasADi finds their licensed libraries (not checked here).
SOC_SOLVERS = ("superscs", "gurobi", "cplex")
#: NLP plugins: the quadratic constraint is a smooth inequality for them.
NLP_SOLVERS = ("ipopt", "sqpmethod")
#: NLP plugins CasADi can generate C code for (over a code-generating QP solver).
CODEGEN_NLP_SOLVERS = ("sqpmethod",)


class UnsupportedSolverError(UserError):
    """A solver that cannot handle the requested velocity constraints."""


def needs_cone(velocity_constraints: str) -> bool:
    """Whether the family contains ||u|| <= v_max."""
    return velocity_constraints in ("quadratic", "both")


def is_conic(solver: str) -> bool:
    """Whether the plugin is a CasADi conic solver (``Opti('conic')``)."""
    return solver in QP_SOLVERS or solver in SOC_SOLVERS


def check_solver(velocity_constraints: str, solver: str) -> None:
    """Raise :class:`UnsupportedSolverError` (one line) if ``solver`` cannot solve the family."""
    if solver not in QP_SOLVERS + SOC_SOLVERS + NLP_SOLVERS:
        raise UnsupportedSolverError(f"solver: unknown solver {solver!r}")
    if needs_cone(velocity_constraints) and solver not in SOC_SOLVERS + NLP_SOLVERS:
        handles = ", ".join(NLP_SOLVERS + SOC_SOLVERS[:1])
        raise UnsupportedSolverError(
            f"solver: {solver!r} does not support the second-order cone ||u|| <= v_max that "
            f"velocity_constraints: {velocity_constraints} needs (a QP solver ignores or "
            f"rejects cones); use one of: {handles}")


def check_available(solver: str) -> None:
    """Raise :class:`UnsupportedSolverError` if this CasADi build lacks the plugin."""
    import casadi as ca

    found = ca.has_conic(solver) if is_conic(solver) else ca.has_nlpsol(solver)
    if not found:
        raise UnsupportedSolverError(f"solver {solver!r} is not available in this CasADi build")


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
