"""The anchor point P_A behind one obstacle and the avoidance trajectory T_A through it
(thesis 4.2, Eq. 4.24-4.25), in the obstacle's own frame.

Both readings of the thesis's gaps (Eq. 4.24 cannot hold literally; Eq. 4.25 is missing)
are written down here and in docs/algorithm.md.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from .collision import ObstacleFrame

#: A tangent with 1 - cos(theta) below this (touching E at its front, parallel to l_b) is
#: not used: it would meet l_b far away.
PARALLEL_TOL = 1e-3


def _side(value: float, fallback: float) -> float:
    if abs(value) > 1e-12:
        return 1.0 if value > 0 else -1.0
    return 1.0 if fallback >= -1e-12 else -1.0


class AnchorKind(enum.Enum):
    """How P_A was found from the reference point (see :func:`get_anchor_point`)."""

    TANGENT = "tangent"
    ESCAPE = "escape"
    CORNER = "corner"


@dataclass(frozen=True)
class LocalFrame:
    """Obstacle j's frame: x along V_o, y along n, origin P_o; E is |q| <= d_s."""

    p_o: tuple[float, float]
    e: tuple[float, float]
    n: tuple[float, float]
    d_s: float

    @classmethod
    def of(cls, frame: ObstacleFrame, j: int) -> LocalFrame:
        # Python floats: the scalar arithmetic below is faster on them than on NumPy's
        return cls(tuple(frame.p_o[j].tolist()), tuple(frame.e[j].tolist()),
                   tuple(frame.n[j].tolist()), float(frame.d_s[j]))

    def to_local(self, p) -> tuple[float, float]:
        dx, dy = float(p[0]) - self.p_o[0], float(p[1]) - self.p_o[1]
        return dx * self.e[0] + dy * self.e[1], dx * self.n[0] + dy * self.n[1]

    def to_world(self, x: float, y: float) -> np.ndarray:
        return np.array([self.p_o[0] + x * self.e[0] + y * self.n[0],
                         self.p_o[1] + x * self.e[1] + y * self.n[1]])


def get_anchor_point(p_ref: np.ndarray, local: LocalFrame, exit_lat: float
                     ) -> tuple[np.ndarray, float, AnchorKind, np.ndarray | None]:
    """P_A for an obstacle seen from p_ref: (P_A, side sigma, kind, escape point or None).

    Eq. 4.24 cannot hold as written (P_A is on l_b, so d_perp(P_A, l_b) = 0 for both
    tangents). Reading: of the two tangents from p_ref to E, take the one whose tangency
    point lies furthest behind the obstacle's centre (Eq. 4.24 applied to the tangency
    point, with the line through P_o instead of l_b): the tangent that passes behind the
    obstacle; P_A is where it meets l_b. Exact ties (p_ref dead ahead or behind) take the
    side the reference leaves the corridor on.

    From inside the corridor ahead of the centre the tangent would run towards the
    oncoming obstacle: the trajectory first escapes sideways (perpendicular to V_o) to
    l_s and P_A = P_A,s (kind ESCAPE). Inside E behind its centre there is no tangent and
    P_A = P_A,s (kind CORNER).
    """
    d_s = local.d_s
    a, b = local.to_local(p_ref)
    r = math.sqrt(a * a + b * b)  # not math.hypot, Python's own: C's sqrt rounds alike
    if abs(b) < d_s and a >= 0.0:
        sigma = _side(b, exit_lat)
        return (local.to_world(-d_s, sigma * d_s), sigma, AnchorKind.ESCAPE,
                local.to_world(a, sigma * d_s))
    if r < d_s or r == 0.0:
        sigma = _side(b, exit_lat)
        return local.to_world(-d_s, sigma * d_s), sigma, AnchorKind.CORNER, None
    phi, alpha = math.atan2(b, a), math.acos(min(d_s / r, 1.0))
    th1, th2 = phi + alpha, phi - alpha
    c1, c2 = math.cos(th1), math.cos(th2)
    if abs(c1 - c2) > 1e-12:
        theta = th1 if c1 < c2 else th2
    else:
        theta = th1 if _side(math.sin(th1), 0.0) == _side(exit_lat, 1.0) else th2
    theta %= 2.0 * math.pi
    if 1.0 - math.cos(theta) <= PARALLEL_TOL:  # tangent at E's front, parallel to l_b
        sigma = _side(b, exit_lat)
        return local.to_world(-d_s, sigma * d_s), sigma, AnchorKind.CORNER, None
    # The tangent at angle theta, x cos + y sin = d_s, meets l_b (x = -d_s) here:
    y_a = d_s / math.tan(0.5 * theta) if abs(math.sin(theta)) > 1e-15 else b
    return local.to_world(-d_s, y_a), _side(y_a, _side(b, exit_lat)), AnchorKind.TANGENT, None


def get_avoidance_trajectory(p_ref: np.ndarray, p_a: np.ndarray, sigma: float,
                             local: LocalFrame, escape: np.ndarray | None,
                             exit_point: np.ndarray, p_f: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Corners of T_A = L_s, L, L_f from p_ref to p_f, and (P_A,s, P_A,f).

    The thesis's Eq. 4.25 (P_A,s, P_A,f) is missing. Reading: they are the back corners
    of the swept corridor, l_s and l_f met with l_b; after P_A the trajectory runs along
    l_b (velocity perpendicular to V_o) to the corner on the side where the reference
    leaves the corridor, then straight to P_f. Every leg then lies behind the obstacle or
    outside its corridor, so it stays outside E at every later time if V_o holds.
    """
    d_s = local.d_s
    p_as, p_af = local.to_world(-d_s, sigma * d_s), local.to_world(-d_s, -sigma * d_s)
    exit_lon, exit_lat = local.to_local(exit_point)
    lat_a = local.to_local(p_a)[1]
    head = [p_ref, p_a] if escape is None else [p_ref, escape, p_a]
    if abs(exit_lat) <= d_s and exit_lon < -d_s:  # leaves behind l_b
        tail = [p_f]
    elif _side(exit_lat, sigma) == sigma:  # leaves on the anchor's side
        tail = [p_f] if abs(lat_a) >= d_s else [p_as, p_f]
    else:
        tail = [p_af, p_f]
    return np.array(head + tail, float), p_as, p_af
