"""The controller step: MPC solve, validation, fallback and command limits.

:meth:`Controller.step` is a function of its inputs: the measured pose, the reference
window, the seen obstacles, the map and a :class:`ControllerState` (previous plan, last
applied input, count of consecutive failures), returning a new state. The solver object
it holds keeps no information between calls that changes the answer.

Whatever the solver returns, the command is finite and within the wheel-speed and
acceleration limits: a failed or invalid solution is replaced by the previous plan
shifted one step (at most ``fallback_steps`` times in a row), then by braking within the
acceleration limit.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from ..base.model import point_to_wheels, predict_headings, wheel_matrix
from ..perception.social import PersonalSpace
from ..problem import velocity
from ..problem.structure import MpcSettings, MpcStructure, StepData, StepResult
from . import constraints
from .backends import MpcBackend

#: Tolerance on constraint satisfaction when a solver's answer is checked [relative].
CHECK_TOL = 1e-6


class Outcome(enum.IntEnum):
    """What produced the command of a step."""

    SOLVED = 0
    FALLBACK = 1
    BRAKE = 2


@dataclass(frozen=True)
class ControllerState:
    """What the controller carries from one step to the next."""

    plan: np.ndarray
    """Last accepted input plan (N, 2) [m/s], used to predict headings and positions."""
    u_last: np.ndarray
    """Input applied at the previous step (2,) [m/s]."""
    failures: int = 0
    """Consecutive steps without an accepted solution."""

    @classmethod
    def initial(cls, horizon: int) -> ControllerState:
        return cls(np.zeros((horizon, 2)), np.zeros(2), 0)


@dataclass(frozen=True)
class StepOutput:
    """One controller step."""

    u: np.ndarray
    """Command: velocity of P (2,) [m/s]."""
    wheels: np.ndarray
    """Command as wheel speeds (omega_R, omega_L) [rad/s]."""
    outcome: Outcome
    result: StepResult
    """The solver's raw answer."""
    planes: constraints.HalfPlanes
    """Constraints used."""
    predicted: np.ndarray
    """Predicted positions of P used to place the constraints (N+1, 2)."""


