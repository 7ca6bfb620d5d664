"""Thesis 5.3-5.4 (Fig. 5.1-5.18, pp. 63-74): goal regulation past a wall at y = -1.5.

The thesis's setup: N = 15, Q = I, R = 5 I, S = 43 I (Eq. 5.3), tau = 0.2 s, v_max = 0.55
m/s, r_wheel = 0.36 m, d = 0.65 m, a wall at y = -1.5, two goals; the robot starts
moving at t = 9.1 s and reaches the final goal at t = 45 s (pp. 63-64). Its four runs
(p. 65-71), with IPOPT for CPLEX BARRIER and DAQP (a dual active-set QP) for CPLEX DUAL:

* quadratic ||v_P|| <= v_max + linear (acceleration and wall) constraints, BARRIER;
* quadratic only (no acceleration, no wall constraints), BARRIER;
* linear only (acceleration and wall, no velocity bound), BARRIER;
* the same, DUAL;

and, for Fig. 5.18, the wheel-speed constraints of Section 5.4 with the rest as in the
first run. Reconstructed: the goals (the text does not give them; Fig. 5.1 shows them) on
the shipped file's layout (the first where the wall's margin binds, the second beyond),
their x stretched by 1.96 so that the first run arrives at t = 45 s on the thesis's clock
(ours + 9.1 s), which then is no test of ours.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..control.controller import Outcome
from ..sim.loop import RunResult
from . import figures as fig
from .experiment import Done, Experiment
from .figures import FigurePlan
from .runs import Variant, asked_inputs, first_step, on_clock, until
from .table import Claim, Row

SHIPPED = "thesis_5_3_wall"
#: The thesis's robot starts moving at t = 9.1 s (p. 63): our t = 0.
START = 9.1
#: ... and reaches the final position at t = 45 s (p. 64).
ARRIVAL = 45.0
SHIPPED_GOALS = ((4.0, -0.6), (8.0, 0.5))
#: The shipped layout stretched in x so that the first run arrives at 45 s (above).
GOALS = ((7.84, -0.6), (15.68, 0.5))
#: The thesis's loop period [s].
PERIOD = 0.2
#: "Significantly" slower: at least this ratio.
SIGNIFICANT = 2.0
#: "Similar" loop times: within this factor of each other.
SIMILAR = 1.5
#: A loop time profile "exceeds" the period when this share of its steps do; fewer are
#: one-off preemptions on a shared machine.
OFTEN = 0.01


def _wall(label: str, velocity: str, acceleration: bool, wall: bool, solver: str,
          goals=GOALS) -> Variant:
    # The Python step in every run: their loop times compare the formulations, and the C
    # step covers the wheel-speed constraints alone.
    return Variant(label, SHIPPED, {
        "controller": {"horizon": 15, "S": 43.0, "velocity_constraints": velocity,
                       "acceleration_constraints": acceleration, "solver": solver,
                       "backend": "compiled" if solver == "daqp" else "opti",
                       "step": "python"},
        "avoidance": {"position_constraints": "plain" if wall else "none"},
        "reference": {"mode": "goals", "waypoints": [list(g) for g in goals]}})


QUADRATIC_LINEAR = _wall("wall_quadratic_linear", "quadratic", True, True, "ipopt")
QUADRATIC_ONLY = _wall("wall_quadratic_only", "quadratic", False, False, "ipopt")
LINEAR_BARRIER = _wall("wall_linear_barrier", "none", True, True, "ipopt")
LINEAR_DUAL = _wall("wall_linear_dual", "none", True, True, "daqp")
LINEAR_DUAL_SHIPPED = _wall("wall_linear_dual_shipped_goals", "none", True, True, "daqp",
                            SHIPPED_GOALS)
WHEELS = _wall("wall_wheels_dual", "linear", True, True, "daqp")
#: The first run again, every step's problem also solved by the other runs' solvers:
#: loop-time ratios on the same problems, in one run (its own loop times are not used).
SAME_PROBLEMS = Variant("wall_same_problems", SHIPPED, QUADRATIC_LINEAR.changes,
                        (QUADRATIC_ONLY, LINEAR_BARRIER, LINEAR_DUAL, WHEELS))

SETUP = ("N = 15, S = 43 I, Q = I, R = 5 I, tau = 0.2 s, v_max = 0.55 m/s, r_wheel = 0.36 m, "
         "d = 0.65 m, wall at y = -1.5 (thesis); goals "
         f"{GOALS[0]}, {GOALS[1]} and start (0, 0, 0) reconstructed; epsilon = 0.2 m, "
         "a_max = 0.5 m/s^2, robot radius 0.4 m chosen; our t = 0 is the thesis's t = 9.1 s")


def _ms(x: float | None) -> str:
    return "-" if x is None else f"{x:.1f} ms"


def reach(result: RunResult) -> float:
    """How far P can go within the horizon: N tau v_max [m]."""
    sc = result.scenario
    return sc.controller.horizon * sc.controller.tau * sc.robot.v_max


def goal_within_reach(result: RunResult) -> np.ndarray:
    """Steps (steps,) whose current goal is within :func:`reach` of P: the goal is "the
    goal considered in the current prediction horizon" and the horizon gets there."""
    goals = np.asarray(result.scenario.reference.waypoints, float)
    current = goals[np.minimum(result.log["goal_index"], len(goals) - 1)]
    return np.linalg.norm(result.log["p"] - current, axis=1) <= reach(result)


