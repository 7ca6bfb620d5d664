"""A damaged or swapped cached library: the next run says so in one line, rebuilds it and
runs compiled (``codegen/load.py`` checks it before opening it: a truncated library of
plausible size used to crash the process with SIGBUS or SIGSEGV).

The cache is built in a subprocess, so this process opens each library for the first
time after the damage (a library once opened stays mapped, and is found again by name).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest

from mpc_casadi.cli import main
from mpc_casadi.codegen.generate import LIBRARY

SCENARIO = ("name: t\nduration: 0.6\ncontroller: {{horizon: {n}, max_obstacle_constraints: 1}}\n"
            "reference: {{waypoints: [[0, 0], [1, 0]]}}\n")


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """A cache holding the compiled solvers of N = 4 and N = 5, built by another process."""
    root = tmp_path_factory.mktemp("built")
    for n in (4, 5):
        (root / f"n{n}.yaml").write_text(SCENARIO.format(n=n))
        subprocess.run([sys.executable, "-m", "mpc_casadi", "run", str(root / f"n{n}.yaml"),
                        "--no-plots", "--cache-dir", str(root / "cache"), "--out",
                        str(root / f"out{n}")], check=True, capture_output=True)
    return root


def _cache(built, tmp_path):
    cache = tmp_path / "cache"
    shutil.copytree(built / "cache", cache)
    n4, n5 = (next(cache.glob(f"daqp-*-N{n}-*")) / LIBRARY for n in (4, 5))
    return cache, n4, n5


def _replace(path, data: bytes) -> None:
    """A new file under the library's name (the same size when asked)."""
    tmp = path.with_name("replacement")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def _run_n4(built, tmp_path, cache, capsys) -> list[str]:
    out = tmp_path / "out"
    assert main(["run", str(built / "n4.yaml"), "--no-plots", "--cache-dir", str(cache),
                 "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == 3 and summary["solver_failures"] == 0
    return capsys.readouterr().err.splitlines()


@pytest.mark.parametrize("damage", ["truncated-and-padded", "tail-zeroed", "half-truncated"])
@pytest.mark.slow
def test_a_damaged_library_is_reported_rebuilt_and_the_run_completes(built, tmp_path,
                                                                      capsys, damage):
    cache, n4, _ = _cache(built, tmp_path)
    data = n4.read_bytes()
    half = len(data) // 2
    _replace(n4, {"truncated-and-padded": data[:half] + b"\0" * (len(data) - half),
                  "tail-zeroed": data[:-4096] + b"\0" * 4096,
                  "half-truncated": data[:half]}[damage])
    err = _run_n4(built, tmp_path, cache, capsys)
    assert len(err) == 2, err
    assert err[0] == (f"mpc-casadi: {n4}: cannot load (checksum mismatch: damaged or "
                      "replaced); rebuilding it")
    assert err[1].startswith("mpc-casadi: compiled the daqp solver for N=4")
    assert n4.read_bytes() != data[:half]  # a whole library again
    assert _run_n4(built, tmp_path, cache, capsys)[0].endswith("(nothing compiled)")


@pytest.mark.parametrize("with_checksum", [False, True])
@pytest.mark.slow
def test_a_library_of_another_structure_is_rebuilt_and_runs_compiled(built, tmp_path, capsys,
                                                                     with_checksum):
    """N = 5's library (and its checksum file) copied over N = 4's."""
    cache, n4, n5 = _cache(built, tmp_path)
    _replace(n4, n5.read_bytes())
    if with_checksum:
        sha = n5.with_name(LIBRARY + ".sha256")
        n4.with_name(sha.name).write_text(sha.read_text())
    err = _run_n4(built, tmp_path, cache, capsys)
    assert len(err) == 2, err
    why = "was built for another structure" if with_checksum else "checksum mismatch"
    assert err[0].startswith(f"mpc-casadi: {n4}: ") and why in err[0]
    assert err[0].endswith("rebuilding it")
    assert err[1].startswith("mpc-casadi: compiled the daqp solver for N=4")
    assert not any("in-process" in line for line in err)


@pytest.mark.parametrize("record", [b"[]", b"null", b"[" * 100_000, b"\xff\xfe"])
@pytest.mark.slow
def test_a_damaged_record_beside_the_library_is_rebuilt(built, tmp_path, capsys, record):
    """mpc_step.json that is no mapping, nested past the JSON parser's depth, or not
    UTF-8: an AttributeError or RecursionError traceback before."""
    cache, n4, _ = _cache(built, tmp_path)
    n4.with_name("mpc_step.json").write_bytes(record)
    err = _run_n4(built, tmp_path, cache, capsys)
    assert len(err) == 2 and err[0].startswith(f"mpc-casadi: {n4}: ") and "rebuilding" in err[0]
    assert err[1].startswith("mpc-casadi: compiled the daqp solver for N=4")
