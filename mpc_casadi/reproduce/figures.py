"""The thesis's Chapter 5 figures, drawn from our runs with the report layer's plots.

A :class:`FigurePlan` is one figure: its thesis number, the thesis's caption (shortened)
and a function that draws it into an Axes. :func:`save_figure` writes it as
``fig_5_NN_<name>.png``. The drawing functions here only put the report plots
(``report/plots.py``, ``report/avoidance_plots.py``, ``report/constraint_plots.py``) on
the thesis's terms: its clock, its d_s, a goal within the horizon's reach shaded.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402

from ..report.avoidance_plots import plot_avoidance, plot_clearance  # noqa: E402
from ..report.constraint_plots import plot_constraints  # noqa: E402
from ..report.plots import (  # noqa: E402
    plot_loop_time,
    plot_trajectory,
    plot_velocity,
    plot_wheel_speeds,
)
from ..report.summary import obstacle_distances  # noqa: E402
from ..sim.loop import RunResult  # noqa: E402
from .runs import asked_inputs  # noqa: E402


@dataclass(frozen=True)
class FigurePlan:
    """One thesis figure and how to draw our counterpart."""

    number: int
    """N of the thesis's Fig. 5.N."""
    name: str
    """What it shows, in the file name: ``trajectory``, ``velocity``, ..."""
    caption: str
    """The thesis's caption, shortened."""
    draw: Callable[[Axes], None]
    run: str = ""
    """Label of the run it is drawn from."""
    size: tuple[float, float] = (7.0, 4.5)
    counterpart: str = ""
    """How ours differs from what the thesis draws, if it does (for the figure list)."""

    @property
    def file(self) -> str:
        return f"fig_5_{self.number:02d}_{self.name}.png"


def save_figure(plan: FigurePlan, folder: Path) -> Path:
    """Draw ``plan`` and write it into ``folder``; returns the file."""
    fig, ax = plt.subplots(figsize=plan.size)
    try:
        plan.draw(ax)
        title = ax.get_title()
        ax.set_title(f"Fig. 5.{plan.number} (ours): {plan.caption}"
                     + (f"\n{title}" if title else ""), fontsize="small")
        fig.tight_layout()
        path = Path(folder) / plan.file
        fig.savefig(path, dpi=90)
    finally:
        plt.close(fig)
    return path


def trajectory(result: RunResult) -> Callable[[Axes], None]:
    return lambda ax: plot_trajectory(result, ax)


def velocity(result: RunResult, asked: bool = False) -> Callable[[Axes], None]:
    """v_Px, v_Py, ||v_P|| and v_max; ``asked``: also ||u(k)|| as the optimiser returned it,
    before the command limiter."""

    def draw(ax: Axes) -> None:
        plot_velocity(result, ax)
        if asked and result.steps:
            ax.plot(result.log["t"], np.linalg.norm(asked_inputs(result), axis=1), lw=0.8,
                    color="0.4", label="$\\|u(k)\\|$ the optimiser asked")
            ax.legend(fontsize="small")

    return draw


def loop_time(result: RunResult, near: np.ndarray | None = None) -> Callable[[Axes], None]:
    """Loop time per step (wall clock) and its CPU time (``loop_cpu_time``, when the log
    has it) against tau = 0.2 s; ``near`` (steps,) shades the steps whose current goal is
    within the horizon's reach."""

    def draw(ax: Axes) -> None:
        plot_loop_time(result, ax)
        if "loop_cpu_time" in result.log and result.steps:
            ax.semilogy(result.log["t"], result.log["loop_cpu_time"] * 1e3, ".", ms=3,
                        color="tab:gray", label="CPU time")
            ax.legend(fontsize="small")
        if near is not None and result.steps:
            t = result.log["t"]
            ax.fill_between(t, 0, 1, where=near[: len(t)], color="tab:green", alpha=0.12,
                            transform=ax.get_xaxis_transform(), label="goal within reach")
            ax.legend(fontsize="small")
        ax.set_title("")

    return draw


def wheels(result: RunResult) -> Callable[[Axes], None]:
    return lambda ax: plot_wheel_speeds(result, ax)


def avoidance(result: RunResult, step: int) -> Callable[[Axes], None]:
    def draw(ax: Axes) -> None:
        plot_avoidance(result, step, ax)
        ax.legend(loc="best", fontsize="x-small")

    return draw


def constraints(result: RunResult, step: int, zoom: float | None = None
                ) -> Callable[[Axes], None]:
    return lambda ax: plot_constraints(result, step, ax, zoom)


def distances(result: RunResult, thesis_ds: float,
              others: Sequence[tuple[str, RunResult]] = ()) -> Callable[[Axes], None]:
    """Centre distance to every obstacle, our d_s, the thesis's d_s (orange) and, for
    comparison, the distances of ``others`` (label, run)."""

    def draw(ax: Axes) -> None:
        plot_clearance(result, ax)
        for label, other in others:
            d = obstacle_distances(other)
            for j in range(d.shape[1]):
                ax.plot(other.log["t"], d[:, j], lw=0.9, ls="-.",
                        label=f"{label}, obstacle {j + 1}")
        contact = result.scenario.robot.radius + result.scenario.obstacles[0].radius
        ax.axhline(contact, color="k", ls=":", lw=0.8, label=f"contact {contact:.2f} m")
        ax.axhline(thesis_ds, color="tab:orange", lw=1.5,
                   label=f"thesis's $d_s$ = {thesis_ds:g} m")
        ax.legend(fontsize="x-small")
        ax.set_title(result.scenario.name)

    return draw
