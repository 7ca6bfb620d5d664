"""Socially-compliant position constraints (thesis 3.7.1).

* The personal space of a pedestrian is an asymmetric Gaussian (Eq. 3.82-3.85) whose four
  half-axes come from the experimental distances of Eq. 3.86-3.87; its boundary is the
  0.01 contour (Eq. 3.88).
* Algorithm 1: the relative velocity of the robot with respect to the pedestrian meets the
  pedestrian's virtual box (its circle enlarged by the robot) at P1; along the line from
  the pedestrian's centre through P1, Delta l_sl is the distance from the pedestrian's own
  circle (P2) to the personal-space boundary (P3).
* The constraint (Eq. 3.89, Fig. 3.10) is the tangent to the virtual box at P1, and
  Delta l_sl is its slack-relaxable margin.

Angles follow the thesis: theta_po is the pedestrian's heading minus pi/2, so alpha = 0
points to the pedestrian's right and alpha = pi/2 straight ahead. Everything is vectorised
over leading axes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..base.geometry import TINY

#: Hall's proxemic zones, on the gap between the bodies [m] (as HuNavSim measures them,
#: docs/metrics.md): within the intimate zone only those one is close to, within the
#: personal one friends.
INTIMATE_ZONE = 0.45
PERSONAL_ZONE = 1.2
#: The speed a robot may keep in contact with a person [m/s]: a creep, a tenth of walking
#: pace (control/proximity.py).
CREEP_SPEED = 0.05
#: Value of the personal-space function on its boundary (Eq. 3.88).
BOUNDARY_VALUE = 0.01
#: Below this speed a pedestrian's heading is unknown: it is taken as facing the robot [m/s].
STILL_SPEED = 0.05
#: Below this relative speed the robot's motion gives no ray to the virtual box: P1 is
#: its point nearest the robot [m/s].
NO_RELATIVE_SPEED = 1e-9
#: A P1 this close to the pedestrian's centre gives no direction: +x is taken [m].
DIRECTION_TOL = 1e-9

PassingSide = Literal["left", "right"]


@dataclass(frozen=True)
class PersonalSpace:
    """Experimental distances of the personal space (thesis 3.7.1, from its ref. [22])."""

    l_r: float = 0.5
    """Length of the intimate-zone box [m]."""
    d_h0: float = 1.2
    """Distance of the frontal limit from the box at rest [m] (Eq. 3.86)."""
    d_h_per_speed: float = 1.0
    """Growth of the frontal distance with the pedestrian's speed [s] (Eq. 3.86)."""
    d_r: float = 0.8
    """Distance of the rear limit [m]."""
    d_wide: float = 0.8
    """Distance of the limit on the side the robot should not pass [m] (thesis d_l)."""
    d_narrow: float = 0.5
    """Distance of the limit on the passing side [m] (thesis d_s)."""
    passing_side: PassingSide = "left"
    """Side of the pedestrian on which robots pass, which gets ``d_narrow``. ``left`` is the
    thesis's convention (d_s < d_l on the pedestrian's left)."""

    def sides(self) -> tuple[float, float]:
        """The limits on the pedestrian's right and left [m]: the passing side's is
        ``d_narrow``."""
        return ((self.d_wide, self.d_narrow) if self.passing_side == "left"
                else (self.d_narrow, self.d_wide))

    def sigmas(self, speed) -> tuple[np.ndarray, float, float, float]:
        """(sigma_h (front, grows with speed), sigma_r (rear), sigma_right, sigma_left) [m]."""
        right, left = self.sides()
        d_h = self.d_h0 + self.d_h_per_speed * np.asarray(speed, dtype=float)
        return sigma(d_h, self.l_r), sigma(self.d_r, self.l_r), sigma(right, self.l_r), sigma(
            left, self.l_r)


def sigma(d, l_r: float):
    """Eq. 3.87: sigma = 1/2 sqrt((d + l_r/2)^2 / ln 10), so the limit has value 0.01."""
    return 0.5 * (np.asarray(d, dtype=float) + 0.5 * l_r) / math.sqrt(math.log(10.0))


def _axes(ps: PersonalSpace, alpha, speed):
    """sigma_x, sigma_y of Eq. 3.85 for angles alpha (relative to theta_po)."""
    s_h, s_r, s_right, s_left = ps.sigmas(speed)
    alpha = np.asarray(alpha, dtype=float)
    sx = np.where(np.cos(alpha) >= 0.0, s_right, s_left)  # thesis: sigma_l right, sigma_s left
    sy = np.where(np.sin(alpha) >= 0.0, s_h, s_r)
    return sx, sy


def _theta_po(velocity, towards) -> np.ndarray:
    """Heading minus pi/2; a still pedestrian is taken as facing ``towards`` (a direction)."""
    v = np.asarray(velocity, dtype=float)
    t = np.asarray(towards, dtype=float)
    still = np.linalg.norm(v, axis=-1) < STILL_SPEED
    d = np.where(still[..., None], t, v)
    return np.arctan2(d[..., 1], d[..., 0]) - 0.5 * math.pi


def value(ps: PersonalSpace, points, centre, velocity, towards=(1.0, 0.0)) -> np.ndarray:
    """Personal-space function PSf at ``points`` (..., 2) (Eq. 3.83-3.85)."""
    rel = np.asarray(points, dtype=float) - np.asarray(centre, dtype=float)
    speed = np.linalg.norm(np.asarray(velocity, dtype=float), axis=-1)
    alpha = np.arctan2(rel[..., 1], rel[..., 0]) - _theta_po(velocity, towards)
    sx, sy = _axes(ps, alpha, speed)
    d2 = np.einsum("...i,...i->...", rel, rel)
    return np.exp(-(d2 * np.cos(alpha) ** 2 / (2 * sx**2) + d2 * np.sin(alpha) ** 2 / (2 * sy**2)))


