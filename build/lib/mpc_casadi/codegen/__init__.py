"""Code generation of the MPC step to C: describe, :func:`generate`, :func:`build`, :func:`load`.

* The description is the same as for the in-process backend: an
  :class:`~mpc_casadi.mpc.MpcStructure` (the only thing baked into the C), and at run time
  :class:`~mpc_casadi.mpc.MpcSettings` and :class:`~mpc_casadi.mpc.StepData` packed into one
  parameter vector. Weights, tau, limits and per-step data never recompile.
* :func:`generate` writes a self-contained folder: ``mpc_step.c``/``.h``, the solver's
  headers and static (or shared) library copied from the installed casadi wheel, a C
  real-time driver, a README and a Makefile with the one ``cc`` line.
* :func:`build` compiles it with the system C compiler; :func:`load` opens the library
  (``casadi.external`` for a CasADi Function, and a direct ctypes call for the hot path).
* :func:`cached_solver` does all three in a cache folder keyed by a hash of the structure:
  a second run with the same structure compiles nothing.
"""

from .build import BuildError, build, find_compiler
from .cache import cache_dir, cached_solver, structure_key
from .generate import Generated, generate
from .load import CompiledMpc, LoadError, load

__all__ = [
    "BuildError",
    "CompiledMpc",
    "Generated",
    "LoadError",
    "build",
    "cache_dir",
    "cached_solver",
    "find_compiler",
    "generate",
    "load",
    "structure_key",
]
