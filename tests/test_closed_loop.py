"""Closed-loop runs: the thesis's 5.3 wall scenario, free-space tracking, summary vs log."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mpc_casadi.cli import main
from mpc_casadi.report.summary import summarize
from mpc_casadi.sim.loop import run


@pytest.mark.slow
def test_wall_scenario_meets_the_thesis_claims(thesis):
    sc = thesis("thesis_5_3_wall")
    result = run(sc)
    s = summarize(result)
    assert result.error is None
    assert s["goal_reached"]
    assert s["min_wall_clearance"] >= 0.0  # centre never closer to the wall than its radius
    assert s["max_wheel_speed_ratio"] <= 1 + 1e-6
    assert s["max_acceleration"] <= sc.robot.a_max + 1e-6
    assert s["solver_failures"] == 0
    # Both goals were reached in order.
    assert set(np.unique(result.log["goal_index"])) == {0, 1, 2}  # 2: the last goal reached
    # The wall margin binds on the way to the first goal (the constraint is really active).
    assert s["min_wall_clearance"] < sc.avoidance.safety_distance + sc.robot.radius


def test_free_space_tracking_error_tends_to_zero(free_space):
    result = run(free_space)
    err = np.linalg.norm(result.log["p"] - result.log["ref"], axis=1)
    t = result.log["t"]
    assert err[t < 2].max() > 0.3  # starts off the reference (P is 0.5 m away)
    tail = err[(t > 15) & (t < 25)]  # mid-path, long after the transient
    assert tail.max() < 0.05
    assert err[-1] < 0.1


def test_summary_fields_match_the_log(tmp_path, thesis):
    out = tmp_path / "run"
    path = Path(__file__).resolve().parent.parent / "scenarios" / "thesis_5_5_crossing.yaml"
    assert main(["run", str(path), "--out", str(out), "--no-plots"]) == 0
    s = json.loads((out / "summary.json").read_text())
    log = np.load(out / "log.npz")
    sc = thesis("thesis_5_5_crossing")
    steps = len(log["t"])
    assert s["steps"] == steps > 100
    d = np.linalg.norm(log["pose"][:, None, :2] - log["obstacles"][:, :, :2], axis=2)
    contact = sc.robot.radius + np.array([o.radius for o in sc.obstacles])
    assert s["min_distance"] == pytest.approx(list(d.min(axis=0)))
    assert s["min_clearance"] == pytest.approx(float((d - contact).min()))
    assert s["collisions"] == int(np.sum(d < contact))
    bound = sc.robot.v_max / sc.robot.wheel_radius
    assert s["max_wheel_speed_ratio"] == pytest.approx(np.abs(log["wheels_cmd"]).max() / bound)
    du = np.abs(np.diff(np.vstack([[0.0, 0.0], log["u"]]), axis=0)).max(axis=1)
    assert s["max_acceleration"] == pytest.approx(du.max() / sc.controller.tau)
    assert s["slack_max"] == pytest.approx(float(log["slack"].max()))
    assert s["solver_failures"] == int(np.sum(log["outcome"] != 0))
    assert s["loop_time_ms"]["median"] == pytest.approx(np.median(log["loop_time"]) * 1e3)
    assert s["goal_reached"] is True
    assert s["time_to_goal"] == pytest.approx(log["t"][-1])  # the last step is at the goal
    assert s["final_tracking_error"] <= sc.reference.goal_tolerance
    rmse = np.sqrt(np.mean(np.sum((log["p"] - log["ref"]) ** 2, axis=1)))
    assert s["tracking_rmse"] == pytest.approx(rmse)
    for key in ("scenario", "min_wall_clearance", "fallbacks", "loop_time_ms"):
        assert key in s


class _Exploding:
    """Wraps a controller and raises at a given step, as a bug deep inside would."""

    def __init__(self, inner, at: int):
        self.inner, self.at, self.calls = inner, at, 0

    def initial_state(self):
        return self.inner.initial_state()

    def step(self, *args):
        self.calls += 1
        if self.calls > self.at:
            raise FloatingPointError("injected failure")
        return self.inner.step(*args)


def test_a_crash_mid_run_keeps_the_log(tmp_path, free_space):
    from mpc_casadi.report.output import write_run
    from mpc_casadi.sim.adapters import build_controller

    result = run(free_space, _Exploding(build_controller(free_space), at=10))
    assert result.steps == 10
    assert result.error == "FloatingPointError: injected failure"
    summary = write_run(result, tmp_path, plots=True)
    assert summary["error"] == result.error and summary["steps"] == 10
    assert len(np.load(tmp_path / "log.npz")["t"]) == 10
    assert json.loads((tmp_path / "summary.json").read_text())["goal_reached"] is False
