"""Campaigns: generated scenes reproduced by `mpc-casadi run`, identical rows on 1 or 2
Dask workers and with the C step or the Python one, a SIGKILLed campaign resumed with
every episode counted once, the report, and one clear line for bad input."""

from __future__ import annotations

import json
import os
import re
import signal
import sqlite3
import subprocess
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest
import yaml

from mpc_casadi.campaign.families import FAMILIES, FamilySettings, PlacementError, generate
from mpc_casadi.campaign.spec import _ADAPTER, load_campaign
from mpc_casadi.campaign.store import RESULTS, Store
from mpc_casadi.cli import main
from mpc_casadi.codegen.anchor import CAnchorGenerator
from mpc_casadi.control.c_step import CController
from mpc_casadi.report.metrics import episode_metrics
from mpc_casadi.sim.adapters import build_controller
from mpc_casadi.sim.config import load_scenario, scenario_from_dict
from mpc_casadi.sim.loop import run

# Campaigns run on Dask (which brings psutil, used here to find the workers' processes).
pytest.importorskip("distributed", reason="needs the 'crowds' extra (Dask)")
psutil = pytest.importorskip("psutil", reason="needs the 'crowds' extra (Dask)")

from mpc_casadi.bench.campaign import campaign as bench_campaign  # noqa: E402
from mpc_casadi.campaign.runner import EpisodeCache, run_campaign, run_episode  # noqa: E402

SMALL = {"name": "small", "family": "circle_crossing", "episodes": 3, "seed": 1000,
         "settings": {"humans": 3, "time_limit": 30.0},
         "scenario": {"controller": {"horizon": 8}},
         "variants": {"anchor_plain": {"avoidance": {"anchor_points": True,
                                                     "position_constraints": "plain"}},
                      "plain": {"avoidance": {"anchor_points": False,
                                              "position_constraints": "plain"}}}}


