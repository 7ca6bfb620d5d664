"""What one control step saw and decided, as ``visualization_msgs/MarkerArray`` for RViz.

Namespaces: ``people`` (a cylinder per tracked person and an arrow of its velocity),
``half_planes`` (each active constraint's contact line, red, and the line its margin
holds P behind, orange, at the first constrained stage), ``anchor_points`` and
``merging_points`` (the anchor-point generator's, thesis Chapter 4). Each array starts with
a DELETEALL, so nothing of an older step lingers.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from ..control.constraints import INACTIVE, HalfPlanes
from .convert import header

#: Half-length of a drawn constraint line [m].
LINE_HALF_LENGTH = 1.5
_RED, _ORANGE = ColorRGBA(r=0.9, g=0.1, b=0.1, a=0.9), ColorRGBA(r=1.0, g=0.6, b=0.0, a=0.7)
_BLUE, _GREEN = ColorRGBA(r=0.1, g=0.4, b=0.9, a=0.6), ColorRGBA(r=0.1, g=0.8, b=0.2, a=0.9)
_PURPLE = ColorRGBA(r=0.6, g=0.2, b=0.8, a=0.9)


def _point(x: float, y: float) -> Point:
    return Point(x=float(x), y=float(y), z=0.0)


def _marker(stamp: int, frame: str, ns: str, ident: int, kind: int, color: ColorRGBA,
            scale: tuple[float, float, float]) -> Marker:
    m = Marker(header=header(stamp, frame), ns=ns, id=ident, type=kind, action=Marker.ADD,
               color=color)
    m.pose.orientation.w = 1.0
    m.scale.x, m.scale.y, m.scale.z = scale
    return m


def constraint_lines(planes: HalfPlanes, p: np.ndarray, stage: int = 1
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Contact lines and margin lines of the active slots at ``stage``, each drawn
    around the foot of P on it: two arrays (k, 2, 2) of segment end points [m]."""
    active = planes.source != INACTIVE
    h = planes.h[active, stage]
    out = []
    for offset in (planes.l[active, stage], (planes.l - planes.dl)[active, stage]):
        foot = p + (offset - h @ p)[:, None] * h
        along = LINE_HALF_LENGTH * np.column_stack([-h[:, 1], h[:, 0]])
        out.append(np.stack([foot - along, foot + along], axis=1))
    return out[0], out[1]


def markers(stamp: int, frame: str, people: np.ndarray, planes: HalfPlanes | None,
            p: np.ndarray, record: dict | None) -> MarkerArray:
    """The step's markers: ``people`` (n, 5) [x, y, vx, vy, r], the constraints used with
    P at ``p``, and the anchor-point generator's ``record`` (``anchor/loop.py``) if any."""
    out = [Marker(header=header(stamp, frame), action=Marker.DELETEALL)]
    for i, (x, y, vx, vy, r) in enumerate(np.asarray(people, dtype=float).reshape(-1, 5)):
        body = _marker(stamp, frame, "people", 2 * i, Marker.CYLINDER, _BLUE,
                       (2 * r, 2 * r, 0.2))
        body.pose.position = _point(x, y)
        arrow = _marker(stamp, frame, "people", 2 * i + 1, Marker.ARROW, _BLUE,
                        (0.05, 0.1, 0.1))
        arrow.points = [_point(x, y), _point(x + vx, y + vy)]
        out += [body, arrow]
    if planes is not None:
        for ident, (lines, color) in enumerate(zip(constraint_lines(planes, p),
                                                   (_RED, _ORANGE), strict=True)):
            m = _marker(stamp, frame, "half_planes", ident, Marker.LINE_LIST, color,
                        (0.03, 0.0, 0.0))
            m.points = [_point(*end) for segment in lines for end in segment]
            out.append(m)
    if record is not None:
        for ns, key, color in (("anchor_points", "anchor_point", _GREEN),
                               ("merging_points", "merging_point", _PURPLE)):
            pts = np.asarray(record[key], dtype=float).reshape(-1, 2)
            pts = pts[np.all(np.isfinite(pts), axis=1)]
            m = _marker(stamp, frame, ns, 0, Marker.SPHERE_LIST, color, (0.15, 0.15, 0.15))
            m.points = [_point(*q) for q in pts]
            out.append(m)
    return MarkerArray(markers=out)
