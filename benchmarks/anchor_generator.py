"""Time per step of the anchor-point generator (Algorithm 2).

10 pedestrians within the 10 m sensor range, each on a collision course with a 500-point
reference (100 s at tau = 0.2 s); each scene is timed over many calls and the median and p99 of
all calls are printed. Run from the repository root:

    python -m benchmarks.anchor_generator [--scenes 50] [--repeats 40] [--random]

Times depend on the machine (and its load); quote them with the command.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from mpc_casadi.anchor import AnchorParams, modify_trajectory


def scene(rng: np.random.Generator, n_obs: int, n_points: int, tau: float, speed: float,
          colliding: bool = True):
    """A bent reference from the origin and pedestrians within 10 m: all on a collision
    course with it (``colliding``), or walking in random directions."""
    t = tau * np.arange(n_points)
    heading = np.pi / 4 + 0.3 * np.sin(t / 30.0)
    step = speed * tau * np.stack([np.cos(heading), np.sin(heading)], -1)
    ref = np.concatenate([[[0.0, 0.0]], np.cumsum(step[:-1], axis=0)])
    # Each pedestrian would meet the reference at one of its points at the same time
    # (every one is a potential collision), and is within the 10 m sensor range.
    pos, vel = np.empty((0, 2)), np.empty((0, 2))
    while len(pos) < n_obs:
        hit = rng.integers(10, 100, 4 * n_obs)
        angle = rng.uniform(0, 2 * np.pi, len(hit))
        v = rng.uniform(0.5, 1.2, len(hit))[:, None] * np.stack([np.cos(angle),
                                                                  np.sin(angle)], -1)
        p = ref[hit] - v * (tau * hit)[:, None]
        if not colliding:
            p = rng.uniform(-10, 10, (len(hit), 2))
        seen = np.hypot(p[:, 0], p[:, 1]) <= 10.0
        pos, vel = np.concatenate([pos, p[seen]]), np.concatenate([vel, v[seen]])
    pos, vel = pos[:n_obs], vel[:n_obs]
    obs = np.column_stack([pos, vel, rng.uniform(0.25, 0.35, n_obs)])
    return ref, obs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=50)
    parser.add_argument("--repeats", type=int, default=40)
    parser.add_argument("--obstacles", type=int, default=10)
    parser.add_argument("--points", type=int, default=500)
    parser.add_argument("--random", action="store_true",
                        help="pedestrians in random directions instead of all colliding")
    args = parser.parse_args()
    tau, speed = 0.2, 0.36
    params = AnchorParams(tau=tau, speed=speed, robot_radius=0.4, safety_distance=0.3,
                          point_offset=0.2)
    rng = np.random.default_rng(0)
    segments = np.array([[[-20.0, -15.0], [60.0, -15.0]], [[-20.0, 60.0], [60.0, 60.0]]])
    times, cpu_times, avoided = [], [], []
    for _ in range(args.scenes):
        ref, obs = scene(rng, args.obstacles, args.points, tau, speed, not args.random)
        result = modify_trajectory(ref, ref[0], obs, segments, params)
        assert np.all(np.isfinite(result.t_new)) and len(result.t_new) > 0
        avoided.append(len(result.avoided))
        for _ in range(args.repeats):
            start, cpu = time.perf_counter(), time.process_time()
            modify_trajectory(ref, ref[0], obs, segments, params)
            times.append(time.perf_counter() - start)
            cpu_times.append(time.process_time() - cpu)
    ms, cpu_ms = 1e3 * np.asarray(times), 1e3 * np.asarray(cpu_times)
    kind = "random directions" if args.random else "all on a collision course"
    print(f"{args.obstacles} obstacles ({kind}), {args.points}-point reference, "
          f"{len(ms)} calls over {args.scenes} scenes "
          f"(mean {np.mean(avoided):.1f} obstacles avoided per scene)")
    print(f"wall time: median {np.median(ms):.3f} ms  p99 {np.percentile(ms, 99):.3f} ms  "
          f"max {ms.max():.3f} ms")
    # CPU time of this process: what the call costs when the shared cores are busy.
    print(f"CPU time:  median {np.median(cpu_ms):.3f} ms  "
          f"p99 {np.percentile(cpu_ms, 99):.3f} ms")


if __name__ == "__main__":
    main()
