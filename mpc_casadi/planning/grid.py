"""A global path round walls and standing people: A* on an inflated cost grid.

The grid is Nav2's costmap in small (docs/planning.md, "The planner"): cells within the
robot's radius plus ``inflation`` of a wall or of a standing person's body are lethal,
and beyond that a cost falls off over ``cost_distance``, so that a path keeps clear where
there is room and still goes through a door. A* is ``pyastar2d``'s (C++, 8-connected,
weights >= 1); its staircase is then shortened by straight cuts that cost no more than
the stretch of path they replace, so the plan keeps its clearance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pyastar2d

from ..base.geometry import point_segment_distance

#: A straight cut may cost this much more than the stretch it replaces: the sampled cost
#: of a cut and the summed cost of the cells' staircase differ by a few per cent.
CUT_SLACK = 1.05
#: Every how many cells of A*'s path a corner may be.
CANDIDATE_EVERY = 3


@dataclass(frozen=True)
class GridParams:
    """The planner's grid (lengths in m)."""

    resolution: float = 0.1
    """Cell size [m]."""
    robot_radius: float = 0.4
    """Radius of the circle enclosing the robot [m]."""
    inflation: float = 0.5
    """Lethal margin beyond the robot's radius round a standing person's body [m]."""
    wall_inflation: float = 0.1
    """Lethal margin beyond the robot's radius round a wall [m]."""
    cost_distance: float = 0.8
    """Width of the zone beyond the lethal one where the cost falls to nothing [m]."""
    cost_weight: float = 8.0
    """Extra cost per metre at the lethal zone's edge (1 is a free cell's)."""
    border: float = 4.0
    """Room round the start and the goal that the grid covers [m]."""
    max_cells: int = 400_000
    """Most cells; a larger area is planned on coarser cells."""


@dataclass(frozen=True)
class Grid:
    """Weights over an axis-aligned box: cell (i, j) is centred at origin + (i, j) res."""

    origin: np.ndarray
    resolution: float
    weights: np.ndarray
    """(nx, ny) float32: 1 in free space, more near obstacles, inf where lethal."""

    def cell(self, point: np.ndarray) -> tuple[int, int]:
        i, j = np.rint((np.asarray(point) - self.origin) / self.resolution).astype(int)
        nx, ny = self.weights.shape
        return int(np.clip(i, 0, nx - 1)), int(np.clip(j, 0, ny - 1))

    def centres(self, cells: np.ndarray) -> np.ndarray:
        return self.origin + cells * self.resolution

    def cost_along(self, points: np.ndarray) -> np.ndarray:
        """Weights of the cells under ``points`` (K, 2)."""
        ij = np.rint((points - self.origin) / self.resolution).astype(int)
        nx, ny = self.weights.shape
        ij[:, 0] = np.clip(ij[:, 0], 0, nx - 1)
        ij[:, 1] = np.clip(ij[:, 1], 0, ny - 1)
        return self.weights[ij[:, 0], ij[:, 1]]


def _box(xs: np.ndarray, ys: np.ndarray, lo: np.ndarray, hi: np.ndarray
         ) -> tuple[int, int, int, int]:
    """Index ranges [i0, i1) x [j0, j1) of the cells within the box [lo, hi]."""
    i0, i1 = np.searchsorted(xs, [lo[0], hi[0]], side="left")
    j0, j1 = np.searchsorted(ys, [lo[1], hi[1]], side="left")
    return int(i0), int(i1), int(j0), int(j1)


