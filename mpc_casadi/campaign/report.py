"""The report of a campaign folder: ``REPORT.md``, metric plots and the worst episodes.

Rates come with Wilson 95 % intervals (mpc_casadi/report/rates.py), differences between
variants are paired on the same seeds, and the ten worst episodes (contacts first, then
the smallest distance to anyone) are replayed: their scenario file, trajectory plot and
animation, so a failure is one ``mpc-casadi run`` away.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import yaml  # noqa: E402

from ..control.backends import OncePerCause  # noqa: E402
from ..report.avoidance_plots import animate_run  # noqa: E402
from ..report.metrics import ContactMotion  # noqa: E402
from ..report.output import record, write_text  # noqa: E402
from ..report.plots import plot_trajectory  # noqa: E402
from ..report.rates import paired_difference, wilson_interval  # noqa: E402
from .episode import EpisodeCache, play, read_campaign  # noqa: E402
from .folder import (  # noqa: E402
    CONTACT_CLASSES,
    REPORT_FILES,
    check_store,
    rate_keys,
)
from .spec import CampaignSpec  # noqa: E402
from .store import RESULTS, Store  # noqa: E402

#: Episodes replayed in the report.
WORST = 10
#: Near people, each as its median over the episodes (docs/metrics.md, "Distances and
#: proxemic zones"), with its column name.
PROXEMICS = {"intimate_share": "intimate-zone share", "personal_share": "personal-zone share",
             "time_intimate": "time within 0.45 m [s]"}
#: The ride-comfort metrics of the report, each as median and worst over the episodes
#: (docs/metrics.md, "Smoothness and motion").
COMFORT = ("max_jerk_p", "rms_jerk_p", "max_jerk_axle", "rms_jerk_axle")


def _fmt(x, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}g}" if isinstance(x, float) else str(x)


def rate_rows(rows: list[dict], spec: CampaignSpec) -> list[dict]:
    """Per variant: each rate with its Wilson interval, and the distributions' medians."""
    out = []
    for variant in spec.variants:
        sel = [r for r in rows if r["variant"] == variant]
        if not sel:
            continue
        row = {"variant": variant, "episodes": len(sel)}
        for name in (*rate_keys(spec), *CONTACT_CLASSES):
            k = sum(1 for r in sel if r[name])
            low, high = wilson_interval(k, len(sel))
            row[name] = (k / len(sel), low, high)
        row["contacts_at_fault"] = sum(r["contacts_at_fault"] for r in sel)
        row["contacts_at_fault_recovering"] = sum(r.get("contacts_at_fault_recovering", 0)
                                                  for r in sel)
        row["recoveries_per_episode"] = float(np.mean([r.get("recoveries", 0) for r in sel]))
        towards = [r for r in sel if r["collision"]]
        row["collision_moving_towards"] = sum(
            1 for r in towards if r["collision_robot_moving_towards"])
        times = [r["time_to_goal"] for r in sel if r["time_to_goal"] is not None]
        row["time_to_goal_median"] = float(np.median(times)) if times else None
        reached = [r["goal_time"] for r in sel if r.get("goal_time") is not None]
        row["goal_time_median"] = float(np.median(reached)) if reached else None
        dist = [r["min_distance"] for r in sel if r["min_distance"] is not None]
        row["min_distance_median"] = float(np.median(dist)) if dist else None
        for key in PROXEMICS:
            values = [r[key] for r in sel if r.get(key) is not None]
            row[f"{key}_median"] = float(np.median(values)) if values else None
        row["errors"] = sum(1 for r in sel if r.get("error"))
        for name in COMFORT:  # episodes stored before a metric existed have none
            values = [r[name] for r in sel if r.get(name) is not None]
            row[f"{name}_median"] = float(np.median(values)) if values else None
            row[f"{name}_worst"] = float(np.max(values)) if values else None
        out.append(row)
    return out


def paired_rows(rows: list[dict], spec: CampaignSpec) -> list[dict]:
    """Success and collision differences between every two variants, on shared seeds."""
    by = {(r["variant"], r["seed"]): r for r in rows}
    names = list(spec.variants)
    out = []
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            seeds = [s for s in spec.seeds() if (a, s) in by and (b, s) in by]
            if not seeds:
                continue
            for metric in ("success", "collision", "collision_at_fault"):
                d, low, high = paired_difference([bool(by[(a, s)].get(metric)) for s in seeds],
                                                 [bool(by[(b, s)].get(metric)) for s in seeds])
                out.append({"a": a, "b": b, "metric": metric, "pairs": len(seeds),
                            "difference": d, "low": low, "high": high})
    return out


