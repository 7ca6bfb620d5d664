"""Moving-object tracking from laser clusters, in the manner of ROS ``find_moving_objects``.

Small clusters are objects (:func:`detect_objects`). :func:`update` takes the tracker's
state (an immutable :class:`TrackerState`) and this scan's detections and returns the new
state; nothing is kept anywhere else. Each scan:

1. every track is predicted at constant velocity; its position uncertainty grows with the
   time since it was last seen;
2. detections are assigned to tracks (minimum total distance, gated by a distance that
   grows with that uncertainty);
3. a matched track's velocity is the exponentially weighted moving average of the
   measured velocity (displacement since it was last seen over the time it took; the first
   measurement initialises it), its position and radius EWMAs of the measurements;
4. unmatched detections start tracks; tracks unseen longer than ``max_age`` expire.

A track is a moving object (a person, passed to the controller with its velocity) only
once it has been seen moving consistently: ``moving_hits`` velocity measurements in a row,
each at least ``moving_speed`` fast and within ``velocity_tolerance`` of the track's
estimate. The end of a wall seen at a grazing angle slides and hops along the wall as the
robot moves; without this it became a phantom walker (docs/perception.md, "Tracking").

``find_moving_objects`` averages scan ranges with an EWMA and differentiates object
positions across a bank of scans; here the EWMA acts on the per-track estimates, which is
the same filter applied after association (docs/algorithm.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from .segmentation import Clusters


@dataclass(frozen=True)
class TrackerParams:
    """Tracker settings (chosen; ``find_moving_objects`` defaults where it has one)."""

    max_diameter: float = 1.2
    """Clusters wider than this are static structure, not objects [m]."""
    gate: float = 0.6
    """Largest distance between a predicted track and its detection [m]."""
    ema_position: float = 0.5
    """EWMA weight of a new position measurement [0-1]."""
    ema_velocity: float = 0.2
    """EWMA weight of a new velocity measurement [0-1]."""
    ema_radius: float = 0.2
    """EWMA weight of a new radius measurement [0-1]."""
    max_age: float = 3.0
    """A track unseen for longer than this expires [s]. A partly hidden object is unseen
    too (its extent is unreliable), so this covers the whole shadow of an occluder."""
    min_hits: int = 3
    """Detections before a track is reported [-]."""
    uncertainty_growth: float = 0.25
    """Growth of the position uncertainty per second unseen [m/s]; it widens the gate and
    inflates the reported radius."""
    max_uncertainty: float = 0.5
    """Cap of the uncertainty [m]: the inflated radius is a hard constraint of the MPC."""
    max_speed: float = 3.0
    """Velocity measurements are clipped to this speed (association glitches) [m/s]."""
    fragment_ratio: float = 0.8
    """A detection smaller than this fraction of its track's radius is a fragment (part of
    the object, the rest split off or hidden): it updates nothing [-]."""
    moving_speed: float = 0.15
    """Tracks at least this fast are moving objects; slower ones stay static structure
    (their clusters become lines) [m/s]."""
    moving_hits: int = 3
    """Velocity measurements in a row, each at least ``moving_speed`` fast and within
    ``velocity_tolerance`` of the estimate, before a track is a moving object (the first
    measurement counts when it is fast). Once moving, an inconsistent measurement takes
    one back instead of all, so a walker's noisy step does not drop it [-]."""
    velocity_tolerance: float = 0.5
    """Largest difference between a velocity measurement and the track's estimate that
    is consistent [m/s]: above the noise of a walker's measurement (2 cm range noise at a
    0.2 s period gives about 0.2 m/s), below the hops of a grazing wall's end."""

    def __post_init__(self) -> None:
        if not (isinstance(self.moving_hits, int) and 1 <= self.moving_hits <= 50):
            raise ValueError(f"tracker moving_hits {self.moving_hits!r}: expected an "
                             "integer in [1, 50]")
        if not 0.0 < self.velocity_tolerance <= 10.0:  # also nan
            raise ValueError(f"tracker velocity_tolerance {self.velocity_tolerance!r}: "
                             "expected a number in (0, 10] m/s")


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class TrackerState:
    """All tracks; arrays share the first axis (k tracks). Arrays are read-only."""

    ids: np.ndarray
    """Track identities (k,), never reused."""
    position: np.ndarray
    """Estimated centres (k, 2) [m]."""
    velocity: np.ndarray
    """Estimated velocities (k, 2) [m/s]."""
    radius: np.ndarray
    """Estimated radii (k,) [m]."""
    measured: np.ndarray
    """Last measured centre (k, 2) [m]."""
    unseen: np.ndarray
    """Time since the last detection (k,) [s]."""
    hits: np.ndarray
    """Number of detections (k,)."""
    next_id: int = 0
    steady: np.ndarray | None = None
    """Consistent fast velocity measurements in a row (k,), at most twice
    ``moving_hits`` (the reserve of a moving track); None: all zero."""

    def __post_init__(self) -> None:
        if self.steady is None:
            object.__setattr__(self, "steady", _frozen(np.zeros(len(self.ids))))

    @classmethod
    def empty(cls) -> TrackerState:
        z2, z = np.zeros((0, 2)), np.zeros(0)
        return cls(_frozen(z), _frozen(z2), _frozen(z2), _frozen(z), _frozen(z2), _frozen(z),
                   _frozen(z), 0, _frozen(z))

    def __len__(self) -> int:
        return len(self.ids)

    def uncertainty(self, params: TrackerParams) -> np.ndarray:
        """Position uncertainty (k,) [m]: zero when just seen, growing while unseen."""
        return np.minimum(params.uncertainty_growth * self.unseen, params.max_uncertainty)

    def confirmed(self, params: TrackerParams) -> np.ndarray:
        return self.hits >= params.min_hits

    def moving(self, params: TrackerParams) -> np.ndarray:
        speed = np.linalg.norm(self.velocity, axis=1)
        return (self.confirmed(params) & (speed >= params.moving_speed)
                & (self.steady >= params.moving_hits))

    def obstacles(self, params: TrackerParams) -> np.ndarray:
        """Moving objects as the controller takes them: (n, 5) [x, y, vx, vy, radius], the
        radius inflated by the uncertainty."""
        m = self.moving(params)
        r = self.radius[m] + self.uncertainty(params)[m]
        return np.column_stack([self.position[m], self.velocity[m], r]).reshape(-1, 5)


