"""The MPC QP with the predicted positions as decision variables (the compiled default).

Variables ``z = [dx_1..dx_N, dy_1..dy_N, s_1..s_m]`` with ``d_i = xi(k+i) - xi(k)``; the
inputs are differences, ``u_i = (d_{i+1} - d_i) / tau`` (``d_0 = 0``). Why this choice:

* the Hessian is tridiagonal in each coordinate, so its Cholesky factor R is bidiagonal;
* every constraint row touches at most six positions and one slack (a jerk row: four
  positions of one coordinate).

DAQP turns a QP into a least-distance problem with ``M = A R^-1``. Its own update forms M
densely, O(m n^2), which was most of the step (and cubic in N) in the condensed layout.
With this layout the generated step (:mod:`mpc_casadi.codegen.hot`) never forms M:
every product with it goes through the short rows of A, the bidiagonal R and H^-1
(``codegen/hot_ldp.c``); it keeps R while the weights stay the same, hot-starts DAQP from
the previous working set, and refines the answer on the working set's KKT system.

Cost and constraints are those of :class:`~.opti.OptiMpc` term by term. The QP
data are plain SX expressions: O(N) nonzeros, so the generated C stays short at any N.
"""

from __future__ import annotations

import casadi as ca

from ..problem.parameters import (
    jerk_rows,
    linear_velocity_rows,
    parameter_size,
    u_ref_symbolic,
    unpack_symbolic,
)
from ..problem.structure import MpcStructure
from . import registry

#: Bounds standing in for "no bound" (DAQP's own infinity is 1e30).
BIG = 1e30

#: Newton steps on the KKT system of the solver's working set after each solve. With
#: s_p = 1e9 and an active slack, DAQP's least-distance form leaves u(k) up to ~1e-6 off;
#: after two steps compiled and in-process agree to 4e-14 on 2,600 random problems (one
#: step: 5e-10, and rows missed by 5e-10). The generated step does the same.
REFINE_STEPS = 2

#: The generated step checks its refined answer against every row: after a hot start
#: DAQP's factors can be too inaccurate for the refinement, or its working set's exact
#: answer can miss a row (seen: rows missed by 7e-7, u(k) 4e-7 off). When a row is missed
#: by more than RECHECK_TOL (in DAQP's unit-row units), DAQP goes on from a fresh
#: factorization of the working set and the missed rows, at most RECHECK_ROUNDS times.
RECHECK_TOL = 1e-10
RECHECK_ROUNDS = 2


