"""The controller step: MPC solve, validation, fallback and command limits.

:meth:`Controller.step` is a function of its inputs: the measured pose, the reference
window, the seen obstacles, the map and a :class:`ControllerState` (previous plan, last
applied input, count of consecutive failures), returning a new state. The solver object
it holds keeps no information between calls that changes the answer.

Whatever the solver returns, the command is finite and within the wheel-speed limits,
and the acceleration limits when the structure has them: a failed or invalid solution is
replaced by the previous plan shifted one step (at most ``fallback_steps`` times in a
row), then by braking within the acceleration limit.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, replace

import numpy as np

from ..base.model import heading_frame, point_to_wheels, predict_headings, wheel_matrix
from ..perception.social import PersonalSpace
from ..problem import velocity
from ..problem.step_constants import CHECK_TOL, ESCAPE_TOL, PASS_TILT, SLACK_ACTIVE
from ..problem.structure import MpcSettings, MpcStructure, StepData, StepResult
from . import constraints, proximity
from .backends import MpcBackend
from .polygon import into_wheels, polygon_minima, project_onto_polygon
from .recovery import brake_inputs, clearance, escape_inputs, path_of, speed_rows_hold
from .turning import DEFAULT_TURN, TurnParams, heading_error, is_turning, turn_window, turns

# CHECK_TOL, SLACK_ACTIVE and ESCAPE_TOL: problem/step_constants.py, shared with the C step


class Outcome(enum.IntEnum):
    """What produced the command of a step."""

    SOLVED = 0
    """The MPC's answer."""
    FALLBACK = 1
    """The previous plan, shifted one step (the MPC had no answer)."""
    BRAKE = 2
    """Braking within the acceleration limit (no answer for ``fallback_steps`` steps)."""
    RECOVERY = 3
    """The answer of the recovery problem: the MPC had none, P being inside a contact
    line or unable to stay out of one (:func:`.constraints.within_reach`)."""
    BLIND = 4
    """Braking within the acceleration limit: the sensor reports nothing (no data is not
    an empty scene)."""
    HOLD = 5
    """Braking within the acceleration limit on the caller's word: the ROS node's
    watchdogs (stale odometry, a silent scan, no usable plan) or its plan's end."""


@dataclass(frozen=True)
class ControllerState:
    """What the controller carries from one step to the next."""

    plan: np.ndarray
    """Last accepted input plan (N, 2) [m/s], used to predict headings and positions."""
    u_last: np.ndarray
    """Input applied at the previous step (2,) [m/s]."""
    failures: int = 0
    """Consecutive steps without an accepted solution."""
    turning: bool = False
    """Turning on the spot towards a reference behind the robot (:mod:`.turning`)."""
    turn_blocked: bool = False
    """Turning was given up (an obstacle or a wall in the way) until the heading error
    falls below the start threshold."""
    u_last2: np.ndarray | None = None
    """Input applied two steps before (2,) [m/s], for the jerk bound; None: ``u_last``."""

    @property
    def u_before(self) -> np.ndarray:
        """The input applied two steps before (``u_last`` when not known)."""
        return self.u_last if self.u_last2 is None else self.u_last2

    @classmethod
    def initial(cls, horizon: int) -> ControllerState:
        return cls(np.zeros((horizon, 2)), np.zeros(2), 0)


@dataclass(frozen=True)
class StepOutput:
    """One controller step."""

    u: np.ndarray
    """Command: velocity of P (2,) [m/s]."""
    wheels: np.ndarray
    """Command as wheel speeds (omega_R, omega_L) [rad/s]."""
    outcome: Outcome
    result: StepResult
    """The solver's raw answer."""
    planes: constraints.HalfPlanes
    """Constraints used."""
    predicted: np.ndarray
    """Predicted positions of P used to place the constraints (N+1, 2)."""
    turning: bool = False
    """The MPC tracked the turn reference of :mod:`.turning` instead of ``ref``."""
    limit_conflict: bool = False
    """No command met both the wheel and the acceleration (and jerk) limits (the heading
    changed under a fast u_last): the wheels were kept, the acceleration limit was not."""


