"""Campaign results in SQLite: one row per (campaign hash, episode seed, variant).

SQLite in WAL mode with a transaction per row: a crash, a SIGKILL or a full disk loses at
most the episodes in flight, never a written row, and the primary key makes an episode
impossible to count twice. A campaign started again skips the rows it has.
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Iterable
from pathlib import Path

#: Results file of a campaign folder.
RESULTS = "results.sqlite"

SCHEMA = """
CREATE TABLE IF NOT EXISTS episodes (
    campaign TEXT NOT NULL,
    seed INTEGER NOT NULL,
    variant TEXT NOT NULL,
    metrics TEXT NOT NULL,
    PRIMARY KEY (campaign, seed, variant)
)
"""


class Store:
    """The results file of a campaign folder (``results.sqlite``)."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self._db = sqlite3.connect(self.path, timeout=30.0)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")  # WAL: durable at each checkpoint
        self._db.execute(SCHEMA)
        self._db.commit()

    def done(self, campaign: str) -> set[tuple[int, str]]:
        """The (seed, variant) pairs already written for ``campaign``."""
        rows = self._db.execute("SELECT seed, variant FROM episodes WHERE campaign = ?",
                                (campaign,))
        return {(int(s), str(v)) for s, v in rows}

    def add(self, campaign: str, seed: int, variant: str, metrics: dict) -> bool:
        """Write one episode; False (and nothing written) if it is there already."""
        with self._db:  # one transaction per row
            cur = self._db.execute(
                "INSERT OR IGNORE INTO episodes VALUES (?, ?, ?, ?)",
                (campaign, int(seed), variant, json.dumps(metrics, sort_keys=True,
                                                           allow_nan=False)))
        return cur.rowcount == 1

    def rows(self, campaign: str) -> list[dict]:
        """Every episode of ``campaign``: its metrics with ``seed`` and ``variant``."""
        out = []
        for seed, variant, metrics in self._db.execute(
                "SELECT seed, variant, metrics FROM episodes WHERE campaign = ? "
                "ORDER BY variant, seed", (campaign,)):
            out.append({"seed": int(seed), "variant": variant, **json.loads(metrics)})
        return out

    def campaigns(self) -> list[str]:
        return [c for (c,) in self._db.execute("SELECT DISTINCT campaign FROM episodes")]

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def count(rows: Iterable[dict], key: str) -> int:
    return sum(1 for r in rows if r.get(key))
