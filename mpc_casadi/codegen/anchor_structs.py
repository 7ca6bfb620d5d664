"""The structs of ``templates/anchor_points.h`` in ctypes, and the generated table of
where the C puts their fields (``anchor_offsets.h``, read back by ``anchor_offsets`` and
checked by :func:`.layout.layout_mismatch` when the library is loaded).

On their own, without the build and cache machinery, so that the step's generator
(``codegen/controller.py``), which copies the anchor C beside the step, can write the
table too.
"""

from __future__ import annotations

import ctypes

from . import layout

#: The corners an avoidance keeps at most (``ANCHOR_MAX_CORNERS``).
MAX_CORNERS = 5
#: The generated table's header.
OFFSETS_HEADER = "anchor_offsets.h"

_D, _I, _P = ctypes.c_double, ctypes.c_int, ctypes.POINTER(ctypes.c_double)


class ParamsC(ctypes.Structure):
    _fields_ = [(name, _D) for name in ("tau", "speed", "robot_radius", "safety_distance",
                                        "point_offset", "margin_before", "margin_after",
                                        "crossing_speed")] + [("max_avoidances", _I)]


class AvoidanceC(ctypes.Structure):
    _fields_ = [("obstacle", _I), ("reference_point", _D * 2), ("anchor_point", _D * 2),
                ("start_point", _D * 2), ("finish_point", _D * 2), ("merging_point", _D * 2),
                ("corners", _D * (2 * MAX_CORNERS)), ("n_corners", _I), ("k_c", _I),
                ("n_c", _I), ("t_c", _D), ("v_r", _D), ("kind", _I), ("ref_index", _I)]


class OutputC(ctypes.Structure):
    _fields_ = [("t_new", _P), ("t_new_capacity", _I), ("t_new_len", _I), ("t_ref", _P),
                ("t_ref_capacity", _I), ("t_ref_len", _I),
                ("avoidances", ctypes.POINTER(AvoidanceC)), ("n_avoidances", _I),
                ("has_merging_point", _I), ("merging_point", _D * 2), ("stop", _I),
                ("rejected", _I)]


def struct_map(params: type = ParamsC, avoidance: type = AvoidanceC,
               output: type = OutputC) -> dict[str, type]:
    """C name -> ctypes struct."""
    return {"anchor_params": params, "anchor_avoidance": avoidance, "anchor_output": output}


def offsets_header() -> str:
    """The text of :data:`OFFSETS_HEADER`."""
    return layout.offsets_header(struct_map(), "anchor", "codegen/anchor_structs.py")
