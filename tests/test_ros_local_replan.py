"""The controller node's local replanning (``mpc_casadi/ros/local_replan.py``): a plan
through three people standing across it, republished every second as a planner server
does. With ``local_replan`` the node plans round them and reaches the plan's end; without
it, it waits in front of them and reports stuck."""

from __future__ import annotations

import numpy as np
import pytest

from mpc_casadi.base.model import rk4_unicycle
from mpc_casadi.perception import laser
from mpc_casadi.ros.inputs import Reason
from mpc_casadi.ros.params import from_parameters, scenario_of
from mpc_casadi.ros.pilot import Pilot
from mpc_casadi.sim import adapters
from mpc_casadi.sim.scenario_file import ScenarioError

SPEC = laser.LaserSpec(range_max=10.0, resolution_deg=1.0)
#: scenarios/standing_cluster.yaml's: a slanted, offset plan; 0.36-0.62 m between bodies
PLAN = np.array([[1.0, 2.0], [11.0, 6.0]])
PEOPLE = np.array([[6.705, 3.356, 0.0, 0.0, 0.3], [6.699, 4.312, 0.0, 0.0, 0.3],
                   [6.097, 5.008, 0.0, 0.0, 0.3]])


def _drive(local_replan: bool, seconds: float = 45.0) -> tuple[Pilot, list, np.ndarray]:
    params = from_parameters({"local_replan": local_replan, "people_topic": "people",
                              "xy_goal_tolerance": 0.25, "desired_linear_vel": 0.36})
    pilot = Pilot(params, adapters.build_controller(scenario_of(params),
                                                    notify=lambda m: None))
    tau, pose, ticks, poses = pilot.ctrl.settings.tau, np.array([1.0, 2.0, 0.3805]), [], []
    for k in range(int(seconds / tau)):
        t = k * tau
        if k % 5 == 0:  # the planner server's path, again every second, through them
            pilot.plan("odom", PLAN)
        pilot.odometry(t, "odom", pose)
        pilot.scan(t, SPEC, np.full(SPEC.n_beams, np.inf))
        pilot.people(t, "odom", PEOPLE, np.arange(3))
        ticks.append(pilot.tick(t))
        poses.append(pose)
        pose = rk4_unicycle(pose, ticks[-1].v, ticks[-1].omega, tau, 10)
    return pilot, ticks, np.array(poses)


@pytest.mark.slow
def test_with_local_replanning_the_node_goes_round_people_standing_across_its_plan():
    pilot, ticks, poses = _drive(True)
    ends = [i for i, t in enumerate(ticks) if t.reason is Reason.PLAN_END]
    assert ends, "the plan's end was never reached"
    assert np.linalg.norm(poses[ends[0]][:2] - PLAN[-1]) <= 0.25 + 0.05
    clearance = np.linalg.norm(poses[:, None, :2] - PEOPLE[None, :, :2], axis=2) - 0.7
    assert clearance.min() > 0.45  # never inside anyone's intimate zone
    # one detour, kept while the same plan came again every second still blocked (taken
    # each time, it would be replanned every interval), and the plan taken again past them
    assert [a.trigger.value for a in pilot.local.attempts] == ["blocked"]
    assert pilot.local.detour is None


@pytest.mark.slow
def test_without_local_replanning_the_node_waits_in_front_of_them_and_says_stuck():
    pilot, ticks, poses = _drive(False, seconds=30.0)
    assert pilot.local is None
    assert not any(t.reason is Reason.PLAN_END for t in ticks)
    assert any(t.stuck for t in ticks)
    assert np.linalg.norm(poses[-1][:2] - PLAN[-1]) > 3.0


@pytest.mark.parametrize(("values", "expected"), [
    ({"local_replan": True, "plan_mode": "track"},
     "local_replan: a detour is followed by progress, and plan_mode is track"),
    ({"local_replan": "yes"}, "local_replan: Input should be a valid boolean"),
    ({"local_replan": True, "replan.inflation": -0.5}, "replan.inflation: Input should be "
                                                       "greater than or equal to 0"),
])
def test_bad_local_replanning_settings_are_one_line(values, expected):
    with pytest.raises(ScenarioError, match=expected) as err:
        from_parameters(values, "ros/p.yaml")
    assert "\n" not in str(err.value) and str(err.value).startswith("ros/p.yaml: ")
