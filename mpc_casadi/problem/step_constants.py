"""The numbers of the controller step that its C shares: one definition for both sides.

The Python step (``control/``) imports them from here under the same names;
``codegen/shared.py`` writes them, with the few of ``base``, ``perception`` and ``anchor``
the C uses too, into the generated ``mpc_shared.h`` that ``templates/mpc_controller.c``
and ``templates/anchor_points.c`` include. They live in this layer, below ``codegen``, so
that the generator can read them; an edit here changes the generated C and the cache key.
"""

from __future__ import annotations

import math

# control/controller.py: validating an answer

#: Tolerance on constraint satisfaction when a solver's answer is checked [relative].
CHECK_TOL = 1e-6
#: A slack above this means a margin is in use.
SLACK_ACTIVE = 1e-6
#: The recovery answer gives way to the escape motion when predicted closer than this
#: to an obstacle or a wall [m].
ESCAPE_TOL = 0.05

# control/constraints.py: margins that yield, lines moved within reach

#: Obstacles slower than this are standing: their margin may yield [m/s].
YIELD_SPEED = 0.2
#: How far a moving person's tangent half-plane is turned about their centre, from facing
#: P straight on [rad]: the tangent point moves 1 cm along a 1 m contact circle, so that a
#: person met exactly head-on is passed on the robot's right (keep right, as the escapes'
#: ties go) whichever way the world is turned; untilted, which side won came down to
#: rounding, and so did the clearance (docs/algorithm.md, "Passing side").
PASS_TILT = 0.01
#: Where the reference passes this close beyond a contact line, the margin is gone [m].
YIELD_CLEARANCE = 0.1
#: How far inside a moved contact line the braking path stays [m]: above the solvers'
#: primal tolerances, so the braking path is strictly feasible.
REACH_TOL = 1e-6

# control/recovery.py: escape motions

#: Turn rates of the candidates, as shares of turning on the spot with the wheels at full
#: speed; right turns first, so that a tie between mirror images goes right.
TURN_SHARES = (-1.0, -0.5, 0.0, 0.5, 1.0)
#: Speeds of the candidates, as shares of the top speed the wheels leave at their turn
#: rate (ahead) or of ``v_reverse`` (back).
SPEED_SHARES = (-1.0, 0.0, 0.5, 1.0)
#: Share of du_max by which a candidate's velocity of P changes per step: the rotation of
#: the robot's frame adds to it.
RAMP_SHARE = 0.8
#: A candidate must beat braking's clearance by this much to be preferred [m].
PREFER_BRAKING = 1e-3
#: Clearances closer than this are a tie, which the earlier candidate keeps: mirror
#: images tie exactly only along the axes, and rounding must not pick a side [m].
SCORE_TIE = 1e-9
#: Nearer than this to the axle, a person gives no direction to close in along [m].
NO_DIRECTION = 1e-9
#: Steps over which a candidate's closing on people is checked (recovery.closes_in).
CLOSING_STEPS = 5

# control/proximity.py: slower past people

#: Share of the acceleration (and jerk) limits that the braking floor counts on: the
#: forward direction turns with the predicted heading, and the box limits are per
#: component [-].
BRAKE_SHARE = 0.9
#: Most people the limiter keeps a row for, the nearest: its exact projection tries every
#: pair of rows, and eight is more than ever stand within reach.
MAX_APPROACH = 8
#: Steps ahead over which the limiter looks for someone arriving (proximity.approach_rows):
#: 1 s, in which a walker covers 1.3 m.
LOOKAHEAD = 5
#: Rows whose normal is shorter than this (a person straight beside the axle's line of
#: motion) are left out of the limiter: the axle cannot move towards them [-].
MIN_ROW = 1e-6

# control/turning.py: turning on the spot (the defaults of TurnParams)

#: Heading error above which turning starts [rad].
TURN_START = math.radians(110.0)
#: Heading error below which the MPC tracks the reference again [rad].
TURN_STOP = math.radians(30.0)
#: Turn rate of the turn reference [rad/s] (well below the wheels' ~1.7 rad/s).
TURN_RATE = 0.8
#: The reference point the heading is compared with: the first at least this far from the
#: axle centre [m].
TURN_LOOKAHEAD = 0.5
#: A turn is under way when P's first move turns towards the reference at this share of
#: the turn rate at least; less means a margin or a wall is in the way [-].
TURN_PROGRESS = 0.25
