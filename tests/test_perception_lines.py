"""Line constraints from perceived segments (Section 3.7.2): feasibility properties."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from mpc_casadi.control.constraints import wall_line
from mpc_casadi.perception import laser, lines, pipeline, segmentation, tracking

coord = st.floats(-6.0, 6.0, allow_nan=False)
TOL = 1e-7


def _check(chosen: lines.LineConstraints, chains, chain_of_segment, position):
    for h, l, seg in zip(chosen.h, chosen.l, chosen.segments, strict=True):
        assert np.linalg.norm(h) == np.float64(1.0) or abs(np.linalg.norm(h) - 1) < 1e-12
        assert h @ position <= l + TOL  # the robot's position is feasible
        assert np.all(seg @ h >= l - TOL)  # the segment is not
        h2, l2 = wall_line(seg[0], seg[1], position)  # the controller recomputes the same
        np.testing.assert_allclose(h2, h, atol=1e-12)
        assert abs(l2 - l) < 1e-9


@given(st.lists(st.tuples(coord, coord), min_size=2, max_size=8), coord, coord)
def test_every_line_from_a_chain_keeps_the_robot_feasible_and_the_chain_infeasible(
        vertices, x, y):
    verts = np.array(vertices)
    position = np.array([x, y])
    chains = segmentation.convex_chains(verts)
    segs, chain_of = segmentation.chain_segments(chains)
    keep = np.linalg.norm(segs[:, 1] - segs[:, 0], axis=1) > 1e-6
    segs, chain_of = segs[keep], chain_of[keep]
    chosen = lines.chain_lines(segs, chain_of, position)
    _check(chosen, chains, chain_of, position)
    # Every segment lies beyond one of the lines (to the redundancy tolerance, 5 cm).
    for seg in segs:
        assert any(np.all(seg @ h >= l - 0.05 - TOL)
                   for h, l in zip(chosen.h, chosen.l, strict=True))


@given(st.lists(st.tuples(coord, coord, st.floats(0.2, 1.5)), min_size=1, max_size=6),
       st.floats(-2, 2), st.floats(-2, 2), st.integers(1, 5))
def test_perceived_lines_from_a_scanned_world(boxes, x, y, n_max):
    """Square obstacles scanned by the laser: each chosen line keeps P feasible, its
    segment infeasible, and at most n_max lines are returned, nearest first."""
    segs = []
    for cx, cy, half in boxes:
        c = np.array([[cx - half, cy - half], [cx + half, cy - half], [cx + half, cy + half],
                      [cx - half, cy + half]])
        segs += [[c[i], c[(i + 1) % 4]] for i in range(4)]
    segs = np.array(segs)
    position = np.array([x, y])
    inside = [abs(x - cx) < half and abs(y - cy) < half for cx, cy, half in boxes]
    params = pipeline.PerceptionParams(laser=laser.LaserSpec(resolution_deg=1.0), n_lines=n_max)
    out, _ = pipeline.perceive(params, tracking.TrackerState.empty(), [x, y, 0.0], position,
                               0.2, segs, np.zeros((0, 3)), None)
    assert len(out.lines.l) <= n_max
    assert np.all(np.diff(out.lines.distance) >= 0)
    if not any(inside):
        _check(out.lines, out.chains, None, position)


def test_a_wall_cut_by_shadows_is_one_line():
    """Three collinear pieces of one wall (gaps behind pedestrians) and the robot above the
    middle one: the wall's own line stands for all three."""
    segs = np.array([[[-6.0, 1.5], [-1.0, 1.5]], [[-0.5, 1.5], [0.5, 1.5]],
                     [[1.0, 1.5], [6.0, 1.5]]])
    chosen = lines.chain_lines(segs, np.arange(3), [0.0, 0.0])
    assert len(chosen.l) == 1
    np.testing.assert_allclose(chosen.h[0], [0, 1], atol=1e-12)
    assert chosen.l[0] == 1.5
    # Without the middle piece no single line covers both: each keeps its endpoint line.
    two = lines.chain_lines(segs[[0, 2]], np.arange(2), [0.0, 0.0])
    assert len(two.l) == 2


def test_nearest_lines_are_kept():
    segs = np.array([[[-5, -1.0], [5, -1.0]], [[-5, 2.0], [5, 2.0]], [[3.0, -5], [3.0, 5]]])
    chosen = lines.select_lines(lines.chain_lines(segs, np.arange(3), [0.0, 0.0]), 2)
    np.testing.assert_allclose(chosen.distance, [1.0, 2.0])
    np.testing.assert_allclose(chosen.h, [[0, -1], [0, 1]], atol=1e-12)