class Controller:
    """MPC with a fixed structure and runtime settings."""

    def __init__(self, *, structure: MpcStructure, settings: MpcSettings,
                 backend: MpcBackend, robot_radius: float, safety_distance: float,
                 fallback_steps: int, use_position_constraints: bool,
                 personal_space: PersonalSpace | None = None,
                 turn: TurnParams | None = DEFAULT_TURN, margins_yield: bool = True,
                 predict_obstacles: bool = True,
                 person_clearance: float = constraints.PERSON_CLEARANCE,
                 proximity_speed: proximity.ProximitySpeed | None = None,
                 pass_tilt: float = PASS_TILT):
        """``backend`` solves the MPC (:func:`~mpc_casadi.control.backends.make_backend`);
        robot_radius and safety_distance [m]; fallback_steps: failed solves in a row that
        reuse the previous plan before braking; ``personal_space``: socially-compliant
        obstacle constraints (Eq. 3.82-3.89) instead of tangents; ``turn``: when to turn on
        the spot towards a reference behind the robot (None: never); ``margins_yield``:
        margins of walls and standing people yield to the reference
        (:func:`~mpc_casadi.control.constraints.yielded_margin`), a person's no lower than
        ``person_clearance`` [m]; ``predict_obstacles``: see
        :class:`.constraints.ConstraintParams`, and so is ``pass_tilt``;
        ``proximity_speed``: slower past people (:mod:`.proximity`; None: no such law)."""
        self.structure = structure
        self.settings = settings
        self.backend = backend
        self.fallback_steps = fallback_steps
        self.use_position_constraints = use_position_constraints
        self.turn = turn
        self.proximity_speed = proximity_speed
        self.planes = constraints.ConstraintParams(
            n_slots=structure.n_slots, horizon=structure.horizon, tau=settings.tau,
            robot_radius=robot_radius, epsilon=settings.epsilon, margin=safety_distance,
            personal_space=personal_space, margins_yield=margins_yield,
            predict_obstacles=predict_obstacles, person_clearance=person_clearance,
            pass_tilt=pass_tilt)

    def initial_state(self) -> ControllerState:
        return ControllerState.initial(self.structure.horizon)

    def step(self, state: ControllerState, pose: np.ndarray, xi0: np.ndarray, ref: np.ndarray,
             obstacles: np.ndarray, segments: np.ndarray, blind: bool = False
             ) -> tuple[StepOutput, ControllerState]:
        """One control step. pose: axle pose (3,); xi0: P (2,); ref: (N+1, 2);
        obstacles: seen obstacles (n, 5) [x, y, vx, vy, r]; segments: walls (m, 2, 2);
        ``blind``: the sensor reported nothing this step (the robot brakes)."""
        if blind:
            return self.brake(state, pose, xi0, Outcome.BLIND)
        st, n = self.settings, self.structure.horizon
        turn_ref, blocked = None, state.turn_blocked
        if self.turn is not None:
            error = heading_error(pose, ref, self.turn)
            blocked = blocked and error is not None and abs(error) > self.turn.start
            if not blocked and is_turning(error, state.turning, self.turn):
                turn_ref = turn_window(pose, error, n, st.tau, st.epsilon, self.turn)
        shifted = np.vstack([state.plan[1:], state.plan[-1:]])
        theta = predict_headings(pose[2], shifted, st.tau, st.epsilon)
        predicted = path_of(xi0, shifted, st.tau)
        if not self.use_position_constraints:
            obstacles, segments = np.zeros((0, 5)), np.zeros((0, 2, 2))
        planes = constraints.assemble(self.planes, predicted, obstacles, segments, ref)
        data = StepData(np.asarray(xi0, float), np.asarray(ref, float), theta, state.u_last,
                        planes.h, planes.l, planes.dl, state.u_before,
                        *self._speed_limits(predicted, theta, obstacles, state))
        result, outcome, turning = None, Outcome.SOLVED, False
        if turn_ref is not None:
            turned = self._solve(replace(data, ref=turn_ref))
            # Turning yields to safety: when a margin stops it (no turn in the first move,
            # or a slack in use), track the reference itself, which leads round the
            # obstacle, and turn no more until the heading error has come down.
            turning = (self._accepted(turned, data)
                       and not np.any(turned.slack > SLACK_ACTIVE)
                       and turns(turned.u[0], pose[2], st.epsilon, error, self.turn))
            result, blocked = (turned, False) if turning else (None, True)
        accepted = turning
        if result is None:
            result = self._solve(data)
            accepted = self._accepted(result, data)
        if not accepted:
            # No answer: P is inside a contact line, or cannot stay out of one. The
            # recovery problem moves those lines to where the least bad motion takes P
            # (braking, or driving out of the way: recovery.py), so it has an answer at
            # least that good, and its margins still push P away.
            escape = escape_inputs(xi0, state.u_last, theta, obstacles, segments, st,
                                   self.planes.robot_radius,
                                   state.u_before if self.structure.jerk_constraints
                                   else None)
            escape_path = path_of(xi0, escape, st.tau)
            recovery = constraints.within_reach(planes, escape_path)
            if recovery is not planes:
                data = replace(data, l=recovery.l)
                result, outcome, planes = self._solve(data), Outcome.RECOVERY, recovery
                accepted = self._accepted(result, data)
            # The half-planes only approximate the discs, and fill few slots: the
            # recovery answer must not be predicted closer to anyone than the escape
            # (which keeps every limit by construction, recovery.py).
            if accepted and (self._clearance(result.xi, obstacles, segments)
                             < self._clearance(escape_path, obstacles, segments) - ESCAPE_TOL):
                result = replace(result, u=escape, xi=escape_path)
        if accepted:
            u, plan, failures = result.u[0], result.u, 0
        elif state.failures < self.fallback_steps:
            u, plan, outcome = shifted[0], shifted, Outcome.FALLBACK
            failures = state.failures + 1
        else:
            plan = brake_inputs(state.u_last, st.du_max, n)
            u, outcome, failures = plan[0], Outcome.BRAKE, state.failures + 1
        approach = proximity.approach_rows(
            self.proximity_speed, pose[:2], pose[2], obstacles, st.tau,
            self.planes.robot_radius, self._v_top, st.du_max, state.u_last,
            self.planes.predict_obstacles)
        u, conflict = self._limit(u, state.u_last, pose[2], state.u_before, approach)
        out = StepOutput(u, self._wheels(u, pose[2]), outcome, result, planes, predicted,
                         turning, conflict)
        return out, ControllerState(plan, u, failures, turning, blocked, state.u_last)

    @property
    def _v_top(self) -> float:
        """The axle's top speed on the wheels [m/s], where the proximity law starts."""
        return self.settings.wheel_radius * self.settings.omega_max

    def _speed_limits(self, predicted: np.ndarray, theta: np.ndarray,
                      obstacles: np.ndarray, state: ControllerState
                      ) -> tuple[np.ndarray, np.ndarray]:
        """The bounds (N,) [m/s] on the axle's speed ahead and back of the velocity rows
        (:func:`.proximity.stage_limits`)."""
        law, st = self.proximity_speed, self.settings
        if law is None:
            free = np.full(len(theta), proximity.NO_LIMIT)
            return free, free
        axle = proximity.axle_positions(predicted, theta, st.epsilon)
        ahead, back = proximity.stage_limits(law, axle, theta, obstacles, st.tau,
                                             self.planes.robot_radius, self._v_top,
                                             self.planes.predict_obstacles)
        # never below what braking reaches: the rows alone never make the QP infeasible
        floor = proximity.braking_floor(
            state.u_last, state.u_before, len(theta), st.du_max,
            st.ddu_max if self.structure.jerk_constraints else None)
        return np.maximum(ahead, floor), np.maximum(back, floor)

    def _clearance(self, path: np.ndarray, obstacles: np.ndarray, segments: np.ndarray
                   ) -> float:
        return clearance(path, obstacles, segments, self.settings.tau,
                         self.planes.robot_radius, self.settings.epsilon)

    def _solve(self, data: StepData) -> StepResult:
        """The backend's answer; whatever it raises is a failed answer, never a crash."""
        try:
            return self.backend.solve(self.settings, data)
        except Exception as err:  # a failing library, a solver's internal error, ...
            return StepResult.failed(self.structure, f"{type(err).__name__}: {err}")

    def _wheels(self, u: np.ndarray, theta: float) -> np.ndarray:
        st = self.settings
        return np.array(point_to_wheels(u[0], u[1], theta, st.epsilon, st.wheel_radius,
                                        st.wheel_distance))

    def brake(self, state: ControllerState, pose: np.ndarray, xi0: np.ndarray,
              outcome: Outcome = Outcome.HOLD) -> tuple[StepOutput, ControllerState]:
        """Brake within the acceleration limit, solving nothing (pose (3,), xi0: P (2,))."""
        st, n = self.settings, self.structure.horizon
        braking = brake_inputs(state.u_last, st.du_max, n)
        u, conflict = self._limit(braking[0], state.u_last, pose[2], state.u_before)
        predicted = path_of(xi0, braking, st.tau)
        planes = constraints.assemble(self.planes, predicted, np.zeros((0, 5)),
                                      np.zeros((0, 2, 2)))  # every slot inactive
        result = StepResult.failed(self.structure, f"not solved ({outcome.name.lower()})")
        out = StepOutput(u, self._wheels(u, pose[2]), outcome, result, planes, predicted,
                         False, conflict)
        return out, ControllerState(braking, u, state.failures, False, state.turn_blocked,
                                    state.u_last)

    def _accepted(self, r: StepResult, data: StepData) -> bool:
        return r.success and self._valid(r, data)

    def _valid(self, r: StepResult, data: StepData) -> bool:
        """Check a solver's answer against the enabled constraints it was asked to meet."""
        st, s = self.settings, self.structure
        if not (np.all(np.isfinite(r.u)) and np.all(np.isfinite(r.xi))
                and np.all(np.isfinite(r.slack))):
            return False
        if s.linear_velocity and not speed_rows_hold(
                r.u, data.theta, st, CHECK_TOL * max(1.0, st.omega_max), CHECK_TOL,
                data.v_forward, data.v_backward):
            return False
        if s.quadratic_velocity and np.any(np.linalg.norm(r.u, axis=1) > st.v_max * (1 + 1e-5)):
            return False
        if s.polygon_velocity:
            normals = velocity.polygon_normals(s.polygon_sides)
            if np.any(r.u @ normals.T > st.v_max * velocity.polygon_offset(s.polygon_sides)
                      + CHECK_TOL):
                return False
        if s.acceleration_constraints:
            du = np.diff(np.vstack([data.u_last, r.u]), axis=0)
            if np.any(np.abs(du) > st.du_max + CHECK_TOL):
                return False
        if s.jerk_constraints:
            u = np.vstack([data.u_last2, data.u_last, r.u])
            ddu = u[2:] - 2 * u[1:-1] + u[:-2]  # the C step's order of operations
            c, sn = np.cos(data.theta), np.sin(data.theta)
            along, across = c * ddu[:, 0] + sn * ddu[:, 1], c * ddu[:, 1] - sn * ddu[:, 0]
            if np.any(np.abs(np.concatenate([along, across])) > st.ddu_max + CHECK_TOL):
                return False
        return bool(np.all(r.slack >= -CHECK_TOL) and np.all(r.slack <= 1 + CHECK_TOL))

    def _limit(self, u: np.ndarray, u_last: np.ndarray, theta: float,
               u_last2: np.ndarray | None = None,
               approach: tuple[np.ndarray, np.ndarray] | None = None
               ) -> tuple[np.ndarray, bool]:
        """The point closest to u that meets the wheel limits and the reverse-speed limit at
        heading theta and, when the structure has acceleration constraints, the
        acceleration box around u_last, and with jerk constraints the jerk rows
        |u - 2 u_last + u_last2| <= ddu_max along and across theta (so braking, fallbacks
        and recoveries keep the jerk bound as well; docs/algorithm.md, "Jerk
        constraints"). Where nothing meets them all the jerk rows give way first; if no
        point meets the rest (the heading changed
        under a fast u_last), u is scaled towards zero into the wheel limits alone
        (hardware first; the wheel set is symmetric about zero, so scaling never leaves
        it, nor the reverse limit). Returns (command, whether it came to that). When the
        QP had no wheel-speed rows, u is first scaled along its direction into the wheel
        limits. ``approach``: rows and bounds of the proximity law on the speed towards
        each person (:func:`.proximity.approach_rows`), each bound raised to what the
        acceleration and jerk boxes reach, and left out when nothing meets them all."""
        st = self.settings
        u = np.where(np.isfinite(u), u, u_last)
        a = wheel_matrix(theta, st.epsilon, st.wheel_radius, st.wheel_distance)
        bound = min(st.omega_max, -st.omega_min)
        if self.structure.velocity_constraints == "none":
            # The optimiser knew no velocity bound: slow its motion down along its own
            # direction first, so P stays on the planned line and keeps every half-plane
            # the plan keeps. The closest point keeps the speed and drops the turn: the
            # robot drove on through a wall (docs/reproduction.md, 5.3-c and 5.3-d).
            u = into_wheels(u, a, bound)
        backward = -np.array([[np.cos(theta), np.sin(theta)]])
        rows = np.vstack([a, -a, backward])
        rhs = np.concatenate([np.full(2, st.omega_max), np.full(2, -st.omega_min),
                              [st.v_reverse]])
        boxes, box_rhs = np.zeros((0, 2)), np.zeros(0)  # acceleration, jerk
        if self.structure.acceleration_constraints:  # off: the wheels alone (thesis Fig. 5.8)
            eye = np.eye(2)
            boxes = np.vstack([eye, -eye])
            box_rhs = np.concatenate([u_last + st.du_max, st.du_max - u_last])
        if self.structure.jerk_constraints:  # in the robot's frame, as the QP's rows
            frame = heading_frame(theta)
            last = 2 * u_last - (u_last if u_last2 is None else u_last2)
            trend = frame[:, 0] * last[0] + frame[:, 1] * last[1]  # the C's sums, no FMA
            boxes = np.vstack([boxes, frame, -frame])
            box_rhs = np.concatenate([box_rhs, trend + st.ddu_max, st.ddu_max - trend])
        kept = len(rows) + (4 if self.structure.acceleration_constraints else 0)
        rows, rhs = np.vstack([rows, boxes]), np.concatenate([rhs, box_rhs])
        closest = None
        if approach is not None and len(approach[0]):
            near, allowed = approach
            reach = polygon_minima(near, boxes, box_rhs) if len(boxes) else None
            if reach is not None:  # the least speed towards each person the boxes allow
                allowed = np.maximum(allowed, reach + CHECK_TOL)
            closest = project_onto_polygon(u, np.vstack([rows, near]),
                                           np.concatenate([rhs, allowed]))
        if closest is None:
            closest = project_onto_polygon(u, rows, rhs)
        if closest is None and self.structure.jerk_constraints:
            # the jerk rows give way before the acceleration's: comfort, then the motors'
            closest = project_onto_polygon(u, rows[:kept], rhs[:kept])
        if closest is not None:
            return closest, False
        excess = float(backward[0, 0] * u[0] + backward[0, 1] * u[1]) - st.v_reverse
        if excess > 0:  # reverse no faster than allowed; scaling below keeps it so
            u = u - excess * backward[0]
        return into_wheels(u, a, bound), True
