"""Loop time against horizon N for every backend: ``mpc-casadi bench horizon``.

For each N a real closed loop is run (a corridor between two walls with pedestrians
walking towards the robot, so the 3 half-plane slots are always filled) with the default
compiled solver, and every step's inputs (settings and step data) are recorded. Each
backend then solves the same recorded sequence, and its solve time is counted for the
steps it solved successfully; its first input is compared with the default's (``max_du0``
flags solvers that return wrong answers). The C driver replays the same sequence with no
Python. The peers (do-mpc, :mod:`.peers`; acados, :mod:`.acados`) are measured when
installed, on the same sequence. Output: ``horizon.csv``, ``horizon.md`` (tables and
fitted exponents of time against N over N = 20..60) and ``horizon.png`` (log-log).
"""

from __future__ import annotations

import csv
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..codegen import cached_solver
from ..codegen.build import build
from ..codegen.driver import parse_summary, write_inputs
from ..codegen.generate import generate
from ..control.backends import MpcBackend, make_backend
from ..control.controller import Outcome
from ..problem.parameters import pack_parameters
from ..problem.structure import MpcSettings, MpcStructure, StepData, StepResult
from ..sim import adapters
from ..sim.config import Scenario, scenario_from_dict
from ..sim.loop import run
from ..solvers.factory import in_process
from . import acados_replay
from .step import whole_step

HORIZONS = (5, 10, 15, 20, 30, 40, 60)
QUICK_HORIZONS = (5, 10)
STEPS = 1000
QUICK_STEPS = 40
COLUMNS = ("backend", "solver", "layout", "N", "median_us", "p99_us", "steps", "failures",
           "max_du0")


def bench_scenario(horizon: int, steps: int, step: str = "python") -> Scenario:
    """Corridor along x with walls at y = +-1.6 and pedestrians coming the other way.

    A third line (a railing at y = 2.5) fills the third slot whenever no pedestrian is
    in sensor range, so every step has 3 half-plane constraints. No jerk bound: the peers
    (do-mpc, acados) solve the thesis's QP, which has none, on the same recorded steps."""
    walkers = [{"position": [8.0 + 9.0 * i, 0.5 if i % 2 else -0.5], "velocity": [-0.4, 0.0],
                "radius": 0.3} for i in range(12)]
    return scenario_from_dict({
        "name": f"bench_horizon_N{horizon}_{step}",
        "duration": steps * 0.2 + 0.1,
        "controller": {"horizon": horizon, "max_obstacle_constraints": 3, "solver": "daqp",
                       "backend": "compiled", "step": step, "jerk_limit": None},
        "reference": {"waypoints": [[0.0, 0.0], [0.36 * steps * 0.2 + 20.0, 0.0]],
                      "speed": 0.36},
        "obstacles": walkers,
        "map": {"segments": [[[-5.0, 1.6], [200.0, 1.6]], [[-5.0, -1.6], [200.0, -1.6]],
                             [[-5.0, 2.5], [200.0, 2.5]]]},
    }, "bench horizon")


class _Recorder:
    """Passes solves through and keeps their inputs."""

    def __init__(self, inner: MpcBackend):
        self.inner = inner
        self.calls: list[tuple[MpcSettings, StepData]] = []

    def solve(self, settings: MpcSettings, data: StepData) -> StepResult:
        self.calls.append((settings, data))
        return self.inner.solve(settings, data)


def record(horizon: int, steps: int, cache: Path | None,
           notify: Callable[[str], None]) -> tuple[MpcStructure, list]:
    """Run the closed loop at this N and return the solver inputs of every step."""
    scenario = bench_scenario(horizon, steps)
    structure = adapters.structure(scenario)
    recorder = _Recorder(make_backend(structure, "compiled", cache, notify))
    run(scenario, adapters.build_controller(scenario, recorder))
    return structure, recorder.calls[:steps]


@dataclass
class Row:
    backend: str
    solver: str
    layout: str
    N: int
    median_us: float
    p99_us: float
    steps: int
    failures: int
    max_du0: float


def time_backend(backend: MpcBackend, calls, reference: list[np.ndarray]
                 ) -> tuple[np.ndarray, int, float]:
    """Solve times [us] of the successful steps, the failure count, and the largest
    |u0 - u0_default| over the successful steps."""
    times, failures, worst = [], 0, 0.0
    for (settings, data), u0 in zip(calls, reference, strict=True):
        start = time.perf_counter()
        res = backend.solve(settings, data)
        elapsed = time.perf_counter() - start
        if not res.success or not np.all(np.isfinite(res.u)):
            failures += 1
            continue
        times.append(elapsed * 1e6)
        worst = max(worst, float(np.max(np.abs(res.u[0] - u0))))
    return np.array(times), failures, worst


