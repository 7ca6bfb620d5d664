"""The MPC of :mod:`mpc_casadi.mpc` as low-level ``casadi.qpsol`` problems (OCP, sparse).

The positions layout, the default for DAQP, is in :mod:`mpc_casadi.positions`, the
condensed one in :mod:`mpc_casadi.condensed`; :func:`make_problem` picks the builder of
a layout.

Same description (:class:`MpcStructure`), same runtime inputs (:class:`MpcSettings`,
:class:`StepData`, one parameter vector), same answer as :class:`OptiMpc`, but laid out
for speed and for structure-exploiting solvers:

* simple bounds are bounds (``lbx``/``ubx``), not rows of the constraint matrix;
* variables are ordered stage by stage, ``[x_0 u_0 x_1 u_1 ... x_N]``, and constraints as
  ``[gap_0 con_0 gap_1 con_1 ... con_N]`` with ``gap_k = A x_k + B u_k - x_{k+1}``: the
  OCP structure HPIPM's CasADi interface needs (dimensions passed explicitly);
* the stage state is ``x_k = (xi(k), u(k-1), s)``: carrying the last input makes the
  acceleration constraint a stage constraint, and carrying the obstacle slacks as constant
  states (``s_{k+1} = s_k``) keeps one slack per obstacle, as in the Opti form, without a
  variable shared by all stages (which would break the stage structure). ``u(k-1)`` is
  left out when acceleration constraints are off.

Cost and constraints are those of :class:`OptiMpc` term by term: stage costs
q||xi(k+i) - ref||^2 + r||u - f u_ref||^2, terminal s||xi(k+N) - ref||^2, slack penalty s_p||s||^2
(on stage 0, where s is bounded to [0, 1]); wheel speeds omega_min <= A(theta_i) u_i <=
omega_max; |u_i - u_{i-1}| <= du_max; h . xi(k+i) - dl s <= l - dl for i = 1..N.
The quadratic velocity constraint is not a QP: structures using it keep the Opti form.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np

from .mpc import (
    MpcSettings,
    MpcStructure,
    StepData,
    StepResult,
    _unpack_symbolic,
    pack_parameters,
    parameter_size,
    wheel_matrix_symbolic,
)

#: QP plugins the stage-wise form is used with; each can be generated to C by CasADi.
STAGEWISE_SOLVERS = ("hpipm", "daqp", "osqp", "qrqp")

#: Bound standing in for "no bound" (HPIPM replaces infinities by its ``inf`` option anyway).
_INF = np.inf


def solver_options(solver: str) -> dict:
    """Options that make each plugin accurate enough for a 1e-6 parity check, and quiet."""
    common = {"error_on_fail": True, "print_time": False}
    if solver == "hpipm":
        # ``inf`` replaces infinite bounds; the OCP layout works relative to xi(k), so every
        # real bound is far below it. The default 1e8 stalls the IPM at its iteration limit.
        # Residuals of 1e-8 missed u(k) by 1.2e-6 with a barely active slack (1.5e-9);
        # 1e-10 is out of reach on some problems.
        tol = 1e-9
        return common | {"inf": 1e3, "hpipm": {
            "mode": "robust", "iter_max": 100, "res_g_max": tol, "res_b_max": tol,
            "res_d_max": tol, "res_m_max": tol}}
    if solver == "osqp":
        return common | {"osqp": {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 40000,
                                  "polish": True, "verbose": False}, "warm_start_primal": True}
    if solver == "daqp":
        # With s_p = 1e9 the slack columns of DAQP's M = A R^-1 are ~1e-5 of the others:
        # - primal_tol (default 1e-6, on unit rows) stopped with u(k) 1.5e-6 off the exact
        #   answer on steps with a barely active slack;
        # - zero_tol (default 1e-11) took two obstacle rows that differ only in their slack
        #   entries for linearly dependent, and stopped 0.15 % above the optimal cost
        #   (IPOPT and Opti's DAQP agreed on the lower one; seed 487 of the parity test).
        # The generated step (codegen/hot.py) uses the same settings.
        return common | {"daqp": {"primal_tol": 1e-8, "zero_tol": 1e-15}}
    if solver == "qrqp":
        return common | {"print_iter": False, "print_header": False, "max_iter": 200}
    return common


@dataclass(frozen=True)
class StageDims:
    """Sizes of the stage-wise problem."""

    horizon: int
    nx: int
    """State size (xi, u_last if carried, slacks)."""
    nu: int
    ng: tuple[int, ...]
    """General (non-dynamic) constraints per stage 0..N."""
    carry_input: bool


def stage_dims(structure: MpcStructure) -> StageDims:
    n, m = structure.horizon, structure.n_slots
    carry = structure.acceleration_constraints
    nx = 2 + (2 if carry else 0) + m
    per_stage = (2 if structure.linear_velocity else 0) + (2 if carry else 0)
    ng = tuple([per_stage] + [per_stage + m] * (n - 1) + [m])
    return StageDims(n, nx, 2, ng, carry)


Layout = Literal["ocp", "sparse", "condensed", "positions"]

#: Layout each plugin gets by default: HPIPM needs the OCP structure; DAQP (dense, needs a
#: positive definite Hessian) gets the positions layout, which its generated hot-started
#: step exploits (docs/codegen.md has the measurements against the condensed one); the
#: sparse solvers get the compact sparse form (no lifted copies).
DEFAULT_LAYOUT: dict[str, Layout] = {"hpipm": "ocp", "daqp": "positions", "osqp": "sparse",
                                     "qrqp": "sparse"}


def _u_ref(P, k: int):
    """The reference's own velocity over step k, scaled by the feedforward share."""
    return P["feedforward"] * (P["ref"][k + 1] - P["ref"][k]) / P["tau"]


