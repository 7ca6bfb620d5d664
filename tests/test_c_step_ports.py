"""The C step's socially-compliant half-planes, its held obstacle prediction and its brake
against the Python's (control/constraints.py, perception/social.py, Controller.brake).

Scenes are turned and moved off the origin (no axis-aligned luck) and drawn: people
crossing and standing beside the reference, either passing side. Each step the C and the
Python step get the same inputs and state; besides the command (to :data:`TOL`) and the
outcome, the rows themselves must agree: every slot's h, l and Delta l (to :data:`TOL`).
A third controller, the Python step with the other setting (tangents, or constant
velocity), shows that the rows bind: its command differs on some step, and an obstacle's
row is active in the plan. The brake is compared C against Python on drawn states.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support import Twin, python_step

from mpc_casadi.control.c_step import CController
from mpc_casadi.control.constraints import INACTIVE
from mpc_casadi.control.controller import ControllerState, Outcome
from mpc_casadi.sim import adapters
from mpc_casadi.sim.config import scenario_from_dict
from mpc_casadi.sim.loop import run

#: How far the C's commands, wheel speeds, rows and margins may be from the Python's [m/s,
#: rad/s, m]. The C does each operation in the Python's order, but NumPy's sin, cos and
#: arctan2 need not round as the C library's do, so bit identity is not asked for: seen
#: on these scenes, social commands within 3.7e-15 and rows within 1.3e-15, held rows
#: exact and commands within 1.7e-16, the brake within 1.6e-15 (docs/codegen.md). 1e-9
#: leaves room for rounding carried through the QP, not for another formula: the other
#: setting moves the command by more than 1e-3.
TOL = 1e-9


def turned(p, angle: float, offset) -> list[float]:
    c, s = math.cos(angle), math.sin(angle)
    return [offset[0] + c * p[0] - s * p[1], offset[1] + s * p[0] + c * p[1]]


def scene(draw, position_constraints: str, prediction: str) -> dict:
    """A crossing along x in the scene's own frame, turned by ``angle`` and moved."""
    angle, offset = draw(st.floats(-math.pi, math.pi)), (draw(st.floats(-5.0, 5.0)),
                                                          draw(st.floats(-5.0, 5.0)))
    people = [{"position": turned([draw(st.floats(2.0, 4.0)), -draw(st.floats(2.0, 3.0))],
                                  angle, offset),
               "velocity": turned([draw(st.floats(-0.2, 0.2)), draw(st.floats(0.5, 1.0))],
                                  angle, (0.0, 0.0))}]
    if draw(st.booleans()):  # someone standing beside the reference
        people.append({"position": turned([draw(st.floats(1.5, 4.0)),
                                           draw(st.sampled_from([-1.0, 1.0]))
                                           * draw(st.floats(0.5, 1.0))], angle, offset),
                       "velocity": [0.0, 0.0]})
    return {"name": "ported", "duration": 9.0,
            "robot": {"start": [*turned([0, 0], angle, offset), angle]},
            "controller": {"horizon": draw(st.sampled_from([10, 20]))},
            "avoidance": {"position_constraints": position_constraints,
                          "obstacle_prediction": prediction,
                          "passing_side": draw(st.sampled_from(["left", "right"])),
                          "margins_yield": draw(st.booleans())},
            "reference": {"waypoints": [turned([0, 0], angle, offset),
                                        turned([7.0, draw(st.floats(-0.5, 0.5))], angle,
                                               offset)], "speed": 0.5},
            "obstacles": people}


