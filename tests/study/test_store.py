"""The run store: round trip through the explicit schema, extra tables, atomic writes (a real
process death mid-write leaves no visible run), recovery, schema version."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from datetime import UTC, datetime

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from monostress.errors import InputError
from monostress.study import RunRecord, RunSpec, RunStore, get_kind, read_runs, summary_schema
from monostress.study.store import SUMMARY_HEAD, SUMMARY_TAIL

from .conftest import REPO
from .plugin_kinds import toy_values

SETTINGS = {"quad_rtol": 1e-9, "n_quad": 64, "s_max": 1e4}
T0 = datetime(2025, 1, 2, 3, 4, 5, 678901, tzinfo=UTC)


def record(zeta, nu, status="ok", kind="toy", settings=SETTINGS, **prov):
    spec = RunSpec.make(kind, "toy-1", {"zeta": zeta, "nu": nu}, settings)
    results = toy_values(zeta, nu) if status == "ok" else {}
    return RunRecord(kind=kind, run_id=spec.run_id, status=status, params=spec.params, settings=spec.settings,
                     results=results, error=None if status == "ok" else "ValueError: boom\nTraceback ...",
                     prov={"model_version": "toy-1", "code_version": "0.1.0", "git_commit": "abc",
                           "packages": json.dumps({"numpy": "2"}), "wall_time_s": 0.25, "host": "h",
                           "timestamp_utc": T0, "sweep": "s", **prov})


def test_round_trip_through_the_explicit_schema(tmp_path):
    store = RunStore(tmp_path / "st")
    kind = get_kind("toy")
    recs = [record(0.01, math.inf), record(0.001, 0.0), record(0.1, 1.0, status="failed")]
    for r in recs:
        store.write_run(r, kind)
    df = read_runs(tmp_path / "st")
    results = list(toy_values(0.1, 1.0))
    expected_cols = ([f.name for f in SUMMARY_HEAD] + ["param.zeta", "param.nu"]
                     + [f"setting.{k}" for k in SETTINGS] + [f"result.{k}" for k in results]
                     + [f.name for f in SUMMARY_TAIL])
    assert list(df.columns) == expected_cols
    # sorted by parameters: zeta 0.001, 0.01, 0.1
    assert df["param.zeta"].tolist() == [0.001, 0.01, 0.1]
    assert df["param.nu"].tolist() == [0.0, math.inf, 1.0]
    assert df["status"].tolist() == ["ok", "ok", "failed"]
    assert df["prov.run_id"].tolist() == [recs[1].run_id, recs[0].run_id, recs[2].run_id]
    for c in ("param.zeta", "setting.quad_rtol", "result.k", "prov.wall_time_s"):
        assert df[c].dtype == np.float64, c
    assert df["setting.n_quad"].dtype == np.int64
    assert str(df["prov.timestamp_utc"].dtype) == "datetime64[us, UTC]"
    assert df["prov.timestamp_utc"].iloc[0] == pd.Timestamp(T0)
    assert df["result.k"].iloc[0] == 5.3 and df["result.k"].iloc[1] == toy_values(0.01, math.inf)["k"]
    assert df["result.n1"].iloc[1] == -1.21
    assert math.isnan(df["result.k"].iloc[2]) and df["error"].iloc[2].startswith("ValueError: boom")
    assert df["error"].iloc[:2].isna().all()
    assert json.loads(df["prov.packages"].iloc[0]) == {"numpy": "2"}
    assert (df["prov.store_schema"] == 2).all()
    # each file carries exactly the schema the reader casts to
    entry = store.entries("toy")[0]
    file_schema = pq.read_schema(entry.path)
    params = [("zeta", pa.float64()), ("nu", pa.float64())]
    sets = [("quad_rtol", pa.float64()), ("n_quad", pa.int64()), ("s_max", pa.float64())]
    assert file_schema.equals(summary_schema(params, sets, results), check_metadata=False)
    # filters, and a missing store reads as empty
    assert len(read_runs(store, status="failed")) == 1 and len(read_runs(store, kind="toy_series")) == 0
    empty = read_runs(tmp_path / "nowhere")
    assert len(empty) == 0 and list(empty.columns)[:3] == ["prov.run_id", "prov.kind", "status"]


def test_one_entry_per_run_id_and_replacement(tmp_path):
    store = RunStore(tmp_path / "st")
    failed = record(0.01, 0.0, status="failed")
    store.write_run(failed)
    assert store.existing() == {failed.run_id: "failed"}
    ok = record(0.01, 0.0, wall_time_s=9.0)
    store.write_run(ok)
    assert store.existing() == {ok.run_id: "ok"} and ok.run_id == failed.run_id
    assert read_runs(store)["prov.wall_time_s"].tolist() == [9.0]
    assert sorted(p.name for p in (tmp_path / "st" / "toy" / "summary").iterdir()) == [f"{ok.run_id}.parquet"]
    assert sorted(p.name for p in (tmp_path / "st" / "toy").iterdir()) == ["summary"]


def test_extra_tables_are_stored_and_read_with_their_schema(tmp_path):
    from monostress.study.executor import execute_run
    from monostress.study.runner import SweepRun
    kind = get_kind("toy_series")
    spec = RunSpec.make("toy_series", "toy-1", {"zeta": 0.01, "nu": 0.0}, SETTINGS)
    out = execute_run(SweepRun(kind.run), spec, kind.tables)
    assert out.status == "ok"
    store = RunStore(tmp_path / "st")
    store.write_run(RunRecord("toy_series", spec.run_id, "ok", spec.params, spec.settings, out.results,
                              {"timestamp_utc": out.timestamp_utc}, tables=out.tables), kind)
    series = store.read_table("toy_series", "series")
    assert list(series.columns) == ["prov.run_id", "t", "eta", "block"]
    assert series["prov.run_id"].tolist() == [spec.run_id] * 3
    assert series["t"].tolist() == [0.0, 0.5, 1.0] and series["block"].dtype == np.int64
    np.testing.assert_array_equal(series["eta"], toy_values(0.01, 0.0)["k"] + np.arange(3.0))
    # a table the kind does not declare makes the run fail, not the sweep
    bad = execute_run(lambda spec: __import__("monostress.study", fromlist=["RunOutput"]).RunOutput(
        {"k": 1.0}, {"blocks": pd.DataFrame({"x": [1]})}), spec, kind.tables)
    assert bad.status == "failed" and "does not declare" in bad.error


CRASH = r"""
import os, sys
sys.path.insert(0, {repo!r})
import pyarrow.parquet as pq
from tests.study.test_store import record
from monostress.study import RunStore
store = RunStore({root!r})
mode = sys.argv[1]
if mode == "mid-write":          # die with half a parquet file written
    real = pq.write_table
    def dying(table, path, **kw):
        real(table, path, **kw)
        with open(path, "r+b") as f:
            f.truncate(100)
        os._exit(9)
    pq.write_table = dying
