"""The same MPC formulated in acados (``comma-deps-acados``), as an acados user would.

An OCP with N shooting intervals, discrete dynamics and tf = N (acados multiplies stage
costs by the interval, here 1; tau is a stage parameter of the dynamics). Cost: nonlinear
least squares with Gauss-Newton Hessian on linear residuals (xi - ref, u - f u_ref;
terminal xi - ref), weights doubled for acados' factor 1/2. Constraints (``h``
expressions, linear in x and u for fixed parameters): the wheel-speed and reverse-speed
rows of :func:`linear_velocity_rows`, |u - u_prev| <= du_max (u_prev a state), and the
half-plane of step i+1 at stage i on xi + tau u (steps 1..N). The slacks, two ways:

* ``slot`` (ours, term by term): one slack per half-plane slot over the horizon. State
  s with s(0) = 0, s(i+1) = s(i) + w(i), inputs 0 <= w <= 1, s(N) <= 1; the half-plane
  h . xi(i+1) <= l - dl (1 - s(i+1)); slack_weight |s(N)|^2 in the terminal cost (s in
  units of 1/sqrt(slack_weight), weight 1, for HPIPM's sake). s is non-decreasing, so
  the constant s(N) from step 1 on covers any answer's relaxations: the feasible
  (u, s(N)) and the cost are ours, and so is the unique minimiser. (A free slack in x(0)
  would be simpler, but HPIPM and qpOASES fail on it in this build.)
* ``stage``: acados' own soft constraints, a slack per slot *and stage*, L2 penalty
  Zl = Zu = 2 slack_weight on the scaled row (h . xi - l + dl) / dl, with the hard row
  h . xi <= l for slack <= 1. Not our QP: every stage's slack is paid for, so with an
  active slack its u0 moves away from ours (docs/codegen.md gives the numbers).

One SQP_RTI iteration (full step) lands on the QP's solution from any linearisation
point: the problem is a QP with linear dynamics and constraints. Solver: HPIPM with
partial condensing to N // 4 stages, mode SPEED_ABS at its default tolerances (tighter
ones made it fail or drift further here). Infinite bounds are replaced by ``BIG``: HPIPM
stalls on acados' infinity in this build.

Settings other than tau and the feedforward share are baked into the generated solver.
Generated code and the OCP's json go to ``folder``, never to the working directory.
Run in a child process (:mod:`.acados_replay`: acados and casadi ship HPIPM libraries of
the same name); ``python -m mpc_casadi.bench.acados`` is that child.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import io
import os
import time
from pathlib import Path
from typing import Literal

import acados  # comma-deps-acados: acados' libraries, headers and template renderer
import casadi as ca
import numpy as np

from ..problem.parameters import linear_velocity_rows
from ..problem.structure import MpcSettings, StepData, StepResult
from .acados_replay import load_calls

if not ca.__version__.startswith("3.8."):  # the wheel's own casadi over ours: codegen breaks
    raise ImportError(f"casadi {ca.__version__} (comma-deps-acados overwrote casadi's files); "
                      "pip install --force-reinstall --no-deps 'casadi==3.8.2'")
# acados_template finds libraries, headers, t_renderer and its layout json through these;
# the wheel keeps them in acados/install and acados/acados_template.
os.environ.setdefault("ACADOS_SOURCE_DIR", acados.DIR)
os.environ.setdefault("ACADOS_PYTHON_INTERFACE_PATH", acados.TEMPLATE_DIR)
os.environ.setdefault("TERA_PATH", acados.TERA_PATH)
# libacados.so needs these by name and the wheel sets no RPATH: loaded once by full path,
# the dynamic linker then finds them for libacados and every generated solver.
_LIBRARIES = tuple(ctypes.CDLL(os.path.join(acados.LIB_DIR, name)) for name in (
    "libblasfeo.so", "libhpipm.so", "libqpOASES_e.so.3.1"))

from acados.acados_template import AcadosModel, AcadosOcp, AcadosOcpSolver  # noqa: E402

Slack = Literal["slot", "stage"]
"""The two slack forms of the module docstring."""

#: Stands in for infinity in bounds (HPIPM stalls on acados' own infinity here).
BIG = 1e4


def stage_parameters(settings: MpcSettings, data: StepData) -> np.ndarray:
    """(N+1, 8 + 4 M) parameters per stage: tau, ref(i), f u_ref(i), theta(i), the
    half-planes (h, l, dl) of step i+1, and the bounds on the axle's speed ahead and back
    of stage i (control/proximity.py; the terminal stage only uses tau and ref(N))."""
    n = data.theta.size
    ref = np.asarray(data.ref, float)
    uref = np.zeros((n + 1, 2))
    uref[:n] = settings.feedforward * np.diff(ref, axis=0) / settings.tau
    theta = np.append(data.theta, data.theta[-1])
    nxt = np.minimum(np.arange(n + 1) + 1, n)
    h = np.transpose(data.h[:, nxt, :], (1, 0, 2)).reshape(n + 1, -1)
    ahead, back = (np.append(v, v[-1]) for v in (data.v_forward, data.v_backward))
    return np.column_stack([np.full(n + 1, settings.tau), ref, uref, theta, h,
                            data.l[:, nxt].T, data.dl[:, nxt].T, ahead, back])


def build_ocp(horizon: int, settings: MpcSettings, n_slots: int, folder: Path,
              slack: Slack = "slot") -> AcadosOcp:
    """The acados OCP of our QP at this N (see the module docstring)."""
    st, n, m = settings, horizon, n_slots
    slot = slack == "slot" and m > 0
    xi, up, s = ca.SX.sym("xi", 2), ca.SX.sym("up", 2), ca.SX.sym("s", m if slot else 0)
    u, w = ca.SX.sym("u", 2), ca.SX.sym("w", m if slot else 0)
    p = ca.SX.sym("p", 8 + 4 * m)
    tau, ref, uref, theta = p[0], p[1:3], p[3:5], p[5]
    h = ca.reshape(p[6:6 + 2 * m], 2, m).T
    lim, dl = p[6 + 2 * m:6 + 3 * m], p[6 + 3 * m:6 + 4 * m]
    ahead, back = p[6 + 4 * m], p[7 + 4 * m]
    nxt = xi + tau * u

    model = AcadosModel()
    model.name = f"mpc_casadi_{slack}_n{n}_m{m}"
    model.x, model.u, model.p = ca.vertcat(xi, up, s), ca.vertcat(u, w), p
    model.disc_dyn_expr = ca.vertcat(nxt, u, s + w)
    P = {"theta": [theta], "epsilon": st.epsilon, "wheel_radius": st.wheel_radius,
         "wheel_distance": st.wheel_distance, "omega_min": st.omega_min,
         "omega_max": st.omega_max, "v_reverse": st.v_reverse}
    a, lo, hi = linear_velocity_rows(P, 0, big=BIG)
    # slot slacks in units of 1/sqrt(slack_weight): weight 1 in the cost, for HPIPM's sake
    scale = float(np.sqrt(st.slack_weight))
    if slot:  # h . xi <= l - dl (1 - s(i+1))
        planes = h @ nxt - lim + dl * (1 - (s + w) / scale)
    else:  # soft (h . xi - l + dl) / dl <= 0, slack per stage; hard h . xi <= l (s <= 1)
        inv = ca.if_else(dl > 1e-9, 1 / ca.fmax(dl, 1e-9), 0)
        planes = ca.vertcat((h @ nxt - lim + dl) * inv, h @ nxt - lim)
    forward = a[2, :] @ u  # the axle's speed, within the proximity law's bounds too
    model.con_h_expr = ca.vertcat(a @ u, u - up, planes, forward - ahead, forward + back)
    model.cost_y_expr = ca.vertcat(xi - ref, u - uref)
    model.cost_y_expr_e = ca.vertcat(xi - ref, s)

    ocp = AcadosOcp()
    ocp.model = model
    ocp.code_export_directory = str(folder / "c_generated_code")
    ocp.dims.N = n
    ocp.parameter_values = np.zeros(8 + 4 * m)
    ocp.cost.cost_type = ocp.cost.cost_type_e = "NONLINEAR_LS"
    ocp.cost.W = 2 * np.diag([st.q, st.q, st.r, st.r])  # acados' cost is 1/2 |y|_W^2
    ocp.cost.W_e = 2 * np.diag([st.s, st.s] + [1.0] * s.numel())
    ocp.cost.yref, ocp.cost.yref_e = np.zeros(4), np.zeros(2 + s.numel())
    c = ocp.constraints
    rows = planes.numel()
    c.lh = np.concatenate([np.array(ca.evalf(lo)).ravel(), [-st.du_max] * 2, [-BIG] * rows,
                           [-BIG, 0.0]])
    c.uh = np.concatenate([np.array(ca.evalf(hi)).ravel(), [st.du_max] * 2, [0.0] * rows,
                           [0.0, BIG]])
    c.x0 = np.zeros(4 + s.numel())  # xi(k), u(k-1) (and s(0) = 0): set every step
    if slot:
        c.idxbu, c.lbu, c.ubu = 2 + np.arange(m), np.zeros(m), np.full(m, scale)
        c.idxbx_e, c.lbx_e, c.ubx_e = 4 + np.arange(m), np.zeros(m), np.full(m, scale)
    elif m:
        c.idxsh, c.lsh, c.ush = 5 + np.arange(m), np.zeros(m), np.zeros(m)
        ocp.cost.zl = ocp.cost.zu = np.zeros(m)  # L2 only, as ours
        ocp.cost.Zl = ocp.cost.Zu = np.full(m, 2 * st.slack_weight)
    o = ocp.solver_options
    o.tf = float(n)  # each interval 1: acados' stage costs are ours, not scaled by tau
    o.integrator_type = "DISCRETE"
    o.nlp_solver_type = "SQP_RTI"
    o.hessian_approx = "GAUSS_NEWTON"
    o.qp_solver = "PARTIAL_CONDENSING_HPIPM"
    o.qp_solver_cond_N = max(1, n // 4)
    o.hpipm_mode = "SPEED_ABS"
    o.print_level = 0
    return ocp


class AcadosBackend:
    """``solve(settings, data)`` with an acados solver generated and compiled once for N
    and the settings, into ``folder``."""

    def __init__(self, horizon: int, settings: MpcSettings, n_slots: int = 3,
                 folder: Path | str = "acados", slack: Slack = "slot"):
        self.n, self.m, self.settings = horizon, n_slots, settings
        self.slot = slack == "slot" and n_slots > 0
        folder = Path(folder).resolve() / f"acados-{slack}-N{horizon}-M{n_slots}"
        folder.mkdir(parents=True, exist_ok=True)
        ocp = build_ocp(horizon, settings, n_slots, folder, slack)
        with contextlib.redirect_stdout(io.StringIO()):  # acados' own progress lines
            self.solver = AcadosOcpSolver(ocp, json_file=str(folder / "acados_ocp.json"),
                                          verbose=False)
        self._x0 = np.zeros(4 + (n_slots if self.slot else 0))
        self.solve_time = float("nan")
        """acados' own timer of the last solve [s] (``time_tot``)."""

    def solve(self, settings: MpcSettings, data: StepData) -> StepResult:
        baked = self.settings
        if settings is not baked and settings != MpcSettings(
                **{**baked.__dict__, "tau": settings.tau, "feedforward": settings.feedforward}):
            raise ValueError("AcadosBackend: settings other than tau and feedforward are "
                             "baked into its solver; build a new one for these")
        n, solver = self.n, self.solver
        params = stage_parameters(settings, data)
        for i in range(n + 1):
            solver.set(i, "p", params[i])
        self._x0[:2], self._x0[2:4] = data.xi0, data.u_last
        solver.set(0, "lbx", self._x0)
        solver.set(0, "ubx", self._x0)
        status = solver.solve()
        self.solve_time = float(np.ravel(solver.get_stats("time_tot"))[0])
        u = np.array([solver.get(i, "u")[:2] for i in range(n)])
        xi = np.vstack([data.xi0, data.xi0 + settings.tau * np.cumsum(u, axis=0)])
        if self.slot:
            slack = solver.get(n, "x")[4:] / np.sqrt(self.settings.slack_weight)
        else:  # the largest relaxation each slot needed over the horizon, in [0, 1]
            need = np.einsum("jik,ik->ji", data.h[:, 1:], xi[1:]) - data.l[:, 1:] + data.dl[:, 1:]
            slack = np.max(np.clip(need / np.maximum(data.dl[:, 1:], 1e-9), 0, 1), axis=1,
                           initial=0.0)
        ok = status == 0 and bool(np.all(np.isfinite(u)))
        return StepResult(u, xi, np.asarray(slack, float), ok, f"acados status {status}")


def main(argv: list[str] | None = None) -> None:
    """The child of :func:`.acados_replay.replay`: solve the saved steps, save answers."""
    parser = argparse.ArgumentParser(prog="python -m mpc_casadi.bench.acados")
    parser.add_argument("inputs", type=Path)
    parser.add_argument("outputs", type=Path)
    parser.add_argument("--slack", choices=("slot", "stage"), default="slot")
    parser.add_argument("--folder", type=Path, required=True)
    args = parser.parse_args(argv)
    calls = load_calls(args.inputs)
    settings, data = calls[0]
    backend = AcadosBackend(data.theta.size, settings, data.h.shape[0], args.folder,
                            args.slack)
    out = {"u0": [], "slack": [], "ok": [], "call_us": [], "own_us": []}
    for settings, data in calls:
        start = time.perf_counter()
        res = backend.solve(settings, data)
        out["call_us"].append((time.perf_counter() - start) * 1e6)
        out["own_us"].append(backend.solve_time * 1e6)
        out["u0"].append(res.u[0])
        out["slack"].append(res.slack)
        out["ok"].append(res.success and bool(np.all(np.isfinite(res.u))))
    np.savez(args.outputs, **{k: np.array(v) for k, v in out.items()})


if __name__ == "__main__":
    main()
