"""The controller node's step without ROS: what arrived, the watchdogs, and the command.

The node (``controller_node.py``) hands each message over as arrays (:meth:`Pilot.odometry`,
:meth:`Pilot.scan`, :meth:`Pilot.people`, :meth:`Pilot.plan`) and calls :meth:`Pilot.tick`
from its control timer. A tick is the closed loop's step (``sim/loop.py``) on the newest
data:

1. the watchdogs: odometry older than ``odom_timeout``, a scan (or people message) older
   than ``scan_timeout``, no plan, a plan in a frame other than the odometry's, or a
   refused message (``inputs.py``): brake within the acceleration limit
   (:attr:`Outcome.HOLD`); a blind laser (``inputs.ScanWatch``): the same as
   :attr:`Outcome.BLIND`; the reason (:class:`~.inputs.Reason`) is given once, when it
   starts, and once when it clears;
2. a scan not yet used is perceived (segmentation, lines, and our tracker or the people
   given) with the laser's pose at the scan's stamp (odometry interpolated);
3. the plan's window by ``plan_mode`` (``following.py``): by progress from P's
   projection on the plan, or at t = k tau, k the steps taken on this plan (a braking
   step does not advance it), bent by the anchor-point generator when
   ``avoidance.anchor_points``;
4. the controller step; the command is the unicycle's (v, omega) of its wheel speeds.

The plan's end stops the robot (braking within the acceleration limit) until a new plan;
a new plan is taken at the next tick, from where the robot is then.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from ..base.model import point_position, wheels_to_unicycle
from ..control.c_step import CController
from ..control.controller import Controller, Outcome, StepOutput
from ..perception import laser, pipeline
from ..perception.tracking import TrackerState
from ..sim import adapters
from .following import Following, take
from .inputs import Reason, ScanCount, ScanWatch, refusal
from .local_replan import LocalReplan
from .params import NodeParams, scenario_of

#: Odometry kept to place a scan at its own stamp [messages].
POSE_HISTORY = 400
#: What the log says when a reason to brake clears, by its kind.
_BACK = {Reason.NO_ODOMETRY: "odometry is back", Reason.ODOMETRY_STALE: "odometry is back",
         Reason.ODOMETRY_REFUSED: "a usable odometry arrived",
         Reason.NO_SCAN: "the scan is back", Reason.SCAN_STALE: "the scan is back",
         Reason.SCAN_REFUSED: "a usable scan arrived",
         Reason.SCAN_INVALID: "the scan has returns again",
         Reason.SCAN_EMPTY: "the scan has returns again",
         Reason.NO_PEOPLE: "people messages are back",
         Reason.PEOPLE_STALE: "people messages are back",
         Reason.PEOPLE_FRAME: "people come in the odometry's frame",
         Reason.NO_PLAN: "a plan arrived", Reason.PLAN_REFUSED: "a usable plan arrived",
         Reason.PLAN_FRAME: "the plan is in the odometry's frame",
         Reason.PLAN_END: "a new plan arrived", Reason.ERROR: "the step runs again"}


class PoseHistory:
    """Recent stamped axle poses; the pose at a stamp, interpolated between two."""

    def __init__(self, size: int = POSE_HISTORY):
        self._stamps: deque[float] = deque(maxlen=size)
        self._poses: deque[np.ndarray] = deque(maxlen=size)

    def add(self, stamp: float, pose: np.ndarray) -> None:
        if self._stamps and stamp < self._stamps[-1]:  # time went back (a sim restarted)
            self._stamps.clear()
            self._poses.clear()
        self._stamps.append(stamp)
        self._poses.append(np.asarray(pose, dtype=float))

    def at(self, stamp: float) -> np.ndarray:
        """The pose at ``stamp`` [s]: interpolated (the heading the short way round),
        else the nearest end of the history."""
        stamps = np.fromiter(self._stamps, float)
        i = int(np.searchsorted(stamps, stamp))
        if i == 0 or i == len(stamps):
            return self._poses[min(i, len(stamps) - 1)].copy()
        a, b = self._poses[i - 1], self._poses[i]
        w = (stamp - stamps[i - 1]) / (stamps[i] - stamps[i - 1])
        turn = math.remainder(b[2] - a[2], 2 * math.pi)
        return np.array([a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1]), a[2] + w * turn])


@dataclass(frozen=True)
class Tick:
    """One control step of the node."""

    v: float
    """Command [m/s]."""
    omega: float
    """Command [rad/s]."""
    outcome: Outcome | None
    """What made it; None: nothing to command (no odometry yet)."""
    reason: Reason
    """Why the node brakes (``Reason.NONE`` when it follows the plan)."""
    out: StepOutput | None
    window: np.ndarray | None
    """The reference the MPC tracked (N+1, 2): T_new with anchor points."""
    record: dict | None
    """The anchor-point generator's record of the step."""
    obstacles: np.ndarray
    """People / moving objects used (n, 5), aged to the tick."""
    p: np.ndarray | None
    step_ms: float
    """Time of the anchor-point generator and the controller step [ms]."""
    perception_ms: float
    """Time of the scan's perception, when one was used [ms]."""
    scan_stamp: float | None
    """Stamp of the scan the obstacles and lines come from [s]."""
    log: str | None
    """A line to log: the watchdog's reason began, or cleared."""
    publish: bool
    """Publish the command: a plan is being followed, or the robot is not yet at rest."""
    stuck: bool = False
    """Progress along the plan has stalled (``controller.stall``, sim/stall.py)."""
    detail: str = ""
    """The reason in words, with its numbers (for people, not for parsing)."""
    ages: tuple[float | None, float | None, float | None] = (None, None, None)
    """Ages of the newest odometry, scan and people message at the tick [s]."""
    scan_count: ScanCount | None = None
    """How the newest scan's beams read (REP 117)."""


