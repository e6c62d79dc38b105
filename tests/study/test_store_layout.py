"""The store's layout (schema version 2): each table of a kind is its own Parquet dataset, one file
per run, that pandas, Polars and DuckDB read directly with one row per run and the declared
schema; every file of a dataset has the same full schema (a new column rewrites the older
files); hidden temporary files are invisible to all three; every file of a write carries the
write's token, so that a summary is never paired with another write's table, also across a
crash in the middle of a replacement; ``monostress db --sql``."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from datetime import UTC, datetime

import duckdb
import numpy as np
import pandas as pd
import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from monostress.study import RunRecord, RunStore, get_kind, read_runs
from monostress.study.store import WRITE_KEY
from tests.reliability.stores import sd_store

from .conftest import REPO, write_config
from .test_store import SETTINGS, record


def _failed_sd(store: RunStore, seed: int) -> str:
    """A failed sd run at the synthetic point (no results, no tables)."""
    from monostress.study import expand, parse_config
    from tests.reliability.stores import PROV, SD_POINT, SD_SETTINGS, T0
    cfg = parse_config({"kind": "sd", "name": "f", "axes": {**SD_POINT, "seed": [seed]}, "settings": SD_SETTINGS},
                       source="t")
    (spec,) = expand(cfg)
    store.write_run(RunRecord("sd", spec.run_id, "failed", spec.params, spec.settings, {},
                              {**PROV, "model_version": spec.model_version, "timestamp_utc": T0},
                              error="RuntimeError: jammed"), get_kind("sd"))
    return spec.run_id


def _schemas(d):
    return [pq.read_schema(p) for p in sorted(d.glob("*.parquet"))]


def test_pandas_polars_and_duckdb_read_one_row_per_run_with_the_declared_schema(tmp_path):
    root = tmp_path / "st"
    store = RunStore(root)
    failed = _failed_sd(store, 7)          # first: its file has no result columns until the ok runs arrive
    store, specs = sd_store(root, seeds=(1, 2, 3))
    ours = store.read_runs("sd")
    assert len(ours) == 4 and sorted(ours["status"]) == ["failed", "ok", "ok", "ok"]
    summary = root / "sd" / "summary"
    schemas = _schemas(summary)
    assert len(schemas) == 4 and all(s.equals(schemas[0], check_metadata=False) for s in schemas)
    assert not [f.name for f in schemas[0] if pa.types.is_null(f.type)]        # no column typed null
    assert schemas[0].field("result.eta").type == pa.float64()

    by_pandas = pd.read_parquet(summary)
    by_polars = pl.scan_parquet(str(summary / "*.parquet")).collect()
    avg = duckdb.sql(f"select avg(\"result.eta\") from '{summary}/*.parquet'").fetchall()[0][0]
    assert list(by_pandas.columns) == list(ours.columns) == by_polars.columns
    assert len(by_pandas) == len(by_polars) == 4
    assert sorted(by_pandas["prov.run_id"]) == sorted(by_polars["prov.run_id"].to_list()) == sorted(ours["prov.run_id"])
    pd.testing.assert_frame_equal(by_pandas.sort_values("prov.run_id").reset_index(drop=True),
                                  ours.sort_values("prov.run_id").reset_index(drop=True))
    assert math.isclose(avg, ours["result.eta"].mean(), rel_tol=1e-15)      # the failed run's null is skipped
    assert by_pandas.set_index("prov.run_id").loc[failed, "status"] == "failed"
    # the extra tables: ok runs only, each file the declared schema
    blocks = pd.read_parquet(root / "sd" / "blocks")
    assert len(blocks) == 3 * 3 and set(blocks["prov.run_id"]) == {s.run_id for s in specs}
    assert pl.scan_parquet(str(root / "sd" / "blocks" / "*.parquet")).collect().height == 9
    pd.testing.assert_frame_equal(blocks.sort_values(["prov.run_id", "block"]).reset_index(drop=True),
                                  store.read_table("sd", "blocks").sort_values(["prov.run_id", "block"])
                                  .reset_index(drop=True))


def test_a_new_result_column_is_added_to_every_older_file(tmp_path):
    store = RunStore(tmp_path / "st")
    kind = get_kind("toy")
    a = record(0.01, 0.0)
    store.write_run(a, kind)
    b = record(0.02, 0.0)
    b.results = {**b.results, "k_new": 1.5}
    store.write_run(b, kind)
    summary = tmp_path / "st" / "toy" / "summary"
    schemas = _schemas(summary)
    assert all(s.equals(schemas[0], check_metadata=False) for s in schemas) and "result.k_new" in schemas[0].names
    df = pl.scan_parquet(str(summary / "*.parquet")).collect().sort("param.zeta")
    assert df["result.k_new"].to_list() == [None, 1.5]
    older = pq.read_table(summary / f"{a.run_id}.parquet")
    assert older.schema.metadata[WRITE_KEY] == pq.read_schema(summary / f"{a.run_id}.parquet").metadata[WRITE_KEY]
    assert RunStore(tmp_path / "st").check().clean            # the rewrite kept each file's own metadata


def test_hidden_temporary_files_are_invisible_to_every_reader(tmp_path):
    from .test_store import _crash
    store = RunStore(tmp_path / "st")
    store.write_run(record(0.1, 0.0))
    _crash(tmp_path, "mid-write")                              # a killed write: a torn hidden file
    summary = tmp_path / "st" / "toy" / "summary"
    hidden = [p.name for p in summary.iterdir() if p.name.startswith(".")]
    assert len(hidden) == 1 and hidden[0].startswith(".tmp-") and not hidden[0].endswith(".parquet")
    assert len(pd.read_parquet(summary)) == 1
    assert pl.scan_parquet(str(summary / "*.parquet")).collect().height == 1
    assert duckdb.sql(f"select count(*) from '{summary}/*.parquet'").fetchall()[0][0] == 1
    assert len(read_runs(store)) == 1


def test_every_file_of_a_write_carries_its_token_and_a_replacement_leaves_nothing_behind(tmp_path):
    store = RunStore(tmp_path / "st")
    kind = get_kind("toy_series")
    failed = record(0.01, 0.0, status="failed", kind="toy_series")
    store.write_run(failed, kind)
    ok = record(0.01, 0.0, kind="toy_series")
    ok.tables = {"series": pd.DataFrame({"t": [0.0, 1.0], "eta": [1.0, 2.0], "block": [0, 1]})}
    store.write_run(ok, kind)
    kdir = tmp_path / "st" / "toy_series"
    s = pq.read_schema(kdir / "summary" / f"{ok.run_id}.parquet").metadata
    t = pq.read_schema(kdir / "series" / f"{ok.run_id}.parquet").metadata
    assert s[WRITE_KEY] == t[WRITE_KEY] and s[b"monostress.status"] == b"ok"
    assert json.loads(s[b"monostress.tables"]) == ["series"]
    assert not list(kdir.rglob(".*"))
    # ok -> failed (a forced rerun that fails): the old table goes with the old summary
    store.write_run(record(0.01, 0.0, status="failed", kind="toy_series"), kind)
    assert not list((kdir / "series").iterdir()) and not list(kdir.rglob(".*"))
    assert pd.read_parquet(kdir / "summary")["status"].tolist() == ["failed"]


DIE_BEFORE_SUMMARY = r"""
import os, sys
sys.path.insert(0, {repo!r})
import pandas as pd
from tests.study.test_store import record
from monostress.study import RunStore, get_kind
import tests.study.plugin_kinds
store = RunStore({root!r})
real = os.rename
def dying(a, b):
    if "/summary/.tmp-" in str(a):        # every table is in place, the summary is not
        os._exit(9)
    real(a, b)
