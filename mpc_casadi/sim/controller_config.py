"""The scenario's ``controller`` section: the tracking MPC's settings (thesis 3.2-3.7),
validated once at load, and what of them is baked into a solver (:func:`structure_of`).
Imported by ``sim/config.py``, which holds the rest of a scenario.
"""

from __future__ import annotations

from dataclasses import field
from typing import Annotated, Literal

from pydantic import ConfigDict, Field
from pydantic.dataclasses import dataclass

from ..control.backends import BackendKind
from ..control.c_step import StepKind
from ..problem.structure import Layout, MpcStructure, VelocityConstraints
from ..solvers.registry import Solver, UnsupportedSolverError, check_structure
from .stall import StallConfig

_STRICT = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)

#: A cost weight, within [1e-9, 1e12]: the QP's Hessian stays positive definite and its
#: condition number within what the solvers resolve in double precision.
Weight = Annotated[float, Field(ge=1e-9, le=1e12)]
#: j_max [m/s^3] by default, 0.3 g/s (``ControllerConfig.jerk_limit``).
JERK_LIMIT = 2.94


@dataclass(config=_STRICT)
class ControllerConfig:
    """The tracking MPC (thesis 3.2-3.7)."""

    horizon: Annotated[int, Field(ge=1, le=200)] = 20
    """Prediction horizon N [steps]."""
    tau: Annotated[float, Field(ge=1e-3, le=10)] = 0.2
    """Controller sampling time [s], within [1 ms, 10 s]: the QP's input matrix is
    tau I, and the Riccati weight grows as 1 / tau^2."""
    Q: Weight = 1.0
    """Tracking weight q, Q = q*I (Eq. 5.11), within [1e-9, 1e12] (``Weight``)."""
    R: Weight = 5.0
    """Input weight r, R = r*I (Eq. 5.11), within [1e-9, 1e12] (``Weight``)."""
    S: Weight | Literal["riccati"] = 9.67
    """Terminal weight s, S = s*I, or ``riccati`` to solve Eq. 3.13 for it; within
    [1e-9, 1e12] (``Weight``)."""
    slack_weight: Weight = 1e9
    """Slack penalty s_p (Eq. 5.12), within [1e-9, 1e12] (``Weight``)."""
    feedforward: bool = True
    """Penalise u - u_ref (u_ref: the reference's own velocity) instead of u (Eq. 3.29):
    no steady lag behind a moving reference. Identical to Eq. 3.29 for a fixed goal."""
    velocity_constraints: VelocityConstraints = "linear"
    """``linear``: wheel speeds (Eq. 3.50-3.58); ``quadratic``: ||u|| <= v_max (Eq. 3.45),
    needs ``ipopt``, ``sqpmethod`` or ``superscs``; ``both``: the two together; ``polygon``:
    ||u|| <= v_max replaced by the inscribed regular ``polygon_sides``-gon (linear)."""
    polygon_sides: Annotated[int, Field(ge=3, le=256)] = 16
    """m of the ``polygon`` velocity constraints; top speed lost is at most 1 - cos(pi/m)."""
    acceleration_constraints: bool = True
    """Bound |u(k+i) - u(k+i-1)| <= a_max*tau per component, u(k-1) the last applied input."""
    jerk_limit: Annotated[float, Field(ge=0.5, le=1e4)] | None = JERK_LIMIT
    """j_max [m/s^3]: |u(k+i) - 2 u(k+i-1) + u(k+i-2)| <= j_max tau^2 per component, in the
    QP and the command limiter (docs/algorithm.md, "Jerk constraints"). Default 0.3 g/s, the
    jerk Hoberock's survey of passenger comfort finds acceptable (1977). Within [0.5, 1e4]:
    0.5 is the gentlest jerk comfort studies test, and below it a stop from 0.55 m/s takes
    over 2 s, which the braking and recovery plans do not expect; 1e4 (1000 g/s) binds
    nothing a wheelchair does. ``null``: none, the thesis's controller (Eq. 3.65-3.66);
    only with ``acceleration_constraints`` (off: the robot may start at full speed)."""
    max_obstacle_constraints: Annotated[int, Field(ge=0, le=64)] = 3
    """Fixed number of half-plane constraint slots (moving obstacles plus walls)."""
    solver: Solver = "daqp"
    """CasADi solver plugin (``mpc_casadi/solvers/registry.py`` lists them): ``daqp``,
    ``osqp``, ``hpipm`` (QP), ``superscs`` (second-order cones), ``ipopt`` or
    ``sqpmethod`` (NLP; sqpmethod solves its QPs with DAQP)."""
    layout: Layout = "auto"
    """How the QP is laid out (docs/codegen.md): ``auto`` is the solver's default
    (compiled: its first registered layout that holds the constraints, e.g. ``positions``
    for DAQP; in-process: ``opti``, HPIPM ``ocp``); or one of the solver's registered
    layouts (``opti``, ``positions``, ``condensed``, ``sparse``, ``ocp``), for both backends."""
    backend: BackendKind = "compiled"
    """``compiled``: the MPC step generated to C and compiled (cached by structure; falls
    back to in-process with one line when no C compiler or no generable solver);
    ``opti``: solved in-process (casadi.Opti, or the chosen ``layout``), with the Python
    ``step`` unless told otherwise (which then fails at load: the C step needs the
    compiled backend)."""
    fallback_steps: Annotated[int, Field(ge=0)] = 5
    """How many consecutive failed solves reuse the previous plan before braking."""
    stall: StallConfig = field(default_factory=StallConfig)
    """When too little progress along the reference is ``STUCK`` (sim/stall.py)."""
    step: StepKind | None = None
    """Which implementation runs the controller step; null (the default) follows
    ``backend``: ``c`` with ``compiled``, ``python`` with ``opti`` (:func:`step_of`).
    ``c``: the whole step in the generated C library, QP included (control/c_step.py,
    docs/codegen.md), with the Python step's commands to the tolerance docs/codegen.md
    gives; it needs ``backend: compiled`` (checked at load). Where no C compiler is found,
    or for what the C step does not cover (solvers and layouts other than DAQP's
    ``positions``, velocity constraints other than ``linear``), one line says why and the
    Python step runs. ``python``: the readable reference
    (control/controller.py) around the solver. The anchor-point generator is chosen
    apart (``avoidance.anchor_generator``)."""

    def __post_init__(self) -> None:
        try:
            check_structure(structure_of(self))
        except UnsupportedSolverError as err:
            raise ValueError(str(err)) from None
        if self.step == "c" and self.backend != "compiled":
            raise ValueError(f"step: c runs the compiled solver, not backend: {self.backend}; "
                             "expected backend: compiled, or step: python")


def step_of(controller: ControllerConfig) -> StepKind:
    """The step that runs (``ControllerConfig.step``; its default follows the backend)."""
    if controller.step is not None:
        return controller.step
    return "c" if controller.backend == "compiled" else "python"


def structure_of(controller: ControllerConfig) -> MpcStructure:
    """What of the controller's settings is baked into a solver."""
    return MpcStructure(
        horizon=controller.horizon,
        velocity_constraints=controller.velocity_constraints,
        acceleration_constraints=controller.acceleration_constraints,
        jerk_constraints=controller.acceleration_constraints and controller.jerk_limit is not None,
        n_slots=controller.max_obstacle_constraints,
        solver=controller.solver,
        polygon_sides=controller.polygon_sides,
        layout=controller.layout,
    )
