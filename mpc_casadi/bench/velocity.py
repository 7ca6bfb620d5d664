"""``mpc-casadi bench velocity``: quadratic against linear velocity constraints (thesis 5.3-5.4).

Closed loops of the thesis's 5.3 wall scenario and the 5.5 crossing, for every velocity
constraint family and every solver that handles it, at N in {10, 20, 40}:

* ``linear`` (wheel speeds, Eq. 3.50-3.58) with DAQP;
* ``quadratic`` (||u|| <= v_max, Eq. 3.45) with IPOPT, sqpmethod over DAQP and SuperSCS
  (second-order cone);
* ``polygon-m`` (inscribed m-gon, m in {8, 16, 32}) with DAQP;
* ``both`` with IPOPT and sqpmethod;
* on the wall scenario also the thesis's other cases: ``none`` (acceleration and wall only,
  Fig. 5.12-5.17) with IPOPT and DAQP, and ``quadratic-only`` (no acceleration or position
  constraints, Fig. 5.8-5.9) with IPOPT.

Backends: ``opti`` (``Opti.solve``, what ``mpc-casadi run`` uses) for all; ``function`` (the
step as an in-process CasADi Function, no Opti overhead) for linear/DAQP and quadratic with
IPOPT and sqpmethod; ``compiled`` (generated C) for linear/DAQP and quadratic/sqpmethod.

Columns of ``velocity.csv``: loop-time median and p99 over the steps whose solution was
accepted (a failed solve is counted in ``failures``, never timed), ``max_speed_ratio``
(max ||v_P|| commanded / v_max), ``max_wheel_ratio`` (max |omega_wheel| / bound of the first
input the optimiser returned, before the controller's safety layer: what the formulation
itself allows), ``max_wheel_ratio_cmd`` (same, for the command sent), ``limited_steps``
(steps whose optimiser answer broke the wheel limits), ``tracking_rmse``,
``time_to_goal``.

The quadratic/linear loop-time ratio is measured in one closed loop per N (the wall
scenario, linear constraints driving): every step's problem is solved by the linear QP and
by each quadratic solver in turn, so each step gives one ratio on the same data
(``velocity_ratio.csv``: median and 10-90 % spread).
"""

from __future__ import annotations

import csv
import dataclasses
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..base.errors import UserError
from ..base.model import wheel_matrix
from ..codegen import cached_solver
from ..problem.structure import MpcSettings, MpcStructure, StepData, StepResult
from ..report.summary import summarize
from ..sim import adapters
from ..sim.config import Scenario, load_scenario, scenario_from_dict
from ..sim.loop import RunResult, run
from ..solvers.factory import FunctionMpc, in_process, make_problem
from . import velocity_report
from .velocity_report import SUFFIX

SCENARIOS = ("thesis_5_3_wall", "thesis_5_5_crossing")
HORIZONS = (10, 20, 40)
POLYGON_SIDES = (8, 16, 32)
PLOT_HORIZON = 20
COLUMNS = ("scenario", "formulation", "solver", "backend", "N", "steps", "failures",
           "median_us", "p99_us", "max_speed_ratio", "max_wheel_ratio", "max_wheel_ratio_cmd",
           "limited_steps", "tracking_rmse", "time_to_goal")
RATIO_COLUMNS = ("scenario", "quadratic_solver", "linear_solver", "backend", "N", "steps",
                 "ratio_median", "ratio_p10", "ratio_p90", "quadratic_median_us",
                 "linear_median_us")


@dataclass(frozen=True)
class Case:
    """One closed loop: a constraint family, a solver, a backend."""

    formulation: str
    """``linear``, ``quadratic``, ``both``, ``polygon-M``, ``none`` or ``quadratic-only``."""
    solver: str
    backend: str = "opti"
    """``opti`` (``Opti.solve``, in-process), ``function`` (the step as an in-process CasADi
    Function: no Opti overhead) or ``compiled`` (generated C, loaded back)."""
    wall_only: bool = False
    """Run on the wall scenario only (the thesis's extra cases of 5.3)."""

    @property
    def velocity_constraints(self) -> str:
        return self.formulation.split("-")[0]

    @property
    def sides(self) -> int:
        return int(self.formulation.split("-")[1]) if self.formulation.startswith("polygon") else 16

    @property
    def label(self) -> str:
        suffix = SUFFIX[self.backend]
        return f"{self.formulation} / {self.solver}{suffix}"


def cases(quick: bool) -> list[Case]:
    sides = POLYGON_SIDES[:1] if quick else POLYGON_SIDES
    return [
        Case("linear", "daqp"), Case("linear", "daqp", "function"),
        Case("linear", "daqp", "compiled"),
        Case("quadratic", "ipopt"), Case("quadratic", "ipopt", "function"),
        Case("quadratic", "sqpmethod"), Case("quadratic", "sqpmethod", "function"),
        Case("quadratic", "sqpmethod", "compiled"), Case("quadratic", "superscs"),
        *(Case(f"polygon-{m}", "daqp") for m in sides),
        Case("both", "ipopt"), Case("both", "sqpmethod"),
        Case("none", "daqp", wall_only=True), Case("none", "ipopt", wall_only=True),
        Case("quadratic-only", "ipopt", wall_only=True),
    ]