os.rename = dying
rec = record(0.01, 0.0, kind="toy_series", wall_time_s=2.0)
rec.tables = {{"series": pd.DataFrame({{"t": [9.0], "eta": [9.0], "block": [9]}})}}
store.write_run(rec, get_kind("toy_series"))
"""


def test_a_crash_before_the_new_summary_never_pairs_the_old_summary_with_the_new_tables(tmp_path):
    root = tmp_path / "st"
    store = RunStore(root)
    kind = get_kind("toy_series")
    old = record(0.01, 0.0, kind="toy_series", wall_time_s=1.0)
    old.tables = {"series": pd.DataFrame({"t": [0.0, 1.0], "eta": [1.0, 2.0], "block": [0, 1]})}
    store.write_run(old, kind)
    r = subprocess.run([sys.executable, "-c", DIE_BEFORE_SUMMARY.format(repo=str(REPO), root=str(root))],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 9, r.stderr
    # the old summary was moved aside first: no summary is visible with the new write's table
    assert read_runs(RunStore(root)).empty
    report = RunStore(root).check()
    assert any("a table of no stored run" in p.what for p in report.problems), report.problems
    counts = RunStore(root).recover()
    assert counts["old_restored"] == 1 and counts["tmp_removed"] == 1
    st = RunStore(root)
    assert st.read_runs()["prov.wall_time_s"].tolist() == [1.0]
    assert st.read_table("toy_series", "series")["t"].tolist() == [0.0, 1.0]    # the old table, not 9.0
    assert st.check().clean and not list((root / "toy_series").rglob(".*"))


def test_a_run_of_a_kind_named_like_a_store_directory_is_refused(tmp_path):
    rec = record(0.01, 0.0)
    rec.kind = "sweeps"
    with pytest.raises(ValueError, match="cannot be a directory of the store"):
        RunStore(tmp_path / "st").write_run(rec)


@pytest.fixture
def sql_store(cli, tmp_path, monkeypatch):
    monkeypatch.setenv("TOY_FAIL_ZETA", "0.1")
    cfg = 'kind = "toy"\n[axes]\nzeta = [1e-3, 1e-2, 1e-1]\nnu = [0.0, inf]\n'
    assert cli("sweep", write_config(tmp_path / "toy.toml", cfg), "--store", "st", "-j", "1", "--no-progress")[0] == 1
    monkeypatch.delenv("TOY_FAIL_ZETA")
    series = 'kind = "toy_series"\n[axes]\nzeta = [0.5]\nnu = [1, 2]\n'
    assert cli("sweep", write_config(tmp_path / "s.toml", series), "--store", "st", "-j", "1", "--no-progress")[0] == 0
    return tmp_path / "st"


def test_db_sql_queries_one_view_per_dataset(cli, sql_store, tmp_path):
    code, out, err = cli("db", "--store", sql_store, "--sql",
                         'select status, count(*) as n from toy_summary group by status order by status')
    assert code == 0, err
    assert out.split() == ["status", "n", "failed", "2", "ok", "4", "2", "rows"]
    q = ('select s."param.nu" as nu, sum(t.eta) as eta from toy_series_series t join toy_series_summary s '
         'using ("prov.run_id") group by nu order by nu')
    code, out, err = cli("db", "--store", sql_store, "--sql", q, "--csv", tmp_path / "q.csv")
    assert code == 0 and "wrote 2 rows to" in out, err
    got = pd.read_csv(tmp_path / "q.csv")
    series = RunStore(sql_store).read_table("toy_series", "series")
    runs = read_runs(sql_store, kind="toy_series").set_index("prov.run_id")["param.nu"]
    want = series.assign(nu=series["prov.run_id"].map(runs)).groupby("nu")["eta"].sum()
    np.testing.assert_array_equal(got["eta"], want.to_numpy())


def test_db_sql_errors_are_one_line_exit_2(cli, sql_store, monkeypatch):
    code, out, err = cli("db", "--store", sql_store, "--sql", "select nonsense from nowhere")
    assert code == 2 and err.startswith("Error: --sql:") and len(err.strip().splitlines()) == 1, err
    assert "toy_summary" in err                                 # names the views there are
    code, out, err = cli("db", "--store", sql_store, "--sql", "select 1", "--kind", "toy")
    assert code == 2 and "'--sql' takes only --store and --csv" in err
    monkeypatch.setitem(sys.modules, "duckdb", None)            # DuckDB not installed
    code, out, err = cli("db", "--store", sql_store, "--sql", "select 1")
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "pip install 'monostress[sql]'" in err, err


def test_check_readers_script_passes_on_a_store(tmp_path):
    store, _ = sd_store(tmp_path / "st")
    _failed_sd(store, 9)
    RunStore(tmp_path / "st").write_run(record(0.01, 0.0, settings=SETTINGS))
    r = subprocess.run([sys.executable, str(REPO / "scripts" / "check_store_readers.py"), str(tmp_path / "st")],
                       capture_output=True, text=True, timeout=120, cwd=REPO,
                       env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin",
                            "MONOSTRESS_PLUGINS": "tests.study.plugin_kinds"})
    assert r.returncode == 0, r.stdout + r.stderr
    assert "sd: 3 runs" in r.stdout and "toy: 1 runs" in r.stdout, r.stdout


def test_the_timestamps_survive_every_reader(tmp_path):
    store = RunStore(tmp_path / "st")
    store.write_run(record(0.01, 0.0))
    summary = tmp_path / "st" / "toy" / "summary"
    t = pd.read_parquet(summary)["prov.timestamp_utc"].iloc[0]
    assert t == pd.Timestamp(datetime(2025, 1, 2, 3, 4, 5, 678901, tzinfo=UTC))
    assert pl.scan_parquet(str(summary / "*.parquet")).collect()["prov.timestamp_utc"].dtype == pl.Datetime("us", "UTC")


def test_a_table_its_summary_does_not_list_is_read_by_no_monostress_reader(cli, tmp_path):
    store = RunStore(tmp_path / "st")
    kind = get_kind("toy_series")
    ok = record(0.02, 0.0, kind="toy_series")
    ok.tables = {"series": pd.DataFrame({"t": [0.0], "eta": [1.0], "block": [0]})}
    store.write_run(ok, kind)
    failed = record(0.01, 0.0, status="failed", kind="toy_series")
    store.write_run(failed, kind)
    series = tmp_path / "st" / "toy_series" / "series"
    t = pq.read_table(series / f"{ok.run_id}.parquet")
    ids = pa.array([failed.run_id] * t.num_rows, pa.string())
    pq.write_table(t.set_column(0, "prov.run_id", ids), series / f"{failed.run_id}.parquet")   # by hand
    st = RunStore(tmp_path / "st")
    assert st.read_table("toy_series", "series", status=None)["prov.run_id"].tolist() == [ok.run_id]
    code, out, err = cli("db", "--store", tmp_path / "st", "--sql", "select count(*) as n from toy_series_series")
    assert code == 0 and out.split()[:2] == ["n", "1"], (out, err)
    code, out, err = cli("db", "check", "--store", tmp_path / "st")
    assert code == 1 and f"toy_series/series/{failed.run_id}.parquet: a table its run's summary does not list" in out
