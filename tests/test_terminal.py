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
