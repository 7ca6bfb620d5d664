"""What the controller does when the MPC has no answer: the least bad motion within the
limits, which the recovery problem then improves on (docs/algorithm.md, "Recovery").

The slack relaxes only the margin, never the contact line (Eq. 3.75); when P is inside a
contact line, or cannot stay out of one (a fast pedestrian closing in from the side), the
MPC has no answer. Braking is not always the safest move: standing in a pedestrian's
path is worse than driving out of it. :func:`escape_inputs` tries braking and driving
off in 16 directions, each within the acceleration, wheel-speed and reverse limits at the
predicted headings, and keeps the one whose predicted path stays farthest from every
obstacle (constant velocity, Eq. 4.3) and wall, braking on a tie. The contact lines the
chosen path crosses are then moved to it (:func:`.constraints.within_reach`), so the
recovery problem has an answer at least that good, and its margins push further away.
"""

from __future__ import annotations

import numpy as np

from ..base.geometry import point_segment_distance
from ..base.model import wheel_matrix
from ..problem.structure import MpcSettings

#: Directions of the drive-off candidates.
DIRECTIONS = 16
#: A candidate must beat braking's clearance by this much to be preferred [m].
PREFER_BRAKING = 1e-3


def brake_inputs(u_last: np.ndarray, du_max: float, horizon: int) -> np.ndarray:
    """Inputs (N, 2) [m/s] that brake from ``u_last`` to a stop, each component changing by
    at most ``du_max`` per step: what the acceleration constraints allow at the least."""
    out = np.empty((horizon, 2))
    u = np.asarray(u_last, dtype=float)
    for i in range(horizon):
        u = u - np.clip(u, -du_max, du_max)
        out[i] = u
    return out


def path_of(xi0: np.ndarray, u: np.ndarray, tau: float) -> np.ndarray:
    """Positions of P (N+1, 2) [m] from xi0 under inputs u (N, 2) (Eq. 3.28)."""
    return np.vstack([xi0, xi0 + tau * np.cumsum(u, axis=0)])


def _toward(u_last: np.ndarray, target: np.ndarray, du_max: float, horizon: int
            ) -> np.ndarray:
    """Inputs (N, 2) moving from u_last towards ``target`` by du_max per component a step."""
    out = np.empty((horizon, 2))
    u = np.asarray(u_last, dtype=float)
    for i in range(horizon):
        u = u + np.clip(target - u, -du_max, du_max)
        out[i] = u
    return out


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
                  robot_radius: float) -> np.ndarray:
    """The inputs (N, 2) of the least bad motion (module docstring): braking, or driving
    off in one of :data:`DIRECTIONS` directions, whichever keeps the largest clearance."""
    n = len(theta)
    braking = brake_inputs(u_last, st.du_max, n)

    def score(u):
        return clearance(path_of(xi0, u, st.tau), obstacles, segments, st.tau, robot_radius,
                         st.epsilon)

    best, best_score = braking, score(braking) + PREFER_BRAKING
    if not np.isfinite(best_score):
        return braking
    for phi in 2 * np.pi * np.arange(DIRECTIONS) / DIRECTIONS:
        u = _toward(u_last, st.v_max * np.array([np.cos(phi), np.sin(phi)]), st.du_max, n)
        if speed_rows_hold(u, theta, st):
            s = score(u)
            if s > best_score:
                best, best_score = u, s
    return best