def _row(backend, solver, layout, n, times, failures, worst) -> Row:
    if len(times) == 0:
        return Row(backend, solver, layout, n, float("nan"), float("nan"), 0, failures, worst)
    return Row(backend, solver, layout, n, float(np.median(times)),
               float(np.quantile(times, 0.99)), len(times), failures, worst)


def _in_process(structure: MpcStructure, quick: bool):
    """(solver, layout, factory) of the in-process backends."""
    def make(solver: str, layout: str):
        return lambda: in_process(replace(structure, solver=solver, layout=layout))

    out = [("daqp", "opti"), ("osqp", "opti"), ("ipopt", "opti"), ("daqp", "positions"),
           ("hpipm", "ocp")]
    return [(s, lay, make(s, lay)) for s, lay in (out[:3] if quick else out)]


#: Compiled (solver, layout) pairs; the first is the default.
COMPILED = (("daqp", "positions"), ("daqp", "condensed"), ("hpipm", "ocp"), ("osqp", "sparse"))


def c_driver(structure: MpcStructure, calls, workdir: Path, rate: float = 1000.0,
             layout: str | None = None):
    """Replay the recorded steps in the standalone C driver; its summary numbers."""
    folder = workdir / f"{structure.solver}-{layout}-N{structure.horizon}"
    gen = generate(structure, folder, layout)
    build(gen, driver=True)
    params = np.array([pack_parameters(structure, s, d) for s, d in calls])
    write_inputs(folder / "inputs.bin", params)
    out = subprocess.run(["./mpc_driver", "--inputs", "inputs.bin", "--rate", str(rate),
                          "--outputs", "u0.txt", "--times", "times.csv"], cwd=folder,
                         check=True, capture_output=True, text=True).stdout
    summary = parse_summary(out)
    u0 = np.loadtxt(folder / "u0.txt").reshape(-1, 3)
    times = np.loadtxt(folder / "times.csv", skiprows=1).ravel()
    ok = u0[:, 2] == 0
    if ok.sum() + summary["failures"] != len(ok):
        raise RuntimeError("the driver's failure count disagrees with its outputs")
    return u0[:, :2], ok, times


def run_benchmark(out_dir: Path, horizons=HORIZONS, steps=STEPS, quick=False,
                  cache: Path | None = None, log: Callable[[str], None] = print) -> list[Row]:
    rows: list[Row] = []
    work = out_dir / "generated"
    for n in horizons:
        structure, calls = record(n, steps, cache, log)
        log(f"N={n}: recorded {len(calls)} closed-loop steps")
        default = cached_solver(structure, cache, log)
        answers = [default.solve(s, d) for s, d in calls]
        reference = [r.u[0] for r in answers]
        idle = np.array([np.max(r.slack, initial=0.0) < 1e-6 for r in answers])
        for solver, layout in COMPILED[:1] if quick else COMPILED:
            st = replace(structure, solver=solver, layout=layout)
            backend = cached_solver(st, cache, log)
            rows.append(_row("compiled", solver, layout, n,
                             *time_backend(backend, calls, reference)))
            u0, ok, times = c_driver(st, calls, work, layout=layout)
            worst = float(np.max(np.abs(u0[ok] - np.array(reference)[ok]), initial=0.0))
            rows.append(_row("c-driver", solver, layout, n, times[ok], int((~ok).sum()), worst))
            log(f"  {rows[-2]}\n  {rows[-1]}")
        for solver, layout, factory in _in_process(structure, quick):
            # in-process CasADi: the Opti form, or the low-level qpsol form (layout column)
            rows.append(_row("opti", solver, layout, n,
                             *time_backend(factory(), calls, reference)))
            log(f"  {rows[-1]}")
        rows.extend(whole_step_rows(n, steps, work, log))
        rows.extend(_peers(n, calls, reference, idle, work / "acados", log))
    return rows


