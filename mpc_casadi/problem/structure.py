"""The tracking MPC of thesis Chapter 3 as data, split the acados way.

* :class:`MpcStructure` - what is baked into a solver: horizon N, which constraint families
  exist, how many half-plane slots, which solver plugin and layout. Hashable; a solver is
  built once per structure.
* :class:`MpcSettings` - weights, sampling time and limits: runtime data, never baked in.
* :class:`StepData` - what changes every step: current P position, reference window,
  predicted headings, last applied input, half-plane constraints.
* :class:`StepResult` - a solver's answer.

Settings and step data travel as one parameter vector (:mod:`.parameters`), so every
solver's step is a plain CasADi Function ``p -> (U, X, S)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

VelocityConstraints = Literal["linear", "quadratic", "both", "polygon", "none"]
"""``linear``: wheel speeds (Eq. 3.50-3.58); ``quadratic``: ||u|| <= v_max (Eq. 3.45);
``both``; ``polygon``: the disc replaced by an inscribed regular polygon; ``none``."""

Layout = Literal["auto", "opti", "positions", "condensed", "sparse", "ocp"]
"""How the QP is laid out for the solver (docs/codegen.md): ``opti`` the ``casadi.Opti``
form (:mod:`mpc_casadi.solvers.opti`); ``positions``, ``condensed``, ``sparse``, ``ocp``
the low-level forms of :mod:`mpc_casadi.solvers`; ``auto`` the solver's default."""

#: The per-stage speed bound that binds nothing [m/s]: far above any wheel's, and finite,
#: as the compiled solvers want their bounds.
NO_SPEED_LIMIT = 1e3


@dataclass(frozen=True)
class MpcStructure:
    """Everything that fixes the shape of the optimisation problem."""

    horizon: int = 20
    """N [steps]."""
    velocity_constraints: VelocityConstraints = "linear"
    """Velocity constraint family (Eq. 3.45 quadratic, Eq. 3.58 linear)."""
    acceleration_constraints: bool = True
    """Whether input variations are bounded (Eq. 3.65-3.66)."""
    n_slots: int = 3
    """Number of half-plane constraint slots; unused slots are inactive, not removed."""
    solver: str = "daqp"
    """CasADi plugin name, one of :data:`mpc_casadi.solvers.registry.SOLVERS`."""
    polygon_sides: int = 16
    """m of the inscribed m-gon replacing ||u|| <= v_max (``polygon`` velocity constraints)."""
    layout: Layout = "auto"
    """The QP's layout; ``auto``: the solver's default (the registry's first that fits)."""
    jerk_constraints: bool = False
    """Whether the second differences of the inputs are bounded, |u(k+i) - 2 u(k+i-1) +
    u(k+i-2)| <= ddu_max per component (docs/algorithm.md, "Jerk constraints")."""

    @property
    def linear_velocity(self) -> bool:
        return self.velocity_constraints in ("linear", "both")

    @property
    def quadratic_velocity(self) -> bool:
        return self.velocity_constraints in ("quadratic", "both")

    @property
    def polygon_velocity(self) -> bool:
        return self.velocity_constraints == "polygon"


@dataclass(frozen=True)
class MpcSettings:
    """Runtime numbers of the MPC; changing them never rebuilds a solver."""

    q: float = 1.0
    """Tracking weight, Q = q I."""
    r: float = 5.0
    """Input weight, R = r I."""
    s: float = 9.67
    """Terminal weight, S = s I."""
    slack_weight: float = 1e9
    """s_p."""
    tau: float = 0.2
    """Sampling time [s]."""
    epsilon: float = 0.2
    """Distance of P ahead of the axle [m]."""
    wheel_radius: float = 0.36
    """R [m]."""
    wheel_distance: float = 0.65
    """d [m]."""
    omega_min: float = -0.55 / 0.36
    """Lower wheel-speed bound [rad/s]."""
    omega_max: float = 0.55 / 0.36
    """Upper wheel-speed bound [rad/s]."""
    du_max: float = 0.1
    """Largest change of each component of u between consecutive steps [m/s]."""
    v_max: float = 0.55
    """Bound of ||u|| for the quadratic velocity constraints [m/s]."""
    v_reverse: float = 0.55
    """Largest backward speed of the axle centre [m/s] (linear velocity constraints); at
    -v_min or above it adds nothing to the wheel-speed bounds."""
    feedforward: float = 1.0
    """Share of the reference's own velocity in the input cost, r ||u - f u_ref||^2:
    1 tracks a moving reference without lag, 0 is Eq. 3.29 as printed."""
    ddu_max: float = 2.94 * 0.2**2
    """Largest second difference of each component of u, j_max tau^2 [m/s] (the jerk
    rows, when the structure has them; docs/algorithm.md, "Jerk constraints")."""


