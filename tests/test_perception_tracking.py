"""Moving-object tracking from the simulated laser."""

from __future__ import annotations

import numpy as np
import pytest

from mpc_casadi.perception import laser, pipeline, tracking

DT = 0.2
WALL = np.array([[[-20.0, 7.0], [20.0, 7.0]]])


def _run(velocity, start, seconds, seed, occluder=None, spec=None):
    """Robot still at the origin; one pedestrian at constant velocity; returns per scan
    (t, truth (2,), the matching track or None, all tracks' ids)."""
    spec = spec or laser.LaserSpec(noise_std=0.02, dropout=0.05)
    params = pipeline.PerceptionParams(laser=spec)
    rng = np.random.default_rng(seed)
    world = WALL if occluder is None else np.concatenate([WALL, occluder])
    state = tracking.TrackerState.empty()
    rows = []
    for k in range(int(round(seconds / DT)) + 1):
        t = k * DT
        truth = np.asarray(start) + t * np.asarray(velocity)
        out, state = pipeline.perceive(params, state, [0, 0, 0], [0.2, 0], DT, world,
                                       np.array([[*truth, 0.3]]), rng)
        d = np.linalg.norm(state.position - truth, axis=1) if len(state) else np.zeros(0)
        j = int(np.argmin(d)) if len(d) and d.min() < 0.5 else None
        rows.append((t, truth, j, state, out))
    return rows


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("velocity", [(1.0, 0.0), (0.5, -0.5), (-1.3, 0.2)])
def test_velocity_converges_within_0_1_in_2_s(seed, velocity):
    start = np.array([0.0, 4.0]) - 3.0 * np.asarray(velocity)
    rows = _run(velocity, start, 6.0, seed)
    for t, _, j, state, _ in rows:
        if t >= 2.0 - 1e-9:
            assert j is not None
            err = np.linalg.norm(state.velocity[j] - velocity)
            assert err < 0.1, f"t={t:.1f}: velocity error {err:.3f} m/s"


def test_track_is_reported_only_once_confirmed_and_moving():
    rows = _run((1.0, 0.0), (-3.0, 4.0), 2.0, 0)
    counts = [len(out.obstacles) for *_, out in rows]
    assert counts[0] == 0 and counts[1] == 0  # one and two detections: not yet confirmed
    assert counts[-1] == 1
    x, y, vx, vy, r = rows[-1][4].obstacles[0]
    assert r == pytest.approx(0.3, abs=0.05)


def test_pedestrian_hidden_for_1_s_is_tracked_through_the_gap():
    """A pillar between the robot and the pedestrian's path hides it completely for 1 s
    (and partly for longer); the same track comes out on the other side, and the reported
    obstacle stays close to the truth all along."""
    occluder = np.array([[[-0.5, 2.0], [0.5, 2.0]]])  # shadow at y = 4: |x| < 1
    rows = _run((1.0, 0.0), (-4.0, 4.0), 8.0, 1, occluder=occluder)
    hidden = [t for t, truth, _, _, out in rows if abs(truth[0]) + 0.3 < 1.0]
    assert hidden[-1] - hidden[0] >= 1.2 - 1e-9  # no return at all for 1.2 s, partly 2.6 s
    before = next(st for t, _, j, st, _ in rows if t == pytest.approx(2.0))
    after = rows[-1][3]
    id_before = before.ids[np.argmin(np.linalg.norm(before.position - [-2.0, 4.0], axis=1))]
    id_after = after.ids[np.argmin(np.linalg.norm(after.position - [4.0, 4.0], axis=1))]
    assert id_before == id_after
    for t, truth, _, _, out in rows:
        if t >= 1.0:
            d = np.linalg.norm(out.obstacles[:, :2] - truth, axis=1)
            assert len(d) and d.min() < 0.3, f"t={t:.1f}: pedestrian lost"
    # While unseen, the uncertainty grows and inflates the reported radius.
    gap = [out.obstacles for t, truth, _, _, out in rows if abs(truth[0]) < 0.2]
    assert max(o[:, 4].max() for o in gap) > 0.5


def test_tracks_expire():
    params = tracking.TrackerParams(max_age=1.0)
    state, _ = tracking.update(tracking.TrackerState.empty(), np.array([[1.0, 2.0, 0.3]]), DT,
                               params)
    ids = []
    for _ in range(8):
        state, _ = tracking.update(state, np.zeros((0, 3)), DT, params)
        ids.append(len(state))
    assert ids[:5] == [1] * 5 and ids[5:] == [0] * 3


def test_update_does_not_change_its_input_state():
    s0, _ = tracking.update(tracking.TrackerState.empty(), np.array([[1.0, 2.0, 0.3]]), DT,
                            tracking.TrackerParams())
    before = s0.position.copy()
    s1, track_of = tracking.update(s0, np.array([[1.1, 2.0, 0.3], [5.0, 5.0, 0.3],
                                                 [np.nan, 0, 0.3]]), DT,
                                   tracking.TrackerParams())
    np.testing.assert_array_equal(s0.position, before)
    assert not s1.position.flags.writeable
    assert list(track_of) == [0, 1, -1]
    np.testing.assert_allclose(s1.velocity[0], [0.5, 0.0])  # first measurement initialises
    assert list(s1.ids) == [0, 1] and s1.next_id == 2


def test_a_fragment_updates_nothing_and_starts_no_track():
    params = tracking.TrackerParams()
    state = tracking.TrackerState.empty()
    for k in range(4):
        state, _ = tracking.update(state, np.array([[0.2 * k, 3.0, 0.3]]), DT, params)
    before = state
    state, track_of = tracking.update(state, np.array([[0.75, 2.9, 0.1]]), DT, params)
    assert len(state) == 1 and list(track_of) == [0]  # claimed by the track, no twin
    np.testing.assert_allclose(state.velocity, before.velocity)
    assert state.hits[0] == before.hits[0] and state.unseen[0] == pytest.approx(DT)
    with pytest.raises(ValueError, match="dt > 0"):
        tracking.update(state, np.zeros((0, 3)), 0.0, params)
