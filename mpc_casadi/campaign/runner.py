"""A campaign on Dask: every (seed, variant) episode once, resumed where it stopped.

* Episodes run in-process on the workers; each worker loads a compiled solver once per
  problem structure and keeps it, one :class:`~.episode.EpisodeCache` per cache folder
  (a cold start per episode, ``CompiledMpc.reset``), so no episode starts a process or
  imports casadi.
* A ``LocalCluster`` of ``workers`` processes on this machine, or the cluster at
  ``scheduler`` (:mod:`.cluster`: checked, with a worker, before anything is written); a
  progress bar with episodes done, rate and time left.
* Episodes are submitted in bounded batches: at most :data:`IN_FLIGHT_PER_THREAD` per
  worker thread are in flight, and one more is submitted as each result comes back, so
  the client's memory and the time to the first stored row do not grow with the
  campaign (1000000 episodes start as fast as 10).
* Results go to ``results.sqlite`` in the campaign folder (:mod:`.store`) as they come:
  a campaign killed or interrupted part-way and started again runs only the missing
  episodes. Ctrl-C says how many are stored (:class:`~..base.errors.Interrupted`).
* An episode is a function of (campaign file, seed, variant) alone, so its row is the
  same on 1 worker or 10.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict
from itertools import islice
from pathlib import Path

import distributed
from tqdm import tqdm

from ..base.errors import Interrupted, UserError, short_path
from ..control.backends import OncePerCause
from . import cluster
from .cluster import check_address, dask_client, worker_threads
from .episode import EpisodeCache, metrics_of, play, record_campaign, success_key
from .spec import _ADAPTER, CampaignSpec
from .store import RESULTS, Store

__all__ = ["EpisodeCache", "check_address", "dask_client", "run_campaign", "run_episode",
           "success_key"]

#: Episodes in flight per worker thread: enough that no worker waits for the next one,
#: few enough that the client holds almost nothing.
IN_FLIGHT_PER_THREAD = 4
#: Seconds between looks at the workers while no result comes back.
POLL = 1.0


def _cache(cache_dir: str | None) -> EpisodeCache:
    """This worker's cache for ``cache_dir`` (one per folder: a long-lived worker serves
    campaigns with other cache folders too), or a new one off a worker."""
    try:
        worker = distributed.get_worker()
    except ValueError:  # not on a Dask worker: nothing to keep between calls
        return EpisodeCache(cache_dir)
    caches = getattr(worker, "_mpc_campaign_caches", None)
    if caches is None:
        caches = worker._mpc_campaign_caches = {}
    if cache_dir not in caches:
        caches[cache_dir] = EpisodeCache(cache_dir)
    return caches[cache_dir]


def run_episode(spec_json: str, seed: int, variant: str, cache_dir: str | None,
                cache: EpisodeCache | None = None, source: str = "campaign"
                ) -> tuple[int, str, dict]:
    """One episode: (seed, variant, its metrics). Runs on a worker (whose cache it uses),
    or in this process with ``cache`` (else a fresh one: everything built anew)."""
    spec = _ADAPTER.validate_json(spec_json, strict=True)
    cache = cache if cache is not None else _cache(cache_dir)
    return seed, variant, metrics_of(spec, play(spec, seed, variant, cache, source))


def _task(spec_json: str, seed: int, variant: str, cache_dir: str | None, source: str
          ) -> tuple[int, str, dict | None, list[str], tuple[str, str] | None]:
    """An episode on a worker: (seed, variant, metrics, the fallback lines said while
    building, error). Errors come back as values, ("user", line) or ("internal", line),
    not as exceptions, which the worker would log with their traceback."""
    cache = _cache(cache_dir)
    try:
        _, _, metrics = run_episode(spec_json, seed, variant, cache_dir, cache, source)
    except UserError as err:
        return seed, variant, None, cache.take_notes(), ("user", str(err))
    except Exception as err:
        return seed, variant, None, cache.take_notes(), (
            "internal", f"{type(err).__name__}: {err}")
    return seed, variant, metrics, cache.take_notes(), None


def _stored(path: Path, key: str) -> set[tuple[int, str]]:
    """The episodes in the results file (nothing is created when there is none)."""
    if not path.is_file():
        return set()
    with Store(path) as store:
        return store.done(key)


def run_campaign(spec: CampaignSpec, out_dir: Path, workers: int = 2,
                 scheduler: str | None = None, cache_dir: Path | None = None,
                 notify: Callable[[str], None] = print,
                 warn: Callable[[str], None] | None = None, source: str = "campaign",
                 prepare: Callable[[Path], Path] | None = None) -> int:
    """Run every episode of ``spec`` not yet in ``out_dir/results.sqlite``; returns the
    number run now. The cluster is connected to before anything is written; then
    ``prepare(out_dir)`` (if given) makes the folder. ``warn`` gets what falls back on the
    workers (no C compiler, ...), each cause once; ``source`` names the campaign file in
    messages."""
    out_dir = Path(out_dir)
    key = spec.digest()
    seeds = spec.episode_seeds()  # replay: without the skipped
    done = {(s, v) for s, v in _stored(out_dir / RESULTS, key)
            if v in spec.variants and s in seeds}
    total = len(spec.variants) * len(seeds)
    count = total - len(done)
    notify(f"campaign {spec.name}: {len(done)} of {total} episodes done, {count} to run")
    if not count:
        return 0
    warn = warn if warn is not None else OncePerCause()
    cache = None if cache_dir is None else str(Path(cache_dir).absolute())
    todo = ((s, v) for v in spec.variants for s in seeds if (s, v) not in done)
    with dask_client(workers, scheduler) as client:
        if prepare is not None:
            out_dir = prepare(out_dir)
        with Store(out_dir / RESULTS) as store:
            record_campaign(out_dir, spec, cache)
            start = time.perf_counter()
            try:
                _run(client, json.dumps(asdict(spec)), todo, count, cache, source,
                     lambda *row: store.add(key, *row), warn)
            except (KeyboardInterrupt, UserError) as err:
                now = sum(1 for s, v in store.done(key) if v in spec.variants and s in seeds
                          ) - len(done)
                kept = (f"{now} episodes stored by this run ({len(done) + now} of {total}) "
                        f"are kept in {short_path(store.path, 60)}")
                if isinstance(err, UserError):
                    raise UserError(f"{err}; {kept}") from None
                raise Interrupted(f"campaign {spec.name}: interrupted by Ctrl-C; {kept}; "
                                  "the same command again resumes it") from None
    rate = count / max(time.perf_counter() - start, 1e-9)
    notify(f"ran {count} episodes ({rate:.2f} per second)")
    return count


def _run(client: distributed.Client, spec_json: str, todo: Iterator[tuple[int, str]],
         count: int, cache: str | None, source: str,
         store: Callable[[int, str, dict], object], warn: Callable[[str], None]) -> None:
    """Submit ``todo`` in bounded batches, ``store`` each result as it comes."""
    def submit(seed: int, variant: str) -> distributed.Future:
        return client.submit(_task, spec_json, seed, variant, cache, source, pure=False)

    bound = IN_FLIGHT_PER_THREAD * max(worker_threads(client) or 1, 1)
    pending = {submit(s, v) for s, v in islice(todo, bound)}
    alone_since = None  # when the scheduler was last seen without workers
    with tqdm(total=count, unit="episode", file=sys.stderr, disable=None) as bar:
        while pending:
            try:
                finished, pending = distributed.wait(pending, timeout=POLL,
                                                     return_when="FIRST_COMPLETED")
            except TimeoutError:  # nothing back for a while: are there workers at all?
                if worker_threads(client, POLL):
                    alone_since = None
                elif alone_since is None:
                    alone_since = time.monotonic()
                elif time.monotonic() - alone_since > cluster.WORKER_TIMEOUT:
                    raise UserError(f"the Dask cluster at {client.scheduler.address} has "
                                    f"had no worker, or not answered, for "
                                    f"{cluster.WORKER_TIMEOUT:g} s") from None
                continue
            for future in finished:
                try:
                    seed, variant, metrics, notes, error = future.result(timeout=POLL)
                except TimeoutError:  # its worker left with the result: it runs again when
                    pending.add(future)  # a worker comes, or the check above gives up
                    continue
                for line in notes:
                    warn(line)
                if error is not None:
                    kind, line = error
                    client.cancel(list(pending))
                    raise (UserError if kind == "user" else RuntimeError)(line)
                store(seed, variant, metrics)
                bar.update()
            pending |= {submit(s, v) for s, v in islice(todo, len(finished))}
