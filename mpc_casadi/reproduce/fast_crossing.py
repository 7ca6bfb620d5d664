"""Thesis 5.6 (Fig. 5.26-5.36, pp. 78-84): a fast pedestrian, seen within 10 m, against
position constraints alone and against anchor points.

The thesis's position constraints (Section 3.7.1, with a social distance of 0.5 m, p. 80)
let the pedestrian run into the robot at t = 30 s; ours, as shipped, do not. The reason
found: our constraints place the pedestrian at stage i where it will be at constant
velocity (Eq. 4.3, Chapter 4's Assumption 3), while Section 3.7 writes them with the
pedestrian where it is measured (Eq. 3.71-3.72: only the robot's state is predicted,
k+i|k-1). The ``held`` variants change that one setting
(``avoidance.obstacle_prediction: held``); the other candidates (when the pedestrian is
seen, the slack, the solver) are run too and change nothing.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from . import figures as fig
from .crossings import THESIS_DS, distance_claim, distance_plan, rejoin_claim, snapshot
from .events import avoiding, back_on_path, first_seen, path_distance, span, t
from .experiment import Done, Experiment
from .figures import FigurePlan
from .runs import Variant, first_step
from .table import Claim, Row

SHIPPED = "thesis_5_6_fast_crossing"


def _alone(label: str, constraints: str, **more) -> Variant:
    avoidance = {"anchor_points": False, "position_constraints": constraints,
                 **more.pop("avoidance", {})}
    return Variant(label, SHIPPED, {"avoidance": avoidance, **more})


PLAIN = _alone("fast_plain", "plain")
SOCIAL = _alone("fast_social", "social")
SOCIAL_HELD = _alone("fast_social_held", "social",
                     avoidance={"obstacle_prediction": "held"})
PLAIN_HELD = _alone("fast_plain_held", "plain", avoidance={"obstacle_prediction": "held"})
#: Seen 2 s later: a sensor range of 8 m instead of 10 m.
PLAIN_LATE = _alone("fast_plain_seen_later", "plain", sensor={"range": 8.0})
PLAIN_IPOPT = _alone("fast_plain_ipopt", "plain",
                     controller={"solver": "ipopt", "backend": "opti"})
ANCHOR = Variant("fast_anchor", SHIPPED, {})
#: The thesis sees the pedestrian at t = 20.4 s (p. 79) and collides at t = 30 s (p. 81).
SEEN, CONTACT = 20.4, 30.0
SETUP = ("shipped file, anchor points off: N = 20, S = 9.67 I; reference from (0, 0) at 45 "
         "degrees, 0.36 m/s, robot 0.4 m, pedestrian 0.3 m (reconstructed); epsilon = 0.2 "
         "m, a_max = 0.5 m/s^2 chosen; sensor 10 m")
#: A slack above this is in use.
SLACK_USED = 1e-6


def _closest(done: Done) -> tuple[float, float, float | None]:
    """Min centre distance, when, and when it first fell below the thesis's d_s."""
    r = done.result
    d = np.linalg.norm(r.log["pose"][:, :2] - r.log["obstacles"][:, 0, :2], axis=1)
    below = first_step(d < THESIS_DS)
    return (float(d.min()), float(r.log["t"][int(np.argmin(d))]),
            None if below is None else float(r.log["t"][below]))


def _describe(name: str, done: Done) -> str:
    low, when, below = _closest(done)
    cross = "never" if below is None else f"from t = {below:.1f} s"
    return (f"{name}: min {low:.3f} m at t = {when:.1f} s, below 1 m {cross}, contact "
            f"steps {done.summary['collisions']}")


def _seen_claim(done: Done) -> Claim:
    r = done.result
    seen = first_seen(r)
    when = None if seen is None else float(r.log["t"][seen])
    return Claim("\"The robot follows the trajectory until t = 20.4 s where the obstacle is "
                 "detected\" (Fig. 5.27, p. 79)", f"seen at {t(r, seen)}",
                 when is not None and abs(when - SEEN) <= 0.5, "detection timing differs.")


