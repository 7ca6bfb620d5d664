"""What the C shares with the Python comes from the Python: the numbers of ``mpc_shared.h``
(codegen/shared.py) are the Python definitions, exactly, and follow an edit of them into
the compiled step; the ctypes structs are checked field by field against the C's
``offsetof`` (codegen/controller.py, control/c_step.py); every compile line keeps the
C's rounding (``-ffp-contract=off``); the generated README's defaults are the Python's."""

from __future__ import annotations

import ctypes
import re
import subprocess

import numpy as np
import pytest

from mpc_casadi.anchor import effective
from mpc_casadi.codegen import anchor, anchor_structs, controller, shared
from mpc_casadi.codegen.build import find_compiler
from mpc_casadi.codegen.cache import structure_key
from mpc_casadi.codegen.layout import layout_mismatch
from mpc_casadi.control import c_step, constraints, proximity, recovery, turning
from mpc_casadi.control import controller as py_controller
from mpc_casadi.control.c_step import CController, CStepUnavailable, c_step_or_python
from mpc_casadi.perception import social
from mpc_casadi.problem import step_constants
from mpc_casadi.sim import adapters
from mpc_casadi.sim.config import scenario_from_dict

_SCALAR = re.compile(r"static const double (\w+) = ([^;]+);")
_ARRAY = re.compile(r"static const double (\w+)\[N_\w+\] = \{([^}]*)\};")
_INT = re.compile(r"#define (\w+) (-?\d+)\b")


def header_values(text: str) -> dict[str, object]:
    values: dict[str, object] = {k: float(v) for k, v in _SCALAR.findall(text)}
    values.update({k: tuple(float(x) for x in v.split(",")) for k, v in _ARRAY.findall(text)})
    values.update({k: int(v) for k, v in _INT.findall(text) if not k.startswith("N_")})
    return values


def test_the_header_holds_each_python_definition_exactly():
    values = header_values(shared.shared_header())
    assert values == {name: v for name, (v, _) in shared.shared_values().items()}
    # the Python step uses these very objects, under the names the C uses
    assert (py_controller.CHECK_TOL, py_controller.SLACK_ACTIVE, py_controller.ESCAPE_TOL
            ) == (values["CHECK_TOL"], values["SLACK_ACTIVE"], values["ESCAPE_TOL"])
    assert (constraints.YIELD_SPEED, constraints.YIELD_CLEARANCE, constraints.REACH_TOL
            ) == (values["YIELD_SPEED"], values["YIELD_CLEARANCE"], values["REACH_TOL"])
    assert (recovery.TURN_SHARES, recovery.SPEED_SHARES, recovery.CREEP, recovery.NEAR,
            recovery.CLOSING_STEPS) == (values["TURN_SHARES"], values["SPEED_SHARES"],
                                        values["CREEP_SPEED"], values["NEAR"],
                                        values["CLOSING_STEPS"])
    assert (proximity.BRAKE_SHARE, proximity.MAX_APPROACH, proximity.LOOKAHEAD,
            proximity.NO_LIMIT) == (values["BRAKE_SHARE"], values["MAX_APPROACH"],
                                    values["LOOKAHEAD"], values["NO_SPEED_LIMIT"])
    assert turning.TURN_PROGRESS == values["TURN_PROGRESS"]


def test_a_value_that_needs_all_17_digits_reaches_the_compiled_c_unchanged(tmp_path,
                                                                         monkeypatch):
    """An edit of a Python constant changes the C: the header's numbers, compiled, print
    back as the Python's (one in a form that a short decimal would round)."""
    odd = 0.1 + 0.2  # 0.30000000000000004
    monkeypatch.setattr(step_constants, "ESCAPE_TOL", odd)
    monkeypatch.setattr(step_constants, "LOOKAHEAD", 7)
    monkeypatch.setattr(step_constants, "SPEED_SHARES", (-1.0, 0.25, 1.0))
    (tmp_path / shared.SHARED_HEADER).write_text(shared.shared_header())
    (tmp_path / "show.c").write_text(
        '#include <stdio.h>\n#include "mpc_shared.h"\n'
        'int main(void) { printf("%.17g %d %d %.17g\\n", ESCAPE_TOL, LOOKAHEAD, '
        'N_SPEED_SHARES, SPEED_SHARES[1]); return 0; }\n')
    cc = find_compiler()
    if cc is None:
        pytest.skip("no C compiler")
    subprocess.run([cc, "-o", "show", "show.c"], cwd=tmp_path, check=True)
    out = subprocess.run([str(tmp_path / "show")], capture_output=True, text=True,
                         check=True).stdout.split()
    assert (float(out[0]), int(out[1]), int(out[2]), float(out[3])) == (odd, 7, 3, 0.25)


