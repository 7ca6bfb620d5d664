"""One perception pass: scan, segmentation, tracking and line constraints.

:func:`perceive` is what the simulator calls each control step when ``sensor.mode: laser``:
it turns the world (map segments, pedestrian circles) into what the controller takes

* ``obstacles`` (n, 5) [x, y, vx, vy, r]: the tracker's moving objects, not ground truth;
* ``segments`` (k, 2, 2): one segment per chosen line constraint (at most ``n_lines``),
  whose maximally-violated line seen from the robot is the constraint.

Clusters that belong to a moving track are left out of the lines (a line would hold a
pedestrian still over the horizon); everything else, walls and still objects, becomes lines.
Returns inside the robot's own footprint (a circle of ``footprint_radius`` round the robot's
centre: its own body, a strut, a hand on the armrest) are no returns, and no object is
detected there, so the robot never tracks itself.
The tracker's state goes in and comes out; nothing else is kept. :func:`perceive_scan` is
the same pass on a scan already taken (the ROS node's), optionally with people tracked
elsewhere in place of the tracker's objects.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from . import laser, lines, segmentation, tracking


@dataclass(frozen=True)
class PerceptionParams:
    """Settings of the whole pass."""

    laser: laser.LaserSpec = field(default_factory=laser.LaserSpec)
    segmentation: segmentation.SegmentationParams = field(
        default_factory=segmentation.SegmentationParams)
    tracker: tracking.TrackerParams = field(default_factory=tracking.TrackerParams)
    n_lines: int = 3
    """Largest number of line constraints passed on (the MPC's slot count)."""
    footprint_radius: float = 0.0
    """Returns closer than this to the robot's centre are its own body and ignored, and
    no object is detected there [m] (``robot.radius``; 0: none ignored)."""


@dataclass(frozen=True)
class Perception:
    """What one pass saw and concluded (kept for plots and logs)."""

    scan: laser.Scan
    clusters: segmentation.Clusters
    detections: np.ndarray
    """Object detections (m, 3) [x, y, r]."""
    chains: list
    """Convex chains (each (v, 2)) of the static clusters."""
    lines: lines.LineConstraints
    """Chosen line constraints, nearest first."""
    obstacles: np.ndarray
    """Tracked moving objects (n, 5) [x, y, vx, vy, r]."""

    @property
    def segments(self) -> np.ndarray:
        return self.lines.segments


def perceive(params: PerceptionParams, state: tracking.TrackerState, pose, position,
             dt: float, world_segments, world_circles,
             rng: np.random.Generator | None) -> tuple[Perception, tracking.TrackerState]:
    """Scan the world from ``pose`` [x, y, theta] and update the tracker by ``dt`` [s].

    position: the point the constraints are placed for (P, the controller's xi0) (2,);
    world_segments (m, 2, 2); world_circles (k, 3) [x, y, r].
    """
    sc = laser.scan(params.laser, pose, world_segments, world_circles, rng)
    return perceive_scan(params, state, sc, position, dt)


def perceive_scan(params: PerceptionParams, state: tracking.TrackerState, sc: laser.Scan,
                  position, dt: float, people: np.ndarray | None = None,
                  centre=None) -> tuple[Perception, tracking.TrackerState]:
    """The pass of :func:`perceive` on a scan already taken (a real sensor's).

    ``people`` (n, 5) [x, y, vx, vy, r]: moving objects tracked elsewhere (a people
    tracker's topic). They are the pass's ``obstacles`` instead of the tracker's, which is
    left as it was, and the clusters they account for are kept out of the lines.
    ``centre`` (2,) [m]: the robot's centre, whose footprint is ignored (default: the
    scan's origin, a laser at the axle's centre).
    """
    centre = sc.origin if centre is None else np.asarray(centre, dtype=float)
    if params.footprint_radius > 0:
        sc = without_footprint(sc, centre, params.footprint_radius)
    seg_params = params.segmentation
    if params.laser.noise_std > seg_params.noise_std:
        seg_params = replace(seg_params, noise_std=params.laser.noise_std)
    clusters = segmentation.segment(sc, seg_params, params.laser.angle_step)
    free = segmentation.free_edges(clusters, params.laser.n_beams)
    det, det_cluster = tracking.detect_objects(clusters, sc.origin, params.laser.angle_step,
                                               params.tracker.max_diameter, free)
    if params.footprint_radius > 0 and len(det):  # a ring round the sensor centres on it
        outside = np.linalg.norm(det[:, :2] - centre, axis=1) > params.footprint_radius
        det, det_cluster = det[outside], det_cluster[outside]
    is_static = np.ones(len(clusters), dtype=bool)
    if people is None:
        state, track_of = tracking.update(state, det, dt, params.tracker)
        moving = state.moving(params.tracker)
        det_moving = np.zeros(len(det), dtype=bool)
        det_moving[track_of >= 0] = moving[track_of[track_of >= 0]]
        is_static[det_cluster[det_moving]] = False
        obstacles = state.obstacles(params.tracker)
    else:
        obstacles = np.asarray(people, dtype=float).reshape(-1, 5)
        is_static &= ~_explained(clusters, obstacles, params.tracker.gate)
    static = np.flatnonzero(is_static)
    chains, _ = segmentation.cluster_chains(clusters, seg_params, static)
    segs, chain_of = segmentation.chain_segments(chains)
    chosen = lines.select_lines(lines.chain_lines(segs, chain_of, position), params.n_lines)
    return Perception(sc, clusters, det, chains, chosen, obstacles), state


def _explained(clusters: segmentation.Clusters, people: np.ndarray, margin: float
               ) -> np.ndarray:
    """(c,) whether every return of a cluster lies within ``margin`` [m] of one person's
    outline: that cluster is the person, not structure."""
    out = np.zeros(len(clusters), dtype=bool)
    if len(people) == 0 or len(clusters) == 0:
        return out
    gap = (np.linalg.norm(clusters.points[:, None, :] - people[None, :, :2], axis=2)
           - people[None, :, 4])  # (p, n): distance of each return to each outline
    for c, (a, b) in enumerate(clusters.bounds):
        out[c] = bool(np.any(np.all(np.abs(gap[a:b]) <= margin, axis=0)))
    return out


def without_footprint(sc: laser.Scan, centre, radius: float) -> laser.Scan:
    """``sc`` with its returns closer than ``radius`` [m] to ``centre`` (2,) made no
    returns (NaN: no information, REP 117)."""
    inside = laser.inside_circle(sc.origin, sc.angles, sc.ranges, centre, radius)
    if not inside.any():
        return sc
    return replace(sc, ranges=np.where(inside, np.nan, sc.ranges))
