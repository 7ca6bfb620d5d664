"""``mpc-casadi bench campaign``: campaign throughput on 1 and 2 Dask workers.

The same campaign (circle crossing, 5 ORCA pedestrians, 45 s episodes, one variant) runs on a
``LocalCluster`` of 1 worker, then of 2, each into a fresh folder. Rates are episodes
per second over the whole call, the cluster's start included. Both runs write the same
rows (checked), so the speed-up compares equal work. Output: ``campaign.csv`` and ``campaign.md``.
"""

from __future__ import annotations

import csv
import tempfile
import time
from pathlib import Path

from ..campaign.runner import run_campaign
from ..campaign.spec import _ADAPTER
from ..campaign.store import RESULTS, Store

COLUMNS = ("workers", "episodes", "wall_s", "episodes_per_s", "per_worker_per_s")


def campaign(episodes: int, model_settings: dict | None = None) -> dict:
    return {"name": "bench", "family": "circle_crossing", "episodes": episodes, "seed": 1000,
            "settings": {"humans": 5, "speed": [1.0, 1.0], "size": 4.0, "time_limit": 45.0,
                         "model": "orca"},
            "scenario": model_settings or {},
            "variants": {"anchor_plain": {"avoidance": {"anchor_points": True,
                                                        "position_constraints": "plain"}}}}


def measure(doc: dict, workers: int, folder: Path) -> tuple[dict, list[dict]]:
    spec = _ADAPTER.validate_python(doc)
    start = time.perf_counter()
    run_campaign(spec, folder, workers=workers, notify=lambda _: None)
    wall = time.perf_counter() - start
    with Store(folder / RESULTS) as store:
        rows = store.rows(spec.digest())
    n = len(rows)
    return {"workers": workers, "episodes": n, "wall_s": wall, "episodes_per_s": n / wall,
            "per_worker_per_s": n / wall / workers}, rows


def main(out_dir: Path, quick: bool = False) -> None:
    out_dir = Path(out_dir)
    doc = campaign(8 if quick else 200)
    results, rows = [], []
    for workers in (1, 2):
        with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
            row, got = measure(doc, workers, Path(tmp))
        results.append(row)
        rows.append(got)
        print(f"{workers} worker(s): {row['episodes']} episodes in {row['wall_s']:.1f} s "
              f"({row['episodes_per_s']:.2f} per s)", flush=True)
    if rows[0] != rows[1]:
        raise RuntimeError("1 and 2 workers wrote different rows")
    with open(out_dir / "campaign.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        for r in results:
            w.writerow({k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in r.items()})
    speedup = results[1]["episodes_per_s"] / results[0]["episodes_per_s"]
    lines = ["# Campaign throughput", "",
             f"Command: `mpc-casadi bench campaign{' --quick' if quick else ''}`: circle "
             "crossing, 5 ORCA pedestrians, 45 s episodes, anchor points and plain position "
             "constraints; cluster start included.", "",
             "| workers | episodes | wall [s] | episodes/s | per worker |", "|---|---|---|---|---|"]
    lines += [f"| {r['workers']} | {r['episodes']} | {r['wall_s']:.1f} | "
              f"{r['episodes_per_s']:.2f} | {r['per_worker_per_s']:.2f} |" for r in results]
    lines += ["", f"Speed-up 1 -> 2 workers: {speedup:.2f}x (rows identical)."]
    (out_dir / "campaign.md").write_text("\n".join(lines) + "\n")
