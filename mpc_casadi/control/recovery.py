"""What the controller does when the MPC has no answer: the least bad motion within the
limits, which the recovery problem then improves on (docs/algorithm.md, "Recovery").

The slack relaxes only the margin, never the contact line (Eq. 3.75); when P is inside a
contact line, or cannot stay out of one (a fast pedestrian closing in from the side), the
MPC has no answer. Braking is not always the safest move: standing in a pedestrian's
path is worse than driving out of it. :func:`escape_inputs` tries braking
(:func:`stop_inputs`) and motions of
the robot's own frame (:func:`escape_candidates`): turning on the spot, arcs left and
right, straight on and back, each ramped from the current velocity within the
acceleration limit and checked against the wheel, acceleration, jerk and reverse limits.
It keeps the one whose predicted path stays farthest from every obstacle (constant
velocity, Eq. 4.3) and wall, braking on a tie, and never one that closes on anyone near
faster than it opens the gap to the nearest (:func:`closes_in`). Nothing in it depends on
the world's axes. The contact lines the chosen path crosses are then moved to it
(:func:`.constraints.within_reach`), so the recovery problem has an answer at least that
good, and its margins push further away.
"""

from __future__ import annotations

import numpy as np

from ..base.geometry import point_segment_distance
from ..base.model import wheel_matrix
from ..perception.social import CREEP_SPEED, PERSONAL_ZONE
from ..problem.step_constants import (
    CLOSING_STEPS,
    NO_DIRECTION,
    PREFER_BRAKING,
    RAMP_SHARE,
    SCORE_TIE,
    SPEED_SHARES,
    TURN_SHARES,
)
from ..problem.structure import MpcSettings

# TURN_SHARES, SPEED_SHARES, RAMP_SHARE, PREFER_BRAKING, SCORE_TIE and CLOSING_STEPS (the
# steps over which :func:`closes_in` checks): problem/step_constants.py, shared with the C.
#: Speed towards someone that counts as not closing in [m/s].
CREEP = CREEP_SPEED
#: People farther than this gap are not checked for closing in [m].
NEAR = PERSONAL_ZONE


def brake_inputs(u_last: np.ndarray, du_max: float, horizon: int) -> np.ndarray:
    """Inputs (N, 2) [m/s] that brake from ``u_last`` to a stop, each component changing by
    at most ``du_max`` per step: what the acceleration constraints allow at the least."""
    out = np.empty((horizon, 2))
    u = np.asarray(u_last, dtype=float)
    for i in range(horizon):
        u = u - np.clip(u, -du_max, du_max)
        out[i] = u
    return out


def stop_inputs(u_last: np.ndarray, du_max: float, horizon: int) -> np.ndarray:
    """Inputs (N, 2) [m/s] that brake from ``u_last`` to a stop along its own direction,
    by ``du_max`` a step (Euclidean): braking that turns with the world, which the escape
    is scored against."""
    out = np.empty((horizon, 2))
    u = np.asarray(u_last, dtype=float)
    for i in range(horizon):
        speed = float(np.hypot(u[0], u[1]))
        u = u * (max(speed - du_max, 0.0) / speed) if speed > 0 else u * 0.0
        out[i] = u
    return out


def path_of(xi0: np.ndarray, u: np.ndarray, tau: float) -> np.ndarray:
    """Positions of P (N+1, 2) [m] from xi0 under inputs u (N, 2) (Eq. 3.28)."""
    return np.vstack([xi0, xi0 + tau * np.cumsum(u, axis=0)])


def escape_candidates(u_last: np.ndarray, theta0: float, st: MpcSettings, horizon: int
                      ) -> list[tuple[np.ndarray, np.ndarray]]:
    """The drive-off candidates: inputs (N, 2) and their headings (N,) [rad] for every
    (turn share, speed share) of :data:`TURN_SHARES` x :data:`SPEED_SHARES`.

    Each is a target velocity of the robot's own frame, (v, epsilon omega) for the axle's
    forward speed v and turn rate omega, which the velocity of P reaches from u_last by
    ``RAMP_SHARE * du_max`` a step (Euclidean), its heading turning with it."""
    w_top = 2 * st.wheel_radius * st.omega_max / st.wheel_distance  # on the spot [rad/s]
    c, s = np.cos(theta0), np.sin(theta0)
    body0 = np.array([c * u_last[0] + s * u_last[1], c * u_last[1] - s * u_last[0]])
    step = RAMP_SHARE * st.du_max
    out = []
    for turn in TURN_SHARES:
        omega = turn * w_top
        v_top = st.wheel_radius * st.omega_max - 0.5 * st.wheel_distance * abs(omega)
        for share in SPEED_SHARES:
            v = share * (v_top if share > 0 else st.v_reverse)
            target = np.array([v, st.epsilon * omega])
            body, th = body0.copy(), float(theta0)
            u, heads = np.empty((horizon, 2)), np.empty(horizon)
            for i in range(horizon):
                gap = target - body
                norm = float(np.hypot(gap[0], gap[1]))
                body = target if norm <= step else body + gap * (step / norm)
                heads[i] = th
                u[i] = [np.cos(th) * body[0] - np.sin(th) * body[1],
                        np.sin(th) * body[0] + np.cos(th) * body[1]]
                th = th + st.tau * body[1] / st.epsilon
            out.append((u, heads))
    return out


