"""Where mpc_casadi writes when the user names no folder: one cache root, never the
working directory, the package or the repository."""

from __future__ import annotations

import os
from datetime import datetime
from pathlib import Path

#: Environment variable naming the cache folder (default: $XDG_CACHE_HOME or ~/.cache).
CACHE_ENV = "MPC_CASADI_CACHE"
#: Environment variable overriding the folder of generated solvers.
CODEGEN_CACHE_ENV = "MPC_CASADI_CODEGEN_CACHE"


def cache_root() -> Path:
    """Root of mpc_casadi's cache folder."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "mpc_casadi"


def codegen_cache(override: Path | str | None = None) -> Path:
    """Where generated solvers live: ``override``, $MPC_CASADI_CODEGEN_CACHE, or
    ``<cache root>/codegen``."""
    if override is not None:
        return Path(override)
    if os.environ.get(CODEGEN_CACHE_ENV):
        return Path(os.environ[CODEGEN_CACHE_ENV])
    return cache_root() / "codegen"


def new_folder(parent: Path, stem: str) -> Path:
    """Create and return a new, empty folder ``parent/<stem>-<date>-<time>-<microseconds>``.

    ``mkdir`` either creates a folder or fails, so two processes started in the same
    microsecond still get different folders (the second adds ``-1``, ``-2``, ...). Raises
    OSError when ``parent`` cannot be written."""
    parent.mkdir(parents=True, exist_ok=True)
    base = f"{stem}-{datetime.now():%Y%m%d-%H%M%S-%f}"
    for n in range(1000):
        path = parent / (base if n == 0 else f"{base}-{n}")
        try:
            path.mkdir()
        except FileExistsError:
            continue
        return path
    raise FileExistsError(f"{parent}: no free folder name for {stem}")


def new_run_dir(name: str) -> Path:
    """A new folder for a run of scenario ``name`` under ``<cache root>/runs`` (created).

    ``name`` is a plain file name (``sim/config.py`` checks it), so the folder is always
    inside ``runs``."""
    return new_folder(cache_root() / "runs", name)


def new_bench_dir() -> Path:
    """A new folder for a benchmark under ``<cache root>/bench`` (created)."""
    return new_folder(cache_root() / "bench", "bench")
