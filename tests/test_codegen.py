"""Generated C: agrees with in-process, is cached by structure, fails over with one line.

Only small horizons are compiled here (compilation is the slow part); every generated
file goes to pytest's temporary folders.
"""

from __future__ import annotations

import dataclasses
import subprocess

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support import (
    SETTINGS,
    assert_agrees_or_is_better,
    lowlevel,
    opti,
    violation_and_cost,
    wheel_bound_active,
)

from mpc_casadi.bench.problems import random_problem
from mpc_casadi.codegen import BuildError, LoadError, build, cached_solver, generate, load
from mpc_casadi.codegen.driver import parse_summary, write_inputs
from mpc_casadi.codegen.generate import LIBRARY
from mpc_casadi.control import backends
from mpc_casadi.control.backends import make_backend
from mpc_casadi.problem.parameters import pack_parameters
from mpc_casadi.problem.structure import MpcStructure
from mpc_casadi.solvers.opti import OptiMpc
from mpc_casadi.solvers.registry import UnsupportedSolverError

N, M = 5, 2
STRUCTURE = MpcStructure(N, "linear", True, M, "daqp")


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    """The compiled default solver of STRUCTURE, in its own cache folder."""
    return cached_solver(STRUCTURE, tmp_path_factory.mktemp("cache"), notify=lambda _: None)


@given(seed=st.integers(0, 2**32 - 1), violated=st.booleans(), far=st.booleans())
@settings(max_examples=60)
def test_compiled_agrees_with_in_process(compiled, seed, violated, far):
    data = random_problem(seed, N, M, violated, far)
    got = compiled.solve(SETTINGS, data)
    same = lowlevel(N, M, "daqp", None).solve(SETTINGS, data)  # the formulation it compiles
    assert got.success and same.success
    np.testing.assert_allclose(got.u[0], same.u[0], atol=1e-6, rtol=0)
    np.testing.assert_allclose(got.slack, same.slack, atol=1e-6, rtol=0)
    # and the readable Opti reference, where its own answer meets the constraints
    ref = opti(N, M).solve(SETTINGS, data)
    if ref.success:
        assert_agrees_or_is_better(got, ref, *violation_and_cost(data, got),
                                   *violation_and_cost(data, ref))


@given(seed=st.integers(0, 2**32 - 1), far=st.booleans())
@settings(max_examples=25)
def test_refined_answers_with_active_slacks_meet_the_constraints(compiled, seed, far):
    """With s_p = 1e9 DAQP alone missed rows by up to 3e-5 and u(k) by up to 2.5e-6 (seed
    27071); the refinement on its working set makes both answers exact to rounding."""
    data = random_problem(seed, N, M, True, far)
    got = compiled.solve(SETTINGS, data)
    same = lowlevel(N, M, "daqp", None).solve(SETTINGS, data)
    assert got.success and same.success and np.any(got.slack > 1e-3)
    assert violation_and_cost(data, got)[0] <= 1e-9
    assert violation_and_cost(data, same)[0] <= 1e-9
    np.testing.assert_allclose(got.u[0], same.u[0], atol=1e-9, rtol=0)


def test_parity_covers_active_slacks_and_wheel_bounds(compiled):
    slack = [compiled.solve(SETTINGS, random_problem(s, N, M, True, False)).slack
             for s in range(10)]
    wheel = [wheel_bound_active(d, compiled.solve(SETTINGS, d).u)
             for d in (random_problem(s, N, M, False, True) for s in range(10))]
    assert sum(np.any(s > 1e-3) for s in slack) >= 8 and sum(wheel) >= 6


def test_second_build_reuses_the_cache_and_weights_are_runtime(tmp_path):
    said: list[str] = []
    first = cached_solver(STRUCTURE, tmp_path, said.append)
    assert said[-1].startswith("compiled the daqp solver")
    stamp = first.library.stat().st_mtime_ns
    second = cached_solver(STRUCTURE, tmp_path, said.append)
    assert "nothing compiled" in said[-1] and second.library == first.library
    assert second.library.stat().st_mtime_ns == stamp
    # A changed weight is an input of the same library, and changes the answer as in-process.
    heavy = dataclasses.replace(SETTINGS, r=50.0, q=3.0, du_max=0.05)
    data = random_problem(7, N, M, False, False)
    np.testing.assert_allclose(second.solve(heavy, data).u,
                               lowlevel(N, M, "daqp", None).solve(heavy, data).u, atol=1e-8)
    assert not np.allclose(second.solve(heavy, data).u, second.solve(SETTINGS, data).u)
    assert len(list(tmp_path.iterdir())) == 1


