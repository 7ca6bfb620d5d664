"""Constant velocity: each pedestrian walks its ``velocity``, stopping at ``stop_at`` for
``stop_for`` seconds (the thesis's pedestrians, Chapter 5).

States are the closed form at t = k dt, never integrated, so a run is bit for bit what it
was before the models were pluggable: ``position + velocity * walked`` where ``walked``
is the time spent walking so far.
"""

from __future__ import annotations

import numpy as np

from .model import Walkers


def states_at(walkers: Walkers, t: float) -> np.ndarray:
    """(n, 5) states at time t, in closed form."""
    restart = walkers.stop_at + walkers.stop_for
    walked = np.where(t < walkers.stop_at, t,
                      np.where(t < restart, walkers.stop_at, t - walkers.stop_for))
    moving = (t < walkers.stop_at) | (t >= restart)
    velocity = np.where(moving[:, None], walkers.velocity, 0.0)
    position = walkers.position + walkers.velocity * walked[:, None]
    return np.column_stack([position, velocity, walkers.radius]).reshape(-1, 5)


class ConstantVelocity:
    """The :class:`~.model.PedestrianModel` of constant velocity; ignores the robot."""

    def __init__(self) -> None:
        self.walkers: Walkers | None = None
        self.k = 0

    def reset(self, walkers: Walkers) -> np.ndarray:
        self.walkers, self.k = walkers, 0
        return states_at(walkers, 0.0)

    def step(self, dt: float, robot: np.ndarray) -> np.ndarray:
        self.k += 1
        return states_at(self.walkers, self.k * dt)  # k dt: the loop's own clock
