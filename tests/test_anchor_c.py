"""The compiled anchor-point generator (codegen/anchor.py, templates/anchor_points.c) gives
the answers of the Python one (anchor/algorithm.py) bit for bit: the same decisions (stop,
avoided and rejected obstacles, partitions, kinds, merging indices) and the same numbers,
on drawn crowds, on a detour longer than its first buffers, in the closed loop of the
thesis scenarios, and from the documented C program."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from support import PARAMS, scene, scenes

from mpc_casadi.anchor import AnchorParams, modify_trajectory
from mpc_casadi.anchor.algorithm import AnchorResult
from mpc_casadi.codegen import anchor as canchor
from mpc_casadi.sim import adapters
from mpc_casadi.sim.config import load_scenario
from mpc_casadi.sim.loop import run


@pytest.fixture(scope="module")
def generator(tmp_path_factory):
    return canchor.compiled_anchor_generator(tmp_path_factory.mktemp("anchor-cache"),
                                             notify=lambda _: None)


def c_step_scenario():
    """Thesis 5.6 with ``controller.step: c``."""
    scenario = load_scenario("scenarios/thesis_5_6_fast_crossing.yaml")
    return dataclasses.replace(
        scenario, controller=dataclasses.replace(scenario.controller, step="c"))


def assert_same(c: AnchorResult, py: AnchorResult) -> None:
    """Bit for bit: the C does the Python's arithmetic in its order, without fused
    multiply-adds, and NumPy's pairwise sums as NumPy does them."""
    assert (c.stop, c.rejected, c.avoided) == (py.stop, py.rejected, py.avoided)
    assert np.array_equal(c.t_new, py.t_new) and np.array_equal(c.t_ref, py.t_ref)
    assert np.array_equal(np.asarray(c.merging_point, float),
                          np.asarray(py.merging_point, float), equal_nan=True)
    for a, b in zip(c.avoidances, py.avoidances, strict=True):
        assert (a.k_c, a.n_c, a.t_c, a.v_r, a.kind, a.ref_index) == (
            b.k_c, b.n_c, b.t_c, b.v_r, b.kind, b.ref_index)
        for name in ("reference_point", "anchor_point", "start_point", "finish_point",
                     "merging_point", "corners"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name


@settings(max_examples=150, deadline=None)
@given(scenes)
def test_compiled_generator_decides_as_the_python_one_on_drawn_crowds(generator, scene):
    ref, robot, obs, walls = scene
    assert_same(generator(ref, robot, obs, walls, PARAMS),
                modify_trajectory(ref, robot, obs, walls, PARAMS))


def test_drawn_crowds_do_reach_every_kind_of_answer(generator):
    """The draws above are not all trivially clear: avoidances of every kind, rejected
    detours and a merged T_ref occur (seeds fixed here)."""
    kinds, stops, merged = set(), set(), 0
    for seed in range(150):
        rng = np.random.default_rng(seed)
        ref, robot, obs, walls = scene(seed, int(rng.integers(20, 300)), int(rng.integers(0, 11)),
                                       bool(rng.integers(2)), int(rng.choice([0, 0, 1, 4])))
        c = generator(ref, robot, obs, walls, PARAMS)
        assert_same(c, modify_trajectory(ref, robot, obs, walls, PARAMS))
        kinds |= {a.kind for a in c.avoidances}
        stops.add(c.stop)
        merged += c.merging_point is not None
    assert len(kinds) == 3 and len(stops) >= 3 and merged > 10


def test_a_detour_longer_than_the_first_buffers_is_finished(generator):
    """Samples 1 cm apart: the detour and T_l outgrow the buffers sized from T_ref, which
    the wrapper grows and calls again."""
    params = AnchorParams(tau=0.1, speed=0.1, robot_radius=0.4)
    ref = np.column_stack([np.linspace(0.0, 0.3, 31), np.zeros(31)])  # 31 samples
    obs = np.array([[0.25, -1.0, 0.0, 0.5, 0.3]])  # crossing at 0.5 m/s
    py, c = modify_trajectory(ref, ref[0], obs, [], params), generator(ref, ref[0], obs, [], params)
    assert len(py.t_new) > 2 * len(ref) + 64
    assert_same(c, py)


def test_bad_input_raises_the_python_ones_error(generator):
    with pytest.raises(ValueError, match=r"t_ref must have shape \(M, 2\)"):
        generator(np.zeros((0, 2)), [0.0, 0.0], [], [], PARAMS)
    with pytest.raises(ValueError, match="must be finite"):
        generator([[0.0, np.nan]], [0.0, 0.0], [], [], PARAMS)


def test_the_library_is_built_once_and_reused(tmp_path):
    lines: list[str] = []
    canchor.compiled_anchor_generator(tmp_path, notify=lines.append)
    canchor.compiled_anchor_generator(tmp_path, notify=lines.append)
    assert lines[0].startswith("compiled the anchor-point generator into")
    assert lines[1].startswith("reusing the compiled anchor-point generator")
    (library,) = tmp_path.glob(f"anchor_points-*/{canchor.LIBRARY}")
    data = library.read_bytes()
    library.unlink()  # a new file: the one open in this process stays as it was
    library.write_bytes(data + b"\0")  # damaged: rebuilt, not loaded
    canchor.compiled_anchor_generator(tmp_path, notify=lines.append)
    assert "checksum mismatch" in lines[2] and lines[3].startswith("compiled")


def test_without_a_compiler_the_python_generator_runs_and_says_why(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-here")
    scenario = c_step_scenario()
    lines: list[str] = []
    assert adapters.anchor_generator(scenario, tmp_path, lines.append) is modify_trajectory
    assert lines == ["compiled anchor-point generator unavailable: no C compiler found "
                     "(set $CC or install cc); running the Python one"]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["thesis_5_5_crossing", "thesis_5_7_three"])
def test_closed_loop_runs_are_the_same_with_the_compiled_generator(generator, name):
    scenario = load_scenario(f"scenarios/{name}.yaml")
    py, c = run(scenario, anchor_generator=modify_trajectory), run(scenario,
                                                                   anchor_generator=generator)
    assert py.steps == c.steps and (py.error, c.error) == (None, None)
    assert py.log["anchor_obstacle"].max() >= 0  # somebody was avoided
    for key, value in py.log.items():
        if key.endswith("time"):
            continue
        assert np.array_equal(c.log[key], value, equal_nan=value.dtype.kind == "f"), key


def test_the_documented_c_program_builds_from_the_generated_folder_and_agrees(tmp_path):
    """docs/anchor_points.md's robot program, compiled with its own command in the folder
    `mpc-casadi codegen` writes, prints the Python generator's answer."""
    import re
    import subprocess
    from pathlib import Path

    from mpc_casadi.codegen import generate
    from mpc_casadi.problem.structure import MpcStructure

    doc = (Path(__file__).parents[1] / "docs" / "anchor_points.md").read_text()
    program = re.search(r"```c\n(.*?)```", doc, re.S).group(1)
    command = re.search(r"`(cc -O2 -ffp-contract=off robot_anchor\.c [^`]*)`", doc).group(1)
    assert len(program.splitlines()) <= 40
    folder = generate(MpcStructure(), tmp_path / "gen").folder
    (folder / "robot_anchor.c").write_text(program)
    subprocess.run(command.split(), cwd=folder, check=True, capture_output=True)
    out = subprocess.run(["./robot_anchor"], cwd=folder, check=True, capture_output=True,
                         text=True).stdout.splitlines()
    params = AnchorParams(tau=0.2, speed=0.45, robot_radius=0.4, safety_distance=0.3,
                          point_offset=0.2)
    ref = np.column_stack([0.09 * np.arange(100), np.zeros(100)])
    py = modify_trajectory(ref, [0.0, 0.0], [[2.0, -1.5, 0.0, 0.4, 0.3]],
                           [[[0.0, 4.0], [9.0, 4.0]]], params)
    assert out[0] == (f"stop 0 avoided {len(py.avoidances)} t_new {len(py.t_new)} "
                      f"t_ref {len(py.t_ref)}")
    assert len(py.avoidances) == 1 and len(py.t_new) > len(ref)  # it did bend
    anchor = [float(v) for v in out[1].split()[1:]]  # printed with 12 digits
    np.testing.assert_allclose(anchor, py.avoidances[0].anchor_point, rtol=1e-11, atol=1e-11)
    window = np.array([[float(v) for v in ln.split()] for ln in out[2:]])
    np.testing.assert_allclose(window, py.t_new[:21], rtol=1e-11, atol=1e-11)


def test_an_unwritable_cache_folder_says_so_in_one_line_and_the_python_generator_runs(
        tmp_path):
    scenario = c_step_scenario()
    blocked = tmp_path / "a-file"
    blocked.write_text("")  # a file where the cache folder should be
    lines: list[str] = []
    assert adapters.anchor_generator(scenario, blocked / "cache", lines.append) is (
        modify_trajectory)
    assert len(lines) == 1 and lines[0].startswith(
        f"compiled anchor-point generator unavailable: cache folder {blocked / 'cache'} is "
        "not writable")
