"""Migrating a store in the version-1 layout (tests/data/store_v1/, made by the version-1 code):
``monostress db migrate`` and the first sweep convert it with every run id and every value intact
(against what the version-1 reader read, expected.json, and against the version-1 files
themselves); readers refuse a version-1 store in one line; a migration killed at any point loses
nothing and the next one completes it; a read-only version-1 store is refused in one line."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from monostress.study import RunStore

from .conftest import REPO, write_config

V1 = REPO / "tests" / "data" / "store_v1"
KINDS = {"dilute": 4, "sd": 3, "toy": 2, "toy_series": 6}
TABLES = (("sd", "blocks"), ("sd", "series"), ("toy_series", "series"))


def _dump_module():
    """tests/data/store_v1/dump_expected.py (the script that wrote expected.json), as a module."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("dump_expected", V1 / "dump_expected.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


_records = _dump_module().records     # the values encoded as expected.json has them


@pytest.fixture
def v1(tmp_path) -> Path:
    dest = tmp_path / "v1"
    shutil.copytree(V1 / "store", dest)
    return dest


def assert_intact(root: Path) -> None:
    """Every run and value of the fixture, read through the store and read directly."""
    expected = json.loads((V1 / "expected.json").read_text())
    store = RunStore(root, warn=lambda m: pytest.fail(m))
    assert store.layout_version() == 2 and not (root / "runs").exists()
    assert json.loads((root / "STORE.json").read_text())["schema_version"] == 2
    assert {k: len(store.read_runs(k)) for k in store.kinds()} == KINDS
    for kind, want in expected["runs"].items():
        assert _records(store.read_runs(kind)) == want, kind
    for key, want in expected["tables"].items():
        kind, table = key.split("/")
        got = _records(store.read_table(kind, table))
        assert len(got) == len(want) and [{k: g[k] for k in w} for g, w in zip(got, want)] == want, key
        # columns the kind declared after the fixture was written read as null for its runs
        assert all(g[k] is None for g, w in zip(got, want) for k in set(g) - set(w)), key
    # the new files hold the old files' values, column by column (prov.store_schema: still 1)
    for entry in (V1 / "store" / "runs").glob("*/*"):
        kind, (rid, status) = entry.parent.name, entry.name.split(".")
        for f in entry.glob("*.parquet"):
            table = f.stem
            old, new = pq.read_table(f), pq.read_table(root / kind / table / f"{rid}.parquet")
            for col in old.column_names:
                assert new.column(col).to_pylist() == old.column(col).to_pylist(), (kind, rid, table, col)
            assert set(new.column_names) >= set(old.column_names)
            if table == "summary":
                assert new.column("status").to_pylist() == [status]
    # what is not a run is untouched
    for sub in ("sweeps", "trajectories"):
        for f in (V1 / "store" / sub).rglob("*"):
            if f.is_file():
                assert (root / f.relative_to(V1 / "store")).read_bytes() == f.read_bytes()
    assert store.check().clean
    assert not [p for p in root.rglob(".*") if p.name not in (".lock",)]


def test_db_migrate_converts_the_v1_fixture_with_every_run_and_value_intact(cli, v1):
    code, out, err = cli("db", "--store", v1)                   # readers do not migrate: one line, exit 2
    assert code == 2 and len(err.strip().splitlines()) == 1 and "monostress db migrate --store" in err, err
    assert (v1 / "runs").is_dir() and not (v1 / "sd").exists()
    code, out, err = cli("db", "check", "--store", v1)
    assert code == 2 and "version-1 layout" in err, err
    code, out, err = cli("db", "migrate", "--store", v1)
    assert code == 0, err
    assert out.strip().splitlines()[-1].startswith("migrated 15 runs (4 dilute, 3 sd, 2 toy, 6 toy_series) of "), out
    assert_intact(v1)
    code, out, err = cli("db", "migrate", "--store", v1)
    assert code == 0 and "nothing to migrate" in out
    code, out, err = cli("db", "--store", v1, "--kind", "sd")
    assert code == 0 and "3 runs (ok: 3)" in out


