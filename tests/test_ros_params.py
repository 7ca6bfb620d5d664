"""The controller node's parameters: the scenario's sections accepted as they are, Nav2's
names beside them, and every mistake one line naming the file and the key; through the
console script, the node does not activate and the exit status is 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from mpc_casadi.ros.params import (
    flat,
    from_parameters,
    params_of_scenario,
    read_params_file,
    scenario_of,
)
from mpc_casadi.sim.scenario_file import ScenarioError

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "ros" / "mpc_casadi_controller.yaml"
TOOL = Path(sys.executable).with_name("mpc-casadi-ros")


def test_a_scenarios_settings_carry_over_unchanged(thesis):
    for name in ("thesis_5_5_crossing", "thesis_5_3_wall", "laser_corridor"):
        sc = thesis(name)
        doc = yaml.safe_load(yaml.safe_dump(params_of_scenario(sc)))
        params = from_parameters(flat(doc["mpc_casadi_controller"]["ros__parameters"]))
        again = scenario_of(params)
        assert (again.robot, again.controller, again.avoidance) == (
            sc.robot, sc.controller, sc.avoidance)
        assert (again.reference.speed, again.reference.mode, again.reference.goal_tolerance
                ) == (sc.reference.speed, sc.reference.mode, sc.reference.goal_tolerance)
        assert params.frequency == pytest.approx(1 / sc.controller.tau)


def test_the_example_params_file_is_valid_and_uses_nav2_names():
    sections = read_params_file(str(EXAMPLE))
    params = from_parameters(flat(sections["mpc_casadi_controller"]), str(EXAMPLE))
    assert params.controller_frequency == 5.0 and params.controller.tau == pytest.approx(0.2)
    assert params.avoidance.anchor_points and params.robot.radius == 0.4


@pytest.mark.parametrize("values, expected", [
    ({"controller.horizn": 20}, "f.yaml: controller.horizn: unknown key"),
    ({"controller_frequncy": 5.0}, "f.yaml: controller_frequncy: unknown key"),
    ({"controller.horizon": "20"},
     "f.yaml: controller.horizon: Input should be a valid integer (got '20')"),
    ({"robot_radius": -0.4}, "f.yaml: robot_radius: Input should be greater than 0 (got -0.4)"),
    ({"robot.radius": -0.4}, "f.yaml: robot.radius: Input should be greater than 0 (got -0.4)"),
    ({"odom_timeout": True}, "f.yaml: odom_timeout: Input should be a valid number (got True)"),
    ({"controller_frequency": 5.0, "controller.tau": 0.1},
     "f.yaml: controller_frequency: 5 Hz disagrees with controller.tau = 0.1 s"),
    ({"robot_radius": 0.5, "robot.radius": 0.4},
     "f.yaml: robot_radius: 0.5 m disagrees with robot.radius = 0.4 m"),
    ({"robot": 1, "robot.radius": 0.4}, "f.yaml: robot: is a value and a section"),
    ({"avoidance.anchor_points": True, "plan_mode": "goals"},
     "f.yaml: avoidance.anchor_points: the anchor-point generator bends a timed plan"),
    ({"avoidance.anchor_points": True},  # plan_mode's default is progress
     "f.yaml: avoidance.anchor_points: the anchor-point generator bends a timed plan, and "
     "plan_mode is progress; expected plan_mode: track"),
    ({"plan_mode": "progres"}, "f.yaml: plan_mode: Input should be 'track', 'goals' or "
     "'progress' (got 'progres')"),
])
def test_a_bad_parameter_is_one_line_naming_the_file_and_the_key(values, expected):
    with pytest.raises(ScenarioError) as err:
        from_parameters(values, "f.yaml")
    assert str(err.value).startswith(expected) and "\n" not in str(err.value)


def test_the_frequency_and_the_radius_set_the_scenarios_own_settings():
    params = from_parameters({"controller_frequency": 20.0, "robot_radius": 0.35,
                              "use_sim_time": True, "qos_overrides./odom.depth": 3})
    assert params.controller.tau == pytest.approx(0.05) and params.robot.radius == 0.35


@pytest.mark.parametrize("text, expected", [
    ("mpc_casadi_controller:\n  ros__parameters:\n    robot: {start: [0, 0.5, 0.0]}\n",
     "robot.start: [0, 0.5, 0.0] mixes float and int"),
    ("mpc_casadi_controller:\n  robot_radius: 0.4\n",
     "'mpc_casadi_controller': expected a ros__parameters mapping"),
    ("a: 1\na: 2\n", "duplicate key 'a'"),
])
def test_a_params_file_ros_would_misread_is_refused_first(tmp_path, text, expected):
    f = tmp_path / "p.yaml"
    f.write_text(text)
    with pytest.raises(ScenarioError, match=expected.replace("[", r"\[").replace("]", r"\]")):
        read_params_file(str(f))


def _bad(tmp_path: Path, body: str) -> Path:
    f = tmp_path / "bad.yaml"
    f.write_text("mpc_casadi_controller:\n  ros__parameters:\n" + body)
    return f


@pytest.mark.ros
@pytest.mark.parametrize("body, key", [
    ("    controller:\n      horizn: 20\n", "controller.horizn: unknown key"),
    ("    controller:\n      horizon: \"20\"\n",
     "controller.horizon: Input should be a valid integer"),
    ("    robot_radius: -0.4\n", "robot_radius: Input should be greater than 0"),
])
@pytest.mark.slow
def test_the_node_does_not_activate_on_bad_parameters_and_exits_2(tmp_path, body, key):
    pytest.importorskip("rclpy", reason="needs the 'ros' extra: pip install -e '.[ros]'")
    f = _bad(tmp_path, body)
    done = subprocess.run([str(TOOL), "controller", "--ros-args", "--params-file", str(f)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and f"{f}: {key}" in lines[0], done.stderr
    assert "active" not in done.stderr and "solver:" not in done.stderr


@pytest.mark.ros
@pytest.mark.slow
def test_a_params_file_without_the_nodes_section_is_refused(tmp_path):
    pytest.importorskip("rclpy", reason="needs the 'ros' extra: pip install -e '.[ros]'")
    f = tmp_path / "p.yaml"
    f.write_text("controller_server:\n  ros__parameters:\n    robot_radius: 0.4\n")
    done = subprocess.run([str(TOOL), "controller", "--ros-args", "--params-file", str(f)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"mpc-casadi-ros: {f}: no ros__parameters for node '/mpc_casadi_controller' (nor "
        "'/**'); expected its name as the top-level key"]


@pytest.mark.slow
def test_without_the_ros_extra_the_command_says_so_in_one_line_and_the_rest_works():
    hide = "import sys; sys.modules['rclpy'] = None; "
    done = subprocess.run([sys.executable, "-c", hide + "from mpc_casadi.ros.command import "
                           "main; sys.exit(main(['controller']))"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [done.stderr.strip()]
    assert "the ROS 2 nodes need the 'ros' extra (pip install -e '.[ros]')" in done.stderr
    rest = subprocess.run([sys.executable, "-c", hide + "import mpc_casadi.cli, "
                           "mpc_casadi.sim.loop, mpc_casadi.ros.params, mpc_casadi.ros.pilot; "
                           "from mpc_casadi.ros.command import main; "
                           "sys.exit(main(['params', 'scenarios/thesis_5_5_crossing.yaml']))"],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert rest.returncode == 0, rest.stderr
    assert "mpc_casadi_controller:" in rest.stdout


def test_a_bad_command_line_override_is_blamed_on_the_command_line_not_the_file():
    from mpc_casadi.ros.command import cli_params
    from mpc_casadi.ros.params import from_parameters as read

    cli = cli_params(["--ros-args", "--params-file", "p.yaml", "-p", "robot_radius:=-0.4",
                      "--param", "mpc_casadi_controller:controller.horizon:=20"])
    assert cli == {"robot_radius", "controller.horizon"}
    with pytest.raises(ScenarioError, match=r"^-p \(command line\): robot_radius: "):
        read({"robot_radius": -0.4, "odom_timeout": 0.5}, "p.yaml", cli)
    with pytest.raises(ScenarioError, match=r"^p\.yaml: odom_timeout: "):
        read({"robot_radius": 0.4, "odom_timeout": -0.5}, "p.yaml", cli)
    with pytest.raises(ScenarioError, match=r"^-p \(command line\): controller.horizon"):
        read({"controller.horizon": 0}, "p.yaml", cli)
    with pytest.raises(ScenarioError, match=r"^-p \(command line\): controller_frequency"):
        read({"controller_frequency": 10.0, "controller.tau": 0.2}, "p.yaml",
             frozenset({"controller_frequency"}))
    with pytest.raises(ScenarioError, match=r"^-p \(command line\): avoidance.anchor_points: "
                       r".* plan_mode is progress"):
        read({"plan_mode": "progress", "avoidance.anchor_points": True}, "p.yaml",
             frozenset({"plan_mode"}))
    with pytest.raises(ScenarioError, match=r"^p\.yaml: avoidance.anchor_points: .* goals"):
        read({"plan_mode": "goals", "avoidance.anchor_points": True}, "p.yaml", cli)
    with pytest.raises(ScenarioError, match=r"^-p \(command line\): plan_mode: Input should"):
        read({"plan_mode": "timed"}, "p.yaml", frozenset({"plan_mode"}))