def build_grid(start: np.ndarray, goal: np.ndarray, segments: np.ndarray,
               people: np.ndarray, params: GridParams) -> Grid:
    """The cost grid round ``start`` and ``goal`` (2,) [m], with wall ``segments``
    (K, 2, 2) and standing ``people`` (n, 3) [x, y, radius] [m]."""
    lo = np.minimum(start, goal) - params.border
    hi = np.maximum(start, goal) + params.border
    res = params.resolution
    area = float(np.prod(hi - lo))
    res = max(res, math.sqrt(area / params.max_cells))
    nx, ny = (np.ceil((hi - lo) / res).astype(int) + 1)
    xs = lo[0] + res * np.arange(nx)
    ys = lo[1] + res * np.arange(ny)
    # clearance beyond each lethal zone [m]: the smallest over the obstacles, each
    # computed only on the cells its zones reach
    clear = np.full((nx, ny), np.inf)
    wall_reach = params.robot_radius + params.wall_inflation + params.cost_distance
    for a, b in np.asarray(segments, dtype=float).reshape(-1, 2, 2):
        i0, i1, j0, j1 = _box(xs, ys, np.minimum(a, b) - wall_reach, np.maximum(a, b) + wall_reach)
        if i0 < i1 and j0 < j1:
            px = (xs[i0:i1, None] - a[0]) * np.ones(j1 - j0)
            py = (ys[None, j0:j1] - a[1]) * np.ones((i1 - i0, 1))
            d = point_segment_distance(np.stack([px, py], axis=-1), np.zeros(2), b - a)
            zone = clear[i0:i1, j0:j1]
            np.minimum(zone, d - params.robot_radius - params.wall_inflation, out=zone)
    reach = params.robot_radius + params.inflation + params.cost_distance
    for x, y, r in np.asarray(people, dtype=float).reshape(-1, 3):
        i0, i1, j0, j1 = _box(xs, ys, np.array([x, y]) - r - reach, np.array([x, y]) + r + reach)
        if i0 >= i1 or j0 >= j1:
            continue
        d = np.hypot(xs[i0:i1, None] - x, ys[None, j0:j1] - y)
        zone = clear[i0:i1, j0:j1]
        np.minimum(zone, d - r - params.robot_radius - params.inflation, out=zone)
    weights = np.ones((nx, ny), dtype=np.float32)
    if params.cost_distance > 0:
        fall = np.clip(1.0 - clear / params.cost_distance, 0.0, 1.0)
        weights += (params.cost_weight * fall * fall).astype(np.float32)
    weights[clear < 0] = np.inf
    return Grid(lo, res, weights)


def _relieve(grid: Grid, point: np.ndarray, radius: float) -> None:
    """Make the lethal cells within ``radius`` of ``point`` passable at a high cost: the
    robot may stand inside an inflated zone, and must be able to leave it."""
    i, j = grid.cell(point)
    k = int(math.ceil(radius / grid.resolution))
    nx, ny = grid.weights.shape
    block = grid.weights[max(i - k, 0):i + k + 1, max(j - k, 0):j + k + 1]
    block[~np.isfinite(block)] = 100.0


def _straight(grid: Grid, a: np.ndarray, b: np.ndarray) -> float:
    """Cost of the straight cut from a to b: inf if it crosses a lethal cell."""
    length = float(np.linalg.norm(b - a))
    count = max(int(math.ceil(length / (0.5 * grid.resolution))), 1)
    w = grid.cost_along(a + np.linspace(0.0, 1.0, count + 1)[:, None] * (b - a))
    return float(w.mean() * length)


def shorten(grid: Grid, path: np.ndarray) -> np.ndarray:
    """The corners of ``path`` (K, 2) once straight cuts that cost no more than the part
    they replace (within :data:`CUT_SLACK`) have been taken (greedy, from the start)."""
    if len(path) <= 2:
        return path
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    w = grid.cost_along(path)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (w[:-1] + w[1:]) * steps)])
    # corners are looked for every CANDIDATE_EVERY cells: a third of the cuts to try
    keep = np.unique(np.r_[np.arange(0, len(path), CANDIDATE_EVERY), len(path) - 1])
    full, path, cum = path, path[keep], cum[keep]

    def cut(i: int, j: int) -> bool:
        return _straight(grid, path[i], path[j]) <= CUT_SLACK * (cum[j] - cum[i]) + 1e-9

    out, i = [path[0]], 0
    while i < len(path) - 1:
        j = i + 1
        if not cut(i, j):  # not even to the next candidate: A*'s own cells between
            out.extend(full[keep[i] + 1:keep[j] + 1])
            i = j
            continue
        while j + 1 < len(path) and cut(i, j + 1):
            j += 1
        out.append(path[j])
        i = j
    return np.asarray(out)


def plan(start: np.ndarray, goal: np.ndarray, segments: np.ndarray, people: np.ndarray,
         params: GridParams) -> np.ndarray | None:
    """A path (K, 2) [m] from ``start`` to ``goal`` round the walls and standing people,
    its first point ``start`` and its last ``goal``; None if there is none."""
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    grid = build_grid(start, goal, segments, people, params)
    relief = params.robot_radius + max(params.inflation, params.wall_inflation)
    _relieve(grid, start, relief)
    _relieve(grid, goal, 2 * grid.resolution)
    cells = pyastar2d.astar_path(grid.weights, grid.cell(start), grid.cell(goal),
                                 allow_diagonal=True)
    if cells is None:
        return None
    path = grid.centres(cells.astype(float))
    path[0], path[-1] = start, goal
    return shorten(grid, path)