def whole_step_rows(n: int, steps: int, work: Path, log) -> list[Row]:
    """The whole controller step on the same corridor: the closed-loop step of ``mpc-casadi
    run`` in Python and in C (``controller.step``), and the C step in the C driver replaying
    the C run's raw inputs (``bench/step.py``). Every step is timed; ``failures``: the
    steps not solved at first (recoveries, brakes), the same in the three; ``max_du0``:
    the largest difference of the command from the Python step's."""
    logs, summary = whole_step(lambda kind: bench_scenario(n, steps, kind), work)
    python_u = logs["python"]["u"]
    unsolved = int(np.sum(logs["c"]["outcome"] != Outcome.SOLVED.value))
    rows = [_row(f"step-{kind}", "daqp", "positions", n, 1e6 * logs[kind]["loop_time"],
                 unsolved, float(np.max(np.abs(logs[kind]["u"] - python_u))))
            for kind in ("python", "c")]
    # the driver replays every step REPEAT times: its median and p99 are over all of them
    rows.append(Row("step-c-driver", "daqp", "positions", n, summary["median_us"],
                    summary["p99_us"], len(python_u), int(summary["failures"]), 0.0))
    for r in rows:
        log(f"  {r}")
    return rows


def _peers(n, calls, reference, idle, work: Path, log) -> list[Row]:
    rows = []
    try:
        from .peers import DoMpcBackend  # do-mpc: the optional 'peers' extra
    except ImportError as err:  # the optional 'peers' extra
        log(f"  do-mpc not measured: {err}")
    else:
        rows.append(_row("do-mpc", "ipopt", "do-mpc", n,
                         *time_backend(DoMpcBackend(n, calls[0][0]), calls, reference)))
    rows += _acados(n, calls, reference, idle, work, log)
    for row in rows:
        log(f"  {row}")
    return rows


def _acados(n, calls, reference, idle, work: Path, log) -> list[Row]:
    """acados' rows: its own solve timer, and the whole Python call (setting the data).
    Logs max |du0| apart on the steps where our slacks are idle (< 1e-6) and active."""
    if acados_replay.missing():
        log(f"  acados not measured: {acados_replay.missing()}")
        return []
    rows = []
    for slack, layout in (("slot", "sqp_rti"), ("stage", "sqp_rti-soft")):
        try:
            got = acados_replay.replay(n, calls, work, slack)
        except RuntimeError as err:
            log(f"  acados not measured: {err}")
            return rows
        ok = got["ok"]
        du0 = np.max(np.abs(got["u0"] - np.array(reference)), axis=1)
        worst = float(np.max(du0[ok], initial=0.0))
        log(f"  acados {layout} N={n}: max|du0| {np.max(du0[ok & idle], initial=0):.1e} on "
            f"{int((ok & idle).sum())} slack-idle steps (99th percentile "
            f"{np.quantile(du0[ok & idle], 0.99) if (ok & idle).any() else 0:.1e}), "
            f"{np.max(du0[ok & ~idle], initial=0):.1e} on {int((ok & ~idle).sum())} active")
        for backend, key in (("acados", "own_us"), ("acados-call", "call_us")):
            rows.append(_row(backend, "hpipm", layout, n, got[key][ok], int((~ok).sum()), worst))
    return rows


def fitted_exponent(rows: list[Row], lo: int = 20, hi: int = 60) -> dict[tuple, float]:
    """Slope of log(median) against log(N) over lo <= N <= hi, per backend/solver/layout."""
    series: dict[tuple, list[tuple[int, float]]] = {}
    for r in rows:
        if lo <= r.N <= hi and np.isfinite(r.median_us):
            series.setdefault((r.backend, r.solver, r.layout), []).append((r.N, r.median_us))
    out = {}
    for key, pts in series.items():
        if len(pts) >= 2:
            ns, ts = np.array(pts).T
            out[key] = float(np.polyfit(np.log(ns), np.log(ts), 1)[0])
    return out