def _predicted(done: Mapping[str, Done]) -> tuple[Row, list[FigurePlan]]:
    plain, social = done[PLAIN.label], done[SOCIAL.label]
    low = _closest(social)[0]
    claims = (
        _seen_claim(social),
        Claim("\"the robot and the obstacle will collide\"; \"at t = 30 s the safety "
              "distance ... is violated, which means robot and obstacle were at a distance "
              "closer than the sum of their radius\" (Fig. 5.29-5.31, pp. 80-81; d_s = 1 m)",
              f"{_describe('social (Section 3.7.1, the thesis’s)', social)}; "
              f"{_describe('plain tangents', plain)}", low < THESIS_DS,
              "Our position constraints predict the pedestrian at constant velocity "
              "(Eq. 4.3) at every stage, so the MPC sees the crossing 4 s ahead and steers "
              "clear; the thesis's Section 3.7 constraints hold it where it is measured "
              "(5.6-held)."),
    )
    row = Row("5.6-predicted", "fast pedestrian, position constraints alone, as shipped",
              "Fig. 5.26-5.31, pp. 78-81", SETUP + "; position constraints predict the "
              "pedestrian (Eq. 4.3)", claims, (social.result.scenario.name,
                                               plain.result.scenario.name))
    return row, []


def _held(done: Mapping[str, Done]) -> tuple[Row, list[FigurePlan]]:
    d, plain, social = (done[v.label] for v in (SOCIAL_HELD, PLAIN_HELD, SOCIAL))
    r = d.result
    low, when, below = _closest(d)
    slack = first_step(np.any(r.log["slack"] > SLACK_USED, axis=1))
    off = first_step(path_distance(r) > 0.1)
    claims = (
        _seen_claim(d),
        Claim("\"the robot will continue to follow the reference until ... the robot starts "
              "violating some of the future position constraints\"; \"before the collision "
              "the robot has started increasing its distance from the reference trajectory "
              "... (i.e., the effect of slack variables)\" (Fig. 5.28, 5.30, pp. 80-81)",
              f"slack in use from {t(r, slack)}; P more than 0.1 m off the path from "
              f"{t(r, off)}", slack is not None and off is not None and slack <= off + 5,
              "the robot leaves the path before any constraint is violated."),
        Claim("\"at t = 30 s the safety distance ... is violated\": robot and obstacle "
              "collide (Fig. 5.29-5.31, pp. 80-81; d_s = 1 m)",
              f"{_describe('social, held', d)}; {_describe('plain tangents, held', plain)}",
              below is not None and abs(below - CONTACT) <= 1.0 and d.summary["collisions"] > 0,
              "the held pedestrian does not reach the robot here."),
    )
    row = Row("5.6-held", "the same with the pedestrian held where measured (Section 3.7)",
              "Fig. 5.26-5.31, pp. 78-81", SETUP + "; avoidance.obstacle_prediction: held, "
              "the one setting changed", claims, (r.scenario.name, plain.result.scenario.name))
    seen = first_seen(r) or 0
    closest = int(np.argmin(np.linalg.norm(r.log["pose"][:, :2] - r.log["obstacles"][:, 0, :2],
                                           axis=1)))
    run, note = r.scenario.name, "relative velocity drawn for the thesis's ΔV line (our reading)"

    def plan(n, name, caption, step, zoom=None, counterpart=note):
        return FigurePlan(n, name, caption, fig.constraints(r, step, zoom), run, (6.5, 6.5),
                          counterpart)

    plans = [plan(26, "initial_situation", "initial situation", 0, counterpart=""),
             plan(27, "constraints", "the obstacle detected: the constraints set", seen),
             plan(28, "constraints", "the robot keeps following the reference",
                  slack if slack is not None else seen),
             plan(29, "collision", "the robot cannot avoid the obstacle", closest),
             plan(30, "collision_detail", "detail of the colliding area", closest, zoom=2.0),
             distance_plan(31, d, THESIS_DS, (("predicted (as shipped)", social.result),
                                              ("plain, held", plain.result)))]
    return row, plans


