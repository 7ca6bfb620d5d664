"""A campaign folder: what a campaign writes there, and the one campaign it belongs to.

A campaign folder holds ``campaign.json`` (the campaign it was run with, as data),
``results.sqlite`` (its rows, :mod:`.store`), the report (``REPORT.md``, ``rates.json``,
``metrics.png``, ``worst/``) and the record of these (``report/output.py``'s manifest);
a folder holding anything else is refused (:func:`check_folder`). It is resumed only by
its own campaign, the same file (perhaps with more episodes: the same hash), and a row of
its store that the campaign could not have written is refused, never counted
(:func:`check_store`).
"""

from __future__ import annotations

from pathlib import Path

from ..base.errors import UserError, excerpt, short_path
from ..report.metrics import ContactMotion
from ..report.output import Legacy, check_target, record
from .episode import CAMPAIGN_JSON, read_campaign
from .spec import CampaignSpec
from .store import RESULTS, Store

#: The campaign a folder was run with (and the cache folder it compiled in).
CAMPAIGN_FILE = CAMPAIGN_JSON
#: Rates reported, each a boolean metric (with success within ``also_time_limits``;
#: ``collision``: raw contacts, any kind; ``collision_at_fault``,
#: ``fault_free_success``: docs/metrics.md).
RATES = ("success", "fault_free_success", "collision", "collision_at_fault", "goal_missed",
         "timeout", "stuck", "timeout_stuck")
#: Contact classes, each reported as the rate of episodes with at least one such contact.
CONTACT_CLASSES = tuple(f"contacts_{m}" for m in ContactMotion)
#: Contact counts of every row (docs/metrics.md, "Contacts").
CONTACT_COUNTS = ("contacts", "contacts_at_fault", "contacts_at_fault_recovering",
                  *CONTACT_CLASSES)
#: What the report writes beside the replays of ``worst/``.
REPORT_FILES = ("REPORT.md", "rates.json", "metrics.png")
#: A campaign folder written before the manifest: what a campaign writes, with its store.
LEGACY = Legacy((CAMPAIGN_FILE, RESULTS, *(RESULTS + s for s in ("-wal", "-shm", "-journal")),
                 *REPORT_FILES, "worst", "worst/*.yaml", "worst/*.png", "worst/*.gif"),
                RESULTS)


def rate_keys(spec: CampaignSpec) -> tuple[str, ...]:
    """The boolean metrics reported as rates."""
    return RATES + tuple(f"success_within_{limit:g}s" for limit in spec.also_time_limits)


def metric_types(spec: CampaignSpec) -> dict[str, tuple[type, ...]]:
    """The metrics the report reads from every row, and the JSON types each may have."""
    number = (int, float, type(None))
    return {**dict.fromkeys(rate_keys(spec), (bool,)),
            **dict.fromkeys(CONTACT_COUNTS, (int,)), "recoveries": (int,),
            "collision_robot_moving_towards": (bool, type(None)),
            "time_to_goal": number, "goal_time": number, "min_distance": number,
            "error": (str, type(None))}


def check_folder(path: Path, what: str = "--out", expected: str | None = None) -> Path:
    """``path`` as an absolute folder a campaign may write: missing, empty, or holding
    only what a campaign wrote (``report/output.py``, :func:`check_target`)."""
    return check_target(path, what, kind="campaign", legacy=LEGACY, expected=expected)


def folder_spec(folder: Path) -> CampaignSpec:
    """The campaign ``folder`` was run with (its ``campaign.json``)."""
    return read_campaign(folder)[0]


def check_store(store: Store, spec: CampaignSpec) -> None:
    """Refuse a store holding a row ``spec`` could not have written (:meth:`Store.check`)."""
    store.check(spec.digest(), spec.seeds(), spec.variants, metric_types(spec))


def claim(out: Path, spec: CampaignSpec) -> None:
    """Before any episode of ``spec`` runs in ``out`` (a folder :func:`check_folder`
    accepted): it belongs to the campaign of ``spec``, holds no row ``spec`` could not
    have written and can take more rows; then it is recorded as a campaign's."""
    if (out / CAMPAIGN_FILE).exists():
        held = folder_spec(out)
        if held.digest() != spec.digest():
            raise UserError(
                f"{short_path(out / CAMPAIGN_FILE)}: holds campaign {excerpt(held.name)} of "
                f"another campaign file (hash {held.digest()}, this one's {spec.digest()}); "
                "a folder belongs to one campaign: expected its own file or a new --out")
    if (out / RESULTS).exists():
        with Store(out / RESULTS) as store:
            check_store(store, spec)
            store.check_writable()
    record(out, "campaign", [CAMPAIGN_FILE, RESULTS])
