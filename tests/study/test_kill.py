"""A real ``kill -9`` of a ``monostress sweep`` process mid-way loses no finished run, leaves no
visible half-written one, and a rerun completes exactly the missing runs."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from monostress.study import RunStore, read_runs

from .conftest import PLUGIN, REPO, process_group_gone, write_config

N_RUNS = 24


def test_kill_9_mid_sweep_then_rerun_completes_exactly_the_missing_runs(cli, tmp_path):
    cfg = write_config(tmp_path / "slow.toml", """
kind = "toy_slow"
name = "slow"
[axes]
zeta = { logspace = [-3, -1, 12] }
nu = [0, inf]
[settings]
sleep = 0.1
""")
    env = {**os.environ, "MONOSTRESS_PLUGINS": PLUGIN,
           "PYTHONPATH": os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")]))}
    proc = subprocess.Popen(
        [sys.executable, "-m", "monostress.cli.main", "sweep", str(cfg), "--store", "st", "-j", "2",
         "--no-progress"], cwd=tmp_path, env=env, start_new_session=True,
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    store = RunStore(tmp_path / "st")
    deadline = time.monotonic() + 60
    try:
        while len(store.entries()) < 6:
            assert proc.poll() is None, f"the sweep ended before it was killed: {proc.stderr.read()}"
            assert time.monotonic() < deadline, "the sweep made no progress"
            time.sleep(0.01)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        try:  # the orphaned workers: same process group, which this test started
            os.killpg(proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL

    survivors = read_runs(store)
    n = len(survivors)
    assert 6 <= n < N_RUNS and (survivors["status"] == "ok").all()
    assert survivors["result.k"].notna().all()      # every visible entry is complete and readable
    stamps = survivors.set_index("prov.run_id")["prov.timestamp_utc"]

    code, out, err = cli("sweep", cfg, "--store", "st", "-j", "2", "--no-progress")
    assert code == 0, err
    assert f"{N_RUNS} runs of kind toy_slow" in out
    assert f"{n} already done, {N_RUNS - n} to run" in out and f"ran {N_RUNS - n} in" in out
    final = read_runs(store)
    assert len(final) == N_RUNS and final["prov.run_id"].is_unique and (final["status"] == "ok").all()
    assert final.set_index("prov.run_id").loc[stamps.index, "prov.timestamp_utc"].equals(stamps)
    hidden = [p.name for p in (tmp_path / "st" / "toy_slow").rglob(".*")]
    assert hidden == []                              # leftovers of the killed sweep were cleaned


def test_sigterm_stops_workers_keeps_finished_runs_and_exits_130(tmp_path):
    cfg = write_config(tmp_path / "slow.toml", 'kind = "toy_slow"\n[axes]\nzeta = { logspace = [-3, -1, 8] }\n'
                                                 'nu = 0\n[settings]\nsleep = 0.5\n')
    env = {**os.environ, "MONOSTRESS_PLUGINS": PLUGIN,
           "PYTHONPATH": os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")]))}
    proc = subprocess.Popen(
        [sys.executable, "-m", "monostress.cli.main", "sweep", str(cfg), "--store", "st", "-j", "2",
         "--no-progress"], cwd=tmp_path, env=env, start_new_session=True,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    store = RunStore(tmp_path / "st")
    deadline = time.monotonic() + 60
    try:
        while len(store.entries()) < 2:
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.01)
        os.kill(proc.pid, signal.SIGTERM)            # the parent only, as a scheduler would
        out, err = proc.communicate(timeout=30)
        assert proc.returncode == 130, err
        assert "interrupted:" in err and "rerun the same command to resume" in err
        n = len(read_runs(store))
        assert 2 <= n < 8 and f"ran {n} in" in out
        # the workers were stopped, not left running
        assert process_group_gone(proc.pid, 200), "worker processes outlived the interrupted sweep"
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
