"""Line constraints from perceived convex chains (thesis 3.7.2).

Each segment of a chain gets its maximally-violated line from
:func:`mpc_casadi.base.geometry.wall_lines` (closest endpoint when the robot's projection
falls outside the segment, the segment's own line when inside). A convex chain then needs
one line only: among its segments' lines, those that leave the whole chain on the far side,
the one farthest from the robot ("maximally violated", it frees the most space). When no
line of a chain covers all of it (the robot inside its hull), every segment keeps its own.

Lines that add nothing (their chain lies beyond a nearer chain's line, as the pieces of a
wall cut by shadows do) are dropped. The constraints that bind are the closest ones:
:func:`select_lines` keeps at most ``n_max`` of them, nearest first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..base.geometry import wall_lines

#: A vertex counts as on the far side when h . v >= l - COVER_TOL [m] (noise in the fit).
COVER_TOL = 1e-9


@dataclass(frozen=True)
class LineConstraints:
    """Chosen half-planes h . xi <= l, nearest first."""

    h: np.ndarray
    """Unit normals (k, 2), pointing from the robot towards the obstacle."""
    l: np.ndarray
    """Offsets (k,) [m]: the line touches the segment (no robot radius added)."""
    segments: np.ndarray
    """(k, 2, 2) the segment whose line it is: the controller's :func:`wall_line` of this
    segment from the same position gives back the same line."""
    distance: np.ndarray
    """Distance of the robot from each line (k,) [m]."""


def chain_lines(segments: np.ndarray, chain_of: np.ndarray, position,
                redundancy: float = 0.05) -> LineConstraints:
    """One line per convex chain (or per segment where a chain cannot be covered by one),
    nearest first, without the redundant ones.

    segments (s, 2, 2), chain_of (s,) the chain index of each segment, position (2,).
    A chain whose segments all lie beyond (within ``redundancy`` [m]) the line of a nearer
    chain needs no line of its own: a wall cut into pieces by the shadows of pedestrians is
    one constraint, not one per piece.
    """
    segments = np.asarray(segments, dtype=float).reshape(-1, 2, 2)
    chain_of = np.asarray(chain_of, dtype=int).reshape(-1)
    pos = np.asarray(position, dtype=float)
    if len(segments) == 0:
        return LineConstraints(np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2, 2)), np.zeros(0))
    order = np.argsort(chain_of, kind="stable")  # chains contiguous
    segments, chain_of = segments[order], chain_of[order]
    h, l = wall_lines(segments[:, 0], segments[:, 1], pos)
    dist = l - h @ pos
    # side[i, j]: how far segment j's nearer endpoint lies beyond line i.
    side = (h @ segments.reshape(-1, 2).T - l[:, None]).reshape(len(h), -1, 2).min(axis=2)
    starts = np.flatnonzero(np.r_[True, chain_of[1:] != chain_of[:-1]])
    # covers[i]: line i leaves its whole chain beyond it.
    covers = np.minimum.reduceat(np.where(side >= -COVER_TOL, 1, 0), starts, axis=1)[
        np.arange(len(h)), np.searchsorted(starts, np.arange(len(h)), side="right") - 1] == 1
    # Per chain, the farthest covering line; a chain without one keeps all its segments.
    score = np.where(covers, dist, -np.inf)
    best = starts + np.array([np.argmax(score[a:b]) for a, b in
                              zip(starts, np.r_[starts[1:], len(h)], strict=True)], dtype=int)
    chain_ok = np.isfinite(score[best])
    lines_idx, group_start = [], []  # candidate line, and the first of the segments it covers
    pos_in = 0
    perm = []
    for c, (a, b) in enumerate(zip(starts, np.r_[starts[1:], len(h)], strict=True)):
        if chain_ok[c]:
            lines_idx.append(int(best[c]))
            group_start.append(pos_in)
            perm.extend(range(a, b))
            pos_in += b - a
        else:
            for m in range(a, b):
                lines_idx.append(m)
                group_start.append(pos_in)
                perm.append(m)
                pos_in += 1
    cand = np.asarray(lines_idx, dtype=int)
    # dominated[k, c]: candidate c's segments all lie beyond candidate k's line (within the
    # redundancy tolerance).
    dominated = (np.minimum.reduceat(side[np.ix_(cand, perm)], group_start, axis=1)
                 >= -redundancy).tolist()
    keep: list[int] = []
    for c in np.argsort(dist[cand], kind="stable").tolist():
        if not any(dominated[k][c] for k in keep):
            keep.append(c)
    k = cand[np.asarray(keep, dtype=int)]
    return LineConstraints(h[k], l[k], segments[k], dist[k])


def select_lines(lines: LineConstraints, n_max: int) -> LineConstraints:
    """The ``n_max`` nearest lines (the ones that bind first), nearest first."""
    order = np.argsort(lines.distance, kind="stable")[: max(n_max, 0)]
    return LineConstraints(lines.h[order], lines.l[order], lines.segments[order],
                           lines.distance[order])
