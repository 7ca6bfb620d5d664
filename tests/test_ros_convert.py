"""ROS messages to and from the package's arrays (``mpc_casadi/ros/convert.py``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="needs the 'ros' extra: pip install -e '.[ros]'")

from sensor_msgs.msg import PointField  # noqa: E402

from mpc_casadi.perception.laser import LaserSpec  # noqa: E402
from mpc_casadi.ros import convert  # noqa: E402

pytestmark = pytest.mark.ros


def test_a_full_scan_comes_back_as_it_went_out_to_float32():
    spec = LaserSpec(range_max=10.0, resolution_deg=0.33)
    ranges = np.where(np.arange(spec.n_beams) % 7 == 0, np.inf,
                      np.linspace(0.5, 9.5, spec.n_beams))
    back_spec, back = convert.scan_ranges(convert.laser_scan(10**9, "base_link", spec, ranges))
    assert back_spec.n_beams == spec.n_beams and back_spec.angle_step == spec.angle_step
    assert np.array_equal(np.isinf(back), np.isinf(ranges))
    ok = np.isfinite(ranges)
    assert np.allclose(back[ok], ranges[ok], rtol=1e-7)


def test_a_partial_scan_fills_the_circle_and_drops_readings_out_of_range():
    msg = convert.laser_scan(0, "laser", LaserSpec(range_max=5.0, resolution_deg=1.0),
                             np.full(360, 2.0))
    msg.angle_min, msg.ranges = -math.pi / 2, [1.0, float("nan"), 6.0, 0.01, 3.0]
    msg.range_min = 0.05
    spec, ranges = convert.scan_ranges(msg)
    assert spec.n_beams == 360 and np.isfinite(ranges).sum() == 2
    assert ranges[90] == 1.0 and ranges[94] == 3.0  # beams at -90 and -86 degrees


def test_people_and_odometry_round_trip():
    people = np.array([[1.0, 2.0, 0.3, -0.4, 0.3], [-5.0, 0.5, 0.0, 0.0, 0.25]])
    cloud = convert.people_cloud(5, "odom", people, [7, 9])
    got, ids = convert.people_of(cloud)
    assert np.array_equal(got, people) and ids.tolist() == [7, 9]
    cloud.fields = [f for f in cloud.fields if f.name != "radius"]
    with pytest.raises(ValueError, match="no float field 'radius'"):
        convert.people_of(cloud)
    cloud = convert.people_cloud(5, "odom", people, [7, 9])
    cloud.fields[0].datatype = PointField.INT32
    with pytest.raises(ValueError, match="'x'"):
        convert.people_of(cloud)
    for yaw in (0.0, 1.2, -3.0, math.pi):
        odom = convert.odometry(123, "odom", "base_link", [1.0, -2.0, yaw], 0.3, 0.1)
        pose = convert.odometry_pose(odom)
        assert pose[:2].tolist() == [1.0, -2.0]
        assert math.remainder(pose[2] - yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    assert convert.seconds(convert.stamp_of(12_345_678_901)) == pytest.approx(12.345678901)


def test_scan_ranges_follow_rep_117_and_refuse_unusable_headers():
    import math as _m

    from sensor_msgs.msg import LaserScan

    from mpc_casadi.ros.inputs import count

    msg = LaserScan(angle_min=-_m.pi, angle_increment=_m.pi / 4, range_min=0.1,
                    range_max=5.0)
    msg.ranges = [1.0, 5.0, float("inf"), float("nan"), float("-inf"), 0.0, -1.0, 0.05]
    _, ranges = convert.scan_ranges(msg)
    assert ranges[0] == 1.0 and np.isposinf(ranges[1:3]).all() and np.isnan(ranges[3:]).all()
    assert count(ranges) == type(count(ranges))(returns=1, free=2, invalid=5)
    for name, value in (("range_max", float("nan")), ("angle_increment", float("inf")),
                        ("range_max", 0.0), ("angle_increment", 1e-6)):
        bad = LaserScan(angle_min=-_m.pi, angle_increment=_m.pi / 4, range_min=0.1,
                        range_max=5.0)
        setattr(bad, name, value)
        with pytest.raises(ValueError, match=f"scan refused: {name}"):
            convert.scan_ranges(bad)


@pytest.mark.parametrize("last_seen, blind_after", [(0.9, True), (8.4, True), (8.6, False),
                                                    (9.9, False), (None, False)])
def test_an_empty_scan_is_blind_only_after_a_wall_that_cannot_have_left_the_range(
        last_seen, blind_after):
    from mpc_casadi.ros.inputs import Reason, ScanWatch

    watch, free = ScanWatch(0.5), np.full(8, np.inf)
    if last_seen is not None:  # a wall (or a person walking away) last seen this far [m]
        watch.add(0.0, np.array([last_seen, *free[1:]]), 10.0)
    for t, timed_out in ((0.2, False), (0.5, False), (0.6, True), (5.0, True)):
        watch.add(t, free, 10.0)
        want = Reason.SCAN_EMPTY if timed_out and blind_after else None
        assert watch.blind(t) is want
    watch.add(5.2, np.full(8, np.nan), 10.0)
    assert watch.blind(5.2) is Reason.SCAN_INVALID  # no information at all: at once
    watch.add(5.4, np.array([3.0, *free[1:]]), 10.0)
    assert watch.blind(5.4) is None
