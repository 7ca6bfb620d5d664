"""The pedestrian models (mpc_casadi/sim/pedestrians/): constant velocity in closed form,
ORCA and the social force model walking to goals, avoiding each other, walls and a
visible robot, standing, stopping and restarting, in groups; chosen per scenario."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from support import needs_models

from mpc_casadi.cli import main
from mpc_casadi.report.summary import summarize
from mpc_casadi.sim import pedestrian_config
from mpc_casadi.sim.config import scenario_from_dict
from mpc_casadi.sim.loop import run
from mpc_casadi.sim.pedestrians.crowd import Crowd
from mpc_casadi.sim.scenario_file import ScenarioError

TAU = 0.2
#: A robot far from everyone, standing: what an invisible robot amounts to.
AWAY = np.array([1e3, 1e3, 0.0, 0.0, 0.4])
#: The social force model's first walk compiles pysocialforce's numba code (about 10 s),
#: so its cases are in the slow tier.
SOCIAL_FORCE = pytest.param("social_force", marks=pytest.mark.slow)
MODELS = ["constant_velocity", "orca", SOCIAL_FORCE]


def scenario(obstacles, model="orca", visible=False, walls=(), **extra):
    needs_models(model, *(o.get("model", model) for o in obstacles))
    return scenario_from_dict({
        "name": "peds", "reference": {"waypoints": [[0.0, 0.0]]},
        "pedestrians": {"model": model, "robot_visible": visible},
        "obstacles": obstacles, "map": {"segments": [list(w) for w in walls]}, **extra})


def walk(sc, steps, robot=AWAY):
    """States at t = 0, TAU, ..., steps TAU: (steps + 1, n, 5)."""
    crowd = Crowd(sc)
    states = [crowd.reset()]
    states += [crowd.step(TAU, robot) for _ in range(steps)]
    return np.array(states)


def test_constant_velocity_is_the_closed_form_bit_for_bit():
    obs = [{"position": [1.0, 2.0], "velocity": [0.3, -0.4]},
           {"position": [0.0, 0.0], "velocity": [0.7, 0.1], "stop_at": 2.0},
           {"position": [-1.0, 5.0], "velocity": [0.0, -1.1], "stop_at": 1.0, "stop_for": 1.5},
           {"position": [3.0, 3.0], "radius": 0.5}]
    sc = scenario(obs, model="constant_velocity")
    states = walk(sc, 30)
    for k, got in enumerate(states):
        t = k * TAU
        for o, row in zip(obs, got, strict=True):
            v = o.get("velocity", (0.0, 0.0))
            stop, pause = o.get("stop_at", np.inf), o.get("stop_for", np.inf)
            walked = t if t < stop else stop if t < stop + pause else t - pause
            moving = t < stop or t >= stop + pause
            expected = (o["position"][0] + v[0] * walked, o["position"][1] + v[1] * walked,
                        *(v if moving else (0.0, 0.0)), o.get("radius", 0.3))
            assert tuple(row) == expected, (k, o)


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.slow
def test_stop_and_restart_happen_at_the_given_times(model):
    goal = {} if model == "constant_velocity" else {"goal": [30.0, 0.0], "preferred_speed": 1.0}
    sc = scenario([{"position": [0.0, 0.0], "velocity": [1.0, 0.0], "stop_at": 1.0,
                    "stop_for": 2.0, **goal}], model=model)
    x = walk(sc, 25)[:, 0, 0]
    t = np.arange(len(x)) * TAU
    dx = np.diff(x)  # dx[k]: from t[k] to t[k + 1]
    assert np.all(dx[t[:-1] < 1.0 - 1e-9] > 0.05)  # walking until stop_at
    assert np.allclose(dx[(t[:-1] > 1.0 - 1e-9) & (t[:-1] < 3.0 - 1e-9)], 0.0, atol=1e-9)
    assert np.all(dx[t[:-1] > 3.0 - 1e-9] > 0.05)  # walking again from stop_at + stop_for
    assert x[5] > 0.5  # it did walk before stopping


@pytest.mark.parametrize("model", ["orca", SOCIAL_FORCE])
def test_a_pedestrian_without_goal_or_velocity_stands(model):
    states = walk(scenario([{"position": [1.0, 2.0]}], model=model), 10)
    assert np.allclose(states[:, 0, :4], [1.0, 2.0, 0.0, 0.0])


def test_orca_head_on_pedestrians_pass_without_overlap_and_reach_their_goals():
    # 5 cm off axis: exactly head-on, ORCA's symmetric answer is to stop (docs/pedestrians.md)
    sc = scenario([{"position": [-4.0, 0.05], "goal": [4.0, 0.05], "preferred_speed": 1.0},
                   {"position": [4.0, -0.05], "goal": [-4.0, -0.05], "preferred_speed": 1.0}])
    states = walk(sc, 100)
    gap = np.linalg.norm(states[:, 0, :2] - states[:, 1, :2], axis=1)
    assert gap.min() >= 0.6 - 1e-3  # radii 0.3 + 0.3: never overlapping
    assert gap.min() < 1.5  # they did meet
    assert np.allclose(states[-1, :, :2], [[4.0, 0.05], [-4.0, -0.05]], atol=0.05)
    assert np.abs(states[:, :, 1]).max() > 0.1  # they stepped aside to pass


@pytest.mark.parametrize("model", ["orca", SOCIAL_FORCE])
def test_an_invisible_robot_is_walked_through_and_a_visible_one_avoided(model):
    robot = np.array([0.0, 0.2, 0.0, 0.0, 0.4])
    ped = [{"position": [-4.0, 0.0], "goal": [4.0, 0.0], "preferred_speed": 1.0}]
    closest = {}
    for visible in (False, True):
        states = walk(scenario(ped, model=model, visible=visible), 60, robot)
        closest[visible] = np.linalg.norm(states[:, 0, :2] - robot[:2], axis=1).min()
        assert states[-1, 0, 0] > 3.4  # on to the goal either way
    assert closest[False] < 0.25  # straight through where the robot stands
    assert closest[True] > 0.6


def test_orca_pedestrians_avoid_a_robot_that_drives_at_them():
    ped = [{"position": [0.0, -3.0], "goal": [0.0, 3.0], "preferred_speed": 1.0}]
    crowd = Crowd(scenario(ped, visible=True))
    state, closest = crowd.reset(), np.inf
    for k in range(60):  # the robot drives along y = 0.1 through where the pedestrian walks
        robot = np.array([-2.4 + 0.4 * k * TAU, 0.1, 0.4, 0.0, 0.4])
        state = crowd.step(TAU, robot)
        closest = min(closest, np.linalg.norm(state[0, :2] - robot[:2] - robot[2:4] * TAU))
    assert closest > 0.65
    assert np.allclose(state[0, :2], [0.0, 3.0], atol=0.05)


@pytest.mark.parametrize("space", [0.0, 0.01, 0.1])
def test_orca_keeps_the_safety_space_beyond_the_radii_from_others_and_the_robot(space):
    """ORCA passes at the distance it sees: the radii, each padded by safety_space."""
    robot = np.array([0.0, 0.1, 0.0, 0.0, 0.4])  # standing on the walkers' way
    peds = [{"position": [-4.0, 0.05], "goal": [4.0, 0.05], "preferred_speed": 1.0},
            {"position": [4.0, -0.05], "goal": [-4.0, -0.05], "preferred_speed": 1.0}]
    sc = scenario(peds, visible=True, pedestrians={"model": "orca", "robot_visible": True,
                                                   "orca": {"safety_space": space}})
    states = walk(sc, 100, robot)
    gap = np.linalg.norm(states[:, 0, :2] - states[:, 1, :2], axis=1)
    to_robot = np.linalg.norm(states[:, :, :2] - robot[:2], axis=2) - 0.7
    assert gap.min() >= 0.6 + 2 * space - 2e-3 and to_robot.min() >= 2 * space - 2e-3
    assert to_robot.min() < 2 * space + 0.1  # they did pass close by
    assert np.allclose(states[-1, :, :2], [[4.0, 0.05], [-4.0, -0.05]], atol=0.05)


@pytest.mark.parametrize("model", ["orca", SOCIAL_FORCE])
def test_walls_are_not_walked_through(model):
    sc = scenario([{"position": [0.0, 0.0], "goal": [4.0, 0.3], "preferred_speed": 1.0}],
                  model=model, walls=[[[2.0, -5.0], [2.0, 5.0]]])
    x = walk(sc, 60)[:, 0, 0]
    assert x.max() < 2.0 - 0.2  # stays on its side, short of the wall by about its radius
    assert x.max() > 0.5  # it did walk towards it


@pytest.mark.slow
def test_social_force_pedestrian_reaches_its_goal_at_its_speed():
    sc = scenario([{"position": [0.0, 0.0], "goal": [6.0, 3.0], "preferred_speed": 0.8}],
                  model="social_force")
    states = walk(sc, 75)
    assert np.linalg.norm(states[-1, 0, :2] - [6.0, 3.0]) < 0.55  # pysocialforce: 0.5 m
    speed = np.linalg.norm(states[:, 0, 2:4], axis=1)
    assert speed.max() <= 0.8 + 1e-9 and np.median(speed) > 0.6


@pytest.mark.parametrize("model", ["orca", SOCIAL_FORCE])
def test_a_group_keeps_together_and_pedestrians_alone_do_not(model):
    gap = {}
    for group in (None, 0):
        ped = [{"position": [0.0, 0.0], "goal": [14.0, 0.0], "preferred_speed": 0.7},
               {"position": [0.0, 0.8], "goal": [14.0, 0.8], "preferred_speed": 1.4}]
        if group is not None:
            ped = [p | {"group": group} for p in ped]
        states = walk(scenario(ped, model=model), 60)
        gap[group] = np.linalg.norm(states[:, 0, :2] - states[:, 1, :2], axis=1).max()
    assert gap[0] < 1.3
    assert gap[None] > 4.0


def test_models_mix_in_one_scenario_each_moving_its_own():
    sc = scenario([{"position": [0.0, 0.0], "velocity": [0.5, 0.0], "model": "constant_velocity"},
                   {"position": [0.0, 3.0], "goal": [3.0, 3.0]}])
    states = walk(sc, 10)
    closed_form = [[0.0 + 0.5 * (k * TAU), 0.0 + 0.0 * (k * TAU), 0.5, 0.0, 0.3]
                   for k in range(11)]
    assert np.array_equal(states[:, 0], closed_form)
    assert states[-1, 1, 0] == pytest.approx(2.0, abs=0.01)  # 1 m/s (CrowdNav's v_pref)


CLOSED_LOOP = {
    "name": "orca_crossing", "duration": 60.0,
    "robot": {"start": [0.0, 0.0, 0.7853981633974483]},
    "reference": {"waypoints": [[0.0, 0.0], [10.0, 10.0]], "speed": 0.36},
    "pedestrians": {"model": "orca", "robot_visible": True},
    "obstacles": [{"position": [-1.0, 8.0], "goal": [8.0, -1.0], "preferred_speed": 0.5},
                  {"position": [9.0, 6.0], "goal": [1.0, 6.0], "preferred_speed": 0.8,
                   "group": 1},
                  {"position": [9.0, 6.8], "goal": [1.0, 6.8], "preferred_speed": 0.8,
                   "group": 1},
                  {"position": [4.0, 2.0], "stop_at": 0.0, "stop_for": 20.0,
                   "goal": [4.0, 9.0]}],
}


@pytest.mark.slow
def test_a_closed_loop_with_orca_pedestrians_is_sane_and_deterministic():
    needs_models("orca")
    sc = scenario_from_dict(CLOSED_LOOP)
    first, second = run(sc), run(sc)
    s = summarize(first)
    assert first.error is None and s["goal_reached"]
    assert s["collisions"] == 0 and s["solver_failures"] == 0
    assert min(s["min_distance"]) > sc.robot.radius + 0.3
    obs = first.log["obstacles"]
    assert obs.shape == (first.steps, 4, 5)
    assert np.linalg.norm(obs[-1, 0, :2] - obs[0, 0, :2]) > 3.0  # they walked
    timing = {"loop_time", "anchor_time"}
    assert first.log.keys() == second.log.keys()
    for key in first.log.keys() - timing:
        assert np.array_equal(first.log[key], second.log[key]), key


@pytest.mark.parametrize("change, says", [
    ({"pedestrians": {"model": "crowd"}}, "pedestrians.model: Input should be"),
    ({"obstacles": [{"position": [0.0, 0.0], "model": "walk"}]}, "obstacles.0.model:"),
    ({"obstacles": [{"position": [0.0, 0.0], "stop_for": 2.0}]},
     "obstacles.0.stop_for: needs stop_at"),
    ({"obstacles": [{"position": [0.0, 0.0], "goal": [1.0, 1.0]}]},
     "obstacles.0.goal: constant_velocity pedestrians walk their velocity"),
    ({"obstacles": [{"position": [0.0, 0.0], "preferred_speed": 0.0, "model": "orca"}]},
     "obstacles.0.preferred_speed: Input should be greater than 0"),
    ({"pedestrians": {"orca": {"max_neighbors": 0}}},
     "pedestrians.orca.max_neighbors: Input should be greater than or equal to 1"),
    ({"pedestrians": {"orca": {"safety_space": -0.01}}},
     "pedestrians.orca.safety_space: Input should be greater than or equal to 0"),
])
def test_a_bad_pedestrian_setting_is_one_line(change, says):
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict({"name": "x", "reference": {"waypoints": [[0.0, 0.0]]}, **change},
                           "x.yaml")
    message = str(err.value)
    assert "\n" not in message and message.startswith("x.yaml: ") and says in message


@pytest.mark.parametrize("model, dist", [("orca", "pyrvo2-danieldugas"),
                                         ("social_force", "pysocialforce")])
def test_a_missing_extra_is_named_and_exits_2(model, dist, tmp_path, monkeypatch, capsys):
    real = pedestrian_config.importlib.util.find_spec
    missing = pedestrian_config.EXTRA_MODULES[model][0]
    monkeypatch.setattr(pedestrian_config.importlib.util, "find_spec",
                        lambda name, *a: None if name == missing else real(name, *a))
    path = tmp_path / "s.yaml"
    path.write_text(f"name: s\nreference: {{waypoints: [[0, 0]]}}\npedestrians: "
                    f"{{model: {model}}}\nobstacles: [{{position: [1, 1]}}]\n")
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and dist in err and "mpc_casadi[crowds]" in err
    assert not (tmp_path / "out").exists()


def test_social_force_leaves_logging_and_the_working_folder_as_they_were(tmp_path):
    needs_models("social_force")
    code = ("import logging\n"
            "root = logging.getLogger()\n"
            "before = (root.level, list(root.handlers), root.manager.disable)\n"
            "from mpc_casadi.sim.pedestrians.social_force import SocialForce\n"
            "SocialForce(False, 0.1)\n"
            "import pysocialforce\n"
            "assert (root.level, list(root.handlers), root.manager.disable) == before\n")
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True)
    assert done.returncode == 0, done.stderr
    assert done.stderr == "" and done.stdout == ""
    assert list(tmp_path.iterdir()) == []  # no file.log
