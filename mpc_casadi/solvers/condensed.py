"""The condensed MPC QP built from matrix expressions, for dense solvers such as DAQP.

States are eliminated: with T the block lower-triangular matrix of 2x2 identities
(cumulative sums), the inputs are u = c_u + L v and the positions xi(k+1..k+N) =
a + tau T L v, where v are the decision variables: the input increments u_i - u_{i-1}
when acceleration constraints are on (L = T, c_u = u(k-1) repeated, and the acceleration
limits become simple bounds |v| <= du_max), the inputs themselves otherwise (L = I).
The jerk rows, when on, are general rows on v: the second differences of u.
The slacks s (one per half-plane slot) complete z = [v; s].

The QP data are written as products of small constant matrices with the runtime
parameters (``casadi.conic`` takes H, g, A as inputs), not as the Jacobians of an
unrolled expression graph: the generated C stays a few hundred lines of sparse matrix
products at any horizon instead of tens of thousands of scalar lines.

Cost and constraints are exactly those of :class:`~.opti.OptiMpc`.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..problem.parameters import (
    heading_frame_symbolic,
    linear_velocity_rows,
    parameter_size,
    unpack_symbolic,
)
from ..problem.structure import MpcStructure
from . import registry


class CondensedProblem:
    """The condensed QP of one structure and its step Function ``p -> (U, X, S)``."""

    layout = "condensed"

    def __init__(self, structure: MpcStructure, solver: str | None = None,
                 options: dict | None = None):
        if structure.quadratic_velocity:
            raise ValueError("the quadratic velocity constraint is not a QP; use the Opti form")
        self.structure = structure
        self.solver = solver or structure.solver
        self.options = registry.low_level_options(self.solver) | (options or {})
        n, m = structure.horizon, structure.n_slots
        self.increments = structure.acceleration_constraints
        cum = np.kron(np.tril(np.ones((n, n))), np.eye(2))
        self._T = ca.DM(ca.sparsify(ca.DM(cum)))
        self._L = self._T if self.increments else ca.DM.eye(2 * n)
        self._G = ca.DM(ca.sparsify(ca.DM(cum @ (cum if self.increments else np.eye(2 * n)))))
        self._GtG = ca.mtimes(self._G.T, self._G)
        self._LtL = ca.mtimes(self._L.T, self._L)
        # Second differences of the inputs, u_i - 2 u_{i-1} + u_{i-2}, on v (the jerk rows):
        # u_{-1} and u_{-2} enter as offsets.
        second = np.eye(2 * n) - 2 * np.eye(2 * n, k=-2) + np.eye(2 * n, k=-4)
        self._J = ca.DM(ca.sparsify(ca.mtimes(ca.DM(second), self._L)))
        self._second = ca.DM(ca.sparsify(ca.DM(second)))
        self.n_z = 2 * n + m
        self._build_qp_data()

    def _build_qp_data(self) -> None:
        s = self.structure
        n, m = s.horizon, s.n_slots
        p = ca.MX.sym("p", parameter_size(s))
        P = unpack_symbolic(s, p)
        tau = P["tau"]
        ref = ca.vertcat(*P["ref"])  # xi_ref(k..k+N), stacked
        c_u = ca.repmat(P["u_last"], n, 1) if self.increments else ca.DM.zeros(2 * n)
        a = ca.repmat(P["xi0"], n, 1) + tau * ca.mtimes(self._T, c_u)
        weights = ca.vertcat(ca.repmat(P["q"], 2 * (n - 1), 1), ca.repmat(P["s"], 2, 1))
        u_ref = P["feedforward"] / tau * (ref[2:] - ref[:-2])
        G, L = self._G, self._L
        # H is a weighted sum of constant matrices: q G'G over all steps, (s - q) for the
        # terminal one, r L'L; only the scalars are runtime (no matrix product per call).
        g_last = G[-2:, :]
        h_v = 2 * (tau**2 * (P["q"] * self._GtG + (P["s"] - P["q"]) * ca.mtimes(g_last.T, g_last))
                   + P["r"] * self._LtL)
        g_v = 2 * (tau * ca.mtimes(G.T, weights * (a - ref[2:]))
                   + P["r"] * ca.mtimes(L.T, c_u - u_ref))
        H = ca.diagcat(h_v, 2 * P["slack_weight"] * ca.MX.eye(m)) if m else h_v
        g = ca.vertcat(g_v, ca.DM.zeros(m))

        rows, lba, uba = [], [], []
        if s.linear_velocity:
            speed = [linear_velocity_rows(P, i) for i in range(n)]
            wheel = ca.diagcat(*[a for a, _, _ in speed])
            rows.append(ca.horzcat(ca.mtimes(wheel, L), ca.MX(wheel.size1(), m)))
            offset = ca.mtimes(wheel, c_u)
            lba.append(ca.vertcat(*[lo for _, lo, _ in speed]) - offset)
            uba.append(ca.vertcat(*[hi for _, _, hi in speed]) - offset)
        if s.jerk_constraints:
            first = ca.vertcat(-2 * P["u_last"] + P["u_last2"], P["u_last"])
            offset = ca.mtimes(self._second, c_u) + ca.vertcat(first[:min(4, 2 * n)],
                                                               ca.DM.zeros(max(0, 2 * n - 4)))
            # along and across each stage's predicted heading (parameters.jerk_rows)
            frame = ca.diagcat(*[heading_frame_symbolic(P["theta"][i]) for i in range(n)])
            rows.append(ca.horzcat(ca.mtimes(frame, self._J), ca.MX(2 * n, m)))
            offset = ca.mtimes(frame, offset)
            lba.append(-P["ddu_max"] - offset)
            uba.append(P["ddu_max"] - offset)
        if m:
            # Row (j, i) is h_j(i) . xi(k+i) - dl_j(i) s_j <= l_j(i) - dl_j(i), i = 1..N.
            hm = ca.vertcat(*[ca.diagcat(*[P["h"][j][i].T for i in range(1, n + 1)])
                              for j in range(m)])
            dl = ca.vertcat(*[P["dl"][j][1:] for j in range(m)])
            l_ = ca.vertcat(*[P["l"][j][1:] for j in range(m)])
            slack_cols = ca.diagcat(*[P["dl"][j][1:] for j in range(m)])
            rows.append(ca.horzcat(tau * ca.mtimes(hm, G), -slack_cols))
            lba.append(-ca.inf * ca.DM.ones(n * m))
            uba.append(l_ - dl - ca.mtimes(hm, a))
        A = ca.vertcat(*rows) if rows else ca.MX(0, self.n_z)
        if self.increments:
            lbv, ubv = -P["du_max"] * ca.DM.ones(2 * n), P["du_max"] * ca.DM.ones(2 * n)
        else:
            lbv, ubv = -ca.inf * ca.DM.ones(2 * n), ca.inf * ca.DM.ones(2 * n)
        lbz = ca.vertcat(lbv, ca.DM.zeros(m))
        ubz = ca.vertcat(ubv, ca.DM.ones(m))
        self.p = p
        self._data = dict(h=H, g=g, a=A, lba=ca.vertcat(*lba) if lba else ca.MX(0, 1),
                          uba=ca.vertcat(*uba) if uba else ca.MX(0, 1), lbx=lbz, ubx=ubz)
        self._a = a
        self._c_u = c_u
        self.qp = ca.conic("mpc_qp", self.solver,
                           {"h": H.sparsity(), "a": A.sparsity()}, self.options)

    def to_function(self, name: str = "mpc_step") -> ca.Function:
        """``p -> (U (2, N), X (2, N+1), S (m,))``, the same signature as the Opti form."""
        s = self.structure
        n, m = s.horizon, s.n_slots
        z = self.qp(**self._data)["x"]
        v = z[: 2 * n]
        u = self._c_u + ca.mtimes(self._L, v)
        P = unpack_symbolic(s, self.p)
        X = ca.horzcat(P["xi0"], ca.reshape(self._a + P["tau"] * ca.mtimes(self._G, v), 2, n))
        U = ca.reshape(u, 2, n)
        S = z[2 * n:] if m else ca.MX(0, 1)
        return ca.Function(name, [self.p], [U, X, S], ["p"], ["U", "X", "S"], {"cse": True})
