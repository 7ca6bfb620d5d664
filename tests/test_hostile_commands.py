"""Hostile input to the commands beside ``run``: ``codegen``, ``reproduce``, ``campaign``
(its folder, its store, ``scene`` and ``report``) and ``mpc-casadi-ros sim``.

Each case checks the exit status, the one line on stderr (naming the file, key or
option) and what is left on disk: the user's files intact, nothing half-written. A folder
holding anything its command did not write is refused (``report/output.py``'s manifest);
a campaign's store belongs to one campaign, and a row it could not have written is
refused, never counted (``campaign/folder.py``). The campaign runs here are one tiny one
(two episodes of one second, in process on one worker), shared by the module.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import sqlite3
import subprocess
from pathlib import Path

import pytest
import yaml

from mpc_casadi.cli import main
from mpc_casadi.control.controller import Controller
from mpc_casadi.report import output
from mpc_casadi.ros.command import main as ros_main

TINY = {"name": "tiny", "family": "circle_crossing", "episodes": 2, "seed": 1000,
        "settings": {"humans": 1, "time_limit": 1.0},
        "scenario": {"controller": {"horizon": 5, "backend": "opti"}}}
SCENARIO = ("name: t\nduration: 1.0\ncontroller: {horizon: 5, backend: opti}\n"
            "reference: {waypoints: [[0, 0], [1, 0]]}\n")


@pytest.fixture(autouse=True)
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("MPC_CASADI_CACHE", str(tmp_path / "cache"))


def _report_refused(folder: Path, capsys) -> str:
    """``campaign report`` on ``folder`` refused in one line (:func:`_refused`), the folder
    left as it was; the line."""
    before = _tree(folder)
    err = _refused(["campaign", "report", str(folder), "--replay", "0"], capsys)
    assert _tree(folder) == before
    return err


def _refused(argv: list[str], capsys, command=main, prefix: str = "mpc-casadi: ") -> str:
    status = command(argv)
    captured = capsys.readouterr()
    err = captured.err
    assert status == 2, err
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert len(err) - 1 <= 300 and err.startswith(prefix), err
    assert "Traceback" not in err
    return err


def _tree(folder: Path) -> dict[str, bytes | None]:
    """Every file and folder below ``folder`` (hidden ones too) with its bytes."""
    return {p.relative_to(folder).as_posix(): None if p.is_dir() else p.read_bytes()
            for p in sorted(folder.rglob("*"))}


def _hidden(folder: Path) -> list[str]:
    """Staging or aside folders left beside an output."""
    return [p.name for p in folder.iterdir() if p.name.startswith(".")]


def _write(path: Path, doc: dict) -> Path:
    path.write_text(yaml.safe_dump(doc))
    return path


@contextlib.contextmanager
def _read_only(path: Path):
    """``path`` that nobody can write, root included (chattr +i), for the block."""
    if os.geteuid() != 0:
        mode = path.stat().st_mode
        path.chmod(0o555 if path.is_dir() else 0o444)
        try:
            yield
        finally:
            path.chmod(mode)
        return
    if shutil.which("chattr") is None or subprocess.run(
            ["chattr", "+i", str(path)], capture_output=True).returncode:
        pytest.skip("as root, a read-only file needs chattr +i, unavailable here")
    try:
        yield
    finally:
        subprocess.run(["chattr", "-i", str(path)], check=True)


# --- data loss: a folder holding the user's files is refused, and left as it was ---------

def test_reproduce_refuses_a_folder_holding_its_record_and_the_users_file(tmp_path, capsys):
    out = tmp_path / "X"
    out.mkdir()
    (out / "REPRODUCTION.md").write_text("an older table")
    (out / "thesis_draft.tex").write_text("\\chapter{mine}")
    before = _tree(out)
    err = _refused(["reproduce", "--out", str(out), "--only", "5.5"], capsys)
    assert f"--out {out}: holds 'REPRODUCTION.md' but no {output.MANIFEST}" in err
    assert _tree(out) == before and _hidden(tmp_path) == []


def test_reproduce_refuses_an_older_output_with_the_users_file_beside(tmp_path, capsys):
    out = tmp_path / "X"
    with output.staged(out, kind="reproduce") as folder:  # as reproduce publishes
        (folder / "REPRODUCTION.md").write_text("an older table")
        (folder / "runs").mkdir()
    assert output.check_target(out, kind="reproduce") == out  # alone: replaceable
    (out / "runs" / "thesis_draft.tex").write_text("\\chapter{mine}")
    before = _tree(out)
    err = _refused(["reproduce", "--out", str(out), "--only", "5.5"], capsys)
    assert "holds 'runs/thesis_draft.tex', which mpc-casadi reproduce did not write" in err
    assert _tree(out) == before
    (out / "runs" / "thesis_draft.tex").unlink()
    (out / "REPRODUCTION.md").write_text("the user's edits")
    err = _refused(["reproduce", "--out", str(out), "--only", "5.5"], capsys)
    assert "'REPRODUCTION.md' was changed after mpc-casadi reproduce wrote it" in err
    assert (out / "REPRODUCTION.md").read_text() == "the user's edits"


@pytest.mark.slow
def test_codegen_refuses_a_folder_holding_the_users_file_and_replaces_its_own(tmp_path,
                                                                              capsys):
    config = tmp_path / "c.yaml"
    config.write_text("controller: {horizon: 4}\n")
    out = tmp_path / "X"
    out.mkdir()
    (out / "mpc_step.json").write_text("{}")
    (out / "robot.c").write_text("int main(void) { return 0; }\n")
    before = _tree(out)
    err = _refused(["codegen", str(config), "--out", str(out)], capsys)
    assert f"--out {out}: holds 'mpc_step.json' but no {output.MANIFEST}" in err
    assert _tree(out) == before and _hidden(tmp_path) == []

    shutil.rmtree(out)
    assert main(["codegen", str(config), "--out", str(out)]) == 0
    (out / "robot.c").write_text("int main(void) { return 0; }\n")
    before = _tree(out)
    err = _refused(["codegen", str(config), "--out", str(out)], capsys)
    assert "holds 'robot.c', which mpc-casadi codegen did not write" in err
    assert _tree(out) == before
    (out / "robot.c").unlink()
    assert main(["codegen", str(config), "--out", str(out)]) == 0  # its own: replaced
    assert (out / "libmpc_step.so").is_file() and _hidden(tmp_path) == []


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """A finished tiny campaign: (its file, its folder); copy the folder to change it."""
    pytest.importorskip("distributed", reason="needs the 'crowds' extra (Dask)")
    root = tmp_path_factory.mktemp("campaign")
    source = _write(root / "c.yaml", TINY)
    out = root / "out"
    assert main(["campaign", str(source), "--out", str(out), "--workers", "1",
                 "--replay", "0"]) == 0
    return source, out


@pytest.fixture
def folder(campaign, tmp_path):
    """A copy of the finished campaign's folder."""
    return Path(shutil.copytree(campaign[1], tmp_path / "X"))