elif mode == "mid-replace":      # die after moving the old entry aside, before the new one lands
    real_rename = os.rename
    calls = []
    def dying_rename(a, b):
        calls.append(a)
        if len(calls) == 2:
            os._exit(9)
        real_rename(a, b)
    os.rename = dying_rename
store.write_run(record(0.01, 0.0, wall_time_s=2.0))
"""


def _crash(tmp_path, mode):
    root = str(tmp_path / "st")
    code = CRASH.format(repo=str(REPO), root=root)
    r = subprocess.run([sys.executable, "-c", code, mode], capture_output=True, text=True, timeout=60)
    assert r.returncode == 9, r.stderr


def test_process_death_mid_write_leaves_no_visible_run(tmp_path):
    store = RunStore(tmp_path / "st")
    store.write_run(record(0.1, 0.0))
    _crash(tmp_path, "mid-write")
    kdir = tmp_path / "st" / "toy" / "summary"
    leftovers = [p.name for p in kdir.iterdir() if p.name.startswith(".tmp-")]
    assert len(leftovers) == 1                           # the half-written entry is there, hidden
    assert len(read_runs(store)) == 1                     # readers see only the finished run
    assert store.recover() == {"tmp_removed": 1, "old_restored": 0, "old_removed": 0, "checkpoint_tmp_removed": 0}
    assert sorted(p.name for p in kdir.iterdir()) == [f"{record(0.1, 0.0).run_id}.parquet"]


def test_process_death_mid_replace_restores_the_old_entry(tmp_path):
    store = RunStore(tmp_path / "st")
    store.write_run(record(0.01, 0.0, wall_time_s=1.0))
    _crash(tmp_path, "mid-replace")
    assert len(read_runs(store)) == 0                     # between the two renames: not visible
    assert store.recover() == {"tmp_removed": 1, "old_restored": 1, "old_removed": 0, "checkpoint_tmp_removed": 0}
    df = read_runs(store)
    assert df["prov.wall_time_s"].tolist() == [1.0]       # the finished run is not lost


def test_exception_mid_write_cleans_up(tmp_path, monkeypatch):
    store = RunStore(tmp_path / "st")
    store.write_run(record(0.01, 0.0, wall_time_s=1.0))

    def boom(*a, **k):
        raise OSError("disk full")
    monkeypatch.setattr(pq, "write_table", boom)
    with pytest.raises(OSError, match="disk full"):
        store.write_run(record(0.01, 0.0, wall_time_s=2.0))
    kdir = tmp_path / "st" / "toy" / "summary"
    assert [p.name for p in kdir.iterdir()] == [f"{record(0.01, 0.0).run_id}.parquet"]
    assert read_runs(store)["prov.wall_time_s"].tolist() == [1.0]


def test_newer_store_schema_is_refused(tmp_path):
    store = RunStore(tmp_path / "st")
    store.write_run(record(0.01, 0.0))
    assert json.loads((tmp_path / "st" / "STORE.json").read_text()) == {
        "format": "monostress-run-store", "schema_version": 2}
    (tmp_path / "st" / "STORE.json").write_text(json.dumps({"schema_version": 99}))
    with pytest.raises(InputError, match="schema version 99"):
        read_runs(store)
