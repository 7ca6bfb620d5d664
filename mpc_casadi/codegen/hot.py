"""Generate the hot-started DAQP step (positions layout): CasADi's C for the QP data and
the answer, and the glue (``hot_daqp.c``, ``hot_ldp.c``) that drives DAQP's own C API
between calls.

See :mod:`mpc_casadi.solvers.positions` for the formulation, ``hot_daqp.c`` for what is kept
between calls and ``hot_ldp.c`` for DAQP's iteration on an implicit M. The result has
the calling convention of CasADi-generated code (``mpc_step``, ``mpc_step_work``,
``mpc_step_sparsity_out``, ...).
"""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import casadi as ca

from ..base.errors import UserError
from ..problem.structure import MpcSettings, MpcStructure
from ..solvers import registry
from ..solvers.positions import RECHECK_ROUNDS, RECHECK_TOL, REFINE_STEPS, PositionsProblem
from .templates import render, text

#: DAQP's settings that differ from its defaults, the in-process plugin's (the registry's
#: entry says why).
DAQP_SETTINGS = registry.info("daqp").qp_options["daqp"]

#: casadi versions whose wheel ships the DAQP (0.5.1) whose internals the glue calls
#: (``update_LDL_remove``, ``compute_CSP``, the workspace layout): [low, high).
CASADI_RANGE = ((3, 8, 2), (3, 9, 0))

#: The glue files (``templates/``), copied next to the generated ``mpc_qp.c``.
GLUE = ("hot_daqp.h", "hot_daqp.c", "hot_ldp.c")
#: C sources of a hot-started step, besides the driver (compiled together).
SOURCES = ("mpc_qp.c", "hot_daqp.c", "hot_ldp.c")


def _baked() -> dict[str, float]:
    """Constants of ``mpc_step_dims.h`` that do not come from the structure."""
    return {"MPC_PRIMAL_TOL": DAQP_SETTINGS["primal_tol"],
            "MPC_ZERO_TOL": DAQP_SETTINGS["zero_tol"], "MPC_REFINE_STEPS": REFINE_STEPS,
            "MPC_RECHECK_TOL": RECHECK_TOL, "MPC_RECHECK_ROUNDS": RECHECK_ROUNDS}


class UnsupportedCasadiError(UserError):
    """The installed casadi's DAQP is not the one the glue was written against."""


def check_casadi_version(version: str = ca.__version__) -> None:
    """One line, unless ``version`` is in :data:`CASADI_RANGE`."""
    try:
        parts = tuple(int(x) for x in version.split(".")[:3])
    except ValueError:
        parts = (0,)
    low, high = CASADI_RANGE
    if not low <= parts < high:
        raise UnsupportedCasadiError(
            f"casadi {version}: the hot-started DAQP step uses DAQP's internals as shipped in "
            f"casadi {'.'.join(map(str, low))} to <{'.'.join(map(str, high[:2]))}; install "
            f"a version in that range, or use controller.layout: condensed")


def _array(sp: ca.Sparsity) -> str:
    return "{" + ", ".join(str(v) for v in sp.compress()) + "}"


def write_sources(structure: MpcStructure, folder: Path) -> PositionsProblem:
    """Write ``mpc_qp.c/.h``, the glue (:data:`GLUE`), ``mpc_step.h`` and ``mpc_step_dims.h``."""
    check_casadi_version()
    problem = PositionsProblem(structure)
    rows, cols = problem.qp_data.sparsity_out(0).get_triplet()
    if any(abs(i - j) > 1 for i, j in zip(rows, cols, strict=True)):
        # the glue applies R^-1 as a bidiagonal solve
        raise ValueError("the positions layout's Hessian is not tridiagonal")
    cg = ca.CodeGenerator("mpc_qp.c", {"with_header": True})
    cg.add(problem.qp_data)
    cg.add(problem.recover)
    cg.generate(str(folder) + "/")
    for name in GLUE:
        (folder / name).write_text(text(name))
    (folder / "mpc_step.h").write_text(step_header(structure))
    n, m = structure.horizon, structure.n_slots
    sz_iw = max(problem.qp_data.sz_iw(), problem.recover.sz_iw())
    sz_w = max(problem.qp_data.sz_w(), problem.recover.sz_w())
    n_set = len(fields(MpcSettings))
    dims = {
        "MPC_NZ": problem.n_z, "MPC_NC": problem.n_g, "MPC_NP": problem.qp_data.size1_in(0),
        "MPC_NNZ_H": problem.qp_data.nnz_out(0), "MPC_NNZ_A": problem.qp_data.nnz_out(2),
        "MPC_NSET": n_set, **_baked(), "MPC_SZ_IW": sz_iw, "MPC_SZ_W": sz_w,
        "MPC_SP_P": _array(ca.Sparsity.dense(problem.qp_data.size1_in(0), 1)),
        "MPC_SP_U": _array(ca.Sparsity.dense(2, n)),
        "MPC_SP_X": _array(ca.Sparsity.dense(2, n + 1)),
        "MPC_SP_S": _array(ca.Sparsity.dense(m, 1)),
        "MPC_SHIFT": "{" + ", ".join(map(str, problem.shift)) + "}",
    }
    (folder / "mpc_step_dims.h").write_text(
        "/* Sizes of the generated MPC step (mpc_casadi). */\n"
        + "".join(f"#define {k} {v}\n" for k, v in dims.items()))
    return problem


def step_header(structure: MpcStructure) -> str:
    """``mpc_step.h``: the calling convention of CasADi's generated C, for this N and M."""
    n, m = structure.horizon, structure.n_slots
    return render("mpc_step.h.in", N=n, N1=n + 1, M=m)
