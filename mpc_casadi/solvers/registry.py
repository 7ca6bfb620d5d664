"""Every solver plugin the toolkit uses, in one table: what it solves, in which layouts,
with which options, and whether (and against what) it generates self-contained C.

Config validation, the backend choice, code generation and the parity tests all read
:data:`SOLVERS`; a new solver is one new entry (and the tests pick it up).
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Literal

import casadi as ca

from ..base.errors import UserError
from ..problem.structure import Layout, MpcStructure
from ..problem.velocity import needs_cone


class Kind(enum.Enum):
    """What a plugin can solve."""

    QP = "qp"
    """Linear constraints only (a CasADi conic plugin)."""
    SOC = "soc"
    """Second-order cones too (a CasADi conic plugin that really handles them)."""
    NLP = "nlp"
    """Smooth nonlinear constraints (a CasADi nlpsol plugin)."""


@dataclass(frozen=True)
class Linkage:
    """What a plugin's generated code needs from the casadi wheel."""

    headers: tuple[str, ...]
    """Glob patterns under casadi/include, copied to vendor/include."""
    libraries: tuple[str, ...]
    """Files in the casadi package folder, copied to vendor/lib."""
    shared: bool = False
    """Shared libraries: the binaries find them through an rpath of $ORIGIN/vendor/lib."""


def _frozen(d: dict) -> Mapping:
    return MappingProxyType(d)


@dataclass(frozen=True)
class SolverInfo:
    """One plugin's entry."""

    name: str
    """The CasADi plugin name."""
    kind: Kind
    layouts: tuple[str, ...]
    """Layouts it is used and tested with; the first that fits a structure is its
    compiled default (``opti``: the casadi.Opti form, the only one for cones and NLPs)."""
    in_process: str = "opti"
    """Layout of the in-process backend when the structure says ``auto``."""
    opti_options: Mapping = field(default_factory=lambda: _frozen({}))
    """Options of ``Opti.solver`` (besides print_time and error_on_fail)."""
    qp_options: Mapping = field(default_factory=lambda: _frozen({}))
    """Options of ``casadi.qpsol``/``casadi.conic`` in the low-level layouts."""
    linkage: Linkage | None = None
    """What its generated C links; None when it does not generate self-contained C."""
    exact_with_active_slack: bool = True
    """False when it fails or stalls with an active slack at s_p = 1e9 (docs/codegen.md):
    HPIPM's interior point stops at its iteration limit, and OSQP fails at the tolerances
    parity needs. Such a solver is for comparisons, not for the robot."""

    @property
    def generates_c(self) -> bool:
        return self.linkage is not None


_DAQP_LINK = Linkage(("daqp",), ("libdaqpstat.a",))

