"""The same MPC formulated in do-mpc (optional ``peers`` extra), as a user would with it.

Same model, cost, wheel-speed and acceleration constraints and half-planes, solved by
do-mpc's default NLP route (IPOPT). The difference a do-mpc user gets: its soft
constraints carry one slack per constraint and stage with a linear penalty, not one
slack per obstacle over the horizon, so its first input is close to, not equal to, ours
when a slack is active. The half-plane of step i+1 is imposed at stage i on the
predicted position xi + tau u, which covers steps 1..N as in the Opti form.
"""

from __future__ import annotations

import contextlib
import io
import warnings

import casadi as ca
import numpy as np

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # do-mpc warns about its optional features on import
    import do_mpc

from ..problem.structure import MpcSettings, StepData, StepResult


class DoMpcBackend:
    """``solve(settings, data)`` with a do-mpc MPC built once for N and the settings."""

    def __init__(self, horizon: int, settings: MpcSettings, n_slots: int = 3):
        self.n, self.m = horizon, n_slots
        self.settings = settings
        st, n, m = settings, horizon, n_slots
        model = do_mpc.model.Model("discrete")
        xi = model.set_variable("_x", "xi", (2, 1))
        up = model.set_variable("_x", "up", (2, 1))
        u = model.set_variable("_u", "u", (2, 1))
        ref = model.set_variable("_tvp", "ref", (2, 1))
        uref = model.set_variable("_tvp", "uref", (2, 1))
        theta = model.set_variable("_tvp", "theta")
        h = model.set_variable("_tvp", "h", (m, 2))
        lim = model.set_variable("_tvp", "l", (m, 1))
        dl = model.set_variable("_tvp", "dl", (m, 1))
        model.set_rhs("xi", xi + st.tau * u)
        model.set_rhs("up", u)
        model.setup()

        mpc = do_mpc.controller.MPC(model)
        mpc.settings.n_horizon = n
        mpc.settings.t_step = st.tau
        mpc.settings.store_full_solution = False
        mpc.settings.nlpsol_opts = {"ipopt.print_level": 0, "ipopt.sb": "yes",
                                    "print_time": 0, "ipopt.tol": 1e-9}
        mpc.set_objective(lterm=st.q * ca.sumsqr(xi - ref) + st.r * ca.sumsqr(u - uref),
                          mterm=st.s * ca.sumsqr(xi - ref))
        mpc.set_rterm(u=0.0)
        c, s_ = ca.cos(theta), ca.sin(theta)
        k = st.wheel_distance / st.epsilon
        wheel = ca.vertcat(ca.horzcat(2 * c - k * s_, 2 * s_ + k * c),
                           ca.horzcat(2 * c + k * s_, 2 * s_ - k * c)) / (2 * st.wheel_radius)
        mpc.set_nl_cons("wheel_hi", wheel @ u, ub=st.omega_max)
        mpc.set_nl_cons("wheel_lo", -(wheel @ u), ub=-st.omega_min)
        mpc.set_nl_cons("acc_hi", u - up, ub=st.du_max)
        mpc.set_nl_cons("acc_lo", up - u, ub=st.du_max)
        if m:
            nxt = xi + st.tau * u
            # relaxed by at most dl: (h.xi - l + dl) / dl <= eps, eps in [0, 1]
            scaled = (ca.mtimes(h, nxt) - lim + dl) / ca.fmax(dl, 1e-9)
            mpc.set_nl_cons("planes", scaled, ub=0.0, soft_constraint=True,
                            penalty_term_cons=st.slack_weight, maximum_violation=1.0)
        template = mpc.get_tvp_template()
        self._template = template
        self._data: StepData | None = None

        def tvp(_t):
            d = self._data
            if d is None:  # called once by setup
                return template
            for i in range(n + 1):
                j = min(i, n - 1)
                template["_tvp", i, "ref"] = d.ref[i]
                nxt_ref = d.ref[min(i + 1, n)]
                template["_tvp", i, "uref"] = st.feedforward * (nxt_ref - d.ref[i]) / st.tau
                template["_tvp", i, "theta"] = d.theta[j]
                if m:
                    template["_tvp", i, "h"] = d.h[:, min(i + 1, n), :]
                    template["_tvp", i, "l"] = d.l[:, min(i + 1, n)]
                    # inactive slots (dl = 0) are hard constraints with l = 1 far away
                    template["_tvp", i, "dl"] = np.maximum(d.dl[:, min(i + 1, n)], 1e-6)
            return template

        mpc.set_tvp_fun(tvp)
        with contextlib.redirect_stdout(io.StringIO()):
            mpc.setup()
        self.mpc = mpc
        self._guess = False

    def solve(self, settings: MpcSettings, data: StepData) -> StepResult:
        n, m = self.n, self.m
        self._data = data
        x0 = np.concatenate([data.xi0, data.u_last]).reshape(-1, 1)
        self.mpc.x0 = x0
        if not self._guess:
            self.mpc.set_initial_guess()
            self._guess = True
        with contextlib.redirect_stdout(io.StringIO()):
            u0 = np.asarray(self.mpc.make_step(x0)).ravel()
        ok = bool(self.mpc.solver_stats.get("success", False)) and np.all(np.isfinite(u0))
        u = np.tile(u0, (n, 1))
        xi = np.vstack([data.xi0, data.xi0 + settings.tau * np.cumsum(u, axis=0)])
        return StepResult(u, xi, np.zeros(m), ok, self.mpc.solver_stats.get("return_status", ""))