def worst(rows: list[dict], count: int = WORST) -> list[dict]:
    """Contacts at fault first, then other contacts, then by the smallest distance to
    anyone (deepest contact first)."""
    def key(r):
        dist = r["min_distance"] if r["min_distance"] is not None else np.inf
        return (not r.get("collision_at_fault"), not r["collision"], dist)
    return sorted(rows, key=key)[:count]


def _scene(spec: CampaignSpec) -> str:
    """What the episodes are, for the report's first line."""
    if spec.replay is not None:
        files = ", ".join(f"`{Path(r.file).name}`" for r in spec.replay.recordings)
        skipped = sum(spec.skipped(s) for s in spec.seeds())
        return (f"replayed recordings {files}, episode kinds {', '.join(spec.replay.kinds)}, "
                f"t0 every {spec.replay.t0_step:g} s ({skipped} of {spec.episodes} skipped: "
                f"someone within {spec.replay.clear_start:g} m of the start at t0)")
    return f"{spec.settings.humans} pedestrians"


def _cell(rate: tuple[float, float, float]) -> str:
    return f"{rate[0]:.3f} [{rate[1]:.3f}, {rate[2]:.3f}]"


def _markdown(spec: CampaignSpec, rates: list[dict], pairs: list[dict],
              replays: list[dict], source: str) -> str:
    extra = tuple(f"success_within_{limit:g}s" for limit in spec.also_time_limits)
    lines = [f"# Campaign {spec.name}", "",
             f"Family `{spec.family}`, {spec.episodes} episodes per variant from seed "
             f"{spec.seed}, {_scene(spec)}, time limit {spec.settings.time_limit:g} s. "
             f"Command: `mpc-casadi campaign {source}`.",
             "", "## Rates (Wilson 95 % intervals)", "",
             "Contacts at fault: the robot was moving towards a person it had tracked for "
             "1 s or more (docs/metrics.md, \"Contacts\"); raw contacts count every "
             "overlap, people walking into a robot that stands or backs away included.", "",
             "| variant | episodes | success | success, contacts judged by fault "
             "| contacts at fault | raw contacts | goal missed "
             "| timeout | of them stuck | " + "".join(f"{n.replace('_', ' ')} | " for n in extra)
             + "recoveries per episode | median time to goal [s] | median goal time, "
             "contacts or not [s] | median min distance [m] | errors |",
             "|---" * (14 + len(extra)) + "|"]
    for r in rates:
        cells = [_cell(r[n]) for n in ("success", "fault_free_success", "collision_at_fault",
                                       "collision", "goal_missed", "timeout", "timeout_stuck",
                                       *extra)]
        lines.append(f"| {r['variant']} | {r['episodes']} | " + " | ".join(cells) +
                     f" | {r['recoveries_per_episode']:.2f} | "
                     f"{_fmt(r['time_to_goal_median'])} | {_fmt(r['goal_time_median'])} | "
                     f"{_fmt(r['min_distance_median'])} | {r['errors']} |")
    lines += ["", "## Ride comfort", "",
              "Jerk [m/s^3] of P (Euclidean norm) and of the axle's speed, per episode its "
              "peak and its RMS; median over the episodes (worst in brackets).", "",
              "| variant | " + " | ".join(n.replace("_", " ") for n in COMFORT) + " |",
              "|---" * (1 + len(COMFORT)) + "|"]
    lines += [f"| {r['variant']} | " + " | ".join(
        f"{_fmt(r[f'{n}_median'])} ({_fmt(r[f'{n}_worst'])})" for n in COMFORT) + " |"
        for r in rates]
    lines += ["", "## Contacts by what the robot was doing at the first step", "",
              "Share of episodes with at least one such contact (Wilson 95 % intervals).", "",
              "| variant | " + " | ".join(m.value for m in ContactMotion)
              + " | contacts at fault | of them while recovering |",
              "|---" * (3 + len(ContactMotion)) + "|"]
    lines += [f"| {r['variant']} | " + " | ".join(_cell(r[c]) for c in CONTACT_CLASSES)
              + f" | {r['contacts_at_fault']} | {r['contacts_at_fault_recovering']} |"
              for r in rates]
    lines += ["", "## Near people (medians over the episodes)", "",
              "| variant | " + " | ".join(PROXEMICS.values()) + " |",
              "|---" * (1 + len(PROXEMICS)) + "|"]
    lines += [f"| {r['variant']} | " + " | ".join(_fmt(r[f"{k}_median"]) for k in PROXEMICS)
              + " |" for r in rates]
    if pairs:
        lines += ["", "## Paired differences (same seeds; Newcombe's 95 % interval)", "",
                  "| a | b | metric | pairs | a - b | interval |", "|---|---|---|---|---|---|"]
        lines += [f"| {p['a']} | {p['b']} | {p['metric']} | {p['pairs']} | "
                  f"{p['difference']:+.3f} | [{p['low']:+.3f}, {p['high']:+.3f}] |"
                  for p in pairs]
    lines += ["", "## Worst episodes", "",
              "| variant | seed | at fault | contact | min distance [m] | replay |",
              "|---|---|---|---|---|---|"]
    lines += [f"| {r['variant']} | {r['seed']} | {bool(r.get('collision_at_fault'))} | "
              f"{r['collision']} | {_fmt(r['min_distance'])} | `mpc-casadi run {r['file']}` |"
              for r in replays]
    return "\n".join(lines) + "\n"


