"""The controller in the closed loop on the edges where it used to freeze, brake into a
person, walk into one, or reverse all the way. Each test's docstring gives the failing
baseline it was written against (docs/algorithm.md, "Recovery, reversing, turning")."""

from __future__ import annotations

import copy
from functools import cache

import numpy as np
import pytest
import yaml
from support import SCENARIOS

from mpc_casadi.report.summary import summarize
from mpc_casadi.sim.adapters import build_controller
from mpc_casadi.sim.config import ScenarioError, scenario_from_dict
from mpc_casadi.sim.loop import run


@cache
def _shipped(name: str) -> dict:
    return yaml.safe_load((SCENARIOS / f"{name}.yaml").read_text())


def shipped(name: str) -> dict:
    return copy.deepcopy(_shipped(name))


def summary(doc: dict) -> dict:
    result = run(scenario_from_dict(doc, doc.get("name", "case")))
    assert result.error is None
    return summarize(result)


def straight(obstacles, anchor: bool, constraints: str, length: float = 12.0,
             duration: float = 60.0) -> dict:
    return {"name": "straight", "duration": duration, "robot": {"start": [0.0, 0.0, 0.0]},
            "avoidance": {"anchor_points": anchor, "position_constraints": constraints},
            "reference": {"waypoints": [[0.0, 0.0], [length, 0.0]], "speed": 0.36},
            "obstacles": obstacles}