def _rows(folder: Path) -> list[tuple]:
    with contextlib.closing(sqlite3.connect(folder / "results.sqlite")) as db:
        return db.execute("SELECT * FROM episodes ORDER BY seed").fetchall()


def _insert(folder: Path, seed, campaign: str | None = None, metrics: str | None = None):
    """A row beside the campaign's, like its first but for what is given."""
    with contextlib.closing(sqlite3.connect(folder / "results.sqlite")) as db:
        first = db.execute("SELECT campaign, variant, metrics FROM episodes").fetchone()
        db.execute("INSERT INTO episodes VALUES (?, ?, ?, ?)",
                   (campaign or first[0], seed, first[1], metrics or first[2]))
        db.commit()


@pytest.mark.parametrize("files", [{"REPORT.md": "# my report", "notes.txt": "mine"},
                                   {"REPORT.md": "# my report"}])
@pytest.mark.slow
def test_campaign_refuses_a_folder_holding_the_users_report(campaign, tmp_path, capsys,
                                                            files):
    out = tmp_path / "X"
    out.mkdir()
    for name, text in files.items():
        (out / name).write_text(text)
    err = _refused(["campaign", str(campaign[0]), "--out", str(out)], capsys)
    assert f"--out {out}: holds " in err
    assert ("'notes.txt', which a campaign does not write" in err if len(files) > 1
            else "holds no results.sqlite" in err), err
    assert {n: (out / n).read_text() for n in files} == files
    assert sorted(p.name for p in out.iterdir()) == sorted(files)


@pytest.mark.slow
def test_campaign_refuses_its_older_folder_with_the_users_file_and_resumes_it_without(
        campaign, folder, capsys):
    (folder / "worst" / "notes.txt").write_text("mine")
    before = _tree(folder)
    err = _refused(["campaign", str(campaign[0]), "--out", str(folder)], capsys)
    assert "holds 'worst/notes.txt', which a campaign did not write" in err
    assert _tree(folder) == before
    (folder / "worst" / "notes.txt").unlink()
    assert main(["campaign", str(campaign[0]), "--out", str(folder), "--replay", "0"]) == 0
    assert "tiny: 2 of 2 episodes done, 0 to run" in capsys.readouterr().out


# --- wrong results -------------------------------------------------------------------

