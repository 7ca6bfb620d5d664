"""The solver backends behind one interface, ``solve(settings, data) -> StepResult``.

* ``opti``: :class:`~mpc_casadi.mpc.OptiMpc`, in-process CasADi, any qpsol/nlpsol plugin;
  the readable reference formulation (HPIPM: the stage-wise form, in-process).
* ``compiled``: the generated C library of :mod:`mpc_casadi.codegen` (cached by
  structure). When it cannot be had (no compiler, unwritable cache, a solver or
  constraint family that does not generate to C, a failed build) one line says why and
  the run goes on in-process with ``opti``.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Protocol

from .mpc import MpcSettings, MpcStructure, OptiMpc, StepData, StepResult
from .stagewise import STAGEWISE_SOLVERS, StagewiseMpc


class MpcBackend(Protocol):
    """What the :class:`~mpc_casadi.controller.Controller` calls every step."""

    def solve(self, settings: MpcSettings, data: StepData) -> StepResult: ...


def stderr_line(message: str) -> None:
    print(f"mpc-casadi: {message}", file=sys.stderr)


def compiled_unsupported(structure: MpcStructure) -> str | None:
    """Why ``structure`` cannot run compiled, or None when it can."""
    if structure.quadratic_velocity:
        return "the quadratic velocity constraint is not a QP and is not generated to C"
    if structure.velocity_constraints not in ("linear", "none"):
        return (f"velocity constraints {structure.velocity_constraints!r} are not in the "
                "generated formulation (linear or none)")
    if structure.solver not in STAGEWISE_SOLVERS:
        return (f"solver {structure.solver!r} does not generate self-contained C "
                f"(generated: {', '.join(STAGEWISE_SOLVERS)})")
    return None


def make_backend(structure: MpcStructure, kind: str = "compiled",
                 cache_dir: Path | str | None = None,
                 notify: Callable[[str], None] = stderr_line) -> MpcBackend:
    """The backend ``kind`` for ``structure``, falling back to in-process with one line."""
    if kind == "opti":
        return in_process(structure)
    if kind != "compiled":
        raise ValueError(f"unknown backend {kind!r}; expected 'compiled' or 'opti'")
    reason = compiled_unsupported(structure)
    if reason is None:
        from .codegen import BuildError, LoadError, cached_solver

        try:
            return cached_solver(structure, cache_dir, notify)
        except (BuildError, LoadError) as err:
            reason = str(err)
    notify(f"compiled backend unavailable: {reason}; running in-process")
    return in_process(structure)


def in_process(structure: MpcStructure) -> MpcBackend:
    """Opti, except for HPIPM, which only takes the stage-wise formulation."""
    if structure.solver == "hpipm":
        return StagewiseMpc(structure)
    return OptiMpc(structure)