def near_goal_ratio(result: RunResult) -> tuple[float, int, int]:
    """Median CPU time of a step with the goal within reach over the median without, over
    the steps the MPC answered (a recovery or a fallback is another problem); and the
    counts."""
    solved = result.log["outcome"] == Outcome.SOLVED
    near = goal_within_reach(result)
    lt = result.log["loop_cpu_time"]
    a, b = lt[solved & near], lt[solved & ~near]
    if not len(a) or not len(b):
        return float("nan"), len(a), len(b)
    return float(np.median(a) / np.median(b)), len(a), len(b)


def same_problems(done: Mapping[str, Done], a: Variant, b: Variant) -> float:
    """Median over the steps of :data:`SAME_PROBLEMS` of a's solve time over b's, both on
    that step's problem (failed solves left out)."""
    log = done[SAME_PROBLEMS.label].result.log

    def times(v: Variant) -> np.ndarray:
        return log["shadow_time_" + ("driver" if v is QUADRATIC_LINEAR else v.label)]

    ta, tb = times(a), times(b)
    ok = np.isfinite(ta) & np.isfinite(tb)
    return float(np.median(ta[ok] / tb[ok])) if ok.any() else float("nan")


SAME = "solve time on the same problems, median ratio per step (one run)"


def _over_period(result: RunResult) -> int:
    """Steps whose CPU time exceeded the thesis's 0.2 s period."""
    return int(np.sum(result.log["loop_cpu_time"] > PERIOD))


def _times(d: Done) -> str:
    """A run's step times: CPU time, what the step costs, and the wall clock's loop time,
    which other jobs on a shared machine inflate."""
    cpu = d.result.log["loop_cpu_time"] * 1e3
    wall = d.summary["loop_time_ms"]
    return (f"CPU time per step median {np.median(cpu):.1f} ms, p99 "
            f"{np.percentile(cpu, 99):.1f} ms, max {cpu.max():.1f} ms; {_over_period(d.result)} "
            f"of {d.result.steps} steps over 0.2 s (loop time, wall clock: median "
            f"{_ms(wall['median'])}, p99 {_ms(wall['p99'])}, max {_ms(wall['max'])})")


def _speed_ratio(result: RunResult, u: np.ndarray) -> float:
    return float(np.linalg.norm(u, axis=1).max() / result.scenario.robot.v_max)


def _arrival(s: dict) -> str:
    return "never" if s["time_to_goal"] is None else f"t = {START + s['time_to_goal']:.1f} s"


def _figures(done: Done, first: int, label: str, asked: bool = False) -> list[FigurePlan]:
    """Trajectory to the first goal, to the final goal, velocity, loop time: Fig. 5.N..N+3."""
    r = on_clock(done.result, START)
    reached = first_step(r.log["goal_index"] >= 1, r.steps - 1)
    run = done.result.scenario.name
    return [
        FigurePlan(first, "trajectory_first_goal", f"{label}: to the first goal",
                   fig.trajectory(until(r, reached)), run, (6.5, 5.0)),
        FigurePlan(first + 1, "trajectory_final_goal", f"{label}: to the final goal",
                   fig.trajectory(r), run, (6.5, 5.0)),
        FigurePlan(first + 2, "velocity", f"{label}: velocity profile",
                   fig.velocity(r, asked), run,
                   counterpart="thesis clock; grey: the optimiser's ||u(k)||" if asked
                   else "thesis clock"),
        FigurePlan(first + 3, "loop_time", f"{label}: loop time", fig.loop_time(
            r, goal_within_reach(r)), run, counterpart="ms on a log scale against tau = "
            "0.2 s (the thesis: s, linear); wall clock and CPU time; shaded: the goal within "
            "the horizon's reach"),
    ]


