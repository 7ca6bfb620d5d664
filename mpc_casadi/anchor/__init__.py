"""Anchor-point trajectory modification (thesis Chapter 4), pure NumPy.

Entry point: :func:`modify_trajectory` (Algorithm 2) with :class:`AnchorParams`; it
returns an :class:`AnchorResult` (T_new for the MPC, the updated T_ref, the anchor and
merging points). See docs/anchor_points.md.
"""

from .algorithm import (
    AnchorParams,
    AnchorResult,
    Avoidance,
    StopReason,
    modify_trajectory,
    shift,
    window,
)
from .anchor_point import AnchorKind
from .collision import ObstacleFrame, Partitions, first_collision

__all__ = [
    "AnchorKind", "AnchorParams", "AnchorResult", "Avoidance", "ObstacleFrame", "Partitions",
    "StopReason", "first_collision", "modify_trajectory", "shift", "window",
]
