"""One campaign episode, and what episodes run one after another share (no Dask here).

An episode is a function of (campaign, seed, variant) alone. :class:`EpisodeCache` keeps
what is costly to build, the backends (one per problem structure) and the anchor-point
generators (one per step kind), all built into one cache folder; a Dask worker keeps one
per cache folder (``runner.py``), the report's replays one for all (``report.py``).
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

from pydantic import ValidationError

from ..base.errors import UserError, one_line, short_path
from ..control.backends import fallback_cause
from ..report.metrics import episode_metrics
from ..sim.adapters import anchor_generator, build_controller, structure
from ..sim.loop import RunResult, run
from .spec import _ADAPTER, CampaignSpec

#: The campaign a campaign folder holds, and the cache folder its episodes compiled in.
CAMPAIGN_JSON = "campaign.json"


def success_key(limit: float) -> str:
    """The metric of success within ``limit`` seconds."""
    return f"success_within_{limit:g}s"


class EpisodeCache:
    """What episodes reuse: the backends built, one per problem structure, and the
    anchor-point generators, one per step kind, compiled into ``cache_dir`` (kept on a
    Dask worker, or by the caller that runs episodes one after another in its process).

    ``notes``: the lines saying that a compiled part is not available (no C compiler, an
    unwritable cache folder, ...), said once per part built; the caller shows them."""

    def __init__(self, cache_dir: str | Path | None):
        self.cache_dir = None if cache_dir is None else str(cache_dir)
        self.backends: dict = {}
        self.anchor_generators: dict = {}
        self.notes: list[str] = []

    def note(self, message: str) -> None:
        """A builder's one-liner: kept if it says that something falls back."""
        if fallback_cause(message) is not None:
            self.notes.append(message)

    def take_notes(self) -> list[str]:
        notes, self.notes = self.notes, []
        return notes

    def anchor_generator(self, scenario):
        key = scenario.avoidance.anchor_generator
        if key not in self.anchor_generators:
            self.anchor_generators[key] = anchor_generator(scenario, self.cache_dir,
                                                           notify=self.note)
        return self.anchor_generators[key]

    def backend(self, scenario):
        key = (structure(scenario), scenario.controller.backend)
        if key not in self.backends:
            self.backends[key] = build_controller(
                scenario, cache_dir=self.cache_dir, notify=self.note).backend
        backend = self.backends[key]
        reset = getattr(backend, "reset", None)
        if reset is not None:  # a cold start, as on a fresh load: episodes independent
            reset()
        return backend


def play(spec: CampaignSpec, seed: int, variant: str, cache: EpisodeCache,
         source: str = "campaign") -> RunResult:
    """The closed loop of episode ``seed`` in ``variant``, with what ``cache`` keeps.
    A density that cannot be placed on this seed raises a one-line ``UserError`` naming
    ``source`` (the campaign file), the seed and the key."""
    scenario = spec.episode(seed, variant, source)
    backend = cache.backend(scenario)
    controller = build_controller(scenario, backend=backend, notify=cache.note)
    return run(scenario, controller, anchor_generator=cache.anchor_generator(scenario))


def metrics_of(spec: CampaignSpec, result: RunResult) -> dict:
    """The row an episode stores: its metrics, success within every extra time limit,
    and its error (None)."""
    metrics = episode_metrics(result, spec.settings.time_limit)
    for limit in spec.also_time_limits:
        metrics[success_key(limit)] = episode_metrics(result, limit)["success"]
    metrics["error"] = result.error
    return metrics


def record_campaign(folder: Path, spec: CampaignSpec, cache_dir: str | None) -> None:
    """Write ``folder/campaign.json``: the campaign, and the cache folder its episodes
    compile in (``cache_dir``; none recorded: the default one), which the report's
    replays use too."""
    record = asdict(spec) | ({} if cache_dir is None else {"cache_dir": str(cache_dir)})
    (Path(folder) / CAMPAIGN_JSON).write_text(json.dumps(record, indent=1) + "\n")


def read_campaign(folder: Path) -> tuple[CampaignSpec, str | None]:
    """The campaign recorded in ``folder/campaign.json``, and its cache folder (None: the
    default one); :class:`UserError` naming the file when it is missing or damaged."""
    path = Path(folder) / CAMPAIGN_JSON
    if not path.is_file():
        raise UserError(f"{short_path(folder)}: no {CAMPAIGN_JSON} there; expected a "
                        "campaign folder")
    try:
        doc = json.loads(path.read_bytes())
        cache_dir = doc.pop("cache_dir", None) if isinstance(doc, dict) else None
        return _ADAPTER.validate_json(json.dumps(doc), strict=True), cache_dir
    except OSError as err:
        raise UserError(f"{short_path(path)}: cannot read it ({err.strerror})") from None
    except (ValidationError, ValueError) as err:
        first = err.errors()[0]["msg"] if isinstance(err, ValidationError) else str(err)
        raise UserError(f"{short_path(path)}: damaged ({one_line(first, 80)}); expected the "
                        f"{CAMPAIGN_JSON} a campaign wrote") from None
