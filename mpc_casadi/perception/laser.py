"""A simulated 360-degree 2D laser scanner (thesis 3.1: two scanners merged into one scan).

Beams leave the sensor origin at evenly spaced angles; each returns the distance to the
first map segment or pedestrian circle it meets, or ``inf`` when nothing is within range.
Noise and dropouts come from a ``numpy.random.Generator`` the caller passes in, so a scan is
a pure function of its inputs. Everything is vectorised over beams x targets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LaserSpec:
    """What the scanner is (defaults: a SICK TiM561, thesis 5.6)."""

    range_max: float = 10.0
    """Largest distance returned [m]; farther hits read as no return."""
    resolution_deg: float = 0.33
    """Angle between consecutive beams [deg]."""
    noise_std: float = 0.0
    """Standard deviation of Gaussian noise added to each returned range [m]."""
    dropout: float = 0.0
    """Probability that a beam returns nothing, independently per beam [0-1]."""

    def __post_init__(self) -> None:
        if not (self.range_max > 0 and 0 < self.resolution_deg <= 360):
            raise ValueError("laser range_max must be > 0 and resolution_deg in (0, 360]")
        if not (self.noise_std >= 0 and 0 <= self.dropout <= 1):
            raise ValueError("laser noise_std must be >= 0 and dropout in [0, 1]")

    @property
    def n_beams(self) -> int:
        return max(1, math.ceil(360.0 / self.resolution_deg - 1e-9))

    @property
    def angle_step(self) -> float:
        """Angle between beams [rad] (360 deg / n_beams, so the scan closes on itself)."""
        return 2.0 * math.pi / self.n_beams

    def beam_angles(self) -> np.ndarray:
        """Beam angles in the sensor frame, in [-pi, pi) increasing (n_beams,) [rad]."""
        return -math.pi + self.angle_step * np.arange(self.n_beams)


@dataclass(frozen=True)
class Scan:
    """One scan in the world frame."""

    origin: np.ndarray
    """Sensor position (2,) [m]."""
    angles: np.ndarray
    """World-frame beam angles (n,), increasing (counter-clockwise) [rad]."""
    ranges: np.ndarray
    """Measured ranges (n,) [m]; ``inf`` where there is no return."""

    @property
    def valid(self) -> np.ndarray:
        return np.isfinite(self.ranges)

    def points(self) -> np.ndarray:
        """End points (n, 2) [m]; NaN where there is no return."""
        r = np.where(self.valid, self.ranges, np.nan)
        return self.origin + r[:, None] * np.stack([np.cos(self.angles), np.sin(self.angles)], 1)


def inside_circle(origin, angles, ranges, centre, radius: float) -> np.ndarray:
    """(n,) whether each beam's return (from ``origin`` (2,) at ``angles`` (n,) [rad],
    ``ranges`` (n,) [m]) lies closer than ``radius`` [m] to ``centre`` (2,); False for a
    beam with no return (a non-finite range)."""
    ranges = np.asarray(ranges, dtype=float)
    ok = np.isfinite(ranges)
    r = np.where(ok, ranges, 0.0)
    pts = np.asarray(origin, dtype=float) + r[:, None] * np.stack(
        [np.cos(angles), np.sin(angles)], axis=1)
    return ok & (np.linalg.norm(pts - np.asarray(centre, dtype=float), axis=1) < radius)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def ray_segment_distances(origin, directions, segments) -> np.ndarray:
    """Distance along each unit ray to each segment (n, m); ``inf`` where it misses.

    origin (2,); directions (n, 2) unit vectors; segments (m, 2, 2).
    """
    segments = np.asarray(segments, dtype=float).reshape(-1, 2, 2)
    a = segments[:, 0]  # (m, 2)
    e = segments[:, 1] - a
    w = a - origin  # (m, 2)
    d = directions[:, None, :]  # (n, 1, 2)
    denom = _cross(d, e[None])  # (n, m)
    parallel = np.abs(denom) < 1e-12
    safe = np.where(parallel, 1.0, denom)
    t = _cross(w[None], e[None]) / safe
    s = _cross(w[None], d) / safe
    hit = ~parallel & (t >= 0.0) & (s >= 0.0) & (s <= 1.0)
    return np.where(hit, t, np.inf)


def ray_circle_distances(origin, directions, circles) -> np.ndarray:
    """Distance along each unit ray to each circle's boundary (n, k); ``inf`` on a miss.

    circles (k, 3) [x, y, r]. A sensor inside a circle sees its boundary from inside (the
    body touching the robot is still a return, not a blind spot).
    """
    circles = np.asarray(circles, dtype=float).reshape(-1, 3)
    oc = origin - circles[:, :2]  # (k, 2)
    b = directions @ oc.T  # (n, k)
    c = np.einsum("ij,ij->i", oc, oc) - circles[:, 2] ** 2  # (k,)
    disc = b * b - c
    root = np.sqrt(np.maximum(disc, 0.0))
    near, far = -b - root, -b + root
    t = np.where(near >= 0.0, near, far)
    return np.where((disc >= 0.0) & (t >= 0.0), t, np.inf)


def world_angles(spec: LaserSpec, theta: float) -> tuple[np.ndarray, np.ndarray]:
    """The beams of a sensor at heading ``theta`` [rad] in the world frame, counter-clockwise
    from -pi: their angles (n,) and, for each, its beam in the sensor's own order (n,)."""
    angles = (spec.beam_angles() + theta + math.pi) % (2.0 * math.pi) - math.pi
    order = np.argsort(angles, kind="stable")
    return angles[order], order


