"""Every entry of the solver registry, tested by looping over it (a new solver is one new
entry): each low-level layout against the Opti reference, each plugin's Opti form against
DAQP's, each generated library against the same layout in-process; and the choices the
registry drives (validation, layouts, code generation) with their one-line refusals."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from support import (
    SETTINGS,
    TOL,
    assert_agrees_or_is_better,
    opti,
    problems,
    violation_and_cost,
    violation_tol,
)

from mpc_casadi.bench.problems import random_problem
from mpc_casadi.codegen import cached_solver, formulation_hash, structure_key
from mpc_casadi.codegen.cache import PACKAGE_ROOT
from mpc_casadi.codegen.hot import check_casadi_version
from mpc_casadi.problem.structure import MpcStructure
from mpc_casadi.sim.adapters import build_controller
from mpc_casadi.sim.config import ScenarioError, scenario_from_dict
from mpc_casadi.sim.loop import run
from mpc_casadi.solvers import registry
from mpc_casadi.solvers.factory import FunctionMpc, in_process, make_problem
from mpc_casadi.solvers.registry import Kind, UnsupportedSolverError

LOW_LEVEL = [(s, lay) for s, lay in registry.pairs() if lay != "opti"]
OPTI_FORMS = [s for s, lay in registry.pairs() if lay == "opti" and s != "daqp"]
GENERATED = [(s, lay) for s, lay in registry.pairs() if registry.info(s).generates_c]


@cache
def low_level(n: int, m: int, solver: str, layout: str) -> FunctionMpc:
    return FunctionMpc.of(make_problem(MpcStructure(n, "linear", True, m, solver), layout))


@pytest.mark.parametrize("solver,layout", LOW_LEVEL)
@given(problem=problems)
@settings(max_examples=30)
def test_every_low_level_layout_agrees_with_the_opti_reference(solver, layout, problem):
    entry = registry.info(solver)
    # HPIPM stalls and OSQP fails with an active slack at s_p = 1e9 (docs/codegen.md)
    assume(entry.exact_with_active_slack or not problem["violated"])
    data = random_problem(**problem)
    got = low_level(problem["n"], problem["m"], solver, layout).solve(SETTINGS, data)
    assert got.success
    viol, cost = violation_and_cost(data, got)
    # positions refines its answer on the KKT system of DAQP's working set: exact
    assert viol <= (TOL if layout == "positions" else violation_tol(got.slack))
    ref = opti(problem["n"], problem["m"]).solve(SETTINGS, data)
    if not ref.success:
        return
    viol_ref, cost_ref = violation_and_cost(data, ref)
    if entry.exact_with_active_slack:
        assert_agrees_or_is_better(got, ref, viol, cost, viol_ref, cost_ref)
    else:  # stopped at residuals of 1e-9 or so: u(k) within 1e-5 along flat directions
        assert cost <= cost_ref * (1 + 1e-8) + 1e-12
        np.testing.assert_allclose(got.u[0], ref.u[0], atol=1e-5, rtol=0)


@pytest.mark.parametrize("solver", OPTI_FORMS)
@given(problem=problems.filter(lambda p: not p["violated"]))
# SuperSCS stalled here with Anderson acceleration (registry), and answered wrong where the
# cost's quadratic part is below 1 (solvers/opti.py)
@example(problem=dict(seed=1_597_583_220, n=5, m=2, violated=False, far=True))
@example(problem=dict(seed=621, n=2, m=0, violated=False, far=False))
# a finite "no bound" on the forward-speed row threw SuperSCS off by 1.1e-4 here
@example(problem=dict(seed=6901, n=2, m=0, violated=False, far=False))
@settings(max_examples=10)
def test_every_plugin_in_the_opti_form_agrees_with_daqp(solver, problem):
    """Linear problems without an active slack: every plugin, QP, cone or NLP, finds the
    same first move as DAQP, to its own tolerance."""
    data = random_problem(**problem)
    n, m = problem["n"], problem["m"]
    ref = opti(n, m).solve(SETTINGS, data)
    got = in_process(MpcStructure(n, "linear", True, m, solver, layout="opti")
                     ).solve(SETTINGS, data)
    assert ref.success and got.success
    tol = 1e-4 if registry.info(solver).kind is Kind.SOC else 1e-5  # SuperSCS: eps 1e-6 scaled
    np.testing.assert_allclose(got.u[0], ref.u[0], atol=tol, rtol=0)


@pytest.fixture(scope="module")
def cache_folder(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("registry-cache")


@pytest.mark.parametrize("solver,layout", GENERATED)
@pytest.mark.slow
def test_every_generated_library_agrees_with_its_layout_in_process(solver, layout,
                                                                   cache_folder):
    n, m = 4, 2
    structure = MpcStructure(n, "linear", True, m, solver, layout=layout)
    compiled = cached_solver(structure, cache_folder, lambda _: None)
    assert compiled.structure.layout == layout
    same = in_process(structure)
    exact = registry.info(solver).exact_with_active_slack
    for seed in range(6):
        data = random_problem(seed, n, m, violated=exact and seed % 2 == 0, far=seed % 3 == 0)
        a, b = compiled.solve(SETTINGS, data), same.solve(SETTINGS, data)
        assert a.success and b.success
        # positions is hot-started and refined in C, cold in-process: the same to 1e-9
        np.testing.assert_allclose(a.u[0], b.u[0], atol=1e-9 if layout != "opti" else 1e-7,
                                   rtol=0)


def test_solver_names_in_the_config_are_the_registry():
    doc = {"name": "s", "reference": {"waypoints": [[0, 0]]}, "controller": {"solver": "cplex"}}
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(doc, "s.yaml")
    assert "controller.solver" in str(err.value)
    for name in registry.SOLVERS:
        sc = scenario_from_dict({**doc, "controller": {"solver": name}}, "s.yaml")
        assert sc.controller.solver == name


@pytest.mark.parametrize("controller,message", [
    ({"solver": "hpipm", "layout": "positions"},
     "controller: layout: 'hpipm' is used with the layouts ocp, not 'positions'"),
    ({"velocity_constraints": "polygon", "layout": "condensed"},
     "controller: layout: 'condensed' is a QP and holds only velocity_constraints linear or "
     "none, not polygon"),
    ({"solver": "hpipm", "velocity_constraints": "polygon"},
     "controller: layout: 'ocp' is a QP and holds only velocity_constraints linear or none, "
     "not polygon"),
])
def test_a_layout_the_registry_does_not_list_is_refused_at_load(controller, message):
    doc = {"name": "s", "reference": {"waypoints": [[0, 0]]}, "controller": controller}
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(doc, "s.yaml")
    assert str(err.value) == f"s.yaml: {message}"


def test_auto_layouts_come_from_the_registry():
    def compiled(**kw):
        return registry.resolve_layout(MpcStructure(**kw), compiled=True)

    def local(**kw):
        return registry.resolve_layout(MpcStructure(**kw), compiled=False)

    assert compiled(solver="daqp") == "positions" and local(solver="daqp") == "opti"
    assert compiled(solver="hpipm") == local(solver="hpipm") == "ocp"
    assert compiled(solver="osqp") == "sparse"
    # a family no QP layout holds: the Opti form, generated to C too
    assert compiled(solver="daqp", velocity_constraints="polygon") == "opti"
    assert compiled(solver="sqpmethod", velocity_constraints="quadratic") == "opti"
    assert registry.codegen_unsupported(MpcStructure(solver="ipopt")).startswith(
        "solver 'ipopt' does not generate self-contained C (generated: daqp, osqp, hpipm, "
        "sqpmethod)")
    with pytest.raises(UnsupportedSolverError, match="unknown solver 'gurobi'"):
        registry.info("gurobi")


@pytest.mark.slow
def test_condensed_is_a_layout_a_scenario_can_pick(tmp_path):
    """The condensed QP runs compiled and in-process from a scenario file, and gives the
    default's first moves."""
    # the Python step: the C step is written for the positions layout alone
    doc = {"name": "c", "duration": 3.0,
           "controller": {"horizon": 8, "layout": "condensed", "step": "python"},
           "reference": {"waypoints": [[0, 0], [3, 1]], "speed": 0.3},
           "obstacles": [{"position": [1.5, 0.9], "velocity": [0.0, -0.1]}]}
    said: list[str] = []
    logs = {}
    for name, layout, backend in (("condensed C", "condensed", "compiled"),
                                  ("condensed", "condensed", "opti"),
                                  ("default", "auto", "compiled")):
        c = {**doc["controller"], "layout": layout, "backend": backend}
        sc = scenario_from_dict({**doc, "controller": c}, "c.yaml")
        ctrl = build_controller(sc, cache_dir=tmp_path, notify=said.append)
        assert ctrl.backend.structure.layout == (layout if layout != "auto" else "positions")
        logs[name] = run(sc, ctrl).log
    assert not any("unavailable" in s for s in said)
    np.testing.assert_allclose(logs["condensed C"]["u"], logs["condensed"]["u"], atol=1e-6)
    np.testing.assert_allclose(logs["condensed C"]["u"], logs["default"]["u"], atol=1e-5)


