"""Hostile scenario files: each is one line on stderr, exit 2, and nothing written.

The cases are generated: bytes that are not UTF-8, deep nesting, alias bombs, a wrong
type for every kind of field, a value out of each validated range (``sim/config.py``),
bad names, duplicate and non-string keys, malformed YAML. Every one must be refused
before anything is built (the whole file runs in seconds).
"""

from __future__ import annotations

import os
import random

import pytest

from mpc_casadi.cli import main

BASE = "name: t\nduration: 1.0\nreference: {waypoints: [[0, 0], [1, 0]]}\n"


def _encodings() -> dict[str, bytes]:
    rng = random.Random(7)
    cases = {f"random-bytes-{i}": bytes(rng.randrange(256) for _ in range(rng.randrange(1, 400)))
             for i in range(8)}
    cases |= {
        "single-ff": b"\xff",
        "utf16": BASE.encode("utf-16"),
        "utf16-be": b"\xfe\xff" + BASE.encode("utf-16-be"),
        "utf32": BASE.encode("utf-32"),
        "latin1": "name: caf\xe9\n".encode("latin-1"),
        "bad-continuation": b"name: \xc3\x28\n",
        "overlong": b"name: \xc0\xaf\n",
        "surrogate": b"name: \xed\xa0\x80\n",
        "truncated-utf8": BASE.encode() + b"description: \xe2\x82",
        "nul-byte": BASE.encode() + b"description: a\x00b\n",
        "control-char": b"name: a\x01b\nreference: {waypoints: [[0, 0]]}\n",
    }
    return cases


def _bomb(levels: int, width: int = 9, key: str = "name") -> str:
    lines = [f"a0: &a0 [{', '.join(['x'] * width)}]"]
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * width)}]" for i in range(1, levels)]
    return "\n".join(lines) + f"\n{key}: *a{levels - 1}\n"


def _structure() -> dict[str, str]:
    return {
        "deep-list-3000": "a: " + "[" * 3000 + "]" * 3000 + "\n",
        "deep-list-5000": "a: " + "[" * 5000 + "]" * 5000 + "\n",
        "deep-map-3000": "a: " + "{a: " * 3000 + "1" + "}" * 3000 + "\n",
        "deep-block-40": "".join(" " * i + f"k{i}:\n" for i in range(40)) + " " * 40 + "x\n",
        "alias-bomb": _bomb(9),
        "alias-bomb-in-description": BASE + _bomb(8, key="description").replace("a", "b"),
        "alias-bomb-wide": _bomb(3, width=40),
        "alias-bomb-merge": "".join(f"m{i}: &m{i} {{<<: [{', '.join([f'*m{i - 1}'] * 3)}], "
                                    f"k{i}: [{', '.join(['1'] * 30)}]}}\n" if i else
                                    "m0: &m0 {k0: 1}\n" for i in range(12)) + BASE,
        "alias-cycle": "a: &a [1, *a]\n" + BASE,
        "alias-undefined": BASE + "description: *nowhere\n",
        "duplicate-top": BASE + "name: u\n",
        "duplicate-nested": BASE + "controller: {horizon: 5, horizon: 6}\n",
        "duplicate-obstacle": BASE + "obstacles: [{position: [1, 1], position: [2, 2]}]\n",
        "duplicate-int-keys": "1: a\n1: b\n",
        "key-int": "1: 2\n",
        "key-null": "~: 2\n",
        "key-bool": BASE + "true: 1\n",
        "key-float": BASE + "1.5: 1\n",
        "key-list": BASE + "? [a, b]\n: 1\n",
        "key-nested-int": BASE + "controller: {1: 2}\n",
        "key-nested-null": BASE + "robot: {~: 1}\n",
        "malformed-unclosed": "name: [unclosed\n",
        "malformed-tab": "name: t\n\treference: 1\n",
        "malformed-indent": "a:\n  b: 1\n c: 2\n",
        "two-documents": BASE + "---\n" + BASE,
        "top-list": "- 1\n- 2\n",
        "top-scalar": "just text\n",
        "top-int": "42\n",
        "empty": "",
        "only-comment": "# nothing\n",
        "python-tag": "name: !!python/object/apply:os.system ['true']\n",
        "python-name": BASE + "description: !!python/name:os.system\n",
        "binary": BASE + "description: !!binary aGVsbG8=\n",
        "set": BASE + "description: !!set {a, b}\n",
        "date": BASE + "description: 2020-01-01\n",
        "bad-date": "name: 2020-13-45\n" + BASE[8:],
        "huge-int": BASE + "simulation: {seed: 1" + "0" * 5000 + "}\n",
        "timestamp-name": "name: 2001-12-14t21:59:43.10-05:00\n" + BASE[8:],
    }


