"""Campaigns tried as a hostile user would: schedulers that are not one, have no workers or
no valid address; a campaign of the documented maximum; Ctrl-C; a seed whose density
cannot be placed; ``--cache-dir`` with an empty or read-only HOME; no C compiler; a busy
port 8787. Each: its exit status, one line naming the option or file, and what is left on
disk. Timeouts are monkeypatched short; campaigns are one to a few short episodes."""

from __future__ import annotations

import http.server
import os
import re
import signal
import socket
import sqlite3
import subprocess
import sys
import threading
import time
import tracemalloc
import warnings
from pathlib import Path

import pytest
import yaml

from mpc_casadi.base.errors import Interrupted, UserError
from mpc_casadi.cli import main

distributed = pytest.importorskip("distributed", reason="needs the 'crowds' extra (Dask)")

from mpc_casadi.campaign import cluster, report, runner  # noqa: E402
from mpc_casadi.campaign.spec import _ADAPTER  # noqa: E402
from mpc_casadi.campaign.store import RESULTS, Store  # noqa: E402

TINY = {"name": "tiny", "family": "circle_crossing", "episodes": 1, "seed": 1000,
        "settings": {"humans": 2, "time_limit": 2.0},
        "scenario": {"controller": {"horizon": 8}},
        "variants": {"plain": {"avoidance": {"anchor_points": False}}}}
#: The C step with anchor points: a compiled solver and the compiled generator.
STEP_C = TINY | {"scenario": {"controller": {"horizon": 8, "step": "c"}},
                 "variants": {"anchor": {"avoidance": {"anchor_points": True}}}}
SCENARIO_C = ("name: stepc\nduration: 1.0\ncontroller: {horizon: 8, step: c}\n"
              "avoidance: {anchor_points: true}\nreference: {waypoints: [[0, 0], [5, 0]]}\n"
              "obstacles: [{position: [3.0, 1.0], velocity: [0.0, -0.3], radius: 0.3}]\n")
NO_COMPILER = ("mpc-casadi: compiled backend unavailable: no C compiler found (set $CC or "
               "install cc); running the Python step and anchor-point generator in-process")


def write(tmp_path: Path, doc: dict, name: str = "c.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(doc))
    return path


def one_line(err: str) -> str:
    """The one line a failure prints on stderr."""
    assert err.count("\n") == 1 and len(err) <= 301, err
    assert err.startswith("mpc-casadi: ") and "Traceback" not in err, err
    return err.strip()


def rows(folder: Path) -> int:
    with sqlite3.connect(folder / RESULTS) as db:
        return db.execute("SELECT COUNT(*) FROM episodes").fetchone()[0]


def compiled(cache: Path) -> set[str]:
    """The kinds of library compiled into ``cache``: 'daqp' (the MPC step), 'anchor'."""
    return ({"daqp"} if list(cache.glob("daqp-*/libmpc_step.so")) else set()) | (
        {"anchor"} if list(cache.glob("anchor_points-*/libanchor_points.so")) else set())


@pytest.fixture
def home(tmp_path, monkeypatch) -> Path:
    """An empty HOME, and no cache folder but the default one (which would be in it)."""
    folder = tmp_path / "home"
    folder.mkdir()
    monkeypatch.setenv("HOME", str(folder))
    for name in ("MPC_CASADI_CODEGEN_CACHE", "MPC_CASADI_CACHE", "XDG_CACHE_HOME",
                 "XDG_CONFIG_HOME"):
        monkeypatch.delenv(name, raising=False)
    return folder


def in_process_cluster(workers: int) -> distributed.LocalCluster:
    """A scheduler (and ``workers`` threads as workers) in this process, at a tcp address."""
    return distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=False,
                                    protocol="tcp", dashboard_address=None,
                                    scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})


# --- schedulers -----------------------------------------------------------------------

