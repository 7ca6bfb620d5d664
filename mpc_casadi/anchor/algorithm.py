"""Algorithm 2 (thesis 4.2): trajectory modification with anchor points.

:func:`modify_trajectory` is a pure function of its inputs. Given the reference T_ref(k)
sampled every tau from the current step, the tracked point's position, the obstacles as
the sensor sees them and the map's wall segments, it returns

- T_new(k): the trajectory the MPC tracks now; it goes from the robot behind every
  obstacle it avoids, through the anchor points, back to the reference;
- T_ref(k): the reference to carry to the next step, where the part up to the nearest
  merging point is replaced by the straight merging trajectory T_l(k) from the robot.

Every new piece is timed at the reference speed and sampled at tau, so the sample i of
either trajectory is where the robot should be at time i*tau from now. The named steps
of Algorithm 2 are the functions below; docs/algorithm.md lists the readings chosen
where Chapter 4 is silent (Eq. 4.24, 4.25, the V_r thresholds).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from ..base.geometry import TINY, norm, polyline_samples, segment_segment_distance
from .anchor_point import AnchorKind, LocalFrame, get_anchor_point, get_avoidance_trajectory
from .collision import (
    ObstacleFrame,
    Partitions,
    first_collision,
    partitions,
    path_length,
    projected,
)
from .effective import effective_obstacles, leave_to_mpc


class StopReason(enum.Enum):
    """Why the loop of Algorithm 2 ended (lines 6 and 11)."""

    NO_COLLISION = "no_collision"
    ALREADY_AVOIDED = "already_avoided"
    MAP = "map"
    LIMIT = "limit"


@dataclass(frozen=True)
class AnchorParams:
    """Settings of the generator; lengths in m, times in s, speeds in m/s."""

    tau: float
    """Sampling time of the trajectories (the controller's) [s]."""
    speed: float
    """Reference speed at which new pieces are timed [m/s]."""
    robot_radius: float
    """r_w: robot radius, used for d_s, the merging point (Eq. 4.26) and IsFreeMap [m]."""
    safety_distance: float = 0.3
    """Margin added to r_w + r_o to form d_s [m]."""
    point_offset: float = 0.0
    """Distance between the tracked point and the robot's centre (epsilon) [m]; added to
    d_s so that a trajectory of the point at d_s keeps the robot's disc outside."""
    margin_before: float = 1.0
    """A reference passing a point less than this before E reaches it still counts as a
    collision (the robot lags its reference) [s]."""
    margin_after: float = 0.0
    """A reference reaching a point less than this after E has left it still counts as a
    collision (the robot ahead of its reference) [s]."""
    crossing_speed: float = 0.2
    """Obstacles crossing the reference slower than this (and not coming head-on faster)
    are passed as standing ones (:mod:`.effective`) [m/s]; every thesis pedestrian
    crosses at 0.49 m/s or more."""
    max_avoidances: int = 16
    """At most this many obstacles are avoided per step (Algorithm 2 allows n_obs): bounds
    the time of a step in a crowd, where the method is not meant to be used anyway."""

    def __post_init__(self) -> None:
        for name in ("tau", "speed", "robot_radius"):
            if not np.isfinite(getattr(self, name)) or getattr(self, name) <= 0:
                raise ValueError(f"AnchorParams.{name} must be a positive number")
        if self.max_avoidances < 1:
            raise ValueError("AnchorParams.max_avoidances must be at least 1")
        for name in ("safety_distance", "point_offset", "margin_before",
                     "margin_after", "crossing_speed"):
            if not np.isfinite(getattr(self, name)) or getattr(self, name) < 0:
                raise ValueError(f"AnchorParams.{name} must be a non-negative number")

    @property
    def extra_radius(self) -> float:
        """d_s - r_o [m]."""
        return self.robot_radius + self.safety_distance + self.point_offset

    @property
    def spacing(self) -> float:
        """Distance between consecutive samples of a new piece [m]."""
        return self.speed * self.tau


#: The points of an :class:`Avoidance`, each (2,), in the order the run's log keeps them.
AVOIDANCE_POINTS = ("reference_point", "anchor_point", "start_point", "finish_point",
                    "merging_point")


@dataclass(frozen=True, kw_only=True)
class Avoidance:
    """One obstacle avoided in T_new (one pass of lines 5-12)."""

    obstacle: int
    """Index in the input obstacle array."""
    reference_point: np.ndarray
    """P_ref: where the avoidance trajectory starts (robot, anchor or merging point)."""
    anchor_point: np.ndarray
    """P_A on the back line l_b."""
    start_point: np.ndarray
    """P_A,s = l_s intersected with l_b, the back corner on the anchor's side."""
    finish_point: np.ndarray
    """P_A,f = l_f intersected with l_b, the opposite back corner."""
    merging_point: np.ndarray
    """P_f on the trajectory being modified (Eq. 4.26-4.27)."""
    corners: np.ndarray
    """Corners of T_A from P_ref to P_f (c, 2)."""
    k_c: int
    n_c: int
    t_c: float
    v_r: float
    kind: AnchorKind
    """How P_A was found: tangent from P_ref, escape from the corridor, or corner."""
    ref_index: int | None
    """Index of P_f in the input T_ref, or None if P_f lies on another avoidance."""


@dataclass(frozen=True)
class AnchorResult:
    """Output of one step of Algorithm 2."""

    t_new: np.ndarray
    """Trajectory for the MPC now, sample i at time i*tau (K, 2) [m]."""
    t_ref: np.ndarray
    """Reference for the next step before shifting (M', 2) [m]."""
    avoidances: tuple[Avoidance, ...] = ()
    merging_point: np.ndarray | None = None
    """P_f*: the merging point T_l goes to, when T_ref was modified."""
    stop: StopReason = StopReason.NO_COLLISION
    rejected: tuple[int, ...] = field(default_factory=tuple)
    """Obstacles whose avoidance trajectory hit the map (line 11)."""

    @property
    def avoided(self) -> tuple[int, ...]:
        return tuple(a.obstacle for a in self.avoidances)

    def points(self, name: str) -> np.ndarray:
        """Stacked points of every avoidance, e.g. ``points("anchor_point")`` (k, 2)."""
        return np.array([getattr(a, name) for a in self.avoidances], float).reshape(-1, 2)


@dataclass
class _Working:
    """T_new under construction, with where each sample came from in T_ref."""

    traj: np.ndarray
    origin: np.ndarray
    """T_ref index of each sample, -1 for new samples."""
    ref_points: list[tuple[int, np.ndarray]]
    """(index, position) of the reference points: robot, anchor and merging points."""
    proj: np.ndarray
    """Coordinates of traj in every obstacle's frame (:func:`.collision.projected`)."""
    inside: np.ndarray
    """Points of traj in each obstacle's corridor (:func:`.collision.projected`)."""


# The named steps of Algorithm 2 ----------------------------------------------------

def get_potential_collision(proj: np.ndarray, inside: np.ndarray, frame: ObstacleFrame,
                            params: AnchorParams) -> tuple[Partitions, int | None]:
    """Partitions of a trajectory (its :func:`.collision.projected` points) and the row of
    the first one to avoid (Eq. 4.19-4.23)."""
    parts = partitions(proj, inside, frame, params.tau, params.margin_before,
                       params.margin_after)
    return parts, first_collision(parts)


def get_closest_ref_point(ref_points: list[tuple[int, np.ndarray]], k_c: int
                          ) -> tuple[int, np.ndarray]:
    """The last reference point at or before the collision's first index k_c."""
    before = [rp for rp in ref_points if rp[0] <= k_c]
    return max(before, key=lambda rp: rp[0]) if before else ref_points[0]


#: Samples after a partition that :func:`get_merging_index` checks one by one.
_NEAR = 16


def get_merging_index(traj: np.ndarray, k_c: int, n_c: int, robot_radius: float) -> int:
    """k_f (Eq. 4.26-4.27): first index after the partition at least r_w from its end."""
    k_end = k_c + n_c
    if k_end >= len(traj):
        return len(traj) - 1
    # Usually a few samples on: look at those one by one (the same arithmetic as the
    # arrays below), and at the rest of the trajectory only if none is far enough.
    r2 = robot_radius**2
    x0, y0 = traj[k_end].tolist()
    for i, (x, y) in enumerate(traj[k_end + 1:k_end + 1 + _NEAR].tolist(), k_end + 1):
        dx, dy = x - x0, y - y0
        if dx * dx + dy * dy >= r2:
            return i
    rest = traj[k_end + 1 + _NEAR:] - traj[k_end]
    hits = np.flatnonzero(rest[:, 0] ** 2 + rest[:, 1] ** 2 >= r2)
    return int(k_end + 1 + _NEAR + hits[0]) if len(hits) else len(traj) - 1


def is_free_map(corners: np.ndarray, segments: np.ndarray, robot_radius: float) -> bool:
    """No leg of the polyline comes closer than r_w to a wall segment."""
    if len(segments) == 0 or len(corners) < 2:
        return True
    # Only walls whose bounding box comes within r_w of the polyline's can be hit.
    lo, hi = corners.min(axis=0) - robot_radius, corners.max(axis=0) + robot_radius
    near = np.all((segments.max(axis=1) >= lo) & (segments.min(axis=1) <= hi), axis=1)
    if not near.any():
        return True
    walls = segments[near]
    a0, a1 = corners[:-1, None, :], corners[1:, None, :]
    d = segment_segment_distance(a0, a1, walls[None, :, 0, :], walls[None, :, 1, :])
    return bool(np.all(d >= robot_radius))


def merge_avoidance_trajectory(work: _Working, i_ref: int, corners: np.ndarray, k_f: int,
                               spacing: float, frame: ObstacleFrame) -> tuple[int, int]:
    """Replace T_new[i_ref:k_f] by T_A sampled; return the new (anchor, P_f) indices."""
    samples, at_corner = polyline_samples(corners, spacing)
    new_len = len(samples)
    proj, inside = projected(samples, frame)
    work.proj = np.concatenate([work.proj[:i_ref], proj, work.proj[k_f:]])
    work.inside = np.concatenate([work.inside[:, :i_ref], inside[:, :-1], work.inside[:, k_f:]],
                                 axis=1)
    work.traj = np.concatenate([work.traj[:i_ref], samples, work.traj[k_f:]])
    work.origin = np.concatenate([work.origin[:i_ref], np.full(new_len, -1),
                                  work.origin[k_f:]])
    shift = i_ref + new_len - k_f
    work.ref_points = ([rp for rp in work.ref_points if rp[0] <= i_ref]
                       + [(i + shift, p) for i, p in work.ref_points if i >= k_f])
    i_anchor = i_ref + int(min(at_corner[1], max(new_len - 1, 0)))
    i_merge = i_ref + new_len
    work.ref_points += [(i_anchor, work.traj[i_anchor]), (i_merge, work.traj[i_merge])]
    work.ref_points.sort(key=lambda rp: rp[0])
    return i_anchor, i_merge


def get_merging_point(avoidances: list[Avoidance], robot: np.ndarray) -> Avoidance | None:
    """The avoidance whose merging point on T_ref is closest to the robot (line 20)."""
    on_ref = [a for a in avoidances if a.ref_index is not None]
    if not on_ref:
        return None
    return min(on_ref, key=lambda a: float(norm(a.merging_point - robot)))


def compute_linear_trajectory(p_r: np.ndarray, p_f: np.ndarray, spacing: float) -> np.ndarray:
    """T_l: from the robot straight to P_f*, timed at the reference speed (P_f* excluded)."""
    leg = np.asarray(p_f, float) - p_r
    length = float(np.hypot(leg[0], leg[1]))
    s = np.arange(0.0, length - 1e-9, spacing) / max(length, 1e-300)
    return p_r + s[:, None] * leg


def merge_trajectories(t_ref: np.ndarray, t_l: np.ndarray, ref_index: int) -> np.ndarray:
    """T_l followed by T_ref from P_f* on."""
    return np.concatenate([t_l, t_ref[ref_index:]])


# Algorithm 2 -------------------------------------------------------------------------

def validated_inputs(t_ref, robot_position, obstacles, segments):
    """The inputs of :func:`modify_trajectory` as arrays of the right shapes, walls with a
    non-finite number dropped; raises ValueError with one line on a bad T_ref or P."""
    t_ref = np.asarray(t_ref, dtype=float)
    if t_ref.ndim != 2 or t_ref.shape[1] != 2 or len(t_ref) == 0:
        raise ValueError(f"t_ref must have shape (M, 2) with M >= 1, got {t_ref.shape}")
    robot = np.asarray(robot_position, dtype=float).reshape(-1)
    if robot.shape != (2,):
        raise ValueError(f"robot_position must have shape (2,), got {robot.shape}")
    if not (np.isfinite(t_ref).all() and math.isfinite(robot[0]) and math.isfinite(robot[1])):
        raise ValueError("t_ref and robot_position must be finite")
    obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 5)
    segments = np.asarray(segments, dtype=float).reshape(-1, 2, 2)
    if len(segments) and not np.isfinite(segments).all():
        segments = segments[np.isfinite(segments).all(axis=(1, 2))]
    return t_ref, robot, obstacles, segments


