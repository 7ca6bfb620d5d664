"""What an experiment concludes (:class:`Claim`, :class:`Row`) and ``REPRODUCTION.md``.

A row is one experiment of Chapter 5: each claim the thesis makes about it (quoted, with
figure and page), what we measured on the same setup, and whether it holds; the row's
verdict is ``reproduced`` when every claim holds, else ``differs`` with the reasons.
"""

from __future__ import annotations

import os
import platform
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from .figures import FigurePlan

REPRODUCED, DIFFERS = "reproduced", "differs"


@dataclass(frozen=True)
class Claim:
    """One statement of the thesis and our measurement of it."""

    thesis: str
    """What the thesis says, quoted where it can be, with (Fig. 5.N, p. P)."""
    ours: str
    """What we measured, with numbers."""
    holds: bool
    why: str = ""
    """Why it does not hold here (when it does not)."""


@dataclass(frozen=True)
class Row:
    """One experiment."""

    key: str
    """What ``mpc-casadi reproduce --only`` names it by (``5.5``, ``5.6-held``, ...)."""
    title: str
    figures: str
    """The thesis's figures and pages: ``Fig. 5.19-5.25, pp. 75-78``."""
    setup: str
    """What we ran, and what of it is reconstructed."""
    claims: tuple[Claim, ...]
    runs: tuple[str, ...]
    """Labels of the runs (``runs/<label>/summary.json``)."""

    @property
    def verdict(self) -> str:
        failed = [c.why for c in self.claims if not c.holds]
        return REPRODUCED if not failed else f"{DIFFERS}: " + " ".join(failed)


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _claims(row: Row, field: str) -> str:
    parts = []
    for i, c in enumerate(row.claims, 1):
        mark = "" if field == "thesis" else (" (holds)" if c.holds else " (does not hold)")
        parts.append(f"({i}) {getattr(c, field)}{mark}")
    return "<br>".join(_cell(p) for p in parts)


def markdown(rows: Sequence[Row], figures: Sequence[FigurePlan], missing: Sequence[str],
             notes: Sequence[str], command: str, seconds: float) -> str:
    """The text of ``REPRODUCTION.md``."""
    lines = [
        "# Thesis Chapter 5, reproduced", "",
        f"Command: `{command}` ({seconds:.0f} s); casadi {ca.__version__}, Python "
        f"{platform.python_version()}, {platform.machine()}, {os.cpu_count()} cores. "
        "Everything but loop times is deterministic; loop times are this machine's, at "
        "this moment (the thesis's: an Intel Core i7 4650U, CPLEX, ROS, p. 61).", "",
        "Each row quotes the thesis (figure and page), gives what we measured on the same "
        "setup, and a verdict: *reproduced* when every claim holds, else *differs* with "
        "the reason. The runs' summaries are in `runs/<run>/summary.json`, their logs in "
        "`runs/<run>/log.npz`.", "",
        "| experiment | thesis figures | setup | the thesis | ours | verdict |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(f"| **{r.key}** {_cell(r.title)} | {_cell(r.figures)} | "
                     f"{_cell(r.setup)} | {_claims(r, 'thesis')} | {_claims(r, 'ours')} | "
                     f"{_cell(r.verdict)} |")
    lines += ["", "## Figures", "", "| thesis figure | file | run | note |", "|---|---|---|---|"]
    for f in figures:
        lines.append(f"| Fig. 5.{f.number}: {_cell(f.caption)} | [{f.file}]({f.file}) | "
                     f"{_cell(f.run)} | {_cell(f.counterpart)} |")
    lines += ["", "## Figures without a counterpart", ""]
    lines += [f"- {m}" for m in missing] or ["- none"]
    if notes:
        lines += ["", "## Notes from the run", ""]
        lines += [f"- {_cell(n)}" for n in dict.fromkeys(notes)]
    return "\n".join(lines) + "\n"


def write(path: Path, text: str) -> Path:
    Path(path).write_text(text)
    return Path(path)
