"""Accuracy of the QP backends against a tight IPOPT: ``mpc-casadi bench accuracy``.

Random MPC steps (:func:`~mpc_casadi.bench.problems.random_problem`: with and without
active slacks, with and without active wheel-speed bounds) are solved by each backend
and by IPOPT at tolerance 1e-12 (the Opti form). Per backend and class: the largest
constraint violation, the largest |u(k) - u_ipopt(k)|, the largest relative cost above
IPOPT's, and how many answers miss a constraint or u(k) by more than 1e-6.
Also the parity of the compiled step with the in-process one on the same formulation,
over all classes in a random order (each compiled solve hot-started from the previous,
different problem). Output: ``accuracy.csv``, ``parity.csv`` and ``accuracy.md``.
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..codegen import cached_solver
from ..problem.structure import MpcSettings, MpcStructure
from ..solvers.factory import in_process
from ..solvers.opti import OptiMpc
from .problems import random_problem, violation_and_cost

HORIZONS = (5, 20)
SLOTS = 3
SEEDS = 150
TOL = 1e-6
COLUMNS = ("backend", "N", "slack", "wheels", "problems", "failures", "max_violation",
           "max_du0", "max_cost_excess", "over_tol_violation", "over_tol_du0")
PARITY_COLUMNS = ("N", "steps", "failures", "max_du0", "max_dslack", "max_violation")


@dataclass
class Row:
    backend: str
    N: int
    slack: bool
    wheels: bool
    problems: int
    failures: int
    max_violation: float
    max_du0: float
    max_cost_excess: float
    over_tol_violation: int
    over_tol_du0: int


def backends(n: int, cache: Path | None) -> dict[str, Callable]:
    """Name -> solve(settings, data) of every backend measured (the default first)."""
    def structure(solver: str, layout: str = "auto") -> MpcStructure:
        return MpcStructure(n, "linear", True, SLOTS, solver, layout=layout)

    return {
        "compiled daqp (positions, hot start)":
            cached_solver(structure("daqp"), cache, lambda _: None).solve,
        "in-process daqp (positions)": in_process(structure("daqp", "positions")).solve,
        "in-process daqp (condensed)": in_process(structure("daqp", "condensed")).solve,
        "opti daqp": OptiMpc(structure("daqp")).solve,
    }


def measure(n: int, seeds: int, cache: Path | None = None) -> list[Row]:
    settings = MpcSettings()
    reference = OptiMpc(MpcStructure(n, "linear", True, SLOTS, "ipopt"),
                        {"ipopt.tol": 1e-12, "ipopt.print_level": 0, "print_time": False})
    solvers = backends(n, cache)
    rows = []
    for slack in (True, False):
        for wheels in (True, False):
            problems = [random_problem(s, n, SLOTS, slack, wheels) for s in range(seeds)]
            refs = [reference.solve(settings, d) for d in problems]
            ref_costs = [violation_and_cost(d, r)[1] for d, r in zip(problems, refs,
                                                                       strict=True)]
            for name, solve in solvers.items():
                stats = []
                failures = 0
                for d, r, c_ref in zip(problems, refs, ref_costs, strict=True):
                    got = solve(settings, d)
                    if not got.success or not r.success:
                        failures += not got.success
                        continue
                    viol, cost = violation_and_cost(d, got)
                    stats.append((viol, float(np.max(np.abs(got.u[0] - r.u[0]))),
                                  cost / c_ref - 1))
                s = np.array(stats).reshape(-1, 3)
                rows.append(Row(name, n, slack, wheels, len(problems), failures,
                                float(s[:, 0].max(initial=0)), float(s[:, 1].max(initial=0)),
                                float(s[:, 2].max(initial=-np.inf)),
                                int(np.sum(s[:, 0] > TOL)), int(np.sum(s[:, 1] > TOL))))
    return rows


@dataclass
class Parity:
    N: int
    steps: int
    failures: int
    max_du0: float
    max_dslack: float
    max_violation: float
    """of the compiled answers"""


def parity(n: int, seeds: int, cache: Path | None = None, seed: int = 0) -> Parity:
    """Compiled against in-process (positions layout) on shuffled problems of every class."""
    structure = MpcStructure(n, "linear", True, SLOTS, "daqp", layout="positions")
    compiled = cached_solver(structure, cache, lambda _: None)
    same_layout = in_process(structure)
    settings = MpcSettings()
    problems = [random_problem(s, n, SLOTS, slack, wheels) for s in range(seeds)
                for slack in (True, False) for wheels in (True, False)]
    order = np.random.default_rng(seed).permutation(len(problems))
    worst = np.zeros(3)
    failures = 0
    for i in order:
        got, same = compiled.solve(settings, problems[i]), same_layout.solve(settings, problems[i])
        if not (got.success and same.success):
            failures += 1
            continue
        worst = np.maximum(worst, [np.max(np.abs(got.u[0] - same.u[0])),
                                   np.max(np.abs(got.slack - same.slack), initial=0.0),
                                   violation_and_cost(problems[i], got)[0]])
    return Parity(n, len(problems), failures, *map(float, worst))


def write_outputs(rows: list[Row], out_dir: Path, seeds: int,
                  parities: list[Parity] = ()) -> None:
    with open(out_dir / "accuracy.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for r in rows:
            w.writerow([getattr(r, c) for c in COLUMNS])
    lines = [
        "# Accuracy against IPOPT (tol 1e-12)", "",
        f"{seeds} random steps per class, {SLOTS} half-plane slots; `slack`: the "
        "relaxable margins are crossed (slacks active); `wheels`: the reference runs away "
        "(wheel-speed bounds active). Violation in the constraints' units; cost excess "
        f"relative to IPOPT's (negative: lower, by using a violation); counts over {TOL:g}.",
        "",
        "| backend | N | slack | wheels | fail | max viol | max \\|du0\\| | max cost excess "
        "| viol > tol | du0 > tol |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(f"| {r.backend} | {r.N} | {'yes' if r.slack else 'no'} | "
                     f"{'yes' if r.wheels else 'no'} | {r.failures} | {r.max_violation:.1e} | "
                     f"{r.max_du0:.1e} | {r.max_cost_excess:.1e} | {r.over_tol_violation} | "
                     f"{r.over_tol_du0} |")
    with open(out_dir / "parity.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(PARITY_COLUMNS)
        for q in parities:
            w.writerow([getattr(q, c) for c in PARITY_COLUMNS])
    lines += ["", "## Compiled against in-process (positions layout)", "",
              "The same problems, all classes, in a random order: each compiled solve is "
              "hot-started from a different problem.", "",
              "| N | steps | fail | max \\|du0\\| | max \\|ds\\| | max viol (compiled) |",
              "|---|---|---|---|---|---|"]
    lines += [f"| {q.N} | {q.steps} | {q.failures} | {q.max_du0:.1e} | {q.max_dslack:.1e} | "
              f"{q.max_violation:.1e} |" for q in parities]
    (out_dir / "accuracy.md").write_text("\n".join(lines) + "\n")


def main(out_dir: Path, quick: bool = False) -> None:
    out_dir = Path(out_dir)
    seeds = 5 if quick else SEEDS
    horizons = HORIZONS[:1] if quick else HORIZONS
    rows = [r for n in horizons for r in measure(n, seeds)]
    write_outputs(rows, out_dir, seeds, [parity(n, seeds) for n in horizons])
