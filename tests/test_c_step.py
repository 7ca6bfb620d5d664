"""The whole controller step in C (control/c_step.py, codegen/controller.py) gives the
Python step's command (to 1e-9) and outcome on every step: of the six shipped scenarios,
and of drawn scenes with pedestrians, standing people, walls, a reference behind the
robot (turning on the spot) and injected faults. Each step both controllers get the same
inputs and the same state; the C controller's state must come out the same too."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support import SCENARIOS, twin_run

from mpc_casadi.control.c_step import CController, c_step_or_python
from mpc_casadi.control.controller import Outcome
from mpc_casadi.sim import adapters
from mpc_casadi.sim.config import scenario_from_dict
from mpc_casadi.sim.faults import FAULT_KINDS, Fault


@pytest.mark.slow
@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.yaml")), ids=lambda p: p.stem)
def test_the_c_step_is_the_python_step_on_every_shipped_scenario(path):
    from mpc_casadi.sim.config import load_scenario

    twin = twin_run(load_scenario(path))
    assert twin.steps > 100 and twin.differences == [] and twin.worst <= 1e-9


def scene(draw) -> dict:
    obstacles = [{"position": [draw(st.floats(0.5, 6.0)), draw(st.floats(-3.0, 3.0))],
                  "velocity": draw(st.sampled_from([[0.0, 0.0], [0.0, 0.8], [0.0, -0.6],
                                                    [-0.5, 0.0]]))}
                 for _ in range(draw(st.integers(0, 3)))]
    walls = [[[x, w], [x + draw(st.floats(0.5, 6.0)), w]]
             for x, w in draw(st.lists(st.tuples(st.floats(-1.0, 5.0),
                                                 st.sampled_from([-1.2, 1.0, 1.5])),
                                       max_size=2))]
    behind = draw(st.booleans())  # a reference behind the robot: it turns on the spot
    goal = [-3.0, 0.5] if behind else [6.0, draw(st.floats(-1.0, 1.0))]
    return {"name": "c_step", "duration": 8.0,
            "robot": {"start": [0.0, 0.0, draw(st.floats(-0.5, 0.5))]},
            "controller": {"horizon": draw(st.sampled_from([10, 20]))},
            "avoidance": {"margins_yield": draw(st.booleans()),
                          "position_constraints": draw(st.sampled_from(["plain", "none"]))},
            "reference": {"waypoints": [[0.0, 0.0], goal], "speed": 0.4},
            "obstacles": obstacles, "map": {"segments": walls}}


faults = st.lists(st.builds(Fault, kind=st.sampled_from(FAULT_KINDS), start=st.floats(0.2, 5.0),
                            duration=st.floats(0.2, 3.0),
                            offset=st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0),
                                             st.floats(-0.8, 0.8))), max_size=2)


@given(st.data(), faults)
@settings(max_examples=30)
def test_the_c_step_is_the_python_step_on_drawn_scenes_with_faults(data, injected):
    twin = twin_run(scenario_from_dict(scene(data.draw)), injected)
    assert twin.differences == [] and twin.worst <= 1e-9


def test_the_twin_runs_reach_every_outcome():
    """The comparison covers every branch of the step: a person standing where the robot
    starts (recovery), a failing solver (fallback, then braking), a silent sensor."""
    sc = scenario_from_dict({
        "name": "outcomes", "duration": 5.0, "robot": {"start": [0.0, 0.0, 0.0]},
        "reference": {"waypoints": [[0.0, 0.0], [4.0, 0.0]], "speed": 0.4},
        "obstacles": [{"position": [0.9, 0.3], "velocity": [0.0, 0.0]}]})
    twin = twin_run(sc, [Fault("solver_failure", 1.0, 2.0), Fault("sensor_silent", 3.6, 0.4)])
    # HOLD is a node's watchdog braking, never a step's outcome
    assert twin.outcomes == set(Outcome) - {Outcome.HOLD} and twin.differences == []


def test_a_controller_the_c_step_does_not_cover_runs_in_python_with_one_line():
    sc = scenario_from_dict({"name": "no_velocity", "duration": 1.0,
                             "controller": {"velocity_constraints": "none"},
                             "reference": {"waypoints": [[0, 0], [1, 0]], "speed": 0.3}})
    python = adapters.build_controller(sc, notify=lambda _: None)
    lines = []
    assert c_step_or_python(python, lines.append) is python
    assert lines == ["C step unavailable: the C step checks linear velocity constraints "
                     "only, not 'none'; running the Python step"]


def test_a_copy_of_a_c_controller_shares_its_qp_and_steps_alike():
    sc = scenario_from_dict({"name": "copy", "duration": 1.0,
                             "reference": {"waypoints": [[0, 0], [2, 0]], "speed": 0.3}})
    c = adapters.build_controller(sc, notify=lambda _: None)  # the C step, the default
    assert isinstance(c, CController)
    twin = copy.copy(c)
    assert twin._slot is c._slot
    out, _ = twin.step(c.initial_state(), np.zeros(3), np.array([0.2, 0.0]),
                       np.tile([1.0, 0.0], (21, 1)), np.zeros((0, 5)), np.zeros((0, 2, 2)))
    assert out.outcome == Outcome.SOLVED and np.all(np.isfinite(out.u))


@pytest.mark.slow
def test_without_acceleration_constraints_the_c_limiter_drops_the_box_as_python_does():
    import yaml

    doc = yaml.safe_load((SCENARIOS / "thesis_5_3_wall.yaml").read_text())
    doc["controller"]["acceleration_constraints"] = False
    twin = twin_run(scenario_from_dict(doc, "no acceleration constraints"))
    assert twin.differences == [] and twin.worst <= 1e-9
    # the box is gone: the first command is far beyond a_max tau from standing still
    first, _ = twin.c.step(twin.c.initial_state(), np.zeros(3), np.array([0.2, 0.0]),
                           np.tile([4.0, -0.6], (16, 1)), np.zeros((0, 5)),
                           np.zeros((0, 2, 2)))
    assert np.linalg.norm(first.u) > 2 * twin.c.settings.du_max


def test_the_c_controller_brakes_for_a_nodes_watchdogs_as_the_python_one():
    doc = {"name": "brake", "controller": {"step": "c"},
           "reference": {"waypoints": [[0, 0], [5, 0]]}}
    ctrl = adapters.build_controller(scenario_from_dict(doc, "brake"), notify=lambda _: None)
    assert isinstance(ctrl, CController)
    state = ctrl.initial_state()
    state = type(state)(state.plan, np.array([0.4, 0.0]))
    c, c_next = ctrl.brake(state, np.zeros(3), np.array([0.2, 0.0]))
    py, py_next = ctrl.python.brake(state, np.zeros(3), np.array([0.2, 0.0]))
    assert c.outcome == Outcome.HOLD and np.array_equal(c.u, py.u)
    assert np.allclose(c.u, [0.4 - ctrl.settings.du_max, 0.0])
    assert np.array_equal(c_next.plan, py_next.plan)
