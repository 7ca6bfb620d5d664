"""The controller step run by the generated C (``controller.step: c``).

:class:`CController` has the interface of :class:`~.controller.Controller` (``step``,
``initial_state``) and the same answers (tests/test_c_step.py holds every command to
1e-9 and every outcome equal): each step it hands the pose, P, the reference window, the
obstacles, the walls and the :class:`~.controller.ControllerState` to
``mpc_controller_step_state`` of the compiled library (``codegen/controller.py``), which
runs the whole step, QP included, in C; :meth:`CController.brake` is
``mpc_controller_brake_state``, braking in C without the QP. The state stays a Python
value; only the QP's hot start lives in the library, as with the compiled backend.
:func:`c_step_or_python` gives the C step when it covers the controller, else the Python
one and one line why.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from dataclasses import fields
from typing import Literal

import numpy as np

from ..codegen import CompiledMpc
from ..codegen.controller import (
    MAX_OBSTACLES,
    MAX_WALLS,
    QP_FAULTS,
    ctypes_structs,
    social_settings,
    struct_map,
    unsupported,
)
from ..codegen.layout import layout_mismatch
from ..problem.structure import MpcSettings, StepResult
from .constraints import INACTIVE, HalfPlanes
from .controller import Controller, ControllerState, Outcome, StepOutput

StepKind = Literal["python", "c"]
"""Which implementation runs the controller step (``controller.step``)."""


class CStepUnavailable(RuntimeError):
    """The C step does not cover this controller; the message says why in one line."""


def _view(field) -> np.ndarray:
    return np.ctypeslib.as_array(field)


def check_layout(backend: CompiledMpc, structs: tuple[type, ...]) -> None:
    """:class:`CStepUnavailable` with one line unless the ctypes ``structs`` put every
    field where the library's C does (``mpc_controller_offsets``), sizes included."""
    offsets = backend.symbol("mpc_controller_offsets")
    if offsets is None:
        raise CStepUnavailable(f"{backend.library} cannot tell where its structs' fields "
                               f"are (generated before mpc_controller_offsets existed)")
    n, m = backend.structure.horizon, backend.structure.n_slots
    reason = layout_mismatch(offsets, struct_map(n, m, structs))
    if reason is not None:
        raise CStepUnavailable(f"{backend.library}: the ctypes structs do not match the C "
                               f"step's: {reason}")


class _Slot:
    """The library's QP memory of one controller, released when no copy holds it."""

    def __init__(self, library: CompiledMpc):
        self.library = library
        self.mem = library.symbol("mpc_step_checkout")()
        if self.mem < 0:
            raise CStepUnavailable("no free QP memory slot in the compiled library")

    def __del__(self):
        release = self.library.symbol("mpc_step_release")
        if release is not None:
            release(self.mem)


