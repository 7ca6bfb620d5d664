"""``bench horizon``'s same-run ratio lines (speedups) and its exchange files with acados."""

from __future__ import annotations

import numpy as np

from mpc_casadi.bench.acados_replay import load_calls, save_calls
from mpc_casadi.bench.horizon import Row, speedups
from mpc_casadi.bench.problems import random_problem
from mpc_casadi.problem.structure import MpcSettings


def _cell(rows):
    return {(r.backend, r.solver, r.layout, r.N): r for r in rows}


def test_a_ratio_line_per_peer_and_our_row_present():
    rows = [Row("compiled", "daqp", "positions", 10, 20.0, 30.0, 100, 0, 0.0),
            Row("step-c", "daqp", "positions", 10, 50.0, 60.0, 100, 0, 0.0),
            Row("acados", "hpipm", "sqp_rti", 10, 130.0, 200.0, 100, 0, 1e-6),
            Row("do-mpc", "ipopt", "do-mpc", 10, 8000.0, 9000.0, 100, 0, 1e-3),
            Row("acados", "hpipm", "sqp_rti", 20, float("nan"), float("nan"), 0, 100, 0.0)]
    lines = [ln for ln in speedups(_cell(rows), [10, 20]) if ln.startswith("- ")]
    assert "- acados (HPIPM, SQP_RTI) median / compiled daqp (positions) median: N=10: 6.5x" \
        in lines
    assert "- acados (HPIPM, SQP_RTI) median / step-c daqp (positions) median: N=10: 2.6x" \
        in lines
    assert "- do-mpc (IPOPT) median / compiled daqp (positions) median: N=10: 400x" in lines
    assert len(lines) == 4  # no c-driver row, no acados-call row, N=20 failed: no ratio
    assert speedups(_cell(rows[:2]), [10]) == []


def test_recorded_steps_survive_the_exchange_file(tmp_path):
    settings = [MpcSettings(), MpcSettings(tau=0.1)]
    calls = [(s, random_problem(seed, 6, 3, seed == 1, False)) for seed, s in
             enumerate(settings)]
    save_calls(tmp_path / "steps.npz", calls)
    back = load_calls(tmp_path / "steps.npz")
    assert [s for s, _ in back] == settings
    for (_, a), (_, b) in zip(calls, back, strict=True):
        for field in ("xi0", "ref", "theta", "u_last", "h", "l", "dl"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