SOLVERS: Mapping[str, SolverInfo] = _frozen({s.name: s for s in (
    SolverInfo(
        "daqp", Kind.QP, ("positions", "condensed", "opti"),
        # With s_p = 1e9 the slack columns of DAQP's M = A R^-1 are ~1e-5 of the others:
        # - primal_tol (default 1e-6, on unit rows) stopped with u(k) 1.5e-6 off the exact
        #   answer on steps with a barely active slack;
        # - zero_tol (default 1e-11) took two obstacle rows that differ only in their
        #   slack entries for linearly dependent, and stopped 0.15 % above the optimal
        #   cost (IPOPT and Opti's DAQP agreed on the lower one).
        # The generated hot-started step (codegen/hot.py) uses the same settings.
        qp_options=_frozen({"daqp": {"primal_tol": 1e-8, "zero_tol": 1e-15}}),
        linkage=_DAQP_LINK),
    SolverInfo(
        "osqp", Kind.QP, ("sparse", "opti"),
        # s_p = 1e9 makes the QP badly scaled: OSQP needs many iterations (seen: > 20000
        # on some random problems) unless rho adapts often.
        opti_options=_frozen({"osqp.eps_abs": 1e-9, "osqp.eps_rel": 1e-9,
                              "osqp.max_iter": 200000, "osqp.adaptive_rho_interval": 25,
                              "osqp.polish": True, "osqp.verbose": False}),
        qp_options=_frozen({"osqp": {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 40000,
                                     "polish": True, "verbose": False},
                            "warm_start_primal": True}),
        linkage=Linkage(("osqp",), ("libosqpstatic.a",)),
        exact_with_active_slack=False),
    SolverInfo(
        "hpipm", Kind.QP, ("ocp",), in_process="ocp",
        # ``inf`` replaces infinite bounds; the OCP layout works relative to xi(k), so
        # every real bound is far below it. The default 1e8 stalls the IPM at its
        # iteration limit. Residuals of 1e-8 missed u(k) by 1.2e-6 with a barely active
        # slack (1.5e-9); 1e-10 is out of reach on some problems.
        qp_options=_frozen({"inf": 1e3, "hpipm": {
            "mode": "robust", "iter_max": 100, "res_g_max": 1e-9, "res_b_max": 1e-9,
            "res_d_max": 1e-9, "res_m_max": 1e-9}}),
        linkage=Linkage(("hpipm_*.h", "blasfeo*.h"), ("libhpipm.so", "libblasfeo.so.0"),
                        shared=True),
        exact_with_active_slack=False),
    SolverInfo(
        "superscs", Kind.SOC, ("opti",),
        # The wheel's SuperSCS 1.3.3 accelerates by default with Anderson, memory 5, at
        # scale 1. With wheel-speed and acceleration bounds active (and s >= 0 active with a
        # zero multiplier) its fixed-point residual stayed flat for thousands of iterations
        # (15000-20000 before it converged, seen): 1 in 100 random problems without an
        # active slack stopped at max_iters ("unknown"), and "solved" ones missed DAQP's
        # u(k) by up to 2.3e-4. Restarted Broyden with memory 100 (SuperSCS's documented
        # direction), at scale 5: median 260 iterations against 450, u(k) within 2.2e-5 of
        # DAQP's (with the epigraph fix of solvers/opti.py); 2 in 26000 took more than 5000
        # (at most 7559 of 20000), so max_iters is 10000, which only problems that never
        # converge reach (a third of those with an active slack, whose failing steps take
        # twice as long then). Memory 30 or 50 stopped 11 and 4 in 20000 at 5000.
        opti_options=_frozen({"superscs.eps": 1e-6, "superscs.verbose": 0,
                              "superscs.max_iters": 10000,
                              "superscs.direction": "restarted_broyden",
                              "superscs.memory": 100, "superscs.scale": 5.0})),
    SolverInfo(
        "ipopt", Kind.NLP, ("opti",),
        opti_options=_frozen({"ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-9})),
    SolverInfo(
        # sqpmethod over DAQP: both generate C code. Exact Hessian: the quadratic
        # constraint's curvature enters with a non-negative multiplier, so every QP stays
        # strictly convex. Tolerances are absolute: with s_p = 1e9 an active slack puts
        # multipliers near 1e8, and the KKT residuals stall at ~1e-7 (rounding).
        "sqpmethod", Kind.NLP, ("opti",),
        opti_options=_frozen({
            "qpsol": "daqp", "qpsol_options": {"error_on_fail": False},
            "print_header": False, "print_iteration": False, "print_status": False,
            "tol_pr": 1e-6, "tol_du": 1e-5, "max_iter": 50}),
        linkage=_DAQP_LINK),
)})

#: Solver names, as a scenario file's ``controller.solver`` accepts them.
Solver = Literal[*SOLVERS]  # type: ignore[valid-type]

#: Layouts that are plain QPs (linear constraints only) and the families they hold.
QP_LAYOUT_FAMILIES = ("linear", "none")


class UnsupportedSolverError(UserError):
    """A solver, layout or backend that cannot handle the requested structure."""


def info(name: str) -> SolverInfo:
    """The entry of ``name``; one line naming the known ones otherwise."""
    try:
        return SOLVERS[name]
    except KeyError:
        raise UnsupportedSolverError(
            f"solver: unknown solver {name!r}; expected one of {', '.join(SOLVERS)}") from None


def _cone_solvers() -> str:
    return ", ".join(sorted(s.name for s in SOLVERS.values() if s.kind is not Kind.QP))


def check_solver(velocity_constraints: str, solver: str) -> None:
    """Raise :class:`UnsupportedSolverError` (one line) if ``solver`` cannot solve the family.

    Some CasADi conic plugins accept a cone constraint and drop it without a word (OSQP
    does: with v_max = 0.5 it returns the unconstrained ||u|| = 1.28); most others raise an
    unclear "does not support psd constraints"; so every such pairing is refused here.
    """
    entry = info(solver)
    if needs_cone(velocity_constraints) and entry.kind is Kind.QP:
        raise UnsupportedSolverError(
            f"solver: {solver!r} does not support the second-order cone ||u|| <= v_max that "
            f"velocity_constraints: {velocity_constraints} needs (a QP solver ignores or "
            f"rejects cones); use one of: {_cone_solvers()}")


def layout_fits(layout: str, velocity_constraints: str) -> bool:
    """Whether ``layout`` can hold the family (the low-level layouts: linear or none)."""
    return layout == "opti" or velocity_constraints in QP_LAYOUT_FAMILIES


def resolve_layout(structure: MpcStructure, compiled: bool) -> str:
    """The concrete layout of ``structure`` for the compiled or the in-process backend.

    ``auto``: compiled, the solver's first layout that holds the family; in-process, its
    ``in_process`` layout. Raises :class:`UnsupportedSolverError` with one line."""
    check_solver(structure.velocity_constraints, structure.solver)
    entry = info(structure.solver)
    family = structure.velocity_constraints
    wanted: Layout = structure.layout
    if wanted == "auto":
        if not compiled:
            wanted = entry.in_process
        else:
            fitting = [lay for lay in entry.layouts if layout_fits(lay, family)]
            if not fitting:
                raise UnsupportedSolverError(
                    f"layout: no layout of {structure.solver!r} ({', '.join(entry.layouts)}) "
                    f"holds velocity_constraints: {family}")
            wanted = fitting[0]
    if wanted not in entry.layouts:
        raise UnsupportedSolverError(
            f"layout: {structure.solver!r} is used with the layouts "
            f"{', '.join(entry.layouts)}, not {wanted!r}")
    if not layout_fits(wanted, family):
        raise UnsupportedSolverError(
            f"layout: {wanted!r} is a QP and holds only velocity_constraints "
            f"{' or '.join(QP_LAYOUT_FAMILIES)}, not {family}")
    return wanted


def check_structure(structure: MpcStructure) -> None:
    """Raise :class:`UnsupportedSolverError` unless some backend can solve ``structure``."""
    check_solver(structure.velocity_constraints, structure.solver)
    if structure.layout != "auto":
        resolve_layout(structure, compiled=True)
    else:
        resolve_layout(structure, compiled=False)


def codegen_unsupported(structure: MpcStructure) -> str | None:
    """Why ``structure`` cannot run as generated C, or None when it can."""
    entry = info(structure.solver)
    if not entry.generates_c:
        generated = ", ".join(s.name for s in SOLVERS.values() if s.generates_c)
        return (f"solver {structure.solver!r} does not generate self-contained C "
                f"(generated: {generated})")
    try:
        resolve_layout(structure, compiled=True)
    except UnsupportedSolverError as err:
        return str(err)
    return None


def check_available(solver: str) -> None:
    """Raise :class:`UnsupportedSolverError` if this CasADi build lacks the plugin."""
    found = ca.has_nlpsol(solver) if info(solver).kind is Kind.NLP else ca.has_conic(solver)
    if not found:
        raise UnsupportedSolverError(f"solver {solver!r} is not available in this CasADi build")


def low_level_options(solver: str) -> dict:
    """Options of the plugin in a low-level layout: accurate enough for a 1e-6 parity check,
    and quiet. A failure raises inside the step Function, which the backend reports."""
    return {"error_on_fail": True, "print_time": False, **info(solver).qp_options}


def pairs() -> list[tuple[str, str]]:
    """Every (solver, layout) the registry names: what the parity tests loop over."""
    return [(s.name, lay) for s in SOLVERS.values() for lay in s.layouts]