class _Builder:
    """Collects variables, bounds, cost and constraints in order."""

    def __init__(self):
        self.w, self.lbx, self.ubx = [], [], []
        self.g, self.lbg, self.ubg = [], [], []
        self.cost = 0
        self.size = 0

    def var(self, name: str, n: int, lo=-_INF, hi=_INF):
        v = ca.MX.sym(name, n)
        self.w.append(v)
        self.lbx.append(lo if isinstance(lo, ca.MX) else ca.DM.ones(n) * lo)
        self.ubx.append(hi if isinstance(hi, ca.MX) else ca.DM.ones(n) * hi)
        index = np.arange(self.size, self.size + n)
        self.size += n
        return v, index

    def con(self, expr, lo, hi):
        n = expr.numel()
        self.g.append(expr)
        self.lbg.append(lo if isinstance(lo, ca.MX) else ca.DM.ones(n) * lo)
        self.ubg.append(hi if isinstance(hi, ca.MX) else ca.DM.ones(n) * hi)


class StagewiseProblem:
    """Builds the qpsol problem and the step Function ``p -> (U, X, S)`` of one structure.

    ``layout="ocp"``: stage-wise with lifted states (HPIPM); ``layout="sparse"``: variables
    ``[u_0 xi_1 u_1 xi_2 ... xi_N, s]`` with xi(k) substituted by its value.
    """

    def __init__(self, structure: MpcStructure, solver: str | None = None,
                 options: dict | None = None, layout: Layout | None = None):
        if structure.quadratic_velocity:
            raise ValueError("the quadratic velocity constraint is not a QP; use the Opti form")
        self.structure = structure
        self.solver = solver or structure.solver
        if self.solver not in STAGEWISE_SOLVERS:
            raise ValueError(f"solver {self.solver!r} is not one of {STAGEWISE_SOLVERS}")
        self.layout: Layout = layout or DEFAULT_LAYOUT[self.solver]
        if self.solver == "hpipm" and self.layout != "ocp":
            raise ValueError("HPIPM needs the 'ocp' layout")
        self.dims = stage_dims(structure)
        self.p = ca.MX.sym("p", parameter_size(structure))
        P = _unpack_symbolic(structure, self.p)
        b = _Builder()
        if self.layout == "ocp":
            self._ocp(b, P)
        elif self.layout == "sparse":
            self._sparse(b, P)
        else:
            raise ValueError("the condensed layout is built by make_problem (CondensedProblem)")
        wv, gv = ca.vertcat(*b.w), ca.vertcat(*b.g)
        opts = solver_options(self.solver)
        if self.solver == "hpipm":
            n, d = structure.horizon, self.dims
            opts |= {"N": n, "nx": [d.nx] * (n + 1), "nu": [2] * n + [0], "ng": list(d.ng)}
        opts |= options or {}
        self.qp = ca.qpsol("mpc_qp", self.solver,
                           {"x": wv, "p": self.p, "f": b.cost, "g": gv}, opts)
        self.bounds = ca.Function(
            "mpc_bounds", [self.p],
            [ca.vertcat(*b.lbx), ca.vertcat(*b.ubx), ca.vertcat(*b.lbg), ca.vertcat(*b.ubg)])
        self.constraint_function = ca.Function("mpc_g", [wv, self.p], [gv, b.cost])
        self.n_w = wv.numel()

    def _stage_terms(self, b: _Builder, P, k: int, u, last, xi, slack) -> None:
        """Stage-k constraints shared by the layouts (xi = xi(k), last = u(k-1))."""
        s = self.structure
        n, m = s.horizon, s.n_slots
        if k < n and s.linear_velocity:
            a = wheel_matrix_symbolic(P["theta"][k], P["epsilon"], P["wheel_radius"],
                                      P["wheel_distance"])
            b.con(a @ u, ca.repmat(P["omega_min"], 2, 1), ca.repmat(P["omega_max"], 2, 1))
        if k < n and s.acceleration_constraints:
            b.con(u - last, ca.repmat(-P["du_max"], 2, 1), ca.repmat(P["du_max"], 2, 1))
        if k >= 1:
            for j in range(m):
                b.con(ca.dot(P["h"][j][k], xi) - P["dl"][j][k] * slack[j], -_INF,
                      P["l"][j][k] - P["dl"][j][k])

    def _ocp(self, b: _Builder, P) -> None:
        s, d = self.structure, self.dims
        n, m, nx = s.horizon, s.n_slots, d.nx
        carry = d.carry_input
        # Positions relative to xi(k): bounded by the distance travelled over the horizon.
        origin = P["xi0"]
        P = dict(P, ref=[r - origin for r in P["ref"]],
                 l=[ca.vertcat(*[P["l"][j][k] - ca.dot(P["h"][j][k], origin)
                                 for k in range(n + 1)]) for j in range(m)])
        zero = ca.DM.zeros(2)
        lo0 = ca.vertcat(zero, *([P["u_last"]] if carry else []), ca.DM.zeros(m))
        hi0 = ca.vertcat(zero, *([P["u_last"]] if carry else []), ca.DM.ones(m))
        x, ix = b.var("x0", nx, lo0, hi0)
        self.index_x, self.index_u = [ix[:2]], []
        self.index_s = ix[nx - m:]
        for k in range(n + 1):
            xi, slack = x[0:2], x[nx - m:nx]
            last = x[2:4] if carry else None
            b.cost += (P["s"] if k == n else P["q"]) * ca.sumsqr(xi - P["ref"][k])
            if k == 0 and m:
                b.cost += P["slack_weight"] * ca.sumsqr(slack)
            if k == n:
                self._stage_terms(b, P, k, None, last, xi, slack)
                break
            u, iu = b.var(f"u{k}", 2)
            self.index_u.append(iu)
            b.cost += P["r"] * ca.sumsqr(u - _u_ref(P, k))
            nxt, ixn = b.var(f"x{k + 1}", nx)
            self.index_x.append(ixn[:2])
            # gap_k first, then con_k: the row order HPIPM's interface expects
            b.con(ca.vertcat(xi + P["tau"] * u, *([u] if carry else []), slack) - nxt, 0, 0)
            self._stage_terms(b, P, k, u, last, xi, slack)
            x = nxt

    def _sparse(self, b: _Builder, P) -> None:
        s = self.structure
        n, m = s.horizon, s.n_slots
        self.index_x, self.index_u = [None], []
        us, xis = [], [P["xi0"]]
        for k in range(n):
            u, iu = b.var(f"u{k}", 2)
            xi, ix = b.var(f"xi{k + 1}", 2)
            us.append(u)
            xis.append(xi)
            self.index_u.append(iu)
            self.index_x.append(ix)
        slack, self.index_s = b.var("s", m, 0.0, 1.0)
        for k in range(n + 1):
            xi = xis[k]
            if k >= 1:
                b.cost += (P["s"] if k == n else P["q"]) * ca.sumsqr(xi - P["ref"][k])
            if k < n:
                b.cost += P["r"] * ca.sumsqr(us[k] - _u_ref(P, k))
                b.con(xi + P["tau"] * us[k] - xis[k + 1], 0, 0)
            last = (P["u_last"] if k == 0 else us[k - 1]) if k < n else None
            self._stage_terms(b, P, k, us[k] if k < n else None, last, xi, slack)
        if m:
            b.cost += P["slack_weight"] * ca.sumsqr(slack)

    def to_function(self, name: str = "mpc_step") -> ca.Function:
        """``p -> (U (2, N), X (2, N+1), S (m,))``, the same signature as the Opti form."""
        p = ca.MX.sym("p", self.p.numel())
        lbx, ubx, lbg, ubg = self.bounds(p)
        w = self.qp(p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)["x"]
        P = _unpack_symbolic(self.structure, p)
        U = ca.horzcat(*[w[iu.tolist()] for iu in self.index_u])
        shift = P["xi0"] if self.layout == "ocp" else 0
        X = ca.horzcat(*[P["xi0"] if ix is None else w[ix.tolist()] + shift
                         for ix in self.index_x])
        S = w[self.index_s.tolist()] if self.structure.n_slots else ca.MX(0, 1)
        # cse: common subexpressions once, which keeps the generated C short
        return ca.Function(name, [p], [U, X, S], ["p"], ["U", "X", "S"], {"cse": True})


