"""A floor under a person's margin (``avoidance.person_clearance``, control/constraints.py):
margins that yield let the wheelchair through a door, never into someone's intimate zone.
The scenes are rotated and offset; the Python step and the C step agree."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from support import beside

from mpc_casadi.cli import main
from mpc_casadi.report.summary import summarize
from mpc_casadi.sim.config import scenario_from_dict
from mpc_casadi.sim.loop import run

ROTATIONS = [(0.0, (0.0, 0.0)), (23.0, (2.0, -1.0)), (-140.0, (5.0, 5.0))]


@pytest.mark.slow
@pytest.mark.parametrize("angle, offset", ROTATIONS)
@pytest.mark.parametrize("lateral", [0.91, 0.95, 0.99])
def test_passing_someone_standing_beside_the_path_keeps_out_of_their_intimate_zone(
        angle, offset, lateral):
    """Before: with margins that yield, passed at 0.25 m (0.21 m with the person at
    0.91 m), inside the intimate zone; time to goal 27.8 s, as with fixed margins."""
    s = summarize(run(scenario_from_dict(beside(angle, offset, lateral))))
    assert s["goal_reached"] and s["min_clearance"] >= 0.45
    assert s["time_to_goal"] <= 1.25 * 27.8


@pytest.mark.slow
def test_without_the_floor_the_margin_yields_into_the_intimate_zone():
    s = summarize(run(scenario_from_dict(beside(23.0, (2.0, -1.0), person_clearance=0.0))))
    assert s["min_clearance"] < 0.3


@pytest.mark.slow
@pytest.mark.parametrize("angle, offset", ROTATIONS)
def test_someone_stepping_towards_the_path_as_the_chair_draws_level_is_not_touched(
        angle, offset):
    """Before: with margins that yield, 3 contact steps, clearance -0.013 m and 6
    recoveries (along an axis); with fixed margins no contact."""
    s = summarize(run(scenario_from_dict(beside(angle, offset, step_out=True))))
    assert s["goal_reached"] and s["collisions"] == 0 and s["contacts"] == 0
    assert s["min_clearance"] > 0.0


@pytest.mark.slow
@pytest.mark.parametrize("step_out", [False, True])
def test_the_c_step_keeps_the_same_floor(step_out):
    py = run(scenario_from_dict(beside(23.0, (2.0, -1.0), step_out=step_out)))
    c = run(scenario_from_dict(beside(23.0, (2.0, -1.0), step_out=step_out, step="c")))
    assert np.allclose(py.log["u"], c.log["u"], atol=1e-9)
    assert summarize(py)["min_clearance"] == pytest.approx(summarize(c)["min_clearance"],
                                                           abs=1e-9)


@pytest.mark.parametrize("value", [-0.1, 2.5])
def test_a_person_clearance_out_of_range_is_one_line_and_exit_2(tmp_path, capsys, value):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(beside(0.0, (0.0, 0.0), person_clearance=value)))
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "avoidance.person_clearance" in err
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_a_goal_within_someones_floor_is_still_reached_by_both_steps():
    """A goal 0.92 m and 1.01 m from two people standing (CrowdNav seed 1112): inside
    their floors, so their margins still yield to it, in Python and in C alike."""
    doc = {"name": "between", "duration": 30.0, "robot": {"start": [0.0, 0.0, 1.5708]},
           "avoidance": {"anchor_points": False, "position_constraints": "plain"},
           "reference": {"waypoints": [[0.0, 0.0], [0.0, 4.0]], "speed": 0.45,
                         "goal_tolerance": 0.4},
           "obstacles": [{"position": [-0.88, 3.75]}, {"position": [1.0, 4.15]}]}
    py = run(scenario_from_dict(doc))
    c = run(scenario_from_dict({**doc, "controller": {"step": "c"}}))
    assert py.goal_reached and summarize(py)["collisions"] == 0
    assert np.allclose(py.log["u"], c.log["u"], atol=1e-9)
