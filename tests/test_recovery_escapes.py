"""Escapes that can be driven (control/recovery.py): candidates are motions of the robot's
own frame, each within the wheel, acceleration, jerk and reverse limits, none closing on
anyone near faster than it opens the gap to the nearest; the answer turns with the world;
the C step chooses as the Python one does."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from support import rotation

from mpc_casadi.control import recovery
from mpc_casadi.problem.structure import MpcSettings
from mpc_casadi.report.summary import summarize
from mpc_casadi.sim.config import scenario_from_dict
from mpc_casadi.sim.loop import run

SETTINGS = MpcSettings(v_reverse=0.15)
RADIUS = 0.4


def turned(angle: float, offset, xi0, u_last, theta, obstacles, segments):
    rot = rotation(angle)
    obs = np.column_stack([obstacles[:, :2] @ rot.T + offset, obstacles[:, 2:4] @ rot.T,
                           obstacles[:, 4]])
    walls = (segments.reshape(-1, 2) @ rot.T + offset).reshape(-1, 2, 2)
    return (rot @ xi0 + offset, rot @ u_last, theta + math.radians(angle), obs, walls)


scene = st.fixed_dictionaries({
    "speed": st.floats(0.0, 0.4), "heading": st.floats(-np.pi, np.pi),
    "people": st.lists(st.tuples(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0),
                                 st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),
                       min_size=1, max_size=4),
    "angle": st.sampled_from([10.0, 45.0, 90.0, 180.0, -33.0]),
})


def draw(d):
    h = d["heading"]
    u_last = d["speed"] * np.array([math.cos(h), math.sin(h)])
    xi0 = np.array([math.cos(h), math.sin(h)]) * SETTINGS.epsilon
    theta = np.full(20, h)
    obstacles = np.array([[x, y, vx, vy, 0.3] for x, y, vx, vy in d["people"]])
    return xi0, u_last, theta, obstacles, np.zeros((0, 2, 2))


@given(scene)
# mirror images in a tie along the axes, and a person on the robot itself
@example({"speed": 0.0, "heading": 0.0, "people": [(1.0, 0.0, -1.0, 0.0)], "angle": 10.0})
@example({"speed": 0.25, "heading": 0.0, "people": [(5.8e-152, 0.0, 0.25, 0.0)],
          "angle": 10.0})
@settings(max_examples=40, deadline=None)
def test_the_escape_turns_with_the_world(d):
    """Turn and move the whole scene: the chosen motion is the same one, turned."""
    xi0, u_last, theta, obstacles, segments = draw(d)
    got = recovery.escape_inputs(xi0, u_last, theta, obstacles, segments, SETTINGS, RADIUS,
                                 u_last)
    moved = turned(d["angle"], (3.0, -2.0), xi0, u_last, theta, obstacles, segments)
    again = recovery.escape_inputs(*moved, SETTINGS, RADIUS, moved[1])
    np.testing.assert_allclose(again, got @ rotation(d["angle"]).T, atol=1e-9)


@given(scene)
@settings(max_examples=40, deadline=None)
def test_a_chosen_escape_keeps_every_limit_and_never_closes_in(d):
    xi0, u_last, theta, obstacles, segments = draw(d)
    u = recovery.escape_inputs(xi0, u_last, theta, obstacles, segments, SETTINGS, RADIUS,
                               u_last)
    braking = recovery.stop_inputs(u_last, SETTINGS.du_max, len(theta))
    if np.array_equal(u, braking):
        return
    heads = [h for cand, h in recovery.escape_candidates(u_last, theta[0], SETTINGS, 20)
             if np.array_equal(cand, u)][0]
    assert recovery.speed_rows_hold(u, heads, SETTINGS)
    assert recovery.ramps_hold(u, u_last, u_last, SETTINGS)
    path = recovery.path_of(xi0, u, SETTINGS.tau)
    assert not recovery.closes_in(path, heads, u, obstacles, SETTINGS, RADIUS)
    b = recovery.clearance(recovery.path_of(xi0, braking, SETTINGS.tau), obstacles, segments,
                           SETTINGS.tau, RADIUS, SETTINGS.epsilon)
    assert recovery.clearance(path, obstacles, segments, SETTINGS.tau, RADIUS,
                              SETTINGS.epsilon) > b + recovery.PREFER_BRAKING


def test_at_full_speed_there_are_escapes_at_every_heading():
    """The world-frame directions allowed only the robot's own heading at full speed
    (every other choice was braking); the robot-frame arcs keep several at any heading."""
    for heading in np.linspace(-np.pi, np.pi, 13):
        u_last = 0.5 * np.array([math.cos(heading), math.sin(heading)])
        ok = [c for c, h in recovery.escape_candidates(u_last, heading, SETTINGS, 20)
              if recovery.speed_rows_hold(c, h, SETTINGS)
              and recovery.ramps_hold(c, u_last, None, SETTINGS)]
        assert len(ok) >= 5


def test_a_motion_towards_a_second_person_faster_than_away_from_the_first_is_refused():
    """Backing away from someone 0.2 m ahead at 0.1 m/s while closing at 0.3 m/s on
    someone behind is refused; closing on nobody near is fine."""
    u = np.tile([-0.3, 0.0], (20, 1))
    heads = np.zeros(20)
    path = recovery.path_of(np.array([0.2, 0.0]), u, 0.2)
    ahead = [0.2 + 0.2 + 0.7, 0.0, -0.1, 0.0, 0.3]  # walking into the chair
    behind = [-1.2, 0.0, 0.0, 0.0, 0.3]
    assert recovery.closes_in(path, heads, u, np.array([ahead, behind]), SETTINGS, RADIUS)
    far_behind = [-4.0, 0.0, 0.0, 0.0, 0.3]
    assert not recovery.closes_in(path, heads, u, np.array([ahead, far_behind]), SETTINGS,
                                  RADIUS)


def head_on(angle: float, step: str = "python", offset=(1.3, -0.7)) -> dict:
    """A pedestrian at 1 m/s walking exactly along the reference towards the robot, the
    world turned by ``angle`` and moved by ``offset``."""
    rot = rotation(angle)

    def at(x, y):
        return (rot @ np.array([x, y]) + offset).tolist()

    return {"name": "head_on", "duration": 60.0,
            "robot": {"start": [*at(0.0, 0.0), math.radians(angle)]},
            "controller": {"step": step},
            "avoidance": {"anchor_points": False, "position_constraints": "plain"},
            "reference": {"waypoints": [at(0.0, 0.0), at(15.0, 0.0)], "speed": 0.36},
            "obstacles": [{"position": at(12.0, 0.0),
                           "velocity": (rot @ np.array([-1.0, 0.0])).tolist()}]}


@pytest.mark.slow
def test_a_head_on_walker_is_passed_alike_whichever_way_the_world_is_turned():
    """Before: exactly along the axes the robot stood braking in the walker's path
    (clearance -0.61 m, 14 recoveries, with the scene moved), and turned by 10 degrees it
    passed at 0.37 m; later, with the escapes in the robot's frame, 0.33-0.39 m, and which
    side won an exact head-on tie came down to rounding. Now, with the jerk rows along and
    across the heading and the tie going right (``PASS_TILT``), every turn passes on the
    right within 5 cm of the others, and so do walkers 2 cm to either side of the line."""
    clearances = []
    for angle, aside in ((0.0, 0.0), (10.0, 0.0), (45.0, 0.0), (90.0, 0.0), (180.0, 0.0),
                         (10.0, 0.02), (10.0, -0.02), (200.0, 0.02)):
        doc = head_on(angle)
        rot = rotation(angle)
        doc["obstacles"][0]["position"] = (rot @ np.array([12.0, aside]) + (1.3, -0.7)).tolist()
        result = run(scenario_from_dict(doc))
        s = summarize(result)
        assert s["goal_reached"] and s["contacts"] == 0
        clearances.append(s["min_clearance"])
        lateral = ((result.log["pose"][:, :2] - (1.3, -0.7)) @ rot)[:, 1]
        if aside == 0.0:  # the tie goes right: the robot steps to its right
            assert lateral.min() < -0.5 and lateral.max() < 0.05
    assert min(clearances) > 0.3 and max(clearances) - min(clearances) <= 0.05


@pytest.mark.slow
@pytest.mark.parametrize("step", ["python", "c"])
def test_with_passing_side_right_a_head_on_tie_goes_left(step):
    """``avoidance.passing_side: right`` turns the tie the other way (a left-hand traffic
    country's convention): the robot steps to its left and passes as far away, with the
    Python step and the C step alike."""
    lateral, clearance = {}, {}
    for side in ("left", "right"):
        doc = head_on(30.0, step)
        doc["avoidance"]["passing_side"] = side
        result = run(scenario_from_dict(doc))
        s = summarize(result)
        assert s["goal_reached"] and s["contacts"] == 0
        lateral[side] = ((result.log["pose"][:, :2] - (1.3, -0.7)) @ rotation(30.0))[:, 1]
        clearance[side] = s["min_clearance"]
    assert lateral["left"].min() < -0.5 and lateral["left"].max() < 0.05
    assert lateral["right"].max() > 0.5 and lateral["right"].min() > -0.05
    assert abs(clearance["left"] - clearance["right"]) <= 0.05


def from_behind(angle: float, step: str = "python") -> dict:
    """A pedestrian at 1.2 m/s walking along the reference into the robot from behind, the
    world turned by ``angle`` and moved: the escapes run."""
    doc = head_on(angle, step)
    rot = rotation(angle)
    doc["obstacles"] = [{"position": (rot @ np.array([-3.0, 0.0]) + (1.3, -0.7)).tolist(),
                         "velocity": (rot @ np.array([1.2, 0.0])).tolist()}]
    return doc


@pytest.mark.slow
def test_the_c_step_escapes_as_the_python_one():
    py = run(scenario_from_dict(from_behind(20.0)))
    c = run(scenario_from_dict(from_behind(20.0, step="c")))
    assert summarize(py)["recoveries"] >= 1  # an escape was chosen
    np.testing.assert_allclose(c.log["u"], py.log["u"], atol=1e-9)