def test_an_edited_constant_gives_other_cache_keys(monkeypatch):
    sc = scenario_from_dict({"name": "key", "reference": {"waypoints": [[0, 0], [1, 0]]}})
    structure = adapters.build_controller(sc, notify=lambda _: None).structure
    before = structure_key(structure), anchor.library_key()
    monkeypatch.setattr(effective, "ACROSS_SPEED", 0.06)  # a number of the anchor layer
    after = structure_key(structure), anchor.library_key()
    assert before[0] != after[0] and before[1] != after[1]


def behind() -> dict:
    """A robot whose reference lies behind it: it turns on the spot."""
    return {"name": "turn", "duration": 2.0, "robot": {"start": [0.0, 0.0, 0.3]},
            "reference": {"waypoints": [[0.0, 0.0], [-3.0, 0.5]], "speed": 0.4}}


def turning_steps(ctrl, steps: int = 6) -> tuple[list[bool], list[bool]]:
    """(Python's, C's) turning flags over ``steps`` steps from rest, both given the state
    and inputs of the Python's run."""
    python = ctrl.python
    state, pose = python.initial_state(), np.array([0.0, 0.0, 0.3])
    eps, n = python.settings.epsilon, python.structure.horizon
    ref = np.linspace([0.0, 0.0], [-3.0, 0.5], n + 1)
    py_flags, c_flags = [], []
    for _ in range(steps):
        xi0 = pose[:2] + eps * np.array([np.cos(pose[2]), np.sin(pose[2])])
        args = (pose, xi0, ref, np.zeros((0, 5)), np.zeros((0, 4)))
        py, nxt = python.step(state, *args)
        c, _ = ctrl.step(state, *args)
        py_flags.append(py.turning)
        c_flags.append(c.turning)
        omega = (np.cos(pose[2]) * py.u[1] - np.sin(pose[2]) * py.u[0]) / eps
        pose = pose + python.settings.tau * np.array([0.0, 0.0, omega])
        state = nxt
    return py_flags, c_flags


@pytest.mark.slow
def test_an_edited_turn_factor_changes_what_the_compiled_step_does(tmp_path, monkeypatch):
    """The step compiled with TURN_PROGRESS raised beyond any turn never accepts one; the
    Python (its names bound at import) and the step compiled from the shipped value turn."""
    doc = behind()
    shipped = adapters.build_controller(scenario_from_dict(doc, "turn"), notify=lambda _: None)
    assert isinstance(shipped, CController)  # the default step
    py_flags, c_flags = turning_steps(shipped)
    assert any(py_flags) and c_flags == py_flags
    monkeypatch.setattr(step_constants, "TURN_PROGRESS", 1e6)
    edited = adapters.build_controller(scenario_from_dict(doc, "turn"), cache_dir=tmp_path,
                                       notify=lambda _: None)
    py_flags, c_flags = turning_steps(edited)
    assert any(py_flags) and not any(c_flags)


def reordered(struct: type, a: str, b: str) -> type:
    fields = list(struct._fields_)
    names = [name for name, _ in fields]
    i, j = names.index(a), names.index(b)
    fields[i], fields[j] = fields[j], fields[i]
    return type(struct.__name__, (ctypes.Structure,), {"_fields_": fields})


@pytest.fixture(scope="module")
def compiled():
    sc = scenario_from_dict({"name": "layout", "reference": {"waypoints": [[0, 0], [1, 0]]}})
    return adapters.build_controller(sc, notify=lambda _: None)