# A wrong value of another type for each kind of field: (section, key, value) in YAML.
WRONG_TYPES = [
    ("controller", "horizon", '"20"'), ("controller", "horizon", "20.0"),
    ("controller", "horizon", "true"), ("controller", "horizon", "[20]"),
    ("controller", "Q", "true"), ("controller", "Q", '"1.0"'), ("controller", "Q", "[1]"),
    ("controller", "Q", "{a: 1}"), ("controller", "S", "yes"), ("controller", "S", "false"),
    ("controller", "feedforward", "1"), ("controller", "feedforward", '"true"'),
    ("controller", "feedforward", "1.0"), ("avoidance", "anchor_points", "1"),
    ("avoidance", "anchor_points", '"true"'), ("controller", "solver", "1"),
    ("controller", "velocity_constraints", "true"), ("controller", "backend", "~"),
    ("robot", "start", '"0, 0, 0"'), ("robot", "start", "[0, 0]"),
    ("robot", "start", "[0, 0, 0, 0]"), ("robot", "start", '[0, "0", 0]'),
    ("robot", "start", "[0, true, 0]"), ("robot", "radius", '"0.4"'),
    ("simulation", "seed", "1.5"), ("simulation", "seed", '"7"'),
    ("simulation", "substeps", "false"), ("sensor", "mode", "[laser]"),
    ("sensor", "range", "~"), ("map", "segments", "[[0, 0], [1, 1]]"),
    ("map", "segments", "{a: 1}"), ("reference", "waypoints", "[]"),
    ("reference", "waypoints", "[[0, 0, 0]]"), ("reference", "speed", '"fast"'),
]
# A value out of each validated range.
OUT_OF_RANGE = [
    ("robot", "start", "[1.0e300, 1.0e300, 0]"), ("robot", "start", "[0, -2.0e6, 0]"),
    ("robot", "start", "[0, 0, 1.0e4]"), ("robot", "radius", "0"), ("robot", "radius", "1.0e3"),
    ("robot", "wheel_radius", "1.0e-9"), ("robot", "wheel_distance", "0.001"),
    ("robot", "epsilon", "1.0e-9"), ("robot", "v_max", "1.0e9"), ("robot", "v_min", "0"),
    ("robot", "v_min", "-1.0e9"), ("robot", "a_max", "1.0e6"), ("controller", "horizon", "0"),
    ("controller", "horizon", "100000"), ("controller", "tau", "1.0e-9"),
    ("controller", "tau", "100"), ("controller", "Q", "1.0e-300"), ("controller", "R", "1.0e300"),
    ("controller", "S", "0"), ("controller", "slack_weight", "1.0e20"),
    ("controller", "polygon_sides", "2"), ("controller", "max_obstacle_constraints", "1000"),
    ("controller", "fallback_steps", "-1"), ("avoidance", "safety_distance", "-1"),
    ("avoidance", "safety_distance", "1.0e9"), ("reference", "speed", "0"),
    ("reference", "speed", "1.0e9"), ("sensor", "resolution_deg", "1e-7"),
    ("sensor", "resolution_deg", "0"), ("sensor", "noise_std", "1.0e300"),
    ("sensor", "dropout", "1"), ("simulation", "seed", "-1"), ("simulation", "substeps", "0"),
    ("robot", "radius", ".nan"), ("controller", "Q", ".inf"), ("controller", "R", "-.inf"),
]
# Whole-scenario rules and names, as (label, text).
SCENARIO_RULES = {
    "short-duration": "name: t\nduration: 0.05\nreference: {waypoints: [[0, 0], [1, 0]]}\n",
    "long-duration": "name: t\nduration: 1.0e9\nreference: {waypoints: [[0, 0], [1, 0]]}\n",
    "slow-anchor-reference": "name: t\nreference: {waypoints: [[0, 0], [21, 0]], speed: 1.0e-9}"
                             "\navoidance: {anchor_points: true}\n",
    "too-few-items": BASE + "obstacles: [{position: [1]}]\n",
    "equal-segment": BASE + "map: {segments: [[[1, 1], [1, 1]]]}\n",
    "unknown-key": BASE + "colour: red\n",
    "unknown-nested": BASE + "robot: {colour: red}\n",
    "missing-reference": "name: t\n",
    "missing-name": "reference: {waypoints: [[0, 0]]}\nduration: 1.0\n",
    "unsupported-solver": BASE + "controller: {velocity_constraints: quadratic, solver: daqp}\n",
    "long-unknown-key": BASE + "k" * 5000 + ": 1\n",
    "long-string-value": BASE.replace("name: t", "name: " + "x" * 50000),
}
NAMES = ["../../../../elsewhere/x", "a/b", "/abs", ".hidden", "-dash", '""', '"a\\0b"',
         "x" * 101, '"a b"', "café", '"line\\nbreak"', "'..'", "1", "true", "~", "[a]"]


