"""The anchor-point generator compiled from C: Algorithm 2 without Python in the loop.

``templates/anchor_points.c`` is the C form of
:func:`mpc_casadi.anchor.algorithm.modify_trajectory` (effective obstacles, partitions,
P_A, T_A, merging, T_l), with the plain-array API of ``anchor_points.h`` for a robot
program. :func:`compiled_anchor_generator` builds it once into the cache, in a folder
named by a hash of the two files and the compiler, and returns a :class:`CAnchorGenerator`:
a callable with ``modify_trajectory``'s signature and answers (tests/test_anchor_c.py
holds them together on drawn crowds and on the shipped scenarios).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..anchor.algorithm import (
    AnchorParams,
    AnchorResult,
    Avoidance,
    StopReason,
    validated_inputs,
)
from ..anchor.anchor_point import AnchorKind
from ..base.paths import codegen_cache
from .build import BuildError, file_checksum, find_compiler, run_compiler
from .load import LoadError
from .templates import text

SOURCE, HEADER, LIBRARY = "anchor_points.c", "anchor_points.h", "libanchor_points.so"
#: How the library is compiled: no contraction into fused multiply-adds, so the C rounds
#: as the Python does, operation by operation.
CFLAGS = ("-O2", "-std=c99", "-fPIC", "-shared", "-ffp-contract=off")
MAX_CORNERS = 5
#: The C's numbering of the enums (anchor_points.h).
STOPS = (StopReason.NO_COLLISION, StopReason.ALREADY_AVOIDED, StopReason.MAP, StopReason.LIMIT)
KINDS = (AnchorKind.TANGENT, AnchorKind.ESCAPE, AnchorKind.CORNER)
ERR_T_NEW, ERR_T_REF, ERR_WORK = -1, -2, -3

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


def library_key() -> str:
    """Hash of what is baked into the library: its C, its header, the compiler, flags."""
    blob = "\0".join([text(SOURCE), text(HEADER), str(find_compiler()), " ".join(CFLAGS)])
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def build_library(folder: Path) -> Path:
    """Write the C and its header into ``folder`` and compile them there."""
    cc = find_compiler()
    if cc is None:
        raise BuildError("no C compiler found (set $CC or install cc)")
    folder.mkdir(parents=True, exist_ok=True)
    for name in (SOURCE, HEADER):
        (folder / name).write_text(text(name))
    run_compiler([cc, *CFLAGS, "-o", LIBRARY, SOURCE, "-lm"], folder, "anchor-point generator")
    return folder / LIBRARY


def compiled_anchor_generator(cache_folder: Path | str | None = None,
                              notify: Callable[[str], None] = print) -> CAnchorGenerator:
    """The compiled generator, from the cache or built into it (one line to ``notify``).

    Raises :class:`BuildError` or :class:`LoadError` with a one-line message."""
    root = codegen_cache(cache_folder)
    folder = root / f"anchor_points-{library_key()}"
    library = folder / LIBRARY
    checksum = folder / (LIBRARY + ".sha256")
    if library.exists() and checksum.exists():
        if checksum.read_text().split()[:1] == [file_checksum(library)]:
            notify(f"reusing the compiled anchor-point generator in {folder}")
            return CAnchorGenerator(library)
        notify(f"{library}: checksum mismatch (damaged or replaced); rebuilding it")
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".build-anchor-", dir=root))
    try:
        built = build_library(tmp)
        (tmp / checksum.name).write_text(f"{file_checksum(built)}  {LIBRARY}\n")
        if folder.exists():
            shutil.rmtree(folder)
        os.replace(tmp, folder)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    notify(f"compiled the anchor-point generator into {folder}")
    return CAnchorGenerator(library)


class CAnchorGenerator:
    """``modify_trajectory(t_ref, robot_position, obstacles, segments, params)`` in C.

    Buffers are kept between calls and grown when the C says they are too small, so a
    step allocates only its results."""

    def __init__(self, library: Path):
        try:
            self._lib = ctypes.CDLL(str(library))
        except OSError as err:
            raise LoadError(f"{library}: cannot load ({err})") from None
        self.library = Path(library)
        self._modify = self._lib.anchor_modify
        self._modify.restype = _I
        v = ctypes.c_void_p  # addresses as ints: cheaper than pointer objects per call
        self._modify.argtypes = [v, v, _I, v, v, _I, v, _I, v, ctypes.c_size_t, v]
        self._bytes = self._lib.anchor_work_bytes
        self._bytes.restype = ctypes.c_size_t
        self._params: tuple[AnchorParams, ParamsC] | None = None
        self._robot = np.zeros(2)
        self._out = OutputC()
        self._out_address = ctypes.addressof(self._out)
        self._t_new = self._t_ref = self._work = np.zeros(0)
        self._avoidances = (AvoidanceC * 1)()

    def _params_c(self, params: AnchorParams) -> int:
        if self._params is None or self._params[0] is not params:
            c = ParamsC(**{name: getattr(params, name) for name, _ in ParamsC._fields_})
            self._params = (params, c)
        return ctypes.addressof(self._params[1])

    def _reserve(self, t_new: int, t_ref: int, n_obs: int, max_avoidances: int) -> None:
        out = self._out
        if t_new > out.t_new_capacity:
            self._t_new = np.empty((max(t_new, 2 * out.t_new_capacity), 2))
            out.t_new, out.t_new_capacity = self._t_new.ctypes.data_as(_P), len(self._t_new)
        if t_ref > out.t_ref_capacity:
            self._t_ref = np.empty((max(t_ref, 2 * out.t_ref_capacity), 2))
            out.t_ref, out.t_ref_capacity = self._t_ref.ctypes.data_as(_P), len(self._t_ref)
        if len(self._avoidances) < max_avoidances:
            self._avoidances = (AvoidanceC * max_avoidances)()
            out.avoidances = self._avoidances
        need = self._bytes(n_obs, out.t_new_capacity)
        if self._work.nbytes < need:
            self._work = np.empty(need // 8 + 1)

    def __call__(self, t_ref, robot_position, obstacles, segments,
                 params: AnchorParams) -> AnchorResult:
        t_ref, robot, obstacles, segments = validated_inputs(t_ref, robot_position, obstacles,
                                                             segments)
        t_ref = np.ascontiguousarray(t_ref)
        obs = np.ascontiguousarray(obstacles)
        seg = np.ascontiguousarray(segments)
        self._robot[:] = robot
        m, n_obs, out = len(t_ref), len(obs), self._out
        wanted = (2 * m + 64, 2 * m + 64)
        while True:
            self._reserve(*wanted, n_obs, params.max_avoidances)
            flag = self._modify(self._params_c(params), t_ref.ctypes.data, m,
                                self._robot.ctypes.data, obs.ctypes.data, n_obs,
                                seg.ctypes.data, len(seg), self._work.ctypes.data,
                                self._work.nbytes, self._out_address)
            if flag == 0:
                return self._result()
            if flag == ERR_T_NEW:
                wanted = (2 * out.t_new_len, wanted[1])
            elif flag == ERR_T_REF:
                wanted = (wanted[0], 2 * out.t_ref_len)
            else:
                raise RuntimeError(f"{self.library}: anchor_modify failed ({flag})")

    def _result(self) -> AnchorResult:
        out = self._out
        avoidances = tuple(_avoidance(self._avoidances[i]) for i in range(out.n_avoidances))
        star = np.array(out.merging_point[:]) if out.has_merging_point else None
        return AnchorResult(self._t_new[: out.t_new_len].copy(),
                            self._t_ref[: out.t_ref_len].copy(), avoidances, star,
                            STOPS[out.stop], (out.rejected,) if out.rejected >= 0 else ())


def _avoidance(a: AvoidanceC) -> Avoidance:
    return Avoidance(
        obstacle=a.obstacle, reference_point=np.array(a.reference_point[:]),
        anchor_point=np.array(a.anchor_point[:]), start_point=np.array(a.start_point[:]),
        finish_point=np.array(a.finish_point[:]), merging_point=np.array(a.merging_point[:]),
        corners=np.array(a.corners[: 2 * a.n_corners]).reshape(-1, 2), k_c=a.k_c, n_c=a.n_c,
        t_c=a.t_c, v_r=a.v_r, kind=KINDS[a.kind],
        ref_index=a.ref_index if a.ref_index >= 0 else None)