@pytest.mark.slow
def test_corrupted_cached_library_is_reported_and_rebuilt(tmp_path):
    solver = cached_solver(STRUCTURE, tmp_path, lambda _: None)
    library = solver.library
    del solver
    library.unlink()  # a new file: the loaded library stays mapped in this process
    library.write_bytes(b"not a shared library")
    said: list[str] = []
    again = cached_solver(STRUCTURE, tmp_path, said.append)
    assert len(said) == 2 and "cannot load" in said[0] and "rebuilding" in said[0]
    assert again.solve(SETTINGS, random_problem(1, N, M, False, False)).success


def test_missing_compiler_falls_back_in_process(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-here")
    said: list[str] = []
    backend = make_backend(STRUCTURE, "compiled", tmp_path, said.append)
    assert isinstance(backend, OptiMpc)
    assert said == ["compiled backend unavailable: no C compiler found (set $CC or install cc); "
                    "running in-process"]


def test_unwritable_cache_falls_back_in_process(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    said: list[str] = []
    backend = make_backend(STRUCTURE, "compiled", blocker / "cache", said.append)
    assert isinstance(backend, OptiMpc)
    assert len(said) == 1 and f"cache folder {blocker / 'cache'} is not writable" in said[0]


@pytest.mark.parametrize("structure,why", [
    (MpcStructure(N, "linear", True, M, "ipopt"), "does not generate self-contained C"),
    (MpcStructure(N, "quadratic", True, M, "superscs"), "does not generate self-contained C"),
])
def test_structures_that_do_not_generate_run_in_process(tmp_path, structure, why):
    said: list[str] = []
    backend = make_backend(structure, "compiled", tmp_path, said.append)
    assert isinstance(backend, OptiMpc) and len(said) == 1 and why in said[0]
    assert not any(tmp_path.iterdir())


def test_generate_refuses_a_plugin_without_code_generation(tmp_path):
    with pytest.raises(UnsupportedSolverError, match="cannot be generated to C: solver 'ipopt'"):
        generate(MpcStructure(N, "linear", True, M, "ipopt"), tmp_path)


def test_build_reports_the_compiler_error_in_one_line(tmp_path):
    gen = generate(STRUCTURE, tmp_path)
    source = gen.folder / gen.sources[0]
    source.write_text(source.read_text() + "\nthis is not C;\n")
    with pytest.raises(BuildError) as err:
        build(gen)
    assert "\n" not in str(err.value) and "error" in str(err.value)
    assert not (tmp_path / LIBRARY).exists()


@pytest.mark.slow
def test_readme_command_builds_a_driver_that_replays_recorded_steps(tmp_path, compiled):
    """The folder builds with its README's cc lines alone and the C driver (no Python)
    reproduces the compiled step's answers on a recorded input sequence."""
    gen = generate(STRUCTURE, tmp_path / "gen")
    readme = (gen.folder / "README.md").read_text()
    commands = [ln.strip() for ln in readme.splitlines()
                if ln.strip().startswith(("cc ", "sha256sum "))]
    assert len(commands) == 3
    for cmd in commands:
        subprocess.run(cmd, shell=True, cwd=gen.folder, check=True, capture_output=True)
    problems = [random_problem(s, N, M, s % 2 == 0, s % 3 == 0) for s in range(30)]
    params = np.array([pack_parameters(STRUCTURE, SETTINGS, d) for d in problems])
    write_inputs(tmp_path / "in.bin", params)
    out = subprocess.run(
        ["./mpc_driver", "--inputs", str(tmp_path / "in.bin"), "--rate", "2000",
         "--outputs", str(tmp_path / "u.txt"), "--times", str(tmp_path / "t.csv")],
        cwd=gen.folder, check=True, capture_output=True, text=True).stdout
    summary = parse_summary(out)
    assert summary["steps"] == 30 and summary["failures"] == 0
    assert summary["median_us"] <= summary["p99_us"] <= summary["max_us"]
    first = np.loadtxt(tmp_path / "u.txt")
    assert np.all(first[:, 2] == 0)
    first = first[:, :2]
    # A fresh load of the same library, fed the same sequence: the same hot starts
    fresh = load(STRUCTURE, gen.library)
    expected = np.array([fresh.solve(SETTINGS, d).u[0] for d in problems])
    np.testing.assert_allclose(first, expected, atol=1e-12)
    assert len(np.loadtxt(tmp_path / "t.csv", skiprows=1)) == 30


@pytest.mark.slow
def test_driver_runs_its_synthetic_closed_loop(tmp_path):
    gen = generate(STRUCTURE, tmp_path)
    build(gen, driver=True)
    out = subprocess.run(["./mpc_driver", "--steps", "200", "--rate", "0"], cwd=tmp_path,
                         check=True, capture_output=True, text=True).stdout
    summary = parse_summary(out)
    assert summary["steps"] == 200 and summary["failures"] == 0 and summary["misses"] == 0


def test_load_refuses_a_library_of_another_structure(compiled):
    with pytest.raises(LoadError, match="another structure"):
        load(MpcStructure(N + 1, "linear", True, M, "daqp"), compiled.library)


@pytest.mark.slow
def test_hot_start_does_not_change_the_answer(tmp_path):
    """The generated DAQP step starts from the last step's working set: its answers must
    not depend on what it solved before (beyond the solver tolerance)."""
    problems = [random_problem(s, N, M, s % 2 == 0, s % 3 == 0) for s in range(40)]
    forward = cached_solver(STRUCTURE, tmp_path / "a", lambda _: None)
    backward = cached_solver(STRUCTURE, tmp_path / "b", lambda _: None)
    u_fwd = [forward.solve(SETTINGS, d).u[0] for d in problems]
    u_bwd = [backward.solve(SETTINGS, d).u[0] for d in reversed(problems)][::-1]
    np.testing.assert_allclose(u_fwd, u_bwd, atol=1e-6, rtol=0)


@pytest.mark.parametrize("before", [239, 461, 473])
def test_hot_start_that_stops_short_is_taken_on_to_the_exact_answer(tmp_path, before):
    """Hot-started from these problems, DAQP stopped on seed 695 with factors too
    inaccurate for the refinement (or on a working set whose exact answer missed a row):
    answers missed a row by up to 7e-7 and u(k) by 4e-7. The step now goes on from a
    fresh factorization, and gives the cold in-process answer."""
    target = random_problem(695, N, M, True, True)
    same = lowlevel(N, M, "daqp", None).solve(SETTINGS, target)
    for violated, far in ((True, True), (True, False)):
        step = cached_solver(STRUCTURE, tmp_path, lambda _: None)  # a fresh memory slot
        step.solve(SETTINGS, random_problem(before, N, M, violated, far))
        got = step.solve(SETTINGS, target)
        assert violation_and_cost(target, got)[0] <= 1e-9
        np.testing.assert_allclose(got.u[0], same.u[0], atol=1e-9, rtol=0)


def test_unused_slots_come_back_when_filled(compiled):
    """An unused slot (h = 0) is a zero row that DAQP ignores; once filled, it must bind."""
    full = random_problem(3, N, M, True, False)
    empty = dataclasses.replace(full, h=np.zeros_like(full.h), l=np.ones_like(full.l),
                                dl=np.zeros_like(full.dl))
    for data in (empty, full, empty, full):
        got = compiled.solve(SETTINGS, data)
        same = lowlevel(N, M, "daqp", None).solve(SETTINGS, data)
        np.testing.assert_allclose(got.u, same.u, atol=1e-6, rtol=0)
    assert np.all(compiled.solve(SETTINGS, full).slack > 1e-3)
    assert np.all(compiled.solve(SETTINGS, empty).slack < 1e-9)


def test_weights_without_a_positive_definite_hessian_fail_cleanly(compiled):
    """q = r = s = 0 leaves the positions unweighted: DAQP cannot factorize, the step says
    so (no answer), and the next step with proper weights is solved as in-process."""
    data = random_problem(5, N, M, False, False)
    flat = dataclasses.replace(SETTINGS, q=0.0, r=0.0, s=0.0)
    assert not compiled.solve(flat, data).success
    got = compiled.solve(SETTINGS, data)
    same = lowlevel(N, M, "daqp", None).solve(SETTINGS, data)
    assert got.success
    np.testing.assert_allclose(got.u[0], same.u[0], atol=1e-6, rtol=0)


def test_an_os_error_while_building_falls_back_in_process(tmp_path, monkeypatch):
    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(backends, "cached_solver", full_disk)
    said: list[str] = []
    backend = make_backend(STRUCTURE, "compiled", tmp_path, said.append)
    assert isinstance(backend, OptiMpc)
    assert said == ["compiled backend unavailable: building the compiled solver failed (No "
                    "space left on device); running in-process"]
