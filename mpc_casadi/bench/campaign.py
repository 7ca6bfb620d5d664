"""``mpc-casadi bench campaign``: campaign throughput with the default settings against
the earlier defaults, in the same run, on 1 and 2 Dask workers and in this process.

The same campaign (circle crossing, 5 ORCA pedestrians, 45 s episodes) runs with the
defaults (``defaults: now``: the C step and the compiled anchor-point generator, nothing
set) and with the defaults before them (``defaults: before``: ``controller.step: python``,
``avoidance.anchor_generator: python``), with anchor points (``anchor_plain``) and without
(``mpc``, the reference straight to the goal), each on a ``LocalCluster`` of 1 worker into
a fresh folder; the defaults with anchor points run on 2 workers too. The same episodes
also run one after another in this process (``workers = 0``): the rate without the
scheduler, and each episode's own time (median and p99). Rates are episodes per second
from the first episode submitted to the last stored; the cluster's start (its processes,
and one episode outside the campaign on each worker, which loads the compiled libraries)
comes before and is reported on its own (``start_s``): a one-off that a campaign of hours
does not feel. The in-process runs warm up alike. Runs of the same variant write the same
rows (checked, every number within :data:`ROW_TOL`: the C step commands what the Python
step does, the compiled generator decides what the Python one does, but for the last
digits of a sum in a few episodes), so the rates compare equal work. Output:
``campaign.csv`` and ``campaign.md``.
"""

from __future__ import annotations

import csv
import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from ..campaign.runner import EpisodeCache, dask_client, run_campaign, run_episode
from ..campaign.spec import _ADAPTER
from ..campaign.store import RESULTS, Store

COLUMNS = ("variant", "defaults", "workers", "start_s", "episodes", "successes", "wall_s",
           "episodes_per_s", "per_worker_per_s", "episode_median_s", "episode_p99_s")
VARIANTS = {"anchor_plain": {"avoidance": {"anchor_points": True,
                                           "position_constraints": "plain"}},
            "mpc": {"avoidance": {"anchor_points": False, "position_constraints": "plain"}}}
#: Relative (and absolute) difference allowed between two runs' numbers of an episode:
#: the two steps' figures differ in their last digits in some episodes (1e-13 seen).
ROW_TOL = 1e-9
#: What each set of defaults sets in the scenario: ``now`` nothing, ``before`` the
#: settings that were the defaults until the C step became one.
DEFAULTS = {"now": {},
            "before": {"controller": {"step": "python"},
                       "avoidance": {"anchor_generator": "python"}}}
#: (variant, defaults, workers), in the order run; 0 workers: the episodes one after
#: another in this process, no Dask (the step's share without the scheduler's).
RUNS = (("anchor_plain", "before", 0), ("anchor_plain", "now", 0), ("mpc", "before", 0),
        ("mpc", "now", 0), ("anchor_plain", "before", 1), ("anchor_plain", "now", 1),
        ("anchor_plain", "now", 2), ("mpc", "before", 1), ("mpc", "now", 1))


