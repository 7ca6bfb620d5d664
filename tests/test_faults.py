"""Faults injected while running (sim/faults.py): on every step of every run the command
is finite and within the wheel and acceleration limits, a blind controller slows to a stop
within the acceleration limit, the controller recovers and reaches the goal after the
faults end, and the log records every fault and what the controller did."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_casadi.control.controller import Outcome
from mpc_casadi.report.summary import summarize
from mpc_casadi.sim.config import scenario_from_dict
from mpc_casadi.sim.faults import FAULT_KINDS, Fault
from mpc_casadi.sim.loop import run

TAU = 0.2


def scene(obstacles: list[dict], anchor_points: bool = False, step: str = "python") -> dict:
    return {"name": "faults", "duration": 45.0, "robot": {"start": [0.0, 0.0, 0.0]},
            "controller": {"horizon": 10, "tau": TAU, "step": step},
            "reference": {"waypoints": [[0.0, 0.0], [5.0, 0.0]], "speed": 0.36},
            "avoidance": {"anchor_points": anchor_points},
            "obstacles": obstacles}


@st.composite
def crossing(draw) -> dict:
    """A pedestrian who crosses the reference and leaves it (not one that blocks it)."""
    x = draw(st.floats(1.0, 5.0))
    side = draw(st.sampled_from([-1.0, 1.0]))
    speed = draw(st.floats(0.4, 1.2))
    when = draw(st.floats(0.0, 15.0))  # when it crosses y = 0 [s]
    return {"position": [x, -side * speed * when], "velocity": [0.0, side * speed]}


faults = st.builds(
    Fault, kind=st.sampled_from(FAULT_KINDS), start=st.floats(0.4, 8.0),
    duration=st.floats(0.2, 4.0),
    offset=st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-0.8, 0.8)))


def check_invariants(result) -> None:
    log, sc = result.log, result.scenario
    rob = sc.robot
    u = log["u"]
    assert np.all(np.isfinite(u)) and np.all(np.isfinite(log["wheels_cmd"]))
    bound = max(rob.v_max, -rob.v_min) / rob.wheel_radius
    assert np.all(np.abs(log["wheels_cmd"]) <= bound * (1 + 1e-9))
    du_max = rob.a_max * sc.controller.tau
    du = np.abs(np.diff(np.vstack([np.zeros(2), u]), axis=0)).max(axis=1)
    kept = ~log["limit_conflict"]
    assert np.all(du[kept] <= du_max + 1e-9)
    # conflicts only where the heading the controller was given jumped
    jumps = {i for i, f in enumerate(result.faults) if f.kind == "localisation_jump"}
    for k in np.flatnonzero(log["limit_conflict"]):
        near = log["faults"][max(k - 1, 0):k + 1][:, sorted(jumps)]
        assert near.size and (near.any(axis=0) != near.all(axis=0)).any()


def check_log(result) -> None:
    log = result.log
    t = log["t"]
    for i, f in enumerate(result.faults):
        expected = (t >= f.start) & (t < f.start + f.duration)
        assert np.array_equal(log["faults"][:, i], expected)
    blind = log["outcome"] == Outcome.BLIND
    silent = [i for i, f in enumerate(result.faults) if f.kind == "sensor_silent"]
    assert np.array_equal(blind, log["faults"][:, silent].any(axis=1) if silent else
                          np.zeros_like(blind))


@given(obstacles=st.lists(crossing(), max_size=2), injected=st.lists(faults, min_size=1,
                                                                     max_size=2),
       anchor_points=st.booleans(), step=st.sampled_from(["python", "c"]))
@settings(max_examples=25, deadline=None)
@pytest.mark.slow
def test_every_step_of_every_faulty_run_keeps_the_limits_and_the_goal_is_reached(
        obstacles, injected, anchor_points, step):
    """With the Python or the C step, and the anchor-point generator (compiled with the C
    step) feeding it or not."""
    result = run(scenario_from_dict(scene(obstacles, anchor_points, step), "faults.yaml"),
                 faults=injected)
    assert result.error is None
    check_invariants(result)
    check_log(result)
    assert result.goal_reached


@pytest.mark.parametrize("start", [2.0, 5.0])
def test_a_blind_controller_slows_to_a_stop_within_the_acceleration_limit(start):
    sc = scenario_from_dict(scene([]), "faults.yaml")
    result = run(sc, faults=[Fault("sensor_silent", start, 6.0)])
    log = result.log
    blind = np.flatnonzero(log["outcome"] == Outcome.BLIND)
    assert len(blind) == 30
    du_max = sc.robot.a_max * TAU
    u = log["u"]
    before = u[blind[0] - 1]
    for k in blind:  # each component shrinks towards zero, by du_max at most
        assert np.all(np.abs(u[k]) <= np.abs(u[k - 1]) + 1e-12)
        assert np.all(np.abs(u[k] - u[k - 1]) <= du_max + 1e-12)
    stop = int(math.ceil(np.abs(before).max() / du_max))
    assert np.all(u[blind[stop:]] == 0.0)  # stopped, and stays stopped while blind
    assert result.goal_reached  # and goes on once it sees again


@pytest.mark.parametrize("kind", ["solver_failure", "solver_garbage", "library_failure"])
def test_solver_faults_fall_back_then_brake_and_recover(kind):
    result = run(scenario_from_dict(scene([]), "faults.yaml"),
                 faults=[Fault(kind, 3.0, 2.0)])
    s = summarize(result)
    assert s["faults"] == [{"kind": kind, "start": 3.0, "duration": 2.0, "steps": 10}]
    assert s["fallbacks"] == 5 and s["brakes"] == 5 and s["goal_reached"]
    check_invariants(result)


@pytest.mark.parametrize("step", ["python", "c"])
@pytest.mark.parametrize("anchor_points", [False, True])
def test_absurd_and_non_finite_tracks_never_reach_the_command(anchor_points, step):
    """Made-up tracks have no scenario index: the anchor points' record says -1 for them."""
    crosser = {"position": [2.5, -2.0], "velocity": [0.0, 0.5]}
    for kind in ("tracks_absurd", "tracks_nonfinite"):
        result = run(scenario_from_dict(scene([crosser], anchor_points, step), "faults.yaml"),
                     faults=[Fault(kind, 1.0, 3.0)])
        assert result.error is None and result.goal_reached
        check_invariants(result)
        if anchor_points:
            assert set(np.unique(result.log["anchor_obstacle"])) <= {-1, 0}


def test_a_scenario_file_declares_its_faults():
    doc = scene([]) | {"faults": [{"kind": "sensor_silent", "start": 1.0, "duration": 1.0},
                                  {"kind": "localisation_jump", "start": 2.0,
                                   "duration": 0.4, "offset": [0.2, 0.0, 0.1]}]}
    sc = scenario_from_dict(doc, "f.yaml")
    s = summarize(run(sc))
    assert [f["kind"] for f in s["faults"]] == ["sensor_silent", "localisation_jump"]
    assert s["blind_steps"] == 5 and [f["steps"] for f in s["faults"]] == [5, 2]


def test_mpc_casadi_run_injects_the_scenarios_solver_faults(tmp_path):
    """Baseline: the command line wraps the controller (sim/interrupt.py, Guarded) and the
    loop put its faulty backend on the wrapper, so `mpc-casadi run` never failed a solve."""
    import json

    import yaml

    from mpc_casadi.cli import main

    doc = scene([])
    doc["faults"] = [{"kind": "solver_failure", "start": 2.0, "duration": 1.0}]
    path = tmp_path / "faulty.yaml"
    path.write_text(yaml.safe_dump(doc))
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--no-plots"]) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["solver_failures"] == 5  # 1 s at tau = 0.2 s
