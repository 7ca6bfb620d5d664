"""Slower past people (``avoidance.proximity_speed``, control/proximity.py): the speed
law, the QP's forward-speed row of each stage in every layout, the command limiter's
rows towards each person, and the closed loop, in Python and in C. Scenes are rotated and
offset."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from support import beside

from mpc_casadi.bench.problems import random_problem
from mpc_casadi.control import proximity
from mpc_casadi.perception.social import CREEP_SPEED, PERSONAL_ZONE
from mpc_casadi.problem.structure import NO_SPEED_LIMIT, MpcSettings, MpcStructure
from mpc_casadi.report import metrics
from mpc_casadi.report.summary import summarize
from mpc_casadi.sim import adapters
from mpc_casadi.sim.config import ScenarioError, scenario_from_dict
from mpc_casadi.sim.loop import run
from mpc_casadi.solvers import registry
from mpc_casadi.solvers.factory import FunctionMpc, make_problem
from mpc_casadi.solvers.opti import OptiMpc

LAW = proximity.ProximitySpeed()
V_TOP = 0.55
#: The law switched off: the thesis's controller.
OFF = {"enabled": False}
ROTATIONS = [(0.0, (0.0, 0.0)), (23.0, (2.0, -1.0)), (-140.0, (5.0, 5.0))]


def rotation(angle: float) -> np.ndarray:
    a = math.radians(angle)
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def test_the_speed_falls_linearly_with_the_gap_down_to_a_creep_at_contact():
    gaps = np.array([-0.2, 0.0, PERSONAL_ZONE / 2, PERSONAL_ZONE, 3.0])
    got = LAW.speed(gaps, V_TOP)
    want = [CREEP_SPEED, CREEP_SPEED, (CREEP_SPEED + V_TOP) / 2, V_TOP, V_TOP]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    # continuous: the neighbours of the zone's edge are within a hair of each other
    edge = LAW.speed(np.array([PERSONAL_ZONE - 1e-6, PERSONAL_ZONE + 1e-6]), V_TOP)
    assert abs(edge[1] - edge[0]) < 1e-6


def test_braking_floor_slows_by_a_share_of_the_limits_and_stops_at_zero():
    u = np.array([0.3, 0.2])
    floor = proximity.braking_floor(u, u, 20, 0.1, None)
    assert floor[0] == pytest.approx(np.hypot(*u) - 0.09)
    assert np.all(np.diff(floor) <= 0) and floor[-1] == 0.0
    # accelerating at 0.1 a step, the jerk limit 0.05 turns it into braking over steps
    jerk = proximity.braking_floor(u, u * (1 - 0.1 / np.hypot(*u)), 20, 0.1, 0.05)
    assert jerk[0] > np.hypot(*u) and np.all(jerk >= floor - 1e-12)


@pytest.mark.parametrize("angle, offset", ROTATIONS)
def test_stage_limits_and_approach_rows_turn_with_the_world(angle, offset):
    """The law depends on gaps and on the robot's own frame only: rotating and moving the
    whole scene changes nothing but the rows' direction."""
    rng = np.random.default_rng(7)
    axle = np.cumsum(rng.normal(0, 0.05, (21, 2)), axis=0)
    obs = np.column_stack([rng.uniform(-1.5, 1.5, (4, 2)), rng.normal(0, 0.5, (4, 2)),
                           np.full(4, 0.3)])
    rot = rotation(angle)
    moved_axle = axle @ rot.T + offset
    moved = np.column_stack([obs[:, :2] @ rot.T + offset, obs[:, 2:4] @ rot.T, obs[:, 4]])
    heading = rng.uniform(-np.pi, np.pi, 20)
    got = proximity.stage_limits(LAW, moved_axle, heading + math.radians(angle), moved, 0.2,
                                 0.4, V_TOP)
    want = proximity.stage_limits(LAW, axle, heading, obs, 0.2, 0.4, V_TOP)
    np.testing.assert_allclose(got, want, atol=1e-12)
    for bound in want:  # both ways in play, and some stage slowed
        assert np.any(bound < V_TOP)
    theta = 0.3
    rows, rhs = proximity.approach_rows(LAW, axle[0], theta, obs, 0.2, 0.4, V_TOP, 0.1, np.zeros(2))
    rows2, rhs2 = proximity.approach_rows(LAW, moved_axle[0], theta + math.radians(angle),
                                          moved, 0.2, 0.4, V_TOP, 0.1, np.zeros(2))
    assert len(rhs) >= 1
    np.testing.assert_allclose(rhs2, rhs, atol=1e-12)
    np.testing.assert_allclose(rows2, rows @ rot.T, atol=1e-12)


