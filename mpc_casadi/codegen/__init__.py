"""Code generation of the MPC step to C: describe, :func:`generate`, :func:`build`, :func:`load`.

* The description is the same as for the in-process backend: an
  :class:`~mpc_casadi.problem.structure.MpcStructure` (the only thing baked into the C),
  and at run time :class:`~mpc_casadi.problem.structure.MpcSettings` and
  :class:`~mpc_casadi.problem.structure.StepData` packed into one parameter vector.
  Weights, tau, limits and per-step data never recompile.
* :func:`generate` writes a self-contained folder: ``mpc_step.c``/``.h``, the solver's
  headers and static (or shared) library copied from the installed casadi wheel, a C
  real-time driver, a README and a Makefile with the one ``cc`` line (the non-CasADi
  files come from ``templates/``).
* :func:`build` compiles it with the system C compiler and writes the library's checksum;
  :func:`load` checks the checksum and ``mpc_step.json`` against the structure, then opens
  the library (``casadi.external`` for a CasADi Function, and a direct ctypes call for the
  hot path).
* :func:`cached_solver` does all three in a cache folder keyed by a hash of the structure
  and of the formulation's source: a second run with the same structure compiles nothing.
"""

from .build import BuildError, build, find_compiler
from .cache import cached_solver, formulation_hash, structure_key
from .generate import Generated, generate
from .load import CompiledMpc, LoadError, load

__all__ = [
    "BuildError",
    "CompiledMpc",
    "Generated",
    "LoadError",
    "build",
    "cached_solver",
    "find_compiler",
    "formulation_hash",
    "generate",
    "load",
    "structure_key",
]
