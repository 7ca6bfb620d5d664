"""The anchor-point generator compiled from C: Algorithm 2 without Python in the loop.

``templates/anchor_points.c`` is the C form of
:func:`mpc_casadi.anchor.algorithm.modify_trajectory` (effective obstacles, partitions,
P_A, T_A, merging, T_l), with the plain-array API of ``anchor_points.h`` for a robot
program. :func:`compiled_anchor_generator` builds it once into the cache, in a folder
named by a hash of the two files and the compiler, and returns a :class:`CAnchorGenerator`:
a callable with ``modify_trajectory``'s signature and its answers bit for bit
(tests/test_anchor_c.py: drawn crowds, thesis runs).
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
    AVOIDANCE_POINTS,
    AnchorParams,
    AnchorResult,
    Avoidance,
    StopReason,
    validated_inputs,
)
from ..anchor.anchor_point import AnchorKind
from ..base.paths import codegen_cache, file_sha256
from .anchor_structs import (
    OFFSETS_HEADER,
    AvoidanceC,
    OutputC,
    ParamsC,
    offsets_header,
    struct_map,
)
from .build import BuildError, find_compiler, run_compiler
from .cache import check_writable
from .layout import layout_mismatch
from .load import LoadError
from .shared import SHARED_HEADER, shared_header
from .templates import text

SOURCE, HEADER, LIBRARY = "anchor_points.c", "anchor_points.h", "libanchor_points.so"
#: How the library is compiled: no contraction into fused multiply-adds, so the C rounds
#: as the Python does, operation by operation.
CFLAGS = ("-O2", "-std=c99", "-fPIC", "-shared", "-ffp-contract=off")
#: The C's numbering of the enums (anchor_points.h).
STOPS = (StopReason.NO_COLLISION, StopReason.ALREADY_AVOIDED, StopReason.MAP, StopReason.LIMIT)
KINDS = (AnchorKind.TANGENT, AnchorKind.ESCAPE, AnchorKind.CORNER)
ERR_T_NEW, ERR_T_REF, ERR_WORK, ERR_SIZE = -1, -2, -3, -4

_D, _I, _P = ctypes.c_double, ctypes.c_int, ctypes.POINTER(ctypes.c_double)


def _numpy_dtype(struct: type) -> np.dtype:
    """The record dtype of a ctypes struct, offsets and padding included."""
    names = [name for name, _ in struct._fields_]
    formats = [_field_format(t) for _, t in struct._fields_]
    return np.dtype({"names": names, "formats": formats,
                     "offsets": [getattr(struct, n).offset for n in names],
                     "itemsize": ctypes.sizeof(struct)})


def _field_format(t: type) -> tuple | type:
    if issubclass(t, ctypes.Array):
        return (np.dtype(t._type_), (t._length_,))
    return np.dtype(t)


AVOIDANCE_DTYPE = _numpy_dtype(AvoidanceC)


def library_key() -> str:
    """Hash of what is baked into the library: its C, its headers (the shared numbers'
    included), the compiler, flags."""
    blob = "\0".join([text(SOURCE), text(HEADER), shared_header(), offsets_header(),
                      str(find_compiler()), " ".join(CFLAGS)])
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def build_library(folder: Path) -> Path:
    """Write the C and its headers into ``folder`` and compile them there."""
    cc = find_compiler()
    if cc is None:
        raise BuildError("no C compiler found (set $CC or install cc)")
    folder.mkdir(parents=True, exist_ok=True)
    for name in (SOURCE, HEADER):
        (folder / name).write_text(text(name))
    (folder / SHARED_HEADER).write_text(shared_header())
    (folder / OFFSETS_HEADER).write_text(offsets_header())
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
        if checksum.read_text().split()[:1] == [file_sha256(library)]:
            notify(f"reusing the compiled anchor-point generator in {folder}")
            return CAnchorGenerator(library)
        notify(f"{library}: checksum mismatch (damaged or replaced); rebuilding it")
    check_writable(root)
    tmp = Path(tempfile.mkdtemp(prefix=".build-anchor-", dir=root))
    try:
        built = build_library(tmp)
        (tmp / checksum.name).write_text(f"{file_sha256(built)}  {LIBRARY}\n")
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
    step allocates only its results. Not for two threads at once (the buffers are shared).
    """

    def __init__(self, library: Path):
        try:
            self._lib = ctypes.CDLL(str(library))
        except OSError as err:
            raise LoadError(f"{library}: cannot load ({err})") from None
        self.library = Path(library)
        table = getattr(self._lib, "anchor_offsets", None)
        reason = ("it cannot tell where its structs' fields are" if table is None
                  else layout_mismatch(table, struct_map()))
        if reason is not None:
            raise LoadError(f"{library}: the ctypes structs do not match the generator's: "
                            f"{reason}")
        self._modify = self._lib.anchor_modify
        self._modify.restype = _I
        v = ctypes.c_void_p  # addresses as ints: cheaper than pointer objects per call
        self._modify.argtypes = [v, v, _I, v, v, _I, v, _I, v, ctypes.c_size_t, v]
        self._bytes = self._lib.anchor_work_bytes
        self._bytes.restype = ctypes.c_size_t
        self._params: tuple[AnchorParams, ParamsC] | None = None
        self._out = OutputC()
        self._out_address = ctypes.addressof(self._out)
        # Inputs are copied into these (small, but for T_ref), whose addresses are kept:
        # an array's address costs microseconds to ask for, copying them far less.
        self._robot, self._obs, self._seg = _Buffer(2), _Buffer(5), _Buffer(4)
        self._robot.reserve(1), self._seg.reserve(1)  # valid addresses with no rows too
        self._t_new, self._t_ref, self._work = _Buffer(2), _Buffer(2), _Buffer(1)
        self._avoidances = (AvoidanceC * 1)()
        self._av = np.frombuffer(self._avoidances, AVOIDANCE_DTYPE)

    def _params_c(self, params: AnchorParams) -> int:
        if self._params is None or self._params[0] is not params:
            c = ParamsC(**{name: getattr(params, name) for name, _ in ParamsC._fields_})
            self._params = (params, c)
        return ctypes.addressof(self._params[1])

    def _reserve(self, t_new: int, t_ref: int, n_obs: int, max_avoidances: int) -> None:
        out = self._out
        if self._t_new.reserve(t_new):
            out.t_new = ctypes.cast(self._t_new.address, _P)
            out.t_new_capacity = len(self._t_new.array)
        if self._t_ref.reserve(t_ref):
            out.t_ref = ctypes.cast(self._t_ref.address, _P)
            out.t_ref_capacity = len(self._t_ref.array)
        if len(self._avoidances) < max_avoidances:
            self._avoidances = (AvoidanceC * max_avoidances)()
            self._av = np.frombuffer(self._avoidances, AVOIDANCE_DTYPE)
            out.avoidances = self._avoidances
        self._work.reserve(self._bytes(n_obs, out.t_new_capacity) // 8 + 1)

    def __call__(self, t_ref, robot_position, obstacles, segments,
                 params: AnchorParams) -> AnchorResult:
        t_ref, robot, obstacles, segments = validated_inputs(t_ref, robot_position, obstacles,
                                                             segments)
        t_ref = np.ascontiguousarray(t_ref)
        m, n_obs, n_seg, out = len(t_ref), len(obstacles), len(segments), self._out
        self._robot.array[0] = robot
        robot_at = self._robot.address
        obs_at = self._obs.put(obstacles)
        seg_at = self._seg.put(segments.reshape(-1, 4)) if n_seg else self._seg.address
        t_ref_at = t_ref.__array_interface__["data"][0]
        wanted = (2 * m + 64, 2 * m + 64)
        while True:
            self._reserve(*wanted, n_obs, params.max_avoidances)
            flag = self._modify(self._params_c(params), t_ref_at, m, robot_at, obs_at, n_obs,
                                seg_at, n_seg, self._work.address, self._work.array.nbytes,
                                self._out_address)
            if flag == 0:
                return self._result()
            if flag == ERR_T_NEW:
                wanted = (2 * out.t_new_len, wanted[1])
            elif flag == ERR_T_REF:
                wanted = (wanted[0], 2 * out.t_ref_len)
            elif flag == ERR_SIZE:
                raise ValueError("anchor points: an avoidance trajectory would have 1e8 "
                                 "samples or more (obstacles of absurd size or distance)")
            else:
                raise RuntimeError(f"{self.library}: anchor_modify failed ({flag})")

    def _result(self) -> AnchorResult:
        out = self._out
        avoidances = _avoidances(self._av[: out.n_avoidances])
        star = np.array(out.merging_point[:]) if out.has_merging_point else None
        return AnchorResult(self._t_new.array[: out.t_new_len].copy(),
                            self._t_ref.array[: out.t_ref_len].copy(), avoidances, star,
                            STOPS[out.stop], (out.rejected,) if out.rejected >= 0 else ())


class _Buffer:
    """Rows of ``width`` doubles kept between calls, and their address."""

    def __init__(self, width: int):
        self.array = np.zeros((0, width))
        self.address = 0

    def reserve(self, rows: int) -> bool:
        """Room for ``rows`` (at least doubled when grown); True when it moved."""
        if rows <= len(self.array):
            return False
        self.array = np.zeros((max(rows, 2 * len(self.array)), self.array.shape[1]))
        self.address = self.array.__array_interface__["data"][0]
        return True

    def put(self, rows: np.ndarray) -> int:
        """Copy ``rows`` in; their address."""
        self.reserve(max(len(rows), 1))
        self.array[: len(rows)] = rows
        return self.address


def _avoidances(rows: np.ndarray) -> tuple[Avoidance, ...]:
    """The ``anchor_avoidance`` records of the structured view of the C's array, copied
    out column by column (fewer calls than record by record)."""
    if len(rows) == 0:
        return ()
    points = {name: rows[name].copy() for name in AVOIDANCE_POINTS}
    corners = rows["corners"].reshape(len(rows), -1, 2).copy()
    ints = zip(*(rows[name].tolist() for name in ("obstacle", "n_corners", "k_c", "n_c",
                                                    "kind", "ref_index")), strict=True)
    floats = zip(rows["t_c"].tolist(), rows["v_r"].tolist(), strict=True)
    return tuple(
        Avoidance(obstacle=j, **{name: column[i] for name, column in points.items()},
                  corners=corners[i, :n_corners], k_c=k_c, n_c=n_c, t_c=t_c, v_r=v_r,
                  kind=KINDS[kind], ref_index=ref if ref >= 0 else None)
        for i, ((j, n_corners, k_c, n_c, kind, ref), (t_c, v_r)) in enumerate(
            zip(ints, floats, strict=True)))
