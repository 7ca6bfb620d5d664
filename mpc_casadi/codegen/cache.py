"""Generated solvers cached by structure: generate and compile once, reuse afterwards.

The folder of a structure is named by a hash of everything baked into the C (the
:class:`MpcStructure`, the layout, the solver options, casadi's version, the compiler and
this package's generation format). Weights, limits and step data are runtime inputs, so
changing them reuses the same library.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import casadi as ca

from ..mpc import MpcStructure
from ..stagewise import DEFAULT_LAYOUT, solver_options
from . import hot
from .build import BuildError, build, find_compiler
from .generate import FORMAT_VERSION, LIBRARY, generate
from .load import CompiledMpc, LoadError, load

#: Environment variable overriding the folder of generated solvers.
CODEGEN_CACHE_ENV = "MPC_CASADI_CODEGEN_CACHE"


def cache_dir(override: Path | str | None = None) -> Path:
    """Where generated solvers live: ``override``, $MPC_CASADI_CODEGEN_CACHE, or
    ``<mpc_casadi cache>/codegen``."""
    if override is not None:
        return Path(override)
    if os.environ.get(CODEGEN_CACHE_ENV):
        return Path(os.environ[CODEGEN_CACHE_ENV])
    from ..output import cache_root  # late: output imports the simulation

    return cache_root() / "codegen"


def structure_key(structure: MpcStructure, layout: str | None = None) -> str:
    """Hash of everything that is baked into the generated library."""
    layout = layout or DEFAULT_LAYOUT.get(structure.solver, "")
    blob = json.dumps({
        "structure": asdict(structure), "layout": layout,
        "options": solver_options(structure.solver), "casadi": ca.__version__,
        "format": FORMAT_VERSION, "cc": find_compiler(), "glue": hot.template_hash(),
    }, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _writable(root: Path) -> None:
    try:
        root.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=root):
            pass
    except OSError as err:
        raise BuildError(f"cache folder {root} is not writable ({err.strerror})") from None


def cached_solver(structure: MpcStructure, cache: Path | str | None = None,
                  notify: Callable[[str], None] = print, layout: str | None = None
                  ) -> CompiledMpc:
    """The compiled solver of ``structure``, from the cache or freshly built into it.

    Raises :class:`BuildError` (no compiler, unwritable cache, failed compilation) or
    :class:`LoadError`, each with a one-line message; a corrupted cached library is
    reported and rebuilt.
    """
    root = cache_dir(cache)
    key = structure_key(structure, layout)
    folder = root / f"{structure.solver}-N{structure.horizon}-M{structure.n_slots}-{key}"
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
    _writable(root)
    start = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(prefix=".build-", dir=root))
    try:
        build(generate(structure, tmp, layout))
        if folder.exists():
            shutil.rmtree(folder)
        os.replace(tmp, folder)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    notify(f"compiled the {structure.solver} solver for N={structure.horizon} in "
           f"{time.perf_counter() - start:.1f} s into {folder}")
    return load(structure, library)
