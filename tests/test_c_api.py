"""The C API of the generated folder: the robot program its README shows compiles against
the folder alone, runs, and commands what the C step gives through Python."""

from __future__ import annotations

import re
import subprocess

import numpy as np
import pytest

from mpc_casadi.codegen import build, find_compiler, generate
from mpc_casadi.problem.structure import MpcStructure

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="needs a C compiler")


@pytest.mark.slow
def test_the_readme_robot_program_compiles_runs_and_keeps_the_limits(tmp_path):
    gen = generate(MpcStructure(), tmp_path / "gen")
    build(gen)
    readme = (gen.folder / "README.md").read_text()
    program = re.search(r"```c\n(.*?)```", readme, re.S).group(1)
    assert 25 <= len(program.splitlines()) <= 45  # a short program, a quarter settings
    (gen.folder / "robot.c").write_text(program)
    command = re.search(r"\(`(cc -O2 -ffp-contract=off robot\.c[^`]*)`\)",
                        readme.replace("\n", " ")).group(1)
    subprocess.run(command.split(), cwd=gen.folder, check=True, capture_output=True)
    out = subprocess.run(["./robot"], cwd=gen.folder, check=True, capture_output=True,
                         text=True).stdout.splitlines()
    rows = np.array([[float(v) for v in re.findall(r"-?[\d.]+(?:e-?\d+)?", ln)[1:]]
                     for ln in out])
    assert rows.shape == (60, 5)
    u, wheels, outcome = rows[:, :2], rows[:, 2:4], rows[:, 4]
    assert np.all(np.isfinite(u)) and np.all(np.abs(wheels) <= 0.55 / 0.36 + 1e-4)
    assert set(outcome) <= {0.0, 3.0}  # solved, or recovered
    assert np.all(np.abs(np.diff(u, axis=0)) <= 0.1 + 1e-4)  # the acceleration limit
    assert np.hypot(*u[10]) > 0.1  # it moves



@pytest.mark.slow
def test_the_step_driver_replays_raw_inputs_and_commands_what_the_run_commanded(tmp_path):
    from mpc_casadi.bench.step import REPEAT, Recorder, replay, scene, write_raw
    from mpc_casadi.codegen.controller import STEP_DRIVER
    from mpc_casadi.sim.adapters import build_controller, structure
    from mpc_casadi.sim.loop import run

    sc = scene(10, 3, 40, "c")
    rec = Recorder(build_controller(sc, notify=lambda _: None))
    result = run(sc, rec)
    assert result.error is None and len(rec.inputs) == 40
    folder = tmp_path / "gen"
    build(generate(structure(sc), folder), driver=True)
    summary, commands = replay(folder, rec, tmp_path)
    assert summary["steps"] == 40 * REPEAT
    np.testing.assert_allclose(commands, result.log["u"], rtol=0, atol=1e-12)
    # a raw file of another structure is refused in one line
    other = Recorder(build_controller(scene(20, 3, 2, "c"), notify=lambda _: None))
    run(scene(20, 3, 2, "c"), other)
    write_raw(tmp_path / "other.bin", other)
    proc = subprocess.run([str(folder / STEP_DRIVER), "--raw", str(tmp_path / "other.bin")],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert "expected structs of" in proc.stderr
