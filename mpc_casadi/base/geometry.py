"""Plane geometry shared by every layer, vectorised with NumPy broadcasting.

Points and vectors are arrays whose last axis has length 2; every function broadcasts
over the leading axes, so one call handles all obstacles and all trajectory points.
Nothing here divides by a norm that may be zero without guarding it: degenerate inputs
(zero vectors, a point on a circle's centre) give finite, documented answers.
"""

from __future__ import annotations

import math

import numpy as np

#: Norms below this are treated as zero [m or m/s].
TINY = 1e-12


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Scalar product over the last axis."""
    return np.einsum("...i,...i->...", a, b)


def norm(v: np.ndarray) -> np.ndarray:
    return np.sqrt(dot(v, v))


def perp(v: np.ndarray) -> np.ndarray:
    """v rotated by +90 degrees."""
    v = np.asarray(v, dtype=float)
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


def unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(v / ||v||, ||v||); a zero vector gives the unit x axis (and norm 0)."""
    v = np.asarray(v, dtype=float)
    n = norm(v)
    safe = n > TINY
    u = np.where(safe[..., None], v / np.where(safe, n, 1.0)[..., None], [1.0, 0.0])
    return u, n


def signed_distance(p: np.ndarray, normal: np.ndarray, p0: np.ndarray) -> np.ndarray:
    """d_perp(P, l) (Eq. 4.12): positive on the side v_l points to when applied in p0.

    A zero normal gives 0 (the line is undefined; every point is "on" it).
    """
    u, n = unit(normal)
    return np.where(n > TINY, dot(np.asarray(p, float) - p0, u), 0.0)


def distance_to_line(p: np.ndarray, normal: np.ndarray, p0: np.ndarray) -> np.ndarray:
    """d(P, l) (Eq. 4.9-4.11)."""
    return np.abs(signed_distance(p, normal, p0))


def back_point(p_o: np.ndarray, v_unit: np.ndarray, d_s: np.ndarray) -> np.ndarray:
    """P_b (Eq. 4.18): the point of the enlarged obstacle furthest behind its motion."""
    return p_o - np.asarray(d_s)[..., None] * v_unit


def tangent_points(p: np.ndarray, center: np.ndarray, radius: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The two points where tangents from p touch the circle (center, radius).

    Returns (T1, T2, exists). T1 is counter-clockwise of the direction center->p seen
    from the centre, T2 clockwise. When p is inside the circle there is no tangent:
    exists is False and both points are the circle point nearest to p (finite).
    """
    p = np.asarray(p, float)
    d = p - center
    u, dist = unit(d)
    r = np.asarray(radius, float)
    exists = dist >= r
    cos_a = np.clip(r / np.where(dist > TINY, dist, 1.0), 0.0, 1.0)
    cos_a = np.where(exists, cos_a, 1.0)
    sin_a = np.sqrt(1.0 - cos_a**2)
    w = perp(u)
    base = center + (r * cos_a)[..., None] * u
    off = (r * sin_a)[..., None] * w
    return base + off, base - off, exists


def tangent_intersection(center: np.ndarray, radius: np.ndarray, u1: np.ndarray,
                         u2: np.ndarray) -> np.ndarray:
    """Where the tangents at center + r u1 and center + r u2 meet (u1, u2 unit radii).

    The meeting point lies on the bisector of u1 and u2 at distance r / cos(half angle):
    center + r (u1 + u2) / (1 + u1.u2). Finite unless u1 = -u2 (parallel tangents); that
    case is clipped to a far but finite point, which callers exclude.
    """
    den = np.maximum(1.0 + dot(u1, u2), 1e-9)
    return center + (np.asarray(radius, float) / den)[..., None] * (u1 + u2)


def intersect_lines(p1: np.ndarray, d1: np.ndarray, p2: np.ndarray, d2: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Intersection of the lines p1 + s d1 and p2 + t d2: (point, ok); parallel -> p1."""
    cross = d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0]
    ok = np.abs(cross) > TINY * np.maximum(norm(d1) * norm(d2), TINY)
    w = p2 - p1
    s = (w[..., 0] * d2[..., 1] - w[..., 1] * d2[..., 0]) / np.where(ok, cross, 1.0)
    return p1 + np.where(ok, s, 0.0)[..., None] * d1, ok


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of points p to segments [a, b] (a == b allowed)."""
    px, py = p[..., 0] - a[..., 0], p[..., 1] - a[..., 1]
    bx, by = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    t = np.clip((px * bx + py * by) / np.maximum(bx * bx + by * by, TINY), 0.0, 1.0)
    return np.hypot(px - t * bx, py - t * by)


def segment_segment_distance(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray
                     ) -> np.ndarray:
    """Minimum distance between segments [a0, a1] and [b0, b1] (broadcast)."""
    da, db = a1 - a0, b1 - b0

    def side(o, d, q):
        return d[..., 0] * (q[..., 1] - o[..., 1]) - d[..., 1] * (q[..., 0] - o[..., 0])

    # Proper crossing: the endpoints of each lie strictly on both sides of the other.
    crosses = ((side(a0, da, b0) * side(a0, da, b1) < 0)
               & (side(b0, db, a0) * side(b0, db, a1) < 0))
    ends = np.minimum(np.minimum(point_segment_distance(a0, b0, b1),
                                 point_segment_distance(a1, b0, b1)),
                      np.minimum(point_segment_distance(b0, a0, a1),
                                 point_segment_distance(b1, a0, a1)))
    return np.where(crosses, 0.0, ends)


def polyline_samples(corners: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Points every ``spacing`` along a polyline from its first corner, end excluded.

    Returns (samples (K, 2), index of the first sample at or after each corner). An
    empty or zero-length polyline gives no samples. The polyline's last corner is left
    to the caller, which joins the following trajectory there.
    """
    corners = np.asarray(corners, float).reshape(-1, 2)
    legs = corners[1:] - corners[:-1]
    # A few corners: their lengths by scalar arithmetic (the same operations as arrays,
    # in the same order, so the same numbers), the samples as arrays.
    arc_list, seg_list, total = [0.0], [], 0.0
    for dx, dy in legs.tolist():
        length = math.sqrt(dx * dx + dy * dy)
        total += length
        arc_list.append(total)
        seg_list.append(max(length, TINY))
    if len(corners) < 2 or total <= TINY:
        return np.empty((0, 2)), np.zeros(len(corners), dtype=int)
    arc, seg = np.array(arc_list), np.array(seg_list)
    s = np.arange(0.0, total - 1e-9, spacing)
    # ndarray methods and take, not the np.* wrappers and fancy indexing: same numbers,
    # a third of the time on these short arrays.
    leg = arc.searchsorted(s, "right")
    leg -= 1
    np.minimum(leg, len(seg) - 1, out=leg)
    frac = s - arc.take(leg)
    frac /= seg.take(leg)
    samples = legs.take(leg, axis=0)
    samples *= frac[:, None]
    samples += corners.take(leg, axis=0)
    return samples, s.searchsorted(arc - 1e-9)