def thesis_scenario(name: str) -> Scenario:
    path = Path(__file__).resolve().parents[2] / "scenarios" / f"{name}.yaml"
    if not path.is_file():
        raise UserError(f"bench velocity: scenario file {path} not found (run from the repository)")
    return load_scenario(path)


def configure(base: Scenario, case: Case, horizon: int, duration: float | None) -> Scenario:
    """The scenario with the case's constraints, solver and horizon."""
    data = dataclasses.asdict(base)
    c = data["controller"]
    c.update(horizon=horizon, solver=case.solver, velocity_constraints=case.velocity_constraints,
             polygon_sides=case.sides)
    if case.formulation == "quadratic-only":  # thesis Fig. 5.6-5.9: no linear constraints
        c["acceleration_constraints"] = False
        data["avoidance"]["position_constraints"] = "none"
    if duration is not None:
        data["duration"] = min(duration, data["duration"])
    return scenario_from_dict(data, f"{base.name} ({case.label}, N={horizon})")


class Recorder:
    """Wraps a backend; keeps the heading and the optimiser's first input of every solve."""

    def __init__(self, backend):
        self.backend = backend
        self.theta: list[float] = []
        self.u0: list[np.ndarray] = []

    def solve(self, settings: MpcSettings, data: StepData) -> StepResult:
        result = self.backend.solve(settings, data)
        self.theta.append(float(data.theta[0]))
        self.u0.append(result.u[0] if result.success else np.full(2, np.nan))
        return result


class Shadow:
    """Solves each step with the driving backend, then with each other one on the same data."""

    def __init__(self, driver, others: dict[str, object]):
        self.driver, self.others = driver, others
        self.times: dict[str, list[float]] = {"driver": [], **{k: [] for k in others}}

    def solve(self, settings: MpcSettings, data: StepData) -> StepResult:
        driver_first = len(self.times["driver"]) % 2 == 0  # alternate: no order bias
        if driver_first:
            result = self._driver(settings, data)
        for name, backend in self.others.items():
            start = time.perf_counter()
            res = backend.solve(settings, data)
            ok = res.success and _within(res, settings, backend.structure)
            self.times[name].append(time.perf_counter() - start if ok else math.nan)
        if not driver_first:
            result = self._driver(settings, data)
        return result

    def _driver(self, settings: MpcSettings, data: StepData) -> StepResult:
        start = time.perf_counter()
        result = self.driver.solve(settings, data)
        elapsed = time.perf_counter() - start
        self.times["driver"].append(elapsed if result.success else math.nan)
        return result


def _within(res: StepResult, settings: MpcSettings, structure: MpcStructure) -> bool:
    """The answer meets ||u|| <= v_max (to 1e-5) when the structure asks for it."""
    if not np.all(np.isfinite(res.u)):
        return False
    if structure.quadratic_velocity:
        return bool(np.all(np.linalg.norm(res.u, axis=1) <= settings.v_max * (1 + 1e-5)))
    return True


class Backends:
    """Builds (and for the compiled ones, generates and compiles) each structure once."""

    def __init__(self, build_dir: Path):
        self.build_dir = build_dir
        self._cache: dict[tuple[MpcStructure, str], object] = {}

    def get(self, structure: MpcStructure, backend: str):
        """``opti``: Opti.solve; ``function``: the Opti form's step Function in-process;
        ``compiled``: the same Function generated to C (codegen's own path)."""
        key = (structure, backend)
        if key not in self._cache:
            opti_form = replace(structure, layout="opti")
            if backend == "compiled":
                mpc = cached_solver(opti_form, self.build_dir, lambda _: None)
            elif backend == "function":
                mpc = FunctionMpc.of(make_problem(opti_form))
            else:
                mpc = in_process(opti_form)
            self._cache[key] = mpc
        return self._cache[key]


def measure(scenario: Scenario, case: Case, backends: Backends) -> tuple[dict, RunResult,
                                                                         Recorder]:
    """One closed loop and its CSV row."""
    structure = adapters.structure(scenario)
    rec = Recorder(backends.get(structure, case.backend))
    result = run(scenario, adapters.build_controller(scenario, backend=rec))
    if result.error:
        raise RuntimeError(f"{scenario.name} {case.label}: {result.error}")
    log, rob = result.log, scenario.robot
    solved = log["outcome"] == 0
    loop_us = log["loop_time"][solved] * 1e6
    bound = max(rob.v_max, -rob.v_min) / rob.wheel_radius
    asked = _wheel_ratio(rec, scenario) if rec.u0 else math.nan
    cmd = np.abs(log["wheels_cmd"]).max(axis=1) / bound
    summary = summarize(result)

    def pct(q: float) -> float:
        return float(np.percentile(loop_us, q)) if len(loop_us) else math.nan

    row = {
        "scenario": scenario.name, "formulation": case.formulation, "solver": case.solver,
        "backend": case.backend, "N": scenario.controller.horizon, "steps": result.steps,
        "failures": int(np.sum(~solved)), "median_us": pct(50), "p99_us": pct(99),
        "max_speed_ratio": float(np.linalg.norm(log["u"], axis=1).max() / rob.v_max),
        "max_wheel_ratio": asked, "max_wheel_ratio_cmd": float(cmd.max()),
        "limited_steps": int(np.sum(_asked_ratio(rec, scenario) > 1 + 1e-6)),
        "tracking_rmse": summary["tracking_rmse"],
        "time_to_goal": result.time_to_goal if result.time_to_goal is not None else math.nan,
    }
    return row, result, rec


