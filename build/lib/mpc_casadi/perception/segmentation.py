"""Segmentation and convexification of a laser scan (thesis 3.1, ``obstacle_mpc``).

1. **Segmentation**: consecutive returns farther apart than an adaptive breakpoint
   distance (Borges and Aldon's, which grows with range and with the angle between the
   beams, so a wall seen at a grazing angle stays one cluster) start a new cluster. Beams
   without a return are skipped, so a few dropouts do not split an object.
2. **Lines**: each cluster becomes a polyline by iterative end-point fit (split until every
   point is within ``line_tolerance`` of its chord).
3. **Convexification**: a polyline is split at its concave vertices (seen from the sensor,
   the chain turns left there, as at the corner of a room), leaving convex chains. One
   half-plane can separate the sensor from a whole convex chain (:mod:`.lines`).

Input and output are arrays; nothing is kept between scans.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .laser import Scan


@dataclass(frozen=True)
class SegmentationParams:
    """Thresholds of the segmentation (chosen; the thesis does not give them)."""

    min_gap: float = 0.15
    """Smallest breakpoint distance between consecutive returns [m]."""
    max_gap: float = 0.6
    """Largest breakpoint distance [m] (the adaptive one grows without bound near lambda)."""
    max_skipped_beams: int = 3
    """Beams without a return that may lie inside a cluster (dropouts) [-]."""
    incidence_deg: float = 10.0
    """Smallest incidence angle lambda of a surface still kept as one cluster [deg]."""
    noise_std: float = 0.0
    """Range noise; adds 3 sigma to the breakpoint distance [m]."""
    min_points: int = 3
    """Clusters with fewer returns are dropped as noise."""
    line_tolerance: float = 0.05
    """Largest distance of a return from its line in the polyline fit [m]; at least
    4 ``noise_std``, so noise alone does not split a line."""
    concave_tolerance_deg: float = 5.0
    """Left turns smaller than this are treated as straight (noise), not concave [deg]."""


@dataclass(frozen=True)
class Clusters:
    """Returns of one scan grouped into clusters, contiguous in (rotated) scan order."""

    points: np.ndarray
    """Returns (p, 2) [m], counter-clockwise around the sensor."""
    ranges: np.ndarray
    """Their ranges (p,) [m]."""
    beams: np.ndarray
    """Their beam indices (p,)."""
    bounds: np.ndarray
    """(c, 2) start and stop index into ``points`` of each cluster."""

    def __len__(self) -> int:
        return len(self.bounds)

    def cluster(self, i: int) -> np.ndarray:
        a, b = self.bounds[i]
        return self.points[a:b]


def segment(scan: Scan, params: SegmentationParams, angle_step: float) -> Clusters:
    """Group the returns of ``scan`` into clusters (breakpoint detection)."""
    idx = np.flatnonzero(scan.valid)
    n_beams = len(scan.ranges)
    if len(idx) == 0:
        return Clusters(np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=int),
                        np.zeros((0, 2), dtype=int))
    pts = scan.points()[idx]
    rng = scan.ranges[idx]
    # Gap after each return to the next one, cyclically (the scan closes on itself).
    nxt = np.roll(np.arange(len(idx)), -1)
    beams_between = (idx[nxt] - idx) % n_beams
    beams_between[beams_between == 0] = n_beams  # a single return: the gap is the whole turn
    dphi = beams_between * angle_step
    lam = math.radians(params.incidence_deg)
    with np.errstate(divide="ignore", invalid="ignore"):
        adaptive = rng * np.sin(dphi) / np.sin(lam - dphi)
    d_max = np.clip(adaptive, params.min_gap, params.max_gap) + 3.0 * params.noise_std
    joinable = (dphi < lam) & (beams_between <= params.max_skipped_beams + 1)
    d_max = np.where(joinable, d_max, -np.inf)
    gap = np.linalg.norm(pts[nxt] - pts, axis=1)
    breaks = np.flatnonzero(gap > d_max)  # a cluster ends after each of these
    if len(breaks) == 0:  # one closed cluster around the sensor: cut it at the widest gap
        breaks = np.array([int(np.argmax(gap))])
    # Rotate so that the first cluster starts right after a break (wrap-around clusters
    # become contiguous).
    shift = int(breaks[-1]) + 1
    pts, rng, idx = np.roll(pts, -shift, axis=0), np.roll(rng, -shift), np.roll(idx, -shift)
    ends = (breaks - shift) % len(idx) + 1
    ends = np.sort(ends)
    starts = np.concatenate([[0], ends[:-1]])
    bounds = np.stack([starts, ends], axis=1)
    bounds = bounds[(bounds[:, 1] - bounds[:, 0]) >= params.min_points]
    return Clusters(pts, rng, idx, bounds.astype(int))


def free_edges(clusters: Clusters, n_beams: int) -> np.ndarray:
    """(c,) whether both ends of each cluster are in front of their neighbouring beams (no
    return there, or a farther one). A cluster whose end is hidden behind something nearer
    has an unreliable extent: a wall seen between two pedestrians appears to move with
    their shadows (``find_moving_objects`` checks the same at the edges)."""
    if len(clusters) == 0:
        return np.zeros(0, dtype=bool)
    p = len(clusters.points)
    starts, stops = clusters.bounds[:, 0], clusters.bounds[:, 1]
    ok = np.ones(len(starts), dtype=bool)
    for end, nb in ((starts, (starts - 1) % p), (stops - 1, stops % p)):
        gap = np.abs(clusters.beams[nb] - clusters.beams[end])
        adjacent = (gap == 1) | (gap == n_beams - 1)
        ok &= ~(adjacent & (clusters.ranges[nb] < clusters.ranges[end]))
    return ok


def polyline(points: np.ndarray, tolerance: float) -> np.ndarray:
    """Indices of the vertices of the iterative end-point fit of ``points`` (p, 2)."""
    if len(points) <= 2:
        return np.arange(len(points))
    return polylines(points, np.array([[0, len(points)]]), tolerance)[0]


def polylines(points: np.ndarray, bounds: np.ndarray, tolerance: float) -> list[np.ndarray]:
    """Iterative end-point fit of every run ``points[start:stop]`` in ``bounds`` (c, 2) (each
    at least 2 points): a run is split at its return farthest from its chord while that is
    farther than ``tolerance`` [m]. All runs are split level by level at once (a few NumPy
    calls per level instead of per split). Returns the vertex indices (into ``points``) of
    each run."""
    bounds = np.asarray(bounds, dtype=int).reshape(-1, 2)
    keep = np.zeros(len(points), dtype=bool)
    keep[bounds[:, 0]] = keep[bounds[:, 1] - 1] = True
    a, b = bounds[:, 0], bounds[:, 1] - 1  # intervals [a, b], ends kept
    while True:
        inner = b - a - 1
        a, b, inner = a[inner > 0], b[inner > 0], inner[inner > 0]
        if len(a) == 0:
            break
        offsets = np.concatenate([[0], np.cumsum(inner)[:-1]])
        which = np.repeat(np.arange(len(a)), inner)
        idx = a[which] + 1 + np.arange(int(inner.sum())) - offsets[which]
        chord = (points[b] - points[a])[which]
        length = np.hypot(chord[:, 0], chord[:, 1])
        rel = points[idx] - points[a[which]]
        dist = np.where(length > 1e-12,
                        np.abs(chord[:, 0] * rel[:, 1] - chord[:, 1] * rel[:, 0])
                        / np.maximum(length, 1e-12),
                        np.hypot(rel[:, 0], rel[:, 1]))
        worst = np.maximum.reduceat(dist, offsets)
        # The first point of each interval at its maximum (argmax per interval).
        at_max = np.flatnonzero(dist == worst[which])
        first = at_max[np.r_[True, which[at_max[1:]] != which[at_max[:-1]]]]
        split = worst[which[first]] > tolerance
        m, ia = idx[first][split], which[first][split]
        keep[m] = True
        a, b = np.concatenate([a[ia], m]), np.concatenate([m, b[ia]])
    kept = np.flatnonzero(keep)  # all inside the runs, in order
    order = np.argsort(bounds[:, 0], kind="stable")
    cuts = np.searchsorted(kept, bounds[order, 0])
    pieces = np.split(kept, cuts[1:])
    out: list[np.ndarray] = [np.zeros(0, dtype=int)] * len(bounds)
    for j, piece in zip(order.tolist(), pieces, strict=True):
        out[j] = piece
    return out


def fit_vertices(points: np.ndarray, polylines: list[np.ndarray], split: bool = True):
    """Refit polylines on ``points`` (p, 2): each polyline is an index array of its vertices
    (at least 2). Each piece ``points[idx[k]:idx[k+1]+1]`` becomes its total-least-squares
    line; interior vertices go where consecutive lines meet, the ends are projected on their
    lines. Using every return, not just the two at the ends, keeps noise out of a line's
    direction. All pieces of all polylines are fitted at once; returns the vertex arrays
    (``split=False``: all vertices in a row, each one's polyline, and first/last flags)."""
    if not polylines:
        return []
    a = np.concatenate([idx[:-1] for idx in polylines])
    b = np.concatenate([idx[1:] for idx in polylines]) + 1
    sums = np.concatenate([np.zeros((1, 5)), np.cumsum(np.column_stack(
        [points, points[:, 0] ** 2, points[:, 1] ** 2, points[:, 0] * points[:, 1]]),
        axis=0)])
    m = (sums[b] - sums[a]) / (b - a)[:, None]
    mean = m[:, :2]
    sxx, syy = m[:, 2] - mean[:, 0] ** 2, m[:, 3] - mean[:, 1] ** 2
    sxy = m[:, 4] - mean[:, 0] * mean[:, 1]
    phi = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)  # direction of largest spread
    d = np.stack([np.cos(phi), np.sin(phi)], axis=1)

    # Vertex k of a polyline with pieces j0..j1: the start of piece j0+k (and the end of
    # piece j0+k-1). Project each raw vertex on the piece before and the piece after it.
    n_pieces = np.array([len(idx) - 1 for idx in polylines])
    corner = points[np.concatenate(polylines)]
    # Vertex v (of all polylines in a row) belongs to polyline q; the piece after it is
    # v - q (pieces are numbered in a row too), the piece before it v - q - 1.
    q = np.repeat(np.arange(len(polylines)), n_pieces + 1)
    v = np.arange(len(q))
    first_vertex = np.concatenate([[0], np.cumsum(n_pieces + 1)[:-1]])
    is_first = v == first_vertex[q]
    is_last = v == first_vertex[q] + n_pieces[q]
    after = np.where(is_last, v - q - 1, v - q)
    before = np.where(is_first, v - q, v - q - 1)

    def project(p, j):
        return mean[j] + np.einsum("ij,ij->i", p - mean[j], d[j])[:, None] * d[j]

    verts = 0.5 * (project(corner, before) + project(corner, after))
    d1, d2 = d[before], d[after]
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    w = mean[after] - mean[before]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[:, 0] * d2[:, 1] - w[:, 1] * d2[:, 0]) / cross
    meet = mean[before] + t[:, None] * d1
    # Lines more than 2 deg apart meet at a stable point; farther than 0.3 m from the return
    # it is a short, noisy piece, and the projections stay.
    use = (np.abs(cross) > 0.035) & (np.linalg.norm(meet - corner, axis=1) < 0.3)
    verts = np.where(use[:, None], meet, verts)
    return np.split(verts, np.cumsum(n_pieces + 1)[:-1]) if split else (verts, q, is_first,
                                                                        is_last)