class Controller:
    """MPC with a fixed structure and runtime settings."""

    def __init__(self, *, structure: MpcStructure, settings: MpcSettings,
                 backend: MpcBackend, robot_radius: float, safety_distance: float,
                 fallback_steps: int, use_position_constraints: bool,
                 personal_space: PersonalSpace | None = None):
        """``backend`` solves the MPC (:func:`~mpc_casadi.control.backends.make_backend`);
        robot_radius and safety_distance [m]; fallback_steps: failed solves in a row that
        reuse the previous plan before braking; ``personal_space``: socially-compliant
        obstacle constraints (Eq. 3.82-3.89) instead of tangents."""
        self.structure = structure
        self.settings = settings
        self.backend = backend
        self.fallback_steps = fallback_steps
        self.use_position_constraints = use_position_constraints
        self.planes = constraints.ConstraintParams(
            n_slots=structure.n_slots, horizon=structure.horizon, tau=settings.tau,
            robot_radius=robot_radius, epsilon=settings.epsilon, margin=safety_distance,
            personal_space=personal_space)

    def initial_state(self) -> ControllerState:
        return ControllerState.initial(self.structure.horizon)

    def step(self, state: ControllerState, pose: np.ndarray, xi0: np.ndarray, ref: np.ndarray,
             obstacles: np.ndarray, segments: np.ndarray) -> tuple[StepOutput, ControllerState]:
        """One control step. pose: axle pose (3,); xi0: P (2,); ref: (N+1, 2);
        obstacles: seen obstacles (n, 5) [x, y, vx, vy, r]; segments: walls (m, 2, 2)."""
        st, n = self.settings, self.structure.horizon
        shifted = np.vstack([state.plan[1:], state.plan[-1:]])
        theta = predict_headings(pose[2], shifted, st.tau, st.epsilon)
        predicted = np.vstack([xi0, xi0 + st.tau * np.cumsum(shifted, axis=0)])
        if not self.use_position_constraints:
            obstacles, segments = np.zeros((0, 5)), np.zeros((0, 2, 2))
        planes = constraints.assemble(self.planes, predicted, obstacles, segments)
        data = StepData(np.asarray(xi0, float), np.asarray(ref, float), theta, state.u_last,
                        planes.h, planes.l, planes.dl)
        result = self.backend.solve(st, data)

        if result.success and self._valid(result, data):
            u, plan, outcome, failures = result.u[0], result.u, Outcome.SOLVED, 0
        elif state.failures < self.fallback_steps:
            u, plan, outcome = shifted[0], shifted, Outcome.FALLBACK
            failures = state.failures + 1
        else:
            brake = state.u_last - np.clip(state.u_last, -st.du_max, st.du_max)
            u, plan, outcome = brake, np.tile(brake, (n, 1)), Outcome.BRAKE
            failures = state.failures + 1
        u = self._limit(u, state.u_last, pose[2])
        wheels = np.array(point_to_wheels(u[0], u[1], pose[2], st.epsilon, st.wheel_radius,
                                          st.wheel_distance))
        out = StepOutput(u, wheels, outcome, result, planes, predicted)
        return out, ControllerState(plan, u, failures)

    def _valid(self, r: StepResult, data: StepData) -> bool:
        """Check a solver's answer against the enabled constraints it was asked to meet."""
        st, s = self.settings, self.structure
        if not (np.all(np.isfinite(r.u)) and np.all(np.isfinite(r.xi))
                and np.all(np.isfinite(r.slack))):
            return False
        tol = CHECK_TOL * max(1.0, st.omega_max)
        if s.linear_velocity:
            a = wheel_matrix(data.theta, st.epsilon, st.wheel_radius, st.wheel_distance)
            w = np.einsum("nij,nj->ni", a, r.u)
            if np.any(w > st.omega_max + tol) or np.any(w < st.omega_min - tol):
                return False
        if s.quadratic_velocity and np.any(np.linalg.norm(r.u, axis=1) > st.v_max * (1 + 1e-5)):
            return False
        if s.polygon_velocity:
            normals = velocity.polygon_normals(s.polygon_sides)
            if np.any(r.u @ normals.T > st.v_max * velocity.polygon_offset(s.polygon_sides)
                      + CHECK_TOL):
                return False
        if s.acceleration_constraints:
            du = np.diff(np.vstack([data.u_last, r.u]), axis=0)
            if np.any(np.abs(du) > st.du_max + CHECK_TOL):
                return False
        return bool(np.all(r.slack >= -CHECK_TOL) and np.all(r.slack <= 1 + CHECK_TOL))

    def _limit(self, u: np.ndarray, u_last: np.ndarray, theta: float) -> np.ndarray:
        """The point closest to u that meets both the wheel limits at heading theta and the
        acceleration box around u_last; if no point meets both (the heading changed under
        a fast u_last), u is scaled towards zero into the wheel limits alone (hardware first;
        the wheel set is symmetric about zero, so scaling never leaves it)."""
        st = self.settings
        u = np.where(np.isfinite(u), u, u_last)
        a = wheel_matrix(theta, st.epsilon, st.wheel_radius, st.wheel_distance)
        eye = np.eye(2)
        rows = np.vstack([a, -a, eye, -eye])
        rhs = np.concatenate([np.full(2, st.omega_max), np.full(2, -st.omega_min),
                              u_last + st.du_max, st.du_max - u_last])
        closest = project_onto_polygon(u, rows, rhs)
        if closest is not None:
            return closest
        worst = float(np.max(np.abs(a @ u)))
        bound = min(st.omega_max, -st.omega_min)
        return u * (bound / worst) if worst > bound else u


def project_onto_polygon(point: np.ndarray, rows: np.ndarray, rhs: np.ndarray,
                         tol: float = 1e-12) -> np.ndarray | None:
    """Euclidean projection of a 2-D point onto {x : rows @ x <= rhs}, or None if empty.

    In 2-D the projection is the point itself, the foot on one edge line, or a vertex
    (two lines meeting): every candidate is tried and the closest feasible one kept.
    """
    scale = np.linalg.norm(rows, axis=1)
    rows, rhs = rows / scale[:, None], rhs / scale

    def feasible(x):
        return np.all(rows @ x <= rhs + tol * (1 + np.abs(rhs)))

    if feasible(point):
        return point
    candidates = [point - (rows[i] @ point - rhs[i]) * rows[i] for i in range(len(rows))]
    for i in range(len(rows)):
        for j in range(i + 1, len(rows)):
            m = rows[[i, j]]
            if abs(np.linalg.det(m)) > 1e-12:
                candidates.append(np.linalg.solve(m, rhs[[i, j]]))
    ok = [c for c in candidates if feasible(c)]
    if not ok:
        return None
    return min(ok, key=lambda c: float(np.sum((c - point) ** 2)))
