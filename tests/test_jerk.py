"""The jerk bound (``controller.jerk_limit``, docs/algorithm.md "Jerk constraints"): rows
|R(theta(k+i)) (u(k+i) - 2 u(k+i-1) + u(k+i-2))| <= j_max tau^2 per component along and
across the predicted heading in every layout, the same
answer in each as in the Opti reference form, compiled as in-process; the command limiter
of the Python step and of its C mirror keep it too; and in closed loop the thesis
scenarios keep it at (about) today's times to goal."""

from __future__ import annotations

from dataclasses import replace
from functools import cache

import numpy as np
import pytest
import yaml
from hypothesis import assume, given, settings
from support import (
    SCENARIOS,
    SETTINGS,
    TOL,
    assert_agrees_or_is_better,
    problems,
    twin_run,
    violation_tol,
)

from mpc_casadi.bench.problems import random_problem, violation_and_cost
from mpc_casadi.codegen import cached_solver
from mpc_casadi.control.controller import Outcome
from mpc_casadi.problem.structure import MpcStructure
from mpc_casadi.report.summary import summarize
from mpc_casadi.sim import adapters
from mpc_casadi.sim.config import JERK_LIMIT, ScenarioError, load_scenario, scenario_from_dict
from mpc_casadi.sim.faults import Fault
from mpc_casadi.sim.loop import run
from mpc_casadi.solvers import registry
from mpc_casadi.solvers.factory import FunctionMpc, in_process, make_problem
from mpc_casadi.solvers.opti import OptiMpc

LOW_LEVEL = [(s, lay) for s, lay in registry.pairs() if lay != "opti"]


def structure(n: int, m: int, solver: str = "daqp", layout: str = "auto", accel: bool = True
              ) -> MpcStructure:
    return MpcStructure(n, "linear", accel, m, solver, layout=layout, jerk_constraints=True)


@cache
def opti(n: int, m: int, accel: bool = True) -> OptiMpc:
    return OptiMpc(structure(n, m, accel=accel))


@cache
def low_level(n: int, m: int, solver: str, layout: str, accel: bool = True) -> FunctionMpc:
    return FunctionMpc.of(make_problem(structure(n, m, solver, accel=accel), layout))


