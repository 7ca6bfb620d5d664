"""Faults injected into a closed-loop run, at chosen times: what the controller must
survive on a real wheelchair.

A scenario's ``faults:`` list (or the ``faults`` argument of
:func:`mpc_casadi.sim.loop.run`, the same hooks for tests) names each fault, when it
starts and how long it lasts:

* ``tracks_nonfinite``: every seen obstacle's numbers are NaN or infinite;
* ``tracks_absurd``: the tracker reports nonsense: an obstacle on top of the robot, one
  at 1e9 m moving at 1e9 m/s, one 1 m away at 50 m/s with a 10 m radius;
* ``sensor_silent``: no obstacle, no wall, and the controller is told it is blind;
* ``localisation_jump``: the pose the controller is given jumps by ``offset``
  [x m, y m, theta rad] (the plant does not move);
* ``solver_failure``: the solver reports failure;
* ``solver_garbage``: the solver reports success with NaN and 1e30 in its answer;
* ``library_failure``: the solver raises (a compiled library that fails mid-run).

Each step of the log records which faults were active (``faults``) and what the
controller did (``outcome``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from ..problem.structure import MpcSettings, StepData, StepResult

FaultKind = Literal["tracks_nonfinite", "tracks_absurd", "sensor_silent",
                    "localisation_jump", "solver_failure", "solver_garbage",
                    "library_failure"]
FAULT_KINDS: tuple[str, ...] = get_args(FaultKind)


@dataclass(frozen=True)
class Fault:
    """One fault of a run."""

    kind: FaultKind
    start: float
    """When it starts [s]."""
    duration: float
    """How long it lasts [s]."""
    offset: tuple[float, float, float] = (0.5, 0.0, 0.0)
    """``localisation_jump`` only: added to the pose [x m, y m, theta rad]."""

    def active(self, t: float) -> bool:
        return self.start <= t < self.start + self.duration


class LibraryFailure(RuntimeError):
    """What a failing compiled library looks like to the controller."""


class Faults:
    """The faults of a run, applied to what the controller is given at time ``t``."""

    def __init__(self, faults: Sequence[Fault]):
        self.faults = tuple(faults)
        self.now = 0.0

    def __bool__(self) -> bool:
        return bool(self.faults)

    def active(self, t: float) -> np.ndarray:
        """(n_faults,) which faults are active at t."""
        return np.array([f.active(t) for f in self.faults], dtype=bool)

    def _on(self, kind: str, t: float) -> list[Fault]:
        return [f for f in self.faults if f.kind == kind and f.active(t)]

    def sense(self, t: float, pose: np.ndarray, seen: np.ndarray, seen_index: np.ndarray,
              walls: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        """What the sensor reports at t: (obstacles (n, 5), their scenario indices (n,),
        walls (m, 2, 2), blind). Tracks a fault makes up have index -1."""
        if self._on("sensor_silent", t):
            return np.zeros((0, 5)), np.zeros(0, dtype=int), np.zeros((0, 2, 2)), True
        if self._on("tracks_absurd", t):
            x, y = float(pose[0]), float(pose[1])
            seen = np.array([[x, y, 0.0, 0.0, 0.3], [1e9, -1e9, 1e9, 1e9, 1e9],
                             [x + 1.0, y, 50.0, 0.0, 10.0]])
            seen_index = np.full(len(seen), -1)
        if self._on("tracks_nonfinite", t):
            seen = np.array(seen, dtype=float).reshape(-1, 5)
            seen = np.vstack([np.full_like(seen, np.nan),
                              [[np.inf, -np.inf, np.nan, np.inf, np.nan]]])
            seen_index = np.append(np.asarray(seen_index, dtype=int), -1)
        return seen, seen_index, walls, False

    def localise(self, t: float, pose: np.ndarray) -> np.ndarray:
        """The pose the controller is given at t."""
        for f in self._on("localisation_jump", t):
            pose = pose + np.asarray(f.offset, dtype=float)
        return pose


class FaultyBackend:
    """A solver backend that fails as the active faults say, else solves."""

    def __init__(self, inner, faults: Faults):
        self.inner = inner
        self.structure = inner.structure
        self.faults = faults

    def qp_fault(self) -> str | None:
        """The fault every QP solve gets now, as :meth:`solve` applies it: what the C step
        (``control/c_step.py``), whose solves never pass through here, applies itself."""
        for kind in ("library_failure", "solver_failure", "solver_garbage"):
            if self.faults._on(kind, self.faults.now):
                return kind
        return None

    def solve(self, settings: MpcSettings, data: StepData) -> StepResult:
        t = self.faults.now
        if self.faults._on("library_failure", t):
            raise LibraryFailure("the compiled library failed (injected fault)")
        if self.faults._on("solver_failure", t):
            return StepResult.failed(self.structure, "failed (injected fault)")
        result = self.inner.solve(settings, data)
        if self.faults._on("solver_garbage", t):
            garbage = np.where(np.arange(result.u.size).reshape(result.u.shape) % 2, np.nan,
                               1e30)
            return StepResult(garbage, np.full_like(result.xi, np.nan),
                              np.full_like(result.slack, -1e30), True, "solved")
        return result
