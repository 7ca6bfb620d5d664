"""The whole controller step in C, generated next to the QP into the same library.

``templates/mpc_controller.c`` is the C form of
:meth:`mpc_casadi.control.controller.Controller.step` (turning, predicted headings,
half-planes with margins that yield, the hot-started QP, validation, recovery, fallback,
braking, the exact command limiter, wheel speeds); ``mpc_controller.h`` declares it with
plain structs (no CasADi types), so a robot program without Python can call it.
:func:`write_sources` writes both and ``mpc_controller_layout.h`` (where each block of
the QP's parameter vector starts), ``mpc_shared.h`` (the numbers shared with the Python,
``codegen/shared.py``) and ``mpc_controller_offsets.h`` (where the C puts each field of
the structs) for structures the C covers (:func:`unsupported`); :func:`ctypes_structs`
gives Python the same structs, and :func:`.layout.layout_mismatch` checks them field by field
against the C's offsets when the library is loaded.
"""

from __future__ import annotations

import ctypes
from dataclasses import fields
from functools import cache
from pathlib import Path

from ..perception.social import CREEP_SPEED, INTIMATE_ZONE, PERSONAL_ZONE, PersonalSpace
from ..problem import step_constants as step
from ..problem.parameters import parameter_layout, parameter_size
from ..problem.structure import MpcSettings, MpcStructure
from . import anchor_structs, layout
from .shared import SHARED_HEADER, shared_header
from .templates import render, text

#: Obstacles and wall segments one step takes at most (the header's fixed arrays).
MAX_OBSTACLES = 64
MAX_WALLS = 64
#: The C of the step, compiled with the QP's sources.
SOURCE = "mpc_controller.c"
HEADER = "mpc_controller.h"
#: The anchor-point generator's C (``codegen/anchor.py``), copied beside the step for a robot
#: program that bends its reference too (compiled on its own, not into the library).
ANCHOR_FILES = ("anchor_points.c", "anchor_points.h")
#: The replay driver of the whole step (``templates/mpc_step_driver.c``): recorded raw
#: inputs through ``mpc_controller_step``, each call timed.
STEP_DRIVER = "mpc_step_driver"
#: Faults injected into every QP solve of a step (``sim/faults.py``), as the C numbers them.
QP_FAULTS = {None: 0, "solver_failure": 1, "solver_garbage": 2, "library_failure": 3}
#: The C names of the structs :func:`ctypes_structs` gives, in its order.
STRUCT_NAMES = ("mpc_settings", "mpc_inputs", "mpc_state", "mpc_outputs")
#: The generated table of the C's field offsets (``mpc_controller_offsets``).
OFFSETS_HEADER = "mpc_controller_offsets.h"


def unsupported(structure: MpcStructure) -> str | None:
    """Why the C step does not cover ``structure`` (its layout resolved), or None."""
    if structure.solver != "daqp" or structure.layout != "positions":
        return (f"the C step is written for the hot-started DAQP (positions layout), not "
                f"{structure.solver} ({structure.layout})")
    if structure.velocity_constraints != "linear":
        return (f"the C step checks linear velocity constraints only, not "
                f"{structure.velocity_constraints!r}")
    return None


def write_sources(structure: MpcStructure, folder: Path) -> None:
    """``mpc_controller.c``, ``mpc_controller.h``, ``mpc_controller_layout.h``, ``mpc_shared.h``
    and ``mpc_controller_offsets.h``, the replay driver's C and the anchor-point
    generator's (:data:`ANCHOR_FILES`, with its ``anchor_offsets.h``)."""
    n, m = structure.horizon, structure.n_slots
    (folder / SOURCE).write_text(text(SOURCE))
    (folder / SHARED_HEADER).write_text(shared_header())
    (folder / OFFSETS_HEADER).write_text(offsets_header(n, m))
    (folder / anchor_structs.OFFSETS_HEADER).write_text(anchor_structs.offsets_header())
    for name in ANCHOR_FILES:
        (folder / name).write_text(text(name))
    (folder / f"{STEP_DRIVER}.c").write_text(text(f"{STEP_DRIVER}.c"))
    (folder / HEADER).write_text(render(HEADER + ".in", N=n, M=m, MAX_OBSTACLES=MAX_OBSTACLES,
                                        MAX_WALLS=MAX_WALLS))
    offsets = "".join(f"#define OFF_{k.upper()} {off}\n"
                      for k, (off, shape) in parameter_layout(structure).items() if shape)
    (folder / "mpc_controller_layout.h").write_text(
        "/* Where the blocks of the QP's parameter vector start (mpc_casadi). */\n"
        f"#define MPC_CTRL_NP {parameter_size(structure)}\n"
        f"#define MPC_CTRL_NSET {len(fields(MpcSettings))}\n"
        f"#define MPC_CTRL_ACCELERATION {int(structure.acceleration_constraints)}\n"
        f"#define MPC_CTRL_JERK {int(structure.jerk_constraints)}\n"
        + offsets)


