"""Half-plane position constraints h . xi <= l - dl (1 - s) for the MPC (thesis 3.7).

All constraints act on P, which is ``epsilon`` ahead of the axle centre; keeping P at
``rho + epsilon`` from an obstacle keeps the centre at least ``rho`` away, so every contact
radius below includes ``epsilon``. The slack may relax only the margin ``dl`` (the safety
distance), never the contact line itself.

* Moving obstacles: at step i, the tangent to the circle of radius
  r_robot + r_obstacle + epsilon around the predicted centre, facing the robot's predicted
  position from the previous plan.
* Wall segments: the maximally-violated line of Section 3.7.2 (closest endpoint when the
  projection falls outside the segment, the segment's own line when inside), with its
  side chosen so the current position satisfies it (Eq. 3.69-3.70).

Margins that yield: a margin is a wish, the contact line a limit. Where the path the reference
asks for (from P to the reference window, then along it) passes a wall or a standing
person inside the margin (a door, a goal beside someone), a full margin would make the
robot stop short for ever; there the margin shrinks so that this path stays outside it
(:func:`yielded_margin`). Moving people keep
their whole margin, and so does anything the reference runs into (docs/algorithm.md).

The MPC has a fixed number of slots; :func:`assemble` fills them with the closest
constraints and leaves the rest inactive (h = 0, l = 1, dl = 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..base.geometry import (
    point_segment_distance,
    segment_segment_distance,
    unit_or,
    wall_lines,
)
from ..perception.social import INTIMATE_ZONE, PersonalSpace, social_half_planes
from ..problem.step_constants import PASS_TILT, REACH_TOL, YIELD_CLEARANCE, YIELD_SPEED


@dataclass(frozen=True)
class HalfPlanes:
    """Constraints of one slot set: arrays (M, N+1, 2), (M, N+1), (M, N+1)."""

    h: np.ndarray
    l: np.ndarray
    dl: np.ndarray
    source: np.ndarray
    """(M,) what fills each slot: obstacle index >= 0, -1 - segment index for walls,
    and ``INACTIVE`` for an empty slot."""
    relaxed: np.ndarray
    """(M,) the slot's contact line was moved to where braking would take P
    (:func:`within_reach`): P is inside it, or cannot stay out of it."""


INACTIVE = np.iinfo(np.int64).min

# YIELD_SPEED, YIELD_CLEARANCE and REACH_TOL: problem/step_constants.py, shared with the C
#: The least margin a person's may yield to [m]: Hall's intimate zone between the bodies
#: (docs/metrics.md), capped by the margin itself.
PERSON_CLEARANCE = INTIMATE_ZONE


def yielded_margin(gap: np.ndarray, margin: np.ndarray | float,
                   clearance: float = YIELD_CLEARANCE) -> np.ndarray:
    """The margin dl [m] left where the reference passes ``gap`` [m] beyond contact.

    The whole margin where the reference keeps it (gap >= margin) or runs into the
    obstacle (gap < 0); none where it passes within ``clearance`` of contact; linear in
    between, so the reference stays outside the yielded margin (dl <= gap).
    """
    gap, margin = np.broadcast_arrays(np.asarray(gap, dtype=float),
                                      np.asarray(margin, dtype=float))
    clearance = np.minimum(clearance, margin / 2)
    ramp = np.clip((gap - clearance) / np.maximum(margin - clearance, 1e-12), 0.0, 1.0)
    return np.where((gap < 0) | (gap >= margin), margin, margin * ramp)


def obstacle_half_planes(
    centres: np.ndarray, robot_pred: np.ndarray, contact_radius: float, margin: float,
    tilt: float = PASS_TILT
):
    """Tangent half-planes to one moving obstacle along the horizon.

    centres: predicted obstacle centres (N+1, 2); robot_pred: predicted P (N+1, 2);
    contact_radius: r_robot + r_obstacle + epsilon [m]; margin: slack-relaxable dl [m].
    Returns (h, l, dl) with unit normals h pointing from the robot towards the obstacle,
    turned by ``tilt`` [rad] so that a tie between passing left and right goes one way
    (``PASS_TILT``: the robot's right).
    """
    centres = np.asarray(centres, dtype=float)
    away = np.asarray(robot_pred, dtype=float) - centres
    # Robot exactly on the centre: any direction is as good; use the first valid one, else +x.
    n = unit_or(away, np.array([1.0, 0.0]))
    c, s = np.cos(tilt), np.sin(tilt)  # still tangent, a little to one side
    n = np.column_stack([c * n[:, 0] - s * n[:, 1], s * n[:, 0] + c * n[:, 1]])
    h = -n
    l = -(np.einsum("ij,ij->i", n, centres) + contact_radius)
    return h, l, np.full(len(centres), margin)


def wall_line(p_a, p_b, position) -> tuple[np.ndarray, float]:
    """Maximally-violated line of segment (p_a, p_b) seen from ``position`` (Section 3.7.2).

    Returns a unit normal h and offset l with h . position <= l, the segment on the far side
    (touching the line). A position on the segment gets the segment's own normal.
    One-segment form of :func:`wall_lines`.
    """
    h, l = wall_lines(p_a, p_b, position)
    return h[0], float(l[0])


def _plan_velocity(robot_pred: np.ndarray, tau: float) -> np.ndarray:
    """Velocity of P along its prediction (N+1, 2) [m/s], the last one held."""
    vel = np.diff(robot_pred, axis=0) / tau
    return np.vstack([vel, vel[-1:]]) if len(vel) else np.zeros_like(robot_pred)


@dataclass(frozen=True)
class ConstraintParams:
    """What :func:`assemble` needs besides the step's data; fixed for a run."""

    n_slots: int
    """Half-plane slots of the MPC (M)."""
    horizon: int
    """N [steps]."""
    tau: float
    """Sampling time [s]."""
    robot_radius: float
    """Radius of the robot's enclosing circle [m]."""
    epsilon: float
    """Distance of P ahead of the axle [m]; added to every contact radius."""
    margin: float
    """Slack-relaxable margin Delta l beyond contact [m] (Eq. 3.75)."""
    personal_space: PersonalSpace | None = None
    """Socially-compliant obstacle constraints (Eq. 3.82-3.89), or None for tangents."""
    margins_yield: bool = True
    """Margins of walls and standing people yield where the reference passes inside them
    (:func:`yielded_margin`); False: the thesis's fixed margins."""
    person_clearance: float = PERSON_CLEARANCE
    """A person's margin yields to no less than this, or its whole margin if smaller [m]:
    walls and door frames may be passed close, people not."""
    pass_tilt: float = PASS_TILT
    """How far a person's tangent is turned about their centre [rad]: ``PASS_TILT`` breaks
    a head-on tie towards passing on the person's left (the robot's right), -PASS_TILT
    towards their right (``avoidance.passing_side``)."""
    predict_obstacles: bool = True
    """Place stage i's line at the obstacle's position predicted at constant velocity
    (Eq. 4.3); False: at its measured position for every stage, as Section 3.7 writes
    the constraints (only the robot's state is predicted, Eq. 3.72), which is what lets
    a fast pedestrian run into the robot in thesis 5.6 (docs/anchor_points.md)."""


def assemble(params: ConstraintParams, robot_pred: np.ndarray, obstacles: np.ndarray,
             segments: np.ndarray, reference: np.ndarray | None = None) -> HalfPlanes:
    """Fill ``params.n_slots`` slots with the constraints closest to the robot.

    robot_pred: predicted positions of P (N+1, 2), row 0 the current one;
    obstacles: seen obstacles (n, 5) [x, y, vx, vy, radius]; segments: walls (m, 2, 2).
    Obstacles are predicted at constant velocity (Eq. 4.3), or held where they are measured
    (``params.predict_obstacles`` False). Non-finite obstacle rows are ignored. With a
    ``personal_space`` obstacles get the socially-compliant half-planes (Eq. 3.89) and
    their margin is Delta l_sl (Algorithm 1) instead of ``margin``.
    reference: the MPC's reference window (N+1, 2); with ``params.margins_yield`` the
    margins of walls and standing obstacles yield to the path from P through it (module
    docstring).
    """
    n_slots, horizon, tau = params.n_slots, params.horizon, params.tau
    robot_radius, epsilon, margin = params.robot_radius, params.epsilon, params.margin
    personal_space = params.personal_space
    robot_pred = np.asarray(robot_pred, dtype=float)
    obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 5)
    segments = np.asarray(segments, dtype=float).reshape(-1, 2, 2)
    # How far ahead each stage predicts the obstacles [s] (0: held where measured).
    ahead = np.arange(horizon + 1)[:, None] * (tau if params.predict_obstacles else 0.0)
    robot_vel = None if personal_space is None else _plan_velocity(robot_pred, tau)
    pos = robot_pred[0]
    legs = None  # the path the reference asks for: P to the window, then the window
    goal = None  # where the reference stops within the window: its goal, held
    if params.margins_yield and reference is not None:
        path = np.vstack([pos, np.asarray(reference, dtype=float).reshape(horizon + 1, 2)])
        legs = (path[:-1], path[1:])
        if np.array_equal(path[-1], path[-2]):
            goal = path[-1]
    candidates = []  # (clearance, source, h, l, dl)
    for j, (x, y, vx, vy, r) in enumerate(obstacles):
        if not np.all(np.isfinite([x, y, vx, vy, r])) or r < 0:
            continue
        centres = np.array([x, y]) + ahead * np.array([vx, vy])
        contact = robot_radius + r + epsilon
        if personal_space is None:
            h, l, dl = obstacle_half_planes(centres, robot_pred, contact, margin,
                                            params.pass_tilt)
        else:
            h, l, dl = social_half_planes(centres, (vx, vy), robot_pred, robot_vel, r, contact,
                                          personal_space)
        if legs is not None and np.hypot(vx, vy) < YIELD_SPEED:
            yielded = yielded_margin(np.min(point_segment_distance(centres[0], *legs)) - contact,
                                     dl)
            floor = np.minimum(params.person_clearance, dl)
            # a floor under a person's margin, unless the goal itself lies within it
            if goal is None or np.hypot(*(goal - centres[0])) - contact >= floor.min():
                yielded = np.maximum(yielded, floor)
            dl = yielded
        clearance = np.min(np.linalg.norm(robot_pred - centres, axis=1)) - contact
        candidates.append((clearance, j, h, l, dl))
    for j, (a, b) in enumerate(segments):
        h, l = wall_line(a, b, pos)
        contact = robot_radius + epsilon
        clearance = float(point_segment_distance(pos, a, b)) - contact
        dl = np.full(horizon + 1, margin)
        if legs is not None:
            dl = yielded_margin(np.min(segment_segment_distance(*legs, a, b)) - contact, dl)
        candidates.append(
            (clearance, -1 - j, np.tile(h, (horizon + 1, 1)), np.full(horizon + 1, l - contact),
             dl)
        )
    candidates.sort(key=lambda c: c[0])
    h_all = np.zeros((n_slots, horizon + 1, 2))
    l_all = np.ones((n_slots, horizon + 1))
    dl_all = np.zeros((n_slots, horizon + 1))
    source = np.full(n_slots, INACTIVE, dtype=np.int64)
    for k, (_, src, h, l, dl) in enumerate(candidates[:n_slots]):
        h_all[k], l_all[k], dl_all[k], source[k] = h, l, dl, src
    return HalfPlanes(h_all, l_all, dl_all, source, np.zeros(n_slots, dtype=bool))


def within_reach(planes: HalfPlanes, path: np.ndarray) -> HalfPlanes:
    """The constraints with every contact line that ``path`` (N+1, 2) crosses moved to it.

    The slack relaxes only the margin, never the contact line, so when P already is
    inside a contact line (it starts in a margin, or an obstacle closes in faster than
    the robot can retreat) the MPC has no answer, and the robot froze or braked blindly.
    Moving each such line, stage by stage, to where ``path`` (braking within the
    acceleration limit) puts P, makes braking feasible (with s = 1), so the MPC always
    has an answer no worse than braking for that constraint, and the margin beyond the
    moved line still rewards every motion away from the obstacle. Lines the path stays
    behind are unchanged.
    """
    reach = np.einsum("jik,ik->ji", planes.h, np.asarray(path, dtype=float)) + REACH_TOL
    moved = reach > planes.l
    moved[:, 0] = False  # xi(k) itself is not constrained
    if not moved.any():
        return planes
    return HalfPlanes(planes.h, np.where(moved, reach, planes.l), planes.dl, planes.source,
                      planes.relaxed | moved.any(axis=1))
