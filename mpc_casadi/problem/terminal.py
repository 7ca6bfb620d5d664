"""Terminal weight S from the discrete Riccati equation (thesis Eq. 3.11-3.13).

For the P-point model xi(k+1) = A xi(k) + B u(k) with A = I, B = tau I (Eq. 3.28), the
auxiliary law u = -K xi with the LQR gain K = (R + B'SB)^-1 B'SA makes Eq. 3.13,
(A - BK)' S (A - BK) - S = -(Q + K'RK), hold for S the stabilising solution of the
discrete algebraic Riccati equation. With Q = q I, R = r I it is S = s I, where
tau^2 s^2 - q tau^2 s - q r = 0 (docs/algorithm.md shows the value for the defaults).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import solve_discrete_are

from ..base.model import euler_matrices


def lqr_gain(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray, s: np.ndarray):
    """K = (R + B'SB)^-1 B'SA."""
    return np.linalg.solve(r + b.T @ s @ b, b.T @ s @ a)


def riccati_terminal_weight(q: float, r: float, tau: float) -> np.ndarray:
    """S (2x2) solving Eq. 3.13 with the LQR gain, for Q = q I, R = r I, sampling tau [s]."""
    a, b = euler_matrices(tau)
    return solve_discrete_are(a, b, q * np.eye(2), r * np.eye(2))


def lyapunov_residual(s: np.ndarray, q: float, r: float, tau: float) -> float:
    """Largest |entry| of (A-BK)'S(A-BK) - S + Q + K'RK; zero when S solves Eq. 3.13."""
    a, b = euler_matrices(tau)
    qm, rm = q * np.eye(2), r * np.eye(2)
    k = lqr_gain(a, b, qm, rm, s)
    acl = a - b @ k
    return float(np.abs(acl.T @ s @ acl - s + qm + k.T @ rm @ k).max())


def terminal_scalar(spec: float | str, q: float, r: float, tau: float) -> float:
    """The scalar s of S = s I from a scenario's ``S`` (a number, or ``riccati``).

    ``riccati`` is the positive root of tau^2 s^2 - q tau^2 s - q r = 0, written without
    cancellation: the general solver (:func:`riccati_terminal_weight`) loses digits once
    r / (q tau^2) passes about 1e9, and fails outright near 1e20."""
    if spec == "riccati":
        return q / 2 + math.sqrt(q * q / 4 + q * r / tau**2)
    return float(spec)
