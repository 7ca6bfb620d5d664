"""The compiled anchor-point generator against the Python one: agreement and time per call.

Scenes of :mod:`benchmarks.anchor_generator` (a bent reference, pedestrians within the 10 m
sensor range, half of the scenes on a collision course, half in random directions, two
walls), with 0 to ``--obstacles`` pedestrians and 100 to ``--points`` samples. Each scene
goes through both generators; the answers are compared first (stop, avoided and rejected
pedestrians, partitions, kinds, merging indices, lengths of T_new and T_ref must be equal,
or the benchmark stops), then each is timed ``--repeats`` times, interleaved, the fastest
kept (CPU time of this process). Printed: how many scenes agree bit for bit, the largest
difference of any point, and the medians, p99 and max of both, with the ratio of medians.

    python -m benchmarks.anchor_c [--scenes 1000] [--repeats 5] [--obstacles 10]

Times depend on the machine and its load; quote them with the command.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from benchmarks.anchor_generator import scene
from mpc_casadi.anchor import AnchorParams, modify_trajectory
from mpc_casadi.anchor.algorithm import AVOIDANCE_POINTS
from mpc_casadi.codegen.anchor import compiled_anchor_generator

POINTS = (*AVOIDANCE_POINTS, "corners")


def decisions(res) -> tuple:
    return (res.stop, res.rejected, res.avoided, len(res.t_new), len(res.t_ref),
            res.merging_point is None,
            tuple((a.k_c, a.n_c, a.kind, a.ref_index) for a in res.avoidances))


def difference(a, b) -> float:
    """Largest difference of any point of two answers that decide alike [m]."""
    d = [np.abs(a.t_new - b.t_new).max(initial=0.0), np.abs(a.t_ref - b.t_ref).max(initial=0.0)]
    for x, y in zip(a.avoidances, b.avoidances, strict=True):
        d += [np.abs(getattr(x, n) - getattr(y, n)).max() for n in POINTS]
    return float(max(d))


def fastest(generate, args, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        start = time.process_time()
        generate(*args)
        best = min(best, time.process_time() - start)
    return best


def summary(name: str, us: np.ndarray) -> str:
    return (f"{name}: median {np.median(us):.1f} us  p99 {np.percentile(us, 99):.1f} us  "
            f"max {us.max():.1f} us")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--obstacles", type=int, default=10)
    parser.add_argument("--points", type=int, default=500)
    args = parser.parse_args()
    tau, speed = 0.2, 0.36
    params = AnchorParams(tau=tau, speed=speed, robot_radius=0.4, safety_distance=0.3,
                          point_offset=0.2)
    compiled = compiled_anchor_generator()
    rng = np.random.default_rng(0)
    walls = np.array([[[-20.0, -15.0], [60.0, -15.0]], [[-20.0, 60.0], [60.0, 60.0]]])
    identical, worst, avoided = 0, 0.0, 0
    t_py, t_c = [], []
    for i in range(args.scenes):
        ref, obs = scene(rng, int(rng.integers(0, args.obstacles + 1)),
                         int(rng.integers(100, args.points + 1)), tau, speed, i % 2 == 0)
        call = (ref, ref[0], obs, walls, params)
        py, c = modify_trajectory(*call), compiled(*call)
        if decisions(py) != decisions(c):
            raise SystemExit(f"scene {i}: the compiled generator decided otherwise")
        diff = difference(py, c)
        identical += diff == 0.0 and all(x.t_c == y.t_c and x.v_r == y.v_r
                                         for x, y in zip(py.avoidances, c.avoidances, strict=True))
        worst, avoided = max(worst, diff), avoided + len(py.avoidances)
        t_py.append(fastest(modify_trajectory, call, args.repeats))
        t_c.append(fastest(compiled, call, args.repeats))
    us_py, us_c = 1e6 * np.asarray(t_py), 1e6 * np.asarray(t_c)
    print(f"{args.scenes} scenes, 0-{args.obstacles} pedestrians, 100-{args.points}-point "
          f"references, {avoided} avoidances: the same decisions in every scene, "
          f"{identical} bit for bit, points within {worst:.1e} m")
    print(summary("python", us_py))
    print(summary("c (called from Python)", us_c))
    print(f"python / c, ratio of medians: {np.median(us_py) / np.median(us_c):.1f}x")


if __name__ == "__main__":
    main()
