"""Closed-loop simulation: plant, pedestrians, sensor, map, controller; every step recorded.

A run is a function of its scenario (and the scenario's seed): :func:`run` builds the
controller and the :class:`~.world.World`, then steps

1. the pedestrians move (each by its model, ``sim/pedestrians/``); the sensor sees those
   within range;
2. the reference window is taken (timed path, the current goal, or by progress along the
   path, replanned round standing people with ``reference.replan``: ``replanning.Guide``);
3. the controller computes a command, after the anchor-point generator if any (timed:
   this is the loop time; the log's records of it are written after);
4. the plant saturates the wheel speeds and integrates the unicycle with RK4.

If anything raises mid-run, the steps so far are kept and the error is returned with
them, so the log is never lost.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..base.model import point_position
from ..control.controller import Controller, ControllerState, Outcome, StepOutput
from ..perception.tracking import TrackerState
from . import adapters, sensing
from .config import Scenario
from .faults import Fault, Faults, FaultyBackend
from .reference import TimedPath
from .replanning import Guide
from .world import World


@dataclass
class RunLog:
    """Per-step record of a run; arrays have the step count as first axis."""

    t: list = field(default_factory=list)
    pose: list = field(default_factory=list)
    p: list = field(default_factory=list)
    ref: list = field(default_factory=list)
    ref_window: list = field(default_factory=list)
    u: list = field(default_factory=list)
    wheels_cmd: list = field(default_factory=list)
    wheels: list = field(default_factory=list)
    obstacles: list = field(default_factory=list)
    visible: list = field(default_factory=list)
    tracked: list = field(default_factory=list)
    """Which pedestrians the controller was given (after faults), one column each: the
    ground truth it saw, or the true pedestrian nearest each laser track."""
    plane_h: list = field(default_factory=list)
    plane_l: list = field(default_factory=list)
    plane_dl: list = field(default_factory=list)
    plane_source: list = field(default_factory=list)
    slack: list = field(default_factory=list)
    predicted: list = field(default_factory=list)
    solver_success: list = field(default_factory=list)
    outcome: list = field(default_factory=list)
    turning: list = field(default_factory=list)
    limit_conflict: list = field(default_factory=list)
    faults: list = field(default_factory=list)
    """Which of the run's faults (:mod:`.faults`) were active, one column each."""
    relaxed: list = field(default_factory=list)
    loop_time: list = field(default_factory=list)
    goal_index: list = field(default_factory=list)
    stuck: list = field(default_factory=list)
    """Whether progress along the reference had stalled (sim/stall.py)."""
    anchor: dict[str, list] = field(default_factory=dict)
    """Anchor-point generator records (``avoidance.anchor_points``), as ``anchor_<key>``."""

    def append(self, *, t: float, pose, p, ref, window, out: StepOutput, wheels, true_obs,
               visible, tracked, loop_time: float, goal_index: int,
               faults: np.ndarray, stuck: bool = False) -> None:
        """Record one step: ``out`` is the controller's, ``wheels`` the saturated speeds the
        plant got, ``ref`` the original reference's point and ``window`` what the MPC
        tracked."""
        self.t.append(t)
        self.pose.append(pose.copy())
        self.p.append(p)
        self.ref.append(ref)
        self.ref_window.append(window)
        self.u.append(out.u)
        self.wheels_cmd.append(out.wheels)
        self.wheels.append(wheels)
        self.obstacles.append(true_obs)
        self.visible.append(visible)
        self.tracked.append(tracked)
        self.plane_h.append(out.planes.h)
        self.plane_l.append(out.planes.l)
        self.plane_dl.append(out.planes.dl)
        self.plane_source.append(out.planes.source)
        solved = out.outcome in (Outcome.SOLVED, Outcome.RECOVERY)  # an MPC answer
        self.slack.append(out.result.slack if solved else np.zeros_like(out.result.slack))
        self.predicted.append(out.result.xi if solved else out.predicted)
        self.solver_success.append(out.result.success)
        self.outcome.append(int(out.outcome))
        self.turning.append(out.turning)
        self.limit_conflict.append(out.limit_conflict)
        self.faults.append(faults)
        self.relaxed.append(out.planes.relaxed)
        self.loop_time.append(loop_time)
        self.goal_index.append(goal_index)
        self.stuck.append(stuck)

    def arrays(self) -> dict[str, np.ndarray]:
        out = {k: np.asarray(v) for k, v in self.__dict__.items() if k != "anchor"}
        out.update({f"anchor_{k}": np.asarray(v) for k, v in self.anchor.items()})
        return out


@dataclass
class RunResult:
    """What a run produced: the scenario, the log arrays, and how it ended."""

    scenario: Scenario
    log: dict[str, np.ndarray]
    goal_reached: bool
    time_to_goal: float | None
    error: str | None = None
    notes: list[str] = field(default_factory=list)
    perception: dict = field(default_factory=dict)
    """``sensor.mode: laser``: perception passes kept for plots (sim/sensing.py)."""
    faults: tuple[Fault, ...] = ()
    """The faults injected; the log's ``faults`` columns follow this order."""
    replans: list[dict] = field(default_factory=list)
    """``reference.replan``: each attempt at a plan: when [s], why (``blocked``,
    ``stuck``), the plan's corners (None: no plan) and the planner's time [ms]."""

    @property
    def steps(self) -> int:
        return len(self.log["t"])

    def original_reference(self) -> TimedPath:
        r = self.scenario.reference
        return TimedPath.from_points(r.waypoints, r.speed)