def ramps_hold(u: np.ndarray, u_last: np.ndarray, u_last2: np.ndarray | None,
               st: MpcSettings) -> bool:
    """Inputs (N, 2) whose every change from u_last is within du_max, and (``u_last2``
    given) every second difference within ddu_max, both as Euclidean norms: inside the
    per-component boxes whichever way the world is turned."""
    seq = np.vstack([u_last[None] if u_last2 is None else u_last2[None], u_last[None], u])
    du = np.diff(seq, axis=0)
    if np.any(np.hypot(du[1:, 0], du[1:, 1]) > st.du_max + 1e-9):
        return False
    if u_last2 is None:
        return True
    ddu = np.diff(du, axis=0)
    return bool(np.all(np.hypot(ddu[:, 0], ddu[:, 1]) <= st.ddu_max + 1e-9))


def closes_in(path: np.ndarray, heads: np.ndarray, u: np.ndarray, obstacles: np.ndarray,
              st: MpcSettings, robot_radius: float) -> bool:
    """Whether the motion (P's path (N+1, 2), headings (N,), inputs (N, 2)) drives the
    axle towards anyone within :data:`NEAR` faster than :data:`CREEP` and than it drives
    away from the nearest of them, over its first :data:`CLOSING_STEPS` steps."""
    obs = np.asarray(obstacles, dtype=float).reshape(-1, 5)
    obs = obs[np.isfinite(obs).all(axis=1)]
    if not len(obs):
        return False
    for i in range(min(CLOSING_STEPS, len(u))):
        e = np.array([np.cos(heads[i]), np.sin(heads[i])])
        axle = path[i] - st.epsilon * e
        velocity = e * float(e @ u[i])
        line = obs[:, :2] + st.tau * i * obs[:, 2:4] - axle
        dist = np.hypot(line[:, 0], line[:, 1])
        gap = dist - obs[:, 4] - robot_radius
        near = (gap < NEAR) & (dist > NO_DIRECTION)
        if not near.any():
            continue
        towards = (line[near] @ velocity) / dist[near]
        away = -towards[int(np.argmin(gap[near]))]
        if np.max(towards) > max(CREEP, away):
            return True
    return False


def speed_rows_hold(u: np.ndarray, theta: np.ndarray, st: MpcSettings,
                    wheel_tol: float = 1e-9, reverse_tol: float = 1e-9,
                    v_forward: np.ndarray | None = None,
                    v_backward: np.ndarray | None = None) -> bool:
    """Inputs (N, 2) within the wheel-speed and reverse limits at the predicted headings
    (N,), and the axle's speed within ``v_forward`` ahead and ``v_backward`` back (N,)
    [m/s] when given: the QP's own linear velocity rows (problem/parameters.py), to the
    tolerances."""
    w = np.einsum("nij,nj->ni", wheel_matrix(theta, st.epsilon, st.wheel_radius,
                                             st.wheel_distance), u)
    forward = np.cos(theta) * u[:, 0] + np.sin(theta) * u[:, 1]
    back = st.v_reverse if v_backward is None else np.minimum(st.v_reverse, v_backward)
    ahead = np.inf if v_forward is None else v_forward
    return bool(np.all(w <= st.omega_max + wheel_tol) and np.all(w >= st.omega_min - wheel_tol)
                and np.all(forward >= -back - reverse_tol)
                and np.all(forward <= ahead + reverse_tol))


def clearance(path: np.ndarray, obstacles: np.ndarray, segments: np.ndarray, tau: float,
              robot_radius: float, epsilon: float) -> float:
    """Smallest predicted distance of P's path (N+1, 2) beyond contact with any obstacle
    (n, 5) at constant velocity, or wall (m, 2, 2) [m]; inf with neither."""
    obs = np.asarray(obstacles, dtype=float).reshape(-1, 5)
    obs = obs[np.isfinite(obs).all(axis=1)]
    worst = np.inf
    if len(obs):
        t = tau * np.arange(len(path))[:, None, None]
        centres = obs[None, :, :2] + t * obs[None, :, 2:4]
        d = np.linalg.norm(path[:, None, :] - centres, axis=2) - obs[None, :, 4]
        worst = float(d.min()) - robot_radius - epsilon
    for a, b in np.asarray(segments, dtype=float).reshape(-1, 2, 2):
        worst = min(worst, float(point_segment_distance(path, a, b).min())
                    - robot_radius - epsilon)
    return worst


def escape_inputs(xi0: np.ndarray, u_last: np.ndarray, theta: np.ndarray,
                  obstacles: np.ndarray, segments: np.ndarray, st: MpcSettings,
                  robot_radius: float, u_last2: np.ndarray | None = None) -> np.ndarray:
    """The inputs (N, 2) of the least bad motion (module docstring): braking, or one of
    :func:`escape_candidates` that keeps every limit (``u_last2`` given: the jerk limit
    too) and does not close in, whichever keeps the largest clearance; theta (N,): the
    predicted headings, theta[0] the current one."""
    n = len(theta)
    braking = stop_inputs(u_last, st.du_max, n)

    def score(u):
        return clearance(path_of(xi0, u, st.tau), obstacles, segments, st.tau, robot_radius,
                         st.epsilon)

    best, best_score = braking, score(braking) + PREFER_BRAKING
    if not np.isfinite(best_score):
        return braking
    for u, heads in escape_candidates(u_last, float(theta[0]), st, n):
        if not (speed_rows_hold(u, heads, st) and ramps_hold(u, u_last, u_last2, st)):
            continue
        path = path_of(xi0, u, st.tau)
        if closes_in(path, heads, u, obstacles, st, robot_radius):
            continue
        s = clearance(path, obstacles, segments, st.tau, robot_radius, st.epsilon)
        if s > best_score + SCORE_TIE:
            best, best_score = u, s
    return best
