"""Generated solvers cached by structure: generate and compile once, reuse afterwards.

The folder of a structure is named by a hash of everything baked into the C: the
:class:`~mpc_casadi.problem.structure.MpcStructure` (layout resolved), casadi's version, the
compiler, the source of every module that formulates or generates the QP (the layers
``base``, ``problem``, ``solvers`` and ``codegen``, templates included) and the numbers
the C shares with the Python (``codegen/shared.py``, some from ``perception`` and
``anchor``). An edit to the
formulation can never reuse an old library. Weights, limits and step data are runtime
inputs, so changing them reuses the same library.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, replace
from pathlib import Path

import casadi as ca

from ..base.paths import codegen_cache
from ..problem.structure import MpcStructure
from ..solvers import registry
from .build import BuildError, build, find_compiler
from .generate import LIBRARY, generate
from .load import CompiledMpc, LoadError, load
from .shared import shared_header

#: Sub-packages of mpc_casadi whose source is part of the cache key.
FORMULATION_PACKAGES = ("base", "problem", "solvers", "codegen")
#: The package's own folder.
PACKAGE_ROOT = Path(__file__).resolve().parents[1]


def formulation_hash(root: Path = PACKAGE_ROOT) -> str:
    """Hash of the source files (Python, C, templates) of :data:`FORMULATION_PACKAGES`
    under the package folder ``root``."""
    digest = hashlib.sha256()
    for package in FORMULATION_PACKAGES:
        for path in sorted((Path(root) / package).rglob("*")):
            if path.is_file() and "__pycache__" not in path.parts:
                digest.update(str(path.relative_to(root)).encode() + b"\0")
                digest.update(path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def structure_key(structure: MpcStructure, layout: str | None = None,
                  root: Path = PACKAGE_ROOT) -> str:
    """Hash of everything that is baked into the generated library."""
    resolved = _resolved(structure, layout)
    blob = json.dumps({"structure": asdict(resolved), "casadi": ca.__version__,
                       "cc": find_compiler(), "source": formulation_hash(Path(root)),
                       "shared": shared_header()},
                      sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _resolved(structure: MpcStructure, layout: str | None) -> MpcStructure:
    if layout is not None:
        structure = replace(structure, layout=layout)
    return replace(structure, layout=registry.resolve_layout(structure, compiled=True))


def check_writable(root: Path) -> None:
    """Create ``root`` if needed; :class:`BuildError` with one line if it cannot be written."""
    try:
        root.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=root):
            pass
    except OSError as err:
        raise BuildError(f"cache folder {root} is not writable ({err.strerror})") from None


def cached_solver(structure: MpcStructure, cache_folder: Path | str | None = None,
                  notify: Callable[[str], None] = print, layout: str | None = None
                  ) -> CompiledMpc:
    """The compiled solver of ``structure``, from the cache or freshly built into it.

    Raises :class:`BuildError` (no compiler, unwritable cache, failed compilation) or
    :class:`LoadError`, each with a one-line message; a damaged or replaced cached library
    (checksum, recorded structure) is reported and rebuilt.
    """
    structure = _resolved(structure, layout)
    root = codegen_cache(cache_folder)
    key = structure_key(structure)
    folder = root / (f"{structure.solver}-{structure.layout}-N{structure.horizon}"
                     f"-M{structure.n_slots}-{key}")
    library = folder / LIBRARY
    if library.exists():
        try:
            solver = load(structure, library)
        except LoadError as err:
            notify(f"{err}; rebuilding it")
        else:
            notify(f"reusing the compiled solver in {folder} (nothing compiled)")
            return solver
    if find_compiler() is None:
        raise BuildError("no C compiler found (set $CC or install cc)")
    check_writable(root)
    start = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(prefix=".build-", dir=root))
    try:
        build(generate(structure, tmp, key=key))
        if folder.exists():
            shutil.rmtree(folder)
        os.replace(tmp, folder)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    notify(f"compiled the {structure.solver} solver for N={structure.horizon} in "
           f"{time.perf_counter() - start:.1f} s into {folder}")
    return load(structure, library)