def modify_trajectory(t_ref: np.ndarray, robot_position: np.ndarray, obstacles: np.ndarray,
                      segments: np.ndarray, params: AnchorParams) -> AnchorResult:
    """One control step of Algorithm 2; see the module docstring.

    t_ref: (M, 2) sampled at tau from the current step; robot_position: (2,) the tracked
    point; obstacles: (n, 5) [x, y, vx, vy, radius] (rows with non-finite numbers are
    ignored; standing, slow and same-direction ones are passed, :mod:`.effective`);
    segments: (m, 2, 2).
    """
    t_ref, robot, obstacles, segments = validated_inputs(t_ref, robot_position, obstacles,
                                                         segments)
    obstacles = leave_to_mpc(effective_obstacles(obstacles, t_ref, robot, params.crossing_speed),
                             t_ref[-1], params.extra_radius)
    frame = ObstacleFrame.from_array(obstacles, params.extra_radius, min_speed=0.0)
    work = _Working(t_ref.copy(), np.arange(len(t_ref)), [(0, robot)],
                    *projected(t_ref, frame))
    avoidances: list[Avoidance] = []
    rejected: list[int] = []
    done: set[int] = set()
    stop = StopReason.NO_COLLISION
    for _ in range(len(frame) + 1):  # each pass adds an obstacle to `done` or stops
        parts, row = get_potential_collision(work.proj, work.inside, frame, params)
        if row is None:
            stop = StopReason.NO_COLLISION
            break
        if len(done) >= params.max_avoidances:
            stop = StopReason.LIMIT
            break
        j = int(parts.obstacle[row])
        if j in done:
            stop = StopReason.ALREADY_AVOIDED
            break
        k_c, n_c = int(parts.k_c[row]), int(parts.n_c[row])
        i_ref, p_ref = get_closest_ref_point(work.ref_points, k_c)
        k_end = min(k_c + n_c, len(work.traj) - 1)
        exit_point = work.traj[k_end]
        local = LocalFrame.of(frame, j)
        p_a, sigma, kind, escape = get_anchor_point(p_ref, local, local.to_local(exit_point)[1])
        k_f = max(get_merging_index(work.traj, k_c, n_c, params.robot_radius), i_ref)
        p_f = work.traj[k_f]
        corners, p_as, p_af = get_avoidance_trajectory(p_ref, p_a, sigma, local, escape,
                                                       exit_point, p_f)
        done.add(j)
        if not is_free_map(corners, segments, params.robot_radius):
            rejected.append(j)
            stop = StopReason.MAP
            break
        origin = int(work.origin[k_f])
        t_c = float(parts.t_c[row])
        v_r = path_length(work.traj, k_c) / max(t_c, TINY)  # Eq. 4.23
        merge_avoidance_trajectory(work, i_ref, corners, k_f, params.spacing, frame)
        avoidances.append(Avoidance(
            obstacle=j, reference_point=np.array(p_ref, float), anchor_point=p_a,
            start_point=p_as, finish_point=p_af, merging_point=p_f.copy(), corners=corners,
            k_c=k_c, n_c=n_c, t_c=t_c, v_r=v_r, kind=kind,
            ref_index=origin if origin >= 0 else None))

    new_ref, p_star = t_ref, None
    chosen = get_merging_point(avoidances, robot)
    if chosen is not None:
        t_l = compute_linear_trajectory(robot, chosen.merging_point, params.spacing)
        if is_free_map(np.array([robot, chosen.merging_point]), segments, params.robot_radius):
            new_ref = merge_trajectories(t_ref, t_l, chosen.ref_index)
            p_star = chosen.merging_point
    return AnchorResult(work.traj, new_ref, tuple(avoidances), p_star, stop, tuple(rejected))


def shift(t_ref: np.ndarray, steps: int = 1) -> np.ndarray:
    """T_ref one (or more) sampling periods later: drop the first samples, keep the end."""
    t_ref = np.asarray(t_ref, dtype=float)
    return t_ref[min(steps, len(t_ref) - 1):]


def window(traj: np.ndarray, horizon: int) -> np.ndarray:
    """The first N+1 samples, padded with the last one (the MPC's reference window)."""
    traj = np.asarray(traj, dtype=float)
    if len(traj) > horizon:  # the common case, a copy without an index array
        return traj[: horizon + 1].copy()
    return traj[np.minimum(np.arange(horizon + 1), len(traj) - 1)]
