"""Overtaking slower walkers with anchor points (anchor/effective.py): a walker ahead
walking the same way is passed as someone standing, faced along their own heading while
the reference beside them is within 15 degrees of it, so that the detour beside them
does not turn with the last one. Rotated and offset scenes; the compiled
generator decides as the Python one."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mpc_casadi.anchor.effective import STANDING_SPEED, effective_obstacles
from mpc_casadi.report.summary import summarize
from mpc_casadi.sim.config import scenario_from_dict
from mpc_casadi.sim.loop import run


def rotation(angle: float) -> np.ndarray:
    a = math.radians(angle)
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def two_walkers(angle: float = 0.0, offset=(0.0, 0.0), step: str = "python") -> dict:
    """A 12 m reference at 0.4 m/s with two people ahead in the lane walking the same way
    at 0.18 and 0.12 m/s (the overtaking campaign's seed 2001), turned by ``angle`` about
    the start, then moved by ``offset``."""
    rot = rotation(angle)

    def at(x, y):
        return (rot @ np.array([x, y]) + offset).tolist()

    return {"name": "overtake", "duration": 60.0,
            "robot": {"start": [*at(0.0, 0.0), math.radians(angle)]},
            "controller": {"step": step},
            "avoidance": {"anchor_points": True, "position_constraints": "plain"},
            "reference": {"waypoints": [at(0.0, 0.0), at(12.0, 0.0)], "speed": 0.4},
            "obstacles": [{"position": at(3.41, -0.12), "velocity": (rot @ [0.181, 0.0]).tolist()},
                          {"position": at(5.02, -0.11), "velocity": (rot @ [0.118, 0.0]).tolist()}]}


def test_a_walker_along_the_reference_faces_along_their_own_heading():
    """Beside them the reference is a detour's leg, turned by 17 degrees from the way to
    the goal: someone walking ahead (or towards the robot) within 15 degrees of the leg is
    faced along their own heading; someone standing, or walking 40 degrees off it, along
    the leg as before. The scene turned by 30 degrees and moved."""
    rot = rotation(30.0)
    corners = np.array([[0.0, 0.0], [4.0, 1.2], [6.0, 1.2], [10.0, 0.0]])
    dense = np.vstack([np.linspace(a, b, 25, endpoint=False) for a, b in
                       zip(corners[:-1], corners[1:], strict=True)] + [corners[-1:]])
    t_ref = dense @ rot.T + [2.0, -1.0]
    leg = rot @ (corners[1] / np.hypot(*corners[1]))
    at = rot @ [2.0, 0.3] + [2.0, -1.0]  # beside the first leg

    def heading(angle):
        return rot @ [math.cos(math.radians(angle)), math.sin(math.radians(angle))]

    obs = np.array([[*at, *(0.15 * heading(10.0)), 0.3],     # ahead, walking the same way
                    [*at, *(-0.15 * heading(10.0)), 0.3],    # towards the robot, slowly
                    [*at, *(0.03 * heading(10.0)), 0.3],     # standing, by the tracker's noise
                    [*at, *(0.15 * heading(57.0)), 0.3]])   # along, and across too
    got = effective_obstacles(obs, t_ref, t_ref[0], crossing_speed=0.2)
    assert np.allclose(got[0, 2:4], -STANDING_SPEED * heading(10.0), rtol=1e-9, atol=0)
    assert np.allclose(got[1, 2:4], -STANDING_SPEED * heading(10.0), rtol=1e-9, atol=0)
    assert np.allclose(got[2, 2:4], -STANDING_SPEED * leg, rtol=1e-9, atol=0)
    assert np.allclose(got[3, 2:4], -STANDING_SPEED * leg, rtol=1e-9, atol=0)


@pytest.mark.slow
@pytest.mark.parametrize("angle, offset", [(0.0, (0.0, 0.0)), (-37.0, (4.0, -2.5))])
def test_two_slower_walkers_ahead_are_overtaken_close_by(angle, offset):
    """Before: the frame of each walker came from the reference beside them, the last
    detour's leg; it turned a little more with every detour, and the chair drove 4 m off
    the path and missed the goal in 60 s (18 of 100 overtaking episodes timed out so).
    Now the two are faced along their own heading while the leg beside them is within
    15 degrees of it: the goal is reached at about 40 s, 3 m off the path at most (the leg
    still turns past 15 degrees at times; 7 of 100 episodes time out)."""
    result = run(scenario_from_dict(two_walkers(angle, offset)))
    s = summarize(result)
    assert s["goal_reached"] and s["contacts"] == 0 and s["time_to_goal"] <= 45.0
    lateral = ((result.log["pose"][:, :2] - offset) @ rotation(angle))[:, 1]
    assert np.abs(lateral).max() <= 3.5


@pytest.mark.slow
def test_the_compiled_generator_overtakes_as_the_python_one():
    py = run(scenario_from_dict(two_walkers(23.0, (1.0, 2.0))))
    c = run(scenario_from_dict(two_walkers(23.0, (1.0, 2.0), step="c")))
    assert np.array_equal(py.log["anchor_obstacle"], c.log["anchor_obstacle"])
    assert np.allclose(py.log["u"], c.log["u"], atol=1e-9)