def test_an_http_server_as_scheduler_fails_within_the_timeout(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", 1.0)
    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):  # the server's own lines are not the campaign's
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Quiet)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    address = f"tcp://127.0.0.1:{server.server_address[1]}"
    out = tmp_path / "out"
    start = time.monotonic()
    try:
        code = main(["campaign", str(write(tmp_path, TINY)), "--out", str(out),
                     "--scheduler", address])
    finally:
        server.shutdown()
    assert code == 2 and time.monotonic() - start < 10
    err = one_line(capsys.readouterr().err)
    assert f"--scheduler {address}: accepts connections but no Dask scheduler answered " \
           "within 1 s" in err
    assert not out.exists()


def test_a_scheduler_without_workers_is_reported_within_the_timeout(tmp_path, monkeypatch,
                                                                     capsys):
    monkeypatch.setattr(cluster, "WORKER_TIMEOUT", 1.0)
    out = tmp_path / "out"
    with in_process_cluster(0) as empty:
        start = time.monotonic()
        code = main(["campaign", str(write(tmp_path, TINY)), "--out", str(out),
                     "--scheduler", empty.scheduler_address])
    assert code == 2 and time.monotonic() - start < 10
    err = one_line(capsys.readouterr().err)
    assert f"--scheduler {empty.scheduler_address}: the scheduler has no workers (none " \
           "joined within 1 s)" in err
    assert not out.exists()


def test_a_cluster_that_loses_every_worker_stops_and_keeps_what_is_stored(tmp_path,
                                                                         monkeypatch):
    def episode(spec_json, seed, variant, cache_dir, source):
        time.sleep(0.01)
        return seed, variant, {"success": True}, [], None

    add, stored = Store.add, []

    def add_then_lose_the_workers(self, *args, **kwargs):
        written = add(self, *args, **kwargs)
        stored.append(1)
        if len(stored) == 5:
            local.scale(0)
        return written

    monkeypatch.setattr(cluster, "WORKER_TIMEOUT", 1.0)
    monkeypatch.setattr(runner, "POLL", 0.2)
    monkeypatch.setattr(runner, "_task", episode)
    monkeypatch.setattr(Store, "add", add_then_lose_the_workers)
    spec = _ADAPTER.validate_python(TINY | {"episodes": 1000})
    with in_process_cluster(1) as local:
        start = time.monotonic()
        with pytest.raises(UserError) as stop:
            runner.run_campaign(spec, tmp_path / "out", scheduler=local.scheduler_address,
                                notify=lambda _: None, prepare=lambda p: p.mkdir() or p)
    assert time.monotonic() - start < 15
    kept = rows(tmp_path / "out")
    assert kept >= 5
    assert "has had no worker, or not answered, for 1 s" in str(stop.value)
    assert f"{kept} episodes stored by this run ({kept} of 1000) are kept in" in str(
        stop.value)


@pytest.mark.parametrize("address,expected", [
    ("tcp://", "--scheduler tcp://: expected tcp://HOST:PORT"),
    ("nonsense", "--scheduler nonsense: expected tcp://HOST:PORT"),
    ("tcp://127.0.0.1:1", "--scheduler tcp://127.0.0.1:1: cannot connect (Connection refused)"),
    ("tcp://127.0.0.1:99999", "--scheduler tcp://127.0.0.1:99999: port 99999 is out of range"),
    ("http://127.0.0.1:8786", "--scheduler http://127.0.0.1:8786: unknown scheme 'http'"),
    ("", "--scheduler: empty address"),
], ids=["no-host", "no-port", "closed-port", "port-out-of-range", "http-scheme", "empty"])
def test_a_bad_scheduler_address_is_one_line_and_leaves_nothing(address, expected, tmp_path,
                                                                  monkeypatch, capsys):
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", 1.0)
    out = tmp_path / "out"
    code = main(["campaign", str(write(tmp_path, TINY)), "--out", str(out), "--scheduler",
                 address])
    assert code == 2 and expected in one_line(capsys.readouterr().err)
    assert not out.exists()


def test_an_empty_cache_dir_is_refused_and_leaves_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["campaign", str(write(tmp_path, TINY)), "--out", str(out), "--cache-dir", ""])
    assert code == 2
    assert one_line(capsys.readouterr().err) == ("mpc-casadi: --cache-dir: empty path; "
                                                 "expected a folder")
    assert not out.exists()


