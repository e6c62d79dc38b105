"""`monostress sweep`: resume, --force, failed runs recorded and retried, exit codes, --dry-run,
-j 1 and -j 2 identical, thread caps in workers, a dying worker, saved configs, bad input."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pandas as pd
import pytest

from monostress.study import RunStore, read_runs

from .conftest import TOY_CONFIG, write_config
from .plugin_kinds import toy_values

COMPARE = ["prov.run_id", "prov.kind", "status", "param.zeta", "param.nu", "setting.quad_rtol",
           "setting.n_quad", "setting.s_max", "result.k", "result.n1", "result.n2", "result.k_bulk",
           "result.k_contact", "result.k_paper", "prov.model_version"]


@pytest.fixture
def toy_cfg(tmp_path) -> Path:
    return write_config(tmp_path / "toy.toml", TOY_CONFIG)


def test_sweep_stores_every_run_with_results_and_provenance(cli, toy_cfg, tmp_path):
    code, out, err = cli("sweep", toy_cfg, "--store", "st", "-j", "1", "--no-progress")
    assert code == 0, err
    assert "6 runs of kind toy (model toy-1); 0 already done, 6 to run (in-process)" in out
    assert "ran 6 in" in out and "6 ok, 0 failed" in out
    df = read_runs("st")
    assert len(df) == 6 and (df["status"] == "ok").all()
    for _, row in df.iterrows():
        exp = toy_values(row["param.zeta"], row["param.nu"])
        assert all(row[f"result.{k}"] == v for k, v in exp.items())
    assert set(df["prov.sweep"]) == {"toy_grid"} and set(df["prov.code_version"]) == {"0.1.0"}
    assert df["prov.git_commit"].str.fullmatch(r"unknown|[0-9a-f]{40}(-dirty)?").all()
    assert (df["prov.wall_time_s"] >= 0).all() and df["prov.host"].str.len().min() > 0
    # the resolved config is saved, with every run id of the sweep
    saved = RunStore("st").sweeps()
    assert len(saved) == 1
    doc = tomllib.loads(saved[0].read_text())
    assert doc["axes"] == {"zeta": [0.001, 0.01, 0.1], "nu": [0.0, math.inf]}
    assert doc["settings"] == {"quad_rtol": 1e-9, "n_quad": 64, "s_max": 1e4}
    assert doc["sweep"]["n_new"] == 6 and sorted(doc["sweep"]["run_ids"]) == sorted(df["prov.run_id"])


def test_resume_skips_done_runs_and_force_reruns(cli, toy_cfg):
    assert cli("sweep", toy_cfg, "--store", "st", "-j", "1", "--no-progress")[0] == 0
    first = read_runs("st").set_index("prov.run_id")["prov.timestamp_utc"]
    code, out, _ = cli("sweep", toy_cfg, "--store", "st", "-j", "1", "--no-progress")
    assert code == 0 and "6 already done, 0 to run" in out and "ran 0 in" in out
    assert read_runs("st").set_index("prov.run_id")["prov.timestamp_utc"].equals(first)
    code, out, _ = cli("sweep", toy_cfg, "--store", "st", "-j", "1", "--force", "--no-progress")
    assert code == 0 and "ran 6 in" in out
    again = read_runs("st").set_index("prov.run_id")["prov.timestamp_utc"]
    assert len(again) == 6 and (again > first.loc[again.index]).all()


def test_failed_runs_are_recorded_then_retried(cli, toy_cfg, monkeypatch):
    monkeypatch.setenv("TOY_FAIL_ZETA", "0.01")
    code, out, _ = cli("sweep", toy_cfg, "--store", "st", "-j", "1", "--no-progress")
    assert code == 1
    assert "ran 6 in" in out and "4 ok, 2 failed" in out
    assert out.count("failed ") == 2 and "InputError: toy: zeta = 0.01 fails on purpose" in out
    df = read_runs("st")
    failed = df[df["status"] == "failed"]
    assert sorted(failed["param.nu"]) == [0.0, math.inf] and (failed["param.zeta"] == 0.01).all()
    assert failed["error"].str.contains("fails on purpose").all()
    assert failed["error"].str.contains("Traceback").all() and failed["error"].str.contains("toy_run").all()
    assert failed["result.k"].isna().all() and df[df["status"] == "ok"]["result.k"].notna().all()
    ok_before = df[df["status"] == "ok"].set_index("prov.run_id")["prov.timestamp_utc"]

    monkeypatch.delenv("TOY_FAIL_ZETA")
    code, out, _ = cli("sweep", toy_cfg, "--store", "st", "-j", "1", "--no-progress")
    assert code == 0 and "4 already done, 2 to run" in out and "2 ok, 0 failed" in out
    df = read_runs("st")
    assert len(df) == 6 and (df["status"] == "ok").all() and df["error"].isna().all()
    assert df.set_index("prov.run_id").loc[ok_before.index, "prov.timestamp_utc"].equals(ok_before)


def test_dry_run_lists_and_writes_nothing(cli, toy_cfg, tmp_path, monkeypatch):
    code, out, _ = cli("sweep", toy_cfg, "--store", "st", "--dry-run")
    assert code == 0 and not (tmp_path / "st").exists()
    lines = [line.split() for line in out.splitlines() if line.startswith("  ")]
    assert len(lines) == 6 and {ln[0] for ln in lines} == {"new"}
    assert lines[1][2:] == ["zeta=0.001", "nu=inf"]
    assert "would run 6 (new 6, retry failed 0, forced 0); 0 already done" in out

    monkeypatch.setenv("TOY_FAIL_ZETA", "0.1")
    cli("sweep", toy_cfg, "--store", "st", "-j", "1", "--no-progress")
    before = sorted(p.relative_to(tmp_path) for p in (tmp_path / "st").rglob("*"))
    code, out, _ = cli("sweep", toy_cfg, "--store", "st", "--dry-run")
    assert sorted(ln.split()[0] for ln in out.splitlines() if ln.startswith("  ")) == ["done"] * 4 + ["retry"] * 2
    code, out, _ = cli("sweep", toy_cfg, "--store", "st", "--dry-run", "--force")
    assert "would run 6 (new 0, retry failed 2, forced 4); 0 already done" in out
    assert sorted(p.relative_to(tmp_path) for p in (tmp_path / "st").rglob("*")) == before


def test_dry_run_names_a_swept_setting_that_a_run_leaves_out_at_its_default(cli, tmp_path):
    # friction_solver is recorded only away from its default, so the plain run's spec lacks it
    cfg = write_config(tmp_path / "zip.toml", """