class CController:
    """:class:`~.controller.Controller`'s step in C; built from a Python controller."""

    def __init__(self, python: Controller):
        backend = python.backend
        reason = self.unsupported(python)
        if reason is not None:
            raise CStepUnavailable(reason)
        self.python, self.backend, self.structure = python, backend, python.structure
        n, m = self.structure.horizon, self.structure.n_slots
        settings_t, inputs_t, state_t, outputs_t = ctypes_structs(n, m)
        check_layout(backend, ctypes_structs(n, m))
        self._step = backend.symbol("mpc_controller_step_state")
        self._step.restype = ctypes.c_int
        self._brake = backend.symbol("mpc_controller_brake_state")
        self._brake.restype = ctypes.c_int
        self._slot = _Slot(backend)
        self._settings = settings_t()
        self._in, self._state, self._next, self._out = inputs_t(), state_t(), state_t(), outputs_t()
        self._args = (self._slot.mem, ctypes.byref(self._settings), ctypes.byref(self._state),
                      ctypes.byref(self._in), ctypes.byref(self._out), ctypes.byref(self._next))
        self._fill_settings()
        i, s, o = self._in, self._state, self._next
        self._pose, self._xi0, self._ref = _view(i.pose), _view(i.xi0), _view(i.ref)
        self._obs, self._walls = _view(i.obstacles).reshape(-1, 5), _view(i.walls).reshape(-1, 4)
        self._plan, self._u_last, self._u_last2 = _view(s.plan), _view(s.u_last), _view(s.u_last2)
        self._next_plan, self._next_u = _view(o.plan), _view(o.u_last)
        self._next_u2 = _view(o.u_last2)
        out = self._out
        self._o = {name: _view(getattr(out, name)) for name, _ in out._fields_
                   if name not in ("outcome", "turning", "limit_conflict", "solved")}
        # Shaped views, made once: a step then only copies out of them.
        o = self._o
        self._views = (o["h"].reshape(-1, n + 1, 2)[:m], o["l"].reshape(-1, n + 1)[:m],
                       o["dl"].reshape(-1, n + 1)[:m], o["source"][:m], o["relaxed"][:m],
                       o["plan_u"].reshape(n, 2), o["plan_xi"].reshape(n + 1, 2),
                       o["slack"][:m], o["u"], o["wheels"], o["predicted"].reshape(n + 1, 2),
                       self._next_plan.reshape(n, 2), self._next_u, self._next_u2)

    @staticmethod
    def unsupported(python: Controller) -> str | None:
        """Why the C step cannot run ``python``'s step, or None."""
        backend = python.backend
        if not isinstance(backend, CompiledMpc):
            return "the C step needs controller.backend: compiled"
        reason = unsupported(backend.structure)
        if reason is not None:
            return reason
        if (backend.symbol("mpc_controller_step_state") is None
                or backend.symbol("mpc_controller_brake_state") is None):
            return f"{backend.library} has no C step (generated before it existed)"
        return None

    @property
    def settings(self):
        return self.python.settings

    def initial_state(self) -> ControllerState:
        return self.python.initial_state()

    def _fill_settings(self) -> None:
        py, s, c = self.python, self.python.settings, self._settings
        for f in fields(MpcSettings):
            setattr(c, f.name, float(getattr(s, f.name)))
        c.robot_radius, c.safety_distance = py.planes.robot_radius, py.planes.margin
        c.fallback_steps, c.position_constraints = py.fallback_steps, py.use_position_constraints
        c.margins_yield, c.person_clearance = py.planes.margins_yield, py.planes.person_clearance
        law = py.proximity_speed
        c.proximity = law is not None
        if law is not None:
            c.proximity_zone, c.proximity_min_speed = law.zone, law.min_speed
        c.predict_obstacles = py.planes.predict_obstacles
        c.pass_tilt = py.planes.pass_tilt
        for name, value in social_settings(py.planes.personal_space).items():
            setattr(c, name, value)
        c.acceleration_limit = int(py.structure.acceleration_constraints)
        c.jerk_limit = int(py.structure.jerk_constraints)
        c.turn = py.turn is not None
        if py.turn is not None:
            c.turn_start, c.turn_stop = py.turn.start, py.turn.stop
            c.turn_rate, c.turn_lookahead = py.turn.rate, py.turn.lookahead
        self._filled = s

    def step(self, state: ControllerState, pose: np.ndarray, xi0: np.ndarray, ref: np.ndarray,
             obstacles: np.ndarray, segments: np.ndarray, blind: bool = False
             ) -> tuple[StepOutput, ControllerState]:
        """:meth:`Controller.step <.controller.Controller.step>`, in C. Beyond
        :data:`MAX_OBSTACLES` obstacles (walls: :data:`MAX_WALLS`), the nearest to P."""
        if self.python.settings is not self._filled:
            self._fill_settings()
        obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 5)
        segments = np.asarray(segments, dtype=float).reshape(-1, 4)
        index = None
        if len(obstacles) > MAX_OBSTACLES:
            d = np.hypot(*(obstacles[:, :2] - np.asarray(xi0, float)).T)
            index = np.sort(np.argsort(np.where(np.isfinite(d), d, np.inf),
                                       kind="stable")[:MAX_OBSTACLES])
            obstacles = obstacles[index]
        if len(segments) > MAX_WALLS:
            segments = segments[:MAX_WALLS]
        i = self._in
        self._pose[:], self._xi0[:] = pose, xi0
        self._ref[:] = np.asarray(ref, dtype=float).reshape(self._ref.shape)
        i.n_obstacles, i.n_walls, i.blind = len(obstacles), len(segments), bool(blind)
        self._obs[: len(obstacles)] = obstacles
        self._walls[: len(segments)] = segments
        fault = getattr(self.backend, "qp_fault", None)
        i.qp_fault = QP_FAULTS[fault() if fault is not None else None]
        self._plan[:] = np.asarray(state.plan, dtype=float).reshape(self._plan.shape)
        self._u_last[:] = state.u_last
        self._u_last2[:] = state.u_before
        s = self._state
        s.failures, s.turning, s.turn_blocked = state.failures, state.turning, state.turn_blocked
        if self._step(*self._args):
            raise RuntimeError("mpc_controller_step_state refused its arguments")
        return self._outputs(index)

    def brake(self, state: ControllerState, pose: np.ndarray, xi0: np.ndarray,
              outcome: Outcome = Outcome.HOLD) -> tuple[StepOutput, ControllerState]:
        """:meth:`Controller.brake <.controller.Controller.brake>` (a node's watchdogs), in
        C: ``mpc_controller_brake_state``, which needs no QP."""
        if self.python.settings is not self._filled:
            self._fill_settings()
        self._plan[:] = np.reshape(state.plan, self._plan.shape)
        self._u_last[:] = state.u_last
        self._u_last2[:] = state.u_before
        s = self._state
        s.failures, s.turning, s.turn_blocked = state.failures, state.turning, state.turn_blocked
        point = (ctypes.c_double * 2)(*np.asarray(xi0, dtype=float))
        where = (ctypes.c_double * 3)(*np.asarray(pose, dtype=float))
        if self._brake(ctypes.byref(self._settings), ctypes.byref(s), where, point,
                       int(outcome), ctypes.byref(self._out), ctypes.byref(self._next)):
            raise RuntimeError("mpc_controller_brake_state refused its arguments")
        return self._outputs(None, f"not solved ({outcome.name.lower()})")

    def _outputs(self, index: np.ndarray | None, status: str | None = None
                 ) -> tuple[StepOutput, ControllerState]:
        out, nxt = self._out, self._next
        (h, l, dl, source, relaxed, plan_u, plan_xi, slack, u, wheels, predicted, next_plan,
         next_u, next_u2) = self._views
        source = source.astype(np.int64)
        if index is not None:  # back to the caller's obstacle indices
            obstacle = (source >= 0) & (source != INACTIVE)
            source[obstacle] = index[source[obstacle]]
        planes = HalfPlanes(h.copy(), l.copy(), dl.copy(), source, relaxed.astype(bool))
        outcome = Outcome(out.outcome)
        status = status or ("solved" if out.solved else (
            "not solved (blind)" if outcome == Outcome.BLIND else "failed (C step)"))
        result = StepResult(plan_u.copy(), plan_xi.copy(), slack.copy(), bool(out.solved),
                            status)
        step = StepOutput(u.copy(), wheels.copy(), outcome, result, planes, predicted.copy(),
                          bool(out.turning), bool(out.limit_conflict))
        state = ControllerState(next_plan.copy(), next_u.copy(), int(nxt.failures),
                                bool(nxt.turning), bool(nxt.turn_blocked), next_u2.copy())
        return step, state


def c_step_or_python(python: Controller, notify: Callable[[str], None]
                     ) -> Controller | CController:
    """The C step of ``python``'s controller, or ``python`` itself with one line why."""
    try:
        return CController(python)
    except CStepUnavailable as err:
        notify(f"C step unavailable: {err}; running the Python step")
        return python
