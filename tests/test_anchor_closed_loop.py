"""Anchor points in the closed loop: the log, the plots, the benchmark, thesis 5.5-5.7."""

import csv

import numpy as np
import pytest
from PIL import Image

from mpc_casadi.anchor import window
from mpc_casadi.anchor.loop import LOG_SAMPLES
from mpc_casadi.bench import avoidance as bench
from mpc_casadi.cli import main
from mpc_casadi.report.summary import summarize
from mpc_casadi.sim.config import scenario_from_dict
from mpc_casadi.sim.loop import run

CROSSING = {
    "name": "crossing",
    "duration": 8.0,
    "robot": {"start": [0.0, 0.0, 0.7853981633974483]},
    "avoidance": {"anchor_points": True, "position_constraints": "none"},
    "reference": {"waypoints": [[0.0, 0.0], [15.0, 15.0]], "speed": 0.36},
    "obstacles": [{"position": [-1.0, 11.0], "velocity": [0.3, -0.4], "radius": 0.3},
                  {"position": [30.0, 30.0], "velocity": [0.0, -1.0], "radius": 0.3}],
}


@pytest.mark.slow
def test_the_mpc_tracks_t_new_and_the_log_stays_rectangular():
    res = run(scenario_from_dict(CROSSING))
    log, n = res.log, res.scenario.controller.horizon
    assert res.error is None and res.steps == 40
    assert log["anchor_t_new"].shape == (40, LOG_SAMPLES, 2)
    assert log["anchor_t_ref"].shape == (40, LOG_SAMPLES, 2)
    for key in ("anchor_point", "start_point", "finish_point", "merging_point",
                "reference_point"):
        assert log[f"anchor_{key}"].shape == (40, 2, 2)
    assert log["anchor_obstacle"].shape == (40, 2) and log["anchor_merging_target"].shape == (
        40, 2)
    # The first pedestrian (in range, crossing) is avoided; the far one is not seen.
    assert set(np.unique(log["anchor_obstacle"])) == {-1, 0}
    for k in range(res.steps):
        assert np.allclose(log["ref_window"][k], window(log["anchor_t_new"][k], n))
    # While avoiding, T_new starts at the tracked point P.
    active = np.flatnonzero(log["anchor_obstacle"][:, 0] == 0)
    assert len(active) > 0
    assert np.allclose(log["anchor_t_new"][active, 0], log["p"][active])


@pytest.mark.slow
def test_without_anchor_points_the_log_has_no_anchor_records():
    data = dict(CROSSING, duration=1.0, avoidance={"anchor_points": False})
    res = run(scenario_from_dict(data))
    assert not any(k.startswith("anchor_") for k in res.log)


@pytest.mark.slow
def test_cli_writes_avoidance_plots_and_animation(tmp_path):
    import yaml

    path = tmp_path / "crossing.yaml"
    path.write_text(yaml.safe_dump(dict(CROSSING, duration=2.0)))
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--animate"]) == 0
    for name in ("avoidance.png", "clearance.png", "animation.gif", "summary.json"):
        assert (out / name).is_file()
    with Image.open(out / "animation.gif") as gif:
        assert gif.n_frames == 5  # 10 steps, every second one


@pytest.mark.slow
def test_bench_avoidance_quick_writes_the_spec_columns(tmp_path):
    bench.main(tmp_path, quick=True)
    with open(tmp_path / "avoidance.csv") as f:
        rows = list(csv.DictReader(f))
    spec = ["scenario", "method", "collisions", "min_clearance", "time_to_goal",
            "path_length", "tracking_rmse"]
    assert list(rows[0])[:7] == spec
    assert {r["method"] for r in rows} == {"position_constraints", "anchor"}
    assert (tmp_path / "avoidance.md").read_text().startswith("| scenario | method |")
    assert (tmp_path / "thesis_5_5_crossing_clearance.png").is_file()


# The thesis's results (Sections 5.5-5.7), a few seconds per run. ----------------------

def _run(thesis, name, method, speed=None, duration=None):
    res = run(bench.variant(thesis(name), method, duration, speed))
    assert res.error is None
    return res, summarize(res)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["anchor", "anchor+constraints"])
@pytest.mark.parametrize("name", ["thesis_5_5_crossing", "thesis_5_6_fast_crossing",
                                  "thesis_5_7_three", "thesis_5_7_opposite"])
def test_anchor_points_keep_the_safety_distance_and_return(thesis, name, method):
    res, s = _run(thesis, name, method)
    margin = res.scenario.avoidance.safety_distance
    assert s["collisions"] == 0
    assert s["min_clearance"] >= margin
    assert s["goal_reached"]
    assert bench.final_path_error(res) < 0.1  # back on the original path
    assert s["final_tracking_error"] < 0.1  # and at its end, though late by the detour


@pytest.mark.slow
@pytest.mark.parametrize("name", ["thesis_5_5_crossing", "thesis_5_6_fast_crossing",
                                  "thesis_5_7_three", "thesis_5_7_opposite"])
def test_where_the_reference_collides_the_generator_avoids(thesis, name):
    _, without = _run(thesis, name, "none")
    assert without["collisions"] > 0  # the reference itself runs into the pedestrian
    res, _ = _run(thesis, name, "anchor")
    assert np.any(res.log["anchor_obstacle"] == 0)


@pytest.mark.slow
def test_one_avoidance_merges_into_another(thesis):
    # 5.7-three: the third pedestrian's avoidance merges into the second's (Fig. 5.41-5.42).
    res, s = _run(thesis, "thesis_5_7_three", "anchor")
    assert s["collisions"] == 0 and s["min_clearance"] >= 0.3
    assert s["goal_reached"] and bench.final_path_error(res) < 0.1
    avoided = res.log["anchor_obstacle"]
    # The third's avoidance takes over from the second's with no step back on the path
    # between: T_new avoids the second at that step or the one before (one step of both
    # at once before the jerk rows turned with the heading, a hand-over since) ...
    k = int(np.flatnonzero(np.any(avoided == 2, axis=1))[0])
    assert np.any(avoided[k] == 1) or np.any(avoided[k - 1] == 1)
    # ... with the third's avoidance starting at the robot (GetClosestRefPoint).
    third = int(np.flatnonzero(avoided[k] == 2)[0])
    assert np.allclose(res.log["anchor_reference_point"][k, third], res.log["p"][k])