def asked_wheels(rec: Recorder, scenario: Scenario) -> np.ndarray:
    """Wheel speeds (steps, 2) of the optimiser's first inputs (NaN where it failed)."""
    rob = scenario.robot
    a = wheel_matrix(np.asarray(rec.theta), rob.epsilon, rob.wheel_radius, rob.wheel_distance)
    return np.einsum("nij,nj->ni", a, np.asarray(rec.u0))


def _asked_ratio(rec: Recorder, scenario: Scenario) -> np.ndarray:
    rob = scenario.robot
    w = np.abs(asked_wheels(rec, scenario)).max(axis=1) / (rob.v_max / rob.wheel_radius)
    return np.where(np.isfinite(w), w, 0.0)


def _wheel_ratio(rec: Recorder, scenario: Scenario) -> float:
    w = _asked_ratio(rec, scenario)
    return float(w.max()) if len(w) else math.nan


def ratio_rows(base: Scenario, horizon: int, backends: Backends, duration: float | None,
               quadratic: list[Case]) -> list[dict]:
    """Per-step loop-time ratios quadratic / linear on the same problems, one run."""
    rows = []
    for backend in SUFFIX:
        quads = [c for c in quadratic if c.backend == backend]
        if not quads:
            continue
        sc = configure(base, Case("linear", "daqp", backend), horizon, duration)
        driver = backends.get(adapters.structure(sc), backend)
        others = {c.solver: backends.get(adapters.structure(
            configure(base, c, horizon, duration)), backend) for c in quads}
        shadow = Shadow(driver, others)
        run(sc, adapters.build_controller(sc, backend=shadow))
        lin = np.asarray(shadow.times["driver"])
        for name in others:
            q = np.asarray(shadow.times[name])
            ok = np.isfinite(q) & np.isfinite(lin)
            r = q[ok] / lin[ok]
            rows.append({
                "scenario": base.name, "quadratic_solver": name, "linear_solver": "daqp",
                "backend": backend, "N": horizon, "steps": int(ok.sum()),
                "ratio_median": float(np.median(r)) if len(r) else math.nan,
                "ratio_p10": float(np.percentile(r, 10)) if len(r) else math.nan,
                "ratio_p90": float(np.percentile(r, 90)) if len(r) else math.nan,
                "quadratic_median_us": float(np.median(q[ok]) * 1e6) if len(r) else math.nan,
                "linear_median_us": float(np.median(lin[ok]) * 1e6) if len(r) else math.nan,
            })
    return rows


def main(out_dir: Path, quick: bool = False) -> None:
    """Run the benchmark; write velocity.csv, velocity_ratio.csv, velocity.md and plots."""
    out_dir = Path(out_dir)
    horizons = HORIZONS[:1] if quick else HORIZONS
    duration = 3.0 if quick else None
    plot_n = horizons[0] if quick else PLOT_HORIZON
    backends = Backends(out_dir / "codegen")
    rows, ratios, kept = [], [], {}
    all_cases = cases(quick)
    for name in SCENARIOS:
        base = thesis_scenario(name)
        for n in horizons:
            for case in all_cases:
                if case.wall_only and "wall" not in name:
                    continue
                row, result, rec = measure(configure(base, case, n, duration), case, backends)
                rows.append(row)
                print(f"{name} N={n} {case.label}: median {row['median_us']:.0f} us, "
                      f"failures {row['failures']}", flush=True)
                if n == plot_n:
                    kept[(name, case.label)] = (result, asked_wheels(rec, result.scenario))
    wall = thesis_scenario(SCENARIOS[0])
    quadratic = [c for c in all_cases if c.formulation == "quadratic"]
    for n in horizons:
        ratios += ratio_rows(wall, n, backends, duration, quadratic)
    _write_csv(out_dir / "velocity.csv", COLUMNS, rows)
    _write_csv(out_dir / "velocity_ratio.csv", RATIO_COLUMNS, ratios)
    velocity_report.write_markdown(out_dir / "velocity.md", rows, ratios, quick)
    velocity_report.write_plots(out_dir, rows, ratios, kept, plot_n)


def _write_csv(path: Path, columns: tuple[str, ...], rows: list[dict]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
