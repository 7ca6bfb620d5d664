"""Latency of the controller node: from a scan's arrival to the cmd_vel it causes
(docs/ros2.md, "Latency").

Run from the repository root, with the ``ros`` extra installed::

    python -m benchmarks.ros_latency --out DIR [--seconds 30] [--rates 10 20]

For each rate f (Hz) and each way of stepping (``timer``: the control timer's ticks;
``scan``: ``step_on_scan``, each scan's arrival) the laser corridor
(``scenarios/laser_corridor.yaml``: our segmentation, lines and tracker on every scan)
runs ``--repeats`` times with ``controller.tau = 1 / f`` as two processes, the two
console scripts, on the system clock: ``mpc-casadi-ros sim --clock wall`` (the robot: a
scan and odometry every period) and ``mpc-casadi-ros controller`` (its own timer at f,
not phase-locked to the scans, as on a robot: each run has its own phase between the
two, hence the repeats). The
controller's ``~/status`` says, for each step that was the first to use a scan, the time
from that scan's arrival in the node to the command's publication, the time spent in our
code (perception, anchor points and the MPC step), and the scan's transit (its stamp to
its arrival). Written: ``ros_latency.csv`` (one row per such step) and
``ros_latency.md`` (median and p99 per rate). Traffic stays on loopback.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "laser_corridor.yaml"
TOOL = Path(sys.executable).with_name("mpc-casadi-ros")
FIELDS = ("rate_hz", "trigger", "latency_ms", "ours_ms", "transit_ms", "perception_ms", "solve_ms")


#: How long the controller may take to configure and activate [s].
STARTUP_TIMEOUT = 120.0


def _files(rate: float, trigger: str, seconds: float, folder: Path) -> tuple[Path, Path]:
    """The scenario at ``rate`` and the controller's params file for it."""
    from mpc_casadi.ros.params import params_of_scenario
    from mpc_casadi.sim.config import load_scenario, scenario_from_dict

    data = dataclasses.asdict(load_scenario(SCENARIO))
    data["controller"]["tau"] = 1.0 / rate
    data["duration"] = seconds
    scenario = scenario_from_dict(json.loads(json.dumps(data)), "benchmark")
    scenario_file = folder / f"corridor_{rate:g}hz.yaml"
    scenario_file.write_text(yaml.safe_dump(json.loads(json.dumps(data))))
    params = params_of_scenario(scenario, use_sim_time=False)
    params["mpc_casadi_controller"]["ros__parameters"]["step_on_scan"] = trigger == "scan"
    params_file = folder / f"params_{rate:g}hz_{trigger}.yaml"
    params_file.write_text(yaml.safe_dump(params))
    return scenario_file, params_file


def measure(rate: float, trigger: str, seconds: float, folder: Path) -> list[dict]:
    """One run at ``rate`` stepped by ``trigger``: every step that was the first on its
    scan."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import String

    scenario_file, params_file = _files(rate, trigger, seconds, folder)
    ctrl = subprocess.Popen([str(TOOL), "controller", "--ros-args", "--params-file",
                             str(params_file)], stderr=subprocess.DEVNULL)
    rclpy.init()
    rows: list[dict] = []
    try:
        probe = rclpy.create_node("latency_probe")
        probe.create_subscription(String, "/mpc_casadi_controller/status",
                                  lambda m: rows.append(json.loads(m.data)), 1000)
        executor = SingleThreadedExecutor()
        executor.add_node(probe)
        # the controller configures (compiling its solver when the cache has none, 10 s or
        # more on a loaded machine) and activates: its first status says so
        deadline = time.monotonic() + STARTUP_TIMEOUT
        while not rows and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        if not rows:
            raise RuntimeError(f"the controller sent no status within {STARTUP_TIMEOUT:g} s")
        rows.clear()
        sim = subprocess.Popen([str(TOOL), "sim", str(scenario_file), "--clock", "wall"],
                               stderr=subprocess.DEVNULL)
        while sim.poll() is None:
            executor.spin_once(timeout_sec=0.1)
    finally:
        ctrl.send_signal(signal.SIGTERM)
        ctrl.wait(30)
        rclpy.try_shutdown()
    return [{"rate_hz": rate, "trigger": trigger, "latency_ms": r["latency_ms"],
             "ours_ms": r["perception_ms"] + r["solve_ms"], "transit_ms": r["transit_ms"],
             "perception_ms": r["perception_ms"], "solve_ms": r["solve_ms"]}
            for r in rows if r["latency_ms"] is not None and r["outcome"] != "HOLD"]


def table(rows: list[dict]) -> str:
    lines = ["| rate | stepped on | steps | scan arrival -> cmd_vel, median / p99 [ms] | our step, "
             "median / p99 [ms] | share in our step, median | scan transit, median [ms] |",
             "|---|---|---|---|---|---|---|"]
    for rate, trigger in dict.fromkeys((r["rate_hz"], r["trigger"]) for r in rows):
        sel = [r for r in rows if (r["rate_hz"], r["trigger"]) == (rate, trigger)]
        lat = np.array([r["latency_ms"] for r in sel])
        ours = np.array([r["ours_ms"] for r in sel])
        transit = np.array([r["transit_ms"] for r in sel])
        lines.append(f"| {rate:g} Hz | {trigger} | {len(sel)} | {np.median(lat):.1f} / "
                     f"{np.percentile(lat, 99):.1f} | {np.median(ours):.1f} / "
                     f"{np.percentile(ours, 99):.1f} | {np.median(ours / lat):.0%} | "
                     f"{np.median(transit):.2f} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="output folder (default: a new temp folder)")
    parser.add_argument("--seconds", type=float, default=15.0,
                        help="length of each run [s]")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each case")
    parser.add_argument("--rates", type=float, nargs="+", default=[10.0, 20.0],
                        help="controller rates [Hz]")
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="bench-ros-latency-"))
    out.mkdir(parents=True, exist_ok=True)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # loopback only
    os.environ["ROS_DOMAIN_ID"] = str(1 + os.getpid() % 200)  # a domain of its own
    os.environ["ROS_LOG_DIR"] = str(out / "ros_log")  # the nodes' log files, not ~/.ros
    rows = [row for rate in args.rates for trigger in ("timer", "scan")
            for _ in range(args.repeats) for row in measure(rate, trigger, args.seconds, out)]
    with open(out / "ros_latency.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    text = table(rows)
    (out / "ros_latency.md").write_text(text)
    print(text + f"written to {out}")


if __name__ == "__main__":
    main()
