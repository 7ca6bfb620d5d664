"""The one flat parameter vector ``p``: settings first, then the step data.

Every solver's step takes ``p`` (:func:`pack_parameters`); the generated C reads the same
offsets (:func:`parameter_layout`), and the layouts build their CasADi expressions from the
symbolic views of :func:`unpack_symbolic`.
"""

from __future__ import annotations

from dataclasses import fields
from functools import cache

import casadi as ca
import numpy as np

from ..base.model import wheel_matrix_entries
from .structure import NO_SPEED_LIMIT, MpcSettings, MpcStructure, StepData


@cache  # called every step by pack_parameters; a structure's layout never changes
def parameter_layout(structure: MpcStructure) -> dict[str, tuple[int, tuple[int, ...]]]:
    """Offsets and shapes of each named block in the flat parameter vector."""
    n, m = structure.horizon, structure.n_slots
    shapes: dict[str, tuple[int, ...]] = {f.name: () for f in fields(MpcSettings)}
    shapes.update(
        xi0=(2,), ref=(n + 1, 2), theta=(n,), u_last=(2,), u_last2=(2,), v_forward=(n,),
        v_backward=(n,),
        h=(m, n + 1, 2),
        l=(m, n + 1), dl=(m, n + 1),
    )
    layout, offset = {}, 0
    for name, shape in shapes.items():
        layout[name] = (offset, shape)
        offset += int(np.prod(shape, dtype=int))
    return layout


def parameter_size(structure: MpcStructure) -> int:
    off, shape = list(parameter_layout(structure).values())[-1]
    return off + int(np.prod(shape, dtype=int))


def pack_parameters(structure: MpcStructure, settings: MpcSettings, data: StepData) -> np.ndarray:
    """Flatten settings and step data into the parameter vector (row-major blocks)."""
    p = np.empty(parameter_size(structure))
    for name, (off, shape) in parameter_layout(structure).items():
        value = getattr(settings, name) if not shape else getattr(data, name)
        value = np.asarray(value, dtype=float)
        if value.shape != shape:
            raise ValueError(f"step data {name!r} has shape {value.shape}, expected {shape}")
        p[off : off + value.size] = value.ravel()
    return p


def unpack_symbolic(structure: MpcStructure, p) -> dict[str, object]:
    """Symbolic views (SX or MX) of the parameter blocks: scalars, vectors, lists of rows."""
    out: dict[str, object] = {}
    for name, (off, shape) in parameter_layout(structure).items():
        size = int(np.prod(shape, dtype=int))
        flat = p[off : off + size]
        if len(shape) <= 1:
            out[name] = flat
        elif len(shape) == 2:  # rows of a row-major matrix, each a column vector
            out[name] = [flat[i * shape[1] : (i + 1) * shape[1]] for i in range(shape[0])]
        else:
            out[name] = [
                [flat[(j * shape[1] + i) * shape[2] : (j * shape[1] + i + 1) * shape[2]]
                 for i in range(shape[1])]
                for j in range(shape[0])
            ]
    return out


def u_ref_symbolic(P: dict, k: int):
    """The reference's own velocity over step k, scaled by the feedforward share [m/s]."""
    return P["feedforward"] * (P["ref"][k + 1] - P["ref"][k]) / P["tau"]


def second_difference(P: dict, u, i: int):
    """u(k+i) - 2 u(k+i-1) + u(k+i-2), what the jerk rows bound (docs/algorithm.md, "Jerk
    constraints"); ``u`` the inputs u(k..k+N-1), u(k-1) and u(k-2) the last two applied."""
    prev = P["u_last"] if i == 0 else u[i - 1]
    before = P["u_last2"] if i == 0 else (P["u_last"] if i == 1 else u[i - 2])
    return u[i] - 2 * prev + before


def heading_frame_symbolic(theta):
    """:func:`~mpc_casadi.base.model.heading_frame` as a CasADi expression."""
    c, s = ca.cos(theta), ca.sin(theta)
    return ca.vertcat(ca.horzcat(c, s), ca.horzcat(-s, c))


def jerk_rows(P: dict, u, i: int):
    """The second difference of u at stage i (:func:`second_difference`) along and across
    the heading theta(k+i) predicted there: what the jerk rows bound, the same whichever
    way the world is turned (docs/algorithm.md, "Jerk constraints")."""
    return ca.mtimes(heading_frame_symbolic(P["theta"][i]), second_difference(P, u, i))


def wheel_matrix_symbolic(theta, epsilon, wheel_radius, wheel_distance):
    """A_i of Eq. 3.55 as a CasADi expression (the entries of the NumPy one)."""
    (a11, a12), (a21, a22) = wheel_matrix_entries(ca.cos(theta), ca.sin(theta), epsilon,
                                                  wheel_radius, wheel_distance)
    return ca.vertcat(ca.horzcat(a11, a12), ca.horzcat(a21, a22))


def linear_velocity_rows(P: dict, i: int, big=ca.inf):
    """The linear velocity family at stage i as ``(A, lo, hi)`` with lo <= A u(k+i) <= hi:
    both wheel speeds within their bounds (Eq. 3.55-3.58), and the axle's forward speed
    v = cos(theta) vPx + sin(theta) vPy (Eq. 3.50) at least -v_reverse; theta = theta(k+i)
    predicted. With ``v_forward`` and ``v_backward`` blocks, -v_backward(i) <= v <=
    v_forward(i) too (control/proximity.py). ``big`` stands in for "no upper bound"
    where a solver wants a number."""
    theta = P["theta"][i]
    a = ca.vertcat(wheel_matrix_symbolic(theta, P["epsilon"], P["wheel_radius"],
                                         P["wheel_distance"]),
                   ca.horzcat(ca.cos(theta), ca.sin(theta)))
    back, ahead = P["v_reverse"], big
    if "v_forward" in P:  # NO_SPEED_LIMIT leaves the row as it was: one-sided, unscaled
        fwd, bwd = P["v_forward"][i], P["v_backward"][i]
        ahead = ca.if_else(fwd < NO_SPEED_LIMIT, ca.fmin(big, fwd), big)
        back = ca.if_else(bwd < NO_SPEED_LIMIT, ca.fmin(back, bwd), back)
    lo = ca.vertcat(P["omega_min"], P["omega_min"], -back)
    hi = ca.vertcat(P["omega_max"], P["omega_max"], ahead)
    return a, lo, hi