# --- the documented maximum, Ctrl-C, a seed that cannot be placed ----------------------

@pytest.mark.slow
def test_episodes_go_in_bounded_batches_and_are_stored_as_they_come(tmp_path, monkeypatch):
    """1000000 episodes (the documented maximum) interrupted after 40 are stored: never more
    than the bound in flight, and memory and time to that point do not grow with them."""
    def episode(spec_json, seed, variant, cache_dir, source):  # as fast as can be
        return seed, variant, {"success": True}, [], None

    submitted, stored = [], []
    submit, add = distributed.Client.submit, Store.add

    def counted_submit(self, *args, **kwargs):
        submitted.append(len(submitted) + 1 - len(stored))  # in flight with this one
        return submit(self, *args, **kwargs)

    def add_then_stop(self, *args, **kwargs):
        written = add(self, *args, **kwargs)
        stored.append(1)
        if len(stored) == 40:
            raise KeyboardInterrupt
        return written

    monkeypatch.setattr(runner, "_task", episode)
    monkeypatch.setattr(distributed.Client, "submit", counted_submit)
    monkeypatch.setattr(Store, "add", add_then_stop)
    spec = _ADAPTER.validate_python(TINY | {"episodes": 1_000_000})
    with in_process_cluster(2) as local:
        tracemalloc.start()
        start = time.monotonic()
        with pytest.raises(Interrupted) as stop:
            runner.run_campaign(spec, tmp_path / "out", scheduler=local.scheduler_address,
                                notify=lambda _: None, prepare=lambda p: p.mkdir() or p)
        elapsed = time.monotonic() - start
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    bound = runner.IN_FLIGHT_PER_THREAD * 2
    assert max(submitted) <= bound and len(submitted) <= 40 + bound
    assert elapsed < 20 and peak < 50e6, (elapsed, peak)
    assert rows(tmp_path / "out") == 40
    assert "40 episodes stored by this run (40 of 1000000)" in str(stop.value)


@pytest.mark.slow
def test_ctrl_c_mid_campaign_says_what_is_kept_without_tracebacks(tmp_path):
    """SIGINT to the whole process group, as the terminal sends it: the workers print
    nothing, the campaign says how many episodes it stored and that it resumes. (The
    campaign starts with SIGINT at its default even when the tests run as a background
    job, which a shell starts with SIGINT ignored.)"""
    source = write(tmp_path, TINY | {"episodes": 300})
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "mpc_casadi", "campaign", str(source),
                             "--out", str(out), "--workers", "1", "--replay", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline:
            time.sleep(0.2)
            try:
                if (out / RESULTS).exists() and rows(out) >= 2:
                    break
            except sqlite3.OperationalError:
                pass
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130
    line = one_line(err)
    kept = rows(out)
    assert 2 <= kept < 300
    assert (f"campaign tiny: interrupted by Ctrl-C; {kept} episodes stored by this run "
            f"({kept} of 300) are kept in") in line
    assert line.endswith("the same command again resumes it")


@pytest.mark.slow
def test_a_density_unplaceable_on_a_later_seed_names_file_seed_and_key(tmp_path, capsys):
    """11 pedestrians fit on a circle of 1.5 m for seeds 1000-1002, not for 1003."""
    doc = TINY | {"episodes": 6, "settings": {"humans": 11, "size": 1.5, "time_limit": 1.0}}
    source = write(tmp_path, doc, "dense.yaml")
    out = tmp_path / "out"
    assert main(["campaign", str(source), "--out", str(out), "--workers", "1"]) == 2
    err = one_line(capsys.readouterr().err)
    kept = rows(out)
    assert f"{source} (variant plain, seed 1003): settings.humans: cannot place 11 " \
           "pedestrians" in err
    assert f"; {kept} episodes stored by this run ({kept} of 6) are kept in" in err
    assert kept <= 3 and not (out / "REPORT.md").exists()


# --- --cache-dir ----------------------------------------------------------------------

