"""The extended social force model (Helbing & Molnar 1995, Moussaid et al. 2009; groups
after Moussaid et al. 2010), as ``pysocialforce`` implements it (the optional ``crowds``
extra), with its default settings (its ``config/default.toml``).

Each pedestrian is driven towards its goal at its preferred speed and pushed away from
the others and from the walls (sampled every 0.1 m); group members (same ``group``) also
keep together and look at their group, and walk at its slowest member's speed.
pysocialforce stops a pedestrian within 0.5 m of its goal, and ignores radii (a robot
agent pushes like a pedestrian). A pedestrian without a goal walks towards a point far
along its ``velocity``; a standing one has its goal where it stands. A visible robot is
one more agent, put where the robot is with the robot's velocity at every substep.
"""

from __future__ import annotations

import logging
from contextlib import contextmanager

import numpy as np

from .model import Walkers, substeps

#: How far ahead a pedestrian without a goal aims, along its velocity [s].
_AHEAD = 100.0
#: pysocialforce walks each at most (its default) 1.3 times its initial speed, and drives
#: it at that speed: its initial speed is set so this is the preferred speed.
_MAX_SPEED_MULTIPLIER = 1.3
#: The robot agent's top speed [m/s]: its state is set, never limited.
_ROBOT_MAX_SPEED = 100.0


@contextmanager
def _quiet_import():
    """pysocialforce, on import, sets the root logger to DEBUG and gives it a console
    handler and a ``file.log`` in the working folder: delay that file (never opened, as
    nothing is logged to it), log nothing meanwhile (matplotlib, imported then, logs at
    DEBUG), and undo it all afterwards."""
    root = logging.getLogger()
    level, handlers, file_handler = root.level, list(root.handlers), logging.FileHandler
    disabled = root.manager.disable

    class _Delayed(file_handler):
        def __init__(self, filename, mode="a", encoding=None, delay=False, errors=None):
            super().__init__(filename, mode, encoding, True, errors)

    logging.FileHandler = _Delayed
    logging.disable(logging.CRITICAL)
    try:
        yield
    finally:
        logging.FileHandler = file_handler
        for handler in [h for h in root.handlers if h not in handlers]:
            root.removeHandler(handler)
            handler.close()
        root.setLevel(level)
        logging.disable(disabled)


class SocialForce:
    """The :class:`~.model.PedestrianModel` of the extended social force model."""

    def __init__(self, robot_visible: bool, max_step: float) -> None:
        with _quiet_import():
            import pysocialforce  # the optional 'crowds' extra: only for social_force

        self._psf = pysocialforce
        self.robot_visible, self.max_step = robot_visible, max_step
        self.walkers: Walkers | None = None
        self.sim = None
        self.k = 0

    def reset(self, walkers: Walkers) -> np.ndarray:
        self.walkers, self.k = walkers, 0
        rows = np.column_stack([walkers.position, walkers.velocity,
                                self._goals(walkers.position, 0.0)])
        speed = walkers.group_speed  # a group walks at its slowest pace
        if self.robot_visible:
            rows = np.vstack([rows, np.zeros(6)])  # placed by each step
            speed = np.append(speed, _ROBOT_MAX_SPEED)
        walls = [(a[0], b[0], a[1], b[1]) for a, b in walkers.walls]
        self.sim = self._psf.Simulator(rows.astype(float), groups=walkers.groups(),
                                       obstacles=walls or None)
        peds = self.sim.peds
        peds.initial_speeds = speed / _MAX_SPEED_MULTIPLIER
        peds.max_speeds = _MAX_SPEED_MULTIPLIER * peds.initial_speeds
        self._forget()
        return self._states()

    def step(self, dt: float, robot: np.ndarray) -> np.ndarray:
        n = substeps(dt, self.max_step)
        h = dt / n
        peds = self.sim.peds
        peds.step_width = h  # pysocialforce's time step
        m = len(self.walkers)
        for j in range(n):
            state = peds.state
            state[:m, 4:6] = self._goals(state[:m, 0:2], self.k * dt + j * h)
            if self.robot_visible:  # where the robot is now, and how it moves
                at = robot[:2] + robot[2:4] * (j * h)
                state[m, 0:6] = [*at, *robot[2:4], *(at + robot[2:4] * _AHEAD)]
            with np.errstate(divide="ignore", invalid="ignore"):  # its standing: 0 / 0
                self.sim.step_once()
            self._forget()
        self.k += 1
        return self._states()

    def _goals(self, position: np.ndarray, t: float) -> np.ndarray:
        w = self.walkers
        goal = np.where(np.isnan(w.goal), position + w.velocity * _AHEAD, w.goal)
        return np.where(np.array(w.standing(t), dtype=bool)[:, None], position, goal)

    def _forget(self) -> None:
        """pysocialforce keeps every state it had: keep memory bounded on long runs."""
        self.sim.peds.ped_states.clear()
        self.sim.peds.group_states.clear()

    def _states(self) -> np.ndarray:
        state = self.sim.peds.state[:len(self.walkers)]
        return np.column_stack([state[:, 0:4], self.walkers.radius])
