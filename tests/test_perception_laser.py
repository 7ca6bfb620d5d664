"""Simulated laser and segmentation: geometry, randomness, breakpoints, convexification."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mpc_casadi.base.geometry import point_segment_distance
from mpc_casadi.perception import laser, segmentation

coord = st.floats(-8.0, 8.0, allow_nan=False)


def test_default_spec_is_a_tim561():
    spec = laser.LaserSpec()
    assert spec.range_max == 10.0
    assert spec.n_beams == math.ceil(360 / 0.33)
    assert spec.n_beams * spec.angle_step == pytest.approx(2 * math.pi)


def test_ranges_to_a_wall_and_a_circle_are_exact():
    spec = laser.LaserSpec(resolution_deg=1.0)
    wall = np.array([[[-20.0, -1.5], [20.0, -1.5]]])
    ped = np.array([[3.0, 0.0, 0.3]])
    sc = laser.scan(spec, [0.0, 0.0, 0.7], wall, ped, None)
    down = np.argmin(np.abs(sc.angles + math.pi / 2))
    ahead = np.argmin(np.abs(sc.angles))
    assert sc.ranges[down] == pytest.approx(1.5 / math.cos(sc.angles[down] + math.pi / 2))
    assert sc.ranges[ahead] == pytest.approx(
        3.0 * math.cos(sc.angles[ahead]) - math.sqrt(0.09 - (3.0 * math.sin(sc.angles[ahead]))**2))
    assert np.all(np.diff(sc.angles) > 0)
    # Upwards nothing within range.
    assert not np.isfinite(sc.ranges[np.argmin(np.abs(sc.angles - math.pi / 2))])


@given(coord, coord, st.floats(-math.pi, math.pi), st.lists(
    st.tuples(coord, coord, coord, coord), min_size=1, max_size=5))
def test_every_return_lies_on_a_segment_within_range(x, y, theta, segs):
    segs = np.array(segs).reshape(-1, 2, 2)
    segs = segs[np.linalg.norm(segs[:, 1] - segs[:, 0], axis=1) > 1e-3]
    spec = laser.LaserSpec(range_max=6.0, resolution_deg=2.0)
    sc = laser.scan(spec, [x, y, theta], segs, np.zeros((0, 3)), None)
    pts = sc.points()[sc.valid]
    assert np.all(sc.ranges[sc.valid] <= 6.0)
    if len(segs) and len(pts):
        d = np.min([point_segment_distance(pts, a, b) for a, b in segs], axis=0)
        assert np.all(d < 1e-6)


def test_noise_and_dropouts_come_from_the_generator():
    spec = laser.LaserSpec(noise_std=0.05, dropout=0.2)
    room = np.array([[[-5, -5], [5, -5]], [[5, -5], [5, 5]], [[5, 5], [-5, 5]],
                     [[-5, 5], [-5, -5]]], float)
    a = laser.scan(spec, [0, 0, 0], room, np.zeros((0, 3)), np.random.default_rng(3))
    b = laser.scan(spec, [0, 0, 0], room, np.zeros((0, 3)), np.random.default_rng(3))
    np.testing.assert_array_equal(a.ranges, b.ranges)
    exact = laser.scan(laser.LaserSpec(), [0, 0, 0], room, np.zeros((0, 3)), None)
    dropped = ~a.valid
    assert 0.15 < dropped.mean() < 0.25
    err = a.ranges[~dropped] - exact.ranges[~dropped]
    assert 0.04 < err.std() < 0.06
    with pytest.raises(ValueError, match="Generator"):
        laser.scan(spec, [0, 0, 0], room, np.zeros((0, 3)), None)


def _clusters(world_segments, circles, pose=(0.0, 0.0, 0.0), spec=None):
    spec = spec or laser.LaserSpec()
    sc = laser.scan(spec, pose, np.array(world_segments, float).reshape(-1, 2, 2),
                    np.array(circles, float).reshape(-1, 3), None)
    return segmentation.segment(sc, segmentation.SegmentationParams(), spec.angle_step), spec


def test_pedestrians_in_front_of_a_wall_are_their_own_clusters():
    wall = [[[-30.0, 3.0], [30.0, 3.0]]]
    peds = [[-1.0, 1.5, 0.3], [1.0, 1.5, 0.3]]
    cl, spec = _clusters(wall, peds)
    sizes = sorted(np.linalg.norm(cl.points[b - 1] - cl.points[a]) for a, b in cl.bounds)
    assert len(cl) == 5  # two pedestrians, and the wall cut into three by their shadows
    assert sizes[0] < 0.7 and sizes[1] < 0.7
    free = segmentation.free_edges(cl, spec.n_beams)
    widths = np.array([np.linalg.norm(cl.points[b - 1] - cl.points[a]) for a, b in cl.bounds])
    # The pedestrians stand free; the wall piece between their shadows does not.
    assert free[widths < 0.7].all()
    middle = [i for i, (a, b) in enumerate(cl.bounds)
              if abs(cl.points[a:b, 0].mean()) < 0.5 and cl.points[a, 1] > 2.9]
    assert len(middle) == 1 and not free[middle[0]]


def test_a_wall_at_a_grazing_angle_stays_one_cluster():
    cl, _ = _clusters([[[-9.5, -1.5], [9.5, -1.5]]], [])
    assert len(cl) == 1


def test_room_corner_is_split_into_two_convex_chains_and_a_box_corner_is_not():
    corner = np.array([[4.0, -3.0], [4.0, 4.0], [-3.0, 4.0]])  # seen from the origin: concave
    assert len(segmentation.convex_chains(corner)) == 2
    box = np.array([[-1.0, -2.0], [0.0, -1.0], [1.0, -2.0]])  # convex corner towards the robot
    assert len(segmentation.convex_chains(box)) == 1
    cl, _ = _clusters([[[4.0, -3.0], [4.0, 4.0]], [[4.0, 4.0], [-3.0, 4.0]]], [])
    chains, _ = segmentation.cluster_chains(cl, segmentation.SegmentationParams())
    assert len(chains) == 2


def test_polyline_keeps_points_within_tolerance():
    t = np.linspace(0, math.pi, 200)
    pts = np.stack([np.cos(t), np.sin(t)], axis=1)
    idx = segmentation.polyline(pts, 0.02)
    assert idx[0] == 0 and idx[-1] == len(pts) - 1
    for a, b in zip(idx[:-1], idx[1:], strict=True):
        assert np.all(point_segment_distance(pts[a:b + 1], pts[a], pts[b]) <= 0.02 + 1e-12)


def test_a_cluster_across_the_scan_seam_is_one_cluster():
    """Beams start at -pi: a wall straight behind the robot is cut by the seam of the scan
    and must still come out as one cluster (and one straight chain)."""
    cl, _ = _clusters([[[-3.0, -2.0], [-3.0, 2.0]]], [])
    assert len(cl) == 1
    pts = cl.cluster(0)
    assert pts[:, 1].min() < -1.9 and pts[:, 1].max() > 1.9
    assert np.all(np.diff(np.arctan2(pts[:, 1], pts[:, 0]) % (2 * np.pi)) > 0)  # in order
    chains, _ = segmentation.cluster_chains(cl, segmentation.SegmentationParams())
    assert len(chains) == 1 and len(chains[0]) == 2


def test_sensor_inside_a_circle_sees_its_boundary():
    d = laser.ray_circle_distances(np.zeros(2), np.array([[1.0, 0.0], [0.0, 1.0]]),
                                   np.array([[0.1, 0.0, 0.5]]))
    np.testing.assert_allclose(d[:, 0], [0.6, np.sqrt(0.25 - 0.01)])


def test_refit_recovers_corners_and_directions_from_noisy_returns():
    """Two noisy walls meeting at (4, 4), and a lone noisy wall: the refit vertices are the
    corner within 2 cm, and the lone wall's direction is within 0.3 deg although its end
    returns are noisy."""
    rng = np.random.default_rng(5)
    t = np.linspace(0, 1, 200)[:, None]
    corner = np.vstack([[4.0, -3.0] + t * [0.0, 7.0], [4.0, 4.0] + t[1:] * [-7.0, 0.0]])
    corner += rng.normal(0, 0.02, corner.shape)
    lone = np.array([-2.0, -3.0]) + t * [4.0, 0.0] + rng.normal(0, 0.02, (200, 2))
    pts = np.vstack([corner, lone])
    lines = [np.array([0, 199, 398]), np.array([399, 598])]
    v_corner, v_lone = segmentation.fit_vertices(pts, lines)
    assert np.linalg.norm(v_corner[1] - [4.0, 4.0]) < 0.02
    direction = np.diff(v_lone, axis=0)[0]
    assert abs(math.degrees(math.atan2(direction[1], direction[0]))) < 0.3
    assert np.all(np.abs(v_lone[:, 1] + 3.0) < 0.01)
