"""The MPC of :mod:`.opti` as low-level ``casadi.qpsol`` problems: the ``ocp`` and ``sparse``
layouts.

The positions layout, the default for DAQP, is in :mod:`.positions`, the condensed one in
:mod:`.condensed`; :func:`mpc_casadi.solvers.factory.make_problem` picks the builder of a
layout.

Same description (:class:`~mpc_casadi.problem.structure.MpcStructure`), same runtime
inputs (settings and step data in one parameter vector), same answer as
:class:`~.opti.OptiMpc`, but laid out for speed and for structure-exploiting solvers:

* simple bounds are bounds (``lbx``/``ubx``), not rows of the constraint matrix;
* variables are ordered stage by stage, ``[x_0 u_0 x_1 u_1 ... x_N]``, and constraints as
  ``[gap_0 con_0 gap_1 con_1 ... con_N]`` with ``gap_k = A x_k + B u_k - x_{k+1}``: the
  OCP structure HPIPM's CasADi interface needs (dimensions passed explicitly);
* the stage state is ``x_k = (xi(k), u(k-1), s)``: carrying the last input makes the
  acceleration constraint a stage constraint, and carrying the obstacle slacks as constant
  states (``s_{k+1} = s_k``) keeps one slack per obstacle, as in the Opti form, without a
  variable shared by all stages (which would break the stage structure). ``u(k-1)`` is
  left out when acceleration and jerk constraints are off; with the jerk rows the state
  carries ``u(k-2)`` too, ``x_k = (xi(k), u(k-1), u(k-2), s)``.

Cost and constraints are those of :class:`~.opti.OptiMpc` term by term: stage costs
q||xi(k+i) - ref||^2 + r||u - f u_ref||^2, terminal s||xi(k+N) - ref||^2, slack penalty s_p||s||^2
(on stage 0, where s is bounded to [0, 1]); wheel speeds omega_min <= A(theta_i) u_i <=
omega_max; |u_i - u_{i-1}| <= du_max; |u_i - 2 u_{i-1} + u_{i-2}| <= ddu_max (jerk);
h . xi(k+i) - dl s <= l - dl for i = 1..N.
The quadratic velocity constraint is not a QP: structures using it keep the Opti form.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..problem.parameters import (
    heading_frame_symbolic,
    linear_velocity_rows,
    parameter_size,
    u_ref_symbolic,
    unpack_symbolic,
)
from ..problem.structure import MpcStructure
from . import registry

#: Bound standing in for "no bound" (HPIPM replaces infinities by its ``inf`` option anyway).
_INF = np.inf


@dataclass(frozen=True)
class StageDims:
    """Sizes of the stage-wise problem."""

    horizon: int
    nx: int
    """State size (xi, u_last if carried, u_last2 if carried, slacks)."""
    nu: int
    ng: tuple[int, ...]
    """General (non-dynamic) constraints per stage 0..N."""
    carry_input: bool
    carry_two: bool = False
    """The input of two steps before is carried too (the jerk rows)."""


def stage_dims(structure: MpcStructure) -> StageDims:
    n, m = structure.horizon, structure.n_slots
    two = structure.jerk_constraints
    carry = structure.acceleration_constraints or two
    nx = 2 + (2 if carry else 0) + (2 if two else 0) + m
    per_stage = ((3 if structure.linear_velocity else 0)
                 + (2 if structure.acceleration_constraints else 0) + (2 if two else 0))
    ng = tuple([per_stage] + [per_stage + m] * (n - 1) + [m])
    return StageDims(n, nx, 2, ng, carry, two)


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

    def __init__(self, structure: MpcStructure, layout: str, solver: str | None = None,
                 options: dict | None = None):
        if structure.quadratic_velocity:
            raise ValueError("the quadratic velocity constraint is not a QP; use the Opti form")
        self.structure = structure
        self.solver = solver or structure.solver
        self.layout = layout
        if self.solver == "hpipm" and self.layout != "ocp":
            raise ValueError("HPIPM needs the 'ocp' layout")
        self.dims = stage_dims(structure)
        self.p = ca.MX.sym("p", parameter_size(structure))
        P = unpack_symbolic(structure, self.p)
        b = _Builder()
        if self.layout == "ocp":
            self._ocp(b, P)
        elif self.layout == "sparse":
            self._sparse(b, P)
        else:
            raise ValueError(f"layout {self.layout!r} is not built here (ocp, sparse)")
        wv, gv = ca.vertcat(*b.w), ca.vertcat(*b.g)
        opts = registry.low_level_options(self.solver)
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

    def _stage_terms(self, b: _Builder, P, k: int, u, last, xi, slack, last2=None) -> None:
        """Stage-k constraints shared by the layouts (xi = xi(k), last = u(k-1),
        last2 = u(k-2))."""
        s = self.structure
        n, m = s.horizon, s.n_slots
        if k < n and s.linear_velocity:
            a, lo, hi = linear_velocity_rows(P, k)
            b.con(a @ u, lo, hi)
        if k < n and s.acceleration_constraints:
            b.con(u - last, ca.repmat(-P["du_max"], 2, 1), ca.repmat(P["du_max"], 2, 1))
        if k < n and s.jerk_constraints:
            b.con(ca.mtimes(heading_frame_symbolic(P["theta"][k]), u - 2 * last + last2),
                  ca.repmat(-P["ddu_max"], 2, 1), ca.repmat(P["ddu_max"], 2, 1))
        if k >= 1:
            for j in range(m):
                b.con(ca.dot(P["h"][j][k], xi) - P["dl"][j][k] * slack[j], -_INF,
                      P["l"][j][k] - P["dl"][j][k])

    def _ocp(self, b: _Builder, P) -> None:
        s, d = self.structure, self.dims
        n, m, nx = s.horizon, s.n_slots, d.nx
        carry, two = d.carry_input, d.carry_two
        # Positions relative to xi(k): bounded by the distance travelled over the horizon.
        origin = P["xi0"]
        P = dict(P, ref=[r - origin for r in P["ref"]],
                 l=[ca.vertcat(*[P["l"][j][k] - ca.dot(P["h"][j][k], origin)
                                 for k in range(n + 1)]) for j in range(m)])
        zero = ca.DM.zeros(2)
        known = ([P["u_last"]] if carry else []) + ([P["u_last2"]] if two else [])
        lo0 = ca.vertcat(zero, *known, ca.DM.zeros(m))
        hi0 = ca.vertcat(zero, *known, ca.DM.ones(m))
        x, ix = b.var("x0", nx, lo0, hi0)
        self.index_x, self.index_u = [ix[:2]], []
        self.index_s = ix[nx - m:]
        for k in range(n + 1):
            xi, slack = x[0:2], x[nx - m:nx]
            last = x[2:4] if carry else None
            last2 = x[4:6] if two else None
            b.cost += (P["s"] if k == n else P["q"]) * ca.sumsqr(xi - P["ref"][k])
            if k == 0 and m:
                b.cost += P["slack_weight"] * ca.sumsqr(slack)
            if k == n:
                self._stage_terms(b, P, k, None, last, xi, slack, last2)
                break
            u, iu = b.var(f"u{k}", 2)
            self.index_u.append(iu)
            b.cost += P["r"] * ca.sumsqr(u - u_ref_symbolic(P, k))
            nxt, ixn = b.var(f"x{k + 1}", nx)
            self.index_x.append(ixn[:2])
            # gap_k first, then con_k: the row order HPIPM's interface expects
            b.con(ca.vertcat(xi + P["tau"] * u, *([u] if carry else []),
                             *([last] if two else []), slack) - nxt, 0, 0)
            self._stage_terms(b, P, k, u, last, xi, slack, last2)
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
                b.cost += P["r"] * ca.sumsqr(us[k] - u_ref_symbolic(P, k))
                b.con(xi + P["tau"] * us[k] - xis[k + 1], 0, 0)
            last = (P["u_last"] if k == 0 else us[k - 1]) if k < n else None
            last2 = ((P["u_last2"] if k == 0 else P["u_last"] if k == 1 else us[k - 2])
                     if k < n else None)
            self._stage_terms(b, P, k, us[k] if k < n else None, last, xi, slack, last2)
        if m:
            b.cost += P["slack_weight"] * ca.sumsqr(slack)

    def to_function(self, name: str = "mpc_step") -> ca.Function:
        """``p -> (U (2, N), X (2, N+1), S (m,))``, the same signature as the Opti form."""
        p = ca.MX.sym("p", self.p.numel())
        lbx, ubx, lbg, ubg = self.bounds(p)
        w = self.qp(p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)["x"]
        P = unpack_symbolic(self.structure, p)
        U = ca.horzcat(*[w[iu.tolist()] for iu in self.index_u])
        shift = P["xi0"] if self.layout == "ocp" else 0
        X = ca.horzcat(*[P["xi0"] if ix is None else w[ix.tolist()] + shift
                         for ix in self.index_x])
        S = w[self.index_s.tolist()] if self.structure.n_slots else ca.MX(0, 1)
        # cse: common subexpressions once, which keeps the generated C short
        return ca.Function(name, [p], [U, X, S], ["p"], ["U", "X", "S"], {"cse": True})
