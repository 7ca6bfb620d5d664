"""The differential-drive wheelchair and its feedback-linearised point P (thesis 3.3).

Three velocity descriptions of the same motion, and conversions between them:

* wheel speeds (omega_R, omega_L) [rad/s] (Eq. 3.17),
* unicycle inputs (v [m/s], omega [rad/s]) (Eq. 3.18-3.19),
* velocity of P, u = (vPx, vPy) [m/s], P at ``epsilon`` ahead of the axle (Eq. 3.20-3.24).

Every function is NumPy-vectorised over leading axes. Eq. 3.18's second line is read as
omega = R (omega_R - omega_L) / d, the form Eq. 3.51 is derived from (docs/algorithm.md).
"""

from __future__ import annotations

import math

import numpy as np


def wheels_to_unicycle(omega_r, omega_l, wheel_radius, wheel_distance):
    """(omega_R, omega_L) [rad/s] -> (v [m/s], omega [rad/s]) (Eq. 3.18)."""
    v = wheel_radius * (omega_r + omega_l) / 2.0
    omega = wheel_radius * (omega_r - omega_l) / wheel_distance
    return v, omega


def unicycle_to_wheels(v, omega, wheel_radius, wheel_distance):
    """(v, omega) -> (omega_R, omega_L) [rad/s], the inverse of Eq. 3.18."""
    omega_r = (v + 0.5 * wheel_distance * omega) / wheel_radius
    omega_l = (v - 0.5 * wheel_distance * omega) / wheel_radius
    return omega_r, omega_l


def unicycle_to_point(v, omega, theta, epsilon):
    """(v, omega) at heading theta -> (vPx, vPy) [m/s] (Eq. 3.22)."""
    c, s = np.cos(theta), np.sin(theta)
    return c * v - epsilon * s * omega, s * v + epsilon * c * omega


def point_to_unicycle(vpx, vpy, theta, epsilon):
    """(vPx, vPy) -> (v, omega), the inverse of T(theta, epsilon) (Eq. 3.50)."""
    c, s = np.cos(theta), np.sin(theta)
    return c * vpx + s * vpy, (c * vpy - s * vpx) / epsilon


def wheel_matrix_entries(cos_theta, sin_theta, epsilon, wheel_radius, wheel_distance):
    """The entries ((a11, a12), (a21, a22)) of A_i in Eq. 3.55, by plain arithmetic, so the
    same lines serve NumPy arrays (:func:`wheel_matrix`) and CasADi expressions
    (:func:`mpc_casadi.problem.parameters.wheel_matrix_symbolic`)."""
    c, s = cos_theta, sin_theta
    k = wheel_distance / epsilon
    scale = 2 * wheel_radius
    return (((2 * c - k * s) / scale, (2 * s + k * c) / scale),
            ((2 * c + k * s) / scale, (2 * s - k * c) / scale))


def wheel_matrix(theta, epsilon, wheel_radius, wheel_distance):
    """A_i of Eq. 3.55: [omega_R, omega_L] = A(theta) @ [vPx, vPy]; shape (..., 2, 2)."""
    (a11, a12), (a21, a22) = wheel_matrix_entries(np.cos(theta), np.sin(theta), epsilon,
                                                  wheel_radius, wheel_distance)
    return np.stack([np.stack([a11, a12], -1), np.stack([a21, a22], -1)], -2)