def test_someone_ahead_bounds_the_speed_ahead_and_someone_behind_the_speed_back():
    """Driving at v closes on someone at c v (c: the cosine to them): a person 0.3 m
    straight ahead bounds driving on by v(0.3), not backing away; one 60 degrees off by
    twice that; one behind bounds the reverse."""
    axle, theta = np.zeros((3, 2)), np.zeros(2)
    v = LAW.speed(0.3, V_TOP)
    for where, ahead, back in ((0.0, v, NO_SPEED_LIMIT), (60.0, 2 * v, NO_SPEED_LIMIT),
                               (180.0, NO_SPEED_LIMIT, v)):
        a = math.radians(where)
        obs = np.array([[math.cos(a), math.sin(a), 0.0, 0.0, 0.3]])  # gap 0.3
        got = proximity.stage_limits(LAW, axle, theta, obs, 0.2, 0.4, V_TOP)
        np.testing.assert_allclose(got[0], [ahead, ahead], rtol=1e-9)
        np.testing.assert_allclose(got[1], [back, back], rtol=1e-9)


def test_without_anyone_near_nothing_is_bounded():
    axle, theta = np.zeros((6, 2)), np.zeros(5)
    for bound in proximity.stage_limits(LAW, axle, theta, np.zeros((0, 5)), 0.2, 0.4, V_TOP):
        assert np.all(bound == NO_SPEED_LIMIT)
    far = np.array([[10.0, 0.0, 0.0, 0.0, 0.3]])
    ahead, _ = proximity.stage_limits(LAW, axle, theta, far, 0.2, 0.4, V_TOP)
    np.testing.assert_allclose(ahead, V_TOP)
    rows, rhs = proximity.approach_rows(LAW, np.zeros(2), 0.0, far, 0.2, 0.4, V_TOP, 0.1,
                                        np.zeros(2))
    assert rows.shape == (0, 2) and rhs.shape == (0,)


def speed_problem(seed: int, n: int, m: int, bound: float):
    data = random_problem(seed, n, m, violated=False, far=True)
    return replace(data, v_forward=np.full(n, bound), v_backward=np.full(n, bound))


def forward(data, u: np.ndarray) -> np.ndarray:
    return np.cos(data.theta) * u[:, 0] + np.sin(data.theta) * u[:, 1]


@pytest.mark.parametrize("solver, layout", [(s, lay) for s, lay in registry.pairs()
                                            if lay != "opti"])
def test_every_layout_keeps_the_forward_speed_row_of_each_stage_as_opti_does(solver, layout):
    """A reference far ahead asks for speed; a bound of 0.12 m/s on every stage binds, and
    each layout's answer agrees with the Opti form's (an interior-point or ADMM solver's
    to its own accuracy)."""
    n, m = 8, 2
    exact = registry.info(solver).exact_with_active_slack
    structure = MpcStructure(n, "linear", True, m, solver, layout=layout)
    low = FunctionMpc.of(make_problem(structure, layout))
    ref = OptiMpc(MpcStructure(n, "linear", True, m, "daqp"))
    settings = MpcSettings()
    binding = 0
    for seed in range(6):
        data = speed_problem(seed, n, m, 0.12)
        got, want = low.solve(settings, data), ref.solve(settings, data)
        assert got.success and want.success
        v = forward(data, got.u)
        tol = 1e-6 if exact else 1e-3
        assert np.all(np.abs(v) <= 0.12 + tol)
        binding += np.max(np.abs(v)) > 0.12 - 1e-3
        np.testing.assert_allclose(got.u, want.u, atol=1e-5 if exact else 2e-3, rtol=0)
        free = low.solve(settings, replace(data, v_forward=None, v_backward=None))
        assert free.success
        if np.max(np.abs(forward(data, free.u))) > 0.12 + 1e-3:
            assert not np.allclose(free.u, got.u, atol=1e-4)  # the row changed the answer
    assert binding >= 3


def towards_and_gaps(result) -> tuple[np.ndarray, np.ndarray]:
    """The axle's speed towards the person over each step k -> k+1, and the gap they
    leave after a step from k (the limiter's), for the one person of the scene."""
    log, tau = result.log, result.scenario.controller.tau
    centre = log["pose"][:, :2]
    w = np.diff(centre, axis=0) / tau
    person = log["obstacles"][:-1, 0]
    radius = result.scenario.robot.radius
    line = person[:, :2] - centre[:-1]
    dist = np.linalg.norm(line, axis=1)
    towards = np.einsum("ij,ij->i", w, line) / dist
    later = np.linalg.norm(person[:, :2] + tau * person[:, 2:4] - centre[:-1], axis=1)
    gap = np.minimum(dist, later) - person[:, 4] - radius
    return towards, gap