def test_the_ctypes_structs_match_the_c_field_by_field(compiled):
    n, m = compiled.structure.horizon, compiled.structure.n_slots
    c_step.check_layout(compiled.backend, controller.ctypes_structs(n, m))  # no error


def test_a_reordered_field_is_refused_with_one_line_though_the_sizes_match(compiled,
                                                                           monkeypatch):
    n, m = compiled.structure.horizon, compiled.structure.n_slots
    settings, inputs, state, outputs = controller.ctypes_structs(n, m)
    swapped = reordered(settings, "turn_start", "turn_stop")
    assert ctypes.sizeof(swapped) == ctypes.sizeof(settings)  # a size check misses it
    with pytest.raises(CStepUnavailable) as err:
        c_step.check_layout(compiled.backend, (swapped, inputs, state, outputs))
    c_at, py_at = settings.turn_stop.offset, swapped.turn_stop.offset
    assert c_at != py_at
    assert str(err.value) == (f"{compiled.backend.library}: the ctypes structs do not match "
                              f"the C step's: mpc_settings.turn_stop is at byte {c_at} in the "
                              f"C, {py_at} in the ctypes structs")
    # an int moved before a double: the offsets after it (and the padding) move
    moved = reordered(state, "failures", "u_last")
    with pytest.raises(CStepUnavailable, match=r"mpc_state\.failures is at byte "
                       rf"{state.failures.offset} in the C, {moved.failures.offset} in"):
        c_step.check_layout(compiled.backend, (settings, inputs, moved, outputs))
    # the controller refuses its C step, and runs the Python one with one line why
    monkeypatch.setattr(c_step, "ctypes_structs",
                        lambda *_: (swapped, inputs, state, outputs))
    lines = []
    python = compiled.python if isinstance(compiled, CController) else compiled
    assert c_step_or_python(python, lines.append) is python
    assert len(lines) == 1 and str(err.value) in lines[0]


def test_the_anchor_generator_s_structs_are_checked_field_by_field_too():
    gen = anchor.compiled_anchor_generator(notify=lambda _: None)
    table = gen._lib.anchor_offsets
    assert layout_mismatch(table, anchor_structs.struct_map()) is None
    swapped = reordered(anchor_structs.ParamsC, "margin_before", "margin_after")
    assert ctypes.sizeof(swapped) == ctypes.sizeof(anchor_structs.ParamsC)
    before = anchor_structs.ParamsC.margin_after.offset
    assert layout_mismatch(table, anchor_structs.struct_map(params=swapped)) == (
        f"anchor_params.margin_after is at byte {before} in the C, {before - 8} in the "
        "ctypes structs")


def test_every_compile_line_keeps_the_c_s_rounding(compiled):
    from mpc_casadi.codegen.generate import Generated

    gen = Generated(compiled.backend.library.parent, compiled.structure, 0)
    for cmd in (gen.library_command(), gen.driver_command(), gen.step_driver_command()):
        assert "-ffp-contract=off" in cmd
    assert "-ffp-contract=off" in anchor.CFLAGS


def test_the_generated_readme_gives_the_python_defaults(compiled):
    text = controller.readme(compiled.backend.structure, ("mpc_qp.c",), "-lm")
    turn, law = turning.DEFAULT_TURN, proximity.ProximitySpeed()
    for name, value in (("turn_start", turn.start), ("turn_stop", turn.stop),
                        ("turn_rate", turn.rate), ("turn_lookahead", turn.lookahead),
                        ("proximity_zone", law.zone), ("proximity_min_speed", law.min_speed),
                        ("person_clearance", constraints.PERSON_CLEARANCE),
                        ("predict_obstacles", 1), ("social", 0),
                        ("social_d_h0", social.PersonalSpace().d_h0),
                        ("social_d_left", social.PersonalSpace().sides()[1]),
                        ("pass_tilt", constraints.ConstraintParams(1, 1, 0.2, 0.4, 0.2,
                                                                   0.3).pass_tilt)):
        assert f".{name} = {value!r}" in text, name
