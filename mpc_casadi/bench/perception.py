"""Benchmark of one perception pass (``mpc-casadi bench perception``).

A pass is what the simulator does per control step with ``sensor.mode: laser``: laser scan
(1000 beams by default), segmentation and convexification, tracking, line-constraint
selection, and the socially-compliant half-planes of every tracked pedestrian over the
horizon (N = 20). The world: a 16 m x 16 m room with a pillar, 10 pedestrians walking at
0.5-1.3 m/s and bouncing off the walls, the robot driving slowly through the middle; the
laser has 2 cm range noise and 2 % dropouts.

Writes ``perception.csv`` (``beams, pedestrians, stage, median_us, p99_us, runs,
tracked_fraction, median_cpu_us``: the fraction of the pedestrians within range - 1 m with
a track within 0.4 m, and the median process CPU time, which a shared machine disturbs
less than the wall-clock times),
``perception.md`` and ``perception.png`` (a scan of the last pass, and the time histogram).
The run counts only if the tracker follows most pedestrians in range (median fraction
>= 0.7 after the first 10 passes) and lines were found.
"""

from __future__ import annotations

import csv
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..perception import laser, pipeline, social, tracking
from ..report.perception_plots import plot_scan

HALF = 8.0
ROOM = np.array([[[-HALF, -HALF], [HALF, -HALF]], [[HALF, -HALF], [HALF, HALF]],
                 [[HALF, HALF], [-HALF, HALF]], [[-HALF, HALF], [-HALF, -HALF]],
                 [[3.0, 3.0], [4.0, 3.0]], [[4.0, 3.0], [4.0, 4.0]], [[4.0, 4.0], [3.0, 4.0]],
                 [[3.0, 4.0], [3.0, 3.0]]])


def _pedestrians(n: int, rng: np.random.Generator):
    pos = rng.uniform(-HALF + 1.5, HALF - 1.5, (n, 2))
    ang = rng.uniform(-np.pi, np.pi, n)
    vel = rng.uniform(0.5, 1.3, n)[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    return pos, vel


def _move(pos, vel, dt):
    pos = pos + dt * vel
    out = np.abs(pos) > HALF - 0.5
    vel = np.where(out, -vel, vel)
    return np.clip(pos, -HALF + 0.5, HALF - 0.5), vel


def _tracked_fraction(tracks, pos, pose, range_max) -> float:
    """Fraction of the pedestrians well within range that have a track within 0.4 m."""
    near = np.linalg.norm(pos - pose[:2], axis=1) < range_max - 1.0
    if not near.any():
        return np.nan
    if len(tracks) == 0:
        return 0.0
    d = np.linalg.norm(tracks[:, None, :2] - pos[None, near], axis=2)
    return float(np.mean(d.min(axis=0) < 0.4))


def time_passes(beams: int, pedestrians: int, steps: int, seed: int = 0, horizon: int = 20,
                tau: float = 0.2):
    """Per-pass times [s] (total, and the scan alone) and the last pass."""
    spec = laser.LaserSpec(resolution_deg=360.0 / beams, noise_std=0.02, dropout=0.02)
    params = pipeline.PerceptionParams(laser=spec)
    ps = social.PersonalSpace()
    rng = np.random.default_rng(seed)
    pos, vel = _pedestrians(pedestrians, rng)
    state = tracking.TrackerState.empty()
    totals, scans, cpu_totals, cpu_scans, tracked = [], [], [], [], []
    steps_ahead = np.arange(horizon + 1)[:, None] * tau
    out = None
    for k in range(steps):
        pose = np.array([-4.0 + 0.04 * k % 8.0, -1.0, 0.3])
        p = pose[:2] + 0.2 * np.array([np.cos(pose[2]), np.sin(pose[2])])
        circles = np.column_stack([pos, np.full(len(pos), 0.3)])
        robot_pred = p + steps_ahead * np.array([0.2, 0.0])
        robot_vel = np.tile([0.2, 0.0], (horizon + 1, 1))
        t0, c0 = time.perf_counter(), time.process_time()
        out, state = pipeline.perceive(params, state, pose, p, tau, ROOM, circles, rng)
        obs = out.obstacles
        centres = obs[:, None, :2] + steps_ahead[None] * obs[:, None, 2:4]
        social.social_half_planes(centres, obs[:, 2:4], robot_pred, robot_vel, obs[:, 4],
                                  obs[:, 4] + 0.6, ps)
        t1, c1 = time.perf_counter(), time.process_time()
        laser.scan(spec, pose, ROOM, circles, rng)
        t2, c2 = time.perf_counter(), time.process_time()
        totals.append(t1 - t0)
        scans.append(t2 - t1)
        cpu_totals.append(c1 - c0)
        cpu_scans.append(c2 - c1)
        tracked.append(_tracked_fraction(out.obstacles, pos, pose, spec.range_max))
        pos, vel = _move(pos, vel, tau)
    warm = min(10, steps // 2)
    tracked = np.array(tracked[warm:])
    # Count only passes that did their job: most pedestrians in range tracked, lines found.
    if np.nanmedian(tracked) < 0.7 or len(out.lines.l) == 0:
        raise RuntimeError(f"perception failed: median {np.nanmedian(tracked):.2f} of the "
                           "pedestrians in range tracked")
    times = {"total": (np.array(totals[warm:]), np.array(cpu_totals[warm:])),
             "scan": (np.array(scans[warm:]), np.array(cpu_scans[warm:]))}
    return times, out, circles, float(np.nanmedian(tracked))


def main(out_dir: Path, quick: bool = False) -> None:
    out_dir = Path(out_dir)
    cases = [(1000, 10)] if quick else [(360, 10), (1000, 10), (1091, 10), (1000, 20)]
    steps = 40 if quick else 600
    rows, last = [], None
    for beams, peds in cases:
        times, out, circles, fraction = time_passes(beams, peds, steps)
        if (beams, peds) == (1000, 10):
            last = (out, circles)
        for stage, (wall, cpu) in times.items():
            rows.append({"beams": beams, "pedestrians": peds, "stage": stage,
                         "median_us": round(float(np.median(wall)) * 1e6, 1),
                         "p99_us": round(float(np.percentile(wall, 99)) * 1e6, 1),
                         "runs": len(wall), "tracked_fraction": round(fraction, 3),
                         "median_cpu_us": round(float(np.median(cpu)) * 1e6, 1)})
    with open(out_dir / "perception.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    lines = ["| beams | pedestrians | stage | median [us] | p99 [us] | runs | tracked | "
             "median CPU [us] |", "|---:|---:|---|---:|---:|---:|---:|---:|"]
    lines += [f"| {r['beams']} | {r['pedestrians']} | {r['stage']} | {r['median_us']} | "
              f"{r['p99_us']} | {r['runs']} | {r['tracked_fraction']} | "
              f"{r['median_cpu_us']} |" for r in rows]
    (out_dir / "perception.md").write_text(
        "One perception pass (scan, segmentation, tracking, lines, social half-planes for "
        "N = 20); target: median < 2000 us for 1000 beams and 10 pedestrians. 'tracked': median "
        "fraction of the pedestrians in range with a track within 0.4 m; CPU: process time "
        "(less disturbed by other load than the wall-clock columns).\n\n"
        + "\n".join(lines) + "\n")
    if last is not None:
        ax = plot_scan(last[0], ROOM, truth=last[1])
        ax.figure.savefig(out_dir / "perception.png", dpi=110)
        plt.close(ax.figure)
    print((out_dir / "perception.md").read_text())
