"""Algorithm 2 in the closed loop: the run state T_ref and the per-step record.

The simulator owns an :class:`AnchorLoop` when ``avoidance.anchor_points`` is on. It
carries T_ref(k) explicitly (:attr:`AnchorLoop.t_ref` is replaced, never mutated), calls
:func:`modify_trajectory` with the obstacles the sensor sees, and hands the MPC the first
N+1 samples of T_new. Each step's record has fixed shapes (padded), so the run's log stays
rectangular.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .algorithm import (
    AVOIDANCE_POINTS,
    AnchorParams,
    AnchorResult,
    modify_trajectory,
    shift,
    window,
)

#: Samples of T_new and T_ref kept in the log per step (60 s at tau = 0.2 s).
LOG_SAMPLES = 300


def _padded_trajectory(traj: np.ndarray, length: int) -> np.ndarray:
    """The first ``length`` samples, padded with the last one."""
    if len(traj) >= length:
        return traj[:length].copy()
    return np.concatenate([traj, np.repeat(traj[-1:], length - len(traj), axis=0)])


def _padded_points(res: AnchorResult, length: int) -> dict[str, np.ndarray]:
    """Each of the avoidances' points (``AVOIDANCE_POINTS``) in ``length`` slots (length, 2),
    NaN in unused slots."""
    out = np.full((len(AVOIDANCE_POINTS), length, 2), np.nan)
    for i, a in enumerate(res.avoidances[:length]):  # a few: a loop beats stacking arrays
        for k, name in enumerate(AVOIDANCE_POINTS):
            out[k, i] = getattr(a, name)
    return dict(zip(AVOIDANCE_POINTS, out, strict=True))


@dataclass(frozen=True)
class AnchorLoop:
    """Generator settings plus the reference carried between steps."""

    params: AnchorParams
    horizon: int
    t_ref: np.ndarray
    """T_ref(k): where to be at 0, tau, 2 tau, ... from the current step (M, 2) [m]."""
    max_obstacles: int
    """Slots for anchor/merging points in the record (the scenario's obstacle count)."""
    generate: Callable[..., AnchorResult] = modify_trajectory
    """Algorithm 2: :func:`modify_trajectory`, or its compiled form with the same
    signature and answers (``codegen/anchor.py``)."""

    def step(self, p: np.ndarray, seen: np.ndarray, seen_index: np.ndarray,
             segments: np.ndarray) -> tuple[np.ndarray, AnchorLoop, dict[str, np.ndarray]]:
        """(MPC reference window (N+1, 2), the loop for the next step, this step's record):
        :meth:`advance`, then :meth:`record`. ``seen_index`` maps rows of ``seen`` to the
        scenario's obstacle indices."""
        window_, nxt, res, elapsed = self.advance(p, seen, segments)
        return window_, nxt, self.record(res, seen_index, elapsed)

    def advance(self, p: np.ndarray, seen: np.ndarray, segments: np.ndarray
                ) -> tuple[np.ndarray, AnchorLoop, AnchorResult, float]:
        """(MPC reference window (N+1, 2), the loop for the next step, Algorithm 2's answer,
        its time [s]): what a control loop computes; the log's :meth:`record` can follow
        outside the loop's time."""
        start = time.perf_counter()
        res = self.generate(self.t_ref, p, seen, segments, self.params)
        elapsed = time.perf_counter() - start
        nxt = AnchorLoop(self.params, self.horizon, shift(res.t_ref), self.max_obstacles,
                         self.generate)
        return window(res.t_new, self.horizon), nxt, res, elapsed

    def record(self, res: AnchorResult, seen_index: np.ndarray, elapsed: float
               ) -> dict[str, np.ndarray]:
        """The log's record of a step's ``res`` (fixed shapes, padded); ``elapsed`` [s]."""
        m = max(self.max_obstacles, 1)
        obstacle = np.full(m, -1)
        avoided = np.asarray(res.avoided, dtype=int)[:m]
        obstacle[: len(avoided)] = np.asarray(seen_index, dtype=int)[avoided]
        star = res.merging_point if res.merging_point is not None else np.full(2, np.nan)
        return {
            "t_new": _padded_trajectory(res.t_new, LOG_SAMPLES),
            "t_ref": _padded_trajectory(res.t_ref, LOG_SAMPLES),
            "obstacle": obstacle,
            **_padded_points(res, m),
            "merging_target": np.asarray(star, float),
            "time": np.float64(elapsed),
        }