class Pilot:
    """The controller node's state and step, fed arrays."""

    def __init__(self, params: NodeParams, controller: Controller | CController):
        self.params = params
        self.scenario = scenario_of(params)
        self.ctrl = controller
        self.state = controller.initial_state()
        self.perception = adapters.perception_params(self.scenario)
        # built once, not per plan (compiled unless avoidance.anchor_generator: python)
        self.anchor_generator = (adapters.anchor_generator(self.scenario,
                                                           params.cache_dir or None)
                                 if self.scenario.avoidance.anchor_points else None)
        self.tracker = TrackerState.empty()
        self.poses = PoseHistory()
        self._odom: tuple[float, str, np.ndarray] | None = None
        self._scan: tuple[float, laser.LaserSpec, np.ndarray] | None = None
        self._people: tuple[float, str, np.ndarray, np.ndarray] | None = None
        self._plan: Following | None = None
        self._incoming: tuple[str, np.ndarray] | None = None
        """A plan that arrived, taken at the next tick (from where the robot is then)."""
        self._sensed = (np.zeros((0, 5)), np.zeros(0, dtype=int), np.zeros((0, 2, 2)), None)
        self._used_scan: float | None = None
        self._kind = Reason.NONE
        self._moved = False
        self._refused: dict[str, str] = {}
        """A refused message's line, by topic (odometry, scan, plan), until a usable one."""
        self.watch = ScanWatch(params.scan_timeout)
        self.local = LocalReplan(self.scenario) if params.local_replan else None
        """Local replanning round what blocks the plan (``local_replan``), else None."""
        self._stuck = False
        x, y, yaw = params.laser_pose

    def restart(self) -> None:
        """Re-activation: the command last published was zero, so ramp up from it."""
        self.state = self.ctrl.initial_state()
        self._moved = False

    def refuse(self, topic: str, line: str) -> None:
        """A message of ``topic`` (odometry, scan, plan) refused (``line`` says why): the
        robot holds until a usable one comes."""
        self._refused[topic] = line
        if topic == "plan":
            self._plan, self._incoming = None, None

    @property
    def frame(self) -> str:
        """The odometry's frame, in which everything is (empty before any odometry)."""
        return "" if self._odom is None else self._odom[1]

    # -- what arrived --------------------------------------------------------------------
    def odometry(self, stamp: float, frame: str, pose: np.ndarray) -> None:
        """An axle pose (3,) [m, m, rad]; refused if not finite (the last one is kept)."""
        # the stamp only needs to be finite: a wall clock's is far beyond FAR
        bad = refusal(pose, "odometry") or (
            None if np.isfinite(stamp) else f"odometry refused: stamp {stamp!r}")
        if bad:
            return self.refuse("odometry", bad)
        self._refused.pop("odometry", None)
        self._odom = (stamp, frame, np.asarray(pose, dtype=float))
        self.poses.add(stamp, pose)

    def scan(self, stamp: float, spec: laser.LaserSpec, ranges: np.ndarray) -> None:
        """A scan in the sensor's beam order (``convert.scan_ranges``: finite a return,
        +inf free, NaN invalid); returns inside the robot's footprint become invalid."""
        x, y, yaw = self.params.laser_pose
        angles = spec.beam_angles() + yaw
        inside = laser.inside_circle((x, y), angles, ranges, (0.0, 0.0),
                                     self.params.robot.radius)
        ranges = np.where(inside, np.nan, ranges)
        self._refused.pop("scan", None)
        self._scan = (stamp, spec, ranges)
        self.watch.add(stamp, ranges, spec.range_max)

    def people(self, stamp: float, frame: str, people: np.ndarray, ids: np.ndarray) -> None:
        self._people = (stamp, frame, people, ids)

    def plan(self, frame: str, waypoints: np.ndarray) -> None:
        """A new plan (M, 2) [m], taken at the next tick (``following.take``: from where
        the robot is then, or from its start in ``track`` mode); none if empty; refused if
        a number is not finite (the robot holds)."""
        bad = refusal(np.asarray(waypoints, dtype=float).reshape(-1, 2), "plan")
        if bad:
            return self.refuse("plan", bad)
        self._refused.pop("plan", None)
        if len(waypoints) == 0:
            self._plan, self._incoming = None, None
            return
        self._incoming = (frame, np.asarray(waypoints, dtype=float).reshape(-1, 2))

    # -- the step -----------------------------------------------------------------------
    def _stale(self, now: float) -> tuple[Reason, str]:
        """Why the node cannot follow the plan now: (reason, text), (NONE, "") if it can."""
        prm = self.params
        odom_stamp, odom_frame, _ = self._odom
        if "odometry" in self._refused:
            return Reason.ODOMETRY_REFUSED, self._refused["odometry"]
        if now - odom_stamp > prm.odom_timeout:
            return Reason.ODOMETRY_STALE, (f"odometry is {now - odom_stamp:.2f} s old "
                                           f"(odom_timeout {prm.odom_timeout:g} s)")
        if "scan" in self._refused:
            return Reason.SCAN_REFUSED, self._refused["scan"]
        if self._scan is None:
            return Reason.NO_SCAN, "no scan yet"
        if now - self._scan[0] > prm.scan_timeout:
            return Reason.SCAN_STALE, (f"the scan is {now - self._scan[0]:.2f} s old "
                                       f"(scan_timeout {prm.scan_timeout:g} s)")
        blind = self.watch.blind(self._scan[0])
        if blind is not None:
            c = self.watch.counted
            return blind, (f"{blind.value} ({c.invalid} invalid, {c.free} free of "
                           f"{c.invalid + c.free} beams)")
        if prm.people_topic:
            if self._people is None:
                return Reason.NO_PEOPLE, "no people message yet"
            if now - self._people[0] > prm.scan_timeout:
                return Reason.PEOPLE_STALE, (f"the people message is "
                                             f"{now - self._people[0]:.2f} s old "
                                             f"(scan_timeout {prm.scan_timeout:g} s)")
            if self._people[1] != odom_frame:
                return Reason.PEOPLE_FRAME, (f"people in frame {self._people[1]!r}, "
                                             f"odometry in {odom_frame!r} (no tf here)")
        if "plan" in self._refused:
            return Reason.PLAN_REFUSED, self._refused["plan"]
        if self._plan is None:
            return Reason.NO_PLAN, "no plan"
        if self._plan.frame != odom_frame:
            return Reason.PLAN_FRAME, (f"the plan is in frame {self._plan.frame!r}, "
                                       f"odometry in {odom_frame!r} (no tf here)")
        if self._plan.done:
            return Reason.PLAN_END, "the plan's end is reached"
        return Reason.NONE, ""

    def _perceive(self, p: np.ndarray) -> float:
        """Perceive the newest scan if it is new; returns the time it took [ms]."""
        stamp, spec, ranges = self._scan
        if stamp == self._used_scan:
            return 0.0
        start = time.perf_counter()
        x, y, yaw = self.params.laser_pose
        pose = self.poses.at(stamp)
        c, s = math.cos(pose[2]), math.sin(pose[2])
        placed = laser.placed(spec, [pose[0] + c * x - s * y, pose[1] + s * x + c * y,
                                     pose[2] + yaw], ranges)
        params = replace(self.perception, laser=spec)
        dt = stamp - self._used_scan if self._used_scan is not None else self.ctrl.settings.tau
        people, ids = (self._people[2], self._people[3]) if self.params.people_topic else (
            None, None)
        out, self.tracker = pipeline.perceive_scan(params, self.tracker, placed, p,
                                                   max(dt, 1e-6), people,
                                                   centre=pose[:2])
        if ids is None:
            ids = np.arange(len(out.obstacles))
        self._sensed = (out.obstacles, ids, out.segments, stamp)
        self._used_scan = stamp
        return 1e3 * (time.perf_counter() - start)

    def _reasoned(self, kind: Reason, reason: str) -> str | None:
        """The line to log when the reason to brake changes (begins, clears, or becomes
        another), else None: a reason is told once, not every step."""
        before, self._kind = self._kind, kind
        if kind == before:
            return None
        if kind is Reason.NONE:
            return f"resuming: {_BACK[before]}"
        return f"braking: {reason}"

    def _ages(self, now: float) -> tuple[float | None, float | None, float | None]:
        return tuple(None if m is None else now - m[0]
                     for m in (self._odom, self._scan, self._people))

    def tick(self, now: float) -> Tick:
        """The step at time ``now`` [s] (the node's clock)."""
        empty = np.zeros((0, 5))
        if self._odom is None:
            kind, text = ((Reason.ODOMETRY_REFUSED, self._refused["odometry"])
                          if "odometry" in self._refused else
                          (Reason.NO_ODOMETRY, "no odometry yet"))
            return Tick(0.0, 0.0, None, kind, None, None, None, empty, None, 0.0, 0.0, None,
                        self._reasoned(kind, text), False, detail=text,
                        ages=self._ages(now), scan_count=self.watch.counted)
        pose = self._odom[2]
        p = point_position(pose, self.ctrl.settings.epsilon)
        if self._incoming is not None:
            frame, waypoints = self._incoming
            if self.local is not None and (self._plan is None or self._plan.frame != frame):
                self.local.detour = None  # nothing followed, or in another frame
            if self.local is None or self.local.admits(waypoints, p, self._sensed[2]):
                self._plan = take(self.scenario, self._plan, frame, waypoints, p,
                                  self.anchor_generator)
            self._incoming = None
        kind, reason = self._stale(now)
        plan, tau = self._plan, self.ctrl.settings.tau
        perception_ms, window, record, stuck = 0.0, None, None, False
        if kind is Reason.NONE:
            perception_ms = self._perceive(p)
            if self.local is not None:  # a detour round what blocks it, when one is due
                self.local.step(now, plan, pose, p, self._sensed[0], self._sensed[2],
                                self._stuck)
            window = plan.follow(tau, pose, p)
            if plan.done:
                kind, reason = Reason.PLAN_END, "the plan's end is reached"
            else:
                stuck = self._stuck = plan.stalled(tau, p)
        obstacles, ids, walls, scan_stamp = self._sensed
        obstacles = obstacles.copy()
        if scan_stamp is not None and len(obstacles):  # constant velocity to the tick
            obstacles[:, :2] += obstacles[:, 2:4] * max(now - scan_stamp, 0.0)
        start = time.perf_counter()
        if kind is not Reason.NONE:
            outcome = Outcome.BLIND if kind.blind else Outcome.HOLD
            out, self.state = self.ctrl.brake(self.state, pose, p, outcome)
        else:
            if plan.anchor is not None:
                window, plan.anchor, record = plan.anchor.step(p, obstacles, ids, walls)
            out, self.state = self.ctrl.step(self.state, pose, p, window, obstacles, walls)
            plan.steps += 1
        step_ms = 1e3 * (time.perf_counter() - start)
        return self._ticked(out, kind, reason, window, record, obstacles, p, step_ms,
                            perception_ms, scan_stamp, stuck, now)

    def _ticked(self, out: StepOutput, kind: Reason, reason: str, window, record, obstacles,
                p, step_ms: float, perception_ms: float, scan_stamp, stuck: bool,
                now: float) -> Tick:
        st = self.ctrl.settings
        v, omega = wheels_to_unicycle(out.wheels[0], out.wheels[1], st.wheel_radius,
                                      st.wheel_distance)
        # Publish while following a plan, and until a zero has followed the last motion.
        moving = bool(np.any(out.u != 0.0))
        plan = self._plan
        publish = (plan is not None and not plan.done) or moving or self._moved
        self._moved = moving
        return Tick(float(v), float(omega), out.outcome, kind, out, window, record,
                    obstacles, p, step_ms, perception_ms, scan_stamp,
                    self._reasoned(kind, reason), publish, stuck, reason,
                    self._ages(now), self.watch.counted)

    def failed(self, now: float, error: BaseException) -> Tick:
        """The tick after the step raised ``error``: brake within the acceleration limit
        from the last command (at rest if there is no odometry yet)."""
        text = f"internal error in the step ({type(error).__name__}: {error})"
        if self._odom is None:
            raise error
        pose = self._odom[2]
        p = point_position(pose, self.ctrl.settings.epsilon)
        out, self.state = self.ctrl.brake(self.state, pose, p, Outcome.HOLD)
        return self._ticked(out, Reason.ERROR, text, None, None, np.zeros((0, 5)), p, 0.0,
                            0.0, None, False, now)
