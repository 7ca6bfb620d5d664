"""The standalone C real-time driver and its input file.

The driver calls the generated step at a fixed rate over a recorded sequence of
parameter vectors (or a synthetic closed loop), timing each call, and reports per-step
solve times and deadline misses, with no Python involved.
"""

from __future__ import annotations

import re
from dataclasses import fields
from pathlib import Path

import numpy as np

from ..problem.parameters import parameter_layout
from ..problem.structure import MpcSettings, MpcStructure
from .templates import render

#: Summary line printed by the driver; parsed by :func:`parse_summary`.
SUMMARY = re.compile(
    r"steps=(?P<steps>\d+) median_us=(?P<median_us>[\d.eE+-]+) p99_us=(?P<p99_us>[\d.eE+-]+) "
    r"max_us=(?P<max_us>[\d.eE+-]+) misses=(?P<misses>\d+) failures=(?P<failures>\d+)")


def write_inputs(path: Path, parameters: np.ndarray) -> None:
    """Write a (steps, n_p) array of parameter vectors in the driver's binary format."""
    parameters = np.ascontiguousarray(parameters, dtype="<f8")
    if parameters.ndim != 2:
        raise ValueError("parameters must be a (steps, n_p) array")
    with open(path, "wb") as f:
        np.array(parameters.shape, dtype="<i8").tofile(f)
        parameters.tofile(f)


def parse_summary(text: str) -> dict[str, float]:
    """The driver's summary line as numbers; raises ValueError when it is absent."""
    match = SUMMARY.search(text)
    if match is None:
        raise ValueError(f"no summary line in the driver's output: {text.strip()[-200:]!r}")
    return {k: float(v) for k, v in match.groupdict().items()}


def driver_source(structure: MpcStructure, n_p: int) -> str:
    """The driver's C source (``templates/mpc_driver.c.in``) for ``structure``."""
    layout = parameter_layout(structure)
    defines = "\n".join(f"#define OFF_{name.upper()} {off}" for name, (off, _) in layout.items())
    defaults = MpcSettings()
    settings = "\n".join(
        f"  p[OFF_{f.name.upper()}] = {float(getattr(defaults, f.name))!r};"
        for f in fields(MpcSettings))
    return render("mpc_driver.c.in", N=structure.horizon, M=structure.n_slots, NP=n_p,
                  DEFINES=defines, SETTINGS=settings)
