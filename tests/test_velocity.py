"""Velocity constraint families on random problems: each keeps its bound, the polygon loses
no more than its conservatism, and solvers that cannot handle the cone are refused."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_casadi.base.model import point_position, wheel_matrix
from mpc_casadi.cli import main
from mpc_casadi.codegen import cached_solver
from mpc_casadi.control.controller import Controller, Outcome
from mpc_casadi.problem.structure import MpcSettings, MpcStructure, StepData, StepResult
from mpc_casadi.problem.velocity import polygon_conservatism, polygon_normals, polygon_offset
from mpc_casadi.sim.config import ScenarioError, scenario_from_dict
from mpc_casadi.solvers import registry
from mpc_casadi.solvers.opti import OptiMpc
from mpc_casadi.solvers.registry import UnsupportedSolverError

N, M = 8, 3
SETTINGS = MpcSettings(feedforward=0.0)
V_MAX = SETTINGS.v_max
#: Relative excess of ||u|| over v_max each solver's tolerance allows: IPOPT tol 1e-9;
#: sqpmethod tol_pr 1e-6 on u'u <= v_max^2, i.e. 1e-6 / (2 v_max^2) ~ 1.7e-6; SuperSCS eps 1e-6
#: on a scaled problem, ~1e-5 (the controller's own acceptance threshold).
SPEED_TOL = {"ipopt": 1e-7, "sqpmethod": 2e-6, "superscs": 1e-5}


@cache
def solver(velocity: str, name: str, accel: bool = True, slots: int = M,
           sides: int = 16) -> OptiMpc:
    return OptiMpc(MpcStructure(N, velocity, accel, slots, name, sides))


def far_problem(seed: int, slots: int = M) -> StepData:
    """Random problem whose reference runs far away, in a random direction, faster than
    v_max: the velocity constraint binds. U = 0, S = 0 is feasible."""
    rng = np.random.default_rng(seed)
    xi0 = rng.uniform(-5, 5, 2)
    angle = rng.uniform(-np.pi, np.pi)
    ref = xi0 + np.outer(np.arange(N + 1) + rng.uniform(5, 30), [np.cos(angle), np.sin(angle)])
    theta = rng.uniform(-np.pi, np.pi, N)
    u_last = rng.uniform(-SETTINGS.du_max, SETTINGS.du_max, 2)  # U = 0 reachable
    h = rng.normal(size=(slots, N + 1, 2))
    h /= np.linalg.norm(h, axis=2, keepdims=True)
    dl = rng.uniform(0.0, 0.5, (slots, N + 1))
    l = np.einsum("jik,k->ji", h, xi0) + dl + rng.uniform(0.0, 1.0, (slots, N + 1))
    return StepData(xi0, ref, theta, u_last, h, l, dl)


def speeds(res: StepResult) -> np.ndarray:
    return np.linalg.norm(res.u, axis=1)


@pytest.mark.parametrize("name", ["ipopt", "sqpmethod"])
@pytest.mark.parametrize("velocity", ["quadratic", "both"])
@pytest.mark.parametrize("slots", [0, M])
@given(seed=st.integers(0, 2**32 - 1))
@settings(max_examples=10)
def test_quadratic_keeps_every_input_inside_the_disc(name, velocity, slots, seed):
    res = solver(velocity, name, slots=slots).solve(SETTINGS, far_problem(seed, slots))
    assert res.success
    assert np.all(speeds(res) <= V_MAX * (1 + SPEED_TOL[name]))
    if velocity == "quadratic" and slots == 0:  # nothing else binds: the disc is active
        assert speeds(res).max() >= V_MAX * (1 - 1e-5)


def test_superscs_handles_the_cone():
    # A first-order conic solver: tolerance 1e-6, and it does not always converge (the
    # controller falls back then). Every answer it gives meets the cone to its tolerance.
    successes, agree = 0, 0
    for seed in range(12):
        data = far_problem(seed)
        res = solver("quadratic", "superscs").solve(SETTINGS, data)
        if not res.success:
            continue
        successes += 1
        assert np.all(speeds(res) <= V_MAX * (1 + SPEED_TOL["superscs"]))
        ref = solver("quadratic", "ipopt").solve(SETTINGS, data)
        agree += bool(np.abs(res.u - ref.u).max() < 1e-2)
    assert successes >= 9
    assert agree == successes


@pytest.mark.parametrize("slots", [0, M])
@given(seed=st.integers(0, 2**32 - 1))
@settings(max_examples=20)
def test_linear_keeps_every_wheel_speed_within_bounds(slots, seed):
    data = far_problem(seed, slots)
    res = solver("linear", "daqp", slots=slots).solve(SETTINGS, data)
    assert res.success
    st_ = SETTINGS
    a = wheel_matrix(data.theta, st_.epsilon, st_.wheel_radius, st_.wheel_distance)
    w = np.einsum("nij,nj->ni", a, res.u)
    tol = 1e-7 * st_.omega_max
    assert np.all(w <= st_.omega_max + tol) and np.all(w >= st_.omega_min - tol)
    if slots == 0:  # the wheel bounds are really active
        assert np.abs(w).max() >= st_.omega_max * (1 - 1e-6)


@given(seed=st.integers(0, 2**32 - 1), sides=st.sampled_from([3, 4, 5, 8, 16, 32, 64]))
@settings(max_examples=30)
def test_polygon_stays_inside_the_disc_and_loses_at_most_its_conservatism(seed, sides):
    # No acceleration constraints: the top speed is reached on the first input.
    data = far_problem(seed, slots=0)
    res = solver("polygon", "daqp", accel=False, slots=0, sides=sides).solve(SETTINGS, data)
    assert res.success
    # Exactly inside the disc: the polygon's rows hold, and the rows imply ||u|| <= v_max.
    rows = res.u @ polygon_normals(sides).T
    assert np.all(rows <= V_MAX * polygon_offset(sides) + 1e-9)
    assert np.all(speeds(res) <= V_MAX * (1 + 1e-9))
    top = speeds(res)[0]
    assert top >= V_MAX * (1 - polygon_conservatism(sides)) - 1e-9
    quad = solver("quadratic", "ipopt", accel=False, slots=0).solve(SETTINGS, data)
    assert top >= speeds(quad)[0] * np.cos(np.pi / sides) - 1e-7


def test_polygon_geometry():
    for m in (3, 8, 32):
        n = polygon_normals(m)
        vertices = V_MAX * polygon_offset(m) / np.cos(np.pi / m) * np.column_stack(
            [np.cos(np.arange(m) * 2 * np.pi / m + np.pi / m),
             np.sin(np.arange(m) * 2 * np.pi / m + np.pi / m)])
        np.testing.assert_allclose(np.linalg.norm(vertices, axis=1), V_MAX)  # inscribed
        assert np.all(vertices @ n.T <= V_MAX * polygon_offset(m) + 1e-12)
    assert polygon_conservatism(16) == pytest.approx(1 - np.cos(np.pi / 16))
    with pytest.raises(ValueError, match="at least 3 sides"):
        polygon_normals(2)


@pytest.mark.slow
def test_compiled_sqpmethod_matches_in_process(tmp_path):
    # The quadratic constraint generates to C through the Opti form (sqpmethod over DAQP).
    mpc = solver("quadratic", "sqpmethod")
    compiled = cached_solver(mpc.structure, tmp_path / "build", lambda _: None)
    assert compiled.structure.layout == "opti"
    folders = list((tmp_path / "build").iterdir())  # only where it was told
    assert len(folders) == 1 and (folders[0] / "libmpc_step.so").is_file()
    for seed in range(5):
        data = far_problem(seed)
        a, b = mpc.solve(SETTINGS, data), compiled.solve(SETTINGS, data)
        assert a.success and b.success
        assert np.all(speeds(b) <= V_MAX * (1 + SPEED_TOL["sqpmethod"]))
        np.testing.assert_allclose(b.u, a.u, atol=1e-7)


@pytest.mark.parametrize("name", [s for s in registry.SOLVERS
                                  if registry.info(s).kind is registry.Kind.QP])
@pytest.mark.parametrize("velocity", ["quadratic", "both"])
def test_qp_solvers_are_refused_for_the_cone(name, velocity):
    with pytest.raises(UnsupportedSolverError) as err:
        OptiMpc(MpcStructure(N, velocity, True, M, name))
    msg = str(err.value)
    assert msg == (
        f"solver: '{name}' does not support the second-order cone ||u|| <= v_max that "
        f"velocity_constraints: {velocity} needs (a QP solver ignores or rejects cones); "
        "use one of: ipopt, sqpmethod, superscs")


def test_scenario_with_osqp_and_quadratic_is_refused_at_load():
    doc = {"name": "q", "reference": {"waypoints": [[0, 0], [1, 0]]},
           "controller": {"velocity_constraints": "quadratic", "solver": "osqp"}}
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(doc, "q.yaml")
    assert str(err.value) == (
        "q.yaml: controller: solver: 'osqp' does not support the second-order cone "
        "||u|| <= v_max that velocity_constraints: quadratic needs (a QP solver ignores or "
        "rejects cones); use one of: ipopt, sqpmethod, superscs")


@pytest.mark.parametrize("velocity,name", [("quadratic", "osqp"), ("both", "daqp")])
def test_cli_prints_one_line_for_a_refused_solver(tmp_path, capsys, velocity, name):
    path = tmp_path / "q.yaml"
    path.write_text("name: q\nreference: {waypoints: [[0, 0], [1, 0]]}\n"
                    f"controller: {{velocity_constraints: {velocity}, solver: {name}}}\n")
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err
    assert f"'{name}' does not support the second-order cone" in err
    assert str(path) in err
    assert not (tmp_path / "out").exists()


def test_polygon_sides_are_validated():
    doc = {"name": "p", "reference": {"waypoints": [[0, 0]]},
           "controller": {"velocity_constraints": "polygon", "polygon_sides": 2}}
    with pytest.raises(ScenarioError, match="controller.polygon_sides"):
        scenario_from_dict(doc, "p.yaml")


def controller(structure: MpcStructure, backend) -> Controller:
    return Controller(structure=structure, settings=SETTINGS, backend=backend, robot_radius=0.4,
                      safety_distance=0.3, fallback_steps=5, use_position_constraints=False)


class _Fixed:
    """A backend that answers a fixed plan."""

    def __init__(self, u: np.ndarray):
        self.u = u

    def solve(self, settings, data):
        n = len(self.u)
        return StepResult(self.u, np.zeros((n + 1, 2)), np.zeros(M), True, "fixed")


@pytest.mark.parametrize("velocity,sides", [("polygon", 8), ("quadratic", 16)])
def test_controller_rejects_an_answer_outside_the_velocity_set(velocity, sides):
    # A vertex-to-edge gap: speed 0.99 v_max along an edge normal is inside the disc but
    # outside the 8-gon; 1.01 v_max is outside both.
    speed = 0.99 * V_MAX if velocity == "polygon" else 1.01 * V_MAX
    u = np.tile([speed, 0.0], (N, 1))
    structure = MpcStructure(N, velocity, False, M, "ipopt" if velocity != "polygon" else "daqp",
                             sides)
    ctrl = controller(structure, _Fixed(u))
    pose = np.zeros(3)
    state = ctrl.initial_state()
    out, _ = ctrl.step(state, pose, point_position(pose, 0.2), np.zeros((N + 1, 2)),
                       np.zeros((0, 5)), np.zeros((0, 2, 2)))
    assert out.outcome == Outcome.FALLBACK
    inside = np.tile([0.9 * V_MAX * polygon_offset(sides), 0.0], (N, 1))
    ok = controller(structure, _Fixed(inside))
    out, _ = ok.step(state, pose, point_position(pose, 0.2), np.zeros((N + 1, 2)),
                     np.zeros((0, 5)), np.zeros((0, 2, 2)))
    assert out.outcome == Outcome.SOLVED
