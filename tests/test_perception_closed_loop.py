"""Perception in the closed loop: sensor.mode laser, position_constraints social."""

from __future__ import annotations

import dataclasses
from dataclasses import replace

import numpy as np
import pytest
from support import SCENARIOS

from mpc_casadi.control.constraints import ConstraintParams, assemble
from mpc_casadi.perception import social
from mpc_casadi.problem.step_constants import PASS_TILT
from mpc_casadi.report.summary import summarize
from mpc_casadi.sim.adapters import build_controller
from mpc_casadi.sim.config import ScenarioError, scenario_from_dict
from mpc_casadi.sim.loop import run


def _with(sc, **changes):
    """The scenario with some sections' fields (dicts) or top-level values replaced."""
    return dataclasses.replace(sc, **{
        k: dataclasses.replace(getattr(sc, k), **v) if isinstance(v, dict) else v
        for k, v in changes.items()})


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_wall_scenario_with_the_laser(seed, thesis):
    """Thesis 5.3 with the wall seen only by a noisy laser: both goals, never closer to the
    wall than the robot's radius."""
    sc = _with(thesis("thesis_5_3_wall"),
               sensor={"mode": "laser", "noise_std": 0.03, "dropout": 0.05},
               simulation={"seed": seed})
    result = run(sc)
    s = summarize(result)
    assert result.error is None
    assert s["goal_reached"] and set(np.unique(result.log["goal_index"])) == {0, 1, 2}
    assert s["min_wall_clearance"] >= 0.0
    assert s["solver_failures"] == 0
    # The perceived wall line binds as the map's does (within the noise).
    assert s["min_wall_clearance"] < sc.avoidance.safety_distance + sc.robot.radius


class _Recorder:
    """A controller that records what it is given."""

    def __init__(self, inner):
        self.inner, self.seen = inner, []

    def initial_state(self):
        return self.inner.initial_state()

    def step(self, state, pose, xi0, ref, obstacles, segments, blind=False):
        self.seen.append((np.array(obstacles), np.array(segments)))
        return self.inner.step(state, pose, xi0, ref, obstacles, segments, blind)


def test_controller_gets_tracked_objects_and_perceived_lines_not_ground_truth(thesis):
    sc = _with(thesis("thesis_5_5_crossing"), sensor={"mode": "laser", "noise_std": 0.02},
               map={"segments": [((-5.0, -3.0), (30.0, -3.0))]}, duration=20.0)
    rec = _Recorder(build_controller(sc))
    result = run(sc, controller=rec)
    assert result.error is None
    obs = [o for o, _ in rec.seen]
    assert len(obs[0]) == 0 and len(obs[1]) == 0  # not confirmed before three scans
    truth = result.log["obstacles"][:len(obs), 0]  # the true states of the run
    errors = [np.linalg.norm(o[0, :4] - t[:4]) for o, t in zip(obs, truth, strict=True)
              if len(o)]
    # Seen moving once its velocity has been consistent for moving_hits scans (the 10th
    # scan here, the pedestrian 10 m away at first), and on every scan after that.
    first = next(k for k, o in enumerate(obs) if len(o))
    assert first <= 10 and len(errors) == len(obs) - first
    assert 0 < np.median(errors) < 0.15  # estimates: close to the truth, never equal to it
    walls = [w for _, w in rec.seen]
    assert all(len(w) <= sc.controller.max_obstacle_constraints for w in walls)
    # Perceived segments join scan returns: on the wall, or on a pedestrian not yet tracked
    # as moving (a cluster stays static structure until then).
    for k, w in enumerate(walls):
        ends = w.reshape(-1, 2)
        on_wall = np.abs(ends[:, 1] + 3.0) < 0.1
        on_ped = np.abs(np.linalg.norm(ends - truth[k][:2], axis=1) - 0.3) < 0.1
        assert np.all(on_wall | on_ped)
        assert on_wall.all() or k < 10  # pedestrians only at first sight (10 m away)
    assert not any(np.array_equal(w, np.array(sc.map.segments)) for w in walls)


def test_social_constraints_use_algorithm_1_margins():
    ps = social.PersonalSpace()
    pred = np.array([[0.0, 0.0]]) + np.arange(6)[:, None] * np.array([[0.1, 0.0]])
    obstacles = np.array([[4.0, 0.0, -1.0, 0.0, 0.3]])
    params = ConstraintParams(n_slots=2, horizon=5, tau=0.2, robot_radius=0.4, epsilon=0.2,
                              margin=0.3, personal_space=ps)
    planes = assemble(params, pred, obstacles, np.zeros((0, 2, 2)))
    # Head-on: Delta l_sl = frontal limit (1.2 + v + l_r / 2) - pedestrian radius.
    np.testing.assert_allclose(planes.dl[0], 1.2 + 1.0 + 0.25 - 0.3)
    assert planes.h[0, 0] @ pred[0] <= planes.l[0, 0]
    plain = assemble(replace(params, personal_space=None), pred, obstacles, np.zeros((0, 2, 2)))
    np.testing.assert_allclose(plain.dl[0], 0.3)
    # the same tangent head-on, but for the plain one's turn by PASS_TILT about the centre
    # (4 m or less away): l moves by at most 4 (1 - cos PASS_TILT)
    np.testing.assert_allclose(planes.l[0], plain.l[0], atol=4.0 * (1 - np.cos(PASS_TILT)) + 1e-12,
                               rtol=0)
    assert not np.allclose(planes.l[0], plain.l[0], atol=1e-12, rtol=0)