def convex_chains(vertices: np.ndarray, concave_tolerance_deg: float = 5.0) -> list[np.ndarray]:
    """Split a polyline (v, 2), ordered counter-clockwise around the sensor, at its concave
    vertices (left turns); returns the vertex arrays of the convex chains, sharing the
    vertices where they were split."""
    if len(vertices) <= 2:
        return [vertices]
    e = np.diff(vertices, axis=0)
    e1, e2 = e[:-1], e[1:]
    cross = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    norms = np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
    concave = cross > math.sin(math.radians(concave_tolerance_deg)) * norms
    cuts = np.flatnonzero(concave) + 1  # vertex indices where a new chain starts
    bounds = np.concatenate([[0], cuts, [len(vertices) - 1]])
    return [vertices[a : b + 1] for a, b in zip(bounds[:-1], bounds[1:], strict=True)]


def cluster_chains(clusters: Clusters, params: SegmentationParams,
                   which: np.ndarray | None = None) -> tuple[list[np.ndarray], np.ndarray]:
    """Polyline and convexify the clusters (all, or the indices in ``which``).

    Returns the convex chains (each (v, 2) vertices, v >= 2) and, for each, the index of the
    cluster it came from.
    """
    tolerance = max(params.line_tolerance, 4.0 * params.noise_std)
    idx = np.arange(len(clusters)) if which is None else np.asarray(which, dtype=int)
    if len(idx):
        idx = idx[np.diff(clusters.bounds[idx], axis=1)[:, 0] >= 2]
    if len(idx) == 0:
        return [], np.zeros(0, dtype=int)
    runs = polylines(clusters.points, clusters.bounds[idx], tolerance)
    verts, q, is_first, is_last = fit_vertices(clusters.points, runs, split=False)
    # Concave vertices (left turns, seen counter-clockwise around the sensor) cut chains,
    # as convex_chains does for one polyline.
    inner = np.flatnonzero(~is_first & ~is_last)
    e1, e2 = verts[inner] - verts[inner - 1], verts[inner + 1] - verts[inner]
    cross = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    norms = np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
    concave = np.zeros(len(verts), dtype=bool)
    concave[inner] = cross > math.sin(math.radians(params.concave_tolerance_deg)) * norms
    starts = np.flatnonzero(is_first | concave)
    stops = np.flatnonzero(is_last | concave)
    ends = stops[np.searchsorted(stops, starts, side="right")]
    chains = [verts[s : e + 1] for s, e in zip(starts.tolist(), ends.tolist(), strict=True)]
    return chains, idx[q[starts]]


def chain_segments(chains: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """All segments of the chains (s, 2, 2) and, for each, its chain index (s,)."""
    if not chains:
        return np.zeros((0, 2, 2)), np.zeros(0, dtype=int)
    verts = np.concatenate(chains)
    counts = np.array([len(c) for c in chains])
    last = np.cumsum(counts) - 1  # a chain's last vertex starts no segment
    start = np.ones(len(verts), dtype=bool)
    start[last] = False
    i = np.flatnonzero(start)
    return np.stack([verts[i], verts[i + 1]], axis=1), np.repeat(np.arange(len(chains)),
                                                                counts - 1)
