"""Ground truth against the simulated laser in the thesis scenarios (``bench sensing``).

Every shipped thesis scenario (and ``laser_corridor``: walls and pedestrians together) runs
with ``sensor.mode: ground_truth`` and with
``sensor.mode: laser`` (2 cm range noise, 2 % dropouts, seeds 0..2 for the laser), with
``position_constraints: plain`` and ``social`` (and with anchor points where the scenario
config has them). Writes ``sensing.csv`` (``scenario, sensor, method, seed, collisions,
min_clearance, min_wall_clearance, time_to_goal, path_length, tracking_rmse,
solver_failures, fallbacks``), ``sensing.md`` and ``sensing.png`` (min clearance per run).
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..report.summary import summarize  # noqa: E402
from ..sim.config import AvoidanceConfig, load_scenario  # noqa: E402
from ..sim.loop import run  # noqa: E402

SCENARIO_DIR = Path(__file__).resolve().parent.parent.parent / "scenarios"
SCENARIOS = ("thesis_5_3_wall", "thesis_5_5_crossing", "thesis_5_6_fast_crossing",
             "thesis_5_7_three", "thesis_5_7_opposite", "laser_corridor")
LASER = {"mode": "laser", "noise_std": 0.02, "dropout": 0.02}
COLUMNS = ("scenario", "sensor", "method", "seed", "collisions", "min_clearance",
           "min_wall_clearance", "time_to_goal", "path_length", "tracking_rmse",
           "solver_failures", "fallbacks")


def _methods() -> list[tuple[str, dict]]:
    methods = [("plain", {"position_constraints": "plain"}),
               ("social", {"position_constraints": "social"})]
    if "anchor_points" in {f.name for f in dataclasses.fields(AvoidanceConfig)}:
        for _, avoidance in methods:  # the scenario's own setting must not leak in
            avoidance["anchor_points"] = False
        methods.append(("anchor+plain", {"position_constraints": "plain", "anchor_points": True}))
    return methods


def _variant(sc, sensor: dict, avoidance: dict, seed: int):
    return dataclasses.replace(
        sc, sensor=dataclasses.replace(sc.sensor, **sensor),
        avoidance=dataclasses.replace(sc.avoidance, **avoidance),
        simulation=dataclasses.replace(sc.simulation, seed=seed))


def rows(scenario_dir: Path = SCENARIO_DIR, seeds=(0, 1, 2), names=SCENARIOS) -> list[dict]:
    out = []
    for name in names:
        base = load_scenario(scenario_dir / f"{name}.yaml")
        for method, avoidance in _methods():
            runs = [("ground_truth", {"mode": "ground_truth"}, 0)]
            runs += [("laser", LASER, s) for s in seeds]
            for sensor_name, sensor, seed in runs:
                result = run(_variant(base, sensor, avoidance, seed))
                if result.error is not None:
                    raise RuntimeError(f"{name} {sensor_name} {method}: {result.error}")
                s = summarize(result)
                out.append({"scenario": name, "sensor": sensor_name, "method": method,
                            "seed": seed, **{k: s.get(k) for k in COLUMNS[4:]}})
    return out


def _fmt(v) -> str:
    if v is None:
        return "-"
    return f"{v:.3f}" if isinstance(v, float) else str(v)


def main(out_dir: Path, quick: bool = False) -> None:
    out_dir = Path(out_dir)
    table = rows(seeds=(0,) if quick else (0, 1, 2),
                 names=SCENARIOS[:2] if quick else SCENARIOS)
    with open(out_dir / "sensing.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(COLUMNS))
        w.writeheader()
        w.writerows(table)
    md = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    md += ["| " + " | ".join(_fmt(r[c]) for c in COLUMNS) + " |" for r in table]
    (out_dir / "sensing.md").write_text(
        "Thesis scenarios with ground truth against the simulated laser (2 cm noise, 2 % "
        "dropouts). Clearances in m (robot and obstacle radii subtracted), times in s.\n\n"
        + "\n".join(md) + "\n")
    fig, ax = plt.subplots(figsize=(9, 4))
    labels = [f"{r['scenario'].removeprefix('thesis_')}\n{r['sensor']}/{r['method']}/{r['seed']}"
              for r in table]
    values = [r["min_clearance"] if r["min_clearance"] is not None else r["min_wall_clearance"]
              for r in table]
    ax.bar(np.arange(len(values)), values,
           color=["tab:blue" if r["sensor"] == "ground_truth" else "tab:orange" for r in table])
    ax.axhline(0.0, color="k", lw=1)
    ax.set_xticks(np.arange(len(values)), labels, rotation=90, fontsize=6)
    ax.set_ylabel("min clearance [m]")
    ax.set_title("Ground truth (blue) against laser (orange)")
    fig.tight_layout()
    fig.savefig(out_dir / "sensing.png", dpi=110)
    plt.close(fig)
    print((out_dir / "sensing.md").read_text())
