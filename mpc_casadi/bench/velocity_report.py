"""Markdown table and plots of ``mpc-casadi bench velocity`` (like thesis Fig. 5.2-5.18)."""

from __future__ import annotations

import math
import platform
from pathlib import Path

import casadi as ca
import matplotlib

matplotlib.use("Agg")  # files only

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..report.plots import plot_loop_time, plot_trajectory, plot_velocity  # noqa: E402

#: Label suffix of each backend of ``bench velocity``.
SUFFIX = {"opti": "", "function": " (fn)", "compiled": " (C)"}


def _fmt(v, digits=3) -> str:
    if isinstance(v, float):
        return "-" if math.isnan(v) else f"{v:.{digits}g}"
    return str(v)


def write_markdown(path: Path, rows: list[dict], ratios: list[dict], quick: bool) -> None:
    cols = ("formulation", "solver", "backend", "N", "median_us", "p99_us", "failures",
            "max_speed_ratio", "max_wheel_ratio", "max_wheel_ratio_cmd", "limited_steps",
            "tracking_rmse", "time_to_goal")
    lines = ["# Velocity constraints: quadratic against linear (thesis 5.3-5.4)", "",
             f"Command: `mpc-casadi bench velocity{' --quick' if quick else ''}`; casadi "
             f"{ca.__version__}, {platform.machine()}, {platform.python_version()}. Loop time: "
             "the controller step, over accepted solutions only (`failures` are not timed). "
             "`max_wheel_ratio`: what the optimiser asked for; `_cmd`: after the controller's "
             "safety layer.", ""]
    for scenario in dict.fromkeys(r["scenario"] for r in rows):
        lines += [f"## {scenario}", "", "| " + " | ".join(cols) + " |",
                  "|" + "---|" * len(cols)]
        for r in rows:
            if r["scenario"] == scenario:
                lines.append("| " + " | ".join(_fmt(r[c]) for c in cols) + " |")
        lines.append("")
    lines += ["## Loop-time ratio quadratic / linear, same problems, one run per N", "",
              "Wall scenario, linear constraints (DAQP) driving the loop; every step also "
              "solved by each quadratic solver. Ratio per step; median and 10-90 % spread.", "",
              "| backend | quadratic solver | N | steps | ratio median | p10 | p90 | "
              "quadratic median us | linear median us |", "|---|---|---|---|---|---|---|---|---|"]
    for r in ratios:
        lines.append("| " + " | ".join(_fmt(r[c]) for c in (
            "backend", "quadratic_solver", "N", "steps", "ratio_median", "ratio_p10",
            "ratio_p90", "quadratic_median_us", "linear_median_us")) + " |")
    Path(path).write_text("\n".join(lines) + "\n")


def _grid(count: int):
    cols = min(4, count)
    rows = math.ceil(count / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.0 * rows), squeeze=False)
    for ax in axes.ravel()[count:]:
        ax.set_visible(False)
    return fig, axes.ravel()


def _save(fig, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _wheels(result, asked, ax) -> None:
    """Wheel speeds the optimiser asked for (``asked`` (steps, 2), NaN where it failed), and
    the ones commanded, against the bounds."""
    rob, log = result.scenario.robot, result.log
    asked = asked[: result.steps]
    t = log["t"][: len(asked)]
    ax.plot(t, asked[:, 1], color="tab:blue", lw=0.8, alpha=0.5, label="$\\omega_L$ asked")
    ax.plot(t, asked[:, 0], color="tab:orange", lw=0.8, alpha=0.5, label="$\\omega_R$ asked")
    ax.plot(log["t"], log["wheels_cmd"][:, 1], color="tab:blue", label="$\\omega_L$ sent")
    ax.plot(log["t"], log["wheels_cmd"][:, 0], color="tab:orange", label="$\\omega_R$ sent")
    for b in (rob.v_max / rob.wheel_radius, rob.v_min / rob.wheel_radius):
        ax.axhline(b, color="tab:purple", ls="--", lw=1)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("wheel speed [rad/s]")


def write_plots(out_dir: Path, rows: list[dict], ratios: list[dict], kept: dict,
                plot_n: int) -> list[Path]:
    out_dir = Path(out_dir)
    paths = []
    for scenario in dict.fromkeys(k[0] for k in kept):
        items = [(label, v) for (s, label), v in kept.items() if s == scenario]
        for kind in ("velocity", "wheel_speeds", "loop_time"):
            fig, axes = _grid(len(items))
            for ax, (label, (result, asked)) in zip(axes, items, strict=False):
                if kind == "velocity":
                    plot_velocity(result, ax)
                elif kind == "wheel_speeds":
                    _wheels(result, asked, ax)
                else:
                    plot_loop_time(result, ax)
                ax.set_title(label, fontsize="small")
                if ax.get_legend() is not None and ax is not axes[0]:
                    ax.get_legend().remove()
            axes[0].legend(fontsize="x-small")
            fig.suptitle(f"{scenario}, N = {plot_n}: {kind.replace('_', ' ')}")
            path = out_dir / f"{kind}_{scenario}.png"
            _save(fig, path)
            paths.append(path)
        ax = plot_trajectory(items[0][1][0])  # its "robot centre" is the first case's
        for label, (result, _) in items:
            ax.plot(result.log["pose"][:, 0], result.log["pose"][:, 1], lw=0.8, label=label)
        ax.set_title(f"{scenario}, N = {plot_n}: robot centre per case (Fig. 5.2-5.3)")
        ax.legend(fontsize="x-small")
        path = out_dir / f"trajectory_{scenario}.png"
        _save(ax.figure, path)
        paths.append(path)

    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    fig, axes = plt.subplots(1, len(scenarios), figsize=(6.5 * len(scenarios), 4.5),
                             squeeze=False)
    for ax, scenario in zip(axes.ravel(), scenarios, strict=True):
        labels = dict.fromkeys((r["formulation"], r["solver"], r["backend"]) for r in rows
                               if r["scenario"] == scenario)
        for f, s, b in labels:
            sel = [r for r in rows if r["scenario"] == scenario and
                   (r["formulation"], r["solver"], r["backend"]) == (f, s, b)]
            ax.semilogy([r["N"] for r in sel], [r["median_us"] / 1e3 for r in sel], "o-",
                        ms=3, label=f"{f} / {s}{SUFFIX[b]}")
        ax.set_xlabel("N")
        ax.set_ylabel("median loop time [ms]")
        ax.set_title(scenario)
    axes.ravel()[0].legend(fontsize="x-small", ncol=2)
    path = out_dir / "loop_time_vs_N.png"
    _save(fig, path)
    paths.append(path)

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for key in dict.fromkeys((r["backend"], r["quadratic_solver"]) for r in ratios):
        sel = [r for r in ratios if (r["backend"], r["quadratic_solver"]) == key]
        n = np.array([r["N"] for r in sel])
        med = np.array([r["ratio_median"] for r in sel])
        err = np.abs(np.array([[r["ratio_p10"] for r in sel], [r["ratio_p90"] for r in sel]])
                     - med)
        ax.errorbar(n, med, yerr=err, fmt="o-", capsize=3,
                    label=f"{key[1]} / daqp{SUFFIX[key[0]]}")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_yscale("log")
    ax.set_xlabel("N")
    ax.set_ylabel("loop-time ratio quadratic / linear")
    ax.set_title("same problems, per step: median, 10-90 %")
    ax.legend(fontsize="small")
    path = out_dir / "ratio_vs_N.png"
    _save(fig, path)
    paths.append(path)
    return paths
