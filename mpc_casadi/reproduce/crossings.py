"""Thesis 5.5 and 5.7 (Fig. 5.19-5.25, 5.37-5.52, pp. 74-93): anchor-point avoidance of
one crossing pedestrian, of three, and of two from opposite sides, as the shipped files
run them (N = 20, S = 9.67 I, Eq. 5.11; obstacles of Eq. 5.13-5.15).

Reconstructed (each file says so): the reference (from (0, 0) at 45 degrees, 0.36 m/s);
the robot radius 0.4 m, the pedestrians' 0.3 m and the safety distance 0.3 m, so that our
d_s (centre to centre) is 1 m, the thesis's in Fig. 5.31-5.52; in 5.7 the robot's start,
moved along the same line so that the pedestrians of Eq. 5.14-5.15 meet it. Fig. 5.25 draws
d_s = 0.5 m: it is drawn beside ours, and the claim checked against it.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..bench.avoidance import final_path_error
from . import figures as fig
from .events import ON_PATH, avoiding, back_on_path, path_distance, span, spread, t
from .experiment import Done, Experiment
from .figures import FigurePlan
from .runs import Variant, first_step
from .table import Claim, Row

CROSSING = Variant("crossing_anchor", "thesis_5_5_crossing", {})
THREE = Variant("three_anchor", "thesis_5_7_three", {})
OPPOSITE = Variant("opposite_anchor", "thesis_5_7_opposite", {})
#: d_s the thesis draws: Fig. 5.25 (p. 78), and Fig. 5.31-5.52 [m].
THESIS_DS_5_5, THESIS_DS = 0.5, 1.0
SETUP = ("shipped file: N = 20, S = 9.67 I; reference from (0, 0) at 45 degrees, 0.36 m/s, "
         "robot 0.4 m, pedestrians 0.3 m, safety 0.3 m: our d_s = 1.0 m centre to centre "
         "(reconstructed); epsilon = 0.2 m, a_max = 0.5 m/s^2 chosen")


def snapshot(number: int, caption: str, done: Done, step: int) -> FigurePlan:
    return FigurePlan(number, "avoidance", caption, fig.avoidance(done.result, step),
                      done.result.scenario.name, (6.5, 6.5))


def distance_plan(number: int, done: Done, thesis_ds: float, others=()) -> FigurePlan:
    note = "" if thesis_ds == THESIS_DS else (
        f"the thesis's d_s = {thesis_ds:g} m drawn beside ours (1 m)")
    return FigurePlan(number, "distance", "distance robot-obstacle against d_s",
                      fig.distances(done.result, thesis_ds, others), done.result.scenario.name,
                      counterpart=note)


def distance_claim(done: Done, thesis: str, thesis_ds: float) -> Claim:
    s = done.summary
    d = ", ".join(f"{x:.3f}" for x in s["min_distance"])
    return Claim(f"{thesis} (d_s = {thesis_ds:g} m)",
                 f"min centre distance {d} m; collisions {s['collisions']}",
                 min(s["min_distance"]) >= thesis_ds and s["collisions"] == 0,
                 f"the robot came closer than the thesis's d_s = {thesis_ds:g} m.")


def rejoin_claim(done: Done, thesis: str) -> Claim:
    error = final_path_error(done.result)
    return Claim(thesis, f"P ends {error:.3f} m from the original path; goal reached: "
                 f"{done.summary['goal_reached']}",
                 error <= ON_PATH and done.summary["goal_reached"],
                 "the robot did not return to the original path.")


def _crossing(done: Mapping[str, Done]) -> tuple[Row, list[FigurePlan]]:
    d = done[CROSSING.label]
    r = d.result
    first = span(avoiding(r)[:, 0])
    claims = [
        Claim("\"Due to the presence of a potential collision ... the trajectory modification "
              "algorithm will compute the avoidance trajectory\" (Fig. 5.20, p. 75)",
              "avoidance planned from " + (f"{t(r, first[0])} to {t(r, first[1])}" if first
                                           else "never"), first is not None,
              "no avoidance was planned."),
        rejoin_claim(d, "\"it will merge again in the original reference one ... and will "
                        "continue following it\" (Fig. 5.23-5.24, p. 77)"),
        distance_claim(d, "\"the safety distance has never been violated\" (Fig. 5.25, p. 78)",
                       THESIS_DS_5_5),
    ]
    row = Row("5.5", "one pedestrian crossing, anchor points", "Fig. 5.19-5.25, pp. 75-78",
              SETUP, tuple(claims), (r.scenario.name,))
    a, b = first if first else (0, r.steps - 1)
    mid = spread(a, b, 4)
    plans = [snapshot(19, "initial simple avoidance situation", d, 0),
             snapshot(20, "the avoidance trajectory planned (blue), T_ref (magenta)", d, a),
             snapshot(21, "the robot follows the avoidance trajectory", d, mid[1]),
             snapshot(22, "... until the obstacle no longer crosses the reference", d, mid[2]),
             snapshot(23, "after the obstacle: the merging trajectory", d, b + 1),
             snapshot(24, "back on the original reference", d, back_on_path(r, b)),
             distance_plan(25, d, THESIS_DS_5_5)]
    return row, plans


def _three(done: Mapping[str, Done]) -> tuple[Row, list[FigurePlan]]:
    d = done[THREE.label]
    r, av = d.result, avoiding(d.result)
    one, two = span(av[:, 0]), span(av[:, 1])
    both = first_step(av[:, 1] & av[:, 2])
    before_two = (two[0] - 1) if two else r.steps - 1
    gap = float(path_distance(r)[before_two])
    claims = [
        Claim("\"the robot will detect the first obstacle and build the avoidance "
              "trajectory for it\" (Fig. 5.37-5.39, pp. 85-86)",
              "obstacle 1 avoided " + (f"from {t(r, one[0])} to {t(r, one[1])}" if one
                                       else "never"), one is not None, "obstacle 1 was "
              "never avoided."),
        Claim("\"the robot will reach again the original reference trajectory before "
              "detecting the second obstacle\" (Fig. 5.40, p. 86)",
              f"P {gap:.3f} m from the path just before obstacle 2's avoidance starts "
              f"({t(r, two[0] if two else None)})", two is not None and gap <= ON_PATH,
              "the robot was still off the path when obstacle 2's avoidance began."),
        Claim("the third obstacle \"potentially collides with the avoidance trajectory "
              "computed for the second one\"; its avoidance \"will merge in the avoidance "
              "trajectory planned for the second obstacle\" (Fig. 5.41-5.42, p. 87)",
              f"obstacles 2 and 3 avoided together from {t(r, both)}", both is not None,
              "obstacles 2 and 3 were never avoided together."),
        rejoin_claim(d, "\"the robot will follow the avoidance trajectory until finally "
                        "reaching again the original reference trajectory\" (Fig. 5.43, "
                        "p. 88)"),
        distance_claim(d, "\"the safety distance requirement has been successfully "
                          "fulfilled for all the obstacles\" (Fig. 5.44, p. 88)", THESIS_DS),
    ]
    row = Row("5.7-three", "three pedestrians, one avoidance merged into another",
              "Fig. 5.37-5.44, pp. 85-88", SETUP + "; the robot starts 2.2 m behind (0, 0) "
              "(reconstructed)", tuple(claims), (r.scenario.name,))
    a, b = one if one else (0, 0)
    only_three = first_step(av[:, 2] & ~av[:, 1] & (np.arange(r.steps) > (both or 0)))
    plans = [snapshot(37, "the robot plans the avoidance of the first obstacle", d, a),
             snapshot(38, "following the avoidance trajectory of the first", d, (a + b) // 2),
             snapshot(39, "the avoidance of the first obstacle completed", d, b + 1),
             snapshot(40, "back on the original reference", d, before_two),
             snapshot(41, "an obstacle in potential collision with another's avoidance",
                      d, both if both is not None else r.steps - 1),
             snapshot(42, "after the second obstacle, avoiding the third", d,
                      only_three if only_three is not None else r.steps - 1),
             snapshot(43, "final situation, back on the reference", d, r.steps - 1),
             distance_plan(44, d, THESIS_DS)]
    return row, plans


def _opposite(done: Mapping[str, Done]) -> tuple[Row, list[FigurePlan]]:
    d = done[OPPOSITE.label]
    r, av = d.result, avoiding(d.result)
    one = span(av[:, 0])
    both = span(av[:, 0] & av[:, 1])
    after = np.arange(r.steps) > (both[1] if both else r.steps)
    only_two = span(av[:, 1] & ~av[:, 0] & after)
    claims = [
        Claim("\"the robot will start following the avoidance trajectory for the first "
              "obstacle until detecting the potential collision also with the second one\" "
              "(Fig. 5.46-5.47, p. 90)",
              "obstacle 1 avoided " + (f"from {t(r, one[0])} to {t(r, one[1])}" if one
                                       else "never"), one is not None,
              "obstacle 1 was never avoided."),
        Claim("\"the avoidance trajectory with the second obstacle would be in a potential "
              "collision with the first one. Thus the avoidance trajectory is modified to "
              "take into account the first obstacle trajectory\" (Fig. 5.48, p. 91)",
              "both avoided together " + (f"from {t(r, both[0])} to {t(r, both[1])}" if both
                                          else "never"), both is not None,
              "the two were never avoided together."),
        Claim("\"the robot will follow this avoidance trajectory until only the second "
              "obstacle is still in potential collision\" (Fig. 5.49, p. 91)",
              "then obstacle 2 alone " + (f"from {t(r, only_two[0])} to {t(r, only_two[1])}"
                                          if only_two else "never"), only_two is not None,
              "obstacle 2 was never avoided alone after both."),
        rejoin_claim(d, "\"the robot will continue following the modified trajectory until "
                        "reaching again the original reference\" (Fig. 5.50-5.51, p. 92)"),
        distance_claim(d, "\"it succeeded in avoiding a collision with both of them\" "
                          "(Fig. 5.52, p. 93)", THESIS_DS),
    ]
    row = Row("5.7-opposite", "two pedestrians from opposite sides",
              "Fig. 5.45-5.52, pp. 89-93", SETUP + "; the robot starts 2.5 m ahead of (0, 0) "
              "(reconstructed)", tuple(claims), (r.scenario.name,))
    a, b = one if one else (0, 0)
    c, e = both if both else (b, b)
    f, g = only_two if only_two else (e, e)
    plans = [snapshot(45, "two obstacles coming from opposite sides", d, 0),
             snapshot(46, "the robot plans the avoidance of the first obstacle", d, a),
             snapshot(47, "following the avoidance trajectory of the first", d, (a + b) // 2),
             snapshot(48, "the second's avoidance in potential collision with the first",
                      d, c),
             snapshot(49, "only the second obstacle still in potential collision", d, f),
             snapshot(50, "the second avoided too: the merging trajectory", d, g + 1),
             snapshot(51, "back on the original reference", d, back_on_path(r, g)),
             distance_plan(52, d, THESIS_DS)]
    return row, plans


EXPERIMENTS = (
    Experiment("5.5", (CROSSING,), _crossing),
    Experiment("5.7-three", (THREE,), _three),
    Experiment("5.7-opposite", (OPPOSITE,), _opposite),
)