@pytest.mark.slow
def test_run_compiles_the_c_step_and_anchor_points_into_cache_dir(tmp_path, home, capsys):
    scenario = tmp_path / "s.yaml"
    scenario.write_text(SCENARIO_C)
    cache = tmp_path / "cache"
    assert main(["run", str(scenario), "--out", str(tmp_path / "out"), "--cache-dir",
                 str(cache), "--no-plots"]) == 0
    assert compiled(cache) == {"daqp", "anchor"}
    assert not (home / ".cache").exists()
    assert "unavailable" not in capsys.readouterr().err


@pytest.mark.slow
def test_a_read_only_home_runs_the_compiled_parts_from_cache_dir_without_warnings(tmp_path):
    """HOME below a file: nothing can be created there, even as root. The C step and the
    compiled generator still run, from --cache-dir, and matplotlib says nothing."""
    (tmp_path / "a-file").write_text("")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("MPC_CASADI", "XDG_",
                                                                    "MPLCONFIGDIR"))}
    env["HOME"] = str(tmp_path / "a-file" / "home")
    scenario = tmp_path / "s.yaml"
    scenario.write_text(SCENARIO_C)
    cache = tmp_path / "cache"
    for plots in (["--no-plots"], []):
        done = subprocess.run([sys.executable, "-m", "mpc_casadi", "run", str(scenario),
                               "--out", str(tmp_path / "out"), "--cache-dir", str(cache),
                               *plots], env=env, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        assert compiled(cache) == {"daqp", "anchor"}
        noise = [ln for ln in done.stderr.splitlines() if "compiled the" not in ln
                 and "reusing the compiled" not in ln]
        assert noise == [], done.stderr  # no matplotlib warning, no fallback


@pytest.mark.slow
def test_a_campaign_and_its_report_replays_compile_into_the_campaign_cache_dir(tmp_path,
                                                                               home, capsys):
    cache, other = tmp_path / "cache", tmp_path / "other"
    out = tmp_path / "out"
    assert main(["campaign", str(write(tmp_path, STEP_C)), "--out", str(out), "--workers",
                 "1", "--cache-dir", str(cache), "--replay", "1"]) == 0
    assert compiled(cache) == {"daqp", "anchor"} and list((out / "worst").glob("*.gif"))
    assert not (home / ".cache").exists()
    before = sorted(p.name for p in cache.iterdir())
    assert main(["campaign", "report", str(out), "--replay", "1"]) == 0  # the recorded one
    assert sorted(p.name for p in cache.iterdir()) == before
    assert not (home / ".cache").exists()
    assert main(["campaign", "report", str(out), "--replay", "1", "--cache-dir",
                 str(other)]) == 0
    assert compiled(other) == {"daqp", "anchor"} and not (home / ".cache").exists()
    assert "unavailable" not in capsys.readouterr().err


@pytest.mark.slow
def test_a_long_lived_schedulers_workers_compile_each_campaign_into_its_cache_dir(tmp_path,
                                                                                  home):
    spec = _ADAPTER.validate_python(STEP_C)
    with in_process_cluster(1) as local:
        for name in ("first", "second"):
            assert runner.run_campaign(spec, tmp_path / name, scheduler=local.scheduler_address,
                                       cache_dir=tmp_path / f"cache-{name}",
                                       notify=lambda _: None,
                                       prepare=lambda p: p.mkdir() or p) == 1
    assert compiled(tmp_path / "cache-first") == compiled(tmp_path / "cache-second") == {
        "daqp", "anchor"}
    assert not (home / ".cache").exists()


# --- noise ----------------------------------------------------------------------------

def test_without_a_compiler_run_says_so_once_in_one_correct_line(tmp_path, monkeypatch,
                                                                 capsys):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    scenario = tmp_path / "s.yaml"
    scenario.write_text(SCENARIO_C)
    assert main(["run", str(scenario), "--out", str(tmp_path / "out"), "--cache-dir",
                 str(tmp_path / "cache"), "--no-plots"]) == 0
    assert capsys.readouterr().err == NO_COMPILER + "\n"


@pytest.mark.slow
def test_without_a_compiler_a_campaign_says_so_once(tmp_path, monkeypatch, capfd):
    """Not once per episode, nor again for the report's replays; on a campaign with no
    success the plots draw no empty legend (matplotlib's UserWarning)."""
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    out = tmp_path / "out"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert main(["campaign", str(write(tmp_path, STEP_C | {"episodes": 3})), "--out",
                     str(out), "--workers", "1", "--cache-dir", str(tmp_path / "cache"),
                     "--replay", "2"]) == 0
    assert capfd.readouterr().err == NO_COMPILER + "\n"
    assert rows(out) == 3 and [str(w.message) for w in caught] == []


def test_a_campaign_with_no_success_plots_without_a_legend_warning(tmp_path):
    spec = _ADAPTER.validate_python(TINY)
    failed = [{"variant": "plain", "seed": 1000, "min_distance": -0.1, "time_to_goal": None}]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        report._plots(failed, spec, tmp_path)
        report._plots([], spec, tmp_path)
    assert (tmp_path / "metrics.png").is_file()


@pytest.mark.slow
def test_the_local_cluster_leaves_port_8787_alone(tmp_path, capfd):
    """The dashboard is off and Dask's HTTP server takes a free port: no "port 8787 in
    use" warning when another program (or cluster) holds it."""
    holder = socket.socket()
    try:
        holder.bind(("127.0.0.1", 8787))
        holder.listen()
    except OSError:  # held already: the case itself
        pass
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            assert main(["campaign", str(write(tmp_path, TINY)), "--out",
                         str(tmp_path / "out"), "--workers", "1", "--replay", "0"]) == 0
    finally:
        holder.close()
    err = capfd.readouterr().err
    assert "8787" not in err and not [w for w in caught if "8787" in str(w.message)], err


def test_the_timeouts_and_the_bound_are_documented():
    root = Path(__file__).resolve().parents[1]
    bound = re.compile(rf"{runner.IN_FLIGHT_PER_THREAD}\s+(episodes\s+)?per\s+worker\s+thread")
    for text in ((root / "docs" / "campaigns.md").read_text(),
                 (root / "README.md").read_text()):
        assert f"{cluster.CONNECT_TIMEOUT:g} s" in text
        assert f"{cluster.WORKER_TIMEOUT:g} s" in text
        assert bound.search(text)


def test_a_local_workers_lost_heartbeat_at_shutdown_is_not_printed_but_its_other_errors_are():
    import logging
    import signal

    from mpc_casadi.campaign import cluster
    logger = logging.getLogger("distributed.worker")
    before, handler = list(logger.filters), signal.getsignal(signal.SIGINT)
    try:
        cluster.dask_setup(None)  # as a worker of a local cluster
        beat = logger.makeRecord("distributed.worker", logging.ERROR, __file__, 1,
                                 "Failed to communicate with scheduler during heartbeat.",
                                 (), None)
        other = logger.makeRecord("distributed.worker", logging.ERROR, __file__, 1,
                                  "Compute Failed", (), None)
        assert logger.filter(beat) is False and logger.filter(other) is True
    finally:
        logger.filters[:] = before
        signal.signal(signal.SIGINT, handler)


def test_one_variant_of_a_campaign_runs_alone_and_an_unknown_one_is_one_line(tmp_path,
                                                                            capsys):
    doc = TINY | {"episodes": 2, "variants": {"plain": {"avoidance": {"anchor_points": False}},
                                              "anchor": {"avoidance": {"anchor_points": True}}}}
    source, out = write(tmp_path, doc), tmp_path / "out"
    assert main(["campaign", str(source), "--out", str(out), "--workers", "1",
                 "--variant", "anchor", "--replay", "0"]) == 0
    with sqlite3.connect(out / RESULTS) as db:
        assert {v for (v,) in db.execute("SELECT variant FROM episodes")} == {"anchor"}
    assert rows(out) == 2 and "| anchor | 2 |" in (out / "REPORT.md").read_text()
    capsys.readouterr()
    assert main(["campaign", str(source), "--out", str(tmp_path / "other"),
                 "--variant", "social"]) == 2
    assert one_line(capsys.readouterr().err).endswith(
        "campaign: --variant 'social': expected one of anchor, plain")
    assert not (tmp_path / "other").exists()
