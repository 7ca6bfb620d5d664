"""An :class:`~mpc_casadi.mpc.OptiMpc` step as a CasADi Function: in-process, or generated
to C, compiled and loaded back.

Small on purpose: the benchmark's own compiled variant (sqpmethod over DAQP, or the linear
QP over DAQP) until the project's compiled backend (issue 3) is on main. The C file and the
shared library go to the folder the caller names, never into the package or the working
directory. The generated code links only DAQP's static library from the casadi wheel.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np

from ..errors import UserError
from ..mpc import MpcSettings, OptiMpc, StepData, StepResult, pack_parameters


def _casadi_dir() -> Path:
    return Path(ca.__file__).resolve().parent


def compile_step(mpc: OptiMpc, folder: Path, name: str = "mpc_step") -> Path:
    """Generate ``folder/name.c`` from ``mpc.to_function()`` and compile ``folder/name.so``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    cc = os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        raise UserError("no C compiler found (set CC) to build the compiled MPC step")
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": True})
    gen.add(mpc.to_function(name))
    gen.generate(str(folder) + os.sep)
    lib = folder / f"{name}.so"
    cmd = [cc, "-O2", "-fPIC", "-shared", str(folder / f"{name}.c"), "-I",
           str(_casadi_dir() / "include"), "-L", str(_casadi_dir()), "-ldaqpstat", "-lm",
           "-o", str(lib)]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ["?"])[-1]
        raise UserError(f"compiling {folder / name}.c failed: {tail}")
    return lib


class FunctionMpc:
    """Same interface as :class:`OptiMpc` (``solve``), backed by a CasADi Function
    ``p -> (U, X, S)``: the in-process ``OptiMpc.to_function()`` or its compiled library.

    The function returns no solver status: ``success`` means a finite answer, and the
    controller's own check of every constraint decides whether it is used.
    """

    def __init__(self, structure, function: ca.Function):
        self.structure = structure
        self.function = function

    @classmethod
    def in_process(cls, mpc: OptiMpc) -> FunctionMpc:
        return cls(mpc.structure, mpc.to_function())

    @classmethod
    def compiled(cls, mpc: OptiMpc, folder: Path, name: str = "mpc_step") -> FunctionMpc:
        return cls(mpc.structure, ca.external(name, str(compile_step(mpc, folder, name))))

    def solve(self, settings: MpcSettings, data: StepData) -> StepResult:
        p = pack_parameters(self.structure, settings, data)
        u, xi, s = (np.asarray(v, dtype=float) for v in self.function(p))
        u, xi = u.reshape(2, -1).T, xi.reshape(2, -1).T
        slack = s.ravel()
        ok = bool(np.all(np.isfinite(u)) and np.all(np.isfinite(xi)) and np.all(np.isfinite(slack)))
        return StepResult(u, xi, slack, ok, "finite" if ok else "non-finite")
