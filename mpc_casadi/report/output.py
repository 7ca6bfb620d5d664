"""Writing a run's output folder (summary.json, log.npz, plots) as one unit.

A run is written into a hidden sibling folder and renamed into place only when complete
(:func:`staged`), so a reader sees the old run or the new one, never a mix, and a killed
run leaves no half-written file under a real name. A folder the user names is replaced
only when it holds nothing but what a run (or ``mpc-casadi codegen``) writes
(:func:`check_target`): never the user's other files. Bad input is rejected before any
folder is created; output goes where the user says, or to a cache folder, never to the
working directory.
"""

from __future__ import annotations

import json
import math
import os
import secrets
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..base.errors import UserError, excerpt, one_line, short_path
from ..sim.loop import RunResult
from .summary import summarize

#: What a run writes; a folder holding only these (or nothing) is an older run.
RUN_FILES = ("summary.json", "log.npz", "animation.gif", "*.png")
#: What ``mpc-casadi codegen`` writes: a folder holding its record is an older one.
CODEGEN_RECORD = "mpc_step.json"
#: Likewise for ``mpc-casadi reproduce``.
REPRODUCE_RECORD = "REPRODUCTION.md"


def prepare_dir(path: Path, what: str = "--out") -> Path:
    """Create ``path`` (and parents) or raise a one-line :class:`UserError`."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UserError(f"{what} {short_path(path)}: exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=path, prefix=".probe-", delete=True)
        probe.close()
    except OSError as err:
        raise UserError(f"{what} {short_path(path)}: cannot write there ({err.strerror})"
                        ) from None
    return path


def _replaceable(folder: Path, kind: str) -> str | None:
    """Why ``folder`` may not be replaced by a new output of ``kind``, or None."""
    names = [p.name for p in folder.iterdir()]
    record = {"codegen": CODEGEN_RECORD, "reproduce": REPRODUCE_RECORD}.get(kind)
    if record is not None:
        ok = not names or record in names
        return None if ok else f"holds files but no {record}"
    other = [n for n in names if not any(Path(n).match(pattern) for pattern in RUN_FILES)
             and not n.startswith((".summary.json.", ".log.npz."))]
    return f"holds {excerpt(other[0])}, which a run does not write" if other else None


def check_target(path: Path, what: str = "--out", kind: str = "run") -> Path:
    """``path`` as an absolute folder that a new output may take, without writing anything:
    missing (its first existing parent writable), or an older output of ``kind`` (``run``
    ``codegen`` or ``reproduce``). Raises :class:`UserError` with one line."""
    path = Path(os.path.realpath(path))  # a link: the folder it names is the output
    where = f"{what} {short_path(path)}"
    try:
        if path.exists():
            if not path.is_dir():
                raise UserError(f"{where}: exists and is not a folder")
            why = _replaceable(path, kind)
            if why:
                raise UserError(f"{where}: {why}; expected a new folder or an older "
                                f"{kind} output (it would be replaced)")
        parent = path.parent
        while not parent.exists():
            parent = parent.parent
        if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
            raise UserError(f"{where}: cannot write in {short_path(parent)}")
    except OSError as err:
        raise UserError(f"{where}: cannot use it ({err.strerror})") from None
    return path


def _sibling(path: Path, tag: str) -> Path:
    return path.parent / f".{path.name}.{tag}-{secrets.token_hex(4)}"


def publish(staging: Path, final: Path) -> None:
    """Rename the complete folder ``staging`` to ``final``. An older ``final`` is renamed
    aside first, then removed: ``final`` is the old folder or the new one, never a mix."""
    try:
        os.rename(staging, final)  # atomic when final is missing or an empty folder
        return
    except OSError:
        if not final.is_dir():
            raise
    aside = _sibling(final, "old")
    os.rename(final, aside)
    try:
        os.rename(staging, final)
    except BaseException:
        os.rename(aside, final)
        raise
    shutil.rmtree(aside, ignore_errors=True)


@contextmanager
def staged(final: Path) -> Iterator[Path]:
    """A new hidden folder beside ``final`` to write into; renamed to ``final`` when the
    block ends normally (:func:`publish`), removed when it raises (Ctrl-C included)."""
    final = Path(os.path.abspath(final))
    final.parent.mkdir(parents=True, exist_ok=True)
    staging = _sibling(final, "new")
    staging.mkdir()  # mode from the umask, as the final folder's should be
    try:
        yield staging
        publish(staging, final)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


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


def _finite(value):
    """``value`` with every non-finite float as None (JSON has no inf or nan)."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_summary(summary: dict, path: Path) -> None:
    text = json.dumps(_finite(summary), indent=2, allow_nan=False).encode()
    _atomic_write(path, lambda f: f.write(text + b"\n"))


def _save_plots(result: RunResult, out_dir: Path) -> None:
    # matplotlib (a plotting backend) is imported only when plots are wanted
    from .plots import save_all

    save_all(result, out_dir)


def write_run(result: RunResult, out_dir: Path, plots: bool = True) -> dict:
    """Write log, summary and (optionally) plots into ``out_dir``; returns the summary."""
    out_dir = Path(out_dir)
    write_log(result, out_dir / "log.npz")
    summary = summarize(result)
    write_summary(summary, out_dir / "summary.json")
    if plots and result.steps:
        _save_plots(result, out_dir)
    return summary


def publish_run(result: RunResult, final: Path, plots: bool = True,
                extra: Callable[[Path], None] | None = None) -> tuple[dict | None, str | None]:
    """Write a run as one unit into ``final`` (:func:`staged`): log, summary, plots, then
    ``extra(folder)`` (the animation). Returns the summary (None if it failed) and why
    the summary, a plot or ``extra`` failed, if one did: the log is published all the same.
    """
    summary, problem, what = None, None, "summary"
    with staged(final) as folder:
        write_log(result, folder / "log.npz")
        try:
            summary = summarize(result)
            write_summary(summary, folder / "summary.json")
            if plots and result.steps:
                what = "plots"
                _save_plots(result, folder)
            if extra is not None:
                what = "animation"
                extra(folder)
        except Exception as err:  # the log is worth more than a plot: keep it, say why
            problem = f"writing the {what} failed ({type(err).__name__}: {one_line(err, 100)})"
    return summary, problem
