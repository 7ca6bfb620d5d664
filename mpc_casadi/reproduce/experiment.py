"""An experiment of Chapter 5: the runs it needs and what it concludes from them."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

from ..sim.loop import RunResult
from .figures import FigurePlan
from .runs import Variant
from .table import Row


@dataclass(frozen=True)
class Done:
    """A finished run and its summary (``runs/<label>/summary.json``)."""

    result: RunResult
    summary: dict


@dataclass(frozen=True)
class Experiment:
    """One row of ``REPRODUCTION.md`` and the figures drawn from its runs."""

    key: str
    """What ``--only`` names it by."""
    variants: tuple[Variant, ...]
    """The runs it needs (a run shared by several experiments is run once)."""
    conclude: Callable[[Mapping[str, Done]], tuple[Row, list[FigurePlan]]]
    """Its row and its figures, from the finished runs by label."""
