"""Item 8 of issue 14: ``monostress db check [--repair]`` verifies every run entry (each file read
in full with its declared schema, every table of the summary's write) and STORE.json (format, known schema
version); ``--repair`` moves the bad entries to ``<store>/quarantine/`` so that the next sweep
recomputes them and says what it moved. Exit 0 clean (or all repaired), 1 problems left, 2 bad
input. Readers skip a bad entry with one warning line and never fail wholesale."""

from __future__ import annotations

import json
import shutil

import pyarrow.parquet as pq
import pytest

from monostress.study import RunStore

from .conftest import one_line, write
from .stores import TOY_SERIES, corrupt, run_file


@pytest.fixture
def swept(cli, tmp_path):
    cfg = write(tmp_path / "g.toml", TOY_SERIES)
    code, out, err = cli("sweep", cfg, "--store", "st", "-j", "1", "--no-progress")
    assert code == 0, err
    return cfg, RunStore("st")


def _damage(store: RunStore):
    """A random-bytes summary, a missing table, a table of another write (its token changed), a
    stray name in the summary dataset, a table of no stored run; returns what must be reported
    (``where`` -> why) and the run ids."""
    ids = sorted(e.run_id for e in store.entries("toy_series"))
    corrupt(run_file(store, "toy_series", ids[0], "summary"), "random")
    run_file(store, "toy_series", ids[1], "series").unlink()
    other = run_file(store, "toy_series", ids[2], "series")
    t = pq.read_table(other)
    pq.write_table(t.replace_schema_metadata({**t.schema.metadata, b"monostress.write": b"0123abcd"}), other)
    (store.dataset_dir("toy_series") / "notes.txt").write_text("a stray file")
    orphan = "f" * 32
    shutil.copy(run_file(store, "toy_series", ids[3], "series"), store.dataset_dir("toy_series", "series")
                / f"{orphan}.parquet")
    return {f"toy_series/{ids[0]}": "the summary", f"toy_series/{ids[1]}": "the series table is missing",
            f"toy_series/{ids[2]}": "the series table is of another write",
            "toy_series/summary/notes.txt": "not a run's file",
            f"toy_series/series/{orphan}.parquet": "a table of no stored run"}, ids


def test_check_of_a_clean_store_exits_0(cli, swept):
    code, out, err = cli("db", "check", "--store", "st")
    assert code == 0 and "checked 6 run entries of 1 kind in" in out and "no problems" in out, (out, err)


def test_check_lists_every_bad_entry_exits_1_and_repair_quarantines_them_for_the_next_sweep(cli, swept):
    cfg, store = swept
    expected, ids = _damage(store)
    code, out, err = cli("db", "check", "--store", "st")
    assert code == 1, (out, err)
    bad = [ln for ln in out.splitlines() if ln.startswith("bad ")]
    assert len(bad) == len(expected), out
    for where, why in expected.items():
        assert any(f" {where}:" in ln and why in ln for ln in bad), (where, out)
    assert "5 problems" in out.splitlines()[-1] and "--repair" in out.splitlines()[-1]
    assert not (store.root / "quarantine").exists()           # check alone changes nothing

    code, out, err = cli("db", "--store", "st")                 # readers: skip each, never fail
    assert code == 0 and "3 runs (ok: 3)" in out, (out, err)
    assert len([ln for ln in err.splitlines() if ln.startswith("warning:")]) == 3, err

    code, out, err = cli("db", "check", "--store", "st", "--repair")
    assert code == 0 and "all repaired" in out, (out, err)
    moved = [ln for ln in out.splitlines() if ln.startswith("fixed moved")]
    assert len(moved) == 5
    (stamp,) = list((store.root / "quarantine").iterdir())
    assert sorted(str(p.relative_to(stamp)) for p in stamp.rglob("*") if p.is_file()) == sorted(
        [f"toy_series/summary/{i}.parquet" for i in ids[:3]] + ["toy_series/summary/notes.txt"]
        + [f"toy_series/series/{i}.parquet" for i in (ids[0], ids[2], "f" * 32)])
    assert cli("db", "check", "--store", "st")[0] == 0

    code, out, err = cli("sweep", cfg, "--store", "st", "--dry-run")   # the three lost runs are recomputed
    assert "would run 3 " in out and "3 already done" in out, out
    code, out, err = cli("sweep", cfg, "--store", "st", "-j", "1", "--no-progress")
    assert code == 0 and "ran 3 in" in out
    code, out, err = cli("db", "check", "--store", "st")
    assert code == 0 and "checked 6 run entries" in out


@pytest.mark.parametrize("meta, needle", [
    ({"format": "something-else", "schema_version": 1}, "not a monostress run store"),
    ({"format": "monostress-run-store", "schema_version": 0}, "schema version 0"),
    ({"format": "monostress-run-store", "schema_version": 1.9}, "schema_version 1.9"),
    ([1, 2], "holds list"),
])
def test_a_bad_store_json_is_a_problem_that_repair_does_not_touch(cli, swept, meta, needle):
    _, store = swept
    corrupt(run_file(store, "toy_series", store.entries("toy_series")[0].run_id, "summary"), "empty")
    (store.root / "STORE.json").write_text(json.dumps(meta))
    code, out, err = cli("db", "check", "--store", "st")
    assert code == 1 and any(ln.startswith("bad   STORE.json:") and needle in ln for ln in out.splitlines()), out
    code, out, err = cli("db", "check", "--store", "st", "--repair")
    assert code == 1 and "nothing moved" in out and not (store.root / "quarantine").exists(), out


def test_repair_writes_a_missing_store_json(cli, swept):
    _, store = swept
    (store.root / "STORE.json").unlink()
    code, out, err = cli("db", "check", "--store", "st")
    assert code == 1 and "bad   STORE.json: is missing" in out
    code, out, err = cli("db", "check", "--store", "st", "--repair")
    assert code == 0 and "fixed wrote STORE.json" in out, out
    assert json.loads((store.root / "STORE.json").read_text()) == {"format": "monostress-run-store",
                                                                   "schema_version": 2}


def test_bad_input_exits_2_with_one_line(cli, swept, tmp_path):
    (tmp_path / "afile").write_text("x")
    for args, needle in [(("--store", "nowhere"), "no run store at nowhere"),
                         (("--store", "afile/sub"), "is a file, not a directory"),
                         (("--store", "st", "--kind", "toy"), "'db check' takes only --store and --repair")]:
        code, out, err = cli("db", "check", *args)
        assert code == 2 and needle in one_line(err), (args, err)
    code, out, err = cli("db", "--store", "st", "--repair")
    assert code == 2 and "'--repair' goes with 'db check'" in one_line(err)


def test_repair_refuses_while_a_sweep_holds_the_store(cli, swept):
    _, store = swept
    _damage(store)
    with store.lock():
        code, out, err = cli("db", "check", "--store", "st", "--repair")
    assert code == 2 and "in use by another sweep" in one_line(err), (out, err)
    assert not (store.root / "quarantine").exists()
