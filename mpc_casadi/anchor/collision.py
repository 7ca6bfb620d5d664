"""Potential collisions of moving obstacles with a timed trajectory (Eq. 4.17-4.23).

For each obstacle j (centre P_o, velocity V_o, enlarged radius d_s) a trajectory point
xi is *potentially colliding* when it lies in the corridor swept by the enlarged
obstacle E ahead of its back line l_b (Eq. 4.19):

    |n . (xi - P_o)| <= d_s          (between the tangents l_s and l_f)
    d_perp(xi, l_b) >= 0             (in front of the back line through P_b, Eq. 4.17-4.18)

The colliding points split into *partitions* (runs of consecutive trajectory indices).
Each partition has its first index k_c (Eq. 4.21), its size n_c, the time t_c the back
line needs to reach its first point (Eq. 4.22) and the velocity ||V_r|| the robot would
need to reach that point in t_c (Eq. 4.23).

Which partitions are "suitable" (the thesis leaves the thresholds open) is decided by
the trajectory's own timing, since it is sampled at tau: point i is reached at i*tau,
while E covers it during (t_in, t_out) (the chord of the disc along V_o). A partition
is avoided when some point of it is reached in (t_in - margin_before,
t_out + margin_after): the robot lags its reference, so passing just before E arrives
is a collision too, while arriving after E has left is not (see docs/algorithm.md,
"Anchor points (Chapter 4)"). ||V_r|| = s_c / t_c is computed where an avoidance is
recorded (``algorithm.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..base.geometry import TINY, back_point

#: Obstacle speeds below this are not handled by anchor points [m/s]: the corridor of
#: Eq. 4.19 needs a direction of motion and t_c (Eq. 4.22) would be unbounded.
MIN_OBSTACLE_SPEED = 0.05

#: Points within this of E's boundary at their time are touching, not colliding [m].
CONTACT_TOL = 1e-6


@dataclass(frozen=True)
class ObstacleFrame:
    """Obstacles in the form Chapter 4 uses them; arrays with one row per obstacle."""

    p_o: np.ndarray
    """Centres (n, 2) [m]."""
    e: np.ndarray
    """Unit velocity directions (n, 2); (1, 0) for an obstacle that does not move."""
    n: np.ndarray
    """Unit normals to the velocity, e rotated +90 deg (n, 2)."""
    speed: np.ndarray
    """||V_o|| (n,) [m/s]."""
    d_s: np.ndarray
    """Enlarged radii d_s (n,) [m]."""
    moving: np.ndarray
    """Obstacles the method handles: finite and faster than MIN_OBSTACLE_SPEED (n,)."""
    axes: np.ndarray
    """[n | e] as columns (2, 2n): x * axes[0] + y * axes[1] gives lateral and
    longitudinal."""
    axes_offset: np.ndarray
    """Projections of the centres on the axes (2n,)."""
    corridor: np.ndarray
    """Half-width of the open corridor between l_s and l_f; -1 if ignored (n,)."""
    speed_safe: np.ndarray
    """||V_o||, at least TINY (n,) [m/s]: what times divide by."""

    @classmethod
    def from_array(cls, obstacles: np.ndarray, extra_radius: float,
                   min_speed: float = MIN_OBSTACLE_SPEED) -> ObstacleFrame:
        """From rows [x, y, vx, vy, radius]; d_s = radius + extra_radius.

        Rows with a non-finite entry are kept (so indices match the input) but marked as
        not moving, and their numbers replaced by finite ones.
        """
        obs = np.asarray(obstacles, dtype=float).reshape(-1, 5)
        finite = np.isfinite(obs).all(axis=1)
        if not finite.all():
            obs = np.where(finite[:, None], obs, 0.0)
        p_o = obs[:, :2]
        speed = np.hypot(obs[:, 2], obs[:, 3])
        still = speed <= TINY
        e = obs[:, 2:4] / np.where(still, 1.0, speed)[:, None]
        e[still] = (1.0, 0.0)
        n = e[:, ::-1] * (-1.0, 1.0)  # e rotated +90 deg (exact, as -e_y, e_x)
        d_s = np.maximum(obs[:, 4], 0.0) + extra_radius
        moving = finite & (speed >= min_speed)
        axes = np.concatenate([n, e]).T
        offset = np.concatenate([(n * p_o).sum(axis=1), (e * p_o).sum(axis=1)])
        corridor = np.where(moving, d_s - CONTACT_TOL, -1.0)
        return cls(p_o, e, n, speed, d_s, moving, axes, offset, corridor,
                   np.maximum(speed, TINY))

    def __len__(self) -> int:
        return len(self.speed)

    @property
    def p_b(self) -> np.ndarray:
        """Back points P_b (Eq. 4.18) (n, 2)."""
        return back_point(self.p_o, self.e, self.d_s)


@dataclass(frozen=True)
class Partitions:
    """Every partition of potentially colliding points of a trajectory; one row each."""

    obstacle: np.ndarray
    """Obstacle index j."""
    k_c: np.ndarray
    """First trajectory index of the partition (Eq. 4.21)."""
    n_c: np.ndarray
    """Number of points in the partition."""
    t_c: np.ndarray
    """Time for the back line to reach the first point (Eq. 4.22) [s]."""
    suitable: np.ndarray
    """The partition is to be avoided: some point is reached while E covers it."""

    def __len__(self) -> int:
        return len(self.k_c)


def _empty() -> Partitions:
    i = np.zeros(0, int)
    return Partitions(i, i, i, np.zeros(0), np.zeros(0, bool))


def projected(traj: np.ndarray, frame: ObstacleFrame) -> tuple[np.ndarray, np.ndarray]:
    """Where each point of ``traj`` (K, 2) lies for every obstacle: (coordinates (K, 2n),
    inside (n, K + 1)). The coordinates are the signed distance to the obstacle's line of
    motion l_v, then the coordinate along V_o from its centre [m]; inside, one row per
    obstacle: strictly between l_s and l_f (a leg along l_s or l_f only touches E) and in
    front of l_b (first line of Eq. 4.19; ignored obstacles have a negative corridor
    half-width), and a last column False, which ends every obstacle's last run
    (:func:`partitions`).
    Neither depends on time: when Algorithm 2 splices an avoidance trajectory in, only
    the new samples are projected, and spliced in alike."""
    # Written out, not traj @ axes: a BLAS product may fuse the multiply-adds, so it would
    # round otherwise than the compiled generator (and than another machine's BLAS).
    traj = np.asarray(traj, dtype=float)
    proj = traj[:, :1] * frame.axes[0]
    proj += traj[:, 1:] * frame.axes[1]
    proj -= frame.axes_offset
    n_obs = len(frame)
    near = np.abs(proj[:, :n_obs]) < frame.corridor
    near &= proj[:, n_obs:] >= -frame.d_s
    inside = np.zeros((n_obs, len(proj) + 1), bool)
    inside[:, :-1] = near.T
    return proj, inside


def partitions(proj: np.ndarray, inside: np.ndarray, frame: ObstacleFrame, tau: float,
               margin_before: float, margin_after: float = 0.0) -> Partitions:
    """The partitions of a trajectory from its :func:`projected` points, point i being
    reached at time i*tau; sorted by obstacle, then index."""
    # Flat indices into inside: sorted by obstacle, then index, and consecutive only
    # within a run (the last column is False). Method calls and take rather than
    # np.nonzero and fancy indexing: the same numbers in half the time on these sizes.
    flat = inside.ravel().nonzero()[0]
    if len(flat) == 0:
        return _empty()
    n_obs, width = inside.shape
    obs = flat // width
    pts = flat - obs * width
    at = pts * (2 * n_obs)
    at += obs
    lat_m = proj.take(at)
    at += n_obs
    lon_m = proj.take(at)
    ds_m, sp_m = frame.d_s.take(obs), frame.speed_safe.take(obs)
    half = np.sqrt(np.maximum(ds_m * ds_m - lat_m * lat_m, 0.0))
    # Reached (at i*tau) while E covers the point, -half < lon - v t < half, widened by
    # the margins; strict, so a trajectory touching E (as T_A does) is not a collision.
    ahead = lon_m - sp_m * (tau * pts)
    conflict = ((ahead < half + sp_m * margin_before)
                & (ahead > -half - sp_m * margin_after + CONTACT_TOL))

    new_run = np.empty(len(flat), bool)
    new_run[0] = True
    np.not_equal(flat[1:] - flat[:-1], 1, out=new_run[1:])
    first = new_run.nonzero()[0]
    size = np.empty_like(first)
    size[:-1], size[-1] = first[1:], len(flat)
    size -= first
    suitable = np.logical_or.reduceat(conflict, first)
    t_c = (lon_m.take(first) + ds_m.take(first)) / sp_m.take(first)
    return Partitions(obs.take(first), pts.take(first), size, t_c, suitable)


def path_length(traj: np.ndarray, k: int) -> float:
    """s_c: length of ``traj`` (K, 2) from its start to sample k [m]."""
    head = np.asarray(traj, float)[: k + 1]
    steps = head[1:] - head[:-1]  # np.diff without its overhead
    return float(np.hypot(steps[:, 0], steps[:, 1]).sum())


def first_collision(parts: Partitions) -> int | None:
    """Row of the partition to avoid first, or None.

    Per obstacle, the suitable partition with the smallest t_c (thesis, after Eq. 4.23);
    among obstacles, the one met first along the trajectory (smallest k_c, then t_c).
    """
    rows = parts.suitable.nonzero()[0].tolist()
    if not rows:
        return None
    obstacle, t_c, k_c = parts.obstacle.tolist(), parts.t_c.tolist(), parts.k_c.tolist()
    best: dict[int, int] = {}
    for r in rows:  # few rows: plain Python beats array calls here
        j = obstacle[r]
        if j not in best or t_c[r] < t_c[best[j]]:
            best[j] = r
    return min(best.values(), key=lambda r: (k_c[r], t_c[r]))
