"""Writing a run's output folder: summary.json, log.npz and plots.

The summary and the log are written under a temporary name and renamed into place, so
neither is ever half-written; bad input is rejected before the folder is created. Output
goes where the user says, or to a cache folder; never to the working directory.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np

from ..base.errors import UserError
from ..sim.loop import RunResult
from .summary import summarize


def prepare_dir(path: Path, what: str = "--out") -> Path:
    """Create ``path`` (and parents) or raise a one-line :class:`UserError`."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UserError(f"{what} {path}: exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=path, prefix=".probe-", delete=True)
        probe.close()
    except OSError as err:
        raise UserError(f"{what} {path}: cannot write there ({err.strerror})") from None
    return path


def _atomic_write(path: Path, write) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_log(result: RunResult, path: Path) -> None:
    """The per-step log as a compressed .npz of arrays (no pickles)."""
    arrays = {k: np.asarray(v) for k, v in result.log.items()}
    _atomic_write(path, lambda f: np.savez_compressed(f, **arrays))


def write_summary(summary: dict, path: Path) -> None:
    text = json.dumps(summary, indent=2, allow_nan=False).encode()
    _atomic_write(path, lambda f: f.write(text + b"\n"))


def write_run(result: RunResult, out_dir: Path, plots: bool = True) -> dict:
    """Write log, summary and (optionally) plots; returns the summary."""
    out_dir = Path(out_dir)
    write_log(result, out_dir / "log.npz")
    summary = summarize(result)
    write_summary(summary, out_dir / "summary.json")
    if plots and result.steps:
        # matplotlib (a plotting backend) is imported only when plots are wanted
        from .plots import save_all

        save_all(result, out_dir)
    return summary