def write_outputs(rows: list[Row], out_dir: Path, steps: int) -> None:
    with open(out_dir / "horizon.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for r in rows:
            w.writerow([r.backend, r.solver, r.layout, r.N, f"{r.median_us:.2f}",
                        f"{r.p99_us:.2f}", r.steps, r.failures, f"{r.max_du0:.2e}"])
    exps = fitted_exponent(rows)
    ns = sorted({r.N for r in rows})
    keys = list(dict.fromkeys((r.backend, r.solver, r.layout) for r in rows))
    cell = {(r.backend, r.solver, r.layout, r.N): r for r in rows}
    lines = [
        "# Loop time against horizon", "",
        f"Solve time of the MPC step, median (p99) in microseconds over {steps} recorded "
        "closed-loop steps with 3 half-plane constraints (two walls and the nearest "
        "pedestrian), successful solves only; `fail` counts failed solves and `max|du0|` "
        "the largest difference of the first input from the default compiled solver. "
        "`step-*` rows: the whole controller step on the same corridor (constraints from "
        "obstacles and walls, solve, validation, fallback, limiter), the loop time of "
        "`mpc-casadi run` with `controller.step: python` or `c` and the C step in the C "
        "driver (replaying the C run's raw inputs 5 times); there `fail` counts steps not "
        "solved at first (recoveries, brakes) and `max|du0|` the largest difference of the "
        "command from the Python step's. "
        "Exponent: slope of log(median) against log(N) for N = 20..60.", "",
        "| backend | solver | layout | " + " | ".join(f"N={n}" for n in ns)
        + " | exponent | fail | max\\|du0\\| |",
        "|" + "---|" * (len(ns) + 6),
    ]
    for key in keys:
        got = [cell.get((*key, n)) for n in ns]
        vals = [f"{r.median_us:.0f} ({r.p99_us:.0f})" if r and np.isfinite(r.median_us)
                else "-" for r in got]
        fails = sum(r.failures for r in got if r)
        worst = max((r.max_du0 for r in got if r), default=float("nan"))
        exp = f"{exps[key]:.2f}" if key in exps else "-"
        lines.append(f"| {key[0]} | {key[1]} | {key[2]} | " + " | ".join(vals)
                     + f" | {exp} | {fails} | {worst:.1e} |")
    lines += speedups(cell, ns)
    (out_dir / "horizon.md").write_text("\n".join(lines) + "\n")
    _plot(rows, keys, out_dir / "horizon.png")


#: Our rows that speedups() compares, and the peers' rows they are compared with.
OURS = [("compiled", "daqp", "positions"), ("c-driver", "daqp", "positions"),
        ("step-c", "daqp", "positions"), ("step-c-driver", "daqp", "positions")]
PEERS = {("do-mpc", "ipopt", "do-mpc"): "do-mpc (IPOPT)",
         ("acados", "hpipm", "sqp_rti"): "acados (HPIPM, SQP_RTI)",
         ("acados-call", "hpipm", "sqp_rti"): "acados from Python (HPIPM, SQP_RTI)",
         ("acados", "hpipm", "sqp_rti-soft"): "acados soft (HPIPM, SQP_RTI)"}


def speedups(cell: dict, ns: list[int]) -> list[str]:
    """Markdown lines: each peer's median over each of our rows' medians, per N (same
    run), for the rows present."""
    out = []
    for peer, name in PEERS.items():
        for ours in OURS:
            ratios = []
            for n in ns:
                a, b = cell.get((*ours, n)), cell.get((*peer, n))
                if a and b and np.isfinite(a.median_us) and np.isfinite(b.median_us):
                    ratio = b.median_us / a.median_us
                    ratios.append(f"N={n}: {ratio:.0f}x" if ratio >= 100 else
                                  f"N={n}: {ratio:.1f}x")
            if ratios:
                out.append(f"- {name} median / {ours[0]} {ours[1]} ({ours[2]}) median: "
                           + ", ".join(ratios))
    return ["", "Speed-up against the peers, measured in the same run:", "", *out] if out else []


def _plot(rows, keys, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(9, 6))
    # colour per solver and layout, line style per backend: the series stay apart
    solvers = list(dict.fromkeys(k[1:] for k in keys))
    styles = {"compiled": "-", "c-driver": "--", "opti": ":", "do-mpc": (0, (5, 1, 1, 1)),
              "acados": (0, (3, 1)), "acados-call": (0, (1, 1))}
    for key in keys:
        pts = sorted((r.N, r.median_us) for r in rows
                     if (r.backend, r.solver, r.layout) == key and np.isfinite(r.median_us))
        if pts:
            ns, ts = zip(*pts, strict=True)
            style = "-." if key[0] == "opti" and key[2] != "opti" else styles.get(key[0], "-")
            ax.plot(ns, ts, marker="o", ms=4, linestyle=style,
                    color=f"C{solvers.index(key[1:]) % 10}", label=" / ".join(key))
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("horizon N")
    ax.set_ylabel("median solve time [us]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(out_dir: Path, quick: bool = False, horizons: tuple[int, ...] | None = None) -> None:
    out_dir = Path(out_dir)
    steps = QUICK_STEPS if quick else STEPS
    horizons = horizons or (QUICK_HORIZONS if quick else HORIZONS)
    rows = run_benchmark(out_dir, horizons, steps, quick)
    write_outputs(rows, out_dir, steps)
