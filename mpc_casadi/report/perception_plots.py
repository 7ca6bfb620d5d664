"""Plots of perception: a scan over the map, and personal-space contours (Fig. 3.8).

Each function takes an optional Axes and returns it; none calls ``plt.show()``.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: no display is assumed anywhere this runs

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from ..perception import social  # noqa: E402
from ..perception.pipeline import Perception  # noqa: E402


def _axes(ax: Axes | None, figsize=(7, 7)) -> Axes:
    if ax is None:
        _, ax = plt.subplots(figsize=figsize)
    return ax


def plot_scan(perception: Perception, map_segments=None, ax: Axes | None = None,
              line_length: float = 3.0, truth=None) -> Axes:
    """Scan returns, convex chains, chosen constraint lines and tracks over the map.

    map_segments (m, 2, 2): the true walls; truth (k, 3) [x, y, r]: true pedestrians
    (dashed), for comparison with the tracks (solid, with velocity arrows).
    """
    ax = _axes(ax)
    sc = perception.scan
    for a, b in np.asarray(map_segments if map_segments is not None else [],
                           dtype=float).reshape(-1, 2, 2):
        ax.plot([a[0], b[0]], [a[1], b[1]], color="0.6", lw=4, zorder=1)
    pts = sc.points()
    ax.plot(pts[:, 0], pts[:, 1], ".", ms=2, color="tab:blue", label="scan returns", zorder=2)
    for i, chain in enumerate(perception.chains):
        ax.plot(chain[:, 0], chain[:, 1], "-o", ms=3, lw=1.5, color="tab:green",
                label="convex chains" if i == 0 else None, zorder=3)
    for i, (h, l) in enumerate(zip(perception.lines.h, perception.lines.l, strict=True)):
        foot = sc.origin + (l - h @ sc.origin) * h  # nearest point of the line to the robot
        t = np.array([-h[1], h[0]])
        ends = np.stack([foot - line_length * t, foot + line_length * t])
        ax.plot(ends[:, 0], ends[:, 1], "--", color="tab:red", lw=1.2,
                label="line constraints" if i == 0 else None, zorder=4)
    for k, (x, y, vx, vy, r) in enumerate(perception.obstacles):
        ax.add_patch(Circle((x, y), r, fill=False, color="tab:purple", lw=1.5,
                            label="tracks" if k == 0 else None, zorder=5))
        ax.arrow(x, y, vx, vy, width=0.02, color="tab:purple", length_includes_head=True)
    for k, (x, y, r) in enumerate(np.asarray(truth if truth is not None else [],
                                             dtype=float).reshape(-1, 3)):
        ax.add_patch(Circle((x, y), r, fill=False, ls=":", color="k",
                            label="pedestrians (truth)" if k == 0 else None, zorder=5))
    ax.plot(*sc.origin, "^", color="tab:orange", ms=10, label="robot", zorder=6)
    # Frame the returns, the tracks and at least 3 m around the robot.
    seen = np.vstack([pts[np.isfinite(pts[:, 0])], perception.obstacles[:, :2],
                      sc.origin - 3.0, sc.origin + 3.0])
    lo, hi = seen.min(axis=0) - 0.5, seen.max(axis=0) + 0.5
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("Laser scan, segmentation, line constraints and tracks")
    ax.legend(loc="upper right", fontsize=8)
    return ax


def plot_personal_space(ps: social.PersonalSpace | None = None, speed: float = 1.0,
                        ax: Axes | None = None, extent: float = 3.5) -> Axes:
    """Contours of the personal-space function of a pedestrian at the origin walking +y at
    ``speed`` (Fig. 3.8a), with the 0.01 boundary (Eq. 3.88) in bold."""
    ps = ps or social.PersonalSpace()
    ax = _axes(ax)
    g = np.linspace(-extent, extent, 301)
    xx, yy = np.meshgrid(g, g)
    pts = np.stack([xx, yy], axis=-1)
    vel = np.array([0.0, speed])
    val = social.value(ps, pts, [0.0, 0.0], vel, towards=(0.0, 1.0))
    cs = ax.contourf(xx, yy, val, levels=np.linspace(0.0, 1.0, 11), cmap="viridis")
    plt.colorbar(cs, ax=ax, label="PSf")
    b = social.boundary(ps, [0.0, 0.0], vel, towards=(0.0, 1.0))
    ax.plot(b[:, 0], b[:, 1], color="w", lw=2.5, label=f"boundary PSf = {social.BOUNDARY_VALUE}")
    ax.arrow(0, 0, 0, 0.8, width=0.04, color="tab:red", length_includes_head=True)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (pedestrian's right +)")
    ax.set_ylabel("y [m] (walking direction)")
    ax.set_title(f"Personal space, v = {speed:.2f} m/s, passing side: {ps.passing_side}")
    ax.legend(loc="lower right", fontsize=8)
    return ax


def save_scan_plots(result, out_dir) -> list[Path]:
    """``scan_closest.png`` and ``scan_last.png`` of a laser run (a
    :class:`mpc_casadi.sim.loop.RunResult` with perception snapshots)."""
    segs = np.asarray(result.scenario.map.segments, dtype=float).reshape(-1, 2, 2)
    paths = []
    for name, snap in result.perception.items():
        ax = plot_scan(snap.perception, segs, truth=snap.truth)
        ax.set_title(f"{result.scenario.name}: laser pass at t = {snap.t:.1f} s ({name})")
        path = Path(out_dir) / f"scan_{name}.png"
        ax.figure.tight_layout()
        ax.figure.savefig(path, dpi=110)
        plt.close(ax.figure)
        paths.append(path)
    return paths
