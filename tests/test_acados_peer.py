"""acados (mpc_casadi/bench/acados.py) against our compiled solver on a recorded loop.

Needs comma-deps-acados installed after the project (then casadi 3.8.2 again, see
docs/codegen.md). Skipped without it, unless the run asks for it with ``-m peers``:
then a missing acados fails the run. acados runs in a child process
(mpc_casadi/bench/acados_replay.py), as in the benchmark: its HPIPM library must not meet
casadi's in this one.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mpc_casadi.bench import acados_replay
from mpc_casadi.bench.horizon import record
from mpc_casadi.codegen import cached_solver

pytestmark = [pytest.mark.peers, pytest.mark.slow]  # a recorded loop, replayed in acados

MISSING = acados_replay.missing()

N, STEPS = 10, 120


def crossed(data, by: float = 0.5):
    """The step with the nearest slot's relaxable margin crossed by ``by`` dl at every
    step of the horizon: its slack must be active."""
    j = int(np.argmin(data.l[:, 1] - data.h[:, 1] @ data.xi0))
    l = data.l.copy()
    l[j] = data.h[j] @ data.xi0 + (1 - by) * data.dl[j] + 0.01
    return replace(data, l=l)


@pytest.fixture(scope="module")
def loop(request, tmp_path_factory):
    """Recorded steps and the same every 10th with a crossed margin; our answers and
    acados' in both slack forms, and the folder acados works in."""
    if MISSING:
        if "peers" in (request.config.getoption("markexpr") or ""):
            pytest.fail(f"-m peers asks for acados, which does not import: {MISSING}")
        pytest.skip(f"needs acados (comma-deps-acados, docs/codegen.md): {MISSING}")
    structure, calls = record(N, STEPS, None, lambda _msg: None)
    calls += [(s, crossed(d)) for s, d in calls[::10]]
    compiled = cached_solver(structure, None, lambda _msg: None)
    ours = [compiled.solve(s, d) for s, d in calls]
    folder = tmp_path_factory.mktemp("acados")
    got = {slack: acados_replay.replay(N, calls, folder, slack) for slack in ("slot", "stage")}
    return ours, got, calls, folder


def test_slack_idle_steps_agree_to_hpipm_accuracy(loop):
    ours, got, _, _ = loop
    idle = [i for i, r in enumerate(ours) if r.success and np.max(r.slack) < 1e-6]
    assert len(idle) > 0.8 * STEPS
    u0 = np.array([ours[i].u[0] for i in idle])
    for slack, res in got.items():
        assert res["ok"][idle].all(), slack
        # HPIPM's SPEED_ABS mode at its default tolerance: ~1e-5 (2.4e-5 on the steps
        # where the proximity law's speed rows bind), not DAQP's 1e-12
        assert np.max(np.abs(res["u0"][idle] - u0)) < 4e-5, slack


def test_active_slack_slot_form_is_our_qp_stage_form_is_not(loop):
    ours, got, _, _ = loop
    active = [i for i, r in enumerate(ours) if r.success and np.max(r.slack) > 1e-3]
    assert len(active) >= 5
    u0 = np.array([ours[i].u[0] for i in active])
    slot, stage = got["slot"], got["stage"]
    ok = slot["ok"][active]
    assert ok.mean() > 0.8  # HPIPM meets NaN on the odd one (s_p = 1e9)
    assert np.max(np.abs(slot["u0"][active][ok] - u0[ok])) < 2e-5  # as on slack-idle steps
    want = np.array([ours[i].slack for i in active])
    assert np.max(np.abs(slot["slack"][active][ok] - want[ok])) < 1e-4
    # a slack per stage, each weighted, is another problem: its answer moves away
    solved = [k for k, i in enumerate(active) if stage["ok"][i]]
    assert solved
    assert np.max(np.abs(stage["u0"][active][solved] - u0[solved])) > 1e-3


def test_other_settings_are_refused(loop):
    _, _, calls, folder = loop
    changed = [calls[0], (replace(calls[1][0], q=2.0), calls[1][1])]
    with pytest.raises(RuntimeError, match="baked into its solver"):
        acados_replay.replay(N, changed, folder, "slot")
