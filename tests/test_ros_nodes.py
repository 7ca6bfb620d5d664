"""The controller node and the simulator node over real ROS 2 (rclpy, Fast DDS): thesis
5.5 and 5.3 closed over topics as ``mpc-casadi run`` closes them offline, in one process
and across two, and the watchdogs braking within the acceleration limit and resuming."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy", reason="needs the 'ros' extra: pip install -e '.[ros]'")

from geometry_msgs.msg import Twist  # noqa: E402
from nav_msgs.msg import Path as PathMsg  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.lifecycle import TransitionCallbackReturn  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from mpc_casadi.cli import main as mpc_casadi  # noqa: E402
from mpc_casadi.report.summary import world_summary  # noqa: E402
from mpc_casadi.ros import convert  # noqa: E402
from mpc_casadi.ros.controller_node import ControllerNode  # noqa: E402
from mpc_casadi.ros.params import flat, params_of_scenario  # noqa: E402
from mpc_casadi.ros.sim_node import SimNode  # noqa: E402

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
#: Wall-clock guard against a hung run only; lockstep runs are paced by the nodes.
GUARD = 60.0


def overrides(scenario, **extra) -> list[Parameter]:
    values = flat(params_of_scenario(scenario)["mpc_casadi_controller"]["ros__parameters"])
    return [Parameter(k, value=v) for k, v in {**values, **extra}.items()]


def separate_domain() -> dict:
    """The environment of processes that must not hear this one's nodes."""
    return {**os.environ, "ROS_DOMAIN_ID": str(int(os.environ["ROS_DOMAIN_ID"]) + 1)}


def offline(scenario_file: Path, out: Path) -> dict:
    """The summary of ``mpc-casadi run`` of the same scenario."""
    assert mpc_casadi(["run", str(scenario_file), "--out", str(out), "--no-plots"]) == 0
    return json.loads((out / "summary.json").read_text())


class Loop:
    """The controller node and the simulator node on one executor, with a probe node
    that records the controller's status; ``hook(loop)`` runs after each status."""

    def __init__(self, nodes: list, scenario, hook=None, **params):
        self.ctrl = ControllerNode(parameter_overrides=overrides(scenario, **params))
        assert self.ctrl.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert self.ctrl.trigger_activate() == TransitionCallbackReturn.SUCCESS
        self.sim = SimNode(scenario)
        self.probe = rclpy.create_node("probe")
        self.status: list[dict] = []
        self.hook = hook
        self.probe.create_subscription(String, "/mpc_casadi_controller/status",
                                       self._on_status, 1000)
        self.executor = SingleThreadedExecutor()
        for node in (self.sim, self.ctrl, self.probe):
            self.executor.add_node(node)
            nodes.append(node)

    def _on_status(self, msg: String) -> None:
        self.status.append(json.loads(msg.data))
        if self.hook is not None:
            self.hook(self)

    def run(self, until=lambda loop: loop.sim.finished):
        start = time.monotonic()
        while not until(self) and time.monotonic() - start < GUARD:
            self.executor.spin_once(timeout_sec=0.5)
        assert until(self), "the closed loop did not finish"
        return self


@pytest.mark.slow
@pytest.mark.parametrize("name, clearance, step_on_scan", [
    ("thesis_5_5_crossing", "min_clearance", False),
    ("thesis_5_3_wall", "min_wall_clearance", False),
    ("thesis_5_5_crossing", "min_clearance", True),
])
def test_thesis_scenarios_closed_over_topics_match_the_offline_run(ros, thesis, tmp_path,
                                                                   name, clearance,
                                                                   step_on_scan):
    scenario = thesis(name)
    loop = Loop(ros, scenario, step_on_scan=step_on_scan).run()
    got = loop.sim.result
    want = offline(ROOT / "scenarios" / f"{name}.yaml", tmp_path / "offline")
    summary = world_summary(got)
    assert summary["goal_reached"] and want["goal_reached"]
    assert summary["collisions"] == 0
    assert abs(summary[clearance] - want[clearance]) <= 0.05
    assert abs(summary["time_to_goal"] - want["time_to_goal"]) <= 2 * scenario.controller.tau
    assert {s["outcome"] for s in loop.status} == {"SOLVED"}  # no watchdog tripped


@pytest.mark.slow
def test_the_same_across_two_processes_of_the_console_scripts(tmp_path, thesis):
    name = "thesis_5_5_crossing"
    scenario_file = ROOT / "scenarios" / f"{name}.yaml"
    params = tmp_path / "params.yaml"
    tool = str(BIN / "mpc-casadi-ros")
    assert subprocess.run([tool, "params", str(scenario_file), "--out", str(params)],
                          timeout=60).returncode == 0
    env = separate_domain()
    ctrl = subprocess.Popen([tool, "controller", "--ros-args", "--params-file", str(params)],
                            stderr=subprocess.PIPE, text=True, env=env)
    try:
        sim = subprocess.run([tool, "sim", str(scenario_file), "--out", str(tmp_path / "ros")],
                             capture_output=True, text=True, timeout=GUARD, env=env)
    finally:
        ctrl.send_signal(signal.SIGTERM)
        _, ctrl_log = ctrl.communicate(timeout=30)
    assert sim.returncode == 0, sim.stderr
    assert ctrl.returncode == 130, ctrl_log  # stopped by the signal, after a zero command
    assert ctrl_log.count("solver: daqp solver, N=20") == 1  # configure said which, once
    got = json.loads((tmp_path / "ros" / "summary.json").read_text())
    want = offline(scenario_file, tmp_path / "offline")
    assert got["goal_reached"] and got["collisions"] == 0
    assert abs(got["min_clearance"] - want["min_clearance"]) <= 0.05


