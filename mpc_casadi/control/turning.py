"""Turning on the spot before driving off the other way.

The MPC predicts headings from its previous plan (Eq. 3.58) and so cannot see that
turning round first is shorter: with the reference behind the robot it reverses along it
(at most ``robot.reverse_speed``), and exactly behind it never turns, since reversing
straight is an equilibrium of the point P. When the reference is far behind the heading,
the controller gives the MPC a turn reference instead: P on its circle of radius epsilon
round the axle, turning towards the reference at a comfortable rate. The MPC still solves
with every constraint, so obstacles and walls are respected while the robot turns; the
axle centre stays where it is. As nav2's rotation shim does, turning starts beyond one
heading error and stops below a smaller one (hysteresis).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..base.model import point_to_unicycle
from ..problem.step_constants import (
    TURN_LOOKAHEAD,
    TURN_PROGRESS,
    TURN_RATE,
    TURN_START,
    TURN_STOP,
)


@dataclass(frozen=True)
class TurnParams:
    """When and how fast the robot turns on the spot."""

    start: float = TURN_START
    """Heading error above which turning starts [rad] (110 degrees)."""
    stop: float = TURN_STOP
    """Heading error below which the MPC tracks the reference again [rad] (30 degrees)."""
    rate: float = TURN_RATE
    """Turn rate of the turn reference [rad/s] (well below the wheels' ~1.7 rad/s)."""
    lookahead: float = TURN_LOOKAHEAD
    """The reference point the heading is compared with: the first at least this far
    from the axle centre [m]; none (the reference is near) means no turning."""


#: The controller's default (frozen, so one instance serves every controller).
DEFAULT_TURN = TurnParams()


def heading_error(pose: np.ndarray, window: np.ndarray, params: TurnParams) -> float | None:
    """Signed angle [rad] from the heading to the first reference point at least
    ``lookahead`` from the axle centre, or None when there is none."""
    d = np.asarray(window, dtype=float) - pose[:2]
    far = np.flatnonzero(np.hypot(d[:, 0], d[:, 1]) >= params.lookahead)
    if len(far) == 0:
        return None
    x, y = d[far[0]]
    return float(math.remainder(math.atan2(y, x) - pose[2], 2.0 * math.pi))


def is_turning(error: float | None, was_turning: bool, params: TurnParams) -> bool:
    """Turn on the spot this step (with hysteresis)."""
    if error is None:
        return False
    return abs(error) > (params.stop if was_turning else params.start)


def turn_window(pose: np.ndarray, error: float, horizon: int, tau: float, epsilon: float,
                params: TurnParams) -> np.ndarray:
    """The turn reference (N+1, 2): P on its circle round the axle, turning by ``error``
    at ``rate`` then holding."""
    steps = np.arange(horizon + 1) * tau * params.rate
    phi = pose[2] + math.copysign(1.0, error) * np.minimum(steps, abs(error))
    return pose[:2] + epsilon * np.column_stack([np.cos(phi), np.sin(phi)])


def turns(u: np.ndarray, theta: float, epsilon: float, error: float,
          params: TurnParams) -> bool:
    """Whether the move u of P (2,) [m/s] at heading theta turns towards ``error`` at a
    share :data:`TURN_PROGRESS` of the turn rate at least (a margin or a wall in the way:
    it does not)."""
    _, omega = point_to_unicycle(u[0], u[1], theta, epsilon)
    return bool(omega * math.copysign(1.0, error) >= TURN_PROGRESS * params.rate)