def boundary_radius(ps: PersonalSpace, alpha, speed) -> np.ndarray:
    """Distance from the centre to the 0.01 contour in direction alpha (Eq. 3.88) [m]."""
    alpha = np.asarray(alpha, dtype=float)
    sx, sy = _axes(ps, alpha, speed)
    k = np.cos(alpha) ** 2 / (2 * sx**2) + np.sin(alpha) ** 2 / (2 * sy**2)
    return np.sqrt(-math.log(BOUNDARY_VALUE) / k)


def boundary(ps: PersonalSpace, centre, velocity, n: int = 180,
             towards=(1.0, 0.0)) -> np.ndarray:
    """The personal-space boundary as a closed polygon (n + 1, 2), for plots."""
    alpha = np.linspace(-math.pi, math.pi, n + 1)
    speed = float(np.linalg.norm(velocity))
    rho = boundary_radius(ps, alpha, speed)
    ang = alpha + float(_theta_po(velocity, towards))
    return np.asarray(centre, dtype=float) + rho[:, None] * np.stack(
        [np.cos(ang), np.sin(ang)], axis=1)


def _first_hit(origin, direction, centre, radius):
    """Distance along ``direction`` (unit) from ``origin`` to the circle; NaN on a miss or
    when the origin is inside."""
    oc = origin - centre
    b = np.einsum("...i,...i->...", direction, oc)
    c = np.einsum("...i,...i->...", oc, oc) - radius**2
    disc = b * b - c
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    return np.where((disc >= 0) & (c > 0) & (t >= 0), t, np.nan)


def contact_direction(robot, robot_velocity, centre, velocity, radius):
    """Unit vector from the pedestrian's centre to P1 (Algorithm 1, line 1).

    P1 is where the robot's velocity relative to the pedestrian first meets the circle of
    ``radius`` (the virtual box) around ``centre``. When that ray misses (no collision
    course, or no relative motion) or the robot is already inside, P1 is the point of the
    circle nearest the robot, as for the plain constraints.
    """
    robot, centre = np.asarray(robot, dtype=float), np.asarray(centre, dtype=float)
    v_rel = np.asarray(robot_velocity, dtype=float) - np.asarray(velocity, dtype=float)
    speed = np.linalg.norm(v_rel, axis=-1, keepdims=True)
    u = v_rel / np.maximum(speed, TINY)
    t = _first_hit(robot, u, centre, radius)
    hit = np.isfinite(t) & (speed[..., 0] > NO_RELATIVE_SPEED)
    p1 = robot + np.where(hit, t, 0.0)[..., None] * u
    away = np.where(hit[..., None], p1 - centre, robot - centre)
    norm = np.linalg.norm(away, axis=-1, keepdims=True)
    fallback = np.zeros_like(away)
    fallback[..., 0] = 1.0
    return np.where(norm > DIRECTION_TOL, away / np.maximum(norm, TINY), fallback)


def delta_l_sl(ps: PersonalSpace, robot, robot_velocity, centre, velocity, ped_radius,
               box_radius):
    """Algorithm 1: Delta l_sl [m] and the unit direction centre -> P1.

    box_radius: radius of the virtual box (pedestrian + robot) [m]; ped_radius: the
    pedestrian's own circle (the reduced box) [m]. Delta l_sl = |P2 P3| where P2 and P3
    are on the line centre -> P1 at the reduced box and at the personal-space boundary;
    it is 0 where the boundary lies inside the pedestrian's circle.
    """
    centre = np.asarray(centre, dtype=float)
    velocity = np.asarray(velocity, dtype=float)
    u = contact_direction(robot, robot_velocity, centre, velocity, box_radius)
    towards = np.asarray(robot, dtype=float) - centre
    alpha = np.arctan2(u[..., 1], u[..., 0]) - _theta_po(velocity, towards)
    speed = np.linalg.norm(velocity, axis=-1)
    rho = boundary_radius(ps, alpha, speed)
    return np.maximum(rho - np.asarray(ped_radius, dtype=float), 0.0), u


def social_half_planes(centres, velocity, robot_pred, robot_velocity, ped_radius,
                       contact_radius, ps: PersonalSpace):
    """Socially-compliant half-planes along the horizon (Eq. 3.89, Fig. 3.10).

    centres: predicted pedestrian centres (..., N+1, 2); velocity (..., 2); robot_pred,
    robot_velocity: predicted P and its velocity (N+1, 2); ped_radius, contact_radius (...,):
    the pedestrian's circle and the virtual box as the MPC sees it (r_robot + r_pedestrian
    + epsilon) [m]. Leading axes are pedestrians. Returns (h, l, dl) like
    :func:`mpc_casadi.control.constraints.obstacle_half_planes`: h . xi <= l is the tangent at P1,
    dl = Delta l_sl (|h| = 1, so Delta l = Delta l_sl, Eq. 3.75).
    """
    centres = np.asarray(centres, dtype=float)
    vel = np.broadcast_to(np.asarray(velocity, dtype=float)[..., None, :], centres.shape)
    ped_radius = np.asarray(ped_radius, dtype=float)[..., None]
    contact_radius = np.asarray(contact_radius, dtype=float)[..., None]
    dl, u = delta_l_sl(ps, robot_pred, robot_velocity, centres, vel, ped_radius, contact_radius)
    h = -u
    l = -(np.einsum("...i,...i->...", u, centres) + contact_radius)
    return h, l, dl