def _quadratic_linear(done: Mapping[str, Done]) -> tuple[Row, list[FigurePlan]]:
    d = done[QUADRATIC_LINEAR.label]
    s = d.summary
    arrival = None if s["time_to_goal"] is None else START + s["time_to_goal"]
    speed = _speed_ratio(d.result, d.result.log["u"])
    slower = same_problems(done, QUADRATIC_LINEAR, WHEELS)
    same_solver = same_problems(done, QUADRATIC_LINEAR, LINEAR_BARRIER)
    claims = (
        Claim("\"the robot started moving at t = 9.1 s\" and \"reached the final position "
              "at t = 45 s\" (Fig. 5.1-5.3, pp. 63-64)",
              f"arrival at {_arrival(s)} (the goals were chosen for this: no test)",
              arrival is not None and abs(arrival - ARRIVAL) <= 0.5,
              "the reconstructed goals no longer give 45 s."),
        Claim("\"the constraint is correctly fulfilled\": ||v_P|| <= v_max (Fig. 5.4, p. 65)",
              f"max ||v_P|| = {speed:.3f} v_max", speed <= 1 + 1e-3,
              "||v_P|| exceeded v_max."),
        Claim("\"the computational time increases significantly with nonlinear "
              "constraints\" (Fig. 5.5, p. 65)",
              f"IPOPT in-process (casadi.Opti): {_times(d)}; {SAME}: "
              f"{slower:.0f} times DAQP (generated C, hot-started) with the wheel-speed "
              f"constraints (Fig. 5.18), {same_solver:.2f} times IPOPT without the "
              "quadratic constraint (Fig. 5.13)", slower >= SIGNIFICANT,
              "the quadratic run is not much slower than the linear one."),
        Claim("the wall at y = -1.5 is respected (p. 63)",
              f"min wall clearance {s['min_wall_clearance']:.3f} m",
              s["min_wall_clearance"] >= 0, "the robot touched the wall."),
    )
    row = Row("5.3-a", "quadratic + linear constraints, IPOPT for BARRIER",
              "Fig. 5.1-5.5, pp. 63-65", SETUP, claims, (d.result.scenario.name,))
    first = FigurePlan(1, "initial_situation", "initial situation, goals in green",
                       fig.trajectory(until(on_clock(d.result, START), 0)),
                       d.result.scenario.name, (6.5, 5.0))
    return row, [first, *_figures(d, 2, "quadratic + linear")]


def _quadratic_only(done: Mapping[str, Done]) -> tuple[Row, list[FigurePlan]]:
    d, full = done[QUADRATIC_ONLY.label], done[QUADRATIC_LINEAR.label]
    s, v_max = d.summary, d.result.scenario.robot.v_max
    first = float(np.linalg.norm(d.result.log["u"][0]) / v_max)
    boxed = float(np.linalg.norm(full.result.log["u"][0]) / v_max)
    over, steps = _over_period(d.result), d.result.steps
    cpu = d.result.log["loop_cpu_time"] * 1e3
    lower = same_problems(done, QUADRATIC_ONLY, QUADRATIC_LINEAR)
    claims = (
        Claim("\"due to the absence of velocity variation constraints, the robot started "
              "moving at the maximum allowed velocity\" (Fig. 5.8, p. 67)",
              f"first command ||v_P|| = {first:.3f} v_max (with acceleration constraints, "
              f"Fig. 5.4: {boxed:.3f} v_max)", first >= 0.9,
              "the first command is held below full speed."),
        Claim("the loop time \"exceeds the loop time limit of 0.2 s\" (Fig. 5.9, p. 67)",
              _times(d), over >= max(1, OFTEN * steps),
              f"Our IPOPT steps take {np.percentile(cpu, 99):.1f} ms of CPU (p99), far inside "
              "0.2 s: the thesis's CPLEX BARRIER in its ROS loop on a 2013 laptop was far "
              "slower."),
        Claim("\"it does not reach the levels obtained in the original simulation\" "
              "(Fig. 5.9 against Fig. 5.5, p. 67)",
              f"median {_ms(s['loop_time_ms']['median'])} against "
              f"{_ms(full.summary['loop_time_ms']['median'])} (Fig. 5.5); {SAME}: {lower:.2f}",
              lower < 1,
              "the run without linear constraints is not faster."),
    )
    row = Row("5.3-b", "quadratic constraints only, IPOPT for BARRIER",
              "Fig. 5.6-5.9, pp. 66-67", SETUP + "; no acceleration, no wall constraints",
              claims, (d.result.scenario.name,))
    return row, _figures(d, 6, "quadratic only", asked=True)


