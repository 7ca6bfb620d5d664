"""The ``mpc-casadi`` command line (README, "Command line").

Exit status: 0 on success, 2 on bad input (one line on stderr naming the file, the key
and what was expected), 1 when a run stopped on an internal error (its log is kept).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import sys
from pathlib import Path

from tqdm import tqdm

from .base.errors import UserError
from .base.paths import default_bench_dir, default_run_dir
from .bench import BENCHMARKS
from .codegen import build, generate
from .codegen.generate import DRIVER, FUNCTION
from .report.output import prepare_dir, write_run
from .sim.adapters import build_controller, structure
from .sim.config import Scenario, load_scenario, load_scenario_or_controller, scenario_from_dict
from .sim.loop import run
from .solvers import registry


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage mistake is one line on stderr (and exit 2)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: {message} (see --help)\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="mpc-casadi", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    run = sub.add_parser("run", help="run a scenario in closed loop")
    run.add_argument("scenario", type=Path, help="scenario YAML file")
    run.add_argument("--out", type=Path, help="output folder (default: a new cache folder)")
    run.add_argument("--backend", help="override controller.backend: compiled or opti")
    run.add_argument("--cache-dir", type=Path,
                     help="folder of generated solvers (default: $MPC_CASADI_CODEGEN_CACHE "
                          "or the cache folder)")
    run.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    run.add_argument("--animate", action="store_true",
                     help="also write the run as an animation (animation.gif)")

    cg = sub.add_parser("codegen", help="generate and compile the MPC step to C, with a "
                                        "standalone real-time driver")
    cg.add_argument("config", type=Path,
                    help="scenario YAML, or a YAML with only a 'controller' mapping")
    cg.add_argument("--out", type=Path, required=True, help="folder to write to")

    bench = sub.add_parser("bench", help="run a benchmark")
    bench.add_argument("kind", help="benchmark kind: " + (", ".join(BENCHMARKS) or "none yet"))
    bench.add_argument("--out", type=Path, help="output folder (default: a new cache folder)")
    bench.add_argument("--quick", action="store_true", help="few sizes and steps (smoke test)")
    return p


def _with_backend(scenario: Scenario, backend: str | None, source: Path) -> Scenario:
    if backend is None:
        return scenario
    data = dataclasses.asdict(scenario)
    data["controller"]["backend"] = backend
    return scenario_from_dict(data, f"{source} (with --backend)")


def _progress(total: int):
    bar = tqdm(total=total, unit="step", file=sys.stderr, leave=False, disable=None)

    def update(k: int, _: int) -> None:
        bar.update(k - bar.n)

    return bar, update


def cmd_run(args) -> int:
    scenario = _with_backend(load_scenario(args.scenario), args.backend, args.scenario)
    out = prepare_dir(args.out or default_run_dir(scenario.name))
    controller = build_controller(scenario, cache_dir=args.cache_dir)
    steps = int(round(scenario.duration / scenario.controller.tau))
    bar, update = _progress(steps)
    try:
        result = run(scenario, controller, progress=update)
    finally:
        bar.close()
    summary = write_run(result, out, plots=not args.no_plots)
    if args.animate and result.steps:
        # matplotlib (a plotting backend) only when an animation is asked for
        from .report.avoidance_plots import animate_run

        animate_run(result, out / "animation.gif")
    print(f"{scenario.name}: {summary['steps']} steps, goal reached: {summary['goal_reached']}, "
          f"collisions: {summary['collisions']}, loop time median "
          f"{summary['loop_time_ms']['median']:.3f} ms")
    print(f"wrote {out}")
    if result.error:
        print(f"error: the run stopped early: {result.error} (log kept in {out})", file=sys.stderr)
        return 1
    return 0


def cmd_bench(args) -> int:
    if args.kind not in BENCHMARKS:
        known = ", ".join(BENCHMARKS) or "none"
        raise UserError(f"bench: unknown kind {args.kind!r}; expected one of: {known}")
    out = prepare_dir(args.out or default_bench_dir())
    importlib.import_module(BENCHMARKS[args.kind]).main(out, quick=args.quick)
    print(f"wrote {out}")
    return 0


def cmd_codegen(args) -> int:
    """Generate, compile and describe the solver folder of a scenario's controller."""
    s = structure(load_scenario_or_controller(args.config))
    reason = registry.codegen_unsupported(s)
    if reason:
        raise UserError(f"{args.config}: controller: {reason}")
    out = prepare_dir(args.out)
    gen = generate(s, out)
    build(gen, driver=True)
    for line in (
        f"generated the MPC step (N={s.horizon}, {s.n_slots} half-plane slots, {s.solver}, "
        f"{gen.layout} layout) in {gen.folder}",
        f"  C sources and header: {', '.join(gen.sources)}, {FUNCTION}.h",
        f"  shared library:       {gen.library}",
        f"  real-time driver:     {gen.folder / DRIVER} (try: --steps 1000 --rate 1000)",
        f"  rebuild anywhere:     see {gen.folder / 'README.md'} or run make",
    ):
        print(line)
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return {"run": cmd_run, "bench": cmd_bench, "codegen": cmd_codegen}[args.command](args)
    except UserError as err:
        print(f"mpc-casadi: {err}", file=sys.stderr)
        return 2
