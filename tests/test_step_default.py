"""What runs by default: the C step and the compiled anchor-point generator, each with one
line and the Python form where it cannot run; the settings that choose them, checked at
load (``controller.step``, ``avoidance.anchor_generator``)."""

from __future__ import annotations

import dataclasses

import pytest
import yaml
from support import SCENARIOS

from mpc_casadi.anchor import modify_trajectory
from mpc_casadi.cli import main
from mpc_casadi.codegen.anchor import CAnchorGenerator
from mpc_casadi.control.backends import OncePerCause
from mpc_casadi.control.c_step import CController
from mpc_casadi.control.controller import Controller
from mpc_casadi.report.summary import summarize
from mpc_casadi.sim import adapters
from mpc_casadi.sim.config import load_scenario, scenario_from_dict, step_of
from mpc_casadi.sim.loop import run
from mpc_casadi.sim.scenario_file import ScenarioError

#: How far a shipped scenario's figures with the defaults (the C step, the compiled
#: generator) may be from the Python step's with the Python generator, as
#: docs/codegen.md gives them: time to goal [s], smallest clearance to people and to
#: walls [m].
TIME_TOL, CLEARANCE_TOL = 0.0, 1e-9


def scene(controller: dict | None = None, avoidance: dict | None = None) -> dict:
    return {"name": "default", "duration": 1.0, "controller": {"horizon": 8, **(controller or {})},
            "avoidance": {"anchor_points": True, **(avoidance or {})},
            "reference": {"waypoints": [[0.0, 0.0], [3.0, 0.5]], "speed": 0.3},
            "obstacles": [{"position": [2.0, 1.0], "velocity": [0.0, -0.3], "radius": 0.3}]}


@pytest.mark.parametrize(("controller", "step"), [
    ({}, "c"), ({"backend": "opti"}, "python"), ({"step": "python"}, "python"),
    ({"step": "c", "backend": "compiled"}, "c"), ({"step": "python", "backend": "opti"}, "python")])
def test_the_default_step_follows_the_backend(controller, step):
    assert step_of(scenario_from_dict(scene(controller)).controller) == step


def test_the_defaults_run_the_c_step_and_the_compiled_generator():
    sc = scenario_from_dict(scene())
    lines: list[str] = []
    assert isinstance(adapters.build_controller(sc, notify=lines.append), CController)
    assert isinstance(adapters.anchor_generator(sc, None, lines.append), CAnchorGenerator)
    assert not any("unavailable" in line for line in lines), lines
    python = scenario_from_dict(scene({"step": "python"}, {"anchor_generator": "python"}))
    assert isinstance(adapters.build_controller(python, notify=lines.append), Controller)
    assert adapters.anchor_generator(python, None, lines.append) is modify_trajectory


def test_the_generator_is_chosen_apart_from_the_step():
    sc = scenario_from_dict(scene({"step": "python"}))  # the compiled generator, by default
    assert isinstance(adapters.anchor_generator(sc, None, lambda _: None), CAnchorGenerator)
    sc = scenario_from_dict(scene(avoidance={"anchor_generator": "python"}))
    assert adapters.anchor_generator(sc, None, lambda _: None) is modify_trajectory
    assert isinstance(adapters.build_controller(sc, notify=lambda _: None), CController)


def test_what_the_c_step_does_not_cover_runs_in_python_with_one_line():
    sc = scenario_from_dict(scene({"velocity_constraints": "polygon"}))
    lines: list[str] = []
    ctrl = adapters.build_controller(sc, notify=lines.append)
    assert isinstance(ctrl, Controller)
    (line,) = [line for line in lines if "unavailable" in line]
    assert line.startswith("C step unavailable: the C step is written for the hot-started "
                           "DAQP (positions layout)") and line.endswith("; running the Python step")


@pytest.mark.parametrize(("controller", "instead"), [
    ({}, "the Python step and anchor-point generator in-process"),
    ({"step": "python"}, "in-process, and the Python anchor-point generator")])
def test_without_a_compiler_one_line_says_so_and_python_runs(tmp_path, monkeypatch,
                                                             controller, instead):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    sc = scenario_from_dict(scene(controller))
    lines: list[str] = []
    notify = OncePerCause(lines.append)
    ctrl = adapters.build_controller(sc, cache_dir=tmp_path, notify=notify)
    generate = adapters.anchor_generator(sc, tmp_path, notify)
    assert isinstance(ctrl, Controller) and generate is modify_trajectory
    assert lines == ["compiled backend unavailable: no C compiler found (set $CC or install "
                     f"cc); running {instead}"]


def test_the_c_step_with_the_in_process_backend_is_refused_at_load():
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(scene({"step": "c", "backend": "opti"}), "s.yaml")
    message = str(err.value)
    assert "\n" not in message and message.startswith("s.yaml: controller")
    assert "step: c runs the compiled solver, not backend: opti" in message
    assert "expected backend: compiled, or step: python" in message


def test_an_unknown_anchor_generator_is_one_line_and_exit_2(tmp_path, capsys):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(scene(avoidance={"anchor_generator": "fortran"})))
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert "avoidance.anchor_generator" in err and "'compiled'" in err and "'python'" in err


def before(scenario):
    """``scenario`` with the earlier defaults: the Python step and generator."""
    return dataclasses.replace(
        scenario, controller=dataclasses.replace(scenario.controller, step="python"),
        avoidance=dataclasses.replace(scenario.avoidance, anchor_generator="python"))


@pytest.mark.slow
@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.yaml")), ids=lambda p: p.stem)
def test_every_shipped_scenario_runs_the_c_step_with_the_python_steps_figures(path):
    scenario = load_scenario(path)
    figures = {}
    for name, sc in (("default", scenario), ("python", before(scenario))):
        ctrl = adapters.build_controller(sc, notify=lambda _: None)
        assert isinstance(ctrl, CController) == (name == "default")
        result = run(sc, ctrl)
        assert result.error is None
        figures[name] = summarize(result)
    c, py = figures["default"], figures["python"]
    assert (c["goal_reached"], c["collisions"]) == (py["goal_reached"], py["collisions"])
    if py["time_to_goal"] is None:
        assert c["time_to_goal"] is None
    else:
        assert abs(c["time_to_goal"] - py["time_to_goal"]) <= TIME_TOL
    for key in ("min_clearance", "min_wall_clearance"):
        assert (c[key] is None) == (py[key] is None), key
        if py[key] is not None:
            assert abs(c[key] - py[key]) <= CLEARANCE_TOL, (key, c[key], py[key])
