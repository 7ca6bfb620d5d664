"""The one place where a scenario becomes the lower layers' own parameters.

Nothing below the simulation layer sees a :class:`~.config.Scenario`: the controller, the
anchor-point generator and the perception pipeline each take a small dataclass, built
here from the scenario's settings.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..anchor.algorithm import AnchorParams, AnchorResult, modify_trajectory
from ..anchor.loop import AnchorLoop
from ..codegen import BuildError, CompiledMpc, LoadError, find_compiler
from ..codegen.anchor import compiled_anchor_generator
from ..control.backends import MpcBackend, make_backend, stderr_line
from ..control.c_step import CController, c_step_or_python
from ..control.controller import Controller
from ..control.proximity import ProximitySpeed
from ..perception import laser, pipeline, segmentation, tracking
from ..perception.social import PersonalSpace
from ..problem.step_constants import PASS_TILT
from ..problem.structure import MpcSettings, MpcStructure
from ..problem.terminal import terminal_scalar
from .config import JERK_LIMIT, Scenario, step_of, structure_of
from .faults import Fault
from .reference import Follower, TimedPath


def structure(scenario: Scenario) -> MpcStructure:
    """What is baked into the scenario's solver."""
    return structure_of(scenario.controller)


def settings(scenario: Scenario) -> MpcSettings:
    """The MPC's runtime numbers (weights, limits, tau) of a scenario."""
    robot, c = scenario.robot, scenario.controller
    return MpcSettings(
        q=c.Q,
        r=c.R,
        s=terminal_scalar(c.S, c.Q, c.R, c.tau),
        slack_weight=c.slack_weight,
        tau=c.tau,
        epsilon=robot.epsilon,
        wheel_radius=robot.wheel_radius,
        wheel_distance=robot.wheel_distance,
        omega_min=robot.v_min / robot.wheel_radius,
        omega_max=robot.v_max / robot.wheel_radius,
        du_max=robot.a_max * c.tau,
        v_max=robot.v_max,
        v_reverse=robot.reverse_speed,
        feedforward=1.0 if c.feedforward else 0.0,
        ddu_max=(JERK_LIMIT if c.jerk_limit is None else c.jerk_limit) * c.tau**2,
    )


def personal_space(scenario: Scenario) -> PersonalSpace | None:
    """The personal space for ``avoidance.position_constraints: social``, else None."""
    a = scenario.avoidance
    if a.position_constraints != "social":
        return None
    return PersonalSpace(passing_side=a.passing_side)


def proximity_speed(scenario: Scenario) -> ProximitySpeed | None:
    """The proximity speed law a scenario asks for (``avoidance.proximity_speed``), or None."""
    c = scenario.avoidance.proximity_speed
    return ProximitySpeed(c.zone, c.min_speed) if c.enabled else None


def laser_spec(scenario: Scenario, exact: bool = False) -> laser.LaserSpec:
    """The scenario's laser (``sensor``); ``exact``: without noise and dropouts."""
    s = scenario.sensor
    return laser.LaserSpec(range_max=s.range, resolution_deg=s.resolution_deg,
                           noise_std=0.0 if exact else s.noise_std,
                           dropout=0.0 if exact else s.dropout)


def perception_params(scenario: Scenario) -> pipeline.PerceptionParams | None:
    """Perception settings of a scenario; None unless ``sensor.mode: laser``."""
    s = scenario.sensor
    if s.mode != "laser":
        return None
    return pipeline.PerceptionParams(
        laser=laser_spec(scenario),
        segmentation=segmentation.SegmentationParams(noise_std=s.noise_std),
        tracker=tracking.TrackerParams(max_age=s.track_max_age,
                                        moving_hits=s.track_moving_hits),
        n_lines=scenario.controller.max_obstacle_constraints,
        footprint_radius=scenario.robot.radius,
    )


def follower(scenario: Scenario, waypoints=None) -> Follower:
    """What the MPC tracks: the scenario's reference (or ``waypoints`` (M, 2) [m], a
    plan's), timed at ``reference.speed`` or as goals (``reference.mode``)."""
    r = scenario.reference
    path = TimedPath.from_points(r.waypoints if waypoints is None else waypoints, r.speed)
    return Follower(path, r.mode == "goals", r.goal_tolerance, scenario.controller.horizon,
                    scenario.controller.tau)


