"""ROS messages to and from the arrays of the rest of the package.

Poses are axle poses [x m, y m, theta rad] in one fixed frame (the odometry's, which the
plan must share: there is no tf here). Times are seconds as floats on the way in and
integer nanoseconds on the way out, so a simulated clock stepping by tau stays exact.

Tracked people travel as ``sensor_msgs/PointCloud2`` with float64 fields ``x, y, vx, vy,
radius, id``: the registries hold no people message, and a point cloud with named
fields carries a header (frame, stamp) and reads in any ROS tool.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry, Path
from sensor_msgs.msg import LaserScan, PointCloud2, PointField
from std_msgs.msg import Header

from ..perception.laser import LaserSpec
from .inputs import finite_header

#: Most beams a scan may have (0.01 degree apart).
MAX_BEAMS = 36000

#: The fields of a people cloud, in order, each a float64.
PEOPLE_FIELDS = ("x", "y", "vx", "vy", "radius", "id")
_PEOPLE_DTYPE = np.dtype([(name, "<f8") for name in PEOPLE_FIELDS])


def seconds(stamp: Time) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def stamp_of(nanoseconds: int) -> Time:
    return Time(sec=int(nanoseconds // 1_000_000_000), nanosec=int(nanoseconds % 1_000_000_000))


def header(nanoseconds: int, frame: str) -> Header:
    return Header(stamp=stamp_of(nanoseconds), frame_id=frame)


def yaw_of(q) -> float:
    """Heading [rad] of a quaternion (rotation about z; roll and pitch ignored)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def odometry_pose(msg: Odometry) -> np.ndarray:
    """The axle pose (3,) of an odometry message."""
    p = msg.pose.pose
    return np.array([p.position.x, p.position.y, yaw_of(p.orientation)])


def odometry(nanoseconds: int, frame: str, child: str, pose, v: float, omega: float
             ) -> Odometry:
    """Odometry of the axle pose moving at (v [m/s], omega [rad/s])."""
    msg = Odometry(header=header(nanoseconds, frame), child_frame_id=child)
    p = msg.pose.pose
    p.position.x, p.position.y = float(pose[0]), float(pose[1])
    p.orientation.z, p.orientation.w = math.sin(pose[2] / 2.0), math.cos(pose[2] / 2.0)
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = float(v), float(omega)
    return msg


def laser_scan(nanoseconds: int, frame: str, spec: LaserSpec, ranges) -> LaserScan:
    """A full-circle scan, beams in the sensor's order (``LaserSpec.beam_angles``)."""
    n = spec.n_beams
    msg = LaserScan(header=header(nanoseconds, frame), angle_min=-math.pi,
                    angle_increment=spec.angle_step, range_min=0.0,
                    range_max=spec.range_max)
    msg.angle_max = -math.pi + (n - 1) * spec.angle_step
    msg.ranges = np.asarray(ranges, dtype=np.float32).tolist()
    return msg


def scan_ranges(msg: LaserScan, noise_std: float = 0.0) -> tuple[LaserSpec, np.ndarray]:
    """The scan as a full circle of evenly spaced beams in the sensor's order: its
    :class:`LaserSpec` and ranges (n,) [m] after REP 117 (``inputs.py``): finite for a
    return, ``+inf`` for no return within range (``+inf``, or at or above ``range_max``),
    NaN for no information (NaN, ``-inf``, below ``range_min``, or a beam outside the
    message's arc). Raises ValueError (one line) for header numbers it cannot use."""
    bad = finite_header(angle_min=msg.angle_min, angle_increment=msg.angle_increment,
                        range_min=msg.range_min, range_max=msg.range_max)
    if bad:
        raise ValueError(bad)
    if not msg.angle_increment >= 2.0 * math.pi / MAX_BEAMS:
        raise ValueError(f"scan refused: angle_increment {msg.angle_increment!r}; expected "
                         f"at least 2 pi / {MAX_BEAMS}")
    if not msg.range_max > max(msg.range_min, 0.0):
        raise ValueError(f"scan refused: range_max {msg.range_max!r}; expected above "
                         f"range_min and 0")
    n = max(1, round(2.0 * math.pi / msg.angle_increment))
    spec = LaserSpec(range_max=float(msg.range_max), resolution_deg=360.0 / n,
                     noise_std=noise_std)
    got = np.asarray(msg.ranges, dtype=float)
    with np.errstate(invalid="ignore"):
        hit = (got >= msg.range_min) & (got < msg.range_max) & (got > 0)  # NaN: False
        free = got >= msg.range_max  # +inf too
    angles = msg.angle_min + msg.angle_increment * np.arange(len(got))
    beam = np.round((angles + math.pi) / spec.angle_step).astype(int) % n
    ranges = np.full(n, np.nan)
    ranges[beam[free]] = np.inf
    ranges[beam[hit]] = got[hit]
    return spec, ranges


