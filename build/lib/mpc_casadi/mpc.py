"""The tracking MPC of thesis Chapter 3, formulated symbolically with ``casadi.Opti``.

The problem is split the acados way:

* :class:`MpcStructure` - what is baked into a solver: horizon N, which constraint families
  exist, how many half-plane slots, which solver plugin. Hashable; a solver is built once
  per structure.
* :class:`MpcSettings` - weights, sampling time and limits: runtime data, never baked in.
* :class:`StepData` - what changes every step: current P position, reference window,
  predicted headings, last applied input, half-plane constraints.

Settings and step data are packed into one parameter vector (:func:`parameter_layout`),
so the whole MPC step is a plain CasADi Function ``p -> (U, X, S)`` (:meth:`OptiMpc.to_function`).

Decision variables (sparse form, states kept as variables): X = xi(k..k+N) (2 x N+1),
U = u(k..k+N-1) (2 x N), one slack per half-plane slot S (n_slots).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from functools import cache

import casadi as ca
import numpy as np

from . import velocity
from .config import ControllerConfig, RobotConfig, Solver, VelocityConstraints
from .velocity import QP_SOLVERS  # noqa: F401  (re-exported: conic plugins for QPs)

#: sqpmethod over DAQP: both generate C code. Exact Hessian: the quadratic constraint's
#: curvature enters with a non-negative multiplier, so every QP stays strictly convex.
#: Tolerances are absolute: with s_p = 1e9 an active slack puts multipliers near 1e8, and
#: the KKT residuals stall at ~1e-7 (rounding), so tighter ones only hit max_iter.
SQP_OPTIONS = {
    "qpsol": "daqp", "qpsol_options": {"error_on_fail": False},
    "print_header": False, "print_iteration": False, "print_status": False,
    "tol_pr": 1e-6, "tol_du": 1e-5, "max_iter": 50, "error_on_fail": False,
}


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
    solver: Solver = "daqp"
    """CasADi plugin name."""
    polygon_sides: int = 16
    """m of the inscribed m-gon replacing ||u|| <= v_max (``polygon`` velocity constraints)."""

    @classmethod
    def from_config(cls, controller: ControllerConfig) -> MpcStructure:
        return cls(
            horizon=controller.horizon,
            velocity_constraints=controller.velocity_constraints,
            acceleration_constraints=controller.acceleration_constraints,
            n_slots=controller.max_obstacle_constraints,
            solver=controller.solver,
            polygon_sides=controller.polygon_sides,
        )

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
    feedforward: float = 1.0
    """Share of the reference's own velocity in the input cost, r ||u - f u_ref||^2:
    1 tracks a moving reference without lag, 0 is Eq. 3.29 as printed."""

    @classmethod
    def from_config(cls, robot: RobotConfig, controller: ControllerConfig, s: float) -> MpcSettings:
        return cls(
            q=controller.Q,
            r=controller.R,
            s=s,
            slack_weight=controller.slack_weight,
            tau=controller.tau,
            epsilon=robot.epsilon,
            wheel_radius=robot.wheel_radius,
            wheel_distance=robot.wheel_distance,
            omega_min=robot.v_min / robot.wheel_radius,
            omega_max=robot.v_max / robot.wheel_radius,
            du_max=robot.a_max * controller.tau,
            v_max=robot.v_max,
            feedforward=1.0 if controller.feedforward else 0.0,
        )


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


@cache  # called every step by pack_parameters; a structure's layout never changes
def parameter_layout(structure: MpcStructure) -> dict[str, tuple[int, tuple[int, ...]]]:
    """Offsets and shapes of each named block in the flat parameter vector."""
    n, m = structure.horizon, structure.n_slots
    shapes: dict[str, tuple[int, ...]] = {f.name: () for f in fields(MpcSettings)}
    shapes.update(
        xi0=(2,), ref=(n + 1, 2), theta=(n,), u_last=(2,), h=(m, n + 1, 2), l=(m, n + 1),
        dl=(m, n + 1),
    )
    layout, offset = {}, 0
    for name, shape in shapes.items():
        layout[name] = (offset, shape)
        offset += int(np.prod(shape, dtype=int))
    return layout


def parameter_size(structure: MpcStructure) -> int:
    off, shape = list(parameter_layout(structure).values())[-1]
    return off + int(np.prod(shape, dtype=int))


def pack_parameters(structure: MpcStructure, settings: MpcSettings, data: StepData) -> np.ndarray:
    """Flatten settings and step data into the parameter vector (row-major blocks)."""
    p = np.empty(parameter_size(structure))
    for name, (off, shape) in parameter_layout(structure).items():
        value = getattr(settings, name) if not shape else getattr(data, name)
        value = np.asarray(value, dtype=float)
        if value.shape != shape:
            raise ValueError(f"step data {name!r} has shape {value.shape}, expected {shape}")
        p[off : off + value.size] = value.ravel()
    return p


def _unpack_symbolic(structure: MpcStructure, p: ca.MX) -> dict[str, object]:
    """Symbolic views of the parameter blocks: scalars, vectors and lists of rows."""
    out: dict[str, object] = {}
    for name, (off, shape) in parameter_layout(structure).items():
        size = int(np.prod(shape, dtype=int))
        flat = p[off : off + size]
        if len(shape) <= 1:
            out[name] = flat
        elif len(shape) == 2:  # rows of a row-major matrix, each a column vector
            out[name] = [flat[i * shape[1] : (i + 1) * shape[1]] for i in range(shape[0])]
        else:
            out[name] = [
                [flat[(j * shape[1] + i) * shape[2] : (j * shape[1] + i + 1) * shape[2]]
                 for i in range(shape[1])]
                for j in range(shape[0])
            ]
    return out


def wheel_matrix_symbolic(theta, epsilon, wheel_radius, wheel_distance):
    """Eq. 3.55 as a CasADi expression."""
    c, s = ca.cos(theta), ca.sin(theta)
    k = wheel_distance / epsilon
    return ca.vertcat(
        ca.horzcat(2 * c - k * s, 2 * s + k * c), ca.horzcat(2 * c + k * s, 2 * s - k * c)
    ) / (2 * wheel_radius)


class OptiMpc:
    """The MPC problem of one :class:`MpcStructure`, solved in-process by ``casadi.Opti``."""

    def __init__(self, structure: MpcStructure, solver_options: dict | None = None):
        self.structure = structure
        n, m = structure.horizon, structure.n_slots
        velocity.check_solver(structure.velocity_constraints, structure.solver)
        velocity.check_available(structure.solver)
        conic = velocity.is_conic(structure.solver)  # QP, or SOC when quadratic
        opti = ca.Opti("conic") if conic else ca.Opti()
        self.opti = opti
        self.p = opti.parameter(parameter_size(structure))
        self.X = opti.variable(2, n + 1)
        self.U = opti.variable(2, n)
        P = _unpack_symbolic(structure, self.p)
        if m and structure.solver in velocity.SOC_SOLVERS:
            # A first-order conic solver fails on a cost weight like s_p = 1e9: optimise
            # sigma = sqrt(s_p) s instead, whose weight is 1 (same problem).
            self.S = opti.variable(m) / ca.sqrt(P["slack_weight"])
        else:
            self.S = opti.variable(m) if m else ca.MX(0, 1)
        X, U, S = self.X, self.U, self.S

        cost = 0
        for i in range(n):
            u_ref = P["feedforward"] * (P["ref"][i + 1] - P["ref"][i]) / P["tau"]
            cost += P["q"] * ca.sumsqr(X[:, i] - P["ref"][i]) + P["r"] * ca.sumsqr(U[:, i] - u_ref)
        cost += P["s"] * ca.sumsqr(X[:, n] - P["ref"][n])
        if m:
            cost += P["slack_weight"] * ca.sumsqr(S)
        opti.minimize(cost)

        opti.subject_to(X[:, 0] == P["xi0"])
        for i in range(n):
            opti.subject_to(X[:, i + 1] == X[:, i] + P["tau"] * U[:, i])
            if structure.linear_velocity:
                a = wheel_matrix_symbolic(
                    P["theta"][i], P["epsilon"], P["wheel_radius"], P["wheel_distance"]
                )
                opti.subject_to(opti.bounded(P["omega_min"], a @ U[:, i], P["omega_max"]))
            if structure.quadratic_velocity and conic:  # a second-order cone (Eq. 3.45)
                opti.subject_to(ca.norm_2(U[:, i]) <= P["v_max"])
            elif structure.quadratic_velocity:  # Eq. 3.48, smooth for NLP solvers
                opti.subject_to(ca.sumsqr(U[:, i]) <= P["v_max"] ** 2)
            if structure.polygon_velocity:
                sides = structure.polygon_sides
                opti.subject_to(ca.DM(velocity.polygon_normals(sides)) @ U[:, i]
                                <= P["v_max"] * velocity.polygon_offset(sides))
            if structure.acceleration_constraints:
                prev = P["u_last"] if i == 0 else U[:, i - 1]
                opti.subject_to(opti.bounded(-P["du_max"], U[:, i] - prev, P["du_max"]))
        for j in range(m):
            for i in range(1, n + 1):  # xi(k) is fixed: constraining it only adds infeasibility
                h = P["h"][j][i]
                opti.subject_to(ca.dot(h, X[:, i]) <= P["l"][j][i] - P["dl"][j][i] * (1 - S[j]))
        if m:
            opti.subject_to(opti.bounded(0, S, 1))

        # A failure is reported through stats (success); the controller then falls back.
        # With error_on_fail, CasADi would also print the whole problem to stdout.
        options = {"print_time": False, "error_on_fail": False}
        if structure.solver == "ipopt":
            options.update({"ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-9})
        elif structure.solver == "osqp":
            options.update(
                # s_p = 1e9 makes the QP badly scaled: OSQP needs many iterations (seen
                # here: > 20000 on some random problems) unless rho adapts often.
                {"osqp.eps_abs": 1e-9, "osqp.eps_rel": 1e-9, "osqp.max_iter": 200000,
                 "osqp.adaptive_rho_interval": 25, "osqp.polish": True, "osqp.verbose": False}
            )
        elif structure.solver == "sqpmethod":
            options.update(SQP_OPTIONS)
        elif structure.solver == "superscs":
            options.update({"superscs.eps": 1e-6, "superscs.verbose": 0,
                            "superscs.max_iters": 5000, "error_on_fail": False})
        options.update(solver_options or {})
        opti.solver(structure.solver, options)

    def solve(self, settings: MpcSettings, data: StepData) -> StepResult:
        """Solve one step; never raises on solver failure (``success`` tells)."""
        self.opti.set_value(self.p, pack_parameters(self.structure, settings, data))
        try:
            sol = self.opti.solve_limited()
            stats = self.opti.stats()
            success = bool(stats.get("success", False))
            status = str(stats.get("return_status", ""))
            u = np.atleast_2d(sol.value(self.U)).reshape(2, -1).T
            xi = np.atleast_2d(sol.value(self.X)).reshape(2, -1).T
            slack = np.atleast_1d(sol.value(self.S)) if self.structure.n_slots else np.zeros(0)
        except RuntimeError as err:
            n, m = self.structure.horizon, self.structure.n_slots
            nan = np.full
            return StepResult(nan((n, 2), np.nan), nan((n + 1, 2), np.nan), nan(m, np.nan),
                              False, str(err).splitlines()[-1][:200])
        return StepResult(u, xi, slack, success, status)

    def to_function(self, name: str = "mpc_step") -> ca.Function:
        """The whole step as a CasADi Function ``p -> (U, X, S)``."""
        return self.opti.to_function(name, [self.p], [self.U, self.X, self.S], ["p"],
                                     ["U", "X", "S"])
