"""The simulator's side of perception: one sensing step, and what is kept for plots.

With ``sensor.mode: laser`` the closed loop calls :func:`sense` each control step instead
of reading ground truth: the laser scans the map and the pedestrians (``World.scan``), the
tracker's state (carried by the loop as run state) is updated, and the controller gets
tracked objects and the chosen line segments.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..base.geometry import point_segment_distance
from ..perception import laser, pipeline, tracking


@dataclass(frozen=True)
class Sensed:
    """What the controller gets in one step, and the pass that produced it."""

    obstacles: np.ndarray
    """Tracked moving objects (n, 5) [x, y, vx, vy, r]."""
    segments: np.ndarray
    """Segments of the chosen line constraints (k, 2, 2)."""
    perception: pipeline.Perception


def sense(params: pipeline.PerceptionParams, state: tracking.TrackerState, scan: laser.Scan,
          p, dt: float) -> tuple[Sensed, tracking.TrackerState]:
    """Perceive ``scan`` (``World.scan``), place the lines for P = ``p``, and update the
    tracker by ``dt`` [s]."""
    out, state = pipeline.perceive_scan(params, state, scan, p, dt)
    return Sensed(out.obstacles, out.segments, out), state


@dataclass(frozen=True)
class Snapshot:
    """A perception pass kept for plots: at step time ``t``, with the truth it saw."""

    t: float
    clearance: float
    """Robot centre's distance to the nearest true obstacle or wall, minus radii [m]."""
    perception: pipeline.Perception
    truth: np.ndarray
    """True pedestrians (k, 3) [x, y, r]."""


def keep_snapshots(kept: dict, t: float, sensed: Sensed, pose, true_obstacles,
                   map_segments, robot_radius: float) -> dict:
    """Keep the pass of closest approach (``closest``) and the latest (``last``); returns
    the new dict (the old one is not changed)."""
    obs = np.asarray(true_obstacles, dtype=float).reshape(-1, 5)
    d = np.linalg.norm(obs[:, :2] - pose[:2], axis=1) - obs[:, 4]
    walls = [float(point_segment_distance(np.asarray(pose[:2], dtype=float), a, b))
             for a, b in np.asarray(map_segments, dtype=float).reshape(-1, 2, 2)]
    clearance = float(min([*d, *walls], default=np.inf)) - robot_radius
    snap = Snapshot(t, clearance, sensed.perception, obs[:, [0, 1, 4]])
    closest = kept.get("closest")
    if closest is None or clearance < closest.clearance:
        closest = snap
    return {"closest": closest, "last": snap}


def label_tracks(tracks, true_obstacles, max_distance: float = 1.0) -> np.ndarray:
    """For logs only: the scenario index of the true obstacle nearest each track (n,), -1
    when none is within ``max_distance`` [m]. Nothing that controls the robot uses it."""
    tracks = np.asarray(tracks, dtype=float).reshape(-1, 5)
    truth = np.asarray(true_obstacles, dtype=float).reshape(-1, 5)
    if len(tracks) == 0 or len(truth) == 0:
        return np.full(len(tracks), -1, dtype=int)
    d = np.linalg.norm(tracks[:, None, :2] - truth[None, :, :2], axis=2)
    nearest = np.argmin(d, axis=1)
    return np.where(d[np.arange(len(tracks)), nearest] <= max_distance, nearest, -1)