@pytest.mark.slow
@pytest.mark.parametrize("where", ["obstacle", "wall", "behind"])
def test_starting_inside_a_margin_the_robot_gets_out_and_reaches_the_goal(where):
    """Baseline: P inside a contact line made every QP infeasible; the robot braked
    forever (400 failures in 400 steps, path 0 m; 300 in 300 by the wall; 400 collision
    steps with an obstacle just behind the start)."""
    if where == "wall":
        doc = shipped("thesis_5_3_wall")
        doc["robot"]["start"] = [0.0, -0.95, 0.0]
    else:
        doc = shipped("thesis_5_5_crossing")
        doc["obstacles"].append({"position": [0.6, 0.6] if where == "obstacle"
                                 else [-0.45, -0.45], "velocity": [0.0, 0.0]})
    s = summary(doc)
    # behind: one fallback step. The world's acceleration box lets the robot speed up by
    # up to sqrt(2) a_max tau along a diagonal heading, and the jerk rows, along and across
    # it, take two steps to end that; one QP on the way out has no answer.
    assert s["goal_reached"] and s["brakes"] == 0
    assert s["fallbacks"] <= (1 if where == "behind" else 0)
    assert s["recoveries"] >= 1 and s["recoveries"] + s["fallbacks"] == s["solver_failures"]
    if where == "behind":  # it starts overlapping the obstacle and drives straight out
        assert s["collisions"] <= 3
    else:
        assert s["collisions"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("constraints", ["plain", "social"])
def test_a_head_on_pedestrian_is_passed_with_position_constraints(constraints):
    """Baseline: a pedestrian at 1 m/s head-on on the reference made the MPC infeasible
    as it closed in; braking left the robot in its path (7 collision steps, 22-23
    failures, clearance -0.62 m)."""
    s = summary(straight([{"position": [12.0, 0.0], "velocity": [-1.0, 0.0]}], False,
                         constraints, length=15.0))
    assert s["collisions"] == 0 and s["goal_reached"] and s["brakes"] == 0
    assert s["min_clearance"] > 0.05


@pytest.mark.slow
@pytest.mark.parametrize("velocity", [(0.0, 0.0), (0.0, 0.04), (0.0, 0.06)])
def test_anchor_points_alone_pass_people_standing_or_slow_on_the_path(velocity):
    """Baseline (position constraints off): a person standing on the path, or crossing
    it at 0.04 m/s (below the old 0.05 m/s threshold), was walked into (19 and 11
    collision steps); at 0.06 m/s the robot waited for them instead."""
    s = summary(straight([{"position": [5.0, 0.0], "velocity": list(velocity)}], True,
                         "none"))
    assert s["collisions"] == 0 and s["goal_reached"]
    assert s["min_clearance"] > 0.3
    assert s["time_to_goal"] < 33.4 + 20.0  # a detour, not a wait (33.4 s: free path)


@pytest.mark.slow
@pytest.mark.parametrize("constraints", ["none", "plain"])
def test_a_slower_person_walking_ahead_is_overtaken(constraints):
    """Baseline: a person walking ahead along the reference at 0.15 m/s was trailed for
    the whole run (goal not reached in 80 s)."""
    doc = straight([{"position": [2.5, 0.0], "velocity": [0.15, 0.0]}], True, constraints,
                   length=20.0, duration=80.0)
    s = summary(doc)
    assert s["goal_reached"] and s["collisions"] == 0


@pytest.mark.slow
def test_a_person_standing_on_the_path_is_passed_however_exactly_they_stand_on_it():
    """Before: with position constraints alone the robot stopped in front of someone
    standing exactly on the line for good (left and right tied, a local minimum of the
    tangent half-planes), and passed them at 33.4 s when they stood 5 cm to either side.
    Now the tie goes right (``PASS_TILT``) and all three pass alike. With anchor points it
    goes round as well, wider and slower (about 50 s)."""
    times = []
    for y in (0.0, 0.05, -0.05):
        alone = summary(straight([{"position": [5.0, y]}], False, "plain"))
        both = summary(straight([{"position": [5.0, y]}], True, "plain"))
        assert alone["goal_reached"] and both["goal_reached"]
        assert alone["collisions"] == both["collisions"] == 0
        times.append(alone["time_to_goal"])
    assert max(times) - min(times) <= 0.5


@pytest.mark.slow
@pytest.mark.parametrize("case", ["goal exactly behind", "goal behind", "track behind",
                                  "doubles back"])
def test_the_robot_turns_round_instead_of_reversing(case):
    """Baseline: with the goal behind the robot it reversed all the way (4.1 m); a
    reference that doubles back was driven backwards (7.3 m)."""
    if case.startswith("goal"):
        goal = [-4.0, 0.0] if case == "goal exactly behind" else [-4.0, 0.1]
        doc = {"name": "behind", "duration": 40.0, "robot": {"start": [0.0, 0.0, 0.0]},
               "reference": {"mode": "goals", "waypoints": [goal]}}
    else:
        points = [[0, 0], [-8, 0]] if case == "track behind" else [[0, 0], [4, 0], [-4, 0]]
        doc = {"name": "behind", "duration": 60.0, "robot": {"start": [0.0, 0.0, 0.0]},
               "reference": {"waypoints": points, "speed": 0.36}}
    s = summary(doc)
    assert s["goal_reached"] and s["turn_steps"] > 0
    assert s["reverse_distance"] < 0.2


@pytest.mark.parametrize("limit", [0.05, 0.3])
def test_reverse_speed_is_a_robot_setting_that_bounds_the_command(limit):
    doc = {"name": "behind", "duration": 6.0,
           "robot": {"start": [0.0, 0.0, 0.0], "reverse_speed": limit},
           "controller": {"horizon": 10, "step": "python"},  # its turn is switched off below
           "reference": {"mode": "goals", "waypoints": [[-3.0, 0.0]]}}
    sc = scenario_from_dict(doc, "r.yaml")
    ctrl = build_controller(sc)
    ctrl.turn = None  # no turning on the spot: the MPC reverses, as fast as allowed
    result = run(sc, ctrl)
    theta = result.log["pose"][:, 2]
    forward = np.cos(theta) * result.log["u"][:, 0] + np.sin(theta) * result.log["u"][:, 1]
    assert forward.min() >= -limit - 1e-9
    assert forward.min() <= -0.9 * limit  # and it does reverse, up to the limit


@pytest.mark.slow
@pytest.mark.parametrize("stop", [5.0, 8.0, 11.0])
def test_anchor_points_alone_pass_a_person_who_stops_on_the_path(stop):
    """A pedestrian crossing at 0.5 m/s stops on the reference at t = ``stop``: the
    generator used to drop anyone slower than 0.05 m/s, so once they stopped the robot
    walked into them."""
    doc = straight([{"position": [5.0, -0.5 * stop], "velocity": [0.0, 0.5],
                     "stop_at": stop}], True, "none")
    s = summary(doc)
    assert s["collisions"] == 0 and s["goal_reached"] and s["min_clearance"] > 0.3


def test_anchor_points_in_goals_mode_are_refused_at_load():
    doc = {"name": "g", "reference": {"mode": "goals", "waypoints": [[1.0, 0.0]]},
           "avoidance": {"anchor_points": True}}
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(doc, "g.yaml")
    assert str(err.value) == (
        "g.yaml: avoidance.anchor_points: the anchor-point generator bends a timed "
        "reference; expected reference.mode: track, or anchor_points: false with goals")


def crossing_crowd(seed: int, scenes: int = 12) -> list[dict]:
    """Scenes of five pedestrians crossing a straight reference at 0.7-1.5 m/s, each
    reaching the path within 2 s of the robot."""
    rng = np.random.default_rng(seed)
    docs = []
    for _ in range(scenes):
        obstacles = []
        for _ in range(5):
            x, side, speed = rng.uniform(2, 10), rng.choice([-1, 1]), rng.uniform(0.7, 1.5)
            when = x / 0.36 + rng.uniform(-2, 2)
            obstacles.append({"position": [x, -side * speed * when],
                              "velocity": [0.0, side * speed]})
        docs.append(straight(obstacles, False, "plain"))
    return docs


@pytest.mark.slow
def test_fast_crossing_pedestrians_are_escaped_not_braked_into():
    """Baseline (seed 0 and 2, 12 scenes each): as a fast pedestrian closed in from the
    side the MPC had no answer, and braking left the robot in their path: 3 scenes with
    contact (14 collision steps, clearance down to -0.65 m) and 59 brakes. With the
    recovery problem, checked against the least bad motion, those 24 scenes had no
    contact and no brake, but over seeds 0-5 (72 scenes) 3 had one, people walking into
    a robot that moved away or stood (1 brake). Now, with the jerk rows along and across
    the heading, 2 of the 72 (1 brake): a contact in at most 3 % of the scenes, none at
    the robot's fault, every goal reached."""
    scenes = contacts = brakes = 0
    for seed in range(6):
        for doc in crossing_crowd(seed):
            s = summary(doc)
            assert s["goal_reached"] and s["contacts_at_fault"] == 0
            scenes, contacts, brakes = scenes + 1, contacts + (s["collisions"] > 0), \
                brakes + s["brakes"]
    assert contacts <= 0.03 * scenes and brakes <= 1
