"""do-mpc (mpc_casadi/bench/peers.py, the ``peers`` extra) against our compiled solver on a
recorded loop: the same MPC formulated in another tool gives the same first input where
no slack is active (do-mpc's soft constraints differ from ours only when one is)."""

from __future__ import annotations

import numpy as np
import pytest

from mpc_casadi.bench.horizon import record
from mpc_casadi.codegen import cached_solver

pytestmark = pytest.mark.peers
peers = pytest.importorskip("mpc_casadi.bench.peers", reason="needs the 'peers' extra (do-mpc)")

N, STEPS = 10, 40


def test_do_mpc_agrees_with_the_compiled_step_where_no_slack_is_active():
    structure, calls = record(N, STEPS, None, lambda _msg: None)
    ours = cached_solver(structure, None, lambda _msg: None)
    peer = peers.DoMpcBackend(N, calls[0][0])
    du, idle = [], 0
    for settings, data in calls:
        a, b = ours.solve(settings, data), peer.solve(settings, data)
        assert a.success and b.success
        if np.max(a.slack) < 1e-6:
            idle += 1
            du.append(float(np.max(np.abs(a.u[0] - b.u[0]))))
    assert idle >= 0.8 * STEPS
    # IPOPT's interior point against an exact active set: close, not equal
    assert max(du) < 1e-3 and np.median(du) < 1e-4
