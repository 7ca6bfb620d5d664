"""``mpc-casadi reproduce``: a short version (one experiment) whose REPRODUCTION.md row is
checked against the summary.json of the same run (docs/reproduction.md)."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from mpc_casadi.cli import main
from mpc_casadi.reproduce.command import EXPERIMENTS, FILE, select
from mpc_casadi.reproduce.table import Claim, Row


def _row(text: str, key: str) -> list[str]:
    line = next(ln for ln in text.splitlines() if ln.startswith(f"| **{key}**"))
    return [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]


@pytest.fixture(scope="module")
def crossing(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce") / "out"
    status = main(["reproduce", "--out", str(out), "--only", "5.5"])
    return status, out


@pytest.mark.slow
def test_one_experiment_writes_its_row_figures_and_run(crossing):
    status, out = crossing
    assert status == 0
    figures = sorted(p.name for p in out.glob("fig_5_*.png"))
    assert figures == [f"fig_5_{n}_{'distance' if n == 25 else 'avoidance'}.png"
                       for n in range(19, 26)]
    text = (out / FILE).read_text()
    assert [ln for ln in text.splitlines() if ln.startswith("| **")] == [
        ln for ln in text.splitlines() if ln.startswith("| **5.5**")]  # one row, this one
    assert all(f"[{name}]({name})" in text for name in figures)


def test_the_row_says_what_the_summary_of_the_same_run_says(crossing):
    _, out = crossing
    summary = json.loads((out / "runs" / "crossing_anchor" / "summary.json").read_text())
    key, figures, _, thesis, ours, verdict = _row((out / FILE).read_text(), "5.5")
    assert "Fig. 5.19-5.25" in figures and "d_s = 0.5 m" in thesis  # the d_s of Fig. 5.25
    distance = summary["min_distance"][0]
    assert f"min centre distance {distance:.3f} m; collisions {summary['collisions']}" in ours
    assert f"goal reached: {summary['goal_reached']}" in ours
    kept = distance >= 0.5 and summary["collisions"] == 0 and summary["goal_reached"]
    if kept:
        assert verdict == "reproduced"
    else:
        assert verdict.startswith("differs: ")
    assert ours.count("(holds)") + ours.count("(does not hold)") == 3
    log = np.load(out / "runs" / "crossing_anchor" / "log.npz")
    cpu = log["loop_cpu_time"]  # each step's CPU time, beside its wall-clock loop time
    assert cpu.shape == log["loop_time"].shape == (summary["steps"],)
    assert np.all(np.isfinite(cpu)) and np.all(cpu >= 0) and cpu.sum() > 0


def test_an_unknown_experiment_is_one_line_naming_the_known_ones(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path / "o"), "--only", "5.9"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "'5.9'" in err and "5.6-held" in err
    assert not (tmp_path / "o").exists()


def test_a_folder_of_other_files_is_not_replaced(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    assert main(["reproduce", "--out", str(tmp_path), "--only", "5.5"]) == 2
    assert "holds 'notes.txt'" in capsys.readouterr().err
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_experiments_keep_the_thesis_order_and_distinct_keys():
    keys = [e.key for e in EXPERIMENTS]
    assert len(set(keys)) == len(keys)
    assert keys.index("5.3-a") < keys.index("5.5") < keys.index("5.6-held") < keys.index(
        "5.7-opposite")
    assert [e.key for e in select(["5.7-three", "5.3-a"])] == ["5.3-a", "5.7-three"]


def test_a_row_differs_with_the_reasons_of_the_claims_that_fail():
    ok = Claim("a", "1", True, "never shown")
    bad = Claim("b", "2", False, "because.")
    assert Row("k", "t", "f", "s", (ok,), ()).verdict == "reproduced"
    assert Row("k", "t", "f", "s", (ok, bad), ()).verdict == "differs: because."