def _linear_barrier(done: Mapping[str, Done]) -> tuple[Row, list[FigurePlan]]:
    d, full = done[LINEAR_BARRIER.label], done[QUADRATIC_LINEAR.label]
    s = d.summary
    ratio = same_problems(done, LINEAR_BARRIER, QUADRATIC_LINEAR)
    claims = (
        Claim("\"the loop time profile has shown a behaviour similar to the one obtained in "
              "the original simulation case\" (Fig. 5.13, p. 70)",
              f"median {_ms(s['loop_time_ms']['median'])} against "
              f"{_ms(full.summary['loop_time_ms']['median'])} (Fig. 5.5); {SAME}: {ratio:.2f}",
              1 / SIMILAR <= ratio <= SIMILAR, "the loop times are not alike."),
        _goal_claim(d, "Fig. 5.10-5.11, pp. 68-69"),
    )
    row = Row("5.3-c", "linear constraints only, IPOPT for BARRIER",
              "Fig. 5.10-5.13, pp. 68-70", SETUP + "; acceleration and wall constraints, no "
              "velocity bound", claims, (d.result.scenario.name,))
    return row, _figures(d, 10, "linear only, IPOPT", asked=True)


def _goal_claim(d: Done, where: str, shipped: Done | None = None) -> Claim:
    s = d.summary
    ok = s["goal_reached"] and s["min_wall_clearance"] >= 0
    asked = _speed_ratio(d.result, asked_inputs(d.result))
    also = "" if shipped is None else (
        f"; with the shipped goals {SHIPPED_GOALS[0]}, {SHIPPED_GOALS[1]} the same run keeps "
        f"{shipped.summary['min_wall_clearance']:.3f} m off the wall")
    return Claim(
        f"the robot reaches both goals, clear of the wall ({where})",
        f"final goal: {_arrival(s)}; min wall clearance {s['min_wall_clearance']:.3f} m; "
        f"recovery steps {s['recoveries']}", ok,
        "Without a velocity bound the optimiser plans inputs the wheels cannot make (up to "
        f"{asked:.2f} v_max, turning at full speed); the command limiter slows them down "
        "along their own direction (docs/algorithm.md), and still the robot did not reach "
        f"the goal clear of the wall{also}.")


def _linear_dual(done: Mapping[str, Done]) -> tuple[Row, list[FigurePlan]]:
    d, shipped = done[LINEAR_DUAL.label], done[LINEAR_DUAL_SHIPPED.label]
    sent = _speed_ratio(d.result, d.result.log["u"])
    asked = _speed_ratio(d.result, asked_inputs(d.result))
    over = _over_period(d.result)
    claims = (
        Claim("\"the robot has exceeded the maximum allowed velocity due to the absence of "
              "constraints on it\" (Fig. 5.16, p. 72)",
              f"the optimiser asked up to {asked:.2f} v_max; the commands sent reached "
              f"{sent:.3f} v_max", sent > 1 + 1e-3,
              "Our command limiter keeps both wheels within their bounds (and with "
              "epsilon <= d/2 that bounds ||v_P|| by v_max, docs/algorithm.md), whatever "
              "the optimiser asks."),
        Claim("\"the loop time profile ... has not shown significant variation, except for "
              "one iteration that required 0.3 s instead of the default tau_s = 0.2 s\" "
              "(Fig. 5.17, p. 72)",
              _times(d), over <= max(1, OFTEN * d.result.steps),
              "more than one step exceeded 0.2 s."),
        _goal_claim(d, "Fig. 5.14-5.15, p. 71", shipped),
    )
    row = Row("5.3-d", "linear constraints only, DAQP for DUAL", "Fig. 5.14-5.17, pp. 71-72",
              SETUP + "; acceleration and wall constraints, no velocity bound", claims,
              (d.result.scenario.name, shipped.result.scenario.name))
    return row, _figures(d, 14, "linear only, DAQP", asked=True)


#: Fewer steps than this on either side make no median worth comparing.
FEW = 10
#: Loop times "rise" near the goal when their median there is at least this many times
#: the median elsewhere (a rise the thesis's plots would show).
RISE = 1.25


