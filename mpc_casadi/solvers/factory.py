"""One way to build any layout's problem, and the in-process backends on top of it.

:func:`make_problem` is the one factory (the layouts never build each other);
:class:`FunctionMpc` runs any layout's step Function ``p -> (U, X, S)`` in-process, with
the same ``solve(settings, data) -> StepResult`` as :class:`~.opti.OptiMpc`.
"""

from __future__ import annotations

from dataclasses import replace

import casadi as ca

from ..problem.parameters import pack_parameters
from ..problem.structure import MpcSettings, MpcStructure, StepData, StepResult
from . import registry
from .condensed import CondensedProblem
from .opti import OptiMpc
from .positions import PositionsProblem
from .stagewise import StagewiseProblem

#: The builder of each concrete layout; each has ``layout``, ``solver`` and ``to_function``.
BUILDERS = {"opti": OptiMpc, "positions": PositionsProblem, "condensed": CondensedProblem,
            "sparse": StagewiseProblem, "ocp": StagewiseProblem}


def make_problem(structure: MpcStructure, layout: str | None = None,
                 options: dict | None = None):
    """The problem of ``structure`` in ``layout`` (default: the structure's own layout, as
    the compiled backend resolves it). Raises
    :class:`~.registry.UnsupportedSolverError` for a pairing the registry does not list."""
    if layout is not None:
        structure = replace(structure, layout=layout)
    layout = registry.resolve_layout(structure, compiled=True)
    if layout == "opti":
        return OptiMpc(structure, options)
    if layout in ("sparse", "ocp"):
        return StagewiseProblem(structure, layout, options=options)
    return BUILDERS[layout](structure, options=options)


class FunctionMpc:
    """An in-process backend on a step Function ``p -> (U, X, S)``.

    A low-level layout's Function raises when its solver fails (``error_on_fail``); the
    Opti form's does not, so there ``success`` means a finite answer, and the
    controller's own check of every constraint decides whether it is used.
    """

    def __init__(self, structure: MpcStructure, function: ca.Function, layout: str):
        self.structure = structure
        self.function = function
        self.layout = layout

    @classmethod
    def of(cls, problem) -> FunctionMpc:
        """The backend of a problem built by :func:`make_problem`."""
        return cls(problem.structure, problem.to_function(), problem.layout)

    def solve(self, settings: MpcSettings, data: StepData) -> StepResult:
        p = pack_parameters(self.structure, settings, data)
        try:
            U, X, S = self.function(p)
        except RuntimeError as err:
            return StepResult.failed(self.structure, str(err))
        return StepResult.from_arrays(self.structure, U, X, S, True, "solved")


def in_process(structure: MpcStructure):
    """The in-process backend of ``structure``: ``casadi.Opti`` for ``auto`` (HPIPM: its
    OCP layout), else the structure's layout."""
    layout = registry.resolve_layout(structure, compiled=False)
    if layout == "opti":
        return OptiMpc(structure)
    return FunctionMpc.of(make_problem(structure, layout))