@pytest.mark.slow
def test_a_library_whose_record_names_another_structure_is_rebuilt(tmp_path):
    structure = MpcStructure(4, "linear", True, 1, "daqp")
    first = cached_solver(structure, tmp_path, lambda _: None)
    meta_path = first.library.parent / "mpc_step.json"
    meta = json.loads(meta_path.read_text())
    assert meta["structure"] == {**meta["structure"], "horizon": 4, "layout": "positions"}
    meta["structure"]["n_slots"] = 2
    meta_path.write_text(json.dumps(meta))
    said: list[str] = []
    again = cached_solver(structure, tmp_path, said.append)
    assert "was built for another structure" in said[0] and "rebuilding" in said[0]
    assert json.loads(meta_path.read_text())["structure"]["n_slots"] == 1
    assert again.solve(SETTINGS, random_problem(2, 4, 1, False, False)).success


def test_the_cache_key_covers_the_formulation_source(tmp_path):
    copy = tmp_path / "mpc_casadi"
    shutil.copytree(PACKAGE_ROOT, copy, ignore=shutil.ignore_patterns("__pycache__"))
    structure = MpcStructure(6, "linear", True, 2, "daqp")
    assert structure_key(structure, root=copy) == structure_key(structure)
    positions = copy / "solvers" / "positions.py"
    positions.write_text(positions.read_text().replace("REFINE_STEPS = 2", "REFINE_STEPS = 1"))
    assert formulation_hash(copy) != formulation_hash(PACKAGE_ROOT)
    assert structure_key(structure, root=copy) != structure_key(structure)
    # settings are runtime: never part of the key
    assert structure_key(replace(structure, layout="positions")) == structure_key(structure)


@pytest.mark.parametrize("version,ok", [("3.8.2", True), ("3.8.9", True), ("3.9.0", False),
                                        ("3.7.2", False), ("4.0.0rc1", False)])
def test_generation_checks_the_casadi_version_the_glue_was_written_for(version, ok):
    if ok:
        check_casadi_version(version)
        return
    with pytest.raises(Exception) as err:
        check_casadi_version(version)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(f"casadi {version}: ")
    assert "3.8.2 to <3.9" in msg and "layout: condensed" in msg
