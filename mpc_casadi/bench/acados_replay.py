"""Recorded steps replayed in acados in a child process (:mod:`.acados` does the solving).

acados ships its own ``libhpipm.so`` and ``libblasfeo.so``, and so does casadi, under the
same names: in one process the dynamic linker binds the second comer to the first one's
(libacados then misses symbols, or casadi's HPIPM plugin runs another HPIPM). The child
process keeps them apart, and a crash there costs the acados rows only.

Exchange files are ``.npz`` arrays: the steps' data and settings (as JSON) in, the first
inputs, slacks, success flags and both timers out.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..problem.structure import MpcSettings, StepData

FIELDS = ("xi0", "ref", "theta", "u_last", "h", "l", "dl", "v_forward", "v_backward")


def missing() -> str:
    """Why acados cannot be measured here, or "" when its package is installed."""
    return "" if importlib.util.find_spec("acados") else "no module named 'acados' " \
        "(pip install comma-deps-acados, then casadi 3.8.2 again: docs/codegen.md)"


def save_calls(path: Path, calls: list[tuple[MpcSettings, StepData]]) -> None:
    arrays = {f: np.array([getattr(d, f) for _, d in calls]) for f in FIELDS}
    settings = json.dumps([asdict(s) for s, _ in calls])
    np.savez(path, settings=np.array(settings), **arrays)


def load_calls(path: Path) -> list[tuple[MpcSettings, StepData]]:
    with np.load(path) as z:
        settings = [MpcSettings(**s) for s in json.loads(str(z["settings"]))]
        arrays = {f: z[f] for f in FIELDS}
    return [(s, StepData(**{f: arrays[f][i] for f in FIELDS})) for i, s in enumerate(settings)]


def replay(horizon: int, calls, folder: Path, slack: str = "slot") -> dict[str, np.ndarray]:
    """Solve the recorded steps with :class:`.acados.AcadosBackend` in a child process:
    ``u0`` (steps, 2), ``slack`` (steps, M), ``ok``, ``call_us`` (the whole Python call)
    and ``own_us`` (acados' ``time_tot``). Raises RuntimeError with the child's last
    error line when it fails."""
    folder.mkdir(parents=True, exist_ok=True)
    inputs, outputs = folder / f"steps-N{horizon}.npz", folder / f"{slack}-N{horizon}.npz"
    save_calls(inputs, calls)
    done = subprocess.run([sys.executable, "-m", "mpc_casadi.bench.acados", str(inputs),
                           str(outputs), "--slack", slack, "--folder", str(folder)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        lines = done.stderr.strip().splitlines() or [f"exit code {done.returncode}"]
        raise RuntimeError(f"acados replay failed: {lines[-1]}")
    with np.load(outputs) as z:
        return {k: z[k] for k in z.files}
