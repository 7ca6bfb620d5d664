"""No phantom tracks: the end of a wall seen at a grazing angle past a doorway, and the
robot's own footprint, never become moving objects; a walker still does."""

from __future__ import annotations

import numpy as np
import pytest

from mpc_casadi.perception import laser, pipeline, tracking

DT = 0.2
SPEC = laser.LaserSpec(noise_std=0.02, dropout=0.02)
#: A wall across the way with a 1.2 m doorway, 0.2 m thick (both faces seen at a grazing
#: angle), and a corridor wall with a doorway and a slanted room wall behind it.
SCENES = {
    "across": np.array([[[5, -10.0], [5, -0.6]], [[5, 0.6], [5, 10.0]],
                        [[5.2, -10.0], [5.2, -0.6]], [[5.2, 0.6], [5.2, 10.0]]]),
    "beside": np.array([[[-5, 0.8], [3, 0.8]], [[4, 0.8], [15, 0.8]],
                        [[3.5, 2.0], [15, 8.0]]]),
}


def _drive(walls, seed, circles=lambda t: np.zeros((0, 3)), params=None):
    """The robot drives along y = 0.05 at 0.36 m/s for 34 s; the obstacles of each scan."""
    params = params or pipeline.PerceptionParams(laser=SPEC, footprint_radius=0.4)
    rng, state, out = np.random.default_rng(seed), tracking.TrackerState.empty(), []
    for k in range(170):
        x = -1 + 0.36 * DT * k
        seen, state = pipeline.perceive(params, state, [x, 0.05, 0.0], [x + 0.2, 0.05], DT,
                                        walls, circles(k * DT), rng)
        out.append(seen.obstacles)
    return out


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("scene", sorted(SCENES))
def test_walls_seen_at_a_grazing_angle_make_no_moving_object(scene, seed):
    # Before tracks needed consistent velocities, these made 12-45 scans of phantom walkers
    # at up to 1.9 m/s on the same seeds.
    assert all(len(o) == 0 for o in _drive(SCENES[scene], seed))


def test_a_walker_through_the_doorway_is_still_tracked_moving():
    def walker(t):  # out of the doorway of "beside" at 0.8 m/s, across the corridor
        return np.array([[3.5, 4.0 - 0.8 * t, 0.3]])
    seen = _drive(SCENES["beside"], 0, walker)
    out = 22  # the first scan with the walker clear of the doorway (y + r < 0.8)
    tracked = [k for k, o in enumerate(seen[:40]) if len(o)]
    assert tracked and tracked[0] <= out + 6  # within 1.2 s
    assert tracked == list(range(tracked[0], 40))  # and from then on
    k = tracked[-1]
    v = seen[k][np.argmin(np.linalg.norm(seen[k][:, :2] - walker(k * DT)[0, :2], axis=1)), 2:4]
    assert np.linalg.norm(v - [0.0, -0.8]) < 0.25


def test_hopping_detections_are_not_moving_but_steady_ones_are():
    params = tracking.TrackerParams()
    hops = tracking.TrackerState.empty()
    walks = tracking.TrackerState.empty()
    rng = np.random.default_rng(3)
    # a wall's end hopping 0.25 m back and forth; a walker at 1 m/s (1 cm noise: a
    # detection averages its beams)
    for k in range(30):
        hop = 0.25 * (k % 2) + 0.02 * k
        hops, _ = tracking.update(hops, np.array([[2.0 + hop, 1.0, 0.2]]), DT, params)
        walks, _ = tracking.update(walks, np.array([[2.0 + DT * k + rng.normal(0, 0.01),
                                                     1.0, 0.3]]), DT, params)
        assert not hops.moving(params).any()
        assert walks.moving(params).all() == (k >= params.moving_hits)


@pytest.mark.parametrize("bad", [{"moving_hits": 0}, {"moving_hits": 2.5},
                                 {"velocity_tolerance": float("nan")},
                                 {"velocity_tolerance": -1.0}])
def test_tracker_settings_out_of_range_are_refused(bad):
    name = next(iter(bad))
    with pytest.raises(ValueError, match=name):
        tracking.TrackerParams(**bad)


@pytest.mark.parametrize("offset", [(0.0, 0.0), (0.13, -0.07)])
def test_returns_inside_the_footprint_are_ignored_and_a_ring_makes_no_track(offset):
    """A strut 0.2 m from the centre, and every beam at one range (a driver writing
    range_max for no return): neither becomes an object on the robot itself."""
    spec = laser.LaserSpec(range_max=10.0, resolution_deg=1.0)
    centre = np.array([1.0, -2.0])
    origin = centre + offset
    params = pipeline.PerceptionParams(laser=spec, footprint_radius=0.4)
    state = tracking.TrackerState.empty()
    strut = np.array([[[1.2, -2.3], [1.2, -1.7]]])
    for _ in range(10):
        ring = laser.Scan(origin, spec.beam_angles() + 0.3, np.full(spec.n_beams, 3.0))
        sc = laser.scan(spec, [*origin, 0.3], strut, np.zeros((0, 3)), None)
        both = laser.Scan(origin, sc.angles, np.minimum(sc.ranges, ring.ranges))
        out, state = pipeline.perceive_scan(params, state, both, centre, DT, centre=centre)
        assert len(out.detections) == 0 or np.all(
            np.linalg.norm(out.detections[:, :2] - centre, axis=1) > 0.4)
        assert not np.any(np.linalg.norm(out.clusters.points - centre, axis=1) < 0.4)
    assert len(state) == 0
