"""The tracking MPC of thesis Chapter 3, formulated symbolically with ``casadi.Opti``.

The readable reference formulation: every low-level layout (:mod:`.positions`,
:mod:`.stagewise`, :mod:`.condensed`) is the same problem term by term, and the parity
tests hold them against this one. The step is a plain CasADi Function ``p -> (U, X, S)``
(:meth:`OptiMpc.to_function`), which :mod:`mpc_casadi.codegen` can also generate to C.

Decision variables (sparse form, states kept as variables): X = xi(k..k+N) (2 x N+1),
U = u(k..k+N-1) (2 x N), one slack per half-plane slot S (n_slots).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..problem import velocity
from ..problem.parameters import (
    jerk_rows,
    linear_velocity_rows,
    pack_parameters,
    parameter_size,
    u_ref_symbolic,
    unpack_symbolic,
)
from ..problem.structure import MpcSettings, MpcStructure, StepData, StepResult
from . import registry
from .registry import Kind


class OptiMpc:
    """The MPC problem of one :class:`MpcStructure`, solved in-process by ``casadi.Opti``."""

    layout = "opti"

    def __init__(self, structure: MpcStructure, options: dict | None = None):
        self.structure = structure
        self.solver = structure.solver
        n, m = structure.horizon, structure.n_slots
        registry.check_solver(structure.velocity_constraints, structure.solver)
        registry.check_available(structure.solver)
        entry = registry.info(structure.solver)
        conic = entry.kind is not Kind.NLP  # QP, or SOC when quadratic
        opti = ca.Opti("conic") if conic else ca.Opti()
        self.opti = opti
        self.p = opti.parameter(parameter_size(structure))
        self.X = opti.variable(2, n + 1)
        self.U = opti.variable(2, n)
        P = unpack_symbolic(structure, self.p)
        if m and entry.kind is Kind.SOC:
            # A first-order conic solver fails on a cost weight like s_p = 1e9: optimise
            # sigma = sqrt(s_p) s instead, whose weight is 1 (same problem).
            self.S = opti.variable(m) / ca.sqrt(P["slack_weight"])
        else:
            self.S = opti.variable(m) if m else ca.MX(0, 1)
        X, U, S = self.X, self.U, self.S

        cost = 0
        for i in range(n):
            cost += (P["q"] * ca.sumsqr(X[:, i] - P["ref"][i])
                     + P["r"] * ca.sumsqr(U[:, i] - u_ref_symbolic(P, i)))
        cost += P["s"] * ca.sumsqr(X[:, n] - P["ref"][n])
        if m:
            cost += P["slack_weight"] * ca.sumsqr(S)
        if entry.kind is Kind.SOC:
            # casadi's SuperSCS interface puts 1/2 x'Hx in an epigraph variable t >= 1/2 x'Hx
            # and also bounds t >= 1: where the optimum's quadratic part is below 1 (xi(k) and
            # the reference near the origin) it returns another point, "solved" (seen: u(k)
            # 0.1 off; min x^2/2 - x gave x = 1.41). A free variable of its own cost
            # (pad - 1.5)^2 puts 2.25 into that part at the optimum, which stays the same.
            pad = opti.variable()
            cost += (pad - 1.5) ** 2
        opti.minimize(cost)

        opti.subject_to(X[:, 0] == P["xi0"])
        for i in range(n):
            opti.subject_to(X[:, i + 1] == X[:, i] + P["tau"] * U[:, i])
            if structure.linear_velocity:
                a, lo, hi = linear_velocity_rows(P, i)
                opti.subject_to(opti.bounded(lo, a @ U[:, i], hi))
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
            if structure.jerk_constraints:
                jerk = jerk_rows(P, [U[:, j] for j in range(i + 1)], i)
                opti.subject_to(opti.bounded(-P["ddu_max"], jerk, P["ddu_max"]))
        for j in range(m):
            for i in range(1, n + 1):  # xi(k) is fixed: constraining it only adds infeasibility
                h = P["h"][j][i]
                opti.subject_to(ca.dot(h, X[:, i]) <= P["l"][j][i] - P["dl"][j][i] * (1 - S[j]))
        if m:
            opti.subject_to(opti.bounded(0, S, 1))

        # A failure is reported through stats (success); the controller then falls back.
        # With error_on_fail, CasADi would also print the whole problem to stdout.
        opti.solver(structure.solver, {"print_time": False, "error_on_fail": False,
                                       **entry.opti_options, **(options or {})})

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
            return StepResult.failed(structure=self.structure, status=str(err))
        return StepResult(u, xi, slack, success, status)

    def to_function(self, name: str = "mpc_step") -> ca.Function:
        """The whole step as a CasADi Function ``p -> (U, X, S)``."""
        return self.opti.to_function(name, [self.p], [self.U, self.X, self.S], ["p"],
                                     ["U", "X", "S"])