def _plots(rows: list[dict], spec: CampaignSpec, out_dir: Path) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for variant in spec.variants:
        sel = [r for r in rows if r["variant"] == variant]
        dist = [r["min_distance"] for r in sel if r["min_distance"] is not None]
        times = [r["time_to_goal"] for r in sel if r["time_to_goal"] is not None]
        if dist:
            axes[0].hist(dist, bins=30, histtype="step", label=variant)
        if times:
            axes[1].hist(times, bins=30, histtype="step", label=variant)
    axes[0].axvline(0.0, color="k", lw=0.8)
    axes[0].set_xlabel("min distance to anyone [m]")
    axes[1].set_xlabel("time to goal [s] (successes)")
    for ax in axes:
        ax.set_ylabel("episodes")
        if ax.get_legend_handles_labels()[0]:  # none drawn: no success, or no distance
            ax.legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(out_dir / "metrics.png", dpi=100)
    plt.close(fig)


def write_report(out_dir: Path, source: str = "CAMPAIGN.yaml", replay: int = WORST,
                 cache_dir: Path | str | None = None,
                 warn: Callable[[str], None] | None = None) -> Path:
    """Write ``REPORT.md``, ``rates.json``, ``metrics.png`` and ``worst/`` from the
    campaign folder's results (every row one its campaign could have written: a store
    holding another is refused); returns the report's path. The replays compile into
    ``cache_dir``, else into the cache folder the campaign recorded (``campaign.json``);
    ``warn`` gets what falls back (no C compiler, ...), each cause once."""
    out_dir = Path(out_dir)
    spec, recorded = read_campaign(out_dir)
    cache = EpisodeCache(cache_dir if cache_dir is not None else recorded)
    warn = warn if warn is not None else OncePerCause()
    with Store(out_dir / RESULTS) as store:
        check_store(store, spec)
        rows = store.rows(spec.digest())
    chosen = worst(rows, replay)
    stems = [f"{r['variant']}-{r['seed']}" for r in chosen]
    written = [*REPORT_FILES, "worst", *(f"worst/{stem}.{ext}" for stem in stems
                                         for ext in ("yaml", "png", "gif"))]
    record(out_dir, "campaign", written)  # before: a report killed half-way is still ours
    rates, pairs = rate_rows(rows, spec), paired_rows(rows, spec)
    replays = []
    folder = out_dir / "worst"
    folder.mkdir(exist_ok=True)
    for r, stem in zip(chosen, stems, strict=True):
        path = folder / f"{stem}.yaml"
        write_text(path, yaml.safe_dump(spec.scenario_doc(r["seed"], r["variant"]),
                                        sort_keys=False))
        result = play(spec, r["seed"], r["variant"], cache)
        for line in cache.take_notes():
            warn(line)
        ax = plot_trajectory(result)
        ax.figure.savefig(folder / f"{stem}.png", dpi=90)
        plt.close(ax.figure)
        animate_run(result, folder / f"{stem}.gif")
        replays.append({**r, "file": str(path)})
    _plots(rows, spec, out_dir)
    write_text(out_dir / "rates.json", json.dumps({"rates": rates, "paired": pairs},
                                                  indent=1) + "\n")
    report = out_dir / "REPORT.md"
    write_text(report, _markdown(spec, rates, pairs, replays, source))
    record(out_dir, "campaign", written, hashed=True)
    return report