def readme(structure: MpcStructure, sources: tuple[str, ...], link: str) -> str:
    """The generated README's section on the C step, with a robot program; empty when the
    structure has none."""
    if unsupported(structure) is not None:
        return ""
    # the Python's defaults (control/turning.py's TurnParams, control/proximity.py's
    # ProximitySpeed and constraints.py's PERSON_CLEARANCE take theirs from these); the
    # radius, margin and fallback steps are the example robot's (a scenario's defaults)
    defaults = dict(MpcSettings().__dict__, robot_radius=0.4, safety_distance=0.3,
                    fallback_steps=5, position_constraints=1, margins_yield=1,
                    acceleration_limit=1, jerk_limit=int(structure.jerk_constraints), turn=1,
                    turn_start=step.TURN_START, turn_stop=step.TURN_STOP,
                    turn_rate=step.TURN_RATE, turn_lookahead=step.TURN_LOOKAHEAD,
                    person_clearance=INTIMATE_ZONE, proximity=1, proximity_zone=PERSONAL_ZONE,
                    proximity_min_speed=CREEP_SPEED, predict_obstacles=1,
                    **social_settings(None), pass_tilt=step.PASS_TILT)
    items = [f".{k} = {v!r}" for k, v in defaults.items()]
    init = ",\n".join("      " + ", ".join(items[i:i + 4]) for i in range(0, len(items), 4))
    init = "\n" + init + "\n  "
    return render("README_controller.md.in", MAX_OBSTACLES=MAX_OBSTACLES, MAX_WALLS=MAX_WALLS,
                  SOURCES=" ".join(sources), LINK=link, SETTINGS_INIT=init) + "\n"


def social_settings(personal_space: PersonalSpace | None) -> dict[str, float | int]:
    """The ``mpc_settings`` fields of socially-compliant half-planes (``social`` 0 with
    None, the personal space's defaults given all the same)."""
    ps = PersonalSpace() if personal_space is None else personal_space
    right, left = ps.sides()
    return {"social": int(personal_space is not None), "social_l_r": ps.l_r,
            "social_d_h0": ps.d_h0, "social_d_h_per_speed": ps.d_h_per_speed,
            "social_d_r": ps.d_r, "social_d_right": right, "social_d_left": left}


_D, _I = ctypes.c_double, ctypes.c_int
#: The fields of ``mpc_settings`` after the QP's own (MpcSettings, in order).
STEP_SETTINGS = (("robot_radius", _D), ("safety_distance", _D), ("fallback_steps", _I),
                 ("position_constraints", _I), ("margins_yield", _I),
                 ("acceleration_limit", _I), ("jerk_limit", _I), ("turn", _I), ("turn_start", _D),
                 ("turn_stop", _D), ("turn_rate", _D), ("turn_lookahead", _D),
                 ("person_clearance", _D), ("proximity", _I), ("proximity_zone", _D),
                 ("proximity_min_speed", _D), ("predict_obstacles", _I), ("social", _I),
                 ("social_l_r", _D), ("social_d_h0", _D), ("social_d_h_per_speed", _D),
                 ("social_d_r", _D), ("social_d_right", _D), ("social_d_left", _D),
                 ("pass_tilt", _D))


@cache
def ctypes_structs(horizon: int, n_slots: int) -> tuple[type, type, type, type]:
    """(settings, inputs, state, outputs): ``mpc_controller.h``'s structs for N, M."""
    n1, m1 = horizon + 1, n_slots + 1

    def struct(name, rows):
        return type(name, (ctypes.Structure,), {"_fields_": rows})

    settings = struct("MpcSettingsC", [(f.name, _D) for f in fields(MpcSettings)]
                      + list(STEP_SETTINGS))
    inputs = struct("MpcInputsC", [
        ("pose", _D * 3), ("xi0", _D * 2), ("ref", _D * 2 * n1), ("n_obstacles", _I),
        ("obstacles", _D * 5 * MAX_OBSTACLES), ("n_walls", _I), ("walls", _D * 4 * MAX_WALLS),
        ("blind", _I), ("qp_fault", _I)])
    state = struct("MpcStateC", [("plan", _D * 2 * horizon), ("u_last", _D * 2),
                                 ("u_last2", _D * 2),
                                 ("failures", _I), ("turning", _I), ("turn_blocked", _I)])
    outputs = struct("MpcOutputsC", [
        ("u", _D * 2), ("wheels", _D * 2), ("outcome", _I), ("turning", _I),
        ("limit_conflict", _I), ("solved", _I), ("slack", _D * m1),
        ("plan_u", _D * 2 * horizon), ("plan_xi", _D * 2 * n1), ("predicted", _D * 2 * n1),
        ("h", _D * 2 * n1 * m1), ("l", _D * n1 * m1), ("dl", _D * n1 * m1),
        ("source", ctypes.c_longlong * m1), ("relaxed", _I * m1)])
    return settings, inputs, state, outputs


def struct_map(horizon: int, n_slots: int, structs: tuple[type, ...] | None = None
               ) -> dict[str, type]:
    """C name -> ctypes struct, of :func:`ctypes_structs` (or ``structs`` given)."""
    return dict(zip(STRUCT_NAMES, structs or ctypes_structs(horizon, n_slots), strict=True))


def offsets_header(horizon: int, n_slots: int) -> str:
    """``mpc_controller_offsets.h``: the C's offsets of the fields of :func:`ctypes_structs`
    (read back by ``mpc_controller_offsets``, checked by :func:`.layout.layout_mismatch`)."""
    return layout.offsets_header(struct_map(horizon, n_slots), "mpc_ctrl",
                                 "codegen/controller.py's ctypes_structs")
