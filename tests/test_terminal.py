"""Terminal weight from the Riccati equation (Eq. 3.11-3.13)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mpc_casadi.problem.terminal import lyapunov_residual, riccati_terminal_weight, terminal_scalar


@given(st.floats(0.1, 10), st.floats(0.1, 50), st.floats(0.01, 1.0))
def test_riccati_weight_solves_eq_3_13(q, r, tau):
    s = riccati_terminal_weight(q, r, tau)
    assert lyapunov_residual(s, q, r, tau) < 1e-8 * max(1.0, s.max())
    assert np.all(np.linalg.eigvalsh(s) > 0)


def test_scalar_closed_form_for_thesis_defaults():
    # tau^2 s^2 - q tau^2 s - q r = 0 for A = I, B = tau I.
    q, r, tau = 1.0, 5.0, 0.2
    s = terminal_scalar("riccati", q, r, tau)
    assert tau**2 * s**2 - q * tau**2 * s - q * r == pytest.approx(0.0, abs=1e-9)
    assert s == pytest.approx(11.6915, abs=1e-4)
    assert terminal_scalar(9.67, q, r, tau) == 9.67


def test_a_wrong_weight_does_not_solve_it():
    assert lyapunov_residual(9.67 * np.eye(2), 1.0, 5.0, 0.2) > 1e-3


@given(st.floats(1e-9, 1e12), st.floats(1e-9, 1e12), st.floats(1e-3, 10))
def test_scalar_riccati_solves_its_equation_over_every_allowed_weight(q, r, tau):
    """Over the ranges ``sim/config.py`` allows (scipy's solver failed at q = 1e-9,
    r = 1e12); the quadratic's relative residual is at rounding level."""
    s = terminal_scalar("riccati", q, r, tau)
    assert s > 0 and np.isfinite(s)
    residual = tau**2 * s**2 - q * tau**2 * s - q * r
    assert abs(residual) <= 1e-12 * (tau**2 * s**2 + q * tau**2 * s + q * r)


@given(st.floats(0.1, 10), st.floats(0.1, 50), st.floats(0.01, 1.0))
def test_scalar_riccati_is_the_general_solution_where_that_is_accurate(q, r, tau):
    s = terminal_scalar("riccati", q, r, tau)
    assert s == pytest.approx(riccati_terminal_weight(q, r, tau)[0, 0], rel=1e-9)