def write(tmp_path: Path, doc: dict, name: str = "c.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(doc))
    return path


def rows_of(folder: Path) -> list[dict]:
    with Store(folder / RESULTS) as store:
        (campaign,) = store.campaigns()
        return store.rows(campaign)


@pytest.mark.parametrize("family", list(FAMILIES))
def test_every_family_gives_valid_scenes_that_depend_only_on_the_seed(family):
    s = FamilySettings(humans=3, size=5.0, width=3.0, speed=(0.5, 1.0))
    a, b = generate(family, s, 7), generate(family, s, 7)
    assert a == b and generate(family, s, 8) != a
    sc = scenario_from_dict(a, f"{family}.yaml")
    assert len(sc.obstacles) == 3
    for o in sc.obstacles:  # starts apart from each other
        others = [q for q in sc.obstacles if q is not o]
        assert all(((o.position[0] - q.position[0]) ** 2 + (o.position[1] - q.position[1])
                    ** 2) ** 0.5 >= o.radius + q.radius for q in others)


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("width", [1.0, 1.6])
def test_doorway_people_walk_through_the_door_not_the_wall(seed, width):
    s = FamilySettings(humans=4, size=4.0, width=width, speed=(0.6, 1.2))
    doc = generate("doorway", s, seed)
    for h in doc["obstacles"]:  # constant velocity: a straight line to where it stands
        p, v = np.array(h["position"]), np.array(h["velocity"])
        at_door = p[1] + v[1] * (4.0 - p[0]) / v[0]
        assert p[0] > 4.0 > p[0] + v[0] * h["stop_at"] and abs(at_door) <= width / 2 - 0.3


def test_a_door_no_one_fits_through_is_one_line():
    with pytest.raises(PlacementError, match="settings.width: a door of 0.5 m lets no "):
        generate("doorway", FamilySettings(width=0.5), 1)


def test_a_density_that_cannot_be_placed_is_one_line(tmp_path, capsys):
    doc = SMALL | {"settings": {"humans": 200, "size": 1.0}}
    out = tmp_path / "out"
    assert main(["campaign", str(write(tmp_path, doc)), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "cannot place 200 pedestrians" in err
    assert not out.exists()


@pytest.mark.parametrize("change,expected", [
    ({"family": "mall"}, "family: unknown family 'mall'"),
    ({"episodes": 0}, "episodes: Input should be greater than or equal to 1"),
    ({"variants": {"bad": {"controller": {"horizn": 3}}}}, "controller.horizn: unknown key"),
])
def test_bad_campaign_files_are_one_line_and_exit_2(tmp_path, capsys, change, expected):
    out = tmp_path / "out"
    assert main(["campaign", str(write(tmp_path, SMALL | change)), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and expected in err, err
    assert not out.exists()


def test_an_unreachable_scheduler_is_one_line(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["campaign", str(write(tmp_path, SMALL)), "--out", str(out), "--scheduler",
                 "tcp://127.0.0.1:9"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "--scheduler tcp://127.0.0.1:9: cannot connect" in err


@pytest.mark.slow
def test_a_scene_file_replays_the_campaign_episode_exactly(tmp_path):
    source = write(tmp_path, SMALL)
    scene = tmp_path / "scene.yaml"
    assert main(["campaign", "scene", str(source), "--seed", "1001", "--variant", "plain",
                 "--out", str(scene)]) == 0
    spec = load_campaign(source)
    _, _, metrics = run_episode(json.dumps(asdict(spec)), 1001, "plain", None)
    replayed = episode_metrics(run(load_scenario(scene)), spec.settings.time_limit)
    assert {**replayed, "error": None} == metrics


@pytest.fixture(scope="module")
def two_workers(tmp_path_factory):
    folder = tmp_path_factory.mktemp("two")
    spec = _ADAPTER.validate_python(SMALL)
    assert run_campaign(spec, folder, workers=2, notify=lambda _: None) == 6
    return spec, folder


def _workers_alive() -> list:
    """This process's Dask workers (started by multiprocessing's spawn)."""
    return [p for p in psutil.Process().children(recursive=True)
            if "spawn_main" in " ".join(p.cmdline())]


@pytest.mark.slow
def test_one_and_two_workers_give_identical_rows(two_workers, tmp_path):
    """And the local cluster is shut down with each run: no worker outlives it."""
    spec, folder = two_workers
    assert _workers_alive() == []
    assert run_campaign(spec, tmp_path, workers=1, notify=lambda _: None) == 6
    assert _workers_alive() == []
    assert rows_of(tmp_path) == rows_of(folder)
    assert len(rows_of(folder)) == 6 and {r["variant"] for r in rows_of(folder)} == {
        "anchor_plain", "plain"}


@pytest.mark.slow
def test_a_finished_campaign_runs_nothing_again_and_an_extended_one_only_the_new(
        two_workers, tmp_path):
    spec, folder = two_workers
    said: list[str] = []
    assert run_campaign(spec, folder, workers=1, notify=said.append) == 0
    assert said == ["campaign small: 6 of 6 episodes done, 0 to run"]


@pytest.mark.slow
def test_the_report_gives_rates_with_intervals_and_replays_the_worst(two_workers):
    spec, folder = two_workers
    assert main(["campaign", "report", str(folder), "--replay", "1"]) == 0
    text = (folder / "REPORT.md").read_text()
    assert "## Rates (Wilson 95 % intervals)" in text and "## Paired differences" in text
    rates = json.loads((folder / "rates.json").read_text())["rates"]
    assert [r["episodes"] for r in rates] == [3, 3]
    for r in rates:
        rate, low, high = r["success"]
        assert 0.0 <= low <= rate <= high <= 1.0
    (replay,) = (folder / "worst").glob("*.yaml")
    assert main(["run", str(replay), "--no-plots", "--out", str(folder / "replayed")]) == 0


@pytest.mark.slow
def test_a_campaign_killed_part_way_resumes_with_every_episode_counted_once(tmp_path):
    doc = SMALL | {"episodes": 6}
    source = write(tmp_path, doc)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "mpc_casadi", "campaign", str(source), "--out", str(out),
           "--workers", "1", "--replay", "0"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.monotonic() + 120
    written = 0
    while time.monotonic() < deadline and written < 2:
        time.sleep(0.2)
        if (out / RESULTS).exists():
            with sqlite3.connect(out / RESULTS) as db:
                try:
                    written = db.execute("SELECT COUNT(*) FROM episodes").fetchone()[0]
                except sqlite3.OperationalError:
                    written = 0
    os.killpg(proc.pid, signal.SIGKILL)  # the campaign and its Dask workers
    proc.wait()
    assert 2 <= written < 12
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-500:]
    resumed = int(re.search(r"campaign small: (\d+) of 12 episodes done", done.stdout)[1])
    assert written <= resumed < 12  # it ran only the missing ones
    rows = rows_of(out)
    assert len(rows) == 12
    assert len({(r["seed"], r["variant"]) for r in rows}) == 12


@pytest.mark.slow
def test_the_c_step_runs_the_same_episodes_as_the_python_step():
    """Also when episodes share what they build (as on a worker): bench campaign compares
    rates on this premise, equal work. The defaults before (``before``) ran the Python step
    and generator; the defaults now the C step and the compiled generator."""
    got = {}
    for step, defaults in (("python", "before"), ("c", "now")):
        spec = _ADAPTER.validate_python(bench_campaign(4, "anchor_plain", defaults))
        ctrl = build_controller(spec.episode(1000, "anchor_plain"), notify=lambda _: None)
        assert isinstance(ctrl, CController) == (step == "c")
        cache = EpisodeCache(None)
        for shared in (None, cache):
            got[step, shared is None] = [
                run_episode(json.dumps(asdict(spec)), seed, "anchor_plain", None, shared)
                for seed in spec.seeds()]
        assert isinstance(cache.anchor_generator(spec.episode(1000, "anchor_plain")),
                          CAnchorGenerator) == (step == "c")
    assert got["c", True] == got["python", True] == got["c", False] == got["python", False]
    assert any(m["success"] for _, _, m in got["c", True])


@pytest.mark.slow
def test_bench_campaign_quick_compares_equal_work_and_times_the_cluster_apart(tmp_path):
    """Both sets of defaults ran every variant in the same run, and every run of a variant
    gave the same episodes (the benchmark stops otherwise), some of them successes; each
    Dask run's rate leaves out its cluster's start, which is reported beside it, and the
    episodes run in this process are timed one by one."""
    import csv

    assert main(["bench", "campaign", "--quick", "--out", str(tmp_path)]) == 0
    with open(tmp_path / "campaign.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 9 and {r["variant"] for r in rows} == {"anchor_plain", "mpc"}
    assert {(r["variant"], r["defaults"]) for r in rows} == {
        (v, d) for v in ("anchor_plain", "mpc") for d in ("now", "before")}
    for r in rows:
        assert int(r["episodes"]) == 8 and 0 < int(r["successes"]) <= 8
        assert (float(r["start_s"]) > 0) == (int(r["workers"]) > 0)
        rate = float(r["episodes"]) / float(r["wall_s"]) / max(int(r["workers"]), 1)
        assert float(r["per_worker_per_s"]) == pytest.approx(rate, rel=1e-3)
        if int(r["workers"]) == 0:
            assert 0 < float(r["episode_median_s"]) <= float(r["episode_p99_s"])
        else:
            assert r["episode_median_s"] == r["episode_p99_s"] == ""
    successes = {}  # the same episodes: the same successes
    for r in rows:
        assert successes.setdefault(r["variant"], r["successes"]) == r["successes"]
    assert "the defaults now over the defaults before" in (tmp_path / "campaign.md").read_text()


def _along(doc: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    start, goal = (np.array(w, dtype=float) for w in doc["reference"]["waypoints"])
    along = (goal - start) / np.linalg.norm(goal - start)
    return start, along, np.array([-along[1], along[0]])


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_slow_crossers_cross_the_path_slowly_square_or_diagonally(seed):
    s = FamilySettings(humans=3, size=4.0, speed=(0.05, 0.4), robot_start=(1.0, -2.0),
                       robot_goal=(9.0, 4.0))
    doc = generate("slow_crossers", s, seed)
    start, along, normal = _along(doc)
    for h in doc["obstacles"]:
        p, v = np.array(h["position"]), np.array(h["velocity"])
        assert 0.05 - 1e-6 <= np.linalg.norm(v) <= 0.4 + 1e-6
        side = (p - start) @ normal
        end = p + v * h["stop_at"]  # where it stands: across the path
        assert np.sign((end - start) @ normal) == -np.sign(side)
        assert abs(v @ along) <= abs(v @ normal) + 1e-9  # within 45 degrees of square


@pytest.mark.parametrize("model", ["constant_velocity", "orca"])
def test_step_out_people_stand_beside_the_path_and_cross_as_the_robot_nears(model):
    s = FamilySettings(humans=3, size=4.0, speed=(0.4, 1.0), robot_speed=0.4, model=model,
                       robot_start=(-2.0, 1.0), robot_goal=(6.0, 7.0))
    for seed in range(4):
        doc = generate("step_out", s, seed)
        start, along, normal = _along(doc)
        for h in doc["obstacles"]:
            p = np.array(h["position"])
            assert 0.9 - 1e-6 <= abs((p - start) @ normal) <= 1.5 + 1e-6
            wait = h.get("stop_for", 0.0)
            assert wait == 0.0 or (h["stop_at"] == 0.0 and wait > 0.0)
            short = (p - start) @ along - 0.4 * wait  # the robot's gap to them then
            assert short <= 3.0 + 1e-6 and (wait == 0.0 or short >= -1e-6)
        scenario_from_dict(doc, "step_out.yaml")  # every model takes the wait


def test_bench_campaign_takes_episodes_as_the_same_to_the_last_digits_only():
    from mpc_casadi.bench.campaign import ROW_TOL, same_rows

    row = {"seed": 1000, "success": True, "min_distance": 2.5, "events": [{"t": 1.5}]}
    assert same_rows([row], [row | {"min_distance": 2.5 * (1 + ROW_TOL / 10)}])
    assert not same_rows([row], [row | {"min_distance": 2.5 * (1 + 10 * ROW_TOL)}])
    assert not same_rows([row], [row | {"success": False}])
    assert not same_rows([row], [row | {"events": [{"t": 1.6}]}])
    assert not same_rows([row], [row, row])