def heading_frame(theta: float) -> np.ndarray:
    """The rows of the robot's frame at heading theta [rad]: along it, then across (2, 2);
    what the jerk limit is measured in (docs/algorithm.md, "Jerk constraints")."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, s], [-s, c]])


def point_to_wheels(vpx, vpy, theta, epsilon, wheel_radius, wheel_distance):
    """(vPx, vPy) -> (omega_R, omega_L) [rad/s] (Eq. 3.51)."""
    v, omega = point_to_unicycle(vpx, vpy, theta, epsilon)
    return unicycle_to_wheels(v, omega, wheel_radius, wheel_distance)


def wheels_to_point(omega_r, omega_l, theta, epsilon, wheel_radius, wheel_distance):
    """(omega_R, omega_L) -> (vPx, vPy) [m/s]."""
    v, omega = wheels_to_unicycle(omega_r, omega_l, wheel_radius, wheel_distance)
    return unicycle_to_point(v, omega, theta, epsilon)


def point_position(pose, epsilon):
    """Axle pose (..., 3) [x, y, theta] -> position of P (..., 2) (Eq. 3.20)."""
    pose = np.asarray(pose, dtype=float)
    if pose.shape == (3,) and np.ndim(epsilon) == 0:  # every step: floats, same arithmetic
        x, y, th = pose.tolist()
        return np.array([x + epsilon * math.cos(th), y + epsilon * math.sin(th)])
    th = pose[..., 2]
    return np.stack([pose[..., 0] + epsilon * np.cos(th), pose[..., 1] + epsilon * np.sin(th)], -1)


def euler_matrices(tau: float):
    """(A, B) of the forward-Euler model of P, xi(k+1) = A xi(k) + B u(k) (Eq. 3.26-3.28)."""
    return np.eye(2), tau * np.eye(2)


def unicycle_rhs(pose, v, omega):
    """Time derivative of the axle pose under the unicycle model (Eq. 3.19)."""
    th = pose[..., 2]
    return np.stack([v * np.cos(th), v * np.sin(th), omega * np.ones_like(th)], -1)


def rk4_unicycle(pose, v, omega, dt: float, substeps: int = 1):
    """Integrate Eq. 3.19 with (v, omega) held for ``dt`` seconds by ``substeps`` RK4 steps."""
    pose = np.asarray(pose, dtype=float)
    h = dt / substeps
    if pose.shape == (3,):  # the plant, every step: scalars, the same arithmetic in order
        return _rk4_one(pose, float(v), float(omega), h, substeps)
    for _ in range(substeps):
        k1 = unicycle_rhs(pose, v, omega)
        k2 = unicycle_rhs(pose + 0.5 * h * k1, v, omega)
        k3 = unicycle_rhs(pose + 0.5 * h * k2, v, omega)
        k4 = unicycle_rhs(pose + h * k3, v, omega)
        pose = pose + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return pose


def _rk4_one(pose: np.ndarray, v: float, omega: float, h: float, substeps: int) -> np.ndarray:
    """:func:`rk4_unicycle` of one pose in Python floats (40 NumPy calls a step cost more
    than the plant's whole integration); bit for bit the array version's answer."""
    x, y, th = pose.tolist()
    cos, sin = math.cos, math.sin
    sixth = h / 6.0
    # the same every substep: each product once (the same numbers)
    turn2, turn4 = 0.5 * h * omega, h * omega
    turn = sixth * (omega + 2 * omega + 2 * omega + omega)
    for _ in range(substeps):
        t2 = th + turn2  # k2 and k3 are taken at the same heading
        t4 = th + turn4
        vc2, vs2 = 2 * (v * cos(t2)), 2 * (v * sin(t2))
        x = x + sixth * (v * cos(th) + vc2 + vc2 + v * cos(t4))
        y = y + sixth * (v * sin(th) + vs2 + vs2 + v * sin(t4))
        th = th + turn
    return np.array([x, y, th])


def predict_headings(theta0: float, u_plan: np.ndarray, tau: float, epsilon: float) -> np.ndarray:
    """Headings theta(k+i), i = 0..N-1, along a plan of P velocities (N, 2).

    Used for the linear wheel-speed constraints (Eq. 3.58): the plan is the previous
    solution U(k-1) shifted by one step, so theta is predicted, not optimised.
    """
    u_plan = np.asarray(u_plan, dtype=float)
    thetas = np.empty(len(u_plan))
    th = float(theta0)
    for i, (vpx, vpy) in enumerate(u_plan):
        thetas[i] = th
        _, omega = point_to_unicycle(vpx, vpy, th, epsilon)
        th = th + tau * omega
    return thetas