def unit_or(v: np.ndarray, fallback: np.ndarray, tiny: float = 1e-9) -> np.ndarray:
    """v / ||v|| over the last axis, ``fallback`` (broadcast) where ||v|| <= ``tiny``."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    ok = n > tiny
    return np.where(ok, v / np.where(ok, n, 1.0), fallback)


def wall_lines(p_a, p_b, position) -> tuple[np.ndarray, np.ndarray]:
    """Maximally-violated lines of segments (p_a, p_b) seen from ``position`` (thesis 3.7.2).

    p_a, p_b: endpoints (m, 2); position (2,). Returns unit normals h (m, 2) and offsets
    l (m,) with h . position <= l, each segment on the far side (touching its line):
    the closest endpoint's line when the projection falls outside the segment, the
    segment's own line when inside. A position on a segment gets the segment's own normal;
    a degenerate segment (p_a == p_b) under the position gets +x.
    """
    p_a = np.asarray(p_a, dtype=float).reshape(-1, 2)
    p_b = np.asarray(p_b, dtype=float).reshape(-1, 2)
    pos = np.asarray(position, dtype=float).reshape(2)
    ab = p_b - p_a
    outside = (np.einsum("ij,ij->i", pos - p_a, ab) <= 0) | (
        np.einsum("ij,ij->i", pos - p_b, -ab) <= 0)
    normal = np.stack([p_a[:, 1] - p_b[:, 1], p_b[:, 0] - p_a[:, 0]], axis=1)
    unit_normal = unit_or(normal, np.array([1.0, 0.0]))

    near_a = np.linalg.norm(pos - p_a, axis=1) <= np.linalg.norm(pos - p_b, axis=1)
    closest = np.where(near_a[:, None], p_a, p_b)
    h_out = unit_or(closest - pos, unit_normal)  # on the endpoint: the segment's normal
    l_out = np.einsum("ij,ij->i", h_out, closest)

    h_in = unit_normal
    norm_ = np.maximum(np.linalg.norm(normal, axis=1), 1e-300)
    l_in = (p_b[:, 0] * p_a[:, 1] - p_a[:, 0] * p_b[:, 1]) / norm_
    flip = h_in @ pos > l_in  # Eq. 3.70: take the half-plane that holds the robot
    h_in = np.where(flip[:, None], -h_in, h_in)
    l_in = np.where(flip, -l_in, l_in)
    return np.where(outside[:, None], h_out, h_in), np.where(outside, l_out, l_in)
