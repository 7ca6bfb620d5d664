"""The obstacles as the anchor-point method sees them: people who stand, stop, walk slowly
or walk the same way as the robot become obstacles to pass, not to follow.

Algorithm 2 always passes *behind* an obstacle (thesis 4.2): right for a person crossing
the reference, wrong for one who stands on it (the corridor of Eq. 4.19 needs a direction
of motion; the thesis ignores such people, and the robot walked into them), crosses it
slowly (passing behind means waiting until they have crossed), or walks ahead along it
(passing behind means trailing them forever). Each obstacle whose velocity across the
reference is below ``crossing_speed`` and which is not coming head-on faster than that
is handed to Algorithm 2 as standing still, facing the robot along the reference: its
corridor is then its own disc, and "behind" it is the far side along the reference, so
the avoidance escapes sideways, passes and merges beyond it, like a head-on one. One who
crosses slowly (across faster than ``ACROSS_SPEED``, and faster across than along) is
handed over facing the way they cross instead, so that "behind" them is the side they
come from: the detour passes behind them as behind a faster crosser, never ahead on the
side they walk to, where they would herd the robot. The generator runs every step on
fresh positions, so a slow walker's detour moves with them. Obstacles crossing faster,
and head-on ones, keep their velocity (the thesis's cases).

A standing obstacle whose disc of radius d_s holds the reference's end (the goal) cannot be
passed and merged beyond: every detour ends inside its disc, so the reference would circle
it for ever. Such obstacles are left to the MPC's position constraints
(:func:`leave_to_mpc`), which keep the robot out of their contact line while it reaches
the goal (docs/algorithm.md, "Margins that yield").
"""

from __future__ import annotations

import numpy as np

#: Speed given to an obstacle handed over as standing [m/s]: it sets the direction of its
#: frame; over any horizon it does not move.
STANDING_SPEED = 1e-9
#: A slow walker crossing faster than this [m/s] is handed over facing the way they cross,
#: so that the detour passes behind them, on the side they come from; slower, they are
#: standing (a tracker's velocity of someone standing is noise of a few cm/s).
ACROSS_SPEED = 0.05
#: A walker slower than ``crossing_speed`` whose velocity across the reference is at most
#: this share of their speed (15 degrees) walks along it: faced along their own heading.
#: One more than 15 degrees off keeps the reference's direction, whose "behind" is not on
#: their way (a detour round them then stays clear of where they walk).
ALONG_SHARE = 0.26


def reference_directions(t_ref: np.ndarray, points: np.ndarray, fallback: np.ndarray
                         ) -> np.ndarray:
    """Unit direction (n, 2) of the reference at its sample nearest each point (n, 2);
    ``fallback`` (n, 2) where the reference does not move there (its end, a goal)."""
    t_ref = np.asarray(t_ref, dtype=float)
    out = np.asarray(fallback, dtype=float).copy()
    if len(t_ref) < 2 or len(points) == 0:
        return out
    # ndarray methods, take and views rather than np.diff, np.flatnonzero and fancy
    # indexing: the same numbers with less overhead on these short arrays
    legs = t_ref[1:] - t_ref[:-1]
    length = np.hypot(legs[:, 0], legs[:, 1])
    moving = (length > 1e-9).nonzero()[0]
    if len(moving) == 0:
        return out
    # the nearest sample that starts a leg of non-zero length
    starts = t_ref[:-1] if len(moving) == len(legs) else t_ref.take(moving, axis=0)
    points = np.asarray(points, dtype=float)
    dx = starts[:, 0] - points[:, 0, None]
    dy = starts[:, 1] - points[:, 1, None]
    dx *= dx
    dy *= dy
    dx += dy
    leg = moving.take(np.sqrt(dx, out=dx).argmin(axis=1))  # the norm, as np.linalg.norm
    return legs.take(leg, axis=0) / length.take(leg)[:, None]


def effective_obstacles(obstacles: np.ndarray, t_ref: np.ndarray, robot: np.ndarray,
                        crossing_speed: float) -> np.ndarray:
    """Rows [x, y, vx, vy, r] (n, 5), with standing, slow and same-direction obstacles
    handed over as standing, facing the robot along the reference (module docstring)."""
    obs = np.array(obstacles, dtype=float).reshape(-1, 5)
    if len(obs) == 0:
        return obs
    finite = np.isfinite(obs).all(axis=1)
    all_finite = finite.all()
    towards = np.asarray(robot, dtype=float) - obs[:, :2]
    if not all_finite:
        towards = np.where(finite[:, None], towards, 0.0)
    norm = np.hypot(towards[:, 0], towards[:, 1])
    near = norm <= 1e-9
    if near.any():
        fallback = -towards / np.where(near, 1.0, norm)[:, None]
        fallback[near] = (1.0, 0.0)
    else:
        fallback = -towards / norm[:, None]
    along = reference_directions(t_ref, obs[:, :2], fallback)
    v = obs[:, 2:4]
    v_along = np.einsum("ij,ij->i", v, along)
    across = v - v_along[:, None] * along
    v_across = np.hypot(*across.T)
    standing = (v_across < crossing_speed) & (v_along > -crossing_speed)
    if not all_finite:
        standing &= finite
    # crossing slowly, more across than along: passed behind, not ahead (one walking along
    # the reference, ahead or towards the robot, is passed beside as before)
    crossing = standing & (v_across > ACROSS_SPEED) & (v_across > np.abs(v_along))
    # walking along it, ahead or towards the robot: faced along their own heading, which
    # the detours do not turn; the reference's direction beside them is the last detour's,
    # and a frame taken from it turned with each detour and pushed the next one out
    speed = np.hypot(v[:, 0], v[:, 1])
    # (never crossing as well: ALONG_SHARE < 1/sqrt(2) puts them nearer along than across)
    walking = standing & (v_across <= ALONG_SHARE * speed) & (speed > ACROSS_SPEED)
    if walking.any():
        heading = np.where(v_along[walking, None] < 0, -1.0, 1.0) * v[walking]
        along[walking] = heading / speed[walking, None]
    obs[standing, 2:4] = -STANDING_SPEED * along[standing]
    if crossing.any():
        obs[crossing, 2:4] = STANDING_SPEED * (across[crossing] / v_across[crossing, None])
    return obs


def leave_to_mpc(obstacles: np.ndarray, goal: np.ndarray, extra_radius: float) -> np.ndarray:
    """The rows of :func:`effective_obstacles` with every standing obstacle whose disc of
    radius d_s = r + ``extra_radius`` [m] holds ``goal`` (2,) set to NaN (ignored)."""
    obs = np.array(obstacles, dtype=float).reshape(-1, 5)
    speed = np.hypot(obs[:, 2], obs[:, 3])
    near = np.hypot(*(obs[:, :2] - np.asarray(goal, dtype=float)).T) < obs[:, 4] + extra_radius
    obs[(speed <= 2 * STANDING_SPEED) & near] = np.nan
    return obs