def _near_goal(done: Mapping[str, Done]) -> tuple[Row, list[FigurePlan]]:
    runs = {"quadratic + linear, IPOPT": QUADRATIC_LINEAR, "quadratic only, IPOPT":
            QUADRATIC_ONLY, "linear only, IPOPT": LINEAR_BARRIER, "linear only, DAQP":
            LINEAR_DUAL, "wheel speeds, DAQP": WHEELS}
    ratios = {name: near_goal_ratio(done[v.label].result) for name, v in runs.items()}
    usable = {name: r for name, (r, n, m) in ratios.items() if min(n, m) >= FEW}
    text = "; ".join(f"{name}: {r:.2f} ({n} near, {m} far)" if name in usable else
                     f"{name}: n/a ({n} near, {m} far)" for name, (r, n, m) in ratios.items())
    barrier = [r for name, r in usable.items() if "IPOPT" in name]
    dual = [r for name, r in usable.items() if "DAQP" in name]
    some = done[QUADRATIC_LINEAR.label].result
    rises = bool(barrier) and all(r >= RISE for r in barrier + dual)
    claims = (
        Claim("\"higher loop times occur when the robot is close to the goal considered in "
              "the current prediction horizon\" (Fig. 5.14 and 5.17, p. 73)",
              "median CPU time of a step with the goal within the horizon's reach (N tau "
              "v_max = "
              f"{reach(some):.2f} m) over the median without, steps the MPC answered: {text}",
              rises,
              f"Our steps are not slower with the goal within reach (ratios above; a rise "
              f"would be {RISE:g} or more): the rise is no property of this MPC problem; "
              "the thesis's CPLEX in its ROS loop cannot be run here to tell what caused "
              "it."),
        Claim("\"That effect is more evident in the cases where the BARRIER solver has been "
              "used\" (Fig. 5.2, 5.10 against 5.5, 5.9, 5.13, p. 73)",
              f"IPOPT mean ratio {np.mean(barrier) if barrier else float('nan'):.2f}, DAQP "
              f"{np.mean(dual) if dual else float('nan'):.2f}",
              rises and bool(dual) and float(np.mean(barrier)) > float(np.mean(dual)),
              "The DAQP runs rise as much." if rises else
              "With no rise there is none to be more evident."),
    )
    row = Row("5.3-e", "loop time near the current goal", "Fig. 5.5, 5.9, 5.13, 5.17, p. 73",
              SETUP + f"; runs with fewer than {FEW} steps on either side not compared",
              claims, tuple(v.label for v in runs.values()))
    return row, []


def _wheels(done: Mapping[str, Done]) -> tuple[Row, list[FigurePlan]]:
    d, plain = done[WHEELS.label], done[LINEAR_DUAL.label]
    s = d.summary
    ratio = same_problems(done, WHEELS, LINEAR_DUAL)
    claims = (
        Claim("the wheel-speed constraints (Eq. 5.10) \"have shown to behave correctly\" "
              "(Fig. 5.18, p. 74)",
              f"max |omega_wheel| = {s['max_wheel_speed_ratio']:.3f} of the bound v_max / "
              f"r_wheel; goal at {_arrival(s)}; min wall clearance "
              f"{s['min_wall_clearance']:.3f} m",
              s["max_wheel_speed_ratio"] <= 1 + 1e-6 and s["min_wall_clearance"] >= 0,
              "a wheel exceeded its bound."),
        Claim("\"Due to the linearity of these constraints, computational time is not "
              "affected\" (pp. 73-74)",
              f"median {_ms(s['loop_time_ms']['median'])} against "
              f"{_ms(plain.summary['loop_time_ms']['median'])} without them (Fig. 5.17); "
              f"{SAME}: {ratio:.2f}", ratio <= SIMILAR,
              "the wheel rows made the step much slower."),
    )
    row = Row("5.4", "linear wheel-speed constraints, DAQP", "Fig. 5.18, pp. 73-74",
              SETUP + "; wheel-speed, acceleration and wall constraints", claims,
              (d.result.scenario.name,))
    plan = FigurePlan(18, "wheel_speeds", "wheel speeds against their bounds",
                      fig.wheels(on_clock(d.result, START)), d.result.scenario.name,
                      counterpart="thesis clock")
    return row, [plan]


EXPERIMENTS = (
    Experiment("5.3-a", (QUADRATIC_LINEAR, SAME_PROBLEMS), _quadratic_linear),
    Experiment("5.3-b", (QUADRATIC_ONLY, QUADRATIC_LINEAR, SAME_PROBLEMS), _quadratic_only),
    Experiment("5.3-c", (LINEAR_BARRIER, QUADRATIC_LINEAR, SAME_PROBLEMS), _linear_barrier),
    Experiment("5.3-d", (LINEAR_DUAL, LINEAR_DUAL_SHIPPED), _linear_dual),
    Experiment("5.3-e", (QUADRATIC_LINEAR, QUADRATIC_ONLY, LINEAR_BARRIER, LINEAR_DUAL,
                         WHEELS), _near_goal),
    Experiment("5.4", (WHEELS, LINEAR_DUAL, SAME_PROBLEMS), _wheels),
)
