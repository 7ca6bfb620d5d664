"""The anchor-point generator's cost per step in the closed loop, 10 pedestrians.

Runs episodes of a campaign (default ``campaigns/visible_orca_10.yaml``, variant
``anchor_plain``: circle crossing, 10 ORCA pedestrians who see the robot) and reports

* ``closed loop``: the generator's own timer (``anchor_time`` in the run's log) over every
  step of every episode, as the run measured it (the MPC, the pedestrians and the rest
  of the loop run in between);
* ``replay``: the same steps' inputs (T_ref, P, the seen obstacles, the walls) recorded
  and replayed through :func:`~mpc_casadi.anchor.modify_trajectory`, each timed
  ``--repeats`` times, the fastest kept (CPU time of this process): the generator's cost
  with the machine's noise taken out, and the worst steps named.

Both report the median, p99 and max per step against the target: p99 under
``TARGET_P99_MS`` (1 ms) with 10 pedestrians.

Run from the repository root (the compiled solver goes to $MPC_CASADI_CACHE):

    python -m benchmarks.anchor_closed_loop [--seeds 8] [--repeats 5] [--campaign FILE]

Times depend on the machine and its load; quote them with the command.
"""

from __future__ import annotations

import argparse
import contextlib
import time
from pathlib import Path

import numpy as np

from mpc_casadi.anchor import loop as anchor_loop
from mpc_casadi.anchor import modify_trajectory
from mpc_casadi.campaign.spec import load_campaign
from mpc_casadi.sim.loop import run

CAMPAIGN = Path(__file__).resolve().parent.parent / "campaigns" / "visible_orca_10.yaml"

#: The generator's budget per closed-loop step with 10 pedestrians: p99 below this [ms].
TARGET_P99_MS = 1.0


@contextlib.contextmanager
def recording(inputs: list):
    """Every call of the generator in the closed loop appends its inputs to ``inputs``."""
    step = anchor_loop.AnchorLoop.step

    def recorded(self, p, seen, seen_index, segments):
        inputs.append((self.t_ref, np.array(p), np.array(seen), np.array(segments),
                       self.params))
        return step(self, p, seen, seen_index, segments)

    anchor_loop.AnchorLoop.step = recorded
    try:
        yield inputs
    finally:
        anchor_loop.AnchorLoop.step = step


def stats(ms: np.ndarray) -> str:
    p99 = np.percentile(ms, 99)
    verdict = "under" if p99 < TARGET_P99_MS else "OVER"
    return (f"median {np.median(ms):.3f} ms  p99 {p99:.3f} ms  max {ms.max():.3f} ms  "
            f"(p99 {verdict} the {TARGET_P99_MS:g} ms target)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--campaign", type=Path, default=CAMPAIGN)
    parser.add_argument("--variant", default="anchor_plain")
    parser.add_argument("--seeds", type=int, default=8, help="episodes (seeds 1..S)")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    spec = load_campaign(args.campaign)
    closed, inputs = [], []
    with recording(inputs):
        for seed in range(1, args.seeds + 1):
            result = run(spec.episode(seed, args.variant))
            closed.append(result.log["anchor_time"])
    closed_ms = 1e3 * np.concatenate(closed)
    replay = []
    for t_ref, p, seen, segments, params in inputs:
        best = np.inf
        for _ in range(args.repeats):
            start = time.process_time()
            modify_trajectory(t_ref, p, seen, segments, params)
            best = min(best, time.process_time() - start)
        replay.append(best)
    replay_ms = 1e3 * np.asarray(replay)
    worst = np.argsort(replay_ms)[-3:][::-1]
    print(f"{args.campaign.name} ({args.variant}), seeds 1-{args.seeds}: "
          f"{len(closed_ms)} steps, up to {max(len(s) for _, _, s, _, _ in inputs)} "
          "pedestrians seen")
    print(f"closed loop (anchor_time): {stats(closed_ms)}")
    print(f"replay (CPU, fastest of {args.repeats}): {stats(replay_ms)}")
    print("worst replayed steps: " + ", ".join(
        f"{replay_ms[i]:.3f} ms ({len(inputs[i][2])} seen, {len(inputs[i][0])}-point T_ref)"
        for i in worst))


if __name__ == "__main__":
    main()