@dataclass(frozen=True)
class StepData:
    """Per-step inputs. Shapes use N = horizon and M = n_slots."""

    xi0: np.ndarray
    """Current position of P (2,) [m]."""
    ref: np.ndarray
    """Reference xi_ref(k..k+N) (N+1, 2) [m]."""
    theta: np.ndarray
    """Predicted headings theta(k..k+N-1) (N,) [rad] for the wheel-speed constraints."""
    u_last: np.ndarray
    """Input applied at the previous step (2,) [m/s]."""
    h: np.ndarray
    """Half-plane normals (M, N+1, 2): h . xi(k+i) <= l - dl (1 - s)."""
    l: np.ndarray
    """Half-plane offsets (M, N+1) [m]."""
    dl: np.ndarray
    """Slack-relaxable margins Delta l (M, N+1) [m] (Eq. 3.75)."""
    u_last2: np.ndarray | None = None
    """Input applied two steps before (2,) [m/s], for the jerk rows; None is taken as
    ``u_last`` (no acceleration before the step)."""
    v_forward: np.ndarray | None = None
    """Largest forward speed of the axle at each stage (N,) [m/s], for the linear velocity
    rows (control/proximity.py: slower past people); None is :data:`NO_SPEED_LIMIT`."""
    v_backward: np.ndarray | None = None
    """Largest backward speed of the axle at each stage (N,) [m/s], beside ``v_reverse``;
    None is :data:`NO_SPEED_LIMIT`."""

    def __post_init__(self) -> None:
        if self.u_last2 is None:
            object.__setattr__(self, "u_last2", self.u_last)
        for name in ("v_forward", "v_backward"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.full(len(self.theta), NO_SPEED_LIMIT))


@dataclass(frozen=True)
class StepResult:
    """The optimiser's answer for one step."""

    u: np.ndarray
    """Planned inputs (N, 2) [m/s]."""
    xi: np.ndarray
    """Predicted positions of P (N+1, 2) [m]."""
    slack: np.ndarray
    """Slacks (M,) in [0, 1]."""
    success: bool
    """The solver reported success."""
    status: str
    """The solver's return status."""

    @classmethod
    def failed(cls, structure: MpcStructure, status: str) -> StepResult:
        """A failed answer: NaN everywhere, the status's last line."""
        n, m = structure.horizon, structure.n_slots
        status = status.splitlines()[-1][:200] if status else "failed"
        return cls(np.full((n, 2), np.nan), np.full((n + 1, 2), np.nan), np.full(m, np.nan),
                   False, status)

    @classmethod
    def from_arrays(cls, structure: MpcStructure, U, X, S, success: bool,
                    status: str) -> StepResult:
        """From the step Function's column-major outputs U (2, N), X (2, N+1), S (M,);
        a non-finite answer is never a success."""
        n, m = structure.horizon, structure.n_slots
        u = np.asarray(U, float).T.reshape(n, 2)
        xi = np.asarray(X, float).T.reshape(n + 1, 2)
        slack = np.asarray(S, float).ravel() if m else np.zeros(0)
        finite = bool(np.all(np.isfinite(u)) and np.all(np.isfinite(xi))
                      and np.all(np.isfinite(slack)))
        return cls(u, xi, slack, success and finite, status)
