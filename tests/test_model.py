"""Model conversions (Eq. 3.17-3.24, 3.50-3.51) and the plant integrator."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from mpc_casadi.base import model

speed = st.floats(-2.0, 2.0)
angle = st.floats(-10.0, 10.0)
length = st.floats(0.05, 1.0)


@given(speed, speed, length, length)
def test_wheels_unicycle_round_trip(wr, wl, radius, distance):
    v, w = model.wheels_to_unicycle(wr, wl, radius, distance)
    back = model.unicycle_to_wheels(v, w, radius, distance)
    np.testing.assert_allclose(back, (wr, wl), atol=1e-9)


@given(speed, speed, angle, length)
def test_unicycle_point_round_trip(v, w, theta, eps):
    vpx, vpy = model.unicycle_to_point(v, w, theta, eps)
    np.testing.assert_allclose(model.point_to_unicycle(vpx, vpy, theta, eps), (v, w), atol=1e-9)


@given(speed, speed, angle, length, length, length)
def test_point_wheels_round_trip_and_matrix(vpx, vpy, theta, eps, radius, distance):
    wr, wl = model.point_to_wheels(vpx, vpy, theta, eps, radius, distance)
    np.testing.assert_allclose(model.wheels_to_point(wr, wl, theta, eps, radius, distance),
                               (vpx, vpy), atol=1e-8)
    # Eq. 3.55 is the same map written as a matrix.
    a = model.wheel_matrix(theta, eps, radius, distance)
    np.testing.assert_allclose(a @ [vpx, vpy], (wr, wl), atol=1e-8)


@given(angle, length, speed, speed)
def test_point_velocity_is_derivative_of_point_position(theta, eps, v, w):
    pose = np.array([0.3, -0.2, theta])
    dt = 1e-6
    moved = model.rk4_unicycle(pose, v, w, dt)
    numeric = (model.point_position(moved, eps) - model.point_position(pose, eps)) / dt
    np.testing.assert_allclose(numeric, model.unicycle_to_point(v, w, theta, eps), atol=1e-4)


def test_rk4_follows_the_exact_circle():
    v, w, t = 0.5, 0.4, 3.0
    pose = model.rk4_unicycle(np.zeros(3), v, w, t, substeps=20)
    exact = [v / w * np.sin(w * t), v / w * (1 - np.cos(w * t)), w * t]
    np.testing.assert_allclose(pose, exact, atol=1e-8)


@given(st.floats(-50.0, 50.0), st.floats(-50.0, 50.0), angle, speed, speed,
       st.floats(0.01, 1.0), st.integers(1, 20))
def test_rk4_of_one_pose_is_the_array_version_bit_for_bit(x, y, theta, v, w, dt, substeps):
    # the plant's scalar path must not move any closed loop by a rounding
    one = model.rk4_unicycle(np.array([x, y, theta]), v, w, dt, substeps)
    rows = model.rk4_unicycle(np.array([[x, y, theta]]), v, w, dt, substeps)
    np.testing.assert_array_equal(one, rows[0])


@given(st.floats(-50.0, 50.0), st.floats(-50.0, 50.0), angle, length)
def test_point_position_of_one_pose_is_the_array_version_bit_for_bit(x, y, theta, eps):
    one = model.point_position(np.array([x, y, theta]), eps)
    np.testing.assert_array_equal(one, model.point_position(np.array([[x, y, theta]]), eps)[0])


def test_euler_model_matches_eq_3_28():
    a, b = model.euler_matrices(0.2)
    np.testing.assert_array_equal(a, np.eye(2))
    np.testing.assert_array_equal(b, 0.2 * np.eye(2))


def test_predicted_headings_integrate_the_plan():
    # Pure rotation of P around the axle: vP perpendicular to the heading at speed eps*w.
    eps, w, tau = 0.2, 0.5, 0.2
    plan = np.tile([0.0, eps * w], (3, 1))
    th = model.predict_headings(0.0, plan, tau, eps)
    assert th[0] == 0.0
    assert th[1] == np.float64(tau * w)
