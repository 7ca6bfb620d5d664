"""What several test modules share: the shipped scenarios, a skip naming the 'crowds'
extra, the solver parity helpers, the twin of the Python and the C controller step, and
drawn anchor-point scenes.

One module, imported by the tests as ``support`` (pytest puts tests/ on the path); test
modules never import each other or conftest.py.
"""

from __future__ import annotations

import dataclasses
import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import strategies as st

from mpc_casadi.anchor import AnchorParams
from mpc_casadi.base.model import wheel_matrix
from mpc_casadi.bench import problems as problems_
from mpc_casadi.control.c_step import CController
from mpc_casadi.problem.structure import MpcSettings, MpcStructure, StepData
from mpc_casadi.sim import adapters
from mpc_casadi.sim.loop import run
from mpc_casadi.sim.pedestrian_config import EXTRA_MODULES
from mpc_casadi.solvers.factory import FunctionMpc, make_problem
from mpc_casadi.solvers.opti import OptiMpc

#: The shipped scenarios (scenarios/ at the repository root).
SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def rotation(angle: float) -> np.ndarray:
    """The 2-D rotation by ``angle`` [deg], to turn a scene's world."""
    a = math.radians(angle)
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def needs_models(*models: str) -> None:
    """Skip the calling test, naming the extra, if a pedestrian model it walks is not
    installed (ORCA and the social force model: the 'crowds' extra)."""
    for model in models:
        if model in EXTRA_MODULES:
            module, dist = EXTRA_MODULES[model]
            pytest.importorskip(module, reason=f"needs the 'crowds' extra ({dist})")


# Solver parity (tests/test_stagewise.py, test_registry.py, test_codegen.py, test_jerk.py).
# Problems are built so that they are feasible, and (by the ``violated`` slots) so that the
# slacks must be active, and (by a far reference) so that the wheel-speed bounds are.

SETTINGS = MpcSettings()
TOL = 1e-6
#: How far DAQP's answers miss a constraint when a slack is active: with s_p = 1e9 the dual
#: system is ill-conditioned (7e-5 seen on an acceleration row, in-process and compiled
#: alike, in both DAQP layouts; docs/codegen.md). With inactive slacks: TOL.
ACTIVE_SLACK_TOL = 1e-4


def violation_tol(slack: np.ndarray) -> float:
    return ACTIVE_SLACK_TOL if np.any(slack > TOL) else TOL


@cache
def opti(n: int, m: int, accel: bool = True, velocity: str = "linear") -> OptiMpc:
    return OptiMpc(MpcStructure(n, velocity, accel, m, "daqp"))


@cache
def lowlevel(n: int, m: int, solver: str, layout: str | None, accel: bool = True,
             velocity: str = "linear") -> FunctionMpc:
    """The in-process step of a low-level layout (None: the solver's compiled default)."""
    return FunctionMpc.of(make_problem(MpcStructure(n, velocity, accel, m, solver), layout))


def wheel_bound_active(data: StepData, u: np.ndarray) -> bool:
    s = SETTINGS
    w = np.einsum("nij,nj->ni", wheel_matrix(data.theta, s.epsilon, s.wheel_radius,
                                             s.wheel_distance), u)
    return bool(np.any(np.abs(w) > s.omega_max - 1e-6))


problems = st.builds(
    dict, seed=st.integers(0, 2**32 - 1), n=st.integers(2, 8), m=st.integers(0, 3),
    violated=st.booleans(), far=st.booleans())


def violation_and_cost(data: StepData, res, accel: bool = True,
                       velocity: str = "linear") -> tuple[float, float]:
    return problems_.violation_and_cost(data, res, SETTINGS, accel, velocity)


def assert_agrees_or_is_better(got, ref, viol, cost, viol_ref, cost_ref) -> None:
    """The first inputs agree, or the reference's answer is the worse one: it misses the
    constraints, or ours meets them at a lower cost (DAQP's answer on the sparse and Opti
    forms can stop short of the optimum when a slack is active)."""
    tol = 1e-5 if np.any(ref.slack > 1e-6) else TOL
    if np.max(np.abs(got.u[0] - ref.u[0])) <= tol:
        return
    # With an active slack (s_p = 1e9) inputs can differ beyond 1e-5 at costs equal to the
    # solvers' relative accuracy: then ours must be no worse than that (seen: 7e-6).
    assert viol_ref > TOL or (viol <= violation_tol(got.slack)
                              and cost < cost_ref * (1 + 1e-5))



# The Python and the C controller step side by side (tests/test_c_step.py, test_jerk.py).

def python_step(scenario):
    """``scenario`` with ``controller.step: python``: for what tests the Python step (the
    default is the C step)."""
    return dataclasses.replace(scenario, controller=dataclasses.replace(scenario.controller,
                                                                        step="python"))


