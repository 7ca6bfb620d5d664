"""The low-level formulations' own checks, and that the drawn problems of the parity
tests (tests/support.py; tests/test_registry.py loops them over every solver) do make the
slacks and the wheel-speed bounds active."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from support import (
    SETTINGS,
    assert_agrees_or_is_better,
    lowlevel,
    opti,
    problems,
    violation_and_cost,
    wheel_bound_active,
)

from mpc_casadi.bench.problems import random_problem
from mpc_casadi.problem.structure import MpcStructure
from mpc_casadi.solvers.factory import make_problem
from mpc_casadi.solvers.registry import UnsupportedSolverError
from mpc_casadi.solvers.stagewise import StagewiseProblem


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