def placed(spec: LaserSpec, pose, sensor_ranges) -> Scan:
    """A scan measured in the sensor's own beam order (``beam_angles``; a LaserScan
    message's ``ranges``), placed at ``pose`` [x, y, theta] of the sensor: the scan
    :func:`scan` would have returned there."""
    pose = np.asarray(pose, dtype=float)
    angles, order = world_angles(spec, pose[2])
    return Scan(pose[:2].copy(), angles, np.asarray(sensor_ranges, dtype=float)[order])


def sensor_ranges(spec: LaserSpec, theta: float, scan_: Scan) -> np.ndarray:
    """The ranges of ``scan_`` (taken at heading ``theta``) in the sensor's own beam order,
    the inverse of :func:`placed`."""
    out = np.empty(spec.n_beams)
    out[world_angles(spec, theta)[1]] = scan_.ranges
    return out


def scan(spec: LaserSpec, pose, segments, circles, rng: np.random.Generator | None) -> Scan:
    """Cast every beam from ``pose`` = [x, y, theta] against segments (m, 2, 2) and circles
    (k, 3) [x, y, r]. ``rng`` draws noise and dropouts (may be None when both are 0)."""
    pose = np.asarray(pose, dtype=float)
    origin = pose[:2].copy()
    angles, _ = world_angles(spec, pose[2])
    directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    ranges = np.full(len(angles), np.inf)
    if np.size(segments):
        ranges = np.minimum(ranges, ray_segment_distances(origin, directions, segments).min(1))
    if np.size(circles):
        ranges = np.minimum(ranges, ray_circle_distances(origin, directions, circles).min(1))
    if spec.noise_std > 0 or spec.dropout > 0:
        if rng is None:
            raise ValueError("a laser with noise or dropouts needs a numpy Generator")
        hit = np.isfinite(ranges)
        if spec.noise_std > 0:
            ranges = np.where(hit, ranges + rng.normal(0.0, spec.noise_std, len(ranges)), ranges)
            ranges = np.maximum(ranges, 0.0)
        if spec.dropout > 0:
            ranges = np.where(rng.random(len(ranges)) < spec.dropout, np.inf, ranges)
    ranges = np.where(ranges <= spec.range_max, ranges, np.inf)
    return Scan(origin, angles, ranges)
