"""Benchmarks behind ``mpc-casadi bench KIND``.

Each kind is a module with ``main(out_dir: Path, quick: bool = False) -> None`` that writes
``out_dir/KIND.csv``, ``out_dir/KIND.md`` and plots.
"""

#: Benchmark kind -> module implementing it.
BENCHMARKS: dict[str, str] = {
    "accuracy": "mpc_casadi.bench.accuracy",
    "avoidance": "mpc_casadi.bench.avoidance",
    "campaign": "mpc_casadi.bench.campaign",
    "horizon": "mpc_casadi.bench.horizon",
    "perception": "mpc_casadi.bench.perception",
    "replan": "mpc_casadi.bench.replan",
    "replay": "mpc_casadi.bench.replay",
    "sensing": "mpc_casadi.bench.sensing",
    "step": "mpc_casadi.bench.step",
    "velocity": "mpc_casadi.bench.velocity",
}
