"""The anchor-point generator's cost per step in the closed loop, 10 pedestrians.

Runs episodes of a campaign (default ``campaigns/visible_orca_10.yaml``, variant
``anchor_plain``: circle crossing, 10 ORCA pedestrians who see the robot) and reports

* ``closed loop``: the generator's own timer (``anchor_time`` in the run's log) over every
  step of every episode, as the run measured it (the MPC, the pedestrians and the rest
  of the loop run in between);
* ``replay``: the same steps' inputs (T_ref, P, the seen obstacles, the walls) recorded
  and replayed through the generator, each timed ``--repeats`` times, the fastest kept
  (CPU time of this process): the generator's cost with the machine's noise taken out,
  and the worst steps named.

for each generator of ``--generators``: ``python`` (:func:`~mpc_casadi.anchor.
modify_trajectory`) and ``c`` (the compiled one of ``controller.step: c``,
``codegen/anchor.py``), one after the other in the same run, on the same episodes. Every
replayed answer of the compiled generator is checked to decide as the Python one (same
stop, avoided and rejected obstacles, T_new of the same length) before its time counts.
Each reports the median, p99 and max per step against the target: p99 under
``TARGET_P99_MS`` (1 ms) with 10 pedestrians.

Run from the repository root (the compiled solver and generator go to $MPC_CASADI_CACHE):

    python -m benchmarks.anchor_closed_loop [--seeds 8] [--repeats 5] [--campaign FILE]
        [--generators python c]

Times depend on the machine and its load; quote them with the command.
"""

from __future__ import annotations

import argparse
import contextlib
import time
from pathlib import Path

import numpy as np

from benchmarks.anchor_c import decisions
from mpc_casadi.anchor import loop as anchor_loop
from mpc_casadi.anchor import modify_trajectory
from mpc_casadi.campaign.spec import load_campaign
from mpc_casadi.codegen.anchor import compiled_anchor_generator
from mpc_casadi.sim.loop import run

CAMPAIGN = Path(__file__).resolve().parent.parent / "campaigns" / "visible_orca_10.yaml"

#: The generator's budget per closed-loop step with 10 pedestrians: p99 below this [ms].
TARGET_P99_MS = 1.0


@contextlib.contextmanager
def recording(inputs: list):
    """Every call of the generator in the closed loop appends its inputs to ``inputs``."""
    advance = anchor_loop.AnchorLoop.advance

    def recorded(self, p, seen, segments):
        inputs.append((self.t_ref, np.array(p), np.array(seen), np.array(segments),
                       self.params))
        return advance(self, p, seen, segments)

    anchor_loop.AnchorLoop.advance = recorded
    try:
        yield inputs
    finally:
        anchor_loop.AnchorLoop.advance = advance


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
    parser.add_argument("--generators", nargs="+", choices=("python", "c"),
                        default=["python", "c"])
    args = parser.parse_args()
    spec = load_campaign(args.campaign)
    generators = {"python": modify_trajectory}
    if "c" in args.generators:
        generators["c"] = compiled_anchor_generator()
    for name in args.generators:
        generate = generators[name]
        closed, inputs = [], []
        with recording(inputs):
            for seed in range(1, args.seeds + 1):
                result = run(spec.episode(seed, args.variant), anchor_generator=generate)
                closed.append(result.log["anchor_time"])
        closed_ms = 1e3 * np.concatenate(closed)
        replay = []
        for t_ref, p, seen, segments, params in inputs:
            best = np.inf
            for _ in range(args.repeats):
                start = time.process_time()
                res = generate(t_ref, p, seen, segments, params)
                best = min(best, time.process_time() - start)
            if name != "python" and decisions(res) != decisions(
                    modify_trajectory(t_ref, p, seen, segments, params)):
                raise SystemExit(f"the {name} generator decided otherwise than the Python "
                                 "one on a recorded step")
            replay.append(best)
        replay_ms = 1e3 * np.asarray(replay)
        worst = np.argsort(replay_ms)[-3:][::-1]
        print(f"[{name}] {args.campaign.name} ({args.variant}), seeds 1-{args.seeds}: "
              f"{len(closed_ms)} steps, up to {max(len(s) for _, _, s, _, _ in inputs)} "
              "pedestrians seen")
        print(f"[{name}] closed loop (anchor_time): {stats(closed_ms)}")
        print(f"[{name}] replay (CPU, fastest of {args.repeats}): {stats(replay_ms)}")
        print(f"[{name}] worst replayed steps: " + ", ".join(
            f"{replay_ms[i]:.3f} ms ({len(inputs[i][2])} seen, {len(inputs[i][0])}-point "
            "T_ref)" for i in worst))


if __name__ == "__main__":
    main()