def _candidates(done: Mapping[str, Done]) -> tuple[Row, list[FigurePlan]]:
    plain, late, ipopt = (done[v.label] for v in (PLAIN, PLAIN_LATE, PLAIN_IPOPT))
    base = _closest(plain)[0]
    claims = (
        Claim("detection timing: the thesis sees the pedestrian at t = 20.4 s (p. 79)",
              f"seen 2 s later (8 m range, {t(late.result, first_seen(late.result))}): "
              f"{_describe('plain', late)} (10 m: {base:.3f} m)",
              _closest(late)[0] < THESIS_DS, "Not the cause: seeing the pedestrian later "
              "changes nothing; the 4 s horizon sees the crossing either way."),
        Claim("the slack: the robot deviates by \"the effect of slack variables\" (Fig. 5.30, "
              "p. 81)",
              f"largest slack of the predicted plain run {plain.summary['slack_max']:.1e}",
              plain.summary["slack_max"] > SLACK_USED, "Not the cause: the predicted "
              "constraints never need the slack, so how it is bounded (our contact line is "
              "never relaxed) cannot matter."),
        Claim("the solver (the thesis's MATLAB solver for 5.5-5.7 is not named, p. 74)",
              f"IPOPT instead of DAQP: {_describe('plain', ipopt)}",
              _closest(ipopt)[0] < THESIS_DS, "Not the cause: IPOPT gives the same run."),
    )
    row = Row("5.6-causes", "other candidate causes, each changed alone",
              "Fig. 5.27-5.31, pp. 79-81", SETUP + "; plain constraints, predicted", claims,
              tuple(v.label for v in (PLAIN, PLAIN_LATE, PLAIN_IPOPT)))
    return row, []


def _anchor(done: Mapping[str, Done]) -> tuple[Row, list[FigurePlan]]:
    d = done[ANCHOR.label]
    r = d.result
    first = span(avoiding(r)[:, 0])
    start = None if first is None else float(r.log["t"][first[0]])
    claims = (
        Claim("\"when detecting the obstacle at t = 20.2 s, the avoidance trajectory ... is "
              "computed\" (Fig. 5.32, p. 82)",
              f"avoidance planned from {t(r, first[0] if first else None)}",
              start is not None and abs(start - 20.2) <= 0.5, "the avoidance starts at "
              "another time."),
        rejoin_claim(d, "\"the robot will continue following the linear trajectory that will "
                        "reconnect to the original trajectory in the merging point\" "
                        "(Fig. 5.34-5.35, p. 83)"),
        distance_claim(d, "\"the robot has successfully kept a distance above d_s = 0.5 m\" "
                          "(p. 84; Fig. 5.36 draws d_s = 1 m)", THESIS_DS),
    )
    row = Row("5.6-anchor", "fast pedestrian, anchor points", "Fig. 5.32-5.36, pp. 82-84",
              SETUP.replace("anchor points off", "anchor points on"), claims,
              (r.scenario.name,))
    a, b = first if first else (0, r.steps - 1)
    plans = [snapshot(32, "the first avoidance trajectory and the merging trajectory", d, a),
             snapshot(33, "the robot follows the avoidance trajectory", d, (a + b) // 2),
             snapshot(34, "after the obstacle: the merging trajectory", d, b + 1),
             snapshot(35, "back on the original reference", d, back_on_path(r, b)),
             distance_plan(36, d, THESIS_DS)]
    return row, plans


EXPERIMENTS = (
    Experiment("5.6-predicted", (SOCIAL, PLAIN), _predicted),
    Experiment("5.6-held", (SOCIAL_HELD, PLAIN_HELD, SOCIAL), _held),
    Experiment("5.6-causes", (PLAIN, PLAIN_LATE, PLAIN_IPOPT), _candidates),
    Experiment("5.6-anchor", (ANCHOR,), _anchor),
)