class PositionsProblem:
    """QP data ``p -> (H, f, A, lb, ub)`` and the answer ``(p, z) -> (U, X, S)``.

    The QP is ``min 0.5 z'Hz + f'z`` s.t. ``lb <= A z <= ub`` (the slack bounds are rows of
    A too). ``to_function`` solves it in-process with DAQP through ``casadi.conic``, the
    cross-check of the generated hot-started step.
    """

    layout = "positions"

    def __init__(self, structure: MpcStructure, solver: str = "daqp",
                 options: dict | None = None):
        if structure.quadratic_velocity:
            raise ValueError("the quadratic velocity constraint is not a QP; use the Opti form")
        self.structure = structure
        self.solver = solver
        self.options = registry.low_level_options(solver) | (options or {})
        n, m = structure.horizon, structure.n_slots
        p = ca.SX.sym("p", parameter_size(structure))
        P = unpack_symbolic(structure, p)
        dx, dy, s = ca.SX.sym("dx", n), ca.SX.sym("dy", n), ca.SX.sym("s", m)
        z = ca.vertcat(dx, dy, s)
        tau = P["tau"]
        d = [ca.SX.zeros(2)] + [ca.vertcat(dx[i], dy[i]) for i in range(n)]
        xi = [P["xi0"] + di for di in d]
        u = [(d[i + 1] - d[i]) / tau for i in range(n)]
        ref = P["ref"]
        cost = 0
        for i in range(1, n + 1):
            cost += (P["s"] if i == n else P["q"]) * ca.sumsqr(xi[i] - ref[i])
        for i in range(n):
            cost += P["r"] * ca.sumsqr(u[i] - u_ref_symbolic(P, i))
        if m:
            cost += P["slack_weight"] * ca.sumsqr(s)

        g, lbg, ubg = [], [], []
        # shift[r]: the row whose state (active or not) last step best guesses row r's now,
        # the same constraint one stage later; the hot start uses it.
        shift: list[int] = []

        def family(rows, lo, hi):
            start, width = len(shift), rows[0].numel()
            for i, row in enumerate(rows):
                g.append(row)
                lbg.append(lo[i] if isinstance(lo, list) else lo)
                ubg.append(hi[i] if isinstance(hi, list) else hi)
                nxt = min(i + 1, len(rows) - 1)
                shift.extend(range(start + nxt * width, start + (nxt + 1) * width))

        if structure.linear_velocity:
            speed = [linear_velocity_rows(P, i, BIG) for i in range(n)]
            family([a @ u[i] for i, (a, _, _) in enumerate(speed)],
                   [lo for _, lo, _ in speed], [hi for _, _, hi in speed])
        if structure.acceleration_constraints:
            family([u[i] - (P["u_last"] if i == 0 else u[i - 1]) for i in range(n)],
                   ca.repmat(-P["du_max"], 2, 1), ca.repmat(P["du_max"], 2, 1))
        if structure.jerk_constraints:
            family([jerk_rows(P, u, i) for i in range(n)],
                   ca.repmat(-P["ddu_max"], 2, 1), ca.repmat(P["ddu_max"], 2, 1))
        for j in range(m):
            family([ca.dot(P["h"][j][i], xi[i]) - P["dl"][j][i] * s[j] for i in range(1, n + 1)],
                   -BIG, [P["l"][j][i] - P["dl"][j][i] for i in range(1, n + 1)])
        if m:
            g.append(s)
            lbg.append(ca.SX.zeros(m))
            ubg.append(ca.SX.ones(m))
            shift.extend(range(len(shift), len(shift) + m))
        self.shift = tuple(shift)
        g, lbg, ubg = ca.vertcat(*g), ca.vertcat(*lbg), ca.vertcat(*ubg)

        H, grad = ca.hessian(cost, z)
        A = ca.jacobian(g, z)
        zero = ca.SX.zeros(z.numel())
        f, g0 = ca.substitute(grad, z, zero), ca.substitute(g, z, zero)
        self.n_z, self.n_g = z.numel(), g.numel()
        self.qp_data = ca.Function("mpc_qp_data", [p], [H, f, A, lbg - g0, ubg - g0],
                                   ["p"], ["H", "f", "A", "lb", "ub"], {"cse": True})
        self.recover = ca.Function(
            "mpc_recover", [p, z], [ca.horzcat(*u), ca.horzcat(*xi), s],
            ["p", "z"], ["U", "X", "S"], {"cse": True})

    def to_function(self, name: str = "mpc_step") -> ca.Function:
        """``p -> (U (2, N), X (2, N+1), S (m,))`` solved in-process by ``casadi.conic``.

        The solver's answer is refined (:data:`REFINE_STEPS`) on the KKT system of the
        rows its multipliers mark active, solved by CasADi's sparse QR.
        """
        shapes = {"h": self.qp_data.sparsity_out(0), "a": self.qp_data.sparsity_out(2)}
        qp = ca.conic("mpc_qp", self.solver, shapes, self.options)
        p = ca.MX.sym("p", self.qp_data.size1_in(0))
        h, f, a, lb, ub = self.qp_data(p)
        sol = qp(h=h, g=f, a=a, lba=lb, uba=ub)
        z, lam = sol["x"], sol["lam_a"]
        active = lam != 0
        bound = ca.if_else(lam > 0, ub, lb)  # elementwise on same-shaped vectors
        # Active rows as equalities, inactive rows as lam_i = 0.
        kkt = ca.blockcat([[h, a.T], [ca.diag(active) @ a, -ca.diag(1 - active)]])
        rhs = ca.vertcat(-f, active * bound)
        x = ca.vertcat(z, lam)
        for _ in range(REFINE_STEPS):
            x = x + ca.solve(kkt, rhs - kkt @ x, "qr")
        refined = x[:self.n_z]
        # Keep the solver's answer should the system be singular (it is not at an optimum
        # with independent active rows, which DAQP keeps).
        ok = ca.sum1(ca.fabs(refined - z)) <= 1e-3  # False for NaN, unlike mmax
        z = ca.if_else(ok, refined, z)
        return ca.Function(name, [p], list(self.recover(p, z)), ["p"], ["U", "X", "S"])