def test_a_sweep_migrates_the_store_first_and_dry_run_writes_nothing(cli, v1, tmp_path):
    cfg = write_config(tmp_path / "toyf.toml", 'kind = "toy"\nname = "v1_toy"\n[axes]\nzeta = [1e-3, 1e-2]\nnu = 0.5\n')
    before = sorted(str(p.relative_to(v1)) for p in v1.rglob("*"))
    code, out, err = cli("sweep", cfg, "--store", v1, "--dry-run")   # planned from the v1 entries' names
    assert code == 0 and "would run 1 (new 0, retry failed 1, forced 0); 1 already done" in out, (out, err)
    assert sorted(str(p.relative_to(v1)) for p in v1.rglob("*")) == before
    code, out, err = cli("sweep", cfg, "--store", v1, "-j", "1", "--no-progress")
    assert code == 0, (out, err)
    assert "converted from layout version 1 to 2 (4 dilute, 3 sd, 2 toy, 6 toy_series)" in err
    assert "1 already done, 1 to run" in out and "ran 1 in" in out
    df = RunStore(v1).read_runs("toy")
    assert df["status"].tolist() == ["ok", "ok"]
    assert sum(len(RunStore(v1).read_runs(k)) for k in KINDS) == 15


KILL = r"""
import os, sys
sys.path.insert(0, {repo!r})
import tests.study.plugin_kinds
from monostress.study import RunStore
real_rename, real_replace = os.rename, os.replace
calls = [0]
def counting(real):
    def f(a, b):
        calls[0] += 1
        if calls[0] == int(sys.argv[1]):
            os._exit(9)
        return real(a, b)
    return f
os.rename, os.replace = counting(real_rename), counting(real_replace)
RunStore({root!r}).migrate()
print(calls[0])
"""


def _migrate_killed_at(root: Path, k: int) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", KILL.format(repo=str(REPO), root=str(root)), str(k)],
                          capture_output=True, text=True, timeout=120)


def test_a_migration_killed_anywhere_loses_nothing_and_the_next_one_completes(cli, tmp_path):
    ref = tmp_path / "ref"
    shutil.copytree(V1 / "store", ref)
    r = _migrate_killed_at(ref, 0)                              # never killed: count the renames
    assert r.returncode == 0, r.stderr
    total = int(r.stdout.split()[-1])
    assert total >= 28                          # 15 summaries, 12 tables, STORE.json
    for k in sorted({1, 2, total // 3, total // 2, total - 1, total}):
        root = tmp_path / f"k{k}"
        shutil.copytree(V1 / "store", root)
        r = _migrate_killed_at(root, k)
        assert r.returncode == 9, (k, r.stderr)
        assert RunStore(root).layout_version() == 1            # not converted until every run is
        code, out, err = cli("db", "--store", root)
        assert code == 2 and "version-1 layout" in err
        code, out, err = cli("db", "migrate", "--store", root)
        assert code == 0, (k, out, err)
        assert_intact(root)


def test_an_incomplete_v1_entry_is_set_aside_not_lost(cli, v1):
    runs = v1 / "runs" / "sd"
    victim = sorted(runs.iterdir())[0]
    (victim / "blocks.parquet").unlink()
    (runs / "notes.txt").write_text("x")
    code, out, err = cli("db", "migrate", "--store", v1)
    assert code == 0, err
    assert "migrated 14 runs" in out and "2 incomplete entries set aside" in out, out
    assert any(ln.startswith(f"set aside runs/sd/{victim.name}: blocks.parquet is missing") for ln in out.splitlines())
    (stamp,) = (v1 / "quarantine").iterdir()
    assert (stamp / "runs" / "sd" / victim.name / "summary.parquet").is_file()
    assert (stamp / "runs" / "sd" / "notes.txt").is_file()
    assert len(RunStore(v1).read_runs("sd")) == 2 and RunStore(v1).check().clean


def test_a_read_only_v1_store_is_refused_in_one_line(cli, v1, tmp_path):
    from tests.reliability.conftest import remount, tmpfs
    mnt = tmp_path / "mnt"
    with tmpfs(mnt, "4m") as mounted:
        if not mounted:
            pytest.skip("needs a tmpfs (root with mount rights)")
        shutil.copytree(v1, mnt / "st")
        remount(mnt, "ro")
        code, out, err = cli("db", "--store", mnt / "st")
        assert code == 2 and len(err.strip().splitlines()) == 1 and "db migrate" in err, err
        code, out, err = cli("db", "migrate", "--store", mnt / "st")
        assert code == 1 and len(err.strip().splitlines()) == 1 and "Read-only file system" in err, err
        assert sorted(os.listdir(mnt / "st")) == sorted(os.listdir(v1))
        remount(mnt, "rw")
        assert cli("db", "migrate", "--store", mnt / "st")[0] == 0
        assert_intact(mnt / "st")