def test_social_laser_run_keeps_out_of_personal_space_better_than_plain(thesis):
    base = _with(thesis("thesis_5_5_crossing"), sensor={"mode": "laser"},
                 avoidance={"anchor_points": False})
    plain = summarize(run(base))
    soc = summarize(run(_with(base, avoidance={"position_constraints": "social"})))
    assert plain["collisions"] == 0 and soc["collisions"] == 0
    assert soc["min_clearance"] > plain["min_clearance"] + 0.2


def test_laser_settings_are_validated():
    good = {"name": "x", "reference": {"waypoints": [[0, 0], [1, 0]]},
            "sensor": {"mode": "laser", "resolution_deg": 0.5, "dropout": 0.1},
            "avoidance": {"position_constraints": "social", "passing_side": "right"}}
    sc = scenario_from_dict(good)
    assert sc.sensor.mode == "laser" and sc.avoidance.passing_side == "right"
    for section, key, value, message in [
        ("sensor", "resolution_deg", 0.0,
         "sensor.resolution_deg: Input should be greater than or equal to 0.01"),
        ("sensor", "dropout", 1.0, "sensor.dropout: Input should be less than 1"),
        ("sensor", "mode", "sonar", "sensor.mode: Input should be 'ground_truth' or 'laser'"),
        ("avoidance", "passing_side", "middle", "avoidance.passing_side: Input should be"),
    ]:
        bad = {**good, section: {**good[section], key: value}}
        with pytest.raises(ScenarioError, match="^s.yaml: " + message.replace("(", r"\(")):
            scenario_from_dict(bad, "s.yaml")


def test_commands_stay_finite_and_limited_with_a_pedestrian_on_the_robot():
    sc = scenario_from_dict({
        "name": "on_top", "duration": 6.0, "reference": {"waypoints": [[0, 0], [5, 0]]},
        "obstacles": [{"position": [0.1, 0.0], "velocity": [0.5, 0.0]}],
        "sensor": {"mode": "laser", "noise_std": 0.05, "dropout": 0.3},
        "avoidance": {"position_constraints": "social"}})
    result = run(sc)
    assert result.error is None
    s = summarize(result)
    assert np.all(np.isfinite(result.log["u"]))
    assert s["max_wheel_speed_ratio"] <= 1 + 1e-6
    assert s["max_acceleration"] <= sc.robot.a_max + 1e-6


@pytest.mark.slow
def test_laser_run_keeps_the_closest_pass_and_plots_it(thesis, tmp_path):
    from mpc_casadi.report.plots import save_plots

    sc = _with(thesis("thesis_5_3_wall"), sensor={"mode": "laser"}, duration=12.0)
    result = run(sc)
    closest = result.perception["closest"]
    s = summarize(result)
    assert closest.clearance == pytest.approx(s["min_wall_clearance"], abs=1e-9)
    assert result.perception["last"].t == pytest.approx(result.log["t"][-1])
    names = {p.name for p in save_plots(result, tmp_path)}
    assert {"scan_closest.png", "scan_last.png"} <= names
    assert run(thesis("thesis_5_3_wall")).perception == {}  # ground truth keeps none


def test_perception_benchmark_writes_its_table(tmp_path):
    import csv

    from mpc_casadi.cli import main

    assert main(["bench", "perception", "--quick", "--out", str(tmp_path)]) == 0
    with open(tmp_path / "perception.csv") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["beams", "pedestrians", "stage", "median_us", "p99_us", "runs",
                             "tracked_fraction", "median_cpu_us"]
    assert {(r["beams"], r["pedestrians"], r["stage"]) for r in rows} == {
        ("1000", "10", "total"), ("1000", "10", "scan")}
    assert all(float(r["median_us"]) > 0 for r in rows)
    assert all(float(r["tracked_fraction"]) >= 0.7 for r in rows)
    assert (tmp_path / "perception.md").exists() and (tmp_path / "perception.png").exists()


@pytest.mark.slow
def test_corridor_with_pedestrians_seen_by_the_laser():
    """scenarios/laser_corridor.yaml: walls and pedestrians together, both perceived; no
    collision, never closer to a wall than the radius, the goal reached."""

    from mpc_casadi.sim.config import load_scenario

    result = run(load_scenario(SCENARIOS / "laser_corridor.yaml"))
    s = summarize(result)
    assert result.error is None and s["goal_reached"]
    assert s["collisions"] == 0 and s["min_clearance"] > 0
    assert s["min_wall_clearance"] >= 0.0
    assert s["max_wheel_speed_ratio"] <= 1 + 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("name", ["thesis_5_5_crossing", "thesis_5_6_fast_crossing"])
def test_anchor_points_avoid_tracked_pedestrians(name, thesis, monkeypatch):
    """Crossings with the laser and anchor points: no collision, the goal reached, and the
    generator was given the tracker's estimates (never a ground-truth row)."""
    from mpc_casadi.anchor import loop

    sc = _with(thesis(name), sensor={"mode": "laser", "noise_std": 0.02, "dropout": 0.02},
               avoidance={"anchor_points": True})
    given = []
    original = loop.AnchorLoop.advance

    def spy(self, p, seen, segments):
        given.append(np.array(seen))
        return original(self, p, seen, segments)

    monkeypatch.setattr(loop.AnchorLoop, "advance", spy)
    result = run(sc)
    s = summarize(result)
    assert result.error is None and s["goal_reached"] and s["collisions"] == 0
    assert s["min_clearance"] > 0.3
    truth = result.log["obstacles"][:len(given)]  # the true states of the run
    tracked = [(g, t) for g, t in zip(given, truth, strict=True) if len(g)]
    assert len(tracked) > 50  # at least 10 s of tracking (5.6: seen within 10 m only)
    assert not any(np.any(np.all(np.isclose(g[:, None, :], t[None]), axis=2))
                   for g, t in tracked)
    # Some avoidance was planned against a tracked pedestrian.
    assert np.any(result.log["anchor_obstacle"] >= 0)
