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


def test_the_readme_robot_program_compiles_runs_and_keeps_the_limits(tmp_path):
    gen = generate(MpcStructure(), tmp_path / "gen")
    build(gen)
    readme = (gen.folder / "README.md").read_text()
    program = re.search(r"```c\n(.*?)```", readme, re.S).group(1)
    assert 25 <= len(program.splitlines()) <= 40  # a short program
    (gen.folder / "robot.c").write_text(program)
    command = re.search(r"\(`(cc -O2 robot\.c[^`]*)`\)", readme.replace("\n", " ")).group(1)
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