class Ported(Twin):
    """A twin whose rows are compared too, beside the Python step with the other setting
    (``contrast``): how far its command came out, and whether an obstacle's row bound."""

    def __init__(self, python, contrast):
        super().__init__(python)
        self.contrast, self.rows, self.apart, self.bound = contrast, 0.0, 0.0, False

    def step(self, state, *args):
        py, py_next = self.python.step(state, *args)
        c, _ = self.c.step(state, *args)
        other, _ = self.contrast.step(state, *args)
        self.steps += 1
        self.outcomes.add(py.outcome)
        self.worst = max(self.worst, float(np.max(np.abs(py.u - c.u))))
        self.rows = max(self.rows, *(float(np.max(np.abs(getattr(py.planes, k)
                                                          - getattr(c.planes, k))))
                                     for k in ("h", "l", "dl")))
        if py.outcome != c.outcome or not np.array_equal(py.planes.source, c.planes.source):
            self.differences.append((self.steps, py.outcome, c.outcome))
        self.apart = max(self.apart, float(np.max(np.abs(py.u - other.u))))
        r, p = py.result, py.planes
        if r.success:
            line = p.l - p.dl * (1 - r.slack[:, None])
            gap = line[:, 1:] - np.einsum("kij,ij->ki", p.h[:, 1:], r.xi[1:])
            person = (p.source >= 0) & (p.source != INACTIVE)
            self.bound |= bool(np.any(gap[person] < 1e-6))
        return py, py_next


def ported_run(position_constraints: str, prediction: str, contrast: dict, doc: dict
               ) -> Ported:
    def build(d: dict):  # the Python step, which Twin holds the C step to
        return adapters.build_controller(python_step(scenario_from_dict(d)),
                                         notify=lambda _: None)

    python = build(doc)
    other = dict(doc, avoidance=dict(doc["avoidance"], **contrast))
    twin = Ported(python, build(other))
    assert run(scenario_from_dict(doc), twin).error is None
    return twin


CASES = {"social": ("social", "constant_velocity", {"position_constraints": "plain"}),
         "held": ("plain", "held", {"obstacle_prediction": "constant_velocity"}),
         "social_held": ("social", "held", {"position_constraints": "plain"})}


@pytest.mark.parametrize("case", CASES)
@given(data=st.data())
@settings(max_examples=8, deadline=None)
def test_the_c_step_builds_the_python_s_social_and_held_rows(case, data):
    constraints, prediction, contrast = CASES[case]
    twin = ported_run(constraints, prediction, contrast,
                      scene(data.draw, constraints, prediction))
    assert twin.differences == [] and twin.worst <= TOL and twin.rows <= TOL


@pytest.mark.parametrize("case", CASES)
def test_on_a_turned_crossing_the_ported_rows_bind(case):
    """The same comparison where the setting matters: the other setting's command is
    more than 1e-3 m/s away on some step, and a person's row is active in a plan."""
    constraints, prediction, contrast = CASES[case]
    angle, offset = 0.7, (1.3, -0.8)
    doc = {"name": "bind", "duration": 10.0, "robot": {"start": [*offset, angle]},
           "avoidance": {"position_constraints": constraints,
                         "obstacle_prediction": prediction},
           "reference": {"waypoints": [list(offset), turned([6.0, 0.2], angle, offset)],
                         "speed": 0.5},
           "obstacles": [{"position": turned([3.0, -2.5], angle, offset),
                          "velocity": turned([0.0, 0.7], angle, (0.0, 0.0))},
                         {"position": turned([2.0, 0.6], angle, offset),
                          "velocity": [0.0, 0.0]}]}
    twin = ported_run(constraints, prediction, contrast, doc)
    assert twin.differences == [] and twin.worst <= TOL and twin.rows <= TOL
    assert twin.apart > 1e-3 and twin.bound


def brake_doc(limits: str, horizon: int) -> dict:
    controller = {"horizon": horizon, "step": "c"}
    if limits == "wheels":
        controller["acceleration_constraints"] = False
    elif limits == "acceleration":
        controller["jerk_limit"] = None
    else:  # a jerk box narrower than the acceleration box: 1 m/s^3 tau^2 < a_max tau
        controller["jerk_limit"] = 1.0
    return {"name": "brake", "controller": controller,
            "reference": {"waypoints": [[0, 0], [5, 0]]}}


@cache
def built(limits: str, horizon: int) -> CController:
    ctrl = adapters.build_controller(scenario_from_dict(brake_doc(limits, horizon)),
                                     notify=lambda _: None)
    assert isinstance(ctrl, CController)
    return ctrl