@pytest.mark.slow
@pytest.mark.parametrize("angle, offset", ROTATIONS)
def test_passing_someone_the_chair_slows_with_the_gap_and_keeps_out_of_reach(angle, offset):
    """With the law, the chair passes a standing person slower than v(g) towards them at
    every step, at no less clearance, and loses little time (27.8 s without)."""
    on = run(scenario_from_dict(beside(angle, offset)))
    off = run(scenario_from_dict(beside(angle, offset, proximity_speed=OFF)))
    s_on, s_off = summarize(on), summarize(off)
    assert s_on["goal_reached"] and s_on["min_clearance"] >= s_off["min_clearance"] - 0.01
    assert s_on["time_to_goal"] <= 1.15 * s_off["time_to_goal"]
    towards, gap = towards_and_gaps(on)
    near = gap < PERSONAL_ZONE
    assert near.any()
    assert np.all(towards[near] <= LAW.speed(gap[near], V_TOP) + 5e-3)


@pytest.mark.slow
@pytest.mark.parametrize("angle, offset", ROTATIONS)
def test_someone_stepping_out_meets_a_chair_that_does_not_drive_at_them(angle, offset):
    """The person steps across as the chair draws level: no contact, and the chair's
    speed towards them stays within v(g) (to the acceleration box's reach, 1 cm/s),
    never above what it is without the law (which exceeds v(g) by up to 0.12 m/s when
    the scene is turned)."""
    on = run(scenario_from_dict(beside(angle, offset, step_out=True)))
    off = run(scenario_from_dict(beside(angle, offset, step_out=True, proximity_speed=OFF)))
    assert summarize(on)["contacts"] == 0 and summarize(on)["goal_reached"]
    (towards, gap), (towards_off, gap_off) = towards_and_gaps(on), towards_and_gaps(off)
    near, near_off = gap < PERSONAL_ZONE, gap_off < PERSONAL_ZONE
    assert np.max(towards[near] - LAW.speed(gap[near], V_TOP)) <= 0.01
    assert np.max(towards[near]) <= np.max(towards_off[near_off]) + 1e-6


def test_the_limiter_keeps_the_speed_towards_someone_close_to_a_creep():
    """A command straight at a person 0.05 m away is cut to v(0.05) towards them, and
    one straight away from them is left alone."""
    sc = scenario_from_dict(beside(0.0, (0.0, 0.0)))
    ctl = adapters.build_controller(sc)
    person = np.array([[1.0, 0.0, 0.0, 0.0, 0.3]])
    pose = np.array([1.0 - 0.75, 0.0, 0.0])  # gap 0.05 ahead
    u_last = np.array([0.1, 0.0])
    rows = proximity.approach_rows(ctl.proximity_speed, pose[:2], 0.0, person, 0.2, 0.4,
                                   ctl._v_top, 0.1, np.zeros(2))
    cut, _ = ctl._limit(np.array([0.15, 0.0]), u_last, 0.0, u_last, rows)
    assert cut[0] == pytest.approx(LAW.speed(0.05, ctl._v_top), abs=1e-9)
    away, _ = ctl._limit(np.array([0.0, 0.0]), u_last, 0.0, u_last, rows)
    assert away[0] == pytest.approx(0.0, abs=1e-12)
    # out of reach within the acceleration box: the bound gives way to braking's best
    fast = np.array([0.4, 0.0])
    braked, conflict = ctl._limit(np.array([0.4, 0.0]), fast, 0.0, fast, rows)
    assert not conflict and braked[0] == pytest.approx(0.4 - sc.robot.a_max * 0.2, abs=2e-6)


@pytest.mark.parametrize("key, value", [("zone", 0.05), ("zone", 6.0), ("min_speed", 0.0),
                                        ("min_speed", 0.5), ("enabled", 1)])
def test_a_law_setting_outside_its_range_is_one_line(key, value):
    doc = beside(0.0, (0.0, 0.0), proximity_speed={key: value})
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(doc, "p.yaml")
    message = str(err.value)
    assert message.startswith(f"p.yaml: avoidance.proximity_speed.{key}: ")
    assert "\n" not in message


def test_contacts_are_judged_by_the_same_speed_the_law_bounds():
    """The law's creep is no faster than what the contact metric calls moving towards
    someone: a contact with the law in force is never the robot's driving into them."""
    assert CREEP_SPEED <= metrics.TOWARDS_SPEED