def make_problem(structure: MpcStructure, solver: str | None = None,
                 options: dict | None = None, layout: Layout | None = None):
    """The low-level problem of ``structure`` in ``layout`` (default: the solver's)."""
    solver = solver or structure.solver
    if structure.velocity_constraints not in ("linear", "none", "quadratic", "both"):
        raise ValueError(f"velocity constraints {structure.velocity_constraints!r} are not "
                         "in the low-level formulation")
    layout = layout or DEFAULT_LAYOUT.get(solver)
    if layout == "positions":
        from .positions import PositionsProblem

        if solver != "daqp":
            raise ValueError(f"solver {solver!r} does not take the positions layout")
        return PositionsProblem(structure, solver, solver_options(solver) | (options or {}))
    if layout == "condensed":
        from .condensed import CondensedProblem

        if solver not in STAGEWISE_SOLVERS or solver == "hpipm":
            raise ValueError(f"solver {solver!r} does not take the condensed layout")
        return CondensedProblem(structure, solver, solver_options(solver) | (options or {}))
    return StagewiseProblem(structure, solver, options, layout)


class StagewiseMpc:
    """In-process backend on the stage-wise QP; same interface as :class:`OptiMpc`."""

    def __init__(self, structure: MpcStructure, solver: str | None = None,
                 options: dict | None = None, layout: Layout | None = None):
        self.structure = structure
        self.problem = make_problem(structure, solver, options, layout)
        self.solver = self.problem.solver
        self._step = self.problem.to_function()

    def solve(self, settings: MpcSettings, data: StepData) -> StepResult:
        p = pack_parameters(self.structure, settings, data)
        try:
            U, X, S = self._step(p)
        except RuntimeError as err:
            return failed_result(self.structure, str(err))
        return result_from_arrays(self.structure, U, X, S, True, "solved")


def failed_result(structure: MpcStructure, status: str) -> StepResult:
    n, m = structure.horizon, structure.n_slots
    return StepResult(np.full((n, 2), np.nan), np.full((n + 1, 2), np.nan), np.full(m, np.nan),
                      False, status.splitlines()[-1][:200] if status else "failed")


def result_from_arrays(structure: MpcStructure, U, X, S, success: bool, status: str):
    n, m = structure.horizon, structure.n_slots
    u = np.asarray(U, float).T.reshape(n, 2)
    xi = np.asarray(X, float).T.reshape(n + 1, 2)
    slack = np.asarray(S, float).ravel() if m else np.zeros(0)
    finite = bool(np.all(np.isfinite(u)) and np.all(np.isfinite(xi)))
    return StepResult(u, xi, slack, success and finite, status)