def in_robot_frame(ddu: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Second differences (K, 2) along and across the headings theta (K,) [rad]."""
    c, s = np.cos(theta), np.sin(theta)
    return np.column_stack([c * ddu[:, 0] + s * ddu[:, 1], c * ddu[:, 1] - s * ddu[:, 0]])


def second_differences(data, u: np.ndarray) -> np.ndarray:
    """What the jerk rows bound: along and across each stage's predicted heading."""
    seq = np.vstack([data.u_last2, data.u_last, u])
    return in_robot_frame(seq[2:] - 2 * seq[1:-1] + seq[:-2], data.theta)


def jerk_problem(problem: dict):
    return random_problem(**problem, jerk=True)


@pytest.mark.parametrize("solver,layout", LOW_LEVEL)
@given(problem=problems)
@settings(max_examples=25)
def test_every_layout_with_the_jerk_rows_agrees_with_the_opti_reference(solver, layout,
                                                                       problem):
    entry = registry.info(solver)
    assume(entry.exact_with_active_slack or not problem["violated"])
    data = jerk_problem(problem)
    n, m = problem["n"], problem["m"]
    got = low_level(n, m, solver, layout).solve(SETTINGS, data)
    assert got.success
    viol, cost = violation_and_cost(data, got, SETTINGS, jerk=True)
    assert viol <= (TOL if layout == "positions" else violation_tol(got.slack))
    ref = opti(n, m).solve(SETTINGS, data)
    if not ref.success:
        return
    viol_ref, cost_ref = violation_and_cost(data, ref, SETTINGS, jerk=True)
    if entry.exact_with_active_slack:
        assert_agrees_or_is_better(got, ref, viol, cost, viol_ref, cost_ref)
    else:
        assert cost <= cost_ref * (1 + 1e-8) + 1e-12
        np.testing.assert_allclose(got.u[0], ref.u[0], atol=1e-5, rtol=0)


def test_the_jerk_rows_bind_on_the_random_steps_and_change_the_answer():
    """The parity above is about rows that matter: on most drawn steps the reference form's
    answer has a jerk row active, and the answer without the rows breaks them."""
    n, m = 6, 2
    plain = OptiMpc(MpcStructure(n, "linear", True, m, "daqp"))
    active = broken = 0
    for seed in range(20):
        data = random_problem(seed, n, m, violated=False, far=seed % 2 == 0, jerk=True)
        with_rows, without = opti(n, m).solve(SETTINGS, data), plain.solve(SETTINGS, data)
        assert with_rows.success and without.success
        worst = np.abs(second_differences(data, with_rows.u)).max()
        assert worst <= SETTINGS.ddu_max + TOL
        active += worst > SETTINGS.ddu_max - 1e-6
        broken += np.abs(second_differences(data, without.u)).max() > SETTINGS.ddu_max + 1e-6
    assert active >= 10 and broken >= 10


@pytest.mark.parametrize("layout", ["positions", "condensed"])
@given(problem=problems)
@settings(max_examples=15)
def test_the_layouts_agree_without_acceleration_rows_too(layout, problem):
    """The jerk rows need no acceleration rows in the QP (the condensed layout's variables
    are then the inputs, not their increments)."""
    data = jerk_problem(problem)
    n, m = problem["n"], problem["m"]
    got = low_level(n, m, "daqp", layout, accel=False).solve(SETTINGS, data)
    ref = opti(n, m, accel=False).solve(SETTINGS, data)
    assert got.success
    if ref.success:
        assert_agrees_or_is_better(got, ref, *violation_and_cost(data, got, SETTINGS, False,
                                                                 jerk=True),
                                   *violation_and_cost(data, ref, SETTINGS, False, jerk=True))


@pytest.mark.parametrize("layout", ["positions", "condensed"])
def test_the_generated_jerk_rows_are_those_in_process_and_j_max_is_a_runtime_input(
        layout, tmp_path):
    n, m = 5, 2
    compiled = cached_solver(structure(n, m, layout=layout), tmp_path, lambda _: None)
    same = in_process(structure(n, m, layout=layout))
    tighter = replace(SETTINGS, ddu_max=0.3 * SETTINGS.ddu_max)  # the same library
    for seed in range(6):
        data = random_problem(seed, n, m, violated=seed % 2 == 0, far=seed % 3 == 0,
                              jerk=True)
        for st in (SETTINGS, tighter):
            a, b = compiled.solve(st, data), same.solve(st, data)
            assert a.success and b.success
            np.testing.assert_allclose(a.u[0], b.u[0], atol=1e-9, rtol=0)
            assert np.abs(second_differences(data, a.u)).max() <= st.ddu_max + TOL


def scenario_with(path, **controller):
    doc = yaml.safe_load(path.read_text())
    doc.setdefault("controller", {}).update(controller)
    return scenario_from_dict(doc, path.name)


@pytest.mark.slow
def test_the_c_limiter_keeps_the_jerk_box_as_the_python_one_does():
    """Braking after failed solves goes through the command limiter alone: with j_max =
    1 m/s^3 (0.04 m/s a step) the jerk box binds there, and the C step commands what the
    Python step does, its state (the last two inputs) included (test_c_step.Twin)."""
    sc = scenario_with(SCENARIOS / "thesis_5_5_crossing.yaml", jerk_limit=1.0)
    sc = replace(sc, duration=12.0)
    twin = twin_run(sc, [Fault("solver_failure", 4.0, 3.0)])
    assert twin.differences == [] and twin.worst <= 1e-9
    assert Outcome.BRAKE in twin.outcomes
    result = run(sc, adapters.build_controller(sc, notify=lambda _: None),
                 faults=[Fault("solver_failure", 4.0, 3.0)])
    u = np.vstack([np.zeros((2, 2)), result.log["u"]])
    ddu = np.abs(in_robot_frame(u[2:] - 2 * u[1:-1] + u[:-2], result.log["pose"][:, 2])
                 ).max(axis=1)
    braking = result.log["outcome"] == Outcome.BRAKE
    ddu_max = 1.0 * sc.controller.tau ** 2
    assert np.all(ddu <= ddu_max + 1e-12)
    assert np.sum(braking & (ddu > ddu_max - 1e-12)) >= 2  # the box shaped the braking


#: Today's thesis runs, before the jerk bound (Python step, compiled DAQP): time to goal
#: [s], smallest clearance [m] (walls for 5.3, people otherwise), peak jerk of P along or
#: across the heading [m/s^3] (``jerk_limit: null``, the rest of today's settings).
BEFORE = {"thesis_5_3_wall": (22.2, 0.5001, 2.62), "thesis_5_5_crossing": (62.6, 0.7029, 5.37),
          "thesis_5_6_fast_crossing": (60.8, 0.7196, 3.54),
          "thesis_5_7_opposite": (56.8, 0.7562, 4.49), "thesis_5_7_three": (76.4, 0.7448, 4.85)}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(BEFORE))
