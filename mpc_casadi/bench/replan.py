"""Benchmark of one replan (``mpc-casadi bench replan``): the cost grid, A* and the
straight cuts of ``planning/grid.py``, as ``reference.replan`` calls them.

The scenes are the episodes of ``campaigns/standing.yaml`` and ``campaigns/doorway.yaml``
(their settings, seeds 2000-2099, the ``plain_replan`` variant's planner settings): every
pedestrian stands where the family puts it at the end (``standing``: where it stands;
``doorway``: at its goal), with the family's walls, and a plan is made to the goal from
the start and from 2, 4 and 6 m along the straight path, as a replan does from wherever
the robot waits.

Writes ``replan.csv`` (``scene, plans, found, median_ms, p99_ms, max_ms,
median_cpu_ms, median_cells, median_corners``), ``replan.md`` and ``replan.png`` (the
time histogram, and one plan of each scene).
"""

from __future__ import annotations

import csv
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..campaign.spec import CampaignSpec
from ..planning.grid import build_grid, plan
from ..sim.config import scenario_from_dict
from ..sim.replanning import replan_params

#: The campaigns' settings (campaigns/standing.yaml, campaigns/doorway.yaml).
SCENES = {
    "standing": {"family": "standing", "settings": {"size": 5.0, "humans": 4,
                                                    "speed": [0.0, 0.0], "time_limit": 60.0}},
    "doorway": {"family": "doorway", "settings": {"size": 4.0, "width": 1.6, "humans": 4,
                                                  "speed": [0.6, 1.2], "time_limit": 60.0}},
}
VARIANT = {"avoidance": {"anchor_points": False, "position_constraints": "plain"},
           "reference": {"replan": {}}}
ALONG = (0.0, 2.0, 4.0, 6.0)
"""Where along the straight path the plans start [m]."""


def _problems(scene: str, episodes: int):
    """(start, goal, walls, standing people, grid parameters) of each plan."""
    spec = CampaignSpec(name=scene, episodes=episodes, seed=2000,
                        variants={"plain_replan": VARIANT}, **SCENES[scene])
    for seed in spec.episode_seeds():
        doc = spec.scenario_doc(seed, "plain_replan")
        sc = scenario_from_dict(doc)
        grid = replan_params(sc).grid
        walls = np.asarray(sc.map.segments, dtype=float).reshape(-1, 2, 2)
        people = []
        for o in doc["obstacles"]:
            end = np.asarray(o["position"]) + np.asarray(o["velocity"]) * o.get("stop_at", 0)
            people.append([*end, o["radius"]])
        start, goal = (np.asarray(w, dtype=float) for w in sc.reference.waypoints[:2])
        along = (goal - start) / np.linalg.norm(goal - start)
        for s in ALONG:
            yield start + s * along, goal, walls, np.asarray(people), grid


def time_plans(scene: str, episodes: int):
    """Per-plan wall-clock and CPU times [s], cells, corners (None: no plan), the last
    problem and its plan."""
    walls_clock, cpu, cells, corners, last = [], [], [], [], None
    for start, goal, walls, people, grid in _problems(scene, episodes):
        t0, c0 = time.perf_counter(), time.process_time()
        path = plan(start, goal, walls, people, grid)
        walls_clock.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        cells.append(build_grid(start, goal, walls, people, grid).weights.size)
        corners.append(None if path is None else len(path))
        last = (start, goal, walls, people, path)
    return np.array(walls_clock), np.array(cpu), np.array(cells), corners, last


def main(out_dir: Path, quick: bool = False) -> None:
    episodes = 5 if quick else 100
    rows, results = [], {}
    for scene in SCENES:
        wall, cpu, cells, corners, last = time_plans(scene, episodes)
        found = [c for c in corners if c is not None]
        rows.append({"scene": scene, "plans": len(wall), "found": len(found),
                     "median_ms": round(1e3 * float(np.median(wall)), 3),
                     "p99_ms": round(1e3 * float(np.percentile(wall, 99)), 3),
                     "max_ms": round(1e3 * float(wall.max()), 3),
                     "median_cpu_ms": round(1e3 * float(np.median(cpu)), 3),
                     "median_cells": int(np.median(cells)),
                     "median_corners": float(np.median(found)) if found else float("nan")})
        results[scene] = (wall, last)
    with open(out_dir / "replan.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    lines = ["# Replan benchmark", "",
             f"Command: `mpc-casadi bench replan`; {episodes} episodes of each campaign, "
             f"plans from {len(ALONG)} points along the path (mpc_casadi/bench/replan.py).",
             "", "| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0])]
    lines += ["| " + " | ".join(str(v) for v in r.values()) + " |" for r in rows]
    (out_dir / "replan.md").write_text("\n".join(lines) + "\n")
    _plot(results, out_dir / "replan.png")
    for r in rows:
        print(f"{r['scene']}: {r['found']} of {r['plans']} plans found; median "
              f"{r['median_ms']} ms, p99 {r['p99_ms']} ms")


def _plot(results: dict, path: Path) -> None:
    fig, axes = plt.subplots(1, 1 + len(results), figsize=(5 * (1 + len(results)), 4))
    for scene, (wall, _) in results.items():
        axes[0].hist(1e3 * wall, bins=40, alpha=0.6, label=scene)
    axes[0].set_xlabel("replan time [ms]")
    axes[0].set_ylabel("plans")
    axes[0].legend()
    for ax, (scene, (_, (start, goal, walls, people, route))) in zip(
            axes[1:], results.items(), strict=True):
        for a, b in walls:
            ax.plot([a[0], b[0]], [a[1], b[1]], "k-")
        for x, y, r in people:
            ax.add_patch(plt.Circle((x, y), r, color="tab:red", alpha=0.5))
        if route is not None:
            ax.plot(route[:, 0], route[:, 1], "b.-", label="plan")
        ax.plot(*start, "go")
        ax.plot(*goal, "g*")
        ax.set_aspect("equal")
        ax.set_title(scene)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