def detect_objects(clusters: Clusters, origin, angle_step: float, max_diameter: float,
                   free: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Circles for the clusters no wider than ``max_diameter`` (and, if given, whose
    ``free`` flag is set: see :func:`.segmentation.free_edges`).

    Returns detections (m, 3) [x, y, r] and the index of each one's cluster (m,). A circle
    seen from the sensor shows the near half of its outline: the returns' mean lies
    pi/4 r short of the centre along the bearing (beams evenly spaced in angle).
    """
    if len(clusters) == 0:
        return np.zeros((0, 3)), np.zeros(0, dtype=int)
    starts, stops = clusters.bounds[:, 0], clusters.bounds[:, 1]
    first, last = clusters.points[starts], clusters.points[stops - 1]
    width = np.linalg.norm(last - first, axis=1)
    count = stops - starts
    csum = np.concatenate([np.zeros((1, 2)), np.cumsum(clusters.points, axis=0)])
    rsum = np.concatenate([[0.0], np.cumsum(clusters.ranges)])
    mean = (csum[stops] - csum[starts]) / count[:, None]
    mean_range = (rsum[stops] - rsum[starts]) / count
    radius = 0.5 * (width + mean_range * angle_step)  # outermost beams miss half a step
    bearing = mean - np.asarray(origin, dtype=float)
    bearing /= np.maximum(np.linalg.norm(bearing, axis=1, keepdims=True), 1e-12)
    centre = mean + (np.pi / 4.0) * radius[:, None] * bearing
    small = width <= max_diameter
    if free is not None:
        small &= free
    return np.column_stack([centre, radius])[small], np.flatnonzero(small)


def update(state: TrackerState, detections: np.ndarray, dt: float,
           params: TrackerParams) -> tuple[TrackerState, np.ndarray]:
    """One tracker step ``dt`` seconds after the previous one.

    detections (m, 3) [x, y, r]. Returns the new state and, for each detection, the index
    of its track in the new state (unmatched ones start tracks; a fragment gets the track it
    belongs to; -1 for a non-finite row).
    """
    if not dt > 0:
        raise ValueError(f"tracker step needs dt > 0, got {dt}")
    det_in = np.asarray(detections, dtype=float).reshape(-1, 3)
    finite = np.all(np.isfinite(det_in), axis=1) & (det_in[:, 2] > 0)
    det = det_in[finite]
    k, m = len(state), len(det)
    unseen = state.unseen + dt
    pred = state.position + dt * state.velocity
    rows = cols = np.zeros(0, dtype=int)
    if k and m:
        cost = np.linalg.norm(pred[:, None, :] - det[None, :, :2], axis=2)
        gate = params.gate + np.minimum(params.uncertainty_growth * unseen,
                                        params.max_uncertainty)
        big = 1e6
        rows, cols = linear_sum_assignment(np.where(cost <= gate[:, None], cost, big))
        ok = cost[rows, cols] <= gate[rows]
        rows, cols = rows[ok], cols[ok]
    claimed, claimed_by = cols, rows  # detections that start no track, and their tracks
    # A fragment of a known object (its cluster split at a grazing edge) would drag the
    # estimate: it keeps the track from spawning a twin, but does not update it.
    whole = (det[cols, 2] >= params.fragment_ratio * state.radius[rows]) | (state.hits[rows] < 2)
    rows, cols = rows[whole], cols[whole]

    position, velocity = pred.copy(), state.velocity.copy()
    radius, measured, hits = state.radius.copy(), state.measured.copy(), state.hits.copy()
    steady = state.steady.copy()
    if len(rows):
        z = det[cols, :2]
        v_meas = (z - state.measured[rows]) / unseen[rows, None]
        speed = np.linalg.norm(v_meas, axis=1, keepdims=True)
        v_meas *= np.minimum(1.0, params.max_speed / np.maximum(speed, 1e-12))
        first = (state.hits[rows] == 1)[:, None]
        steady[rows] = _steady(steady[rows], v_meas, velocity[rows], first[:, 0], params)
        ema = (1 - params.ema_velocity) * velocity[rows] + params.ema_velocity * v_meas
        velocity[rows] = np.where(first, v_meas, ema)
        position[rows] = pred[rows] + params.ema_position * (z - pred[rows])
        radius[rows] += params.ema_radius * (det[cols, 2] - radius[rows])
        measured[rows] = z
        hits[rows] += 1
        unseen[rows] = 0.0

    unclaimed = np.ones(m, dtype=bool)
    unclaimed[claimed] = False
    new = np.flatnonzero(unclaimed)
    alive = unseen <= params.max_age
    index_of_old = np.cumsum(alive) - 1
    track_of = np.empty(m, dtype=int)
    track_of[claimed] = np.where(alive[claimed_by], index_of_old[claimed_by], -1)
    track_of[new] = int(np.sum(alive)) + np.arange(len(new))
    n_new = len(new)
    state = TrackerState(
        ids=_frozen(np.concatenate([state.ids[alive], state.next_id + np.arange(n_new)])),
        position=_frozen(np.concatenate([position[alive], det[new, :2]])),
        velocity=_frozen(np.concatenate([velocity[alive], np.zeros((n_new, 2))])),
        radius=_frozen(np.concatenate([radius[alive], det[new, 2]])),
        measured=_frozen(np.concatenate([measured[alive], det[new, :2]])),
        unseen=_frozen(np.concatenate([unseen[alive], np.zeros(n_new)])),
        hits=_frozen(np.concatenate([hits[alive], np.ones(n_new)])),
        next_id=state.next_id + n_new,
        steady=_frozen(np.concatenate([steady[alive], np.zeros(n_new)])),
    )
    out = np.full(len(det_in), -1, dtype=int)
    out[finite] = track_of
    return state, out


def _steady(steady: np.ndarray, v_meas: np.ndarray, estimate: np.ndarray, first: np.ndarray,
            params: TrackerParams) -> np.ndarray:
    """The new count of consistent fast velocity measurements (see
    :attr:`TrackerParams.moving_hits`): +1 for a measurement at least ``moving_speed``
    fast and within ``velocity_tolerance`` of ``estimate`` (the first one: fast is
    enough), else back to 0, or one back for a track already moving."""
    fast = np.linalg.norm(v_meas, axis=1) >= params.moving_speed
    close = np.linalg.norm(v_meas - estimate, axis=1) <= params.velocity_tolerance
    good = fast & (close | first)
    moving = steady >= params.moving_hits
    worse = np.where(moving, steady - 1, 0)
    return np.where(good, np.minimum(steady + 1, 2 * params.moving_hits), worse)