def campaign(episodes: int, variant: str = "anchor_plain", defaults: str = "now") -> dict:
    return {"name": "bench", "family": "circle_crossing", "episodes": episodes, "seed": 1000,
            "settings": {"humans": 5, "speed": [1.0, 1.0], "size": 4.0, "time_limit": 45.0,
                         "model": "orca"},
            "scenario": DEFAULTS[defaults],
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
        each = []  # a Dask worker's episodes are not timed one by one
    else:
        cache = EpisodeCache(None)  # what a worker keeps between episodes
        run_episode(spec_json, warm_seed, variant, None, cache)
        got, each = [], []
        start = time.perf_counter()
        for v in spec.variants:
            for seed in spec.seeds():
                begun = time.perf_counter()
                got.append(run_episode(spec_json, seed, v, None, cache))
                each.append(time.perf_counter() - begun)
        wall = time.perf_counter() - start
        # as the store gives them back (through JSON)
        rows = [{"seed": seed, "variant": v, **json.loads(json.dumps(m))} for seed, v, m in got]
    n = len(rows)
    return {"workers": workers, "start_s": started, "episodes": n,
            "successes": sum(bool(r["success"]) for r in rows), "wall_s": wall,
            "episodes_per_s": n / wall, "per_worker_per_s": n / wall / max(workers, 1),
            "episode_median_s": float(np.median(each)) if each else None,
            "episode_p99_s": float(np.percentile(each, 99)) if each else None}, rows


def same_rows(a: list[dict], b: list[dict]) -> bool:
    """Whether two runs stored the same episodes: equal but for floats within ROW_TOL."""
    def same(x, y) -> bool:
        if isinstance(x, float) and isinstance(y, float):
            return x == y or math.isclose(x, y, rel_tol=ROW_TOL, abs_tol=ROW_TOL)
        if isinstance(x, dict) and isinstance(y, dict):
            return x.keys() == y.keys() and all(same(x[k], y[k]) for k in x)
        if isinstance(x, list) and isinstance(y, list):
            return len(x) == len(y) and all(map(same, x, y))
        return x == y
    return same(a, b)


def _ms(seconds: float | None) -> str:
    return "-" if seconds is None else f"{1e3 * seconds:.1f}"


def main(out_dir: Path, quick: bool = False) -> None:
    out_dir = Path(out_dir)
    episodes = 8 if quick else 200
    results, outcomes = [], {}
    for variant, defaults, workers in RUNS:
        with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
            row, got = measure(campaign(episodes, variant, defaults), workers, Path(tmp))
        results.append({"variant": variant, "defaults": defaults, **row})
        if not same_rows(got, outcomes.setdefault(variant, got)):
            raise RuntimeError(f"{variant}: the {defaults} defaults on {workers} worker(s) "
                               "gave other episodes than the first run")
        print(f"{variant}, defaults {defaults}, {workers} worker(s): {row['episodes']} "
              f"episodes in {row['wall_s']:.1f} s ({row['episodes_per_s']:.2f} per s; "
              f"cluster start {row['start_s']:.1f} s)", flush=True)
    with open(out_dir / "campaign.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        for r in results:
            w.writerow({k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in r.items()})
    rate = {(r["variant"], r["defaults"], r["workers"]): r["per_worker_per_s"] for r in results}
    lines = ["# Campaign throughput", "",
             f"Command: `mpc-casadi bench campaign{' --quick' if quick else ''}`: circle "
             "crossing, 5 ORCA pedestrians, 45 s episodes, plain position constraints, with "
             "anchor points (`anchor_plain`) and without (`mpc`); defaults `now`: nothing set "
             "(the C step, the compiled anchor-point generator), `before`: `controller.step: "
             "python`, `avoidance.anchor_generator: python`; workers 0: one after another "
             "in this process, no Dask, each episode timed; otherwise a `LocalCluster`, whose "
             "start (its processes, one warm-up episode on each worker) is timed apart.", "",
             "| variant | defaults | workers | cluster start [s] | episodes | successes | "
             "wall [s] | episodes/s | per worker | episode median [ms] | episode p99 [ms] |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['variant']} | {r['defaults']} | {r['workers']} | {r['start_s']:.1f} | "
              f"{r['episodes']} | {r['successes']} | {r['wall_s']:.1f} | "
              f"{r['episodes_per_s']:.2f} | "
              f"{r['per_worker_per_s']:.2f} | {_ms(r['episode_median_s'])} | "
              f"{_ms(r['episode_p99_s'])} |" for r in results]
    lines += ["", "Same episodes in every run of a variant (checked). Per worker, the "
              "defaults now over the defaults before: "
              + ", ".join(f"{v} {rate[(v, 'now', w)] / rate[(v, 'before', w)]:.2f}x"
                          f" ({'in this process' if w == 0 else 'Dask, 1 worker'})"
                          for w in (0, 1) for v in VARIANTS)
              + f"; 1 -> 2 workers (defaults now, anchor points): "
              f"{2 * rate[('anchor_plain', 'now', 2)] / rate[('anchor_plain', 'now', 1)]:.2f}x."]
    (out_dir / "campaign.md").write_text("\n".join(lines) + "\n")
