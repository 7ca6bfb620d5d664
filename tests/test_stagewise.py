"""Helpers of the parity tests (tests/test_registry.py loops them over every solver), and
the low-level formulations' own checks.

Problems are built so that they are feasible, and (by the ``violated`` slots) so that the
slacks must be active, and (by a far reference) so that the wheel-speed bounds are.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_casadi.base.model import wheel_matrix
from mpc_casadi.bench import problems as problems_
from mpc_casadi.bench.problems import random_problem
from mpc_casadi.problem.structure import MpcSettings, MpcStructure, StepData
from mpc_casadi.solvers.factory import FunctionMpc, make_problem
from mpc_casadi.solvers.opti import OptiMpc
from mpc_casadi.solvers.registry import UnsupportedSolverError
from mpc_casadi.solvers.stagewise import StagewiseProblem

SETTINGS = MpcSettings()
TOL = 1e-6
#: How far DAQP's answers miss a constraint when a slack is active: with s_p = 1e9 the dual
#: system is ill-conditioned (7e-5 seen on an acceleration row, in-process and compiled
#: alike, in both DAQP layouts; docs/codegen.md). With inactive slacks: TOL.
ACTIVE_SLACK_TOL = 1e-4


def violation_tol(slack: np.ndarray) -> float:
    return ACTIVE_SLACK_TOL if np.any(slack > TOL) else TOL


@cache
def opti(n: int, m: int, accel: bool = True, velocity: str = "linear") -> OptiMpc:
    return OptiMpc(MpcStructure(n, velocity, accel, m, "daqp"))


@cache
def lowlevel(n: int, m: int, solver: str, layout: str | None, accel: bool = True,
             velocity: str = "linear") -> FunctionMpc:
    """The in-process step of a low-level layout (None: the solver's compiled default)."""
    return FunctionMpc.of(make_problem(MpcStructure(n, velocity, accel, m, solver), layout))


def wheel_bound_active(data: StepData, u: np.ndarray) -> bool:
    s = SETTINGS
    w = np.einsum("nij,nj->ni", wheel_matrix(data.theta, s.epsilon, s.wheel_radius,
                                             s.wheel_distance), u)
    return bool(np.any(np.abs(w) > s.omega_max - 1e-6))


problems = st.builds(
    dict, seed=st.integers(0, 2**32 - 1), n=st.integers(2, 8), m=st.integers(0, 3),
    violated=st.booleans(), far=st.booleans())


def violation_and_cost(data: StepData, res, accel: bool = True,
                       velocity: str = "linear") -> tuple[float, float]:
    return problems_.violation_and_cost(data, res, SETTINGS, accel, velocity)


def assert_agrees_or_is_better(got, ref, viol, cost, viol_ref, cost_ref) -> None:
    """The first inputs agree, or the reference's answer is the worse one: it misses the
    constraints, or ours meets them at a lower cost (DAQP's answer on the sparse and Opti
    forms can stop short of the optimum when a slack is active)."""
    tol = 1e-5 if np.any(ref.slack > 1e-6) else TOL
    if np.max(np.abs(got.u[0] - ref.u[0])) <= tol:
        return
    # With an active slack (s_p = 1e9) inputs can differ beyond 1e-5 at costs equal to the
    # solvers' relative accuracy: then ours must be no worse than that (seen: 7e-6).
    assert viol_ref > TOL or (viol <= violation_tol(got.slack)
                              and cost < cost_ref * (1 + 1e-5))


@pytest.mark.parametrize("accel,velocity", [(False, "linear"), (True, "none"), (False, "none")])
@given(problem=problems)
@settings(max_examples=10)
def test_constraint_families_can_be_switched_off(accel, velocity, problem):
    data = random_problem(**problem)
    n, m = problem["n"], problem["m"]
    ref = opti(n, m, accel, velocity).solve(SETTINGS, data)
    got = lowlevel(n, m, "daqp", "positions", accel, velocity).solve(SETTINGS, data)
    assert got.success
    if ref.success:
        assert_agrees_or_is_better(got, ref, *violation_and_cost(data, got, accel, velocity),
                                   *violation_and_cost(data, ref, accel, velocity))


def test_random_problems_exercise_active_slacks_and_wheel_bounds():
    """The generator does produce what the parity tests claim to cover."""
    n, m = 6, 3
    slack_active = wheel_active = 0
    for seed in range(20):
        data = random_problem(seed, n, m, violated=True, far=False)
        res = opti(n, m).solve(SETTINGS, data)
        assert res.success
        slack_active += bool(np.any(res.slack > 1e-3))
        data = random_problem(seed, n, m, violated=False, far=True)
        res = opti(n, m).solve(SETTINGS, data)
        assert res.success
        wheel_active += wheel_bound_active(data, res.u)
    assert slack_active >= 15 and wheel_active >= 15


def test_quadratic_velocity_is_refused_by_the_qp_layouts():
    with pytest.raises(ValueError, match="not a QP"):
        StagewiseProblem(MpcStructure(4, "quadratic", True, 1, "daqp"), "sparse")
    with pytest.raises(UnsupportedSolverError, match="second-order cone"):
        make_problem(MpcStructure(4, "quadratic", True, 1, "daqp"), "positions")


def test_hpipm_needs_the_ocp_layout():
    with pytest.raises(UnsupportedSolverError, match="layouts ocp, not 'sparse'"):
        make_problem(MpcStructure(4, "linear", True, 1, "hpipm"), "sparse")