class Twin:
    """Steps the Python and the C controller on the same inputs and state; records how far
    apart they came out. The run goes on with the Python step's answer."""

    def __init__(self, python):
        self.python, self.c = python, CController(python)
        self.structure = python.structure
        self.steps, self.worst, self.differences, self.outcomes = 0, 0.0, [], set()

    @property
    def backend(self):
        return self.python.backend

    @backend.setter
    def backend(self, value):  # the loop's fault injection: into both
        self.python.backend = self.c.backend = value

    def initial_state(self):
        return self.python.initial_state()

    def step(self, state, *args):
        py, py_next = self.python.step(state, *args)
        c, c_next = self.c.step(state, *args)
        self.steps += 1
        self.outcomes.add(py.outcome)
        self.worst = max(self.worst, float(np.max(np.abs(py.u - c.u))))
        same = (py.outcome == c.outcome and np.allclose(py.u, c.u, rtol=0, atol=1e-9)
                and np.allclose(py.wheels, c.wheels, rtol=0, atol=1e-8)
                and py.limit_conflict == c.limit_conflict and py.turning == c.turning
                and np.allclose(py_next.plan, c_next.plan, rtol=0, atol=1e-9)
                and np.array_equal(py_next.u_last2, c_next.u_last2)
                and (py_next.failures, py_next.turning, py_next.turn_blocked)
                == (c_next.failures, c_next.turning, c_next.turn_blocked)
                and np.array_equal(py.planes.source, c.planes.source)
                and np.allclose(py.planes.l, c.planes.l, rtol=0, atol=1e-9)
                and np.allclose(py.planes.dl, c.planes.dl, rtol=0, atol=1e-9))
        if not same:
            self.differences.append((self.steps, py.outcome, c.outcome, py.u, c.u))
        return py, py_next


def twin_run(scenario, faults=None) -> Twin:
    twin = Twin(adapters.build_controller(python_step(scenario), notify=lambda _: None))
    result = run(scenario, twin, faults=faults)
    assert result.error is None
    return twin



# Drawn anchor-point scenes (tests/test_anchor_c.py).

PARAMS = AnchorParams(tau=0.2, speed=0.45, robot_radius=0.4, safety_distance=0.3,
                      point_offset=0.2)


def scene(seed: int, n_points: int, n_obs: int, broken: bool, n_walls: int):
    """A bent reference of ``n_points`` samples and ``n_obs`` pedestrians, most of them on
    a collision course with it (they would meet it at one of its samples at that sample's
    time), standing and slow ones among them; a broken track; random walls."""
    rng = np.random.default_rng(seed)
    t = PARAMS.tau * np.arange(n_points)
    heading = rng.uniform(-np.pi, np.pi) + rng.uniform(0, 0.5) * np.sin(t / 10.0)
    step = PARAMS.speed * PARAMS.tau * np.stack([np.cos(heading), np.sin(heading)], -1)
    ref = np.concatenate([[[0.0, 0.0]], np.cumsum(step[:-1], axis=0)])
    hit = rng.integers(0, n_points, n_obs)
    angle = rng.uniform(0, 2 * np.pi, n_obs)
    speed = rng.choice([0.0, 0.1, 0.5, 1.0, 1.3], n_obs)
    vel = speed[:, None] * np.stack([np.cos(angle), np.sin(angle)], -1)
    pos = ref[hit] - vel * (PARAMS.tau * hit)[:, None] + rng.normal(0, 0.3, (n_obs, 2))
    obs = np.column_stack([pos, vel, rng.uniform(0.2, 0.4, n_obs)])
    if n_obs and broken:
        obs[rng.integers(n_obs)] = np.nan
    walls = rng.uniform(-8, 8, (n_walls, 2, 2))
    return ref, ref[0] + rng.normal(0, 0.2, 2), obs, walls


scenes = st.builds(scene, st.integers(0, 2**32 - 1), st.integers(20, 300), st.integers(0, 10),
                   st.booleans(), st.sampled_from([0, 0, 1, 4]))


def beside(angle: float, offset, lateral: float = 0.95, step_out: bool = False,
           step: str = "python", **avoidance) -> dict:
    """A straight reference at 0.36 m/s past a person standing ``lateral`` m from the line
    P follows (robot 0.4 m, person 0.3 m, plain constraints); ``step_out``: the person
    walks across it at 0.4 m/s from 14 s, as the chair draws level. Rotated by ``angle``
    [deg], moved by ``offset``; ``avoidance``: more of that section."""
    a = math.radians(angle)
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])

    def at(x, y):
        return (rot @ np.array([x, y]) + offset).tolist()

    person = {"position": at(6.0, lateral)}
    if step_out:
        person |= {"velocity": (rot @ np.array([0.0, -0.4])).tolist(), "stop_at": 0.0,
                   "stop_for": 14.0}
    return {"name": "beside", "duration": 50.0, "robot": {"start": [*at(0.0, 0.0), a]},
            "controller": {"step": step},
            "avoidance": {"anchor_points": False, "position_constraints": "plain",
                          **avoidance},
            "reference": {"waypoints": [at(0.0, 0.0), at(12.0, 0.0)], "speed": 0.36},
            "obstacles": [person]}
