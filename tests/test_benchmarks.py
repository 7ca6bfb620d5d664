"""The developers' benchmarks (benchmarks/, not `mpc-casadi bench` kinds) run as their
docstrings say, on few scenes, and report what they claim: the compiled anchor-point
generator agrees with the Python one bit for bit, times come out ordered (median <= p99
<= max) and every case is reported. Their numbers are quoted in docs/anchor_points.md
and docs/ros2.md; speed is not asserted here."""

from __future__ import annotations

import csv
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def bench(name: str, *args: str, timeout: float = 300) -> list[str]:
    """``python -m benchmarks.NAME ARGS`` from the repository root: its stdout lines."""
    done = subprocess.run([sys.executable, "-m", f"benchmarks.{name}", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout, env=os.environ)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout.splitlines()


def ordered(line: str, unit: str = "ms") -> list[float]:
    """The median, p99 and max of a printed line, checked finite, positive and ordered."""
    values = [float(v) for v in re.findall(rf"(?:median|p99|max) ([0-9.]+) {unit}", line)]
    assert len(values) >= 2, line
    assert 0 < values[0] <= values[1] <= values[-1] < 1e4, line
    return values


def test_anchor_generator_times_every_call_of_every_scene():
    out = bench("anchor_generator", "--scenes", "3", "--repeats", "2", "--obstacles", "4",
                "--points", "150")
    head = re.match(r"4 obstacles \(all on a collision course\), 150-point reference, "
                    r"(\d+) calls over 3 scenes \(mean ([0-9.]+) obstacles avoided", out[0])
    assert head and int(head.group(1)) == 6 and float(head.group(2)) > 0, out[0]
    ordered(out[1])  # wall time
    assert out[2].startswith("CPU time:") and float(re.search(r"median ([0-9.]+)",
                                                              out[2]).group(1)) > 0


@pytest.mark.slow
def test_anchor_c_finds_the_compiled_generator_bit_for_bit_the_python_one():
    out = bench("anchor_c", "--scenes", "30", "--repeats", "1", "--obstacles", "6",
                "--points", "200")
    line = next(ln for ln in out if ln.startswith("30 scenes"))
    found = re.search(r"(\d+) avoidances: the same decisions in every scene, (\d+) bit for "
                      r"bit, points within ([0-9.e+-]+) m", line)
    assert found, line
    assert int(found.group(1)) > 0  # somebody was avoided
    assert int(found.group(2)) == 30 and float(found.group(3)) == 0.0
    python = next(ln for ln in out if ln.startswith("python:"))
    c = next(ln for ln in out if ln.startswith("c (called from Python):"))
    ordered(python, "us"), ordered(c, "us")
    assert re.search(r"ratio of medians: [0-9.]+x", out[-1])


@pytest.mark.slow
def test_anchor_closed_loop_reports_both_generators_on_the_same_steps():
    pytest.importorskip("rvo2", reason="needs the 'crowds' extra (ORCA pedestrians)")
    out = bench("anchor_closed_loop", "--seeds", "1", "--repeats", "1")
    steps = {}
    for name in ("python", "c"):
        mine = [ln for ln in out if ln.startswith(f"[{name}]")]
        steps[name] = int(re.search(r"seeds 1-1: (\d+) steps", mine[0]).group(1))
        ordered(next(ln for ln in mine if "closed loop (anchor_time)" in ln))
        ordered(next(ln for ln in mine if "replay (CPU" in ln))
    # the same episode with either generator: the same decisions, so the same steps
    assert steps["python"] == steps["c"] > 100


@pytest.mark.ros
@pytest.mark.slow
def test_ros_latency_writes_a_row_per_step_and_a_table_per_case(tmp_path):
    pytest.importorskip("rclpy", reason="needs the 'ros' extra: pip install -e '.[ros]'")
    bench("ros_latency", "--out", str(tmp_path), "--seconds", "4", "--repeats", "1",
          "--rates", "10", timeout=180)
    with open(tmp_path / "ros_latency.csv") as f:
        rows = list(csv.DictReader(f))
    for trigger in ("timer", "scan"):
        mine = [r for r in rows if r["trigger"] == trigger]
        assert len(mine) >= 10, trigger  # most of 40 scans led to a step
        latency = sorted(float(r["latency_ms"]) for r in mine)
        ours = sorted(float(r["ours_ms"]) for r in mine)
        assert 0 < latency[0] and latency[-1] < 1000
        # our step is part of the time from a scan's arrival to its command
        assert 0 < ours[len(ours) // 2] <= latency[len(latency) // 2]
    table = (tmp_path / "ros_latency.md").read_text().splitlines()
    assert [ln.split("|")[2].strip() for ln in table[2:]] == ["timer", "scan"]
