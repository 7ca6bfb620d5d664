"""``mpc-casadi bench step``: the whole controller step, in Python and in generated C.

A corridor with 4 wall segments and pedestrians walking through it (all within the 10 m
sensor range). Each configuration runs the closed loop of ``mpc-casadi run`` twice, with
``controller.step: python`` and ``c`` (no anchor points, so the loop time is the step
called from Python), and checks that both command the same. The C run's raw inputs (pose,
P, reference window, obstacles, walls: the structs of ``mpc_controller.h``) are recorded
and replayed through the whole step in the generated folder's C driver
(``mpc_step_driver``), which times each call with no Python at all and must command what
the run commanded. Rows: N = 10, 20, 40, 60 with 10 pedestrians, and 0, 2, 5, 10
pedestrians at N = 20; the fitted growth of the driver's median in N and in the number of
pedestrians. Output: ``step.csv`` and ``step.md``.
"""

from __future__ import annotations

import csv
import ctypes
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..codegen import build, generate
from ..codegen.controller import STEP_DRIVER
from ..codegen.driver import parse_summary
from ..control.c_step import CController
from ..sim.adapters import build_controller, structure
from ..sim.config import Scenario, scenario_from_dict
from ..sim.loop import run

COLUMNS = ("horizon", "pedestrians", "seen_median", "steps", "python_median_us",
           "python_p99_us", "c_from_python_median_us", "c_from_python_p99_us",
           "c_driver_median_us", "c_driver_p99_us", "python_over_driver")
HORIZONS = (10, 20, 40, 60)
PEDESTRIANS = (0, 2, 5, 10)
#: Replays of the recorded inputs in the driver (more samples for the p99).
REPEAT = 5


def scene(horizon: int, pedestrians: int, steps: int, step: str) -> Scenario:
    walkers = [{"position": [3.0 + 0.9 * i, (-1.0) ** i * 0.6],
                "velocity": [-0.3 if i % 2 else 0.2, 0.05 * (-1) ** i], "radius": 0.25}
               for i in range(pedestrians)]
    return scenario_from_dict({
        "name": f"step_N{horizon}_{pedestrians}", "duration": steps * 0.2,
        "controller": {"horizon": horizon, "step": step},
        "reference": {"waypoints": [[0.0, 0.0], [30.0, 0.0]], "speed": 0.3},
        "obstacles": walkers,
        "map": {"segments": [[[-2.0, 1.6], [14.0, 1.6]], [[14.0, 1.6], [30.0, 1.6]],
                             [[-2.0, -1.6], [14.0, -1.6]], [[14.0, -1.6], [30.0, -1.6]]]},
    }, "mpc-casadi bench step")


class Recorder:
    """The C controller, recording the raw inputs of every step as the C step saw them."""

    def __init__(self, controller: CController):
        self._controller, self.inputs, self.settings = controller, [], b""

    def __getattr__(self, name: str):
        return getattr(self._controller, name)

    def step(self, *args, **kwargs):
        out = self._controller.step(*args, **kwargs)
        c = self._controller
        self.inputs.append(ctypes.string_at(ctypes.addressof(c._in), ctypes.sizeof(c._in)))
        self.settings = ctypes.string_at(ctypes.addressof(c._settings),
                                         ctypes.sizeof(c._settings))
        return out


def write_raw(path: Path, rec: Recorder) -> None:
    """The driver's raw inputs file (``templates/mpc_step_driver.c``)."""
    with open(path, "wb") as f:
        np.array([len(rec.inputs), len(rec.settings), len(rec.inputs[0])], "<i8").tofile(f)
        f.write(rec.settings)
        f.write(b"".join(rec.inputs))


def replay(folder: Path, rec: Recorder, work: Path) -> tuple[dict, np.ndarray]:
    """Driver summary and the commands of its first replay (steps, 2)."""
    raw, outputs = work / "raw.bin", work / "commands.txt"
    write_raw(raw, rec)
    proc = subprocess.run([str(folder / STEP_DRIVER), "--raw", str(raw), "--repeat",
                           str(REPEAT), "--outputs", str(outputs)], capture_output=True,
                          text=True, timeout=600, check=True)
    return parse_summary(proc.stdout), np.loadtxt(outputs, ndmin=2)[:, :2]