def run(scenario: Scenario, controller: Controller | None = None,
        progress: Callable[[int, int], None] | None = None,
        faults: Sequence[Fault] | None = None,
        anchor_generator: adapters.AnchorGenerator | None = None) -> RunResult:
    """Simulate the closed loop for ``scenario.duration`` seconds or until the goal;
    ``faults`` (default: the scenario's) are injected as :mod:`.faults` says;
    ``anchor_generator``: Algorithm 2's implementation (default: the scenario's)."""
    ctrl = controller if controller is not None else adapters.build_controller(scenario)
    injected = Faults(adapters.faults(scenario) if faults is None else faults)
    if injected:  # the solver faults act through the backend; the caller's is not changed
        ctrl = copy.copy(ctrl)
        ctrl.backend = FaultyBackend(ctrl.backend, injected)
    rob, c = scenario.robot, scenario.controller
    tau = c.tau
    world = World(scenario)
    guide = Guide(scenario, world.pose, world.p)
    path, goal_mode = guide.path, guide.goals_mode
    steps = int(round(scenario.duration / tau))
    log = RunLog()
    state: ControllerState = ctrl.initial_state()
    goal_index, time_to_goal, error = 0, None, None
    anchor = (adapters.anchor_loop(scenario, path, steps, anchor_generator)
              if path is not None and not goal_mode else None)
    perception = adapters.perception_params(scenario)  # None: ground truth
    tracker = TrackerState.empty()  # run state of the laser's tracker
    snapshots: dict = {}
    segments = world.segments
    stuck = False

    try:
        for k in range(steps):
            t = k * tau
            pose, true_obs, p = world.pose, world.obstacles, world.p
            visible = world.visible()
            if perception is not None:  # laser: tracked objects and perceived lines
                sensed, tracker = sensing.sense(perception, tracker, world.scan(perception.laser),
                                                p, tau)
                seen, walls = sensed.obstacles, sensed.segments
                seen_index = sensing.label_tracks(seen, true_obs)  # for the log only
                snapshots = sensing.keep_snapshots(snapshots, t, sensed, pose, true_obs,
                                                   segments, rob.radius)
            else:
                (seen, seen_index), walls = world.ground_truth(visible), segments
            # What the controller is given: faults act here (the plant is not touched).
            injected.now = t
            seen, seen_index, walls, blind = injected.sense(t, pose, seen, seen_index, walls)
            measured = injected.localise(t, pose)
            p_measured = p if measured is pose else point_position(measured, rob.epsilon)

            window, goal_index, done, replanned = guide.follow(k, pose, p, seen, segments,
                                                               goal_index, stuck)
            if replanned is not None and anchor is not None:  # T_ref from here on
                anchor = adapters.anchor_loop(scenario, replanned, steps - k, anchor.generate)
            planned = window[0].copy()  # the planner's reference now, before anchor points
            if done:  # this step is still computed and logged: the log ends at the goal
                time_to_goal = t

            start = time.perf_counter()
            if anchor is not None:  # part of the loop: its time counts in loop_time
                window, following, generated, generator_time = anchor.advance(
                    p_measured, seen, segments)
            out, state = ctrl.step(state, measured, p_measured, window, seen, walls, blind)
            loop_time = time.perf_counter() - start

            stuck = guide.stalled(t, p) and not done
            wheels, v, omega = world.wheels(out.wheels)  # saturated at the motors
            tracked = np.zeros(len(true_obs), dtype=bool)
            tracked[seen_index[seen_index >= 0]] = True  # -1: a made-up track
            log.append(t=t, pose=pose, p=p, ref=planned,
                       window=window, out=out, wheels=wheels, true_obs=true_obs,
                       visible=visible, tracked=tracked, loop_time=loop_time,
                       goal_index=goal_index, faults=injected.active(t), stuck=stuck)
            if anchor is not None:  # the log's record, like log.append, is not loop time
                _log_anchor(log, anchor.record(generated, seen_index, generator_time))
                anchor = following
            if done:
                break
            world.advance(v, omega)
            if progress is not None:
                progress(k + 1, steps)
    except Exception as err:  # keep the log: the caller writes it with the error
        error = f"{type(err).__name__}: {err}"
    replans = [{"t": round(a.t, 6), "trigger": a.trigger.value,
                "corners": None if a.path is None else len(a.path),
                "time_ms": round(1e3 * a.seconds, 3)} for a in guide.attempts]
    return RunResult(scenario, log.arrays(), time_to_goal is not None, time_to_goal, error,
                     perception=snapshots, faults=injected.faults, replans=replans)


def _log_anchor(log: RunLog, record: dict[str, np.ndarray]) -> None:
    for key, value in record.items():
        log.anchor.setdefault(key, []).append(value)