def test_ctrl_c_swallowed_by_a_solve_in_reproduce_stops_it_and_publishes_nothing(
        tmp_path, monkeypatch, capsys):
    """casadi's IPOPT interface turns a KeyboardInterrupt raised in a solve into a failed
    solve and goes on; here a step does the same with the SIGINT it receives."""
    out = tmp_path / "X"
    with output.staged(out, kind="reproduce") as older:
        (older / "REPRODUCTION.md").write_text("an older table")
    before = _tree(out)
    original, calls = Controller.step, []

    def step(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            try:
                signal.raise_signal(signal.SIGINT)
            except KeyboardInterrupt:
                pass  # as casadi does: the solve fails and the step goes on
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Controller, "step", step)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        status = main(["reproduce", "--out", str(out), "--only", "5.3-a"])
    finally:
        signal.signal(signal.SIGINT, previous)
    captured = capsys.readouterr()
    assert status == 130, captured.err
    assert captured.err == "mpc-casadi: interrupted by Ctrl-C; nothing written\n"
    assert len(calls) == 3  # stopped at the end of the step it came in
    assert _tree(out) == before and _hidden(tmp_path) == []


@pytest.mark.slow
def test_a_resumed_campaign_with_an_edited_file_is_refused_and_the_original_resumes(
        campaign, folder, tmp_path, capsys):
    edited = _write(tmp_path / "edited.yaml", TINY | {"settings": {"humans": 2,
                                                                   "time_limit": 1.0}})
    before, rows = _tree(folder), _rows(folder)
    err = _refused(["campaign", str(edited), "--out", str(folder)], capsys)
    assert f"{folder / 'campaign.json'}: holds campaign 'tiny' of another campaign file" in err
    assert _tree(folder) == before and _rows(folder) == rows
    assert main(["campaign", str(campaign[0]), "--out", str(folder), "--replay", "0"]) == 0
    assert "tiny: 2 of 2 episodes done, 0 to run" in capsys.readouterr().out
    rates = json.loads((folder / "rates.json").read_text())["rates"]
    assert [r["episodes"] for r in rates] == [2]


def test_a_report_refuses_a_store_holding_another_campaigns_rows(folder, capsys):
    _insert(folder, 1000, campaign="0123456789abcdef")
    err = _report_refused(folder, capsys)
    assert f"{folder / 'results.sqlite'}: row (seed 1000, variant 'default'): another " \
           "campaign's (hash '0123456789abcdef'" in err


@pytest.mark.parametrize("key", ["obstacles", "name"])
@pytest.mark.parametrize("where", ["scenario", "variant"])
def test_the_campaign_keys_of_an_episode_are_refused_in_overrides(tmp_path, capsys, key,
                                                                   where):
    value = [] if key == "obstacles" else "mine"
    doc = (TINY | {"scenario": {key: value}} if where == "scenario"
           else TINY | {"variants": {"plain": {key: value}}})
    source = _write(tmp_path / "c.yaml", doc)
    out = tmp_path / "out"
    err = _refused(["campaign", str(source), "--out", str(out)], capsys)
    at = "scenario" if where == "scenario" else "variants.plain"
    assert f"{source}: {at}.{key}: " in err and "but name and obstacles" in err
    err = _refused(["campaign", "scene", str(source), "--seed", "1", "--out",
                    str(tmp_path / "s.yaml")], capsys)
    assert f"{at}.{key}" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.yaml"]


@pytest.mark.parametrize("seed,why", [(1002.5, "the seed is not an integer"),
                                      (999999, "the seed is not one of the campaign's, "
                                               "1000 to 1001")])
def test_store_rows_the_campaign_could_not_have_written_are_refused(campaign, folder, capsys,
                                                                    seed, why):
    _insert(folder, seed)
    before = _tree(folder)
    err = _report_refused(folder, capsys)
    assert f"{folder / 'results.sqlite'}: row (seed {seed}, variant 'default'): {why}" in err
    err = _refused(["campaign", str(campaign[0]), "--out", str(folder)], capsys)
    assert f"{folder / 'results.sqlite'}: row (seed {seed}" in err
    assert _tree(folder) == before


def test_a_negative_replay_is_refused(campaign, folder, capsys):
    before = _tree(folder)
    err = _refused(["campaign", "report", str(folder), "--replay", "-3"], capsys)
    assert "--replay -3: expected the number of worst episodes to replay, 0 or more" in err
    err = _refused(["campaign", str(campaign[0]), "--out", str(folder), "--replay", "-3"],
                   capsys)
    assert "--replay -3" in err
    assert _tree(folder) == before


# --- bad input that was an internal error ----------------------------------------------