speeds = st.floats(-2.0, 2.0)


@given(limits=st.sampled_from(["jerk", "acceleration", "wheels"]),
       horizon=st.sampled_from([10, 20]), u_last=st.tuples(speeds, speeds),
       u_last2=st.tuples(speeds, speeds), theta=st.floats(-math.pi, math.pi),
       xi0=st.tuples(st.floats(-9.0, 9.0), st.floats(-9.0, 9.0)),
       failures=st.integers(0, 9), blocked=st.booleans(),
       outcome=st.sampled_from([Outcome.HOLD, Outcome.BLIND]))
@settings(max_examples=300, deadline=None)
def test_the_c_brake_is_the_python_brake(limits, horizon, u_last, u_last2, theta, xi0,
                                         failures, blocked, outcome):
    """Drawn states, fast ones beyond the wheels' reach at the heading too (the limiter's
    conflict): the C's command, wheels, plan and state are the Python's."""
    ctrl = built(limits, horizon)
    plan = np.tile(u_last, (horizon, 1))
    state = ControllerState(plan, np.array(u_last), failures, True, blocked, np.array(u_last2))
    pose = np.array([xi0[0] - 0.3, xi0[1], theta])
    c, c_next = ctrl.brake(state, pose, np.array(xi0), outcome)
    py, py_next = ctrl.python.brake(state, pose, np.array(xi0), outcome)
    assert c.outcome == py.outcome == outcome and c.limit_conflict == py.limit_conflict
    assert np.max(np.abs(c.u - py.u)) <= TOL and np.max(np.abs(c.wheels - py.wheels)) <= TOL
    assert np.max(np.abs(c.predicted - py.predicted)) <= TOL
    assert c.result.status == py.result.status and not c.result.success
    assert np.all(c.planes.source == INACTIVE) and np.array_equal(c.planes.l, py.planes.l)
    assert np.max(np.abs(c_next.plan - py_next.plan)) <= TOL
    assert np.array_equal(c_next.u_last, c.u) and np.array_equal(c_next.u_last2, u_last)
    assert (c_next.failures, c_next.turning, c_next.turn_blocked) == (
        py_next.failures, py_next.turning, py_next.turn_blocked) == (failures, False, blocked)


def test_the_c_brake_keeps_each_limit_it_is_given():
    """Not the Python brake twice: the command of the C brake itself, from 0.4 m/s ahead,
    slows by du_max with the acceleration box and by the jerk box's less when it was
    cruising; from fast sideways, beyond the wheels at the heading, it is projected into
    the wheels' limits alone, and with the acceleration box (which no wheel speed meets)
    scaled into them, the limiter's conflict."""
    jerk, accel, wheels = built("jerk", 10), built("acceleration", 10), built("wheels", 10)
    state = ControllerState(np.tile([0.4, 0.0], (10, 1)), np.array([0.4, 0.0]),
                            u_last2=np.array([0.4, 0.0]))
    pose, xi0 = np.array([1.0, 2.0, 0.0]), np.array([1.2, 2.0])
    du, ddu = accel.settings.du_max, jerk.settings.ddu_max
    assert ddu < du
    assert np.allclose(accel.brake(state, pose, xi0)[0].u, [0.4 - du, 0.0], atol=1e-12)
    assert np.allclose(jerk.brake(state, pose, xi0)[0].u, [0.4 - ddu, 0.0], atol=1e-12)
    fast = ControllerState(state.plan, np.array([0.0, 3.0]))  # sideways, beyond the wheels
    s = accel.settings
    free = wheels.brake(fast, pose, xi0)[0]
    assert not free.limit_conflict and np.max(np.abs(free.wheels)) == pytest.approx(
        s.omega_max, abs=1e-9)
    boxed = accel.brake(fast, pose, xi0)[0]
    assert boxed.limit_conflict and np.all(np.abs(boxed.wheels) <= s.omega_max + 1e-9)
    assert abs(boxed.u[1] - (3.0 - du)) > du  # the box is not kept
