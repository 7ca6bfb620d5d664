"""The machine-readable summary of a run (``summary.json``, README "Command line").

Every number is computed from the run's log, so anyone can recompute it from
``log.npz``; :func:`world_summary` is the part that needs only the world's side of it
(what the simulator node computes for any controller). Definitions (distances are centre
to centre, at the control steps):

* ``collisions``: steps with distance < r_robot + r_obstacle, summed over obstacles.
* ``min_clearance``: min over steps and obstacles of distance - r_robot - r_obstacle.
* ``min_wall_clearance``: min over steps and map segments of the centre's distance to the
  segment, minus r_robot.
* ``max_wheel_speed_ratio``: max |commanded wheel speed| / its bound.
* ``max_acceleration``: max over steps of max_i |u_i(k) - u_i(k-1)| / tau, u the commanded
  velocity of P (the quantity the acceleration constraints bound), u(-1) = 0.
* ``max_jerk``: max over steps of the larger component, along or across the heading
  theta(k), of (u(k) - 2 u(k-1) + u(k-2)) / tau^2 (the quantity ``jerk_limit``,
  ``controller.jerk_limit`` or None when off, bounds), u(-2) = 0;
  ``max_jerk_p``, ``rms_jerk_p``: peak and RMS of the same second difference's Euclidean
  norm, ``max_jerk_axle``, ``rms_jerk_axle``: of the axle's speed (docs/metrics.md).
* ``tracking_rmse``: RMS of |P - xi_ref(t)| against the original timed reference
  (``track`` mode), or of P's distance to the polyline through start and goals (``goals``).
* ``slack_max``: largest slack of an accepted solution.
* ``solver_failures``: steps whose MPC answer was not accepted; of those, ``recoveries``:
  steps that used the recovery problem's answer (docs/algorithm.md, "Recovery");
  ``fallbacks``: steps that used the previous plan; ``brakes``: steps that braked.
* ``turn_steps``: steps that turned on the spot towards a reference behind the robot.
* ``blind_steps``: steps that braked because the sensor reported nothing;
  ``limit_conflicts``: steps whose command kept the wheel limits but not the acceleration
  limit (no command met both); ``faults``: each injected fault with the steps it was
  active (sim/faults.py).
* ``reverse_distance``: distance the axle centre travelled backwards [m].
* ``intimate_share``, ``personal_share``: share of steps with the nearest person's
  surface gap under 0.45 m (Hall's intimate zone) and 1.2 m (personal), None with nobody
  in the scenario; ``time_intimate``: the time within 0.45 m of anyone [s]
  (docs/metrics.md).
* ``stuck``: progress along the reference stalled at some step (``controller.stall``,
  sim/stall.py), ``first_stuck`` when [s] and ``time_stuck`` for how long in all [s].
* ``replans``: with ``reference.replan``, each attempt at a plan (``t`` [s], ``trigger``
  ``blocked`` or ``stuck``, ``corners``, None without a plan, ``time_ms``;
  docs/planning.md).
* ``contacts``: contacts (a run of steps in which the robot overlaps one person), each in
  ``contact_events`` with what the robot was doing at its first step (``motion``:
  ``towards``, ``away``, ``sideways``, ``stopped``), how long the person had been tracked
  and whether it was ``at_fault`` (moving towards a person tracked for 1 s or more);
  ``contacts_at_fault`` and ``contacts_<motion>`` count them (docs/metrics.md,
  "Contacts").
"""

from __future__ import annotations

import math

import numpy as np

from ..base.geometry import point_segment_distance
from ..control.controller import Outcome
from ..perception.social import INTIMATE_ZONE, PERSONAL_ZONE
from ..sim.loop import RunResult
from ..sim.reference import TimedPath
from ..sim.world import segments_array
from .metrics import contact_counts, contacts, jerk_metrics


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def obstacle_count(result: RunResult) -> int:
    """Pedestrians of the run: the logged crowd's (a recording's people included)."""
    obs = result.log.get("obstacles")
    if result.steps and obs is not None and np.ndim(obs) == 3:
        return int(np.shape(obs)[1])
    return len(result.scenario.obstacles)


def obstacle_radii(result: RunResult) -> np.ndarray:
    """(n,) each pedestrian's radius [m], from the log (NaN: never there)."""
    n = obstacle_count(result)
    if not result.steps or n == 0:
        return np.array([o.radius for o in result.scenario.obstacles][:n], dtype=float)
    r = result.log["obstacles"][:, :, 4]
    seen = ~np.isnan(r)
    return np.where(seen.any(axis=0), np.nanmax(np.where(seen, r, -np.inf), axis=0), np.nan)


def obstacle_distances(result: RunResult) -> np.ndarray:
    """Centre distances robot-obstacle (steps, n_obstacles); NaN while one is absent
    (a recording's person not recorded then)."""
    log, n = result.log, obstacle_count(result)
    if result.steps == 0 or n == 0:
        return np.zeros((result.steps, n))
    return np.linalg.norm(log["pose"][:, None, :2] - log["obstacles"][:, :, :2], axis=2)


def tracking_errors(result: RunResult) -> np.ndarray:
    """Per-step tracking error of P against the original reference [m]."""
    sc, log = result.scenario, result.log
    if result.steps == 0:
        return np.zeros(0)
    if sc.reference.mode == "goals":
        start = np.asarray(sc.robot.start[:2])
        poly = TimedPath.from_points(np.vstack([start, sc.reference.waypoints]), 1.0)
        return poly.distance_to_path(log["p"])
    path = TimedPath.from_points(sc.reference.waypoints, sc.reference.speed)
    return np.linalg.norm(log["p"] - path.at(log["t"]), axis=1)