@pytest.mark.parametrize("key", ["speed", "radius"])
def test_reversed_ranges_are_refused(tmp_path, capsys, key):
    source = _write(tmp_path / "c.yaml", TINY | {"settings": {key: [1.2, 0.2]}})
    for argv in (["campaign", str(source), "--out", str(tmp_path / "out")],
                 ["campaign", "scene", str(source), "--seed", "1", "--out",
                  str(tmp_path / "s.yaml")]):
        err = _refused(argv, capsys)
        assert f"{source}: settings.{key}: [1.2, 0.2] is reversed; expected [low, high]" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.yaml"]


@pytest.mark.parametrize("argv,expected", [
    (["{source}", "--seed", "-1", "--out", "{dir}/s.yaml"], "--seed -1: expected a seed of "
                                                            "0 or more"),
    (["{source}", "--seed", "1", "--out", "{dir}"], "--out {dir}: is a folder; expected the "
                                                    "scenario file"),
    (["{source}", "--seed", "1", "--out", "{dir}/nope/s.yaml"], "--out {dir}/nope/s.yaml: "
                                                                "no folder {dir}/nope"),
    (["--seed", "1", "--out", "{dir}/s.yaml"], "campaign scene: expected the campaign file"),
])
def test_bad_scene_options_are_refused(tmp_path, capsys, argv, expected):
    source = _write(tmp_path / "c.yaml", TINY)
    fill = {"source": str(source), "dir": str(tmp_path)}
    err = _refused(["campaign", "scene", *(a.format(**fill) for a in argv)], capsys)
    assert expected.format(**fill) in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.yaml"]


def test_a_scene_of_a_seed_outside_the_campaigns_is_written(tmp_path, capsys):
    source = _write(tmp_path / "c.yaml", TINY)
    scene = tmp_path / "s.yaml"
    assert main(["campaign", "scene", str(source), "--seed", "5", "--out", str(scene)]) == 0
    assert yaml.safe_load(scene.read_text())["name"] == "tiny-default-5"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.yaml", "s.yaml"]


def test_a_report_needs_a_campaign_folder(folder, tmp_path, capsys):
    (folder / "campaign.json").unlink()
    before = _tree(folder)
    err = _refused(["campaign", "report", str(folder)], capsys)
    assert f"campaign report {folder}: no campaign.json there" in err
    assert _tree(folder) == before
    err = _refused(["campaign", "report", str(tmp_path / "nope")], capsys)
    assert "no campaign.json there" in err and not (tmp_path / "nope").exists()


@pytest.mark.parametrize("factor", ["-1", "0", "nan"])
def test_ros_sim_refuses_a_bad_real_time_factor(tmp_path, capsys, factor):
    scenario = tmp_path / "s.yaml"
    scenario.write_text(SCENARIO)
    out = tmp_path / "out"
    err = _refused(["sim", str(scenario), "--real-time-factor", factor, "--out", str(out)],
                   capsys, ros_main, "mpc-casadi-ros: ")
    assert f"--real-time-factor {factor}: expected a number above 0" in err
    assert not out.exists()


def test_a_store_that_is_not_a_database_is_named(campaign, folder, capsys):
    (folder / "results.sqlite").write_bytes(b"not SQLite" * 100)
    before = _tree(folder)
    for argv in (["campaign", "report", str(folder)],
                 ["campaign", str(campaign[0]), "--out", str(folder)]):
        err = _refused(argv, capsys)
        assert f"{folder / 'results.sqlite'}: cannot read it (file is not a database)" in err
    assert _tree(folder) == before


def test_a_store_row_missing_a_metric_is_named(folder, capsys):
    with contextlib.closing(sqlite3.connect(folder / "results.sqlite")) as db:
        db.execute("UPDATE episodes SET metrics = ? WHERE seed = 1001",
                   (json.dumps({"collision": False}),))
        db.commit()
    err = _report_refused(folder, capsys)
    assert f"{folder / 'results.sqlite'}: row (seed 1001, variant 'default'): its metrics " \
           "have no 'success'" in err


@pytest.mark.parametrize("what", ["store", "folder"])
@pytest.mark.slow
def test_a_read_only_store_is_refused_before_any_episode_runs(folder, tmp_path, capsys,
                                                              what):
    """Two more episodes to run: neither may start (their results would be lost)."""
    source = _write(tmp_path / "more.yaml", TINY | {"episodes": 4})
    rows = _rows(folder)
    with _read_only(folder / "results.sqlite" if what == "store" else folder):
        err = _refused(["campaign", str(source), "--out", str(folder)], capsys)
    if what == "store":
        assert f"{folder / 'results.sqlite'}: cannot write results there" in err
    else:
        assert f"--out {folder}: cannot write there" in err
    assert _rows(folder) == rows
