"""``mpc-casadi bench avoidance``: anchor points against position constraints alone.

Every thesis scenario (5.5, 5.6, 5.7 three and opposite) runs in closed loop with

* ``position_constraints``: the MPC's half-plane constraints alone (no anchor points);
* ``anchor+constraints``: anchor points, position constraints kept as a second layer;
* ``anchor``: anchor points alone (``position_constraints: none``);
* ``none``: neither, for reference.

Writes ``avoidance.csv`` (the README's columns, plus ``final_path_error``, the distance of P to the
original path at the end, ``avoided``, the obstacles the generator ever avoided, and the
generator's time per step), ``avoidance.md`` and, per scenario, the avoidance snapshots and
distances of the anchor run and a clearance comparison (PNG).
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..base.errors import UserError
from ..report.avoidance_plots import plot_avoidance_snapshots
from ..report.summary import obstacle_distances, summarize
from ..sim.config import Scenario, load_scenario, scenario_from_dict
from ..sim.loop import RunResult, run
from ..sim.reference import TimedPath

SCENARIOS = ("thesis_5_5_crossing", "thesis_5_6_fast_crossing", "thesis_5_7_three",
             "thesis_5_7_opposite")

#: method -> (avoidance.anchor_points, avoidance.position_constraints)
METHODS = {
    "position_constraints": (False, "plain"),
    "anchor+constraints": (True, "plain"),
    "anchor": (True, "none"),
    "none": (False, "none"),
}

COLUMNS = ("scenario", "method", "collisions", "min_clearance", "time_to_goal", "path_length",
           "tracking_rmse", "final_path_error", "goal_reached", "avoided",
           "generator_median_ms", "generator_p99_ms")


def scenario_dir() -> Path:
    """The repository's ``scenarios/`` folder."""
    path = Path(__file__).resolve().parents[2] / "scenarios"
    if not path.is_dir():
        raise UserError(f"bench avoidance: scenario folder {path} not found (run from a "
                        "checkout of the repository)")
    return path


def variant(scenario: Scenario, method: str, duration: float | None = None,
            speed: float | None = None) -> Scenario:
    anchor, constraints = METHODS[method]
    data = dataclasses.asdict(scenario)
    data["avoidance"]["anchor_points"] = anchor
    data["avoidance"]["position_constraints"] = constraints
    if duration is not None:
        data["duration"] = duration
    if speed is not None:
        data["reference"]["speed"] = speed
    return scenario_from_dict(data, f"{scenario.name} ({method})")


def final_path_error(result: RunResult) -> float:
    """Distance of P to the original path (ignoring time) at the last step [m]."""
    r = result.scenario.reference
    return float(TimedPath.from_points(r.waypoints, r.speed).distance_to_path(
        result.log["p"][-1:])[0])


def row(name: str, method: str, result: RunResult) -> dict:
    s = summarize(result)
    avoided = result.log.get("anchor_obstacle")
    gen = result.log.get("anchor_time")
    ids = sorted({int(j) + 1 for j in avoided.ravel() if j >= 0}) if avoided is not None else []
    return {
        "scenario": name,
        "method": method,
        "collisions": s["collisions"],
        "min_clearance": s["min_clearance"],
        "time_to_goal": s["time_to_goal"],
        "path_length": s["path_length"],
        "tracking_rmse": s["tracking_rmse"],
        "final_path_error": final_path_error(result),
        "goal_reached": s["goal_reached"],
        "avoided": " ".join(map(str, ids)) if avoided is not None else "",
        "generator_median_ms": float(np.median(gen) * 1e3) if gen is not None else None,
        "generator_p99_ms": float(np.percentile(gen, 99) * 1e3) if gen is not None else None,
    }


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.3f}"
    return str(v)


def write_table(rows: list[dict], out_dir: Path) -> None:
    with open(out_dir / "avoidance.csv", "w", newline="") as f:
        w = csv.DictWriter(f, COLUMNS)
        w.writeheader()
        w.writerows(rows)
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(_fmt(r[c]) for c in COLUMNS) + " |" for r in rows]
    note = ("\nClearance = centre distance - r_robot - r_obstacle [m]; collisions = steps "
            "with clearance < 0; time_to_goal [s]; tracking_rmse against the original timed "
            "reference [m]; final_path_error: distance of P to the original path at the end "
            "[m]; avoided: obstacles (1-based) the generator avoided at some step; generator "
            "times per control step [ms].\n")
    (out_dir / "avoidance.md").write_text("\n".join(lines) + "\n" + note)


def plot_scenario(name: str, results: dict[str, RunResult], out_dir: Path) -> None:
    anchor = results.get("anchor")
    if anchor is not None and anchor.steps:
        fig = plot_avoidance_snapshots(anchor)
        fig.savefig(out_dir / f"{name}_anchor.png", dpi=90)
        plt.close(fig)
    fig, ax = plt.subplots(figsize=(7, 4))
    for method, res in results.items():
        if res.steps and res.scenario.obstacles:
            clearance = obstacle_distances(res) - res.scenario.robot.radius - np.array(
                [o.radius for o in res.scenario.obstacles])
            ax.plot(res.log["t"], clearance.min(axis=1), label=method)
    some = next(iter(results.values())).scenario
    ax.axhline(some.avoidance.safety_distance, color="tab:purple", ls="--",
               label="safety distance")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_ylim(-0.5, 4.0)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("min clearance over obstacles [m]")
    ax.set_title(name)
    ax.legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(out_dir / f"{name}_clearance.png", dpi=90)
    plt.close(fig)


def main(out_dir: Path, quick: bool = False) -> None:
    out_dir = Path(out_dir)
    names = SCENARIOS[:1] if quick else SCENARIOS
    methods = ("position_constraints", "anchor") if quick else tuple(METHODS)
    cases = [(name, name, None, 20.0 if quick else None) for name in names]
    rows = []
    for name, label, speed, duration in cases:
        base = load_scenario(scenario_dir() / f"{name}.yaml")
        results = {}
        for method in methods:
            res = run(variant(base, method, duration, speed))
            if res.error:
                raise RuntimeError(f"{label} ({method}) stopped: {res.error}")
            results[method] = res
            rows.append(row(label, method, res))
        plot_scenario(label, results, out_dir)
    write_table(rows, out_dir)
