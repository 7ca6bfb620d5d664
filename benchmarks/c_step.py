"""The closed-loop controller step in Python and in C, side by side.

A corridor with 4 wall segments and 10 pedestrians walking through it (all within the
10 m sensor range, so the obstacles and walls are there every step), run once with
``controller.step: python`` and once with ``controller.step: c`` at each N; the loop
time of ``mpc-casadi run`` is the controller step (no anchor points here: nothing but
the step is timed), called from Python. Also checks the two runs command the same.

    python -m benchmarks.c_step [--steps 300] [--horizons 20 60]

Times depend on the machine and its load; quote them with the command.
"""

from __future__ import annotations

import argparse

import numpy as np

from mpc_casadi.sim.config import scenario_from_dict
from mpc_casadi.sim.loop import run


def scene(horizon: int, steps: int, step: str):
    walkers = [{"position": [3.0 + 0.9 * i, (-1.0) ** i * 0.6],
                "velocity": [-0.3 if i % 2 else 0.2, 0.05 * (-1) ** i], "radius": 0.25}
               for i in range(10)]
    return scenario_from_dict({
        "name": f"c_step_N{horizon}", "duration": steps * 0.2,
        "controller": {"horizon": horizon, "step": step},
        "reference": {"waypoints": [[0.0, 0.0], [30.0, 0.0]], "speed": 0.3},
        "obstacles": walkers,
        "map": {"segments": [[[-2.0, 1.6], [14.0, 1.6]], [[14.0, 1.6], [30.0, 1.6]],
                             [[-2.0, -1.6], [14.0, -1.6]], [[14.0, -1.6], [30.0, -1.6]]]},
    }, "benchmarks/c_step.py")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--horizons", type=int, nargs="+", default=[20, 60])
    args = parser.parse_args()
    for n in args.horizons:
        logs = {}
        for step in ("python", "c"):
            result = run(scene(n, args.steps, step))
            assert result.error is None, result.error
            logs[step] = result.log
        us = {k: 1e6 * v["loop_time"] for k, v in logs.items()}
        du = np.max(np.abs(logs["python"]["u"] - logs["c"]["u"]))
        seen = int(np.median(logs["c"]["visible"].sum(axis=1)))
        print(f"N={n}: {len(us['c'])} steps, median {seen} pedestrians seen, 4 walls; "
              f"max |u_python - u_c| = {du:.1e} m/s")
        for k in ("python", "c"):
            print(f"  step {k:6s}: median {np.median(us[k]):8.1f} us  "
                  f"p99 {np.percentile(us[k], 99):8.1f} us")
        print(f"  ratio of medians python/c: {np.median(us['python']) / np.median(us['c']):.1f}")


if __name__ == "__main__":
    main()
