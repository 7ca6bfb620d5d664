"""The replay family (mpc_casadi/campaign/replay.py): the t0 sweep with its skipped
episodes, scenes that `mpc-casadi run` reproduces exactly, and a report that heads with
contacts at fault."""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest
import yaml

from mpc_casadi.campaign.spec import load_campaign
from mpc_casadi.cli import main
from mpc_casadi.report.metrics import episode_metrics
from mpc_casadi.sim.config import load_scenario
from mpc_casadi.sim.loop import run

pytest.importorskip("distributed", reason="needs the 'crowds' extra (Dask)")

from mpc_casadi.campaign.runner import run_campaign, run_episode  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
PLAZA = ROOT / "scenarios" / "recordings" / "synthetic_plaza.txt"


def campaign(tmp_path: Path, **change) -> Path:
    doc = {"name": "plaza", "family": "replay", "episodes": 6, "seed": 100,
           "settings": {"robot_speed": 0.4, "time_limit": 20.0},
           "scenario": {"controller": {"horizon": 10}},
           "replay": {"recordings": [{"file": str(PLAZA), "t0": [10.0, 20.0]}],
                      "kinds": {"across": {"start": [1.0, 7.0], "goal": [9.0, 7.0]},
                                "up": {"start": [7.0, 1.0], "goal": [7.0, 9.0]}},
                      "t0_step": 5.0},
           "variants": {"plain": {"avoidance": {"anchor_points": False,
                                                "position_constraints": "plain"}}}}
    for key, value in change.items():
        if key in ("recordings", "kinds", "t0_step", "clear_start", "radius"):
            doc["replay"][key] = value
        else:
            doc[key] = value
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def raw_positions(t: float) -> np.ndarray:
    """Everyone recorded at time t (s), straight from the file: (k, 2), linear between
    a person's samples 0.4 s apart."""
    rows = np.loadtxt(PLAZA)
    out = []
    for pid in np.unique(rows[:, 1]):
        mine = rows[rows[:, 1] == pid]
        times = mine[:, 0] / 25.0
        if times[0] - 1e-9 <= t <= times[-1] + 1e-9:
            out.append([np.interp(t, times, mine[:, 2]), np.interp(t, times, mine[:, 3])])
    return np.array(out).reshape(-1, 2)


def test_the_sweep_is_every_t0_and_kind_and_skips_exactly_who_starts_beside_someone(
        tmp_path):
    spec = load_campaign(campaign(tmp_path))
    assert spec.sweep_size == 3 * 2  # t0 in {10, 15, 20}, two kinds
    starts = {"across": (1.0, 7.0), "up": (7.0, 1.0)}
    for i, seed in enumerate(spec.seeds()):
        ep = spec.replay_episode(seed)
        assert (ep.t0, ep.kind) == ([10.0, 15.0, 20.0][i // 2], ["across", "up"][i % 2])
        near = np.linalg.norm(raw_positions(ep.t0) - starts[ep.kind], axis=1)
        assert ep.skipped == bool(near.size and near.min() < 1.0)
    # the threshold's neighbours: the nearest person at one (t0, start), just inside and
    # just outside clear_start
    d = float(np.linalg.norm(raw_positions(15.0) - starts["across"], axis=1).min())
    for clear, skipped in ((d + 1e-6, True), (d - 1e-6, False)):
        spec = load_campaign(campaign(tmp_path, clear_start=clear))
        assert spec.replay_episode(102).skipped is skipped


def test_a_scene_of_the_sweep_is_an_ordinary_scenario_that_run_reproduces(tmp_path):
    source = campaign(tmp_path)
    spec = load_campaign(source)
    seed = spec.episode_seeds()[-1]
    scene = tmp_path / "scene.yaml"
    assert main(["campaign", "scene", str(source), "--seed", str(seed), "--out",
                 str(scene)]) == 0
    doc = yaml.safe_load(scene.read_text())
    assert doc["pedestrians"]["model"] == "replay" and doc["obstacles"] == []
    assert doc["pedestrians"]["replay"]["t0"] == spec.replay_episode(seed).t0
    _, _, metrics = run_episode(json.dumps(asdict(spec)), seed, "plain", None)
    again = episode_metrics(run(load_scenario(scene)), spec.settings.time_limit)
    assert {**again, "error": None} == metrics


def test_a_recording_beside_the_campaign_file_is_found_there(tmp_path):
    (tmp_path / "rec").mkdir()
    (tmp_path / "rec" / "plaza.txt").write_bytes(PLAZA.read_bytes())
    spec = load_campaign(campaign(tmp_path, recordings=[{"file": "rec/plaza.txt",
                                                         "t0": [10.0, 20.0]}]))
    assert spec.replay.recordings[0].file == str(tmp_path / "rec" / "plaza.txt")


@pytest.mark.parametrize("change, expected", [
    ({"episodes": 7}, "episodes: the replay sweep has 6 episodes; expected at most 6"),
    ({"recordings": [{"file": "nowhere.txt"}]}, "replay.recordings.0.file: "),
    ({"recordings": [{"file": str(PLAZA), "t0": [30.0, 20.0]}]},
     "replay.recordings.0.t0: the sweep [30, 20] s is empty"),
    ({"clear_start": 100.0}, "every episode is skipped"),
    ({"family": "circle_crossing"}, "replay: only with family: replay"),
    ({"kinds": {"x": {"start": [1.0, 1.0], "goal": [1.2, 1.0]}}}, "at least 0.5 m"),
])
def test_a_bad_replay_campaign_is_one_line_and_exit_2(tmp_path, capsys, change, expected):
    out = tmp_path / "out"
    assert main(["campaign", str(campaign(tmp_path, **change)), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and expected in err and "c.yaml" in err, err
    assert not out.exists()


def test_a_seed_outside_the_sweep_is_one_line(tmp_path, capsys):
    code = main(["campaign", "scene", str(campaign(tmp_path)), "--seed", "106", "--out",
                 str(tmp_path / "s.yaml")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "seed 106: the replay sweep has 6 episodes, seeds 100-105" in err
    assert not (tmp_path / "s.yaml").exists()


@pytest.mark.slow
def test_the_report_heads_with_contacts_at_fault_and_each_class(tmp_path):
    spec = load_campaign(campaign(tmp_path))
    out = tmp_path / "out"
    out.mkdir()
    ran = run_campaign(spec, out, workers=1, notify=lambda _: None)
    assert ran == len(spec.episode_seeds())
    assert main(["campaign", "report", str(out), "--replay", "0"]) == 0
    text = (out / "REPORT.md").read_text()
    skipped = sum(spec.skipped(s) for s in spec.seeds())
    assert f"({skipped} of 6 skipped" in text
    assert ("| variant | episodes | success | success, contacts judged by fault "
            "| contacts at fault | raw contacts |") in text
    assert ("| variant | towards | away | sideways | stopped | contacts at fault | of them "
            "while recovering |") in text
    assert "| variant | intimate-zone share | personal-zone share | time within 0.45 m [s] |" \
        in text
    (rates,) = json.loads((out / "rates.json").read_text())["rates"]
    assert 0.0 <= rates["intimate_share_median"] <= rates["personal_share_median"] <= 1.0
    for key in ("collision_at_fault", "contacts_towards", "contacts_stopped", "goal_missed"):
        rate, low, high = rates[key]
        assert 0.0 <= low <= rate <= high <= 1.0
    assert rates["collision_at_fault"][0] <= rates["collision"][0]
    assert math.isfinite(rates["recoveries_per_episode"])