def _cases() -> dict[str, bytes]:
    cases = _encodings()
    cases |= {k: v.encode() for k, v in _structure().items()}
    for i, (section, key, value) in enumerate(WRONG_TYPES + OUT_OF_RANGE):
        text = BASE + f"{section}: {{{key}: {value}}}\n"
        if section == "reference":  # BASE has one: complete it instead
            path = "" if key == "waypoints" else "waypoints: [[0, 0], [1, 0]], "
            text = f"name: t\nreference: {{{path}{key}: {value}}}\n"
        cases[f"value-{i}-{section}.{key}"] = text.encode()
    cases |= {k: v.encode() for k, v in SCENARIO_RULES.items()}
    for i, name in enumerate(NAMES):
        cases[f"name-{i}"] = BASE.replace("name: t", f"name: {name}").encode()
    cases["too-large"] = (BASE + "description: '" + "x" * 1_100_000 + "'\n").encode()
    return cases


CASES = _cases()
CODEGEN = [k for k in CASES if k.startswith(("random-bytes-0", "single-ff", "utf16", "deep-",
                                             "alias-", "duplicate-", "key-", "too-large"))]
CODEGEN += ["controller-string-horizon", "controller-bool-weight", "controller-dup"]
CONTROLLER_ONLY = {"controller-string-horizon": b"controller: {horizon: '5'}\n",
                   "controller-bool-weight": b"controller: {Q: true}\n",
                   "controller-dup": b"controller: {horizon: 5}\ncontroller: {horizon: 6}\n"}


def test_the_suite_is_large():
    assert len(CASES) >= 100 and len(CODEGEN) >= 20
    assert len(set(CASES.values())) == len(CASES)  # no two cases the same file


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """An empty working directory: refused input must write nothing there either."""
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    monkeypatch.setenv("MPC_CASADI_CACHE", str(tmp_path / "cache"))
    return cwd


def _refused(argv: list[str], capsys) -> str:
    status = main(argv)
    captured = capsys.readouterr()
    err = captured.err
    assert status == 2, err
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert len(err) - 1 <= 300 and err.startswith("mpc-casadi: "), err
    assert "Traceback" not in err and captured.out == ""
    return err


def _nothing_written(tmp_path, workdir) -> None:
    assert not (tmp_path / "out").exists()
    assert not (tmp_path / "cache").exists()  # no default run folder, no build
    assert list(workdir.iterdir()) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml", "cwd"]


@pytest.mark.parametrize("case", CASES, ids=list(CASES))
def test_run_refuses_hostile_scenarios(case, tmp_path, workdir, capsys):
    path = tmp_path / "bad.yaml"
    path.write_bytes(CASES[case])
    err = _refused(["run", str(path), "--out", str(tmp_path / "out")], capsys)
    assert str(path) in err
    if case.startswith("value-"):  # the key is named
        assert case.split("-", 2)[2] in err, err
    _nothing_written(tmp_path, workdir)


@pytest.mark.parametrize("case", CODEGEN, ids=CODEGEN)
def test_codegen_refuses_hostile_configs(case, tmp_path, workdir, capsys):
    path = tmp_path / "bad.yaml"
    path.write_bytes(CONTROLLER_ONLY.get(case) or CASES[case])
    err = _refused(["codegen", str(path), "--out", str(tmp_path / "out")], capsys)
    assert str(path) in err
    _nothing_written(tmp_path, workdir)


def test_alias_bomb_is_refused_fast_and_not_echoed(tmp_path, workdir, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(_bomb(9))
    assert len(_bomb(9)) < 500
    err = _refused(["run", str(path), "--out", str(tmp_path / "out")], capsys)
    assert "aliases" in err and "x, x" not in err


@pytest.mark.parametrize("argv,expected", [
    (["--out", ""], "--out: empty path"),
    (["--cache-dir", ""], "--cache-dir: empty path"),
    (["--out", "{file}"], "exists and is not a folder"),
    (["--out", "{folder}"], "holds 'notes.txt', which a run does not write"),
    (["--out", "{file}/below"], "cannot write in"),
    (["--backend", "fast"], "controller.backend: Input should be 'compiled' or 'opti'"),
])
def test_bad_options_are_refused_and_leave_everything_as_it_was(argv, expected, tmp_path,
                                                                  workdir, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(BASE)
    (tmp_path / "file").write_text("mine")
    (tmp_path / "folder").mkdir()
    (tmp_path / "folder" / "notes.txt").write_text("mine")
    argv = [a.format(file=tmp_path / "file", folder=tmp_path / "folder") for a in argv]
    err = _refused(["run", str(path), *argv], capsys)
    assert expected in err
    assert (tmp_path / "file").read_text() == "mine"
    assert os.listdir(tmp_path / "folder") == ["notes.txt"]
    assert list(workdir.iterdir()) == [] and not (tmp_path / "cache").exists()


def test_a_missing_or_unreadable_scenario_is_one_line(tmp_path, workdir, capsys):
    for target in (tmp_path / "nope.yaml", tmp_path, "", "/dev/zero"):
        err = _refused(["run", str(target), "--out", str(tmp_path / "out")], capsys)
        assert "cannot read file" in err or "empty path" in err or "not a regular" in err
    assert not (tmp_path / "out").exists()