def whole_step(scenario_of: Callable[[str], Scenario], work: Path) -> tuple[dict, dict]:
    """Run ``scenario_of("python")`` and ``scenario_of("c")``, replay the C run's raw inputs
    in the driver; the two runs' logs and the driver's summary. Raises if the Python step,
    the C step and the driver do not command the same (to 1e-9)."""
    logs, recorder = {}, None
    for kind in ("python", "c"):
        sc = scenario_of(kind)
        ctrl = build_controller(sc, notify=lambda _: None)
        if kind == "c":
            if not isinstance(ctrl, CController):
                raise RuntimeError("the C step is not available for this structure")
            ctrl = recorder = Recorder(ctrl)
        result = run(sc, ctrl)
        if result.error is not None:
            raise RuntimeError(f"{sc.name} ({kind}): {result.error}")
        logs[kind] = result.log
    name = scenario_of("c").name
    if np.max(np.abs(logs["python"]["u"] - logs["c"]["u"])) > 1e-9:
        raise RuntimeError(f"{name}: the Python and the C step commanded differently")
    folder = work / f"gen_{name}"
    build(generate(structure(scenario_of("c")), folder), driver=True)
    summary, commands = replay(folder, recorder, work)
    if np.max(np.abs(commands - logs["c"]["u"])) > 1e-9:
        raise RuntimeError(f"{name}: the C driver commanded differently from the run")
    return logs, summary


def measure(horizon: int, pedestrians: int, steps: int, work: Path) -> dict:
    logs, summary = whole_step(lambda kind: scene(horizon, pedestrians, steps, kind), work)
    py, c = (1e6 * logs[k]["loop_time"] for k in ("python", "c"))
    return {"horizon": horizon, "pedestrians": pedestrians,
            "seen_median": int(np.median(logs["c"]["visible"].sum(axis=1))) if pedestrians
            else 0, "steps": len(c),
            "python_median_us": np.median(py), "python_p99_us": np.percentile(py, 99),
            "c_from_python_median_us": np.median(c), "c_from_python_p99_us": np.percentile(c, 99),
            "c_driver_median_us": summary["median_us"], "c_driver_p99_us": summary["p99_us"],
            "python_over_driver": np.median(py) / summary["median_us"]}


def slope(rows: list[dict], key: str) -> float:
    """Least-squares growth of the driver's median per unit of ``key`` [us]."""
    x = np.array([r[key] for r in rows], float)
    y = np.array([r["c_driver_median_us"] for r in rows])
    return float(np.polyfit(x, y, 1)[0])


def main(out_dir: Path, quick: bool = False) -> None:
    out_dir = Path(out_dir)
    steps = 40 if quick else 300
    horizons, crowds = ((10, 20), (0, 10)) if quick else (HORIZONS, PEDESTRIANS)
    work = out_dir / "work"
    work.mkdir(parents=True, exist_ok=True)
    by_n = [measure(n, 10, steps, work) for n in horizons]
    by_crowd = [measure(20, k, steps, work) for k in crowds if k != 10]
    by_crowd += [r for r in by_n if r["horizon"] == 20]
    by_crowd.sort(key=lambda r: r["pedestrians"])
    rows = by_n + [r for r in by_crowd if r["pedestrians"] != 10]
    with open(out_dir / "step.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    lines = ["# The whole controller step: Python, C called from Python, C driver", "",
             "Command: `mpc-casadi bench step`: a corridor with 4 walls, pedestrians walking "
             "through it, no anchor points; medians and p99 in microseconds; the driver "
             f"replays the C run's raw inputs {REPEAT} times. Every row: the Python and the "
             "C step, and the driver, commanded the same (checked).", "",
             "| N | pedestrians (seen, median) | Python step | C from Python | C in the driver "
             "| Python / driver |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['horizon']} | {r['pedestrians']} ({r['seen_median']}) | "
            f"{r['python_median_us']:.0f} / {r['python_p99_us']:.0f} | "
            f"{r['c_from_python_median_us']:.1f} / {r['c_from_python_p99_us']:.1f} | "
            f"{r['c_driver_median_us']:.1f} / {r['c_driver_p99_us']:.1f} | "
            f"{r['python_over_driver']:.0f}x |")
    lines += ["", f"Growth of the driver's median: {slope(by_n, 'horizon'):.2f} us per stage "
              f"of N (10 pedestrians), {slope(by_crowd, 'pedestrians'):.2f} us per pedestrian "
              "(N = 20); least squares over the rows."]
    (out_dir / "step.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines[4:]), flush=True)
