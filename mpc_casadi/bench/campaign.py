"""``mpc-casadi bench campaign``: campaign throughput, Python step against C step, 1 and 2
Dask workers.

The same campaign (circle crossing, 5 ORCA pedestrians, 45 s episodes) runs with
``controller.step: python`` and ``c``, with anchor points (``anchor_plain``) and without
(``mpc``, the reference straight to the goal), each on a ``LocalCluster`` of 1 worker into a
fresh folder; the C step with anchor points runs on 2 workers too. The same episodes also
run one after another in this process (``workers = 0``): the rate without the scheduler.
Rates are episodes per second from the first episode submitted to the last stored; the
cluster's start (its processes, and one episode outside the campaign on each worker, which
loads the compiled libraries) comes before and is reported on its own (``start_s``): a
one-off that a campaign of hours does not feel. The in-process runs warm up alike. Runs
of the same variant write the same rows (checked: the C step commands what the Python step
does), so the rates compare equal work. Output: ``campaign.csv`` and ``campaign.md``.
"""

from __future__ import annotations

import csv
import json
import tempfile
import time
from pathlib import Path

from ..campaign.runner import EpisodeCache, dask_client, run_campaign, run_episode
from ..campaign.spec import _ADAPTER
from ..campaign.store import RESULTS, Store

COLUMNS = ("variant", "step", "workers", "start_s", "episodes", "wall_s", "episodes_per_s",
           "per_worker_per_s")
VARIANTS = {"anchor_plain": {"avoidance": {"anchor_points": True,
                                           "position_constraints": "plain"}},
            "mpc": {"avoidance": {"anchor_points": False, "position_constraints": "plain"}}}
#: (variant, step, workers), in the order run; 0 workers: the episodes one after another
#: in this process, no Dask (the step's share without the scheduler's).
RUNS = (("anchor_plain", "python", 0), ("anchor_plain", "c", 0), ("mpc", "python", 0),
        ("mpc", "c", 0), ("anchor_plain", "python", 1), ("anchor_plain", "c", 1),
        ("anchor_plain", "c", 2), ("mpc", "python", 1), ("mpc", "c", 1))


def campaign(episodes: int, variant: str = "anchor_plain", step: str = "python") -> dict:
    return {"name": "bench", "family": "circle_crossing", "episodes": episodes, "seed": 1000,
            "settings": {"humans": 5, "speed": [1.0, 1.0], "size": 4.0, "time_limit": 45.0,
                         "model": "orca"},
            "scenario": {"controller": {"step": step}},
            "variants": {variant: VARIANTS[variant]}}


def measure(doc: dict, workers: int, folder: Path) -> tuple[dict, list[dict]]:
    """(the row of the table, the episodes' rows). Before the clock starts, each worker (or
    this process) runs one episode outside the campaign: it loads the compiled libraries,
    once per worker, which a campaign of hours does not feel either."""
    spec = _ADAPTER.validate_python(doc)
    spec_json = _ADAPTER.dump_json(spec).decode()
    variant, warm_seed = next(iter(spec.variants)), spec.seed + spec.episodes
    start, started = time.perf_counter(), 0.0
    if workers:
        with dask_client(workers) as client:
            client.gather([client.submit(run_episode, spec_json, warm_seed, variant, None,
                                         workers=[address], pure=False)
                           for address in client.scheduler_info()["workers"]])
            started = time.perf_counter() - start
            start = time.perf_counter()
            run_campaign(spec, folder, scheduler=client.scheduler.address,
                         notify=lambda _: None)
            wall = time.perf_counter() - start
        with Store(folder / RESULTS) as store:
            rows = store.rows(spec.digest())
    else:
        cache = EpisodeCache(None)  # what a worker keeps between episodes
        run_episode(spec_json, warm_seed, variant, None, cache)
        start = time.perf_counter()
        got = [run_episode(spec_json, seed, v, None, cache) for v in spec.variants
               for seed in spec.seeds()]
        wall = time.perf_counter() - start
        # as the store gives them back (through JSON)
        rows = [{"seed": seed, "variant": v, **json.loads(json.dumps(m))} for seed, v, m in got]
    n = len(rows)
    return {"workers": workers, "start_s": started, "episodes": n, "wall_s": wall,
            "episodes_per_s": n / wall,
            "per_worker_per_s": n / wall / max(workers, 1)}, rows


def main(out_dir: Path, quick: bool = False) -> None:
    out_dir = Path(out_dir)
    episodes = 8 if quick else 200
    results, outcomes = [], {}
    for variant, step, workers in RUNS:
        with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
            row, got = measure(campaign(episodes, variant, step), workers, Path(tmp))
        results.append({"variant": variant, "step": step, **row})
        if got != outcomes.setdefault(variant, got):
            raise RuntimeError(f"{variant}: the {step} step on {workers} worker(s) gave "
                               "other episodes than the first run")
        print(f"{variant}, {step} step, {workers} worker(s): {row['episodes']} episodes in "
              f"{row['wall_s']:.1f} s ({row['episodes_per_s']:.2f} per s; cluster start "
              f"{row['start_s']:.1f} s)", flush=True)
    with open(out_dir / "campaign.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        for r in results:
            w.writerow({k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in r.items()})
    rate = {(r["variant"], r["step"], r["workers"]): r["per_worker_per_s"] for r in results}
    lines = ["# Campaign throughput", "",
             f"Command: `mpc-casadi bench campaign{' --quick' if quick else ''}`: circle "
             "crossing, 5 ORCA pedestrians, 45 s episodes, plain position constraints, with "
             "anchor points (`anchor_plain`) and without (`mpc`); workers 0: one after another "
             "in this process, no Dask; otherwise a `LocalCluster`, whose start (its "
             "processes, one warm-up episode on each worker) is timed apart.", "",
             "| variant | step | workers | cluster start [s] | episodes | wall [s] | "
             "episodes/s | per worker |",
             "|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['variant']} | {r['step']} | {r['workers']} | {r['start_s']:.1f} | "
              f"{r['episodes']} | {r['wall_s']:.1f} | {r['episodes_per_s']:.2f} | "
              f"{r['per_worker_per_s']:.2f} |" for r in results]
    lines += ["", "Same episodes in every run of a variant (checked). Per worker, C step over "
              "Python step: "
              + ", ".join(f"{v} {rate[(v, 'c', w)] / rate[(v, 'python', w)]:.2f}x"
                          f" ({'in this process' if w == 0 else 'Dask, 1 worker'})"
                          for w in (0, 1) for v in VARIANTS)
              + f"; 1 -> 2 workers (C step, anchor points): "
              f"{2 * rate[('anchor_plain', 'c', 2)] / rate[('anchor_plain', 'c', 1)]:.2f}x."]
    (out_dir / "campaign.md").write_text("\n".join(lines) + "\n")
