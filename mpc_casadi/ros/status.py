"""The controller node's ``~/status``: one JSON object a step, every field always there
(docs/ros2.md, "The status message").

``outcome`` and ``reason`` are stable enums (:class:`StatusOutcome`, :class:`~.inputs.Reason`
by name); their numbers are separate fields, and ``detail`` is the reason in words, for
people (not for parsing).
"""

from __future__ import annotations

import enum

from ..control.controller import Outcome
from .pilot import Tick

#: Bump when a field changes meaning or goes; new fields may come without it.
VERSION = 1

StatusOutcome = enum.Enum("StatusOutcome", [o.name for o in Outcome] + ["WAITING"])
"""What made the command: the controller's :class:`~mpc_casadi.control.controller.Outcome`
(SOLVED, FALLBACK, BRAKE, RECOVERY, BLIND, HOLD), or WAITING: nothing commanded (no
odometry yet)."""


def status(tick: Tick, now: int, latency_ms: float | None = None,
           transit_ms: float | None = None) -> dict:
    """The ``~/status`` object of a step at ``now`` [ns, the node's clock]."""
    out = tick.out
    solved = out is not None and out.outcome in (Outcome.SOLVED, Outcome.RECOVERY)
    outcome = StatusOutcome.WAITING if tick.outcome is None else StatusOutcome[
        tick.outcome.name]
    odom_age, scan_age, people_age = tick.ages
    c = tick.scan_count
    return {
        "version": VERSION,
        "stamp": now * 1e-9,
        "outcome": outcome.name,
        "reason": tick.reason.name,
        "detail": tick.detail,
        "stuck": tick.stuck,
        "published": tick.publish,
        "v": tick.v, "omega": tick.omega,
        "u": [0.0, 0.0] if out is None else [float(x) for x in out.u],
        "slack": float(out.result.slack.max(initial=0.0)) if solved else 0.0,
        "tracks": int(len(tick.obstacles)),
        "odom_age": odom_age,
        "scan_age": scan_age,
        "people_age": people_age,
        "scan_returns": None if c is None else c.returns,
        "scan_free": None if c is None else c.free,
        "scan_invalid": None if c is None else c.invalid,
        "solve_ms": tick.step_ms,
        "perception_ms": tick.perception_ms,
        "scan_stamp": tick.scan_stamp,
        "latency_ms": latency_ms,
        "transit_ms": transit_ms,
    }