def path_points(msg: Path) -> np.ndarray:
    """The plan's positions (M, 2) [m]."""
    return np.array([[p.pose.position.x, p.pose.position.y] for p in msg.poses],
                    dtype=float).reshape(-1, 2)


def path(nanoseconds: int, frame: str, points) -> Path:
    """A path through ``points`` (M, 2), each pose facing the next."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    h = header(nanoseconds, frame)
    step = np.diff(pts, axis=0)
    yaw = np.arctan2(step[:, 1], step[:, 0]) if len(step) else np.zeros(0)
    yaw = np.concatenate([yaw, yaw[-1:]]) if len(yaw) else np.zeros(len(pts))
    poses = []
    for (x, y), a in zip(pts.tolist(), yaw.tolist(), strict=True):
        pose = PoseStamped(header=h)
        pose.pose.position.x, pose.pose.position.y = x, y
        pose.pose.orientation.z, pose.pose.orientation.w = math.sin(a / 2), math.cos(a / 2)
        poses.append(pose)
    return Path(header=h, poses=poses)


def people_cloud(nanoseconds: int, frame: str, people, ids) -> PointCloud2:
    """People (n, 5) [x, y, vx, vy, r] with their ids (n,) as a point cloud."""
    people = np.asarray(people, dtype=float).reshape(-1, 5)
    rows = np.zeros(len(people), dtype=_PEOPLE_DTYPE)
    for i, name in enumerate(PEOPLE_FIELDS[:5]):
        rows[name] = people[:, i]
    rows["id"] = np.asarray(ids, dtype=float).reshape(-1)
    fields = [PointField(name=name, offset=8 * i, datatype=PointField.FLOAT64, count=1)
              for i, name in enumerate(PEOPLE_FIELDS)]
    return PointCloud2(header=header(nanoseconds, frame), height=1, width=len(people),
                       fields=fields, is_bigendian=False, point_step=_PEOPLE_DTYPE.itemsize,
                       row_step=_PEOPLE_DTYPE.itemsize * len(people), is_dense=True,
                       data=rows.tobytes())


def people_of(msg: PointCloud2) -> tuple[np.ndarray, np.ndarray]:
    """People (n, 5) [x, y, vx, vy, r] and their ids (n,) from a cloud whose fields
    include :data:`PEOPLE_FIELDS` (any order, float32 or float64); rows with a non-finite
    number are dropped."""
    kinds = {PointField.FLOAT32: "f4", PointField.FLOAT64: "f8"}
    by_name = {f.name: f for f in msg.fields}
    missing = [name for name in PEOPLE_FIELDS if name not in by_name
               or by_name[name].datatype not in kinds]
    if missing:
        raise ValueError(f"people cloud: no float field {missing[0]!r}; expected fields "
                         f"{', '.join(PEOPLE_FIELDS)}")
    order = ">" if msg.is_bigendian else "<"
    dtype = np.dtype({"names": list(PEOPLE_FIELDS),
                      "formats": [order + kinds[by_name[n].datatype] for n in PEOPLE_FIELDS],
                      "offsets": [by_name[n].offset for n in PEOPLE_FIELDS],
                      "itemsize": msg.point_step})
    count = msg.width * msg.height
    rows = np.frombuffer(bytes(msg.data), dtype=dtype, count=count)
    table = np.column_stack([rows[n].astype(float) for n in PEOPLE_FIELDS]).reshape(-1, 6)
    table = table[np.all(np.isfinite(table), axis=1)]
    return table[:, :5], table[:, 5].astype(int)


def command(v: float, omega: float, stamped: bool, nanoseconds: int, frame: str
            ) -> Twist | TwistStamped:
    """The unicycle command (v [m/s], omega [rad/s])."""
    twist = Twist()
    twist.linear.x, twist.angular.z = float(v), float(omega)
    if not stamped:
        return twist
    return TwistStamped(header=header(nanoseconds, frame), twist=twist)


def command_values(msg: Twist | TwistStamped) -> tuple[float, float]:
    """(v [m/s], omega [rad/s]) of a command."""
    twist = msg.twist if isinstance(msg, TwistStamped) else msg
    return float(twist.linear.x), float(twist.angular.z)