def reverse_distance(pose: np.ndarray) -> float:
    """Distance the axle centre travelled backwards over an axle-pose log (steps, 3) [m]."""
    step = np.diff(pose[:, :2], axis=0)
    along = step[:, 0] * np.cos(pose[:-1, 2]) + step[:, 1] * np.sin(pose[:-1, 2])
    return float(-along[along < 0].sum())


def world_summary(result: RunResult) -> dict:
    """The part of the summary that needs only the world's side of the log (``t``,
    ``pose``, ``p``, ``obstacles``): what a simulator sees of any controller."""
    sc, log = result.scenario, result.log
    steps = result.steps
    radii = obstacle_radii(result)
    dist = obstacle_distances(result)
    contact = sc.robot.radius + radii
    clearance = dist - contact if steps else np.zeros((0, len(radii)))
    there = ~np.isnan(clearance)
    closest = np.where(there, clearance, np.inf).min(axis=1, initial=np.inf)

    segs = segments_array(sc)
    if steps and len(segs):
        wall = min(float(point_segment_distance(log["pose"][:, :2], a, b).min()) for a, b in segs)
        min_wall = wall - sc.robot.radius
    else:
        min_wall = math.inf
    err = tracking_errors(result)
    return {
        "scenario": sc.name,
        "steps": int(steps),
        "duration": float(steps * sc.controller.tau),
        "goal_reached": bool(result.goal_reached),
        "time_to_goal": result.time_to_goal,
        "collisions": int(np.sum(clearance < 0)),
        "min_distance": [_finite_or_none(d) for d in (
            np.where(there, dist, np.inf).min(axis=0) if steps else
            np.full(len(radii), np.inf))],
        "min_clearance": (_finite_or_none(np.where(there, clearance, np.inf).min())
                          if clearance.size else None),
        "min_wall_clearance": _finite_or_none(min_wall),
        "intimate_share": float(np.mean(closest < INTIMATE_ZONE)) if radii.size and steps
        else None,
        "personal_share": float(np.mean(closest < PERSONAL_ZONE)) if radii.size and steps
        else None,
        "time_intimate": float(np.sum(closest < INTIMATE_ZONE) * sc.controller.tau),
        "tracking_rmse": float(np.sqrt(np.mean(err**2))) if len(err) else None,
        "final_tracking_error": float(err[-1]) if len(err) else None,
        "path_length": float(np.sum(np.linalg.norm(np.diff(log["pose"][:, :2], axis=0), axis=1)))
        if steps > 1 else 0.0,
        "reverse_distance": reverse_distance(log["pose"]) if steps > 1 else 0.0,
    }


def summarize(result: RunResult) -> dict:
    """The summary dictionary of a run."""
    sc, log = result.scenario, result.log
    steps = result.steps
    bound = max(sc.robot.v_max, -sc.robot.v_min) / sc.robot.wheel_radius
    u = log["u"] if steps else np.zeros((0, 2))
    du = np.abs(np.diff(np.vstack([np.zeros((1, 2)), u]), axis=0)) if steps else np.zeros((0, 2))
    outcome = log["outcome"] if steps else np.zeros(0, dtype=int)
    loop_ms = log["loop_time"] * 1e3 if steps else np.zeros(0)

    def stat(f, x):
        return float(f(x)) if len(x) else None

    events = contacts(result) if steps else []
    stuck = np.asarray(log.get("stuck", np.zeros(steps, dtype=bool)), dtype=bool)
    return world_summary(result) | {
        "max_wheel_speed_ratio": stat(np.max, np.abs(log["wheels_cmd"]).ravel() / bound)
        if steps else None,
        "max_acceleration": stat(np.max, du.max(axis=1) / sc.controller.tau) if steps else None,
        "acceleration_limit": sc.robot.a_max,
        **(jerk_metrics(u, log["wheels"], log["pose"][:, 2], sc.controller.tau,
                        sc.robot.wheel_radius) if steps
           else dict.fromkeys(("max_jerk", "max_jerk_p", "rms_jerk_p", "max_jerk_axle",
                               "rms_jerk_axle"))),
        "jerk_limit": sc.controller.jerk_limit if sc.controller.acceleration_constraints
        else None,
        "slack_max": stat(np.max, log["slack"].ravel()) if steps and log["slack"].size else 0.0,
        "solver_failures": int(np.sum(outcome != Outcome.SOLVED)),
        "fallbacks": int(np.sum(outcome == Outcome.FALLBACK)),
        "brakes": int(np.sum(outcome == Outcome.BRAKE)),
        "recoveries": int(np.sum(outcome == Outcome.RECOVERY)),
        "turn_steps": int(np.sum(log["turning"])) if steps else 0,
        "blind_steps": int(np.sum(outcome == Outcome.BLIND)),
        "limit_conflicts": int(np.sum(log["limit_conflict"])) if steps else 0,
        "faults": [{"kind": f.kind, "start": f.start, "duration": f.duration,
                    "steps": int(np.sum(log["faults"][:, i])) if steps else 0}
                   for i, f in enumerate(result.faults)],
        "loop_time_ms": {
            "median": stat(np.median, loop_ms),
            "p99": stat(lambda x: np.percentile(x, 99), loop_ms),
            "max": stat(np.max, loop_ms),
        },
        "stuck": bool(stuck.any()),
        "first_stuck": float(log["t"][np.argmax(stuck)]) if stuck.any() else None,
        "time_stuck": float(stuck.sum() * sc.controller.tau),
        **contact_counts(events),
        "contact_events": events,
        "replans": result.replans,
        "error": result.error,
    }
