"""``mpc-casadi bench velocity --quick``: the files it promises, and bounds its rows must meet."""

from __future__ import annotations

import csv

import pytest

from mpc_casadi.cli import main

SPEC_COLUMNS = ["formulation", "solver", "N", "median_us", "p99_us", "max_speed_ratio",
                "max_wheel_ratio", "tracking_rmse"]


@pytest.mark.slow
def test_quick_velocity_benchmark(tmp_path):
    out = tmp_path / "bench"
    assert main(["bench", "velocity", "--quick", "--out", str(out)]) == 0
    with open(out / "velocity.csv") as f:
        rows = list(csv.DictReader(f))
    assert set(SPEC_COLUMNS + ["time_to_goal"]) <= set(rows[0])
    kinds = {(r["formulation"], r["solver"], r["backend"]) for r in rows}
    for needed in [("linear", "daqp", "opti"), ("quadratic", "ipopt", "opti"),
                   ("quadratic", "sqpmethod", "compiled"), ("quadratic", "superscs", "opti"),
                   ("polygon-8", "daqp", "opti"), ("both", "sqpmethod", "opti")]:
        assert needed in kinds
    for r in rows:
        if int(r["failures"]) < int(r["steps"]):
            assert float(r["median_us"]) > 0
        assert float(r["max_wheel_ratio_cmd"]) <= 1 + 1e-6  # the safety layer always holds
        if r["formulation"] in ("linear", "both"):
            assert float(r["max_wheel_ratio"]) <= 1 + 1e-6
        if r["formulation"].startswith(("quadratic", "polygon", "both")):
            assert float(r["max_speed_ratio"]) <= 1 + 1e-5
    with open(out / "velocity_ratio.csv") as f:
        ratios = list(csv.DictReader(f))
    assert {r["quadratic_solver"] for r in ratios} == {"ipopt", "sqpmethod", "superscs"}
    assert all(float(r["ratio_p10"]) <= float(r["ratio_median"]) <= float(r["ratio_p90"])
               for r in ratios)
    assert "| formulation | solver |" in (out / "velocity.md").read_text()
    pngs = {p.name for p in out.glob("*.png")}
    for name in ("velocity_thesis_5_3_wall.png", "wheel_speeds_thesis_5_3_wall.png",
                 "loop_time_thesis_5_3_wall.png", "ratio_vs_N.png", "loop_time_vs_N.png"):
        assert name in pngs