AnchorGenerator = Callable[..., AnchorResult]
"""Algorithm 2 with the signature of :func:`~mpc_casadi.anchor.modify_trajectory`."""


def anchor_generator(scenario: Scenario, cache_dir: Path | None = None,
                     notify: Callable[[str], None] = stderr_line) -> AnchorGenerator:
    """Algorithm 2 as ``avoidance.anchor_generator`` asks: compiled (built once into
    ``cache_dir``; if it cannot be, one line why and the Python one) or in Python."""
    if scenario.avoidance.anchor_generator == "python":
        return modify_trajectory
    try:
        return compiled_anchor_generator(cache_dir, notify)
    except (BuildError, LoadError) as err:
        notify(f"compiled anchor-point generator unavailable: {err}; running the Python one")
        return modify_trajectory


def anchor_loop(scenario: Scenario, path: TimedPath, steps: int,
                generate: AnchorGenerator | None = None) -> AnchorLoop | None:
    """The anchor-point generator of ``avoidance.anchor_points``, else None; it starts on
    the whole reference (Assumption 1: T_ref reaches the final position), then its end.
    ``generate``: Algorithm 2's implementation (default: :func:`anchor_generator`'s)."""
    if not scenario.avoidance.anchor_points:
        return None
    if generate is None:
        generate = anchor_generator(scenario)
    rob, c = scenario.robot, scenario.controller
    params = AnchorParams(tau=c.tau, speed=scenario.reference.speed, robot_radius=rob.radius,
                          safety_distance=scenario.avoidance.safety_distance,
                          point_offset=rob.epsilon)
    count = max(steps, int(np.ceil(path.duration / c.tau))) + c.horizon + 1
    samples = path.at(c.tau * np.arange(count))
    return AnchorLoop(params, c.horizon, np.asarray(samples, float), len(scenario.obstacles),
                      generate)


def _instead(scenario: Scenario) -> str:
    """What runs when the compiled backend falls back, for its one line: with no C
    compiler, the Python anchor-point generator too (``control.backends.OncePerCause``
    then drops the generator's own line)."""
    a = scenario.avoidance
    generator = (a.anchor_points and a.anchor_generator == "compiled"
                 and find_compiler() is None)
    if step_of(scenario.controller) == "c":
        return f"the Python step{' and anchor-point generator' if generator else ''} in-process"
    return "in-process, and the Python anchor-point generator" if generator else "in-process"


def build_controller(scenario: Scenario, backend: MpcBackend | None = None,
                     cache_dir: Path | None = None,
                     notify: Callable[[str], None] = stderr_line) -> Controller | CController:
    """The controller a scenario asks for; its backend from ``controller.backend`` unless
    given (the compiled one is cached in ``cache_dir``; ``notify`` gets its one-liners);
    its step in C unless ``controller.step`` says ``python`` (:func:`~.config.step_of`,
    :mod:`mpc_casadi.control.c_step`). When the compiled backend falls back, its one line
    says that the Python step runs."""
    c = scenario.controller
    mpc = structure(scenario)
    if backend is None:
        backend = make_backend(mpc, c.backend, cache_dir, notify, _instead(scenario))
    python = Controller(
        structure=mpc, settings=settings(scenario), backend=backend,
        robot_radius=scenario.robot.radius,
        safety_distance=scenario.avoidance.safety_distance, fallback_steps=c.fallback_steps,
        use_position_constraints=scenario.avoidance.position_constraints != "none",
        personal_space=personal_space(scenario),
        margins_yield=scenario.avoidance.margins_yield,
        person_clearance=scenario.avoidance.person_clearance,
        proximity_speed=proximity_speed(scenario),
        predict_obstacles=scenario.avoidance.obstacle_prediction == "constant_velocity",
        pass_tilt=PASS_TILT if scenario.avoidance.passing_side == "left" else -PASS_TILT)
    if step_of(c) != "c":
        return python
    if c.backend == "compiled" and not isinstance(backend, CompiledMpc):
        return python  # the compiled backend fell back, and its line said so
    return c_step_or_python(python, notify)


def faults(scenario: Scenario) -> list[Fault]:
    """The faults a scenario injects (``faults:``), for :func:`mpc_casadi.sim.loop.run`."""
    return [Fault(f.kind, f.start, f.duration, tuple(f.offset))
            for f in scenario.faults]
