"""The faster anchor-point generator gives exactly the answers of the one before it
(tests/anchor_reference.py): same T_new, same T_ref, same avoidances, bit for bit, on
drawn crowds crossing a bent reference, with standing people, walls and broken tracks."""

from __future__ import annotations

import anchor_reference
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_casadi.anchor import AnchorParams, modify_trajectory
from mpc_casadi.base.geometry import polyline_samples

PARAMS = AnchorParams(tau=0.2, speed=0.45, robot_radius=0.4, safety_distance=0.3,
                      point_offset=0.2)


def scene(seed: int, n_points: int, n_obs: int, broken: bool, n_walls: int):
    """A bent reference of ``n_points`` samples and ``n_obs`` pedestrians, most of them on
    a collision course with it (they would meet it at one of its samples at that sample's
    time), standing and slow ones among them; a broken track; random walls."""
    rng = np.random.default_rng(seed)
    t = PARAMS.tau * np.arange(n_points)
    heading = rng.uniform(-np.pi, np.pi) + rng.uniform(0, 0.5) * np.sin(t / 10.0)
    step = PARAMS.speed * PARAMS.tau * np.stack([np.cos(heading), np.sin(heading)], -1)
    ref = np.concatenate([[[0.0, 0.0]], np.cumsum(step[:-1], axis=0)])
    hit = rng.integers(0, n_points, n_obs)
    angle = rng.uniform(0, 2 * np.pi, n_obs)
    speed = rng.choice([0.0, 0.1, 0.5, 1.0, 1.3], n_obs)
    vel = speed[:, None] * np.stack([np.cos(angle), np.sin(angle)], -1)
    pos = ref[hit] - vel * (PARAMS.tau * hit)[:, None] + rng.normal(0, 0.3, (n_obs, 2))
    obs = np.column_stack([pos, vel, rng.uniform(0.2, 0.4, n_obs)])
    if n_obs and broken:
        obs[rng.integers(n_obs)] = np.nan
    walls = rng.uniform(-8, 8, (n_walls, 2, 2))
    return ref, ref[0] + rng.normal(0, 0.2, 2), obs, walls


scenes = st.builds(scene, st.integers(0, 2**32 - 1), st.integers(20, 300), st.integers(0, 10),
                   st.booleans(), st.sampled_from([0, 0, 1, 4]))


@settings(max_examples=200)
@given(scenes)
def test_the_faster_generator_gives_the_same_answers_bit_for_bit(scene):
    ref, robot, obs, walls = scene
    before = anchor_reference.modify_trajectory(ref, robot, obs, walls, PARAMS)
    after = modify_trajectory(ref, robot, obs, walls, PARAMS)
    assert np.array_equal(after.t_new, before.t_new)
    assert np.array_equal(after.t_ref, before.t_ref)
    assert (after.stop, after.rejected, after.avoided) == (before.stop, before.rejected,
                                                           before.avoided)
    assert np.array_equal(np.asarray(after.merging_point, float),
                          np.asarray(before.merging_point, float), equal_nan=True)
    for a, b in zip(after.avoidances, before.avoidances, strict=True):
        assert (a.k_c, a.n_c, a.t_c, a.v_r, a.kind, a.ref_index) == (
            b.k_c, b.n_c, b.t_c, b.v_r, b.kind, b.ref_index)
        assert np.array_equal(a.corners, b.corners)


def test_the_scenes_exercise_avoidances():
    """The drawn scenes are not all trivial: most avoid someone, some several."""
    counts = [len(modify_trajectory(*scene(seed, 200, 10, False, 0), PARAMS).avoided)
              for seed in range(40)]
    assert sum(c > 0 for c in counts) >= 10 and max(counts) >= 2


@given(st.lists(st.tuples(st.floats(-50, 50), st.floats(-50, 50)), min_size=0, max_size=7),
       st.floats(0.01, 2.0))
def test_polyline_samples_are_the_ones_before(corners, spacing):
    corners = np.array(corners, float).reshape(-1, 2)
    after, at_after = polyline_samples(corners, spacing)
    before, at_before = anchor_reference.polyline_samples(corners, spacing)
    assert np.array_equal(after, before) and np.array_equal(at_after, at_before)
