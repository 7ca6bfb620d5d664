"""``mpc-casadi codegen`` and ``bench horizon`` from the command line."""

from __future__ import annotations

import csv
import subprocess

import pytest

from mpc_casadi.cli import main
from mpc_casadi.codegen.driver import parse_summary


@pytest.mark.slow
def test_codegen_writes_a_folder_whose_driver_runs(tmp_path, capsys):
    config = tmp_path / "c.yaml"
    config.write_text("controller: {horizon: 4, max_obstacle_constraints: 2}\n")
    out = tmp_path / "solver"
    assert main(["codegen", str(config), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert str(out) in printed and "N=4" in printed
    # the default (DAQP, positions layout): CasADi's C for the QP data, and the hot-start glue
    for name in ("mpc_qp.c", "hot_daqp.c", "mpc_step.h", "libmpc_step.so", "mpc_driver",
                 "README.md", "Makefile"):
        assert (out / name).is_file()
    assert "mpc_qp.c hot_daqp.c" in (out / "Makefile").read_text()
    run = subprocess.run([str(out / "mpc_driver"), "--steps", "50", "--rate", "0"],
                         check=True, capture_output=True, text=True)
    assert parse_summary(run.stdout)["failures"] == 0


@pytest.mark.parametrize("text,expected", [
    ("controller: {solver: ipopt}\n", "controller: solver 'ipopt' does not generate"),
    ("controller: {horizn: 3}\n", "controller.horizn: unknown key"),
    ("controller: {velocity_constraints: quadratic, solver: superscs}\n",
     "controller: solver 'superscs' does not generate self-contained C"),
    ("controller: {velocity_constraints: polygon, layout: positions}\n",
     "layout: 'positions' is a QP and holds only velocity_constraints linear or none"),
])
def test_codegen_bad_config_is_one_line_and_exit_2(tmp_path, capsys, text, expected):
    config = tmp_path / "c.yaml"
    config.write_text(text)
    assert main(["codegen", str(config), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert expected in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_run_backend_option_is_validated(tmp_path, capsys):
    scenario = tmp_path / "s.yaml"
    scenario.write_text("name: t\nduration: 0.4\nreference: {waypoints: [[0, 0], [1, 0]]}\n")
    assert main(["run", str(scenario), "--out", str(tmp_path / "o"), "--backend", "fast"]) == 2
    assert "controller.backend: Input should be 'compiled' or 'opti'" in capsys.readouterr().err


def test_run_compiled_then_reuses_the_cache(tmp_path, capsys):
    scenario = tmp_path / "s.yaml"
    scenario.write_text("name: t\nduration: 0.6\ncontroller: {horizon: 6}\n"
                        "reference: {waypoints: [[0, 0], [1, 0]]}\n")
    cache = tmp_path / "cache"
    args = ["run", str(scenario), "--no-plots", "--cache-dir", str(cache), "--out"]
    assert main([*args, str(tmp_path / "a")]) == 0
    assert "compiled the daqp solver for N=6" in capsys.readouterr().err
    assert main([*args, str(tmp_path / "b")]) == 0
    assert "(nothing compiled)" in capsys.readouterr().err


@pytest.mark.slow
def test_bench_horizon_quick_writes_csv_table_and_plot(tmp_path):
    assert main(["bench", "horizon", "--quick", "--out", str(tmp_path)]) == 0
    with open(tmp_path / "horizon.csv") as f:
        rows = list(csv.DictReader(f))
    assert {"backend", "solver", "N", "median_us", "p99_us", "steps"} <= set(rows[0])
    assert {r["backend"] for r in rows} >= {"compiled", "c-driver", "opti"}
    # solvers time their successful solves; the whole step is timed on every step
    assert all(int(r["steps"]) + int(r["failures"]) == 40 for r in rows
               if not r["backend"].startswith("step-"))
    steps = [r for r in rows if r["backend"].startswith("step-")]
    assert {r["backend"] for r in steps} == {"step-python", "step-c", "step-c-driver"}
    assert all(int(r["steps"]) == 40 and float(r["max_du0"]) <= 1e-9 for r in steps)
    assert (tmp_path / "horizon.md").read_text().startswith("# Loop time against horizon")
    assert (tmp_path / "horizon.png").stat().st_size > 0


@pytest.mark.slow
def test_bench_accuracy_quick_bounds_the_default_solver(tmp_path):
    assert main(["bench", "accuracy", "--quick", "--out", str(tmp_path)]) == 0
    with open(tmp_path / "accuracy.csv") as f:
        rows = list(csv.DictReader(f))
    default = [r for r in rows if r["backend"].startswith("compiled daqp")]
    assert len(default) == 4 and all(int(r["failures"]) == 0 for r in default)
    # refined on DAQP's working set: exact to rounding, active slacks included
    assert all(float(r["max_violation"]) <= 1e-9 for r in default)
    with open(tmp_path / "parity.csv") as f:
        (parity,) = csv.DictReader(f)
    assert int(parity["steps"]) == 20 and int(parity["failures"]) == 0
    assert float(parity["max_du0"]) <= 1e-6 and float(parity["max_violation"]) <= 1e-9
    text = (tmp_path / "accuracy.md").read_text()
    assert text.startswith("# Accuracy against IPOPT") and "## Compiled against" in text