kind = "sd"
[axes]
c = 0.4
zeta = 1e-3
n = 25
strain = 1.0
[zip]
nu = [0.5, 10.0]
friction_solver = ["plain", "cascade"]
""")
    code, out, err = cli("sweep", cfg, "--store", "st", "--dry-run")
    assert code == 0, err
    lines = [line.split()[2:] for line in out.splitlines() if line.startswith("  ")]
    assert [ln[-2:] for ln in lines] == [["nu=0.5", "friction_solver=plain"], ["nu=10", "friction_solver=cascade"]]


def test_one_and_two_jobs_store_identical_results(cli, tmp_path):
    cfg = write_config(tmp_path / "grid.toml", """
kind = "toy"
[axes]
zeta = { logspace = [-3, -1, 5] }
nu = [0, 0.3, inf]
[settings]
n_quad = 16
""")
    assert cli("sweep", cfg, "--store", "a", "-j", "1", "--no-progress")[0] == 0
    code, out, _ = cli("sweep", cfg, "--store", "b", "-j", "2", "--no-progress")
    assert code == 0 and "up to 2 workers" in out
    a, b = read_runs("a")[COMPARE], read_runs("b")[COMPARE]
    assert len(a) == 15
    pd.testing.assert_frame_equal(a, b, check_exact=True)


def test_workers_run_with_thread_caps_and_a_dying_worker_fails_only_its_run(cli, tmp_path, monkeypatch):
    cfg = write_config(tmp_path / "env.toml", 'kind = "toy_env"\n[axes]\nzeta = [0.1, 0.2]\nnu = 0\n')
    monkeypatch.setenv("OMP_NUM_THREADS", "7")
    assert cli("sweep", cfg, "--store", "st", "-j", "2", "--no-progress")[0] == 0
    df = read_runs("st")
    for var in ("omp_num_threads", "openblas_num_threads", "mkl_num_threads", "numba_num_threads"):
        assert (df[f"result.{var}"] == 1.0).all(), var
    import os
    assert os.environ["OMP_NUM_THREADS"] == "7"  # the parent's environment is restored

    monkeypatch.setenv("TOY_DIE_ZETA", "0.01")
    cfg = write_config(tmp_path / "die.toml", 'kind = "toy"\n[axes]\nzeta = [0.001, 0.01, 0.1]\nnu = 0\n')
    code, out, _ = cli("sweep", cfg, "--store", "st2", "-j", "2", "--no-progress")
    assert code == 1 and "2 ok, 1 failed" in out
    df = read_runs("st2").set_index("param.zeta")
    assert df.loc[0.01, "status"] == "failed" and "worker process died" in df.loc[0.01, "error"]
    assert (df.loc[[0.001, 0.1], "status"] == "ok").all()


def test_store_location_config_then_option(cli, tmp_path):
    cfg = write_config(tmp_path / "s.toml", TOY_CONFIG + '[store]\npath = "from_config"\n')
    assert cli("sweep", cfg, "-j", "1", "--no-progress")[0] == 0
    assert len(read_runs("from_config")) == 6
    assert cli("sweep", cfg, "-j", "1", "--no-progress", "--store", "from_option")[0] == 0
    assert len(read_runs("from_option")) == 6
    plain = write_config(tmp_path / "p.toml", TOY_CONFIG)
    assert cli("sweep", plain, "-j", "1", "--no-progress")[0] == 0
    assert len(read_runs(tmp_path / "results" / "store")) == 6


def test_bad_config_and_options_exit_2_with_one_line_each_and_write_nothing(cli, tmp_path):
    bad = write_config(tmp_path / "bad.toml", 'kind = "toy"\n[axes]\nzeta = [0.5, 1.5]\nnuu = [0]\n')
    code, out, err = cli("sweep", bad, "--store", "st")
    assert code == 2 and out == ""
    assert err.splitlines() == [
        f"Error: {bad}: 3 errors in the configuration:",
        "  axes.zeta[1]: 1.5 is out of range (0 < zeta < 1)",
        "  axes.nuu: unknown name 'nuu' (did you mean 'nu'?); parameters of kind 'toy': zeta, nu; "
        "settings: quad_rtol, n_quad, s_max",
        "  axes: missing required parameter 'nu' (0 <= nu <= inf): friction coefficient",
    ]
    assert not (tmp_path / "st").exists()
    good = write_config(tmp_path / "good.toml", TOY_CONFIG)
    for args, needle in [(("-j", "0"), "Invalid value for '-j' / '--jobs': 0 is not in the range x>=1."),
                         (("--jobs", "two"), "'two' is not a valid integer"),
                         (("--bogus",), "No such option '--bogus'")]:
        code, out, err = cli("sweep", good, "--store", "st", *args)
        assert code == 2 and len(err.strip().splitlines()) == 1 and needle in err, (args, err)
    code, _, err = cli("sweep", tmp_path / "missing.toml")
    assert code == 2 and err.strip() == f"Error: config file not found: {tmp_path / 'missing.toml'}"
    assert not (tmp_path / "st").exists() and not (tmp_path / "results").exists()


def test_progress_bar_on_stderr(cli, toy_cfg):
    code, out, err = cli("sweep", toy_cfg, "--store", "st", "-j", "1")
    assert code == 0 and "6/6" in err and "run" in err and "6/6" not in out


def test_a_second_sweep_on_a_locked_store_is_refused(cli, toy_cfg):
    store = RunStore("st")
    with store.lock():
        code, out, err = cli("sweep", toy_cfg, "--store", "st", "-j", "1", "--no-progress")
    pid = __import__("os").getpid()
    assert code == 2 and err.strip() == (f"Error: store st is in use by another sweep (pid {pid}); "
                                         "wait for it to finish or use another --store")
    assert read_runs("st").empty
