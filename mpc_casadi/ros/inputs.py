"""What the controller node accepts from its topics, without ROS (docs/ros2.md, "Inputs").

* A plan or an odometry with a non-finite number, or one farther than :data:`FAR` from
  the origin, is refused whole: the node brakes (``HOLD``) until a usable one comes.
* A scan follows REP 117: ``+inf`` (and any reading at or above ``range_max``: drivers
  write ``range_max`` for no return) is no return within range, free space; NaN, ``-inf``
  (too close to measure) and readings below ``range_min`` (0 and negatives included) are
  invalid, no information. Returns inside the robot's footprint are its own body: invalid.
* :class:`ScanWatch` says when the laser is blind: a scan with no return and nothing
  free (every beam invalid) at once; a scan with no return (all free, or free and
  invalid) once no return has come for longer than ``scan_timeout``, if the last scan
  with returns saw something that cannot have left the range in that time (nearer than
  ``range_max`` - :data:`RETREAT_SPEED` x ``scan_timeout``: a wall does not vanish, it
  recedes). An open field seen from the start is not blindness, nor a person walking out
  of range.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

#: Largest coordinate accepted in a plan or an odometry [m].
FAR = 1e6
#: Fastest that the robot and what it sees move apart [m/s]: a return nearer than
#: ``range_max`` less this times ``scan_timeout`` cannot have left the range by then.
RETREAT_SPEED = 3.0


class Reason(enum.Enum):
    """Why the node is not following the plan (``~/status``'s ``reason``)."""

    NONE = "following the plan"
    NO_ODOMETRY = "no odometry yet"
    ODOMETRY_STALE = "odometry older than odom_timeout"
    ODOMETRY_REFUSED = "the last odometry had a non-finite or absurd number"
    NO_SCAN = "no scan yet"
    SCAN_STALE = "scan older than scan_timeout"
    SCAN_REFUSED = "the last scan's header numbers were unusable"
    SCAN_INVALID = "blind: every beam of the last scan invalid"
    SCAN_EMPTY = "blind: no return for longer than scan_timeout after walls were seen"
    NO_PEOPLE = "no people message yet"
    PEOPLE_STALE = "people message older than scan_timeout"
    PEOPLE_FRAME = "people in a frame other than the odometry's"
    NO_PLAN = "no plan"
    PLAN_REFUSED = "the last plan had a non-finite or absurd number"
    PLAN_FRAME = "the plan in a frame other than the odometry's"
    PLAN_END = "the plan's end is reached"
    ERROR = "an internal error in the step (logged)"

    @property
    def blind(self) -> bool:
        return self in (Reason.SCAN_INVALID, Reason.SCAN_EMPTY)


def refusal(values: np.ndarray, what: str) -> str | None:
    """Why ``values`` (a plan's (M, 2) or a pose's (3,)) are refused, or None."""
    values = np.asarray(values, dtype=float)
    bad = ~np.isfinite(values) | (np.abs(values) > FAR)
    if not bad.any():
        return None
    index = np.unravel_index(int(np.argmax(bad)), values.shape)
    at = f" at pose {index[0]}" if values.ndim == 2 else ""
    return f"{what} refused: {float(values[index])!r}{at}; expected finite numbers within {FAR:g} m"


@dataclass(frozen=True)
class ScanCount:
    """How the beams of one scan read (REP 117)."""

    returns: int
    """Beams with a return outside the footprint."""
    free: int
    """Beams with no return within range (+inf, or at or above ``range_max``)."""
    invalid: int
    """Beams with no information (NaN, -inf, below ``range_min``, in the footprint)."""


def count(ranges: np.ndarray) -> ScanCount:
    """The count of ranges (n,) as ``convert.scan_ranges`` gives them: finite a return,
    +inf free, NaN invalid."""
    r = np.asarray(ranges, dtype=float)
    returns = int(np.isfinite(r).sum())
    free = int(np.isposinf(r).sum())
    return ScanCount(returns, free, len(r) - returns - free)


class ScanWatch:
    """Whether the laser is blind (see the module's docstring)."""

    def __init__(self, timeout: float):
        self.timeout = timeout
        self.last_return: float | None = None
        """Stamp of the newest scan with a return [s]; None: none yet."""
        self.near = False
        """That scan saw something that cannot leave the range within ``timeout``."""
        self.counted: ScanCount | None = None

    def add(self, stamp: float, ranges: np.ndarray, range_max: float) -> None:
        """The ranges (n,) of a scan as ``convert.scan_ranges`` gives them."""
        self.counted = count(ranges)
        if self.counted.returns:
            self.last_return = stamp
            nearest = float(np.min(ranges[np.isfinite(ranges)]))
            self.near = nearest < range_max - RETREAT_SPEED * self.timeout

    def blind(self, stamp: float) -> Reason | None:
        """Why the scan of ``stamp`` [s] (the newest) leaves the robot blind, or None."""
        c = self.counted
        if c is None or c.returns:
            return None
        if c.free == 0:
            return Reason.SCAN_INVALID
        if self.near and stamp - self.last_return > self.timeout:
            return Reason.SCAN_EMPTY
        return None


def finite_header(**numbers: float) -> str | None:
    """Which of a scan's header numbers is not finite, or None."""
    for name, value in numbers.items():
        if not math.isfinite(value):
            return f"scan refused: {name} {value!r}; expected a finite number"
    return None