def _braking_checks(loop: Loop, scenario, kind: str) -> None:
    """Every command within the acceleration limit; the watchdog's hold brakes to a stop
    and the node resumes the plan after it."""
    du_max = scenario.robot.a_max * scenario.controller.tau
    u = np.array([s["u"] for s in loop.status])
    assert np.all(np.abs(np.diff(u, axis=0)) <= du_max * (1 + 1e-9) + 1e-12)
    held = np.array([s["outcome"] == "HOLD" for s in loop.status])
    assert held.sum() >= 5 and all(kind in s["detail"] for s in np.array(loop.status)[held])
    first, last = np.flatnonzero(held)[[0, -1]]
    assert np.linalg.norm(u[first - 1]) > 0.2  # it was driving
    speeds = np.linalg.norm(u[first:last + 1], axis=1)
    assert np.all(np.diff(speeds) <= 1e-12) and speeds[-1] <= 1e-9  # braked to a stop
    after = loop.status[last + 1:]
    assert after and all(s["outcome"] == "SOLVED" for s in after)
    assert np.linalg.norm(u[-1]) > 0.05 or loop.sim.result.goal_reached  # resumed


@pytest.mark.slow
@pytest.mark.parametrize("parameter, kind, line", [
    ("odom_enabled", "odometry is", "braking: odometry is"),
    ("scan_enabled", "the scan is", "braking: the scan is"),
])
def test_stale_odometry_and_a_silent_scan_brake_within_the_limit_then_resume(
        ros, thesis, capfd, parameter, kind, line):
    scenario = thesis("thesis_5_5_crossing")
    muted = {"n": None}

    def hook(loop: Loop) -> None:
        n = len(loop.status)
        if n == 60:
            loop.sim.set_parameters([Parameter(parameter, value=False)])
        elif n == 75:
            loop.sim.set_parameters([Parameter(parameter, value=True)])
            muted["n"] = n

    loop = Loop(ros, scenario, hook).run()
    assert loop.sim.result.goal_reached and muted["n"] == 75
    _braking_checks(loop, scenario, kind)
    err = capfd.readouterr().err
    assert err.count(line) == 1, err  # said once, not every step
    assert err.count("resuming:") == 1


@pytest.mark.slow
def test_a_plan_in_another_frame_brakes_until_a_usable_plan_comes(ros, thesis, capfd):
    scenario = thesis("thesis_5_5_crossing")
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)

    def hook(loop: Loop) -> None:
        n = len(loop.status)
        if n in (40, 55):
            frame = "map" if n == 40 else "odom"
            pts = scenario.reference.waypoints if n == 40 else [loop.sim.world.p.tolist(),
                                                                 scenario.reference.waypoints[-1]]
            loop.planner.publish(convert.path(0, frame, pts))

    loop = Loop(ros, scenario, hook)
    loop.planner = loop.probe.create_publisher(PathMsg, "plan", latched)
    loop.run()
    assert loop.sim.result.goal_reached
    _braking_checks(loop, scenario, "the plan is in frame 'map'")
    err = capfd.readouterr().err
    assert err.count("braking: the plan is in frame 'map', odometry in 'odom'") == 1


@pytest.mark.slow
def test_lifecycle_deactivate_publishes_zero_and_stops_cleanup_releases(ros, thesis):
    scenario = thesis("thesis_5_5_crossing")
    loop = Loop(ros, scenario)
    commands = []
    loop.probe.create_subscription(Twist, "cmd_vel", lambda m: commands.append(
        convert.command_values(m)), 100)
    loop.run(until=lambda lp: len(lp.status) >= 30)
    assert math.hypot(*commands[-1]) > 0.1  # driving
    assert loop.ctrl.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
    before = len(loop.status)
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        loop.executor.spin_once(timeout_sec=0.05)
    assert commands[-1] == (0.0, 0.0) and len(loop.status) == before  # zero, no more steps
    assert loop.probe.count_publishers("/cmd_vel") == 1
    assert loop.ctrl.trigger_cleanup() == TransitionCallbackReturn.SUCCESS
    assert loop.ctrl.pilot is None  # the controller and its solver are let go
    assert loop.probe.count_publishers("/cmd_vel") == 0


@pytest.mark.slow
def test_local_replanning_takes_the_node_round_people_standing_across_its_plan(ros, thesis):
    """scenarios/standing_cluster.yaml over topics, the simulator publishing the plan
    through the three people and the people it senses: the node's own detour
    (``local_replan``) reaches the goal without touching anyone."""
    scenario = thesis("standing_cluster")
    loop = Loop(ros, scenario, local_replan=True).run()
    summary = world_summary(loop.sim.result)
    assert summary["goal_reached"] and summary["collisions"] == 0
    assert summary["min_clearance"] > 0.45  # never inside anyone's intimate zone
    assert len(loop.ctrl.pilot.local.attempts) == 1