def test_the_thesis_scenarios_keep_the_jerk_bound_at_todays_times(name):
    """Along and across the heading the jerk of P stays within j_max (what the rows bound);
    its Euclidean
    norm within sqrt(2) j_max. Times to goal within 10 % of today's (BEFORE), clearance
    within 2 cm (the bound's cost: 1.9 cm on 5.7 with three people, docs/algorithm.md)."""
    sc = load_scenario(SCENARIOS / f"{name}.yaml")
    assert sc.controller.jerk_limit == JERK_LIMIT
    s = summarize(run(sc, adapters.build_controller(sc, notify=lambda _: None)))
    time, clearance, _ = BEFORE[name]
    assert s["goal_reached"] and s["collisions"] == 0 and s["limit_conflicts"] == 0
    assert s["jerk_limit"] == JERK_LIMIT
    assert s["max_jerk"] <= JERK_LIMIT * (1 + 1e-9)
    assert s["max_jerk_p"] <= np.sqrt(2) * JERK_LIMIT * (1 + 1e-9)
    assert abs(s["time_to_goal"] - time) <= 0.1 * time
    got = s["min_wall_clearance"] if name == "thesis_5_3_wall" else s["min_clearance"]
    assert got >= clearance - 0.02


@pytest.mark.slow
def test_without_the_bound_the_crossing_is_todays():
    """``jerk_limit: null`` is today's controller: the crossing's time and its peak jerk
    of 5.4 m/s^3 (a_max reversed within a step), beyond the default bound."""
    sc = scenario_with(SCENARIOS / "thesis_5_5_crossing.yaml", jerk_limit=None)
    sc = replace(sc, avoidance=replace(sc.avoidance, proximity_speed=replace(
        sc.avoidance.proximity_speed, enabled=False)))  # nor slower past people
    assert not adapters.structure(sc).jerk_constraints
    s = summarize(run(sc, adapters.build_controller(sc, notify=lambda _: None)))
    time, clearance, peak = BEFORE["thesis_5_5_crossing"]
    assert s["time_to_goal"] == pytest.approx(time) and s["jerk_limit"] is None
    assert s["min_clearance"] == pytest.approx(clearance, abs=1e-4)
    assert s["max_jerk"] == pytest.approx(peak, abs=0.01) and s["max_jerk"] > JERK_LIMIT


@pytest.mark.parametrize("value", [0.1, 2e4, "3", True])
def test_a_jerk_limit_outside_its_range_is_one_line(value):
    doc = {"name": "j", "reference": {"waypoints": [[0, 0], [1, 0]]},
           "controller": {"jerk_limit": value}}
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(doc, "j.yaml")
    message = str(err.value)
    assert message.startswith("j.yaml: controller.jerk_limit: ") and "\n" not in message


def test_without_acceleration_constraints_there_is_no_jerk_bound_either():
    doc = {"name": "j", "reference": {"waypoints": [[0, 0], [1, 0]]},
           "controller": {"acceleration_constraints": False}}
    assert not adapters.structure(scenario_from_dict(doc, "j.yaml")).jerk_constraints
