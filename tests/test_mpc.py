"""The MPC's answers on random problems: constraints hold, slack behaves, solvers agree."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mpc_casadi.base.model import wheel_matrix
from mpc_casadi.problem.structure import MpcSettings, MpcStructure, StepData
from mpc_casadi.solvers.opti import OptiMpc

N, M = 8, 3
# Eq. 3.29 as printed (no feedforward): random references jump, their velocity is meaningless.
SETTINGS = MpcSettings(feedforward=0.0)


@cache
def solver(solver="daqp", velocity="linear", accel=True, slots=M) -> OptiMpc:
    return OptiMpc(MpcStructure(N, velocity, accel, slots, solver))


def random_problem(seed: int, feasible_margin: bool = True, slots: int = M) -> StepData:
    """A problem where U = 0, S = 0 is feasible (so the QP is), with random everything."""
    rng = np.random.default_rng(seed)
    xi0 = rng.uniform(-5, 5, 2)
    ref = xi0 + np.cumsum(rng.uniform(-0.3, 0.3, (N + 1, 2)), axis=0) + rng.uniform(-3, 3, 2)
    theta = rng.uniform(-np.pi, np.pi, N)
    u_last = rng.uniform(-SETTINGS.du_max, SETTINGS.du_max, 2)
    h = rng.normal(size=(slots, N + 1, 2))
    h /= np.linalg.norm(h, axis=2, keepdims=True)
    dl = rng.uniform(0.0, 0.5, (slots, N + 1))
    gap = rng.uniform(0.0, 1.0, (slots, N + 1)) if feasible_margin else 0.0
    l = np.einsum("jik,k->ji", h, xi0) + dl + gap
    return StepData(xi0, ref, theta, u_last, h, l, dl)


def check_first_move(data: StepData, u0: np.ndarray, slack: np.ndarray, tol: float = 1e-6):
    st_ = SETTINGS
    w = wheel_matrix(data.theta[0], st_.epsilon, st_.wheel_radius, st_.wheel_distance) @ u0
    assert np.all(w <= st_.omega_max + tol) and np.all(w >= st_.omega_min - tol)
    assert np.all(np.abs(u0 - data.u_last) <= st_.du_max + tol)
    xi1 = data.xi0 + st_.tau * u0
    lhs = np.einsum("jk,k->j", data.h[:, 1], xi1)
    assert np.all(lhs <= data.l[:, 1] - data.dl[:, 1] * (1 - slack) + tol)
    assert np.all(slack >= -tol) and np.all(slack <= 1 + tol)


@given(st.integers(0, 2**32 - 1))
def test_first_move_satisfies_every_constraint(seed):
    data = random_problem(seed)
    res = solver().solve(SETTINGS, data)
    assert res.success
    check_first_move(data, res.u[0], res.slack)


@given(st.integers(0, 2**32 - 1))
def test_slack_stays_zero_when_feasible_without_it(seed):
    res = solver().solve(SETTINGS, random_problem(seed))
    assert res.success
    assert np.all(res.slack <= 1e-6)


def one_plane(x_line: float, margin: float):
    """Slot 0: x <= x_line - margin (1 - s) at every step; the other slots idle."""
    h, l, dl = np.zeros((M, N + 1, 2)), np.ones((M, N + 1)), np.zeros((M, N + 1))
    h[0, :] = [1.0, 0.0]
    l[0, :] = x_line
    dl[0, :] = margin
    return h, l, dl


def test_slack_becomes_positive_only_when_needed():
    # The robot, at rest, starts inside the margin band of one plane: one step cannot leave
    # it (at most tau * du_max = 2 cm), so only the slack makes the problem feasible.
    base = random_problem(7)
    h, l, dl = one_plane(base.xi0[0] + 0.15, 0.3)
    data = StepData(base.xi0, np.tile(base.xi0 + [1.0, 0.0], (N + 1, 1)), base.theta,
                    np.zeros(2), h, l, dl)
    res = solver().solve(SETTINGS, data)
    assert res.success
    assert res.slack[0] > 0.3
    assert np.all(res.slack[1:] <= 1e-6)  # the idle slots stay idle
    check_first_move(data, res.u[0], res.slack)
    # Same problem with the robot outside the band: slack idle again.
    idle = StepData(data.xi0 - [0.5, 0.0], data.ref, data.theta, data.u_last, h, l, dl)
    res_idle = solver().solve(SETTINGS, idle)
    assert np.all(res_idle.slack <= 1e-6)


def test_contact_line_is_never_relaxed():
    # Starting beyond the contact line itself, no slack can help: the solver must fail.
    base = random_problem(3)
    h, l, dl = one_plane(base.xi0[0] - 0.5, 0.0)
    data = StepData(base.xi0, base.ref, base.theta, np.zeros(2), h, l, dl)
    assert not solver().solve(SETTINGS, data).success


@pytest.mark.parametrize("other", ["osqp", "ipopt"])
@given(seed=st.integers(0, 2**32 - 1))
def test_solvers_agree_on_the_first_move(other, seed):
    data = random_problem(seed)
    a = solver("daqp").solve(SETTINGS, data)
    b = solver(other).solve(SETTINGS, data)
    assert a.success and b.success
    np.testing.assert_allclose(a.u[0], b.u[0], atol=1e-5)


@given(st.integers(0, 2**32 - 1))
def test_quadratic_and_linear_agree_when_neither_binds(seed):
    # Reference close to the robot: small inputs, no velocity constraint active.
    rng = np.random.default_rng(seed)
    data = random_problem(seed)
    ref = data.xi0 + rng.uniform(-0.05, 0.05, (N + 1, 2))
    data = StepData(data.xi0, ref, data.theta, np.zeros(2), data.h, data.l, data.dl)
    lin = solver("ipopt", "linear").solve(SETTINGS, data)
    quad = solver("ipopt", "quadratic").solve(SETTINGS, data)
    assert lin.success and quad.success
    assert np.linalg.norm(lin.u, axis=1).max() < 0.5 * SETTINGS.v_max
    np.testing.assert_allclose(lin.u, quad.u, atol=1e-6)


def test_weights_are_runtime_inputs():
    # One solver, two settings: the answer changes without rebuilding anything.
    data = random_problem(11)
    mpc = solver()
    a = mpc.solve(SETTINGS, data)
    b = mpc.solve(MpcSettings(r=50.0, feedforward=0.0), data)
    assert a.success and b.success
    assert np.linalg.norm(b.u) < np.linalg.norm(a.u)


def test_a_reference_moving_at_constant_speed_is_tracked_exactly():
    # Analytic answer: on the reference, with its velocity feasible, U = u_ref costs nothing.
    v = np.array([0.2, 0.1])
    xi0 = np.array([1.0, 2.0])
    ref = xi0 + SETTINGS.tau * np.arange(N + 1)[:, None] * v
    theta = np.full(N, np.arctan2(v[1], v[0]))
    h, l, dl = np.zeros((M, N + 1, 2)), np.ones((M, N + 1)), np.zeros((M, N + 1))
    data = StepData(xi0, ref, theta, v, h, l, dl)
    exact = solver().solve(MpcSettings(feedforward=1.0), data)
    np.testing.assert_allclose(exact.u, np.tile(v, (N, 1)), atol=1e-7)
    lagging = solver().solve(MpcSettings(feedforward=0.0), data)
    assert np.linalg.norm(lagging.u[0]) < np.linalg.norm(v) - 1e-3  # Eq. 3.29 lags behind
