"""Replanning round what blocks the way (mpc_casadi/planning/grid.py, replan.py,
sim/replanning.py): the plan keeps its inflation round standing people and walls, goes
through a door, is asked for only when blocked or stuck and not again within the
interval, the settings are validated, and the closed loop reaches a goal behind three
people standing across the path."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from mpc_casadi.base.geometry import point_segment_distance
from mpc_casadi.cli import main
from mpc_casadi.planning.grid import GridParams, plan
from mpc_casadi.planning.replan import Replanner, ReplanParams, StillPeople, Trigger, blocked
from mpc_casadi.report.summary import summarize
from mpc_casadi.sim.config import load_scenario, scenario_from_dict
from mpc_casadi.sim.loop import run
from mpc_casadi.sim.scenario_file import ScenarioError

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
GRID = GridParams(resolution=0.1, robot_radius=0.4, inflation=0.5, wall_inflation=0.1)


def rotation(angle_deg: float) -> np.ndarray:
    a = math.radians(angle_deg)
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def dense(path: np.ndarray, step: float = 0.02) -> np.ndarray:
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        count = max(int(np.ceil(np.linalg.norm(b - a) / step)), 1)
        out.extend(a + np.linspace(0, 1, count + 1)[1:, None] * (b - a))
    return np.asarray(out)


def cluster(rot: np.ndarray, off: np.ndarray, noise: np.random.Generator) -> np.ndarray:
    """Three people of radius 0.3 m across the x axis at x = 5, 0.3-0.6 m between bodies."""
    local = np.array([[5.0, -0.9], [5.2, 0.0], [4.9, 0.9]]) + noise.normal(0, 0.03, (3, 2))
    return np.column_stack([local @ rot.T + off, np.full(3, 0.3)])


@pytest.mark.parametrize("angle, offset, seed", [(0.0, (0.0, 0.0), 0), (-52.0, (7.0, 3.5), 1),
                                                 (141.0, (-2.0, -9.0), 2)])
def test_the_plan_goes_round_a_cluster_keeping_the_inflation(angle, offset, seed):
    rot, off = rotation(angle), np.array(offset)
    people = cluster(rot, off, np.random.default_rng(seed))
    start, goal = off, off + rot @ [10.0, 0.0]
    path = plan(start, goal, np.zeros((0, 2, 2)), people, GRID)
    assert path is not None
    assert np.allclose(path[0], start) and np.allclose(path[-1], goal)
    d = np.linalg.norm(dense(path)[:, None, :] - people[None, :, :2], axis=2) - people[:, 2]
    # the lethal zone is 0.4 + 0.5 m from a body; a straight cut may clip a cell corner
    assert d.min() >= 0.9 - GRID.resolution * math.sqrt(0.5)
    # and the way is short: no wider detour than the cluster asks for
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    assert length < 12.5


@pytest.mark.parametrize("angle", [0.0, 28.0])
def test_the_plan_goes_through_a_door_narrower_than_the_margins_of_the_mpc(angle):
    rot, off = rotation(angle), np.array([1.0, -2.0])
    # a wall across at x = 4 with a 1.6 m door off the straight line, at y in [0.4, 2.0]
    local = [[[4.0, 2.0], [4.0, 8.0]], [[4.0, 0.4], [4.0, -6.0]]]
    segments = np.array(local) @ rot.T + off
    start, goal = off, off + rot @ [8.0, 0.0]
    path = plan(start, goal, segments, np.zeros((0, 3)), GRID)
    assert path is not None
    pts = dense(path)
    d = point_segment_distance(pts[:, None, :], segments[None, :, 0], segments[None, :, 1])
    assert d.min() >= 0.5 - GRID.resolution * math.sqrt(0.5)
    x_local = (pts - off) @ rot  # through the door: crosses x = 4 within it
    crossing = x_local[np.argmin(abs(x_local[:, 0] - 4.0))]
    assert 0.4 + 0.5 - 0.1 <= crossing[1] <= 2.0 - 0.5 + 0.1


def test_there_is_no_plan_to_a_goal_shut_in():
    box = np.array([[[4, -1], [6, -1]], [[6, -1], [6, 1]], [[6, 1], [4, 1]], [[4, 1], [4, -1]]],
                   dtype=float)
    assert plan(np.zeros(2), np.array([5.0, 0.0]), box, np.zeros((0, 3)), GRID) is None


def test_only_people_who_have_stood_for_the_still_time_count():
    prm = ReplanParams(grid=GRID, still_time=1.0)
    still = StillPeople(prm)
    walker = lambda t: [1.0 + 0.5 * min(t, 2.0), 0.0, 0.5 if t < 2.0 else 0.0, 0.0, 0.3]  # noqa: E731
    for k in range(16):
        t = 0.2 * k
        people = still.update(t, np.array([[5.0, 1.0, 0.02, 0.0, 0.3], walker(t)]))
        if t < 1.0 - 1e-9:
            assert len(people) == 0
        elif t < 3.0 - 1e-9:  # the walker stops at t = 2 s: counted from t = 3 s
            assert np.allclose(people, [[5.0, 1.0, 0.3]])
        else:
            assert len(people) == 2


def test_a_plan_is_asked_for_when_blocked_or_stuck_and_not_again_within_the_interval():
    prm = ReplanParams(grid=GRID, still_time=0.0, interval=2.0)
    goal = np.array([10.0, 0.0])
    rp = Replanner(prm, goal)
    people = cluster(np.eye(2), np.zeros(2), np.random.default_rng(3))
    seen = np.column_stack([people[:, :2], np.zeros((3, 2)), people[:, 2]])
    straight = dense(np.array([[0.0, 0.0], [5.0, 0.0]]), 0.1)
    walls = np.zeros((0, 2, 2))
    first = rp.step(0.0, straight[0], straight, seen, walls, stuck=False)
    assert first is not None and first.trigger is Trigger.BLOCKED and first.path is not None
    assert rp.step(1.8, straight[0], straight, seen, walls, stuck=True) is None  # too soon
    # the new plan keeps the whole inflation: the same people do not block it again
    new = dense(first.path, 0.1)
    assert not blocked(new[:50], people, walls, prm)
    assert rp.step(2.2, new[0], new[:50], seen, walls, stuck=False) is None
    stuck = rp.step(2.4, new[0], new[:50], seen, walls, stuck=True)
    assert stuck is not None and stuck.trigger is Trigger.STUCK


def test_leading_away_from_someone_close_by_is_not_blocked():
    person = np.array([[1.0, 0.0, 0.3]])
    away = dense(np.array([[0.0, 0.0], [-3.0, 1.0]]), 0.1)  # the robot stands within 0.3 m
    towards = dense(np.array([[0.0, 0.0], [0.3, 0.0]]), 0.05)
    prm = ReplanParams(grid=GRID)
    assert not blocked(away, person, np.zeros((0, 2, 2)), prm)
    assert blocked(towards, person, np.zeros((0, 2, 2)), prm)


@pytest.mark.parametrize("gap, expected", [(0.39, True), (0.41, False)])
def test_a_path_within_the_robots_radius_of_a_wall_is_blocked(gap, expected):
    wall = np.array([[[2.0, gap], [2.0, 5.0]]])  # its end `gap` beside the path
    path = dense(np.array([[0.0, 0.0], [4.0, 0.0]]), 0.05)
    assert blocked(path, np.zeros((0, 3)), wall, ReplanParams(grid=GRID)) is expected


def _doc(**replan) -> dict:
    doc = yaml.safe_load((SCENARIOS / "standing_cluster.yaml").read_text())
    doc["reference"]["replan"] = replan
    return doc


@pytest.mark.parametrize("replan, key, expected", [
    ({"planner": "rrt_star"}, "reference.replan.planner", "'grid_astar'"),
    ({"inflation": -0.1}, "reference.replan.inflation", "greater than or equal to 0"),
    ({"resolution": 0.01}, "reference.replan.resolution", "greater than or equal to 0.02"),
    ({"resolution": 0.8}, "reference.replan.resolution", "less than or equal to 0.5"),
])
def test_bad_planner_settings_are_one_line_and_exit_2(replan, key, expected, tmp_path, capsys):
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(_doc(**replan), "s.yaml")
    assert str(err.value).startswith(f"s.yaml: {key}: ") and expected in str(err.value)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(_doc(**replan)))
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--no-plots"]) == 2
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1 and key in captured.err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("change, expected", [
    ({"reference": {"mode": "goals"}}, "reference.replan"),
    ({"reference": {"replan": None}, "avoidance": {"anchor_points": True}},
     "avoidance.anchor_points"),
])
def test_modes_that_cannot_replan_or_bend_are_refused(change, expected):
    doc = _doc()
    for section, values in change.items():
        doc[section].update(values)
    with pytest.raises(ScenarioError, match=expected):
        scenario_from_dict(doc, "s.yaml")


@pytest.mark.slow
def test_a_goal_behind_three_standing_people_is_reached_with_replanning_only():
    sc = load_scenario(SCENARIOS / "standing_cluster.yaml")
    doc = _doc()
    doc["reference"]["replan"] = None
    doc["duration"] = 40.0
    without = run(scenario_from_dict(doc))
    assert not without.goal_reached and without.log["stuck"].any()
    res = run(sc)
    assert res.error is None and res.goal_reached
    base = res.log["pose"][-1, :2]
    assert np.linalg.norm(base - [11.0, 6.0]) <= sc.reference.goal_tolerance
    obs = res.log["obstacles"]
    clearance = np.linalg.norm(res.log["pose"][:, None, :2] - obs[:, :, :2], axis=2) - 0.7
    assert clearance.min() > 0.45  # never inside anyone's intimate zone
    assert [r["trigger"] for r in res.replans] == ["blocked"]  # one plan, no flip-flop
    assert summarize(res)["replans"] == res.replans


@pytest.mark.slow
def test_a_timed_reference_with_anchor_points_is_replanned_too():
    doc = _doc()
    doc["reference"]["mode"] = "track"
    doc["avoidance"]["anchor_points"] = True
    # someone crossing the new plan (above the cluster) as the robot comes: the anchor
    # points, restarted on the new plan, go round the walker
    doc["obstacles"].append({"position": [8.3, 19.95], "velocity": [0.0, -0.5], "radius": 0.3})
    res = run(scenario_from_dict(doc))
    assert res.error is None and res.goal_reached
    assert [r["trigger"] for r in res.replans] == ["blocked"]
    avoided = (res.log["anchor_obstacle"] == 3).any(axis=1)
    assert avoided.any() and res.log["t"][avoided].min() > res.replans[0]["t"]
    obs = res.log["obstacles"]
    clearance = np.linalg.norm(res.log["pose"][:, None, :2] - obs[:, :, :2], axis=2) - 0.7
    assert clearance.min() > 0.3  # the safety distance, kept from the walker too
