"""Where mpc_casadi writes when the user names no folder: one cache root, never the
working directory, the package or the repository."""

from __future__ import annotations

import os
import time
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


def default_run_dir(name: str) -> Path:
    """A new folder for a run of scenario ``name`` under ``<cache root>/runs``."""
    return cache_root() / "runs" / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"


def default_bench_dir() -> Path:
    """A new folder for a benchmark under ``<cache root>/bench``."""
    return cache_root() / "bench" / time.strftime("%Y%m%d-%H%M%S")
