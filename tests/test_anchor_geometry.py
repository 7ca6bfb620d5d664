"""Geometry of thesis Chapter 4 (mpc_casadi.base.geometry, mpc_casadi.anchor.collision)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_casadi.anchor import ObstacleFrame
from mpc_casadi.anchor.collision import partitions, projected
from mpc_casadi.base import geometry as g

coord = st.floats(-20, 20, allow_nan=False)
point = st.tuples(coord, coord).map(np.array)
radius = st.floats(0.1, 5.0)


@given(point, point, point)
def test_signed_distance_is_projection_on_the_normal(p, v, p0):
    d = g.signed_distance(p, v, p0)
    if np.linalg.norm(v) <= g.TINY:  # the generator's own threshold for "no direction"
        assert d == 0.0
        return
    # |d| is the distance to the line (Eq. 4.11); the sign says which side (Eq. 4.12).
    foot = p - d * v / np.linalg.norm(v)
    assert abs(np.dot(foot - p0, v)) <= 1e-9 * (1 + np.linalg.norm(v) * 40)
    assert g.distance_to_line(p, v, p0) == abs(d)


@given(point, point, radius)
def test_tangent_points_touch_the_circle_at_right_angles(p, c, r):
    t1, t2, exists = g.tangent_points(p, c, r)
    for t in (t1, t2):
        assert np.all(np.isfinite(t))
        assert abs(np.linalg.norm(t - c) - r) <= 1e-9 * max(1.0, r)
        if exists:
            assert abs(np.dot(t - c, t - p)) <= 1e-7 * (1 + np.linalg.norm(p - c) ** 2)
    assert exists == (np.linalg.norm(p - c) >= r)


@given(point, point, radius, st.floats(0.0, 2 * np.pi), st.floats(0.0, 2 * np.pi))
def test_tangent_intersection_is_on_both_tangents(c, _, r, a1, a2):
    u1, u2 = np.array([np.cos(a1), np.sin(a1)]), np.array([np.cos(a2), np.sin(a2)])
    if 1 + u1 @ u2 < 1e-3:
        return  # nearly parallel tangents meet far away
    x = g.tangent_intersection(c, r, u1, u2)
    for u in (u1, u2):  # the tangent at c + r u is {x : (x - c).u = r}
        assert abs((x - c) @ u - r) <= 1e-6 * max(1.0, np.linalg.norm(x - c))


@given(point, point, point, point)
def test_intersect_lines_lies_on_both(p1, d1, p2, d2):
    x, ok = g.intersect_lines(p1, d1, p2, d2)
    if ok and np.linalg.norm(d1) > 1e-3 and np.linalg.norm(d2) > 1e-3:
        cross = abs(d1[0] * d2[1] - d1[1] * d2[0]) / (np.linalg.norm(d1) * np.linalg.norm(d2))
        if cross > 1e-3:
            for p, d in ((p1, d1), (p2, d2)):
                r = x - p
                assert abs(r[0] * d[1] - r[1] * d[0]) <= 1e-6 * (1 + np.linalg.norm(r)) * (
                    np.linalg.norm(d))


@settings(max_examples=60)
@given(point, point, point, point)
def test_segment_distance_matches_dense_sampling(a0, a1, b0, b1):
    d = g.segment_segment_distance(a0, a1, b0, b1)
    s = np.linspace(0, 1, 400)[:, None]
    pa, pb = a0 + s * (a1 - a0), b0 + s * (b1 - b0)
    brute = np.min(np.linalg.norm(pa[:, None] - pb[None], axis=-1))
    step = max(np.linalg.norm(a1 - a0), np.linalg.norm(b1 - b0)) / 399
    assert d <= brute + 1e-9
    assert d >= brute - step - 1e-9


@given(st.lists(point, min_size=0, max_size=6), st.floats(0.01, 1.0))
def test_polyline_samples_are_evenly_spaced_on_the_polyline(corners, spacing):
    corners = np.array(corners, float).reshape(-1, 2)
    samples, at_corner = g.polyline_samples(corners, spacing)
    assert len(at_corner) == len(corners)
    if len(corners) < 2:  # no polyline: no samples
        assert samples.shape == (0, 2) and np.all(at_corner == 0)
        return
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(corners, axis=0), axis=1))])
    total = arc[-1]
    if len(samples):
        assert np.array_equal(samples[0], corners[0])
    # sample k is at arc length k * spacing: at_corner counts those before each corner
    s = spacing * np.arange(len(samples))
    if np.min(np.abs(s[:, None] - arc[None]), initial=1.0) > 1e-6:
        assert np.array_equal(at_corner, [(s < a).sum() for a in arc])
    usable = total - 1e-9  # the end itself is left to the caller
    assert len(samples) == (int(np.ceil(usable / spacing)) if usable > 0 else 0)
    if len(samples) > 1:
        steps = np.linalg.norm(np.diff(samples, axis=0), axis=1)
        assert np.all(steps <= spacing + 1e-9)
    dist = np.min([g.point_segment_distance(samples, a, b)
                   for a, b in zip(corners[:-1], corners[1:], strict=True)], axis=0)
    assert np.all(dist <= 1e-9 * (1 + total))
    assert np.all(np.diff(at_corner) >= 0)


def test_zero_vectors_are_defined():
    u, n = g.unit(np.zeros(2))
    assert n == 0.0 and np.array_equal(u, [1.0, 0.0])
    t1, t2, exists = g.tangent_points(np.zeros(2), np.zeros(2), 1.0)
    assert not exists and np.all(np.isfinite([t1, t2]))


@settings(max_examples=80)
@given(st.lists(point, min_size=1, max_size=30),
       st.lists(st.tuples(coord, coord, st.floats(-2, 2), st.floats(-2, 2),
                          st.floats(0.1, 1.0)), min_size=1, max_size=4),
       st.floats(0.05, 0.5))
def test_partitions_are_the_runs_of_eq_4_19(traj, obstacles, tau):
    traj, obs = np.array(traj), np.array(obstacles)
    frame = ObstacleFrame.from_array(obs, 0.7)
    parts = partitions(*projected(traj, frame), frame, tau, 1.0)
    for j in range(len(obs)):
        # Eq. 4.19 point by point, the corridor taken open (touching l_s/l_f is not inside).
        v = obs[j, 2:4]
        speed = np.linalg.norm(v)
        if speed < 0.05:
            assert not np.any(parts.obstacle == j)
            continue
        d_s = obs[j, 4] + 0.7
        p_b = obs[j, :2] - d_s * v / speed
        normal = np.array([-v[1], v[0]])
        inside = [(g.distance_to_line(x, normal, obs[j, :2]) < d_s - 1e-6)
                  and g.signed_distance(x, v, p_b) >= 0 for x in traj]
        runs, k = [], 0
        while k < len(traj):
            if inside[k]:
                start = k
                while k < len(traj) and inside[k]:
                    k += 1
                runs.append((start, k - start))
            else:
                k += 1
        mine = parts.obstacle == j
        assert sorted(zip(parts.k_c[mine], parts.n_c[mine], strict=True)) == runs
        # t_c (Eq. 4.22): back line to the first point, over the speed.
        for k_c, t_c in zip(parts.k_c[mine], parts.t_c[mine], strict=True):
            assert np.isclose(t_c, g.distance_to_line(traj[k_c], v, p_b) / speed)


@settings(max_examples=80)
@given(st.floats(-np.pi, np.pi), st.floats(0.3, 1.5), st.floats(2.0, 12.0),
       st.floats(-6.0, 6.0), st.floats(-0.8, 0.8), st.floats(0.0, 2.0), st.floats(0.0, 1.0))
def test_a_partition_is_avoided_when_a_point_is_reached_while_e_covers_it(
        angle, speed, x_c, lag, off, before, after):
    """A partition is suitable exactly when one of its points i is reached, at i tau, in
    (t_in - margin_before, t_out + margin_after), E's chord over that point widened."""
    tau, v_ref = 0.2, 0.36
    traj = np.column_stack([v_ref * tau * np.arange(200), np.zeros(200)])
    v = speed * np.array([np.cos(angle), np.sin(angle)])
    obs = np.array([[x_c, off, 0.0, 0.0, 0.3]])
    obs[0, :2] -= v * (x_c / v_ref + lag)
    obs[0, 2:4] = v
    frame = ObstacleFrame.from_array(obs, 0.7)
    parts = partitions(*projected(traj, frame), frame, tau, before, after)
    e = v / speed
    for row in range(len(parts)):
        k_c, n_c = int(parts.k_c[row]), int(parts.n_c[row])
        windows = []
        for i in range(k_c, k_c + n_c):
            rel = traj[i] - obs[0, :2]
            lat, lon = rel @ np.array([-e[1], e[0]]), rel @ e
            half = np.sqrt(max(1.0**2 - lat**2, 0.0))
            windows.append(((lon - half) / speed - before, (lon + half) / speed + after,
                            tau * i))
        if any(min(abs(t - lo), abs(t - hi)) < 1e-5 for lo, hi, t in windows):
            continue  # on a boundary: the code's contact tolerance decides
        assert bool(parts.suitable[row]) == any(lo < t < hi for lo, hi, t in windows)
